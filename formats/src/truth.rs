//! The dataset ground truth (FORMATS.md section 3): `truth.json`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::Error;
use crate::kinds::{EmitterKind, SprayPolarity, Status, Zone};

/// Ground truth of a rendered flight (`truth.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Truth {
    /// The renderer that wrote it, e.g. `"orchard 0.1.0"`.
    pub tool: String,
    /// Scenario name.
    pub scenario: String,
    /// Scene family the flight was rendered with (absent: the original `orchard` family).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<String>,
    /// RNG seed.
    pub seed: u64,
    /// The flight's true spray polarity.
    pub spray_polarity: SprayPolarity,
    /// Per row.
    pub rows: Vec<TruthRow>,
    /// The first row's inspection track, repeated for convenience.
    pub frames: Vec<FrameTruth>,
    /// Where the flight was placed on the Earth (renders with telemetry).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geo: Option<TruthGeo>,
}

/// Where a rendered flight lies on the WGS-84 ellipsoid, and its telemetry noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthGeo {
    /// The orchard map written beside the videos (`"ORCHARD.toml"`).
    pub orchard: String,
    /// Latitude of row A's 0 ft end, degrees.
    pub origin_lat_deg: f64,
    /// Longitude of row A's 0 ft end, degrees.
    pub origin_lon_deg: f64,
    /// Geodesic azimuth of row A at its 0 ft end, degrees clockwise from north.
    pub row_bearing_deg: f64,
    /// Distance between neighbouring rows, ft.
    pub row_spacing_ft: f64,
    /// Standard deviation of the SRT position noise, metres per horizontal axis.
    pub srt_noise_m: f64,
    /// Capture time of the first inspection frame (ISO 8601, drone local clock).
    pub flown_at: String,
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

/// One emitter's truth (same shape as [`crate::EmitterReport`]; `score` is ignored).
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
    /// True WGS-84 latitude of the emitter, degrees (renders with telemetry).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lat_deg: Option<f64>,
    /// True WGS-84 longitude of the emitter, degrees (renders with telemetry).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lon_deg: Option<f64>,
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
