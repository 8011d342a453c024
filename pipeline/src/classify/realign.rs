//! Stage 4: local re-alignment, the registration's residual error per emitter cell.
//!
//! # Method
//! Within each emitter's cell (half a spacing either side) the baseline and
//! clear runs are shifted by the integer offset that best matches their
//! high-passed texture (gaps, trunks, leaf clusters, shared by every run) to
//! the inspection's, by normalised cross-correlation on a coarse grid and
//! then the 3 x 3 neighbourhood of its best. The effect maps are rebuilt
//! from the shifted runs and smoothed. Columns outside every cell keep no shift.

use ndarray::{Array2, ArrayView2, Zip};

use super::RowInput;
use super::effects::RowEffects;
use super::filters::box_mean;

/// Largest local shift searched between the runs, pixels.
const REALIGN_MAX_PX: i64 = 14;
/// High-pass radius of the texture matched by the re-alignment, pixels.
const REALIGN_HIGHPASS_PX: usize = 4;
/// Step of the coarse shift grid, pixels (then refined to 1 px around its best).
const COARSE_STEP_PX: usize = 2;
/// The correlation samples every this many rows and columns of a cell: a cost choice.
const NCC_SAMPLE_STEP: usize = 2;
/// Correlation handicap per pixel of shift, so that ties (no texture) keep the
/// smaller shift; far below any real difference of correlations.
const SHIFT_PENALTY: f64 = 1e-6;

/// The signed effect maps of a row after the re-alignment (toward the water
/// temperature positive), smoothed.
#[derive(Debug, Clone)]
pub(super) struct EffectMaps {
    /// The baseline's effect, baseline grey units.
    pub baseline: Array2<f32>,
    /// The inspection's effect, inspection grey units.
    pub inspection: Array2<f32>,
    /// Where both effects are measured (every run, after the shifts, films
    /// the pixel) before the smoothing carries values past the edges.
    pub filmed: Array2<bool>,
    /// The smoothing radius of both maps, pixels.
    pub r_smooth: usize,
}

/// `a - box_mean(a)`: the texture (gaps, trunks, leaf clusters) shared by every run.
fn high_pass(a: ArrayView2<'_, f32>) -> Array2<f32> {
    let m = box_mean(a, REALIGN_HIGHPASS_PX, REALIGN_HIGHPASS_PX);
    let mut out = a.to_owned();
    Zip::from(&mut out).and(&m).for_each(|o, &m| *o -= m);
    out
}

/// The integer shift `(dx, dy)` of `moving` that best matches `fixed` (normalised
/// cross-correlation of high-passed texture) over the window `xr x yr`.
fn best_shift(
    fixed: &Array2<f32>,
    moving: &Array2<f32>,
    xr: (usize, usize),
    yr: (usize, usize),
) -> (i64, i64) {
    let (h, w) = fixed.dim();
    let ncc = |dx: i64, dy: i64| -> f64 {
        let (mut sab, mut saa, mut sbb) = (0f64, 0f64, 0f64);
        for y in (yr.0..yr.1).step_by(NCC_SAMPLE_STEP) {
            let my = y as i64 + dy;
            if my < 0 || my >= h as i64 {
                continue;
            }
            for x in (xr.0..xr.1).step_by(NCC_SAMPLE_STEP) {
                let mx = x as i64 + dx;
                if mx < 0 || mx >= w as i64 {
                    continue;
                }
                let a = f64::from(fixed[(y, x)]);
                let b = f64::from(moving[(my as usize, mx as usize)]);
                if a.is_finite() && b.is_finite() {
                    sab += a * b;
                    saa += a * a;
                    sbb += b * b;
                }
            }
        }
        if saa > 0.0 && sbb > 0.0 {
            sab / (saa * sbb).sqrt() - SHIFT_PENALTY * (dx.abs() + dy.abs()) as f64
        } else {
            f64::MIN
        }
    };
    let mut best = (f64::MIN, (0i64, 0i64));
    for dy in (-REALIGN_MAX_PX..=REALIGN_MAX_PX).step_by(COARSE_STEP_PX) {
        for dx in (-REALIGN_MAX_PX..=REALIGN_MAX_PX).step_by(COARSE_STEP_PX) {
            let v = ncc(dx, dy);
            if v > best.0 {
                best = (v, (dx, dy));
            }
        }
    }
    let (cx, cy) = best.1;
    for dy in cy - 1..=cy + 1 {
        for dx in cx - 1..=cx + 1 {
            let v = ncc(dx, dy);
            if v > best.0 {
                best = (v, (dx, dy));
            }
        }
    }
    best.1
}

/// The cell `xa..xb` of the emitter at column `xc` (half width
/// `half_cell_px`), clipped to `w` columns; `None` when empty.
fn cell(xc: f64, half_cell_px: f64, w: usize) -> Option<(usize, usize)> {
    let xa = (xc - half_cell_px).max(0.0) as usize;
    let xb = ((xc + half_cell_px).max(0.0) as usize).min(w);
    (xa < xb).then_some((xa, xb))
}

/// The baseline and inspection effect maps rebuilt cell by cell (one cell per
/// emitter at the columns `xs`) with the baseline and clear runs shifted to
/// best match the inspection locally over the panorama rows `rows`, then
/// smoothed over `r_smooth` pixels and signed by `s` (toward the water
/// temperature positive). Columns outside every cell keep no shift.
pub(super) fn realign(
    input: &RowInput<'_>,
    effects: &RowEffects,
    s: f32,
    xs: &[f64],
    half_cell_px: f64,
    rows: (usize, usize),
    r_smooth: usize,
) -> EffectMaps {
    let (h, w) = input.inspection.dim();
    let mut d_b = effects.d_baseline.clone();
    let mut d_i = effects.d_inspection.clone();
    let cells = || {
        xs.iter()
            .filter_map(move |&xc| cell(xc, half_cell_px, w))
            .filter(move |_| rows.0 < rows.1)
    };
    match (input.clear, &effects.dry_level) {
        (Some(clear), _) => {
            let hp_i = high_pass(input.inspection);
            let hp_b = high_pass(input.baseline);
            let hp_c = high_pass(clear);
            let (mb, mi) = (effects.map_baseline, effects.map_inspection);
            let at = |a: &ArrayView2<'_, f32>, y: i64, x: i64| -> f32 {
                if y < 0 || x < 0 || y >= h as i64 || x >= w as i64 {
                    f32::NAN
                } else {
                    a[(y as usize, x as usize)]
                }
            };
            for (xa, xb) in cells() {
                let sb = best_shift(&hp_i, &hp_b, (xa, xb), rows);
                let sc = best_shift(&hp_i, &hp_c, (xa, xb), rows);
                for y in 0..h {
                    let (ob, oi) = effects.offset_at(y);
                    for x in xa..xb {
                        let (yi, xi) = (y as i64, x as i64);
                        let c = at(&clear, yi + sc.1, xi + sc.0);
                        let b = at(&input.baseline, yi + sb.1, xi + sb.0);
                        let i = input.inspection[(y, x)];
                        d_b[(y, x)] = b - mb.apply(c) - ob;
                        d_i[(y, x)] = i - mi.apply(c) - oi;
                    }
                }
            }
        }
        (None, Some(level)) => {
            // No clear run: only the baseline moves; its unsprayed level is per panorama row.
            let hp_i = high_pass(input.inspection);
            let hp_b = high_pass(input.baseline);
            for (xa, xb) in cells() {
                let (dx, dy) = best_shift(&hp_i, &hp_b, (xa, xb), rows);
                for y in 0..h {
                    let my = y as i64 + dy;
                    for x in xa..xb {
                        let mx = x as i64 + dx;
                        d_b[(y, x)] = if my < 0 || mx < 0 || my >= h as i64 || mx >= w as i64 {
                            f32::NAN
                        } else {
                            input.baseline[(my as usize, mx as usize)] - level[my as usize]
                        };
                    }
                }
            }
        }
        (None, None) => {}
    }
    let mut filmed = Array2::from_elem((h, w), false);
    Zip::from(&mut filmed)
        .and(&d_b)
        .and(&d_i)
        .for_each(|f, b, i| *f = b.is_finite() && i.is_finite());
    EffectMaps {
        baseline: box_mean(d_b.view(), r_smooth, r_smooth).mapv(|v| s * v),
        inspection: box_mean(d_i.view(), r_smooth, r_smooth).mapv(|v| s * v),
        filmed,
        r_smooth,
    }
}
