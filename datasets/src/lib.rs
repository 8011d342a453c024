//! Seeded synthetic drone thermal flights over apple rows, each with its ground
//! truth, and the interchange formats (`../shared/reference/FORMATS.md`).
//!
//! # Brief overview
//! - [`scenario::Scenario`]: the built-in scenarios (the study's two experiments and variations).
//! - [`scene::Scene`]: a seeded row (trees, poles, lines, emitters, faults, weather) and
//!   [`scene::Scene::temperature_f`], the true temperature of any canopy-plane point in any run.
//! - [`emitters`]: the physical geometry of the emitter types (product knowledge).
//! - [`formats`]: the manifest, report and truth files.
//! - [`telemetry`]: the rendered flight's `.SRT` files, `ORCHARD.toml` and emitter lat/lon.

pub mod camera;
pub mod error;
pub mod eval;
pub mod family;
pub use error::Error;
/// The interchange formats (re-exported from `orchard-formats`).
pub use orchard_formats as formats;
/// The emitter geometry (re-exported from `orchard-formats`).
pub use orchard_formats::emitters;
mod noise;
pub mod render;
pub mod scenario;
pub mod scene;
pub mod synth;
pub mod telemetry;
pub mod video;

pub use render::{RenderConfig, RenderSummary, Strength, render_flight};
pub use scenario::Scenario;
pub use scene::{Run, Scene};
