//! Camera attitude estimation from the camera gyro, the accelerometer and a
//! heading reference: a Mahony complementary filter with gyro-bias
//! integration (R. Mahony, T. Hamel, J.-M. Pflimlin, "Nonlinear
//! complementary filters on the special orthogonal group", IEEE TAC 2008).
//!
//! Roll and pitch are referenced to gravity (after the drone's acceleration
//! compensation); yaw has no gravity reference, so it is referenced to the
//! drone's heading plus the yaw encoder, as gimbals on DJI airframes do.

use nalgebra::{UnitQuaternion, Vector3};

use crate::config::EstimatorConfig;
use crate::plant::G_MPS2;

/// Accelerometer samples whose magnitude is further than this from 1 g
/// (fraction of g) are not used for the gravity correction.
const ACCEL_GATE: f64 = 0.3;

/// The estimator state.
#[derive(Debug, Clone)]
pub struct Estimator {
    att: UnitQuaternion<f64>,
    integral: Vector3<f64>,
    kp_acc: f64,
    kp_head: f64,
    ki: f64,
}

impl Estimator {
    /// An estimator starting at attitude `att` with bias estimate `bias`.
    pub fn new(cfg: &EstimatorConfig, att: UnitQuaternion<f64>, bias: Vector3<f64>) -> Self {
        Self {
            att,
            integral: -bias,
            kp_acc: cfg.accel_gain,
            kp_head: cfg.heading_gain,
            ki: cfg.bias_gain,
        }
    }

    /// Estimated attitude (world from camera).
    pub fn attitude(&self) -> UnitQuaternion<f64> {
        self.att
    }

    /// Estimated gyro bias, rad/s.
    pub fn bias(&self) -> Vector3<f64> {
        -self.integral
    }

    /// One update with the gyro (rad/s), the specific force (m/s^2, body
    /// frame) and the measured camera heading (rad), over `dt` seconds.
    /// Returns the bias-corrected rate used for propagation.
    pub fn update(
        &mut self,
        gyro: &Vector3<f64>,
        accel: &Vector3<f64>,
        heading_rad: f64,
        dt: f64,
    ) -> Vector3<f64> {
        let r = self.att.to_rotation_matrix();
        let up_est = r.inverse_transform_vector(&Vector3::z());
        let mut e = Vector3::zeros();
        let mut e_total = Vector3::zeros();
        let n = accel.norm();
        if n > 0.0 && (n / G_MPS2 - 1.0).abs() < ACCEL_GATE {
            let ea = (accel / n).cross(&up_est);
            e += ea * self.kp_acc;
            e_total += ea * self.kp_acc.signum();
        }
        let fwd = r * Vector3::x();
        let heading_est = fwd.y.atan2(fwd.x);
        let mut dh = heading_rad - heading_est;
        dh = (dh + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        let eh = up_est * dh;
        e += eh * self.kp_head;
        e_total += eh * self.kp_head.signum();
        self.integral += e_total * (self.ki * dt);
        let w = gyro + e + self.integral;
        self.att *= UnitQuaternion::from_scaled_axis(w * dt);
        w - e
    }
}

/// Heading (yaw of the optical axis about world z) of a camera attitude, rad.
pub fn heading_of(att: &UnitQuaternion<f64>) -> f64 {
    let fwd = att * Vector3::x();
    fwd.y.atan2(fwd.x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn converges_to_gravity_and_heading_and_learns_the_bias() {
        let cfg = EstimatorConfig {
            accel_gain: 1.0,
            heading_gain: 0.5,
            bias_gain: 0.1,
            accel_lpf_hz: 10.0,
        };
        let truth = UnitQuaternion::from_euler_angles(0.05, -0.08, 0.3);
        let bias = Vector3::new(0.01, -0.02, 0.015);
        let mut est = Estimator::new(&cfg, UnitQuaternion::identity(), Vector3::zeros());
        let accel = truth.inverse_transform_vector(&Vector3::new(0.0, 0.0, G_MPS2));
        let dt = 1e-3;
        for _ in 0..200_000 {
            est.update(&bias, &accel, heading_of(&truth), dt);
        }
        let err = (est.attitude().inverse() * truth).scaled_axis().norm();
        assert!(err < 1e-4, "attitude error {err}");
        assert!((est.bias() - bias).norm() < 1e-5, "bias {}", est.bias());
    }
}
