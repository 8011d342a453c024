//! Stage 2: the sprayed canopy band, from the baseline's row medians.
//!
//! # Method
//! The median of the baseline's (smoothed, water-positive) effect across
//! each panorama row, smoothed again over about a foot of height, peaks in
//! the canopy the spray reaches; sky, ground, gaps and poles show none. The
//! band is the longest run of rows above [`CANOPY_BAND_FRAC`] of that peak.
//! Heights in feet are placed from the band's middle ([`CANOPY_MID_FT`]).

use ndarray::Array2;
use orchard_common::stats::{Quantile::NearestRank, median};
use orchard_formats::Zone;

use super::effects::RowEffects;
use super::{RowInput, TINY, radius_px};

/// Height of the middle of the visibly sprayed canopy band, feet (canopy
/// roughly 1.5..10.3 ft where the spray shows).
pub(super) const CANOPY_MID_FT: f64 = 5.9;
/// The canopy band is where the baseline's row-median effect exceeds this
/// fraction of its maximum.
const CANOPY_BAND_FRAC: f64 = 0.3;
/// The canopy band's effect must exceed the anchor fit's noise this many times.
const MIN_BAND_SNR: f64 = 0.5;
/// The row medians sample at most about this many columns (a stride beyond):
/// a cost bound, not a physical figure.
const BAND_SAMPLE_COLUMNS: usize = 800;
/// Half height of the running mean over the row medians, feet: about a foot
/// in all, so thin lines (the water line) do not set the peak.
const PROFILE_SMOOTH_FT: f64 = 0.5;
/// Band heights outside this range get a warning (the expected band is about
/// 9 ft of canopy, `CANOPY_MID_FT` in its middle), feet.
const PLAUSIBLE_BAND_FT: std::ops::Range<f64> = 4.0..14.0;

/// Why a row has no canopy band to judge (the baseline shows no spray), with
/// what to do: the row is `not_judgeable`.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct NoBand(pub String);

/// Vertical layout found from the baseline effect: panorama rows of the canopy band.
#[derive(Debug, Clone, Copy)]
pub(super) struct Band {
    /// Panorama row of the band's top.
    pub top_px: f64,
    /// Panorama row just below the band's bottom.
    pub bottom_px: f64,
    /// Feet per panorama pixel.
    pub ft_per_px: f64,
    /// Rows of the panorama.
    pub panorama_rows: usize,
}

impl Band {
    /// The canopy band of a row from the baseline's smoothed, water-positive
    /// effect `eb`.
    ///
    /// # Errors
    /// [`NoBand`] (why, and what to do) when the baseline shows no spray effect.
    pub fn find(
        input: &RowInput<'_>,
        effects: &RowEffects,
        eb: &Array2<f32>,
    ) -> Result<Self, NoBand> {
        let fpp = input.ft_per_px;
        let (h, w) = input.inspection.dim();
        let col_step = (w / BAND_SAMPLE_COLUMNS).max(1);
        let profile: Vec<f64> = (0..h)
            .map(|y| {
                let mut v: Vec<f64> = (0..w)
                    .step_by(col_step)
                    .map(|x| f64::from(eb[(y, x)]))
                    .filter(|v| v.is_finite())
                    .collect();
                median(&mut v, NearestRank).unwrap_or(f64::NAN)
            })
            .collect();
        let profile = running_mean(&profile, radius_px(PROFILE_SMOOTH_FT, fpp));
        let peak = profile
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(f64::MIN, f64::max);
        let band_ok = peak > MIN_BAND_SNR * effects.noise_baseline.max(TINY) && peak > 0.0;
        if !band_ok {
            return Err(NoBand(
                if effects.is_fallback() {
                    "no clear run, and the baseline shows no spray effect against its estimated \
                     unsprayed canopy: check that the baseline was sprayed, fly the clear run \
                     (spray off) and inspect again"
                } else {
                    "the baseline shows no spray effect against the clear run: check that the \
                     baseline was sprayed and the clear run was not, or fly again on a hotter, \
                     drier afternoon"
                }
                .to_string(),
            ));
        }
        let (top, bottom) = longest_run_above(&profile, CANOPY_BAND_FRAC * peak);
        Ok(Self {
            top_px: top as f64,
            bottom_px: bottom as f64,
            ft_per_px: fpp,
            panorama_rows: h,
        })
    }

    /// Panorama row of height `h_ft`.
    pub fn y(&self, h_ft: f64) -> f64 {
        0.5 * (self.top_px + self.bottom_px) - (h_ft - CANOPY_MID_FT) / self.ft_per_px
    }

    /// Height of panorama row `y_px`, feet.
    pub fn height_ft(&self, y_px: f64) -> f64 {
        CANOPY_MID_FT - (y_px - 0.5 * (self.top_px + self.bottom_px)) * self.ft_per_px
    }

    /// [`Band::y`] clamped to the panorama's rows.
    pub fn row_of(&self, h_ft: f64) -> f64 {
        self.y(h_ft).clamp(0.0, (self.panorama_rows - 1) as f64)
    }

    /// The band's panorama rows `top..bottom`, clipped to the panorama.
    pub fn rows_px(&self) -> (usize, usize) {
        (
            self.top_px as usize,
            (self.bottom_px as usize).min(self.panorama_rows),
        )
    }

    /// The band's height, feet.
    pub fn tall_ft(&self) -> f64 {
        (self.bottom_px - self.top_px) * self.ft_per_px
    }

    /// A warning when the band's height is implausible (a wrong standoff).
    pub fn height_warning(&self) -> Option<String> {
        let band_ft = self.tall_ft();
        (!PLAUSIBLE_BAND_FT.contains(&band_ft)).then(|| {
            format!(
                "the sprayed canopy band is {band_ft:.1} ft tall (expected about 9 ft): check standoff_ft"
            )
        })
    }

    /// Panorama rows (top, bottom) of a fault zone (`split_ft`: the
    /// emitter type's upper/lower split); the whole band otherwise.
    pub fn zone_rows(&self, zone: Option<Zone>, split_ft: Option<f64>) -> (f64, f64) {
        let (top, bot) = (self.top_px, self.bottom_px);
        match (zone, split_ft) {
            (Some(Zone::Upper), Some(sp)) => (top, self.y(sp)),
            (Some(Zone::Lower), Some(sp)) => (self.y(sp), bot),
            _ => (top, bot),
        }
    }
}

/// Mean of the finite values of `v` within `r` of every index (NaN where none).
fn running_mean(v: &[f64], r: usize) -> Vec<f64> {
    let n = v.len();
    (0..n)
        .map(|y| {
            let (a, b) = (y.saturating_sub(r), (y + r + 1).min(n));
            let w: Vec<f64> = v[a..b].iter().copied().filter(|v| v.is_finite()).collect();
            if w.is_empty() {
                f64::NAN
            } else {
                w.iter().sum::<f64>() / w.len() as f64
            }
        })
        .collect()
}

/// The longest run `start..end` of indices whose value exceeds `threshold`
/// (the first one on ties; `(0, 0)` when none does).
fn longest_run_above(v: &[f64], threshold: f64) -> (usize, usize) {
    let (mut best, mut cur) = ((0usize, 0usize), None::<usize>);
    for (y, on) in v
        .iter()
        .map(|&x| x > threshold)
        .chain(std::iter::once(false))
        .enumerate()
    {
        match (on, cur) {
            (true, None) => cur = Some(y),
            (false, Some(st)) => {
                if y - st > best.1 - best.0 {
                    best = (st, y);
                }
                cur = None;
            }
            _ => {}
        }
    }
    best
}
