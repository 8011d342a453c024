//! The unsprayed reference of a row flown without a clear run, estimated from
//! the baseline itself.
//!
//! # Physics
//! Along the row, at any height, the baseline's canopy temperature is the dry
//! canopy temperature pulled toward the water temperature in proportion to the
//! wetting, and the wetting follows the emitters: a flat-topped profile
//! `exp(-(|dx| / profile_width_ft)^4)` around every unit (product knowledge in
//! [`ZoneGeometry`]). It is strongest in front of a unit, a third of that
//! half-way between two units, and nothing beyond the reach of the outermost
//! units. So each panorama row of the baseline is fitted as
//! `B(x) = V + A P(x)` with `P` the summed profiles of the row's units: `V` is
//! that row's unsprayed canopy level (the clear run's role) and the sign of `A`
//! the spray's grey direction. The canopy between the wetting peaks and any
//! canopy the panorama shows beyond the row's emitters carry the fit; gaps,
//! trunks, poles and lines are outliers of the robust (Tukey) fit.
//!
//! The inspection is mapped into the baseline's grey units on the sky and
//! ground rows (never wet), exactly as the clear run would be, so the
//! classifier then sees the same quantities as with a clear run:
//! `baseline - V` and `inspection - mapped V`.

use ndarray::ArrayView2;
use orchard_common::stats::{Quantile::NearestRank, median};

use super::filters::robust_line;
use super::{
    MIN_COVERED_ROWS, SAMPLE_COLUMNS, ZoneGeometry, covered_rows, middle_rows, radius_px,
    wetting_profile,
};

/// How far the row's emitter comb is shifted to find the wetting pattern, feet.
const COMB_SEARCH_FT: f64 = 1.5;
/// Step of that shift, feet.
const COMB_STEP_FT: f64 = 0.1;
/// Relative scale errors of the stitch searched for the comb (± this, in
/// [`COMB_SCALE_STEPS`] steps either side).
const COMB_SCALE_RANGE: f64 = 0.03;
/// Steps of the comb's scale search on either side of the manifest scale.
const COMB_SCALE_STEPS: i32 = 10;
/// A unit's wetting reaches this many profile widths (beyond it the
/// profile is below 1e-6 of its peak).
const COMB_REACH_WIDTHS: f64 = 2.0;
/// Variance below which a least-squares line's abscissa counts as constant
/// (a numerical guard: the comb varies between 0 and 1).
const MIN_SXX: f64 = 1e-12;
/// Below this correlation with the emitter comb the baseline shows no wetting
/// pattern to fit (sprayed rows rendered or simulated: 0.87 and more).
const MIN_COMB_CORRELATION: f64 = 0.5;
/// Fewest usable columns for one panorama row's fit.
const MIN_ROW_POINTS: usize = 30;
/// Half height of the running median that smooths the per-row levels, feet.
const LEVEL_SMOOTH_FT: f64 = 0.25;
/// Iterations of the robust per-row fit.
const FIT_ITERATIONS: usize = 8;

/// The unsprayed reference of a row estimated from its baseline.
#[derive(Debug, Clone)]
pub(crate) struct DryReference {
    /// Unsprayed grey level of each panorama row, baseline units (NaN: none).
    pub level: Vec<f32>,
    /// Correlation of the baseline's along-row profile with the emitter comb
    /// (signed: + when the spray made the canopy brighter).
    pub comb_correlation: f64,
}

/// The summed along-row wetting profiles of units at `units_px`, capped at 1.
pub(crate) fn comb(geo: ZoneGeometry, ft_per_px: f64, units_px: &[f64], x_px: f64) -> f64 {
    let width_px = geo.profile_width_ft / ft_per_px;
    let reach_px = COMB_REACH_WIDTHS * width_px;
    let lo = units_px.partition_point(|&u| u < x_px - reach_px);
    let sum: f64 = units_px[lo..]
        .iter()
        .take_while(|&&u| u <= x_px + reach_px)
        .map(|&u| wetting_profile((x_px - u) / width_px))
        .sum();
    sum.min(1.0)
}

/// Pearson correlation of `a` with `b` over the pairs where both are finite.
fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let (mut n, mut sa, mut sb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        if x.is_finite() && y.is_finite() {
            n += 1.0;
            sa += x;
            sb += y;
        }
    }
    if n < 3.0 {
        return 0.0;
    }
    let (ma, mb) = (sa / n, sb / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        if x.is_finite() && y.is_finite() {
            sab += (x - ma) * (y - mb);
            saa += (x - ma) * (x - ma);
            sbb += (y - mb) * (y - mb);
        }
    }
    if saa > 0.0 && sbb > 0.0 {
        sab / (saa * sbb).sqrt()
    } else {
        0.0
    }
}

/// Estimates the unsprayed level of every panorama row of `baseline`.
///
/// `nominal_px` are the manifest's emitter columns (increasing). Returns
/// `None` when the baseline shows no along-row wetting pattern at all.
pub(crate) fn dry_reference(
    baseline: ArrayView2<'_, f32>,
    geo: ZoneGeometry,
    ft_per_px: f64,
    nominal_px: &[f64],
) -> Option<DryReference> {
    let (h, w) = baseline.dim();
    let rows = covered_rows(baseline);
    if rows.len() < MIN_COVERED_ROWS || nominal_px.is_empty() {
        return None;
    }
    let step = (w / SAMPLE_COLUMNS).max(1);
    let cols: Vec<usize> = (0..w).step_by(step).collect();
    // Along-row profile of the middle rows (canopy for sure).
    let (lo, hi) = middle_rows(&rows);
    let along: Vec<f64> = cols
        .iter()
        .map(|&x| {
            let (mut s, mut n) = (0.0, 0usize);
            for y in lo..hi {
                let v = baseline[(y, x)];
                if v.is_finite() {
                    s += f64::from(v);
                    n += 1;
                }
            }
            if n > 0 { s / n as f64 } else { f64::NAN }
        })
        .collect();
    // The comb placement (offset and scale about the middle unit) that the
    // wetting pattern follows best, either sign.
    let centre = 0.5 * (nominal_px[0] + nominal_px[nominal_px.len() - 1]);
    let n_off = (COMB_SEARCH_FT / COMB_STEP_FT).round() as i64;
    let mut best = (0.0f64, nominal_px.to_vec());
    for k_scale in -COMB_SCALE_STEPS..=COMB_SCALE_STEPS {
        let scale = 1.0 + COMB_SCALE_RANGE * f64::from(k_scale) / f64::from(COMB_SCALE_STEPS);
        for k_off in -n_off..=n_off {
            let off = k_off as f64 * COMB_STEP_FT / ft_per_px;
            let units: Vec<f64> = nominal_px
                .iter()
                .map(|&x| centre + scale * (x - centre) + off)
                .collect();
            let p: Vec<f64> = cols
                .iter()
                .map(|&x| comb(geo, ft_per_px, &units, x as f64))
                .collect();
            let r = correlation(&p, &along);
            if r.abs() > best.0.abs() {
                best = (r, units);
            }
        }
    }
    let (comb_correlation, units_px) = best;
    if comb_correlation.abs() < MIN_COMB_CORRELATION {
        return None;
    }
    let p: Vec<f64> = cols
        .iter()
        .map(|&x| comb(geo, ft_per_px, &units_px, x as f64))
        .collect();
    // Per panorama row: robust fit B = V + A P.
    let raw: Vec<f64> = (0..h)
        .map(|y| {
            let (mut xs, mut ys) = (Vec::new(), Vec::new());
            for (k, &x) in cols.iter().enumerate() {
                let v = baseline[(y, x)];
                if v.is_finite() {
                    xs.push(p[k]);
                    ys.push(f64::from(v));
                }
            }
            if xs.len() < MIN_ROW_POINTS {
                return f64::NAN;
            }
            let init = least_squares(&xs, &ys);
            robust_line(&xs, &ys, init, FIT_ITERATIONS).map_or(f64::NAN, |f| f.intercept)
        })
        .collect();
    let r = radius_px(LEVEL_SMOOTH_FT, ft_per_px);
    let level: Vec<f32> = (0..h)
        .map(|y| {
            if !raw[y].is_finite() {
                return f32::NAN;
            }
            let (a, b) = (y.saturating_sub(r), (y + r + 1).min(h));
            let mut v: Vec<f64> = raw[a..b]
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .collect();
            median(&mut v, NearestRank).map_or(f32::NAN, |m| m as f32)
        })
        .collect();
    Some(DryReference {
        level,
        comb_correlation,
    })
}

/// Ordinary least-squares line `(slope, intercept)`, `(0, mean)` when `x` is constant.
fn least_squares(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx > MIN_SXX {
        let a = sxy / sxx;
        (a, my - a * mx)
    } else {
        (0.0, my)
    }
}
