//! Drawing shared by the new families: irrigation lines, emitter hardware,
//! gusher streams and the airborne mist.

use crate::scene::{Material, Run, Sample, Scene};

use super::spray::{Climate, Spray};

/// Half thickness of an irrigation line, feet.
const LINE_HALF_FT: f64 = 0.045;
/// Radius of a nozzle body, feet.
const NOZZLE_RADIUS_FT: f64 = 0.085;

/// The row's regular tree stations (every [`crate::emitters::TREE_SPACING_FT`]
/// from [`crate::emitters::FIRST_TREE_FT`]) covering a stretch of the row.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TreeStations {
    /// Row position of the first station, at or before the stretch's start, feet.
    pub(crate) first_x_ft: f64,
}

impl TreeStations {
    /// The stations from at or before `x0_ft`.
    pub(crate) fn from(x0_ft: f64) -> Self {
        let (first, spacing) = (
            crate::emitters::FIRST_TREE_FT,
            crate::emitters::TREE_SPACING_FT,
        );
        Self {
            first_x_ft: first + spacing * ((x0_ft - first) / spacing).floor(),
        }
    }

    /// Every station up to one spacing past `x1_ft`, in order.
    pub(crate) fn up_to(self, x1_ft: f64) -> impl Iterator<Item = f64> {
        let spacing = crate::emitters::TREE_SPACING_FT;
        std::iter::successors(Some(self.first_x_ft), move |x| Some(x + spacing))
            .take_while(move |&x| x <= x1_ft + spacing)
    }

    /// Indices of the stations next to row position `x` (the nearest and its
    /// two neighbours), for looking up per-tree items.
    pub(crate) fn near(self, x: f64) -> impl Iterator<Item = usize> {
        let k = ((x - self.first_x_ft) / crate::emitters::TREE_SPACING_FT).round() as i64;
        (k - 1..=k + 1).filter_map(|i| usize::try_from(i).ok())
    }
}

fn sample(t: f64, material: Material, wetness: f64) -> Option<Sample> {
    Some(Sample {
        temperature_f: t,
        material,
        wetness,
    })
}

/// The gusher stream, the water and air lines (sagging by `sag_ft`) and the
/// nozzle bodies, front to back; `None` where none of them is.
pub(crate) fn hardware(
    scene: &Scene,
    spray: &Spray,
    climate: &Climate,
    run: Run,
    x: f64,
    y: f64,
    sag_ft: f64,
) -> Option<Sample> {
    let c = climate.run(run);
    let sprayed = run != Run::Clear;
    if spray.jet_stream(run, x, y) {
        return sample(c.water_f, Material::Jet, 1.0);
    }
    let g = &scene.geometry;
    let water_line = g.water_line_ft - sag_ft;
    let air_line = g.air_line_ft - sag_ft;
    let is_water = (y - water_line).abs() < LINE_HALF_FT;
    if is_water || (y - air_line).abs() < LINE_HALF_FT {
        let t = if sprayed && is_water {
            c.water_f + 0.8
        } else if climate.sunny {
            c.air_f + 3.5
        } else {
            c.air_f + 0.4
        };
        return sample(t, Material::Line, 0.0);
    }
    let u = scene.emitters.partition_point(|e| e.position_ft < x - 1.0);
    for e in scene.emitters.iter().skip(u).take(2) {
        for nz in spray.nozzles() {
            let (dx, dy) = (x - e.position_ft - nz.offset_ft, y - nz.height_ft);
            if dx * dx + dy * dy < NOZZLE_RADIUS_FT * NOZZLE_RADIUS_FT {
                let t = if sprayed {
                    c.water_f + 0.5
                } else if climate.sunny {
                    c.air_f + 2.0
                } else {
                    c.air_f + 0.2
                };
                return sample(t, Material::Emitter, 0.0);
            }
        }
    }
    None
}

/// `t` seen through the airborne mist at the point (the droplets have
/// evaporated to the wet-leaf temperature).
pub(crate) fn through_mist(
    spray: &Spray,
    climate: &Climate,
    run: Run,
    x: f64,
    y: f64,
    t: f64,
) -> f64 {
    let o = spray.mist(run, x, y);
    if o <= 0.0 {
        t
    } else {
        t + o * (climate.run(run).wet_leaf_f - t)
    }
}

/// A sag of `depth_ft` between supports at `supports_ft` (increasing), at `x`.
pub(crate) fn sag_ft(supports_ft: &[f64], x: f64, depth_ft: f64) -> f64 {
    let i = supports_ft.partition_point(|&p| p < x);
    let a = supports_ft
        .get(i.wrapping_sub(1))
        .copied()
        .unwrap_or(x - 15.0);
    let b = supports_ft.get(i).copied().unwrap_or(x + 15.0);
    let u = if b > a {
        ((x - a) / (b - a)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    depth_ft * 4.0 * u * (1.0 - u)
}

/// Smoothstep on `[0, 1]`.
pub(crate) fn smooth01(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}
