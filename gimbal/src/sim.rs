//! The closed-loop simulation: plant (RK4 at the physics rate), sensors,
//! estimator and controller (at the control rate), actuator latency and base
//! motion. Runs are parameterised by a [`Hook`] that sets the attitude
//! command, may override or add torque (relay, chirp) and observes each
//! control sample; the inner loop uses fixed-size types only and does not
//! allocate.

use std::collections::VecDeque;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::config::GimbalConfig;
use crate::disturbance::{BaseMotion, Disturbances};
use crate::estimator::{Estimator, heading_of};
use crate::filters::Biquad;
use crate::pid::Controller;
use crate::plant::{
    BaseSample, G_MPS2, Plant, PlantParams, joint_angles, joint_axes, quat_from_angles,
    quat_to_rot, rot_from_angles,
};

/// A run is declared diverged when the pointing error exceeds this, deg.
pub const DIVERGENCE_DEG: f64 = 60.0;

/// The attitude command at one control sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Commanded camera attitude as `[roll, pitch, yaw]` angles of
    /// `Rz(yaw) Rx(roll) Ry(pitch)` in the world frame, rad.
    pub angles: Vector3<f64>,
    /// Commanded body rate fed forward into the rate loop, rad/s.
    pub rate_ff: Vector3<f64>,
}

impl Default for Command {
    fn default() -> Self {
        Self {
            angles: Vector3::zeros(),
            rate_ff: Vector3::zeros(),
        }
    }
}

/// What a hook sees at each control sample.
#[derive(Debug, Clone, Copy)]
pub struct Observation {
    /// Time, s.
    pub t: f64,
    /// True camera body rate, rad/s.
    pub cam_rate: Vector3<f64>,
    /// Base angular rate expressed in the camera frame, rad/s.
    pub base_rate: Vector3<f64>,
    /// True pointing error: rotation vector from the camera to the command, body frame, rad.
    pub error: Vector3<f64>,
    /// Filtered, bias-corrected gyro used by the rate loop, rad/s.
    pub gyro: Vector3<f64>,
    /// Bias-corrected gyro before the filters, rad/s.
    pub gyro_raw: Vector3<f64>,
    /// Body-axis torque command (after the hook), N m.
    pub body_torque: Vector3<f64>,
    /// Motor torque commands (before the driver limit), N m.
    pub motor_torque: Vector3<f64>,
    /// Joint angles `[roll, pitch, yaw]`, rad.
    pub joints: Vector3<f64>,
    /// Base attitude angles `[roll, pitch, yaw]`, rad.
    pub base_angles: Vector3<f64>,
    /// The command in force.
    pub command: Command,
}

/// Customises a run.
pub trait Hook {
    /// Sets the command for time `t` (default: hold level, heading 0).
    fn command(&mut self, _t: f64, _cmd: &mut Command) {}
    /// May change the body-axis torque after the controller (relay, chirp).
    fn torque(&mut self, _t: f64, _gyro: &Vector3<f64>, _body_torque: &mut Vector3<f64>) {}
    /// Observes a control sample; return `false` to stop the run.
    fn observe(&mut self, _obs: &Observation) -> bool {
        true
    }
}

/// A hook that does nothing.
#[derive(Debug, Default)]
pub struct NoHook;
impl Hook for NoHook {}

/// Options of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions {
    /// Length, s.
    pub duration_s: f64,
    /// Which base motions are on.
    pub disturbances: Disturbances,
    /// Sensor noise and bias on/off.
    pub sensor_noise: bool,
    /// Seed offset (added to the config seed).
    pub seed: u64,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Simulated time reached, s.
    pub t_end_s: f64,
    /// Why the run diverged, if it did.
    pub diverged: Option<String>,
    /// Physics steps taken.
    pub physics_steps: u64,
}

/// Runs the closed loop for `opts.duration_s` seconds.
pub fn run<H: Hook>(cfg: &GimbalConfig, opts: &RunOptions, hook: &mut H) -> RunSummary {
    let params = PlantParams::from_config(cfg);
    run_with_params(cfg, params, opts, hook)
}

/// [`run`] with explicit plant parameters (tests switch parts of the physics off).
pub fn run_with_params<H: Hook>(
    cfg: &GimbalConfig,
    params: PlantParams,
    opts: &RunOptions,
    hook: &mut H,
) -> RunSummary {
    let dt = 1.0 / cfg.sim.physics_rate_hz;
    let n_sub = (cfg.sim.physics_rate_hz / cfg.sim.control_rate_hz).round() as u64;
    let tc = 1.0 / cfg.sim.control_rate_hz;
    let delay_steps = ((tc + cfg.controller.delay_us * 1e-6) / dt).round() as u64;
    let seed = cfg.sim.seed.wrapping_add(opts.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut base = BaseMotion::new(&cfg.flight, dt, opts.disturbances, seed);
    let mut ctrl = Controller::new(cfg, &params);
    let mut plant = Plant::new(params);

    let imu = &cfg.imu;
    let noise = opts.sensor_noise;
    let fs_c = cfg.sim.control_rate_hz;
    // White noise of density N per sqrt(Hz), sampled at fs behind an
    // anti-alias filter at fs/2: sigma = N sqrt(fs / 2).
    let gyro_sigma = imu.gyro_noise_deg_s_rt_hz.to_radians() * (fs_c / 2.0).sqrt();
    let frame_sigma = imu.frame_gyro_noise_deg_s_rt_hz.to_radians() * (fs_c / 2.0).sqrt();
    let accel_sigma = imu.accel_noise_ug_rt_hz * 1e-6 * G_MPS2 * (fs_c / 2.0).sqrt();
    let head_sigma = imu.heading_noise_deg.to_radians();
    let walk = imu.gyro_bias_walk_deg_s_rt_s.to_radians() * tc.sqrt();
    let mut bias = if noise {
        Vector3::from(imu.gyro_bias_residual_deg_s.map(f64::to_radians))
    } else {
        Vector3::zeros()
    };
    let resid = imu.accel_comp_residual;
    let lpf_hz = cfg.estimator.accel_lpf_hz;
    let mut acc_lpf = [Biquad::lowpass(lpf_hz, std::f64::consts::FRAC_1_SQRT_2, fs_c); 3];
    for f in &mut acc_lpf {
        f.reset_to(0.0);
    }
    acc_lpf[2].reset_to(G_MPS2);

    // Start: camera on the command, at rest; rotors on the joint angles.
    let mut cmd = Command::default();
    hook.command(0.0, &mut cmd);
    let q0 = quat_from_angles(&cmd.angles);
    let mut q_cmd = q0;
    let mut cmd_angles = cmd.angles;
    plant.state.att = *q0.quaternion();
    let (b_start, _) = base.sample();
    let rel0 = b_start.rot.transpose() * quat_to_rot(&plant.state.att);
    let j0 = joint_angles(&rel0);
    plant.state.rotor = j0;
    let a0 = joint_axes(&j0);
    plant.state.rotor_rate = a0.try_inverse().unwrap_or_else(Matrix3::identity)
        * (-(quat_to_rot(&plant.state.att).transpose() * b_start.rate));
    // The power-on calibration leaves the residual bias unknown to the estimator.
    let mut est = Estimator::new(&cfg.estimator, q0, Vector3::zeros());

    let mut queue: VecDeque<(u64, Vector3<f64>)> =
        VecDeque::with_capacity((delay_steps / n_sub.max(1) + 4) as usize);
    let mut motor_now = Vector3::zeros();
    let n_ticks = (opts.duration_s * fs_c).round() as u64;
    let mut step: u64 = 0;
    let (mut b_cur, mut lowfreq) = base.sample();
    let mut diverged = None;
    let div_rad = DIVERGENCE_DEG.to_radians();
    let gauss = |rng: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(rng) };
    let mut t = 0.0;

    for k in 0..n_ticks {
        t = k as f64 * tc;
        let rc = quat_to_rot(&plant.state.att);
        let rct = rc.transpose();
        // --- sensors ---
        let mut gyro = plant.state.rate + bias;
        let mut lin = b_cur.lin_accel - lowfreq * (1.0 - resid);
        lin.z += G_MPS2;
        let mut accel = rct * lin;
        let q_true = UnitQuaternion::from_quaternion(plant.state.att);
        let mut heading = heading_of(&q_true);
        let mut frame = b_cur.rot.transpose() * b_cur.rate;
        if noise {
            for i in 0..3 {
                gyro[i] += gyro_sigma * gauss(&mut rng);
                accel[i] += accel_sigma * gauss(&mut rng);
                frame[i] += frame_sigma * gauss(&mut rng);
                bias[i] += walk * gauss(&mut rng);
            }
            heading += head_sigma * gauss(&mut rng);
        }
        let joints = joint_angles(&(b_cur.rot.transpose() * rc));
        // --- estimation and control ---
        let accel = Vector3::new(
            acc_lpf[0].step(accel.x),
            acc_lpf[1].step(accel.y),
            acc_lpf[2].step(accel.z),
        );
        let corrected = est.update(&gyro, &accel, heading, tc);
        let filtered = ctrl.filter_gyro(&corrected);
        hook.command(t, &mut cmd);
        if cmd.angles != cmd_angles {
            q_cmd = quat_from_angles(&cmd.angles);
            cmd_angles = cmd.angles;
        }
        let est_err = (est.attitude().inverse() * q_cmd).scaled_axis();
        let rate_cmd = ctrl.rate_command(&est_err, &cmd.rate_ff);
        let mut body = ctrl.rate_loop(&rate_cmd, &filtered);
        hook.torque(t, &filtered, &mut body);
        let a = joint_axes(&joints);
        let a_inv = a.try_inverse().unwrap_or_else(Matrix3::identity);
        let rel = rot_from_angles(&joints);
        let expected_joint_rate = -(a_inv * (rel.transpose() * frame));
        let motor = a.transpose() * body + ctrl.feedforward(&expected_joint_rate);
        queue.push_back((step + delay_steps, motor));
        // --- observe ---
        let error = (q_true.inverse() * q_cmd).scaled_axis();
        let obs = Observation {
            t,
            cam_rate: plant.state.rate,
            base_rate: rct * b_cur.rate,
            error,
            gyro: filtered,
            gyro_raw: corrected,
            body_torque: body,
            motor_torque: motor,
            joints,
            base_angles: joint_angles(&b_cur.rot),
            command: cmd,
        };
        if !plant.state.is_finite()
            || !error.iter().all(|v| v.is_finite())
            || !motor.iter().all(|v| v.is_finite())
        {
            diverged = Some(format!("state became non-finite at t = {t:.3} s"));
            break;
        }
        let keep_going = hook.observe(&obs);
        if error.norm() > div_rad {
            diverged = Some(format!(
                "pointing error exceeded {DIVERGENCE_DEG} deg at t = {t:.3} s"
            ));
            break;
        }
        if !keep_going {
            break;
        }
        // --- physics ---
        for _ in 0..n_sub {
            while let Some(&(at, m)) = queue.front() {
                if at <= step {
                    motor_now = m;
                    queue.pop_front();
                } else {
                    break;
                }
            }
            base.advance();
            let (b_next, lf) = base.sample();
            let bm = BaseSample::lerp_mid(&b_cur, &b_next);
            plant.step(dt, &b_cur, &bm, &b_next, &motor_now);
            b_cur = b_next;
            lowfreq = lf;
            step += 1;
        }
    }
    RunSummary {
        t_end_s: t,
        diverged,
        physics_steps: step,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Last(Vector3<f64>, f64);
    impl Hook for Last {
        fn observe(&mut self, obs: &Observation) -> bool {
            self.0 = obs.error;
            self.1 = self.1.max(obs.error.norm());
            true
        }
    }

    #[test]
    fn holds_level_on_a_quiet_base() {
        let cfg = GimbalConfig::default();
        let opts = RunOptions {
            duration_s: 1.0,
            disturbances: Disturbances::NONE,
            sensor_noise: false,
            seed: 0,
        };
        let mut h = Last(Vector3::zeros(), 0.0);
        let s = run(&cfg, &opts, &mut h);
        assert!(s.diverged.is_none());
        // Only the balance error's gravity torque disturbs it; the integrator removes it.
        assert!(
            h.0.norm().to_degrees() < 0.005,
            "final error {}",
            h.0.norm().to_degrees()
        );
    }
}
