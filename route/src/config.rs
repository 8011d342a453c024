//! `ORCHARD.toml`: the orchard description read by the route planner (FORMATS.md section 6).
//!
//! Unknown fields are an error naming the field (`deny_unknown_fields`), so a typo
//! such as `row_spacng_ft` is never silently ignored.

use orchard_formats::{EmitterKind, Palette};
use serde::Deserialize;

use crate::Error;

/// A WGS-84 position in decimal degrees.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct LatLon {
    /// Latitude (deg, north positive).
    pub lat: f64,
    /// Longitude (deg, east positive).
    pub lon: f64,
}

/// The whole `ORCHARD.toml`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrchardConfig {
    /// Takeoff and landing point.
    pub home: LatLon,
    /// Blocks of parallel rows, flown in the order given.
    #[serde(rename = "block")]
    pub blocks: Vec<BlockConfig>,
    /// Flight model; by default the study's drone (DJI Inspire 1 with payload).
    #[serde(default)]
    pub flight: FlightConfig,
    /// Thermal camera; by default the FLIR Vue Pro R (45 x 35 deg).
    #[serde(default)]
    pub camera: CameraConfig,
    /// Aircraft and payload named in the DJI WPML KMZ; by default a DJI M30T.
    #[serde(default)]
    pub dji: DjiConfig,
}

/// Which side of the A->B line the further rows lie on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum RowSide {
    /// Rows 2..N lie to the right of the direction row_start -> row_end (default).
    #[default]
    Right,
    /// Rows 2..N lie to the left.
    Left,
}

/// One `[[block]]`: rows from an AB line, or explicit row lines.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockConfig {
    /// Block name (informative, used in messages).
    pub id: String,
    /// First row, start end (AB-line form).
    pub row_start: Option<LatLon>,
    /// First row, far end (AB-line form).
    pub row_end: Option<LatLon>,
    /// Distance between neighbouring rows (ft) (AB-line form).
    pub row_spacing_ft: Option<f64>,
    /// Number of rows (AB-line form).
    pub rows: Option<usize>,
    /// Side of the AB line where rows 2..N lie. By default, `"right"`.
    #[serde(default)]
    pub row_side: RowSide,
    /// Explicit row lines instead of an AB line: a GeoJSON file (path relative to
    /// ORCHARD.toml) holding one LineString feature per row, in flight order; the
    /// first and last coordinates of each line are the row's two ends and an
    /// optional `id` property names the row.
    pub rows_geojson: Option<String>,
    /// Row naming: a single letter `"A"` gives rows A, B, C, ... (Z, AA, AB, ...);
    /// any other prefix `"N"` gives N1, N2, .... By default, `"A"`.
    #[serde(default = "default_prefix")]
    pub row_prefix: String,
    /// Tree spacing along a row (ft). By default, 3.0 (the study).
    #[serde(default = "default_tree_spacing")]
    pub tree_spacing_ft: f64,
    /// Trees per section between the wooden poles (7-10 in the study). By default, 9.
    #[serde(default = "default_trees_per_section")]
    pub trees_per_section: u32,
    /// Emitter type of the block's rows, written into the draft flight manifest:
    /// `"hadar-7110"` or `"spinner"` (FORMATS.md section 1). By default, `"hadar-7110"`
    /// (the study's solid-set system).
    #[serde(default = "default_emitter")]
    pub emitter: EmitterKind,
}

fn default_emitter() -> EmitterKind {
    EmitterKind::Hadar7110
}

fn default_prefix() -> String {
    "A".to_string()
}
fn default_tree_spacing() -> f64 {
    3.0
}
fn default_trees_per_section() -> u32 {
    9
}

/// `[flight]`: the flight model. Every field has the study's value as default.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightConfig {
    /// Flight altitude above the takeoff point (ft). By default, 30.
    pub altitude_ft: f64,
    /// Ground speed along a row while filming (ft/s). By default, 1.5.
    pub inspect_speed_ft_s: f64,
    /// Ground speed between rows and to/from home (ft/s). By default, 15.
    pub transit_speed_ft_s: f64,
    /// Climb rate after takeoff (ft/s). By default, 6.5 (about 2 m/s).
    pub climb_speed_ft_s: f64,
    /// Descent rate before landing (ft/s). By default, 5 (about 1.5 m/s).
    pub descent_speed_ft_s: f64,
    /// Time to stop, turn and settle the gimbal at the start of every row or section (s). By default, 5.
    pub turn_time_s: f64,
    /// Battery endurance with the payload, in calm air (min). By default, 20 (the study).
    pub battery_min: f64,
    /// Reserve kept in every sortie (min). By default, 3.
    pub reserve_min: f64,
    /// Wind above which the planner refuses to plan (m/s). By default, 10 (the study).
    pub max_wind_mps: f64,
    /// Wind above which the video is no longer steady: the inspection speed is
    /// scaled down by `stable_video_wind_mps / wind` and a warning is issued (m/s). By default, 5.
    pub stable_video_wind_mps: f64,
    /// Fraction of the endurance lost at `max_wind_mps`; the loss grows with the
    /// square of the wind (drag power). By default, 0.3.
    pub wind_endurance_loss: f64,
    /// Wind used when the CLI gives no `--wind-mps` (m/s). By default, 0.
    pub wind_mps: f64,
    /// Lateral offset of the flight line from the row, to the right of the direction
    /// of travel (ft); 0 flies over the row. By default, 0.
    pub offset_ft: f64,
    /// Height of the canopy point the camera aims at (ft). By default, 8.
    pub canopy_ft: f64,
}

impl Default for FlightConfig {
    fn default() -> Self {
        Self {
            altitude_ft: 30.0,
            inspect_speed_ft_s: 1.5,
            transit_speed_ft_s: 15.0,
            climb_speed_ft_s: 6.5,
            descent_speed_ft_s: 5.0,
            turn_time_s: 5.0,
            battery_min: 20.0,
            reserve_min: 3.0,
            max_wind_mps: 10.0,
            stable_video_wind_mps: 5.0,
            wind_endurance_loss: 0.3,
            wind_mps: 0.0,
            offset_ft: 0.0,
            canopy_ft: 8.0,
        }
    }
}

/// `[camera]`: the thermal camera's optics and frame rate (what the planner needs for
/// the footprint and the draft manifest). Not the gimbal simulation's camera
/// (`orchard_gimbal::config::CameraConfig`, a rigid body): see the crate docs.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Camera model written into the draft manifest's `[camera] model`
    /// (informative). By default, `"flir-vue-pro-r-336"`.
    pub model: String,
    /// Palette the camera records with, written into the draft manifest:
    /// `"white-hot"` or `"black-hot"`. By default, `"white-hot"`.
    pub palette: Palette,
    /// Horizontal field of view (deg). By default, 45.
    pub hfov_deg: f64,
    /// Vertical field of view (deg). By default, 35.
    pub vfov_deg: f64,
    /// Video frame rate (frames/s). By default, 30.
    pub fps: f64,
    /// Wanted forward overlap between frames used for stitching (0..1). By default, 0.8.
    pub overlap: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            model: "flir-vue-pro-r-336".to_string(),
            palette: Palette::WhiteHot,
            hfov_deg: 45.0,
            vfov_deg: 35.0,
            fps: 30.0,
            overlap: 0.8,
        }
    }
}

/// `[dji]`: the aircraft and payload declared in the DJI WPML `missionConfig`
/// (`droneInfo`, `payloadInfo`; enumeration values of DJI's WPML common elements).
/// By default a DJI M30T (drone 67, sub-type 1; payload 53) on the main gimbal.
/// An M3T is drone 77, sub-type 1, payload 67; an M300 RTK with H20T is drone 60,
/// sub-type 0, payload 43.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DjiConfig {
    /// `wpml:droneEnumValue`. By default, 67 (M30/M30T).
    pub drone_enum: u32,
    /// `wpml:droneSubEnumValue`. By default, 1 (M30T).
    pub drone_sub_enum: u32,
    /// `wpml:payloadEnumValue`. By default, 53 (M30T camera).
    pub payload_enum: u32,
    /// `wpml:payloadPositionIndex`: 0 = main gimbal (front left on an M300). By default, 0.
    pub payload_position: u32,
}

impl Default for DjiConfig {
    fn default() -> Self {
        Self {
            drone_enum: 67,
            drone_sub_enum: 1,
            payload_enum: 53,
            payload_position: 0,
        }
    }
}

impl OrchardConfig {
    /// Parses `ORCHARD.toml` text; `file` names it in errors.
    ///
    /// # Errors
    /// [`Error::Parse`] on a TOML error or an unknown field (the message names it),
    /// [`Error::InvalidConfig`] on a value out of range.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, Error> {
        let cfg: OrchardConfig = toml::from_str(text).map_err(|e| Error::Parse {
            file: file.to_string(),
            message: e.message().trim().to_string()
                + &e.span()
                    .map(|s| format!(" (at line {})", line_of(text, s.start)))
                    .unwrap_or_default(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks ranges and that every block has exactly one geometry form.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field: &str, reason: &str| {
            Err(Error::InvalidConfig {
                field: field.to_string(),
                reason: reason.to_string(),
            })
        };
        check_latlon("home", &self.home)?;
        if self.blocks.is_empty() {
            return bad("block", "at least one [[block]] is needed");
        }
        for b in &self.blocks {
            let ab = b.row_start.is_some()
                || b.row_end.is_some()
                || b.row_spacing_ft.is_some()
                || b.rows.is_some();
            match (ab, b.rows_geojson.is_some()) {
                (true, true) => {
                    return bad(
                        &format!("block {}", b.id),
                        "give either row_start/row_end/row_spacing_ft/rows or rows_geojson, not both",
                    );
                }
                (false, false) => {
                    return bad(
                        &format!("block {}", b.id),
                        "needs row_start, row_end, row_spacing_ft and rows (or rows_geojson)",
                    );
                }
                (true, false) => {
                    for (name, present) in [
                        ("row_start", b.row_start.is_some()),
                        ("row_end", b.row_end.is_some()),
                        ("row_spacing_ft", b.row_spacing_ft.is_some()),
                        ("rows", b.rows.is_some()),
                    ] {
                        if !present {
                            return bad(&format!("block {}: {name}", b.id), "missing");
                        }
                    }
                    if let Some(p) = &b.row_start {
                        check_latlon(&format!("block {}: row_start", b.id), p)?;
                    }
                    if let Some(p) = &b.row_end {
                        check_latlon(&format!("block {}: row_end", b.id), p)?;
                    }
                    if !b.row_spacing_ft.is_some_and(|s| s.is_finite() && s > 0.0) {
                        return bad(&format!("block {}: row_spacing_ft", b.id), "must be > 0");
                    }
                    if b.rows == Some(0) {
                        return bad(&format!("block {}: rows", b.id), "must be >= 1");
                    }
                    if b.rows.is_some_and(|n| n > MAX_ROWS_PER_BLOCK) {
                        return bad(
                            &format!("block {}: rows", b.id),
                            &format!("must be at most {MAX_ROWS_PER_BLOCK}"),
                        );
                    }
                }
                (false, true) => {}
            }
            if !(b.tree_spacing_ft.is_finite() && b.tree_spacing_ft > 0.0) {
                return bad(&format!("block {}: tree_spacing_ft", b.id), "must be > 0");
            }
            if b.trees_per_section == 0 {
                return bad(
                    &format!("block {}: trees_per_section", b.id),
                    "must be >= 1",
                );
            }
            if b.row_prefix.is_empty() {
                return bad(&format!("block {}: row_prefix", b.id), "must not be empty");
            }
        }
        let f = &self.flight;
        for (name, v) in [
            ("flight.altitude_ft", f.altitude_ft),
            ("flight.inspect_speed_ft_s", f.inspect_speed_ft_s),
            ("flight.transit_speed_ft_s", f.transit_speed_ft_s),
            ("flight.climb_speed_ft_s", f.climb_speed_ft_s),
            ("flight.descent_speed_ft_s", f.descent_speed_ft_s),
            ("flight.battery_min", f.battery_min),
            ("flight.max_wind_mps", f.max_wind_mps),
            ("flight.stable_video_wind_mps", f.stable_video_wind_mps),
            ("camera.hfov_deg", self.camera.hfov_deg),
            ("camera.vfov_deg", self.camera.vfov_deg),
            ("camera.fps", self.camera.fps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, "must be > 0");
            }
        }
        for (name, v) in [
            ("flight.reserve_min", f.reserve_min),
            ("flight.turn_time_s", f.turn_time_s),
            ("flight.wind_mps", f.wind_mps),
            ("flight.canopy_ft", f.canopy_ft),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, "must be >= 0");
            }
        }
        if !f.offset_ft.is_finite() {
            return bad("flight.offset_ft", "must be finite");
        }
        if f.reserve_min >= f.battery_min {
            return bad("flight.reserve_min", "must be less than battery_min");
        }
        if !(0.0..1.0).contains(&f.wind_endurance_loss) {
            return bad("flight.wind_endurance_loss", "must be in [0, 1)");
        }
        if !(0.0..1.0).contains(&self.camera.overlap) {
            return bad("camera.overlap", "must be in [0, 1)");
        }
        if self.camera.model.trim().is_empty() {
            return bad("camera.model", "must not be empty");
        }
        if self.dji.payload_position > 2 {
            return bad("dji.payload_position", "must be 0, 1 or 2");
        }
        if f.canopy_ft >= f.altitude_ft {
            return bad("flight.canopy_ft", "must be below altitude_ft");
        }
        Ok(())
    }
}

/// The most rows one `[[block]]` may have; checked before the rows are built.
pub const MAX_ROWS_PER_BLOCK: usize = 10_000;

fn check_latlon(field: &str, p: &LatLon) -> Result<(), Error> {
    if !(p.lat.is_finite() && p.lat.abs() <= 85.0 && p.lon.is_finite() && p.lon.abs() <= 180.0) {
        return Err(Error::InvalidConfig {
            field: field.to_string(),
            reason: format!("({}, {}) is not a valid lat/lon", p.lat, p.lon),
        });
    }
    Ok(())
}

fn line_of(text: &str, byte: usize) -> usize {
    text.as_bytes()
        .iter()
        .take(byte)
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = include_str!("../data/ORCHARD.toml");

    #[test]
    fn formats_example_parses() -> Result<(), Error> {
        let cfg = OrchardConfig::from_toml(EXAMPLE, "ORCHARD.toml")?;
        assert_eq!(cfg.blocks.len(), 1);
        assert_eq!(cfg.blocks[0].rows, Some(8));
        assert_eq!(cfg.flight.battery_min, 20.0);
        Ok(())
    }

    #[test]
    fn unknown_field_is_named() {
        let text = EXAMPLE.replace("row_spacing_ft", "row_spacng_ft");
        let err = OrchardConfig::from_toml(&text, "ORCHARD.toml")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("row_spacng_ft"), "{err}");
        let text = EXAMPLE.replace("max_wind_mps", "max_wind");
        let err = OrchardConfig::from_toml(&text, "ORCHARD.toml")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("max_wind"), "{err}");
    }

    #[test]
    fn camera_emitter_and_dji_defaults_and_choices() -> Result<(), Error> {
        let cfg = OrchardConfig::from_toml(EXAMPLE, "ORCHARD.toml")?;
        assert_eq!(cfg.camera.model, "flir-vue-pro-r-336");
        assert_eq!(cfg.camera.palette, Palette::WhiteHot);
        assert_eq!(cfg.blocks[0].emitter, EmitterKind::Hadar7110);
        assert_eq!(cfg.dji, DjiConfig::default());
        let text = EXAMPLE.replace(
            "trees_per_section = 9",
            "trees_per_section = 9\nemitter = \"spinner\"",
        ) + "\n[camera]\nmodel = \"dji-m30t\"\npalette = \"black-hot\"\n[dji]\ndrone_enum = 77\n";
        let cfg = OrchardConfig::from_toml(&text, "ORCHARD.toml")?;
        assert_eq!(cfg.blocks[0].emitter, EmitterKind::Spinner);
        assert_eq!(cfg.camera.palette, Palette::BlackHot);
        assert_eq!((cfg.dji.drone_enum, cfg.dji.payload_enum), (77, 53));
        for bad in ["emitter = \"sprinkler\"", "emitter = 3"] {
            let text = EXAMPLE.replace(
                "trees_per_section = 9",
                &format!("trees_per_section = 9\n{bad}"),
            );
            let err = OrchardConfig::from_toml(&text, "ORCHARD.toml")
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(err.contains("line"), "{bad}: {err}");
        }
        Ok(())
    }

    #[test]
    fn bad_values_are_refused() {
        let text = EXAMPLE.replace("reserve_min = 3.0", "reserve_min = 30.0");
        let err = OrchardConfig::from_toml(&text, "ORCHARD.toml")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("reserve_min"), "{err}");
    }
}

/// Random ORCHARD.toml inputs (issue 16, item 5): an error or a valid orchard,
/// never a panic or a hang. About a second with the default case count; run
/// longer with `PROPTEST_CASES=100000 cargo test -p orchard-route fuzz`.
#[cfg(test)]
mod fuzz {
    use super::*;
    use proptest::prelude::*;

    const EXAMPLE: &str = include_str!("../data/ORCHARD.toml");

    fn scalar() -> impl Strategy<Value = String> {
        prop_oneof![
            any::<i64>().prop_map(|x| x.to_string()),
            any::<f64>().prop_map(|x| format!("{x:e}")),
            Just("nan".to_string()),
            Just("inf".to_string()),
            Just("1000000000".to_string()),
            Just("1e-300".to_string()),
            "[a-zA-Z0-9_./ -]{0,12}".prop_map(|s| format!("{s:?}")),
            Just("{ lat = 91.0, lon = 0.0 }".to_string()),
            Just("{ lat = 42.8735, lon = -85.2590 }".to_string()),
        ]
    }

    fn handled(text: &str) -> Result<(), TestCaseError> {
        let t0 = std::time::Instant::now();
        if let Ok(cfg) = OrchardConfig::from_toml(text, "ORCHARD.toml") {
            // No rows_geojson file exists in this folder: an error, not a panic.
            if let Ok(o) = crate::Orchard::new(cfg, std::path::Path::new("/nonexistent")) {
                for r in &o.rows {
                    prop_assert!(
                        r.sections >= 1 && r.sections <= crate::model::MAX_SECTIONS_PER_ROW
                    );
                    prop_assert!(r.line.length_ft() <= crate::model::MAX_ROW_LENGTH_FT);
                }
                // Planning a valid orchard ends too (a plan or an error).
                let _ = crate::plan_coverage(&o, o.config.flight.wind_mps);
            }
        }
        prop_assert!(t0.elapsed().as_secs_f64() < 2.0, "slow: {text}");
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        #[test]
        fn any_text_is_handled(text in "\\PC{0,300}") {
            handled(&text)?;
        }

        #[test]
        fn mutated_orchards_are_handled(line in 0usize..64, value in scalar(), drop in any::<bool>()) {
            let mut lines: Vec<String> = EXAMPLE.lines().map(str::to_string).collect();
            let i = line % lines.len();
            if drop {
                lines.remove(i);
            } else if let Some((k, _)) = lines[i].split_once('=') {
                lines[i] = format!("{k}= {value}");
            }
            handled(&lines.join("\n"))?;
        }
    }
}
