//! The gimbal controller: per body axis an angle P loop cascaded into a rate
//! PID (derivative on the measurement, filtered derivative, back-calculation
//! anti-windup, output limits), gyro low-pass and notch filters, and a
//! frame-IMU friction feed-forward.

use nalgebra::Vector3;
use num_complex::Complex64;

use crate::config::{AxisGains, ControllerConfig, GimbalConfig};
use crate::filters::{Biquad, LowPass1};
use crate::plant::PlantParams;

/// Most notches per axis.
pub const MAX_NOTCHES: usize = 3;
/// Speed scale of the smoothed Coulomb feed-forward, rad/s.
const FF_SMOOTH_RAD_S: f64 = 0.02;

/// A rate PID with derivative on the measurement.
#[derive(Debug, Clone, Copy)]
pub struct RatePid {
    /// Proportional gain, N m/(rad/s).
    pub kp: f64,
    /// Integral gain, N m/rad.
    pub ki: f64,
    /// Derivative gain, N m/(rad/s^2).
    pub kd: f64,
    /// Output limit (symmetric), N m.
    pub limit: f64,
    /// Back-calculation gain, 1/s (0: no anti-windup).
    pub aw: f64,
    dt: f64,
    integ: f64,
    prev_meas: f64,
    d_lpf: LowPass1,
    primed: bool,
}

impl RatePid {
    /// A PID at sample period `dt` seconds.
    pub fn new(kp: f64, ki: f64, kd: f64, d_filter_hz: f64, limit: f64, aw: f64, dt: f64) -> Self {
        Self {
            kp,
            ki,
            kd,
            limit,
            aw,
            dt,
            integ: 0.0,
            prev_meas: 0.0,
            d_lpf: LowPass1::new(d_filter_hz, 1.0 / dt),
            primed: false,
        }
    }

    /// One update: setpoint and measurement (rad/s); returns the limited output.
    #[inline]
    pub fn step(&mut self, setpoint: f64, meas: f64) -> f64 {
        if !self.primed {
            self.prev_meas = meas;
            self.primed = true;
        }
        let e = setpoint - meas;
        let d = self.d_lpf.step((meas - self.prev_meas) / self.dt);
        self.prev_meas = meas;
        let u = self.kp * e + self.integ - self.kd * d;
        let us = u.clamp(-self.limit, self.limit);
        // Back-calculation: bleed the integrator by the saturation excess.
        self.integ += self.dt * (self.ki * e + self.aw * (us - u));
        us
    }

    /// The integrator state, N m.
    pub fn integral(&self) -> f64 {
        self.integ
    }

    /// The filtered derivative's frequency response times `kd` (`kd D(z)`).
    pub fn d_response(&self, f_hz: f64) -> Complex64 {
        let fs = 1.0 / self.dt;
        let z1 = Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * f_hz / fs);
        (1.0 - z1) / self.dt * self.d_lpf.response(f_hz, fs) * self.kd
    }

    /// `kp + ki T z/(z-1)` at `f_hz`.
    pub fn pi_response(&self, f_hz: f64) -> Complex64 {
        let fs = 1.0 / self.dt;
        let z1 = Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * f_hz / fs);
        self.kp + self.ki * self.dt / (1.0 - z1)
    }
}

/// The gyro filter chain of one axis: a Butterworth low-pass then the notches.
#[derive(Debug, Clone, Copy)]
pub struct GyroFilter {
    stages: [Biquad; 1 + MAX_NOTCHES],
    n: usize,
}

impl GyroFilter {
    /// The chain for `gains` at sample rate `fs_hz`.
    pub fn new(lpf_hz: f64, gains: &AxisGains, fs_hz: f64) -> Self {
        let mut stages = [Biquad::identity(); 1 + MAX_NOTCHES];
        stages[0] = Biquad::lowpass(lpf_hz, std::f64::consts::FRAC_1_SQRT_2, fs_hz);
        let mut n = 1;
        for notch in gains.notches.iter().take(MAX_NOTCHES) {
            stages[n] = Biquad::notch(notch.freq_hz, notch.q, fs_hz);
            n += 1;
        }
        Self { stages, n }
    }
    /// Filters one sample.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        let mut y = x;
        for s in &mut self.stages[..self.n] {
            y = s.step(y);
        }
        y
    }
    /// Frequency response of the chain.
    pub fn response(&self, f_hz: f64, fs_hz: f64) -> Complex64 {
        self.stages[..self.n]
            .iter()
            .fold(Complex64::new(1.0, 0.0), |h, s| h * s.response(f_hz, fs_hz))
    }
}

/// The controller of all three axes.
#[derive(Debug, Clone)]
pub struct Controller {
    /// Rate PIDs `[roll, pitch, yaw]`.
    pub rate: [RatePid; 3],
    /// Angle loop gains, 1/s.
    pub angle_kp: Vector3<f64>,
    /// Gyro filters.
    pub gyro: [GyroFilter; 3],
    /// Rate command limit, rad/s.
    pub max_rate: f64,
    ff_lpf: [LowPass1; 3],
    ff_gain: f64,
    ff_viscous: Vector3<f64>,
    ff_coulomb: Vector3<f64>,
    /// Sample period, s.
    pub dt: f64,
}

impl Controller {
    /// The controller of a validated config, for the plant `plant`
    /// (its nominal friction is what the feed-forward compensates).
    pub fn new(cfg: &GimbalConfig, plant: &PlantParams) -> Self {
        let c: &ControllerConfig = &cfg.controller;
        let fs = cfg.sim.control_rate_hz;
        let dt = 1.0 / fs;
        let g = |i: usize| c.axis.get(i);
        let pid = |i: usize| {
            RatePid::new(
                g(i).rate_kp,
                g(i).rate_ki,
                g(i).rate_kd,
                g(i).d_filter_hz,
                plant.torque_limit[i],
                c.antiwindup_per_s,
                dt,
            )
        };
        Self {
            rate: [pid(0), pid(1), pid(2)],
            angle_kp: Vector3::new(g(0).angle_kp, g(1).angle_kp, g(2).angle_kp),
            gyro: [0, 1, 2].map(|i| GyroFilter::new(c.gyro_lpf_hz, g(i), fs)),
            max_rate: c.max_rate_deg_s.to_radians(),
            ff_lpf: [LowPass1::new(c.feedforward_lpf_hz, fs); 3],
            ff_gain: c.feedforward_gain,
            ff_viscous: plant.viscous,
            ff_coulomb: plant.coulomb,
            dt,
        }
    }

    /// Filters the bias-corrected gyro rates (call once per sample).
    #[inline]
    pub fn filter_gyro(&mut self, gyro: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.gyro[0].step(gyro.x),
            self.gyro[1].step(gyro.y),
            self.gyro[2].step(gyro.z),
        )
    }

    /// Rate commands from the attitude error (body frame rotation vector
    /// from the estimate to the command, rad) plus a commanded rate.
    #[inline]
    pub fn rate_command(&self, att_err: &Vector3<f64>, rate_ff: &Vector3<f64>) -> Vector3<f64> {
        (self.angle_kp.component_mul(att_err) + rate_ff)
            .map(|w| w.clamp(-self.max_rate, self.max_rate))
    }

    /// Body-axis torques from the rate PIDs.
    #[inline]
    pub fn rate_loop(&mut self, rate_cmd: &Vector3<f64>, rate_meas: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.rate[0].step(rate_cmd.x, rate_meas.x),
            self.rate[1].step(rate_cmd.y, rate_meas.y),
            self.rate[2].step(rate_cmd.z, rate_meas.z),
        )
    }

    /// Friction feed-forward per joint from the expected joint rates (rad/s,
    /// from the frame IMU), low-passed so propeller vibration is not fed to
    /// the motors.
    #[inline]
    pub fn feedforward(&mut self, joint_rate_expected: &Vector3<f64>) -> Vector3<f64> {
        let mut out = Vector3::zeros();
        if self.ff_gain == 0.0 {
            return out;
        }
        for i in 0..3 {
            let v = self.ff_lpf[i].step(joint_rate_expected[i]);
            out[i] = self.ff_gain
                * (self.ff_viscous[i] * v + self.ff_coulomb[i] * (v / FF_SMOOTH_RAD_S).tanh());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anti_windup_limits_the_integrator_during_saturation() {
        // A long saturating error: without anti-windup the integrator grows
        // without bound and the output stays saturated long after the error
        // reverses; with back-calculation it recovers at once.
        let dt = 1e-3;
        let run = |aw: f64| {
            let mut pid = RatePid::new(0.01, 1.0, 0.0, 100.0, 0.05, aw, dt);
            for _ in 0..2000 {
                pid.step(1.0, 0.0);
            }
            let integ = pid.integral();
            // The error reverses: count samples until the output leaves +limit.
            let mut n = 0;
            while pid.step(-0.2, 0.0) >= 0.05 - 1e-12 && n < 100_000 {
                n += 1;
            }
            (integ, n)
        };
        let (i_aw, n_aw) = run(200.0);
        let (i_no, n_no) = run(0.0);
        assert!(i_no > 1.9, "integrator without anti-windup {i_no}");
        assert!(i_aw < 0.05, "integrator with anti-windup {i_aw}");
        assert!(
            n_aw <= 1 && n_no > 1000,
            "recovery {n_aw} vs {n_no} samples"
        );
    }

    #[test]
    fn derivative_is_on_measurement_and_filtered() {
        let dt = 1.0 / 4000.0;
        // A setpoint step gives no derivative kick.
        let mut pid = RatePid::new(0.0, 0.0, 1e-3, 100.0, 10.0, 0.0, dt);
        pid.step(0.0, 0.0);
        assert_eq!(pid.step(5.0, 0.0), 0.0);
        // A measurement ramp of slope 2 rad/s^2: the filtered derivative
        // settles at -kd * 2.
        let mut pid = RatePid::new(0.0, 0.0, 1e-3, 50.0, 10.0, 0.0, dt);
        let mut u = 0.0;
        for k in 0..4000 {
            u = pid.step(0.0, 2.0 * k as f64 * dt);
        }
        assert!((u + 2e-3).abs() < 1e-9, "{u}");
        // The D filter: response magnitude at 50 Hz is kd w / sqrt(2) within 2 %.
        let h = pid.d_response(50.0).norm();
        let want = 1e-3 * 2.0 * std::f64::consts::PI * 50.0 / 2f64.sqrt();
        assert!((h / want - 1.0).abs() < 0.02, "{h} vs {want}");
        // ... and a measured sine at 400 Hz is attenuated by the filter.
        let mut pid = RatePid::new(0.0, 0.0, 1e-3, 50.0, 10.0, 0.0, dt);
        let w = 2.0 * std::f64::consts::PI * 400.0;
        let mut peak: f64 = 0.0;
        for k in 0..8000 {
            let y = pid.step(0.0, (w * k as f64 * dt).sin());
            if k > 4000 {
                peak = peak.max(y.abs());
            }
        }
        let raw = 1e-3 * w;
        assert!(
            peak < 0.2 * raw,
            "filtered D peak {peak} vs unfiltered {raw}"
        );
    }
}
