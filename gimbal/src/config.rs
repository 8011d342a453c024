//! Gimbal configuration: the plant, sensors, disturbances and controller, read
//! from TOML.
//!
//! A config file only needs the values it changes: it is merged key by key onto
//! [`GimbalConfig::default`] (the study's setup: a 310 g FLIR Vue Pro R on a
//! 3-axis gimbal under a DJI Inspire 1-class drone, `configs/default.toml`).
//! A key the default does not have is an error naming its dotted path, so a
//! typo is never silently ignored.

use serde::{Deserialize, Serialize};

use crate::Error;

/// One value per gimbal axis. Axes are named in the camera body frame:
/// roll about x (optical axis), pitch about y, yaw about z (up). The joint
/// chain is base -> yaw -> roll -> pitch -> camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerAxis<T> {
    /// Roll (x) axis.
    pub roll: T,
    /// Pitch (y) axis.
    pub pitch: T,
    /// Yaw (z) axis.
    pub yaw: T,
}

impl<T: Copy> PerAxis<T> {
    /// The three values in axis order `[roll, pitch, yaw]`.
    pub fn to_array(&self) -> [T; 3] {
        [self.roll, self.pitch, self.yaw]
    }
    /// Builds from `[roll, pitch, yaw]`.
    pub fn from_array(a: [T; 3]) -> Self {
        Self {
            roll: a[0],
            pitch: a[1],
            yaw: a[2],
        }
    }
}

impl<T> PerAxis<T> {
    /// The value of axis `i` (0 roll, 1 pitch, 2 yaw).
    ///
    /// # Panics
    /// If `i > 2` (a programmer error).
    pub fn get(&self, i: usize) -> &T {
        match i {
            0 => &self.roll,
            1 => &self.pitch,
            2 => &self.yaw,
            _ => panic!("axis index {i} out of range"),
        }
    }
    /// Mutable access to axis `i` (0 roll, 1 pitch, 2 yaw).
    ///
    /// # Panics
    /// If `i > 2` (a programmer error).
    pub fn get_mut(&mut self, i: usize) -> &mut T {
        match i {
            0 => &mut self.roll,
            1 => &mut self.pitch,
            2 => &mut self.yaw,
            _ => panic!("axis index {i} out of range"),
        }
    }
}

/// Axis names in index order.
pub const AXIS_NAMES: [&str; 3] = ["roll", "pitch", "yaw"];

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GimbalConfig {
    /// Integration and run settings.
    pub sim: SimConfig,
    /// The camera payload.
    pub camera: CameraConfig,
    /// Motor, bearing and bracket of each joint.
    pub motor: PerAxis<MotorConfig>,
    /// Inertia of the gimbal links lumped onto each axis.
    pub links: LinksConfig,
    /// Camera IMU, frame IMU and heading reference.
    pub imu: ImuConfig,
    /// The drone's motion at the gimbal base.
    pub flight: FlightConfig,
    /// Attitude estimator.
    pub estimator: EstimatorConfig,
    /// Controller gains and filters.
    pub controller: ControllerConfig,
}

/// Integration and run settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Physics integration rate (RK4), Hz. Default 8000.
    pub physics_rate_hz: f64,
    /// Controller rate, Hz; must divide the physics rate. Default 4000.
    pub control_rate_hz: f64,
    /// Length of the flight-profile run, s. Default 60.
    pub duration_s: f64,
    /// Metrics ignore the first `settle_s` seconds. Default 1.
    pub settle_s: f64,
    /// Seed of every random stream (noise, gusts, phases). Default 7.
    pub seed: u64,
}

/// The camera payload (FLIR Vue Pro R by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Mass, kg. Default 0.310 (study, Table 5.3).
    pub mass_kg: f64,
    /// Box size along x (optical axis, with lens), y, z, in metres.
    /// Default 0.0574 x 0.0445 x 0.0445 (2.26" x 1.75" x 1.75").
    pub size_m: [f64; 3],
    /// Centre-of-mass offset from the pivot in the body frame, mm (balance
    /// error). Default [0.2, 0.2, 0.3].
    pub com_offset_mm: [f64; 3],
}

/// Inertia of the gimbal links lumped onto each axis (kg m^2): the camera tray
/// on all axes, plus the pitch motor and roll arm on roll and the roll motor
/// and yaw arm on yaw. This is a lumped model: the links move with the camera
/// (exact at zero joint angles, where the body and joint axes coincide).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinksConfig {
    /// Added inertia per axis, kg m^2. Default roll 8e-5, pitch 2e-5, yaw 2.0e-4.
    pub inertia_kgm2: PerAxis<f64>,
}

/// One joint's motor, bearing, cogging and bracket.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorConfig {
    /// Peak motor torque, N m (driver current limit).
    pub torque_limit_nm: f64,
    /// Rotor (and near-motor bracket) inertia about the joint, kg m^2.
    pub rotor_inertia_kgm2: f64,
    /// Kinetic (Coulomb) bearing friction, N m.
    pub coulomb_nm: f64,
    /// Static (breakaway) friction, N m; >= `coulomb_nm`.
    pub static_nm: f64,
    /// Viscous friction and back-EMF damping, N m s/rad.
    pub viscous_nms: f64,
    /// Cogging torque amplitude, N m.
    pub cogging_nm: f64,
    /// Cogging cycles per revolution (LCM of slots and poles: 84 for 12N14P).
    pub cogging_per_rev: f64,
    /// Torsional stiffness of the bracket between rotor and payload, N m/rad.
    pub bracket_stiffness_nm_rad: f64,
    /// Torsional damping of the bracket, N m s/rad.
    pub bracket_damping_nms: f64,
}

/// Camera IMU (on the camera tray), frame IMU (on the base) and the drone's
/// heading reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuConfig {
    /// Gyro white noise density, deg/s/sqrt(Hz). Default 0.0028 (ICM-42688-P class).
    pub gyro_noise_deg_s_rt_hz: f64,
    /// Gyro bias left after the power-on calibration, deg/s per axis.
    pub gyro_bias_residual_deg_s: [f64; 3],
    /// Gyro bias random walk, deg/s/sqrt(s).
    pub gyro_bias_walk_deg_s_rt_s: f64,
    /// Accelerometer white noise density, micro-g/sqrt(Hz), including the
    /// residual of the drone's acceleration compensation. Default 150.
    pub accel_noise_ug_rt_hz: f64,
    /// Frame IMU gyro noise density, deg/s/sqrt(Hz) (feed-forward input).
    pub frame_gyro_noise_deg_s_rt_hz: f64,
    /// Noise of the heading reference (drone compass/GNSS heading + yaw
    /// encoder) per control sample, deg.
    pub heading_noise_deg: f64,
    /// Fraction of the drone's linear acceleration that the acceleration
    /// compensation leaves in the accelerometer (0..1). Default 0.02.
    pub accel_comp_residual: f64,
}

/// One propeller vibration component at the gimbal base.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VibrationConfig {
    /// Label used in reports (e.g. `blade_pass`).
    pub label: Label,
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Angular vibration amplitude of the base per axis [roll, pitch, yaw], deg.
    pub angle_amp_deg: [f64; 3],
    /// Linear vibration amplitude of the base per world axis [x, y, z], g.
    pub accel_amp_g: [f64; 3],
}

/// Names of vibration components (a closed set keeps the config `Copy` and
/// the JSON keys predictable).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Label {
    /// Propeller shaft rate (1x rotor imbalance).
    Shaft,
    /// Blade-pass frequency (2x for two-blade propellers).
    BladePass,
    /// Second harmonic of the blade-pass frequency.
    #[serde(rename = "blade_pass_2")]
    BladePass2,
    /// Anything else.
    Other,
}

impl Label {
    /// The snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Label::Shaft => "shaft",
            Label::BladePass => "blade_pass",
            Label::BladePass2 => "blade_pass_2",
            Label::Other => "other",
        }
    }
}

/// The drone's motion at the gimbal base ("the default flight profile": a
/// slow pass along a tree row in gusty wind).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightConfig {
    /// Mean wind, m/s; at most 10 (the study's flight limit). Default 8.
    pub wind_mps: f64,
    /// RMS attitude response of the drone to gusts per m/s of wind, deg.
    /// Default 0.25 (2 deg RMS at 8 m/s).
    pub gust_attitude_deg_per_mps: f64,
    /// Bandwidth of the drone's gust response, Hz. Default 1.5.
    pub gust_bandwidth_hz: f64,
    /// Manoeuvre amplitude per axis [roll, pitch, yaw], deg.
    pub maneuver_amp_deg: [f64; 3],
    /// Manoeuvre period per axis, s.
    pub maneuver_period_s: [f64; 3],
    /// Horizontal acceleration per radian of tilt, as a fraction of g (the
    /// drone accelerates where it tilts). Default 0.5.
    pub tilt_accel_fraction: f64,
    /// Natural frequency of the rubber vibration dampers between the drone
    /// frame and the gimbal base plate, Hz (0: hard mount). Default 20.
    pub isolator_freq_hz: f64,
    /// Damping ratio of the dampers. Default 0.1.
    pub isolator_damping: f64,
    /// Propeller vibration at the drone frame (before the dampers).
    pub vibration: Vec<VibrationConfig>,
}

/// Mahony-style complementary attitude estimator (gyro + accelerometer +
/// heading reference, with gyro-bias integration).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Proportional gain of the gravity correction, rad/s. Default 0.2.
    pub accel_gain: f64,
    /// Proportional gain of the heading correction, rad/s. Default 0.05.
    pub heading_gain: f64,
    /// Integral (bias) gain, rad/s^2. Default 0.002.
    pub bias_gain: f64,
    /// Low-pass on the accelerometer before it is normalised, Hz. Default 10.
    /// Without it, correlated vibration on two axes rectifies into a tilt
    /// bias (the mean of `a_x / |a|` is not zero when `a_x` and `a_z` vibrate
    /// together).
    pub accel_lpf_hz: f64,
}

/// A biquad notch on the gyro signal of one axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NotchConfig {
    /// Centre frequency, Hz.
    pub freq_hz: f64,
    /// Quality factor (centre / -3 dB width).
    pub q: f64,
}

/// Controller gains of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisGains {
    /// Angle loop proportional gain, (rad/s)/rad = 1/s.
    pub angle_kp: f64,
    /// Rate loop proportional gain, N m/(rad/s).
    pub rate_kp: f64,
    /// Rate loop integral gain, N m/rad.
    pub rate_ki: f64,
    /// Rate loop derivative gain (on measurement), N m/(rad/s^2).
    pub rate_kd: f64,
    /// Low-pass cut-off of the derivative, Hz.
    pub d_filter_hz: f64,
    /// Up to 3 notches on the gyro.
    pub notches: Vec<NotchConfig>,
}

/// Controller: cascaded angle -> rate PID per body axis, with filters,
/// frame-IMU feed-forward and output limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Latency from gyro sample to torque at the motor, beyond one control
    /// period of computation (FOC/driver), microseconds. Default 250.
    pub delay_us: f64,
    /// Second-order low-pass on the gyro (Butterworth), Hz. Default 400.
    pub gyro_lpf_hz: f64,
    /// Rate command limit, deg/s. Default 400.
    pub max_rate_deg_s: f64,
    /// Anti-windup back-calculation gain, 1/s (0 disables anti-windup).
    pub antiwindup_per_s: f64,
    /// Frame-IMU friction feed-forward gain, 0..1 (0 disables).
    pub feedforward_gain: f64,
    /// Low-pass of the feed-forward, Hz.
    pub feedforward_lpf_hz: f64,
    /// Gains per axis.
    pub axis: PerAxis<AxisGains>,
}

/// The built-in default configuration (`configs/default.toml`).
pub const DEFAULT_TOML: &str = include_str!("../configs/default.toml");

impl Default for GimbalConfig {
    fn default() -> Self {
        // The shipped file is checked by a unit test, so this cannot fail at run time.
        toml::from_str(DEFAULT_TOML).unwrap_or_else(|e| panic!("configs/default.toml: {e}"))
    }
}

impl GimbalConfig {
    /// Parses a (possibly partial) TOML config, merging it onto the default,
    /// and validates it.
    ///
    /// # Errors
    /// [`Error::ConfigParse`] for TOML syntax or type errors,
    /// [`Error::UnknownField`] for a key the config does not have, and
    /// [`Error::InvalidConfig`] for out-of-range values.
    pub fn from_toml(text: &str) -> Result<Self, Error> {
        let user: toml::Table = toml::from_str(text).map_err(|e| Error::ConfigParse {
            message: e.message().to_string(),
        })?;
        let mut base =
            toml::Table::try_from(GimbalConfig::default()).map_err(|e| Error::ConfigParse {
                message: e.to_string(),
            })?;
        merge(&mut base, user, "")?;
        let cfg: GimbalConfig =
            toml::Value::Table(base)
                .try_into()
                .map_err(|e: toml::de::Error| Error::ConfigParse {
                    message: e.message().to_string(),
                })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The config as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), Error> {
        let s = &self.sim;
        positive("sim.physics_rate_hz", s.physics_rate_hz)?;
        positive("sim.control_rate_hz", s.control_rate_hz)?;
        if s.control_rate_hz > s.physics_rate_hz {
            return invalid("sim.control_rate_hz", "must not exceed sim.physics_rate_hz");
        }
        let ratio = s.physics_rate_hz / s.control_rate_hz;
        if (ratio - ratio.round()).abs() > 1e-9 {
            return invalid(
                "sim.control_rate_hz",
                "must divide sim.physics_rate_hz (integer ratio)",
            );
        }
        if s.physics_rate_hz < 1000.0 || s.physics_rate_hz > 64000.0 {
            return invalid("sim.physics_rate_hz", "must be within 1000..64000 Hz");
        }
        if s.control_rate_hz < 200.0 {
            return invalid("sim.control_rate_hz", "must be at least 200 Hz");
        }
        positive("sim.duration_s", s.duration_s)?;
        if s.duration_s > 3600.0 {
            return invalid("sim.duration_s", "must be at most 3600 s");
        }
        non_negative("sim.settle_s", s.settle_s)?;
        if s.settle_s >= s.duration_s {
            return invalid("sim.settle_s", "must be shorter than sim.duration_s");
        }
        let c = &self.camera;
        positive("camera.mass_kg", c.mass_kg)?;
        for (i, v) in c.size_m.iter().enumerate() {
            positive(&format!("camera.size_m[{i}]"), *v)?;
        }
        for (i, v) in c.com_offset_mm.iter().enumerate() {
            finite(&format!("camera.com_offset_mm[{i}]"), *v)?;
            if v.abs() > 50.0 {
                return invalid(
                    &format!("camera.com_offset_mm[{i}]"),
                    "must be within 50 mm",
                );
            }
        }
        for (i, name) in AXIS_NAMES.iter().enumerate() {
            non_negative(
                &format!("links.inertia_kgm2.{name}"),
                *self.links.inertia_kgm2.get(i),
            )?;
            let m = self.motor.get(i);
            let f = |k: &str| format!("motor.{name}.{k}");
            positive(&f("torque_limit_nm"), m.torque_limit_nm)?;
            positive(&f("rotor_inertia_kgm2"), m.rotor_inertia_kgm2)?;
            non_negative(&f("coulomb_nm"), m.coulomb_nm)?;
            non_negative(&f("static_nm"), m.static_nm)?;
            if m.static_nm < m.coulomb_nm {
                return invalid(&f("static_nm"), "must be at least coulomb_nm");
            }
            non_negative(&f("viscous_nms"), m.viscous_nms)?;
            non_negative(&f("cogging_nm"), m.cogging_nm)?;
            non_negative(&f("cogging_per_rev"), m.cogging_per_rev)?;
            positive(&f("bracket_stiffness_nm_rad"), m.bracket_stiffness_nm_rad)?;
            non_negative(&f("bracket_damping_nms"), m.bracket_damping_nms)?;
            let g = self.controller.axis.get(i);
            let f = |k: &str| format!("controller.axis.{name}.{k}");
            non_negative(&f("angle_kp"), g.angle_kp)?;
            non_negative(&f("rate_kp"), g.rate_kp)?;
            non_negative(&f("rate_ki"), g.rate_ki)?;
            non_negative(&f("rate_kd"), g.rate_kd)?;
            positive(&f("d_filter_hz"), g.d_filter_hz)?;
            below_nyquist(&f("d_filter_hz"), g.d_filter_hz, s.control_rate_hz)?;
            if g.notches.len() > 3 {
                return invalid(&f("notches"), "at most 3 notches per axis");
            }
            for (k, n) in g.notches.iter().enumerate() {
                positive(&f(&format!("notches[{k}].freq_hz")), n.freq_hz)?;
                below_nyquist(
                    &f(&format!("notches[{k}].freq_hz")),
                    n.freq_hz,
                    s.control_rate_hz,
                )?;
                positive(&f(&format!("notches[{k}].q")), n.q)?;
            }
        }
        let m = &self.imu;
        non_negative("imu.gyro_noise_deg_s_rt_hz", m.gyro_noise_deg_s_rt_hz)?;
        for (i, v) in m.gyro_bias_residual_deg_s.iter().enumerate() {
            finite(&format!("imu.gyro_bias_residual_deg_s[{i}]"), *v)?;
        }
        non_negative("imu.gyro_bias_walk_deg_s_rt_s", m.gyro_bias_walk_deg_s_rt_s)?;
        non_negative("imu.accel_noise_ug_rt_hz", m.accel_noise_ug_rt_hz)?;
        non_negative(
            "imu.frame_gyro_noise_deg_s_rt_hz",
            m.frame_gyro_noise_deg_s_rt_hz,
        )?;
        non_negative("imu.heading_noise_deg", m.heading_noise_deg)?;
        non_negative("imu.accel_comp_residual", m.accel_comp_residual)?;
        let fl = &self.flight;
        non_negative("flight.wind_mps", fl.wind_mps)?;
        if fl.wind_mps > MAX_WIND_MPS {
            return invalid(
                "flight.wind_mps",
                "above the 10 m/s flight limit: the drone must not fly",
            );
        }
        non_negative(
            "flight.gust_attitude_deg_per_mps",
            fl.gust_attitude_deg_per_mps,
        )?;
        positive("flight.gust_bandwidth_hz", fl.gust_bandwidth_hz)?;
        for i in 0..3 {
            finite(
                &format!("flight.maneuver_amp_deg[{i}]"),
                fl.maneuver_amp_deg[i],
            )?;
            positive(
                &format!("flight.maneuver_period_s[{i}]"),
                fl.maneuver_period_s[i],
            )?;
        }
        non_negative("flight.tilt_accel_fraction", fl.tilt_accel_fraction)?;
        non_negative("flight.isolator_freq_hz", fl.isolator_freq_hz)?;
        non_negative("flight.isolator_damping", fl.isolator_damping)?;
        if fl.isolator_freq_hz > 0.0 && fl.isolator_damping <= 0.0 {
            return invalid(
                "flight.isolator_damping",
                "must be positive when the isolator is on",
            );
        }
        for (k, v) in fl.vibration.iter().enumerate() {
            positive(&format!("flight.vibration[{k}].freq_hz"), v.freq_hz)?;
            below_nyquist(
                &format!("flight.vibration[{k}].freq_hz"),
                v.freq_hz,
                s.physics_rate_hz,
            )?;
            for i in 0..3 {
                finite(
                    &format!("flight.vibration[{k}].angle_amp_deg[{i}]"),
                    v.angle_amp_deg[i],
                )?;
                finite(
                    &format!("flight.vibration[{k}].accel_amp_g[{i}]"),
                    v.accel_amp_g[i],
                )?;
            }
        }
        let e = &self.estimator;
        non_negative("estimator.accel_gain", e.accel_gain)?;
        non_negative("estimator.heading_gain", e.heading_gain)?;
        non_negative("estimator.bias_gain", e.bias_gain)?;
        positive("estimator.accel_lpf_hz", e.accel_lpf_hz)?;
        below_nyquist("estimator.accel_lpf_hz", e.accel_lpf_hz, s.control_rate_hz)?;
        let c = &self.controller;
        non_negative("controller.delay_us", c.delay_us)?;
        if c.delay_us > MAX_DELAY_US {
            return invalid("controller.delay_us", "must be at most 4000 us");
        }
        positive("controller.gyro_lpf_hz", c.gyro_lpf_hz)?;
        below_nyquist("controller.gyro_lpf_hz", c.gyro_lpf_hz, s.control_rate_hz)?;
        positive("controller.max_rate_deg_s", c.max_rate_deg_s)?;
        non_negative("controller.antiwindup_per_s", c.antiwindup_per_s)?;
        non_negative("controller.feedforward_gain", c.feedforward_gain)?;
        if c.feedforward_gain > 1.5 {
            return invalid("controller.feedforward_gain", "must be within 0..1.5");
        }
        positive("controller.feedforward_lpf_hz", c.feedforward_lpf_hz)?;
        below_nyquist(
            "controller.feedforward_lpf_hz",
            c.feedforward_lpf_hz,
            s.control_rate_hz,
        )?;
        Ok(())
    }
}

/// The study's flight limit: no flying above 10 m/s of wind.
pub const MAX_WIND_MPS: f64 = 10.0;
/// Largest accepted controller latency, microseconds.
const MAX_DELAY_US: f64 = 4000.0;

fn invalid<T>(field: &str, reason: &str) -> Result<T, Error> {
    Err(Error::InvalidConfig {
        field: field.to_string(),
        reason: reason.to_string(),
    })
}

fn finite(field: &str, v: f64) -> Result<(), Error> {
    if v.is_finite() {
        Ok(())
    } else {
        invalid(field, "must be a finite number")
    }
}

fn positive(field: &str, v: f64) -> Result<(), Error> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        invalid(field, &format!("must be positive, got {v}"))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), Error> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        invalid(field, &format!("must not be negative, got {v}"))
    }
}

fn below_nyquist(field: &str, f_hz: f64, rate_hz: f64) -> Result<(), Error> {
    if f_hz < 0.45 * rate_hz {
        Ok(())
    } else {
        invalid(
            field,
            &format!("{f_hz} Hz is too close to the Nyquist frequency of {rate_hz} Hz"),
        )
    }
}

/// Merges `user` onto `base` key by key; a key absent from `base` is an error
/// naming its dotted path. Arrays and scalars replace the base value.
fn merge(base: &mut toml::Table, user: toml::Table, path: &str) -> Result<(), Error> {
    for (key, value) in user {
        let full = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        match base.get_mut(&key) {
            None => return Err(Error::UnknownField { path: full }),
            Some(toml::Value::Table(b)) => match value {
                toml::Value::Table(u) => merge(b, u, &full)?,
                _ => {
                    return Err(Error::ConfigParse {
                        message: format!("{full}: expected a table"),
                    });
                }
            },
            Some(slot) => {
                // Arrays of tables (notches, vibration) are checked field by field
                // when the merged value is deserialised (deny_unknown_fields).
                *slot = value;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_file_parses_and_validates() -> Result<(), Error> {
        let cfg = GimbalConfig::from_toml(DEFAULT_TOML)?;
        assert_eq!(cfg, GimbalConfig::default());
        assert_eq!(cfg.camera.mass_kg, 0.310);
        Ok(())
    }

    #[test]
    fn partial_config_overrides_one_field() -> Result<(), Error> {
        let cfg = GimbalConfig::from_toml("[motor.yaw]\ncoulomb_nm = 0.0014\n")?;
        assert_eq!(cfg.motor.yaw.coulomb_nm, 0.0014);
        assert_eq!(
            cfg.motor.yaw.static_nm,
            GimbalConfig::default().motor.yaw.static_nm
        );
        Ok(())
    }

    #[test]
    fn unknown_field_is_named() {
        let err = GimbalConfig::from_toml("[motor.pitch]\ntorque_limt_nm = 1.0\n").unwrap_err();
        assert!(
            err.to_string().contains("motor.pitch.torque_limt_nm"),
            "{err}"
        );
        let err = GimbalConfig::from_toml(
            "[[controller.axis.roll.notches]]\nfreq_hz = 100.0\nq = 3.0\nwidth = 2.0\n",
        )
        .unwrap_err();
        assert!(err.to_string().contains("width"), "{err}");
    }

    #[test]
    fn bad_values_are_rejected_with_their_field() {
        for (text, field) in [
            (
                "[links.inertia_kgm2]\npitch = -1e-4\n",
                "links.inertia_kgm2.pitch",
            ),
            ("[sim]\ncontrol_rate_hz = 0.0\n", "sim.control_rate_hz"),
            ("[sim]\nphysics_rate_hz = 0.0\n", "sim.physics_rate_hz"),
            ("[camera]\nmass_kg = -0.3\n", "camera.mass_kg"),
            ("[flight]\nwind_mps = 14.0\n", "flight.wind_mps"),
            ("[sim]\ncontrol_rate_hz = 3000.0\n", "sim.control_rate_hz"),
        ] {
            let err = GimbalConfig::from_toml(text).unwrap_err();
            assert!(err.to_string().contains(field), "{text}: {err}");
        }
    }
}
