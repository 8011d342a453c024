//! The fault report (FORMATS.md section 2): `report.json`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::Error;
use crate::kinds::{SprayPolarity, Status, Zone};
use crate::manifest::Weather;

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
    /// When the inspection was flown (ISO 8601, from the telemetry), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flown_at: Option<String>,
    /// The weather as used (from the manifest), when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weather: Option<Weather>,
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
    /// The units the panoramas' float values carry: `"grey"` (display video),
    /// `"raw_counts"` (radiometric counts) or `"degF"`; absent means `"grey"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<String>,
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
    /// Why the status is what it is, when that needs saying (always given for
    /// `inconclusive`: what evidence is missing).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// WGS-84 latitude of the emitter, degrees, when the row is geo-referenced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lat_deg: Option<f64>,
    /// WGS-84 longitude of the emitter, degrees, when the row is geo-referenced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lon_deg: Option<f64>,
}

/// Whether a row's spray could be judged at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The row was judged emitter by emitter.
    #[default]
    Judged,
    /// The spray cannot be judged on this row (see `verdict_reason`); no fault
    /// calls are made and every emitter is `inconclusive`.
    NotJudgeable,
}

impl Verdict {
    /// Whether this is the default (`judged`), for `skip_serializing_if`.
    pub fn is_judged(&self) -> bool {
        *self == Verdict::Judged
    }
}

/// A WGS-84 position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeoPoint {
    /// Latitude, degrees north.
    pub lat_deg: f64,
    /// Longitude, degrees east.
    pub lon_deg: f64,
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
    /// Whether the row's spray could be judged (default `judged`).
    #[serde(default)]
    pub verdict: Verdict,
    /// Why the row is not judgeable, and what to do about it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verdict_reason: Option<String>,
    /// The row's 0 ft end, when geo-referenced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<GeoPoint>,
    /// The row's far end, when geo-referenced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<GeoPoint>,
}

impl ReportRow {
    /// A row that could not be processed: no panorama, no emitters, the reason
    /// as its one warning (FORMATS.md section 2).
    pub fn failed(id: &str, reason: String) -> Self {
        Self {
            id: id.to_string(),
            panorama: None,
            emitters: Vec::new(),
            warnings: vec![reason],
            verdict: Verdict::Judged,
            verdict_reason: None,
            start: None,
            end: None,
        }
    }
}

impl EmitterReport {
    /// An emitter report with the given call and no reason or position on the map.
    pub fn new(
        id: &str,
        position_ft: f64,
        status: Status,
        zone: Option<Zone>,
        score: f64,
        panorama_px: Option<[f64; 2]>,
    ) -> Self {
        Self {
            id: id.to_string(),
            position_ft,
            status,
            zone,
            score,
            panorama_px,
            reason: None,
            lat_deg: None,
            lon_deg: None,
        }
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
