//! Thermal row video to spray-fault report: frame extraction, stitching,
//! baseline registration, anomaly classification and reports.

pub mod error;
pub use error::Error;
