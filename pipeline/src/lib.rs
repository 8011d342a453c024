//! Thermal row video to spray-fault report: frame extraction, stitching,
//! baseline registration, anomaly classification and reports.

pub mod error;
pub use error::Error;

// ---- frame extraction, stitching, registration ----
mod correlate;
pub mod geometry;
pub mod panorama;
pub mod preprocess;
pub mod register;
pub mod stitch;
pub mod video;
// ---- per-frame canopy band for tree tracking (orchard gimbal track) ----
pub mod canopy_track;

// ---- classification, reports, inspect ----
pub mod classify;
pub mod georef;
pub mod inspect;
pub mod outdir;
pub mod report;

// ---- many flights: shards, resume, merge ----
pub mod batch;
