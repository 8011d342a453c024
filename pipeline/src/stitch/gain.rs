//! Stage 6, gain compensation: the frames to composite, the fixed pattern
//! removed from them, and each one's affine grey-level map (the AGC model)
//! to the first composited frame's units, fitted on the overlaps without
//! clipped pixels and chained along the row.

use rayon::prelude::*;

use super::composite::{self, FramePose};
use super::decode::{Decoded, unclipped};
use super::poses::Poses;
use crate::preprocess::{FlatField, GreyMap, fit_grey_map};

/// Runs longer than this many frame widths use the along-row flat field for
/// compositing (enough scene has slid by for it to average out along x).
const LONG_RUN_WIDTHS: f64 = 8.0;
/// Sampling step of the grey-level fit on overlaps, pixels (one pixel in four
/// still gives thousands of pairs per overlap).
const GREY_SAMPLE_STEP: usize = 2;

/// The frames to composite and their radiometry.
pub(super) struct Composited {
    /// Position of each composited frame in [`Decoded::full`].
    pub(super) slots: Vec<usize>,
    /// Grey map of each composited frame to the panorama's units.
    pub(super) greys: Vec<GreyMap>,
    /// The fixed pattern subtracted from every composited frame, grey levels, `w x h`.
    pub(super) pattern: Vec<f32>,
}

impl Composited {
    /// Picks one full-resolution frame every `step_frac` of the width of
    /// travel (and the last), chooses the fixed pattern (`fine_pattern` for a
    /// short run, the along-row pattern of `flat` for a long one) and fits
    /// the grey maps.
    pub(super) fn fit(
        d: &Decoded,
        poses: &Poses,
        step_frac: f64,
        flat: &FlatField,
        fine_pattern: Vec<f32>,
        warnings: &mut Vec<String>,
    ) -> Self {
        let slots = select(d, poses, step_frac);
        // A long run averages the scene out along x, so the along-row pattern
        // (fixed pattern + vignetting) is clean; a short one still holds scene
        // structure there, and only the fine pattern can be trusted.
        // Interval shots that barely moved: the "pattern" is the scene.
        let pattern = if !poses.pattern_usable {
            vec![0.0; fine_pattern.len()]
        } else if poses.travel_x_px() >= LONG_RUN_WIDTHS * d.w as f64 {
            flat.along_row_pattern()
        } else {
            fine_pattern
        };
        let greys = grey_maps(d, poses, &slots, &pattern, warnings);
        Self {
            slots,
            greys,
            pattern,
        }
    }
}

/// Positions in `d.full` of the frames composited: the first, each one at
/// least `step_frac` of the width from the previous, and the last.
fn select(d: &Decoded, poses: &Poses, step_frac: f64) -> Vec<usize> {
    let comp_step = step_frac * d.w as f64;
    let pos = &poses.pos;
    let mut comp: Vec<usize> = Vec::new();
    // Only frames of the chain (interval shots may leave some out).
    let last_placed = d.full.iter().rposition(|(i, _)| poses.placed[*i]);
    for (k, (i, _)) in d.full.iter().enumerate() {
        if !poses.placed[*i] {
            continue;
        }
        let take = match comp.last() {
            None => true,
            Some(&l) => {
                let j = d.full[l].0;
                (pos[*i][0] - pos[j][0]).hypot(pos[*i][1] - pos[j][1]) >= comp_step
                    || Some(k) == last_placed
            }
        };
        if take {
            comp.push(k);
        }
    }
    comp
}

/// Grey maps of the composited frames `comp` to the first one's units: each
/// frame's map to its predecessor, chained (a failed fit keeps the previous gain).
fn grey_maps(
    d: &Decoded,
    poses: &Poses,
    comp: &[usize],
    pattern: &[f32],
    warnings: &mut Vec<String>,
) -> Vec<GreyMap> {
    let (w, h) = (d.w, d.h);
    let c0 = d.centre();
    let (pos, theta) = (&poses.pos, &poses.theta);
    // Relative maps: frame c -> frame c-1 grey levels.
    let rel: Vec<Option<GreyMap>> = (1..comp.len())
        .into_par_iter()
        .map(|c| {
            let (ka, kb) = (comp[c - 1], comp[c]);
            let (ia, ib) = (d.full[ka].0, d.full[kb].0);
            let b_to_a = FramePose::new(pos[ia], theta[ia], c0)
                .map_from(&FramePose::new(pos[ib], theta[ib], c0));
            let (fa, fb) = (&d.full[ka].1, &d.full[kb].1);
            let (mut from, mut to) = (Vec::new(), Vec::new());
            for y in (0..h).step_by(GREY_SAMPLE_STEP) {
                for x in (0..w).step_by(GREY_SAMPLE_STEP) {
                    let vb = fb[y * w + x];
                    if !unclipped(vb) {
                        continue;
                    }
                    let [xa, ya] = b_to_a.apply(x as f64, y as f64);
                    if let Some(va) = composite::sample_grey(fa, w, h, xa, ya) {
                        let pa = composite::sample_f32(pattern, w, h, xa, ya) as f32;
                        from.push(vb - pattern[y * w + x]);
                        to.push(va as f32 - pa);
                    }
                }
            }
            fit_grey_map(&from, &to)
        })
        .collect();
    let failed = rel.iter().filter(|r| r.is_none()).count();
    if failed > 0 {
        warnings.push(format!(
            "{failed} grey-level (AGC) fits failed; those frames keep the previous gain"
        ));
    }
    let mut greys = vec![GreyMap::IDENTITY; comp.len()];
    for c in 1..comp.len() {
        greys[c] = match rel[c - 1] {
            Some(r) => greys[c - 1].compose(&r),
            None => greys[c - 1],
        };
    }
    greys
}
