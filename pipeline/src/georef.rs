//! A flight's rows joined to the orchard map (FORMATS.md section 5.2): each
//! row's `start_ft`, `direction` and `standoff_ft` measured from its
//! inspection telemetry, and every emitter's WGS-84 position in the report.
//!
//! # Method
//! Only a manifest that names the map (`orchard = "ORCHARD.toml"`) is
//! geo-referenced; without one, nothing here changes a row. For each row:
//!
//! 1. **Before stitching** ([`FlightMap::plan`]): the mapped row (`map_row`,
//!    else the row id) and the inspection video's telemetry (named, or the
//!    `.SRT` beside the video) are read, and the pass is measured from the
//!    GPS alone ([`orchard_route::georef::measure_pass`]): the direction the
//!    stitcher needs, the standoff that sets the panorama scale, a first start.
//! 2. **After the inspection is stitched** ([`RowPlan::refine`]): the
//!    stitcher's frame transforms give each frame's image centre along the
//!    panorama (x grows with row position), in feet from the first frame at
//!    the standoff's scale. Fused with the GPS look points (one start
//!    estimate per fix, robustly averaged; the slope of GPS against image as
//!    the scale check) they give `start_ft`. Measured values are used; a
//!    value the manifest gave that differs by more than 3 ft (direction:
//!    at all) is a warning.
//! 3. **In the report** ([`RowPlan::annotate`]): the row's two ends and each
//!    emitter's position on the mapped row's geodesic, and the plan's
//!    warnings. An emitter gets no position when the row was not measured
//!    (no map row, no telemetry, no fix, the telemetry off the row, the image
//!    track against the GPS) or lies beyond the mapped row's ends; the row's
//!    warnings say why. A row whose values were left out and cannot be
//!    measured fails, naming the file and the problem.
//!
//! Telemetry shorter than the video is a warning (the frames past its end
//! are placed by the image track alone); a map whose rows cross is a warning
//! on the rows concerned.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use orchard_camera::srt::{SrtOptions, read_srt};
use orchard_formats::manifest::RunKind;
use orchard_formats::{Direction, GeoPoint, Manifest, ReportRow, RowSpec};
use orchard_route::geo::RowLine;
use orchard_route::georef::{
    Fix, GeorefConfig, ImageTrack, PassGeometry, crossing_rows, measure_pass,
};
use orchard_route::{Orchard, OrchardConfig};

use crate::stitch::StitchResult;

/// Emitters up to this far past a mapped row's ends still get a position, ft.
const EMITTER_END_MARGIN_FT: f64 = 10.0;
/// Telemetry covering less than this share of the video is a warning.
const MIN_TELEMETRY_COVER: f64 = 0.95;

/// The flight's orchard map, when its manifest names one.
#[derive(Debug)]
pub struct FlightMap {
    /// The map, or why it could not be read (`None`: the manifest names none).
    map: Option<Result<Orchard, String>>,
    /// The map's file as resolved.
    path: PathBuf,
    /// Settings of the join.
    cfg: GeorefConfig,
}

/// Reads an orchard map.
fn load_map(path: &Path) -> Result<Orchard, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("the orchard map {} cannot be read: {e}", path.display()))?;
    let cfg = OrchardConfig::from_toml(&text, &path.display().to_string())
        .map_err(|e| format!("the orchard map {}: {e}", path.display()))?;
    Orchard::new(cfg, path.parent().unwrap_or(Path::new(".")))
        .map_err(|e| format!("the orchard map {}: {e}", path.display()))
}

impl FlightMap {
    /// The map of the manifest at `manifest_path` (read once per flight).
    pub fn load(manifest_path: &Path, manifest: &Manifest) -> Self {
        let path = manifest
            .orchard
            .as_ref()
            .map(|p| Manifest::resolve(manifest_path, p))
            .unwrap_or_default();
        FlightMap {
            map: manifest.orchard.as_ref().map(|_| load_map(&path)),
            path,
            cfg: GeorefConfig::default(),
        }
    }

    /// A row's plan: the row with its measured values filled in (see the
    /// module docs, step 1).
    ///
    /// # Errors
    /// The reason, naming the file and the problem, when the row leaves a
    /// value out and it cannot be measured (the row then fails).
    pub fn plan(&self, manifest_path: &Path, row: &RowSpec) -> Result<RowPlan, String> {
        let mut plan = RowPlan {
            row: row.clone(),
            line: None,
            fixes: Vec::new(),
            gps: None,
            warnings: Vec::new(),
            flown_at: None,
            telemetry: None,
            telemetry_end_s: 0.0,
            cfg: self.cfg.clone(),
            refined: OnceLock::new(),
        };
        let Some(map) = &self.map else {
            return Ok(plan);
        };
        let given = row.geo.given;
        let needs = !(given.standoff_ft && given.start_ft && given.direction);
        let missing = || {
            let mut v = Vec::new();
            if !given.standoff_ft {
                v.push("standoff_ft");
            }
            if !given.start_ft {
                v.push("start_ft");
            }
            if !given.direction {
                v.push("direction");
            }
            v.join(", ")
        };
        // A problem: fatal when a value must be measured, else a warning.
        let fail = |plan: &mut RowPlan, why: String| -> Result<(), String> {
            if needs {
                Err(format!(
                    "{why}; {} left out of the manifest cannot be measured",
                    missing()
                ))
            } else {
                plan.warnings.push(format!(
                    "not geo-referenced: {why}; emitters have no lat/lon"
                ));
                Ok(())
            }
        };
        let orchard = match map {
            Ok(o) => o,
            Err(e) => {
                fail(&mut plan, e.clone())?;
                return Ok(plan);
            }
        };
        let map_id = row.map_row_id();
        let Some(mapped) = orchard.rows.iter().find(|r| r.id == map_id) else {
            fail(
                &mut plan,
                format!(
                    "the orchard map {} has no row {map_id:?} (set `map_row`)",
                    self.path.display()
                ),
            )?;
            return Ok(plan);
        };
        let lines: Vec<(&str, &RowLine)> = orchard
            .rows
            .iter()
            .map(|r| (r.id.as_str(), &r.line))
            .collect();
        for (a, b) in crossing_rows(&lines) {
            if a == map_id || b == map_id {
                plan.warnings.push(format!(
                    "the orchard map {} is doubtful: rows {a:?} and {b:?} cross",
                    self.path.display()
                ));
            }
        }
        plan.line = Some(mapped.line);
        let Some(srt) = row.telemetry_path(manifest_path, RunKind::Inspection) else {
            plan.line = None;
            fail(
                &mut plan,
                format!(
                    "no telemetry for the inspection video {} (no .SRT beside it; name one with `srt`)",
                    row.inspection.display()
                ),
            )?;
            return Ok(plan);
        };
        let track = match read_srt(&srt, &SrtOptions::default()) {
            Ok(t) => t,
            Err(e) => {
                plan.line = None;
                fail(&mut plan, format!("telemetry {}: {e}", srt.display()))?;
                return Ok(plan);
            }
        };
        plan.warnings.extend(
            track
                .warnings
                .iter()
                .map(|w| format!("inspection telemetry: {w}")),
        );
        plan.flown_at = track.records.iter().find_map(|r| r.captured_at.clone());
        plan.telemetry_end_s = track.records.last().map_or(0.0, |r| r.t_end_s);
        plan.fixes = Fix::from_records(&track.records);
        let first_s = 0.0;
        match measure_pass(map_id, &mapped.line, &plan.fixes, None, first_s, &self.cfg) {
            Ok(g) => {
                plan.warnings
                    .extend(g.warnings.iter().map(|w| format!("{}: {w}", srt.display())));
                plan.apply(&g);
                plan.gps = Some(g);
            }
            Err(e) => {
                plan.line = None;
                let why = match e {
                    orchard_route::georef::GeorefError::NoFix { fixes, needed, .. } => format!(
                        "telemetry {}: {fixes} of {} records have a position fix (need {needed})",
                        srt.display(),
                        track.records.len()
                    ),
                    e => format!("telemetry {}: {e}", srt.display()),
                };
                fail(&mut plan, why)?;
            }
        }
        plan.telemetry = Some(srt);
        Ok(plan)
    }
}

/// What the refinement after stitching found.
#[derive(Debug, Clone)]
struct Refined {
    /// The fused measurement (`None`: the row keeps the GPS-only values).
    geometry: Option<PassGeometry>,
    /// Whether emitter positions can be trusted.
    trusted: bool,
    warnings: Vec<String>,
}

/// One row's join to the map (see the module docs).
#[derive(Debug)]
pub struct RowPlan {
    /// The row, its measured values filled in where the manifest left them
    /// out (or disagrees with the telemetry).
    pub row: RowSpec,
    line: Option<RowLine>,
    fixes: Vec<Fix>,
    gps: Option<PassGeometry>,
    warnings: Vec<String>,
    /// Capture time of the inspection's first record with one (ISO 8601).
    pub flown_at: Option<String>,
    telemetry: Option<PathBuf>,
    telemetry_end_s: f64,
    cfg: GeorefConfig,
    refined: OnceLock<Refined>,
}

fn direction_name(d: Direction) -> &'static str {
    match d {
        Direction::Forward => "forward",
        Direction::Reverse => "reverse",
    }
}

impl RowPlan {
    /// Whether the row is joined to the map.
    pub fn is_georeferenced(&self) -> bool {
        self.line.is_some()
    }

    /// Puts the measured direction and standoff into the row (and the start,
    /// when the manifest left it out), with a warning for each given value
    /// that disagrees (the start is compared after the refinement).
    fn apply(&mut self, g: &PassGeometry) {
        let given = self.row.geo.given;
        let tol = self.cfg.disagree_ft;
        if given.direction && self.row.direction != g.direction {
            self.warnings.push(format!(
                "direction is given as {} but the telemetry shows {}; using {}",
                direction_name(self.row.direction),
                direction_name(g.direction),
                direction_name(g.direction)
            ));
        }
        self.row.direction = g.direction;
        if given.standoff_ft && (self.row.standoff_ft - g.standoff_ft).abs() > tol {
            self.warnings.push(format!(
                "standoff_ft is given as {:.1} ft but the telemetry measures {:.1} ft (more than {tol} ft apart); using {:.1} ft",
                self.row.standoff_ft, g.standoff_ft, g.standoff_ft
            ));
        }
        self.row.standoff_ft = g.standoff_ft;
        if !given.start_ft {
            self.row.start_ft = g.start_ft;
        }
    }

    /// The standoff and start to use for the stitched inspection `insp`
    /// (module docs, step 2); the row's own values when not geo-referenced.
    pub fn refine(&self, insp: &StitchResult, hfov_deg: f64) -> (f64, f64) {
        let r = self.refined.get_or_init(|| self.fuse(insp, hfov_deg));
        match &r.geometry {
            Some(g) => (g.standoff_ft, g.start_ft),
            None => (self.row.standoff_ft, self.row.start_ft),
        }
    }

    fn fuse(&self, insp: &StitchResult, hfov_deg: f64) -> Refined {
        let mut warnings = Vec::new();
        let (Some(line), Some(gps)) = (&self.line, &self.gps) else {
            return Refined {
                geometry: None,
                trusted: false,
                warnings,
            };
        };
        let name = self
            .telemetry
            .as_ref()
            .map_or(String::new(), |p| p.display().to_string());
        let video_s = insp.frames.len() as f64 / insp.fps.max(1e-9);
        if self.telemetry_end_s < MIN_TELEMETRY_COVER * video_s {
            warnings.push(format!(
                "{name} covers {:.1} s of the {:.1} s inspection video; the frames after it are placed by the image track alone",
                self.telemetry_end_s, video_s
            ));
        }
        let Ok(ft_per_px) = crate::geometry::ft_per_px(self.row.standoff_ft, hfov_deg, insp.width)
        else {
            warnings.push("no panorama scale from the measured standoff".into());
            return Refined {
                geometry: None,
                trusted: false,
                warnings,
            };
        };
        let x0 = insp.first_centre_x_px();
        let mut track = ImageTrack::default();
        for (i, f) in insp.frames.iter().enumerate() {
            track.t_s.push(f.t_s);
            track.offset_ft.push(
                insp.frame_centre(i)
                    .map_or(f64::NAN, |c| (c[0] - x0) * ft_per_px),
            );
        }
        let first_s = insp.frames.first().map_or(0.0, |f| f.t_s);
        let id = self.row.map_row_id();
        match measure_pass(id, line, &self.fixes, Some(&track), first_s, &self.cfg) {
            Ok(g) => {
                warnings.extend(
                    g.warnings
                        .iter()
                        .filter(|w| !gps.warnings.contains(w))
                        .map(|w| format!("{name}: {w}")),
                );
                Refined {
                    geometry: Some(g),
                    trusted: true,
                    warnings,
                }
            }
            Err(e) => {
                warnings.push(format!(
                    "not geo-referenced: {name}: {e}; emitters have no lat/lon"
                ));
                Refined {
                    geometry: None,
                    trusted: false,
                    warnings,
                }
            }
        }
    }

    /// What was measured, for `<row>/georef.json`: the map row, the
    /// telemetry file, the GPS-only and the fused measurements (`None`
    /// without a map join).
    pub fn summary_json(&self) -> Option<serde_json::Value> {
        let line = self.line.as_ref()?;
        let pass = |g: &PassGeometry| {
            serde_json::json!({
                "direction": direction_name(g.direction),
                "start_ft": g.start_ft,
                "standoff_ft": g.standoff_ft,
                "speed_ft_s": g.speed_ft_s,
                "scale": g.scale,
                "gps_sigma_ft": g.gps_sigma_ft,
                "fixes_used": g.fixes_used,
            })
        };
        let fused = self.refined.get();
        Some(serde_json::json!({
            "map_row": self.row.map_row_id(),
            "row_length_ft": line.length_ft(),
            "telemetry": self.telemetry.as_ref().map(|p| p.display().to_string()),
            "gps_only": self.gps.as_ref().map(pass),
            "fused": fused.and_then(|r| r.geometry.as_ref()).map(pass),
            "trusted": fused.is_some_and(|r| r.trusted),
        }))
    }

    /// Fills the report row's ends, emitter positions and warnings (module
    /// docs, step 3).
    pub fn annotate(&self, row: &mut ReportRow) {
        let mut warnings = self.warnings.clone();
        let refined = self.refined.get();
        if let Some(r) = refined {
            warnings.extend(r.warnings.iter().cloned());
        }
        if let (
            Some(line),
            Some(Refined {
                geometry: Some(g),
                trusted: true,
                ..
            }),
        ) = (&self.line, refined)
        {
            let given = self.row.geo.given;
            let tol = self.cfg.disagree_ft;
            if given.start_ft && (self.row.start_ft - g.start_ft).abs() > tol {
                warnings.push(format!(
                    "start_ft is given as {:.1} ft but the telemetry measures {:.1} ft (more than {tol} ft apart); using {:.1} ft",
                    self.row.start_ft, g.start_ft, g.start_ft
                ));
            }
            let pt = |ft: f64| {
                let p = line.point_at(ft, 0.0);
                GeoPoint {
                    lat_deg: p.lat,
                    lon_deg: p.lon,
                }
            };
            if !row.emitters.is_empty() || row.panorama.is_some() {
                row.start = Some(pt(0.0));
                row.end = Some(pt(line.length_ft()));
            }
            let len = line.length_ft();
            let mut outside = Vec::new();
            for e in &mut row.emitters {
                if e.position_ft < -EMITTER_END_MARGIN_FT
                    || e.position_ft > len + EMITTER_END_MARGIN_FT
                {
                    outside.push(e.id.clone());
                    continue;
                }
                let p = pt(e.position_ft);
                e.lat_deg = Some(p.lat_deg);
                e.lon_deg = Some(p.lon_deg);
            }
            if !outside.is_empty() {
                warnings.push(format!(
                    "emitters {} lie beyond the ends of mapped row {:?} ({len:.1} ft): no lat/lon",
                    outside.join(", "),
                    self.row.map_row_id()
                ));
            }
        }
        row.warnings.extend(warnings);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest(extra_top: &str, row_extra: &str) -> Manifest {
        let text = format!(
            "{extra_top}\n[camera]\nhfov_deg = 45.0\npalette = \"white-hot\"\n\n[[row]]\nid = \"A\"\n\
             emitter = \"spinner\"\nbaseline = \"A-baseline.mp4\"\ninspection = \"A-inspection.mp4\"\n{row_extra}\n\
             [row.layout]\nfirst_ft = 3.0\nspacing_ft = 3.0\ncount = 5\nprefix = \"A\"\n"
        );
        Manifest::from_toml_str(&text).expect("manifest")
    }

    #[test]
    fn without_a_map_the_row_is_unchanged() -> Result<(), String> {
        let m = manifest("", "standoff_ft = 20.0");
        let map = FlightMap::load(Path::new("/nonexistent/flight.toml"), &m);
        let plan = map.plan(Path::new("/nonexistent/flight.toml"), &m.rows[0])?;
        assert_eq!(plan.row, m.rows[0]);
        assert!(!plan.is_georeferenced());
        Ok(())
    }

    #[test]
    fn left_out_values_without_telemetry_fail_the_row_naming_it() -> Result<(), String> {
        let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
        std::fs::write(
            dir.path().join("ORCHARD.toml"),
            "[home]\nlat = 42.873\nlon = -85.258\n[[block]]\nid = \"n\"\n\
             row_start = { lat = 42.8735, lon = -85.2590 }\nrow_end = { lat = 42.8735, lon = -85.2578 }\n\
             row_spacing_ft = 12.0\nrows = 2\n",
        )
        .map_err(|e| e.to_string())?;
        let mp = dir.path().join("flight.toml");
        let m = manifest("orchard = \"ORCHARD.toml\"", "");
        let map = FlightMap::load(&mp, &m);
        let err = map.plan(&mp, &m.rows[0]).expect_err("no telemetry");
        assert!(
            err.contains("A-inspection.mp4") && err.contains("standoff_ft"),
            "{err}"
        );
        // With the values given, the same row goes on without lat/lon.
        let m = manifest(
            "orchard = \"ORCHARD.toml\"",
            "standoff_ft = 20.0\nstart_ft = 0.0\ndirection = \"forward\"",
        );
        let plan = map.plan(&mp, &m.rows[0])?;
        assert!(!plan.is_georeferenced());
        assert!(
            plan.warnings[0].contains("not geo-referenced"),
            "{:?}",
            plan.warnings
        );
        // A fix-less SRT beside the video: named in the reason.
        std::fs::write(
            dir.path().join("A-inspection.SRT"),
            "1\n00:00:00,000 --> 00:00:00,033\n[latitude: N/A] [longitude: N/A] [rel_alt: 1.0 abs_alt: 2.0]\n",
        )
        .map_err(|e| e.to_string())?;
        let m = manifest("orchard = \"ORCHARD.toml\"", "");
        let err = map.plan(&mp, &m.rows[0]).expect_err("no fix");
        assert!(
            err.contains("A-inspection.SRT") && err.contains("position fix"),
            "{err}"
        );
        // A row the map does not have.
        let m = manifest("orchard = \"ORCHARD.toml\"", "map_row = \"Zed\"");
        let err = map.plan(&mp, &m.rows[0]).expect_err("no such row");
        assert!(err.contains("\"Zed\""), "{err}");
        Ok(())
    }
}
