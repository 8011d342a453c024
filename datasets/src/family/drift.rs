//! Family `drift`: free-standing round crowns over grass, sprayed in wind.
//!
//! # Method (physical model; also in `datasets/README.md`)
//! - Structure: one round crown per tree (an ellipse centred at 6.0-6.8 ft,
//!   1.7-2.1 ft half width, 3.6-4.4 ft half height, its edge roughened by
//!   ±0.35 ft of noise), so neighbouring crowns overlap a little and show
//!   notches of sky between them; small holes inside the crown (fine
//!   noise above a threshold, about 0.2-0.4 ft across); trunks below the
//!   crowns; no trellis; the irrigation lines hang from stakes every 30 ft.
//!   Ground: grass to 0.5-0.9 ft (transpiring, air - 2 F in the sun,
//!   0.6 F below overcast) with hot bare patches (air + 10 F in the sun).
//!   Background: a distant tree line below about 6.5 ft, then a sky
//!   gradient (sunny: 8 F below the air at the horizon, 2.5 F colder per
//!   foot up, at most 30 F; overcast: a nearly flat sky 4 F below the air).
//! - Leaves: air less 1.5 F (sunny; 0.4 F overcast), a sunlit gradient
//!   across each crown (upper side +0.9 F, lower -0.9 F in the sun; ±0.15 F
//!   overcast), a fine leaf speckle (±0.3 F), emissivity 0.95 against the
//!   reflected sky (20 F below the air in the sun, 5 F overcast).
//! - Spray: the product's Hadar triangle (two upper nozzles aimed 1 ft to
//!   either side and up to 8.4 ft, one lower aimed at 3.2 ft) or a Spinner
//!   (10.6 ft, wetting 5.6 ± 2.9 ft). Plume sizes vary ±50 % and aspects
//!   ±35 % per nozzle; the wind drifts every plume 0.6-2.0 ft sideways and
//!   0.3-1.2 ft down (±15 % between runs), over the neighbour's. Half of
//!   the zone faults of the upper pair hit one upper nozzle only. Sunny or
//!   overcast with equal odds whatever the scenario's day; the spray effect
//!   is drawn log-uniformly from 0.3x to 20x the pixel noise.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::formats::{EmitterKind, SprayPolarity, Zone};
use crate::noise;
use crate::scenario::Scenario;
use crate::scene::{Material, Run, Sample, Scene};

use super::common::{self, TreeStations, smooth01};
use super::spray::{Climate, ClimateParams, NozzleGeom, Spray, SprayParams};
use super::{Family, FamilyReport};

#[derive(Debug, Clone, Copy)]
struct Crown {
    x_ft: f64,
    centre_ft: f64,
    half_width_ft: f64,
    half_height_ft: f64,
    trunk_half_ft: f64,
}

/// The `drift` family model of one scene.
#[derive(Debug)]
pub struct Drift {
    climate: Climate,
    spray: Spray,
    crowns: Vec<Crown>,
    stations: TreeStations,
    stakes_ft: Vec<f64>,
    seed: u64,
}

fn nozzles(kind: EmitterKind) -> Vec<NozzleGeom> {
    let g = crate::emitters::geometry(kind);
    match kind {
        EmitterKind::Hadar7110 => g
            .nozzles
            .iter()
            .map(|n| {
                let upper = n.zone == Zone::Upper;
                NozzleGeom {
                    zone: n.zone,
                    offset_ft: n.offset_ft,
                    height_ft: n.height_ft,
                    aim_dx_ft: if upper { 4.0 * n.offset_ft } else { 0.0 },
                    aim_y_ft: if upper { 8.4 } else { 3.2 },
                    sigma_x_ft: if upper { 1.8 } else { 2.2 },
                    sigma_y_ft: if upper { 1.8 } else { 1.4 },
                }
            })
            .collect(),
        EmitterKind::Spinner => vec![NozzleGeom {
            zone: Zone::Whole,
            offset_ft: 0.0,
            height_ft: 10.6,
            aim_dx_ft: 0.0,
            aim_y_ft: 5.6,
            sigma_x_ft: 1.1,
            sigma_y_ft: 2.9,
        }],
    }
}

impl Drift {
    /// Draws the family's structure, climate and spray for `scene` and
    /// rewrites its conditions and emitter truth.
    pub(crate) fn build(scene: &mut Scene, _scenario: &Scenario) -> Drift {
        let mut rng = ChaCha8Rng::seed_from_u64(noise::mix64(scene.seed ^ 0xD21F_7000));
        let sunny = rng.random_bool(0.5);
        let climate = Climate::draw(
            scene,
            sunny,
            &ClimateParams {
                transpiration_f: (1.5, 0.4),
                evaporation_f: (1.0, 0.3),
                sky_depression_f: (20.0, 5.0),
                effect_x_noise: (0.3, 20.0),
            },
            &mut rng,
        );
        let kind = scene.emitter_kind;
        let spray = Spray::build(
            scene,
            nozzles(kind),
            &SprayParams {
                size_spread: 0.5,
                aspect_spread: 0.35,
                wind_dx_ft: (0.6, 2.0),
                wind_down_ft: (0.3, 1.2),
                run_wind_change: 0.15,
                nozzle_level_share: 0.5,
                gusher_spot: (0.4, 1.6),
                mist_opacity: 0.08,
            },
            &mut rng,
        );
        let (x0, x1) = scene.extent_ft();
        let stations = TreeStations::from(x0);
        let crowns: Vec<Crown> = stations
            .up_to(x1)
            .map(|x| Crown {
                x_ft: x + rng.random_range(-0.2..0.2),
                centre_ft: rng.random_range(6.0..6.8),
                half_width_ft: rng.random_range(1.7..2.1),
                half_height_ft: rng.random_range(3.6..4.4),
                trunk_half_ft: rng.random_range(0.15..0.22),
            })
            .collect();
        let mut stakes_ft = Vec::new();
        let mut p = x0 + rng.random_range(0.0..10.0);
        while p < x1 {
            stakes_ft.push(p);
            p += 30.0;
        }
        Drift {
            climate,
            spray,
            crowns,
            stations,
            stakes_ft,
            seed: noise::mix64(scene.seed ^ 0xD21F_7EE5),
        }
    }

    fn crowns_near(&self, x: f64) -> impl Iterator<Item = &Crown> {
        self.stations
            .near(x)
            .filter_map(move |i| self.crowns.get(i))
    }

    /// The spray model (for tests).
    #[cfg(test)]
    pub(crate) fn into_spray(self) -> Spray {
        self.spray
    }

    fn sky_f(&self, run: Run, x: f64, y: f64) -> f64 {
        let c = self.climate.run(run);
        let s = self.seed;
        let sky = if self.climate.sunny {
            c.air_f - (8.0 + 2.5 * (y - 7.0).max(0.0)).min(30.0)
        } else {
            c.air_f - 4.0 - 0.1 * (y - 7.0).max(0.0)
        } + 0.25 * noise::fbm(s ^ 40, x, y, 5.0, 2);
        let treeline = c.air_f - if self.climate.sunny { 0.8 } else { 0.3 }
            + 0.5 * noise::fbm(s ^ 41, x, y, 0.9, 3);
        let edge = 6.5 + 0.8 * noise::fbm(s ^ 42, x, 0.0, 1.5, 3);
        let k = smooth01((y - edge) / 0.4);
        treeline + k * (sky - treeline)
    }
}

impl Family for Drift {
    fn name(&self) -> &'static str {
        "drift"
    }

    fn sample(&self, scene: &Scene, run: Run, x: f64, y: f64) -> Sample {
        let c = self.climate.run(run);
        let sunny = self.climate.sunny;
        let s = self.seed;
        let sag = common::sag_ft(&self.stakes_ft, x, 0.25);
        if let Some(smp) = common::hardware(scene, &self.spray, &self.climate, run, x, y, sag) {
            return smp;
        }
        // Grass with hot bare patches.
        let grass_top = 0.7 + 0.2 * noise::fbm(s ^ 20, x, 0.0, 0.6, 3);
        if y < grass_top {
            let bare = noise::fbm(s ^ 21, x, y, 1.5, 2) > 0.35;
            let t = if bare {
                c.air_f + if sunny { 10.0 } else { 1.5 } + 1.0 * noise::fbm(s ^ 22, x, y, 0.3, 2)
            } else {
                c.air_f - if sunny { 2.0 } else { 0.6 }
                    + 0.4 * noise::value(s ^ 23, x, y, 0.04, 0.25)
            };
            return Sample {
                temperature_f: t,
                material: Material::Ground,
                wetness: 0.0,
            };
        }
        // Crowns.
        for cr in self.crowns_near(x) {
            let (u, v) = (
                (x - cr.x_ft) / cr.half_width_ft,
                (y - cr.centre_ft) / cr.half_height_ft,
            );
            let r =
                (u * u + v * v).sqrt() + 0.35 / cr.half_width_ft * noise::fbm(s ^ 30, x, y, 0.5, 3);
            if r < 1.0 && noise::fbm(s ^ 31, x, y, 0.35, 2) < 0.42 {
                let (grad, speckle) = if sunny { (0.9, 0.3) } else { (0.15, 0.1) };
                let gain = grad * (0.7 * v - 0.3 * u).clamp(-1.0, 1.0);
                let dry = c.dry_leaf_f + gain + speckle * noise::value(s ^ 32, x, y, 0.08, 0.08)
                    - 0.3 * (r * r - 0.5);
                let w = self.spray.wetness(run, x, y);
                let t = self.climate.leaf_f(run, dry, gain, w);
                return Sample {
                    temperature_f: common::through_mist(&self.spray, &self.climate, run, x, y, t),
                    material: Material::Leaf,
                    wetness: w,
                };
            }
        }
        // Trunks.
        for cr in self.crowns_near(x) {
            let bottom = cr.centre_ft - cr.half_height_ft;
            if y < bottom + 0.8 && (x - cr.x_ft).abs() < cr.trunk_half_ft {
                let side = (x - cr.x_ft) / cr.trunk_half_ft;
                let bark = c.air_f + if sunny { 2.0 + 0.7 * side } else { 0.2 };
                let w = 0.5 * self.spray.wetness(run, x, y);
                let t = bark + w * (c.wet_leaf_f - bark);
                return Sample {
                    temperature_f: common::through_mist(&self.spray, &self.climate, run, x, y, t),
                    material: Material::Trunk,
                    wetness: w,
                };
            }
        }
        let t = self.sky_f(run, x, y);
        Sample {
            temperature_f: common::through_mist(&self.spray, &self.climate, run, x, y, t),
            material: Material::Background,
            wetness: 0.0,
        }
    }

    fn spray_polarity(&self) -> SprayPolarity {
        if self.climate.effect_f < 0.0 {
            SprayPolarity::Cooling
        } else {
            SprayPolarity::Warming
        }
    }

    fn report(&self) -> FamilyReport {
        FamilyReport {
            family: self.name().to_string(),
            sunny: self.climate.sunny,
            effect_x_noise: self.climate.effect_x_noise,
            effect_f: self.climate.effect_f,
            spray: self.spray.report(),
        }
    }
}
