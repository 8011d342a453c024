//! Compositing: a feathered weighted mean of gain-compensated frames, which
//! keeps the radiometry (no exposure "beautification"); NaN where nothing covers.

use rayon::prelude::*;

use super::decode::unclipped;
use crate::panorama::Panorama;
use crate::preprocess::GreyMap;

/// Where a frame sits in the (unmirrored) panorama: rotated by `theta` about
/// its centre `c0`, the centre placed at `centre`:
/// `P = centre + R(theta) (p - c0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePose {
    /// Panorama position of the frame's centre, pixels.
    pub centre: [f64; 2],
    /// The frame's own centre, frame pixels.
    pub c0: [f64; 2],
    /// `cos(theta)`.
    pub cos: f64,
    /// `sin(theta)`.
    pub sin: f64,
}

/// An affine map `[a, b, tx, c, d, ty]`: `(x, y) -> (a x + b y + tx, c x + d y + ty)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine(pub [f64; 6]);

impl Affine {
    /// Applies the map.
    #[inline]
    pub fn apply(&self, x: f64, y: f64) -> [f64; 2] {
        let m = &self.0;
        [m[0] * x + m[1] * y + m[2], m[3] * x + m[4] * y + m[5]]
    }
}

impl FramePose {
    /// A pose from the frame's unrotated top-left corner `top_left` (the
    /// translation model's position), its rotation and centre.
    pub fn new(top_left: [f64; 2], theta: f64, c0: [f64; 2]) -> Self {
        Self {
            centre: [top_left[0] + c0[0], top_left[1] + c0[1]],
            c0,
            cos: theta.cos(),
            sin: theta.sin(),
        }
    }

    /// The same pose moved by `(dx, dy)`.
    pub fn shifted(&self, dx: f64, dy: f64) -> Self {
        Self {
            centre: [self.centre[0] + dx, self.centre[1] + dy],
            ..*self
        }
    }

    /// Frame pixel to panorama.
    #[inline]
    pub fn frame_to_panorama(&self, x: f64, y: f64) -> [f64; 2] {
        self.affine_map().apply(x, y)
    }

    /// Panorama pixel to frame.
    #[inline]
    pub fn panorama_to_frame(&self, x: f64, y: f64) -> [f64; 2] {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        [
            self.c0[0] + self.cos * dx + self.sin * dy,
            self.c0[1] - self.sin * dx + self.cos * dy,
        ]
    }

    /// Frame-to-panorama map as `[a, b, tx, c, d, ty]`.
    pub fn affine(&self) -> [f64; 6] {
        self.affine_map().0
    }

    fn affine_map(&self) -> Affine {
        let (c, s) = (self.cos, self.sin);
        Affine([
            c,
            -s,
            self.centre[0] - (c * self.c0[0] - s * self.c0[1]),
            s,
            c,
            self.centre[1] - (s * self.c0[0] + c * self.c0[1]),
        ])
    }

    /// The map from `other`'s frame pixels to this frame's pixels.
    pub fn map_from(&self, other: &FramePose) -> Affine {
        let o = other.affine_map().0;
        // to_frame is affine: p = c0 + R^T (P - centre).
        let (c, s) = (self.cos, self.sin);
        let r = [c, s, -s, c]; // R^T
        let t = [
            self.c0[0] - (c * self.centre[0] + s * self.centre[1]),
            self.c0[1] - (-s * self.centre[0] + c * self.centre[1]),
        ];
        Affine([
            r[0] * o[0] + r[1] * o[3],
            r[0] * o[1] + r[1] * o[4],
            r[0] * o[2] + r[1] * o[5] + t[0],
            r[2] * o[0] + r[3] * o[3],
            r[2] * o[1] + r[3] * o[4],
            r[2] * o[2] + r[3] * o[5] + t[1],
        ])
    }

    /// Half extents of the rotated `w x h` frame's bounding box.
    fn half_extents(&self, w: usize, h: usize) -> [f64; 2] {
        let (hw, hh) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        let (c, s) = (self.cos.abs(), self.sin.abs());
        [c * hw + s * hh, s * hw + c * hh]
    }
}

/// One frame to composite.
pub struct Placed<'a> {
    /// Pixels in the working grey scale, `w x h`.
    pub data: &'a [f32],
    /// Where the frame sits in the (unmirrored) panorama.
    pub pose: FramePose,
    /// Grey map to the panorama's units (applied after the pattern is removed).
    pub grey: GreyMap,
    /// Fixed-pattern correction in grey levels, `w x h`, subtracted first
    /// (one pattern shared by every frame of a run).
    pub pattern_grey: &'a [f32],
}

/// Width of the feathered border of each frame, pixels: weights ramp from
/// the frame edge up to this distance and stay flat inside.
pub const FEATHER_PX: f64 = 24.0;
/// Width of the panorama strips composited in parallel.
const STRIP_PX: usize = 128;
/// Smallest feather weight: a pixel on the very edge of a frame still counts
/// where nothing else covers the panorama.
const MIN_FEATHER_WEIGHT: f64 = 1e-3;

/// Bilinear sample of a working-scale image; `None` outside or when the nearest pixel is clipped.
///
/// Hand-written, as is the compositing: imageproc's `interpolate_bilinear`
/// and `warp` know no clipped-pixel mask, no feather weights and take f32
/// coordinates.
#[inline]
pub fn sample_grey(data: &[f32], w: usize, h: usize, x: f64, y: f64) -> Option<f64> {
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
    let p = |xx: usize, yy: usize| f64::from(data[yy * w + xx]);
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
                let [ex, ey] = f.pose.half_extents(w, h);
                let [cx, cy] = f.pose.centre;
                if cx + ex < sx0 as f64 || cx - ex > (sx1 - 1) as f64 {
                    continue;
                }
                let x_lo = (cx - ex).ceil().max(sx0 as f64) as usize;
                let x_hi = ((cx + ex).floor().min((sx1 - 1) as f64)) as isize;
                let y_lo = (cy - ey).ceil().max(0.0) as usize;
                let y_hi = ((cy + ey).floor().min((pano_h - 1) as f64)) as isize;
                if x_hi < x_lo as isize || y_hi < y_lo as isize {
                    continue;
                }
                let (c, s) = (f.pose.cos, f.pose.sin);
                for yy in y_lo..=y_hi as usize {
                    // Frame coordinates of panorama pixel (x_lo, yy), then steps along x.
                    let [mut fx, mut fy] = f.pose.panorama_to_frame(x_lo as f64, yy as f64);
                    for xx in x_lo..=x_hi as usize {
                        let (px, py) = (fx, fy);
                        fx += c;
                        fy -= s;
                        let Some(v) = sample_grey(f.data, w, h, px, py) else {
                            continue;
                        };
                        let pat = sample_f32(f.pattern_grey, w, h, px, py);
                        let val = f.grey.apply(v - pat);
                        let wx = (px + 1.0).min(w as f64 - px).min(FEATHER_PX);
                        let wy = (py + 1.0).min(h as f64 - py).min(FEATHER_PX);
                        let wt = wx.min(wy).max(MIN_FEATHER_WEIGHT);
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
