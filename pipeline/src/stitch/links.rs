//! Stage 3b, keyframe links: each keyframe against the next `link_span`
//! keyframes by full-resolution phase correlation on the predicted overlap
//! (its halves give the relative rotation) and, optionally, by ORB features
//! ([`features`]); the measurement that is kept is decided per link.

use rayon::prelude::*;
use serde::Serialize;

use super::config::StitchConfig;
use super::keyframes::Keyframes;
use super::motion::ChainedPlacement;
use super::{features, graph, interval};
use crate::Error;
use crate::correlate::{Shift, phase_shift};

/// Minimum phase-correlation peak for a keyframe link.
const MIN_LINK_RESPONSE: f64 = 0.02;
/// A keyframe link may correct the chained prediction by at most this, pixels
/// (plus a share of the chained distance, see `LINK_TOLERANCE_FRAC`).
const LINK_TOLERANCE_PX: f64 = 4.0;
/// Share of the chained distance a link may correct.
const LINK_TOLERANCE_FRAC: f64 = 0.3;
/// Smallest overlap of a link, fraction of the frame width.
const MIN_LINK_OVERLAP_FRAC: f64 = 0.35;
/// Smallest overlap of a link, as a divisor of the frame height (the overlap
/// keeps at least half the rows: the vertical jitter of a gimbal is far less).
const MIN_LINK_OVERLAP_HEIGHT_DIVISOR: isize = 2;
/// Largest plausible rotation between two keyframes, radians (3 degrees).
const MAX_LINK_ROTATION_RAD: f64 = 0.052;
/// Feature and phase-correlation links agreeing within this are the same, pixels.
const FEATURE_PHASE_AGREE_PX: f64 = 2.0;
/// A feature link with this many inliers beats a disagreeing weak phase peak.
const STRONG_FEATURE_INLIERS: usize = 40;
/// A phase-correlation peak at least this strong is kept over disagreeing features.
const STRONG_PHASE_RESPONSE: f64 = 0.15;
/// A keyframe gap without a measured link is refused when more than this
/// share of its frame-to-frame motion estimates were weak.
const MAX_GUESSED_SHARE: f64 = 0.5;
/// Inliers giving a feature link full weight in the graph.
pub(super) const FULL_WEIGHT_INLIERS: f64 = 100.0;
/// Graph weights of the measured links lie in this range (the weight is the
/// correlation peak or the inlier share): a weak measurement still counts a
/// little against the chain links (`poses::CHAIN_LINK_WEIGHT`), a strong one no
/// more than full weight.
const LINK_WEIGHT_RANGE: (f64, f64) = (0.05, 1.0);

/// Which registration gave a keyframe link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum LinkSource {
    /// No usable measurement.
    None,
    /// Phase correlation only (no feature fit).
    Phase,
    /// Features (agreeing with phase correlation, or without it).
    Feature,
    /// Features and phase correlation disagree; the features won.
    DisagreeFeature,
    /// Features and phase correlation disagree; phase correlation won.
    DisagreePhase,
}

/// How the keyframe links were measured (see [`StitchConfig::feature_links`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LinkSources {
    /// Links from features (agreeing with phase correlation or without it).
    pub feature: usize,
    /// Links from phase correlation alone (the feature fit failed).
    pub phase: usize,
    /// Disagreements decided for the features.
    pub disagree_feature: usize,
    /// Disagreements decided for phase correlation.
    pub disagree_phase: usize,
}

/// A keyframe link as measured.
#[derive(Debug, Clone, Copy)]
pub(super) struct MeasuredLink {
    /// The translation link, `None` when no measurement passed.
    pub(super) link: Option<graph::Link>,
    /// Which registration gave it.
    pub(super) source: LinkSource,
    /// Rotation of the later keyframe relative to the earlier one, radians.
    pub(super) rotation_rad: Option<f64>,
    /// Where in the earlier keyframe the translation was measured (its
    /// overlap's centre); `None` for a link between the frame centres.
    pub(super) centre_a: Option<[f64; 2]>,
}

/// Every keyframe link tried, in the order of `pairs`.
pub(super) struct MeasuredLinks {
    /// `(a, b)` keyframe pairs, `a < b`.
    pub(super) pairs: Vec<(usize, usize)>,
    /// The measurement of each pair.
    pub(super) links: Vec<MeasuredLink>,
}

impl MeasuredLinks {
    /// Measures the links of every keyframe to its next `config.link_span`
    /// keyframes (`w x h` frames), predicted by the chained motion.
    ///
    /// # Errors
    /// [`Error::OpenCv`] from phase correlation or the feature path.
    pub(super) fn measure(
        keys: &Keyframes,
        chain: &ChainedPlacement,
        w: usize,
        h: usize,
        config: &StitchConfig,
    ) -> Result<Self, Error> {
        let nk = keys.len();
        let pairs: Vec<(usize, usize)> = (0..nk)
            .flat_map(|a| ((a + 1)..(a + 1 + config.link_span).min(nk)).map(move |b| (a, b)))
            .collect();
        // Features of the stretched keyframes (only when the feature path is on).
        let feats: Vec<Option<features::Features>> = if config.feature_links {
            keys.prepped
                .par_iter()
                .map(|p| -> Result<_, Error> {
                    Ok(Some(features::detect(&features::stretch(p, w, h)?)?))
                })
                .collect::<Result<_, _>>()?
        } else {
            (0..nk).map(|_| None).collect()
        };
        let links = pairs
            .par_iter()
            .map(|&(a, b)| {
                let pred = chain.delta(keys.frames[a], keys.frames[b]);
                let fb = (&feats[a], &feats[b]);
                let overlap = chain.interval.then_some(interval::MIN_OVERLAP_SIDE_FRAC);
                let (pa, pb) = (&keys.prepped[a], &keys.prepped[b]);
                measure_pair(pa, pb, fb, (a, b), (w, h), pred, overlap)
            })
            .collect::<Result<_, _>>()?;
        let measured = Self { pairs, links };
        measured.check_chained(keys, chain)?;
        Ok(measured)
    }

    /// Refuses a run whose keyframes cannot be chained: no keyframe link
    /// measured at all, or a gap between
    /// consecutive keyframes that no measured link spans, where the chained
    /// motion is mostly a guess too (more than `MAX_GUESSED_SHARE` of its
    /// frames had a weak motion estimate: unrelated frames, a scene cut, no
    /// texture). Such a panorama would be placed by guesswork (collapsed, or
    /// stretched), so it is not written.
    ///
    /// # Errors
    /// [`Error::CannotChain`] naming the first such gap.
    fn check_chained(&self, keys: &Keyframes, chain: &ChainedPlacement) -> Result<(), Error> {
        // No keyframe link measured at all: nothing but guesswork places the run.
        if keys.len() > 1 && self.links.iter().all(|m| m.link.is_none()) {
            let last = keys.frames[keys.len() - 1];
            return Err(Error::CannotChain {
                path: chain.path.clone(),
                from_frame: keys.frames[0],
                to_frame: last,
                reason: format!(
                    "none of the {} keyframe links could be measured (unrelated frames, a scene cut or no texture); refusing to write a panorama placed by guesswork",
                    self.pairs.len()
                ),
            });
        }
        for k in 1..keys.len() {
            let spanned = self
                .pairs
                .iter()
                .zip(&self.links)
                .any(|(&(a, b), m)| m.link.is_some() && a < k && b >= k);
            if spanned {
                continue;
            }
            let (fa, fb) = (keys.frames[k - 1], keys.frames[k]);
            let guessed = chain.weak[fa + 1..=fb].iter().filter(|w| **w).count();
            if guessed as f64 > MAX_GUESSED_SHARE * (fb - fa) as f64 {
                return Err(Error::CannotChain {
                    path: chain.path.clone(),
                    from_frame: fa,
                    to_frame: fb,
                    reason: format!(
                        "no keyframe link between them and {guessed} of their {} frame-to-frame motion estimates are weak (unrelated frames, a scene cut or no texture); refusing to write a panorama placed by guesswork",
                        fb - fa
                    ),
                });
            }
        }
        Ok(())
    }

    /// How the links were measured (before the graph's outlier rejection).
    pub(super) fn sources(&self) -> LinkSources {
        let count = |s: LinkSource| self.links.iter().filter(|m| m.source == s).count();
        LinkSources {
            feature: count(LinkSource::Feature),
            phase: count(LinkSource::Phase),
            disagree_feature: count(LinkSource::DisagreeFeature),
            disagree_phase: count(LinkSource::DisagreePhase),
        }
    }

    /// Warnings about the feature path: disagreements and fallbacks.
    pub(super) fn warn_feature_sources(&self, sources: &LinkSources, warnings: &mut Vec<String>) {
        let disagree = sources.disagree_feature + sources.disagree_phase;
        if disagree > 0 {
            warnings.push(format!(
                "{disagree} of {} keyframe links: features and phase correlation disagree by more than {FEATURE_PHASE_AGREE_PX} px ({} kept the features, {} the phase correlation)",
                self.pairs.len(),
                sources.disagree_feature,
                sources.disagree_phase
            ));
        }
        if sources.phase > 0 {
            warnings.push(format!(
                "{} of {} keyframe links fell back to phase correlation (too few feature inliers)",
                sources.phase,
                self.pairs.len()
            ));
        }
    }

    /// The rotation measured on each link: `(frame a, frame b, degrees of b
    /// relative to a)`.
    pub(super) fn rotations_deg(&self, keys: &Keyframes) -> Vec<(usize, usize, f64)> {
        self.pairs
            .iter()
            .zip(&self.links)
            .filter_map(|(&(a, b), m)| {
                m.rotation_rad
                    .map(|r| (keys.frames[a], keys.frames[b], r.to_degrees()))
            })
            .collect()
    }
}

/// Measures the link between keyframes `a` and `b` (their prepared frames and
/// features) given the chained prediction `pred` of `pos[b] - pos[a]`.
fn measure_pair(
    pa: &[f32],
    pb: &[f32],
    feats: (&Option<features::Features>, &Option<features::Features>),
    (a, b): (usize, usize),
    (w, h): (usize, usize),
    pred: [f64; 2],
    interval_overlap: Option<f64>,
) -> Result<MeasuredLink, Error> {
    let tol = LINK_TOLERANCE_PX + LINK_TOLERANCE_FRAC * pred[0].hypot(pred[1]);
    let phase = measure_link(pa, pb, w, h, pred, interval_overlap)?
        .filter(|p| (p.delta[0] - pred[0]).hypot(p.delta[1] - pred[1]) <= tol);
    let feature = match feats {
        (Some(fa), Some(fb)) => features::match_pair(fa, fb, w, h, pred, tol)?,
        _ => None,
    };
    let none = MeasuredLink {
        link: None,
        source: LinkSource::None,
        rotation_rad: None,
        centre_a: None,
    };
    let Some((delta, weight, source)) = choose_link(phase.map(|p| (p.delta, p.response)), feature)
    else {
        return Ok(none);
    };
    // Feature deltas are between frame centres already; phase
    // correlation measures the overlap's centre.
    let by_features = matches!(source, LinkSource::Feature | LinkSource::DisagreeFeature);
    let (rotation_rad, centre_a) = match (by_features, feature, phase) {
        (true, Some(f), _) => (Some(f.rotation_rad), None),
        (_, _, Some(p)) => (p.rotation_rad, Some(p.centre_a)),
        _ => (None, None),
    };
    Ok(MeasuredLink {
        link: Some(graph::Link {
            from: a,
            to: b,
            delta,
            weight,
        }),
        source,
        rotation_rad,
        centre_a,
    })
}

/// Graph weight of a phase-correlation link, from its peak.
fn phase_weight(response: f64) -> f64 {
    response.clamp(LINK_WEIGHT_RANGE.0, LINK_WEIGHT_RANGE.1)
}

/// Graph weight of a feature link, from its inlier support.
fn feature_weight(f: &features::FeatureLink) -> f64 {
    (f.inliers as f64 / FULL_WEIGHT_INLIERS).clamp(LINK_WEIGHT_RANGE.0, LINK_WEIGHT_RANGE.1)
}

/// Decides a keyframe link from its phase-correlation measurement
/// `(delta, peak)` and its feature fit: `(delta, graph weight, source)`.
/// Features are used when they agree with phase correlation or it failed;
/// phase correlation is the fallback; a disagreement goes to the features only
/// with strong inlier support against a weak correlation peak.
pub(super) fn choose_link(
    phase: Option<([f64; 2], f64)>,
    feature: Option<features::FeatureLink>,
) -> Option<([f64; 2], f64, LinkSource)> {
    Some(match (phase, feature) {
        (None, None) => return None,
        (Some((m, resp)), None) => (m, phase_weight(resp), LinkSource::Phase),
        (None, Some(f)) => (f.delta, feature_weight(&f), LinkSource::Feature),
        (Some((m, resp)), Some(f)) => {
            let gap = (m[0] - f.delta[0]).hypot(m[1] - f.delta[1]);
            if gap <= FEATURE_PHASE_AGREE_PX {
                (f.delta, feature_weight(&f), LinkSource::Feature)
            } else if f.inliers >= STRONG_FEATURE_INLIERS && resp < STRONG_PHASE_RESPONSE {
                (f.delta, feature_weight(&f), LinkSource::DisagreeFeature)
            } else {
                (m, phase_weight(resp), LinkSource::DisagreePhase)
            }
        }
    })
}

/// A keyframe link measured by phase correlation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PhaseLink {
    /// `pos[b] - pos[a]` at the overlap's centre, full-resolution pixels.
    pub(super) delta: [f64; 2],
    /// Correlation peak of the whole overlap.
    pub(super) response: f64,
    /// Overlap centre in frame a's pixels.
    pub(super) centre_a: [f64; 2],
    /// In-plane rotation of frame b relative to frame a, radians, from the
    /// shifts of the overlap's halves; `None` when a half has no clear peak.
    pub(super) rotation_rad: Option<f64>,
}

/// Measures `pos[b] - pos[a]` (frame placement, full-res pixels) given the
/// prediction, by phase correlation of the predicted overlap, and the relative
/// rotation from the overlap's left/right and top/bottom halves. `None` when
/// the overlap is too small or the peak is weak. The overlap must keep
/// `MIN_LINK_OVERLAP_FRAC` of the width and half the height (video: the row
/// runs along x), or, with `interval_overlap`, that fraction of each side
/// (interval shots: large motion along either axis).
///
/// # Errors
/// [`Error::OpenCv`] from the phase correlation.
pub(super) fn measure_link(
    a: &[f32],
    b: &[f32],
    w: usize,
    h: usize,
    pred: [f64; 2],
    interval_overlap: Option<f64>,
) -> Result<Option<PhaseLink>, Error> {
    let (sx, sy) = (pred[0].round() as isize, pred[1].round() as isize);
    let ow = w as isize - sx.abs();
    let oh = h as isize - sy.abs();
    let too_small = match interval_overlap {
        None => {
            (ow as f64) < MIN_LINK_OVERLAP_FRAC * w as f64
                || oh < (h as isize) / MIN_LINK_OVERLAP_HEIGHT_DIVISOR
        }
        Some(frac) => (ow as f64) < frac * w as f64 || (oh as f64) < frac * h as f64,
    };
    if too_small || ow < 8 || oh < 8 {
        return Ok(None);
    }
    let (ow, oh) = (ow as usize, oh as usize);
    // Frame a pixel x shows the point frame b shows at x - pred.
    let (ax0, bx0) = if sx >= 0 {
        (sx as usize, 0)
    } else {
        (0, (-sx) as usize)
    };
    let (ay0, by0) = if sy >= 0 {
        (sy as usize, 0)
    } else {
        (0, (-sy) as usize)
    };
    // Sub-rectangle (x, y, width, height) of the overlap, in both frames.
    let crop = |src: &[f32], x0: usize, y0: usize, r: [usize; 4]| -> Vec<f32> {
        let mut out = Vec::with_capacity(r[2] * r[3]);
        for y in y0 + r[1]..y0 + r[1] + r[3] {
            out.extend_from_slice(&src[y * w + x0 + r[0]..y * w + x0 + r[0] + r[2]]);
        }
        out
    };
    let shift = |r: [usize; 4]| -> Result<Shift, Error> {
        phase_shift(&crop(a, ax0, ay0, r), &crop(b, bx0, by0, r), r[2], r[3])
    };
    let s = shift([0, 0, ow, oh])?;
    if s.response < MIN_LINK_RESPONSE {
        return Ok(None);
    }
    // Halves: t(p) = t0 + phi J (p - c) for a small rotation phi (J = [[0, -1], [1, 0]]),
    // so the right half's dy exceeds the left's by phi * dx_sep, and the
    // bottom half's dx falls short of the top's by phi * dy_sep.
    let (hw, hh) = (ow / 2, oh / 2);
    let halves = [
        shift([0, 0, hw, oh])?,
        shift([ow - hw, 0, hw, oh])?,
        shift([0, 0, ow, hh])?,
        shift([0, oh - hh, ow, hh])?,
    ];
    let rotation_rad = if halves.iter().all(|q| q.response >= MIN_LINK_RESPONSE) {
        // Shifts are of content (b = a moved by s), the link is -s: t = -s.
        let (sep_x, sep_y) = ((ow - hw) as f64, (oh - hh) as f64);
        let d_lr = -(halves[1].dy - halves[0].dy); // phi * sep_x
        let d_tb = -(halves[3].dx - halves[2].dx); // -phi * sep_y
        // Least squares of the one parameter phi over both equations (closed form).
        let phi = (sep_x * d_lr - sep_y * d_tb) / (sep_x * sep_x + sep_y * sep_y);
        (phi.abs() <= MAX_LINK_ROTATION_RAD).then_some(phi)
    } else {
        None
    };
    Ok(Some(PhaseLink {
        delta: [sx as f64 - s.dx, sy as f64 - s.dy],
        response: s.response,
        centre_a: [ax0 as f64 + ow as f64 / 2.0, ay0 as f64 + oh as f64 / 2.0],
        rotation_rad,
    }))
}
