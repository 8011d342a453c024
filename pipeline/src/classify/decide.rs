//! Stage 6: status, zone and score of every emitter, and when to abstain.
//!
//! # Method
//! Gusher when the emitter owns a strong extra-water spot, else plug /
//! partial plug / ok from the remaining effect of each zone (FORMATS.md:
//! under a quarter, a quarter to three quarters; the thresholds are
//! [`ClassifierConfig`]'s); both zones faulty is `whole`. `score` is a
//! logistic of the margin to the nearest decision boundary. Then the
//! abstention rules turn calls the evidence does not support into
//! `inconclusive`, with the reason: a row that cannot be judged, an emitter
//! the videos did not film, one without sprayed canopy, and a fault call
//! too close to a working emitter in units of the row's own noise.

use orchard_formats::{Status, Zone};

use super::features::EmitterFeatures;
use super::{ClassifierConfig, TINY, ZoneGeometry};

/// Softness of the score's logistic, in remaining-effect units: a ratio this
/// far from the nearest threshold scores 0.73.
const RATIO_SOFTNESS: f64 = 0.06;
/// Softness of the gusher score's logistic, in extra-water units.
const SPOT_SOFTNESS: f64 = 0.08;
/// The score of a call with no margin either way, and of every
/// `inconclusive`: no better than a coin.
const COIN_SCORE: f64 = 0.5;

/// A row whose baseline canopy effect is below this many widths of its own
/// pixel noise (the robust spread of the never-wet sky/ground anchor fit) is not
/// judgeable: a zone's remaining-effect ratio is then dominated by texture and
/// noise. Set between the weakest spray that must be judged (the targets ask
/// for calls at 1x the pixel noise) and the weakest one that produced false
/// calls on another renderer's flights (0.4x).
pub(super) const MIN_JUDGEABLE_SNR: f64 = 0.7;
/// A sprayed canopy band shorter than this cannot hold the emitter zones (a
/// wrong `standoff_ft` or a wrong scale): the row is not judgeable, feet.
const MIN_JUDGEABLE_BAND_FT: f64 = 3.5;
/// A fault call (plug or partial plug) is made only when its remaining-effect
/// ratio lies at least this many row-noise widths below a working emitter's
/// ratio of 1 (the row noise is the robust spread, 1.4826 x MAD, of every
/// zone's ratio on the row): 2.33 is the one-sided 1 % point of a normal
/// distribution, so a working zone is called faulty by noise alone in about
/// one case in a hundred. Nearer calls are `inconclusive`; and a row is not
/// judgeable when even a full plug (ratio at the plug threshold) would be
/// less than this many row-noise widths from a working emitter.
const CONCLUSIVE_Z: f64 = 2.33;
/// An emitter whose canopy cell is covered by every run on less than this
/// fraction of its pixels is `inconclusive` (the videos did not film it).
const MIN_CELL_COVERAGE: f64 = 0.6;
/// Without a clear run the emitter scores are pulled toward 0.5 by this factor.
pub(super) const FALLBACK_SCORE_SCALE: f64 = 0.8;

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
    /// A conclusive call (no reason needed).
    fn call(status: Status, zone: Option<Zone>, score: f64) -> Self {
        Self {
            status,
            zone,
            score,
            reason: None,
        }
    }

    /// The decision on every emitter of a row that cannot be judged.
    pub(super) fn row_not_judgeable() -> Self {
        Self::inconclusive("the row's spray cannot be judged (see the row)".into())
    }

    fn inconclusive(reason: String) -> Self {
        Self {
            status: Status::Inconclusive,
            zone: None,
            score: COIN_SCORE,
            reason: Some(reason),
        }
    }
}

/// Why a row cannot be judged, in the order the checks apply: its spray SNR
/// (`snr`, from the effects), the height of its canopy band (`band_ft`), and
/// whether a full plug could stand out of the row's ratio noise.
pub(super) fn row_not_judgeable(
    snr: f64,
    band_ft: f64,
    ratio_noise: f64,
    cfg: &ClassifierConfig,
) -> Option<String> {
    if snr < MIN_JUDGEABLE_SNR {
        Some(format!(
            "the spray barely shows on this row (baseline effect {snr:.1} x the video's noise, \
             at least {MIN_JUDGEABLE_SNR} needed): fly again on a hotter, drier afternoon \
             (a larger air-water temperature difference)"
        ))
    } else if band_ft < MIN_JUDGEABLE_BAND_FT {
        Some(format!(
            "the sprayed canopy band is only {band_ft:.1} ft tall, too short to hold the \
             emitter zones: check standoff_ft and the camera's hfov_deg"
        ))
    } else if ratio_noise.is_finite() && (1.0 - cfg.plug_max_remaining) < CONCLUSIVE_Z * ratio_noise
    {
        Some(format!(
            "the spray effect varies too much along this row to tell a plugged emitter from a \
             working one (spread of the remaining effect {ratio_noise:.2}): fly again on a \
             hotter, drier afternoon, with the camera square to the row"
        ))
    } else {
        None
    }
}

/// What a row's decisions share.
#[derive(Debug, Clone)]
pub(super) struct RowEvidence<'a> {
    /// The emitter type's geometry.
    pub geo: ZoneGeometry,
    /// The thresholds.
    pub cfg: &'a ClassifierConfig,
    /// Extra water above which a spot's owner is a gusher.
    pub spot_threshold: f64,
    /// The row's ratio noise (NaN: unknown).
    pub ratio_noise: f64,
    /// Whether the row can be judged at all.
    pub judgeable: bool,
    /// Whether the row had no clear run (scores pulled toward 0.5).
    pub fallback: bool,
}

impl RowEvidence<'_> {
    /// The decision on one emitter: [`decide`], then [`abstain`], then the
    /// no-clear-run score reduction.
    pub fn decide(&self, f: &EmitterFeatures, owns_spot: bool, coverage: f64) -> Decision {
        let d = decide(f, owns_spot, self.spot_threshold, self.geo, self.cfg);
        let mut d = abstain(d, f, coverage, self.ratio_noise, !self.judgeable);
        if self.fallback && d.status != Status::Inconclusive {
            d.score = COIN_SCORE + (d.score - COIN_SCORE) * FALLBACK_SCORE_SCALE;
        }
        d.score = super::calibrate::calibrated_score(d.status, d.score);
        d
    }
}

/// Turns a call the evidence does not support into `inconclusive`: a row that
/// cannot be judged, an emitter the videos did not film (coverage under
/// [`MIN_CELL_COVERAGE`]), one without sprayed canopy in the baseline, and a
/// plug or partial-plug call whose remaining effect is within
/// [`CONCLUSIVE_Z`] row-noise widths of a working emitter's.
pub(super) fn abstain(
    d: Decision,
    f: &EmitterFeatures,
    coverage: f64,
    ratio_noise: f64,
    row_not_judgeable: bool,
) -> Decision {
    if row_not_judgeable {
        return Decision::row_not_judgeable();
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
            let z = (1.0 - r) / ratio_noise.max(TINY);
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

fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// Status, zone and score of one emitter from its features (no abstention).
pub(super) fn decide(
    f: &EmitterFeatures,
    owns_spot: bool,
    spot_threshold: f64,
    geo: ZoneGeometry,
    cfg: &ClassifierConfig,
) -> Decision {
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
    let ratio_score = |r: f64| logistic(margin(r) / RATIO_SOFTNESS).max(COIN_SCORE);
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
        let score = logistic((f.excess_peak - spot_threshold) / SPOT_SOFTNESS);
        return Decision::call(Status::Gusher, Some(zone), score.max(COIN_SCORE));
    }
    let spot_margin = if owns_spot {
        (spot_threshold - f.excess_peak) / SPOT_SOFTNESS
    } else {
        f64::MAX
    };
    match (f.remaining_upper, f.remaining_lower, geo.split_ft) {
        (Some(u), Some(l), Some(_)) => {
            let (su, sl) = (classify_ratio(u), classify_ratio(l));
            let m = margin(u).min(margin(l));
            let score = logistic(m / RATIO_SOFTNESS)
                .min(logistic(spot_margin))
                .max(COIN_SCORE);
            match (su, sl) {
                (Status::Ok, Status::Ok) => Decision::call(Status::Ok, None, score),
                (s, Status::Ok) => Decision::call(s, Some(Zone::Upper), ratio_score(u)),
                (Status::Ok, s) => Decision::call(s, Some(Zone::Lower), ratio_score(l)),
                _ => {
                    let mean = 0.5 * (u + l);
                    Decision::call(
                        at_least_partial(classify_ratio(mean)),
                        Some(Zone::Whole),
                        ratio_score(mean),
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
            let score = logistic(margin(r) / RATIO_SOFTNESS)
                .min(logistic(spot_margin))
                .max(COIN_SCORE);
            if s == Status::Ok {
                Decision::call(Status::Ok, None, score)
            } else {
                Decision::call(s, Some(zone), score)
            }
        }
        _ => Decision::call(Status::Ok, None, COIN_SCORE),
    }
}

/// Both zones faulty but their mean is above the partial threshold: still a partial plug.
fn at_least_partial(s: Status) -> Status {
    if s == Status::Ok {
        Status::PartialPlug
    } else {
        s
    }
}
