//! Base (drone) motion at the gimbal mount: slow manoeuvres, the drone's
//! attitude response to wind gusts, and propeller vibration at the shaft rate
//! and blade-pass harmonics (angular and linear).
//!
//! The drone (about 3 kg, inertia two orders of magnitude above the camera's)
//! is treated as a motion source: the gimbal's reaction torques do not move it.

use std::f64::consts::PI;

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::config::{FlightConfig, Label};
use crate::plant::{BaseSample, G_MPS2, rot_from_angles};

/// Damping ratio of the drone's gust response (second order).
const GUST_ZETA: f64 = 0.7;

/// Which parts of the base motion are on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Disturbances {
    /// Manoeuvres and gust response.
    pub flight: bool,
    /// Propeller vibration.
    pub vibration: bool,
}

impl Disturbances {
    /// Everything on (the default flight profile).
    pub const ALL: Disturbances = Disturbances {
        flight: true,
        vibration: true,
    };
    /// A base at rest.
    pub const NONE: Disturbances = Disturbances {
        flight: false,
        vibration: false,
    };
}

/// One vibration component with its phases.
#[derive(Debug, Clone, Copy)]
struct Vib {
    label: Label,
    omega: f64,
    amp_rad: [f64; 3],
    acc_mps2: [f64; 3],
    phase: [(f64, f64); 3],
    acc_phase: [(f64, f64); 3],
    /// cos / sin of omega t, advanced by rotation each step.
    c: f64,
    s: f64,
    dc: f64,
    ds: f64,
}

/// Transmissibility of the rubber dampers (base-excited spring-damper)
/// `(2 z w s + w^2) / (s^2 + 2 z w s + w^2)` at `f_hz`; 1 when there are none.
///
/// The dampers are treated as a filter on the drone's motion: the gimbal's
/// reaction torques on the plate are neglected, and the same filter is used
/// for rotation and translation. Below 5 Hz (manoeuvres, gusts) it passes the
/// motion within 1 %, so it is applied to the vibration lines only.
pub fn isolator_response(cfg: &FlightConfig, f_hz: f64) -> num_complex::Complex64 {
    use num_complex::Complex64;
    if cfg.isolator_freq_hz <= 0.0 {
        return Complex64::new(1.0, 0.0);
    }
    let wn = 2.0 * PI * cfg.isolator_freq_hz;
    let s = Complex64::new(0.0, 2.0 * PI * f_hz);
    let z = cfg.isolator_damping;
    (2.0 * z * wn * s + wn * wn) / (s * s + 2.0 * z * wn * s + wn * wn)
}

/// Generator of the base motion, advanced in fixed steps.
#[derive(Debug, Clone)]
pub struct BaseMotion {
    dt: f64,
    t: f64,
    on: Disturbances,
    man_amp: [f64; 3],
    man_omega: [f64; 3],
    /// Manoeuvre phasors `(cos, sin)` of `w t`, advanced by rotation.
    man_phasor: [(f64, f64); 3],
    man_rot: [(f64, f64); 3],
    gust_omega: f64,
    gust_q: f64,
    gust_x: [f64; 3],
    gust_v: [f64; 3],
    gust_u: [f64; 3],
    gust_u_alpha: f64,
    tilt_accel: f64,
    vib: Vec<Vib>,
    rng: ChaCha8Rng,
}

impl BaseMotion {
    /// A generator stepping by `dt` seconds.
    pub fn new(cfg: &FlightConfig, dt: f64, on: Disturbances, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xba5e);
        let mut phase = || {
            let p: f64 = rand::Rng::random_range(&mut rng, 0.0..2.0 * PI);
            (p.cos(), p.sin())
        };
        let vib = cfg
            .vibration
            .iter()
            .map(|v| {
                let omega = 2.0 * PI * v.freq_hz;
                // The dampers' steady-state response to a sinusoid: scale the
                // amplitude and shift the phase (exact for a linear isolator).
                let iso = isolator_response(cfg, v.freq_hz);
                let shift = |(c, s): (f64, f64)| {
                    let (ic, is) = (iso.arg().cos(), iso.arg().sin());
                    (c * ic - s * is, s * ic + c * is)
                };
                Vib {
                    label: v.label,
                    omega,
                    amp_rad: v.angle_amp_deg.map(|a| a.to_radians() * iso.norm()),
                    acc_mps2: v.accel_amp_g.map(|g| g * G_MPS2 * iso.norm()),
                    phase: [shift(phase()), shift(phase()), shift(phase())],
                    acc_phase: [shift(phase()), shift(phase()), shift(phase())],
                    c: 1.0,
                    s: 0.0,
                    dc: (omega * dt).cos(),
                    ds: (omega * dt).sin(),
                }
            })
            .collect();
        let sigma = (cfg.gust_attitude_deg_per_mps * cfg.wind_mps).to_radians();
        let gust_omega = 2.0 * PI * cfg.gust_bandwidth_hz;
        // x'' + 2 z w x' + w^2 x = w^2 u with white u of intensity q has
        // variance q w / (4 z): pick q for the requested RMS attitude.
        let gust_q = 4.0 * GUST_ZETA * sigma * sigma / gust_omega;
        // The white drive is smoothed at 5x the bandwidth so the angular
        // acceleration stays physical (a rigid drone cannot jerk infinitely).
        let gust_u_alpha = 1.0 - (-5.0 * gust_omega * dt).exp();
        Self {
            dt,
            t: 0.0,
            on,
            man_amp: cfg.maneuver_amp_deg.map(f64::to_radians),
            man_omega: cfg.maneuver_period_s.map(|p| 2.0 * PI / p),
            man_phasor: [(1.0, 0.0); 3],
            man_rot: cfg
                .maneuver_period_s
                .map(|p| ((2.0 * PI / p * dt).cos(), (2.0 * PI / p * dt).sin())),
            gust_omega,
            gust_q,
            gust_x: [0.0; 3],
            gust_v: [0.0; 3],
            gust_u: [0.0; 3],
            gust_u_alpha,
            tilt_accel: cfg.tilt_accel_fraction,
            vib,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x9057),
        }
    }

    /// Current time, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Vibration components `(label, frequency Hz)`.
    pub fn vibration_lines(&self) -> Vec<(Label, f64)> {
        self.vib
            .iter()
            .map(|v| (v.label, v.omega / (2.0 * PI)))
            .collect()
    }

    /// The base motion now, plus the low-frequency linear acceleration (the
    /// part the drone's acceleration compensation can remove), world frame.
    pub fn sample(&self) -> (BaseSample, Vector3<f64>) {
        let mut ang = Vector3::zeros();
        let mut rate = Vector3::zeros();
        let mut acc = Vector3::zeros();
        let mut lin = Vector3::zeros();
        if self.on.flight {
            let w2 = self.gust_omega * self.gust_omega;
            for i in 0..3 {
                let (c, s) = self.man_phasor[i];
                let a = self.man_amp[i];
                let w = self.man_omega[i];
                let gx = self.gust_x[i];
                let gv = self.gust_v[i];
                let ga = w2 * (self.gust_u[i] - gx) - 2.0 * GUST_ZETA * self.gust_omega * gv;
                ang[i] = a * s + gx;
                rate[i] = a * w * c + gv;
                acc[i] = -a * w * w * s + ga;
            }
            // The drone accelerates where it tilts: pitch (nose down = +) forward, roll sideways.
            lin = Vector3::new(ang.y, -ang.x, 0.0) * (self.tilt_accel * G_MPS2);
        }
        let lowfreq_lin = lin;
        if self.on.vibration {
            for v in &self.vib {
                for i in 0..3 {
                    let (pc, ps) = v.phase[i];
                    let sn = v.s * pc + v.c * ps;
                    let cs = v.c * pc - v.s * ps;
                    ang[i] += v.amp_rad[i] * sn;
                    rate[i] += v.amp_rad[i] * v.omega * cs;
                    acc[i] -= v.amp_rad[i] * v.omega * v.omega * sn;
                    let (qc, qs) = v.acc_phase[i];
                    lin[i] += v.acc_mps2[i] * (v.s * qc + v.c * qs);
                }
            }
        }
        let rot = rot_from_angles(&ang);
        // World angular velocity of Rz(yaw) Rx(roll) Ry(pitch) from the Euler
        // rates; the acceleration drops the rate-product terms (small here).
        let (sr, cr) = ang.x.sin_cos();
        let (sy, cy) = ang.z.sin_cos();
        let ex = Vector3::new(cy, sy, 0.0);
        let ey = Vector3::new(-sy * cr, cy * cr, sr);
        let ez = Vector3::new(0.0, 0.0, 1.0);
        let w = ex * rate.x + ey * rate.y + ez * rate.z;
        let a = ex * acc.x + ey * acc.y + ez * acc.z;
        (
            BaseSample {
                rot,
                rate: w,
                accel: a,
                lin_accel: lin,
            },
            lowfreq_lin,
        )
    }

    /// Advances by one step.
    pub fn advance(&mut self) {
        let dt = self.dt;
        if self.on.flight {
            let sd = (self.gust_q / dt).sqrt();
            let w = self.gust_omega;
            for i in 0..3 {
                let n: f64 = StandardNormal.sample(&mut self.rng);
                self.gust_u[i] += self.gust_u_alpha * (sd * n - self.gust_u[i]);
                let a = w * w * (self.gust_u[i] - self.gust_x[i])
                    - 2.0 * GUST_ZETA * w * self.gust_v[i];
                self.gust_v[i] += a * dt;
                self.gust_x[i] += self.gust_v[i] * dt;
            }
        }
        for (p, r) in self.man_phasor.iter_mut().zip(&self.man_rot) {
            let c = p.0 * r.0 - p.1 * r.1;
            let s = p.1 * r.0 + p.0 * r.1;
            let n = (c * c + s * s).sqrt();
            *p = (c / n, s / n);
        }
        for v in &mut self.vib {
            let c = v.c * v.dc - v.s * v.ds;
            let s = v.s * v.dc + v.c * v.ds;
            // Renormalise so the phasor's length cannot drift over long runs.
            let n = (c * c + s * s).sqrt();
            v.c = c / n;
            v.s = s / n;
        }
        self.t += dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GimbalConfig;

    #[test]
    fn vibration_rate_is_the_derivative_of_the_angle() {
        let cfg = GimbalConfig::default();
        let dt = 1.0 / 8000.0;
        let on = Disturbances {
            flight: false,
            vibration: true,
        };
        let mut m = BaseMotion::new(&cfg.flight, dt, on, 1);
        let (b0, _) = m.sample();
        m.advance();
        let (b1, _) = m.sample();
        // Finite-difference rate of the rotation vs the reported world rate.
        let d = b1.rot * b0.rot.transpose();
        let w_fd = Vector3::new(
            d[(2, 1)] - d[(1, 2)],
            d[(0, 2)] - d[(2, 0)],
            d[(1, 0)] - d[(0, 1)],
        ) / (2.0 * dt);
        let w_mid = (b0.rate + b1.rate) * 0.5;
        assert!(
            (w_fd - w_mid).norm() < 1e-2 * w_mid.norm().max(1e-3),
            "{w_fd} vs {w_mid}"
        );
    }

    #[test]
    fn gust_attitude_has_about_the_requested_rms() {
        let mut cfg = GimbalConfig::default();
        cfg.flight.maneuver_amp_deg = [0.0; 3];
        let dt = 1.0 / 1000.0;
        let on = Disturbances {
            flight: true,
            vibration: false,
        };
        let mut m = BaseMotion::new(&cfg.flight, dt, on, 3);
        let n = 600_000;
        let mut sum = 0.0;
        for _ in 0..n {
            m.advance();
            sum += m.gust_x[1].powi(2);
        }
        let rms_deg = (sum / n as f64).sqrt().to_degrees();
        let want = cfg.flight.gust_attitude_deg_per_mps * cfg.flight.wind_mps;
        assert!(
            (rms_deg / want - 1.0).abs() < 0.3,
            "rms {rms_deg} want {want}"
        );
    }
}
