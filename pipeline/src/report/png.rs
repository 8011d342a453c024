//! Float panoramas to 8-bit RGBA images and PNG bytes.

use image::ImageEncoder;
use ndarray::Array2;
use orchard_common::stats::{Quantile, finite_quantile};

/// Grey stretch: these percentiles of the covered pixels map to black and white.
const STRETCH_LOW_PCT: f64 = 1.0;
const STRETCH_HIGH_PCT: f64 = 99.0;

/// The difference image saturates at this fraction of the local spray contrast.
const DIFFERENCE_FULL_SCALE: f32 = 1.0;

/// An RGBA image: width, height, pixels row by row.
pub type Rgba = (u32, u32, Vec<u8>);

/// The value at percentile `pct` (0..100) of the finite values of `a` (nearest
/// rank, so always one of the pixels); `None` if none are finite.
pub(crate) fn percentile(a: &Array2<f32>, pct: f64) -> Option<f32> {
    let values = a.iter().map(|&x| f64::from(x));
    // Exact: the result is one of the f32 samples.
    finite_quantile(values, pct / 100.0, Quantile::NearestRank).map(|x| x as f32)
}

/// A float panorama as grey RGBA: the 1st..99th percentile of the covered pixels
/// stretched over 0..255, uncovered (NaN) pixels transparent.
pub fn grey_rgba(a: &Array2<f32>) -> Rgba {
    let (h, w) = a.dim();
    let lo = percentile(a, STRETCH_LOW_PCT).unwrap_or(0.0);
    let hi = percentile(a, STRETCH_HIGH_PCT).unwrap_or(1.0);
    let span = if hi > lo { hi - lo } else { 1.0 };
    let mut out = Vec::with_capacity(w * h * 4);
    for &v in a.iter() {
        if v.is_finite() {
            let g = (((v - lo) / span).clamp(0.0, 1.0) * 255.0).round() as u8;
            out.extend_from_slice(&[g, g, g, 255]);
        } else {
            out.extend_from_slice(&[0, 0, 0, 0]);
        }
    }
    (w as u32, h as u32, out)
}

/// A loss-of-effect map as RGBA on a diverging scale: 0 (as the baseline) is
/// pale grey, +1 (no spray) is red, -1 (extra water, a gusher) is blue; NaN transparent.
pub fn difference_rgba(d: &Array2<f32>) -> Rgba {
    const NEUTRAL: [f32; 3] = [236.0, 236.0, 236.0];
    const MISSING: [f32; 3] = [200.0, 30.0, 30.0];
    const EXTRA: [f32; 3] = [30.0, 70.0, 210.0];
    let (h, w) = d.dim();
    let mut out = Vec::with_capacity(w * h * 4);
    for &v in d.iter() {
        if !v.is_finite() {
            out.extend_from_slice(&[0, 0, 0, 0]);
            continue;
        }
        let t = (v / DIFFERENCE_FULL_SCALE).clamp(-1.0, 1.0);
        let (target, f) = if t >= 0.0 { (MISSING, t) } else { (EXTRA, -t) };
        let c: Vec<u8> = (0..3)
            .map(|i| (NEUTRAL[i] + (target[i] - NEUTRAL[i]) * f).round() as u8)
            .collect();
        out.extend_from_slice(&[c[0], c[1], c[2], 255]);
    }
    (w as u32, h as u32, out)
}

/// PNG-encodes an RGBA image.
///
/// # Errors
/// The encoder's message (e.g. for a buffer of the wrong length).
pub fn png_bytes(width: u32, height: u32, rgba: &[u8]) -> Result<Vec<u8>, String> {
    let mut buf = Vec::new();
    image::codecs::png::PngEncoder::new(&mut buf)
        .write_image(rgba, width, height, image::ExtendedColorType::Rgba8)
        .map_err(|e| e.to_string())?;
    Ok(buf)
}

/// Shrinks `a` by an integer `factor` in both directions, averaging the finite
/// values of each block (NaN where a block has none). `factor` 1 copies.
pub(crate) fn downsample(a: &Array2<f32>, factor: usize) -> Array2<f32> {
    let f = factor.max(1);
    if f == 1 {
        return a.clone();
    }
    let (h, w) = a.dim();
    let (oh, ow) = (h.div_ceil(f), w.div_ceil(f));
    let mut sum = Array2::<f32>::zeros((oh, ow));
    let mut n = Array2::<u32>::zeros((oh, ow));
    for ((y, x), &v) in a.indexed_iter() {
        if v.is_finite() {
            sum[(y / f, x / f)] += v;
            n[(y / f, x / f)] += 1;
        }
    }
    ndarray::Zip::from(&mut sum).and(&n).for_each(|s, &k| {
        *s = if k > 0 { *s / k as f32 } else { f32::NAN };
    });
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_stretch_maps_extremes_to_black_and_white() {
        let a = Array2::from_shape_fn((10, 10), |(y, x)| (y * 10 + x) as f32);
        let (w, h, px) = grey_rgba(&a);
        assert_eq!((w, h), (10, 10));
        assert_eq!(px[0], 0);
        assert_eq!(px[px.len() - 4], 255);
    }

    #[test]
    fn difference_colours_follow_the_sign() {
        let a = Array2::from_shape_vec((1, 3), vec![1.0, -1.0, f32::NAN]).expect("shape");
        let (_, _, px) = difference_rgba(&a);
        assert!(px[0] > px[2], "positive is red");
        assert!(px[6] > px[4], "negative is blue");
        assert_eq!(px[11], 0, "NaN is transparent");
    }

    #[test]
    fn downsample_averages_finite_values() {
        let a = Array2::from_shape_vec(
            (2, 4),
            vec![1.0, 3.0, f32::NAN, f32::NAN, 1.0, 3.0, 5.0, f32::NAN],
        )
        .expect("shape");
        let d = downsample(&a, 2);
        assert_eq!(d.dim(), (1, 2));
        assert_eq!(d[(0, 0)], 2.0);
        assert_eq!(d[(0, 1)], 5.0);
    }
}
