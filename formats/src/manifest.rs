//! The flight manifest (FORMATS.md section 1).
//!
//! Inputs reject unknown fields by name (a typo in a manifest must not be
//! silently ignored). Lengths in a manifest may be given in feet (`_ft`) or in
//! metres (`_m`), never both; [`Manifest`] holds them resolved to feet.
//!
//! # Example
//! ```
//! use orchard_formats::{EmitterKind, Manifest};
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
use crate::kinds::{Direction, EmitterKind, FT_PER_M, Palette, SprayPolarity};

/// The longest row a manifest may describe, feet (about 3 km; orchard rows are
/// a few hundred to about 2 000 ft). Every emitter position and `start_ft` must
/// lie within `±MAX_ROW_LENGTH_FT`.
pub const MAX_ROW_LENGTH_FT: f64 = 10_000.0;
/// The most emitters one row may have (a Spinner every 3 ft over
/// [`MAX_ROW_LENGTH_FT`] is 3 334). Checked before any emitter list is built,
/// so `count = 1000000000` is a one-line error, not a 32 GB allocation.
pub const MAX_EMITTERS_PER_ROW: usize = 5_000;
/// The most rows one manifest may have.
pub const MAX_ROWS: usize = 10_000;
/// The largest camera-to-canopy distance, feet (far above any legal drone altitude).
pub const MAX_STANDOFF_FT: f64 = 1_000.0;
/// Two emitters closer than this along the row are at the same position, feet.
const SAME_POSITION_FT: f64 = 1e-6;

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
    /// The row's map and telemetry (FORMATS.md sections 5.1, 5.2).
    pub geo: RowGeo,
}

/// A row's link to the orchard map and its telemetry files (FORMATS.md 5.1, 5.2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RowGeo {
    /// The row's id in the map (`map_row`; `None`: the manifest row id).
    pub map_row: Option<String>,
    /// Telemetry of the inspection video (`srt` or `inspection_srt`), when named.
    pub inspection_srt: Option<PathBuf>,
    /// Telemetry of the baseline video (`baseline_srt`), when named.
    pub baseline_srt: Option<PathBuf>,
    /// Telemetry of the clear video (`clear_srt`), when named.
    pub clear_srt: Option<PathBuf>,
    /// Which of `standoff_ft`, `start_ft` and `direction` the manifest gave; the
    /// others are to be measured from the map and the telemetry.
    pub given: Given,
}

/// Which of the row's geometry values the manifest gave.
///
/// A value left out of a manifest that names a map is measured
/// (`orchard_pipeline::georef`); until then [`RowSpec`] holds a placeholder
/// (standoff NaN, start 0 ft, forward) that must not be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Given {
    /// `standoff_ft` (or `standoff_m`) was given.
    pub standoff_ft: bool,
    /// `start_ft` (or `start_m`) was given.
    pub start_ft: bool,
    /// `direction` was given.
    pub direction: bool,
}

impl Default for Given {
    /// Everything given (a manifest written by a program).
    fn default() -> Self {
        Given {
            standoff_ft: true,
            start_ft: true,
            direction: true,
        }
    }
}

/// Which run of a row a video is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunKind {
    /// The run before any spray.
    Clear,
    /// The all-working spray.
    Baseline,
    /// The spray to be checked.
    Inspection,
}

impl RunKind {
    /// `"clear"`, `"baseline"` or `"inspection"`.
    pub fn as_str(self) -> &'static str {
        match self {
            RunKind::Clear => "clear",
            RunKind::Baseline => "baseline",
            RunKind::Inspection => "inspection",
        }
    }
}

impl RowSpec {
    /// The row's id in the orchard map (`map_row`, else the row id).
    pub fn map_row_id(&self) -> &str {
        self.geo.map_row.as_deref().unwrap_or(&self.id)
    }

    /// The video of run `run`, as written (`None`: no clear run).
    pub fn video(&self, run: RunKind) -> Option<&Path> {
        match run {
            RunKind::Clear => self.clear.as_deref(),
            RunKind::Baseline => Some(&self.baseline),
            RunKind::Inspection => Some(&self.inspection),
        }
    }

    /// The telemetry file of run `run` of a manifest at `manifest_path`: the one
    /// named (`inspection_srt`/`srt`, `baseline_srt`, `clear_srt`), else a file
    /// beside the video with the video's stem and the extension `.SRT` or
    /// `.srt`, when it exists. `None` when neither is there (a named file that
    /// does not exist is still returned, so reading it names the problem).
    pub fn telemetry_path(&self, manifest_path: &Path, run: RunKind) -> Option<PathBuf> {
        let named = match run {
            RunKind::Clear => self.geo.clear_srt.as_deref(),
            RunKind::Baseline => self.geo.baseline_srt.as_deref(),
            RunKind::Inspection => self.geo.inspection_srt.as_deref(),
        };
        if let Some(n) = named {
            return Some(Manifest::resolve(manifest_path, n));
        }
        let video = Manifest::resolve(manifest_path, self.video(run)?);
        ["SRT", "srt"]
            .iter()
            .map(|ext| video.with_extension(ext))
            .find(|p| p.is_file())
    }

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
    /// The orchard map (`orchard = "ORCHARD.toml"`, FORMATS.md sections 5.2 and
    /// 6), as written (relative to the manifest's folder), when named.
    pub orchard: Option<PathBuf>,
}

// The on-disk shape: both unit spellings are optional, and validation picks one.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawManifest {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    orchard: Option<PathBuf>,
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
    map_row: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    srt: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    inspection_srt: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    baseline_srt: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    clear_srt: Option<PathBuf>,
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

/// Refuses a row position beyond [`MAX_ROW_LENGTH_FT`].
fn within_row(ctx: &str, name: &str, ft: f64) -> Result<(), Error> {
    if ft.abs() > MAX_ROW_LENGTH_FT {
        return Err(invalid(format!(
            "{ctx}: `{name}` = {ft} ft is beyond the {MAX_ROW_LENGTH_FT} ft a row may reach"
        )));
    }
    Ok(())
}

impl Manifest {
    /// Parses and validates a manifest from TOML text.
    ///
    /// # Errors
    /// [`Error::ManifestSyntax`] for TOML errors and unknown or missing fields (the
    /// message names the field), [`Error::InvalidManifest`] for values that make no
    /// sense (both `_ft` and `_m`, non-positive standoff, duplicate ids or emitter
    /// positions, no emitters...) or exceed the limits ([`MAX_EMITTERS_PER_ROW`],
    /// [`MAX_ROW_LENGTH_FT`], [`MAX_ROWS`], [`MAX_STANDOFF_FT`]), checked before
    /// anything is allocated per emitter.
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
        if raw.rows.len() > MAX_ROWS {
            return Err(invalid(format!(
                "{} rows is more than the {MAX_ROWS} a manifest may have",
                raw.rows.len()
            )));
        }
        let mut row_ids = HashSet::new();
        // Lower-cased ids: "A" and "a" would share a folder on a case-insensitive
        // file system (macOS, Windows), so they are refused.
        let mut folded_ids: std::collections::HashMap<String, String> =
            std::collections::HashMap::new();
        let mut rows = Vec::with_capacity(raw.rows.len());
        for r in raw.rows {
            let ctx = format!("row {:?}", r.id);
            if r.id.trim().is_empty() {
                return Err(invalid("a [[row]] has an empty id"));
            }
            if !row_ids.insert(r.id.clone()) {
                return Err(invalid(format!("{ctx}: duplicate row id")));
            }
            if let Some(other) = folded_ids.insert(r.id.to_lowercase(), r.id.clone()) {
                return Err(invalid(format!(
                    "{ctx}: differs from row {other:?} only in letter case (their output \
                     folders would collide on a case-insensitive file system); rename one"
                )));
            }
            let has_map = raw.orchard.is_some();
            let standoff = length_ft(&ctx, "standoff", r.standoff_ft, r.standoff_m)?;
            if standoff.is_none() && !has_map {
                return Err(invalid(format!(
                    "{ctx}: missing `standoff_ft` (or `standoff_m`); it may only be left out \
                     when the manifest names the orchard map (`orchard = \"ORCHARD.toml\"`) \
                     and the row has telemetry, to be measured"
                )));
            }
            if let Some(standoff_ft) = standoff
                && (standoff_ft <= 0.0 || standoff_ft > MAX_STANDOFF_FT)
            {
                return Err(invalid(format!(
                    "{ctx}: standoff must be in (0, {MAX_STANDOFF_FT}] ft, got {standoff_ft} ft"
                )));
            }
            let standoff_ft = standoff.unwrap_or(f64::NAN);
            let start = length_ft(&ctx, "start", r.start_ft, r.start_m)?;
            let start_ft = start.unwrap_or(0.0);
            within_row(&ctx, "start", start_ft)?;
            if r.srt.is_some() && r.inspection_srt.is_some() {
                return Err(invalid(format!(
                    "{ctx}: both `srt` and `inspection_srt` are given; use one"
                )));
            }
            if r.clear_srt.is_some() && r.clear.is_none() {
                return Err(invalid(format!(
                    "{ctx}: `clear_srt` is given but the row has no `clear` video"
                )));
            }
            if let Some(m) = &r.map_row
                && m.trim().is_empty()
            {
                return Err(invalid(format!("{ctx}: `map_row` is empty")));
            }
            let geo = RowGeo {
                map_row: r.map_row,
                inspection_srt: r.srt.or(r.inspection_srt),
                baseline_srt: r.baseline_srt,
                clear_srt: r.clear_srt,
                given: Given {
                    standoff_ft: standoff.is_some(),
                    start_ft: start.is_some(),
                    direction: r.direction.is_some() || !has_map,
                },
            };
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
                    within_row(&lctx, "first", first_ft)?;
                    // The last emitter's position, computed without building the list.
                    let last_ft = first_ft + spacing_ft * (l.count - 1) as f64;
                    if l.count > MAX_EMITTERS_PER_ROW || last_ft.abs() > MAX_ROW_LENGTH_FT {
                        return Err(invalid(format!(
                            "{lctx}: count = {} emitters every {spacing_ft} ft would reach \
                             {last_ft} ft; a row has at most {MAX_EMITTERS_PER_ROW} emitters \
                             within {MAX_ROW_LENGTH_FT} ft",
                            l.count
                        )));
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
                    if list.len() > MAX_EMITTERS_PER_ROW {
                        return Err(invalid(format!(
                            "{ctx}: {} [[row.emitters]] is more than the {MAX_EMITTERS_PER_ROW} \
                             a row may have",
                            list.len()
                        )));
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
                        within_row(&ectx, "position", position_ft)?;
                        out.push(EmitterSpec {
                            id: e.id,
                            position_ft,
                        });
                    }
                    // Two emitters at one position would both be reported for
                    // one place on the canopy: refuse them, naming both.
                    let mut by_position: Vec<&EmitterSpec> = out.iter().collect();
                    by_position.sort_by(|a, b| a.position_ft.total_cmp(&b.position_ft));
                    if let Some(w) = by_position
                        .windows(2)
                        .find(|w| w[1].position_ft - w[0].position_ft < SAME_POSITION_FT)
                    {
                        return Err(invalid(format!(
                            "{ctx}: emitters {:?} and {:?} are both at {} ft (duplicate position)",
                            w[0].id, w[1].id, w[0].position_ft
                        )));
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
                geo,
            });
        }
        Ok(Manifest {
            camera: raw.camera,
            weather: raw.weather,
            rows,
            orchard: raw.orchard,
        })
    }

    /// Writes the manifest as TOML (lengths in feet).
    ///
    /// # Errors
    /// [`Error::Serialize`] if TOML serialisation fails (it does not for valid manifests).
    pub fn to_toml_string(&self) -> Result<String, Error> {
        let raw = RawManifest {
            orchard: self.orchard.clone(),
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
                        map_row: r.geo.map_row.clone(),
                        srt: None,
                        inspection_srt: r.geo.inspection_srt.clone(),
                        baseline_srt: r.geo.baseline_srt.clone(),
                        clear_srt: r.geo.clear_srt.clone(),
                        standoff_ft: r.geo.given.standoff_ft.then_some(r.standoff_ft),
                        standoff_m: None,
                        start_ft: r.geo.given.start_ft.then_some(r.start_ft),
                        start_m: None,
                        direction: r.geo.given.direction.then_some(r.direction),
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

#[cfg(test)]
mod geo_tests {
    use super::*;

    const ROW: &str = "[camera]\nhfov_deg = 45.0\npalette = \"white-hot\"\n\n[[row]]\nid = \"R\\\"é\"\n\
        emitter = \"spinner\"\nbaseline = \"b.mp4\"\ninspection = \"i.mp4\"\n";
    const LAYOUT: &str =
        "[row.layout]\nfirst_ft = 1.5\nspacing_ft = 3.0\ncount = 4\nprefix = \"R\"\n";

    #[test]
    fn left_out_values_need_the_map_and_round_trip() -> Result<(), Error> {
        let err = Manifest::from_toml_str(&format!("{ROW}{LAYOUT}")).expect_err("no standoff");
        assert!(
            err.to_string()
                .contains("row \"R\\\"é\": missing `standoff_ft`"),
            "{err}"
        );
        let text =
            format!("orchard = \"ORCHARD.toml\"\n{ROW}map_row = \"A\"\nsrt = \"i.SRT\"\n{LAYOUT}");
        let m = Manifest::from_toml_str(&text)?;
        let r = &m.rows[0];
        assert_eq!(m.orchard.as_deref(), Some(Path::new("ORCHARD.toml")));
        assert_eq!(r.map_row_id(), "A");
        assert_eq!(r.geo.inspection_srt.as_deref(), Some(Path::new("i.SRT")));
        assert!(!r.geo.given.standoff_ft && !r.geo.given.start_ft && !r.geo.given.direction);
        assert!(r.standoff_ft.is_nan());
        // Written back, the left-out values stay left out.
        let again = Manifest::from_toml_str(&m.to_toml_string()?)?;
        assert_eq!(again.rows[0].geo, r.geo);
        assert_eq!(again.rows[0].id, "R\"é");
        // Both spellings of the inspection telemetry: refused.
        let both = text.replace(
            "srt = \"i.SRT\"\n",
            "srt = \"i.SRT\"\ninspection_srt = \"j.SRT\"\n",
        );
        assert!(Manifest::from_toml_str(&both).is_err());
        // clear_srt without a clear video: refused.
        let clear = text.replace("srt = \"i.SRT\"\n", "clear_srt = \"c.SRT\"\n");
        assert!(Manifest::from_toml_str(&clear).is_err());
        Ok(())
    }

    #[test]
    fn telemetry_beside_the_video_is_found() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let m = Manifest::from_toml_str(&format!("{ROW}standoff_ft = 20.0\n{LAYOUT}"))?;
        let mp = dir.path().join("flight.toml");
        assert_eq!(m.rows[0].telemetry_path(&mp, RunKind::Inspection), None);
        std::fs::write(dir.path().join("i.srt"), "x")?;
        assert_eq!(
            m.rows[0].telemetry_path(&mp, RunKind::Inspection),
            Some(dir.path().join("i.srt"))
        );
        assert_eq!(m.rows[0].telemetry_path(&mp, RunKind::Clear), None);
        Ok(())
    }
}
