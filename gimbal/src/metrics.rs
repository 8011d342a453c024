//! Metrics of a gimbal config: the flight-profile run (pointing error, rate
//! jitter, transmissibility, drift), 10 deg steps on each axis (overshoot,
//! 2 % settling, IAE/ITAE) and the linear margins and bandwidth.

use std::collections::BTreeMap;
use std::f64::consts::PI;

use nalgebra::Vector3;
use serde::Serialize;

use crate::Error;
use crate::config::{AXIS_NAMES, GimbalConfig, Label};
use crate::disturbance::Disturbances;
use crate::linear::{AxisModel, LoopAnalysis};
use crate::sim::{Command, Hook, Observation, RunOptions, RunSummary, run};

/// Size of the step test, deg.
pub const STEP_DEG: f64 = 10.0;
/// Settling band of the step test, fraction of the step.
pub const SETTLING_BAND: f64 = 0.02;
/// When the step is applied, s.
pub const STEP_AT_S: f64 = 0.05;
/// Length of a step run after the step, s.
pub const STEP_WINDOW_S: f64 = 0.45;
/// Rate jitter above this means the loop is oscillating, deg/s.
const LIMIT_CYCLE_JITTER_DEG_S: f64 = 100.0;

/// The targets.
pub mod targets {
    /// RMS pointing error, deg (half a thermal pixel).
    pub const RMS_POINTING_DEG: f64 = 0.035;
    /// Camera rate jitter, deg/s.
    pub const RATE_JITTER_DEG_S: f64 = 3.5;
    /// Transmissibility at blade pass, dB.
    pub const BLADE_PASS_DB: f64 = -40.0;
    /// Step overshoot, %.
    pub const OVERSHOOT_PCT: f64 = 10.0;
    /// 2 % settling, ms.
    pub const SETTLING_MS: f64 = 150.0;
    /// Phase margin, deg.
    pub const PM_DEG: f64 = 45.0;
    /// Gain margin, dB.
    pub const GM_DB: f64 = 6.0;
    /// Drift, deg/min.
    pub const DRIFT_DEG_MIN: f64 = 0.1;
}

/// Streaming single-bin DFT of a 3-axis signal at one frequency.
#[derive(Debug, Clone, Copy)]
struct Dft3 {
    c: f64,
    s: f64,
    dc: f64,
    ds: f64,
    re: [f64; 3],
    im: [f64; 3],
}

impl Dft3 {
    fn new(f_hz: f64, fs_hz: f64) -> Self {
        let w = 2.0 * PI * f_hz / fs_hz;
        Self {
            c: 1.0,
            s: 0.0,
            dc: w.cos(),
            ds: w.sin(),
            re: [0.0; 3],
            im: [0.0; 3],
        }
    }
    fn add(&mut self, x: &Vector3<f64>) {
        for i in 0..3 {
            self.re[i] += x[i] * self.c;
            self.im[i] -= x[i] * self.s;
        }
    }
    fn advance(&mut self) {
        let c = self.c * self.dc - self.s * self.ds;
        let s = self.s * self.dc + self.c * self.ds;
        let n = (c * c + s * s).sqrt();
        self.c = c / n;
        self.s = s / n;
    }
    fn magnitude(&self) -> f64 {
        (0..3)
            .map(|i| self.re[i] * self.re[i] + self.im[i] * self.im[i])
            .sum::<f64>()
            .sqrt()
    }
}

/// A decimated recording of a run (for plots).
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Sample rate of the recording, Hz.
    pub rate_hz: f64,
    /// Time, s.
    pub t: Vec<f64>,
    /// Pointing error per axis, deg.
    pub error_deg: Vec<[f64; 3]>,
    /// Base attitude per axis, deg.
    pub base_deg: Vec<[f64; 3]>,
    /// Camera body rate, deg/s.
    pub cam_rate_deg_s: Vec<[f64; 3]>,
    /// Base rate in the camera frame, deg/s.
    pub base_rate_deg_s: Vec<[f64; 3]>,
    /// Motor torque commands, N m.
    pub torque_nm: Vec<[f64; 3]>,
    /// Commanded angles, deg.
    pub command_deg: Vec<[f64; 3]>,
}

impl Recording {
    /// An empty recording of `duration_s` at `rate_hz` (allocated up front).
    pub fn with_capacity(rate_hz: f64, duration_s: f64) -> Self {
        let n = (rate_hz * duration_s) as usize + 2;
        Self {
            rate_hz,
            t: Vec::with_capacity(n),
            error_deg: Vec::with_capacity(n),
            base_deg: Vec::with_capacity(n),
            cam_rate_deg_s: Vec::with_capacity(n),
            base_rate_deg_s: Vec::with_capacity(n),
            torque_nm: Vec::with_capacity(n),
            command_deg: Vec::with_capacity(n),
        }
    }
    fn push(&mut self, o: &Observation) {
        let d = |v: &Vector3<f64>| [v.x.to_degrees(), v.y.to_degrees(), v.z.to_degrees()];
        self.t.push(o.t);
        self.error_deg.push(d(&o.error));
        self.base_deg.push(d(&o.base_angles));
        self.cam_rate_deg_s.push(d(&o.cam_rate));
        self.base_rate_deg_s.push(d(&o.base_rate));
        self.torque_nm
            .push([o.motor_torque.x, o.motor_torque.y, o.motor_torque.z]);
        self.command_deg.push(d(&o.command.angles));
    }
}

/// Accumulates the flight-profile metrics.
#[derive(Debug, Clone)]
pub struct FlightMetrics {
    settle_s: f64,
    n: f64,
    sum_sq: f64,
    sum_sq_axis: [f64; 3],
    peak: f64,
    rate_sq: f64,
    dft_cam: Vec<Dft3>,
    dft_base: Vec<Dft3>,
    lines: Vec<(Label, f64)>,
    /// Rate amplitude of each line at the drone frame, rad/s (norm over axes).
    frame_amp: Vec<f64>,
    st: f64,
    stt: f64,
    se: [f64; 3],
    ste: [f64; 3],
    /// Optional recording.
    pub recording: Option<Recording>,
    decimate: u64,
    tick: u64,
}

impl FlightMetrics {
    /// Metrics from `settle_s` on, at control rate `fs_hz`, with the
    /// vibration lines of the config.
    pub fn new(cfg: &GimbalConfig, record_hz: Option<f64>) -> Self {
        let fs = cfg.sim.control_rate_hz;
        let lines: Vec<(Label, f64)> = cfg
            .flight
            .vibration
            .iter()
            .map(|v| (v.label, v.freq_hz))
            .collect();
        let decimate = record_hz
            .map(|r| (fs / r).round().max(1.0) as u64)
            .unwrap_or(0);
        Self {
            settle_s: cfg.sim.settle_s,
            n: 0.0,
            sum_sq: 0.0,
            sum_sq_axis: [0.0; 3],
            peak: 0.0,
            rate_sq: 0.0,
            dft_cam: lines.iter().map(|l| Dft3::new(l.1, fs)).collect(),
            dft_base: lines.iter().map(|l| Dft3::new(l.1, fs)).collect(),
            lines,
            frame_amp: cfg
                .flight
                .vibration
                .iter()
                .map(|v| {
                    let w = 2.0 * PI * v.freq_hz;
                    v.angle_amp_deg
                        .iter()
                        .map(|a| (a.to_radians() * w).powi(2))
                        .sum::<f64>()
                        .sqrt()
                })
                .collect(),
            st: 0.0,
            stt: 0.0,
            se: [0.0; 3],
            ste: [0.0; 3],
            recording: record_hz
                .map(|_| Recording::with_capacity(fs / decimate as f64, cfg.sim.duration_s)),
            decimate,
            tick: 0,
        }
        .with_rate(record_hz, fs)
    }

    fn with_rate(mut self, record_hz: Option<f64>, fs: f64) -> Self {
        if let (Some(r), Some(rec)) = (record_hz, self.recording.as_mut()) {
            rec.rate_hz = fs / (fs / r).round().max(1.0);
        }
        self
    }
}

impl Hook for FlightMetrics {
    fn observe(&mut self, o: &Observation) -> bool {
        if let Some(rec) = self.recording.as_mut()
            && self.tick.is_multiple_of(self.decimate)
        {
            rec.push(o);
        }
        self.tick += 1;
        // Phasors advance every sample so their phase stays tied to time.
        let on = o.t >= self.settle_s;
        for (c, b) in self.dft_cam.iter_mut().zip(self.dft_base.iter_mut()) {
            if on {
                c.add(&o.cam_rate);
                b.add(&o.base_rate);
            }
            c.advance();
            b.advance();
        }
        if !on {
            return true;
        }
        let e = o.error;
        let m2 = e.norm_squared();
        self.n += 1.0;
        self.sum_sq += m2;
        for i in 0..3 {
            self.sum_sq_axis[i] += e[i] * e[i];
            self.se[i] += e[i];
            self.ste[i] += e[i] * o.t;
        }
        self.peak = self.peak.max(m2.sqrt());
        self.rate_sq += (o.cam_rate - o.command.rate_ff).norm_squared();
        self.st += o.t;
        self.stt += o.t * o.t;
        true
    }
}

/// The flight-profile results.
#[derive(Debug, Clone, Serialize)]
pub struct FlightReport {
    /// RMS pointing error (magnitude), deg.
    pub rms_pointing_error_deg: f64,
    /// RMS pointing error per axis, deg.
    pub rms_pointing_error_axis_deg: BTreeMap<String, f64>,
    /// Peak pointing error, deg.
    pub peak_pointing_error_deg: f64,
    /// RMS of the camera's body rate (magnitude), deg/s.
    pub camera_rate_jitter_deg_s: f64,
    /// Drone-frame-to-camera rate transmissibility at each vibration line
    /// (dampers and gimbal), dB.
    pub transmissibility_db: BTreeMap<String, f64>,
    /// Gimbal-plate-to-camera rate transmissibility (the gimbal alone,
    /// after the dampers), dB.
    pub gimbal_transmissibility_db: BTreeMap<String, f64>,
    /// Largest linear trend of the pointing error over the run, deg/min.
    pub drift_deg_per_min: f64,
    /// Drift per axis, deg/min.
    pub drift_axis_deg_per_min: BTreeMap<String, f64>,
}

impl FlightMetrics {
    /// The results.
    pub fn report(&self) -> FlightReport {
        let n = self.n.max(1.0);
        let mut axis = BTreeMap::new();
        let mut drift = BTreeMap::new();
        let mut worst_drift: f64 = 0.0;
        let det = self.n * self.stt - self.st * self.st;
        for (i, name) in AXIS_NAMES.iter().enumerate() {
            axis.insert(
                name.to_string(),
                (self.sum_sq_axis[i] / n).sqrt().to_degrees(),
            );
            let slope = if det.abs() > 0.0 && self.n > 2.0 {
                (self.n * self.ste[i] - self.st * self.se[i]) / det
            } else {
                0.0
            };
            let d = slope.to_degrees() * 60.0;
            worst_drift = worst_drift.max(d.abs());
            drift.insert(name.to_string(), d);
        }
        let mut tr = BTreeMap::new();
        let mut tr_gimbal = BTreeMap::new();
        for (k, (label, f)) in self.lines.iter().enumerate() {
            let key = format!("{}_{}hz", label.as_str(), f.round() as i64);
            let cam = self.dft_cam[k].magnitude();
            let b = self.dft_base[k].magnitude();
            if b > 0.0 {
                tr_gimbal.insert(key.clone(), 20.0 * (cam / b).max(1e-12).log10());
            }
            // A sinusoid of amplitude A gives a single-bin DFT of A n / 2.
            let frame = self.frame_amp[k] * self.n / 2.0;
            if frame > 0.0 {
                tr.insert(key, 20.0 * (cam / frame).max(1e-12).log10());
            }
        }
        FlightReport {
            rms_pointing_error_deg: (self.sum_sq / n).sqrt().to_degrees(),
            rms_pointing_error_axis_deg: axis,
            peak_pointing_error_deg: self.peak.to_degrees(),
            camera_rate_jitter_deg_s: (self.rate_sq / n).sqrt().to_degrees(),
            transmissibility_db: tr,
            gimbal_transmissibility_db: tr_gimbal,
            drift_deg_per_min: worst_drift,
            drift_axis_deg_per_min: drift,
        }
    }
}

/// A step of `size_rad` on axis `axis` at [`STEP_AT_S`], with metrics.
#[derive(Debug, Clone)]
pub struct StepHook {
    axis: usize,
    size: f64,
    iae: f64,
    itae: f64,
    effort: f64,
    max_y: f64,
    last_out: f64,
    dt: f64,
    /// Optional recording of `(t, response deg)`.
    pub trace: Option<Vec<(f64, f64)>>,
}

impl StepHook {
    /// A step hook at control period `dt`.
    pub fn new(axis: usize, size_deg: f64, dt: f64, trace: bool) -> Self {
        Self {
            axis,
            size: size_deg.to_radians(),
            iae: 0.0,
            itae: 0.0,
            effort: 0.0,
            max_y: f64::NEG_INFINITY,
            last_out: 0.0,
            dt,
            trace: trace.then(Vec::new),
        }
    }
}

impl Hook for StepHook {
    fn command(&mut self, t: f64, cmd: &mut Command) {
        cmd.angles[self.axis] = if t >= STEP_AT_S { self.size } else { 0.0 };
    }
    fn observe(&mut self, o: &Observation) -> bool {
        if o.t < STEP_AT_S {
            return true;
        }
        let tr = o.t - STEP_AT_S;
        let e = o.error[self.axis];
        let y = self.size - e;
        self.iae += e.abs() * self.dt;
        self.itae += tr * e.abs() * self.dt;
        self.effort += o.motor_torque.norm_squared() * self.dt;
        self.max_y = self.max_y.max(y);
        if (y - self.size).abs() > SETTLING_BAND * self.size.abs() {
            self.last_out = tr + self.dt;
        }
        if let Some(t) = self.trace.as_mut() {
            t.push((o.t, y.to_degrees()));
        }
        true
    }
}

/// Step-response metrics of one axis.
#[derive(Debug, Clone, Serialize)]
pub struct StepReport {
    /// Overshoot, % of the step.
    pub overshoot_pct: f64,
    /// 2 % settling time after the step, ms (the window length if never settled).
    pub settling_ms: f64,
    /// Whether it settled within the window.
    pub settled: bool,
    /// Integral of |error|, deg s.
    pub iae_deg_s: f64,
    /// Integral of t |error|, deg s^2.
    pub itae_deg_s2: f64,
    /// Integral of the squared motor torques, N^2 m^2 s.
    pub effort_nm2_s: f64,
    /// Whether the run diverged.
    #[serde(skip)]
    pub diverged: Option<String>,
    /// `(t, response deg)` when traced.
    #[serde(skip)]
    pub trace: Option<Vec<(f64, f64)>>,
}

/// Runs a 10 deg (or `size_deg`) step on `axis` on a quiet base with sensor noise.
pub fn step_response(cfg: &GimbalConfig, axis: usize, size_deg: f64, trace: bool) -> StepReport {
    let dt = 1.0 / cfg.sim.control_rate_hz;
    let mut h = StepHook::new(axis, size_deg, dt, trace);
    let opts = RunOptions {
        duration_s: STEP_AT_S + STEP_WINDOW_S,
        disturbances: Disturbances::NONE,
        sensor_noise: true,
        seed: 100 + axis as u64,
    };
    let s = run(cfg, &opts, &mut h);
    let settled = h.last_out < STEP_WINDOW_S - 2.0 * dt;
    let size = h.size.abs().max(1e-12);
    StepReport {
        overshoot_pct: ((h.max_y - h.size) / size * 100.0).max(0.0),
        settling_ms: if settled {
            h.last_out * 1e3
        } else {
            STEP_WINDOW_S * 1e3
        },
        settled: settled && s.diverged.is_none(),
        iae_deg_s: h.iae.to_degrees(),
        itae_deg_s2: h.itae.to_degrees(),
        effort_nm2_s: h.effort,
        diverged: s.diverged,
        trace: h.trace,
    }
}

/// Everything `orchard gimbal simulate --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// RMS pointing error under the flight profile, deg.
    pub rms_pointing_error_deg: f64,
    /// Peak pointing error under the flight profile, deg.
    pub peak_pointing_error_deg: f64,
    /// RMS camera rate under the flight profile, deg/s.
    pub camera_rate_jitter_deg_s: f64,
    /// Base-to-camera transmissibility per vibration line, dB.
    pub transmissibility_db: BTreeMap<String, f64>,
    /// Worst 10 deg step overshoot over the axes, %.
    pub step_overshoot_pct: f64,
    /// Worst 2 % settling time over the axes, ms.
    pub step_settling_ms: f64,
    /// Smallest phase margin over the axes, deg.
    pub phase_margin_deg: f64,
    /// Smallest gain margin over the axes, dB.
    pub gain_margin_db: f64,
    /// Largest drift over the axes, deg/min.
    pub drift_deg_per_min: f64,
    /// Smallest closed-loop bandwidth over the axes, Hz.
    pub bandwidth_hz: f64,
    /// Worst IAE over the axes' steps, deg s.
    pub iae_deg_s: f64,
    /// Worst ITAE over the axes' steps, deg s^2.
    pub itae_deg_s2: f64,
    /// Whether every run stayed bounded and every margin is positive.
    pub stable: bool,
    /// `"stable"` or `"unstable: <reasons>"`.
    pub verdict: String,
    /// Each target with its value and whether it is met.
    pub targets: BTreeMap<String, TargetCheck>,
    /// Flight details.
    pub flight: FlightReport,
    /// Per-axis step results.
    pub steps: BTreeMap<String, StepReport>,
    /// Per-axis linear analysis.
    pub margins: BTreeMap<String, LoopAnalysis>,
}

/// One target.
#[derive(Debug, Clone, Serialize)]
pub struct TargetCheck {
    /// Measured value.
    pub value: f64,
    /// Target bound.
    pub target: f64,
    /// Met?
    pub met: bool,
}

impl Report {
    /// Whether every target is met.
    pub fn all_targets_met(&self) -> bool {
        self.stable && self.targets.values().all(|t| t.met)
    }
}

/// Options of [`evaluate_with`].
#[derive(Debug, Clone, Copy, Default)]
pub struct EvalOptions {
    /// Record the flight run at this rate (Hz) for plots.
    pub record_hz: Option<f64>,
    /// Trace the step responses.
    pub trace_steps: bool,
}

/// Evaluates a config: flight run, steps on all axes and linear analysis.
///
/// # Errors
/// [`Error::InvalidConfig`] when the config does not validate. An unstable
/// loop is not an error: `stable` is false and `verdict` says why.
pub fn evaluate(cfg: &GimbalConfig) -> Result<Report, Error> {
    evaluate_with(cfg, EvalOptions::default()).map(|(r, _)| r)
}

/// [`evaluate`], also returning the flight recording when asked.
///
/// # Errors
/// As [`evaluate`].
pub fn evaluate_with(
    cfg: &GimbalConfig,
    opts: EvalOptions,
) -> Result<(Report, Option<Recording>), Error> {
    cfg.validate()?;
    let mut margins = BTreeMap::new();
    let mut problems: Vec<String> = Vec::new();
    let mut pm: f64 = f64::INFINITY;
    let mut gm: f64 = f64::INFINITY;
    let mut bw: f64 = f64::INFINITY;
    for (i, name) in AXIS_NAMES.iter().enumerate() {
        let a = AxisModel::new(cfg, i).analyse();
        if a.phase_margin_deg <= 0.0 {
            problems.push(format!("{name} phase margin {:.1} deg", a.phase_margin_deg));
        }
        if a.gain_margin_db <= 0.0 {
            problems.push(format!("{name} gain margin {:.1} dB", a.gain_margin_db));
        }
        if a.crossover_hz == 0.0 {
            problems.push(format!("{name} loop gain never reaches 0 dB"));
        }
        pm = pm.min(a.phase_margin_deg);
        gm = gm.min(a.gain_margin_db);
        bw = bw.min(a.bandwidth_hz);
        margins.insert(name.to_string(), a);
    }
    let mut fm = FlightMetrics::new(cfg, opts.record_hz);
    let summary: RunSummary = run(
        cfg,
        &RunOptions {
            duration_s: cfg.sim.duration_s,
            disturbances: Disturbances::ALL,
            sensor_noise: true,
            seed: 0,
        },
        &mut fm,
    );
    if let Some(d) = &summary.diverged {
        problems.push(format!("flight run diverged: {d}"));
    }
    let flight = fm.report();
    if flight.camera_rate_jitter_deg_s > LIMIT_CYCLE_JITTER_DEG_S {
        problems.push(format!(
            "limit cycle: camera rate jitter {:.0} deg/s",
            flight.camera_rate_jitter_deg_s
        ));
    }
    let mut steps = BTreeMap::new();
    let (mut os, mut st, mut iae, mut itae) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (i, name) in AXIS_NAMES.iter().enumerate() {
        let s = step_response(cfg, i, STEP_DEG, opts.trace_steps);
        if let Some(d) = &s.diverged {
            problems.push(format!("{name} step diverged: {d}"));
        }
        os = os.max(s.overshoot_pct);
        st = st.max(s.settling_ms);
        iae = iae.max(s.iae_deg_s);
        itae = itae.max(s.itae_deg_s2);
        steps.insert(name.to_string(), s);
    }
    let stable = problems.is_empty();
    let verdict = if stable {
        "stable".to_string()
    } else {
        format!("unstable: {}", problems.join("; "))
    };
    let blade = flight
        .transmissibility_db
        .iter()
        .find(|(k, _)| k.starts_with("blade_pass_") && !k.starts_with("blade_pass_2"))
        .map(|(_, v)| *v);
    let mut targets = BTreeMap::new();
    let mut check = |name: &str, value: f64, target: f64, upper: bool| {
        let met = value.is_finite()
            && if upper {
                value <= target
            } else {
                value >= target
            };
        targets.insert(name.to_string(), TargetCheck { value, target, met });
    };
    check(
        "rms_pointing_error_deg",
        flight.rms_pointing_error_deg,
        targets::RMS_POINTING_DEG,
        true,
    );
    check(
        "camera_rate_jitter_deg_s",
        flight.camera_rate_jitter_deg_s,
        targets::RATE_JITTER_DEG_S,
        true,
    );
    if let Some(b) = blade {
        check(
            "transmissibility_blade_pass_db",
            b,
            targets::BLADE_PASS_DB,
            true,
        );
    }
    check("step_overshoot_pct", os, targets::OVERSHOOT_PCT, true);
    check("step_settling_ms", st, targets::SETTLING_MS, true);
    check("phase_margin_deg", pm, targets::PM_DEG, false);
    check("gain_margin_db", gm, targets::GM_DB, false);
    check(
        "drift_deg_per_min",
        flight.drift_deg_per_min,
        targets::DRIFT_DEG_MIN,
        true,
    );
    let report = Report {
        rms_pointing_error_deg: flight.rms_pointing_error_deg,
        peak_pointing_error_deg: flight.peak_pointing_error_deg,
        camera_rate_jitter_deg_s: flight.camera_rate_jitter_deg_s,
        transmissibility_db: flight.transmissibility_db.clone(),
        step_overshoot_pct: os,
        step_settling_ms: st,
        phase_margin_deg: pm,
        gain_margin_db: gm,
        drift_deg_per_min: flight.drift_deg_per_min,
        bandwidth_hz: bw,
        iae_deg_s: iae,
        itae_deg_s2: itae,
        stable,
        verdict,
        targets,
        flight,
        steps,
        margins,
    };
    Ok((report, fm.recording))
}
