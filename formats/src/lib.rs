//! The interchange formats of `orchard`: the flight manifest, the fault report,
//! the dataset ground truth and the emitter geometry, with serde and validation
//! only (no OpenCV, FFmpeg or renderer). Every other crate reads and writes these
//! files through the types here.
//!
//! - [`Manifest`] (`flight.toml`), [`Report`] (`report.json`), [`Truth`] (`truth.json`);
//! - [`emitters`]: the physical geometry of the emitter types (product knowledge);
//! - [`faults`]: `faults.geojson` and `faults.kml` beside the report;
//! - [`kml_check`]: a structural check of KML against the OGC KML 2.2 schema (for tests);
//! - [`write_atomic`]: the one atomic-write helper.
//!
//! The full format documentation follows (it is `formats/FORMATS.md` in the
//! repository, compatible with the project's reference contract).
//!
#![doc = include_str!("../FORMATS.md")]

mod atomic;
pub mod emitters;
mod error;
pub mod faults;
mod kinds;
pub mod kml_check;
pub mod manifest;
pub mod report;
pub mod truth;

pub use atomic::write_atomic;
pub use error::Error;
pub use kinds::{Direction, EmitterKind, FT_PER_M, Palette, SprayPolarity, Status, Zone};
pub use manifest::{Camera, EmitterSpec, Emitters, Layout, Manifest, RowSpec, Weather};
pub use report::{EmitterReport, GeoPoint, PanoramaRef, Report, ReportRow, Verdict};
pub use truth::{FrameTruth, RunTruth, Runs, Truth, TruthEmitter, TruthRow};

#[cfg(test)]
mod tests;
