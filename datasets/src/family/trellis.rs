//! Family `trellis`: a tall-spindle fruiting wall on a post-and-wire trellis.
//!
//! # Method (physical model; also in `datasets/README.md`)
//! - Structure, front to back: treated posts every 8-12 trees (half width
//!   0.17 ft, 10.5 ft tall, sunlit +5 F); five steel trellis wires (2.8,
//!   4.4, 6.8, 8.6, 10.2 ft ± 0.15 ft, sagging 0.2 ft between posts, +6 F in
//!   the sun); the irrigation lines and the manifold's nozzle bodies; bare
//!   herbicide-strip soil (0.3-0.6 ft, hot: air + 14 F ± 3 F in the sun,
//!   2 F above overcast) with grass tufts (air - 1 F) up to 0.9 ft; foliage as
//!   discrete leaf clusters (one per 0.7 x 0.6 ft cell, radius 0.25-0.5 ft,
//!   present with a probability that falls from 0.85 low in the wall to 0.45
//!   at the pointed spindle tops), so gaps are large and frequent; trunks
//!   visible from the ground to 2.2-3.0 ft and a thin central leader inside
//!   the wall; behind the gaps the next row (below about 7 ft) and a sky
//!   gradient (sunny: 10 F below the air at 9 ft, 1.8 F colder per foot
//!   above; overcast: 3 F below, 0.3 F per foot).
//! - Leaves: air less 2.0 F (sunny; 0.5 F overcast) transpiration, a
//!   per-cluster sunlit offset (±0.8 F sunny, ±0.2 F overcast) and a cooler
//!   rim of each cluster (self-shading), seen with emissivity 0.95 against
//!   the reflected sky (22 F below the air in the sun, 6 F overcast).
//! - Hadar manifolds are an inverted triangle: one upper nozzle (6.3 ft,
//!   aimed at 8.4 ft) and two lower nozzles (5.0 ft, ±0.3 ft) aimed down and
//!   out to either side (±1.3 ft, 3.2 ft), each wetting its own side; a
//!   Spinner sits at 10.6 ft and wets 5.8 ± 2.8 ft. Plume sizes vary ±25 %
//!   per nozzle, the wind drifts them 0.1-0.5 ft sideways and up to 0.3 ft
//!   down. Half of the zone faults of the lower pair hit one lower nozzle
//!   only. The spray effect is 2-40x the pixel noise (moderate to strong).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::formats::{EmitterKind, SprayPolarity, Zone};
use crate::noise;
use crate::scenario::Scenario;
use crate::scene::{Material, Run, Sample, Scene};

use super::common::{self, TreeStations, smooth01};
use super::spray::{Climate, ClimateParams, NozzleGeom, Spray, SprayParams};
use super::{Family, FamilyReport};

/// Trellis wire heights, feet (before the per-flight jitter).
const WIRE_HEIGHTS_FT: [f64; 5] = [2.8, 4.4, 6.8, 8.6, 10.2];
/// Half thickness of a trellis wire, feet (12.5 gauge, blurred by the optics).
const WIRE_HALF_FT: f64 = 0.03;
/// Half width of a trellis post, feet.
const POST_HALF_WIDTH_FT: f64 = 0.17;
/// Height of a trellis post, feet.
const POST_TOP_FT: f64 = 10.5;
/// Leaf-cluster cell, feet (along the row, up).
const CELL_FT: (f64, f64) = (0.7, 0.6);

#[derive(Debug, Clone, Copy)]
struct Tree {
    x_ft: f64,
    top_ft: f64,
    bottom_ft: f64,
    trunk_half_ft: f64,
}

/// The `trellis` family model of one scene.
#[derive(Debug)]
pub struct Trellis {
    climate: Climate,
    spray: Spray,
    posts_ft: Vec<f64>,
    wires_ft: Vec<f64>,
    trees: Vec<Tree>,
    stations: TreeStations,
    seed: u64,
}

/// The inverted-triangle manifold (Hadar) or the Spinner, as this family mounts them.
fn nozzles(kind: EmitterKind) -> Vec<NozzleGeom> {
    match kind {
        EmitterKind::Hadar7110 => vec![
            NozzleGeom {
                zone: Zone::Upper,
                offset_ft: 0.0,
                height_ft: 6.3,
                aim_dx_ft: 0.0,
                aim_y_ft: 8.4,
                sigma_x_ft: 2.1,
                sigma_y_ft: 1.7,
            },
            NozzleGeom {
                zone: Zone::Lower,
                offset_ft: -0.3,
                height_ft: 5.0,
                aim_dx_ft: -1.3,
                aim_y_ft: 3.2,
                sigma_x_ft: 1.5,
                sigma_y_ft: 1.3,
            },
            NozzleGeom {
                zone: Zone::Lower,
                offset_ft: 0.3,
                height_ft: 5.0,
                aim_dx_ft: 1.3,
                aim_y_ft: 3.2,
                sigma_x_ft: 1.5,
                sigma_y_ft: 1.3,
            },
        ],
        EmitterKind::Spinner => vec![NozzleGeom {
            zone: Zone::Whole,
            offset_ft: 0.0,
            height_ft: 10.6,
            aim_dx_ft: 0.0,
            aim_y_ft: 5.8,
            sigma_x_ft: 1.0,
            sigma_y_ft: 2.8,
        }],
    }
}

impl Trellis {
    /// Draws the family's structure, climate and spray for `scene` and
    /// rewrites its conditions and emitter truth.
    pub(crate) fn build(scene: &mut Scene, scenario: &Scenario) -> Trellis {
        let mut rng = ChaCha8Rng::seed_from_u64(noise::mix64(scene.seed ^ 0x7E11_1500));
        let sunny = scenario.day.sunny;
        let climate = Climate::draw(
            scene,
            sunny,
            &ClimateParams {
                transpiration_f: (2.0, 0.5),
                evaporation_f: (1.2, 0.3),
                sky_depression_f: (22.0, 6.0),
                effect_x_noise: (2.0, 40.0),
            },
            &mut rng,
        );
        let kind = scene.emitter_kind;
        let spray = Spray::build(
            scene,
            nozzles(kind),
            &SprayParams {
                size_spread: 0.25,
                aspect_spread: 0.2,
                wind_dx_ft: (0.1, 0.5),
                wind_down_ft: (0.0, 0.3),
                run_wind_change: 0.1,
                nozzle_level_share: 0.5,
                gusher_spot: (0.4, 1.6),
                mist_opacity: 0.05,
            },
            &mut rng,
        );
        let (x0, x1) = scene.extent_ft();
        let stations = TreeStations::from(x0);
        let spacing = crate::emitters::TREE_SPACING_FT;
        let trees: Vec<Tree> = stations
            .up_to(x1)
            .map(|x| Tree {
                x_ft: x + rng.random_range(-0.3..0.3),
                top_ft: rng.random_range(9.8..11.6),
                bottom_ft: rng.random_range(2.2..3.0),
                trunk_half_ft: rng.random_range(0.11..0.15),
            })
            .collect();
        let mut posts_ft = Vec::new();
        let mut p = x0 + rng.random_range(0.0..6.0);
        while p < x1 {
            posts_ft.push(p);
            p += spacing * f64::from(rng.random_range(8u32..=12)) + rng.random_range(-0.2..0.2);
        }
        let wires_ft = WIRE_HEIGHTS_FT
            .iter()
            .map(|h| h + rng.random_range(-0.15..0.15))
            .collect();
        Trellis {
            climate,
            spray,
            posts_ft,
            wires_ft,
            trees,
            stations,
            seed: noise::mix64(scene.seed ^ 0x7E11_15EE),
        }
    }

    fn trees_near(&self, x: f64) -> impl Iterator<Item = &Tree> {
        self.stations.near(x).filter_map(move |i| self.trees.get(i))
    }

    /// Foliage envelope at `x`: (bottom, top), feet; pointed spindle tops.
    fn envelope(&self, x: f64) -> (f64, f64) {
        let (mut bottom, mut top) = (f64::MAX, f64::MIN);
        for t in self.trees_near(x) {
            let dx = (x - t.x_ft).abs();
            top = top.max(t.top_ft - 1.3 * dx);
            bottom = bottom.min(t.bottom_ft + 0.3 * dx * dx);
        }
        (bottom, top)
    }

    /// The leaf cluster covering a point: (cluster sun offset, rim shading 0..1).
    fn cluster_at(&self, x: f64, y: f64, bottom: f64, top: f64) -> Option<(f64, f64)> {
        let s = self.seed;
        let (cx, cy) = (x / CELL_FT.0, y / CELL_FT.1);
        let (ix, iy) = (cx.floor() as i64, cy.floor() as i64);
        let mut best: Option<(f64, f64)> = None;
        for i in ix - 1..=ix + 1 {
            for j in iy - 1..=iy + 1 {
                let px = (i as f64 + noise::hash01(s ^ 1, i, j)) * CELL_FT.0;
                let py = (j as f64 + noise::hash01(s ^ 2, i, j)) * CELL_FT.1;
                if py < bottom - 0.2 || py > top + 0.2 {
                    continue;
                }
                let rel = ((py - bottom) / (top - bottom).max(1.0)).clamp(0.0, 1.0);
                let present = 0.85 - 0.4 * rel;
                if noise::hash01(s ^ 3, i, j) > present {
                    continue;
                }
                let r = 0.25 + 0.25 * noise::hash01(s ^ 4, i, j);
                let d = ((x - px).powi(2) + (y - py).powi(2)).sqrt()
                    * (1.0 + 0.25 * noise::value(s ^ 5, x, y, 0.12, 0.12));
                if d < r {
                    let sun = 2.0 * noise::hash01(s ^ 6, i, j) - 1.0;
                    let rim = (d / r).powi(2);
                    if best.is_none_or(|b| rim < b.1) {
                        best = Some((sun, rim));
                    }
                }
            }
        }
        best
    }

    /// The spray model (for tests).
    #[cfg(test)]
    pub(crate) fn into_spray(self) -> Spray {
        self.spray
    }

    fn sky_f(&self, run: Run, x: f64, y: f64) -> f64 {
        let c = self.climate.run(run);
        let s = self.seed;
        let above = (y - 9.0).max(0.0);
        let sky = if self.climate.sunny {
            c.air_f - 10.0 - 1.8 * above
        } else {
            c.air_f - 3.0 - 0.3 * above
        } + 0.3 * noise::fbm(s ^ 40, x, y, 6.0, 2);
        let next_row = c.air_f - if self.climate.sunny { 1.5 } else { 0.4 }
            + 0.6 * noise::fbm(s ^ 41, x, y, 1.2, 2);
        let k = smooth01((y - 6.8 - 0.6 * noise::fbm(s ^ 42, x, 0.0, 2.0, 2)) / 1.8);
        next_row + k * (sky - next_row)
    }
}

impl Family for Trellis {
    fn name(&self) -> &'static str {
        "trellis"
    }

    fn sample(&self, scene: &Scene, run: Run, x: f64, y: f64) -> Sample {
        let c = self.climate.run(run);
        let sunny = self.climate.sunny;
        let s = self.seed;
        let sprayed = run != Run::Clear;
        let wet_pull = |t: f64, w: f64| t + w * (c.wet_leaf_f - t);

        // Posts.
        let i = self.posts_ft.partition_point(|&p| p < x);
        for k in [i.wrapping_sub(1), i] {
            if let Some(&p) = self.posts_ft.get(k)
                && (x - p).abs() < POST_HALF_WIDTH_FT
                && (0.0..POST_TOP_FT).contains(&y)
            {
                let side = (x - p) / POST_HALF_WIDTH_FT;
                let t = c.air_f
                    + if sunny { 5.0 + 1.2 * side } else { 0.6 }
                    + 0.3 * noise::value(s ^ 10, x, y, 0.05, 0.6);
                let w = if sprayed {
                    0.3 * self.spray.wetness(run, x, y)
                } else {
                    0.0
                };
                return Sample {
                    temperature_f: wet_pull(t, w),
                    material: Material::Pole,
                    wetness: w,
                };
            }
        }
        // Jets, lines, nozzles.
        let sag = common::sag_ft(&self.posts_ft, x, 0.2);
        if let Some(smp) = common::hardware(scene, &self.spray, &self.climate, run, x, y, sag) {
            return smp;
        }
        // Trellis wires.
        if self
            .wires_ft
            .iter()
            .any(|h| (y - (h - sag)).abs() < WIRE_HALF_FT)
        {
            let t = c.air_f + if sunny { 6.0 } else { 0.5 };
            let w = if sprayed {
                0.4 * self.spray.wetness(run, x, y)
            } else {
                0.0
            };
            return Sample {
                temperature_f: common::through_mist(
                    &self.spray,
                    &self.climate,
                    run,
                    x,
                    y,
                    wet_pull(t, w),
                ),
                material: Material::Line,
                wetness: w,
            };
        }
        // Bare soil and grass tufts.
        let soil_top = 0.45 + 0.15 * noise::fbm(s ^ 20, x, 0.0, 0.8, 2);
        let tuft = (noise::value(s ^ 21, x, 0.0, 0.18, 1.0) - 0.4).max(0.0) * 1.5;
        if y < soil_top.max(tuft) {
            let t = if y < soil_top {
                c.air_f
                    + if sunny { 14.0 } else { 2.0 }
                    + if sunny { 3.0 } else { 0.5 } * noise::fbm(s ^ 22, x, y, 0.4, 3)
                    - if sunny { 3.0 } else { 0.3 } * (y.max(0.0) / 0.6)
            } else {
                c.air_f - 1.0 + 0.3 * noise::value(s ^ 23, x, y, 0.05, 0.2)
            };
            return Sample {
                temperature_f: t,
                material: Material::Ground,
                wetness: 0.0,
            };
        }
        // Leaf clusters.
        let (bottom, top) = self.envelope(x);
        if let Some((sun, rim)) = self.cluster_at(x, y, bottom, top) {
            let (transp_sun, rim_shade) = if sunny { (0.8, 0.5) } else { (0.2, 0.1) };
            let gain = transp_sun * sun;
            let dry = c.dry_leaf_f + gain - rim_shade * (rim - 0.5)
                + 0.12 * noise::value(s ^ 30, x, y, 0.08, 0.08);
            let w = self.spray.wetness(run, x, y);
            let t = self.climate.leaf_f(run, dry, gain, w);
            return Sample {
                temperature_f: common::through_mist(&self.spray, &self.climate, run, x, y, t),
                material: Material::Leaf,
                wetness: w,
            };
        }
        // Trunks below the wall, the leader inside it.
        for t in self.trees_near(x) {
            let (half, reach) = if y < t.bottom_ft + 0.3 {
                (t.trunk_half_ft, true)
            } else {
                (0.05, y < t.top_ft - 1.0)
            };
            if reach && (x - t.x_ft).abs() < half {
                let side = (x - t.x_ft) / half;
                let bark = c.air_f + if sunny { 2.5 + 0.8 * side } else { 0.3 };
                let w = 0.5 * self.spray.wetness(run, x, y);
                return Sample {
                    temperature_f: common::through_mist(
                        &self.spray,
                        &self.climate,
                        run,
                        x,
                        y,
                        wet_pull(bark, w),
                    ),
                    material: Material::Trunk,
                    wetness: w,
                };
            }
        }
        // Through the gaps: the next row, then the sky.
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
