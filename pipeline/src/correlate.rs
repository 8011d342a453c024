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

    /// Largest shift the brute-force reference searches, pixels.
    const SEARCH_PX: isize = 8;

    /// Frame sides that are their own optimal DFT size (OpenCV
    /// `getOptimalDFTSize`) and even. On other sides OpenCV's `phaseCorrelate`
    /// was measured half a pixel off: two identical 40x41 frames give
    /// `dy = 0.5` (41 is padded to 45, an odd size, and the peak is read
    /// against the padded centre). The stitch links and registration tiles
    /// take crops of any size and so carry that bias where it occurs; this
    /// test checks the correlator where it is exact.
    const EVEN_DFT_SIZES: [usize; 7] = [32, 36, 40, 48, 50, 54, 64];

    /// A `w x h` crop at `(x0, y0)` of a seeded random texture (white noise
    /// box-blurred once, so the correlation peak is a few pixels wide as on
    /// real frames), with `gain` and `offset` applied.
    fn random_crop(
        seed: u64,
        w: usize,
        h: usize,
        x0: isize,
        y0: isize,
        gain: f32,
        offset: f32,
    ) -> Vec<f32> {
        use rand::{Rng, SeedableRng};
        let side = 128usize;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise: Vec<f32> = (0..side * side).map(|_| rng.random::<f32>()).collect();
        let smooth = crate::preprocess::box_blur(&noise, side, side, 1);
        let at = |x: isize, y: isize| smooth[y as usize * side + x as usize];
        (0..w * h)
            .map(|i| gain * at(x0 + (i % w) as isize, y0 + (i / w) as isize) + offset)
            .collect()
    }

    /// The naive reference: the integer `(dx, dy)` within `SEARCH_PX` that
    /// maximises the normalised cross-correlation of `a(x, y)` with
    /// `b(x + dx, y + dy)` over their overlap.
    fn brute_force_shift(a: &[f32], b: &[f32], w: usize, h: usize) -> (isize, isize) {
        let (wi, hi) = (w as isize, h as isize);
        let mut best = (f64::NEG_INFINITY, (0, 0));
        for dy in -SEARCH_PX..=SEARCH_PX {
            for dx in -SEARCH_PX..=SEARCH_PX {
                let mut pairs = Vec::new();
                for y in 0.max(-dy)..hi.min(hi - dy) {
                    for x in 0.max(-dx)..wi.min(wi - dx) {
                        let va = a[(y * wi + x) as usize] as f64;
                        let vb = b[((y + dy) * wi + x + dx) as usize] as f64;
                        pairs.push((va, vb));
                    }
                }
                let n = pairs.len() as f64;
                let (ma, mb) = (
                    pairs.iter().map(|p| p.0).sum::<f64>() / n,
                    pairs.iter().map(|p| p.1).sum::<f64>() / n,
                );
                let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
                for (va, vb) in &pairs {
                    sab += (va - ma) * (vb - mb);
                    saa += (va - ma).powi(2);
                    sbb += (vb - mb).powi(2);
                }
                let ncc = sab / (saa * sbb).sqrt().max(1e-12);
                if ncc > best.0 {
                    best = (ncc, (dx, dy));
                }
            }
        }
        best.1
    }

    /// Sub-pixel tolerance on 96x64 frames of smooth value noise: OpenCV
    /// refines the peak by a 5x5 weighted centroid, which pulls toward the
    /// nearest integer, and the fixed Hann window pulls larger shifts toward
    /// zero (0.15-0.3 px were seen on 48-64 px frames; the stitcher's anchor
    /// frames exist because of this bias, see `stitch::motion`).
    const SUBPIXEL_TOLERANCE_PX: f64 = 0.25;

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

        /// On random textures with a random integer shift and AGC change, the
        /// phase correlator lands on the shift the brute-force search finds
        /// (and both on the truth).
        #[test]
        fn integer_shifts_match_a_brute_force_search(
            seed in 0u64..1_000_000,
            w in proptest::sample::select(EVEN_DFT_SIZES.to_vec()),
            h in proptest::sample::select(EVEN_DFT_SIZES.to_vec()),
            dx in -6isize..=6,
            dy in -6isize..=6,
            gain in 0.5f32..2.0,
            offset in -20.0f32..20.0,
        ) {
            let (x0, y0) = (40, 40);
            let a = random_crop(seed, w, h, x0, y0, 1.0, 0.0);
            // b(x, y) = a(x - dx, y - dy): content moves by (dx, dy).
            let b = random_crop(seed, w, h, x0 - dx, y0 - dy, gain, offset);
            let naive = brute_force_shift(&a, &b, w, h);
            proptest::prop_assert_eq!(naive, (dx, dy));
            let s = phase_shift(&standardise(&a), &standardise(&b), w, h)
                .map_err(|e| proptest::test_runner::TestCaseError::fail(e.to_string()))?;
            proptest::prop_assert_eq!(
                (s.dx.round() as isize, s.dy.round() as isize),
                naive,
                "phase correlation {:?}", s
            );
        }

        /// Known sub-pixel shifts of a smooth texture are recovered within
        /// `SUBPIXEL_TOLERANCE_PX`, and the brute-force integer search lands
        /// on one of the two integers around them.
        #[test]
        fn subpixel_shifts_are_recovered(
            seed in 1u64..1000,
            dx in -4.0f64..4.0,
            dy in -4.0f64..4.0,
            gain in 0.5f64..2.0,
        ) {
            let (w, h) = (96, 64);
            let tex = |x: f64, y: f64| -> f32 {
                (orchard_datasets::synth::value_noise(x, y, 3.0, seed)
                    + 0.7 * orchard_datasets::synth::value_noise(x, y, 9.0, seed + 1)) as f32
            };
            let a: Vec<f32> = (0..w * h).map(|i| tex((i % w) as f64, (i / w) as f64)).collect();
            let b: Vec<f32> = (0..w * h)
                .map(|i| (gain * tex((i % w) as f64 - dx, (i / w) as f64 - dy) as f64) as f32)
                .collect();
            let s = phase_shift(&standardise(&a), &standardise(&b), w, h)
                .map_err(|e| proptest::test_runner::TestCaseError::fail(e.to_string()))?;
            proptest::prop_assert!(
                (s.dx - dx).abs() < SUBPIXEL_TOLERANCE_PX && (s.dy - dy).abs() < SUBPIXEL_TOLERANCE_PX,
                "({}, {}) vs ({dx}, {dy})", s.dx, s.dy
            );
            let (nx, ny) = brute_force_shift(&a, &b, w, h);
            proptest::prop_assert!(
                (nx as f64 - dx).abs() < 1.0 && (ny as f64 - dy).abs() < 1.0,
                "brute force ({nx}, {ny}) vs ({dx}, {dy})"
            );
        }
    }
}
