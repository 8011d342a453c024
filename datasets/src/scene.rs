//! The seeded scene: one apple row seen from the side, as a temperature field
//! on the canopy plane.
//!
//! The canopy plane is the vertical plane through the tree trunks. A point on
//! it is `(row_ft, height_ft)`: feet along the row from the row start, feet
//! above the ground. Everything the camera sees (leaves, gaps onto the rows and
//! sky behind, trunks, trellis poles, the irrigation lines, the ground strip
//! below) is painted onto that plane, so every video frame is a homography of
//! it (see [`crate::camera`]).
//!
//! [`Scene::temperature_f`] is the ground truth: the temperature of any plane
//! point in any run, evaluated directly (the renderer samples a raster of the
//! same function).
//!
//! # Physics (thesis section 5.3.1)
//! - Dry canopy: air temperature minus transpiration (leaves are slightly
//!   cooler than the air), plus sun/shade variation (a slow field and a
//!   warmer sunlit top on a sunny day) and leaf-cluster variation.
//! - Spray: each nozzle wets its band of the canopy (see [`crate::emitters`])
//!   with a flat-topped along-row profile; the wetted fraction `W` pulls the
//!   leaf temperature toward the wet-leaf temperature (the water temperature,
//!   less a little evaporative cooling): `T = T_dry + W (T_wet - T_dry)`.
//!   Wetting of overlapping nozzles combines as `1 - prod(1 - c_i)`. Mist
//!   (Hadar 7110) wets smoothly and leaves a faint plume in the air; droplets
//!   (Spinner) wet in speckles.
//! - Faults scale a nozzle's flow: a plug delivers nothing, a partial plug
//!   30-70 %; a gusher (broken nozzle) loses its spray pattern and shoots a
//!   narrow jet at water temperature that soaks a spot where it lands, while
//!   the other nozzles of its manifold lose some pressure.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Error;
use crate::emitters::{self, Band, Geometry, SprayForm};
use crate::family::{self, Family, FamilyReport};
use crate::formats::{EmitterKind, SprayPolarity, Status, Zone};
use crate::noise;
use crate::scenario::{FaultSpec, Scenario};

/// One pass of the drone along the row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Run {
    /// Before any spray.
    Clear,
    /// A spray with every emitter working.
    Baseline,
    /// The spray with the scenario's faults.
    Inspection,
}

impl Run {
    /// Every run, in flight order.
    pub const ALL: [Run; 3] = [Run::Clear, Run::Baseline, Run::Inspection];

    /// The name used in file names and truth (`"clear"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Run::Clear => "clear",
            Run::Baseline => "baseline",
            Run::Inspection => "inspection",
        }
    }

    fn index(self) -> usize {
        match self {
            Run::Clear => 0,
            Run::Baseline => 1,
            Run::Inspection => 2,
        }
    }
}

/// What a point of the canopy plane shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Material {
    /// Foliage of the row.
    Leaf,
    /// A tree trunk.
    Trunk,
    /// A wooden trellis pole.
    Pole,
    /// An irrigation line (water or air line).
    Line,
    /// Emitter hardware on the line.
    Emitter,
    /// A gusher's jet of water in the air.
    Jet,
    /// Ground and grass below the canopy.
    Ground,
    /// Seen through a gap or above the row: the rows behind, then the sky.
    Background,
}

/// The air and water temperatures of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditions {
    /// Air temperature, degrees F.
    pub air_temp_f: f64,
    /// Spray water temperature, degrees F.
    pub water_temp_f: f64,
}

/// One emitter unit (Hadar manifold or Spinner) of the scene and its truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneEmitter {
    /// Id, e.g. `"A7"`.
    pub id: String,
    /// Row position, feet.
    pub position_ft: f64,
    /// Status in the inspection run.
    pub status: Status,
    /// Fault zone in the inspection run; `None` when ok.
    pub zone: Option<Zone>,
    /// Flow fraction of the faulty nozzle(s) in the inspection run (1 when ok).
    pub flow_fraction: f64,
    /// The gusher's jet, when the unit is a gusher.
    pub jet: Option<Jet>,
}

/// A gusher's jet: a straight segment from the broken nozzle to where it hits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet {
    /// Broken nozzle, `(row_ft, height_ft)`.
    pub from: (f64, f64),
    /// Where the jet lands on the canopy, `(row_ft, height_ft)`.
    pub to: (f64, f64),
    /// Radius (standard deviation) of the soaked spot, feet.
    pub spot_radius_ft: f64,
}

/// A value with its material, as [`Scene::sample`] returns it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Temperature, degrees F.
    pub temperature_f: f64,
    /// What is seen there.
    pub material: Material,
    /// How wet the point is, 0..1 (0 in the clear run).
    pub wetness: f64,
}

#[derive(Debug, Clone, Copy)]
struct Tree {
    x_ft: f64,
    top_ft: f64,
    bottom_ft: f64,
    lean: f64,
    trunk_half_width_ft: f64,
}

/// How far the scene extends beyond the row section on each side, feet.
pub const MARGIN_FT: f64 = 30.0;
/// Height of the trellis poles, feet.
pub const POLE_TOP_FT: f64 = 12.2;
/// Half width of a trellis pole, feet (a ~5 in post).
pub const POLE_HALF_WIDTH_FT: f64 = 0.21;
/// Half thickness of an irrigation line, feet.
pub const LINE_HALF_FT: f64 = 0.045;
/// Fraction of the nominal flow the healthy nozzles of a gusher's manifold keep.
pub const GUSHER_MANIFOLD_FLOW: f64 = 0.75;

// Wetting strengths: the wetted fraction a nominal nozzle reaches at its centre.
const MIST_WETTING: f64 = 0.62;
const DROPLET_WETTING: f64 = 0.72;
// Leaf-cluster density above which a point shows foliage (lower: fewer gaps).
const LEAF_THRESHOLD: f64 = 0.33;
// Soft edge of a nozzle's band, feet.
const BAND_EDGE_FT: f64 = 0.45;

/// A seeded scene for a scenario: row structure, emitters, faults and weather.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Scenario name.
    pub scenario: String,
    /// RNG seed.
    pub seed: u64,
    /// Row section length, feet (emitters lie in `0..length_ft`).
    pub length_ft: f64,
    /// Emitter type.
    pub emitter_kind: EmitterKind,
    /// The emitter geometry.
    pub geometry: Geometry,
    /// Emitter units with their truth, in increasing position.
    pub emitters: Vec<SceneEmitter>,
    /// Row positions of the trellis poles, feet, increasing.
    pub poles_ft: Vec<f64>,
    /// Per run (clear, baseline, inspection).
    pub conditions: [Conditions; 3],
    sunny: bool,
    trees: Vec<Tree>,
    first_tree_index: i64,
    faults: Vec<FaultSpec>,
    tex_seed: u64,
    /// The scene family's model; `None`: the original (`orchard`) model below.
    family: Option<Arc<dyn Family>>,
}

fn smoothstep01(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn band_weight(b: Band, y: f64) -> f64 {
    smoothstep01((y - b.low_ft) / BAND_EDGE_FT + 0.5)
        * smoothstep01((b.high_ft - y) / BAND_EDGE_FT + 0.5)
}

fn dist_to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (qx, qy) = (a.0 + t * dx, a.1 + t * dy);
    (((p.0 - qx).powi(2) + (p.1 - qy).powi(2)).sqrt(), t)
}

impl Scene {
    /// Builds the scene of `scenario` for `seed` over a row section of `length_ft`.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] when `length_ft` is not a finite number long
    /// enough for one emitter unit.
    pub fn new(scenario: &Scenario, seed: u64, length_ft: f64) -> Result<Scene, Error> {
        let geometry = emitters::geometry(scenario.emitter);
        if !(length_ft.is_finite() && length_ft > 0.0) {
            return Err(Error::InvalidOption {
                message: format!("--length-ft must be a positive number of feet, got {length_ft}"),
            });
        }
        // Before the emitter list is built: 1e9 ft would allocate gigabytes first.
        if length_ft > 5000.0 {
            return Err(Error::InvalidOption {
                message: format!(
                    "--length-ft {length_ft} is longer than the 5000 ft this renderer supports"
                ),
            });
        }
        let positions = geometry.positions_ft(length_ft);
        if positions.is_empty() {
            return Err(Error::InvalidOption {
                message: format!(
                    "--length-ft {length_ft} is too short: a {} row needs at least {} ft for one emitter",
                    match scenario.emitter {
                        EmitterKind::Hadar7110 => "hadar-7110",
                        EmitterKind::Spinner => "spinner",
                    },
                    geometry.first_ft + 0.5 * geometry.spacing_ft
                ),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);

        // Trees every 3 ft over the section and the margins.
        let first_tree_index =
            ((-MARGIN_FT - emitters::FIRST_TREE_FT) / emitters::TREE_SPACING_FT).floor() as i64;
        let last_tree_index = ((length_ft + MARGIN_FT - emitters::FIRST_TREE_FT)
            / emitters::TREE_SPACING_FT)
            .ceil() as i64;
        let trees: Vec<Tree> = (first_tree_index..=last_tree_index)
            .map(|i| Tree {
                x_ft: emitters::FIRST_TREE_FT
                    + emitters::TREE_SPACING_FT * i as f64
                    + rng.random_range(-0.25..0.25),
                top_ft: emitters::CANOPY_TOP_FT + rng.random_range(-0.9..0.6),
                bottom_ft: emitters::CANOPY_BOTTOM_FT + rng.random_range(-0.4..0.6),
                lean: rng.random_range(-0.06..0.06),
                trunk_half_width_ft: rng.random_range(0.13..0.2),
            })
            .collect();

        // Trellis poles between trees, every 7 to 10 trees (thesis 5.2.1).
        let mut poles_ft = Vec::new();
        let mut p = emitters::FIRST_TREE_FT * 0.0 - MARGIN_FT + rng.random_range(0.0..6.0);
        p = (p / emitters::TREE_SPACING_FT).round() * emitters::TREE_SPACING_FT;
        while p < length_ft + MARGIN_FT {
            poles_ft.push(p + rng.random_range(-0.1..0.1));
            p += emitters::TREE_SPACING_FT * f64::from(rng.random_range(7u32..=10));
        }

        let day = scenario.day;
        let mut conditions = [Conditions {
            air_temp_f: day.air_mid_f(),
            water_temp_f: day.water_mid_f(),
        }; 3];
        for c in &mut conditions {
            c.air_temp_f = rng.random_range(day.air_temp_f.0..=day.air_temp_f.1);
            c.water_temp_f = rng.random_range(day.water_temp_f.0..=day.water_temp_f.1);
        }

        let faults = scenario.faults(seed, positions.len());
        let mut emitters_out: Vec<SceneEmitter> = positions
            .iter()
            .enumerate()
            .map(|(i, &x)| SceneEmitter {
                id: format!("A{}", i + 1),
                position_ft: x,
                status: Status::Ok,
                zone: None,
                flow_fraction: 1.0,
                jet: None,
            })
            .collect();
        for f in &faults {
            let e = &mut emitters_out[f.index];
            e.status = f.status;
            e.zone = Some(f.zone);
            e.flow_fraction = f.flow_fraction;
            if f.status == Status::Gusher {
                e.jet = Some(make_jet(&geometry, e.position_ft, f.zone, &mut rng));
            }
        }

        Ok(Scene {
            scenario: scenario.name.to_string(),
            seed,
            length_ft,
            emitter_kind: scenario.emitter,
            geometry,
            emitters: emitters_out,
            poles_ft,
            conditions,
            sunny: day.sunny,
            trees,
            first_tree_index,
            faults,
            tex_seed: noise::mix64(seed ^ 0x5CE9E),
            family: None,
        })
    }

    /// Builds the scene of `scenario` for `seed` under scene family `family`
    /// (see [`crate::family`]; `"orchard"` is [`Scene::new`]).
    ///
    /// ```
    /// use orchard_datasets::scenario::Scenario;
    /// use orchard_datasets::scene::{Run, Scene};
    /// let s = Scenario::by_name("hadar-hot")?;
    /// let scene = Scene::with_family(&s, 3, 24.0, "trellis")?;
    /// assert_eq!(scene.family_name(), "trellis");
    /// assert!(scene.family_report().is_some());
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`Scene::new`], and [`Error::InvalidOption`] for an unknown family.
    pub fn with_family(
        scenario: &Scenario,
        seed: u64,
        length_ft: f64,
        family: &str,
    ) -> Result<Scene, Error> {
        let name = family::check_name(family)?;
        let mut scene = Scene::new(scenario, seed, length_ft)?;
        family::apply(name, &mut scene, scenario)?;
        Ok(scene)
    }

    /// Attaches (or, with `None`, detaches) a family model.
    pub(crate) fn set_family(&mut self, model: Option<Arc<dyn Family>>) {
        self.family = model;
    }

    /// The scene family's name (`"orchard"` for the original model).
    pub fn family_name(&self) -> &'static str {
        self.family
            .as_ref()
            .map_or(family::DEFAULT_FAMILY, |f| f.name())
    }

    /// What the scene family drew (spray effect, wind, faults per nozzle);
    /// `None` for the original model.
    pub fn family_report(&self) -> Option<FamilyReport> {
        self.family.as_ref().map(|f| f.report())
    }

    /// The true spray polarity: cooling when the water is colder than the canopy.
    pub fn spray_polarity(&self) -> SprayPolarity {
        if let Some(f) = &self.family {
            return f.spray_polarity();
        }
        let c = self.conditions[Run::Inspection.index()];
        if c.water_temp_f < c.air_temp_f {
            SprayPolarity::Cooling
        } else {
            SprayPolarity::Warming
        }
    }

    /// The air and water temperatures of `run`.
    pub fn conditions(&self, run: Run) -> Conditions {
        self.conditions[run.index()]
    }

    /// The row-position extent the scene is defined over, feet.
    pub fn extent_ft(&self) -> (f64, f64) {
        (-MARGIN_FT, self.length_ft + MARGIN_FT)
    }

    /// The true temperature (degrees F) of the canopy-plane point
    /// `(row_ft, height_ft)` in `run`.
    ///
    /// ```
    /// use orchard_datasets::scenario::Scenario;
    /// use orchard_datasets::scene::{Run, Scene};
    /// let scene = Scene::new(&Scenario::by_name("hadar-hot")?, 3, 78.0)?;
    /// // Sky/background above the row is colder than the air on this hot day.
    /// let air = scene.conditions(Run::Clear).air_temp_f;
    /// assert!(scene.temperature_f(Run::Clear, 40.0, 14.0) < air);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn temperature_f(&self, run: Run, row_ft: f64, height_ft: f64) -> f64 {
        self.sample(run, row_ft, height_ft).temperature_f
    }

    fn tree_near(&self, x: f64) -> (usize, usize) {
        let k = ((x - emitters::FIRST_TREE_FT) / emitters::TREE_SPACING_FT).floor() as i64
            - self.first_tree_index;
        let last = self.trees.len().saturating_sub(1) as i64;
        let a = k.clamp(0, last) as usize;
        let b = (k + 1).clamp(0, last) as usize;
        (a, b)
    }

    /// The foliage envelope `(bottom, top)` at row position `row_ft`, feet above
    /// the ground: where the original (`orchard`) model grows leaves (gaps in the
    /// foliage lie inside it). `None` for a scene family other than `orchard`,
    /// whose foliage is its own model's.
    ///
    /// ```
    /// use orchard_datasets::scenario::Scenario;
    /// use orchard_datasets::scene::Scene;
    /// let scene = Scene::new(&Scenario::by_name("hadar-hot")?, 3, 24.0)?;
    /// let (bottom, top) = scene.canopy_envelope_ft(12.0).ok_or("orchard family")?;
    /// assert!(bottom < 3.0 && top > 9.0);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn canopy_envelope_ft(&self, row_ft: f64) -> Option<(f64, f64)> {
        self.family.is_none().then(|| self.envelope(row_ft))
    }

    /// Canopy envelope at `x`: (bottom, top), feet.
    fn envelope(&self, x: f64) -> (f64, f64) {
        let (a, b) = self.tree_near(x);
        let mut top = f64::MIN;
        let mut bottom = f64::MAX;
        for i in [a.saturating_sub(1), a, b, (b + 1).min(self.trees.len() - 1)] {
            let t = &self.trees[i];
            let dx = x - t.x_ft;
            // Spindle-shaped trees: round tops that merge into a hedge.
            top = top.max(t.top_ft - 0.55 * dx * dx);
            bottom = bottom.min(t.bottom_ft + 0.25 * dx * dx);
        }
        let s = self.tex_seed;
        top += 0.35 * noise::fbm(s ^ 11, x, 0.0, 0.9, 3);
        bottom += 0.2 * noise::fbm(s ^ 12, x, 0.0, 0.7, 2);
        (bottom, top)
    }

    /// The temperature, material and wetness of a canopy-plane point in `run`.
    pub fn sample(&self, run: Run, x: f64, y: f64) -> Sample {
        if let Some(f) = &self.family {
            return f.sample(self, run, x, y);
        }
        let c = self.conditions[run.index()];
        let air = c.air_temp_f;
        let hot = self.sunny;
        let s = self.tex_seed;
        let sprayed = run != Run::Clear;

        // ---- structure, front to back ----
        // Trellis poles.
        let pole_idx = self.poles_ft.partition_point(|&p| p < x);
        for i in [pole_idx.saturating_sub(1), pole_idx] {
            if let Some(&p) = self.poles_ft.get(i)
                && (x - p).abs() < POLE_HALF_WIDTH_FT
                && (0.0..POLE_TOP_FT).contains(&y)
            {
                // Sunlit side warmer; wood grain.
                let side = (x - p) / POLE_HALF_WIDTH_FT;
                let sun = if hot { 3.2 + 1.0 * side } else { 0.5 };
                let grain = 0.25 * noise::value(s ^ 21, x, y, 0.05, 0.8);
                let mut t = air + sun + grain;
                let wet = if sprayed {
                    0.3 * self.wetting(run, x, y)
                } else {
                    0.0
                };
                t += wet * (self.wet_temp(c) - t);
                return Sample {
                    temperature_f: t,
                    material: Material::Pole,
                    wetness: wet,
                };
            }
        }

        // Gusher jets (in the air in front of the canopy).
        if run == Run::Inspection {
            for e in self.emitters.iter().filter(|e| e.jet.is_some()) {
                if let Some(j) = e.jet {
                    let (d, along) = dist_to_segment((x, y), j.from, j.to);
                    let half = match self.emitter_kind {
                        EmitterKind::Hadar7110 => 0.05,
                        EmitterKind::Spinner => 0.075,
                    } * (1.0 + 1.5 * along);
                    if d < half {
                        return Sample {
                            temperature_f: c.water_temp_f
                                + 0.2 * noise::value(s ^ 31, x, y, 0.1, 0.1),
                            material: Material::Jet,
                            wetness: 1.0,
                        };
                    }
                }
            }
        }

        // Irrigation lines with a slight sag between poles.
        let sag = {
            let a = self
                .poles_ft
                .get(pole_idx.saturating_sub(1))
                .copied()
                .unwrap_or(x - 15.0);
            let b = self.poles_ft.get(pole_idx).copied().unwrap_or(x + 15.0);
            let u = if b > a {
                ((x - a) / (b - a)).clamp(0.0, 1.0)
            } else {
                0.5
            };
            0.12 * 4.0 * u * (1.0 - u)
        };
        let g = &self.geometry;
        let water_line = g.water_line_ft - sag;
        let air_line = g.air_line_ft - sag;
        if (y - water_line).abs() < LINE_HALF_FT || (y - air_line).abs() < LINE_HALF_FT {
            let is_water = (y - water_line).abs() < LINE_HALF_FT;
            let t = if sprayed && is_water {
                c.water_temp_f + 1.0
            } else if hot {
                air + 3.0
            } else {
                air + 0.3
            };
            return Sample {
                temperature_f: t + 0.1 * noise::value(s ^ 41, x, y, 0.3, 0.3),
                material: Material::Line,
                wetness: 0.0,
            };
        }

        // Emitter hardware.
        let unit = ((x - g.first_ft) / g.spacing_ft).round();
        if unit >= 0.0 && (unit as usize) < self.emitters.len() {
            let ux = g.first_ft + unit * g.spacing_ft;
            for n in &g.nozzles {
                let (dx, dy) = (x - ux - n.offset_ft, y - n.height_ft);
                if dx * dx + dy * dy < 0.085 * 0.085 {
                    let t = if sprayed {
                        c.water_temp_f + 0.5
                    } else if hot {
                        air + 2.0
                    } else {
                        air + 0.2
                    };
                    return Sample {
                        temperature_f: t,
                        material: Material::Emitter,
                        wetness: 0.0,
                    };
                }
            }
        }

        // Ground and grass.
        let grass = 0.35 + 0.25 * noise::fbm(s ^ 51, x, 0.0, 0.25, 3);
        if y < grass {
            let t = if hot {
                air + 4.0
                    + 1.5 * noise::fbm(s ^ 52, x, y, 0.5, 3)
                    + 0.8 * noise::value(s ^ 53, x, y, 0.04, 0.3)
                    - 1.5 * (y.max(0.0) / 0.6)
            } else {
                air + 0.8 + 0.4 * noise::fbm(s ^ 52, x, y, 0.6, 3)
            };
            return Sample {
                temperature_f: t,
                material: Material::Ground,
                wetness: 0.0,
            };
        }

        // Foliage with leaf-cluster texture and gaps.
        let (bottom, top) = self.envelope(x);
        let inside = (y - bottom).min(top - y);
        if inside > -0.6 {
            let edge = smoothstep01((inside + 0.6) / 1.4);
            let clusters = 0.5 + 0.5 * noise::fbm(s ^ 61, x, y, 0.55, 3);
            let fine = noise::value(s ^ 62, x, y, 0.11, 0.11);
            let leafiness = clusters * edge + 0.12 * fine;
            if leafiness > LEAF_THRESHOLD {
                let mut t = self.dry_leaf_temp(c, x, y);
                // Inner leaves around gaps are shaded.
                t -= if hot { 0.6 } else { 0.1 }
                    * (1.0 - ((leafiness - LEAF_THRESHOLD) / 0.3).min(1.0));
                let wet = if sprayed {
                    self.wetting(run, x, y)
                } else {
                    0.0
                };
                t += wet * (self.wet_temp(c) - t);
                t = self.plume(run, c, x, y, t);
                return Sample {
                    temperature_f: t,
                    material: Material::Leaf,
                    wetness: wet,
                };
            }
        }

        // Trunks (seen below the foliage and through gaps).
        let (a, b) = self.tree_near(x);
        for i in [a, b] {
            let tr = &self.trees[i];
            let cx = tr.x_ft + tr.lean * y;
            let hw = tr.trunk_half_width_ft * (1.0 - 0.06 * y).max(0.4);
            if y < bottom + 3.0 && (x - cx).abs() < hw {
                let side = (x - cx) / hw;
                let mut t = air + if hot { 1.2 + 0.6 * side } else { 0.2 };
                t += 0.15 * noise::value(s ^ 71, x, y, 0.05, 0.3);
                let wet = if sprayed {
                    0.5 * self.wetting(run, x, y)
                } else {
                    0.0
                };
                t += wet * (self.wet_temp(c) - t);
                return Sample {
                    temperature_f: self.plume(run, c, x, y, t),
                    material: Material::Trunk,
                    wetness: wet,
                };
            }
        }

        // Background: the rows behind (shaded foliage) then sky over them.
        let far = air - if hot { 1.0 } else { 0.3 } + 0.5 * noise::fbm(s ^ 81, x, y, 1.6, 2);
        let sky = air - if hot { 9.0 } else { 6.0 } + 0.4 * noise::fbm(s ^ 82, x, y, 4.0, 2);
        let k = smoothstep01((y - 9.0) / 2.5);
        let t = far + k * (sky - far);
        Sample {
            temperature_f: self.plume(run, c, x, y, t),
            material: Material::Background,
            wetness: 0.0,
        }
    }

    fn dry_leaf_temp(&self, c: Conditions, x: f64, y: f64) -> f64 {
        let s = self.tex_seed;
        let (transpiration, sun, top_gain, cluster) = if self.sunny {
            (1.5, 1.2, 0.7, 0.35)
        } else {
            (0.4, 0.25, 0.1, 0.12)
        };
        c.air_temp_f - transpiration
            + sun * noise::fbm(s ^ 91, x, y, 2.5, 2)
            + top_gain * ((y - 5.5) / 5.5)
            + cluster * noise::value(s ^ 92, x, y, 0.3, 0.3)
    }

    fn wet_temp(&self, c: Conditions) -> f64 {
        // Evaporation takes wet leaves a little below the water temperature,
        // more on the hot windy day than on the cold still one.
        c.water_temp_f - if self.sunny { 1.2 } else { 0.3 }
    }

    /// Flow of each nozzle of unit `u` in `run`, and whether the nozzle is broken.
    fn nozzle_flow(&self, run: Run, u: usize, nozzle: usize) -> (f64, bool) {
        if run != Run::Inspection {
            return (1.0, false);
        }
        let e = &self.emitters[u];
        let Some(zone) = e.zone else {
            return (1.0, false);
        };
        let nz = self.geometry.nozzles[nozzle].zone;
        match e.status {
            // Truth is never inconclusive; an inconclusive truth entry renders as working.
            Status::Ok | Status::Inconclusive => (1.0, false),
            Status::Plug | Status::PartialPlug => {
                if zone == Zone::Whole || zone == nz {
                    (e.flow_fraction, false)
                } else {
                    (1.0, false)
                }
            }
            Status::Gusher => {
                // The first nozzle of the gusher's zone is the broken one.
                let broken = self
                    .geometry
                    .nozzles
                    .iter()
                    .position(|n| n.zone == zone || zone == Zone::Whole);
                if broken == Some(nozzle) {
                    (0.0, true)
                } else {
                    (GUSHER_MANIFOLD_FLOW, false)
                }
            }
        }
    }

    /// Wetted fraction of the canopy at a point, 0..1.
    fn wetting(&self, run: Run, x: f64, y: f64) -> f64 {
        let g = &self.geometry;
        let s = self.tex_seed;
        let lo = ((x - g.half_extent_ft - g.first_ft) / g.spacing_ft)
            .ceil()
            .max(0.0) as usize;
        let hi = ((x + g.half_extent_ft - g.first_ft) / g.spacing_ft).floor();
        if hi < 0.0 {
            return 0.0;
        }
        let hi = (hi as usize).min(self.emitters.len().saturating_sub(1));
        let (strength, texture) = match g.form {
            SprayForm::Mist => (MIST_WETTING, 1.0 + 0.12 * noise::fbm(s ^ 101, x, y, 0.6, 2)),
            SprayForm::Droplets => (
                DROPLET_WETTING,
                (0.6 + 0.8 * noise::value(s ^ 102, x, y, 0.12, 0.12)).clamp(0.0, 1.3),
            ),
        };
        let mut dry = 1.0;
        if lo < self.emitters.len() {
            for u in lo..=hi {
                let e = &self.emitters[u];
                let along = emitters::along_row_profile(g, x - e.position_ft);
                if along <= 0.0 {
                    continue;
                }
                for (k, n) in g.nozzles.iter().enumerate() {
                    let (flow, _) = self.nozzle_flow(run, u, k);
                    // A unit's upper nozzles share the band: each carries half of it.
                    let share = 1.0 / g.nozzles.iter().filter(|m| m.zone == n.zone).count() as f64;
                    let ci = (strength * flow.min(1.0) * along * band_weight(n.band, y) * texture)
                        .clamp(0.0, 0.98);
                    dry *= (1.0 - ci).powf(share);
                }
                if run == Run::Inspection
                    && let Some(j) = e.jet
                {
                    // The soaked spot where the jet lands, and the leaves along it.
                    let (dx, dy) = (x - j.to.0, y - j.to.1);
                    let r2 = (dx * dx + dy * dy) / (j.spot_radius_ft * j.spot_radius_ft);
                    let spot = 0.97 * (-0.5 * r2).exp();
                    let (d, _) = dist_to_segment((x, y), j.from, j.to);
                    let column = 0.55 * (-0.5 * (d / (0.5 * j.spot_radius_ft)).powi(2)).exp();
                    dry *= (1.0 - spot) * (1.0 - column);
                }
            }
        }
        (1.0 - dry).clamp(0.0, 1.0)
    }

    /// The mist plume in front of everything near a working Hadar nozzle.
    fn plume(&self, run: Run, c: Conditions, x: f64, y: f64, t: f64) -> f64 {
        if run == Run::Clear || self.geometry.form != SprayForm::Mist {
            return t;
        }
        let g = &self.geometry;
        let drift_ft = if self.sunny { 0.6 } else { 0.0 };
        let unit = ((x - drift_ft - g.first_ft) / g.spacing_ft).round();
        if unit < 0.0 || unit as usize >= self.emitters.len() {
            return t;
        }
        let u = unit as usize;
        let ux = self.emitters[u].position_ft + drift_ft;
        let mut opacity: f64 = 0.0;
        for (k, n) in g.nozzles.iter().enumerate() {
            let (flow, _) = self.nozzle_flow(run, u, k);
            let dy = y - (n.height_ft + if n.zone == Zone::Upper { 1.0 } else { -0.8 });
            let dx = x - ux - n.offset_ft;
            opacity +=
                0.06 * flow.min(1.0) * (-0.5 * ((dx / 1.2).powi(2) + (dy / 1.3).powi(2))).exp();
        }
        t + opacity.min(0.3) * (c.water_temp_f - t)
    }

    /// The faults of the scene (unit index, status, zone, flow), increasing index.
    pub fn faults(&self) -> &[FaultSpec] {
        &self.faults
    }
}

fn make_jet(g: &Geometry, position_ft: f64, zone: Zone, rng: &mut ChaCha8Rng) -> Jet {
    let nozzle = g
        .nozzles
        .iter()
        .find(|n| n.zone == zone || zone == Zone::Whole)
        .copied()
        .unwrap_or(g.nozzles[0]);
    let from = (position_ft + nozzle.offset_ft, nozzle.height_ft);
    let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let (angle_deg, length_ft, radius) = match (g.kind, zone) {
        // A broken upper nozzle shoots up and out into the upper canopy.
        (EmitterKind::Hadar7110, Zone::Upper) => (
            rng.random_range(15.0..35.0),
            rng.random_range(2.6..3.6),
            0.6,
        ),
        // A broken lower nozzle shoots down toward the ground.
        (EmitterKind::Hadar7110, _) => (
            180.0 - rng.random_range(15.0..35.0),
            rng.random_range(2.8..3.6),
            0.55,
        ),
        // A broken Spinner pours almost straight down through the tree.
        (EmitterKind::Spinner, _) => (
            180.0 - rng.random_range(0.0..8.0),
            rng.random_range(6.5..7.5),
            0.95,
        ),
    };
    let a = f64::to_radians(angle_deg);
    let to = (
        from.0 + side * length_ft * a.sin(),
        (from.1 + length_ft * a.cos()).clamp(0.8, emitters::CANOPY_TOP_FT),
    );
    Jet {
        from,
        to,
        spot_radius_ft: radius,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(name: &str) -> Result<Scene, Error> {
        let s = Scenario::by_name(name)?;
        Scene::new(&s, 3, s.default_length_ft)
    }

    /// Mean temperature over the leaf points of a box, or None without leaves.
    fn leaf_mean(sc: &Scene, run: Run, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
        let (mut sum, mut n) = (0.0, 0);
        for i in 0..60 {
            for j in 0..60 {
                let x = x0 + (x1 - x0) * i as f64 / 59.0;
                let y = y0 + (y1 - y0) * j as f64 / 59.0;
                let smp = sc.sample(run, x, y);
                if smp.material == Material::Leaf {
                    sum += smp.temperature_f;
                    n += 1;
                }
            }
        }
        assert!(n > 500, "too few leaf points ({n})");
        sum / n as f64
    }

    #[test]
    fn hot_day_spray_cools_and_plugs_stay_warm() -> Result<(), Error> {
        let mut sc = scene("hadar-hot")?;
        // Same weather in every run, so runs differ by the spray alone.
        sc.conditions = [sc.conditions[2]; 3];
        assert_eq!(sc.spray_polarity(), SprayPolarity::Cooling);
        assert_eq!(sc.emitters.len(), 13);
        // A1 is healthy: the spray cools its zone by several degrees.
        let clear = leaf_mean(&sc, Run::Clear, 2.0, 4.0, 6.5, 9.5);
        let base = leaf_mean(&sc, Run::Baseline, 2.0, 4.0, 6.5, 9.5);
        let insp = leaf_mean(&sc, Run::Inspection, 2.0, 4.0, 6.5, 9.5);
        assert!(clear - base > 3.0, "clear {clear} baseline {base}");
        assert!((insp - base).abs() < 0.1, "healthy: {insp} vs {base}");
        // A2 upper plug (9 ft): the upper zone stays near the clear temperature,
        // the lower zone is sprayed as in the baseline.
        let up_clear = leaf_mean(&sc, Run::Clear, 8.0, 10.0, 6.5, 9.5);
        let up_base = leaf_mean(&sc, Run::Baseline, 8.0, 10.0, 6.5, 9.5);
        let up_insp = leaf_mean(&sc, Run::Inspection, 8.0, 10.0, 6.5, 9.5);
        let remaining = (up_clear - up_insp) / (up_clear - up_base);
        assert!(remaining < 0.25, "plug keeps {remaining} of the effect");
        let lo_base = leaf_mean(&sc, Run::Baseline, 8.0, 10.0, 2.0, 4.5);
        let lo_insp = leaf_mean(&sc, Run::Inspection, 8.0, 10.0, 2.0, 4.5);
        assert!(
            (lo_base - lo_insp).abs() < 0.3,
            "lower zone of A2: {lo_base} vs {lo_insp}"
        );
        // A6 partial plug (33 ft, upper): between a quarter and three quarters remain.
        let p_clear = leaf_mean(&sc, Run::Clear, 32.0, 34.0, 6.5, 9.5);
        let p_base = leaf_mean(&sc, Run::Baseline, 32.0, 34.0, 6.5, 9.5);
        let p_insp = leaf_mean(&sc, Run::Inspection, 32.0, 34.0, 6.5, 9.5);
        let remaining = (p_clear - p_insp) / (p_clear - p_base);
        assert!(
            (0.25..0.75).contains(&remaining),
            "partial plug keeps {remaining}"
        );
        Ok(())
    }

    #[test]
    fn cold_day_spray_warms() -> Result<(), Error> {
        let mut sc = scene("spinner-cold")?;
        sc.conditions = [sc.conditions[2]; 3];
        assert_eq!(sc.spray_polarity(), SprayPolarity::Warming);
        let clear = leaf_mean(&sc, Run::Clear, 0.8, 2.2, 3.0, 9.0);
        let base = leaf_mean(&sc, Run::Baseline, 0.8, 2.2, 3.0, 9.0);
        assert!(base - clear > 2.0, "clear {clear} baseline {base}");
        Ok(())
    }

    #[test]
    fn gusher_spot_reaches_water_temperature() -> Result<(), Error> {
        let sc = scene("hadar-hot")?;
        let e = &sc.emitters[8]; // A9 lower gusher
        assert_eq!(e.status, Status::Gusher);
        let j = e.jet.expect("gusher has a jet");
        let water = sc.conditions(Run::Inspection).water_temp_f;
        // Some point near the landing spot is at about water temperature.
        let mut best = f64::MAX;
        for i in -5..=5 {
            for k in -5..=5 {
                let (x, y) = (j.to.0 + 0.05 * i as f64, j.to.1 + 0.05 * k as f64);
                best = best.min((sc.temperature_f(Run::Inspection, x, y) - water).abs());
            }
        }
        assert!(best < 1.5, "spot differs from water by {best} F");
        // And the jet itself is visible halfway along.
        let mid = (0.5 * (j.from.0 + j.to.0), 0.5 * (j.from.1 + j.to.1));
        assert_eq!(
            sc.sample(Run::Inspection, mid.0, mid.1).material,
            Material::Jet
        );
        assert_ne!(
            sc.sample(Run::Baseline, mid.0, mid.1).material,
            Material::Jet
        );
        Ok(())
    }

    #[test]
    fn structure_is_there_and_seeded() -> Result<(), Error> {
        let sc = scene("hadar-hot")?;
        let mut counts = std::collections::HashMap::new();
        for i in 0..400 {
            for j in 0..130 {
                let m = sc
                    .sample(Run::Clear, i as f64 * 0.2, -0.5 + j as f64 * 0.1)
                    .material;
                *counts.entry(format!("{m:?}")).or_insert(0usize) += 1;
            }
        }
        for m in ["Leaf", "Trunk", "Pole", "Line", "Ground", "Background"] {
            assert!(counts.get(m).copied().unwrap_or(0) > 20, "{m}: {counts:?}");
        }
        // Gaps inside the canopy show the background.
        let (mut gaps, mut inner) = (0, 0);
        for i in 0..400 {
            for j in 0..40 {
                let smp = sc.sample(Run::Clear, i as f64 * 0.2 + 0.07, 3.0 + j as f64 * 0.1);
                if smp.material == Material::Background {
                    gaps += 1;
                }
                inner += 1;
            }
        }
        let frac = gaps as f64 / inner as f64;
        assert!((0.03..0.4).contains(&frac), "gap fraction {frac}");
        let again = scene("hadar-hot")?;
        assert_eq!(
            sc.temperature_f(Run::Inspection, 12.3, 4.5),
            again.temperature_f(Run::Inspection, 12.3, 4.5)
        );
        let other = Scene::new(&Scenario::by_name("hadar-hot")?, 4, 78.0)?;
        assert_ne!(
            sc.temperature_f(Run::Clear, 12.3, 4.5),
            other.temperature_f(Run::Clear, 12.3, 4.5)
        );
        // Poles every 7 to 10 trees.
        for w in sc.poles_ft.windows(2) {
            let trees = (w[1] - w[0]) / emitters::TREE_SPACING_FT;
            assert!((6.9..10.1).contains(&trees), "{trees}");
        }
        Ok(())
    }

    #[test]
    fn bad_lengths_are_rejected() -> Result<(), Error> {
        let s = Scenario::by_name("hadar-hot")?;
        for l in [0.0, -3.0, f64::NAN, 4.0] {
            let e = Scene::new(&s, 1, l).expect_err("bad length");
            assert!(e.to_string().contains("--length-ft"), "{e}");
        }
        // Refused before the emitter list is built (1e15 ft would need ~10^14 emitters).
        let e = Scene::new(&s, 1, 1e15).expect_err("huge length");
        assert!(e.to_string().contains("5000 ft"), "{e}");
        Ok(())
    }
}
