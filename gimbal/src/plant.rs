//! The gimbal plant: a rigid camera body on a yaw -> roll -> pitch joint chain
//! driven through flexible brackets by three brushless motors.
//!
//! # Model
//! - Camera (with the lumped links, see [`crate::config::LinksConfig`]): a
//!   rigid body about the pivot with full inertia tensor (box inertia, the
//!   parallel-axis term of the balance error and the link inertia), Euler's
//!   equations `I w' = T - w x I w`, attitude as a quaternion.
//! - Joint angles `q = [roll, pitch, yaw]` come from the camera's attitude
//!   relative to the base, `R_rel = Rz(yaw) Rx(roll) Ry(pitch)`; the joint
//!   axes in the camera frame are the columns of `A(q)`, so the relative body
//!   rate is `A q'` and a generalised joint torque `tau` acts on the camera as
//!   `A^-T tau` (the links are lumped, so no torque is lost on them).
//! - Each motor's rotor (inertia `J_m`, angle `phi` relative to its stator)
//!   drives the next link through a torsional bracket (stiffness `k`,
//!   damping `c`): joint torque `k (phi - q) + c (phi' - q')`. This two-mass
//!   system is what gives the gyro a structural resonance to notch.
//! - On the rotor: motor torque (clipped to the driver limit), Coulomb and
//!   static friction (Karnopp stick-slip, held over one step), viscous/back-EMF
//!   damping, cogging `-A sin(N phi)`, and the stator's inertial acceleration.
//! - Balance error: `r x m R^T (g - a)` with the base's linear acceleration.
//! - Mechanical stops at +-65 deg (stiff spring-damper).
//!
//! Integration: classical RK4 at the physics rate; friction is evaluated at
//! the start of each step (the Karnopp model needs the step length, and a
//! smooth `tanh` friction would be too stiff for any explicit method).

use nalgebra::{Matrix3, Quaternion, Vector3};

use crate::config::GimbalConfig;

/// Standard gravity, m/s^2.
pub const G_MPS2: f64 = 9.80665;
/// Mechanical joint range, +-65 deg (study, section 5.2.6.3).
pub const JOINT_LIMIT_DEG: f64 = 65.0;
/// Stiffness of the mechanical stops, N m/rad.
const STOP_STIFFNESS_NM_RAD: f64 = 2.0;
/// Damping of the mechanical stops, N m s/rad.
const STOP_DAMPING_NMS: f64 = 0.01;

/// Physical parameters of the plant, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantParams {
    /// Inertia of the camera body (with lumped links) about the pivot, body frame, kg m^2.
    pub inertia: Matrix3<f64>,
    /// Inverse of `inertia`.
    pub inertia_inv: Matrix3<f64>,
    /// Camera mass, kg.
    pub mass_kg: f64,
    /// Centre-of-mass offset from the pivot, body frame, m.
    pub com_offset_m: Vector3<f64>,
    /// Rotor inertia per joint `[roll, pitch, yaw]`, kg m^2.
    pub rotor_inertia: Vector3<f64>,
    /// Bracket stiffness per joint, N m/rad.
    pub stiffness: Vector3<f64>,
    /// Bracket damping per joint, N m s/rad.
    pub damping: Vector3<f64>,
    /// Viscous friction per joint, N m s/rad.
    pub viscous: Vector3<f64>,
    /// Coulomb friction per joint, N m.
    pub coulomb: Vector3<f64>,
    /// Static friction per joint, N m.
    pub stiction: Vector3<f64>,
    /// Cogging amplitude per joint, N m.
    pub cogging: Vector3<f64>,
    /// Cogging cycles per radian per joint.
    pub cogging_per_rad: Vector3<f64>,
    /// Motor torque limit per joint, N m.
    pub torque_limit: Vector3<f64>,
    /// Joint range, rad (symmetric).
    pub joint_limit_rad: f64,
    /// Gravity on/off (off for energy tests).
    pub gravity: bool,
}

impl PlantParams {
    /// Builds the parameters from a validated config.
    pub fn from_config(cfg: &GimbalConfig) -> Self {
        let c = &cfg.camera;
        let m = c.mass_kg;
        let [x, y, z] = c.size_m;
        let box_diag = Vector3::new(
            m * (y * y + z * z) / 12.0,
            m * (x * x + z * z) / 12.0,
            m * (x * x + y * y) / 12.0,
        );
        let r = Vector3::from(c.com_offset_mm) * 1e-3;
        // Parallel-axis theorem: I_pivot = I_com + m (|r|^2 E - r r^T).
        let parallel = m * (Matrix3::identity() * r.norm_squared() - r * r.transpose());
        let links = Vector3::from(cfg.links.inertia_kgm2.to_array());
        let inertia = Matrix3::from_diagonal(&(box_diag + links)) + parallel;
        let per = |f: &dyn Fn(&crate::config::MotorConfig) -> f64| {
            Vector3::new(f(&cfg.motor.roll), f(&cfg.motor.pitch), f(&cfg.motor.yaw))
        };
        Self {
            inertia,
            inertia_inv: inertia.try_inverse().unwrap_or_else(Matrix3::identity),
            mass_kg: m,
            com_offset_m: r,
            rotor_inertia: per(&|m| m.rotor_inertia_kgm2),
            stiffness: per(&|m| m.bracket_stiffness_nm_rad),
            damping: per(&|m| m.bracket_damping_nms),
            viscous: per(&|m| m.viscous_nms),
            coulomb: per(&|m| m.coulomb_nm),
            stiction: per(&|m| m.static_nm),
            cogging: per(&|m| m.cogging_nm),
            cogging_per_rad: per(&|m| m.cogging_per_rev / (2.0 * std::f64::consts::PI)),
            torque_limit: per(&|m| m.torque_limit_nm),
            joint_limit_rad: JOINT_LIMIT_DEG.to_radians(),
            gravity: true,
        }
    }

    /// Inertia of axis `i` of the camera side (diagonal term), kg m^2.
    pub fn axis_inertia(&self, i: usize) -> f64 {
        self.inertia[(i, i)]
    }
}

/// The base (gimbal mount) motion at one instant, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseSample {
    /// Attitude (world from base).
    pub rot: Matrix3<f64>,
    /// Angular velocity, world frame, rad/s.
    pub rate: Vector3<f64>,
    /// Angular acceleration, world frame, rad/s^2.
    pub accel: Vector3<f64>,
    /// Linear acceleration of the pivot, world frame, m/s^2.
    pub lin_accel: Vector3<f64>,
}

impl BaseSample {
    /// A base at rest, level.
    pub fn at_rest() -> Self {
        Self {
            rot: Matrix3::identity(),
            rate: Vector3::zeros(),
            accel: Vector3::zeros(),
            lin_accel: Vector3::zeros(),
        }
    }

    /// The midpoint of two samples (linear interpolation; the rotation is
    /// re-orthonormalised cheaply by the caller's use of small steps).
    pub fn lerp_mid(a: &BaseSample, b: &BaseSample) -> BaseSample {
        BaseSample {
            rot: (a.rot + b.rot) * 0.5,
            rate: (a.rate + b.rate) * 0.5,
            accel: (a.accel + b.accel) * 0.5,
            lin_accel: (a.lin_accel + b.lin_accel) * 0.5,
        }
    }
}

/// The plant state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Camera attitude (world from camera), unit quaternion `[w, x, y, z]`.
    pub att: Quaternion<f64>,
    /// Camera body rate, rad/s.
    pub rate: Vector3<f64>,
    /// Rotor angles relative to their stators `[roll, pitch, yaw]`, rad.
    pub rotor: Vector3<f64>,
    /// Rotor rates relative to their stators, rad/s.
    pub rotor_rate: Vector3<f64>,
}

impl PlantState {
    /// Camera level and at rest on a level base, brackets relaxed.
    pub fn at_rest() -> Self {
        Self {
            att: Quaternion::identity(),
            rate: Vector3::zeros(),
            rotor: Vector3::zeros(),
            rotor_rate: Vector3::zeros(),
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.att.coords.iter().all(|v| v.is_finite())
            && self.rate.iter().all(|v| v.is_finite())
            && self.rotor.iter().all(|v| v.is_finite())
            && self.rotor_rate.iter().all(|v| v.is_finite())
    }

    /// Camera attitude as a rotation matrix (world from camera).
    pub fn rot(&self) -> Matrix3<f64> {
        quat_to_rot(&self.att)
    }

    fn axpy(&self, h: f64, d: &PlantState) -> PlantState {
        PlantState {
            att: self.att + d.att * h,
            rate: self.rate + d.rate * h,
            rotor: self.rotor + d.rotor * h,
            rotor_rate: self.rotor_rate + d.rotor_rate * h,
        }
    }
}

/// Rotation matrix of a (not necessarily unit) quaternion, normalised.
#[inline]
pub fn quat_to_rot(q: &Quaternion<f64>) -> Matrix3<f64> {
    let n = q.norm();
    let (w, x, y, z) = (q.w / n, q.i / n, q.j / n, q.k / n);
    Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// Joint angles `[roll, pitch, yaw]` of a relative rotation
/// `R = Rz(yaw) Rx(roll) Ry(pitch)`.
#[inline]
pub fn joint_angles(r: &Matrix3<f64>) -> Vector3<f64> {
    let roll = r[(2, 1)].clamp(-1.0, 1.0).asin();
    let pitch = (-r[(2, 0)]).atan2(r[(2, 2)]);
    let yaw = (-r[(0, 1)]).atan2(r[(1, 1)]);
    Vector3::new(roll, pitch, yaw)
}

/// `Rz(yaw) Rx(roll) Ry(pitch)` from angles `[roll, pitch, yaw]`.
#[inline]
pub fn rot_from_angles(a: &Vector3<f64>) -> Matrix3<f64> {
    let (sr, cr) = a.x.sin_cos();
    let (sp, cp) = a.y.sin_cos();
    let (sy, cy) = a.z.sin_cos();
    // Rx(roll) Ry(pitch)
    let m = Matrix3::new(cp, 0.0, sp, sr * sp, cr, -sr * cp, -cr * sp, sr, cr * cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * m
}

/// The unit quaternion of `Rz(yaw) Rx(roll) Ry(pitch)` from `[roll, pitch, yaw]`.
#[inline]
pub fn quat_from_angles(a: &Vector3<f64>) -> nalgebra::UnitQuaternion<f64> {
    let (sr, cr) = (0.5 * a.x).sin_cos();
    let (sp, cp) = (0.5 * a.y).sin_cos();
    let (sy, cy) = (0.5 * a.z).sin_cos();
    let qz = Quaternion::new(cy, 0.0, 0.0, sy);
    let qx = Quaternion::new(cr, sr, 0.0, 0.0);
    let qy = Quaternion::new(cp, 0.0, sp, 0.0);
    nalgebra::UnitQuaternion::new_unchecked(qz * qx * qy)
}

/// `A(q)` straight from the relative rotation matrix (no trigonometry):
/// `sin(roll) = R21`, `cos(roll) sin(pitch) = -R20`, `cos(roll) cos(pitch) = R22`.
#[inline]
fn joint_axes_from_rot(r: &Matrix3<f64>) -> Matrix3<f64> {
    let sr = r[(2, 1)].clamp(-1.0, 1.0);
    let cr = (1.0 - sr * sr).sqrt().max(1e-9);
    let sp = -r[(2, 0)] / cr;
    let cp = r[(2, 2)] / cr;
    Matrix3::new(cp, 0.0, -sp * cr, 0.0, 1.0, sr, sp, 0.0, cp * cr)
}

/// The joint-axis matrix `A(q)`: its columns are the roll, pitch and yaw joint
/// axes in the camera frame, so `w_rel = A q'`.
#[inline]
pub fn joint_axes(q: &Vector3<f64>) -> Matrix3<f64> {
    let (sr, cr) = q.x.sin_cos();
    let (sp, cp) = q.y.sin_cos();
    Matrix3::new(cp, 0.0, -sp * cr, 0.0, 1.0, sr, sp, 0.0, cp * cr)
}

/// Quantities the derivative computes that the caller also needs.
#[derive(Debug, Clone, Copy)]
struct Aux {
    /// Rotor torque without friction, N m.
    rotor_torque_nofric: Vector3<f64>,
}

/// The plant with its state.
#[derive(Debug, Clone)]
pub struct Plant {
    /// Parameters.
    pub params: PlantParams,
    /// State.
    pub state: PlantState,
}

impl Plant {
    /// A plant at rest.
    pub fn new(params: PlantParams) -> Self {
        Self {
            params,
            state: PlantState::at_rest(),
        }
    }

    fn deriv(
        &self,
        s: &PlantState,
        base: &BaseSample,
        motor: &Vector3<f64>,
        friction: &Vector3<f64>,
    ) -> (PlantState, Aux) {
        let p = &self.params;
        let rc = quat_to_rot(&s.att);
        let rel = base.rot.transpose() * rc;
        let q = joint_angles(&rel);
        let a = joint_axes_from_rot(&rel);
        let a_inv = a.try_inverse().unwrap_or_else(Matrix3::identity);
        let w_rel = s.rate - rc.transpose() * base.rate;
        let qd = a_inv * w_rel;
        let mut tau_joint = p.stiffness.component_mul(&(s.rotor - q))
            + p.damping.component_mul(&(s.rotor_rate - qd));
        for i in 0..3 {
            let over = q[i].abs() - p.joint_limit_rad;
            if over > 0.0 {
                tau_joint[i] -=
                    q[i].signum() * over * STOP_STIFFNESS_NM_RAD + qd[i] * STOP_DAMPING_NMS;
            }
        }
        let mut torque = a_inv.transpose() * tau_joint;
        if p.gravity {
            let f = rc.transpose() * (Vector3::new(0.0, 0.0, -G_MPS2) - base.lin_accel) * p.mass_kg;
            torque += p.com_offset_m.cross(&f);
        }
        let w = s.rate;
        let rate_dot = p.inertia_inv * (torque - w.cross(&(p.inertia * w)));
        // Stator acceleration about each joint axis (the parent link is
        // approximated by the base here: exact for the yaw motor, and the
        // intermediate links follow the base to within the joint angles).
        let axes_world = rc * a;
        let stator_acc = axes_world.transpose() * base.accel;
        let mut rotor_torque = motor - tau_joint - p.viscous.component_mul(&s.rotor_rate);
        for i in 0..3 {
            if p.cogging[i] != 0.0 {
                rotor_torque[i] -= p.cogging[i] * (p.cogging_per_rad[i] * s.rotor[i]).sin();
            }
            rotor_torque[i] -= p.rotor_inertia[i] * stator_acc[i];
        }
        let rotor_acc = (rotor_torque + friction).component_div(&p.rotor_inertia);
        let omega = Quaternion::new(0.0, w.x, w.y, w.z);
        let d = PlantState {
            att: s.att * omega * 0.5,
            rate: rate_dot,
            rotor: s.rotor_rate,
            rotor_rate: rotor_acc,
        };
        (
            d,
            Aux {
                rotor_torque_nofric: rotor_torque,
            },
        )
    }

    /// Advances the plant by `dt` seconds with motor torques `motor` (clipped
    /// to the limits) while the base moves from `b0` to `b1` (`bm` at the
    /// midpoint). Returns the friction torque applied to each rotor.
    pub fn step(
        &mut self,
        dt: f64,
        b0: &BaseSample,
        bm: &BaseSample,
        b1: &BaseSample,
        motor: &Vector3<f64>,
    ) -> Vector3<f64> {
        let p = &self.params;
        let motor = Vector3::new(
            motor.x.clamp(-p.torque_limit.x, p.torque_limit.x),
            motor.y.clamp(-p.torque_limit.y, p.torque_limit.y),
            motor.z.clamp(-p.torque_limit.z, p.torque_limit.z),
        );
        let s = self.state;
        let zero = Vector3::zeros();
        let (mut k1, aux) = self.deriv(&s, b0, &motor, &zero);
        // Karnopp stick-slip: the friction that would stop the rotor within
        // this step, if static friction can supply it; else kinetic friction
        // opposing the resulting motion.
        let mut fric = Vector3::zeros();
        for i in 0..3 {
            if p.stiction[i] == 0.0 && p.coulomb[i] == 0.0 {
                continue;
            }
            let stop = -p.rotor_inertia[i] * s.rotor_rate[i] / dt - aux.rotor_torque_nofric[i];
            fric[i] = if stop.abs() <= p.stiction[i] {
                stop
            } else {
                p.coulomb[i] * stop.signum()
            };
        }
        k1.rotor_rate += fric.component_div(&p.rotor_inertia);
        let (k2, _) = self.deriv(&s.axpy(dt * 0.5, &k1), bm, &motor, &fric);
        let (k3, _) = self.deriv(&s.axpy(dt * 0.5, &k2), bm, &motor, &fric);
        let (k4, _) = self.deriv(&s.axpy(dt, &k3), b1, &motor, &fric);
        let h6 = dt / 6.0;
        let mut n = PlantState {
            att: s.att + (k1.att + (k2.att + k3.att) * 2.0 + k4.att) * h6,
            rate: s.rate + (k1.rate + (k2.rate + k3.rate) * 2.0 + k4.rate) * h6,
            rotor: s.rotor + (k1.rotor + (k2.rotor + k3.rotor) * 2.0 + k4.rotor) * h6,
            rotor_rate: s.rotor_rate
                + (k1.rotor_rate + (k2.rotor_rate + k3.rotor_rate) * 2.0 + k4.rotor_rate) * h6,
        };
        let norm = n.att.norm();
        if norm > 0.0 {
            n.att /= norm;
        }
        self.state = n;
        fric
    }

    /// Joint angles `[roll, pitch, yaw]` relative to a base attitude, rad.
    pub fn joint_angles(&self, base_rot: &Matrix3<f64>) -> Vector3<f64> {
        joint_angles(&(base_rot.transpose() * self.state.rot()))
    }

    /// Mechanical energy with the base at rest: kinetic (camera and rotors),
    /// bracket springs and cogging potential, J. Conserved when friction,
    /// damping, gravity and motor torques are zero.
    pub fn energy(&self) -> f64 {
        let p = &self.params;
        let s = &self.state;
        let q = joint_angles(&s.rot());
        let mut e = 0.5 * s.rate.dot(&(p.inertia * s.rate));
        for i in 0..3 {
            e += 0.5 * p.rotor_inertia[i] * s.rotor_rate[i].powi(2);
            e += 0.5 * p.stiffness[i] * (s.rotor[i] - q[i]).powi(2);
            if p.cogging[i] != 0.0 {
                e -=
                    p.cogging[i] / p.cogging_per_rad[i] * (p.cogging_per_rad[i] * s.rotor[i]).cos();
            }
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn frictionless() -> PlantParams {
        let mut p = PlantParams::from_config(&GimbalConfig::default());
        p.coulomb = Vector3::zeros();
        p.stiction = Vector3::zeros();
        p.viscous = Vector3::zeros();
        p.damping = Vector3::zeros();
        p.gravity = false;
        p
    }

    #[test]
    fn joint_angle_round_trip() {
        let a = Vector3::new(0.3, -0.5, 0.9);
        let r = rot_from_angles(&a);
        assert_relative_eq!(joint_angles(&r), a, epsilon = 1e-12);
        assert_relative_eq!(joint_axes_from_rot(&r), joint_axes(&a), epsilon = 1e-12);
        assert_relative_eq!(
            quat_from_angles(&a).to_rotation_matrix().into_inner(),
            r,
            epsilon = 1e-12
        );
        // A(q) maps joint rates to the relative body rate: check by finite differences.
        let qd = Vector3::new(0.2, -0.7, 0.4);
        let h = 1e-6;
        let r2 = rot_from_angles(&(a + qd * h));
        let skew = (r.transpose() * r2 - Matrix3::identity()) / h;
        let w = Vector3::new(skew[(2, 1)], skew[(0, 2)], skew[(1, 0)]);
        assert_relative_eq!(w, joint_axes(&a) * qd, epsilon = 1e-5);
    }

    /// Largest relative energy error over 1 s of a tumbling, unforced,
    /// frictionless plant integrated at `rate_hz`.
    fn energy_drift(rate_hz: f64) -> f64 {
        let mut plant = Plant::new(frictionless());
        // Tumble the camera on all three axes, with the cogging potential on.
        plant.state.rate = Vector3::new(0.8, -1.1, 0.6);
        plant.state.rotor_rate = Vector3::new(-0.5, 0.9, 0.2);
        let e0 = plant.energy();
        let base = BaseSample::at_rest();
        let dt = 1.0 / rate_hz;
        let mut worst: f64 = 0.0;
        for _ in 0..(rate_hz as usize) {
            plant.step(dt, &base, &base, &base, &Vector3::zeros());
            worst = worst.max((plant.energy() - e0).abs());
        }
        assert!(plant.joint_angles(&base.rot).abs().max() < 1.0);
        worst / e0
    }

    #[test]
    fn unforced_frictionless_plant_conserves_energy() {
        // The model is conservative: what remains is RK4's truncation error,
        // which must be small at 8 kHz and shrink like h^4 or faster.
        let d8 = energy_drift(8000.0);
        let d16 = energy_drift(16000.0);
        assert!(d8 < 1e-4, "relative energy drift {d8} at 8 kHz");
        assert!(
            d16 < d8 / 12.0,
            "drift {d16} at 16 kHz vs {d8} at 8 kHz: not an integration error"
        );
    }

    #[test]
    fn constant_torque_matches_two_mass_closed_form() {
        // Pitch axis, rigid-body + bracket: x = phi - theta obeys
        // x'' = tau/J_m - w_n^2 x, so theta(t) = (k x_ss / J_c)(t^2/2 - (1 - cos w_n t)/w_n^2).
        let mut p = frictionless();
        p.cogging = Vector3::zeros();
        p.com_offset_m = Vector3::zeros();
        let d = p.inertia.diagonal();
        p.inertia = Matrix3::from_diagonal(&d);
        p.inertia_inv = Matrix3::from_diagonal(&d.map(|v| 1.0 / v));
        let (jc, jm, k) = (d.y, p.rotor_inertia.y, p.stiffness.y);
        let tau = 0.01;
        let wn = (k * (1.0 / jm + 1.0 / jc)).sqrt();
        let x_ss = tau / (jm * wn * wn);
        let mut plant = Plant::new(p);
        let base = BaseSample::at_rest();
        let dt = 1.0 / 8000.0;
        let n = 800;
        for _ in 0..n {
            plant.step(dt, &base, &base, &base, &Vector3::new(0.0, tau, 0.0));
        }
        let t = n as f64 * dt;
        let theta = k * x_ss / jc * (t * t / 2.0 - (1.0 - (wn * t).cos()) / (wn * wn));
        let got = plant.joint_angles(&base.rot).y;
        assert_relative_eq!(got, theta, max_relative = 1e-6);
    }

    #[test]
    fn pendulum_steady_state_under_constant_torque() {
        // CoM 5 mm below the pivot: m g r sin(theta) = tau at rest.
        let mut p = PlantParams::from_config(&GimbalConfig::default());
        p.com_offset_m = Vector3::new(0.0, 0.0, -0.005);
        p.coulomb = Vector3::zeros();
        p.stiction = Vector3::zeros();
        p.cogging = Vector3::zeros();
        p.viscous = Vector3::new(0.002, 0.002, 0.002);
        let tau = 0.5 * p.mass_kg * G_MPS2 * 0.005;
        let mut plant = Plant::new(p);
        let base = BaseSample::at_rest();
        let dt = 1.0 / 4000.0;
        for _ in 0..(4000 * 6) {
            plant.step(dt, &base, &base, &base, &Vector3::new(0.0, tau, 0.0));
        }
        let q = plant.joint_angles(&base.rot);
        assert_relative_eq!(q.y, 30f64.to_radians(), epsilon = 1e-3);
        assert!(q.x.abs() < 1e-6 && q.z.abs() < 1e-6);
        assert!(plant.state.rate.norm() < 1e-4);
    }

    #[test]
    fn static_friction_holds_a_small_torque() {
        let mut p = PlantParams::from_config(&GimbalConfig::default());
        p.gravity = false;
        let tau = 0.5 * p.stiction.y;
        let mut plant = Plant::new(p);
        let base = BaseSample::at_rest();
        for _ in 0..4000 {
            plant.step(
                1.0 / 8000.0,
                &base,
                &base,
                &base,
                &Vector3::new(0.0, tau, 0.0),
            );
        }
        assert!(plant.joint_angles(&base.rot).y.abs() < 1e-3);
        assert!(plant.state.rotor_rate.y.abs() < 1e-2);
    }
}
