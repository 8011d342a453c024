//! Order statistics: quantiles and medians of samples.
//!
//! # Method
//! Selection, not sorting: [`quantile`] reorders the slice in place with
//! `select_nth_unstable_by` (introselect, O(n) expected), ordering with
//! `f64::total_cmp` so a NaN can never panic the comparison. Three definitions are
//! offered, because the workspace uses each:
//!
//! - [`Quantile::NearestRank`]: the sample at rank `round(q (n - 1))` (Hyndman and
//!   Fan's definition 3 family). The result is always one of the samples, which is
//!   what the image code wants (a percentile stretch maps an actual pixel to 0/255)
//!   and is robust for the classifier's noise estimates. Its median of an even
//!   number of samples is the upper middle one.
//! - [`Quantile::Linear`]: linear interpolation between the order statistics at
//!   `q (n - 1)` (Hyndman and Fan's definition 7, the default of R, NumPy and
//!   Excel's `PERCENTILE.INC`). Its median of an even sample is the mean of the
//!   two middle values, as a textbook median.
//! - [`Quantile::LowerRank`]: the sample at rank `floor(q (n - 1))`, never above
//!   the interpolated value; the panorama's display range uses it (its 0.5 % and
//!   99.5 % clip points, pinned by the golden mosaic digests).
//!
//! Hand-written (a few lines over `select_nth_unstable_by`) because no maintained
//! crate offers in-place, allocation-free selection quantiles over `f64` with a
//! defined NaN order; `statrs` copies into its own `Data` type and sorts.
//!
//! NaN handling: [`quantile`] treats NaN as an ordinary value that sorts above
//! `+inf` (positive NaN) or below `-inf` (negative NaN), as `total_cmp` does;
//! callers whose data marks missing values with NaN use [`finite_quantile`],
//! which skips every non-finite value.

/// Which definition of the sample quantile to use (see the module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Quantile {
    /// The sample at rank `round(q (n - 1))`.
    #[default]
    NearestRank,
    /// Linear interpolation between the samples at ranks `floor` and `ceil` of `q (n - 1)`.
    Linear,
    /// The sample at rank `floor(q (n - 1))`.
    LowerRank,
}

/// The `q` quantile (`q` clamped to 0..=1) of `v` by `method`, reordering `v`
/// in place; `None` when `v` is empty.
///
/// ```
/// use orchard_common::stats::{Quantile, quantile};
/// let mut v = [4.0, 1.0, 3.0, 2.0];
/// assert_eq!(quantile(&mut v, 0.5, Quantile::NearestRank), Some(3.0));
/// assert_eq!(quantile(&mut v, 0.5, Quantile::Linear), Some(2.5));
/// assert_eq!(quantile(&mut v, 1.0, Quantile::Linear), Some(4.0));
/// assert_eq!(quantile(&mut [], 0.5, Quantile::Linear), None);
/// ```
pub fn quantile(v: &mut [f64], q: f64, method: Quantile) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    // A NaN q would make every rank meaningless; treat it as the median.
    let q = if q.is_nan() { 0.5 } else { q.clamp(0.0, 1.0) };
    let pos = q * (v.len() - 1) as f64;
    match method {
        Quantile::NearestRank | Quantile::LowerRank => {
            let k = if method == Quantile::NearestRank {
                pos.round()
            } else {
                pos.floor()
            };
            let k = (k as usize).min(v.len() - 1);
            let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
            Some(*x)
        }
        Quantile::Linear => {
            let lo = (pos.floor() as usize).min(v.len() - 1);
            let frac = pos - lo as f64;
            let (_, x, above) = v.select_nth_unstable_by(lo, f64::total_cmp);
            let x = *x;
            if frac == 0.0 || above.is_empty() {
                return Some(x);
            }
            // The next order statistic is the smallest of the part above `lo`.
            let next = above.iter().copied().min_by(f64::total_cmp).unwrap_or(x);
            Some(x + frac * (next - x))
        }
    }
}

/// The median of `v` by `method`, reordering `v` in place; `None` when empty.
///
/// ```
/// use orchard_common::stats::{Quantile, median};
/// assert_eq!(median(&mut [5.0, 1.0, 3.0], Quantile::NearestRank), Some(3.0));
/// assert_eq!(median(&mut [1.0, 2.0], Quantile::Linear), Some(1.5));
/// ```
pub fn median(v: &mut [f64], method: Quantile) -> Option<f64> {
    quantile(v, 0.5, method)
}

/// The `q` quantile of the finite values in `values` (NaN and infinities, the
/// missing-data markers of panoramas, are skipped); `None` when none is finite.
///
/// Collects the finite values into a new vector, so the input is untouched.
///
/// ```
/// use orchard_common::stats::{Quantile, finite_quantile};
/// let px = [f64::NAN, 2.0, 8.0, f64::INFINITY, 4.0];
/// assert_eq!(finite_quantile(px.iter().copied(), 0.5, Quantile::NearestRank), Some(4.0));
/// assert_eq!(finite_quantile([f64::NAN].into_iter(), 0.5, Quantile::Linear), None);
/// ```
pub fn finite_quantile(values: impl Iterator<Item = f64>, q: f64, method: Quantile) -> Option<f64> {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    quantile(&mut v, q, method)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The naive reference: sort a copy, then index or interpolate.
    fn naive(v: &[f64], q: f64, method: Quantile) -> Option<f64> {
        if v.is_empty() {
            return None;
        }
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let pos = q.clamp(0.0, 1.0) * (s.len() - 1) as f64;
        Some(match method {
            Quantile::NearestRank => s[pos.round() as usize],
            Quantile::LowerRank => s[pos.floor() as usize],
            Quantile::Linear => {
                let lo = pos.floor() as usize;
                let hi = pos.ceil() as usize;
                s[lo] + (pos - lo as f64) * (s[hi] - s[lo])
            }
        })
    }

    #[test]
    fn known_values() {
        // Definition 7 by hand, position q (n - 1) over [15, 20, 35, 40, 50]:
        // q 0.05 -> 0.2: 15 + 0.2 * 5 = 16; q 0.3 -> 1.2: 20 + 0.2 * 15 = 23;
        // q 0.4 -> 1.6: 20 + 0.6 * 15 = 29; q 0.5 -> 2: 35; q 1 -> 4: 50
        // (the same as R's quantile(x, type = 7) and NumPy's default).
        let data = [15.0, 20.0, 35.0, 40.0, 50.0];
        for (q, want) in [
            (0.05, 16.0),
            (0.30, 23.0),
            (0.40, 29.0),
            (0.50, 35.0),
            (1.0, 50.0),
        ] {
            let got = quantile(&mut data.clone(), q, Quantile::Linear);
            assert!(
                got.is_some_and(|g| (g - want).abs() < 1e-12),
                "q {q}: {got:?}"
            );
        }
        // Nearest rank: round(0.4 * 4) = 2 -> 35; round(0.3 * 4) = 1 -> 20.
        assert_eq!(
            quantile(&mut data.clone(), 0.4, Quantile::NearestRank),
            Some(35.0)
        );
        assert_eq!(
            quantile(&mut data.clone(), 0.3, Quantile::NearestRank),
            Some(20.0)
        );
        // Out-of-range and NaN q.
        assert_eq!(
            quantile(&mut data.clone(), 7.0, Quantile::Linear),
            Some(50.0)
        );
        assert_eq!(
            quantile(&mut data.clone(), -1.0, Quantile::NearestRank),
            Some(15.0)
        );
        assert_eq!(
            quantile(&mut data.clone(), f64::NAN, Quantile::Linear),
            Some(35.0)
        );
    }

    #[test]
    fn nan_never_panics_and_sorts_last() {
        let mut v = [f64::NAN, 1.0, 2.0];
        assert_eq!(quantile(&mut v, 0.0, Quantile::NearestRank), Some(1.0));
        assert!(quantile(&mut v, 1.0, Quantile::NearestRank).is_some_and(f64::is_nan));
        let px = [f64::NAN, f64::NEG_INFINITY, 3.0];
        assert_eq!(
            finite_quantile(px.iter().copied(), 0.9, Quantile::Linear),
            Some(3.0)
        );
    }

    proptest! {
        #[test]
        fn matches_sorting(
            v in proptest::collection::vec(-1e6f64..1e6, 1..200),
            q in 0.0f64..=1.0,
        ) {
            for method in [Quantile::NearestRank, Quantile::Linear, Quantile::LowerRank] {
                let got = quantile(&mut v.clone(), q, method);
                let want = naive(&v, q, method);
                prop_assert_eq!(got, want);
            }
        }

        #[test]
        fn finite_matches_filtered_sort(
            v in proptest::collection::vec(
                prop_oneof![4 => -1e3f64..1e3, 1 => Just(f64::NAN), 1 => Just(f64::INFINITY)],
                0..100,
            ),
            q in 0.0f64..=1.0,
        ) {
            let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
            let got = finite_quantile(v.iter().copied(), q, Quantile::NearestRank);
            prop_assert_eq!(got, naive(&finite, q, Quantile::NearestRank));
        }
    }
}
