//! The mini-Segway dual-loop experiment of chapter 4: inner LQR_c at 100 Hz
//! (`R_c = G_Rc I`), outer SPSHI-DLQR at delta = 0.2 s, p = 0.2 (`R_d = G_Rd I`), and the
//! G_Rc / G_Rd tuning sweeps of Tables 4.2-4.4.
//!
//! # Signal path (per inner tick, 100 Hz)
//! 1320-count wheel encoders → `x`, `phi` and filtered-derivative velocities; MPU-6050
//! gyro (noise, bias) → `thetadot`; gyro + accelerometer → complementary filter →
//! `theta`; `v = −K_c x̂` plus the outer `w`; ±12 V saturation; nonlinear plant (4.25)
//! with `K_f` and Coulomb wheel friction, RK4 at 1 kHz.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::Error;
use crate::discretize::shi_c2d;
use crate::hold::{Amplitude, Hold, HoldShape};
use crate::lqr::{LqrSolution, dlqr, lqr};
use crate::lti::StateSpace;
use crate::sim::segway::{SegwayModel, SegwayParams};
use crate::sim::sensors::{
    ComplementaryFilter, FilteredDerivative, Mpu6050, hold_tick_average, quantise, saturate,
};
use crate::sim::{Segment, Trace, segment_stats};

/// Inner weights `Q_ci = diag(100, 0.1, 300, 0.1, 10, 0.01)` (section 4.5.1).
pub const INNER_Q_DIAG: [f64; 6] = [100.0, 0.1, 300.0, 0.1, 10.0, 0.01];
/// Outer weights `Q_di = diag(100, 0.1, 80, 0.1, 10, 0.01)` (section 4.7.2).
pub const OUTER_Q_DIAG: [f64; 6] = [100.0, 0.1, 80.0, 0.1, 10.0, 0.01];
/// The G_Rc values of the inner tuning (Table 4.2's experiment, 0.6..1.2 by 0.1).
pub const G_RC_SWEEP: [f64; 7] = [0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2];
/// The G_Rd values of the outer tuning (Tables 4.3-4.4, 0.3..1.1 by 0.2).
pub const G_RD_SWEEP: [f64; 5] = [0.3, 0.5, 0.7, 0.9, 1.1];
/// Encoder counts per wheel revolution.
pub const ENCODER_COUNTS_PER_REV: f64 = 1320.0;
/// Motor supply limit \[V\].
pub const VOLTAGE_LIMIT_V: f64 = 12.0;
/// Body pitch beyond which the robot has fallen \[rad\].
const FALLEN_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// Largest accepted loop delay \[ticks\].
pub const MAX_DELAY_TICKS: usize = 100;
/// Cart excursion beyond which a run counts as unbounded \[m\].
const RUNAWAY_M: f64 = 5.0;

/// The inner-loop design.
#[derive(Debug, Clone)]
pub struct SegwayDesign {
    /// Design-model `A`.
    pub a: DMatrix<f64>,
    /// Design-model `B` (columns `u_L`, `u_R`).
    pub b: DMatrix<f64>,
    /// LQR_c (`v = −K_c x`).
    pub inner: LqrSolution,
    /// The stabilised plant `A − B K_c` with both inputs and outputs `[x, theta]`.
    pub closed_loop: StateSpace,
}

impl SegwayDesign {
    /// −3 dB bandwidths \[Hz\] of the stabilised cart-displacement and pitch paths for a
    /// common-mode input ([`crate::sim::bandwidth_hz`]).
    pub fn bandwidths_hz(&self) -> [Option<f64>; 2] {
        let b = DMatrix::from_fn(6, 1, |i, _| self.b[(i, 0)] + self.b[(i, 1)]);
        std::array::from_fn(|k| {
            let c = self.closed_loop.c.rows(k, 1).into_owned();
            crate::sim::bandwidth_hz(&self.closed_loop.a, &b, &c)
        })
    }
}

/// Designs LQR_c on `model` with `R_c = g_rc I`.
///
/// # Errors
/// [`Error::InvalidWeight`] for `g_rc <= 0`; others from [`lqr`].
pub fn design(params: &SegwayParams, model: SegwayModel, g_rc: f64) -> Result<SegwayDesign, Error> {
    let (a, b) = params.linearise(model);
    let q = DMatrix::from_diagonal(&DVector::from_row_slice(&INNER_Q_DIAG));
    let inner = lqr(&a, &b, &q, &(DMatrix::identity(2, 2) * g_rc))?;
    let acl = &a - &b * &inner.gain;
    let mut c = DMatrix::zeros(2, 6);
    c[(0, 0)] = 1.0;
    c[(1, 2)] = 1.0;
    let closed_loop = StateSpace::new(acl, b.clone(), c, DMatrix::zeros(2, 2))?;
    Ok(SegwayDesign {
        a,
        b,
        inner,
        closed_loop,
    })
}

/// The SISO path used for the feasible regions of Figs. 4.7 / 4.17: common-mode
/// voltage (`u_L = u_R`) to cart displacement, on the longitudinal states
/// `[x, xdot, theta, thetadot]` (the yaw modes are not excited by a common-mode input).
///
/// # Errors
/// From [`StateSpace::new`].
pub fn cart_path(design: &SegwayDesign) -> Result<StateSpace, Error> {
    let a = design.closed_loop.a.view((0, 0), (4, 4)).into_owned();
    let b = DMatrix::from_fn(4, 1, |i, _| design.b[(i, 0)] + design.b[(i, 1)]);
    let c = DMatrix::from_row_slice(1, 4, &[1.0, 0.0, 0.0, 0.0]);
    StateSpace::new(a, b, c, DMatrix::zeros(1, 1))
}

/// LQR_d on the SPSHI-DT model of the inner closed loop (unit-height hold), `R_d = g_rd I`.
///
/// # Errors
/// From [`shi_c2d`] and [`dlqr`].
pub fn outer_design(
    design: &SegwayDesign,
    hold: Hold,
    period_s: f64,
    duty: f64,
    g_rd: f64,
) -> Result<LqrSolution, Error> {
    let dt = shi_c2d(
        &design.closed_loop,
        hold,
        period_s,
        duty,
        Amplitude::UnitHeight,
    )?;
    let qd = DMatrix::from_diagonal(&DVector::from_row_slice(&OUTER_Q_DIAG));
    dlqr(&dt.a, &dt.b, &qd, &(DMatrix::identity(2, 2) * g_rd))
}

/// Configuration of a Segway run. `Default`: G_Rc = 0.9, protocol over [`G_RD_SWEEP`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SegwayConfig {
    /// Plant parameters. Default [`SegwayParams::default`].
    pub params: SegwayParams,
    /// Design model. Default [`SegwayModel::Printed`] (the one that reproduces (4.35)).
    pub model: SegwayModel,
    /// Inner weight gain G_Rc. Default 0.9.
    pub g_rc: f64,
    /// Outer weight gains G_Rd, one protocol segment each after the inner-only one.
    /// Default [`G_RD_SWEEP`].
    pub g_rd: Vec<f64>,
    /// Outer hold. Default SPSHI.
    pub hold: Hold,
    /// Outer period \[s\]. Default 0.2.
    pub period_s: f64,
    /// Outer duty cycle. Default 0.2.
    pub duty: f64,
    /// Inner rate \[Hz\]. Default 100.
    pub inner_rate_hz: f64,
    /// Plant steps per inner tick. Default 10 (1 kHz).
    pub plant_substeps: usize,
    /// Segment length \[s\]. Default 30.
    pub segment_s: f64,
    /// IMU model. Default [`Mpu6050::default`].
    pub imu: Mpu6050,
    /// Complementary-filter time constant \[s\]. Default 0.49: the classic 0.98 / 0.02
    /// weights at 100 Hz (our reading of the thesis' "Ts = 0.02"; taken as a 0.02 s time
    /// constant the accelerometer dominates and the simulated loop chatters).
    pub cf_tau_s: f64,
    /// Encoder counts per wheel revolution; 0 disables quantisation. Default 1320.
    pub encoder_counts: f64,
    /// Cutoff of the wheel-velocity filters \[rad/s\]. Default 2π·10.
    pub velocity_cutoff_rad_s: f64,
    /// Motor voltage limit \[V\]. Default 12.
    pub voltage_limit_v: f64,
    /// Initial pitch \[rad\]. Default 2 deg.
    pub theta0_rad: f64,
    /// Noise seed. Default 6.
    pub seed: u64,
    /// Keep every n-th inner tick in the trace (0: none). Default 2.
    pub trace_decimation: usize,
    /// Inner ticks between a sensor reading and the motor command computed from it
    /// (the thesis' Wi-Fi round trip to Simulink; not modelled by default). Default 0.
    pub loop_delay_ticks: usize,
    /// Height convention of the applied SHI waveform (see
    /// [`crate::sim::sip::SipConfig::applied_amplitude`]). Default [`Amplitude::UnitArea`].
    #[serde(skip)]
    pub applied_amplitude: Amplitude,
    /// Record the controller's raw sensor readings and commands at every inner tick
    /// ([`SegwayRun::io`], for replaying an embedded controller). Needs encoder
    /// quantisation (`encoder_counts > 0`). Default false.
    pub record_io: bool,
}

/// The Segway controller's raw inputs and outputs at every inner tick of a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SegwayIo {
    /// Left and right wheel encoder counts.
    pub counts: Vec<[i64; 2]>,
    /// IMU readings `[gyro rad/s, ax m/s², az m/s²]`.
    pub imu: Vec<[f64; 3]>,
    /// Saturated motor commands `[u_L, u_R]` \[V\] computed from that tick's readings.
    pub commands: Vec<[f64; 2]>,
    /// Outer-loop gains (2 × 6 rows) of each outer segment, in protocol order.
    pub outer_gains: Vec<[[f64; 6]; 2]>,
}

impl Default for SegwayConfig {
    fn default() -> Self {
        Self {
            params: SegwayParams::default(),
            model: SegwayModel::Printed,
            g_rc: 0.9,
            g_rd: G_RD_SWEEP.to_vec(),
            hold: Hold::Spshi,
            period_s: 0.2,
            duty: 0.2,
            inner_rate_hz: 100.0,
            plant_substeps: 10,
            segment_s: 30.0,
            imu: Mpu6050::default(),
            cf_tau_s: 0.49,
            encoder_counts: ENCODER_COUNTS_PER_REV,
            velocity_cutoff_rad_s: 2.0 * std::f64::consts::PI * 10.0,
            voltage_limit_v: VOLTAGE_LIMIT_V,
            theta0_rad: 2f64.to_radians(),
            seed: 6,
            trace_decimation: 2,
            applied_amplitude: Amplitude::UnitArea,
            loop_delay_ticks: 0,
            record_io: false,
        }
    }
}

/// Result of a Segway run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SegwayRun {
    /// LQR_c gain (2 × 6, rows).
    pub inner_gain: Vec<Vec<f64>>,
    /// Segments: inner loop only, then one per G_Rd.
    pub segments: Vec<Segment>,
    /// Best reduction of |x|avg against the inner-loop-only segment \[%\].
    pub best_reduction_pct: f64,
    /// Whether the robot stayed up and bounded for the whole run.
    pub stable: bool,
    /// Decimated time series.
    #[serde(skip)]
    pub trace: Trace,
    /// Controller input/output per inner tick when [`SegwayConfig::record_io`] is set.
    #[serde(skip)]
    pub io: Option<SegwayIo>,
}

fn check(cfg: &SegwayConfig) -> Result<(), Error> {
    let bad = |what: String| Err(Error::InvalidSimParameter { what });
    if !(cfg.g_rc > 0.0 && cfg.g_rc.is_finite()) {
        return bad(format!("G_Rc must be positive, got {}", cfg.g_rc));
    }
    if let Some(g) = cfg.g_rd.iter().find(|g| !(**g > 0.0 && g.is_finite())) {
        return bad(format!("G_Rd must be positive, got {g}"));
    }
    if !(cfg.inner_rate_hz > 0.0 && cfg.inner_rate_hz.is_finite()) || cfg.plant_substeps == 0 {
        return bad("inner rate must be positive and substeps >= 1".into());
    }
    if !(cfg.segment_s > 0.0 && cfg.segment_s <= 1e4) {
        return bad(format!(
            "segment length must be in (0, 10000] s, got {}",
            cfg.segment_s
        ));
    }
    let ticks = cfg.period_s * cfg.inner_rate_hz;
    if !(ticks.is_finite() && ticks >= 1.0 && (ticks - ticks.round()).abs() < 1e-6) {
        return bad(format!(
            "outer period {} s must be a whole number of inner ticks",
            cfg.period_s
        ));
    }
    if cfg.loop_delay_ticks > MAX_DELAY_TICKS {
        return bad(format!(
            "loop delay must be at most {MAX_DELAY_TICKS} ticks"
        ));
    }
    let positive = |v: f64| v > 0.0 && v.is_finite();
    if !positive(cfg.cf_tau_s)
        || !positive(cfg.voltage_limit_v)
        || cfg.encoder_counts.is_nan()
        || cfg.encoder_counts < 0.0
    {
        return bad("filter constant, voltage limit and encoder counts must be positive".into());
    }
    if cfg.record_io && cfg.encoder_counts == 0.0 {
        return bad("recording the controller I/O needs encoder quantisation (counts > 0)".into());
    }
    Ok(())
}

/// The controller and plant state of one run (so segments can continue it).
struct Loop<'a> {
    cfg: &'a SegwayConfig,
    k: [[f64; 6]; 2],
    s: [f64; 6],
    u: [f64; 2],
    rng: ChaCha8Rng,
    cf: ComplementaryFilter,
    dx: FilteredDerivative,
    dphi: FilteredDerivative,
    wk: [f64; 2],
    tick: usize,
    stable: bool,
    /// Commands in flight when `loop_delay_ticks > 0` (oldest first).
    pending: std::collections::VecDeque<[f64; 2]>,
    /// Recorded controller I/O ([`SegwayConfig::record_io`]).
    io: Option<SegwayIo>,
}

impl<'a> Loop<'a> {
    fn new(cfg: &'a SegwayConfig, k: [[f64; 6]; 2]) -> Self {
        let ts = 1.0 / cfg.inner_rate_hz;
        Self {
            cfg,
            k,
            s: [0.0, 0.0, cfg.theta0_rad, 0.0, 0.0, 0.0],
            u: [0.0; 2],
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cf: ComplementaryFilter::new(cfg.cf_tau_s, ts, cfg.theta0_rad),
            dx: FilteredDerivative::new(cfg.velocity_cutoff_rad_s, ts, 0.0),
            dphi: FilteredDerivative::new(cfg.velocity_cutoff_rad_s, ts, 0.0),
            wk: [0.0; 2],
            tick: 0,
            stable: true,
            pending: std::collections::VecDeque::from(vec![[0.0; 2]; cfg.loop_delay_ticks]),
            io: cfg.record_io.then(SegwayIo::default),
        }
    }

    /// Runs `ticks` inner ticks with the outer loop `outer`; returns the segment samples.
    fn run(
        &mut self,
        ticks: usize,
        outer: Option<&([[f64; 6]; 2], HoldShape)>,
        label: String,
        duty: Option<f64>,
        gain_rd: Option<f64>,
        trace: &mut Trace,
    ) -> Segment {
        let cfg = self.cfg;
        let p = &cfg.params;
        let ts = 1.0 / cfg.inner_rate_hz;
        let h = ts / cfg.plant_substeps as f64;
        let ticks_per_outer = (cfg.period_s * cfg.inner_rate_hz).round() as usize;
        let enc_res = if cfg.encoder_counts > 0.0 {
            std::f64::consts::TAU / cfg.encoder_counts
        } else {
            0.0
        };
        let (mut xs, mut us, mut ws, mut ths) = (
            Vec::with_capacity(ticks),
            Vec::with_capacity(ticks),
            Vec::with_capacity(ticks),
            Vec::with_capacity(ticks),
        );
        for i in 0..ticks {
            let s = self.s;
            // Sensors.
            let wl = quantise((s[0] + p.h_m * s[4]) / p.r_m, enc_res);
            let wr = quantise((s[0] - p.h_m * s[4]) / p.r_m, enc_res);
            let x_hat = p.r_m * (wl + wr) / 2.0;
            let phi_hat = p.r_m * (wl - wr) / (2.0 * p.h_m);
            let accel = p.derivative(&s, self.u)[1];
            let imu = cfg.imu.read(&mut self.rng, s[2], s[3], accel, p.g_m_s2);
            let theta_hat = self.cf.update(&imu);
            let est = [
                x_hat,
                self.dx.update(x_hat),
                theta_hat,
                imu.gyro_rad_s,
                phi_hat,
                self.dphi.update(phi_hat),
            ];
            // Control.
            let w = match outer {
                Some((kd, shape)) => {
                    let phase = self.tick % ticks_per_outer;
                    if phase == 0 {
                        self.wk = [-dot6(&kd[0], &est), -dot6(&kd[1], &est)];
                    }
                    let tau0 = phase as f64 * ts;
                    let hval = hold_tick_average(shape, tau0, tau0 + ts);
                    [self.wk[0] * hval, self.wk[1] * hval]
                }
                None => [0.0; 2],
            };
            let mut command = [0.0; 2];
            for ((u, k), w) in command.iter_mut().zip(&self.k).zip(w) {
                *u = saturate(-dot6(k, &est) + w, cfg.voltage_limit_v);
            }
            if let Some(io) = &mut self.io {
                // wl, wr are whole multiples of the encoder resolution.
                io.counts
                    .push([(wl / enc_res).round() as i64, (wr / enc_res).round() as i64]);
                io.imu.push([imu.gyro_rad_s, imu.ax_m_s2, imu.az_m_s2]);
                io.commands.push(command);
            }
            self.pending.push_back(command);
            self.u = self.pending.pop_front().unwrap_or(command);
            // Plant.
            for _ in 0..cfg.plant_substeps {
                self.s = rk4(p, &self.s, self.u, h);
            }
            if self.s[2].abs() > FALLEN_RAD
                || self.s[0].abs() > RUNAWAY_M
                || !self.s.iter().all(|v| v.is_finite())
            {
                self.stable = false;
            }
            xs.push(self.s[0]);
            us.push(0.5 * (self.u[0].abs() + self.u[1].abs()));
            ws.push(0.5 * (w[0].abs() + w[1].abs()));
            ths.push(self.s[2]);
            if cfg.trace_decimation > 0 && i % cfg.trace_decimation == 0 {
                trace.t_s.push(self.tick as f64 * ts);
                trace.x_m.push(self.s[0]);
                trace.angle_rad.push(self.s[2]);
                trace.u_v.push(self.u[0]);
                trace.w_v.push(w[0]);
            }
            self.tick += 1;
            if !self.stable {
                break;
            }
        }
        let mut seg = segment_stats(label, duty, &xs, &us, &ws);
        seg.angle_abs_avg_deg = crate::sim::mean_abs(&ths).to_degrees();
        seg.gain_rd = gain_rd;
        if !self.stable {
            seg.x_abs_avg_mm = f64::INFINITY;
        }
        seg
    }
}

fn dot6(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn rk4(p: &SegwayParams, s: &[f64; 6], u: [f64; 2], h: f64) -> [f64; 6] {
    let add = |s: &[f64; 6], d: &[f64; 6], k: f64| -> [f64; 6] {
        std::array::from_fn(|i| s[i] + k * d[i])
    };
    let k1 = p.derivative(s, u);
    let k2 = p.derivative(&add(s, &k1, h / 2.0), u);
    let k3 = p.derivative(&add(s, &k2, h / 2.0), u);
    let k4 = p.derivative(&add(s, &k3, h), u);
    std::array::from_fn(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

fn gain_rows(k: &DMatrix<f64>) -> [[f64; 6]; 2] {
    std::array::from_fn(|r| std::array::from_fn(|c| k[(r, c)]))
}

/// Runs the protocol: inner loop only, then one segment per `cfg.g_rd`, continuing
/// the same trajectory (Fig. 4.19).
///
/// # Errors
/// [`Error::InvalidSimParameter`] and the design errors.
pub fn simulate(cfg: &SegwayConfig) -> Result<SegwayRun, Error> {
    check(cfg)?;
    let d = design(&cfg.params, cfg.model, cfg.g_rc)?;
    let shape = cfg
        .hold
        .shape(cfg.period_s, cfg.duty, cfg.applied_amplitude)?;
    let outers = cfg
        .g_rd
        .iter()
        .map(|&g| {
            Ok((
                gain_rows(&outer_design(&d, cfg.hold, cfg.period_s, cfg.duty, g)?.gain),
                shape,
            ))
        })
        .collect::<Result<Vec<_>, Error>>()?;
    let ticks = (cfg.segment_s * cfg.inner_rate_hz).round() as usize;
    let mut lp = Loop::new(cfg, gain_rows(&d.inner.gain));
    let mut trace = Trace::default();
    if let Some(io) = &mut lp.io {
        io.outer_gains = outers.iter().map(|(kd, _)| *kd).collect();
    }
    let mut segments = vec![lp.run(ticks, None, "inner-loop".into(), None, None, &mut trace)];
    for (g, outer) in cfg.g_rd.iter().zip(&outers) {
        if !lp.stable {
            break;
        }
        segments.push(lp.run(
            ticks,
            Some(outer),
            format!("G_Rd={g}"),
            Some(cfg.duty),
            Some(*g),
            &mut trace,
        ));
    }
    Ok(SegwayRun {
        inner_gain: (0..2)
            .map(|r| d.inner.gain.row(r).iter().copied().collect())
            .collect(),
        best_reduction_pct: best_reduction(&segments),
        stable: lp.stable,
        segments,
        trace,
        io: lp.io,
    })
}

fn best_reduction(segments: &[Segment]) -> f64 {
    let Some(base) = segments.first().map(|s| s.x_abs_avg_mm) else {
        return 0.0;
    };
    let best = segments[1..]
        .iter()
        .filter(|s| s.x_abs_avg_mm.is_finite())
        .map(|s| 100.0 * (1.0 - s.x_abs_avg_mm / base))
        .fold(f64::NEG_INFINITY, f64::max);
    if best.is_finite() { best } else { 0.0 }
}

/// One cell of the tuning sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TuneCell {
    /// Inner gain G_Rc.
    pub g_rc: f64,
    /// Outer gain G_Rd (`None`: inner loop only).
    pub g_rd: Option<f64>,
    /// Stayed up and bounded.
    pub stable: bool,
    /// Statistics of the run (after the first `settle_s`).
    pub segment: Segment,
}

/// The G_Rc × G_Rd sweep (Tables 4.2-4.4): every cell an independent run of
/// `cfg.segment_s` from the same initial state, run in parallel (rayon). `progress` is
/// called once per finished cell (from worker threads).
///
/// # Errors
/// As [`simulate`]; a G_Rc whose LQR fails is an error.
pub fn tune(
    cfg: &SegwayConfig,
    g_rc: &[f64],
    g_rd: &[f64],
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<TuneCell>, Error> {
    check(cfg)?;
    if let Some(g) = g_rc
        .iter()
        .chain(g_rd)
        .find(|g| !(**g > 0.0 && g.is_finite()))
    {
        return Err(Error::InvalidSimParameter {
            what: format!("G_Rc and G_Rd must be positive, got {g}"),
        });
    }
    let mut jobs = Vec::new();
    for &gc in g_rc {
        jobs.push((gc, None));
        for &gd in g_rd {
            jobs.push((gc, Some(gd)));
        }
    }
    jobs.par_iter()
        .map(|&(gc, gd)| {
            let c = SegwayConfig {
                g_rc: gc,
                trace_decimation: 0,
                ..cfg.clone()
            };
            check(&c)?;
            let d = design(&c.params, c.model, gc)?;
            let ticks = (c.segment_s * c.inner_rate_hz).round() as usize;
            let mut lp = Loop::new(&c, gain_rows(&d.inner.gain));
            let mut trace = Trace::default();
            let seg = match gd {
                None => lp.run(ticks, None, format!("G_Rc={gc}"), None, None, &mut trace),
                Some(g) => {
                    let kd = gain_rows(&outer_design(&d, c.hold, c.period_s, c.duty, g)?.gain);
                    let shape = c.hold.shape(c.period_s, c.duty, c.applied_amplitude)?;
                    lp.run(
                        ticks,
                        Some(&(kd, shape)),
                        format!("G_Rc={gc} G_Rd={g}"),
                        Some(c.duty),
                        Some(g),
                        &mut trace,
                    )
                }
            };
            progress();
            Ok(TuneCell {
                g_rc: gc,
                g_rd: gd,
                stable: lp.stable,
                segment: seg,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn inner_gain_matches_printed_kci() -> Result<(), Error> {
        let d = design(&SegwayParams::default(), SegwayModel::Printed, 1.0)?;
        // (4.35), row 1; row 2 mirrors the yaw entries (the printed row 2's "+2.24" is a
        // sign misprint: the yaw gains of the two wheels must be opposite).
        let printed = [-7.07, -9.49, -14.64, -0.91, 2.24, 0.08];
        for (j, v) in printed.iter().enumerate() {
            assert_abs_diff_eq!(d.inner.gain[(0, j)], *v, epsilon = 6e-3);
            let mirrored = if j >= 4 { -v } else { *v };
            assert_abs_diff_eq!(d.inner.gain[(1, j)], mirrored, epsilon = 6e-3);
        }
        Ok(())
    }

    #[test]
    fn protocol_is_stable_and_outer_effort_falls_with_g_rd() -> Result<(), Error> {
        let run = simulate(&SegwayConfig::default())?;
        assert!(run.stable);
        assert_eq!(run.segments.len(), 1 + G_RD_SWEEP.len());
        // Table 4.4's trend: |w|avg falls as G_Rd grows (0.047 -> 0.023 V there).
        let w: Vec<f64> = run.segments[1..].iter().map(|s| s.w_abs_avg_v).collect();
        assert!(w.windows(2).all(|p| p[1] < p[0]), "{w:?}");
        assert_eq!(run.segments[0].w_abs_avg_v, 0.0);
        // ... and |x|avg is smallest at the smallest G_Rd, below the inner loop's.
        assert!(run.best_reduction_pct > 15.0, "{:?}", run.segments);
        assert!(run.segments[1].x_abs_avg_mm < run.segments[5].x_abs_avg_mm);
        Ok(())
    }

    #[test]
    fn accelerometer_dominated_filter_makes_the_loop_chatter() -> Result<(), Error> {
        // Reading the thesis' "Ts = 0.02 s" as the filter time constant: the cart
        // acceleration leaks into the pitch estimate and the motors chatter near 10 V.
        let cfg = SegwayConfig {
            cf_tau_s: 0.02,
            g_rd: vec![],
            segment_s: 10.0,
            ..SegwayConfig::default()
        };
        assert!(simulate(&cfg)?.segments[0].u_abs_avg_v > 5.0);
        Ok(())
    }

    #[test]
    fn sweep_covers_every_cell() -> Result<(), Error> {
        let cfg = SegwayConfig {
            segment_s: 5.0,
            ..SegwayConfig::default()
        };
        let count = std::sync::atomic::AtomicUsize::new(0);
        let cells = tune(&cfg, &[0.8, 1.0], &[0.3, 1.1], &|| {
            count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })?;
        assert_eq!(cells.len(), 6);
        assert_eq!(count.into_inner(), 6);
        assert!(cells.iter().all(|c| c.stable));
        assert!(matches!(
            tune(&cfg, &[-1.0], &[0.3], &|| {}),
            Err(Error::InvalidSimParameter { .. })
        ));
        Ok(())
    }

    #[test]
    fn fig_4_17_smallest_periods_order() -> Result<(), Error> {
        use crate::region::{Grid, RegionConfig, feasible_region};
        // Thesis: 0.1136, 0.1162, 0.1184 s for G_Rc = 0.8, 0.9, 1.0; here 3.7 % lower
        // (0.1094, 0.1118, 0.1141), same order and spacing (REPRODUCTION.md).
        let mut prev = 0.0;
        for (g, expect) in [(0.8, 0.1094), (0.9, 0.1118), (1.0, 0.1141)] {
            let d = design(&SegwayParams::default(), SegwayModel::Printed, g)?;
            let cfg = RegionConfig::new(
                Hold::Spshi,
                Grid::new(0.01, 1.0, 100),
                Grid::new(0.01, 1.0, 100),
            );
            let r = feasible_region(&cart_path(&d)?, &cfg)?;
            let min = r
                .smallest_period_by_duty
                .iter()
                .flatten()
                .fold(f64::MAX, |a, b| a.min(*b));
            assert_abs_diff_eq!(min, expect, epsilon = 1e-3);
            assert!(min > prev);
            prev = min;
        }
        Ok(())
    }

    #[test]
    fn loop_delay_destabilises() -> Result<(), Error> {
        // No delay: every G_Rc of the sweep is stable in simulation (unlike Table 4.2);
        // a 50 ms sensor-to-motor delay destabilises all of them.
        let cfg = SegwayConfig {
            segment_s: 15.0,
            ..SegwayConfig::default()
        };
        assert!(
            tune(&cfg, &G_RC_SWEEP, &[], &|| {})?
                .iter()
                .all(|c| c.stable)
        );
        let delayed = SegwayConfig {
            loop_delay_ticks: 5,
            ..cfg
        };
        assert!(
            tune(&delayed, &G_RC_SWEEP, &[], &|| {})?
                .iter()
                .all(|c| !c.stable)
        );
        Ok(())
    }
}
