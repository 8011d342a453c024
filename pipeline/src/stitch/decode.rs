//! Stage 1, the streaming decode: small copies of the motion frames, the
//! full-resolution frames the later stages need, and the run's flat field,
//! in one pass over the video.

use orchard_common::Progress;

use super::config::StitchConfig;
use crate::Error;
use crate::preprocess::{FlatField, box_downsample, centred};
use crate::video::{FrameReader, GrayFrame};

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
    pub(super) small: Vec<(usize, Vec<u8>)>,
    /// Fine fixed pattern of the small frames.
    pub(super) small_flat: Vec<f32>,
    /// Full-resolution frames by index, sorted.
    pub(super) full: Vec<(usize, Vec<u8>)>,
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

    /// The flat field of the full-resolution frames kept.
    pub(super) fn full_flat_field(&self) -> FlatField {
        let mut flat = FlatField::new(self.w, self.h);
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

/// Decodes the whole video once.
///
/// # Errors
/// Video errors of [`FrameReader::next_frame_into`].
pub(super) fn decode(
    reader: &mut FrameReader,
    config: &StitchConfig,
    progress: &dyn Progress,
) -> Result<Decoded, Error> {
    let (w, h) = (reader.width(), reader.height());
    let factor = (w / config.motion_width_px).max(1);
    let (sw, sh) = (w / factor, h / factor);
    let total = reader.frame_count().unwrap_or(0);
    let frame_bytes = w * h;
    let mut every = config.candidate_every;
    if total > 0 {
        let need = total as usize * frame_bytes;
        every = every.max(need.div_ceil(config.full_frame_budget_bytes.max(1)));
    }
    let mut small = Vec::with_capacity((total as usize).div_ceil(MOTION_STRIDE) + 1);
    let mut times = Vec::with_capacity(total as usize);
    let mut flat = FlatField::new(sw, sh);
    let mut full: Vec<(usize, Vec<u8>)> = Vec::new();
    let mut frame = GrayFrame {
        index: 0,
        t_s: 0.0,
        width: w,
        height: h,
        data: Vec::new(),
    };
    // The latest frame when `full` does not hold it (so the last frame of the
    // video is always at hand).
    let mut last: Option<(usize, Vec<u8>)> = None;
    while reader.next_frame_into(&mut frame)? {
        if frame.index.is_multiple_of(MOTION_STRIDE) {
            let (s, _, _) = box_downsample(&frame.data, w, h, factor);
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
        let (s, _, _) = box_downsample(data, w, h, factor);
        flat.add(&centred(&s));
        small.push((*i, s));
    }
    if let Some(l) = last {
        full.push(l);
    }
    Ok(Decoded {
        w,
        h,
        factor,
        sw,
        sh,
        times,
        small,
        small_flat: flat.fine_pattern(SMALL_FLAT_BLUR_PX),
        full,
    })
}
