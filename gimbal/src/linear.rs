//! Linear analysis of one axis: the two-mass plant's frequency response, the
//! sampled controller's, the loop transfer broken at the motor torque, and
//! the stability margins and closed-loop bandwidth read from it.
//!
//! Loop (per body axis, small angles, Coulomb friction and cogging left out):
//! `L = [(kp + I(z)) (Ka T z/(z-1) + F(z)) + kd D(z) F(z)] ZOH(s) e^{-s tau} P_w(s)`
//! with `F` the gyro filters, `T z/(z-1)` the estimator's integration of the
//! gyro, `P_w = s theta / tau_m` the two-mass plant
//! `theta/tau_m = (c s + k) / ((J_m s^2 + (b + c) s + k)(J_c s^2 + c s + k) - (c s + k)^2)`,
//! and `tau` the latency (one control period plus the driver delay).

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::Serialize;

use crate::config::GimbalConfig;
use crate::pid::{Controller, GyroFilter, RatePid};
use crate::plant::PlantParams;

/// Lowest frequency of the analysis grid, Hz.
pub const F_MIN_HZ: f64 = 0.1;
/// Points of the analysis grid.
const GRID_POINTS: usize = 1500;

/// The linear model of one axis.
#[derive(Debug, Clone)]
pub struct AxisModel {
    /// Camera-side inertia, kg m^2.
    pub j_cam: f64,
    /// Rotor inertia, kg m^2.
    pub j_rotor: f64,
    /// Bracket stiffness, N m/rad.
    pub k: f64,
    /// Bracket damping, N m s/rad.
    pub c: f64,
    /// Viscous friction, N m s/rad.
    pub b: f64,
    /// Latency, s.
    pub delay_s: f64,
    /// Control period, s.
    pub ts: f64,
    /// Angle loop gain, 1/s.
    pub angle_kp: f64,
    pid: RatePid,
    filter: GyroFilter,
}

impl AxisModel {
    /// The model of axis `i` (0 roll, 1 pitch, 2 yaw) of a validated config.
    pub fn new(cfg: &GimbalConfig, i: usize) -> Self {
        let p = PlantParams::from_config(cfg);
        let ctrl = Controller::new(cfg, &p);
        let ts = 1.0 / cfg.sim.control_rate_hz;
        Self {
            j_cam: p.axis_inertia(i),
            j_rotor: p.rotor_inertia[i],
            k: p.stiffness[i],
            c: p.damping[i],
            b: p.viscous[i],
            delay_s: ts + cfg.controller.delay_us * 1e-6,
            ts,
            angle_kp: ctrl.angle_kp[i],
            pid: ctrl.rate[i],
            filter: ctrl.gyro[i],
        }
    }

    /// Camera angle per unit motor torque, rad/(N m).
    pub fn plant_angle(&self, f_hz: f64) -> Complex64 {
        let s = Complex64::new(0.0, 2.0 * PI * f_hz);
        let spring = self.c * s + self.k;
        let rotor = self.j_rotor * s * s + (self.b + self.c) * s + self.k;
        let cam = self.j_cam * s * s + self.c * s + self.k;
        spring / (rotor * cam - spring * spring)
    }

    /// Camera rate per unit motor torque, (rad/s)/(N m).
    pub fn plant_rate(&self, f_hz: f64) -> Complex64 {
        Complex64::new(0.0, 2.0 * PI * f_hz) * self.plant_angle(f_hz)
    }

    /// Hold and latency: `ZOH(s) e^{-s tau}`.
    pub fn actuator(&self, f_hz: f64) -> Complex64 {
        let w = 2.0 * PI * f_hz;
        let x = w * self.ts;
        let zoh = if x < 1e-9 {
            Complex64::new(1.0, 0.0)
        } else {
            (1.0 - Complex64::from_polar(1.0, -x)) / Complex64::new(0.0, x)
        };
        zoh * Complex64::from_polar(1.0, -w * self.delay_s)
    }

    /// The controller from the measured camera rate to torque (negated
    /// feedback path), including the angle loop through the estimator.
    pub fn controller(&self, f_hz: f64) -> Complex64 {
        let fs = 1.0 / self.ts;
        let z1 = Complex64::from_polar(1.0, -2.0 * PI * f_hz / fs);
        let integ = self.ts / (1.0 - z1);
        let f = self.filter.response(f_hz, fs);
        self.pid.pi_response(f_hz) * (integ * self.angle_kp + f) + self.pid.d_response(f_hz) * f
    }

    /// The loop transfer `L` at `f_hz`.
    pub fn loop_tf(&self, f_hz: f64) -> Complex64 {
        self.controller(f_hz) * self.actuator(f_hz) * self.plant_rate(f_hz)
    }

    /// The rate loop alone (angle loop open), at `f_hz`.
    pub fn rate_loop_tf(&self, f_hz: f64) -> Complex64 {
        let fs = 1.0 / self.ts;
        let f = self.filter.response(f_hz, fs);
        (self.pid.pi_response(f_hz) * f + self.pid.d_response(f_hz) * f)
            * self.actuator(f_hz)
            * self.plant_rate(f_hz)
    }

    /// Closed loop from the angle command to the camera angle.
    pub fn closed_loop(&self, f_hz: f64) -> Complex64 {
        let fwd = self.pid.pi_response(f_hz)
            * self.angle_kp
            * self.actuator(f_hz)
            * self.plant_angle(f_hz);
        fwd / (1.0 + self.loop_tf(f_hz))
    }

    /// The analysis grid: log-spaced from [`F_MIN_HZ`] to 0.45 of the control rate.
    pub fn grid(&self) -> Vec<f64> {
        let f_max = 0.45 / self.ts;
        let (a, b) = (F_MIN_HZ.ln(), f_max.ln());
        (0..GRID_POINTS)
            .map(|k| (a + (b - a) * k as f64 / (GRID_POINTS - 1) as f64).exp())
            .collect()
    }

    /// Margins and bandwidth.
    pub fn analyse(&self) -> LoopAnalysis {
        analyse_response(&self.grid(), |f| self.loop_tf(f), |f| self.closed_loop(f))
    }
}

/// Margins and bandwidth of one loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopAnalysis {
    /// Smallest phase margin over the gain crossovers, deg (negative: unstable).
    pub phase_margin_deg: f64,
    /// Frequency of the first gain crossover, Hz.
    pub crossover_hz: f64,
    /// Smallest gain margin over the phase crossovers above the first gain
    /// crossover, dB (`f64::INFINITY` is reported as a large number, 99).
    pub gain_margin_db: f64,
    /// Frequency of that phase crossover, Hz (0 when there is none).
    pub phase_crossover_hz: f64,
    /// -3 dB bandwidth of the angle closed loop, Hz.
    pub bandwidth_hz: f64,
    /// Number of gain crossovers (more than one: a resonance crosses 0 dB).
    pub gain_crossovers: usize,
}

/// Reported instead of an infinite gain margin.
pub const GM_NONE_DB: f64 = 99.0;

/// Margins from a sampled loop response `l(f)` and closed loop `t(f)` on `grid`.
pub fn analyse_response(
    grid: &[f64],
    l: impl Fn(f64) -> Complex64,
    t: impl Fn(f64) -> Complex64,
) -> LoopAnalysis {
    let vals: Vec<Complex64> = grid.iter().map(|&f| l(f)).collect();
    // Unwrapped phase, deg.
    let mut phase = Vec::with_capacity(vals.len());
    let mut prev = vals[0].arg();
    let mut offset = 0.0;
    for v in &vals {
        let a = v.arg();
        let d = a - prev;
        if d > PI {
            offset -= 2.0 * PI;
        } else if d < -PI {
            offset += 2.0 * PI;
        }
        prev = a;
        phase.push((a + offset).to_degrees());
    }
    let mag: Vec<f64> = vals.iter().map(|v| v.norm()).collect();
    let mut pm = f64::INFINITY;
    let mut f_c = 0.0;
    let mut n_c = 0;
    let mut i_first = None;
    for k in 1..grid.len() {
        if (mag[k - 1] >= 1.0) != (mag[k] >= 1.0) {
            let x = (mag[k - 1].ln()) / (mag[k - 1].ln() - mag[k].ln());
            let ph = phase[k - 1] + x * (phase[k] - phase[k - 1]);
            let m = (ph + 180.0).rem_euclid(360.0);
            let m = if m > 180.0 { m - 360.0 } else { m };
            if m < pm {
                pm = m;
            }
            if i_first.is_none() {
                i_first = Some(k);
                f_c = grid[k - 1] * (grid[k] / grid[k - 1]).powf(x);
            }
            n_c += 1;
        }
    }
    let mut gm = f64::INFINITY;
    let mut f_p = 0.0;
    if let Some(k0) = i_first {
        for k in k0.max(1)..grid.len() {
            // A crossing of -180 + n 360.
            let a = (phase[k - 1] + 180.0) / 360.0;
            let b = (phase[k] + 180.0) / 360.0;
            if a.floor() != b.floor() {
                let lev = a.floor().max(b.floor());
                let x = (lev - a) / (b - a);
                let m = mag[k - 1] * (mag[k] / mag[k - 1]).powf(x);
                let g = -20.0 * m.log10();
                if g < gm {
                    gm = g;
                    f_p = grid[k - 1] * (grid[k] / grid[k - 1]).powf(x);
                }
            }
        }
    }
    let t0 = t(grid[0]).norm();
    let mut bw = grid[grid.len() - 1];
    for &f in grid {
        if t(f).norm() < t0 * std::f64::consts::FRAC_1_SQRT_2 {
            bw = f;
            break;
        }
    }
    LoopAnalysis {
        phase_margin_deg: if pm.is_finite() { pm } else { 180.0 },
        crossover_hz: f_c,
        gain_margin_db: if gm.is_finite() { gm } else { GM_NONE_DB },
        phase_crossover_hz: f_p,
        bandwidth_hz: bw,
        gain_crossovers: n_c,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margins_of_an_integrator_with_delay_match_the_closed_form() {
        // L = w_c e^{-s tau}/s: PM = 90 - w_c tau (deg), phase crossover at
        // w = pi/(2 tau), GM = -20 log10(w_c / w_180).
        let wc = 100.0;
        let tau = 0.002;
        let grid: Vec<f64> = (0..4000)
            .map(|k| 0.5 * (1.0f64 + k as f64 * 0.003).powi(3))
            .collect();
        let l = |f: f64| {
            let s = Complex64::new(0.0, 2.0 * PI * f);
            wc * (-s * tau).exp() / s
        };
        let a = analyse_response(&grid, l, |f| l(f) / (1.0 + l(f)));
        let pm = 90.0 - (wc * tau).to_degrees();
        let gm = -20.0 * (wc / (PI / (2.0 * tau))).log10();
        assert!(
            (a.phase_margin_deg - pm).abs() < 0.05,
            "{} vs {pm}",
            a.phase_margin_deg
        );
        assert!(
            (a.gain_margin_db - gm).abs() < 0.05,
            "{} vs {gm}",
            a.gain_margin_db
        );
        assert!((a.crossover_hz - wc / (2.0 * PI)).abs() < 0.01);
    }

    #[test]
    fn rigid_plant_response_is_one_over_j_s_squared_at_low_frequency() {
        let cfg = GimbalConfig::default();
        let m = AxisModel::new(&cfg, 1);
        let f = 5.0;
        let w = 2.0 * PI * f;
        let want = 1.0 / ((m.j_cam + m.j_rotor) * w * w);
        let got = m.plant_angle(f).norm();
        assert!((got / want - 1.0).abs() < 0.01, "{got} vs {want}");
    }
}
