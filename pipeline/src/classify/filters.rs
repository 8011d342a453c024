//! Small numeric helpers of the classifier: NaN-aware box means, robust
//! statistics and a robust straight-line fit.
//!
//! Written by hand because they are a few lines each and must treat NaN
//! (uncovered panorama pixels) as missing, which imageproc's filters do not.

use ndarray::{Array2, ArrayView2};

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

/// The `q` quantile (0..1) of `v` (reordered in place); `None` when empty.
pub fn quantile(v: &mut [f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = ((q.clamp(0.0, 1.0)) * (v.len() - 1) as f64).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    Some(*x)
}

/// Median of `v` (reordered in place); `None` when empty.
pub fn median(v: &mut [f64]) -> Option<f64> {
    quantile(v, 0.5)
}

/// Median absolute deviation from the median, scaled to a normal standard deviation.
pub fn mad_sigma(v: &[f64]) -> Option<f64> {
    let mut c = v.to_vec();
    let m = median(&mut c)?;
    let mut d: Vec<f64> = v.iter().map(|x| (x - m).abs()).collect();
    median(&mut d).map(|x| 1.4826 * x)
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
    const TUKEY_C: f64 = 4.685;
    let (mut a, mut b) = init;
    let mut sigma = 0.0;
    for _ in 0..iterations.max(1) {
        let r: Vec<f64> = x.iter().zip(y).map(|(xi, yi)| yi - (a * xi + b)).collect();
        sigma = mad_sigma(&r)?.max(1e-9);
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
        if sw <= 0.0 || den.abs() < 1e-12 * sw * sw.max(1.0) {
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
    fn quantiles() {
        let mut v = vec![5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(median(&mut v), Some(3.0));
        assert_eq!(quantile(&mut v, 0.0), Some(1.0));
        assert_eq!(quantile(&mut v, 1.0), Some(5.0));
        assert_eq!(median(&mut []), None);
    }
}
