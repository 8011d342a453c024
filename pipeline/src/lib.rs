//! Thermal row video to spray-fault report: frame extraction, stitching,
//! baseline registration, anomaly classification and reports.

pub mod error;
pub use error::Error;

// ---- frame extraction, stitching, registration (issue 3) ----
mod correlate;
pub mod geometry;
pub mod panorama;
pub mod preprocess;
pub mod register;
pub mod stitch;
pub mod synth;
pub mod video;

// ---- classification, reports, inspect/batch/eval (issue 4) ----
pub mod classify;
pub mod eval;
pub mod inspect;
pub mod report;
