//! Scene families: structurally different scene models behind one interface.
//!
//! A family decides what the canopy plane looks like (crowns, ground, sky,
//! trellis) and how the spray behaves (plume shapes, wind, spray effect,
//! nozzle-level faults, gusher jets). The scenario still decides the emitter
//! type, the weather ranges and which units are faulty; the family refines
//! each fault to the nozzles it hits, so the truth stays exact.
//!
//! - `orchard` (the default): the original model of [`crate::scene`], byte
//!   for byte; no family object is attached and truth carries no `family`.
//! - `trellis` ([`trellis`]): a tall-spindle fruiting wall on posts and wires,
//!   bare hot soil, clear-sky gradients, an inverted-triangle Hadar manifold
//!   (one upper, two lower nozzles), nozzle-level faults, emissivity changes.
//! - `drift` ([`drift`]): free-standing round crowns over grass in wind:
//!   plumes of ±50 % size that drift sideways and down over the neighbour's,
//!   spray effects from 0.3x the pixel noise to strong, overcast or sunny.
//!
//! # Method
//! [`crate::scene::Scene::with_family`] builds the original scene (trees,
//! emitters, faults, weather from the scenario's RNG stream), then
//! [`apply`] hands it to the family, which draws its own parameters from its
//! own RNG stream (so the original family's numbers never change), rewrites
//! the per-run conditions and the emitters' truth, and attaches itself. From
//! then on [`crate::scene::Scene::sample`] asks the family for every point.
//! Each family's physical model is written down in `datasets/README.md`.

use std::fmt::Debug;
use std::sync::Arc;

use serde::Serialize;

use crate::Error;
use crate::formats::SprayPolarity;
use crate::render::{COLUMN_PATTERN_F, FIXED_PATTERN_F, NETD_F};
use crate::scenario::Scenario;
use crate::scene::{Run, Sample, Scene};

mod common;
pub mod drift;
mod spray;
pub mod trellis;

pub use spray::{FaultDetail, SprayReport};

/// The names of the scene families, the default first.
pub const NAMES: [&str; 3] = ["orchard", "trellis", "drift"];

/// The default family: the original scene model.
pub const DEFAULT_FAMILY: &str = "orchard";

/// A scene family's model of the canopy plane, attached to a [`Scene`].
pub trait Family: Send + Sync + Debug {
    /// The family's name (one of [`NAMES`]).
    fn name(&self) -> &'static str;

    /// Temperature, material and wetness of the canopy-plane point
    /// `(row_ft, height_ft)` in `run` (the ground truth of the rendered physics).
    fn sample(&self, scene: &Scene, run: Run, row_ft: f64, height_ft: f64) -> Sample;

    /// The true sign of the spray effect (from the physics, not from the
    /// water and air temperatures alone).
    fn spray_polarity(&self) -> SprayPolarity;

    /// What was drawn for this scene: written to `family.json` next to the truth.
    fn report(&self) -> FamilyReport;
}

/// The parameters a family drew for one row (written to `family.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyReport {
    /// Family name.
    pub family: String,
    /// Whether the sun is out.
    pub sunny: bool,
    /// The nominal spray effect (wetted fraction at a nominal nozzle's
    /// centre times the wet-minus-dry leaf temperature) over the pixel noise
    /// [`pixel_noise_f`].
    pub effect_x_noise: f64,
    /// The same effect, degrees F (signed: negative = the spray cools).
    pub effect_f: f64,
    /// The spray model: wind, plume scales, faults per nozzle.
    pub spray: SprayReport,
}

/// The per-pixel noise of the rendered camera, degrees F: temporal (NETD),
/// per-pixel and per-column fixed pattern added in quadrature. Spray effects
/// are stated in units of it ("0.3x the pixel noise").
pub fn pixel_noise_f() -> f64 {
    (NETD_F * NETD_F + FIXED_PATTERN_F * FIXED_PATTERN_F + COLUMN_PATTERN_F * COLUMN_PATTERN_F)
        .sqrt()
}

/// Checks a family name.
///
/// # Errors
/// [`Error::InvalidOption`] naming the known families.
pub fn check_name(name: &str) -> Result<&'static str, Error> {
    NAMES
        .iter()
        .copied()
        .find(|n| *n == name)
        .ok_or_else(|| Error::InvalidOption {
            message: format!(
                "unknown scene family {name:?}; known families: {}",
                NAMES.join(", ")
            ),
        })
}

/// Attaches family `name` to `scene` (built by the original model for its
/// scenario and seed): the family draws its parameters, rewrites the
/// conditions and the emitters' truth, and takes over [`Scene::sample`].
/// `orchard` leaves the scene untouched.
///
/// # Errors
/// [`Error::InvalidOption`] for an unknown family name.
pub fn apply(name: &str, scene: &mut Scene, scenario: &Scenario) -> Result<(), Error> {
    let model: Option<Arc<dyn Family>> = match check_name(name)? {
        "trellis" => Some(Arc::new(trellis::Trellis::build(scene, scenario))),
        "drift" => Some(Arc::new(drift::Drift::build(scene, scenario))),
        _ => None,
    };
    scene.set_family(model);
    Ok(())
}

#[cfg(test)]
mod tests;
