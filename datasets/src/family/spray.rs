//! The spray, fault and leaf-temperature model shared by the new families.
//!
//! # Method
//! - Every nozzle has its own plume: a flat-topped ellipse
//!   `exp(-q^1.5 / 2)`, `q = (dx / sx)^2 + (dy / sy)^2`, centred on where the
//!   nozzle aims, shifted by the run's wind (sideways and down). Its size
//!   `s` and aspect `a` are drawn per nozzle (the hardware: the same in every
//!   run), `sx = sigma_x s a`, `sy = sigma_y s / a`.
//! - The water a nozzle delivers wets the leaves it reaches with saturation:
//!   the wetted fraction at the plume centre is `1 - exp(-k flow / s)`, with
//!   `k` set so that a nominal nozzle (`flow = s = 1`) wets
//!   [`NOMINAL_WETTING`]: a large plume spreads the same water thinner, a
//!   partly plugged nozzle wets less and its plume shrinks as `flow^0.3`.
//!   Overlapping plumes combine as `W = 1 - prod(1 - c_i)`.
//! - Faults act on nozzles: a plug or partial plug of a zone with several
//!   nozzles hits one of them with probability `nozzle_level_share`, else
//!   all of them; a gusher breaks one nozzle of its zone, whose jet lands
//!   0.5-3 ft from it (any direction for mist; below it, within 70 deg of
//!   straight down, for a Spinner) and soaks a spot that is 0.4-1.6 times as
//!   wet as a nominal nozzle's centre; the unit's other nozzles drop to
//!   [`GUSHER_MANIFOLD_FLOW`].
//! - Leaves: `T = T_dry + W (T_wet - T_dry) - 0.5 W g`, where `g` is the
//!   zero-mean sunlit gain of the dry leaf (a wet film shades the sunlit
//!   leaf), seen with emissivity `0.95 + 0.03 W` against the reflected sky.

use std::f64::consts::{FRAC_PI_2, TAU};

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::formats::{EmitterKind, Status, Zone};
use crate::noise;
use crate::scene::{GUSHER_MANIFOLD_FLOW, Jet, Run, Scene};

/// Wetted fraction a nominal nozzle reaches at its plume centre.
pub(crate) const NOMINAL_WETTING: f64 = 0.6;
/// Emissivity of a dry leaf.
pub(crate) const DRY_EMISSIVITY: f64 = 0.95;
/// Emissivity gained by a fully wet leaf (a water film, emissivity ~0.98).
pub(crate) const WET_EMISSIVITY_GAIN: f64 = 0.03;

/// The index of a run in `[clear, baseline, inspection]`.
pub(crate) fn run_index(run: Run) -> usize {
    match run {
        Run::Clear => 0,
        Run::Baseline => 1,
        Run::Inspection => 2,
    }
}

/// Wetted fraction reached by `water` nominal doses (saturating).
pub(crate) fn wetting(water: f64) -> f64 {
    let k = -(1.0 - NOMINAL_WETTING).ln();
    1.0 - (-k * water.max(0.0)).exp()
}

/// The emissivity of a leaf of wetted fraction `w`.
pub(crate) fn emissivity(w: f64) -> f64 {
    DRY_EMISSIVITY + WET_EMISSIVITY_GAIN * w.clamp(0.0, 1.0)
}

/// One nozzle of a family's emitter unit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NozzleGeom {
    /// Zone a fault of this nozzle is reported in.
    pub zone: Zone,
    /// Mount offset along the row from the unit, feet.
    pub offset_ft: f64,
    /// Mount height, feet.
    pub height_ft: f64,
    /// Plume centre along the row from the unit (no wind), feet.
    pub aim_dx_ft: f64,
    /// Plume centre height (no wind), feet.
    pub aim_y_ft: f64,
    /// Along-row plume size of a nominal nozzle, feet.
    pub sigma_x_ft: f64,
    /// Vertical plume size of a nominal nozzle, feet.
    pub sigma_y_ft: f64,
}

/// The drawn ranges of a family's spray model.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SprayParams {
    /// Plume size `s` in `1 ± size_spread`.
    pub size_spread: f64,
    /// Plume aspect `a` in `1 ± aspect_spread`.
    pub aspect_spread: f64,
    /// Sideways wind drift of the plumes, feet (magnitude range; the sign is drawn).
    pub wind_dx_ft: (f64, f64),
    /// Downward drift of the plumes, feet.
    pub wind_down_ft: (f64, f64),
    /// Relative change of the wind between runs.
    pub run_wind_change: f64,
    /// Probability that a plug or partial plug of a multi-nozzle zone hits one nozzle only.
    pub nozzle_level_share: f64,
    /// Wetness of a gusher's spot relative to a nominal nozzle's dose.
    pub gusher_spot: (f64, f64),
    /// Opacity of the airborne mist near a working mist nozzle.
    pub mist_opacity: f64,
}

/// What a family's spray model drew (part of `family.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SprayReport {
    /// Sideways plume drift per run (clear, baseline, inspection), feet (+ = growing row position).
    pub wind_dx_ft: [f64; 3],
    /// Downward plume drift per run, feet.
    pub wind_down_ft: [f64; 3],
    /// Smallest and largest plume size drawn (1 = nominal).
    pub plume_size_range: (f64, f64),
    /// Nozzles of one unit.
    pub nozzles_per_unit: usize,
    /// Zone of each nozzle of a unit, in nozzle order.
    pub nozzle_zones: Vec<Zone>,
    /// Every fault, with the nozzles it hits.
    pub faults: Vec<FaultDetail>,
}

/// One fault refined to nozzles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultDetail {
    /// Emitter id.
    pub id: String,
    /// Status (as in truth).
    pub status: Status,
    /// Zone (as in truth): the zone of the nozzles hit.
    pub zone: Zone,
    /// Flow of the nozzles hit, fraction of nominal (as in truth).
    pub flow_fraction: f64,
    /// Indices of the nozzles hit (plugged, partly plugged or broken).
    pub nozzles: Vec<usize>,
    /// Where a gusher's jet lands relative to its nozzle, feet `(along row, up)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jet_landing_ft: Option<(f64, f64)>,
    /// A gusher spot's dose relative to a nominal nozzle's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spot_dose: Option<f64>,
}

#[derive(Debug, Clone, Copy)]
struct SprayJet {
    from: (f64, f64),
    to: (f64, f64),
    radius_ft: f64,
    spot: f64,
    half_width_ft: f64,
}

/// The spray of one scene under a family's model.
#[derive(Debug)]
pub(crate) struct Spray {
    nozzles: Vec<NozzleGeom>,
    positions: Vec<f64>,
    /// Per unit, per nozzle: (size, aspect).
    shape: Vec<Vec<(f64, f64)>>,
    /// Per unit, per nozzle: the inspection run's flow fraction.
    flow: Vec<Vec<f64>>,
    jets: Vec<SprayJet>,
    wind: [(f64, f64); 3],
    droplets: bool,
    mist_opacity: f64,
    tex_seed: u64,
    reach_ft: f64,
    report: SprayReport,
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

fn signed(rng: &mut ChaCha8Rng, range: (f64, f64)) -> f64 {
    let v = rng.random_range(range.0..=range.1);
    if rng.random_bool(0.5) { v } else { -v }
}

impl Spray {
    /// Draws the plumes and wind, refines the scene's faults to nozzles and
    /// rewrites the emitters' truth (zone of the nozzles hit, flow, jet).
    pub(crate) fn build(
        scene: &mut Scene,
        nozzles: Vec<NozzleGeom>,
        p: &SprayParams,
        rng: &mut ChaCha8Rng,
    ) -> Spray {
        let positions: Vec<f64> = scene.emitters.iter().map(|e| e.position_ft).collect();
        let n = nozzles.len();
        let shape: Vec<Vec<(f64, f64)>> = positions
            .iter()
            .map(|_| {
                (0..n)
                    .map(|_| {
                        (
                            rng.random_range(1.0 - p.size_spread..=1.0 + p.size_spread),
                            rng.random_range(1.0 - p.aspect_spread..=1.0 + p.aspect_spread),
                        )
                    })
                    .collect()
            })
            .collect();
        let dx0 = signed(rng, p.wind_dx_ft);
        let down0 = rng.random_range(p.wind_down_ft.0..=p.wind_down_ft.1);
        let mut wind = [(0.0, 0.0); 3];
        for w in &mut wind {
            let k = 1.0 + rng.random_range(-p.run_wind_change..=p.run_wind_change);
            *w = (dx0 * k, down0 * k);
        }
        let droplets = scene.emitter_kind == EmitterKind::Spinner;
        let mut flow = vec![vec![1.0; n]; positions.len()];
        let mut jets = Vec::new();
        let mut details = Vec::new();
        let faults = scene.faults().to_vec();
        for f in faults {
            let mut in_zone: Vec<usize> = (0..n)
                .filter(|&k| f.zone == Zone::Whole || nozzles[k].zone == f.zone)
                .collect();
            if in_zone.is_empty() {
                in_zone = (0..n).collect();
            }
            let mut detail = FaultDetail {
                id: scene.emitters[f.index].id.clone(),
                status: f.status,
                zone: f.zone,
                flow_fraction: f.flow_fraction,
                nozzles: Vec::new(),
                jet_landing_ft: None,
                spot_dose: None,
            };
            match f.status {
                Status::Plug | Status::PartialPlug => {
                    let one = f.zone != Zone::Whole
                        && in_zone.len() > 1
                        && rng.random_bool(p.nozzle_level_share);
                    let hit = if one {
                        vec![in_zone[rng.random_range(0..in_zone.len())]]
                    } else {
                        in_zone
                    };
                    for &k in &hit {
                        flow[f.index][k] = f.flow_fraction;
                    }
                    detail.nozzles = hit;
                }
                Status::Gusher => {
                    let k = in_zone[rng.random_range(0..in_zone.len())];
                    for (j, v) in flow[f.index].iter_mut().enumerate() {
                        *v = if j == k { 0.0 } else { GUSHER_MANIFOLD_FLOW };
                    }
                    let nz = nozzles[k];
                    let from = (positions[f.index] + nz.offset_ft, nz.height_ft);
                    let angle = if droplets {
                        -FRAC_PI_2 + rng.random_range(-1.22..=1.22)
                    } else {
                        rng.random_range(0.0..TAU)
                    };
                    let dist = rng.random_range(0.5..=3.0);
                    let to = (
                        from.0 + dist * angle.cos(),
                        (from.1 + dist * angle.sin()).clamp(0.6, 11.0),
                    );
                    let dose = rng.random_range(p.gusher_spot.0..=p.gusher_spot.1);
                    let radius_ft = rng.random_range(0.35..0.7);
                    jets.push(SprayJet {
                        from,
                        to,
                        radius_ft,
                        spot: wetting(dose).min(0.97),
                        half_width_ft: if droplets { 0.07 } else { 0.045 },
                    });
                    scene.emitters[f.index].jet = Some(Jet {
                        from,
                        to,
                        spot_radius_ft: radius_ft,
                    });
                    detail.nozzles = vec![k];
                    detail.jet_landing_ft = Some((to.0 - from.0, to.1 - from.1));
                    detail.spot_dose = Some(dose);
                }
                Status::Ok | Status::Inconclusive => {}
            }
            let e = &mut scene.emitters[f.index];
            e.status = f.status;
            e.zone = Some(f.zone);
            e.flow_fraction = f.flow_fraction;
            details.push(detail);
        }
        let max_size = 1.0 + p.size_spread;
        let max_aspect = 1.0 + p.aspect_spread;
        let reach_ft = nozzles
            .iter()
            .map(|nz| nz.aim_dx_ft.abs() + 3.0 * nz.sigma_x_ft * max_size * max_aspect)
            .fold(0.0, f64::max);
        let sizes = shape.iter().flatten().map(|s| s.0);
        let plume_size_range = sizes.fold((f64::MAX, f64::MIN), |(a, b), s| (a.min(s), b.max(s)));
        let report = SprayReport {
            wind_dx_ft: [wind[0].0, wind[1].0, wind[2].0],
            wind_down_ft: [wind[0].1, wind[1].1, wind[2].1],
            plume_size_range,
            nozzles_per_unit: n,
            nozzle_zones: nozzles.iter().map(|z| z.zone).collect(),
            faults: details,
        };
        Spray {
            nozzles,
            positions,
            shape,
            flow,
            jets,
            wind,
            droplets,
            mist_opacity: p.mist_opacity,
            tex_seed: noise::mix64(scene.seed ^ 0x5B4A_7000),
            reach_ft,
            report,
        }
    }

    /// What was drawn.
    pub(crate) fn report(&self) -> SprayReport {
        self.report.clone()
    }

    /// The nozzles of one unit.
    pub(crate) fn nozzles(&self) -> &[NozzleGeom] {
        &self.nozzles
    }

    /// Where the plume of nozzle `k` of unit `u` is centred in `run`, `(row_ft, height_ft)`.
    #[cfg(test)]
    pub(crate) fn plume_centre(&self, run: Run, u: usize, k: usize) -> (f64, f64) {
        let (wdx, wdown) = self.wind[run_index(run)];
        let nz = self.nozzles[k];
        (self.positions[u] + nz.aim_dx_ft + wdx, nz.aim_y_ft - wdown)
    }

    /// The wetted fraction nozzle `k` of unit `u` alone paints at its own
    /// plume centre in `run` (without the leaf texture).
    #[cfg(test)]
    pub(crate) fn own_wetting(&self, run: Run, u: usize, k: usize) -> f64 {
        let flow = self.flow(run, u, k).min(1.0);
        if flow <= 0.0 {
            0.0
        } else {
            wetting(flow / self.shape[u][k].0)
        }
    }

    /// Flow of nozzle `k` of unit `u` in `run`.
    pub(crate) fn flow(&self, run: Run, u: usize, k: usize) -> f64 {
        if run == Run::Inspection {
            self.flow[u][k]
        } else {
            1.0
        }
    }

    /// The wetted fraction of the canopy at a point, 0..1 (0 in the clear run).
    pub(crate) fn wetness(&self, run: Run, x: f64, y: f64) -> f64 {
        if run == Run::Clear {
            return 0.0;
        }
        let (wdx, wdown) = self.wind[run_index(run)];
        let lo = self
            .positions
            .partition_point(|&p| p < x - wdx - self.reach_ft);
        let hi = self
            .positions
            .partition_point(|&p| p <= x - wdx + self.reach_ft);
        let s = self.tex_seed;
        let texture = if self.droplets {
            (0.6 + 0.8 * noise::value(s ^ 102, x, y, 0.12, 0.12)).clamp(0.0, 1.3)
        } else {
            1.0 + 0.12 * noise::fbm(s ^ 101, x, y, 0.6, 2)
        };
        let mut dry = 1.0;
        for u in lo..hi {
            for (k, nz) in self.nozzles.iter().enumerate() {
                let flow = self.flow(run, u, k).min(1.0);
                if flow <= 0.0 {
                    continue;
                }
                let (size, aspect) = self.shape[u][k];
                let sz = size * flow.powf(0.3);
                let (sx, sy) = (nz.sigma_x_ft * sz * aspect, nz.sigma_y_ft * sz / aspect);
                let dx = x - (self.positions[u] + nz.aim_dx_ft + wdx);
                let dy = y - (nz.aim_y_ft - wdown);
                let q = (dx / sx).powi(2) + (dy / sy).powi(2);
                if q > 9.0 {
                    continue;
                }
                let c = wetting(flow / size) * (-0.5 * q.powf(1.5)).exp() * texture;
                dry *= 1.0 - c.clamp(0.0, 0.97);
            }
        }
        if run == Run::Inspection {
            for j in &self.jets {
                let (dx, dy) = (x - j.to.0, y - j.to.1);
                let r2 = (dx * dx + dy * dy) / (j.radius_ft * j.radius_ft);
                if r2 < 25.0 {
                    dry *= 1.0 - j.spot * (-0.5 * r2).exp();
                }
                let (d, _) = dist_to_segment((x, y), j.from, j.to);
                if d < 3.0 * j.radius_ft {
                    dry *= 1.0 - 0.5 * j.spot * (-0.5 * (d / (0.4 * j.radius_ft)).powi(2)).exp();
                }
            }
        }
        (1.0 - dry).clamp(0.0, 1.0)
    }

    /// Whether a gusher's visible water stream covers the point (inspection only).
    pub(crate) fn jet_stream(&self, run: Run, x: f64, y: f64) -> bool {
        run == Run::Inspection
            && self.jets.iter().any(|j| {
                let (d, along) = dist_to_segment((x, y), j.from, j.to);
                d < j.half_width_ft * (1.0 + 1.5 * along)
            })
    }

    /// Opacity of the airborne mist in front of the canopy at a point (mist
    /// nozzles only): a soft cloud near each working nozzle, carried by the wind.
    pub(crate) fn mist(&self, run: Run, x: f64, y: f64) -> f64 {
        if run == Run::Clear || self.droplets || self.mist_opacity <= 0.0 {
            return 0.0;
        }
        let (wdx, wdown) = self.wind[run_index(run)];
        let lo = self.positions.partition_point(|&p| p < x - wdx - 4.0);
        let hi = self.positions.partition_point(|&p| p <= x - wdx + 4.0);
        let mut o = 0.0;
        for u in lo..hi {
            for (k, nz) in self.nozzles.iter().enumerate() {
                let flow = self.flow(run, u, k).min(1.0);
                if flow <= 0.0 {
                    continue;
                }
                let size = self.shape[u][k].0;
                let cx = self.positions[u] + nz.offset_ft + 0.3 * nz.aim_dx_ft + 0.6 * wdx;
                let cy = nz.height_ft + 0.3 * (nz.aim_y_ft - nz.height_ft) - 0.6 * wdown;
                let q = ((x - cx) / (1.1 * size)).powi(2) + ((y - cy) / (1.2 * size)).powi(2);
                if q < 12.0 {
                    o += self.mist_opacity * flow * (-0.5 * q).exp();
                }
            }
        }
        f64::min(o, 0.3)
    }
}

/// The temperatures of one run under a family's climate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RunClimate {
    /// Air, degrees F.
    pub air_f: f64,
    /// Spray water, degrees F.
    pub water_f: f64,
    /// Mean dry leaf, degrees F.
    pub dry_leaf_f: f64,
    /// Fully wet leaf, degrees F.
    pub wet_leaf_f: f64,
    /// Effective temperature of the sky reflected by the leaves, degrees F.
    pub sky_reflected_f: f64,
}

/// A family's climate: per-run temperatures set so that the spray effect is
/// the drawn multiple of the pixel noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Climate {
    /// Whether the sun is out.
    pub sunny: bool,
    /// Per run (clear, baseline, inspection).
    pub runs: [RunClimate; 3],
    /// The nominal apparent spray effect, degrees F (signed).
    pub effect_f: f64,
    /// Its magnitude over the pixel noise.
    pub effect_x_noise: f64,
}

/// Options of [`Climate::draw`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct ClimateParams {
    /// Leaves are this much below the air (transpiration), degrees F: (sunny, overcast).
    pub transpiration_f: (f64, f64),
    /// Wet leaves are this much below the water (evaporation), degrees F: (sunny, overcast).
    pub evaporation_f: (f64, f64),
    /// The reflected sky is this much below the air, degrees F: (sunny clear sky, overcast).
    pub sky_depression_f: (f64, f64),
    /// Range of the spray effect over the pixel noise (drawn log-uniformly).
    pub effect_x_noise: (f64, f64),
}

impl Climate {
    /// Draws the spray effect and rewrites `scene.conditions` (water
    /// temperatures) so that a nominal nozzle's centre shows exactly that
    /// apparent effect, with the scenario's polarity.
    pub(crate) fn draw(
        scene: &mut Scene,
        sunny: bool,
        p: &ClimateParams,
        rng: &mut ChaCha8Rng,
    ) -> Climate {
        let pick = |pair: (f64, f64)| if sunny { pair.0 } else { pair.1 };
        let cooling = scene.spray_polarity() == crate::formats::SprayPolarity::Cooling;
        let (a, b) = p.effect_x_noise;
        let e = (rng.random_range(a.ln()..=b.ln())).exp();
        let sign = if cooling { -1.0 } else { 1.0 };
        let effect_f = sign * e * super::pixel_noise_f();
        let mut runs = [RunClimate {
            air_f: 0.0,
            water_f: 0.0,
            dry_leaf_f: 0.0,
            wet_leaf_f: 0.0,
            sky_reflected_f: 0.0,
        }; 3];
        for (r, c) in runs.iter_mut().zip(scene.conditions.iter_mut()) {
            let air = c.air_temp_f;
            let dry = air - pick(p.transpiration_f);
            let sky = air - pick(p.sky_depression_f);
            // Apparent change at a nominal centre (W = W0): eps(W0) W0 dT +
            // (eps(W0) - eps(0)) (dry - sky) = effect.
            let w0 = NOMINAL_WETTING;
            let dt = (effect_f - (emissivity(w0) - DRY_EMISSIVITY) * (dry - sky))
                / (emissivity(w0) * w0);
            let wet = dry + dt;
            let water = wet + pick(p.evaporation_f);
            c.water_temp_f = water;
            *r = RunClimate {
                air_f: air,
                water_f: water,
                dry_leaf_f: dry,
                wet_leaf_f: wet,
                sky_reflected_f: sky,
            };
        }
        Climate {
            sunny,
            runs,
            effect_f,
            effect_x_noise: e,
        }
    }

    /// The run's temperatures.
    pub(crate) fn run(&self, run: Run) -> RunClimate {
        self.runs[run_index(run)]
    }

    /// The apparent temperature of a leaf: dry temperature `dry_f` (with its
    /// zero-mean sunlit gain `sun_gain_f`), wetted fraction `w`.
    pub(crate) fn leaf_f(&self, run: Run, dry_f: f64, sun_gain_f: f64, w: f64) -> f64 {
        let c = self.run(run);
        let t = dry_f + w * (c.wet_leaf_f - dry_f) - 0.5 * w * sun_gain_f;
        let eps = emissivity(w);
        eps * t + (1.0 - eps) * c.sky_reflected_f
    }
}
