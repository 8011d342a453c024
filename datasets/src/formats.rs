//! The interchange formats of `../shared/reference/FORMATS.md`: the flight
//! manifest (section 1), the fault report (section 2) and the dataset ground
//! truth (section 3).
//!
//! Inputs reject unknown fields by name (a typo in a manifest must not be
//! silently ignored). Lengths in a manifest may be given in feet (`_ft`) or in
//! metres (`_m`), never both; [`Manifest`] holds them resolved to feet.
//!
//! # Example
//! ```
//! use orchard_datasets::formats::{EmitterKind, Manifest};
//! let text = r#"
//! [camera]
//! hfov_deg = 45.0
//! palette = "white-hot"
//!
//! [[row]]
//! id = "A"
//! emitter = "hadar-7110"
//! baseline = "A-baseline.mp4"
//! inspection = "A-inspection.mp4"
//! standoff_m = 6.096
//! [row.layout]
//! first_ft = 3.0
//! spacing_ft = 6.0
//! count = 13
//! prefix = "A"
//! "#;
//! let m = Manifest::from_toml_str(text)?;
//! assert_eq!(m.rows[0].emitter, EmitterKind::Hadar7110);
//! assert!((m.rows[0].standoff_ft - 20.0).abs() < 1e-9);
//! let emitters = m.rows[0].emitter_positions();
//! assert_eq!(emitters[12].id, "A13");
//! assert_eq!(emitters[12].position_ft, 75.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::Error;

/// Feet in one metre.
pub const FT_PER_M: f64 = 1.0 / 0.3048;

// ---------------------------------------------------------------------------
// Shared enums
// ---------------------------------------------------------------------------

/// The thermal palette of the video.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Palette {
    /// Hotter is brighter.
    WhiteHot,
    /// Hotter is darker.
    BlackHot,
}

/// The emitter type of a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EmitterKind {
    /// Hadar 7110 mist manifolds (triangle manifolds, upper and lower emitters), every 6 ft.
    #[serde(rename = "hadar-7110")]
    Hadar7110,
    /// One Spinner per tree.
    #[serde(rename = "spinner")]
    Spinner,
}

/// Which way the row position runs as the video plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Direction {
    /// Row position grows as the video plays.
    #[default]
    Forward,
    /// Row position shrinks as the video plays.
    Reverse,
}

/// What a spray does to the canopy temperature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SprayPolarity {
    /// The spray leaves the canopy colder than before (water colder than air: a hot day).
    Cooling,
    /// The spray leaves the canopy warmer than before (water warmer than air: a cold day).
    Warming,
}

/// The status of one emitter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Working.
    Ok,
    /// Under about a quarter of the baseline spray effect remains in the zone.
    Plug,
    /// About a quarter to three quarters of the baseline effect remains.
    PartialPlug,
    /// A broken emitter's concentrated jet.
    Gusher,
}

impl Status {
    /// Every status, in report order.
    pub const ALL: [Status; 4] = [
        Status::Ok,
        Status::Plug,
        Status::PartialPlug,
        Status::Gusher,
    ];

    /// The name used in the JSON and CSV files (`"partial_plug"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Plug => "plug",
            Status::PartialPlug => "partial_plug",
            Status::Gusher => "gusher",
        }
    }
}

/// Where on a manifold (or tree) a fault sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Zone {
    /// The upper emitter(s) of a Hadar 7110 manifold.
    Upper,
    /// The lower emitter of a Hadar 7110 manifold.
    Lower,
    /// The whole manifold, or a Spinner emitter.
    Whole,
}

impl Zone {
    /// The name used in the JSON and CSV files.
    pub fn as_str(self) -> &'static str {
        match self {
            Zone::Upper => "upper",
            Zone::Lower => "lower",
            Zone::Whole => "whole",
        }
    }
}

// ---------------------------------------------------------------------------
// 1. Flight manifest
// ---------------------------------------------------------------------------

/// `[camera]` of a manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Informative model name, e.g. `"flir-vue-pro-r-336"`; resolution is read from the video.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// Horizontal field of view of the thermal camera, degrees.
    pub hfov_deg: f64,
    /// The palette the video was rendered with.
    pub palette: Palette,
}

/// `[weather]` of a manifest: only a cross-check for the inferred spray polarity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weather {
    /// Air temperature, degrees Fahrenheit.
    pub air_temp_f: f64,
    /// Spray water temperature, degrees Fahrenheit.
    pub water_temp_f: f64,
}

impl Weather {
    /// The polarity the weather implies: water colder than air cools the canopy.
    pub fn expected_polarity(&self) -> SprayPolarity {
        if self.water_temp_f < self.air_temp_f {
            SprayPolarity::Cooling
        } else {
            SprayPolarity::Warming
        }
    }
}

/// A regular emitter layout (`[row.layout]`), lengths resolved to feet.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Row position of the first emitter, feet.
    pub first_ft: f64,
    /// Distance between emitters, feet.
    pub spacing_ft: f64,
    /// Number of emitters.
    pub count: usize,
    /// Id prefix: emitters are `{prefix}1 .. {prefix}{count}`.
    pub prefix: String,
}

/// One emitter of a row: its id and its row position.
#[derive(Debug, Clone, PartialEq)]
pub struct EmitterSpec {
    /// Emitter id, e.g. `"A7"`.
    pub id: String,
    /// Row position, feet from the row start.
    pub position_ft: f64,
}

/// How the emitters of a row are given.
#[derive(Debug, Clone, PartialEq)]
pub enum Emitters {
    /// `[row.layout]`.
    Layout(Layout),
    /// `[[row.emitters]]`.
    Explicit(Vec<EmitterSpec>),
}

/// One `[[row]]` of a manifest, validated, lengths in feet, paths as written
/// (relative to the manifest's folder; see [`Manifest::resolve`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RowSpec {
    /// Row id, e.g. `"A"`.
    pub id: String,
    /// Emitter type.
    pub emitter: EmitterKind,
    /// Thermal video of a spray with every emitter working.
    pub baseline: PathBuf,
    /// Thermal video of the spray to be checked.
    pub inspection: PathBuf,
    /// Optional thermal video of the row before any spray.
    pub clear: Option<PathBuf>,
    /// Optional visible-light video of the inspection pass.
    pub rgb: Option<PathBuf>,
    /// Camera-to-canopy distance along the optical axis, feet.
    pub standoff_ft: f64,
    /// Row position under the image centre in the inspection video's first frame, feet.
    pub start_ft: f64,
    /// Which way the row position runs as the video plays.
    pub direction: Direction,
    /// The emitters.
    pub emitters: Emitters,
}

impl RowSpec {
    /// Every emitter of the row with its id and position, in increasing `position_ft`.
    pub fn emitter_positions(&self) -> Vec<EmitterSpec> {
        let mut out: Vec<EmitterSpec> = match &self.emitters {
            Emitters::Layout(l) => (0..l.count)
                .map(|i| EmitterSpec {
                    id: format!("{}{}", l.prefix, i + 1),
                    position_ft: l.first_ft + l.spacing_ft * i as f64,
                })
                .collect(),
            Emitters::Explicit(v) => v.clone(),
        };
        out.sort_by(|a, b| a.position_ft.total_cmp(&b.position_ft));
        out
    }
}

/// A validated flight manifest (FORMATS.md section 1).
#[derive(Debug, Clone, PartialEq)]
pub struct Manifest {
    /// `[camera]`.
    pub camera: Camera,
    /// `[weather]`, when given.
    pub weather: Option<Weather>,
    /// The rows, in file order.
    pub rows: Vec<RowSpec>,
}

// The on-disk shape: both unit spellings are optional, and validation picks one.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawManifest {
    camera: Camera,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    weather: Option<Weather>,
    #[serde(rename = "row", default)]
    rows: Vec<RawRow>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRow {
    id: String,
    emitter: EmitterKind,
    baseline: PathBuf,
    inspection: PathBuf,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    clear: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rgb: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    standoff_ft: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    standoff_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    start_ft: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    start_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    direction: Option<Direction>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    layout: Option<RawLayout>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    emitters: Option<Vec<RawEmitter>>,
}

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLayout {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    first_ft: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    first_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spacing_ft: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spacing_m: Option<f64>,
    count: usize,
    prefix: String,
}

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEmitter {
    id: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    position_ft: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    position_m: Option<f64>,
}

fn invalid(message: impl Into<String>) -> Error {
    Error::InvalidManifest {
        message: message.into(),
    }
}

/// Resolves a length given as `<name>_ft` or `<name>_m` (never both) to feet.
fn length_ft(ctx: &str, name: &str, ft: Option<f64>, m: Option<f64>) -> Result<Option<f64>, Error> {
    let v = match (ft, m) {
        (Some(_), Some(_)) => {
            return Err(invalid(format!(
                "{ctx}: both `{name}_ft` and `{name}_m` are given; use one"
            )));
        }
        (Some(f), None) => Some(f),
        (None, Some(m)) => Some(m * FT_PER_M),
        (None, None) => None,
    };
    if let Some(v) = v
        && !v.is_finite()
    {
        return Err(invalid(format!("{ctx}: `{name}` is not a finite number")));
    }
    Ok(v)
}

impl Manifest {
    /// Parses and validates a manifest from TOML text.
    ///
    /// # Errors
    /// [`Error::ManifestSyntax`] for TOML errors and unknown or missing fields (the
    /// message names the field), [`Error::InvalidManifest`] for values that make no
    /// sense (both `_ft` and `_m`, non-positive standoff, duplicate ids, no emitters...).
    pub fn from_toml_str(text: &str) -> Result<Self, Error> {
        let raw: RawManifest = toml::from_str(text).map_err(|e| Error::ManifestSyntax {
            message: e.to_string().trim_end().replace('\n', " "),
        })?;
        Self::validate(raw)
    }

    /// Reads and validates the manifest at `path`.
    ///
    /// # Errors
    /// As [`Manifest::from_toml_str`], wrapped with the path, or an I/O error.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| Error::WithPath {
            path: path.to_path_buf(),
            source: Box::new(e),
        })
    }

    /// The path of a video named in a manifest found at `manifest_path`
    /// (paths in a manifest are relative to its folder).
    pub fn resolve(manifest_path: &Path, video: &Path) -> PathBuf {
        if video.is_absolute() {
            video.to_path_buf()
        } else {
            manifest_path.parent().unwrap_or(Path::new(".")).join(video)
        }
    }

    fn validate(raw: RawManifest) -> Result<Self, Error> {
        let cam = &raw.camera;
        if !(cam.hfov_deg.is_finite() && cam.hfov_deg > 0.0 && cam.hfov_deg < 180.0) {
            return Err(invalid(format!(
                "camera.hfov_deg = {} must be in (0, 180) degrees",
                cam.hfov_deg
            )));
        }
        if let Some(w) = &raw.weather
            && !(w.air_temp_f.is_finite() && w.water_temp_f.is_finite())
        {
            return Err(invalid("weather: temperatures must be finite numbers"));
        }
        if raw.rows.is_empty() {
            return Err(invalid("the manifest has no [[row]]"));
        }
        let mut row_ids = HashSet::new();
        let mut rows = Vec::with_capacity(raw.rows.len());
        for r in raw.rows {
            let ctx = format!("row {:?}", r.id);
            if r.id.trim().is_empty() {
                return Err(invalid("a [[row]] has an empty id"));
            }
            if !row_ids.insert(r.id.clone()) {
                return Err(invalid(format!("{ctx}: duplicate row id")));
            }
            let standoff_ft = length_ft(&ctx, "standoff", r.standoff_ft, r.standoff_m)?
                .ok_or_else(|| {
                    invalid(format!("{ctx}: missing `standoff_ft` (or `standoff_m`)"))
                })?;
            if standoff_ft <= 0.0 {
                return Err(invalid(format!(
                    "{ctx}: standoff must be positive, got {standoff_ft} ft"
                )));
            }
            let start_ft = length_ft(&ctx, "start", r.start_ft, r.start_m)?.unwrap_or(0.0);
            let emitters = match (r.layout, r.emitters) {
                (Some(_), Some(_)) => {
                    return Err(invalid(format!(
                        "{ctx}: give either [row.layout] or [[row.emitters]], not both"
                    )));
                }
                (None, None) => {
                    return Err(invalid(format!(
                        "{ctx}: no emitters: add [row.layout] or [[row.emitters]]"
                    )));
                }
                (Some(l), None) => {
                    let lctx = format!("{ctx} layout");
                    let first_ft =
                        length_ft(&lctx, "first", l.first_ft, l.first_m)?.ok_or_else(|| {
                            invalid(format!("{lctx}: missing `first_ft` (or `first_m`)"))
                        })?;
                    let spacing_ft = length_ft(&lctx, "spacing", l.spacing_ft, l.spacing_m)?
                        .ok_or_else(|| {
                            invalid(format!("{lctx}: missing `spacing_ft` (or `spacing_m`)"))
                        })?;
                    if spacing_ft <= 0.0 {
                        return Err(invalid(format!(
                            "{lctx}: spacing must be positive, got {spacing_ft} ft"
                        )));
                    }
                    if l.count == 0 {
                        return Err(invalid(format!("{lctx}: count must be at least 1")));
                    }
                    Emitters::Layout(Layout {
                        first_ft,
                        spacing_ft,
                        count: l.count,
                        prefix: l.prefix,
                    })
                }
                (None, Some(list)) => {
                    if list.is_empty() {
                        return Err(invalid(format!("{ctx}: [[row.emitters]] is empty")));
                    }
                    let mut ids = HashSet::new();
                    let mut out = Vec::with_capacity(list.len());
                    for e in list {
                        let ectx = format!("{ctx} emitter {:?}", e.id);
                        if !ids.insert(e.id.clone()) {
                            return Err(invalid(format!("{ectx}: duplicate emitter id")));
                        }
                        let position_ft =
                            length_ft(&ectx, "position", e.position_ft, e.position_m)?.ok_or_else(
                                || {
                                    invalid(format!(
                                        "{ectx}: missing `position_ft` (or `position_m`)"
                                    ))
                                },
                            )?;
                        out.push(EmitterSpec {
                            id: e.id,
                            position_ft,
                        });
                    }
                    Emitters::Explicit(out)
                }
            };
            rows.push(RowSpec {
                id: r.id,
                emitter: r.emitter,
                baseline: r.baseline,
                inspection: r.inspection,
                clear: r.clear,
                rgb: r.rgb,
                standoff_ft,
                start_ft,
                direction: r.direction.unwrap_or_default(),
                emitters,
            });
        }
        Ok(Manifest {
            camera: raw.camera,
            weather: raw.weather,
            rows,
        })
    }

    /// Writes the manifest as TOML (lengths in feet).
    ///
    /// # Errors
    /// [`Error::Serialize`] if TOML serialisation fails (it does not for valid manifests).
    pub fn to_toml_string(&self) -> Result<String, Error> {
        let raw = RawManifest {
            camera: self.camera.clone(),
            weather: self.weather,
            rows: self
                .rows
                .iter()
                .map(|r| {
                    let (layout, emitters) = match &r.emitters {
                        Emitters::Layout(l) => (
                            Some(RawLayout {
                                first_ft: Some(l.first_ft),
                                spacing_ft: Some(l.spacing_ft),
                                count: l.count,
                                prefix: l.prefix.clone(),
                                ..Default::default()
                            }),
                            None,
                        ),
                        Emitters::Explicit(v) => (
                            None,
                            Some(
                                v.iter()
                                    .map(|e| RawEmitter {
                                        id: e.id.clone(),
                                        position_ft: Some(e.position_ft),
                                        position_m: None,
                                    })
                                    .collect(),
                            ),
                        ),
                    };
                    RawRow {
                        id: r.id.clone(),
                        emitter: r.emitter,
                        baseline: r.baseline.clone(),
                        inspection: r.inspection.clone(),
                        clear: r.clear.clone(),
                        rgb: r.rgb.clone(),
                        standoff_ft: Some(r.standoff_ft),
                        standoff_m: None,
                        start_ft: Some(r.start_ft),
                        start_m: None,
                        direction: Some(r.direction),
                        layout,
                        emitters,
                    }
                })
                .collect(),
        };
        toml::to_string(&raw).map_err(|e| Error::Serialize {
            message: e.to_string(),
        })
    }
}

// ---------------------------------------------------------------------------
// 2. Fault report
// ---------------------------------------------------------------------------

/// The fault report of one flight (`report.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Report {
    /// `"orchard 0.1.0"`.
    pub tool: String,
    /// The manifest's file name as given.
    pub manifest: String,
    /// The flight's spray polarity, inferred from the videos.
    pub spray_polarity: SprayPolarity,
    /// One entry per manifest row, in manifest order (failed rows included).
    pub rows: Vec<ReportRow>,
}

/// The panoramas of a row and their geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PanoramaRef {
    /// Path of the inspection panorama PNG, relative to the report folder.
    pub inspection: String,
    /// Path of the baseline panorama PNG (registered to the inspection), relative to the report folder.
    pub baseline: String,
    /// Path of the clear-run panorama PNG, when a clear run was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clear: Option<String>,
    /// Path of the difference (effect) image, when written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub difference: Option<String>,
    /// Path of the visible-light panorama PNG (registered to the inspection), when an RGB video was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rgb: Option<String>,
    /// Feet per panorama pixel along the row.
    pub ft_per_px: f64,
    /// Panorama column of row position 0 ft.
    pub x0_px: f64,
}

/// One emitter in a report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmitterReport {
    /// Emitter id from the manifest.
    pub id: String,
    /// Row position from the manifest, feet.
    pub position_ft: f64,
    /// Classified status.
    pub status: Status,
    /// Fault zone; `None` when ok.
    pub zone: Option<Zone>,
    /// How sure the classifier is of `status`, 0..1.
    pub score: f64,
    /// Where the emitter lands on the inspection panorama, `[x, y]` pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub panorama_px: Option<[f64; 2]>,
}

/// One row of a report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportRow {
    /// Row id from the manifest.
    pub id: String,
    /// The row's panoramas; `None` when the row could not be processed.
    pub panorama: Option<PanoramaRef>,
    /// Every emitter of the manifest row, in increasing `position_ft`; empty when the row failed.
    pub emitters: Vec<EmitterReport>,
    /// What went wrong or looks doubtful.
    pub warnings: Vec<String>,
}

// ---------------------------------------------------------------------------
// 3. Dataset ground truth
// ---------------------------------------------------------------------------

/// Ground truth of a rendered flight (`truth.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Truth {
    /// The renderer that wrote it, e.g. `"orchard 0.1.0"`.
    pub tool: String,
    /// Scenario name.
    pub scenario: String,
    /// RNG seed.
    pub seed: u64,
    /// The flight's true spray polarity.
    pub spray_polarity: SprayPolarity,
    /// Per row.
    pub rows: Vec<TruthRow>,
    /// The first row's inspection track, repeated for convenience.
    pub frames: Vec<FrameTruth>,
}

/// Ground truth of one row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthRow {
    /// Row id.
    pub id: String,
    /// Emitter type.
    pub emitter: EmitterKind,
    /// True standoff, feet.
    pub standoff_ft: f64,
    /// Every emitter, in increasing `position_ft`.
    pub emitters: Vec<TruthEmitter>,
    /// The camera track of every run.
    pub runs: Runs,
}

/// One emitter's truth (same shape as [`EmitterReport`]; `score` is ignored).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthEmitter {
    /// Emitter id.
    pub id: String,
    /// Row position, feet.
    pub position_ft: f64,
    /// True status in the inspection run.
    pub status: Status,
    /// True fault zone; `None` when ok.
    pub zone: Option<Zone>,
    /// Ignored in truth files; kept so a report row can be read as truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score: Option<f64>,
    /// Fraction of the nominal flow the emitter delivers in the inspection run
    /// (0 for a plug, 0.3-0.7 for a partial plug, > 1 for a gusher).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flow_fraction: Option<f64>,
}

/// The runs of a row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Runs {
    /// The no-spray run, when rendered.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clear: Option<RunTruth>,
    /// The all-working spray.
    pub baseline: RunTruth,
    /// The spray with the scenario's faults.
    pub inspection: RunTruth,
}

/// The true camera track of one run, one entry per video frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunTruth {
    /// Video file name, relative to the dataset folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub video: Option<String>,
    /// One entry per frame, in order.
    pub frames: Vec<FrameTruth>,
}

/// The true camera pose of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameTruth {
    /// Time since the first frame, seconds.
    pub t: f64,
    /// Row position under the image centre, feet.
    pub row_ft: f64,
    /// Height of the optical axis above the ground, feet.
    pub height_ft: f64,
    /// Camera roll, degrees.
    pub roll_deg: f64,
    /// Camera pitch, degrees.
    pub pitch_deg: f64,
    /// Camera yaw, degrees.
    pub yaw_deg: f64,
}

impl Truth {
    /// Reads `truth.json`.
    ///
    /// # Errors
    /// I/O errors and JSON errors (unknown fields are named).
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| Error::Json {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

impl Report {
    /// Reads `report.json`.
    ///
    /// # Errors
    /// I/O errors and JSON errors (unknown fields are named).
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| Error::Json {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MANIFEST: &str = r#"
[camera]
model = "flir-vue-pro-r-336"
hfov_deg = 45.0
palette = "white-hot"

[weather]
air_temp_f = 78.0
water_temp_f = 66.0

[[row]]
id = "A"
emitter = "hadar-7110"
baseline = "A-baseline.mp4"
inspection = "A-inspection.mp4"
clear = "A-clear.mp4"
standoff_ft = 20.0
start_ft = 0.0
direction = "forward"

  [row.layout]
  first_ft = 3.0
  spacing_ft = 6.0
  count = 13
  prefix = "A"

[[row]]
id = "B"
emitter = "spinner"
baseline = "B-baseline.mp4"
inspection = "B-inspection.mp4"
standoff_m = 6.0
direction = "reverse"

  [[row.emitters]]
  id = "B2"
  position_ft = 4.5
  [[row.emitters]]
  id = "B1"
  position_m = 0.4572
"#;

    #[test]
    fn parses_the_formats_example() -> Result<(), Error> {
        let m = Manifest::from_toml_str(MANIFEST)?;
        assert_eq!(m.rows.len(), 2);
        assert_eq!(m.camera.palette, Palette::WhiteHot);
        assert_eq!(
            m.weather.map(|w| w.expected_polarity()),
            Some(SprayPolarity::Cooling)
        );
        let a = m.rows[0].emitter_positions();
        assert_eq!(a.len(), 13);
        assert_eq!(a[1].id, "A2");
        assert_eq!(a[1].position_ft, 9.0);
        let b = &m.rows[1];
        assert!((b.standoff_ft - 6.0 / 0.3048).abs() < 1e-9);
        assert_eq!(b.direction, Direction::Reverse);
        let be = b.emitter_positions();
        assert_eq!(be[0].id, "B1");
        assert!((be[0].position_ft - 1.5).abs() < 1e-9);
        Ok(())
    }

    #[test]
    fn round_trips_through_toml() -> Result<(), Error> {
        let m = Manifest::from_toml_str(MANIFEST)?;
        let again = Manifest::from_toml_str(&m.to_toml_string()?)?;
        assert_eq!(m, again);
        Ok(())
    }

    #[test]
    fn unknown_field_is_named() {
        let text = MANIFEST.replace("standoff_ft = 20.0", "standof_ft = 20.0");
        let err = Manifest::from_toml_str(&text).expect_err("typo must fail");
        assert!(err.to_string().contains("standof_ft"), "{err}");
    }

    #[test]
    fn both_units_is_an_error() {
        let text = MANIFEST.replace("standoff_ft = 20.0", "standoff_ft = 20.0\nstandoff_m = 6.0");
        let err = Manifest::from_toml_str(&text).expect_err("both units must fail");
        assert!(err.to_string().contains("standoff_ft"), "{err}");
    }

    #[test]
    fn bad_values_are_rejected() {
        for (from, to, needle) in [
            ("hfov_deg = 45.0", "hfov_deg = 0.0", "hfov_deg"),
            ("standoff_ft = 20.0", "standoff_ft = -1.0", "standoff"),
            ("spacing_ft = 6.0", "spacing_ft = 0.0", "spacing"),
            ("count = 13", "count = 0", "count"),
            ("id = \"B\"", "id = \"A\"", "duplicate row id"),
            (
                "palette = \"white-hot\"",
                "palette = \"rainbow\"",
                "rainbow",
            ),
        ] {
            let text = MANIFEST.replacen(from, to, 1);
            let err = Manifest::from_toml_str(&text).expect_err(to);
            assert!(err.to_string().contains(needle), "{to}: {err}");
        }
    }

    #[test]
    fn report_json_matches_the_formats_example() -> Result<(), Box<dyn std::error::Error>> {
        let text = r#"{
  "tool": "orchard 0.1.0", "manifest": "flight.toml", "spray_polarity": "cooling",
  "rows": [{"id": "A",
    "panorama": {"inspection": "A/inspection.png", "baseline": "A/baseline.png", "ft_per_px": 0.031, "x0_px": 168.0},
    "emitters": [
      {"id": "A1", "position_ft": 3.0, "status": "ok", "zone": null, "score": 0.04, "panorama_px": [264.8, 130.0]},
      {"id": "A2", "position_ft": 9.0, "status": "partial_plug", "zone": "upper", "score": 0.91, "panorama_px": [458.4, 96.0]}
    ],
    "warnings": []}]}"#;
        let r: Report = serde_json::from_str(text)?;
        assert_eq!(r.rows[0].emitters[1].status, Status::PartialPlug);
        assert_eq!(r.rows[0].emitters[1].zone, Some(Zone::Upper));
        let back: Report = serde_json::from_str(&serde_json::to_string(&r)?)?;
        assert_eq!(r, back);
        Ok(())
    }
}
