//! Small numeric helpers of the classifier: NaN-aware box means, a robust
//! spread and a robust straight-line fit.
//!
//! Written by hand because they are a few lines each and must treat NaN
//! (uncovered panorama pixels) as missing, which imageproc's filters do not
//! (its `box_filter` works on integer images and has no notion of a missing
//! pixel). Medians and quantiles come from [`orchard_common::stats`].

use ndarray::{Array2, ArrayView2};
use orchard_common::stats::{Quantile::NearestRank, median};

/// A normal distribution's standard deviation is this many times its median
/// absolute deviation: `1 / Phi^-1(3/4)`.
const MAD_TO_SIGMA: f64 = 1.4826;
/// Tukey's biweight tuning constant: 95 % efficiency at the normal distribution.
const TUKEY_C: f64 = 4.685;
/// Floor of the residuals' robust sigma (a numerical guard for exact fits).
const MIN_SIGMA: f64 = 1e-9;
/// The weighted normal equations are singular below this relative determinant.
const SINGULAR_REL: f64 = 1e-12;

/// Mean of the finite values in the `(2 ry + 1) x (2 rx + 1)` box around every
/// pixel (NaN where the box has none), through summed-area tables.
pub fn box_mean(a: ArrayView2<'_, f32>, rx: usize, ry: usize) -> Array2<f32> {
    let (h, w) = a.dim();
    let mut sum = vec![0f64; (h + 1) * (w + 1)];
    let mut cnt = vec![0u32; (h + 1) * (w + 1)];
    let idx = |y: usize, x: usize| y * (w + 1) + x;
    for y in 0..h {
        let (mut rs, mut rc) = (0f64, 0u32);
        for x in 0..w {
            let v = a[(y, x)];
            if v.is_finite() {
                rs += f64::from(v);
                rc += 1;
            }
            sum[idx(y + 1, x + 1)] = sum[idx(y, x + 1)] + rs;
            cnt[idx(y + 1, x + 1)] = cnt[idx(y, x + 1)] + rc;
        }
    }
    Array2::from_shape_fn((h, w), |(y, x)| {
        let (y0, y1) = (y.saturating_sub(ry), (y + ry + 1).min(h));
        let (x0, x1) = (x.saturating_sub(rx), (x + rx + 1).min(w));
        let s = sum[idx(y1, x1)] - sum[idx(y0, x1)] - sum[idx(y1, x0)] + sum[idx(y0, x0)];
        let n = (cnt[idx(y1, x1)] + cnt[idx(y0, x0)]) - (cnt[idx(y0, x1)] + cnt[idx(y1, x0)]);
        if n > 0 {
            (s / f64::from(n)) as f32
        } else {
            f32::NAN
        }
    })
}

/// Median absolute deviation from the median, scaled to a normal standard
/// deviation (nearest-rank medians); `None` when `v` is empty.
pub fn mad_sigma(v: &[f64]) -> Option<f64> {
    let mut c = v.to_vec();
    let m = median(&mut c, NearestRank)?;
    let mut d: Vec<f64> = v.iter().map(|x| (x - m).abs()).collect();
    median(&mut d, NearestRank).map(|x| MAD_TO_SIGMA * x)
}

/// A fitted line `y = slope x + intercept` and the robust spread of its residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// Slope.
    pub slope: f64,
    /// Intercept.
    pub intercept: f64,
    /// Robust standard deviation of the inlier residuals.
    pub sigma: f64,
}

/// Tukey-biweight iteratively reweighted least squares of `y` on `x`, started
/// from `init`. Points further than ~4.7 robust sigmas from the line get no weight.
pub fn robust_line(x: &[f64], y: &[f64], init: (f64, f64), iterations: usize) -> Option<LineFit> {
    let (mut a, mut b) = init;
    let mut sigma = 0.0;
    for _ in 0..iterations.max(1) {
        let r: Vec<f64> = x.iter().zip(y).map(|(xi, yi)| yi - (a * xi + b)).collect();
        sigma = mad_sigma(&r)?.max(MIN_SIGMA);
        let c = TUKEY_C * sigma;
        let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for ((xi, yi), ri) in x.iter().zip(y).zip(&r) {
            let u = ri / c;
            if u.abs() >= 1.0 {
                continue;
            }
            let wgt = (1.0 - u * u).powi(2);
            sw += wgt;
            sx += wgt * xi;
            sy += wgt * yi;
            sxx += wgt * xi * xi;
            sxy += wgt * xi * yi;
        }
        let den = sw * sxx - sx * sx;
        if sw <= 0.0 || den.abs() < SINGULAR_REL * sw * sw.max(1.0) {
            break;
        }
        a = (sw * sxy - sx * sy) / den;
        b = (sy - a * sx) / sw;
    }
    (a.is_finite() && b.is_finite()).then_some(LineFit {
        slope: a,
        intercept: b,
        sigma,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_mean_skips_nan() {
        let a = Array2::from_shape_vec((1, 4), vec![1.0, f32::NAN, 3.0, 5.0]).expect("shape");
        let m = box_mean(a.view(), 1, 0);
        assert_eq!(m[(0, 0)], 1.0);
        assert_eq!(m[(0, 1)], 2.0);
        assert_eq!(m[(0, 2)], 4.0);
        assert_eq!(m[(0, 3)], 4.0);
    }

    #[test]
    fn robust_line_ignores_outliers() {
        let x: Vec<f64> = (0..100).map(f64::from).collect();
        let mut y: Vec<f64> = x
            .iter()
            .map(|v| 2.0 * v + 1.0 + 0.01 * (v * 7.0).sin())
            .collect();
        for v in y.iter_mut().skip(60).take(30) {
            *v += 50.0;
        }
        let f = robust_line(&x, &y, (1.9, 3.0), 20).expect("fit");
        approx::assert_relative_eq!(f.slope, 2.0, epsilon = 1e-2);
        approx::assert_relative_eq!(f.intercept, 1.0, epsilon = 0.2);
    }

    #[test]
    fn mad_sigma_of_known_samples() {
        // Median 3, absolute deviations [2, 1, 0, 1, 2] -> MAD 1.
        assert_eq!(mad_sigma(&[5.0, 1.0, 3.0, 2.0, 4.0]), Some(MAD_TO_SIGMA));
        assert_eq!(mad_sigma(&[7.0; 4]), Some(0.0));
        assert_eq!(mad_sigma(&[]), None);
    }
}

/// Property tests of the filters against naive implementations.
#[cfg(test)]
mod proptests {
    use super::*;
    use proptest::prelude::*;

    /// The box mean by its definition: every box summed pixel by pixel, O(n r^2).
    fn naive_box_mean(a: &Array2<f32>, rx: usize, ry: usize) -> Array2<f32> {
        let (h, w) = a.dim();
        Array2::from_shape_fn((h, w), |(y, x)| {
            let (mut sum, mut n) = (0f64, 0u32);
            for yy in y.saturating_sub(ry)..=(y + ry).min(h - 1) {
                for xx in x.saturating_sub(rx)..=(x + rx).min(w - 1) {
                    let v = a[(yy, xx)];
                    if v.is_finite() {
                        sum += f64::from(v);
                        n += 1;
                    }
                }
            }
            if n > 0 {
                (sum / f64::from(n)) as f32
            } else {
                f32::NAN
            }
        })
    }

    /// The nearest-rank median by sorting a copy.
    fn naive_median(v: &[f64]) -> f64 {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        s[((s.len() - 1) as f64 * 0.5).round() as usize]
    }

    /// A small image with NaN holes (about one pixel in four), the
    /// uncovered panorama pixels, and now and then an infinity.
    fn image_with_holes() -> impl Strategy<Value = Array2<f32>> {
        (1usize..9, 1usize..9).prop_flat_map(|(h, w)| {
            proptest::collection::vec(
                prop_oneof![
                    6 => -100f32..100f32,
                    2 => Just(f32::NAN),
                    1 => Just(f32::INFINITY),
                ],
                h * w,
            )
            .prop_map(move |v| Array2::from_shape_vec((h, w), v).expect("h x w values"))
        })
    }

    proptest! {
        #[test]
        fn box_mean_matches_the_naive_sum(a in image_with_holes(), rx in 0usize..5, ry in 0usize..5) {
            let got = box_mean(a.view(), rx, ry);
            let want = naive_box_mean(&a, rx, ry);
            prop_assert_eq!(got.dim(), want.dim());
            for ((idx, g), w) in got.indexed_iter().zip(want.iter()) {
                if w.is_nan() {
                    prop_assert!(g.is_nan(), "{:?}: {} where no finite pixel", idx, g);
                } else {
                    // The summed-area differences round in f64; the result is f32.
                    prop_assert!((g - w).abs() <= 1e-4 * w.abs().max(1.0), "{:?}: {} vs {}", idx, g, w);
                }
            }
        }

        #[test]
        fn mad_sigma_matches_the_sorted_definition(v in proptest::collection::vec(-1e3f64..1e3, 0..40)) {
            let got = mad_sigma(&v);
            if v.is_empty() {
                prop_assert_eq!(got, None);
            } else {
                let m = naive_median(&v);
                let dev: Vec<f64> = v.iter().map(|x| (x - m).abs()).collect();
                prop_assert_eq!(got, Some(MAD_TO_SIGMA * naive_median(&dev)));
            }
        }

        /// Points exactly on a line, the fit started from a line through the
        /// middle point with a wrong slope (as the callers start it from the
        /// manifest's or the anchors' line): the line itself comes back.
        #[test]
        fn robust_line_recovers_an_exact_line(
            n in 4usize..40,
            slope in -5f64..5.0,
            intercept in -50f64..50.0,
            ds in -0.5f64..0.5,
        ) {
            let x: Vec<f64> = (0..n).map(|i| i as f64 * 0.7 - 3.0).collect();
            let y: Vec<f64> = x.iter().map(|v| slope * v + intercept).collect();
            let x_mid = x[n / 2];
            let f = robust_line(&x, &y, (slope + ds, intercept - ds * x_mid), 10);
            prop_assert!(f.is_some());
            let f = f.expect("checked");
            prop_assert!((f.slope - slope).abs() <= 1e-6 * slope.abs().max(1.0), "{:?}", f);
            prop_assert!((f.intercept - intercept).abs() <= 1e-6 * intercept.abs().max(1.0), "{:?}", f);
        }
    }
}
