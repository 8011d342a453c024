//! The SIP dual-loop experiment of chapter 3: inner LQR at 500 Hz, outer SHI-DLQR at
//! delta = 0.3/0.4 s, and the 300 s protocol of section 3.4.2.
//!
//! # Signal path (per inner tick, 500 Hz)
//! encoders (0.023 mm, 0.018 deg) → filtered-derivative velocities → inner `v = −K x̂`
//! (+ outer `w`) → ±10 V saturation → nonlinear plant (3.26, 3.34, 3.29) integrated by
//! RK4 at 1 kHz with Coulomb sticking resolved exactly at each step.
//! The outer loop samples `x̂` every `delta`, computes `w_k = −K_d x̂_k` on the SHI-DT
//! model of the inner closed loop, and the inner ticks carry `w_k h(tau)` (tick-averaged,
//! see [`hold_tick_average`]).

use nalgebra::{DMatrix, DVector};

use crate::Error;
use crate::discretize::shi_c2d;
use crate::hold::{Amplitude, Hold, HoldShape};
use crate::lqr::{LqrSolution, dlqr, lqr};
use crate::lti::StateSpace;
use crate::region::{Grid, Region, RegionConfig, StructuralZero, feasible_region};
use crate::sim::pendulum::{FrictionModel, InputModel, SipParams};
use crate::sim::sensors::{FilteredDerivative, hold_tick_average, quantise, saturate};
use crate::sim::{Segment, Trace, segment_stats};

/// Inner-loop weights `Q = diag(35, 350, 0.1, 0.1)` (Quanser's design, section 3.3.1).
pub const INNER_Q_DIAG: [f64; 4] = [35.0, 350.0, 0.1, 0.1];
/// Inner-loop input weight `R = 0.02`.
pub const INNER_R: f64 = 0.02;
/// Outer-loop weights `Q_d = diag(10, 1000, 1, 1)` (section 3.3.3).
pub const OUTER_Q_DIAG: [f64; 4] = [10.0, 1000.0, 1.0, 1.0];
/// Outer-loop input weight `R_d = 0.02`.
pub const OUTER_R: f64 = 0.02;
/// Cart encoder resolution \[m\] (US Digital E2, section 3.4.1).
pub const CART_ENCODER_M: f64 = 0.023e-3;
/// Pendulum encoder resolution \[rad\] (0.018 deg).
pub const PENDULUM_ENCODER_RAD: f64 = 0.018 * std::f64::consts::PI / 180.0;
/// Coulomb friction coefficient fitted so that the simulated inner-loop-only segment
/// has Table 3.2's |x|avg (16.1 mm vs 16.44 mm): the thesis' 1.45 in
/// `mu (Mc + Mp) g` is a 16.6 N friction force the ±10 V motor cannot overcome.
pub const CALIBRATED_MU: f64 = 0.13;
/// The duty cycles of the 300 s protocol after the inner-loop-only segment.
pub const PROTOCOL_DUTIES: [f64; 5] = [0.2, 0.4, 0.6, 0.8, 1.0];

/// The inner-loop design: linear voltage-input model, LQR and closed loop (3.39).
#[derive(Debug, Clone)]
pub struct SipDesign {
    /// Voltage-input `A` of the linearisation.
    pub a: DMatrix<f64>,
    /// Voltage-input `B` \[per volt\].
    pub b: DMatrix<f64>,
    /// The inner LQR (`u = −K x`; the thesis prints `−K`).
    pub inner: LqrSolution,
    /// The stabilised plant (3.39): `A − B K`, `B`, outputs `[x_c, alpha]`.
    pub closed_loop: StateSpace,
}

impl SipDesign {
    /// −3 dB bandwidths \[Hz\] of the stabilised plant's cart and angle paths
    /// ([`crate::sim::bandwidth_hz`]).
    pub fn bandwidths_hz(&self) -> [Option<f64>; 2] {
        std::array::from_fn(|k| {
            let c = self.closed_loop.c.rows(k, 1).into_owned();
            crate::sim::bandwidth_hz(&self.closed_loop.a, &self.b, &c)
        })
    }
}

/// Designs the inner loop of section 3.3.1 for `params` with `Q = diag(q_diag)`, `R = r`.
///
/// # Errors
/// From [`lqr`] and [`StateSpace::new`].
pub fn design(params: &SipParams, q_diag: [f64; 4], r: f64) -> Result<SipDesign, Error> {
    let (a, b) = params.linearise(InputModel::Voltage);
    let q = DMatrix::from_diagonal(&DVector::from_row_slice(&q_diag));
    let inner = lqr(&a, &b, &q, &DMatrix::from_element(1, 1, r))?;
    let acl = &a - &b * &inner.gain;
    #[rustfmt::skip]
    let c = DMatrix::from_row_slice(2, 4, &[
        1.0, 0.0, 0.0, 0.0,
        0.0, 1.0, 0.0, 0.0,
    ]);
    let closed_loop = StateSpace::new(acl, b.clone(), c, DMatrix::zeros(2, 1))?;
    Ok(SipDesign {
        a,
        b,
        inner,
        closed_loop,
    })
}

/// The outer DLQR of section 3.3.3 on the SHI-DT model (unit-height hold, (2.12)-(2.13),
/// which is what reproduces the printed `K_d`).
///
/// # Errors
/// From [`shi_c2d`] (period/duty) and [`dlqr`].
pub fn outer_design(
    design: &SipDesign,
    hold: Hold,
    period_s: f64,
    duty: f64,
    qd_diag: [f64; 4],
    rd: f64,
) -> Result<LqrSolution, Error> {
    let dt = shi_c2d(
        &design.closed_loop,
        hold,
        period_s,
        duty,
        Amplitude::UnitHeight,
    )?;
    let qd = DMatrix::from_diagonal(&DVector::from_row_slice(&qd_diag));
    dlqr(&dt.a, &dt.b, &qd, &DMatrix::from_element(1, 1, rd))
}

/// Configuration of a SIP protocol run. `Default` is the thesis' SPSHI, delta = 0.3 s case.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SipConfig {
    /// Plant parameters. Default [`SipParams::default`] with `mu` = [`CALIBRATED_MU`].
    pub params: SipParams,
    /// Friction model. Default [`FrictionModel::Coulomb`].
    pub friction: FrictionModel,
    /// Outer hold. Default SPSHI.
    pub hold: Hold,
    /// Outer period delta \[s\]. Default 0.3.
    pub period_s: f64,
    /// Inner-loop rate \[Hz\]. Default 500.
    pub inner_rate_hz: f64,
    /// Plant integration steps per inner tick. Default 2 (1 kHz).
    pub plant_substeps: usize,
    /// Length of each protocol segment \[s\]. Default 50.
    pub segment_s: f64,
    /// Duty cycles of the dual-loop segments after the inner-loop-only one.
    /// Default [`PROTOCOL_DUTIES`].
    pub duties: Vec<f64>,
    /// Cart encoder resolution \[m\]; 0 disables. Default [`CART_ENCODER_M`].
    pub cart_resolution_m: f64,
    /// Pendulum encoder resolution \[rad\]; 0 disables. Default [`PENDULUM_ENCODER_RAD`].
    pub pendulum_resolution_rad: f64,
    /// Cutoff of the velocity filters \[rad/s\]. Default 2π·20.
    pub velocity_cutoff_rad_s: f64,
    /// Actuator saturation \[V\] (Q8-USB/VoltPAQ range). Default 10.
    pub voltage_limit_v: f64,
    /// Initial pendulum angle \[rad\]. Default 0.5 deg.
    pub alpha0_rad: f64,
    /// Outer weights. Default [`OUTER_Q_DIAG`], [`OUTER_R`].
    pub outer_q_diag: [f64; 4],
    /// Outer input weight. Default [`OUTER_R`].
    pub outer_r: f64,
    /// Keep every n-th inner tick in the returned trace (0: no trace). Default 10.
    pub trace_decimation: usize,
    /// Height convention of the SHI waveform actually applied. `K_d` is always designed
    /// on the unit-height DT model (2.12)-(2.13), which is what reproduces the printed
    /// `K_d`. Default [`Amplitude::UnitArea`]: the waveform of Table 2.1 (`1/p` for
    /// SPSHI, `2/p` for FTSHI), which reproduces Table 3.2's trends (REPRODUCTION.md);
    /// [`Amplitude::UnitHeight`] applies the waveform the design assumes.
    #[serde(skip)]
    pub applied_amplitude: Amplitude,
    /// Static over kinetic (Coulomb) friction of the cart, `F_s / F_c` (>= 1): a stuck
    /// cart breaks away only when the force on it exceeds `F_s`. Default 1 (the
    /// study's pure Coulomb model).
    pub static_friction_ratio: f64,
    /// Stribeck velocity \[m/s\]: the friction limit falls from `F_s` to `F_c` as
    /// `F_c + (F_s - F_c) exp(-(v/v_s)^2)`. 0: friction is `F_s` only while stuck.
    /// Default 0.
    pub stribeck_velocity_m_s: f64,
    /// Amplifier/motor dead zone \[V\]: commands below it give no force, larger ones
    /// lose it (`u - dz sgn u`). Default 0.
    pub dead_zone_v: f64,
    /// Record every inner tick's controller input (quantised encoder readings) and
    /// output (saturated voltage) in [`SipRun::io`], to replay them into another
    /// implementation of the controller (the embedded one). Default false.
    pub record_io: bool,
}

/// The controller's input and output at every inner tick of a run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ControllerIo {
    /// Quantised `[x_c, alpha]` readings \[m, rad\].
    pub measurements: Vec<[f64; 2]>,
    /// Saturated command \[V\].
    pub commands: Vec<f64>,
}

impl Default for SipConfig {
    fn default() -> Self {
        Self {
            params: SipParams {
                mu: CALIBRATED_MU,
                ..SipParams::default()
            },
            friction: FrictionModel::Coulomb,
            hold: Hold::Spshi,
            period_s: 0.3,
            inner_rate_hz: 500.0,
            plant_substeps: 2,
            segment_s: 50.0,
            duties: PROTOCOL_DUTIES.to_vec(),
            cart_resolution_m: CART_ENCODER_M,
            pendulum_resolution_rad: PENDULUM_ENCODER_RAD,
            velocity_cutoff_rad_s: 2.0 * std::f64::consts::PI * 20.0,
            voltage_limit_v: 10.0,
            alpha0_rad: 0.5f64.to_radians(),
            outer_q_diag: OUTER_Q_DIAG,
            outer_r: OUTER_R,
            trace_decimation: 10,
            applied_amplitude: Amplitude::UnitArea,
            static_friction_ratio: 1.0,
            stribeck_velocity_m_s: 0.0,
            dead_zone_v: 0.0,
            record_io: false,
        }
    }
}

/// Result of a protocol run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SipRun {
    /// Inner-loop gain `K` (`u = −K x`).
    pub inner_gain: Vec<f64>,
    /// Outer gains `K_d`, one per dual-loop segment.
    pub outer_gains: Vec<Vec<f64>>,
    /// Per-segment statistics (first: inner loop only).
    pub segments: Vec<Segment>,
    /// Best reduction of `|x|avg` against the inner-loop-only segment \[%\].
    pub best_reduction_pct: f64,
    /// Whether the pendulum stayed up (|alpha| < 45 deg) for the whole run.
    pub stayed_upright: bool,
    /// Decimated time series.
    #[serde(skip)]
    pub trace: Trace,
    /// Controller input/output per inner tick when [`SipConfig::record_io`] is set.
    #[serde(skip)]
    pub io: Option<ControllerIo>,
}

/// Upright test threshold \[rad\].
const FALLEN_RAD: f64 = std::f64::consts::FRAC_PI_4;

fn check_config(cfg: &SipConfig) -> Result<(), Error> {
    let bad = |what: String| Err(Error::InvalidSimParameter { what });
    if !(cfg.inner_rate_hz.is_finite() && cfg.inner_rate_hz > 0.0) {
        return bad(format!(
            "inner rate must be positive, got {}",
            cfg.inner_rate_hz
        ));
    }
    if cfg.plant_substeps == 0 {
        return bad("plant substeps must be at least 1".into());
    }
    if !(cfg.segment_s.is_finite() && cfg.segment_s > 0.0 && cfg.segment_s <= 1e4) {
        return bad(format!(
            "segment length must be in (0, 10000] s, got {}",
            cfg.segment_s
        ));
    }
    let ticks = cfg.period_s * cfg.inner_rate_hz;
    if !(ticks.is_finite() && ticks >= 1.0 && (ticks - ticks.round()).abs() < 1e-6) {
        return bad(format!(
            "outer period {} s must be a whole number (>= 1) of inner ticks of {} s",
            cfg.period_s,
            1.0 / cfg.inner_rate_hz
        ));
    }
    if !(cfg.voltage_limit_v.is_finite() && cfg.voltage_limit_v > 0.0) {
        return bad("voltage limit must be positive".into());
    }
    if !(cfg.velocity_cutoff_rad_s > 0.0 && cfg.velocity_cutoff_rad_s.is_finite()) {
        return bad("velocity filter cutoff must be positive".into());
    }
    if !(cfg.static_friction_ratio.is_finite() && cfg.static_friction_ratio >= 1.0) {
        return bad(format!(
            "static friction ratio must be >= 1, got {}",
            cfg.static_friction_ratio
        ));
    }
    if !(cfg.stribeck_velocity_m_s.is_finite() && cfg.stribeck_velocity_m_s >= 0.0) {
        return bad("Stribeck velocity must be >= 0".into());
    }
    if !(cfg.dead_zone_v.is_finite() && cfg.dead_zone_v >= 0.0) {
        return bad("dead zone must be >= 0".into());
    }
    if cfg.params.mu < 0.0 || !cfg.params.mu.is_finite() {
        return bad(format!(
            "friction coefficient must be >= 0, got {}",
            cfg.params.mu
        ));
    }
    Ok(())
}

/// Runs the protocol: a segment with the inner loop only, then one per duty cycle.
///
/// # Errors
/// [`Error::InvalidSimParameter`] for an unusable configuration, [`Error::InvalidDuty`]
/// and the design errors of [`design`] and [`outer_design`].
pub fn simulate(cfg: &SipConfig) -> Result<SipRun, Error> {
    check_config(cfg)?;
    let design = design(&cfg.params, INNER_Q_DIAG, INNER_R)?;
    let k: [f64; 4] = std::array::from_fn(|i| design.inner.gain[(0, i)]);
    let mut outer: Vec<([f64; 4], HoldShape)> = Vec::new();
    for &duty in &cfg.duties {
        let kd = outer_design(
            &design,
            cfg.hold,
            cfg.period_s,
            duty,
            cfg.outer_q_diag,
            cfg.outer_r,
        )?;
        let shape = cfg.hold.shape(cfg.period_s, duty, cfg.applied_amplitude)?;
        outer.push((std::array::from_fn(|i| kd.gain[(0, i)]), shape));
    }
    let ts = 1.0 / cfg.inner_rate_hz;
    let h = ts / cfg.plant_substeps as f64;
    let ticks_per_segment = (cfg.segment_s * cfg.inner_rate_hz).round() as usize;
    let ticks_per_outer = (cfg.period_s * cfg.inner_rate_hz).round() as usize;
    let p = &cfg.params;
    let mut plant = PlantState::new([0.0, cfg.alpha0_rad, 0.0, 0.0]);
    let stick = StickSlip {
        static_ratio: cfg.static_friction_ratio,
        stribeck_m_s: cfg.stribeck_velocity_m_s,
    };
    let mut dx = FilteredDerivative::new(cfg.velocity_cutoff_rad_s, ts, 0.0);
    let mut da = FilteredDerivative::new(
        cfg.velocity_cutoff_rad_s,
        ts,
        quantise(cfg.alpha0_rad, cfg.pendulum_resolution_rad),
    );
    let mut trace = Trace::default();
    let mut x_series = Vec::with_capacity(ticks_per_segment);
    let mut u_series = Vec::with_capacity(ticks_per_segment);
    let mut w_series = Vec::with_capacity(ticks_per_segment);
    let mut a_series = Vec::with_capacity(ticks_per_segment);
    let mut segments = Vec::new();
    let mut upright = true;
    let mut wk = 0.0;
    let mut io = cfg.record_io.then(ControllerIo::default);
    for seg in 0..=outer.len() {
        x_series.clear();
        u_series.clear();
        w_series.clear();
        a_series.clear();
        let active = if seg == 0 {
            None
        } else {
            Some(&outer[seg - 1])
        };
        for i in 0..ticks_per_segment {
            let t = (seg * ticks_per_segment + i) as f64 * ts;
            let xm = quantise(plant.s[0], cfg.cart_resolution_m);
            let am = quantise(plant.s[1], cfg.pendulum_resolution_rad);
            let est = [xm, am, dx.update(xm), da.update(am)];
            let v = -dot(&k, &est);
            let w = match active {
                Some((kd, shape)) => {
                    let phase = i % ticks_per_outer;
                    if phase == 0 {
                        wk = -dot(kd, &est);
                    }
                    let tau0 = phase as f64 * ts;
                    wk * hold_tick_average(shape, tau0, tau0 + ts)
                }
                None => 0.0,
            };
            let u = saturate(v + w, cfg.voltage_limit_v);
            let u_motor = if u.abs() <= cfg.dead_zone_v {
                0.0
            } else {
                u - cfg.dead_zone_v * u.signum()
            };
            if let Some(io) = io.as_mut() {
                io.measurements.push([xm, am]);
                io.commands.push(u);
            }
            for _ in 0..cfg.plant_substeps {
                plant.step(p, cfg.friction, &stick, u_motor, h);
            }
            if plant.s[1].abs() > FALLEN_RAD || !plant.s.iter().all(|v| v.is_finite()) {
                upright = false;
            }
            x_series.push(plant.s[0]);
            u_series.push(u);
            w_series.push(w);
            a_series.push(plant.s[1]);
            if cfg.trace_decimation > 0 && i % cfg.trace_decimation == 0 {
                trace.t_s.push(t);
                trace.x_m.push(plant.s[0]);
                trace.angle_rad.push(plant.s[1]);
                trace.u_v.push(u);
                trace.w_v.push(w);
            }
        }
        let (label, duty) = if seg == 0 {
            ("inner-loop".to_string(), None)
        } else {
            (
                format!("{} p={}", cfg.hold.name(), cfg.duties[seg - 1]),
                Some(cfg.duties[seg - 1]),
            )
        };
        let mut segment = segment_stats(label, duty, &x_series, &u_series, &w_series);
        segment.angle_abs_avg_deg = crate::sim::mean_abs(&a_series).to_degrees();
        segments.push(segment);
    }
    let base = segments[0].x_abs_avg_mm;
    let best = segments[1..]
        .iter()
        .map(|s| 100.0 * (1.0 - s.x_abs_avg_mm / base))
        .fold(f64::NEG_INFINITY, f64::max);
    Ok(SipRun {
        inner_gain: k.to_vec(),
        outer_gains: outer.iter().map(|(kd, _)| kd.to_vec()).collect(),
        segments,
        best_reduction_pct: if best.is_finite() { best } else { 0.0 },
        stayed_upright: upright,
        trace,
        io,
    })
}

/// Runs several protocols in parallel (rayon), e.g. the four cases of Table 3.2.
///
/// # Errors
/// The first error of any run.
pub fn simulate_many(configs: &[SipConfig]) -> Result<Vec<SipRun>, Error> {
    use rayon::prelude::*;
    configs.par_iter().map(simulate).collect()
}

fn dot(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Below this cart speed \[m/s\] the cart counts as stuck (the sticking impulse
/// leaves the velocity at zero up to rounding).
const STUCK_M_S: f64 = 1e-12;

/// Stiction and Stribeck parameters of the cart friction.
#[derive(Debug, Clone, Copy)]
struct StickSlip {
    static_ratio: f64,
    stribeck_m_s: f64,
}

impl StickSlip {
    /// The friction limit as a multiple of `F_c` at cart speed `v` (start of the step).
    fn limit(&self, v: f64) -> f64 {
        if self.static_ratio <= 1.0 {
            1.0
        } else if self.stribeck_m_s > 0.0 {
            1.0 + (self.static_ratio - 1.0) * (-(v / self.stribeck_m_s).powi(2)).exp()
        } else if v.abs() < STUCK_M_S {
            self.static_ratio
        } else {
            1.0
        }
    }
}

/// The integrated plant state with the friction handling.
#[derive(Debug, Clone, Copy)]
struct PlantState {
    s: [f64; 4],
}

impl PlantState {
    fn new(s: [f64; 4]) -> Self {
        Self { s }
    }

    /// One step of length `h`: RK4 on the smooth dynamics, then the Coulomb friction
    /// impulse over the step, chosen in `[−F_c h, F_c h]` so that the cart stops exactly
    /// when the friction can hold it (Moreau's time-stepping; no chattering, no
    /// regularisation stiffness).
    fn step(&mut self, p: &SipParams, friction: FrictionModel, stick: &StickSlip, u: f64, h: f64) {
        let viscous = match friction {
            FrictionModel::ViscousAsPrinted => p.coulomb_force_n(),
            _ => 0.0,
        };
        let f = |s: &[f64; 4]| p.derivative(s, u, viscous * s[2]);
        let s0 = self.s;
        let k1 = f(&s0);
        let k2 = f(&add(&s0, &k1, h / 2.0));
        let k3 = f(&add(&s0, &k2, h / 2.0));
        let k4 = f(&add(&s0, &k3, h));
        let mut s: [f64; 4] =
            std::array::from_fn(|i| s0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        if friction == FrictionModel::Coulomb {
            let fc = p.coulomb_force_n() * stick.limit(s0[2]);
            let cx = p.cart_compliance_per_kg(s[1]);
            let ca = p.pendulum_coupling_per_kg_m(s[1]);
            let v_free = s[2];
            let max_impulse = fc * h;
            let impulse = if v_free.abs() <= cx * max_impulse {
                v_free / cx
            } else {
                max_impulse * v_free.signum()
            };
            s[2] -= impulse * cx;
            s[3] -= impulse * ca;
            s[0] -= impulse * cx * h;
            s[1] -= impulse * ca * h;
        }
        self.s = s;
    }
}

fn add(s: &[f64; 4], d: &[f64; 4], h: f64) -> [f64; 4] {
    std::array::from_fn(|i| s[i] + h * d[i])
}

/// The p-delta feasible region of the stabilised SIP for both outputs (Fig. 3.6).
#[derive(Debug, Clone, serde::Serialize)]
pub struct SipRegion {
    /// Region of the cart-displacement path.
    pub cart: Region,
    /// Region of the pendulum-angle path.
    pub angle: Region,
    /// Both paths minimum phase: the grid and its refined boundaries (see [`region`]).
    pub both: Region,
}

/// Feasible regions of [`SipDesign::closed_loop`] for one hold, per output and for both
/// (Fig. 3.6: "the SHI parameter selection should be based on both transfer functions").
///
/// The combined `smallest_period_by_duty` is the lowest point of the intersection of
/// the two outputs' refined period intervals; the combined `largest_duty_by_period` is
/// the smaller of the two outputs' values (exact when, at a given period, each output's
/// feasible duties form an interval reaching down to the grid's lowest duty, as here).
///
/// Uses the study's convention for Fig. 3.6, [`StructuralZero::FactorOut`]: the
/// angle path's DC gain is 0, so under a constant hold (SPSHI at p = 1, the ZOH
/// line) its DT system has a zero exactly at z = 1 for every period; that zero is
/// divided out, and the remaining zeros make the ZOH line start at 0.89 s as in the
/// thesis. (With [`StructuralZero::Count`] the angle path's ZOH line is empty.)
///
/// # Errors
/// From [`feasible_region`].
pub fn region(
    design: &SipDesign,
    hold: Hold,
    duty: Grid,
    period_s: Grid,
) -> Result<SipRegion, Error> {
    let cfg = RegionConfig {
        structural_zero: StructuralZero::FactorOut,
        ..RegionConfig::new(hold, duty, period_s)
    };
    let cart = feasible_region(&design.closed_loop.select_output(0)?, &cfg)?;
    let angle = feasible_region(&design.closed_loop.select_output(1)?, &cfg)?;
    let both = intersect_regions(&cart, &angle);
    Ok(SipRegion { cart, angle, both })
}

/// The intersection of two regions on the same grid (see [`region`] for the boundaries).
pub fn intersect_regions(a: &Region, b: &Region) -> Region {
    let feasible = a
        .feasible
        .iter()
        .zip(&b.feasible)
        .map(|(ra, rb)| ra.iter().zip(rb).map(|(x, y)| *x && *y).collect())
        .collect();
    let intervals: Vec<Vec<[f64; 2]>> = a
        .period_intervals_by_duty
        .iter()
        .zip(&b.period_intervals_by_duty)
        .map(|(ia, ib)| {
            let mut out = Vec::new();
            for x in ia {
                for y in ib {
                    let lo = x[0].max(y[0]);
                    let hi = x[1].min(y[1]);
                    if lo <= hi {
                        out.push([lo, hi]);
                    }
                }
            }
            out.sort_by(|p, q| p[0].total_cmp(&q[0]));
            out
        })
        .collect();
    let smallest = intervals
        .iter()
        .map(|iv| iv.first().map(|i| i[0]))
        .collect();
    let largest = a
        .largest_duty_by_period
        .iter()
        .zip(&b.largest_duty_by_period)
        .map(|(x, y)| match (x, y) {
            (Some(x), Some(y)) => Some(x.min(*y)),
            _ => None,
        })
        .collect();
    Region {
        hold: a.hold,
        duty: a.duty.clone(),
        period: a.period.clone(),
        feasible,
        smallest_period_by_duty: smallest,
        largest_duty_by_period: largest,
        period_intervals_by_duty: intervals,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn inner_gain_matches_printed_k() -> Result<(), Error> {
        let d = design(&SipParams::default(), INNER_Q_DIAG, INNER_R)?;
        // Printed K = [41.83 -189.84 47.85 -28.09] is -K (closed loop written A + BK).
        let printed = [41.83, -189.84, 47.85, -28.09];
        for (i, v) in printed.iter().enumerate() {
            assert_abs_diff_eq!(-d.inner.gain[(0, i)], *v, epsilon = 6e-3);
        }
        // (3.39) rows 3-4 and B, to 0.1 %.
        #[rustfmt::skip]
        let a39 = [
            [64.019, -289.00, 61.574, -42.999],
            [147.507, -643.282, 141.874, -99.147],
        ];
        for (i, row) in a39.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                let got = d.closed_loop.a[(2 + i, j)];
                assert!(
                    (got - v).abs() <= 1e-3 * v.abs(),
                    "({},{}) {got} vs {v}",
                    2 + i,
                    j
                );
            }
        }
        assert_abs_diff_eq!(d.b[(2, 0)], 1.530, epsilon = 5e-4);
        assert_abs_diff_eq!(d.b[(3, 0)], 3.526, epsilon = 1e-3);
        Ok(())
    }

    #[test]
    fn outer_gain_matches_printed_kd() -> Result<(), Error> {
        let d = design(&SipParams::default(), INNER_Q_DIAG, INNER_R)?;
        let kd = outer_design(&d, Hold::Spshi, 0.3, 0.2, OUTER_Q_DIAG, OUTER_R)?;
        // Printed K_d = [-8.63 12.80 -7.99 5.45]; the third entry is -11.99 here: a
        // misprint (the other three agree to the last digit), see REPRODUCTION.md.
        assert_abs_diff_eq!(kd.gain[(0, 0)], -8.63, epsilon = 6e-3);
        assert_abs_diff_eq!(kd.gain[(0, 1)], 12.80, epsilon = 6e-3);
        assert_abs_diff_eq!(kd.gain[(0, 2)], -11.99, epsilon = 6e-3);
        assert_abs_diff_eq!(kd.gain[(0, 3)], 5.45, epsilon = 6e-3);
        Ok(())
    }

    #[test]
    fn frictionless_inner_loop_settles() -> Result<(), Error> {
        let cfg = SipConfig {
            friction: FrictionModel::None,
            segment_s: 5.0,
            duties: vec![],
            cart_resolution_m: 0.0,
            pendulum_resolution_rad: 0.0,
            ..SipConfig::default()
        };
        let run = simulate(&cfg)?;
        assert!(run.stayed_upright);
        let last = *run.trace.x_m.last().unwrap_or(&1.0);
        assert!(last.abs() < 1e-4, "cart at {last}");
        Ok(())
    }

    #[test]
    fn rejects_bad_period() {
        let cfg = SipConfig {
            period_s: 0.3333,
            ..SipConfig::default()
        };
        assert!(matches!(
            simulate(&cfg),
            Err(Error::InvalidSimParameter { .. })
        ));
    }

    #[test]
    fn thesis_mu_as_coulomb_force_cannot_be_held() -> Result<(), Error> {
        // mu (Mc + Mp) g = 16.6 N of Coulomb friction against at most 17.3 N of motor
        // force at 10 V: the inner loop cannot balance the pendulum (documented finding).
        let cfg = SipConfig {
            params: SipParams::default(),
            segment_s: 20.0,
            duties: vec![],
            ..SipConfig::default()
        };
        assert_abs_diff_eq!(cfg.params.mu, 1.45);
        assert!(cfg.params.coulomb_force_n() > 16.0);
        assert!(!simulate(&cfg)?.stayed_upright);
        Ok(())
    }

    #[test]
    fn calibrated_friction_reproduces_inner_loop_oscillation() -> Result<(), Error> {
        // Table 3.2: |x|avg = 16.440 mm, |u|avg = 0.806 V with the inner loop only.
        let cfg = SipConfig {
            duties: vec![],
            ..SipConfig::default()
        };
        let run = simulate(&cfg)?;
        assert!(run.stayed_upright);
        let s = &run.segments[0];
        assert!((s.x_abs_avg_mm - 16.44).abs() < 1.5, "{s:?}");
        assert!((s.u_abs_avg_v - 0.806).abs() < 0.2, "{s:?}");
        Ok(())
    }

    #[test]
    fn outer_loop_reduces_cart_oscillation() -> Result<(), Error> {
        // Table 2.1 heights: SPSHI at delta = 0.3 s beats the inner loop at small p and
        // is worst at p = 1 (Table 3.2: 5.1 mm at p = 0.2 .. 22.2 mm at p = 1).
        let run = simulate(&SipConfig::default())?;
        assert!(run.stayed_upright);
        assert!(run.best_reduction_pct > 30.0, "{:?}", run.segments);
        let x: Vec<f64> = run.segments.iter().map(|s| s.x_abs_avg_mm).collect();
        assert!(x[5] > x[0] && x[1] < x[0] && x[2] < x[0], "{x:?}");
        // The consistent (unit-height) waveform helps less.
        let consistent = simulate(&SipConfig {
            applied_amplitude: Amplitude::UnitHeight,
            ..SipConfig::default()
        })?;
        assert!(consistent.best_reduction_pct > 10.0);
        assert!(consistent.best_reduction_pct < run.best_reduction_pct);
        Ok(())
    }

    #[test]
    fn fig_3_6_boundaries() -> Result<(), Error> {
        let d = design(&SipParams::default(), INNER_Q_DIAG, INNER_R)?;
        let duty = Grid::new(0.01, 1.0, 100);
        let period = Grid::new(0.01, 1.0, 100);
        let sp = region(&d, Hold::Spshi, duty, period)?;
        let ft = region(&d, Hold::Ftshi, duty, period)?;
        // Section 3.3.2: SPSHI largest duty 0.656 / 0.798 at 0.3 / 0.4 s; FTSHI 0.886 / 1.0.
        let at = |r: &Region, t: f64| {
            let j = r
                .period
                .iter()
                .position(|p| (p - t).abs() < 1e-9)
                .unwrap_or(0);
            r.largest_duty_by_period[j].unwrap_or(f64::NAN)
        };
        assert_abs_diff_eq!(at(&sp.both, 0.3), 0.656, epsilon = 6e-3);
        assert_abs_diff_eq!(at(&sp.both, 0.4), 0.798, epsilon = 6e-3);
        assert_abs_diff_eq!(at(&ft.both, 0.3), 0.886, epsilon = 6e-3);
        assert_abs_diff_eq!(at(&ft.both, 0.4), 1.0, epsilon = 1e-9);
        // Smallest feasible period with extremely small duty: 0.173 s (cart path).
        assert_abs_diff_eq!(
            sp.cart.smallest_period_by_duty[0].unwrap_or(0.0),
            0.173,
            epsilon = 2e-3
        );
        Ok(())
    }

    #[test]
    fn stabilised_bandwidths() -> Result<(), Error> {
        // Section 3.3.2: 0.29 Hz (cart); the printed 2.53 Hz for the angle is not
        // reproduced by the -3 dB definition (3.19 Hz here, see REPRODUCTION.md).
        let d = design(&SipParams::default(), INNER_Q_DIAG, INNER_R)?;
        let [cart, angle] = d.bandwidths_hz();
        assert_abs_diff_eq!(cart.unwrap_or(0.0), 0.29, epsilon = 5e-3);
        assert_abs_diff_eq!(angle.unwrap_or(0.0), 3.19, epsilon = 1e-2);
        Ok(())
    }

    #[test]
    fn zoh_angle_path_becomes_minimum_phase_at_0_89_s() -> Result<(), Error> {
        // Fig. 3.6's ZOH line starts at 0.89 s. Under a constant hold the angle path
        // keeps a structural zero at z = 1 (its DC gain is 0); its other zeros enter
        // the unit circle at 0.8904 s, the thesis' value.
        let d = design(&SipParams::default(), INNER_Q_DIAG, INNER_R)?;
        let sys = d.closed_loop.select_output(1)?;
        let largest_other = |t: f64| -> Result<f64, Error> {
            let dt = crate::discretize::zoh_c2d(&sys, t)?;
            let z = crate::zeros::transmission_zeros(&dt)?;
            assert!(
                z.iter().any(|z| (z - 1.0).norm() < 1e-6),
                "structural zero at 1"
            );
            Ok(z.iter()
                .map(|z| z.norm())
                .filter(|m| (m - 1.0).abs() > 1e-6)
                .fold(0.0, f64::max))
        };
        assert!(largest_other(0.885)? > 1.0);
        assert!(largest_other(0.895)? < 1.0);
        Ok(())
    }

    #[test]
    fn fast_and_exact_paths_agree_on_the_angle_path() -> Result<(), Error> {
        // The angle path has a double zero at s = 0: at small periods its DT images
        // lie within 1e-9..1e-5 of z = 1, the hardest case for the fast path.
        use crate::region::{Method, Oracle, StructuralZero};
        let d = design(&SipParams::default(), INNER_Q_DIAG, INNER_R)?;
        let sys = d.closed_loop.select_output(1)?;
        let periods: Vec<f64> = (1..=20)
            .map(|k| 0.001 * k as f64)
            .chain((1..=20).map(|k| 0.05 * k as f64))
            .collect();
        let duties: Vec<f64> = (1..=20).map(|k| 0.05 * k as f64).collect();
        let (mut compared, mut feasible_small) = (0, 0);
        for convention in [StructuralZero::Count, StructuralZero::FactorOut] {
            let fast = Oracle::with_structural_zero(&sys, Method::Auto, convention)?;
            assert!(matches!(fast, Oracle::Modal(_)));
            let exact = Oracle::with_structural_zero(&sys, Method::Reference, convention)?;
            for hold in Hold::ALL {
                let f = fast.grid(hold, &duties, &periods);
                let e = exact.grid(hold, &duties, &periods);
                for (i, p) in duties.iter().enumerate() {
                    for (j, t) in periods.iter().enumerate() {
                        assert_eq!(f[i][j], e[i][j], "{convention:?} {hold} p={p} delta={t}");
                        compared += 1;
                        feasible_small += usize::from(f[i][j] && *t <= 0.02);
                    }
                }
            }
        }
        assert_eq!(compared, 2 * 4 * 20 * 40);
        // Not vacuous: the switched holds' pair near z = 1 is inside at some small periods.
        assert!(feasible_small > 0);
        Ok(())
    }

    #[test]
    fn zoh_line_of_fig_3_6_starts_at_0_89_s() -> Result<(), Error> {
        // sim::sip::region factors out the angle path's structural z = 1 zero (the
        // thesis' convention): the ZOH line (SPSHI, p = 1) starts at 0.8904 s.
        let d = design(&SipParams::default(), INNER_Q_DIAG, INNER_R)?;
        let r = region(
            &d,
            Hold::Spshi,
            Grid::new(1.0, 1.0, 1),
            Grid::new(0.5, 2.0, 151),
        )?;
        assert_abs_diff_eq!(
            r.angle.smallest_period_by_duty[0].unwrap_or(0.0),
            0.8904,
            epsilon = 2e-4
        );
        // Counting the zero on the circle, the angle path has no ZOH line.
        let strict = crate::region::feasible_region(
            &d.closed_loop.select_output(1)?,
            &RegionConfig::new(
                Hold::Spshi,
                Grid::new(1.0, 1.0, 1),
                Grid::new(0.5, 2.0, 151),
            ),
        )?;
        assert_eq!(strict.smallest_period_by_duty[0], None);
        Ok(())
    }

    #[test]
    fn reduction_does_not_depend_on_the_friction_scale() -> Result<(), Error> {
        // The limit cycle's amplitude scales with the Coulomb force (both loops are
        // linear between sticking events), so the dual loop's *relative* reduction
        // does not: REPRODUCTION.md, "What sets the size of the reduction".
        let runs = simulate_many(&[0.06, CALIBRATED_MU, 0.2].map(|mu| SipConfig {
            params: SipParams {
                mu,
                ..SipParams::default()
            },
            trace_decimation: 0,
            ..SipConfig::default()
        }))?;
        let x0: Vec<f64> = runs.iter().map(|r| r.segments[0].x_abs_avg_mm).collect();
        assert!(x0[0] < 0.5 * x0[1] && x0[2] > 1.4 * x0[1], "{x0:?}");
        for r in &runs {
            assert!(
                (r.best_reduction_pct - runs[1].best_reduction_pct).abs() < 4.0,
                "{} vs {}",
                r.best_reduction_pct,
                runs[1].best_reduction_pct
            );
        }
        Ok(())
    }

    #[test]
    fn stiction_and_dead_zone_default_off_and_are_checked() {
        let cfg = SipConfig::default();
        assert_eq!(cfg.static_friction_ratio, 1.0);
        assert_eq!(cfg.dead_zone_v, 0.0);
        let bad = SipConfig {
            static_friction_ratio: 0.5,
            ..SipConfig::default()
        };
        assert!(simulate(&bad).is_err());
        let stick = StickSlip {
            static_ratio: 1.5,
            stribeck_m_s: 0.01,
        };
        assert!((stick.limit(0.0) - 1.5).abs() < 1e-12);
        assert!((stick.limit(0.01) - (1.0 + 0.5 / std::f64::consts::E)).abs() < 1e-12);
    }
}
