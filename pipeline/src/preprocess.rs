//! Pre-processing of thermal frames: downsampling for motion estimation,
//! the run's flat field (fixed-pattern noise and vignetting), and the
//! automatic-gain model (a clipped affine grey-level change between frames).

/// Grey levels at or below this are treated as clipped by the AGC.
pub const CLIP_LOW: u8 = 2;
/// Grey levels at or above this are treated as clipped by the AGC.
pub const CLIP_HIGH: u8 = 253;

/// Whether a grey level carries radiometry (not clipped at either end).
#[inline]
pub fn unclipped(v: u8) -> bool {
    v > CLIP_LOW && v < CLIP_HIGH
}

/// Box-downsamples an 8-bit `w x h` image by an integer `factor` (the mean of
/// each `factor x factor` block; a partial last block is dropped).
/// Returns the pixels and the new size.
///
/// Hand-written: imageproc has no integer block-mean reduction, and
/// `image::imageops::resize` filters (triangle, Lanczos, ...) are not block
/// means, which the motion frames and their flat field are measured on.
///
/// # Panics
/// When `factor == 0` or `src.len() != w * h` (programmer errors).
pub fn box_downsample(src: &[u8], w: usize, h: usize, factor: usize) -> (Vec<u8>, usize, usize) {
    assert!(factor > 0 && src.len() == w * h);
    if factor == 1 {
        return (src.to_vec(), w, h);
    }
    let (w2, h2) = (w / factor, h / factor);
    let mut acc = vec![0u32; w2];
    let mut out = Vec::with_capacity(w2 * h2);
    let area = (factor * factor) as u32;
    for by in 0..h2 {
        acc.iter_mut().for_each(|a| *a = 0);
        for y in by * factor..(by + 1) * factor {
            let row = &src[y * w..y * w + w2 * factor];
            for (a, block) in acc.iter_mut().zip(row.chunks_exact(factor)) {
                *a += block.iter().map(|&v| v as u32).sum::<u32>();
            }
        }
        out.extend(acc.iter().map(|&a| ((a + area / 2) / area) as u8));
    }
    (out, w2, h2)
}

/// The mean and standard deviation of a frame's unclipped pixels (all pixels
/// when fewer than a tenth are unclipped).
pub fn frame_stats(src: &[u8]) -> (f64, f64) {
    let (mut n, mut s, mut s2) = (0u64, 0u64, 0u64);
    for &v in src {
        if unclipped(v) {
            n += 1;
            s += v as u64;
            s2 += (v as u64) * (v as u64);
        }
    }
    if n * 10 < src.len() as u64 {
        n = src.len() as u64;
        s = src.iter().map(|&v| v as u64).sum();
        s2 = src.iter().map(|&v| (v as u64) * (v as u64)).sum();
    }
    let n_f = n.max(1) as f64;
    let mean = s as f64 / n_f;
    let var = (s2 as f64 / n_f - mean * mean).max(0.0);
    (mean, var.sqrt())
}

/// A frame standardised to zero mean and unit deviation (AGC-invariant to first order).
pub fn standardised(src: &[u8]) -> Vec<f32> {
    let (mean, sd) = frame_stats(src);
    let inv = if sd > 1e-9 { 1.0 / sd } else { 0.0 };
    src.iter()
        .map(|&v| ((v as f64 - mean) * inv) as f32)
        .collect()
}

/// A frame minus the mean of its unclipped pixels, in grey levels. Phase
/// correlation ignores scale, so this is all the normalisation it needs; keeping
/// grey levels (rather than dividing by each frame's contrast) keeps the fixed
/// pattern at one amplitude in every frame, so one flat field removes it.
pub fn centred(src: &[u8]) -> Vec<f32> {
    let (mean, _) = frame_stats(src);
    src.iter().map(|&v| (v as f64 - mean) as f32).collect()
}

/// Separable box blur of a float image with radius `r` (window `2r + 1`,
/// shrunk at the borders).
///
/// Hand-written (prefix sums, O(1) per pixel for any radius): imageproc's
/// `box_filter` takes 8-bit images only, and its float filters
/// (`separable_filter`) pad the border by continuity instead of shrinking the
/// window, which would change the flat field next to the frame edge.
pub fn box_blur(src: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let pass = |src: &[f32], len: usize, count: usize, stride: usize, step: usize| -> Vec<f32> {
        let mut out = vec![0.0f32; src.len()];
        for c in 0..count {
            let base = c * stride;
            let mut prefix = vec![0.0f64; len + 1];
            for i in 0..len {
                prefix[i + 1] = prefix[i] + src[base + i * step] as f64;
            }
            for i in 0..len {
                let lo = i.saturating_sub(r);
                let hi = (i + r + 1).min(len);
                out[base + i * step] = ((prefix[hi] - prefix[lo]) / (hi - lo) as f64) as f32;
            }
        }
        out
    };
    let rows = pass(src, w, h, w, 1);
    pass(&rows, h, w, 1, w)
}

/// Accumulates the mean of centred (or standardised) frames: whatever stays fixed in image
/// coordinates while the canopy slides by (fixed-pattern noise, vignetting,
/// the average vertical profile of the scene).
#[derive(Debug, Clone)]
pub struct FlatField {
    width: usize,
    height: usize,
    sum: Vec<f64>,
    frames: usize,
}

impl FlatField {
    /// An empty accumulator for `width x height` frames.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            sum: vec![0.0; width * height],
            frames: 0,
        }
    }

    /// Adds one standardised frame.
    ///
    /// # Panics
    /// When the frame size differs from the accumulator's.
    pub fn add(&mut self, standardised: &[f32]) {
        assert_eq!(standardised.len(), self.sum.len());
        for (s, &v) in self.sum.iter_mut().zip(standardised) {
            *s += v as f64;
        }
        self.frames += 1;
    }

    /// Frames added so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// The mean frame (zeros before any frame was added).
    pub fn mean(&self) -> Vec<f32> {
        let n = self.frames.max(1) as f64;
        self.sum.iter().map(|&s| (s / n) as f32).collect()
    }

    /// The mean frame minus its box blur of radius `r`: the fine fixed
    /// pattern (pixel and column noise) without the smooth part, which in a
    /// short run still holds scene structure.
    pub fn fine_pattern(&self, r: usize) -> Vec<f32> {
        let m = self.mean();
        let b = box_blur(&m, self.width, self.height, r);
        m.iter().zip(&b).map(|(a, b)| a - b).collect()
    }

    /// The camera-fixed part that varies along x: the mean frame minus its own
    /// mean over each image row. A row video slides the scene along x, so the
    /// scene averages out along x and what is left is the camera's (fixed-pattern
    /// noise, vignetting); the vertical scene profile is kept in the panorama.
    pub fn along_row_pattern(&self) -> Vec<f32> {
        let mut m = self.mean();
        for row in m.chunks_exact_mut(self.width.max(1)) {
            let avg = row.iter().map(|&v| v as f64).sum::<f64>() / row.len().max(1) as f64;
            row.iter_mut().for_each(|v| *v -= avg as f32);
        }
        m
    }

    /// Frame size `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
}

/// An affine grey-level map `v' = gain * v + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreyMap {
    /// Multiplier.
    pub gain: f64,
    /// Additive term, grey levels.
    pub offset: f64,
}

impl GreyMap {
    /// The identity map.
    pub const IDENTITY: GreyMap = GreyMap {
        gain: 1.0,
        offset: 0.0,
    };

    /// Applies the map.
    #[inline]
    pub fn apply(&self, v: f64) -> f64 {
        self.gain * v + self.offset
    }

    /// `self ∘ inner`: first `inner`, then `self`.
    pub fn compose(&self, inner: &GreyMap) -> GreyMap {
        GreyMap {
            gain: self.gain * inner.gain,
            offset: self.gain * inner.offset + self.offset,
        }
    }
}

/// Below this variance (grey levels squared) an overlap shows no usable gain.
const MIN_GREY_VARIANCE: f64 = 16.0;
/// Minimum number of sample pairs for a grey-level fit.
const MIN_GREY_PAIRS: usize = 50;
/// Residuals beyond this many standard deviations are dropped before the refit.
const GREY_OUTLIER_SIGMA: f64 = 2.5;

/// Fits `to ≈ gain * from + offset` by orthogonal regression with one outlier-rejection
/// pass (offset only when the overlap is too flat to show a gain), on pairs where both values are finite (callers drop clipped pixels).
/// `None` when there are too few pairs or `from` is flat.
pub fn fit_grey_map(from: &[f32], to: &[f32]) -> Option<GreyMap> {
    let pairs: Vec<(f64, f64)> = from
        .iter()
        .zip(to)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(&a, &b)| (a as f64, b as f64))
        .collect();
    let fit = |p: &[(f64, f64)]| -> Option<GreyMap> {
        if p.len() < MIN_GREY_PAIRS {
            return None;
        }
        let n = p.len() as f64;
        let (mx, my) = (
            p.iter().map(|q| q.0).sum::<f64>() / n,
            p.iter().map(|q| q.1).sum::<f64>() / n,
        );
        let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum::<f64>() / n;
        let syy: f64 = p.iter().map(|q| (q.1 - my).powi(2)).sum::<f64>() / n;
        let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum::<f64>() / n;
        if sxx.min(syy) < MIN_GREY_VARIANCE || sxy <= 0.0 {
            // Too little contrast to see a gain: offset only.
            return Some(GreyMap {
                gain: 1.0,
                offset: my - mx,
            });
        }
        // Orthogonal (total least squares) regression: both frames carry the same
        // sensor noise, and ordinary least squares would shrink the gain by
        // var(scene) / (var(scene) + var(noise)) at every link of a chain.
        let gain = (syy - sxx + ((syy - sxx).powi(2) + 4.0 * sxy * sxy).sqrt()) / (2.0 * sxy);
        Some(GreyMap {
            gain,
            offset: my - gain * mx,
        })
    };
    let first = fit(&pairs)?;
    let res: Vec<f64> = pairs.iter().map(|&(a, b)| b - first.apply(a)).collect();
    let sd = (res.iter().map(|r| r * r).sum::<f64>() / res.len() as f64).sqrt();
    let kept: Vec<(f64, f64)> = pairs
        .iter()
        .zip(&res)
        .filter(|(_, r)| r.abs() <= GREY_OUTLIER_SIGMA * sd + 1e-12)
        .map(|(p, _)| *p)
        .collect();
    fit(&kept).or(Some(first))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_downsample_averages_blocks() {
        let src: Vec<u8> = (0..24).map(|i| (i * 10) as u8).collect(); // 6x4
        let (d, w, h) = box_downsample(&src, 6, 4, 2);
        assert_eq!((w, h), (3, 2));
        // Block (0,0): 0, 10, 60, 70 -> 35.
        assert_eq!(d[0], 35);
        // Block (2, 1): 160, 170, 220, 230 -> 195.
        assert_eq!(d[5], 195);
    }

    #[test]
    fn grey_map_fit_recovers_gain_and_offset_despite_outliers() {
        let from: Vec<f32> = (0..400).map(|i| (i % 200) as f32).collect();
        let mut to: Vec<f32> = from.iter().map(|&v| 1.3 * v - 12.0).collect();
        for t in to.iter_mut().step_by(37) {
            *t += 80.0;
        }
        let m = fit_grey_map(&from, &to).expect("a fit");
        assert!((m.gain - 1.3).abs() < 1e-3, "{m:?}");
        assert!((m.offset + 12.0).abs() < 0.2, "{m:?}");
        let c = m.compose(&GreyMap {
            gain: 2.0,
            offset: 1.0,
        });
        assert!((c.apply(3.0) - m.apply(7.0)).abs() < 1e-9);
    }

    #[test]
    fn flat_field_pattern_removes_row_means() {
        let mut f = FlatField::new(3, 2);
        f.add(&[1.0, 2.0, 3.0, 0.0, 0.0, 6.0]);
        f.add(&[1.0, 2.0, 3.0, 0.0, 0.0, 6.0]);
        let p = f.along_row_pattern();
        assert_eq!(p, vec![-1.0, 0.0, 1.0, -2.0, -2.0, 4.0]);
    }
}
