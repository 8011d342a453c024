//! Stage 2, chained motion: every frame's placement from sub-pixel phase
//! correlation of the small frames, measured against anchor frames so that
//! the estimate errors do not add up frame by frame; for interval shots
//! (every frame kept at full resolution, frames far apart in time), the
//! large-motion registration of [`super::interval`] instead.

use std::path::{Path, PathBuf};

use orchard_common::stats::{Quantile, median};
use rayon::prelude::*;

use super::config::INTERVAL_MAX_FPS;
use super::decode::{Decoded, centred};
use super::interval;
use crate::Error;
use crate::correlate::phase_shift;

/// Minimum phase-correlation peak for a small-frame motion estimate (the
/// response of a frame pair that shares no texture stays below it on the
/// rendered flights).
const MIN_CHAIN_RESPONSE: f64 = 0.03;
/// Largest plausible motion between consecutive frames, fraction of the width.
const MAX_STEP_FRAC: f64 = 0.2;
/// The rough motion that picks the anchors is measured between every this
/// many motion frames.
const ROUGH_STRIDE: usize = 4;
/// Spacing of the anchor frames of the chained motion, fraction of the width.
const ANCHOR_STEP_FRAC: f64 = 0.08;
/// Longest run of frames measured against one anchor (a hovering drone).
const ANCHOR_MAX_GAP: usize = 90;
/// Largest plausible motion between a frame and its anchor, fraction of the width.
const MAX_ANCHORED_STEP_FRAC: f64 = 0.3;
/// Interval shots use the fixed pattern only when their chain spans at least
/// this many frame widths (or heights).
const PATTERN_MIN_TRAVEL_FRAMES: f64 = 2.0;
/// Half window of the median that replaces a rejected motion estimate, frames.
const MOTION_MEDIAN_HALF: usize = 7;

/// Where the chained motion puts every frame: `pos[i]` is frame i's
/// (unrotated) top-left corner in panorama pixels, frame 0 at the origin
/// (placement is the content motion with the opposite sign).
pub(super) struct ChainedPlacement {
    /// One position per decoded frame, full-resolution pixels.
    pub(super) pos: Vec<[f64; 2]>,
    /// Per frame: its motion estimate was weak and filled in (video path).
    pub(super) weak: Vec<bool>,
    /// Per frame: it belongs to the run's chain (interval shots may leave
    /// out frames that overlap none of the others; video frames are all placed).
    pub(super) placed: Vec<bool>,
    /// Whether the run was chained as interval shots.
    pub(super) interval: bool,
    /// The run's file (for errors).
    pub(super) path: PathBuf,
}

impl ChainedPlacement {
    /// The chained `pos[b] - pos[a]`.
    pub(super) fn delta(&self, a: usize, b: usize) -> [f64; 2] {
        let (p, q) = (self.pos[a], self.pos[b]);
        [q[0] - p[0], q[1] - p[1]]
    }

    /// Whether a fixed pattern estimated from the run's frames holds no
    /// scene: always for video (long enough runs, the path it was tuned on);
    /// for interval shots only when the chain spans at least
    /// [`PATTERN_MIN_TRAVEL_FRAMES`] frame widths or heights (a few stills
    /// that barely moved average to the scene itself, and removing that
    /// "pattern" would remove the scene).
    pub(super) fn pattern_usable(&self, w: usize, h: usize) -> bool {
        if !self.interval {
            return true;
        }
        let placed = || self.pos.iter().zip(&self.placed).filter(|(_, p)| **p);
        let span = |axis: usize| {
            let lo = placed().map(|(p, _)| p[axis]).fold(f64::INFINITY, f64::min);
            let hi = placed()
                .map(|(p, _)| p[axis])
                .fold(f64::NEG_INFINITY, f64::max);
            hi - lo
        };
        span(0) >= PATTERN_MIN_TRAVEL_FRAMES * w as f64
            || span(1) >= PATTERN_MIN_TRAVEL_FRAMES * h as f64
    }

    /// The chained distance between frames `a` and `b`, pixels.
    pub(super) fn distance(&self, a: usize, b: usize) -> f64 {
        let d = self.delta(a, b);
        d[0].hypot(d[1])
    }
}

/// Whether `d` holds interval shots: every frame at full resolution (the
/// decode keeps them all below [`INTERVAL_MAX_FPS`]) and a median frame
/// interval of at least `1 / INTERVAL_MAX_FPS` seconds.
pub(super) fn is_interval(d: &Decoded) -> bool {
    let n = d.frame_count();
    if n < 2 || d.full.len() != n {
        return false;
    }
    let mut dt: Vec<f64> = d.times.windows(2).map(|t| t[1] - t[0]).collect();
    median(&mut dt, Quantile::NearestRank).is_some_and(|m| m >= 1.0 / INTERVAL_MAX_FPS)
}

/// The chained placement of every decoded frame of the run at `path` (see
/// [`chained_motion`], or [`interval::chain_frames`] for interval shots).
///
/// # Errors
/// [`Error::OpenCv`] from the phase correlation; [`Error::CannotChain`] when
/// interval shots cannot be chained.
pub(super) fn chained_placement(
    d: &Decoded,
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<ChainedPlacement, Error> {
    let n = d.frame_count();
    if is_interval(d) {
        let frames: Vec<&[_]> = d.full.iter().map(|(_, f)| f.as_slice()).collect();
        let chain = interval::chain_frames(&frames, d.w, d.h, path, warnings)?;
        return Ok(ChainedPlacement {
            pos: chain.pos,
            weak: vec![false; n],
            placed: chain.placed,
            interval: true,
            path: path.to_path_buf(),
        });
    }
    let (motion, weak) = chained_motion(d, warnings)?;
    let mut pos = vec![[0.0f64; 2]; n];
    for i in 1..n {
        pos[i] = [pos[i - 1][0] - motion[i][0], pos[i - 1][1] - motion[i][1]];
    }
    Ok(ChainedPlacement {
        pos,
        weak,
        placed: vec![true; n],
        interval: false,
        path: path.to_path_buf(),
    })
}

/// Motion between consecutive small frames, in full-resolution pixels of
/// content displacement (`d[i]`: content moves by `d[i]` from frame i-1 to i; `d[0] = 0`),
/// and per frame whether its estimate was weak (filled in from the rough motion).
///
/// Consecutive frames of a slow flight move by a third of a small-frame pixel,
/// where phase correlation's sub-pixel estimate is biased toward zero; chained
/// over a row that bias shrank the travel by up to 25 % on rendered flights.
/// So consecutive estimates only give a rough chain that picks *anchor* frames
/// about `ANCHOR_STEP_FRAC` of the width apart, and every frame is measured
/// against the anchor before it (each anchor against the previous anchor):
/// the estimate errors no longer add up frame by frame.
fn chained_motion(d: &Decoded, warnings: &mut Vec<String>) -> Result<MotionEstimate, Error> {
    let n = d.frame_count();
    let m = d.small.len(); // motion frames
    let prep = |k: usize| -> Vec<f32> {
        let mut s = centred(&d.small[k].1);
        for (v, f) in s.iter_mut().zip(&d.small_flat) {
            *v -= f;
        }
        s
    };
    let prepped: Vec<Vec<f32>> = (0..m).into_par_iter().map(prep).collect();
    let measure = |a: usize, b: usize, max_step: f64| -> Result<Option<[f64; 2]>, Error> {
        let s = phase_shift(&prepped[a], &prepped[b], d.sw, d.sh)?;
        let max_step = max_step * d.sw as f64;
        if s.response < MIN_CHAIN_RESPONSE || s.dx.abs() > max_step || s.dy.abs() > max_step {
            return Ok(None);
        }
        Ok(Some([s.dx * d.factor as f64, s.dy * d.factor as f64]))
    };
    // 1. Rough motion between every `ROUGH_STRIDE`-th motion frame (weak
    //    estimates replaced by the local median), spread evenly over the
    //    motion frames in between: it only picks the anchors and fills in for
    //    a weak anchored estimate.
    let samples: Vec<usize> = (0..m)
        .step_by(ROUGH_STRIDE)
        .chain((m > 1 && !(m - 1).is_multiple_of(ROUGH_STRIDE)).then_some(m - 1))
        .collect();
    let est: Vec<Option<[f64; 2]>> = (1..samples.len())
        .into_par_iter()
        .map(|j| measure(samples[j - 1], samples[j], MAX_STEP_FRAC))
        .collect::<Result<_, _>>()?;
    let ns = samples.len();
    // Motion per motion frame of each sample span.
    let per: Vec<Option<[f64; 2]>> = est
        .iter()
        .enumerate()
        .map(|(j, e)| {
            let span = (samples[j + 1] - samples[j]) as f64;
            e.map(|v| [v[0] / span, v[1] / span])
        })
        .collect();
    let mut rough = vec![[0.0; 2]; m];
    for j in 1..ns {
        let v = match per[j - 1] {
            Some(v) => v,
            None => {
                let lo = (j - 1).saturating_sub(MOTION_MEDIAN_HALF);
                let hi = (j - 1 + MOTION_MEDIAN_HALF + 1).min(ns - 1);
                let good: Vec<[f64; 2]> = per[lo..hi].iter().flatten().copied().collect();
                let mut xs: Vec<f64> = good.iter().map(|g| g[0]).collect();
                let mut ys: Vec<f64> = good.iter().map(|g| g[1]).collect();
                // No good estimate nearby: no motion.
                [
                    median(&mut xs, Quantile::NearestRank).unwrap_or(0.0),
                    median(&mut ys, Quantile::NearestRank).unwrap_or(0.0),
                ]
            }
        };
        for r in rough
            .iter_mut()
            .take(samples[j] + 1)
            .skip(samples[j - 1] + 1)
        {
            *r = v;
        }
    }
    // 2. Anchors along the rough chain.
    let step_px = ANCHOR_STEP_FRAC * d.w as f64;
    let mut anchor_of = vec![0usize; m]; // the anchor motion frame k is measured against
    let mut anchor = 0usize;
    let mut travel = [0.0f64; 2];
    for k in 1..m {
        anchor_of[k] = anchor;
        travel[0] += rough[k][0];
        travel[1] += rough[k][1];
        if travel[0].hypot(travel[1]) >= step_px
            || d.small[k].0 - d.small[anchor].0 >= ANCHOR_MAX_GAP
        {
            anchor = k;
            travel = [0.0; 2];
        }
    }
    // 3. Every motion frame against its anchor.
    let anchored: Vec<Option<[f64; 2]>> = (1..m)
        .into_par_iter()
        .map(|k| measure(anchor_of[k], k, MAX_ANCHORED_STEP_FRAC))
        .collect::<Result<_, _>>()?;
    // 4. Content positions: anchors chain on each other; frames hang off their anchor.
    let mut content = vec![[0.0f64; 2]; m];
    let mut bad = 0usize;
    let mut weak = vec![false; n];
    for k in 1..m {
        let a = anchor_of[k];
        content[k] = match anchored[k - 1] {
            Some(v) => [content[a][0] + v[0], content[a][1] + v[1]],
            None => {
                bad += 1;
                for w in weak
                    .iter_mut()
                    .take(d.small[k].0 + 1)
                    .skip(d.small[k - 1].0 + 1)
                {
                    *w = true;
                }
                [
                    content[k - 1][0] + rough[k][0],
                    content[k - 1][1] + rough[k][1],
                ]
            }
        };
    }
    if bad > 0 {
        warnings.push(format!(
            "{bad} of {} frame motion estimates were weak and replaced by the frame-to-frame motion",
            m.saturating_sub(1)
        ));
    }
    // 5. Every frame: linear between the motion frames around it.
    let mut all = vec![[0.0f64; 2]; n];
    for k in 1..m {
        let (i0, i1) = (d.small[k - 1].0, d.small[k].0);
        for (i, p) in all.iter_mut().enumerate().take(i1 + 1).skip(i0) {
            let t = (i - i0) as f64 / (i1 - i0) as f64;
            *p = [
                content[k - 1][0] + t * (content[k][0] - content[k - 1][0]),
                content[k - 1][1] + t * (content[k][1] - content[k - 1][1]),
            ];
        }
    }
    let mut out = vec![[0.0; 2]; n];
    for i in 1..n {
        out[i] = [all[i][0] - all[i - 1][0], all[i][1] - all[i - 1][1]];
    }
    Ok((out, weak))
}

/// Per-frame content motion and weak-estimate flags of [`chained_motion`].
type MotionEstimate = (Vec<[f64; 2]>, Vec<bool>);
