//! The hot/cold anomaly classifier: from the registered clear, baseline and
//! inspection panoramas of a row to one status per emitter.
//!
//! # Method
//! 1. **Gain normalisation.** Every panorama is in its own run's grey units
//!    (automatic gain differs between runs). Sky above the row and ground below
//!    it are never wet, so the clear panorama is mapped into each sprayed run's
//!    units by a robust line fit on those rows (Tukey IRLS), through a
//!    power-law change of the camera response when that fits the anchors
//!    clearly better (the automatic gain may change the response's exponent
//!    between runs, which a line would carry into the mid-grey canopy as a
//!    false spray effect). The spray effect of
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
//! When the baseline shows no wetting pattern to fit (the plumes overlap so
//! much that the canopy is wetted evenly along the row, or the spray barely
//! shows) the unsprayed level cannot be told from the sprayed one: the row is
//! `not_judgeable` ("fly the clear run"), its polarity reading carries no
//! weight, and it is never a failed row.
//!
//! # Not judgeable
//! A row is `not_judgeable` (every emitter `inconclusive`, no fault call,
//! the reason says what to do) when its spray cannot be read: no wetting
//! pattern without a clear run, no sprayed canopy band, a spray effect under
//! 0.7x the anchor noise, a band too short for the zones, or remaining-effect
//! ratios too spread for a full plug to stand out (`decide`).

//!
//! # Stages
//! [`classify_row`] runs the stages in this order, each in its own module,
//! each using only the ones before it and the shared types here:
//! `effects` (gain normalisation, polarity: [`row_effects`]), `band` (canopy
//! band), `locate` (emitter columns), `realign` (per-cell re-registration),
//! `features` (remaining effect, coverage, extra water: [`EmitterFeatures`])
//! and `decide` (status, zone, score and abstention: [`Decision`]).

mod band;
pub mod calibrate;
mod decide;
mod effects;
mod features;
mod filters;
mod locate;
mod noclear;
mod realign;

use ndarray::{Array2, ArrayView2};
use orchard_formats::{
    EmitterKind, EmitterReport, EmitterSpec, Palette, SprayPolarity, Status, Verdict,
};

use crate::Error;
use crate::report::ZoneMark;
use band::Band;
use decide::RowEvidence;
use effects::water_sign;
use features::{ExcessMaps, RemainingEffect, SpotEvidence};
use locate::EmitterColumns;

pub use decide::Decision;
pub use effects::{PolarityEstimate, RowEffects, estimate_polarity, flight_polarity, row_effects};
pub use features::EmitterFeatures;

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

/// The along-row wetting of one unit at `r` profile widths from it: the
/// flat-topped `exp(-r^4)` the emitter geometry describes (1 in front of the
/// unit, about a third at one width, nothing beyond two).
fn wetting_profile(r: f64) -> f64 {
    (-(r * r) * (r * r)).exp()
}

/// Smoothing radius of the effect maps, feet (about the size of a leaf
/// cluster: it averages the sensor noise without blurring the zone edges).
const SMOOTH_FT: f64 = 0.12;
/// Row-wide fits (the sky/ground anchors, the dry-level comb) use every
/// column of a panorama up to this wide and a stride of `width / SAMPLE_COLUMNS`
/// beyond: a bound on their cost on long rows, not a physical figure.
const SAMPLE_COLUMNS: usize = 1500;
/// Fewest covered panorama rows for a sky/ground anchor fit or a per-row
/// dry-level fit (fewer: the panoramas are not a row's height).
const MIN_COVERED_ROWS: usize = 20;
/// The middle of the covered rows, in tenths of them from the top
/// (3/10..7/10): canopy for sure, whatever the standoff and framing.
const MIDDLE_ROWS_TENTHS: (usize, usize) = (3, 7);
/// Floor of a noise or typical effect before it divides (a numerical guard,
/// far below any real grey noise or spray effect).
const TINY: f64 = 1e-9;

/// A pixel radius from a radius in feet: rounded, at least 1.
fn radius_px(radius_ft: f64, ft_per_px: f64) -> usize {
    ((radius_ft / ft_per_px).round() as usize).max(1)
}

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

impl RowInput<'_> {
    /// The manifest's emitter columns on the panorama, in emitter order.
    fn nominal_columns(&self) -> Vec<f64> {
        self.emitters
            .iter()
            .map(|e| self.x0_px + e.position_ft / self.ft_per_px)
            .collect()
    }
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

/// The panorama rows `lo..hi` in the middle of the covered `rows` (see
/// [`MIDDLE_ROWS_TENTHS`]); `rows` must not be empty.
fn middle_rows(rows: &[usize]) -> (usize, usize) {
    let (from, to) = MIDDLE_ROWS_TENTHS;
    (rows[rows.len() * from / 10], rows[rows.len() * to / 10])
}

/// Classifies every emitter of a row.
///
/// `effects` comes from [`row_effects`] for the same input; `polarity` is the
/// flight's (it sets which way "more spray" points).
///
/// A row whose spray cannot be judged (the effects say so, or the baseline
/// shows no sprayed canopy band) is classified `not_judgeable` with the
/// reason, every emitter `inconclusive`: never a failed row.
///
/// A row with a clear run that is not judgeable as the clear run maps it is
/// classified again with the unsprayed level its own wetting pattern shows
/// (see [`RowEffects`]' pattern correction: an automatic-gain response
/// change can misplace the mapped canopy by more than the spray's effect),
/// and that classification is kept when it can be judged.
///
/// # Errors
/// None today; the `Result` is kept for input the stages may refuse.
pub fn classify_row(
    input: &RowInput<'_>,
    effects: &RowEffects,
    polarity: SprayPolarity,
    cfg: &ClassifierConfig,
) -> Result<RowClassification, Error> {
    let first = classify_with(input, effects, polarity, cfg)?;
    if first.verdict == Verdict::NotJudgeable
        && effects.not_judgeable.is_none()
        && let Some(corrected) = effects.pattern_corrected(input)
    {
        let second = classify_with(input, &corrected, polarity, cfg)?;
        if second.verdict == Verdict::Judged {
            return Ok(second);
        }
    }
    Ok(first)
}

/// [`classify_row`] with the given effects, no second try.
fn classify_with(
    input: &RowInput<'_>,
    effects: &RowEffects,
    polarity: SprayPolarity,
    cfg: &ClassifierConfig,
) -> Result<RowClassification, Error> {
    let geo = ZoneGeometry::of(input.kind);
    let sign = water_sign(polarity, input.palette);
    let r_smooth = radius_px(SMOOTH_FT, input.ft_per_px);
    let mut warnings = effects.warnings.clone();

    if let Some(reason) = &effects.not_judgeable {
        return Ok(not_judgeable_row(input, warnings, reason.clone()));
    }
    // Where the canopy is and where each emitter sits, from the row-level effect.
    let smoothed = effects.smoothed_baseline(sign, r_smooth);
    let band = match Band::find(input, effects, &smoothed) {
        Ok(b) => b,
        Err(band::NoBand(reason)) => return Ok(not_judgeable_row(input, warnings, reason)),
    };
    warnings.extend(band.height_warning());
    let columns = EmitterColumns::locate(input, &smoothed, &band, geo, cfg);
    warnings.extend(columns.warning.clone());

    // The effects again, re-registered cell by cell, and what they say per emitter.
    let maps = realign::realign(
        input,
        effects,
        sign,
        &columns.x_px,
        0.5 * geo.spacing_ft / input.ft_per_px,
        band.rows_px(),
        r_smooth,
    );
    let zones = features::zone_bands(geo, &band);
    let remaining = RemainingEffect::measure(&maps, &zones, &band, &columns.x_px, geo, cfg);
    let coverage = features::coverage(input, &columns.x_px, band.rows_px(), geo);
    let excess = ExcessMaps::new(&maps, &remaining, input.ft_per_px, effects.is_fallback());
    let features = features::emitter_features(&excess, &remaining, &zones, &band, &columns, geo);
    let spots = SpotEvidence::of(&features, cfg);

    // The row's verdict, then one decision per emitter.
    let verdict_reason =
        decide::row_not_judgeable(effects.snr, band.tall_ft(), remaining.noise, cfg);
    let evidence = RowEvidence {
        geo,
        cfg,
        spot_threshold: spots.threshold,
        ratio_noise: remaining.noise,
        judgeable: verdict_reason.is_none(),
        fallback: effects.is_fallback(),
    };
    let core_px = geo.core_half_ft / input.ft_per_px;
    let mut reports = Vec::with_capacity(features.len());
    let mut marks = Vec::new();
    for (u, (e, f)) in input.emitters.iter().zip(&features).enumerate() {
        let d = evidence.decide(f, spots.owner[u], coverage[u]);
        let (y0, y1) = band.zone_rows(d.zone, geo.split_ft);
        if d.status.is_fault() {
            marks.push(ZoneMark {
                emitter: u,
                x0: f.x_px - core_px,
                x1: f.x_px + core_px,
                y0,
                y1,
            });
        }
        reports.push(EmitterReport {
            id: e.id.clone(),
            position_ft: e.position_ft,
            status: d.status,
            zone: d.zone,
            score: d.score,
            panorama_px: Some([
                input.x0_px + e.position_ft / input.ft_per_px,
                0.5 * (y0 + y1),
            ]),
            reason: d.reason,
            lat_deg: None,
            lon_deg: None,
        });
    }
    let n_inconclusive = reports
        .iter()
        .filter(|r| r.status == Status::Inconclusive)
        .count();
    if verdict_reason.is_none() && n_inconclusive > 0 {
        warnings.push(format!(
            "{n_inconclusive} of {} emitters could not be judged (see each one's reason)",
            reports.len()
        ));
    }
    Ok(RowClassification {
        emitters: reports,
        features,
        difference: excess.difference,
        marks,
        warnings,
        canopy_band_px: (band.top_px, band.bottom_px),
        verdict: if verdict_reason.is_some() {
            Verdict::NotJudgeable
        } else {
            Verdict::Judged
        },
        verdict_reason,
        ratio_noise: remaining.noise,
    })
}

/// The classification of a row whose spray cannot be judged (`reason`, with
/// what to do): every emitter `inconclusive`, no fault call, no marks.
fn not_judgeable_row(
    input: &RowInput<'_>,
    warnings: Vec<String>,
    reason: String,
) -> RowClassification {
    let emitters = input
        .emitters
        .iter()
        .map(|e| {
            let d = decide::Decision::row_not_judgeable();
            EmitterReport {
                id: e.id.clone(),
                position_ft: e.position_ft,
                status: d.status,
                zone: d.zone,
                score: d.score,
                panorama_px: None,
                reason: d.reason,
                lat_deg: None,
                lon_deg: None,
            }
        })
        .collect();
    let features = input
        .nominal_columns()
        .into_iter()
        .map(|x_px| EmitterFeatures {
            x_px,
            remaining_upper: None,
            remaining_lower: None,
            excess_peak: 0.0,
            excess_height_ft: f64::NAN,
        })
        .collect();
    RowClassification {
        emitters,
        features,
        difference: Array2::from_elem(input.inspection.dim(), f32::NAN),
        marks: Vec::new(),
        warnings,
        canopy_band_px: (f64::NAN, f64::NAN),
        verdict: Verdict::NotJudgeable,
        verdict_reason: Some(reason),
        ratio_noise: f64::NAN,
    }
}

#[cfg(test)]
mod flights;
#[cfg(test)]
mod tests;
