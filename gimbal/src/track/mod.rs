//! Tree tracking (the study's future work, section 5.4): keep the canopy band
//! centred in the thermal image while the drone drifts.
//!
//! A synthetic target stands in for the `pipeline` frames: the canopy band
//! centre is at elevation `atan((h_drone - h_canopy) / standoff)` below the
//! horizon; the drone's altitude drifts (barometric hold drift as a random
//! walk of vertical speed, plus a slow wave). At the camera's 30 Hz frame
//! rate the image gives the band's offset from the image centre in pixels,
//! with pixel noise, delivered after the processing latency.
//!
//! The outer loop turns each measurement into a target elevation (camera
//! pitch at exposure plus the measured offset) and runs a recursive
//! least-squares estimator with forgetting on `target(t) = a + b t`
//! (re-centred on each sample's time): `b` is the online estimate of the
//! drift rate. The adaptive loop is the integrating visual servo plus `b`
//! fed forward (integrated into the pitch command and as a rate command),
//! which removes the servo's ramp lag (latency plus integrator lag). The
//! baseline is the same servo without the estimate.
//!
//! [`track_frames`] replaces the synthetic target by per-frame canopy
//! measurements of a row video ([`frames`]).

pub mod frames;

use std::collections::VecDeque;

use nalgebra::{Matrix2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

use crate::Error;
use crate::config::GimbalConfig;
use crate::disturbance::Disturbances;
use crate::sim::{Command, Hook, Observation, RunOptions, run};

use frames::CanopyMeasurements;

/// Tracking scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackConfig {
    /// Length, s. Default 60.
    pub duration_s: f64,
    /// Camera-to-canopy standoff, m. Default 6.1 (20 ft, the study's standoff).
    pub standoff_m: f64,
    /// Initial height of the camera above the canopy band centre, m. Default 1.0.
    pub height_above_canopy_m: f64,
    /// Mean vertical drift speed of the drone, m/s. Default 0.03.
    pub drift_mps: f64,
    /// Random walk of the drift speed, m/s/sqrt(s). Default 0.01.
    pub drift_walk_mps_rt_s: f64,
    /// Amplitude of the slow altitude wave, m. Default 0.3.
    pub wave_m: f64,
    /// Period of the slow altitude wave, s. Default 12.
    pub wave_period_s: f64,
    /// Frame rate, Hz. Default 30 (FLIR Vue Pro R, NTSC).
    pub frame_rate_hz: f64,
    /// Image processing latency, s. Default 0.066 (two frames).
    pub latency_s: f64,
    /// Vertical field of view, deg. Default 35 (6.8 mm lens).
    pub vfov_deg: f64,
    /// Image height, px. Default 256.
    pub height_px: f64,
    /// Noise of the band-centre measurement, px RMS. Default 0.7.
    pub pixel_noise_px: f64,
    /// RLS forgetting factor per frame. Default 0.97 (a memory of about a second).
    pub forgetting: f64,
    /// Gain of the baseline integrating servo, per frame. Default 0.3.
    pub servo_gain: f64,
    /// Seed. Default 11.
    pub seed: u64,
    /// Replayed frames whose measure reports a lower confidence are treated
    /// as "band not found". Default 0.25.
    pub min_confidence: f64,
}

impl Default for TrackConfig {
    fn default() -> Self {
        Self {
            duration_s: 60.0,
            standoff_m: 6.1,
            height_above_canopy_m: 1.0,
            drift_mps: 0.03,
            drift_walk_mps_rt_s: 0.01,
            wave_m: 0.3,
            wave_period_s: 12.0,
            frame_rate_hz: 30.0,
            latency_s: 0.066,
            vfov_deg: 35.0,
            height_px: 256.0,
            pixel_noise_px: 0.7,
            forgetting: 0.97,
            servo_gain: 0.3,
            seed: 11,
            min_confidence: 0.25,
        }
    }
}

impl TrackConfig {
    /// Checks the values.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the bad field.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field: &str, reason: &str| {
            Err(Error::InvalidConfig {
                field: format!("track.{field}"),
                reason: reason.to_string(),
            })
        };
        for (name, v) in [
            ("duration_s", self.duration_s),
            ("standoff_m", self.standoff_m),
            ("frame_rate_hz", self.frame_rate_hz),
            ("vfov_deg", self.vfov_deg),
            ("height_px", self.height_px),
            ("wave_period_s", self.wave_period_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, "must be positive");
            }
        }
        for (name, v) in [
            ("latency_s", self.latency_s),
            ("pixel_noise_px", self.pixel_noise_px),
            ("drift_walk_mps_rt_s", self.drift_walk_mps_rt_s),
            ("wave_m", self.wave_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, "must not be negative");
            }
        }
        if !self.drift_mps.is_finite() || self.drift_mps.abs() > 2.0 {
            return bad("drift_mps", "must be within +-2 m/s");
        }
        if !(self.forgetting > 0.5 && self.forgetting <= 1.0) {
            return bad("forgetting", "must be within (0.5, 1]");
        }
        if !(0.0..=1.0).contains(&self.min_confidence) {
            return bad("min_confidence", "must be within 0..1");
        }
        if !(self.servo_gain > 0.0 && self.servo_gain < 2.0) {
            return bad("servo_gain", "must be within (0, 2)");
        }
        if self.duration_s > 3600.0 {
            return bad("duration_s", "must be at most 3600 s");
        }
        Ok(())
    }
}

/// Outer-loop strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// No tracking: the gimbal holds its initial pitch.
    Hold,
    /// RLS drift estimation with prediction and rate feed-forward.
    Adaptive,
    /// Integrating visual servo.
    Servo,
}

/// The drone's altitude drift (synthetic, seeded).
#[derive(Debug, Clone)]
struct Drone {
    h: f64,
    v_walk: f64,
    rng: ChaCha8Rng,
}

struct TrackHook<'a> {
    tc: &'a TrackConfig,
    strategy: Strategy,
    dt: f64,
    drone: Drone,
    next_frame: f64,
    pending: VecDeque<(f64, f64, f64)>,
    rng: ChaCha8Rng,
    // RLS on target(t) = a + b t.
    theta: Vector2<f64>,
    p: Matrix2<f64>,
    t_model: f64,
    cmd_pitch: f64,
    rate_ff: f64,
    cam_pitch: f64,
    target: f64,
    sum_sq_px: f64,
    n: f64,
    peak_px: f64,
    /// Against the ground truth of replayed frames: sum of squares, peak, px.
    sum_sq_true_px: f64,
    peak_true_px: f64,
    /// Samples `(t, target deg, camera pitch deg, offset px, drift estimate
    /// deg/s, true offset px)` at 100 Hz (the last NaN without a truth).
    series: Vec<[f64; 6]>,
    tick: u64,
    warmup_s: f64,
    /// Replayed frames: `(exposure time, elevation)` of the frames where the
    /// band was found, the focal length in px, and the next frame to expose.
    replay: Option<Replay>,
}

struct Replay {
    frames: Vec<(f64, f64)>,
    focal_px: f64,
    next: usize,
    /// The band's true elevation `(t, rad)` (a renderer's ground truth), for scoring.
    truth: Option<Vec<(f64, f64)>>,
}

/// Linear interpolation in a time series of `(t, value)`, held at the ends.
fn interpolate(f: &[(f64, f64)], t: f64) -> f64 {
    let k = f.partition_point(|s| s.0 <= t);
    match (k.checked_sub(1).and_then(|i| f.get(i)), f.get(k)) {
        (Some(a), Some(b)) => a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0),
        (Some(a), None) => a.1,
        (None, Some(b)) => b.1,
        (None, None) => 0.0,
    }
}

impl Replay {
    /// The band's elevation at `t`, interpolated between frames.
    fn elevation(&self, t: f64) -> f64 {
        interpolate(&self.frames, t)
    }
}

impl TrackHook<'_> {
    fn deg_per_px(&self) -> f64 {
        match &self.replay {
            // Small angles about the boresight: px = f tan(e) ~ f e.
            Some(r) => (1.0 / r.focal_px).to_degrees(),
            None => self.tc.vfov_deg / self.tc.height_px,
        }
    }

    /// The band's offset from the image centre for a pointing error `e` rad, px.
    fn offset_px(&self, e: f64) -> f64 {
        match &self.replay {
            Some(r) => r.focal_px * e.tan(),
            None => e / self.deg_per_px().to_radians(),
        }
    }

    fn advance_drone(&mut self, t: f64) {
        if let Some(r) = &self.replay {
            self.target = r.elevation(t);
            return;
        }
        let tc = self.tc;
        let n: f64 = StandardNormal.sample(&mut self.drone.rng);
        self.drone.v_walk += tc.drift_walk_mps_rt_s * self.dt.sqrt() * n;
        let wave_v = tc.wave_m * 2.0 * std::f64::consts::PI / tc.wave_period_s
            * (2.0 * std::f64::consts::PI * t / tc.wave_period_s).cos();
        self.drone.h += (tc.drift_mps + self.drone.v_walk + wave_v) * self.dt;
        // Camera pitch down (+) needed to centre the band.
        self.target = (self.drone.h / tc.standoff_m).atan();
    }
}

impl Hook for TrackHook<'_> {
    fn command(&mut self, t: f64, cmd: &mut Command) {
        if t == 0.0 && self.tick == 0 {
            self.target = match &self.replay {
                Some(r) => r.elevation(0.0),
                None => (self.drone.h / self.tc.standoff_m).atan(),
            };
            self.cmd_pitch = self.target;
            self.theta = Vector2::new(self.target, 0.0);
        }
        if self.strategy == Strategy::Adaptive && t > 0.0 {
            // Feed the estimated drift rate forward (integrated into the
            // command and as a rate command); the image error corrects the rest.
            self.cmd_pitch += self.theta[1] * self.dt;
            self.rate_ff = self.theta[1];
        }
        cmd.angles.y = self.cmd_pitch;
        cmd.rate_ff.y = self.rate_ff;
    }

    fn observe(&mut self, o: &Observation) -> bool {
        let t = o.t;
        self.advance_drone(t);
        self.cam_pitch = o.command.angles.y - o.error.y;
        let dpp = self.deg_per_px().to_radians();
        // Expose a frame: a replayed one at its own time, or a synthetic one.
        if let Some(r) = &mut self.replay {
            while let Some(&(t_f, _)) = r.frames.get(r.next) {
                if t_f > t {
                    break;
                }
                let e = r.frames[r.next].1;
                let px = r.focal_px * (e - self.cam_pitch).tan();
                self.pending.push_back((t + self.tc.latency_s, t, px));
                r.next += 1;
            }
        } else if t >= self.next_frame {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            let px = (self.target - self.cam_pitch) / dpp + self.tc.pixel_noise_px * n;
            self.pending.push_back((t + self.tc.latency_s, t, px));
            self.next_frame += 1.0 / self.tc.frame_rate_hz;
        }
        // Deliver processed frames.
        while let Some(&(ready, t_exp, px)) = self.pending.front() {
            if ready > t {
                break;
            }
            self.pending.pop_front();
            // Camera pitch at exposure: the gimbal's own attitude history is
            // known; the command at exposure minus the loop error is used.
            let cam_at_exp = self.series_cam_at(t_exp);
            let z = cam_at_exp + px * dpp;
            match self.strategy {
                Strategy::Adaptive => {
                    // Re-centre the model on the new sample's time (keeps the
                    // RLS well conditioned): a <- a + b dt, P <- F P F^T.
                    let dt = t_exp - self.t_model;
                    let f = Matrix2::new(1.0, dt, 0.0, 1.0);
                    self.theta = f * self.theta;
                    self.p = f * self.p * f.transpose();
                    self.t_model = t_exp;
                    let phi = Vector2::new(1.0, 0.0);
                    let lam = self.tc.forgetting;
                    let pphi = self.p * phi;
                    let k = pphi / (lam + phi.dot(&pphi));
                    self.theta += k * (z - phi.dot(&self.theta));
                    self.p = (self.p - k * pphi.transpose()) / lam;
                    self.cmd_pitch += self.tc.servo_gain * px * dpp;
                }
                Strategy::Servo => {
                    self.cmd_pitch += self.tc.servo_gain * px * dpp;
                }
                Strategy::Hold => {}
            }
        }
        let true_px = match &self.replay {
            Some(Replay {
                truth: Some(tr),
                focal_px,
                ..
            }) => focal_px * (interpolate(tr, t) - self.cam_pitch).tan(),
            _ => f64::NAN,
        };
        if t >= self.warmup_s {
            let e_px = self.offset_px(self.target - self.cam_pitch);
            self.sum_sq_px += e_px * e_px;
            self.n += 1.0;
            self.peak_px = self.peak_px.max(e_px.abs());
            if true_px.is_finite() {
                self.sum_sq_true_px += true_px * true_px;
                self.peak_true_px = self.peak_true_px.max(true_px.abs());
            }
        }
        if self
            .tick
            .is_multiple_of((0.01 / self.dt).round().max(1.0) as u64)
        {
            self.series.push([
                t,
                self.target.to_degrees(),
                self.cam_pitch.to_degrees(),
                self.offset_px(self.target - self.cam_pitch),
                self.theta[1].to_degrees(),
                true_px,
            ]);
        }
        self.tick += 1;
        true
    }
}

impl TrackHook<'_> {
    /// Camera pitch at time `t` from the recorded series (nearest sample).
    fn series_cam_at(&self, t: f64) -> f64 {
        match self
            .series
            .iter()
            .rev()
            .find(|s| s[0] <= t)
            .or_else(|| self.series.first())
        {
            Some(s) => s[2].to_radians(),
            None => self.cam_pitch,
        }
    }
}

/// Result of one tracking run.
#[derive(Debug, Clone, Serialize)]
pub struct TrackRun {
    /// Strategy.
    pub strategy: Strategy,
    /// RMS offset of the canopy band from the image centre (true), px.
    pub rms_offset_px: f64,
    /// Peak offset, px.
    pub peak_offset_px: f64,
    /// Replayed frames with a ground truth: RMS offset of where the band truly
    /// is from the image centre, px (the figure that counts: the loop only sees
    /// the measure, which has its own errors).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_true_offset_px: Option<f64>,
    /// Peak of that offset, px.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_true_offset_px: Option<f64>,
    /// Final drift estimate, deg/s (adaptive only).
    pub drift_estimate_deg_s: f64,
    /// True mean drift of the target elevation over the last 5 s, deg/s.
    pub drift_true_deg_s: f64,
    /// Whether the gimbal loop diverged.
    pub diverged: Option<String>,
    /// `(t, target deg, camera pitch deg, offset px, drift estimate deg/s,
    /// true offset px or NaN)` at 100 Hz.
    #[serde(skip)]
    pub series: Vec<[f64; 6]>,
}

/// Both strategies on the same drone drift, sensor noise and gusts.
#[derive(Debug, Clone, Serialize)]
pub struct TrackReport {
    /// Adaptive (RLS) outer loop.
    pub adaptive: TrackRun,
    /// Integrating servo baseline.
    pub servo: TrackRun,
    /// Pixel pitch, deg/px.
    pub deg_per_px: f64,
    /// Improvement of the RMS offset, %.
    pub improvement_pct: f64,
}

/// Runs tree tracking with both outer loops under the flight profile.
///
/// # Errors
/// [`Error::InvalidConfig`] for a bad gimbal or tracking config.
pub fn track(cfg: &GimbalConfig, tc: &TrackConfig) -> Result<TrackReport, Error> {
    cfg.validate()?;
    tc.validate()?;
    let one = |strategy: Strategy| run_one(cfg, tc, strategy, None);
    let adaptive = one(Strategy::Adaptive);
    let servo = one(Strategy::Servo);
    let improvement_pct = if servo.rms_offset_px > 0.0 {
        (1.0 - adaptive.rms_offset_px / servo.rms_offset_px) * 100.0
    } else {
        0.0
    };
    Ok(TrackReport {
        adaptive,
        servo,
        deg_per_px: tc.vfov_deg / tc.height_px,
        improvement_pct,
    })
}

fn run_one(
    cfg: &GimbalConfig,
    tc: &TrackConfig,
    strategy: Strategy,
    replay: Option<Replay>,
) -> TrackRun {
    let dt = 1.0 / cfg.sim.control_rate_hz;
    let mut h = TrackHook {
        tc,
        strategy,
        dt,
        drone: Drone {
            h: tc.height_above_canopy_m,
            v_walk: 0.0,
            rng: ChaCha8Rng::seed_from_u64(tc.seed),
        },
        next_frame: 0.0,
        pending: VecDeque::with_capacity(8),
        rng: ChaCha8Rng::seed_from_u64(tc.seed ^ 0x1ab),
        theta: Vector2::zeros(),
        p: Matrix2::identity() * 1e3,
        t_model: 0.0,
        cmd_pitch: 0.0,
        rate_ff: 0.0,
        cam_pitch: 0.0,
        target: 0.0,
        sum_sq_px: 0.0,
        n: 0.0,
        peak_px: 0.0,
        sum_sq_true_px: 0.0,
        peak_true_px: 0.0,
        series: Vec::with_capacity((tc.duration_s * 100.0) as usize + 2),
        tick: 0,
        warmup_s: 2.0_f64.min(tc.duration_s / 2.0),
        replay,
    };
    let s = run(
        cfg,
        &RunOptions {
            duration_s: tc.duration_s,
            disturbances: Disturbances::ALL,
            sensor_noise: true,
            seed: 900,
        },
        &mut h,
    );
    let scored = h.replay.as_ref().is_some_and(|r| r.truth.is_some());
    let tail: Vec<&[f64; 6]> = h
        .series
        .iter()
        .filter(|s| s[0] >= tc.duration_s - 5.0)
        .collect();
    let drift_true = match (tail.first(), tail.last()) {
        (Some(a), Some(b)) if b[0] > a[0] => (b[1] - a[1]) / (b[0] - a[0]),
        _ => 0.0,
    };
    TrackRun {
        strategy,
        rms_offset_px: (h.sum_sq_px / h.n.max(1.0)).sqrt(),
        peak_offset_px: h.peak_px,
        rms_true_offset_px: scored.then(|| (h.sum_sq_true_px / h.n.max(1.0)).sqrt()),
        peak_true_offset_px: scored.then_some(h.peak_true_px),
        drift_estimate_deg_s: if strategy == Strategy::Adaptive {
            h.theta[1].to_degrees()
        } else {
            0.0
        },
        drift_true_deg_s: drift_true,
        diverged: s.diverged,
        series: h.series,
    }
}

/// RMS and peak of an offset series, px.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OffsetStats {
    /// RMS, px.
    pub rms_px: f64,
    /// Peak of the absolute value, px.
    pub peak_px: f64,
    /// Samples.
    pub n: usize,
}

impl OffsetStats {
    /// Statistics of `values` (`None` when empty).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let (mut sq, mut peak, mut n) = (0.0, 0.0f64, 0usize);
        for v in values {
            sq += v * v;
            peak = peak.max(v.abs());
            n += 1;
        }
        (n > 0).then(|| Self {
            rms_px: (sq / n as f64).sqrt(),
            peak_px: peak,
            n,
        })
    }
}

/// Tracking on replayed frames: no tracking, the servo and the adaptive loop.
#[derive(Debug, Clone, Serialize)]
pub struct FrameTrackReport {
    /// The gimbal holds its initial pitch (no tracking).
    pub hold: TrackRun,
    /// Integrating servo.
    pub servo: TrackRun,
    /// Adaptive (RLS) loop.
    pub adaptive: TrackRun,
    /// Frames in the log, and those where the band was found.
    pub frames: usize,
    /// Frames where the band was found (with at least the minimum confidence).
    pub frames_found: usize,
    /// Length of the replay, s.
    pub duration_s: f64,
    /// Improvement of the RMS band offset of the better tracking loop over no tracking, %.
    pub improvement_pct: f64,
    /// The band's measured offset from the image centre in the recorded
    /// video itself (the recording camera's fixed pointing: no gimbal
    /// tracking, its pitch disturbances included), px.
    pub recorded: Option<OffsetStats>,
    /// With a ground truth: the band's true offset from the image centre in
    /// the recorded video, px.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recorded_true: Option<OffsetStats>,
    /// With a ground truth: the measure's error (measured minus true row) on
    /// the frames where both exist, px.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measure_error: Option<OffsetStats>,
    /// With a ground truth: improvement of the true RMS offset of the better
    /// tracking loop over no tracking (the gimbal holding), %.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub improvement_true_pct: Option<f64>,
}

/// Replays per-frame canopy measurements through the gimbal simulation
/// under the flight profile, with each outer loop (see [`frames`]). The
/// replay lasts from the first to the last frame; `tc.latency_s`,
/// `tc.servo_gain`, `tc.forgetting` and `tc.min_confidence` are used, its
/// synthetic-drone fields are not.
///
/// # Errors
/// [`Error::InvalidConfig`] for a bad gimbal or tracking config, and
/// [`Error::Frames`] when fewer than two frames found the band.
pub fn track_frames(
    cfg: &GimbalConfig,
    tc: &TrackConfig,
    log: &dyn CanopyMeasurements,
) -> Result<FrameTrackReport, Error> {
    track_frames_scored(cfg, tc, log, None)
}

/// [`track_frames`], also scored against a ground truth of where the band
/// really is in each recorded frame (`truth`, e.g. the renderer's
/// `R-canopy.csv`, times on the same clock as `log`): each run then reports
/// the true offset of the band from the simulated camera's image centre,
/// `f tan(e_true(t) - c(t))` with `e_true` the truth's elevation and `c` the
/// simulated camera's pitch, next to the offset the loop itself sees.
///
/// # Errors
/// As [`track_frames`], and [`Error::Frames`] when the truth has fewer than
/// two frames with the band or another image geometry.
pub fn track_frames_scored(
    cfg: &GimbalConfig,
    tc: &TrackConfig,
    log: &dyn CanopyMeasurements,
    truth: Option<&dyn CanopyMeasurements>,
) -> Result<FrameTrackReport, Error> {
    cfg.validate()?;
    tc.validate()?;
    let all = log.frames();
    let t0 = all.first().map_or(0.0, |f| f.t_s);
    let trusted = |k: usize| all[k].confidence.is_none_or(|c| c >= tc.min_confidence);
    let found: Vec<(f64, f64)> = (0..all.len())
        .filter(|&k| trusted(k))
        .filter_map(|k| log.elevation_rad(k).map(|e| (all[k].t_s - t0, e)))
        .collect();
    if found.len() < 2 {
        return Err(Error::Frames {
            location: "frames".into(),
            message: "the canopy band was found in fewer than two frames".into(),
        });
    }
    let truth_series = match truth {
        None => None,
        Some(tr) => {
            if (tr.image_height_px() - log.image_height_px()).abs() > 1e-9
                || (tr.vfov_deg() - log.vfov_deg()).abs() > 1e-6
            {
                return Err(Error::Frames {
                    location: "truth".into(),
                    message: format!(
                        "the truth's image ({} px, {} deg) is not the measurement's ({} px, {} deg)",
                        tr.image_height_px(),
                        tr.vfov_deg(),
                        log.image_height_px(),
                        log.vfov_deg()
                    ),
                });
            }
            let fr = tr.frames();
            let s: Vec<(f64, f64)> = (0..fr.len())
                .filter_map(|k| tr.elevation_rad(k).map(|e| (fr[k].t_s - t0, e)))
                .collect();
            if s.len() < 2 {
                return Err(Error::Frames {
                    location: "truth".into(),
                    message: "the truth has the band in fewer than two frames".into(),
                });
            }
            Some(s)
        }
    };
    let duration_s = found[found.len() - 1].0.max(all[all.len() - 1].t_s - t0);
    let tc = TrackConfig {
        duration_s,
        ..tc.clone()
    };
    tc.validate()?;
    let replay = || Replay {
        frames: found.clone(),
        focal_px: log.focal_px(),
        next: 0,
        truth: truth_series.clone(),
    };
    let hold = run_one(cfg, &tc, Strategy::Hold, Some(replay()));
    let servo = run_one(cfg, &tc, Strategy::Servo, Some(replay()));
    let adaptive = run_one(cfg, &tc, Strategy::Adaptive, Some(replay()));
    let gain = |best: f64, base: f64| {
        if base > 0.0 {
            (1.0 - best / base) * 100.0
        } else {
            0.0
        }
    };
    let improvement_pct = gain(
        servo.rms_offset_px.min(adaptive.rms_offset_px),
        hold.rms_offset_px,
    );
    let improvement_true_pct = match (
        hold.rms_true_offset_px,
        servo.rms_true_offset_px,
        adaptive.rms_true_offset_px,
    ) {
        (Some(h), Some(s), Some(a)) => Some(gain(s.min(a), h)),
        _ => None,
    };
    // The recorded video itself: offsets from the image centre, after the
    // same warm-up the runs skip.
    let centre = log.image_height_px() / 2.0;
    let warmup = 2.0_f64.min(duration_s / 2.0);
    let after = |f: &&frames::CanopyFrame| f.t_s - t0 >= warmup;
    let recorded = OffsetStats::of(
        all.iter()
            .filter(after)
            .filter_map(|f| f.canopy_row_px.map(|r| r - centre)),
    );
    let (recorded_true, measure_error) = match truth {
        None => (None, None),
        Some(tr) => {
            let tf = tr.frames();
            let rows: Vec<(f64, f64)> = tf
                .iter()
                .filter_map(|f| f.canopy_row_px.map(|r| (f.t_s - t0, r)))
                .collect();
            let rec = OffsetStats::of(
                tf.iter()
                    .filter(after)
                    .filter_map(|f| f.canopy_row_px.map(|r| r - centre)),
            );
            let err = OffsetStats::of(all.iter().filter_map(|f| {
                let r = f.canopy_row_px?;
                let t = f.t_s - t0;
                let inside = rows.first().is_some_and(|a| a.0 <= t + 1e-9)
                    && rows.last().is_some_and(|b| b.0 >= t - 1e-9);
                inside.then(|| r - interpolate(&rows, t))
            }));
            (rec, err)
        }
    };
    Ok(FrameTrackReport {
        hold,
        servo,
        adaptive,
        frames: all.len(),
        frames_found: found.len(),
        duration_s,
        improvement_pct,
        recorded,
        recorded_true,
        measure_error,
        improvement_true_pct,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adaptive_tracking_beats_the_servo_and_estimates_the_drift() -> Result<(), Error> {
        let mut cfg = GimbalConfig::default();
        cfg.sim.duration_s = 20.0;
        let tc = TrackConfig {
            duration_s: 20.0,
            wave_m: 0.0,
            drift_walk_mps_rt_s: 0.0,
            ..TrackConfig::default()
        };
        let r = track(&cfg, &tc)?;
        assert!(r.adaptive.diverged.is_none() && r.servo.diverged.is_none());
        // Constant drift: d/dt atan(h/D) = v D / (D^2 + h^2).
        let h_end = tc.height_above_canopy_m + tc.drift_mps * tc.duration_s;
        let want =
            (tc.drift_mps * tc.standoff_m / (tc.standoff_m.powi(2) + h_end.powi(2))).to_degrees();
        assert!(
            (r.adaptive.drift_estimate_deg_s / want - 1.0).abs() < 0.2,
            "drift estimate {} vs {want}",
            r.adaptive.drift_estimate_deg_s
        );
        assert!(r.adaptive.rms_offset_px < r.servo.rms_offset_px, "{r:?}");
        assert!(
            r.adaptive.rms_offset_px < 1.5,
            "{}",
            r.adaptive.rms_offset_px
        );
        Ok(())
    }

    #[test]
    fn tracking_from_frames_removes_most_of_the_band_offset() -> Result<(), Error> {
        use frames::SyntheticRow;
        // A row with a 1.2 m rise of the canopy over 20 s and a hard-mounted
        // camera pitching +-4 deg at 0.5 Hz (drone pitch disturbance).
        let row = SyntheticRow {
            duration_s: 20.0,
            frame_rate_hz: 30.0,
            standoff_m: 6.1,
            image_height_px: 512.0,
            vfov_deg: 35.0,
            row_noise_px: 0.7,
            seed: 3,
        };
        let height = |t: f64| 1.0 - 1.2 * (t / 20.0).min(1.0) + 0.3 * (0.4 * t).sin();
        let log = row.render(height, |t| 4.0 * (std::f64::consts::PI * t).sin());
        let mut cfg = GimbalConfig::default();
        cfg.sim.duration_s = 20.0;
        let r = track_frames(&cfg, &TrackConfig::default(), &log)?;
        for run in [&r.hold, &r.servo, &r.adaptive] {
            assert!(run.diverged.is_none(), "{:?}", run.diverged);
        }
        // No tracking: the offset is the elevation change itself. The rise
        // alone moves the band by f (atan(1.3/D) - atan(-0.2/D)) px.
        let f = 256.0 / 17.5f64.to_radians().tan();
        let swing = f * ((1.3f64 / 6.1).atan() - (-0.5f64 / 6.1).atan());
        assert!(
            r.hold.peak_offset_px > 0.5 * swing,
            "{} vs {swing}",
            r.hold.peak_offset_px
        );
        // The drone pitch does not reach the image: the elevation from the
        // frames is the world's, and the gimbal holds the camera level.
        assert!(r.servo.rms_offset_px < 0.25 * r.hold.rms_offset_px, "{r:?}");
        assert!(
            r.adaptive.rms_offset_px < 0.25 * r.hold.rms_offset_px,
            "{r:?}"
        );
        assert!(r.improvement_pct > 75.0);
        Ok(())
    }

    #[test]
    fn scoring_against_the_truth_sees_the_measure_noise() -> Result<(), Error> {
        use frames::SyntheticRow;
        // The noisy frames are the measurement; the same row without noise
        // is the truth (a renderer's ground truth of the band).
        let row = |noise: f64| SyntheticRow {
            duration_s: 12.0,
            frame_rate_hz: 30.0,
            standoff_m: 9.1,
            image_height_px: 256.0,
            vfov_deg: 35.0,
            row_noise_px: noise,
            seed: 5,
        };
        let height = |t: f64| 0.2 + 0.6 * (t / 12.0) + 0.25 * (0.5 * t).sin();
        let pitch = |t: f64| 3.0 * (1.6 * t).sin();
        let measured = row(1.5).render(height, pitch);
        let truth = row(0.0).render(height, pitch);
        let mut cfg = GimbalConfig::default();
        cfg.sim.duration_s = 12.0;
        let r = track_frames_scored(&cfg, &TrackConfig::default(), &measured, Some(&truth))?;
        // The measure's error is the injected noise (1.5 px RMS).
        let err = r.measure_error.ok_or(Error::Frames {
            location: "test".into(),
            message: "no measure error".into(),
        })?;
        assert!((err.rms_px - 1.5).abs() < 0.2, "{err:?}");
        // The recorded video's true offset is the pitch and the height change:
        // f tan(3 deg) = 12.2 px of swing at this geometry alone.
        let rec = r.recorded_true.map_or(0.0, |s| s.peak_px);
        assert!(rec > 12.0, "{rec}");
        let h = r.hold.rms_true_offset_px.unwrap_or(0.0);
        let s = r.servo.rms_true_offset_px.unwrap_or(f64::INFINITY);
        assert!(s < 0.5 * h, "servo {s} vs hold {h}");
        // Tracking cannot beat the measure: the true residual stays above
        // the noise the loop averages (gain 0.3 per frame: about 0.4 of it).
        assert!(s > 0.2 * err.rms_px, "{s}");
        assert!(r.improvement_true_pct.is_some_and(|p| p > 50.0));
        Ok(())
    }
}
