//! Relay-feedback auto-tuning of the rate loop.
//!
//! # Method
//! 1. **Biased relay with hysteresis** on the filtered gyro rate of one axis
//!    (the other axes hold on [`safe_gains`]): the relay torque switches
//!    between `bias +- d` when the rate leaves the hysteresis band `+-eps`.
//!    The bias is re-estimated every period as the mean relay torque of the
//!    last period (Hang, Astrom and Ho, IEE Proc. D 140, 1993): a static load
//!    (balance error, friction) then no longer skews the half-periods, and the
//!    describing function of the symmetric relay,
//!    `N(a) = 4 d / (pi a) e^{-i asin(eps/a)}`, holds.
//! 2. **Ring-down check.** After the relay stops, the torque is zero for a
//!    few periods. A rigid-body oscillation leaves only a coasting drift; the
//!    structural (bracket) resonance keeps ringing at its own frequency. The
//!    ratio of the detrended ring-down RMS to the relay oscillation's RMS tells
//!    the two apart ([`RING_STRUCTURAL`]).
//! 3. With the gyro on the camera (non-collocated), the first relay locks onto
//!    the bracket resonance: a notch goes there and the relay runs again with
//!    the notch in place. The second oscillation must be the rigid-body one
//!    (ring-down below the threshold and a frequency clearly below the notch),
//!    otherwise tuning fails with [`Error::Tuning`].
//! 4. **Design.** The critical point `(K_u, w_u)`, i.e. `P(i w_u) = -1/K_u`
//!    of the torque-to-filtered-rate path, fixes an integrator-plus-dead-time
//!    model `P(s) = (w_u/K_u) e^{-s L} / s` with `L = pi / (2 w_u)` (the model
//!    that passes through the critical point; its lag is exact at `w_u` and
//!    overestimated below it, so designs on it are conservative). On this
//!    model the rule [`RelayRule::AstromHagglund`] moves the loop's Nyquist
//!    curve through `e^{i(-pi + phi_m)}` at the crossover `w_c` (Astrom and
//!    Hagglund, *PID Controllers: Theory, Design and Tuning*, 1995, the
//!    phase-margin form of their "modified Ziegler-Nichols" method), with the
//!    controller of the gimbal: rate PI `K_p (1 + 1/(s T_i))` with
//!    `w_c T_i = 4` and the cascaded angle loop `(1 + K_a / s)` with
//!    `K_a = w_c / 3`. The largest `w_c` whose model loop has the phase margin
//!    [`DESIGN_PM_DEG`] and the gain margin [`DESIGN_GM_DB`] is taken. The
//!    Ziegler-Nichols and Tyreus-Luyben rules are kept for comparison.
//! 5. **Margin check.** The gains are scaled down by [`BACKOFF`] until the
//!    loop of the tuned axis (with every filter, the latency and the bracket
//!    resonance; [`AxisModel`]) has phase margin >= [`MIN_PM_DEG`] and gain
//!    margin >= [`MIN_GM_DB`]; this is the check `metrics` reports, applied to
//!    every rule.

use std::f64::consts::PI;

use nalgebra::Vector3;
use num_complex::Complex64;
use serde_json::json;

use crate::Error;
use crate::config::{AxisGains, GimbalConfig, NotchConfig};
use crate::disturbance::Disturbances;
use crate::linear::{AxisModel, F_MIN_HZ, LoopAnalysis, analyse_response};
use crate::pid::GyroFilter;
use crate::sim::{Hook, Observation, RunOptions, run};

use super::{isolate, safe_gains, sig4};

/// Relay amplitude `d`, N m (a tenth of the smallest motor's torque limit).
const RELAY_NM: f64 = 0.01;
/// Relay hysteresis `eps`, rad/s (ten times the gyro noise RMS after the
/// 400 Hz low-pass, so noise cannot chatter the relay).
const HYSTERESIS_RAD_S: f64 = 0.005;
/// Length of the relay part of the experiment, s; the first third is discarded.
const RELAY_S: f64 = 1.2;
/// Length of the ring-down after the relay stops, s.
const RING_S: f64 = 0.04;
/// Ring-down RMS over relay RMS above which the oscillation is structural.
pub const RING_STRUCTURAL: f64 = 0.25;
/// The ring-down is the relay's mode when its frequency is within this
/// fraction of the relay frequency (measured: a relay locked on the bracket
/// resonance oscillates 2-6 % below the free ring-down, the loop's lag pulls
/// it down; rigid-body oscillations sat 12 % or more away on the default and
/// perturbed plants).
const RING_SAME_FREQ: f64 = 0.1;
/// The rigid-body critical frequency must be below this fraction of the notch.
const RIGID_BELOW_NOTCH: f64 = 0.9;
/// Quality factor of the notch placed at the structural relay frequency.
const NOTCH_Q: f64 = 2.0;
/// Angle-loop gain as a fraction of the ultimate frequency (ZN/TL rules).
const ANGLE_PER_WU: f64 = 1.0 / 20.0;
/// Phase margin targeted by the Astrom-Hagglund design on the model, deg:
/// the 45 deg requirement plus 1 deg for the model's error (on the default
/// gimbal the real loop's margin came out 1.3-1.7 deg above the model's);
/// the final check guards the rest.
pub const DESIGN_PM_DEG: f64 = 46.0;
/// Gain margin required by the Astrom-Hagglund design on the model, dB: the
/// 6 dB requirement plus 2 dB, as the model's resonance damping comes from a
/// short ring-down.
pub const DESIGN_GM_DB: f64 = 8.0;
/// `w_c T_i` of the designed PI (integral lag atan(1/4) = 14 deg at `w_c`).
const WC_TI: f64 = 4.0;
/// Rate crossover over the angle-loop gain (angle lag atan(1/3) = 18 deg at `w_c`).
const WC_PER_ANGLE_KP: f64 = 3.0;
/// Phase margin the final check requires, deg.
pub const MIN_PM_DEG: f64 = 45.0;
/// Gain margin the final check requires, dB.
pub const MIN_GM_DB: f64 = 6.0;
/// Factor applied to every gain per back-off step.
pub const BACKOFF: f64 = 0.9;
/// Most back-off steps (0.9^40 = 1.5 %).
const MAX_BACKOFFS: usize = 40;

/// The PID rule applied to the critical point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RelayRule {
    /// Phase- and gain-margin design on the critical point's
    /// integrator-plus-dead-time model (see the module docs).
    AstromHagglund,
    /// Ziegler-Nichols: `Kp = 0.6 Ku, Ti = Pu/2, Td = Pu/8`.
    ZieglerNichols,
    /// Tyreus-Luyben: `Kp = Ku/2.2, Ti = 2.2 Pu, Td = Pu/6.3` (more damping).
    TyreusLuyben,
}

/// What one relay experiment measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelayMeasurement {
    /// Critical gain from the describing function, N m/(rad/s).
    pub ultimate_gain: f64,
    /// Oscillation period, s.
    pub period_s: f64,
    /// Oscillation amplitude of the filtered rate, rad/s.
    pub amplitude_rad_s: f64,
    /// Final relay bias (the load it found), N m.
    pub bias_nm: f64,
    /// Detrended ring-down RMS over the relay oscillation RMS.
    pub ring_ratio: f64,
    /// Frequency of the ring-down (zero crossings of the detrended raw
    /// gyro), Hz; 0 when it does not cross zero twice.
    pub ring_freq_hz: f64,
    /// Damping ratio from the decay of the ring-down (RMS of its two
    /// halves); 0 when undetermined.
    pub ring_zeta: f64,
}

impl RelayMeasurement {
    /// Whether the ring-down says the oscillation was the structural mode.
    pub fn structural(&self) -> bool {
        let f = 1.0 / self.period_s;
        self.ring_ratio > RING_STRUCTURAL && (self.ring_freq_hz / f - 1.0).abs() < RING_SAME_FREQ
    }
}

struct RelayHook {
    axis: usize,
    high: bool,
    bias: f64,
    t_stop: f64,
    t_start: f64,
    // Relay output integral and time since the last upward switch.
    acc: f64,
    acc_t: f64,
    samples: Vec<(f64, f64)>,
    ring: Vec<(f64, f64)>,
}

impl Hook for RelayHook {
    fn torque(&mut self, t: f64, gyro: &Vector3<f64>, body: &mut Vector3<f64>) {
        if t >= self.t_stop {
            body[self.axis] = 0.0;
            return;
        }
        let y = gyro[self.axis];
        if y > HYSTERESIS_RAD_S && self.high {
            self.high = false;
        } else if y < -HYSTERESIS_RAD_S && !self.high {
            // A full period ends at the switch up: the new bias is the mean
            // torque of that period.
            self.high = true;
            if self.acc_t > 0.0 {
                self.bias = self.acc / self.acc_t;
            }
            self.acc = 0.0;
            self.acc_t = 0.0;
        }
        let out = self.bias + if self.high { RELAY_NM } else { -RELAY_NM };
        self.acc += out;
        self.acc_t += 1.0;
        body[self.axis] = out;
    }
    fn observe(&mut self, o: &Observation) -> bool {
        if o.t >= self.t_stop {
            self.ring.push((o.t, o.gyro_raw[self.axis]));
        } else if o.t >= self.t_start {
            self.samples.push((o.t, o.gyro[self.axis]));
        }
        true
    }
}

fn tuning_error(reason: String) -> Error {
    Error::Tuning {
        method: "relay",
        reason,
    }
}

/// Runs one relay experiment on `axis` with `notches` on its gyro.
///
/// # Errors
/// [`Error::Tuning`] when the run diverges or no sustained oscillation forms.
pub fn relay_experiment(
    cfg: &GimbalConfig,
    axis: usize,
    notches: &[NotchConfig],
) -> Result<RelayMeasurement, Error> {
    let mut g = safe_gains();
    g.notches = notches.to_vec();
    let c = isolate(cfg, axis, &g);
    let n = (RELAY_S * c.sim.control_rate_hz) as usize;
    let mut h = RelayHook {
        axis,
        high: true,
        bias: 0.0,
        t_stop: RELAY_S,
        t_start: RELAY_S / 3.0,
        acc: 0.0,
        acc_t: 0.0,
        samples: Vec::with_capacity(n),
        ring: Vec::with_capacity((RING_S * c.sim.control_rate_hz) as usize + 1),
    };
    let opts = RunOptions {
        duration_s: RELAY_S + RING_S,
        disturbances: Disturbances::NONE,
        sensor_noise: true,
        seed: 500 + axis as u64,
    };
    let s = run(&c, &opts, &mut h);
    if let Some(d) = s.diverged {
        return Err(tuning_error(format!("relay experiment diverged: {d}")));
    }
    // Upward zero crossings of the rate give the period.
    let ups = upward_crossings(&h.samples);
    if ups.len() < 4 {
        return Err(tuning_error(format!(
            "no sustained oscillation ({} crossings)",
            ups.len()
        )));
    }
    let period_s = (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64;
    // Amplitude over whole periods only.
    let in_periods: Vec<f64> = h
        .samples
        .iter()
        .filter(|s| s.0 >= ups[0] && s.0 <= ups[ups.len() - 1])
        .map(|s| s.1)
        .collect();
    let (lo, hi) = in_periods
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let a = (hi - lo) / 2.0;
    if a <= HYSTERESIS_RAD_S {
        return Err(tuning_error(
            "oscillation amplitude below the hysteresis".into(),
        ));
    }
    let relay_rms = rms_detrended(&in_periods);
    // The first millisecond of the ring-down still carries the torque in
    // flight (latency); skip it.
    let t_ring = RELAY_S + 1e-3;
    let ring: Vec<f64> = h
        .ring
        .iter()
        .filter(|s| s.0 >= t_ring)
        .map(|s| s.1)
        .collect();
    let ring_ratio = if relay_rms > 0.0 {
        rms_detrended(&ring) / relay_rms
    } else {
        0.0
    };
    let fs = c.sim.control_rate_hz;
    let detr = detrend(&ring);
    let ring_ups = upward_crossings(
        &detr
            .iter()
            .enumerate()
            .map(|(i, v)| (i as f64 / fs, *v))
            .collect::<Vec<_>>(),
    );
    let ring_freq_hz = if ring_ups.len() >= 2 {
        (ring_ups.len() - 1) as f64 / (ring_ups[ring_ups.len() - 1] - ring_ups[0])
    } else {
        0.0
    };
    // Log decrement between the RMS of the two halves, half a window apart.
    let half = detr.len() / 2;
    let (r1, r2) = (rms(&detr[..half]), rms(&detr[half..]));
    let ring_zeta = if ring_freq_hz > 0.0 && r1 > r2 && r2 > 0.0 {
        (r1 / r2).ln() / (2.0 * PI * ring_freq_hz * half as f64 / fs)
    } else {
        0.0
    };
    let ultimate_gain =
        4.0 * RELAY_NM / (PI * (a * a - HYSTERESIS_RAD_S * HYSTERESIS_RAD_S).sqrt());
    Ok(RelayMeasurement {
        ultimate_gain,
        period_s,
        amplitude_rad_s: a,
        bias_nm: h.bias,
        ring_ratio,
        ring_freq_hz,
        ring_zeta,
    })
}

fn upward_crossings(samples: &[(f64, f64)]) -> Vec<f64> {
    let mut ups = Vec::new();
    for w in samples.windows(2) {
        if w[0].1 < 0.0 && w[1].1 >= 0.0 {
            let x = w[0].1 / (w[0].1 - w[1].1);
            ups.push(w[0].0 + x * (w[1].0 - w[0].0));
        }
    }
    ups
}

/// `y` minus its least-squares line (sample index as abscissa).
fn detrend(y: &[f64]) -> Vec<f64> {
    let n = y.len() as f64;
    if y.len() < 3 {
        return vec![0.0; y.len()];
    }
    let mx = (n - 1.0) / 2.0;
    let my = y.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, v) in y.iter().enumerate() {
        let dx = i as f64 - mx;
        sxy += dx * (v - my);
        sxx += dx * dx;
    }
    let slope = sxy / sxx;
    y.iter()
        .enumerate()
        .map(|(i, v)| v - my - slope * (i as f64 - mx))
        .collect()
}

fn rms(y: &[f64]) -> f64 {
    if y.is_empty() {
        return 0.0;
    }
    (y.iter().map(|v| v * v).sum::<f64>() / y.len() as f64).sqrt()
}

/// RMS of `y` about its least-squares line.
fn rms_detrended(y: &[f64]) -> f64 {
    rms(&detrend(y))
}

/// The model of the relay's path fitted to its critical point: a rigid body
/// (inertia `j`) behind a latency, the two-mass resonance found by the first
/// relay (non-collocated form `(1 + 2 zeta s/wn) / (1 + 2 zeta s/wn + s^2/wn^2)`)
/// and the tuner's own gyro filters, which it knows exactly.
#[derive(Debug, Clone)]
struct CriticalModel {
    /// Rigid-body inertia, kg m^2.
    j: f64,
    /// Latency, s.
    lag_s: f64,
    /// Resonance, rad/s (`f64::INFINITY`: none).
    wn: f64,
    /// Resonance damping ratio.
    zeta: f64,
    filter: GyroFilter,
    fs: f64,
}

impl CriticalModel {
    /// The model whose response at `wu` is `-1/ku`: the magnitude fixes the
    /// inertia, the phase the latency (clamped at 0).
    fn fit(ku: f64, wu: f64, wn: f64, zeta: f64, filter: GyroFilter, fs: f64) -> Self {
        let mut m = Self {
            j: 1.0,
            lag_s: 0.0,
            wn,
            zeta,
            filter,
            fs,
        };
        let t = m.known(wu);
        m.j = ku * t.norm() / wu;
        m.lag_s = ((PI / 2.0 + t.arg()) / wu).max(0.0);
        m
    }

    /// The resonance and the filters at `w` rad/s.
    fn known(&self, w: f64) -> Complex64 {
        let s = Complex64::new(0.0, w);
        let res = if self.wn.is_finite() {
            let num = 1.0 + 2.0 * self.zeta * s / self.wn;
            num / (num + s * s / (self.wn * self.wn))
        } else {
            Complex64::new(1.0, 0.0)
        };
        res * self.filter.response(w / (2.0 * PI), self.fs)
    }

    /// Torque to filtered gyro rate at `w` rad/s.
    fn path(&self, w: f64) -> Complex64 {
        let s = Complex64::new(0.0, w);
        (-s * self.lag_s).exp() / (s * self.j) * self.known(w)
    }

    /// The loop with the gimbal's controller for a rate crossover `wc`
    /// (rad/s) and PI gain `kp`:
    /// `kp (1 + 1/(s Ti)) (1 + Ka/s) path(s)`, `wc Ti = 4`, `Ka = wc/3`.
    fn loop_tf(&self, wc: f64, kp: f64, w: f64) -> Complex64 {
        let s = Complex64::new(0.0, w);
        let ti = WC_TI / wc;
        let ka = wc / WC_PER_ANGLE_KP;
        kp * (1.0 + 1.0 / (s * ti)) * (1.0 + ka / s) * self.path(w)
    }

    /// The Astrom-Hagglund margin design: the fastest crossover whose loop
    /// meets [`DESIGN_PM_DEG`] and [`DESIGN_GM_DB`]; `(wc, kp, analysis)`.
    fn margin_design(&self, wu: f64) -> Option<(f64, f64, LoopAnalysis)> {
        let f_max = 0.45 * self.fs;
        let n = 1200;
        let grid: Vec<f64> = (0..n)
            .map(|k| F_MIN_HZ * (f_max / F_MIN_HZ).powf(k as f64 / (n - 1) as f64))
            .collect();
        let mut best = None;
        // Crossovers from wu/200 up to wu (the critical point bounds any
        // crossover this controller can hold): the margins fall as the
        // crossover rises, so the last that passes wins.
        for k in 0..=300 {
            let wc = wu * (0.005f64).powf(1.0 - k as f64 / 300.0);
            let kp = 1.0 / self.loop_tf(wc, 1.0, wc).norm();
            let l = |f: f64| self.loop_tf(wc, kp, 2.0 * PI * f);
            let a = analyse_response(&grid, l, |f| l(f) / (1.0 + l(f)));
            if a.phase_margin_deg >= DESIGN_PM_DEG && a.gain_margin_db >= DESIGN_GM_DB {
                best = Some((wc, kp, a));
            }
        }
        best
    }
}

/// Lowers the crossover of `g` by `f` without changing the loop's shape
/// around it: on the rigid body (an integrator in rate) the crossover moves
/// with `kp`, so the PI zero `ki/kp` and the angle gain move with it too
/// (`kp, kd, angle_kp` times `f`, `ki` times `f^2`).
fn scaled(g: &AxisGains, f: f64) -> AxisGains {
    AxisGains {
        angle_kp: sig4(g.angle_kp * f),
        rate_kp: sig4(g.rate_kp * f),
        rate_ki: sig4(g.rate_ki * f * f),
        rate_kd: sig4(g.rate_kd * f),
        ..g.clone()
    }
}

/// Backs `g` off by [`BACKOFF`] per step until the tuned axis of `cfg` meets
/// [`MIN_PM_DEG`] and [`MIN_GM_DB`]; returns the gains, the steps taken and
/// the final analysis.
///
/// # Errors
/// [`Error::Tuning`] when [`MAX_BACKOFFS`] steps do not reach the margins.
pub fn back_off(
    cfg: &GimbalConfig,
    axis: usize,
    g: &AxisGains,
) -> Result<(AxisGains, usize, LoopAnalysis), Error> {
    let mut cur = g.clone();
    for step in 0..=MAX_BACKOFFS {
        let a = AxisModel::new(&isolate(cfg, axis, &cur), axis).analyse();
        if a.phase_margin_deg >= MIN_PM_DEG && a.gain_margin_db >= MIN_GM_DB {
            return Ok((cur, step, a));
        }
        cur = scaled(g, BACKOFF.powi(step as i32 + 1));
    }
    Err(tuning_error(format!(
        "margins PM >= {MIN_PM_DEG} deg, GM >= {MIN_GM_DB} dB not reached after {MAX_BACKOFFS} back-off steps"
    )))
}

pub(super) fn tune(
    cfg: &GimbalConfig,
    axis: usize,
    rule: RelayRule,
) -> Result<(AxisGains, serde_json::Value), Error> {
    // First experiment, no notch. With the gyro on the camera the relay
    // usually locks onto the bracket resonance (where the phase first reaches
    // -180 deg); the ring-down tells.
    let first = relay_experiment(cfg, axis, &[])?;
    let (notches, crit) = if first.structural() {
        // The notch goes on the free resonance (the ring-down's frequency):
        // under the relay the loop's lag pulls the oscillation below it.
        let notch = NotchConfig {
            freq_hz: sig4(first.ring_freq_hz),
            q: NOTCH_Q,
        };
        let second = relay_experiment(cfg, axis, &[notch])?;
        let f2 = 1.0 / second.period_s;
        if second.structural() || f2 > RIGID_BELOW_NOTCH * notch.freq_hz {
            return Err(tuning_error(format!(
                "with a notch at {:.1} Hz the relay still oscillates on a structural mode \
                 ({f2:.1} Hz, ring-down ratio {:.2})",
                notch.freq_hz, second.ring_ratio
            )));
        }
        (vec![notch], second)
    } else {
        (Vec::new(), first)
    };
    let ku = crit.ultimate_gain;
    let pu = crit.period_s;
    let wu = 2.0 * PI / pu;
    let base = cfg.controller.axis.get(axis);
    let mut design = serde_json::Value::Null;
    let (angle_kp, kp, ki, kd) = match rule {
        RelayRule::AstromHagglund => {
            let wn = if notches.is_empty() {
                f64::INFINITY
            } else {
                2.0 * PI * first.ring_freq_hz
            };
            let mut fg = safe_gains();
            fg.notches = notches.clone();
            let fs = cfg.sim.control_rate_hz;
            let filter = GyroFilter::new(cfg.controller.gyro_lpf_hz, &fg, fs);
            let model = CriticalModel::fit(ku, wu, wn, first.ring_zeta, filter, fs);
            let (wc, kp, a) = model.margin_design(wu).ok_or_else(|| {
                tuning_error(format!(
                    "no crossover meets PM {DESIGN_PM_DEG} deg and GM {DESIGN_GM_DB} dB on the \
                     critical point's model (Ku {ku:.3e}, {:.1} Hz)",
                    1.0 / pu
                ))
            })?;
            design = json!({
                "model_inertia_kgm2": model.j,
                "model_latency_s": model.lag_s,
                "model_resonance_hz": model.wn / (2.0 * PI),
                "model_resonance_zeta": model.zeta,
                "model_crossover_hz": wc / (2.0 * PI),
                "model_phase_margin_deg": a.phase_margin_deg,
                "model_gain_margin_db": a.gain_margin_db,
            });
            (wc / WC_PER_ANGLE_KP, kp, kp * wc / WC_TI, 0.0)
        }
        RelayRule::ZieglerNichols => {
            let (kp, ti, td) = (0.6 * ku, pu / 2.0, pu / 8.0);
            (wu * ANGLE_PER_WU, kp, kp / ti, kp * td)
        }
        RelayRule::TyreusLuyben => {
            let (kp, ti, td) = (ku / 2.2, 2.2 * pu, pu / 6.3);
            (wu * ANGLE_PER_WU, kp, kp / ti, kp * td)
        }
    };
    let raw = AxisGains {
        angle_kp: sig4(angle_kp),
        rate_kp: sig4(kp),
        rate_ki: sig4(ki),
        rate_kd: sig4(kd),
        d_filter_hz: base.d_filter_hz,
        notches: notches.clone(),
    };
    let (gains, backoffs, check) = back_off(cfg, axis, &raw)?;
    Ok((
        gains,
        json!({
            "first_relay_freq_hz": 1.0 / first.period_s,
            "first_relay_gain_nm_per_rad_s": first.ultimate_gain,
            "first_ring_down_ratio": first.ring_ratio,
            "first_ring_down_hz": first.ring_freq_hz,
            "first_ring_down_zeta": first.ring_zeta,
            "notch_hz": notches.first().map(|n| n.freq_hz),
            "ultimate_gain_nm_per_rad_s": ku,
            "ultimate_period_s": pu,
            "ultimate_freq_hz": 1.0 / pu,
            "ring_down_ratio": crit.ring_ratio,
            "ring_down_hz": crit.ring_freq_hz,
            "relay_bias_nm": crit.bias_nm,
            "design": design,
            "backoff_steps": backoffs,
            "backoff_factor": BACKOFF.powi(backoffs as i32),
            "phase_margin_deg": check.phase_margin_deg,
            "gain_margin_db": check.gain_margin_db,
        }),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detrended_rms_of_a_sine_on_a_ramp_is_its_rms() {
        let y: Vec<f64> = (0..4000)
            .map(|i| {
                let t = i as f64 / 4000.0;
                3.0 * t + 0.5 * (2.0 * PI * 50.0 * t).sin()
            })
            .collect();
        let r = rms_detrended(&y);
        assert!((r - 0.5 / 2f64.sqrt()).abs() < 2e-3, "{r}");
    }

    #[test]
    fn critical_model_passes_the_critical_point_and_its_design_meets_the_margins()
    -> Result<(), Box<dyn std::error::Error>> {
        let (ku, wu) = (0.07, 2.0 * PI * 95.0);
        let mut g = safe_gains();
        g.notches = vec![NotchConfig {
            freq_hz: 126.0,
            q: NOTCH_Q,
        }];
        let filter = GyroFilter::new(400.0, &g, 4000.0);
        let m = CriticalModel::fit(ku, wu, 2.0 * PI * 126.0, 0.05, filter, 4000.0);
        let p = m.path(wu);
        assert!((p * ku - Complex64::new(-1.0, 0.0)).norm() < 1e-9, "{p}");
        let (wc, kp, a) = m.margin_design(wu).ok_or("no design")?;
        assert!(a.phase_margin_deg >= DESIGN_PM_DEG);
        assert!(a.gain_margin_db >= DESIGN_GM_DB);
        assert!(wc < wu);
        // kp puts the crossover at wc.
        assert!((m.loop_tf(wc, kp, wc).norm() - 1.0).abs() < 1e-9);
        Ok(())
    }

    /// The default plant with the load inertia (camera and links, not the
    /// rotors) times `inertia` and every bracket stiffness set so the
    /// two-mass resonance is `resonance` times the default's.
    fn perturbed(inertia: f64, resonance: f64) -> GimbalConfig {
        let base = GimbalConfig::default();
        let mut c = base.clone();
        c.camera.mass_kg *= inertia;
        for i in 0..3 {
            *c.links.inertia_kgm2.get_mut(i) *= inertia;
        }
        for i in 0..3 {
            let m0 = AxisModel::new(&base, i);
            let m1 = AxisModel::new(&c, i);
            let wn0_sq = m0.k * (1.0 / m0.j_rotor + 1.0 / m0.j_cam);
            let k = resonance * resonance * wn0_sq / (1.0 / m1.j_rotor + 1.0 / m1.j_cam);
            c.motor.get_mut(i).bracket_stiffness_nm_rad = k;
        }
        c
    }

    /// The closed-form two-mass resonance of axis `i`, Hz.
    fn resonance_hz(cfg: &GimbalConfig, i: usize) -> f64 {
        let m = AxisModel::new(cfg, i);
        (m.k * (1.0 / m.j_rotor + 1.0 / m.j_cam)).sqrt() / (2.0 * PI)
    }

    /// Tunes every axis with the margin rule and checks what the relay found
    /// against the plant's closed forms, and the margins.
    fn check_tuning(cfg: &GimbalConfig, label: &str) -> Result<GimbalConfig, Error> {
        let r = super::super::tune(
            cfg,
            super::super::Method::Relay(RelayRule::AstromHagglund),
            &orchard_common::NoProgress,
        )?;
        for (i, ax) in r.axes.iter().enumerate() {
            let d = &ax.details;
            let f_res = resonance_hz(cfg, i);
            let notch = d["notch_hz"].as_f64().unwrap_or(0.0);
            // The first relay locks onto the bracket resonance (the notch
            // sits on it); the second one well below it.
            assert!(
                (notch / f_res - 1.0).abs() < 0.08,
                "{label} {}: notch {notch} vs {f_res}",
                ax.axis
            );
            let fu = d["ultimate_freq_hz"].as_f64().unwrap_or(0.0);
            assert!(fu < 0.9 * notch, "{label} {}: {fu} Hz", ax.axis);
            // The critical-point model recovers the rigid inertia J_cam + J_rotor.
            let m = AxisModel::new(cfg, i);
            let j = d["design"]["model_inertia_kgm2"].as_f64().unwrap_or(0.0);
            let j_true = m.j_cam + m.j_rotor;
            // (The resonance above the critical point inflates |P(i wu)| and
            // the fit leaves part of it: 6-18 % low on the test plants.)
            assert!(
                (j / j_true - 1.0).abs() < 0.25,
                "{label} {}: J {j} vs {j_true}",
                ax.axis
            );
            assert!(
                ax.analysis.phase_margin_deg >= MIN_PM_DEG,
                "{label} {}: {:?}",
                ax.axis,
                ax.analysis
            );
            assert!(
                ax.analysis.gain_margin_db >= MIN_GM_DB,
                "{label} {}: {:?}",
                ax.axis,
                ax.analysis
            );
            assert_eq!(ax.analysis.gain_crossovers, 1, "{label} {}", ax.axis);
        }
        Ok(r.config)
    }

    #[test]
    fn relay_tuner_on_the_default_gimbal_is_within_1_5x_of_the_optimiser() -> Result<(), Error> {
        let mut cfg = GimbalConfig::default();
        cfg.sim.duration_s = 10.0;
        let relay = check_tuning(&cfg, "default")?;
        let opt = super::super::tune(
            &cfg,
            super::super::Method::Optimize,
            &orchard_common::NoProgress,
        )?
        .config;
        let (r, o) = (
            crate::metrics::evaluate(&relay)?,
            crate::metrics::evaluate(&opt)?,
        );
        assert!(r.stable && o.stable, "{} / {}", r.verdict, o.verdict);
        for (name, a, b) in [
            ("rms", r.rms_pointing_error_deg, o.rms_pointing_error_deg),
            ("peak", r.peak_pointing_error_deg, o.peak_pointing_error_deg),
            (
                "jitter",
                r.camera_rate_jitter_deg_s,
                o.camera_rate_jitter_deg_s,
            ),
        ] {
            assert!(a <= 1.5 * b, "{name}: relay {a} vs optimize {b}");
        }
        Ok(())
    }

    #[test]
    fn relay_tuner_holds_on_perturbed_plants() -> Result<(), Error> {
        for (inertia, res) in [(0.5, 1.3), (2.0, 0.7)] {
            let label = format!("inertia x{inertia}, resonance x{res}");
            let mut cfg = perturbed(inertia, res);
            cfg.sim.duration_s = 5.0;
            cfg.validate()?;
            let tuned = check_tuning(&cfg, &label)?;
            let rep = crate::metrics::evaluate(&tuned)?;
            assert!(rep.stable, "{label}: {}", rep.verdict);
            assert!(
                rep.step_overshoot_pct < 15.0,
                "{label}: {}",
                rep.step_overshoot_pct
            );
        }
        Ok(())
    }
}
