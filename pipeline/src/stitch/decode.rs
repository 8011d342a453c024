//! Stage 1, the streaming decode: small copies of the motion frames, the
//! full-resolution frames the later stages need, and the run's flat field,
//! in one pass over the frame source (a video or stills, [`super::source`]).
//!
//! # Method
//! Frames are kept in float in the source's working scale (grey levels for
//! 8-bit input, exact; an affine image of the radiometric values otherwise),
//! so the later stages see no 8-bit cut. The grey-level helpers here
//! ([`centred`], [`unclipped`], [`box_downsample`]) are the float twins of
//! [`crate::preprocess`]'s and give the same values on 8-bit input.
//! The fixed pattern (flat field) is estimated only from at least
//! [`MIN_PATTERN_FRAMES`] frames: from fewer, the mean frame is mostly the
//! scene, and removing it would remove the scene (a single still would come
//! out as a blurred copy of itself).

use orchard_common::Progress;

use super::config::StitchConfig;
use super::source::{Frame, FrameSource};
use crate::Error;
use crate::preprocess::{CLIP_HIGH, CLIP_LOW, FlatField};

/// Motion is measured on every this many frames (and the last); frames in
/// between are interpolated. Keep it a divisor of the default `candidate_every`.
pub(super) const MOTION_STRIDE: usize = 2;
/// Radius of the blur whose removal leaves the fine fixed pattern, small-frame
/// pixels (about the scale of the canopy's leaf clusters on a 112 px frame,
/// so the scene's smooth structure is not taken for the camera's pattern).
const SMALL_FLAT_BLUR_PX: usize = 4;
/// Progress is reported every this many decoded frames (often enough for a
/// bar to move smoothly, rarely enough to cost nothing).
const PROGRESS_EVERY_FRAMES: usize = 16;
/// Fewest frames a fixed pattern (flat field) is estimated from; below it the
/// pattern is zero (one second of a 30 Hz video; interval stills are mostly
/// fewer, and radiometric stills are already corrected by the camera).
pub(super) const MIN_PATTERN_FRAMES: usize = 30;

/// Whether a working-scale value carries radiometry (not clipped at either
/// end, not a missing value), as [`crate::preprocess::unclipped`] on 8-bit levels.
#[inline]
pub(super) fn unclipped(v: f32) -> bool {
    v > f32::from(CLIP_LOW) && v < f32::from(CLIP_HIGH)
}

/// The mean of a frame's unclipped pixels (all pixels when fewer than a
/// tenth are unclipped), as [`crate::preprocess::frame_stats`].
fn frame_mean(src: &[f32]) -> f64 {
    let (mut n, mut s) = (0usize, 0.0f64);
    for &v in src {
        if unclipped(v) {
            n += 1;
            s += f64::from(v);
        }
    }
    if n * 10 < src.len() {
        n = src.len();
        s = src.iter().map(|&v| f64::from(v)).sum();
    }
    s / n.max(1) as f64
}

/// A frame minus the mean of its unclipped pixels (see [`crate::preprocess::centred`]).
pub(super) fn centred(src: &[f32]) -> Vec<f32> {
    let mean = frame_mean(src);
    src.iter().map(|&v| (f64::from(v) - mean) as f32).collect()
}

/// Box-downsamples a `w x h` frame by `factor` (block means; a partial last
/// block is dropped). With `integer_levels` the means are rounded half up to
/// whole levels, as [`crate::preprocess::box_downsample`] does on 8-bit frames.
///
/// # Panics
/// When `factor == 0` or `src.len() != w * h` (programmer errors).
pub(super) fn box_downsample(
    src: &[f32],
    w: usize,
    h: usize,
    factor: usize,
    integer_levels: bool,
) -> Vec<f32> {
    assert!(factor > 0 && src.len() == w * h);
    if factor == 1 {
        return src.to_vec();
    }
    let (w2, h2) = (w / factor, h / factor);
    let mut acc = vec![0.0f64; w2];
    let mut out = Vec::with_capacity(w2 * h2);
    let area = (factor * factor) as f64;
    let half = ((factor * factor) / 2) as f64;
    for by in 0..h2 {
        acc.iter_mut().for_each(|a| *a = 0.0);
        for y in by * factor..(by + 1) * factor {
            let row = &src[y * w..y * w + w2 * factor];
            for (a, block) in acc.iter_mut().zip(row.chunks_exact(factor)) {
                *a += block.iter().map(|&v| f64::from(v)).sum::<f64>();
            }
        }
        out.extend(acc.iter().map(|&a| {
            if integer_levels {
                ((a + half) / area).floor() as f32
            } else {
                (a / area) as f32
            }
        }));
    }
    out
}

/// Everything kept from the streaming pass.
pub(super) struct Decoded {
    /// Frame width, pixels.
    pub(super) w: usize,
    /// Frame height, pixels.
    pub(super) h: usize,
    /// Downsampling factor of the small frames.
    pub(super) factor: usize,
    /// Small-frame width, pixels.
    pub(super) sw: usize,
    /// Small-frame height, pixels.
    pub(super) sh: usize,
    /// Presentation time of every decoded frame (its length is the frame count).
    pub(super) times: Vec<f64>,
    /// Small copies of the motion frames: every `MOTION_STRIDE`-th frame and the last.
    pub(super) small: Vec<(usize, Vec<f32>)>,
    /// Fine fixed pattern of the small frames.
    pub(super) small_flat: Vec<f32>,
    /// Full-resolution frames by index, sorted.
    pub(super) full: Vec<(usize, Vec<f32>)>,
}

impl Decoded {
    /// Number of decoded frames.
    pub(super) fn frame_count(&self) -> usize {
        self.times.len()
    }

    /// The frame centre `c0`, frame pixels (the pivot of the frame rotations).
    pub(super) fn centre(&self) -> [f64; 2] {
        [(self.w as f64 - 1.0) / 2.0, (self.h as f64 - 1.0) / 2.0]
    }

    /// The flat field of the full-resolution frames kept (empty, so zero,
    /// for a run of fewer than [`MIN_PATTERN_FRAMES`] frames).
    pub(super) fn full_flat_field(&self) -> FlatField {
        let mut flat = FlatField::new(self.w, self.h);
        if self.frame_count() < MIN_PATTERN_FRAMES {
            return flat;
        }
        for (_, f) in &self.full {
            flat.add(&centred(f));
        }
        flat
    }

    /// The fine fixed pattern of a full-resolution flat field (the small
    /// frames' blur radius scaled up to full resolution).
    pub(super) fn full_fine_pattern(&self, flat: &FlatField) -> Vec<f32> {
        flat.fine_pattern(SMALL_FLAT_BLUR_PX * self.factor)
    }
}

/// Decodes the whole run once.
///
/// # Errors
/// The errors of [`FrameSource::next_frame_into`].
pub(super) fn decode(
    reader: &mut FrameSource,
    config: &StitchConfig,
    progress: &dyn Progress,
) -> Result<Decoded, Error> {
    let (w, h) = (reader.width(), reader.height());
    let integer = reader.integer_levels();
    let factor = (w / config.motion_width_px).max(1);
    let (sw, sh) = (w / factor, h / factor);
    let total = reader.frame_count().unwrap_or(0);
    // The budget counts the stored f32 frames' bytes.
    let frame_bytes = w * h * std::mem::size_of::<f32>();
    let mut every = config.full_frame_stride(reader.fps());
    if total > 0 {
        let need = total as usize * frame_bytes;
        every = every.max(need.div_ceil(config.full_frame_budget_bytes.max(1)));
    }
    let mut small = Vec::with_capacity((total as usize).div_ceil(MOTION_STRIDE) + 1);
    let mut times = Vec::with_capacity(total as usize);
    let mut flat = FlatField::new(sw, sh);
    let mut full: Vec<(usize, Vec<f32>)> = Vec::new();
    let mut frame = Frame {
        index: 0,
        t_s: 0.0,
        data: Vec::new(),
    };
    // The latest frame when `full` does not hold it (so the last frame of the
    // video is always at hand).
    let mut last: Option<(usize, Vec<f32>)> = None;
    while reader.next_frame_into(&mut frame)? {
        if frame.index.is_multiple_of(MOTION_STRIDE) {
            let s = box_downsample(&frame.data, w, h, factor, integer);
            flat.add(&centred(&s));
            small.push((frame.index, s));
        }
        times.push(frame.t_s);
        if frame.index.is_multiple_of(every) {
            full.push((frame.index, frame.data.clone()));
            last = None;
            if full.len() * frame_bytes > config.full_frame_budget_bytes {
                // Unknown length and over budget: keep every other candidate.
                every *= 2;
                full.retain(|(i, _)| i % every == 0);
                if full.last().map(|f| f.0) != Some(frame.index) {
                    last = Some((frame.index, frame.data.clone()));
                }
            }
        } else {
            match &mut last {
                Some((i, buf)) => {
                    *i = frame.index;
                    buf.copy_from_slice(&frame.data);
                }
                None => last = Some((frame.index, frame.data.clone())),
            }
        }
        if frame.index.is_multiple_of(PROGRESS_EVERY_FRAMES) {
            progress.update(frame.index as u64 + 1, total);
        }
    }
    progress.update(times.len() as u64, total.max(times.len() as u64));
    // The last frame always gets its own motion estimate and is kept at full
    // resolution (coverage of the row's end).
    if let Some((i, data)) = last.as_ref().or(full.last())
        && !i.is_multiple_of(MOTION_STRIDE)
    {
        let s = box_downsample(data, w, h, factor, integer);
        flat.add(&centred(&s));
        small.push((*i, s));
    }
    if let Some(l) = last {
        full.push(l);
    }
    let small_flat = if times.len() >= MIN_PATTERN_FRAMES {
        flat.fine_pattern(SMALL_FLAT_BLUR_PX)
    } else {
        vec![0.0; sw * sh]
    };
    Ok(Decoded {
        w,
        h,
        factor,
        sw,
        sh,
        times,
        small,
        small_flat,
        full,
    })
}
