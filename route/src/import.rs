//! `orchard import`: a flight manifest from folders of recordings and the
//! orchard map (FORMATS.md section 5.2).
//!
//! # Method
//! Every video (`.mp4`, `.mov`, any letter case) of the inspection folder
//! whose telemetry (the `.SRT`/`.srt` with the video's stem) runs along a
//! mapped row becomes one `[[row]]`: the row is the mapped row most of its
//! fixes film ([`georef::assign_row`]), and `start_ft`, `direction` and
//! `standoff_ft` are measured from the GPS alone ([`georef::measure_pass`]:
//! the Theil-Sen direction, the median standoff, a robust quadratic fit of
//! the first seconds for the start; `orchard inspect` refines the start with
//! the image track). The baseline and clear runs are the recordings of the
//! other folders that film the same mapped row. The emitters are the
//! planner's draft layout of the mapped row (three manifolds per section,
//! ids from [`crate::section_emitters`]), the emitter type the block's, the
//! camera the map's. The manifest is built as an [`orchard_formats::Manifest`]
//! and serialised with serde, naming the map (`orchard = ...`) and each
//! row's `map_row`, so any row id round-trips.
//!
//! A recording that cannot be placed (no telemetry, no fix, off every
//! mapped row, no baseline along its row, not moving along the row) is
//! listed with the reason ([`Imported::unplaced`]), and the rest go on.
//! Stills are not imported yet (listed as unplaced).

use std::path::{Path, PathBuf};

use orchard_camera::srt::{SrtOptions, read_srt};
use orchard_formats::manifest::RowGeo;
use orchard_formats::{Camera, EmitterSpec, Emitters, Manifest, RowSpec};

use crate::geo::RowLine;
use crate::georef::{self, Fix, GeorefConfig, PassGeometry};
use crate::{Orchard, OrchardConfig};

/// What `orchard import` reads.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// The orchard map (`ORCHARD.toml`).
    pub orchard: PathBuf,
    /// Folder of inspection recordings.
    pub inspection: PathBuf,
    /// Folder of baseline recordings (default: the inspection folder, where
    /// a recording whose name holds `baseline` is a baseline run).
    pub baseline: Option<PathBuf>,
    /// Folder of clear-run recordings, when flown.
    pub clear: Option<PathBuf>,
    /// Where the manifest will be written (paths in it are relative to its folder).
    pub out: PathBuf,
    /// Settings of the map join.
    pub georef: GeorefConfig,
}

/// A recording that could not be placed, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Unplaced {
    /// The recording.
    pub path: PathBuf,
    /// Why.
    pub reason: String,
}

/// What `orchard import` found.
#[derive(Debug, Clone)]
pub struct Imported {
    /// The manifest (one row per placed inspection recording).
    pub manifest: Manifest,
    /// The recordings that could not be placed.
    pub unplaced: Vec<Unplaced>,
    /// Other problems (telemetry warnings, crossing map rows).
    pub warnings: Vec<String>,
}

/// What can stop an import as a whole.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImportError {
    /// The map cannot be read or is invalid.
    #[error("{0}")]
    Map(String),
    /// A folder cannot be listed.
    #[error("{path}: {source}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// No inspection recording could be placed.
    #[error("no inspection recording runs along a mapped row ({0})")]
    NothingPlaced(String),
    /// Serialising the manifest failed.
    #[error("serialising the manifest: {0}")]
    Serialize(String),
}

/// A placed recording.
#[derive(Debug, Clone)]
struct Placed {
    video: PathBuf,
    srt: PathBuf,
    row: usize,
    geometry: PassGeometry,
}

fn is_video(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("mp4") || e.eq_ignore_ascii_case("mov"))
}

fn is_still(p: &Path) -> bool {
    p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
        ["jpg", "jpeg", "tif", "tiff"]
            .iter()
            .any(|x| e.eq_ignore_ascii_case(x))
    })
}

/// The videos and stills of a folder, sorted by name.
fn list(dir: &Path) -> Result<(Vec<PathBuf>, Vec<PathBuf>), ImportError> {
    let err = |source| ImportError::Folder {
        path: dir.to_path_buf(),
        source,
    };
    let mut videos = Vec::new();
    let mut stills = Vec::new();
    for e in std::fs::read_dir(dir).map_err(err)? {
        let p = e.map_err(err)?.path();
        if is_video(&p) {
            videos.push(p);
        } else if is_still(&p) {
            stills.push(p);
        }
    }
    videos.sort();
    stills.sort();
    Ok((videos, stills))
}

/// The `.SRT`/`.srt` beside `video` with its stem.
fn srt_of(video: &Path) -> Option<PathBuf> {
    ["SRT", "srt"]
        .iter()
        .map(|x| video.with_extension(x))
        .find(|p| p.is_file())
}

/// Places one recording on the map.
fn place(
    video: &Path,
    orchard: &Orchard,
    cfg: &GeorefConfig,
    warnings: &mut Vec<String>,
) -> Result<Placed, String> {
    let srt = srt_of(video)
        .ok_or_else(|| "no telemetry: no .SRT with the video's name beside it".to_string())?;
    let track = read_srt(&srt, &SrtOptions::default()).map_err(|e| e.to_string())?;
    warnings.extend(track.warnings.iter().cloned());
    let fixes = Fix::from_records(&track.records);
    if fixes.len() < cfg.min_fixes {
        return Err(format!(
            "{}: {} of {} records have a position fix (need {})",
            srt.display(),
            fixes.len(),
            track.records.len(),
            cfg.min_fixes
        ));
    }
    let lines: Vec<(&str, &RowLine)> = orchard
        .rows
        .iter()
        .map(|r| (r.id.as_str(), &r.line))
        .collect();
    let c =
        georef::assign_row(&lines, &fixes, cfg).map_err(|e| format!("{}: {e}", srt.display()))?;
    let row = &orchard.rows[c.index];
    let geometry = georef::measure_pass(&row.id, &row.line, &fixes, None, 0.0, cfg)
        .map_err(|e| format!("{}: {e}", srt.display()))?;
    Ok(Placed {
        video: video.to_path_buf(),
        srt,
        row: c.index,
        geometry,
    })
}

/// `p` relative to `base` when it lies inside it, else `p` as given.
fn relative(p: &Path, base: &Path) -> PathBuf {
    let abs = |x: &Path| std::path::absolute(x).unwrap_or_else(|_| x.to_path_buf());
    let (ap, ab) = (abs(p), abs(base));
    ap.strip_prefix(&ab).map_or(ap.clone(), Path::to_path_buf)
}

/// The planner's draft emitter layout of `row`: three manifolds per section,
/// `L/3` apart from `L/6` (as `crate::export::thermal_manifest`).
fn row_emitters(row: &crate::Row) -> Vec<EmitterSpec> {
    let l = row.section_length_ft;
    let len = row.length_ft();
    let mut out = Vec::new();
    for k in 1..=row.sections {
        for (j, id) in crate::section_emitters(&row.id, k).into_iter().enumerate() {
            let pos = f64::from(k - 1) * l + (j as f64 + 0.5) * l / 3.0;
            if pos < len {
                out.push(EmitterSpec {
                    id,
                    position_ft: (pos * 1000.0).round() / 1000.0,
                });
            }
        }
    }
    out
}

/// Builds the manifest (see the module docs).
///
/// # Errors
/// [`ImportError::Map`] when the map cannot be used, [`ImportError::Folder`]
/// when a folder cannot be listed, [`ImportError::NothingPlaced`] when no
/// inspection recording becomes a row.
pub fn import(opts: &ImportOptions) -> Result<Imported, ImportError> {
    let text = std::fs::read_to_string(&opts.orchard)
        .map_err(|e| ImportError::Map(format!("{}: {e}", opts.orchard.display())))?;
    let config = OrchardConfig::from_toml(&text, &opts.orchard.display().to_string())
        .map_err(|e| ImportError::Map(e.to_string()))?;
    let orchard = Orchard::new(config, opts.orchard.parent().unwrap_or(Path::new(".")))
        .map_err(|e| ImportError::Map(format!("{}: {e}", opts.orchard.display())))?;
    let cfg = &opts.georef;
    let mut warnings = Vec::new();
    let lines: Vec<(&str, &RowLine)> = orchard
        .rows
        .iter()
        .map(|r| (r.id.as_str(), &r.line))
        .collect();
    for (a, b) in georef::crossing_rows(&lines) {
        warnings.push(format!(
            "{}: rows {a:?} and {b:?} cross; recordings near them may be placed on the wrong row",
            opts.orchard.display()
        ));
    }
    let mut unplaced = Vec::new();
    let mut place_all = |dir: &Path,
                         keep: &dyn Fn(&Path) -> bool|
     -> Result<Vec<Placed>, ImportError> {
        let (videos, stills) = list(dir)?;
        if !stills.is_empty() && videos.is_empty() {
            unplaced.push(Unplaced {
                path: dir.to_path_buf(),
                reason: format!(
                    "{} stills: importing stills is not supported yet (give videos with their .SRT)",
                    stills.len()
                ),
            });
        }
        let mut out = Vec::new();
        for v in videos.iter().filter(|v| keep(v)) {
            match place(v, &orchard, cfg, &mut warnings) {
                Ok(p) => out.push(p),
                Err(reason) => unplaced.push(Unplaced {
                    path: v.clone(),
                    reason,
                }),
            }
        }
        Ok(out)
    };
    let name_has = |p: &Path, what: &str| {
        p.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.to_lowercase().contains(what))
    };
    let shared_baseline = opts.baseline.is_none();
    let other_run =
        |p: &Path| name_has(p, "baseline") || name_has(p, "clear") || name_has(p, "rgb");
    let inspection = place_all(&opts.inspection, &|p| !(shared_baseline && other_run(p)))?;
    let baseline = match &opts.baseline {
        Some(d) => place_all(d, &|_| true)?,
        None => place_all(&opts.inspection, &|p| name_has(p, "baseline"))?,
    };
    let clear = match &opts.clear {
        Some(d) => place_all(d, &|_| true)?,
        None if shared_baseline => place_all(&opts.inspection, &|p| name_has(p, "clear"))?,
        None => Vec::new(),
    };
    let base_dir = opts.out.parent().unwrap_or(Path::new("."));
    let mut rows: Vec<RowSpec> = Vec::new();
    let mut used_ids: Vec<String> = Vec::new();
    for p in &inspection {
        let mapped = &orchard.rows[p.row];
        let Some(b) = baseline.iter().find(|b| b.row == p.row) else {
            unplaced.push(Unplaced {
                path: p.video.clone(),
                reason: format!(
                    "no baseline recording runs along mapped row {:?}",
                    mapped.id
                ),
            });
            continue;
        };
        let c = clear.iter().find(|c| c.row == p.row);
        let mut id = mapped.id.clone();
        let mut n = 1;
        while used_ids.contains(&id) {
            n += 1;
            id = format!("{}.{n}", mapped.id);
        }
        used_ids.push(id.clone());
        let g = &p.geometry;
        let round = |v: f64| (v * 1000.0).round() / 1000.0;
        rows.push(RowSpec {
            id: id.clone(),
            emitter: mapped.emitter,
            baseline: relative(&b.video, base_dir),
            inspection: relative(&p.video, base_dir),
            clear: c.map(|c| relative(&c.video, base_dir)),
            rgb: None,
            standoff_ft: round(g.standoff_ft),
            start_ft: round(g.start_ft),
            direction: g.direction,
            emitters: Emitters::Explicit(row_emitters(mapped)),
            geo: RowGeo {
                map_row: (id != mapped.id).then(|| mapped.id.clone()),
                inspection_srt: None,
                baseline_srt: None,
                clear_srt: None,
                given: Default::default(),
            },
        });
        let _ = &p.srt;
    }
    if rows.is_empty() {
        let why = if unplaced.is_empty() {
            format!("{} holds no video", opts.inspection.display())
        } else {
            unplaced
                .iter()
                .map(|u| format!("{}: {}", u.path.display(), u.reason))
                .collect::<Vec<_>>()
                .join("; ")
        };
        return Err(ImportError::NothingPlaced(why));
    }
    let cam = &orchard.config.camera;
    let manifest = Manifest {
        camera: Camera {
            model: Some(cam.model.clone()),
            hfov_deg: cam.hfov_deg,
            palette: cam.palette,
        },
        weather: None,
        rows,
        orchard: Some(relative(&opts.orchard, base_dir)),
    };
    Ok(Imported {
        manifest,
        unplaced,
        warnings,
    })
}

impl Imported {
    /// The manifest as TOML, with a header naming what was not placed.
    ///
    /// # Errors
    /// [`ImportError::Serialize`] when serialisation fails.
    pub fn to_toml(&self) -> Result<String, ImportError> {
        let body = self
            .manifest
            .to_toml_string()
            .map_err(|e| ImportError::Serialize(e.to_string()))?;
        let mut head = String::from(
            "# Flight manifest written by `orchard import` (FORMATS.md section 5.2): start_ft,\n\
             # direction and standoff_ft measured from the telemetry; check the emitters.\n",
        );
        for u in &self.unplaced {
            let line = format!("{}: {}", u.path.display(), u.reason).replace(['\n', '\r'], " ");
            head.push_str(&format!("# not placed: {line}\n"));
        }
        Ok(format!("{head}\n{body}"))
    }
}
