//! Sub-pixel translation between two equally sized float images by phase
//! correlation (OpenCV `phaseCorrelate` with a Hann window).
//!
//! Phase correlation whitens the cross-power spectrum, so it ignores a global
//! gain and offset (the camera's AGC) and works on low-texture thermal frames
//! where corner features are scarce (BUILD-NOTES: ORB on raw frames fails).

use std::cell::RefCell;
use std::collections::HashMap;

use opencv::core::{Mat, Size};
use opencv::imgproc;

use crate::Error;

/// The translation found by [`phase_shift`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shift {
    /// Shift in x, pixels: `b(x, y) ≈ a(x - dx, y - dy)`.
    pub dx: f64,
    /// Shift in y, pixels.
    pub dy: f64,
    /// Peak energy in [0, 1]: near 1 for one clean peak, small when ambiguous.
    pub response: f64,
}

thread_local! {
    /// Hann windows by size, built once per thread.
    static WINDOWS: RefCell<HashMap<(i32, i32), Mat>> = RefCell::new(HashMap::new());
}

/// The shift of `b` relative to `a` (both `w x h`, row-major): content at
/// `(x, y)` in `a` is found at `(x + dx, y + dy)` in `b`.
///
/// # Errors
/// [`Error::InvalidConfig`] on size mismatch; [`Error::OpenCv`] from OpenCV.
pub fn phase_shift(a: &[f32], b: &[f32], w: usize, h: usize) -> Result<Shift, Error> {
    if a.len() != w * h || b.len() != w * h || w < 4 || h < 4 {
        return Err(Error::InvalidConfig {
            name: "phase correlation input",
            reason: format!("{} and {} values for {w}x{h}", a.len(), b.len()),
        });
    }
    let (wi, hi) = (w as i32, h as i32);
    let ma = Mat::new_rows_cols_with_data(hi, wi, a)?;
    let mb = Mat::new_rows_cols_with_data(hi, wi, b)?;
    WINDOWS.with(|cell| {
        let mut cache = cell.borrow_mut();
        let win = match cache.entry((wi, hi)) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => {
                let mut win = Mat::default();
                imgproc::create_hanning_window(&mut win, Size::new(wi, hi), opencv::core::CV_32F)?;
                e.insert(win)
            }
        };
        let mut response = 0.0;
        let p = imgproc::phase_correlate(&ma, &mb, &*win, Some(&mut response))?;
        Ok(Shift {
            dx: p.x,
            dy: p.y,
            response,
        })
    })
}

/// Zero-mean, unit-variance copy of `src` (a constant image becomes zeros).
#[cfg(test)]
pub fn standardise(src: &[f32]) -> Vec<f32> {
    let n = src.len().max(1) as f64;
    let mean = src.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = src.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
    let inv = if var > 0.0 { 1.0 / var.sqrt() } else { 0.0 };
    src.iter()
        .map(|&v| ((v as f64 - mean) * inv) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture(x: f64, y: f64) -> f32 {
        (orchard_datasets::synth::value_noise(x, y, 3.0, 1)
            + 0.7 * orchard_datasets::synth::value_noise(x, y, 9.0, 2)) as f32
    }

    #[test]
    fn recovers_a_known_subpixel_shift_under_gain_change() -> Result<(), Error> {
        let (w, h) = (96, 72);
        let (dx, dy) = (3.4, -1.7);
        let a: Vec<f32> = (0..w * h)
            .map(|i| texture((i % w) as f64, (i / w) as f64))
            .collect();
        // b(x, y) = a(x - dx, y - dy), with a different gain and offset.
        let b: Vec<f32> = (0..w * h)
            .map(|i| 2.5 * texture((i % w) as f64 - dx, (i / w) as f64 - dy) + 7.0)
            .collect();
        let s = phase_shift(&standardise(&a), &standardise(&b), w, h)?;
        assert!((s.dx - dx).abs() < 0.1, "dx {} vs {dx}", s.dx);
        assert!((s.dy - dy).abs() < 0.1, "dy {} vs {dy}", s.dy);
        assert!(s.response > 0.1, "response {}", s.response);
        Ok(())
    }
}
