//! Stage 3a, keyframes: full-resolution frames about `keyframe_step_frac` of
//! the width apart along the chained motion (and the last one), prepared for
//! phase correlation.

use rayon::prelude::*;

use super::decode::{Decoded, centred};
use super::motion::ChainedPlacement;

/// The keyframes of a run, in frame order.
pub(super) struct Keyframes {
    /// Frame index of each keyframe.
    pub(super) frames: Vec<usize>,
    /// Each keyframe centred and without the fine flat field.
    pub(super) prepped: Vec<Vec<f32>>,
}

impl Keyframes {
    /// Picks the keyframes among the full-resolution frames of `d`: the first,
    /// every one at least `step_frac` of the width of chained motion from the
    /// previous keyframe, and the last. `fine_flat` is the full-resolution
    /// fine fixed pattern removed before correlation.
    pub(super) fn select(
        d: &Decoded,
        chain: &ChainedPlacement,
        step_frac: f64,
        fine_flat: &[f32],
    ) -> Self {
        let step = step_frac * d.w as f64;
        let mut slots: Vec<usize> = Vec::new();
        for (k, (i, _)) in d.full.iter().enumerate() {
            match slots.last() {
                None => slots.push(k),
                Some(&last) => {
                    let j = d.full[last].0;
                    if chain.distance(j, *i) >= step || k + 1 == d.full.len() {
                        slots.push(k);
                    }
                }
            }
        }
        let frames = slots.iter().map(|&k| d.full[k].0).collect();
        let prepped = slots
            .par_iter()
            .map(|&k| prep_full(&d.full[k].1, fine_flat))
            .collect();
        Self { frames, prepped }
    }

    /// Number of keyframes.
    pub(super) fn len(&self) -> usize {
        self.frames.len()
    }
}

/// Full-resolution centred frame minus the fine flat field.
fn prep_full(data: &[f32], flat: &[f32]) -> Vec<f32> {
    let mut s = centred(data);
    for (v, f) in s.iter_mut().zip(flat) {
        *v -= f;
    }
    s
}
