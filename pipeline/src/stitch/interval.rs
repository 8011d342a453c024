//! Interval-shot passes: stills or low-rate video whose consecutive frames
//! move by a large share of the frame (up to ~80 % of the width or height,
//! along either image axis), where the steady-translation motion of the video
//! path (small shifts, every frame measured against a nearby anchor) does not
//! hold.
//!
//! # Method
//! A run is taken as interval shots when the decode kept every frame at full
//! resolution (it does below [`super::config::INTERVAL_MAX_FPS`]; stills have
//! no frame rate) and its frames are at least `1 / INTERVAL_MAX_FPS` seconds
//! apart (median). Each consecutive pair is then registered without a motion
//! prior:
//! 1. **Pyramid.** Each frame (mean removed) is halved by 2x2 box means down to
//!    a level [`COARSEST_MIN_WIDTH_PX`]..2x that wide; the levels at most
//!    [`FINEST_NCC_WIDTH_PX`] wide are high-passed (minus a
//!    `2 HIGH_PASS_RADIUS_PX + 1` box blur), so that texture decides and not the
//!    bands of sky, canopy and ground that every frame of a row shares.
//! 2. **Exhaustive coarse search.** Normalised cross-correlation (NCC) over the
//!    overlap, for every whole-pixel shift of the coarsest level that leaves
//!    at least [`MIN_OVERLAP_SIDE_FRAC`] of each side and
//!    [`MIN_OVERLAP_AREA_FRAC`] of the area overlapping: motion up to 85 % of
//!    the frame along x or y. NCC is blind to the AGC's gain and
//!    offset. The best [`COARSE_CANDIDATES`] local maxima go on.
//! 3. **Coarse to fine.** Each candidate is doubled at every finer NCC level and
//!    searched +-[`REFINE_RADIUS_PX`] pixels there; the candidate with the best
//!    NCC on the finest NCC level wins.
//! 4. **Sub-pixel** by phase correlation of the full-resolution overlap at that
//!    shift (the keyframe link measurement, [`super::links::measure_link`]); it
//!    must land within [`PHASE_AGREE_LEVEL_PX`] finest-level pixels of the NCC
//!    estimate.
//! 5. **Verification**: the finest-level NCC at the result must reach
//!    [`MIN_NCC`] (the best NCC found was 0.04 between unrelated views of a
//!    photograph and 0.26 between the two views of a HIT-UAV run; see the tests).
//!
//! **Chain.** Frame `i` is registered to frame `i - 1`; if that fails, to the
//! [`MAX_BACK_FRAMES`] frames before it (an odd frame whose neighbours overlap
//! each other is skipped); if NCC fails on all of them, by ORB features and a
//! RANSAC similarity without motion prior ([`features`]), accepted with at
//! least [`MIN_FEATURE_INLIERS`] inliers (a view change NCC misses: the
//! HIT-UAV run `1_130_50_0` jumps 40 px between views, 67 ORB inliers, NCC 0.26). A frame that links to none of them starts a new
//! *segment*. The largest segment is the run: frames of other segments are
//! left out (no transform in `frames.json`, a warning naming them) when they
//! are at most [`MAX_LEFT_OUT_SHARE`] of the frames, otherwise the run is
//! refused with [`Error::CannotChain`] naming the first break: a partial or a
//! collapsed panorama is never written silently.

use std::path::Path;

use rayon::prelude::*;

use super::features;
use super::links::measure_link;
use crate::Error;
use crate::preprocess::box_blur;

/// Narrowest coarsest pyramid level, pixels (the coarsest level is
/// 64..128 px wide: enough texture cells for NCC, few shifts to try).
pub(super) const COARSEST_MIN_WIDTH_PX: usize = 64;
/// Pyramid levels at most this wide are searched by NCC (finer levels add
/// little but time; the full-resolution overlap is then phase-correlated).
pub(super) const FINEST_NCC_WIDTH_PX: usize = 200;
/// Radius of the box blur whose removal high-passes the NCC levels, level pixels.
const HIGH_PASS_RADIUS_PX: usize = 2;
/// Smallest overlap searched, fraction of each frame side (motion up to
/// 85 % of the frame along either axis).
pub(super) const MIN_OVERLAP_SIDE_FRAC: f64 = 0.15;
/// Smallest overlap searched, fraction of the frame area (80 % motion along
/// one axis with some drift along the other leaves ~18 %; smaller overlaps
/// hold too few pixels for NCC to tell a match from chance).
const MIN_OVERLAP_AREA_FRAC: f64 = 0.12;
/// Local maxima of the coarse search refined further.
const COARSE_CANDIDATES: usize = 3;
/// Search radius around the doubled estimate at each finer level, level pixels.
const REFINE_RADIUS_PX: isize = 2;
/// The full-resolution phase correlation must agree with the NCC estimate
/// within this many finest-level pixels.
const PHASE_AGREE_LEVEL_PX: f64 = 1.5;
/// Smallest finest-level NCC of an accepted registration.
pub(super) const MIN_NCC: f64 = 0.4;
/// A frame that does not register to its predecessor is tried against this
/// many frames before it in all.
const MAX_BACK_FRAMES: usize = 3;
/// Frames outside the largest chained segment may be left out up to this
/// share of the run; beyond it the run is refused (a quarter: the HIT-UAV
/// run `1_130_50_0` leaves out 10 of 42 frames of another view, 24 %).
pub(super) const MAX_LEFT_OUT_SHARE: f64 = 0.25;
/// Inliers an ORB + RANSAC similarity needs to chain a pair NCC did not
/// (the HIT-UAV view changes that cannot be trusted give ~5, true pairs 60+).
const MIN_FEATURE_INLIERS: usize = 30;
/// Variance below which an overlap is flat (no NCC), squared levels.
const FLAT_VARIANCE: f64 = 1e-6;

/// One frame's pyramid: the full-resolution frame (mean removed) and the
/// high-passed NCC levels, finest first.
pub(super) struct Pyramid {
    /// Full-resolution frame, mean removed, `w x h`.
    full: Vec<f32>,
    /// NCC levels, finest first: `(width, height, full pixels per level pixel, data)`.
    levels: Vec<(usize, usize, usize, Vec<f32>)>,
}

impl Pyramid {
    /// The pyramid of a `w x h` frame.
    pub(super) fn new<T: Copy + Into<f32>>(frame: &[T], w: usize, h: usize) -> Self {
        let n = frame.len().max(1) as f64;
        let mean = frame.iter().map(|&v| f64::from(v.into())).sum::<f64>() / n;
        let full: Vec<f32> = frame
            .iter()
            .map(|&v| (f64::from(v.into()) - mean) as f32)
            .collect();
        let mut levels = Vec::new();
        let (mut cur, mut cw, mut ch, mut step) = (full.clone(), w, h, 1usize);
        loop {
            if cw <= FINEST_NCC_WIDTH_PX {
                let blur = box_blur(&cur, cw, ch, HIGH_PASS_RADIUS_PX);
                let hp = cur.iter().zip(&blur).map(|(v, b)| v - b).collect();
                levels.push((cw, ch, step, hp));
            }
            if cw / 2 < COARSEST_MIN_WIDTH_PX || ch / 2 < 8 {
                break;
            }
            cur = halve(&cur, cw, ch);
            (cw, ch, step) = (cw / 2, ch / 2, step * 2);
        }
        Self { full, levels }
    }
}

/// 2x2 box means (a partial last row or column is dropped).
fn halve(src: &[f32], w: usize, h: usize) -> Vec<f32> {
    let (w2, h2) = (w / 2, h / 2);
    let mut out = Vec::with_capacity(w2 * h2);
    for y in 0..h2 {
        let (r0, r1) = (&src[2 * y * w..], &src[(2 * y + 1) * w..]);
        for x in 0..w2 {
            out.push(0.25 * (r0[2 * x] + r0[2 * x + 1] + r1[2 * x] + r1[2 * x + 1]));
        }
    }
    out
}

/// NCC of `a` and `b` (`w x h`) over their overlap when b's placement is
/// `d` from a's (a's pixel `p` shows what b's pixel `p - d` shows); `None`
/// when the overlap is under [`MIN_OVERLAP_SIDE_FRAC`] of a side or
/// [`MIN_OVERLAP_AREA_FRAC`] of the area, or flat.
fn ncc(a: &[f32], b: &[f32], w: usize, h: usize, d: [isize; 2]) -> Option<f64> {
    let (wi, hi) = (w as isize, h as isize);
    let (x0, x1) = (d[0].max(0), (wi + d[0]).min(wi));
    let (y0, y1) = (d[1].max(0), (hi + d[1]).min(hi));
    let (ow, oh) = (x1 - x0, y1 - y0);
    if (ow as f64) < MIN_OVERLAP_SIDE_FRAC * w as f64
        || (oh as f64) < MIN_OVERLAP_SIDE_FRAC * h as f64
        || ((ow * oh) as f64) < MIN_OVERLAP_AREA_FRAC * (w * h) as f64
    {
        return None;
    }
    let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for y in y0..y1 {
        let ra = &a[(y * wi + x0) as usize..(y * wi + x1) as usize];
        let yb = y - d[1];
        let rb = &b[(yb * wi + x0 - d[0]) as usize..(yb * wi + x1 - d[0]) as usize];
        // Per-row sums in f32 (at most a few hundred terms), totals in f64.
        let (mut ra_s, mut rb_s, mut raa, mut rbb, mut rab) =
            (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for (&u, &v) in ra.iter().zip(rb) {
            ra_s += u;
            rb_s += v;
            raa += u * u;
            rbb += v * v;
            rab += u * v;
        }
        sa += f64::from(ra_s);
        sb += f64::from(rb_s);
        saa += f64::from(raa);
        sbb += f64::from(rbb);
        sab += f64::from(rab);
    }
    let n = (ow * oh) as f64;
    let (ma, mb) = (sa / n, sb / n);
    let (va, vb) = (saa / n - ma * ma, sbb / n - mb * mb);
    if va <= FLAT_VARIANCE || vb <= FLAT_VARIANCE {
        return None;
    }
    Some((sab / n - ma * mb) / (va * vb).sqrt())
}

/// A pair registered without a motion prior.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PairRegistration {
    /// `pos[b] - pos[a]` of the frames' top-left corners, full-resolution pixels.
    pub(super) delta: [f64; 2],
    /// NCC at the result on the finest NCC level.
    pub(super) ncc: f64,
}

/// Why a pair did not register.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PairFailure {
    /// Best finest-level NCC found (`NaN`: no overlap could be scored).
    pub(super) best_ncc: f64,
}

/// Registers frame `b` to frame `a` (both `w x h`) with no motion prior (see
/// the module docs): `Ok(Err(..))` when no shift passes the checks.
///
/// # Errors
/// [`Error::OpenCv`] from the phase correlation.
pub(super) fn register_pair(
    a: &Pyramid,
    b: &Pyramid,
    w: usize,
    h: usize,
) -> Result<Result<PairRegistration, PairFailure>, Error> {
    let Some(&(cw, ch, _, ref ca)) = a.levels.last() else {
        return Ok(Err(PairFailure { best_ncc: f64::NAN }));
    };
    let cb = &b.levels[b.levels.len() - 1].3;
    // 2. Exhaustive search of the coarsest level.
    let max_dx = cw as isize - (MIN_OVERLAP_SIDE_FRAC * cw as f64).ceil() as isize;
    let max_dy = ch as isize - (MIN_OVERLAP_SIDE_FRAC * ch as f64).ceil() as isize;
    let gw = (2 * max_dx + 1) as usize;
    let grid: Vec<f64> = (-max_dy..=max_dy)
        .into_par_iter()
        .flat_map_iter(|dy| {
            (-max_dx..=max_dx).map(move |dx| ncc(ca, cb, cw, ch, [dx, dy]).unwrap_or(f64::NAN))
        })
        .collect();
    let gh = grid.len() / gw.max(1);
    let at = |x: isize, y: isize| -> f64 {
        if x < 0 || y < 0 || x >= gw as isize || y >= gh as isize {
            f64::NAN
        } else {
            grid[y as usize * gw + x as usize]
        }
    };
    let mut peaks: Vec<(f64, [isize; 2])> = Vec::new();
    for y in 0..gh as isize {
        for x in 0..gw as isize {
            let v = at(x, y);
            if !v.is_finite() {
                continue;
            }
            let is_max = (-1..=1).all(|j| {
                (-1..=1).all(|i| {
                    let u = at(x + i, y + j);
                    // A NaN neighbour does not beat `v`.
                    (i == 0 && j == 0) || u.partial_cmp(&v) != Some(std::cmp::Ordering::Greater)
                })
            });
            if is_max {
                peaks.push((v, [x - max_dx, y - max_dy]));
            }
        }
    }
    peaks.sort_by(|p, q| q.0.total_cmp(&p.0));
    peaks.truncate(COARSE_CANDIDATES);
    // 3. Coarse to fine over the NCC levels.
    let mut best: Option<(f64, [isize; 2])> = None;
    for &(_, start) in &peaks {
        let mut est = start;
        let mut score = f64::NAN;
        for li in (0..a.levels.len()).rev() {
            let (lw, lh, _, ref la) = a.levels[li];
            let lb = &b.levels[li].3;
            let centre = if li + 1 == a.levels.len() {
                est
            } else {
                [est[0] * 2, est[1] * 2]
            };
            let r = if li + 1 == a.levels.len() {
                0
            } else {
                REFINE_RADIUS_PX
            };
            let mut level_best: Option<(f64, [isize; 2])> = None;
            for dy in -r..=r {
                for dx in -r..=r {
                    let d = [centre[0] + dx, centre[1] + dy];
                    if let Some(v) = ncc(la, lb, lw, lh, d)
                        && level_best.is_none_or(|(bv, _)| v > bv)
                    {
                        level_best = Some((v, d));
                    }
                }
            }
            match level_best {
                Some((v, d)) => {
                    est = d;
                    score = v;
                }
                None => {
                    score = f64::NAN;
                    break;
                }
            }
        }
        if score.is_finite() && best.is_none_or(|(bv, _)| score > bv) {
            best = Some((score, est));
        }
    }
    let Some((score, est)) = best else {
        return Ok(Err(PairFailure { best_ncc: f64::NAN }));
    };
    if score < MIN_NCC {
        return Ok(Err(PairFailure { best_ncc: score }));
    }
    // 4. Sub-pixel: phase correlation of the full-resolution overlap.
    let step = a.levels[0].2 as f64;
    let pred = [est[0] as f64 * step, est[1] as f64 * step];
    let phase = measure_link(&a.full, &b.full, w, h, pred, Some(MIN_OVERLAP_SIDE_FRAC))?;
    match phase {
        Some(p)
            if (p.delta[0] - pred[0]).hypot(p.delta[1] - pred[1])
                <= PHASE_AGREE_LEVEL_PX * step =>
        {
            Ok(Ok(PairRegistration {
                delta: p.delta,
                ncc: score,
            }))
        }
        _ => Ok(Err(PairFailure { best_ncc: score })),
    }
}

/// The chained placement of an interval-shot run (see the module docs).
pub(super) struct IntervalChain {
    /// Top-left corner of each frame, full-resolution pixels (frames left out
    /// sit on the last placed frame before them, or the first placed one).
    pub(super) pos: Vec<[f64; 2]>,
    /// Whether each frame belongs to the run's chain.
    pub(super) placed: Vec<bool>,
}

/// Chains the frames `frames` (all `w x h`, in order) of the run at `path`;
/// warnings name the frames left out.
///
/// # Errors
/// [`Error::CannotChain`] when more than [`MAX_LEFT_OUT_SHARE`] of the frames
/// lie outside the largest chained segment; [`Error::OpenCv`] from the phase correlation.
pub(super) fn chain_frames<T: Copy + Into<f32> + Sync>(
    frames: &[&[T]],
    w: usize,
    h: usize,
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<IntervalChain, Error> {
    let n = frames.len();
    let pyr: Vec<Pyramid> = frames.par_iter().map(|f| Pyramid::new(f, w, h)).collect();
    // Consecutive pairs first (in parallel); the skip links only where needed.
    let consecutive: Vec<Result<PairRegistration, PairFailure>> = (1..n)
        .into_par_iter()
        .map(|i| register_pair(&pyr[i - 1], &pyr[i], w, h))
        .collect::<Result<_, _>>()?;
    // ORB features of a frame, computed only when NCC fails on a pair.
    let feats: Vec<std::sync::OnceLock<Option<features::Features>>> =
        (0..n).map(|_| std::sync::OnceLock::new()).collect();
    let feature_link = |j: usize, i: usize| -> Result<Option<[f64; 2]>, Error> {
        let get = |k: usize| -> Result<bool, Error> {
            if feats[k].get().is_none() {
                let f = features::detect(&features::stretch(&pyr[k].full, w, h)?)?;
                let _ = feats[k].set(Some(f));
            }
            Ok(feats[k].get().is_some_and(Option::is_some))
        };
        if !(get(j)? && get(i)?) {
            return Ok(None);
        }
        let (Some(Some(fa)), Some(Some(fb))) = (feats[j].get(), feats[i].get()) else {
            return Ok(None);
        };
        let link = features::match_pair(fa, fb, w, h, [0.0, 0.0], f64::INFINITY)?;
        Ok(link
            .filter(|l| l.inliers >= MIN_FEATURE_INLIERS)
            .map(|l| l.delta))
    };
    let mut segment = vec![0usize; n];
    let mut pos = vec![[0.0f64; 2]; n];
    let mut segments = 1usize;
    // The first break: (frame a, frame b, best NCC).
    let mut first_break: Option<(usize, usize, f64)> = None;
    for i in 1..n {
        let mut link = consecutive[i - 1].ok().map(|r| (i - 1, r));
        if link.is_none() {
            for j in (i.saturating_sub(MAX_BACK_FRAMES)..i.saturating_sub(1)).rev() {
                if let Ok(r) = register_pair(&pyr[j], &pyr[i], w, h)? {
                    link = Some((j, r));
                    break;
                }
            }
        }
        if link.is_none() {
            // ORB + RANSAC similarity, no motion prior, strong support only.
            for j in (i.saturating_sub(MAX_BACK_FRAMES)..i).rev() {
                if let Some(delta) = feature_link(j, i)? {
                    link = Some((
                        j,
                        PairRegistration {
                            delta,
                            ncc: f64::NAN,
                        },
                    ));
                    break;
                }
            }
        }
        match link {
            Some((j, r)) => {
                segment[i] = segment[j];
                pos[i] = [pos[j][0] + r.delta[0], pos[j][1] + r.delta[1]];
            }
            None => {
                segment[i] = segments;
                segments += 1;
                pos[i] = [0.0, 0.0];
                if first_break.is_none() {
                    let best = consecutive[i - 1].err().map_or(f64::NAN, |f| f.best_ncc);
                    first_break = Some((i - 1, i, best));
                }
            }
        }
    }
    let mut size = vec![0usize; segments];
    for &s in &segment {
        size[s] += 1;
    }
    // The largest segment (the earliest of equal ones).
    let main = (0..segments).fold(0, |m, s| if size[s] > size[m] { s } else { m });
    let placed: Vec<bool> = segment.iter().map(|&s| s == main).collect();
    let left_out: Vec<usize> = (0..n).filter(|&i| !placed[i]).collect();
    if let Some((a, b, best)) = first_break
        && left_out.len() as f64 > MAX_LEFT_OUT_SHARE * n as f64
    {
        return Err(Error::CannotChain {
            path: path.to_path_buf(),
            from_frame: a,
            to_frame: b,
            reason: format!(
                "no overlap found (best texture correlation {best:.2}, at least {MIN_NCC} needed; searched motion up to {:.0} % of the frame along either axis); the frames form {segments} separate parts and {} of {n} frames would be left out (at most {:.0} % may be): not one pass, refusing to write a partial or collapsed panorama",
                100.0 * (1.0 - MIN_OVERLAP_SIDE_FRAC),
                left_out.len(),
                100.0 * MAX_LEFT_OUT_SHARE
            ),
        });
    }
    if !left_out.is_empty() {
        warnings.push(format!(
            "{} of {n} frames do not overlap the rest of the run and were left out (no transform): frames {}",
            left_out.len(),
            ranges(&left_out)
        ));
    }
    // Frames left out sit on a placed frame (they are not composited).
    let first_placed = placed.iter().position(|&p| p).unwrap_or(0);
    let mut last = pos[first_placed];
    for i in 0..n {
        if placed[i] {
            last = pos[i];
        } else {
            pos[i] = last;
        }
    }
    Ok(IntervalChain { pos, placed })
}

/// `[0, 1, 2, 14]` as `"0-2, 14"`.
fn ranges(v: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        out.push(if j > i {
            format!("{}-{}", v[i], v[j])
        } else {
            v[i].to_string()
        });
        i = j + 1;
    }
    out.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_compact() {
        assert_eq!(ranges(&[0, 1, 2, 14, 24, 25]), "0-2, 14, 24-25");
        assert_eq!(ranges(&[]), "");
    }
}

#[cfg(test)]
#[path = "interval_tests.rs"]
mod stitch_tests;
