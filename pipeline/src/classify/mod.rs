//! The hot/cold anomaly classifier: from the registered clear, baseline and
//! inspection panoramas of a row to one status per emitter.
//!
//! # Method
//! 1. **Gain normalisation.** Every panorama is in its own run's grey units
//!    (automatic gain differs between runs). Sky above the row and ground below
//!    it are never wet, so the clear panorama is mapped into each sprayed run's
//!    units by a robust line fit on those rows (Tukey IRLS). The spray effect of
//!    a run is then `E = s * (run - mapped clear)`, `s` the grey direction of the
//!    water temperature, and is zero wherever the spray does not reach.
//! 2. **Spray polarity.** The sign of the baseline's effect over the canopy
//!    rows, read through the palette, says whether the spray cooled or warmed the
//!    canopy; [`estimate_polarity`] reports it with a confidence, and the flight's
//!    `[weather]` is only a cross-check.
//! 3. **Canopy and zones.** The rows where the baseline shows spray are the
//!    canopy band (sky, ground, gaps and poles show none); the upper/lower split
//!    of a Hadar 7110 manifold is placed from the band by the emitter geometry.
//!    Each emitter is found near its manifest position by matching the baseline's
//!    along-row wetting pattern, then a robust line through all emitters fixes
//!    the row scale and offset (the stitch's residual error).
//! 4. **Features per emitter.** The remaining effect `inspection / baseline`
//!    over the zone's wetted canopy pixels, normalised by the same ratio of the
//!    neighbouring emitters (so differences of air and water temperature between
//!    runs cancel: the comparison is relative to the local spray contrast), and
//!    a gusher detector: the peak of extra water (`inspection - baseline` effect)
//!    in a compact spot or streak near the emitter, and the concentration of the
//!    inspection's effect inside a zone that otherwise lost its spray.
//! 5. **Decision.** Gusher when the extra-water spot is strong, else plug /
//!    partial plug / ok from the remaining effect (FORMATS.md: under a quarter,
//!    a quarter to three quarters); both zones faulty is `whole`. At most one
//!    fault per manifold. `score` is a logistic of the margin to the decision
//!    boundary.
//!
//! # No clear run
//! A row flown without the clear pass gets its unsprayed reference from the
//! baseline itself: at each height the baseline is fitted as the unsprayed
//! level plus a multiple of the summed along-row wetting profiles of the row's
//! emitters ([`ZoneGeometry`]: strongest in front of a unit, a third of that
//! half-way between units, nothing beyond the outer units' reach). That level
//! stands in for the mapped clear run; the inspection is mapped into the
//! baseline's units on sky and ground. The rest is as above, except that a
//! gusher's spot must be clearly wet in the inspection and away from pixels
//! the baseline shows against the spray direction (the dry texture is no
//! longer subtracted). Such rows carry a "no clear run" warning, emitter
//! scores are pulled toward 0.5 and the polarity confidence is lowered.

mod filters;
mod noclear;

use ndarray::{Array2, ArrayView2, Zip};
use orchard_formats::{
    EmitterKind, EmitterReport, EmitterSpec, Palette, SprayPolarity, Status, Verdict, Zone,
};

use crate::Error;
use crate::report::ZoneMark;
use filters::{box_mean, median, robust_line};

/// Emitter geometry the classifier relies on (product knowledge; the same
/// figures as `orchard_datasets::emitters`): heights in feet above the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneGeometry {
    /// Distance between emitter units along the row, feet.
    pub spacing_ft: f64,
    /// Half width of the along-row core of a unit's wetting, where its
    /// neighbours contribute (almost) nothing, feet.
    pub core_half_ft: f64,
    /// Flat-top width of the along-row wetting profile, feet.
    pub profile_width_ft: f64,
    /// Height that separates the upper from the lower band, feet (`None`: one zone).
    pub split_ft: Option<f64>,
}

impl ZoneGeometry {
    /// The geometry of an emitter type.
    pub fn of(kind: EmitterKind) -> Self {
        match kind {
            EmitterKind::Hadar7110 => Self {
                spacing_ft: 6.0,
                core_half_ft: 1.5,
                profile_width_ft: 2.6,
                split_ft: Some(5.6),
            },
            EmitterKind::Spinner => Self {
                spacing_ft: 3.0,
                core_half_ft: 0.8,
                profile_width_ft: 1.3,
                split_ft: None,
            },
        }
    }
}

/// Height of the middle of the visibly sprayed canopy band, feet (canopy
/// roughly 1.5..10.3 ft where the spray shows).
const CANOPY_MID_FT: f64 = 5.9;
/// The canopy band is where the baseline's row-median effect exceeds this
/// fraction of its maximum.
const CANOPY_BAND_FRAC: f64 = 0.3;
/// Fraction of the covered rows at the top (sky) and bottom (ground) used as
/// never-wet anchors of the gain normalisation.
const SKY_ROWS_FRAC: f64 = 0.07;
const GROUND_ROWS_FRAC: f64 = 0.04;
/// Margin kept inside a zone's band edges, feet.
const ZONE_EDGE_FT: f64 = 0.5;
/// Zone pixels used for the remaining-effect ratio: baseline effect within
/// this range of the zone's median (drops gaps, lines and hardware).
const ZONE_PIXEL_RANGE: (f64, f64) = (0.35, 2.0);
/// Smoothing radius of the effect maps, feet.
const SMOOTH_FT: f64 = 0.12;
/// Smoothing radius of the gusher (extra-water) map, feet.
const SPOT_SMOOTH_FT: f64 = 0.25;
/// The extra-water search stays this far below the top of the canopy band, feet.
const SPOT_TOP_MARGIN_FT: f64 = 1.0;
/// ... and above this height, feet.
const SPOT_LOWEST_FT: f64 = 0.7;
/// The gusher threshold is at least this many times the row's typical extra-water peak.
const GUSHER_NOISE_FACTOR: f64 = 1.8;
/// The canopy band's effect must exceed the anchor fit's noise this many times.
const MIN_BAND_SNR: f64 = 0.5;

// ---- abstention (what the evidence must show before a call is made) ----

/// A row whose baseline canopy effect is below this many widths of its own
/// pixel noise (the robust spread of the never-wet sky/ground anchor fit) is not
/// judgeable: a zone's remaining-effect ratio is then dominated by texture and
/// noise. Set between the weakest spray that must be judged (the targets ask
/// for calls at 1x the pixel noise) and the weakest one that produced false
/// calls on another renderer's flights (0.4x).
const MIN_JUDGEABLE_SNR: f64 = 0.7;
/// A fault call (plug or partial plug) is made only when its remaining-effect
/// ratio lies at least this many row-noise widths below a working emitter's
/// ratio of 1 (the row noise is the robust spread, 1.4826 x MAD, of every
/// zone's ratio on the row): 2.33 is the one-sided 1 % point of a normal
/// distribution, so a working zone is called faulty by noise alone in about
/// one case in a hundred. Nearer calls are `inconclusive`.
const CONCLUSIVE_Z: f64 = 2.33;
/// A row is not judgeable when even a full plug (ratio at the plug threshold)
/// would be less than [`CONCLUSIVE_Z`] row-noise widths from a working emitter.
/// An emitter whose canopy cell is covered by every run on less than this
/// fraction of its pixels is `inconclusive` (the videos did not film it).
const MIN_CELL_COVERAGE: f64 = 0.6;
/// A sprayed canopy band shorter than this cannot hold the emitter zones (a
/// wrong `standoff_ft` or a wrong scale): the row is not judgeable, feet.
const MIN_JUDGEABLE_BAND_FT: f64 = 3.5;
/// A zone whose baseline effect is below this fraction of the row's typical
/// effect has too little sprayed canopy to judge.
const MIN_ZONE_EFFECT: f64 = 0.3;

/// Without a clear run the polarity confidence is scaled by this (weaker evidence).
const FALLBACK_CONFIDENCE: f64 = 0.8;
/// ... and by this when the wetting pattern and the canopy level disagree.
const FALLBACK_DISAGREE_CONFIDENCE: f64 = 0.3;
/// Without a clear run, pixels whose baseline effect is below minus this
/// fraction of the row's typical effect are left out of the extra-water map.
const FALLBACK_NOT_CANOPY: f32 = 0.3;
/// Without a clear run a gusher's spot must show at least this inspection
/// effect, as a fraction of the row's typical one.
const FALLBACK_SPOT_MIN_WET: f32 = 0.8;
/// Without a clear run the emitter scores are pulled toward 0.5 by this factor.
const FALLBACK_SCORE_SCALE: f64 = 0.8;

/// Knobs of the classifier.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassifierConfig {
    /// A zone keeping less than this fraction of its baseline effect is plugged.
    /// By default 0.3.
    pub plug_max_remaining: f64,
    /// A zone keeping less than this (and at least `plug_max_remaining`) is
    /// partly plugged. By default 0.74.
    pub partial_max_remaining: f64,
    /// Peak extra water near an emitter, as a fraction of the local spray
    /// contrast, above which it is a gusher (raised to
    /// `GUSHER_NOISE_FACTOR` times the row's typical peak when that is higher). By default 0.25.
    pub gusher_min_excess: f64,
    /// How far from its manifest position an emitter is searched, feet. By default 1.5.
    pub position_search_ft: f64,
    /// How far one emitter may sit off the row's fitted line, feet. By default 0.3.
    pub position_refine_ft: f64,
    /// Emitters on each side whose ratios normalise an emitter's ratio. By default 6.
    pub neighbourhood_units: usize,
}

impl Default for ClassifierConfig {
    fn default() -> Self {
        Self {
            plug_max_remaining: 0.3,
            partial_max_remaining: 0.74,
            gusher_min_excess: 0.25,
            position_search_ft: 1.5,
            position_refine_ft: 0.3,
            neighbourhood_units: 6,
        }
    }
}

/// The registered panoramas and layout of one row.
#[derive(Debug, Clone)]
pub struct RowInput<'a> {
    /// Row id (for messages).
    pub id: &'a str,
    /// Emitter type.
    pub kind: EmitterKind,
    /// The manifest's emitters, in increasing position.
    pub emitters: &'a [EmitterSpec],
    /// Inspection panorama (gain-compensated float grey, NaN uncovered).
    pub inspection: ArrayView2<'a, f32>,
    /// Baseline panorama resampled into the inspection frame.
    pub baseline: ArrayView2<'a, f32>,
    /// Clear-run panorama resampled into the inspection frame.
    pub clear: Option<ArrayView2<'a, f32>>,
    /// Feet per panorama pixel (both axes).
    pub ft_per_px: f64,
    /// Panorama column of row position 0 ft.
    pub x0_px: f64,
    /// The videos' palette.
    pub palette: Palette,
}

/// A spray polarity read from one row, with how clear the evidence is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarityEstimate {
    /// Cooling or warming.
    pub polarity: SprayPolarity,
    /// 0..1: the baseline's canopy effect in units of the normalisation noise, squashed.
    pub confidence: f64,
}

/// Per-emitter features (for diagnostics and tuning).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EmitterFeatures {
    /// Column of the emitter on the panorama after the local search.
    pub x_px: f64,
    /// Remaining effect of the upper zone (Spinner: the whole tree).
    pub remaining_upper: Option<f64>,
    /// Remaining effect of the lower zone (Hadar only).
    pub remaining_lower: Option<f64>,
    /// Peak extra water near the emitter, fraction of the local spray contrast.
    pub excess_peak: f64,
    /// Height of that peak, feet.
    pub excess_height_ft: f64,
}

/// The classification of one row.
#[derive(Debug, Clone)]
pub struct RowClassification {
    /// One entry per manifest emitter, in increasing position.
    pub emitters: Vec<EmitterReport>,
    /// The features behind each entry.
    pub features: Vec<EmitterFeatures>,
    /// Loss of spray effect, fraction of the local spray contrast (+ = less
    /// spray than the baseline, - = more water), NaN uncovered.
    pub difference: Array2<f32>,
    /// Zone rectangles of the faults, for the report.
    pub marks: Vec<ZoneMark>,
    /// Doubts worth telling the user.
    pub warnings: Vec<String>,
    /// Panorama rows of the top and bottom of the sprayed canopy band.
    pub canopy_band_px: (f64, f64),
    /// Whether the row could be judged; a not-judgeable row has only
    /// `inconclusive` emitters.
    pub verdict: Verdict,
    /// Why the row is not judgeable, and what to do.
    pub verdict_reason: Option<String>,
    /// Robust spread (1.4826 x MAD) of the zones' remaining-effect ratios: the
    /// row's own noise in the units the plug thresholds are stated in.
    pub ratio_noise: f64,
}

/// The normalised spray effects of a row, shared by polarity and classification.
#[derive(Debug, Clone)]
pub struct RowEffects {
    /// `baseline - mapped clear`, baseline grey units (sign not yet applied).
    d_baseline: Array2<f32>,
    /// `inspection - mapped clear`, inspection grey units.
    d_inspection: Array2<f32>,
    /// Robust noise of the baseline's anchor fit, grey units.
    noise_baseline: f64,
    /// The baseline's canopy effect in units of `noise_baseline` (the row's spray SNR).
    pub snr: f64,
    /// Clear grey -> baseline grey (slope, intercept).
    map_baseline: (f32, f32),
    /// Clear grey -> inspection grey (slope, intercept).
    map_inspection: (f32, f32),
    /// The row's own polarity reading.
    pub polarity: PolarityEstimate,
    /// Warnings from the normalisation.
    pub warnings: Vec<String>,
    /// Without a clear run: the unsprayed level of each panorama row estimated
    /// from the baseline (baseline units), which stands in for the clear run.
    dry_level: Option<Vec<f32>>,
}

impl RowEffects {
    /// Whether the row had no clear run and its unsprayed reference was
    /// estimated from the baseline (weaker evidence: scores are lowered).
    pub fn is_fallback(&self) -> bool {
        self.dry_level.is_some()
    }
}

fn bad(row: &str, message: impl Into<String>) -> Error {
    Error::BadPanoramas {
        row: row.to_string(),
        message: message.into(),
    }
}

/// Rows of `a` that have any finite pixel.
fn covered_rows(a: ArrayView2<'_, f32>) -> Vec<usize> {
    a.outer_iter()
        .enumerate()
        .filter(|(_, r)| r.iter().any(|v| v.is_finite()))
        .map(|(y, _)| y)
        .collect()
}

/// `run - mapped clear`, the anchor fit's noise and the map (slope, intercept).
type ClearDifference = (Array2<f32>, f64, (f32, f32));

/// Maps `clear` into `run`'s grey units by a robust line fit on the top (sky)
/// and bottom (ground) rows; returns `run - mapped clear` and the fit's noise.
fn clear_difference(
    row: &str,
    what: &str,
    run: ArrayView2<'_, f32>,
    clear: ArrayView2<'_, f32>,
) -> Result<ClearDifference, Error> {
    reference_difference(row, what, "clear", run, clear)
}

/// [`clear_difference`] against any never-wet-on-sky-and-ground `reference`
/// run (named `reference_name` in messages).
fn reference_difference(
    row: &str,
    what: &str,
    reference_name: &str,
    run: ArrayView2<'_, f32>,
    clear: ArrayView2<'_, f32>,
) -> Result<ClearDifference, Error> {
    // Rows that both runs cover over a fair share of the row: the registered
    // runs need not span the same heights.
    let rows: Vec<usize> = (0..run.nrows())
        .filter(|&y| {
            let (r, c) = (run.row(y), clear.row(y));
            let both = r
                .iter()
                .zip(c.iter())
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .count();
            both * 5 >= run.ncols()
        })
        .collect();
    if rows.len() < 20 {
        return Err(bad(
            row,
            format!("the {what} and {reference_name} panoramas share too few rows"),
        ));
    }
    let n_sky = ((rows.len() as f64 * SKY_ROWS_FRAC).ceil() as usize).max(2);
    let n_ground = ((rows.len() as f64 * GROUND_ROWS_FRAC).ceil() as usize).max(2);
    let (w, _) = (run.ncols(), ());
    let step = (w / 1500).max(1);
    let collect = |ys: &[usize]| {
        let mut cx = Vec::new();
        let mut cy = Vec::new();
        for &y in ys {
            for x in (0..w).step_by(step) {
                let (c, r) = (clear[(y, x)], run[(y, x)]);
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
    let msx = median(&mut sx.clone()).ok_or_else(too_few)?;
    let msy = median(&mut sy.clone()).ok_or_else(too_few)?;
    let mgx = median(&mut gx.clone()).ok_or_else(too_few)?;
    let mgy = median(&mut gy.clone()).ok_or_else(too_few)?;
    if (mgx - msx).abs() < 1e-6 {
        return Err(bad(
            row,
            format!(
                "sky and ground look alike in the {reference_name} run; cannot normalise the {what} gain"
            ),
        ));
    }
    let a0 = (mgy - msy) / (mgx - msx);
    let b0 = msy - a0 * msx;
    let (mut xs, mut ys) = (sx, sy);
    xs.extend(gx);
    ys.extend(gy);
    let fit = robust_line(&xs, &ys, (a0, b0), 8).ok_or_else(too_few)?;
    let (a, b) = (fit.slope as f32, fit.intercept as f32);
    let mut d = Array2::<f32>::from_elem(run.dim(), f32::NAN);
    Zip::from(&mut d)
        .and(&run)
        .and(&clear)
        .for_each(|o, &r, &c| *o = r - (a * c + b));
    Ok((d, fit.sigma, (a, b)))
}

/// The grey direction of "toward the water temperature" for a polarity and palette.
fn water_sign(polarity: SprayPolarity, palette: Palette) -> f32 {
    let colder = polarity == SprayPolarity::Cooling;
    let white_hot = palette == Palette::WhiteHot;
    if colder == white_hot { -1.0 } else { 1.0 }
}

/// The spray polarity read from the baseline's effect `d_b` (grey change from
/// the unsprayed reference) over the middle rows of the inspection (canopy for
/// sure), and that median change.
fn canopy_polarity(input: &RowInput<'_>, d_b: &Array2<f32>) -> Result<(SprayPolarity, f64), Error> {
    let rows = covered_rows(input.inspection);
    if rows.is_empty() {
        return Err(bad(input.id, "no canopy pixels"));
    }
    let (lo, hi) = (rows[rows.len() * 3 / 10], rows[rows.len() * 7 / 10]);
    let mut mid: Vec<f64> = d_b
        .slice(ndarray::s![lo..hi, ..])
        .iter()
        .filter(|v| v.is_finite())
        .map(|&v| f64::from(v))
        .collect();
    let m = median(&mut mid).ok_or_else(|| bad(input.id, "no canopy pixels"))?;
    // Grey moves toward the water: negative grey change with white-hot means colder.
    let darker = m < 0.0;
    let white_hot = input.palette == Palette::WhiteHot;
    let polarity = if darker == white_hot {
        SprayPolarity::Cooling
    } else {
        SprayPolarity::Warming
    };
    Ok((polarity, m))
}

/// The warning for a baseline whose spray hardly shows (polarity confidence under a half).
fn weak_effect_warning(confidence: f64, snr: f64) -> Option<String> {
    (confidence < 0.5).then(|| {
        format!(
            "the baseline spray barely changed the canopy temperature (effect {snr:.1} x noise); \
             faults may be missed"
        )
    })
}

/// Normalises the runs of a row against its clear run and reads the row's spray polarity.
///
/// Without a clear run (`input.clear` is `None`) the unsprayed canopy level of
/// every panorama row is fitted from the baseline's along-row wetting pattern
/// instead (see the module docs, "No clear run"); the result then says so
/// ([`RowEffects::is_fallback`], a warning starting "no clear run") and carries
/// a lower polarity confidence.
///
/// # Errors
/// [`Error::BadPanoramas`] when the panoramas differ in size, the runs cannot
/// be normalised (too little overlap, no sky/ground contrast), or, without a
/// clear run, the baseline shows no wetting pattern along the row.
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
    let (d_b, noise_b, map_b) = clear_difference(input.id, "baseline", input.baseline, clear)?;
    let (d_i, _, map_i) = clear_difference(input.id, "inspection", input.inspection, clear)?;
    let (polarity, m) = canopy_polarity(input, &d_b)?;
    let snr = m.abs() / noise_b.max(1e-9);
    let confidence = 1.0 - (-snr / 3.0).exp();
    let mut warnings = Vec::new();
    warnings.extend(weak_effect_warning(confidence, snr));
    Ok(RowEffects {
        d_baseline: d_b,
        map_baseline: map_b,
        map_inspection: map_i,
        d_inspection: d_i,
        noise_baseline: noise_b,
        snr,
        polarity: PolarityEstimate {
            polarity,
            confidence,
        },
        warnings,
        dry_level: None,
    })
}

/// [`row_effects`] of a row flown without a clear run: the unsprayed
/// reference is estimated from the baseline (see [`noclear`]), the inspection
/// is mapped into the baseline's units on sky and ground.
fn row_effects_without_clear(input: &RowInput<'_>) -> Result<RowEffects, Error> {
    let geo = ZoneGeometry::of(input.kind);
    let nominal: Vec<f64> = input
        .emitters
        .iter()
        .map(|e| input.x0_px + e.position_ft / input.ft_per_px)
        .collect();
    let dry = noclear::dry_reference(input.baseline, geo, input.ft_per_px, &nominal).ok_or_else(
        || {
            bad(
                input.id,
                "no clear run, and the baseline shows no along-row wetting pattern to estimate \
                 the unsprayed canopy from",
            )
        },
    )?;
    // Baseline grey -> inspection grey on the never-wet sky and ground rows.
    let (_, noise, map_i) = reference_difference(
        input.id,
        "inspection",
        "baseline",
        input.inspection,
        input.baseline,
    )?;
    let (ai, bi) = map_i;
    let level = |y: usize| dry.level[y];
    let mut d_b = Array2::<f32>::from_elem(input.baseline.dim(), f32::NAN);
    let mut d_i = d_b.clone();
    for ((y, x), o) in d_b.indexed_iter_mut() {
        *o = input.baseline[(y, x)] - level(y);
    }
    for ((y, x), o) in d_i.indexed_iter_mut() {
        *o = input.inspection[(y, x)] - (ai * level(y) + bi);
    }
    // Polarity from the middle rows, as with a clear run.
    let (polarity, m) = canopy_polarity(input, &d_b)?;
    // The two-run anchor noise stands in for the clear run's (it is about as large).
    let snr = m.abs() / noise.max(1e-9);
    let mut confidence = (1.0 - (-snr / 3.0).exp()) * FALLBACK_CONFIDENCE;
    let mut warnings = vec![format!(
        "no clear run: the unsprayed canopy was estimated from the baseline (canopy between \
         and beyond the emitters' wetting; pattern correlation {:.2}); scores are lowered",
        dry.comb_correlation.abs()
    )];
    if (dry.comb_correlation < 0.0) != (m < 0.0) {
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
        noise_baseline: noise,
        snr,
        map_baseline: (1.0, 0.0),
        map_inspection: map_i,
        polarity: PolarityEstimate {
            polarity,
            confidence,
        },
        warnings,
        dry_level: Some(dry.level),
    })
}

/// The row's own polarity reading (see [`row_effects`]).
///
/// # Errors
/// As [`row_effects`].
pub fn estimate_polarity(input: &RowInput<'_>) -> Result<PolarityEstimate, Error> {
    row_effects(input).map(|e| e.polarity)
}

/// Combines the rows' polarity readings into the flight's (confidence-weighted vote).
pub fn flight_polarity(rows: &[PolarityEstimate]) -> Option<PolarityEstimate> {
    if rows.is_empty() {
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

fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// Vertical layout found from the baseline effect: panorama rows of the canopy band.
#[derive(Debug, Clone, Copy)]
struct Band {
    top_px: f64,
    bottom_px: f64,
    ft_per_px: f64,
}

impl Band {
    /// Panorama row of height `h_ft`.
    fn y(&self, h_ft: f64) -> f64 {
        0.5 * (self.top_px + self.bottom_px) - (h_ft - CANOPY_MID_FT) / self.ft_per_px
    }
    fn height_ft(&self, y_px: f64) -> f64 {
        CANOPY_MID_FT - (y_px - 0.5 * (self.top_px + self.bottom_px)) * self.ft_per_px
    }
}

/// Classifies every emitter of a row.
///
/// `effects` comes from [`row_effects`] for the same input; `polarity` is the
/// flight's (it sets which way "more spray" points).
///
/// # Errors
/// [`Error::BadPanoramas`] when no canopy band can be found.
pub fn classify_row(
    input: &RowInput<'_>,
    effects: &RowEffects,
    polarity: SprayPolarity,
    cfg: &ClassifierConfig,
) -> Result<RowClassification, Error> {
    let fpp = input.ft_per_px;
    let geo = ZoneGeometry::of(input.kind);
    let s = water_sign(polarity, input.palette);
    let mut warnings = effects.warnings.clone();
    let (h, w) = input.inspection.dim();
    let r_smooth = ((SMOOTH_FT / fpp).round() as usize).max(1);
    let eb = box_mean(effects.d_baseline.view(), r_smooth, r_smooth).mapv(|v| s * v);

    // ---- canopy band from the baseline's row medians ----
    let col_step = (w / 800).max(1);
    let profile: Vec<f64> = (0..h)
        .map(|y| {
            let mut v: Vec<f64> = (0..w)
                .step_by(col_step)
                .map(|x| f64::from(eb[(y, x)]))
                .filter(|v| v.is_finite())
                .collect();
            median(&mut v).unwrap_or(f64::NAN)
        })
        .collect();
    // Smooth over about a foot so thin lines (the water line) do not set the peak.
    let r_prof = ((0.5 / fpp).round() as usize).max(1);
    let profile: Vec<f64> = (0..h)
        .map(|y| {
            let (a, b) = (y.saturating_sub(r_prof), (y + r_prof + 1).min(h));
            let v: Vec<f64> = profile[a..b]
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        })
        .collect();
    let peak = profile
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::MIN, f64::max);
    let band_ok = peak > MIN_BAND_SNR * effects.noise_baseline.max(1e-9) && peak > 0.0;
    if !band_ok {
        return Err(bad(
            input.id,
            if effects.is_fallback() {
                "no clear run, and the baseline shows no spray effect against its estimated \
                 unsprayed canopy (is the polarity wrong, or was the baseline not sprayed?)"
            } else {
                "the baseline shows no spray effect against the clear run (is the polarity or the clear run wrong?)"
            },
        ));
    }
    // Largest contiguous run of rows above the threshold.
    let thr = CANOPY_BAND_FRAC * peak;
    let (mut best, mut cur) = ((0usize, 0usize), None::<usize>);
    for (y, on) in profile
        .iter()
        .map(|&v| v > thr)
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
    let band = Band {
        top_px: best.0 as f64,
        bottom_px: best.1 as f64,
        ft_per_px: fpp,
    };
    let band_ft = (band.bottom_px - band.top_px) * fpp;
    if !(4.0..14.0).contains(&band_ft) {
        warnings.push(format!(
            "the sprayed canopy band is {band_ft:.1} ft tall (expected about 9 ft): check standoff_ft"
        ));
    }
    let row_of = |h_ft: f64| band.y(h_ft).clamp(0.0, (h - 1) as f64);
    let mut not_judgeable: Option<String> = None;
    if effects.snr < MIN_JUDGEABLE_SNR {
        not_judgeable = Some(format!(
            "the spray barely shows on this row (baseline effect {:.1} x the video's noise, \
             at least {MIN_JUDGEABLE_SNR} needed): fly again on a hotter, drier afternoon \
             (a larger air-water temperature difference)",
            effects.snr
        ));
    } else if band_ft < MIN_JUDGEABLE_BAND_FT {
        not_judgeable = Some(format!(
            "the sprayed canopy band is only {band_ft:.1} ft tall, too short to hold the \
             emitter zones: check standoff_ft and the camera's hfov_deg"
        ));
    }

    // ---- emitter positions: match the baseline's along-row wetting pattern ----
    let (y_lo, y_hi) = (band.top_px as usize, (band.bottom_px as usize).min(h));
    let along: Vec<f64> = (0..w)
        .map(|x| {
            let (mut sum, mut n) = (0.0, 0usize);
            for y in (y_lo..y_hi).step_by(2) {
                let v = eb[(y, x)];
                if v.is_finite() {
                    sum += f64::from(v);
                    n += 1;
                }
            }
            if n > 0 { sum / n as f64 } else { f64::NAN }
        })
        .collect();
    let half_t = (0.5 * geo.spacing_ft / fpp).round() as i64;
    let template: Vec<f64> = (-half_t..=half_t)
        .map(|k| {
            let r = (k as f64 * fpp).abs() / geo.profile_width_ft;
            (-(r * r) * (r * r)).exp()
        })
        .collect();
    let t_mean = template.iter().sum::<f64>() / template.len() as f64;
    let search = (cfg.position_search_ft / fpp).round() as i64;
    let nominal: Vec<f64> = input
        .emitters
        .iter()
        .map(|e| input.x0_px + e.position_ft / fpp)
        .collect();
    let mut found: Vec<Option<f64>> = Vec::with_capacity(nominal.len());
    for &xn in &nominal {
        let mut best_score = f64::MIN;
        let mut best_x = None;
        for dx in -search..=search {
            let c = xn.round() as i64 + dx;
            let (mut sc, mut n) = (0.0, 0usize);
            for (k, t) in template.iter().enumerate() {
                let x = c - half_t + k as i64;
                if x < 0 || x >= w as i64 {
                    continue;
                }
                let v = along[x as usize];
                if v.is_finite() {
                    sc += v * (t - t_mean);
                    n += 1;
                }
            }
            if n * 2 > template.len() && sc > best_score {
                best_score = sc;
                best_x = Some(c as f64);
            }
        }
        found.push(best_x);
    }
    let pairs: Vec<(f64, f64)> = input
        .emitters
        .iter()
        .zip(&found)
        .filter_map(|(e, f)| f.map(|x| (e.position_ft, x)))
        .collect();
    let line = if pairs.len() >= 3 {
        let (px, xx): (Vec<f64>, Vec<f64>) = pairs.iter().copied().unzip();
        robust_line(&px, &xx, (1.0 / fpp, input.x0_px), 10).map(|f| (f.slope, f.intercept))
    } else {
        None
    };
    let (slope, intercept) = match line {
        Some((a, b)) if (a * fpp - 1.0).abs() < 0.15 => {
            if (a * fpp - 1.0).abs() > 0.03 {
                warnings.push(format!(
                    "emitters sit {:+.1} % off the manifest spacing: check standoff_ft",
                    (a * fpp - 1.0) * 100.0
                ));
            }
            (a, b)
        }
        _ => {
            // Too few emitters or an implausible fit: keep the manifest scale, fit the offset.
            let mut offs: Vec<f64> = pairs
                .iter()
                .map(|(p, x)| x - (input.x0_px + p / fpp))
                .collect();
            (1.0 / fpp, input.x0_px + median(&mut offs).unwrap_or(0.0))
        }
    };
    let refine = cfg.position_refine_ft / fpp;
    let xs: Vec<f64> = input
        .emitters
        .iter()
        .zip(&found)
        .map(|(e, f)| {
            let on_line = intercept + slope * e.position_ft;
            match f {
                Some(x) => on_line + (x - on_line).clamp(-refine, refine),
                None => on_line,
            }
        })
        .collect();

    // ---- local re-alignment: the registration's residual error, per emitter cell ----
    let (eb, ei) = realign(
        input,
        effects,
        s,
        &xs,
        0.5 * geo.spacing_ft / fpp,
        (y_lo, y_hi),
        r_smooth,
    );

    // ---- zone features ----
    let zones: Vec<(Zone, f64, f64)> = match geo.split_ft {
        Some(split) => vec![
            (
                Zone::Upper,
                split + ZONE_EDGE_FT,
                band.height_ft(band.top_px) - ZONE_EDGE_FT,
            ),
            (
                Zone::Lower,
                band.height_ft(band.bottom_px) + ZONE_EDGE_FT,
                split - ZONE_EDGE_FT,
            ),
        ],
        None => vec![(
            Zone::Whole,
            band.height_ft(band.bottom_px) + ZONE_EDGE_FT,
            band.height_ft(band.top_px) - ZONE_EDGE_FT,
        )],
    };
    let core = geo.core_half_ft / fpp;
    // raw[z][u] = (baseline effect, inspection effect) over the zone's wetted canopy.
    let mut raw: Vec<Vec<Option<(f64, f64)>>> = vec![vec![None; xs.len()]; zones.len()];
    for (zi, &(_, lo_ft, hi_ft)) in zones.iter().enumerate() {
        let (ya, yb) = (row_of(hi_ft) as usize, row_of(lo_ft) as usize);
        for (u, &xc) in xs.iter().enumerate() {
            let (xa, xb) = ((xc - core).max(0.0) as usize, ((xc + core) as usize).min(w));
            if xa >= xb || ya >= yb {
                continue;
            }
            let win_b = eb.slice(ndarray::s![ya..yb, xa..xb]);
            let win_i = ei.slice(ndarray::s![ya..yb, xa..xb]);
            let mut vb: Vec<f64> = win_b
                .iter()
                .filter(|v| v.is_finite())
                .map(|&v| f64::from(v))
                .collect();
            let Some(mb) = median(&mut vb) else { continue };
            if mb <= 0.0 {
                raw[zi][u] = Some((mb, 0.0));
                continue;
            }
            let (mut sb, mut si, mut n) = (0.0, 0.0, 0usize);
            Zip::from(&win_b).and(&win_i).for_each(|&b, &i| {
                let b = f64::from(b);
                if b.is_finite()
                    && i.is_finite()
                    && b >= ZONE_PIXEL_RANGE.0 * mb
                    && b <= ZONE_PIXEL_RANGE.1 * mb
                {
                    sb += b;
                    si += f64::from(i);
                    n += 1;
                }
            });
            if n > 10 {
                raw[zi][u] = Some((sb / n as f64, si / n as f64));
            }
        }
    }
    // Typical effect of each run (median over zones) and normalised ratios.
    let mut all_b: Vec<f64> = raw.iter().flatten().flatten().map(|p| p.0).collect();
    let mut all_i: Vec<f64> = raw.iter().flatten().flatten().map(|p| p.1).collect();
    let k_b = median(&mut all_b).unwrap_or(1.0).max(1e-9);
    let k_i = median(&mut all_i).unwrap_or(1.0);
    let k_i = if k_i > 0.0 { k_i } else { k_b };
    let remaining: Vec<Vec<Option<f64>>> = raw
        .iter()
        .map(|zr| {
            let rho: Vec<Option<f64>> = zr
                .iter()
                .map(|p| p.filter(|p| p.0 > MIN_ZONE_EFFECT * k_b).map(|p| p.1 / p.0))
                .collect();
            (0..rho.len())
                .map(|u| {
                    let r = rho[u]?;
                    let lo = u.saturating_sub(cfg.neighbourhood_units);
                    let hi = (u + cfg.neighbourhood_units + 1).min(rho.len());
                    let mut nb: Vec<f64> = (lo..hi).filter_map(|k| rho[k]).collect();
                    let m = median(&mut nb).filter(|m| *m > 0.0).unwrap_or(k_i / k_b);
                    Some(r / m)
                })
                .collect()
        })
        .collect();

    // ---- the row's own noise in ratio units, and whether a plug could show ----
    let all_ratios: Vec<f64> = remaining.iter().flatten().flatten().copied().collect();
    let ratio_noise = filters::mad_sigma(&all_ratios).unwrap_or(f64::NAN);
    if not_judgeable.is_none()
        && ratio_noise.is_finite()
        && (1.0 - cfg.plug_max_remaining) < CONCLUSIVE_Z * ratio_noise
    {
        not_judgeable = Some(format!(
            "the spray effect varies too much along this row to tell a plugged emitter from a \
             working one (spread of the remaining effect {ratio_noise:.2}): fly again on a \
             hotter, drier afternoon, with the camera square to the row"
        ));
    }
    // Fraction of each emitter's canopy cell that every run covers.
    let coverage: Vec<f64> = xs
        .iter()
        .map(|&xc| {
            let (xa, xb) = ((xc - core).floor(), (xc + core).ceil());
            let total = ((xb - xa).max(0.0) as usize) * y_hi.saturating_sub(y_lo);
            if total == 0 {
                return 0.0;
            }
            let (xa, xb) = (xa.max(0.0) as usize, (xb.max(0.0) as usize).min(w));
            let mut n = 0usize;
            for y in y_lo..y_hi {
                for x in xa..xb {
                    if input.inspection[(y, x)].is_finite()
                        && input.baseline[(y, x)].is_finite()
                        && input.clear.is_none_or(|c| c[(y, x)].is_finite())
                    {
                        n += 1;
                    }
                }
            }
            n as f64 / total as f64
        })
        .collect();

    // ---- extra-water (gusher) map and the difference image ----
    let nb_map = eb.mapv(|v| v / k_b as f32);
    let ni_map = ei.mapv(|v| v / k_i as f32);
    let mut excess = ni_map.clone();
    Zip::from(&mut excess)
        .and(&nb_map)
        .for_each(|e, &b| *e -= b);
    let r_spot = ((SPOT_SMOOTH_FT / fpp).round() as usize).max(1);
    let excess_s = box_mean(excess.view(), r_spot, r_spot);
    let difference = excess_s.mapv(|v| -v);
    let search_map = if effects.is_fallback() {
        fallback_spot_map(&excess_s, &nb_map, &ni_map, r_spot)
    } else {
        excess_s.clone()
    };
    // Search rows: the canopy below its top (the hardware and supply line at
    // the top of a Spinner are wet in both runs) down to just above the ground.
    let (ey_a, ey_b) = (
        row_of(band.height_ft(band.top_px) - SPOT_TOP_MARGIN_FT) as usize,
        (row_of(SPOT_LOWEST_FT) as usize).min(h),
    );
    let half_win = 0.5 * geo.spacing_ft / fpp;

    let upper_idx = 0usize;
    let lower_idx = zones.iter().position(|z| z.0 == Zone::Lower);
    let mut features: Vec<EmitterFeatures> = Vec::with_capacity(xs.len());
    for (u, &xc) in xs.iter().enumerate() {
        let (xa, xb) = (
            (xc - half_win).max(0.0) as usize,
            ((xc + half_win) as usize).min(w),
        );
        let (mut pk, mut pk_y) = (f64::MIN, band.y(CANOPY_MID_FT));
        if xa < xb && ey_a < ey_b {
            for y in ey_a..ey_b {
                for x in xa..xb {
                    let v = f64::from(search_map[(y, x)]);
                    if v.is_finite() && v > pk {
                        pk = v;
                        pk_y = y as f64;
                    }
                }
            }
        }
        let pk = if pk == f64::MIN { 0.0 } else { pk };
        features.push(EmitterFeatures {
            x_px: xc,
            remaining_upper: remaining[upper_idx][u],
            remaining_lower: lower_idx.and_then(|li| remaining[li][u]),
            excess_peak: pk,
            excess_height_ft: band.height_ft(pk_y),
        });
    }
    // A jet or its spot may spill into the next emitter's cell: only the
    // emitter with the strongest extra water among neighbours keeps it.
    let peaks: Vec<f64> = features.iter().map(|f| f.excess_peak).collect();
    let spot_owner: Vec<bool> = (0..peaks.len())
        .map(|u| {
            let left = u.checked_sub(1).map_or(f64::MIN, |k| peaks[k]);
            let right = peaks.get(u + 1).copied().unwrap_or(f64::MIN);
            peaks[u] >= left && peaks[u] >= right
        })
        .collect();

    // The extra-water threshold adapts to the row's noise: the typical (median)
    // emitter's peak is what misregistration and noise alone produce.
    let mut pk_sorted = peaks.clone();
    let typical_peak = median(&mut pk_sorted).unwrap_or(0.0);
    let spot_threshold = cfg
        .gusher_min_excess
        .max(GUSHER_NOISE_FACTOR * typical_peak);

    let mut reports = Vec::with_capacity(xs.len());
    let mut marks = Vec::new();
    for (u, (e, f)) in input.emitters.iter().zip(&features).enumerate() {
        let xc = f.x_px;
        let decision = decide(f, spot_owner[u], spot_threshold, geo, cfg);
        let decision = abstain(
            decision,
            f,
            coverage[u],
            ratio_noise,
            not_judgeable.is_some(),
        );
        let Decision {
            status,
            zone,
            score,
            reason,
        } = decision;
        let score = if effects.is_fallback() && status != Status::Inconclusive {
            0.5 + (score - 0.5) * FALLBACK_SCORE_SCALE
        } else {
            score
        };
        let zone_rows = |z: Option<Zone>| -> (f64, f64) {
            let top = band.top_px;
            let bot = band.bottom_px;
            match (z, geo.split_ft) {
                (Some(Zone::Upper), Some(sp)) => (top, band.y(sp)),
                (Some(Zone::Lower), Some(sp)) => (band.y(sp), bot),
                _ => (top, bot),
            }
        };
        let (y0, y1) = zone_rows(zone);
        if status.is_fault() {
            marks.push(ZoneMark {
                emitter: u,
                x0: xc - core,
                x1: xc + core,
                y0,
                y1,
            });
        }
        reports.push(EmitterReport {
            id: e.id.clone(),
            position_ft: e.position_ft,
            status,
            zone,
            score,
            panorama_px: Some([input.x0_px + e.position_ft / fpp, 0.5 * (y0 + y1)]),
            reason,
            lat_deg: None,
            lon_deg: None,
        });
    }
    let n_inconclusive = reports
        .iter()
        .filter(|r| r.status == Status::Inconclusive)
        .count();
    if not_judgeable.is_none() && n_inconclusive > 0 {
        warnings.push(format!(
            "{n_inconclusive} of {} emitters could not be judged (see each one's reason)",
            reports.len()
        ));
    }
    Ok(RowClassification {
        emitters: reports,
        features,
        difference,
        marks,
        warnings,
        canopy_band_px: (band.top_px, band.bottom_px),
        verdict: if not_judgeable.is_some() {
            Verdict::NotJudgeable
        } else {
            Verdict::Judged
        },
        verdict_reason: not_judgeable,
        ratio_noise,
    })
}

/// A call on one emitter: its status, the zone, how likely the call is right,
/// and why (always given for `inconclusive`).
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The status.
    pub status: Status,
    /// The fault zone (`None` when ok or inconclusive).
    pub zone: Option<Zone>,
    /// 0..1, how sure the classifier is of `status`.
    pub score: f64,
    /// Why, when that needs saying.
    pub reason: Option<String>,
}

impl Decision {
    fn inconclusive(reason: String) -> Self {
        Self {
            status: Status::Inconclusive,
            zone: None,
            score: 0.5,
            reason: Some(reason),
        }
    }
}

/// Turns a call the evidence does not support into `inconclusive`: a row that
/// cannot be judged, an emitter the videos did not film (coverage under
/// [`MIN_CELL_COVERAGE`]), one without sprayed canopy in the baseline, and a
/// plug or partial-plug call whose remaining effect is within
/// [`CONCLUSIVE_Z`] row-noise widths of a working emitter's.
fn abstain(
    d: Decision,
    f: &EmitterFeatures,
    coverage: f64,
    ratio_noise: f64,
    row_not_judgeable: bool,
) -> Decision {
    if row_not_judgeable {
        return Decision::inconclusive("the row's spray cannot be judged (see the row)".into());
    }
    if coverage < MIN_CELL_COVERAGE {
        return Decision::inconclusive(format!(
            "the videos cover only {:.0} % of this emitter's canopy (outside the filmed stretch, \
             or a run misses it)",
            coverage * 100.0
        ));
    }
    if f.remaining_upper.is_none() && f.remaining_lower.is_none() && d.status != Status::Gusher {
        return Decision::inconclusive(
            "too little sprayed canopy in the baseline around this emitter to judge it".into(),
        );
    }
    if matches!(d.status, Status::Plug | Status::PartialPlug) && ratio_noise.is_finite() {
        let r = match d.zone {
            Some(Zone::Upper) => f.remaining_upper,
            Some(Zone::Lower) => f.remaining_lower,
            _ => match (f.remaining_upper, f.remaining_lower) {
                (Some(u), Some(l)) => Some(0.5 * (u + l)),
                (a, b) => a.or(b),
            },
        };
        if let Some(r) = r {
            let z = (1.0 - r) / ratio_noise.max(1e-9);
            if z < CONCLUSIVE_Z {
                return Decision::inconclusive(format!(
                    "{:.0} % of the baseline spray remains, only {z:.1} noise widths below a \
                     working emitter (at least {CONCLUSIVE_Z} needed): check it by eye",
                    r * 100.0
                ));
            }
        }
    }
    d
}

/// The extra-water map searched for gushers when the row has no clear run.
///
/// Without a clear run the dry texture stays in both effect maps and cancels
/// only as far as the two runs' spray contrasts agree, so two kinds of pixel
/// are left out: those near pixels the baseline shows against the spray
/// direction (lines, sunlit ground and trunks: no wet canopy), and those where
/// the inspection is not clearly wet (a soaked spot is at water temperature;
/// a residue of texture over dry canopy is not).
fn fallback_spot_map(
    excess_s: &Array2<f32>,
    nb_map: &Array2<f32>,
    ni_map: &Array2<f32>,
    r_spot: usize,
) -> Array2<f32> {
    let not_canopy = nb_map.mapv(|b| if b < -FALLBACK_NOT_CANOPY { 1.0 } else { 0.0 });
    let near_not_canopy = box_mean(not_canopy.view(), r_spot, r_spot);
    let wet_i = box_mean(ni_map.view(), r_spot, r_spot);
    let mut out = excess_s.clone();
    Zip::from(&mut out)
        .and(&near_not_canopy)
        .and(&wet_i)
        .for_each(|e, &n, &wi| {
            if n > 0.0 || wi.is_nan() || wi < FALLBACK_SPOT_MIN_WET {
                *e = f32::NAN;
            }
        });
    out
}

/// Largest local shift searched between the runs, pixels.
const REALIGN_MAX_PX: i64 = 14;
/// High-pass radius of the texture matched by the re-alignment, pixels.
const REALIGN_HIGHPASS_PX: usize = 4;

/// `a - box_mean(a)`: the texture (gaps, trunks, leaf clusters) shared by every run.
fn high_pass(a: ArrayView2<'_, f32>) -> Array2<f32> {
    let m = box_mean(a, REALIGN_HIGHPASS_PX, REALIGN_HIGHPASS_PX);
    let mut out = a.to_owned();
    Zip::from(&mut out).and(&m).for_each(|o, &m| *o -= m);
    out
}

/// The integer shift `(dx, dy)` of `moving` that best matches `fixed` (normalised
/// cross-correlation of high-passed texture) over the window `xs x ys`.
fn best_shift(
    fixed: &Array2<f32>,
    moving: &Array2<f32>,
    xr: (usize, usize),
    yr: (usize, usize),
) -> (i64, i64) {
    const STEP: usize = 2;
    let (h, w) = fixed.dim();
    let ncc = |dx: i64, dy: i64| -> f64 {
        let (mut sab, mut saa, mut sbb) = (0f64, 0f64, 0f64);
        for y in (yr.0..yr.1).step_by(STEP) {
            let my = y as i64 + dy;
            if my < 0 || my >= h as i64 {
                continue;
            }
            for x in (xr.0..xr.1).step_by(STEP) {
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
            // Prefer the smaller shift on ties (no texture: no shift).
            sab / (saa * sbb).sqrt() - 1e-6 * (dx.abs() + dy.abs()) as f64
        } else {
            f64::MIN
        }
    };
    // Coarse grid every 2 px, then the 3 x 3 neighbourhood of its best.
    let mut best = (f64::MIN, (0i64, 0i64));
    for dy in (-REALIGN_MAX_PX..=REALIGN_MAX_PX).step_by(2) {
        for dx in (-REALIGN_MAX_PX..=REALIGN_MAX_PX).step_by(2) {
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

/// The baseline and inspection effect maps rebuilt cell by cell (one cell per
/// emitter) with the baseline and clear runs shifted to best match the
/// inspection locally, then smoothed. Columns outside every cell keep no shift.
fn realign(
    input: &RowInput<'_>,
    effects: &RowEffects,
    s: f32,
    xs: &[f64],
    half_cell_px: f64,
    rows: (usize, usize),
    r_smooth: usize,
) -> (Array2<f32>, Array2<f32>) {
    let (h, w) = input.inspection.dim();
    let mut d_b = effects.d_baseline.clone();
    let mut d_i = effects.d_inspection.clone();
    let Some(clear) = input.clear else {
        if let Some(level) = &effects.dry_level {
            // No clear run: only the baseline moves; its unsprayed level is per panorama row.
            let hp_i = high_pass(input.inspection);
            let hp_b = high_pass(input.baseline);
            for &xc in xs {
                let xa = (xc - half_cell_px).max(0.0) as usize;
                let xb = ((xc + half_cell_px).max(0.0) as usize).min(w);
                if xa >= xb || rows.0 >= rows.1 {
                    continue;
                }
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
        let eb = box_mean(d_b.view(), r_smooth, r_smooth).mapv(|v| s * v);
        let ei = box_mean(d_i.view(), r_smooth, r_smooth).mapv(|v| s * v);
        return (eb, ei);
    };
    let hp_i = high_pass(input.inspection);
    let hp_b = high_pass(input.baseline);
    let hp_c = high_pass(clear);
    let (ab, bb) = effects.map_baseline;
    let (ai, bi) = effects.map_inspection;
    let at = |a: &ArrayView2<'_, f32>, y: i64, x: i64| -> f32 {
        if y < 0 || x < 0 || y >= h as i64 || x >= w as i64 {
            f32::NAN
        } else {
            a[(y as usize, x as usize)]
        }
    };
    for &xc in xs {
        let xa = (xc - half_cell_px).max(0.0) as usize;
        let xb = ((xc + half_cell_px).max(0.0) as usize).min(w);
        if xa >= xb || rows.0 >= rows.1 {
            continue;
        }
        let sb = best_shift(&hp_i, &hp_b, (xa, xb), rows);
        let sc = best_shift(&hp_i, &hp_c, (xa, xb), rows);
        for y in 0..h {
            for x in xa..xb {
                let (yi, xi) = (y as i64, x as i64);
                let c = at(&clear, yi + sc.1, xi + sc.0);
                let b = at(&input.baseline, yi + sb.1, xi + sb.0);
                let i = input.inspection[(y, x)];
                d_b[(y, x)] = b - (ab * c + bb);
                d_i[(y, x)] = i - (ai * c + bi);
            }
        }
    }
    let eb = box_mean(d_b.view(), r_smooth, r_smooth).mapv(|v| s * v);
    let ei = box_mean(d_i.view(), r_smooth, r_smooth).mapv(|v| s * v);
    (eb, ei)
}

/// Status, zone and score of one emitter from its features.
fn decide(
    f: &EmitterFeatures,
    owns_spot: bool,
    spot_threshold: f64,
    geo: ZoneGeometry,
    cfg: &ClassifierConfig,
) -> Decision {
    let (status, zone, score) = decide_tuple(f, owns_spot, spot_threshold, geo, cfg);
    Decision {
        status,
        zone,
        score,
        reason: None,
    }
}

fn decide_tuple(
    f: &EmitterFeatures,
    owns_spot: bool,
    spot_threshold: f64,
    geo: ZoneGeometry,
    cfg: &ClassifierConfig,
) -> (Status, Option<Zone>, f64) {
    // Softness of the score's logistic, in remaining-effect units.
    const SOFT: f64 = 0.06;
    const SPOT_SOFT: f64 = 0.08;
    let classify_ratio = |r: f64| {
        if r < cfg.plug_max_remaining {
            Status::Plug
        } else if r < cfg.partial_max_remaining {
            Status::PartialPlug
        } else {
            Status::Ok
        }
    };
    let margin = |r: f64| {
        let d = [
            (r - cfg.plug_max_remaining).abs(),
            (r - cfg.partial_max_remaining).abs(),
        ];
        d[0].min(d[1])
    };
    if owns_spot && f.excess_peak > spot_threshold {
        let zone = match geo.split_ft {
            Some(sp) => {
                if f.excess_height_ft >= sp {
                    Zone::Upper
                } else {
                    Zone::Lower
                }
            }
            None => Zone::Whole,
        };
        let score = logistic((f.excess_peak - spot_threshold) / SPOT_SOFT);
        return (Status::Gusher, Some(zone), score.max(0.5));
    }
    let spot_margin = if owns_spot {
        (spot_threshold - f.excess_peak) / SPOT_SOFT
    } else {
        f64::MAX
    };
    match (f.remaining_upper, f.remaining_lower, geo.split_ft) {
        (Some(u), Some(l), Some(_)) => {
            let (su, sl) = (classify_ratio(u), classify_ratio(l));
            let m = margin(u).min(margin(l));
            let score = logistic(m / SOFT).min(logistic(spot_margin)).max(0.5);
            match (su, sl) {
                (Status::Ok, Status::Ok) => (Status::Ok, None, score),
                (s, Status::Ok) => (s, Some(Zone::Upper), logistic(margin(u) / SOFT).max(0.5)),
                (Status::Ok, s) => (s, Some(Zone::Lower), logistic(margin(l) / SOFT).max(0.5)),
                _ => {
                    let mean = 0.5 * (u + l);
                    (
                        classify_ratio(mean).max_fault(),
                        Some(Zone::Whole),
                        logistic(margin(mean) / SOFT).max(0.5),
                    )
                }
            }
        }
        (Some(r), None, _) | (None, Some(r), Some(_)) => {
            let s = classify_ratio(r);
            let zone = match (geo.split_ft, f.remaining_upper.is_some()) {
                (None, _) => Zone::Whole,
                (Some(_), true) => Zone::Upper,
                (Some(_), false) => Zone::Lower,
            };
            let score = logistic(margin(r) / SOFT)
                .min(logistic(spot_margin))
                .max(0.5);
            if s == Status::Ok {
                (Status::Ok, None, score)
            } else {
                (s, Some(zone), score)
            }
        }
        _ => (Status::Ok, None, 0.5),
    }
}

trait MaxFault {
    fn max_fault(self) -> Status;
}

impl MaxFault for Status {
    /// Both zones faulty but their mean is above the partial threshold: still a partial plug.
    fn max_fault(self) -> Status {
        if self == Status::Ok {
            Status::PartialPlug
        } else {
            self
        }
    }
}

#[cfg(test)]
mod flights;
#[cfg(test)]
mod tests;
