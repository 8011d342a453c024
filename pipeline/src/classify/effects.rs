//! Stage 1: gain normalisation and the row's spray polarity.
//!
//! # Method
//! The clear run (or, without one, the unsprayed level estimated from the
//! baseline, see [`super::noclear`]) is mapped into each sprayed run's grey
//! units by a robust line fit on the never-wet sky and ground rows; the
//! spray effect of a run is its difference from that mapped reference. The
//! sign of the baseline's effect over the middle (canopy) rows, read through
//! the palette, is the row's polarity; its size against the fit's noise is
//! the row's spray SNR and sets the polarity confidence.

use ndarray::{Array2, ArrayView2, Zip};
use orchard_common::stats::{Quantile::NearestRank, median};
use orchard_formats::{Palette, SprayPolarity};

use super::decide::MIN_JUDGEABLE_SNR;
use super::filters::{box_mean, robust_line};
use super::{
    MIN_COVERED_ROWS, RowInput, SAMPLE_COLUMNS, TINY, ZoneGeometry, bad, covered_rows, middle_rows,
    noclear,
};
use crate::Error;

/// Fraction of the covered rows at the top (sky) and bottom (ground) used as
/// never-wet anchors of the gain normalisation.
const SKY_ROWS_FRAC: f64 = 0.07;
/// See [`SKY_ROWS_FRAC`].
const GROUND_ROWS_FRAC: f64 = 0.04;
/// Fewest anchor rows at either end, whatever the fractions give.
const MIN_ANCHOR_ROWS: usize = 2;
/// A panorama row is shared by two runs when both cover at least one in this
/// many of its columns (the registered runs need not span the same heights).
const SHARED_ROW_COLUMNS_DIV: usize = 5;
/// Iterations of the robust (Tukey) anchor fit.
const ANCHOR_FIT_ITERATIONS: usize = 8;
/// Sky and ground medians of the reference closer than this (grey units)
/// leave the gain undetermined.
const MIN_ANCHOR_CONTRAST: f64 = 1e-6;
/// The polarity confidence is `1 - exp(-snr / POLARITY_SNR_SCALE)`: 0.63 at
/// three noise widths of canopy effect, 0.95 at nine.
const POLARITY_SNR_SCALE: f64 = 3.0;
/// Below this polarity confidence the baseline's spray is reported as weak.
const WEAK_EFFECT_CONFIDENCE: f64 = 0.5;
/// Without a clear run the polarity confidence is scaled by this (weaker evidence).
const FALLBACK_CONFIDENCE: f64 = 0.8;
/// ... and by this when the wetting pattern and the canopy level disagree.
const FALLBACK_DISAGREE_CONFIDENCE: f64 = 0.3;

/// A spray polarity read from one row, with how clear the evidence is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarityEstimate {
    /// Cooling or warming.
    pub polarity: SprayPolarity,
    /// 0..1: the baseline's canopy effect in units of the normalisation noise, squashed.
    pub confidence: f64,
}

/// A grey mapping from one run's units into another's: `slope * r(grey) +
/// intercept`, `r` the camera-response change between the runs, a power law
/// `FULL_SCALE_GREY (grey / FULL_SCALE_GREY)^exponent` counted from the cold
/// end of the palette (from black in white-hot, from white in black-hot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct GreyMap {
    /// Slope.
    pub slope: f32,
    /// Intercept, grey units of the target run.
    pub intercept: f32,
    /// Exponent of the response change (1: the runs differ by gain and offset only).
    pub exponent: f32,
    /// Whether grey is counted from white (black-hot palette).
    pub black_hot: bool,
}

impl GreyMap {
    /// The identity map.
    const IDENTITY: Self = Self {
        slope: 1.0,
        intercept: 0.0,
        exponent: 1.0,
        black_hot: false,
    };

    /// `grey` in the target run's units.
    pub fn apply(self, grey: f32) -> f32 {
        self.slope * response(grey, self.exponent, self.black_hot) + self.intercept
    }
}

/// Full scale of the videos' grey (8-bit).
const FULL_SCALE_GREY: f32 = 255.0;
/// Exponents of the response change searched between two runs: the camera
/// maps scene temperature to grey through a power law whose exponent its
/// automatic gain may change between runs (a few per cent up to about 15 %
/// either way, more with a strong gain); a line fit alone would then
/// misplace the mid-grey canopy by more than a weak spray's effect.
const RESPONSE_EXPONENT_RANGE: (f32, f32) = (0.8, 1.25);
/// Steps of that search (0.01 apart).
const RESPONSE_EXPONENT_STEPS: usize = 45;
/// The fitted exponent replaces 1 only when it lowers the anchor fit's noise
/// by at least this fraction: sky and ground texture alone move that noise by
/// up to 15 % between exponents on the original renderer's flights (whose
/// scores must not move), so a smaller gain is not evidence of a changed
/// response. A strong gain's response change (a `trellis` flight with
/// `--agc strong`: 40 %) passes; a normal one (11 %) does not, and such a
/// weak-spray row is then mostly not judgeable.
const RESPONSE_MIN_NOISE_GAIN: f64 = 0.2;

/// The power-law response change `r` of [`GreyMap`].
fn response(grey: f32, exponent: f32, black_hot: bool) -> f32 {
    if exponent == 1.0 {
        return grey;
    }
    let pow = |g: f32| FULL_SCALE_GREY * (g.max(0.0) / FULL_SCALE_GREY).powf(exponent);
    if black_hot {
        FULL_SCALE_GREY - pow(FULL_SCALE_GREY - grey)
    } else {
        pow(grey)
    }
}

/// The normalised spray effects of a row, shared by polarity and classification.
#[derive(Debug, Clone)]
pub struct RowEffects {
    /// `baseline - mapped clear`, baseline grey units (sign not yet applied).
    pub(super) d_baseline: Array2<f32>,
    /// `inspection - mapped clear`, inspection grey units.
    pub(super) d_inspection: Array2<f32>,
    /// Robust noise of the baseline's anchor fit, grey units.
    pub(super) noise_baseline: f64,
    /// The baseline's canopy effect in units of `noise_baseline` (the row's spray SNR).
    pub snr: f64,
    /// Clear grey -> baseline grey.
    pub(super) map_baseline: GreyMap,
    /// Clear grey -> inspection grey.
    pub(super) map_inspection: GreyMap,
    /// The row's own polarity reading.
    pub polarity: PolarityEstimate,
    /// Warnings from the normalisation.
    pub warnings: Vec<String>,
    /// Without a clear run: the unsprayed level of each panorama row estimated
    /// from the baseline (baseline units), which stands in for the clear run.
    pub(super) dry_level: Option<Vec<f32>>,
    /// Why the row's spray cannot be judged at all (a row without a clear run
    /// whose baseline shows no wetting pattern to estimate the unsprayed canopy
    /// from): the effect maps are then empty and the row is `not_judgeable`.
    pub not_judgeable: Option<String>,
    /// With a clear run: per panorama row, the unsprayed level left in the
    /// (baseline, inspection) effect maps that the row's along-row wetting
    /// pattern shows (see [`RowEffects::pattern_corrected`]), subtracted from
    /// both maps; `None`: the mapped clear run is taken as it is.
    pub(super) dry_offset: Option<(Vec<f32>, Vec<f32>)>,
}

impl RowEffects {
    /// Whether the row had no clear run and its unsprayed reference was
    /// estimated from the baseline (weaker evidence: scores are lowered).
    pub fn is_fallback(&self) -> bool {
        self.dry_level.is_some()
    }

    /// The baseline's effect smoothed over `r_smooth` pixels, toward the water
    /// temperature positive (`sign` from [`water_sign`]).
    pub(super) fn smoothed_baseline(&self, sign: f32, r_smooth: usize) -> Array2<f32> {
        box_mean(self.d_baseline.view(), r_smooth, r_smooth).mapv(|v| sign * v)
    }

    /// The unsprayed level left at panorama row `y` of the (baseline,
    /// inspection) effect maps (0 without a pattern correction).
    pub(super) fn offset_at(&self, y: usize) -> (f32, f32) {
        self.dry_offset
            .as_ref()
            .map_or((0.0, 0.0), |(b, i)| (b[y], i[y]))
    }

    /// These effects (a row with a clear run) with the unsprayed level that
    /// the mapped clear run leaves in them removed, as the row's own wetting
    /// pattern shows it; `None` when the row has no clear run, is corrected
    /// already, or either run shows no wetting pattern.
    ///
    /// # Physics
    /// The clear run is mapped into a sprayed run's grey units on sky and
    /// ground only, so a camera response that the automatic gain changed
    /// between the runs in a way the map does not model (plateau histogram
    /// equalisation: the sprayed canopy's own histogram reshapes the grey map)
    /// misplaces the mid-grey canopy by an unknown amount, which the effect
    /// maps carry as a uniform false spray effect (or hide the true one). The
    /// spray's own effect is not uniform: along the row it follows the
    /// emitters (strongest in front of a unit, about a third half-way between
    /// units). Each panorama row of an effect map is therefore fitted, exactly
    /// as the baseline of a row without a clear run is ([`noclear`]), as
    /// `level + A * comb(x)`; the level is what the mapping left, and is
    /// subtracted. A faulty emitter of the inspection is an outlier of that
    /// robust fit.
    pub(super) fn pattern_corrected(&self, input: &RowInput<'_>) -> Option<Self> {
        if self.dry_offset.is_some() || self.dry_level.is_some() || input.clear.is_none() {
            return None;
        }
        let geo = ZoneGeometry::of(input.kind);
        let nominal = input.nominal_columns();
        let fit = |d: &Array2<f32>| {
            noclear::dry_reference(d.view(), geo, input.ft_per_px, &nominal).map(|r| {
                r.level
                    .into_iter()
                    .map(|v| if v.is_finite() { v } else { 0.0 })
                    .collect::<Vec<f32>>()
            })
        };
        let off_b = fit(&self.d_baseline)?;
        let off_i = fit(&self.d_inspection)?;
        let mut out = self.clone();
        for ((y, _), v) in out.d_baseline.indexed_iter_mut() {
            *v -= off_b[y];
        }
        for ((y, _), v) in out.d_inspection.indexed_iter_mut() {
            *v -= off_i[y];
        }
        let reading = canopy_polarity(input, &out.d_baseline).ok()?;
        out.snr = reading.snr(self.noise_baseline);
        out.polarity = PolarityEstimate {
            polarity: reading.polarity,
            confidence: snr_confidence(out.snr) * FALLBACK_CONFIDENCE,
        };
        out.warnings.retain(|w| !w.starts_with(WEAK_EFFECT_PREFIX));
        out.warnings.push(format!(
            "the clear run's canopy level, mapped on sky and ground, disagreed with the \
             baseline's along-row wetting pattern (the camera's response changed between \
             the runs): the unsprayed level was taken from the pattern (canopy between the \
             emitters' wetting); baseline offset {:.1}, inspection offset {:.1} grey",
            middle_median(&off_b),
            middle_median(&off_i)
        ));
        out.warnings
            .extend(weak_effect_warning(out.polarity.confidence, out.snr));
        out.dry_offset = Some((off_b, off_i));
        Some(out)
    }
}

/// The median of the finite, non-zero values of `v`'s middle tenths (0 when none).
fn middle_median(v: &[f32]) -> f64 {
    let idx: Vec<usize> = (0..v.len()).collect();
    if idx.is_empty() {
        return 0.0;
    }
    let (lo, hi) = middle_rows(&idx);
    let mut m: Vec<f64> = v[lo..hi]
        .iter()
        .filter(|x| x.is_finite() && **x != 0.0)
        .map(|&x| f64::from(x))
        .collect();
    median(&mut m, NearestRank).unwrap_or(0.0)
}

/// A run's difference from a mapped reference run.
struct ReferenceDifference {
    /// `run - mapped reference`, the run's grey units.
    difference: Array2<f32>,
    /// Robust spread of the anchor fit's residuals, the run's grey units.
    noise: f64,
    /// Reference grey -> run grey.
    map: GreyMap,
}

/// Maps `reference` (a run never wet on sky and ground, named
/// `reference_name` in messages) into `run`'s grey units by a robust line fit
/// on the top (sky) and bottom (ground) rows; returns `run - mapped
/// reference`, the fit's noise and the map.
fn reference_difference(
    row: &str,
    what: &str,
    reference_name: &str,
    run: ArrayView2<'_, f32>,
    reference: ArrayView2<'_, f32>,
    palette: Palette,
) -> Result<ReferenceDifference, Error> {
    let black_hot = !palette.hot_is_bright();
    // Rows that both runs cover over a fair share of the row: the registered
    // runs need not span the same heights.
    let rows: Vec<usize> = (0..run.nrows())
        .filter(|&y| {
            let (r, c) = (run.row(y), reference.row(y));
            let both = r
                .iter()
                .zip(c.iter())
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .count();
            both * SHARED_ROW_COLUMNS_DIV >= run.ncols()
        })
        .collect();
    if rows.len() < MIN_COVERED_ROWS {
        return Err(bad(
            row,
            format!("the {what} and {reference_name} panoramas share too few rows"),
        ));
    }
    let n_sky = ((rows.len() as f64 * SKY_ROWS_FRAC).ceil() as usize).max(MIN_ANCHOR_ROWS);
    let n_ground = ((rows.len() as f64 * GROUND_ROWS_FRAC).ceil() as usize).max(MIN_ANCHOR_ROWS);
    let w = run.ncols();
    let step = (w / SAMPLE_COLUMNS).max(1);
    let collect = |ys: &[usize]| {
        let mut cx = Vec::new();
        let mut cy = Vec::new();
        for &y in ys {
            for x in (0..w).step_by(step) {
                let (c, r) = (reference[(y, x)], run[(y, x)]);
                if c.is_finite() && r.is_finite() {
                    cx.push(f64::from(c));
                    cy.push(f64::from(r));
                }
            }
        }
        (cx, cy)
    };
    let (sx, sy) = collect(&rows[..n_sky]);
    let (gx, gy) = collect(&rows[rows.len() - n_ground..]);
    let too_few = || {
        bad(
            row,
            format!("the {what} and {reference_name} panoramas barely overlap"),
        )
    };
    let msx = median(&mut sx.clone(), NearestRank).ok_or_else(too_few)?;
    let msy = median(&mut sy.clone(), NearestRank).ok_or_else(too_few)?;
    let mgx = median(&mut gx.clone(), NearestRank).ok_or_else(too_few)?;
    let mgy = median(&mut gy.clone(), NearestRank).ok_or_else(too_few)?;
    if (mgx - msx).abs() < MIN_ANCHOR_CONTRAST {
        return Err(bad(
            row,
            format!(
                "sky and ground look alike in the {reference_name} run; cannot normalise the {what} gain"
            ),
        ));
    }
    let (mut xs, mut ys) = (sx, sy);
    xs.extend(gx);
    ys.extend(gy);
    let fit_with = |exponent: f32| {
        let xr: Vec<f64> = xs
            .iter()
            .map(|&x| f64::from(response(x as f32, exponent, black_hot)))
            .collect();
        let (rs, rg) = (
            f64::from(response(msx as f32, exponent, black_hot)),
            f64::from(response(mgx as f32, exponent, black_hot)),
        );
        let a0 = (mgy - msy) / (rg - rs);
        let init = (a0, msy - a0 * rs);
        robust_line(&xr, &ys, init, ANCHOR_FIT_ITERATIONS).map(|f| (exponent, f))
    };
    let linear = fit_with(1.0).ok_or_else(too_few)?;
    let curved = (0..=RESPONSE_EXPONENT_STEPS)
        .map(|k| {
            let (lo, hi) = RESPONSE_EXPONENT_RANGE;
            lo + (hi - lo) * k as f32 / RESPONSE_EXPONENT_STEPS as f32
        })
        .filter_map(fit_with)
        .min_by(|a, b| a.1.sigma.total_cmp(&b.1.sigma));
    let (exponent, fit) = match curved {
        Some(c) if c.1.sigma < (1.0 - RESPONSE_MIN_NOISE_GAIN) * linear.1.sigma => c,
        _ => linear,
    };
    let map = GreyMap {
        slope: fit.slope as f32,
        intercept: fit.intercept as f32,
        exponent,
        black_hot,
    };
    let mut difference = Array2::<f32>::from_elem(run.dim(), f32::NAN);
    Zip::from(&mut difference)
        .and(&run)
        .and(&reference)
        .for_each(|o, &r, &c| *o = r - map.apply(c));
    Ok(ReferenceDifference {
        difference,
        noise: fit.sigma,
        map,
    })
}

/// The grey direction of "toward the water temperature" for a polarity and palette.
pub(super) fn water_sign(polarity: SprayPolarity, palette: Palette) -> f32 {
    let colder = polarity == SprayPolarity::Cooling;
    let white_hot = palette.hot_is_bright();
    if colder == white_hot { -1.0 } else { 1.0 }
}

/// What the baseline's effect over the canopy says.
struct CanopyReading {
    /// The spray's direction.
    polarity: SprayPolarity,
    /// Median grey change of the middle rows from the unsprayed reference.
    median_change: f64,
}

impl CanopyReading {
    /// The row's spray SNR: the canopy change in units of `noise`.
    fn snr(&self, noise: f64) -> f64 {
        self.median_change.abs() / noise.max(TINY)
    }
}

/// The spray polarity read from the baseline's effect `d_b` (grey change from
/// the unsprayed reference) over the middle rows of the inspection (canopy for
/// sure), and that median change.
fn canopy_polarity(input: &RowInput<'_>, d_b: &Array2<f32>) -> Result<CanopyReading, Error> {
    let rows = covered_rows(input.inspection);
    if rows.is_empty() {
        return Err(bad(input.id, "no canopy pixels"));
    }
    let (lo, hi) = middle_rows(&rows);
    let mut mid: Vec<f64> = d_b
        .slice(ndarray::s![lo..hi, ..])
        .iter()
        .filter(|v| v.is_finite())
        .map(|&v| f64::from(v))
        .collect();
    let m = median(&mut mid, NearestRank).ok_or_else(|| bad(input.id, "no canopy pixels"))?;
    // Grey moves toward the water: negative grey change with white-hot means colder.
    let darker = m < 0.0;
    let white_hot = input.palette.hot_is_bright();
    let polarity = if darker == white_hot {
        SprayPolarity::Cooling
    } else {
        SprayPolarity::Warming
    };
    Ok(CanopyReading {
        polarity,
        median_change: m,
    })
}

/// The polarity confidence of a row with spray SNR `snr` (clear run available).
fn snr_confidence(snr: f64) -> f64 {
    1.0 - (-snr / POLARITY_SNR_SCALE).exp()
}

/// The warning for a baseline whose spray hardly shows.
fn weak_effect_warning(confidence: f64, snr: f64) -> Option<String> {
    (confidence < WEAK_EFFECT_CONFIDENCE)
        .then(|| format!("{WEAK_EFFECT_PREFIX} (effect {snr:.1} x noise); faults may be missed"))
}

/// How the weak-effect warning starts.
const WEAK_EFFECT_PREFIX: &str = "the baseline spray barely changed the canopy temperature";

/// Normalises the runs of a row against its clear run and reads the row's spray polarity.
///
/// Without a clear run (`input.clear` is `None`) the unsprayed canopy level of
/// every panorama row is fitted from the baseline's along-row wetting pattern
/// instead (see the module docs, "No clear run"); the result then says so
/// ([`RowEffects::is_fallback`], a warning starting "no clear run") and carries
/// a lower polarity confidence.
///
/// # Errors
/// [`Error::BadPanoramas`] when the panoramas differ in size or the runs cannot
/// be normalised (too little overlap, no sky/ground contrast). Without a clear
/// run, a baseline that shows no wetting pattern along the row is no error: the
/// effects say why the row cannot be judged ([`RowEffects::not_judgeable`]).
pub fn row_effects(input: &RowInput<'_>) -> Result<RowEffects, Error> {
    let dim = input.inspection.dim();
    if input.baseline.dim() != dim || input.clear.is_some_and(|c| c.dim() != dim) {
        return Err(bad(
            input.id,
            "the registered panoramas differ in size from the inspection panorama",
        ));
    }
    if !(input.ft_per_px.is_finite() && input.ft_per_px > 0.0) {
        return Err(bad(input.id, "ft_per_px must be a positive number"));
    }
    let Some(clear) = input.clear else {
        return row_effects_without_clear(input);
    };
    let base = reference_difference(
        input.id,
        "baseline",
        "clear",
        input.baseline,
        clear,
        input.palette,
    )?;
    let insp = reference_difference(
        input.id,
        "inspection",
        "clear",
        input.inspection,
        clear,
        input.palette,
    )?;
    let reading = canopy_polarity(input, &base.difference)?;
    let snr = reading.snr(base.noise);
    let confidence = snr_confidence(snr);
    let mut warnings = Vec::new();
    warnings.extend(weak_effect_warning(confidence, snr));
    let effects = RowEffects {
        d_baseline: base.difference,
        map_baseline: base.map,
        map_inspection: insp.map,
        d_inspection: insp.difference,
        noise_baseline: base.noise,
        snr,
        polarity: PolarityEstimate {
            polarity: reading.polarity,
            confidence,
        },
        warnings,
        dry_level: None,
        not_judgeable: None,
        dry_offset: None,
    };
    // The mapped clear run is trusted unless the row's own wetting pattern
    // contradicts it: the pattern reads the other spray direction, or it finds
    // a spray that the mapped canopy level hides.
    match effects.pattern_corrected(input) {
        Some(c)
            if c.polarity.polarity != effects.polarity.polarity
                || (effects.snr < MIN_JUDGEABLE_SNR && c.snr >= MIN_JUDGEABLE_SNR) =>
        {
            Ok(c)
        }
        _ => Ok(effects),
    }
}

/// [`row_effects`] of a row flown without a clear run: the unsprayed
/// reference is estimated from the baseline (see [`noclear`]), the inspection
/// is mapped into the baseline's units on sky and ground.
fn row_effects_without_clear(input: &RowInput<'_>) -> Result<RowEffects, Error> {
    let geo = ZoneGeometry::of(input.kind);
    let nominal = input.nominal_columns();
    let Some(dry) = noclear::dry_reference(input.baseline, geo, input.ft_per_px, &nominal) else {
        return Ok(unjudgeable_effects(
            input,
            "no clear run, and the baseline shows no along-row wetting pattern to estimate the \
             unsprayed canopy from (the emitters' plumes overlap, or the spray barely shows): \
             fly the clear run (the row with the spray off) and inspect again",
        ));
    };
    // Baseline grey -> inspection grey on the never-wet sky and ground rows.
    let insp = reference_difference(
        input.id,
        "inspection",
        "baseline",
        input.inspection,
        input.baseline,
        input.palette,
    )?;
    let map_i = insp.map;
    let level = |y: usize| dry.level[y];
    let mut d_b = Array2::<f32>::from_elem(input.baseline.dim(), f32::NAN);
    let mut d_i = d_b.clone();
    for ((y, x), o) in d_b.indexed_iter_mut() {
        *o = input.baseline[(y, x)] - level(y);
    }
    for ((y, x), o) in d_i.indexed_iter_mut() {
        *o = input.inspection[(y, x)] - map_i.apply(level(y));
    }
    // Polarity from the middle rows, as with a clear run.
    let reading = canopy_polarity(input, &d_b)?;
    // The two-run anchor noise stands in for the clear run's (it is about as large).
    let snr = reading.snr(insp.noise);
    let mut confidence = snr_confidence(snr) * FALLBACK_CONFIDENCE;
    let mut warnings = vec![format!(
        "no clear run: the unsprayed canopy was estimated from the baseline (canopy between \
         and beyond the emitters' wetting; pattern correlation {:.2}); scores are lowered",
        dry.comb_correlation.abs()
    )];
    if (dry.comb_correlation < 0.0) != (reading.median_change < 0.0) {
        confidence *= FALLBACK_DISAGREE_CONFIDENCE;
        warnings.push(
            "no clear run: the baseline's wetting pattern and its canopy level disagree on \
             the spray polarity"
                .to_string(),
        );
    }
    warnings.extend(weak_effect_warning(confidence, snr));
    Ok(RowEffects {
        d_baseline: d_b,
        d_inspection: d_i,
        noise_baseline: insp.noise,
        snr,
        map_baseline: GreyMap::IDENTITY,
        map_inspection: map_i,
        polarity: PolarityEstimate {
            polarity: reading.polarity,
            confidence,
        },
        warnings,
        dry_level: Some(dry.level),
        not_judgeable: None,
        dry_offset: None,
    })
}

/// The effects of a row whose spray cannot be judged at all (`reason`):
/// empty (NaN) maps, zero SNR, a polarity reading of no weight.
fn unjudgeable_effects(input: &RowInput<'_>, reason: &str) -> RowEffects {
    let empty = Array2::<f32>::from_elem(input.inspection.dim(), f32::NAN);
    RowEffects {
        d_baseline: empty.clone(),
        d_inspection: empty,
        noise_baseline: f64::NAN,
        snr: 0.0,
        map_baseline: GreyMap::IDENTITY,
        map_inspection: GreyMap::IDENTITY,
        polarity: PolarityEstimate {
            polarity: SprayPolarity::Cooling,
            confidence: 0.0,
        },
        warnings: Vec::new(),
        dry_level: None,
        not_judgeable: Some(reason.to_string()),
        dry_offset: None,
    }
}

/// The row's own polarity reading (see [`row_effects`]).
///
/// # Errors
/// As [`row_effects`].
pub fn estimate_polarity(input: &RowInput<'_>) -> Result<PolarityEstimate, Error> {
    row_effects(input).map(|e| e.polarity)
}

/// Combines the rows' polarity readings into the flight's (confidence-weighted
/// vote); `None` when no row carries any weight (then the weather decides).
pub fn flight_polarity(rows: &[PolarityEstimate]) -> Option<PolarityEstimate> {
    if rows.iter().all(|r| r.confidence <= 0.0) {
        return None;
    }
    let vote: f64 = rows
        .iter()
        .map(|r| match r.polarity {
            SprayPolarity::Cooling => r.confidence,
            SprayPolarity::Warming => -r.confidence,
        })
        .sum();
    let total: f64 = rows.iter().map(|r| r.confidence).sum();
    Some(PolarityEstimate {
        polarity: if vote >= 0.0 {
            SprayPolarity::Cooling
        } else {
            SprayPolarity::Warming
        },
        confidence: if total > 0.0 {
            vote.abs() / total * (total / rows.len() as f64)
        } else {
            0.0
        },
    })
}
