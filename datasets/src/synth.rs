//! Sliding-window test videos with known motion: a camera sweeping over a
//! still image (a real photograph or a procedural canopy texture), with
//! thermal-camera artefacts (automatic gain changes, fixed-pattern noise,
//! sensor noise, jitter). Used by the tests and the benches of the stitcher;
//! the synthetic flights with full ground truth are `orchard-datasets`' job.

use std::path::Path;

use crate::Error;
use crate::video::{FrameKind, Mp4Writer};

/// SplitMix64: a tiny deterministic generator, enough for test fixtures
/// (the crate does not otherwise depend on `rand`).
#[derive(Debug, Clone)]
pub struct SplitMix(u64);

impl SplitMix {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Smooth value noise in about [-1, 1]: random values on a grid of `cell_px`
/// pixels, smoothstep-interpolated; `seed` picks the field. Aperiodic, unlike a
/// sum of sinusoids, so registration on it is well posed.
pub fn value_noise(x: f64, y: f64, cell_px: f64, seed: u64) -> f64 {
    let (gx, gy) = (x / cell_px, y / cell_px);
    let (x0, y0) = (gx.floor(), gy.floor());
    let (fx, fy) = (gx - x0, gy - y0);
    let node = |i: f64, j: f64| -> f64 {
        let h = SplitMix::new(
            seed ^ ((i as i64 as u64).wrapping_mul(0x1000_0000_01B3))
                ^ ((j as i64 as u64).wrapping_mul(0x9E37_79B9)),
        )
        .next_u64();
        (h >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    };
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let top = node(x0, y0) * (1.0 - sx) + node(x0 + 1.0, y0) * sx;
    let bottom = node(x0, y0 + 1.0) * (1.0 - sx) + node(x0 + 1.0, y0 + 1.0) * sx;
    top * (1.0 - sy) + bottom * sy
}

/// A grey still image to sweep over.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major grey values (0-255 scale, may exceed it before clipping).
    pub data: Vec<f32>,
}

impl Scene {
    /// Loads an image file as grey.
    ///
    /// # Errors
    /// [`Error::InvalidOption`] when the image cannot be read.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, Error> {
        let img = image::open(path.as_ref())
            .map_err(|e| Error::InvalidOption {
                message: format!("scene image {}: {e}", path.as_ref().display()),
            })?
            .to_luma8();
        Ok(Self {
            width: img.width() as usize,
            height: img.height() as usize,
            data: img.into_raw().into_iter().map(f32::from).collect(),
        })
    }

    /// A procedural canopy wall: a row of trees (blobs of foliage with
    /// leaf-scale texture) over a darker ground and a uniform sky, low contrast
    /// and repetitive, like a thermal row view.
    pub fn canopy(width: usize, height: usize, seed: u64) -> Self {
        let mut rng = SplitMix::new(seed);
        let mut data = vec![0.0f32; width * height];
        let ground_y = height as f64 * 0.78;
        let sky_y = height as f64 * 0.12;
        let tex_seed = rng.next_u64();
        let tree_spacing = height as f64 * 0.45;
        let n_trees = (width as f64 / tree_spacing).ceil() as usize + 1;
        let trees: Vec<(f64, f64, f64)> = (0..n_trees)
            .map(|t| {
                (
                    t as f64 * tree_spacing + rng.uniform() * tree_spacing * 0.3,
                    height as f64 * (0.22 + 0.08 * rng.uniform()),
                    8.0 * rng.normal(),
                )
            })
            .collect();
        for y in 0..height {
            for x in 0..width {
                let (xf, yf) = (x as f64, y as f64);
                let mut v = if yf < sky_y {
                    60.0
                } else if yf > ground_y {
                    150.0
                } else {
                    110.0
                };
                for &(cx, r, dv) in &trees {
                    let dx = (xf - cx) / r;
                    if dx.abs() > 1.6 {
                        continue;
                    }
                    let dy = (yf - height as f64 * 0.48) / (r * 1.4);
                    let d2 = dx * dx + dy * dy;
                    v += (25.0 + dv) * (-d2 * 1.5).exp();
                }
                // Leaf texture: three octaves of value noise.
                let tex: f64 = [(3.0, 1.0), (7.0, 1.5), (17.0, 2.0)]
                    .iter()
                    .map(|&(cell, a)| a * value_noise(xf, yf, cell, tex_seed ^ cell as u64))
                    .sum();
                data[y * width + x] = (v + 2.5 * tex) as f32;
            }
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// Bilinear sample at scene coordinates (clamped at the borders).
    pub fn sample_at(&self, x: f64, y: f64) -> f32 {
        let x = x.clamp(0.0, (self.width - 1) as f64);
        let y = y.clamp(0.0, (self.height - 1) as f64);
        let (x0, y0) = (x as usize, y as usize);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let p = |xx: usize, yy: usize| self.data[yy * self.width + xx];
        (p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx) * (1.0 - fy)
            + (p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx) * fy
    }
}

/// How the virtual camera sweeps and what artefacts it adds.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepConfig {
    /// Frame width, pixels.
    pub frame_w: usize,
    /// Frame height, pixels.
    pub frame_h: usize,
    /// Number of frames.
    pub frames: usize,
    /// Mean along-row motion, scene pixels per frame (negative: the other way).
    pub speed_px: f64,
    /// Relative speed variation (slow sinusoid), e.g. 0.2.
    pub speed_var: f64,
    /// Vertical jitter amplitude, pixels.
    pub jitter_y_px: f64,
    /// Horizontal jitter amplitude, pixels.
    pub jitter_x_px: f64,
    /// AGC gain swing (relative, e.g. 0.25 for +-25 %).
    pub agc_gain: f64,
    /// AGC offset swing, grey levels.
    pub agc_offset: f64,
    /// Fixed-pattern noise standard deviation, grey levels (column stripes + pixel pattern).
    pub fpn_sd: f64,
    /// Temporal noise standard deviation, grey levels.
    pub noise_sd: f64,
    /// Downscale of the scene onto the frame (scene pixels per frame pixel).
    pub scene_px_per_frame_px: f64,
    /// RNG seed.
    pub seed: u64,
}

impl Default for SweepConfig {
    fn default() -> Self {
        Self {
            frame_w: 336,
            frame_h: 256,
            frames: 300,
            speed_px: 1.0,
            speed_var: 0.2,
            jitter_y_px: 3.0,
            jitter_x_px: 1.0,
            agc_gain: 0.25,
            agc_offset: 15.0,
            fpn_sd: 3.0,
            noise_sd: 1.5,
            scene_px_per_frame_px: 1.0,
            seed: 1,
        }
    }
}

impl SweepConfig {
    /// The stitcher's stress sweep: `frames` frames at 1.45 px per frame with
    /// strong AGC (+-30 %, +-20 grey levels), fixed-pattern noise 4, noise 2
    /// and jitter 4 px vertically, 1.5 px along the row.
    pub fn strong(frames: usize, seed: u64) -> Self {
        Self {
            frames,
            speed_px: 1.45,
            agc_gain: 0.3,
            agc_offset: 20.0,
            fpn_sd: 4.0,
            noise_sd: 2.0,
            jitter_y_px: 4.0,
            jitter_x_px: 1.5,
            seed,
            ..Self::default()
        }
    }
}

/// Least-squares fit `est ≈ a + b * truth`: returns `(b, max |est - a - b truth|)`,
/// the scale and the largest departure in `est` units (divide by `|b|` for
/// truth units). Scores a stitch's placement against the truth after the one
/// offset and scale the issue allows.
pub fn fit_offset_scale(truth: &[f64], est: &[f64]) -> (f64, f64) {
    let n = truth.len() as f64;
    let (mt, me) = (truth.iter().sum::<f64>() / n, est.iter().sum::<f64>() / n);
    let stt: f64 = truth.iter().map(|t| (t - mt).powi(2)).sum();
    let ste: f64 = truth
        .iter()
        .zip(est)
        .map(|(t, e)| (t - mt) * (e - me))
        .sum();
    let b = ste / stt;
    let a = me - b * mt;
    let max = truth
        .iter()
        .zip(est)
        .map(|(t, e)| (e - a - b * t).abs())
        .fold(0.0, f64::max);
    (b, max)
}

/// The truth of a sweep: where each frame's top-left corner sits in frame
/// pixels of the scene (scene coordinates divided by `scene_px_per_frame_px`).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepTruth {
    /// `[x, y]` of each frame's top-left corner, frame pixels.
    pub corner_px: Vec<[f64; 2]>,
    /// AGC `(gain, offset)` of each frame.
    pub agc: Vec<(f64, f64)>,
}

/// Renders the sweep frames one by one into `sink`.
///
/// # Errors
/// [`Error::InvalidOption`] when the scene is too small for the sweep; errors of `sink`.
pub fn sweep(
    scene: &Scene,
    cfg: &SweepConfig,
    mut sink: impl FnMut(&[u8]) -> Result<(), Error>,
) -> Result<SweepTruth, Error> {
    let mut rng = SplitMix::new(cfg.seed);
    let s = cfg.scene_px_per_frame_px;
    let (fw, fh) = (cfg.frame_w, cfg.frame_h);
    // Track.
    let mut x = 0.0;
    let mut corner = Vec::with_capacity(cfg.frames);
    let ph = rng.uniform() * 6.0;
    for i in 0..cfg.frames {
        let t = i as f64;
        let jx = cfg.jitter_x_px * (t * 0.21 + ph).sin();
        let jy = cfg.jitter_y_px * (t * 0.047 + ph).sin() * (t * 0.013).cos();
        corner.push([x + jx, jy]);
        x += cfg.speed_px * (1.0 + cfg.speed_var * (t * 0.011 + ph).sin());
    }
    let xs = corner.iter().map(|c| c[0]);
    let (min_x, max_x) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let x_origin = -min_x;
    let need_w = (max_x - min_x + fw as f64 + 2.0) * s;
    let need_h = (2.0 * cfg.jitter_y_px + fh as f64 + 2.0) * s;
    if need_w > scene.width as f64 || need_h > scene.height as f64 {
        return Err(Error::InvalidOption {
            message: format!(
                "sweep: scene {}x{} too small for the sweep ({need_w:.0}x{need_h:.0} needed)",
                scene.width, scene.height
            ),
        });
    }
    let y_origin = cfg.jitter_y_px + 1.0;
    for c in corner.iter_mut() {
        c[0] += x_origin + 1.0;
        c[1] += y_origin;
    }
    // Fixed pattern: column stripes plus a per-pixel pattern.
    let cols: Vec<f64> = (0..fw).map(|_| rng.normal() * cfg.fpn_sd * 0.7).collect();
    let fpn: Vec<f32> = (0..fw * fh)
        .map(|i| (cols[i % fw] + rng.normal() * cfg.fpn_sd * 0.7) as f32)
        .collect();
    let mut agc = Vec::with_capacity(cfg.frames);
    let mut frame = vec![0u8; fw * fh];
    for (i, c) in corner.iter().enumerate() {
        let t = i as f64;
        let gain = 1.0 + cfg.agc_gain * (t * 0.009 + ph * 2.0).sin();
        let offset = cfg.agc_offset * (t * 0.006 + ph).cos();
        agc.push((gain, offset));
        for y in 0..fh {
            for xx in 0..fw {
                let v = scene.sample_at((c[0] + xx as f64) * s, (c[1] + y as f64) * s) as f64;
                let raw = gain * (v - 128.0)
                    + 128.0
                    + offset
                    + fpn[y * fw + xx] as f64
                    + cfg.noise_sd * rng.normal();
                frame[y * fw + xx] = raw.round().clamp(0.0, 255.0) as u8;
            }
        }
        sink(&frame)?;
    }
    Ok(SweepTruth {
        corner_px: corner,
        agc,
    })
}

/// libx264 constant rate factor of sweep videos: the stitcher's sweep tests
/// and benches were designed on this quality.
pub const SWEEP_CRF: u8 = 12;

/// Renders the sweep into a video file (H.264 MP4 by default).
///
/// # Errors
/// As [`sweep`] and [`Mp4Writer`].
pub fn sweep_video(
    scene: &Scene,
    cfg: &SweepConfig,
    path: impl AsRef<Path>,
) -> Result<SweepTruth, Error> {
    let frame_w = u32::try_from(cfg.frame_w).map_err(|_| Error::InvalidOption {
        message: format!("sweep frame width {} is too large", cfg.frame_w),
    })?;
    let frame_h = u32::try_from(cfg.frame_h).map_err(|_| Error::InvalidOption {
        message: format!("sweep frame height {} is too large", cfg.frame_h),
    })?;
    let mut w = Mp4Writer::create_with_crf(
        path.as_ref(),
        frame_w,
        frame_h,
        FrameKind::GreyFullRange,
        SWEEP_CRF,
    )?;
    let truth = sweep(scene, cfg, |f| Ok(w.push(f)?))?;
    w.finish()?;
    Ok(truth)
}
