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
    /// Frame width and height, pixels.
    pub(super) frame_size: [usize; 2],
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
        // Only frames of the chain (interval shots may leave some out).
        let last_placed = d.full.iter().rposition(|(i, _)| chain.placed[*i]);
        let mut slots: Vec<usize> = Vec::new();
        for (k, (i, _)) in d.full.iter().enumerate() {
            if !chain.placed[*i] {
                continue;
            }
            match slots.last() {
                None => slots.push(k),
                Some(&last) => {
                    let j = d.full[last].0;
                    if chain.distance(j, *i) >= step || Some(k) == last_placed {
                        slots.push(k);
                    }
                }
            }
        }
        let frames = slots.iter().map(|&k| d.full[k].0).collect();
        // A pattern estimated from frames that barely moved is the scene itself.
        let none = vec![0.0f32; fine_flat.len()];
        let flat = if chain.pattern_usable(d.w, d.h) {
            fine_flat
        } else {
            &none
        };
        let prepped = slots
            .par_iter()
            .map(|&k| prep_full(&d.full[k].1, flat))
            .collect();
        Self {
            frames,
            prepped,
            frame_size: [d.w, d.h],
        }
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
