//! Compositing: a feathered weighted mean of gain-compensated frames, which
//! keeps the radiometry (no exposure "beautification"); NaN where nothing covers.

use rayon::prelude::*;

use crate::panorama::Panorama;
use crate::preprocess::{GreyMap, unclipped};

/// One frame to composite.
pub struct Placed<'a> {
    /// Grey pixels, `w x h`.
    pub data: &'a [u8],
    /// Top-left corner in (unmirrored) panorama pixels.
    pub pos: [f64; 2],
    /// Grey map to the panorama's units (applied after the pattern is removed).
    pub grey: GreyMap,
    /// Fixed-pattern correction in grey levels, `w x h`, subtracted first.
    pub pattern_grey: Vec<f32>,
}

/// Width of the feathered border of each frame, pixels: weights ramp from
/// the frame edge up to this distance and stay flat inside.
pub const FEATHER_PX: f64 = 24.0;
/// Width of the panorama strips composited in parallel.
const STRIP_PX: usize = 128;

/// Bilinear sample of an 8-bit image; `None` outside or when the nearest pixel is clipped.
#[inline]
pub fn sample_u8(data: &[u8], w: usize, h: usize, x: f64, y: f64) -> Option<f64> {
    if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (h - 1) as f64) {
        return None;
    }
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let near = data[(if fy < 0.5 { y0 } else { y1 }) * w + if fx < 0.5 { x0 } else { x1 }];
    if !unclipped(near) {
        return None;
    }
    let p = |xx: usize, yy: usize| data[yy * w + xx] as f64;
    Some(
        (p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx) * (1.0 - fy)
            + (p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx) * fy,
    )
}

/// Bilinear sample of a float image (no bounds beyond clamping to the last pixel).
#[inline]
pub fn sample_f32(data: &[f32], w: usize, h: usize, x: f64, y: f64) -> f64 {
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let p = |xx: usize, yy: usize| data[yy * w + xx] as f64;
    (p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx) * (1.0 - fy)
        + (p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx) * fy
}

/// Composites `frames` (each `w x h`) into a `pano_w x pano_h` panorama.
pub fn composite(
    frames: &[Placed<'_>],
    w: usize,
    h: usize,
    pano_w: usize,
    pano_h: usize,
) -> Panorama {
    let mut data = vec![f32::NAN; pano_w * pano_h];
    let strips: Vec<(usize, usize)> = (0..pano_w)
        .step_by(STRIP_PX)
        .map(|x0| (x0, (x0 + STRIP_PX).min(pano_w)))
        .collect();
    let results: Vec<(usize, usize, Vec<f32>)> = strips
        .par_iter()
        .map(|&(sx0, sx1)| {
            let sw = sx1 - sx0;
            let mut sum = vec![0.0f64; sw * pano_h];
            let mut wsum = vec![0.0f64; sw * pano_h];
            for f in frames {
                let (px, py) = (f.pos[0], f.pos[1]);
                if px + w as f64 <= sx0 as f64 || px >= sx1 as f64 {
                    continue;
                }
                let x_lo = (px.ceil().max(sx0 as f64)) as usize;
                let x_hi = ((px + (w - 1) as f64).floor().min((sx1 - 1) as f64)) as isize;
                let y_lo = py.ceil().max(0.0) as usize;
                let y_hi = ((py + (h - 1) as f64).floor().min((pano_h - 1) as f64)) as isize;
                if x_hi < x_lo as isize || y_hi < y_lo as isize {
                    continue;
                }
                for yy in y_lo..=y_hi as usize {
                    let fy = yy as f64 - py;
                    let wy = (fy + 1.0).min(h as f64 - fy).min(FEATHER_PX);
                    for xx in x_lo..=x_hi as usize {
                        let fx = xx as f64 - px;
                        let Some(v) = sample_u8(f.data, w, h, fx, fy) else {
                            continue;
                        };
                        let pat = sample_f32(&f.pattern_grey, w, h, fx, fy);
                        let val = f.grey.apply(v - pat);
                        let wx = (fx + 1.0).min(w as f64 - fx).min(FEATHER_PX);
                        let wt = wx.min(wy).max(1e-3);
                        let i = yy * sw + (xx - sx0);
                        sum[i] += wt * val;
                        wsum[i] += wt;
                    }
                }
            }
            let out: Vec<f32> = sum
                .iter()
                .zip(&wsum)
                .map(|(&s, &ws)| if ws > 0.0 { (s / ws) as f32 } else { f32::NAN })
                .collect();
            (sx0, sw, out)
        })
        .collect();
    for (sx0, sw, out) in results {
        for yy in 0..pano_h {
            data[yy * pano_w + sx0..yy * pano_w + sx0 + sw]
                .copy_from_slice(&out[yy * sw..(yy + 1) * sw]);
        }
    }
    Panorama {
        width: pano_w,
        height: pano_h,
        data,
    }
}

/// Mirrors a panorama left-right in place.
pub fn mirror(p: &mut Panorama) {
    let w = p.width;
    for row in p.data.chunks_exact_mut(w.max(1)) {
        row.reverse();
    }
}
