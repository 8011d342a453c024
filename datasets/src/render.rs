//! Rendering a flight: camera tracks, thermal frames, videos, manifest and truth.
//!
//! Each run (clear, baseline, inspection) is one pass of the drone along the
//! row. The scene of the run is rasterised once into a texture of the canopy
//! plane (finer than the camera's pixels); every frame then samples it
//! through the frame's homography (2x2 supersampling per pixel, which also
//! stands for the lens blur), adds the sensor's faults (vignetting,
//! fixed-pattern noise, NETD temporal noise) and goes through the automatic
//! gain control to 8-bit grey. Frames are rendered in parallel in chunks and
//! encoded in order, so a 300 ft row never holds more than a chunk in memory.

use std::path::Path;

use orchard_common::Progress;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use crate::Error;
use crate::camera::{self, CameraModel};
use crate::formats::truth::TruthGeo;
use crate::formats::{
    Camera, Direction, EmitterKind, Emitters, FrameTruth, Layout, Manifest, Palette, RowSpec,
    RunTruth, Runs, Truth, TruthEmitter, TruthRow, Weather,
};
use crate::noise;
use crate::scenario::Scenario;
use crate::scene::{Material, Run, Scene};
use crate::telemetry::GeoPlacement;
use crate::video::{self, FrameKind, Mp4Writer};

/// How strong a disturbance is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Strength {
    /// Off.
    None,
    /// Typical of the study's gimbal and camera.
    #[default]
    Normal,
    /// A harder case for the pipeline.
    Strong,
}

/// Options of [`render_flight`].
#[derive(Debug, Clone, PartialEq)]
pub struct RenderConfig {
    /// The thermal camera. Default: FLIR Vue Pro R 336x256, 45 deg.
    pub camera: CameraModel,
    /// Palette. Default: white-hot.
    pub palette: Palette,
    /// Flight direction. Default: forward (row position grows as the video plays).
    pub direction: Direction,
    /// Row section length, feet. Default: the scenario's.
    pub length_ft: Option<f64>,
    /// Camera-to-canopy distance, feet. Default: 20.
    pub standoff_ft: f64,
    /// Mean ground speed, feet per second. Default: 1.5 (the study's).
    pub speed_ft_s: f64,
    /// Gimbal residual jitter and altitude drift. Default: normal.
    pub jitter: Strength,
    /// Automatic gain control behaviour. Default: normal (`None` = a fixed
    /// grey mapping for the whole flight).
    pub agc: Strength,
    /// Also write the visible-light video of the inspection pass. Default: no.
    pub rgb: bool,
    /// Also render the clear (no spray) run. Default: yes.
    pub clear: bool,
    /// Scene family ([`crate::family::NAMES`]). Default: `"orchard"`, the original model.
    pub family: String,
    /// Rows flown in one flight (ids `A`, `B`, ...), each its own seeded
    /// scene; every second row is flown in the opposite direction
    /// (serpentine). Default: 1.
    pub rows: usize,
    /// Kind of automatic gain control. Default: linear.
    pub agc_kind: AgcKind,
    /// Terrain grade along the row, percent (feet of rise per 100 ft of row):
    /// the ground and everything on it (trees, poles, lines) rise with the row
    /// position while the drone holds its altitude above the row start, so the
    /// canopy moves in the image. Hillside orchards have 5-15 %. Default: 0
    /// (level ground).
    pub ground_slope_pct: f64,
    /// Amplitude of a rolling-terrain wave added to the grade, feet
    /// (`A sin(2 pi x / L)` at row position `x`). Default: 0.
    pub ground_wave_ft: f64,
    /// Wavelength `L` of the terrain wave, feet. Default: 30.
    pub ground_wave_length_ft: f64,
    /// Drone pitch disturbance that reaches the camera (a hard-mounted camera,
    /// or a gimbal with its pitch axis locked to the frame), deg: the camera's
    /// pitch gets `A [sin(2 pi t / P + a) + 0.5 sin(2 pi t / (0.37 P) + b)]`
    /// with seeded phases (gust and manoeuvre pitching of a multirotor).
    /// Default: 0 (the gimbal residuals of `jitter` only).
    pub pitch_disturbance_deg: f64,
    /// The main period `P` of the pitch disturbance, s. Default: 4.
    pub pitch_disturbance_period_s: f64,
    /// Also write `R-canopy.csv` per row: where the canopy band truly is in
    /// each frame of the inspection video ([`canopy_truth`]). Needs the
    /// `orchard` family. Default: no.
    pub canopy_truth: bool,
    /// GPS noise of the `.SRT` written beside each video, metres (1 sigma per
    /// horizontal axis, independent per cue). Default: 1.
    pub srt_noise_m: f64,
    /// Row A's 0 ft end (lat, lon), degrees. Default: drawn from the seed
    /// ([`crate::telemetry::GeoPlacement::from_seed`]).
    pub geo_origin: Option<(f64, f64)>,
    /// Geodesic azimuth of row A, degrees clockwise from north. Default:
    /// drawn from the seed.
    pub row_bearing_deg: Option<f64>,
}

/// The camera's kind of automatic gain control.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AgcKind {
    /// A linear map between smoothed low and high percentiles (with a gamma).
    #[default]
    Linear,
    /// Plateau histogram equalisation (FLIR's "information-based" mode): the
    /// frame's temperature histogram, each bin clipped at a plateau of 2-5 %
    /// of the pixels, mixed with 15 % of a linear ramp and integrated into
    /// the grey map, smoothed in time like the linear kind.
    Plateau,
}

/// The most rows [`render_flight`] renders in one flight.
pub const MAX_ROWS: usize = 26;

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            camera: CameraModel::vue_pro_336(),
            palette: Palette::WhiteHot,
            direction: Direction::Forward,
            length_ft: None,
            standoff_ft: DEFAULT_STANDOFF_FT,
            speed_ft_s: DEFAULT_SPEED_FT_S,
            jitter: Strength::Normal,
            agc: Strength::Normal,
            rgb: false,
            clear: true,
            family: crate::family::DEFAULT_FAMILY.to_string(),
            rows: 1,
            agc_kind: AgcKind::Linear,
            ground_slope_pct: 0.0,
            ground_wave_ft: 0.0,
            ground_wave_length_ft: DEFAULT_GROUND_WAVE_LENGTH_FT,
            pitch_disturbance_deg: 0.0,
            pitch_disturbance_period_s: DEFAULT_PITCH_DISTURBANCE_PERIOD_S,
            canopy_truth: false,
            srt_noise_m: DEFAULT_SRT_NOISE_M,
            geo_origin: None,
            row_bearing_deg: None,
        }
    }
}

/// Default GPS noise of the rendered `.SRT`, metres (1 sigma per axis).
pub const DEFAULT_SRT_NOISE_M: f64 = 1.0;
/// Default wavelength of the terrain wave, feet.
pub const DEFAULT_GROUND_WAVE_LENGTH_FT: f64 = 30.0;
/// Default main period of the drone pitch disturbance, s.
pub const DEFAULT_PITCH_DISTURBANCE_PERIOD_S: f64 = 4.0;

impl RenderConfig {
    /// Height of the ground at row position `row_ft` above the ground at the
    /// row start (0), feet: the grade plus the terrain wave.
    pub fn ground_offset_ft(&self, row_ft: f64) -> f64 {
        let mut h = 0.0;
        if self.ground_slope_pct != 0.0 {
            h += 0.01 * self.ground_slope_pct * row_ft;
        }
        if self.ground_wave_ft != 0.0 {
            h += self.ground_wave_ft
                * (std::f64::consts::TAU * row_ft / self.ground_wave_length_ft).sin();
        }
        h
    }

    /// Whether the terrain is not level (the scene is then shifted per row position).
    fn has_terrain(&self) -> bool {
        self.ground_slope_pct != 0.0 || self.ground_wave_ft != 0.0
    }
}

/// Default camera-to-canopy distance, feet.
pub const DEFAULT_STANDOFF_FT: f64 = 20.0;
/// Default ground speed, feet per second (thesis 5.3.1).
pub const DEFAULT_SPEED_FT_S: f64 = 1.5;
/// Nominal camera height, feet: the canopy (0-11 ft) fills the frame.
pub const NOMINAL_HEIGHT_FT: f64 = 5.75;
/// Thermal noise equivalent temperature difference of the Vue Pro, deg F (0.05 C).
pub const NETD_F: f64 = 0.05 * 1.8;
/// Spatial noise of the sensor (per-pixel offsets), deg F.
pub const FIXED_PATTERN_F: f64 = 0.06;
/// Column-wise fixed-pattern offsets, deg F.
pub const COLUMN_PATTERN_F: f64 = 0.04;
/// Apparent temperature drop at the image corners (vignetting), deg F.
pub const VIGNETTE_F: f64 = 0.5;
/// Texture texels per camera pixel (at the nominal standoff).
const TEXTURE_OVERSAMPLE: f64 = 1.6;
/// Frames rendered together before encoding.
const CHUNK_FRAMES: usize = 48;
/// The clear and baseline passes start within this distance of the inspection's start, feet.
pub const START_SPREAD_FT: f64 = 0.8;

/// What [`render_flight`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    /// The manifest written to `flight.toml`.
    pub manifest: Manifest,
    /// The truth written to `truth.json`.
    pub truth: Truth,
    /// Frames written over all videos.
    pub frames_written: u64,
    /// The files written, relative to the output folder.
    pub files: Vec<String>,
}

/// The seeded camera track of one run: one [`FrameTruth`] a frame.
///
/// The inspection pass puts the image centre on `0` (forward) or the row
/// length (reverse) in its first frame; the other passes start within
/// [`START_SPREAD_FT`] of it. A pass ends when the image centre has crossed
/// the other end of the section.
pub fn camera_track(scene: &Scene, run: Run, config: &RenderConfig) -> Vec<FrameTruth> {
    let run_tag: u64 = match run {
        Run::Clear => 1,
        Run::Baseline => 2,
        Run::Inspection => 3,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(noise::mix64(scene.seed ^ (run_tag << 40) ^ 0x7AC4));
    let two_pi = std::f64::consts::TAU;
    let len = scene.length_ft;
    let (start, end, dir) = match config.direction {
        Direction::Forward => (0.0, len, 1.0),
        Direction::Reverse => (len, 0.0, -1.0),
    };
    let start = if run == Run::Inspection {
        start
    } else {
        start + rng.random_range(-START_SPREAD_FT..START_SPREAD_FT)
    };
    let k = match config.jitter {
        Strength::None => 0.0,
        Strength::Normal => 1.0,
        Strength::Strong => 2.2,
    };
    let vib_k = match config.jitter {
        Strength::None => 0.0,
        Strength::Normal => 1.0,
        Strength::Strong => 3.0,
    };
    let motion_k = if config.jitter == Strength::Strong {
        2.0
    } else {
        1.0
    };
    // A sum of sinusoids with random phases: slow, bounded, smooth.
    let mut wave = |amps: &[f64], periods: (f64, f64)| -> Vec<(f64, f64, f64)> {
        amps.iter()
            .map(|&a| {
                (
                    a,
                    two_pi / rng.random_range(periods.0..periods.1),
                    rng.random_range(0.0..two_pi),
                )
            })
            .collect()
    };
    let speed_w = wave(&[0.07 * motion_k, 0.035 * motion_k], (6.0, 25.0));
    let alt_w = wave(&[0.3 * motion_k, 0.12 * motion_k], (6.0, 30.0));
    // Gimbal drift: at most 0.45 + 0.25 = 0.7 deg (normal), 1.5 deg (strong).
    let drift: Vec<Vec<(f64, f64, f64)>> = (0..3)
        .map(|_| wave(&[0.45 * k, 0.25 * k], (4.0, 30.0)))
        .collect();
    // Propeller vibration left by the gimbal: a few hundredths of a degree.
    let vib: Vec<Vec<(f64, f64, f64)>> = (0..3)
        .map(|_| {
            let w = wave(&[0.03 * vib_k, 0.02 * vib_k, 0.015 * vib_k], (0.08, 0.4));
            w.into_iter().collect()
        })
        .collect();
    let h0 = NOMINAL_HEIGHT_FT + rng.random_range(-0.25..0.25);
    // Drawn after every other number, and only when asked for, so the tracks
    // without a pitch disturbance never change.
    let pitch_dist: Option<[(f64, f64, f64); 2]> =
        (config.pitch_disturbance_deg != 0.0).then(|| {
            let (a, p) = (
                config.pitch_disturbance_deg,
                config.pitch_disturbance_period_s,
            );
            [
                (a, two_pi / p, rng.random_range(0.0..two_pi)),
                (0.5 * a, two_pi / (0.37 * p), rng.random_range(0.0..two_pi)),
            ]
        });
    let eval = |w: &[(f64, f64, f64)], t: f64| -> f64 {
        w.iter().map(|(a, om, ph)| a * (om * t + ph).sin()).sum()
    };
    let dt = 1.0 / f64::from(video::FPS);
    let nominal_frames = (len / config.speed_ft_s / dt).ceil() as usize;
    let max_frames = 3 * nominal_frames + 300;
    let standoff = config.standoff_ft;
    let mut frames = Vec::with_capacity(nominal_frames + 60);
    let mut travelled = 0.0;
    let mut cx0 = None;
    for i in 0..max_frames {
        let t = i as f64 * dt;
        let angles: Vec<f64> = (0..3)
            .map(|a| eval(&drift[a], t) + eval(&vib[a], t))
            .collect();
        let (roll, mut pitch, yaw) = (angles[0], angles[1], angles[2]);
        if let Some(w) = &pitch_dist {
            pitch += eval(w, t);
        }
        let r = camera::rotation(roll, pitch, yaw);
        let axis_offset = standoff * r[0][2] / r[2][2];
        let cx = *cx0.get_or_insert(start - axis_offset) + dir * travelled;
        let row_ft = cx + axis_offset;
        frames.push(FrameTruth {
            t,
            row_ft,
            height_ft: h0 + eval(&alt_w, t),
            roll_deg: roll,
            pitch_deg: pitch,
            yaw_deg: yaw,
        });
        if dir * (row_ft - end) >= 0.0 {
            break;
        }
        travelled += config.speed_ft_s * (1.0 + eval(&speed_w, t)) * dt;
    }
    frames
}

/// Where the canopy band truly is in one frame (see [`canopy_truth`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanopyBandTruth {
    /// Frame time, s.
    pub t_s: f64,
    /// Image row of the band's centre, px from the image's top edge (pixel
    /// row `j` spans `j..j + 1`, its centre at `j + 0.5`: the convention of the
    /// per-frame measurement files, half a pixel below [`crate::camera`]'s).
    pub row_px: f64,
    /// Image row of the band's top (the foliage envelope's top), px.
    pub top_row_px: f64,
    /// Image row of the band's bottom, px.
    pub bottom_row_px: f64,
    /// Height of the band's centre above the ground at the row start, feet
    /// (terrain included).
    pub centre_ft: f64,
    /// The camera's downward tilt from level, deg (the frame's `-pitch_deg`).
    pub camera_tilt_down_deg: f64,
    /// Camera height above the ground at the row start, feet.
    pub camera_height_ft: f64,
}

/// Samples across the image's middle half that [`canopy_truth`] averages.
const BAND_TRUTH_SAMPLES: usize = 41;

/// The ground truth of where the canopy band is in each frame of `track`:
/// the foliage envelope of the scene ([`Scene::canopy_envelope_ft`], shifted
/// by the terrain of `config`) at the row positions seen by the middle half of
/// the image's columns, each projected through the frame's homography, and
/// averaged (the band's centre, top and bottom rows). The middle half is what
/// an image measure of the band looks at too (a tree's round top moves the
/// envelope by about a foot between trees, 3 ft apart).
///
/// # Errors
/// [`Error::InvalidOption`] for a scene family without an envelope (only the
/// `orchard` family has one).
pub fn canopy_truth(
    scene: &Scene,
    track: &[FrameTruth],
    config: &RenderConfig,
) -> Result<Vec<CanopyBandTruth>, Error> {
    let cam = config.camera;
    let standoff = config.standoff_ft;
    let (u0, v0) = cam.principal_point();
    let quarter = 0.25 * f64::from(cam.width);
    let mut out = Vec::with_capacity(track.len());
    for f in track {
        let hinv = cam.pixel_to_canopy(f, standoff);
        let (mut sc, mut st, mut sb, mut sy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in 0..BAND_TRUTH_SAMPLES {
            let u = u0 - quarter + 2.0 * quarter * i as f64 / (BAND_TRUTH_SAMPLES - 1) as f64;
            // The row position under column u at the image's centre row.
            let x = hinv
                .as_ref()
                .and_then(|h| camera::apply(h, u, v0))
                .map_or(f.row_ft, |p| p.0);
            let (bottom, top) =
                scene
                    .canopy_envelope_ft(x)
                    .ok_or_else(|| Error::InvalidOption {
                        message: "the canopy truth needs the orchard family's foliage envelope"
                            .into(),
                    })?;
            let g = config.ground_offset_ft(x);
            let (b, t) = (bottom + g, top + g);
            let c = 0.5 * (b + t);
            let row = |y: f64| cam.project(f, standoff, x, y).map(|p| p.1);
            if let (Some(vc), Some(vt), Some(vb)) = (row(c), row(t), row(b)) {
                sc += vc;
                st += vt;
                sb += vb;
                sy += c;
                n += 1.0;
            }
        }
        let n = f64::max(n, 1.0);
        out.push(CanopyBandTruth {
            t_s: f.t,
            row_px: sc / n + 0.5,
            top_row_px: st / n + 0.5,
            bottom_row_px: sb / n + 0.5,
            centre_ft: sy / n,
            camera_tilt_down_deg: -f.pitch_deg,
            camera_height_ft: f.height_ft,
        });
    }
    Ok(out)
}

/// The CSV form of [`canopy_truth`] (`R-canopy.csv`): `t_s,canopy_row_px,
/// camera_tilt_down_deg,top_row_px,bottom_row_px,centre_ft,camera_height_ft`.
/// Its first three columns are the per-frame measurement format that
/// `orchard_gimbal::track::frames` reads, so the file is also a perfect
/// measurement of the band.
pub fn canopy_truth_csv(rows: &[CanopyBandTruth]) -> String {
    let mut s = String::from(
        "t_s,canopy_row_px,camera_tilt_down_deg,top_row_px,bottom_row_px,centre_ft,camera_height_ft\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{:.6},{:.4},{:.5},{:.4},{:.4},{:.5},{:.5}\n",
            r.t_s,
            r.row_px,
            r.camera_tilt_down_deg,
            r.top_row_px,
            r.bottom_row_px,
            r.centre_ft,
            r.camera_height_ft
        ));
    }
    s
}

/// A raster of one run's scene on the canopy plane.
struct Texture {
    x0_ft: f64,
    y_top_ft: f64,
    texel_ft: f64,
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl Texture {
    fn bounds(cam: &CameraModel, standoff: f64, tracks: &[&[FrameTruth]]) -> (f64, f64, f64, f64) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let (w, h) = (f64::from(cam.width), f64::from(cam.height));
        for f in tracks.iter().flat_map(|t| t.iter()) {
            if let Some(hinv) = cam.pixel_to_canopy(f, standoff) {
                for (u, v) in [(-1.0, -1.0), (w, -1.0), (-1.0, h), (w, h)] {
                    if let Some((x, y)) = camera::apply(&hinv, u, v) {
                        x0 = x0.min(x);
                        x1 = x1.max(x);
                        y0 = y0.min(y);
                        y1 = y1.max(y);
                    }
                }
            }
        }
        (x0 - 0.5, x1 + 0.5, y0.max(-6.0) - 0.5, y1.min(20.0) + 0.5)
    }

    fn build(
        bounds: (f64, f64, f64, f64),
        texel_ft: f64,
        f: impl Fn(f64, f64) -> f32 + Sync,
    ) -> Texture {
        let (x0, x1, y0, y1) = bounds;
        let width = ((x1 - x0) / texel_ft).ceil() as usize + 1;
        let height = ((y1 - y0) / texel_ft).ceil() as usize + 1;
        let mut data = vec![0f32; width * height];
        data.par_chunks_mut(width).enumerate().for_each(|(j, row)| {
            let y = y1 - j as f64 * texel_ft;
            for (i, v) in row.iter_mut().enumerate() {
                *v = f(x0 + i as f64 * texel_ft, y);
            }
        });
        let mut t = Texture {
            x0_ft: x0,
            y_top_ft: y1,
            texel_ft,
            width,
            height,
            data,
        };
        t.blur();
        t
    }

    /// The lens and detector blur (and the anti-aliasing of sampling the
    /// texture once per pixel): a [1 2 1]/4 kernel along both axes, three
    /// times (a Gaussian of about 1.2 texels, 0.75 camera pixel).
    fn blur(&mut self) {
        let (w, h) = (self.width, self.height);
        if w < 3 || h < 3 {
            return;
        }
        for _ in 0..3 {
            self.data.par_chunks_mut(w).for_each(|row| {
                let mut prev = row[0];
                for i in 1..w - 1 {
                    let cur = row[i];
                    row[i] = 0.25 * (prev + row[i + 1]) + 0.5 * cur;
                    prev = cur;
                }
            });
            let src = self.data.clone();
            self.data[w..(h - 1) * w]
                .par_chunks_mut(w)
                .enumerate()
                .for_each(|(j, row)| {
                    let j = j + 1;
                    for (i, v) in row.iter_mut().enumerate() {
                        *v = 0.25 * (src[(j - 1) * w + i] + src[(j + 1) * w + i])
                            + 0.5 * src[j * w + i];
                    }
                });
        }
    }

    /// Bilinear sample at a canopy-plane point (clamped at the edges).
    fn sample(&self, x: f64, y: f64) -> f32 {
        let fx = ((x - self.x0_ft) / self.texel_ft).clamp(0.0, (self.width - 1) as f64 - 1e-6);
        let fy = ((self.y_top_ft - y) / self.texel_ft).clamp(0.0, (self.height - 1) as f64 - 1e-6);
        let (i, j) = (fx as usize, fy as usize);
        let (ax, ay) = ((fx - i as f64) as f32, (fy - j as f64) as f32);
        let i1 = (i + 1).min(self.width - 1);
        let j1 = (j + 1).min(self.height - 1);
        let r0 = j * self.width;
        let r1 = j1 * self.width;
        let a = self.data[r0 + i] + (self.data[r0 + i1] - self.data[r0 + i]) * ax;
        let b = self.data[r1 + i] + (self.data[r1 + i1] - self.data[r1 + i]) * ax;
        a + (b - a) * ay
    }
}

/// The camera's fixed-pattern noise, the same in every run (one camera), deg F.
fn fixed_pattern(cam: &CameraModel, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(noise::mix64(seed ^ 0xF1C5));
    let (w, h) = (cam.width as usize, cam.height as usize);
    let cols: Vec<f64> = (0..w)
        .map(|_| COLUMN_PATTERN_F * rng.sample::<f64, _>(StandardNormal))
        .collect();
    let (u0, v0) = cam.principal_point();
    let mut out = Vec::with_capacity(w * h);
    for j in 0..h {
        for (i, c) in cols.iter().enumerate() {
            let r2 = 0.5 * (((i as f64 - u0) / u0).powi(2) + ((j as f64 - v0) / v0).powi(2));
            let pix = FIXED_PATTERN_F * rng.sample::<f64, _>(StandardNormal);
            out.push((pix + c - VIGNETTE_F * r2) as f32);
        }
    }
    out
}

/// Renders one frame's apparent temperature (deg F, row-major) and returns it
/// with its low and high AGC percentiles.
fn render_temperature(
    tex: &Texture,
    cam: &CameraModel,
    standoff: f64,
    frame: &FrameTruth,
    fpn: &[f32],
    noise_seed: u64,
    pct: (f64, f64),
) -> (Vec<f32>, f32, f32) {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut out = vec![0f32; w * h];
    let mut rng = ChaCha8Rng::seed_from_u64(noise_seed);
    if let Some(hinv) = cam.pixel_to_canopy(frame, standoff) {
        for j in 0..h {
            for i in 0..w {
                let mut t = 0.0;
                if let Some((x, y)) = camera::apply(&hinv, i as f64, j as f64) {
                    t = tex.sample(x, y);
                }
                let temporal = NETD_F * rng.sample::<f64, _>(StandardNormal);
                out[j * w + i] = t + fpn[j * w + i] + temporal as f32;
            }
        }
    }
    let mut s: Vec<f32> = out.iter().step_by(7).copied().collect();
    let lo_i = ((s.len() - 1) as f64 * pct.0) as usize;
    let hi_i = ((s.len() - 1) as f64 * pct.1) as usize;
    let lo = *s.select_nth_unstable_by(lo_i, f32::total_cmp).1;
    let hi = *s.select_nth_unstable_by(hi_i, f32::total_cmp).1;
    (out, lo, hi)
}

/// The camera's automatic gain control: per-frame percentiles, smoothed in time.
struct Agc {
    alpha: f64,
    gamma: f64,
    margin: f64,
    lo: Option<f64>,
    hi: f64,
    palette: Palette,
    /// Plateau equalisation: the clip fraction and the smoothed grey map.
    plateau: Option<(f64, Option<Vec<f64>>)>,
}

/// Bins of the plateau-equalisation histogram.
const PLATEAU_BINS: usize = 256;
/// Share of a linear ramp mixed into the equalised map.
const PLATEAU_LINEAR_SHARE: f64 = 0.15;

impl Agc {
    fn new(
        strength: Strength,
        kind: AgcKind,
        palette: Palette,
        rng: &mut ChaCha8Rng,
    ) -> (Agc, (f64, f64)) {
        let (alpha, pct, gamma) = match strength {
            Strength::None => (0.0, (0.01, 0.99), 1.0),
            Strength::Normal => (
                rng.random_range(0.04..0.1),
                (rng.random_range(0.005..0.02), rng.random_range(0.98..0.995)),
                rng.random_range(0.93..1.07),
            ),
            Strength::Strong => (
                rng.random_range(0.2..0.4),
                (rng.random_range(0.03..0.07), rng.random_range(0.93..0.97)),
                rng.random_range(0.8..1.25),
            ),
        };
        let margin = rng.random_range(0.0..0.08);
        // Drawn after the linear kind's numbers, so those never change.
        let plateau = match kind {
            AgcKind::Linear => None,
            AgcKind::Plateau => Some((rng.random_range(0.02..0.05), None)),
        };
        (
            Agc {
                alpha,
                gamma,
                margin,
                lo: None,
                hi: 0.0,
                palette,
                plateau,
            },
            pct,
        )
    }

    /// Maps one frame to grey, updating the gain from its percentiles.
    fn map(&mut self, temps: &[f32], p_lo: f32, p_hi: f32, out: &mut [u8]) {
        let (p_lo, p_hi) = (f64::from(p_lo), f64::from(p_hi).max(f64::from(p_lo) + 0.5));
        let lo = match self.lo {
            None => {
                self.hi = p_hi;
                p_lo
            }
            Some(lo) => {
                self.hi += self.alpha * (p_hi - self.hi);
                lo + self.alpha * (p_lo - lo)
            }
        };
        self.lo = Some(lo);
        let span = (self.hi - lo).max(0.5);
        let lo_m = lo - self.margin * span;
        let span_m = span * (1.0 + 2.0 * self.margin);
        if self.plateau.is_some() {
            self.map_plateau(temps, lo_m, span_m, out);
            return;
        }
        // The response curve through a table (powf per pixel is the slowest step otherwise).
        const STEPS: usize = 4096;
        let lut: Vec<u8> = (0..=STEPS)
            .map(|k| {
                let g = (255.0 * (k as f64 / STEPS as f64).powf(self.gamma)).round() as u8;
                if !self.palette.hot_is_bright() {
                    255 - g
                } else {
                    g
                }
            })
            .collect();
        let scale = STEPS as f32 / span_m as f32;
        let lo_m = lo_m as f32;
        for (o, &t) in out.iter_mut().zip(temps) {
            let k = ((t - lo_m) * scale).clamp(0.0, STEPS as f32) as usize;
            *o = lut[k];
        }
    }
}

impl Agc {
    /// Plateau histogram equalisation over `lo_m .. lo_m + span_m`.
    fn map_plateau(&mut self, temps: &[f32], lo_m: f64, span_m: f64, out: &mut [u8]) {
        let Some((clip, smoothed)) = self.plateau.as_mut() else {
            return;
        };
        let scale = PLATEAU_BINS as f64 / span_m;
        let bin = |t: f32| ((f64::from(t) - lo_m) * scale).clamp(0.0, (PLATEAU_BINS - 1) as f64);
        let mut hist = vec![0.0f64; PLATEAU_BINS];
        for &t in temps.iter().step_by(3) {
            hist[bin(t) as usize] += 1.0;
        }
        let total: f64 = hist.iter().sum();
        let plateau = (total * *clip).max(1.0);
        for h in &mut hist {
            *h = h.min(plateau);
        }
        let clipped: f64 = hist.iter().sum::<f64>().max(1.0);
        let mut cdf = vec![0.0f64; PLATEAU_BINS + 1];
        for i in 0..PLATEAU_BINS {
            cdf[i + 1] = cdf[i]
                + (1.0 - PLATEAU_LINEAR_SHARE) * hist[i] / clipped
                + PLATEAU_LINEAR_SHARE / PLATEAU_BINS as f64;
        }
        let map = match smoothed.take() {
            None => cdf,
            Some(mut prev) => {
                for (p, c) in prev.iter_mut().zip(&cdf) {
                    *p += self.alpha * (c - *p);
                }
                prev
            }
        };
        for (o, &t) in out.iter_mut().zip(temps) {
            let f = bin(t) * (PLATEAU_BINS as f64) / (PLATEAU_BINS - 1) as f64;
            let i = (f as usize).min(PLATEAU_BINS - 1);
            let a = f - i as f64;
            let g = (map[i] + a * (map[i + 1] - map[i])).clamp(0.0, 1.0);
            let v = (255.0 * g).round() as u8;
            *o = if !self.palette.hot_is_bright() {
                255 - v
            } else {
                v
            };
        }
        *smoothed = Some(map);
    }
}

/// The visible-light colour of a canopy-plane point (for the optional RGB video).
fn colour(scene: &Scene, run: Run, x: f64, y: f64) -> [u8; 3] {
    let s = scene.sample(run, x, y);
    let air = scene.conditions(run).air_temp_f;
    let shade = ((s.temperature_f - air) * 0.08).clamp(-0.3, 0.3);
    let n = noise::value(scene.seed ^ 0xC0, x, y, 0.15, 0.15);
    let (r, g, b) = match s.material {
        Material::Leaf => (0.18 + 0.05 * n, 0.42 + 0.12 * n + shade, 0.12),
        Material::Trunk => (0.35, 0.25, 0.16),
        Material::Pole => (0.62, 0.52, 0.38),
        Material::Line => (0.08, 0.08, 0.08),
        Material::Emitter => (0.3, 0.3, 0.32),
        Material::Jet => (0.85, 0.88, 0.92),
        Material::Ground => (0.38 + 0.05 * n, 0.42 + 0.08 * n, 0.2),
        Material::Background => {
            let k = ((y - 9.0) / 2.5).clamp(0.0, 1.0);
            (0.12 + 0.5 * k, 0.3 + 0.4 * k, 0.12 + 0.75 * k)
        }
    };
    // Wet leaves are darker.
    let wet = 1.0 - 0.25 * s.wetness;
    // White tape marks each emitter on the water line, as in the study's RGB footage.
    let geo = &scene.geometry;
    let unit = ((x - geo.first_ft) / geo.spacing_ft).round();
    let marked = unit >= 0.0
        && (unit as usize) < scene.emitters.len()
        && (x - (geo.first_ft + unit * geo.spacing_ft)).abs() < 0.25
        && (y - geo.water_line_ft).abs() < 0.12
        && (scene.emitter_kind == EmitterKind::Hadar7110
            || scene.emitters[unit as usize].status != crate::formats::Status::Ok);
    if marked {
        return [240, 240, 240];
    }
    let q = |v: f64| (255.0 * (v * wet).clamp(0.0, 1.0)).round() as u8;
    [q(r), q(g), q(b)]
}

fn file_name(row: &str, what: &str) -> String {
    format!("{row}-{what}.mp4")
}

/// The telemetry file beside video `file_name(row, what)`.
fn srt_name(row: &str, what: &str) -> String {
    format!("{row}-{what}.SRT")
}

/// The orchard map written beside a rendered flight.
pub const ORCHARD_FILE: &str = "ORCHARD.toml";

/// The `.SRT` of one run's track, starting `clock_s` after the flight's first run.
fn srt_for(
    track: &[FrameTruth],
    row: &crate::telemetry::GeoRow,
    config: &RenderConfig,
    place: &GeoPlacement,
    clock_s: f64,
    seed: u64,
) -> String {
    let lean: Vec<f64> = track
        .iter()
        .map(|f| {
            let r = camera::rotation(f.roll_deg, f.pitch_deg, f.yaw_deg);
            config.standoff_ft * r[0][2] / r[2][2]
        })
        .collect();
    crate::telemetry::srt_text(
        &crate::telemetry::SrtRun {
            frames: track,
            row,
            standoff_ft: config.standoff_ft,
            axis_offset_ft: &lean,
            start_offset_s: clock_s,
            seed,
        },
        place,
        config.srt_noise_m,
        f64::from(video::FPS),
    )
}

/// The seed of row `k` of a flight: row 0 (`A`) keeps the flight's seed, so a
/// one-row flight is exactly the single-row flight of that seed.
pub fn row_seed(seed: u64, k: usize) -> u64 {
    if k == 0 {
        seed
    } else {
        noise::mix64(seed ^ ((k as u64) << 56) ^ 0x20E5)
    }
}

/// The id of row `k` of a flight: `A`, `B`, ...
fn row_id(k: usize) -> String {
    char::from(b'A' + (k % MAX_ROWS) as u8).to_string()
}

/// Renders a flight of `scenario` for `seed` into `out_dir`: `flight.toml`,
/// for every row `R` (`A`, `B`, ...) `R-clear.mp4` (unless disabled),
/// `R-baseline.mp4`, `R-inspection.mp4`, `R-rgb.mp4` (when asked), then
/// `truth.json`, and with a family other than `orchard` also `family.json`
/// (what the family drew for each row: spray effect, wind, plume sizes,
/// faults per nozzle). The same seed and options give the same files.
///
/// `progress.update(done, total)` is called as frames are written.
///
/// # Errors
/// [`Error::InvalidOption`] for a colour palette, a bad length, standoff, speed, row count or
/// family, [`Error::Video`] for encoder failures, [`Error::Io`] for file errors.
pub fn render_flight(
    scenario: &Scenario,
    seed: u64,
    out_dir: &Path,
    config: &RenderConfig,
    progress: &dyn Progress,
) -> Result<RenderSummary, Error> {
    let length_ft = config.length_ft.unwrap_or(scenario.default_length_ft);
    // Before any scene is built (`Scene::new` lists every emitter position
    // first: 1.3 GB at 1e9 ft); 5000 ft is `Scene::new`'s own limit.
    if length_ft > 5000.0 {
        return Err(Error::InvalidOption {
            message: format!(
                "--length-ft {length_ft} is longer than the 5000 ft this renderer supports"
            ),
        });
    }
    if config.palette.is_colour() {
        return Err(Error::InvalidOption {
            message: format!(
                "palette {:?}: the renderer writes grey video (white-hot or black-hot)",
                config.palette
            ),
        });
    }
    if !(config.standoff_ft.is_finite() && (5.0..=100.0).contains(&config.standoff_ft)) {
        return Err(Error::InvalidOption {
            message: format!(
                "standoff {} ft must be between 5 and 100 ft",
                config.standoff_ft
            ),
        });
    }
    if !(config.speed_ft_s.is_finite() && (0.2..=15.0).contains(&config.speed_ft_s)) {
        return Err(Error::InvalidOption {
            message: format!(
                "speed {} ft/s must be between 0.2 and 15 ft/s",
                config.speed_ft_s
            ),
        });
    }
    if !(1..=MAX_ROWS).contains(&config.rows) {
        return Err(Error::InvalidOption {
            message: format!(
                "--rows must be between 1 and {MAX_ROWS}, got {}",
                config.rows
            ),
        });
    }
    for (name, v, positive) in [
        ("ground_slope_pct", config.ground_slope_pct, false),
        ("ground_wave_ft", config.ground_wave_ft, false),
        ("ground_wave_length_ft", config.ground_wave_length_ft, true),
        ("pitch_disturbance_deg", config.pitch_disturbance_deg, false),
        (
            "pitch_disturbance_period_s",
            config.pitch_disturbance_period_s,
            true,
        ),
    ] {
        if !v.is_finite() || (positive && v <= 0.0) {
            return Err(Error::InvalidOption {
                message: format!(
                    "{name} must be a finite number{}, got {v}",
                    if positive { " above 0" } else { "" }
                ),
            });
        }
    }
    if config.ground_slope_pct.abs() > 30.0 || config.ground_wave_ft.abs() > 5.0 {
        return Err(Error::InvalidOption {
            message: "terrain: the grade must be within +-30 % and the wave within +-5 ft".into(),
        });
    }
    if config.pitch_disturbance_deg.abs() > 10.0 {
        return Err(Error::InvalidOption {
            message: format!(
                "pitch_disturbance_deg {} must be within +-10 deg (the band leaves the image beyond)",
                config.pitch_disturbance_deg
            ),
        });
    }
    if !(config.srt_noise_m.is_finite() && (0.0..=50.0).contains(&config.srt_noise_m)) {
        return Err(Error::InvalidOption {
            message: format!(
                "srt_noise_m {} must be between 0 and 50 m",
                config.srt_noise_m
            ),
        });
    }
    if let Some((lat, lon)) = config.geo_origin
        && !(lat.is_finite() && lat.abs() <= 85.0 && lon.is_finite() && lon.abs() <= 180.0)
    {
        return Err(Error::InvalidOption {
            message: format!(
                "geo origin ({lat}, {lon}) must be a latitude within +-85 deg and a longitude within +-180 deg"
            ),
        });
    }
    if config.row_bearing_deg.is_some_and(|b| !b.is_finite()) {
        return Err(Error::InvalidOption {
            message: "the row bearing must be a finite number of degrees".into(),
        });
    }
    let family = crate::family::check_name(&config.family)?;
    if config.canopy_truth && family != crate::family::DEFAULT_FAMILY {
        return Err(Error::InvalidOption {
            message: format!(
                "the canopy truth (R-canopy.csv) needs the orchard family, not {family}"
            ),
        });
    }
    let scenes: Vec<Scene> = (0..config.rows)
        .map(|k| Scene::with_family(scenario, row_seed(seed, k), length_ft, family))
        .collect::<Result<_, _>>()?;
    std::fs::create_dir_all(out_dir)?;
    let cam = config.camera;
    let standoff = config.standoff_ft;

    let mut runs: Vec<Run> = Vec::new();
    if config.clear {
        runs.push(Run::Clear);
    }
    runs.push(Run::Baseline);
    runs.push(Run::Inspection);
    // Serpentine: every second row is flown the other way.
    let directions: Vec<Direction> = (0..config.rows)
        .map(|k| match (k % 2, config.direction) {
            (0, d) => d,
            (_, Direction::Forward) => Direction::Reverse,
            (_, Direction::Reverse) => Direction::Forward,
        })
        .collect();
    let tracks: Vec<Vec<(Run, Vec<FrameTruth>)>> = scenes
        .iter()
        .zip(&directions)
        .map(|(scene, &direction)| {
            let cfg = RenderConfig {
                direction,
                ..config.clone()
            };
            runs.iter()
                .map(|&r| (r, camera_track(scene, r, &cfg)))
                .collect()
        })
        .collect();
    let total: u64 = tracks
        .iter()
        .map(|row| {
            let inspection_len = row
                .iter()
                .find(|(r, _)| *r == Run::Inspection)
                .map_or(0, |(_, t)| t.len()) as u64;
            row.iter().map(|(_, t)| t.len() as u64).sum::<u64>()
                + if config.rgb { inspection_len } else { 0 }
        })
        .sum();
    let fpn = fixed_pattern(&cam, seed);
    let texel = cam.ft_per_px(standoff) / TEXTURE_OVERSAMPLE;
    let mut done = 0u64;
    let mut files = Vec::new();
    progress.update(0, total);
    // Telemetry: where the flight is, when each video starts (one run after
    // another, a minute apart), and the inspection's first frame's time.
    let place = GeoPlacement::from_seed(seed, config.geo_origin, config.row_bearing_deg);
    let spacing_ft = GeoPlacement::row_spacing_ft(standoff);
    let geo_rows: Vec<_> = (0..config.rows)
        .map(|k| place.row_line(k, length_ft, spacing_ft))
        .collect();
    let fps = f64::from(video::FPS);
    let mut clock_s = 0.0;
    let mut flown_at = None;

    for (k, scene) in scenes.iter().enumerate() {
        let row = row_id(k);
        let row_id = row.as_str();
        let rseed = scene.seed;
        for (run, track) in &tracks[k] {
            let name = file_name(row_id, run.as_str());
            let bounds = Texture::bounds(&cam, standoff, &[track]);
            let tex = if config.has_terrain() {
                Texture::build(bounds, texel, |x, y| {
                    scene.temperature_f(*run, x, y - config.ground_offset_ft(x)) as f32
                })
            } else {
                Texture::build(bounds, texel, |x, y| scene.temperature_f(*run, x, y) as f32)
            };
            let mut agc_rng =
                ChaCha8Rng::seed_from_u64(noise::mix64(rseed ^ 0xA6C ^ (*run as u64) << 32));
            let (mut agc, pct) =
                Agc::new(config.agc, config.agc_kind, config.palette, &mut agc_rng);
            let mut writer =
                Mp4Writer::create(&out_dir.join(&name), cam.width, cam.height, FrameKind::Grey)?;
            let mut grey = vec![0u8; (cam.width * cam.height) as usize];
            let render_chunk = |c: usize| -> Vec<(Vec<f32>, f32, f32)> {
                let lo = c * CHUNK_FRAMES;
                let hi = (lo + CHUNK_FRAMES).min(track.len());
                track[lo..hi]
                    .par_iter()
                    .enumerate()
                    .map(|(k, f)| {
                        let index = (lo + k) as u64;
                        let noise_seed =
                            noise::mix64(rseed ^ noise::mix64(index ^ ((*run as u64) << 48)));
                        render_temperature(&tex, &cam, standoff, f, &fpn, noise_seed, pct)
                    })
                    .collect()
            };
            let chunks = track.len().div_ceil(CHUNK_FRAMES);
            let mut current = render_chunk(0);
            for c in 0..chunks {
                // Render the next chunk on the thread pool while this thread encodes.
                let (next, written) = std::thread::scope(|sc| {
                    let handle = (c + 1 < chunks).then(|| sc.spawn(|| render_chunk(c + 1)));
                    let mut written = Ok(());
                    for (temps, lo, hi) in &current {
                        agc.map(temps, *lo, *hi, &mut grey);
                        if let Err(e) = writer.push(&grey) {
                            written = Err(e);
                            break;
                        }
                        done += 1;
                        progress.update(done, total);
                    }
                    (handle.and_then(|h| h.join().ok()), written)
                });
                written?;
                current = next.unwrap_or_default();
            }
            writer.finish()?;
            files.push(name);
            let srt_file = srt_name(row_id, run.as_str());
            let srt = srt_for(
                track,
                &geo_rows[k],
                config,
                &place,
                clock_s,
                rseed ^ *run as u64,
            );
            std::fs::write(out_dir.join(&srt_file), &srt)?;
            files.push(srt_file);
            if *run == Run::Inspection && k == 0 {
                flown_at = Some(place.timestamp(clock_s, false));
            }
            if *run == Run::Inspection && config.rgb {
                // The visible-light video is the same pass: the same telemetry.
                let rgb_srt = srt_name(row_id, "rgb");
                std::fs::write(out_dir.join(&rgb_srt), srt)?;
                files.push(rgb_srt);
            }
            clock_s += track.len() as f64 / fps + 60.0;
        }

        if config.rgb
            && let Some((_, track)) = tracks[k].iter().find(|(r, _)| *r == Run::Inspection)
        {
            let name = file_name(row_id, "rgb");
            let bounds = Texture::bounds(&cam, standoff, &[track]);
            // The RGB texture is three planes packed as one f32 each (0..255).
            let planes: Vec<Texture> = (0..3)
                .map(|ch| {
                    Texture::build(bounds, texel, |x, y| {
                        let y = if config.has_terrain() {
                            y - config.ground_offset_ft(x)
                        } else {
                            y
                        };
                        f32::from(colour(scene, Run::Inspection, x, y)[ch])
                    })
                })
                .collect();
            let mut writer =
                Mp4Writer::create(&out_dir.join(&name), cam.width, cam.height, FrameKind::Rgb)?;
            let (w, h) = (cam.width as usize, cam.height as usize);
            for chunk in track.chunks(CHUNK_FRAMES) {
                let rendered: Vec<Vec<u8>> = chunk
                    .par_iter()
                    .map(|f| {
                        let mut px = vec![0u8; 3 * w * h];
                        if let Some(hinv) = cam.pixel_to_canopy(f, standoff) {
                            for j in 0..h {
                                for i in 0..w {
                                    if let Some((x, y)) = camera::apply(&hinv, i as f64, j as f64) {
                                        for (ch, p) in planes.iter().enumerate() {
                                            px[3 * (j * w + i) + ch] =
                                                p.sample(x, y).round().clamp(0.0, 255.0) as u8;
                                        }
                                    }
                                }
                            }
                        }
                        px
                    })
                    .collect();
                for px in &rendered {
                    writer.push(px)?;
                    done += 1;
                    progress.update(done, total);
                }
            }
            writer.finish()?;
            files.push(name);
        }

        if config.canopy_truth
            && let Some((_, track)) = tracks[k].iter().find(|(r, _)| *r == Run::Inspection)
        {
            let name = format!("{row_id}-canopy.csv");
            let rows = canopy_truth(scene, track, config)?;
            std::fs::write(out_dir.join(&name), canopy_truth_csv(&rows))?;
            files.push(name);
        }
    }

    // Manifest and truth.
    let track_of = |k: usize, r: Run| {
        tracks[k]
            .iter()
            .find(|(x, _)| *x == r)
            .map(|(_, t)| t.clone())
    };
    let cond = scenes[0].conditions(Run::Inspection);
    let mut row_specs = Vec::new();
    let mut truth_rows = Vec::new();
    for (k, scene) in scenes.iter().enumerate() {
        let row = row_id(k);
        let row_id = row.as_str();
        let inspection = track_of(k, Run::Inspection).unwrap_or_default();
        let baseline = track_of(k, Run::Baseline).unwrap_or_default();
        let start_ft = inspection.first().map_or(0.0, |f| f.row_ft);
        let g = &scene.geometry;
        row_specs.push(RowSpec {
            id: row_id.to_string(),
            emitter: scene.emitter_kind,
            baseline: file_name(row_id, "baseline").into(),
            inspection: file_name(row_id, "inspection").into(),
            clear: config.clear.then(|| file_name(row_id, "clear").into()),
            rgb: config.rgb.then(|| file_name(row_id, "rgb").into()),
            standoff_ft: standoff,
            start_ft,
            direction: directions[k],
            emitters: Emitters::Layout(Layout {
                first_ft: g.first_ft,
                spacing_ft: g.spacing_ft,
                count: scene.emitters.len(),
                prefix: row_id.to_string(),
            }),
            geo: Default::default(),
        });
        let run_truth = |r: Run, frames: Vec<FrameTruth>| RunTruth {
            video: Some(file_name(row_id, r.as_str())),
            frames,
        };
        truth_rows.push(TruthRow {
            id: row_id.to_string(),
            emitter: scene.emitter_kind,
            standoff_ft: standoff,
            emitters: scene
                .emitters
                .iter()
                .map(|e| {
                    let ((lat, lon), _) = geo_rows[k].point(e.position_ft, 0.0);
                    TruthEmitter {
                        id: format!("{row_id}{}", e.id.trim_start_matches('A')),
                        position_ft: e.position_ft,
                        status: e.status,
                        zone: e.zone,
                        score: None,
                        flow_fraction: Some(e.flow_fraction),
                        lat_deg: Some(lat),
                        lon_deg: Some(lon),
                    }
                })
                .collect(),
            runs: Runs {
                clear: track_of(k, Run::Clear).map(|t| run_truth(Run::Clear, t)),
                baseline: run_truth(Run::Baseline, baseline),
                inspection: run_truth(Run::Inspection, inspection),
            },
        });
    }
    let manifest = Manifest {
        camera: Camera {
            model: Some(format!("flir-vue-pro-r-{}", cam.width)),
            hfov_deg: cam.hfov_deg,
            palette: config.palette,
        },
        weather: Some(Weather {
            air_temp_f: (cond.air_temp_f * 10.0).round() / 10.0,
            water_temp_f: (cond.water_temp_f * 10.0).round() / 10.0,
        }),
        rows: row_specs,
        orchard: None,
    };
    let truth = Truth {
        tool: format!("orchard {}", env!("CARGO_PKG_VERSION")),
        scenario: scenes[0].scenario.clone(),
        family: (family != crate::family::DEFAULT_FAMILY).then(|| family.to_string()),
        seed,
        spray_polarity: scenes[0].spray_polarity(),
        frames: truth_rows[0].runs.inspection.frames.clone(),
        rows: truth_rows,
        geo: Some(TruthGeo {
            orchard: ORCHARD_FILE.into(),
            origin_lat_deg: place.origin_lat_deg,
            origin_lon_deg: place.origin_lon_deg,
            row_bearing_deg: place.row_bearing_deg,
            row_spacing_ft: spacing_ft,
            srt_noise_m: config.srt_noise_m,
            flown_at: flown_at.unwrap_or_default(),
        }),
    };
    let orchard = crate::telemetry::orchard_toml(
        &place,
        length_ft,
        config.rows,
        spacing_ft,
        scenes[0].emitter_kind,
        scenes[0].geometry.spacing_ft,
    )
    .map_err(|e| Error::Serialize {
        message: e.to_string(),
    })?;
    std::fs::write(out_dir.join(ORCHARD_FILE), orchard)?;
    files.push(ORCHARD_FILE.to_string());
    let manifest_text = manifest.to_toml_string()?;
    std::fs::write(out_dir.join("flight.toml"), manifest_text)?;
    let truth_text = serde_json::to_string_pretty(&truth).map_err(|e| Error::Serialize {
        message: e.to_string(),
    })?;
    std::fs::write(out_dir.join("truth.json"), truth_text)?;
    files.push("flight.toml".to_string());
    files.push("truth.json".to_string());
    if family != crate::family::DEFAULT_FAMILY {
        let rows: Vec<serde_json::Value> = scenes
            .iter()
            .enumerate()
            .filter_map(|(k, sc)| {
                let r = sc.family_report()?;
                let mut v = serde_json::to_value(r).ok()?;
                if let Some(o) = v.as_object_mut() {
                    o.insert("row".into(), row_id(k).into());
                    o.insert("row_seed".into(), sc.seed.into());
                }
                Some(v)
            })
            .collect();
        let doc = serde_json::json!({
            "family": family,
            "scenario": scenario.name,
            "seed": seed,
            "pixel_noise_f": crate::family::pixel_noise_f(),
            "rows": rows,
        });
        let text = serde_json::to_string_pretty(&doc).map_err(|e| Error::Serialize {
            message: e.to_string(),
        })?;
        std::fs::write(out_dir.join("family.json"), text)?;
        files.push("family.json".to_string());
    }
    Ok(RenderSummary {
        manifest,
        truth,
        frames_written: done,
        files,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::Status;

    fn quiet(_: u64, _: u64) {}

    fn short_config() -> RenderConfig {
        RenderConfig {
            length_ft: Some(9.0),
            ..RenderConfig::default()
        }
    }

    #[test]
    fn tracks_start_where_the_manifest_says_and_stay_within_limits() -> Result<(), Error> {
        let s = Scenario::by_name("hadar-hot")?;
        let scene = Scene::new(&s, 5, 30.0)?;
        let cfg = RenderConfig::default();
        let insp = camera_track(&scene, Run::Inspection, &cfg);
        assert!(insp[0].row_ft.abs() < 1e-9, "{}", insp[0].row_ft);
        let last = insp.last().map_or(0.0, |f| f.row_ft);
        assert!((30.0..30.2).contains(&last), "{last}");
        // 30 ft at about 1.5 ft/s and 30 frames/s.
        assert!((500..700).contains(&insp.len()), "{}", insp.len());
        for run in [Run::Clear, Run::Baseline] {
            let t = camera_track(&scene, run, &cfg);
            assert!(
                t[0].row_ft.abs() <= START_SPREAD_FT,
                "{run:?} starts at {}",
                t[0].row_ft
            );
        }
        for f in &insp {
            for a in [f.roll_deg, f.pitch_deg, f.yaw_deg] {
                assert!(a.abs() <= 1.0, "gimbal drift {a} deg");
            }
            assert!((f.height_ft - NOMINAL_HEIGHT_FT).abs() < 1.0);
        }
        let speeds: Vec<f64> = insp
            .windows(2)
            .map(|w| (w[1].row_ft - w[0].row_ft) * 30.0)
            .collect();
        let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
        assert!((mean - 1.5).abs() < 0.15, "mean speed {mean}");
        let rev = camera_track(
            &scene,
            Run::Inspection,
            &RenderConfig {
                direction: Direction::Reverse,
                ..cfg
            },
        );
        assert!((rev[0].row_ft - 30.0).abs() < 1e-9);
        assert!(rev.last().map_or(1.0, |f| f.row_ft) <= 0.0);
        Ok(())
    }

    /// Decodes a video into frames of grey bytes.
    fn decode(path: &Path) -> Result<(video::VideoInfo, Vec<Vec<u8>>), Error> {
        let luma = video::Luma::FullRange;
        let mut reader = video::FrameReader::open_with(path, &video::ReaderConfig { luma })?;
        let mut frames = Vec::new();
        while let Some(f) = reader.next_frame()? {
            frames.push(f.data);
        }
        Ok((reader.info(), frames))
    }

    #[test]
    fn flight_decodes_back_with_truth_and_manifest() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let s = Scenario::by_name("hadar-hot")?;
        let sum = render_flight(&s, 3, dir.path(), &short_config(), &quiet)?;
        let m = Manifest::load(&dir.path().join("flight.toml"))?;
        assert_eq!(m, sum.manifest);
        let t = Truth::load(&dir.path().join("truth.json"))?;
        // serde_json's default float parser may differ from the written value in
        // the last bit, so the track is compared to 1e-9.
        assert_eq!(t.rows[0].emitters, sum.truth.rows[0].emitters);
        assert_eq!(
            (t.seed, &t.scenario, t.spray_polarity),
            (3, &sum.truth.scenario, sum.truth.spray_polarity)
        );
        let (got, want) = (&t.rows[0].runs, &sum.truth.rows[0].runs);
        for (g, w) in [
            (&got.baseline, &want.baseline),
            (&got.inspection, &want.inspection),
        ] {
            assert_eq!(g.frames.len(), w.frames.len());
            for (p, q) in g.frames.iter().zip(&w.frames) {
                for (u, v) in [
                    (p.t, q.t),
                    (p.row_ft, q.row_ft),
                    (p.height_ft, q.height_ft),
                    (p.roll_deg, q.roll_deg),
                    (p.pitch_deg, q.pitch_deg),
                    (p.yaw_deg, q.yaw_deg),
                ] {
                    assert!((u - v).abs() < 1e-9, "{u} vs {v}");
                }
            }
        }
        let row = &t.rows[0];
        assert_eq!(row.emitters.len(), 1);
        assert_eq!(row.emitters[0].status, Status::Ok);
        assert_eq!(m.rows[0].start_ft, row.runs.inspection.frames[0].row_ft);
        assert_eq!(t.frames, row.runs.inspection.frames);
        let mut total = 0;
        for (run, rt) in [
            ("clear", row.runs.clear.as_ref()),
            ("baseline", Some(&row.runs.baseline)),
            ("inspection", Some(&row.runs.inspection)),
        ] {
            let rt = rt.ok_or("missing run")?;
            let name = rt.video.clone().ok_or("no video name")?;
            assert_eq!(name, format!("A-{run}.mp4"));
            let (info, _) = decode(&dir.path().join(&name))?;
            assert_eq!((info.width, info.height), (336, 256), "{run}");
            assert!((info.fps - 30.0).abs() < 1e-6, "{run}: {} fps", info.fps);
            assert_eq!(info.frames, rt.frames.len() as u64, "{run}");
            total += info.frames;
        }
        assert_eq!(total, sum.frames_written);
        Ok(())
    }

    #[test]
    fn same_seed_same_files_other_seed_other_files() -> Result<(), Box<dyn std::error::Error>> {
        let (a, b, c) = (
            tempfile::tempdir()?,
            tempfile::tempdir()?,
            tempfile::tempdir()?,
        );
        let s = Scenario::by_name("spinner-cold")?;
        let cfg = RenderConfig {
            length_ft: Some(6.0),
            clear: false,
            ..RenderConfig::default()
        };
        render_flight(&s, 11, a.path(), &cfg, &quiet)?;
        render_flight(&s, 11, b.path(), &cfg, &quiet)?;
        render_flight(&s, 12, c.path(), &cfg, &quiet)?;
        for f in ["flight.toml", "truth.json"] {
            let (x, y, z) = (
                std::fs::read(a.path().join(f))?,
                std::fs::read(b.path().join(f))?,
                std::fs::read(c.path().join(f))?,
            );
            assert!(x == y, "{f} differs between two renders of one seed");
            if f != "flight.toml" {
                assert!(x != z, "{f} does not depend on the seed");
            }
        }
        for f in ["A-baseline.mp4", "A-inspection.mp4"] {
            let (_, x) = decode(&a.path().join(f))?;
            let (_, y) = decode(&b.path().join(f))?;
            let (_, z) = decode(&c.path().join(f))?;
            // The frames handed to the encoder are identical, but within one
            // process (with other renders running in parallel) libx264 does not
            // always repeat its bitstream bit for bit; separate `orchard` runs
            // do (tests/dataset.rs). So the decoded frames are compared to
            // within coding noise here.
            assert_eq!(x.len(), y.len(), "{f}: frame counts");
            let (mut sum, mut n) = (0.0, 0.0);
            for (p, q) in x.iter().zip(&y) {
                for (a, b) in p.iter().zip(q) {
                    sum += (f64::from(*a) - f64::from(*b)).abs();
                    n += 1.0;
                }
            }
            let mad = sum / n;
            assert!(
                mad < 2.5,
                "{f}: mean difference {mad} grey levels between two renders of one seed"
            );
            assert!(x != z, "{f} does not depend on the seed");
        }
        Ok(())
    }

    /// Normalised cross-correlation of `a` shifted by (dx, dy) against `b`.
    fn ncc(a: &[u8], b: &[f64], w: usize, h: usize, dx: i64, dy: i64) -> f64 {
        let m = 12i64;
        let (mut sa, mut sb, mut saa, mut sbb, mut sab, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for v in m..h as i64 - m {
            for u in m..w as i64 - m {
                let x = f64::from(a[((v + dy) * w as i64 + u + dx) as usize]);
                let y = b[(v * w as i64 + u) as usize];
                sa += x;
                sb += y;
                saa += x * x;
                sbb += y * y;
                sab += x * y;
                n += 1.0;
            }
        }
        let cov = sab / n - sa / n * sb / n;
        cov / ((saa / n - (sa / n).powi(2)).sqrt() * (sbb / n - (sb / n).powi(2)).sqrt())
    }

    #[test]
    fn canopy_points_land_where_truth_says() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let s = Scenario::by_name("hadar-hot")?;
        let cfg = RenderConfig {
            length_ft: Some(12.0),
            clear: false,
            jitter: Strength::Strong,
            ..RenderConfig::default()
        };
        let sum = render_flight(&s, 7, dir.path(), &cfg, &quiet)?;
        let scene = Scene::new(&s, 7, 12.0)?;
        let track = &sum.truth.rows[0].runs.inspection.frames;
        let (_, frames) = decode(&dir.path().join("A-inspection.mp4"))?;
        let cam = cfg.camera;
        let (w, h) = (cam.width as usize, cam.height as usize);
        for k in [0, track.len() / 2, track.len() - 1] {
            let hinv = cam.pixel_to_canopy(&track[k], 20.0).ok_or("singular")?;
            let mut pred = vec![0.0; w * h];
            for v in 0..h {
                for u in 0..w {
                    let (x, y) = camera::apply(&hinv, u as f64, v as f64).ok_or("infinite")?;
                    pred[v * w + u] = scene.temperature_f(Run::Inspection, x, y);
                }
            }
            let mut best = (f64::MIN, 0, 0);
            for dy in -2..=2 {
                for dx in -2..=2 {
                    let c = ncc(&frames[k], &pred, w, h, dx, dy);
                    if c > best.0 {
                        best = (c, dx, dy);
                    }
                }
            }
            assert_eq!((best.1, best.2), (0, 0), "frame {k}: best shift {best:?}");
            assert!(best.0 > 0.8, "frame {k}: correlation {}", best.0);
        }
        Ok(())
    }

    #[test]
    fn black_hot_inverts_and_rgb_is_written() -> Result<(), Box<dyn std::error::Error>> {
        let (a, b) = (tempfile::tempdir()?, tempfile::tempdir()?);
        let s = Scenario::by_name("hadar-hot")?;
        let cfg = RenderConfig {
            length_ft: Some(6.0),
            clear: false,
            ..RenderConfig::default()
        };
        render_flight(&s, 2, a.path(), &cfg, &quiet)?;
        let sum = render_flight(
            &s,
            2,
            b.path(),
            &RenderConfig {
                palette: Palette::BlackHot,
                rgb: true,
                ..cfg
            },
            &quiet,
        )?;
        let (_, white) = decode(&a.path().join("A-baseline.mp4"))?;
        let (_, black) = decode(&b.path().join("A-baseline.mp4"))?;
        let (x, y) = (&white[10], &black[10]);
        let mean_sum = x
            .iter()
            .zip(y.iter())
            .map(|(p, q)| f64::from(*p) + f64::from(*q))
            .sum::<f64>()
            / x.len() as f64;
        assert!((mean_sum - 255.0).abs() < 6.0, "white + black = {mean_sum}");
        let (info, _) = decode(&b.path().join("A-rgb.mp4"))?;
        assert_eq!(info.frames, sum.truth.frames.len() as u64);
        assert_eq!(
            sum.manifest.rows[0].rgb.as_deref(),
            Some(Path::new("A-rgb.mp4"))
        );
        Ok(())
    }

    #[test]
    fn bad_options_are_rejected() -> Result<(), Error> {
        let s = Scenario::by_name("clean")?;
        let dir = std::env::temp_dir().join("orchard-datasets-never-written");
        for cfg in [
            RenderConfig {
                length_ft: Some(-1.0),
                ..RenderConfig::default()
            },
            RenderConfig {
                standoff_ft: 0.0,
                ..RenderConfig::default()
            },
            RenderConfig {
                speed_ft_s: f64::NAN,
                ..RenderConfig::default()
            },
        ] {
            let e = render_flight(&s, 1, &dir, &cfg, &quiet).expect_err("bad option");
            assert!(matches!(e, Error::InvalidOption { .. }), "{e}");
        }
        assert!(!dir.exists());
        Ok(())
    }
}
