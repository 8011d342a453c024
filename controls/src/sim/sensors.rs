//! Sensor and signal-path models shared by the pendulum and Segway experiments:
//! encoder quantisation, low-pass-filtered velocity estimates, the MPU-6050
//! gyroscope/accelerometer and the complementary filter, actuator saturation, and
//! the hold waveform as the inner loop samples it.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::hold::HoldShape;

/// Rounds `value` to the nearest multiple of `resolution` (an incremental encoder
/// reading); `resolution <= 0` disables quantisation.
pub fn quantise(value: f64, resolution: f64) -> f64 {
    if resolution > 0.0 {
        (value / resolution).round() * resolution
    } else {
        value
    }
}

/// Clamps `value` to `[-limit, limit]`.
pub fn saturate(value: f64, limit: f64) -> f64 {
    value.clamp(-limit, limit)
}

/// A first-order low-pass-filtered backward difference, `H(s) = wc s / (s + wc)`
/// discretised with a matched pole: `y_k = a y_{k-1} + (1 - a)(x_k - x_{k-1}) / Ts`,
/// `a = exp(-wc Ts)`. This is how the Quanser controllers estimate velocities from
/// encoder counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilteredDerivative {
    a: f64,
    inv_ts: f64,
    prev_input: f64,
    output: f64,
}

impl FilteredDerivative {
    /// A filter with cutoff `cutoff_rad_s` at sample period `ts_s`, starting at rest at `x0`.
    pub fn new(cutoff_rad_s: f64, ts_s: f64, x0: f64) -> Self {
        Self {
            a: (-cutoff_rad_s * ts_s).exp(),
            inv_ts: 1.0 / ts_s,
            prev_input: x0,
            output: 0.0,
        }
    }

    /// Feeds one sample, returns the velocity estimate.
    pub fn update(&mut self, x: f64) -> f64 {
        let raw = (x - self.prev_input) * self.inv_ts;
        self.prev_input = x;
        self.output = self.a * self.output + (1.0 - self.a) * raw;
        self.output
    }
}

/// Mean of the hold waveform `h(tau)` over `[tau0, tau1]` inside one period: what a
/// zero-order-held inner-rate sample of the SHI must carry so that the pulse area is
/// exact (the "interpolation within the outer period").
pub fn hold_tick_average(shape: &HoldShape, tau0_s: f64, tau1_s: f64) -> f64 {
    let width = tau1_s - tau0_s;
    if width <= 0.0 {
        return shape.value(tau0_s.max(0.0));
    }
    let lo = tau0_s.max(0.0);
    let hi = tau1_s.min(shape.on_s);
    if hi <= lo {
        return 0.0;
    }
    // ∫ c0 + c1 t / on dt over [lo, hi].
    let integral = shape.c0 * (hi - lo) + shape.c1 * (hi * hi - lo * lo) / (2.0 * shape.on_s);
    integral / width
}

/// The MPU-6050 gyroscope/accelerometer on the Segway body, with white noise and a
/// constant gyro bias. Defaults follow the InvenSense data sheet at the ±250 deg/s and
/// ±2 g ranges: gyro noise density 0.005 deg/s/√Hz, accelerometer 400 µg/√Hz, at
/// the sampled bandwidth.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Mpu6050 {
    /// Standard deviation of the gyro rate noise per sample \[rad/s\]. Default 0.0012.
    pub gyro_noise_rad_s: f64,
    /// Constant gyro bias \[rad/s\]. Default 0.01 (0.57 deg/s, within the ±20 deg/s ZRO spec after calibration).
    pub gyro_bias_rad_s: f64,
    /// Standard deviation of each accelerometer axis per sample \[m/s²\]. Default 0.028.
    pub accel_noise_m_s2: f64,
    /// Gyro LSB at ±250 deg/s \[rad/s\]. Default 1/131 deg/s.
    pub gyro_lsb_rad_s: f64,
    /// Accelerometer LSB at ±2 g \[m/s²\]. Default 9.81/16384.
    pub accel_lsb_m_s2: f64,
}

impl Default for Mpu6050 {
    fn default() -> Self {
        Self {
            gyro_noise_rad_s: 0.0012,
            gyro_bias_rad_s: 0.01,
            accel_noise_m_s2: 0.028,
            gyro_lsb_rad_s: (1.0f64 / 131.0).to_radians(),
            accel_lsb_m_s2: 9.81 / 16384.0,
        }
    }
}

/// One MPU-6050 reading: body pitch rate and the two accelerometer axes used for the
/// pitch angle (forward `ax`, vertical `az`, body frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    /// Pitch rate \[rad/s\].
    pub gyro_rad_s: f64,
    /// Body-x specific force \[m/s²\].
    pub ax_m_s2: f64,
    /// Body-z specific force \[m/s²\].
    pub az_m_s2: f64,
}

impl Mpu6050 {
    /// Reads the sensor for body pitch `theta` \[rad\], pitch rate `theta_dot` \[rad/s\] and
    /// horizontal acceleration of the sensor `accel_x_m_s2` (which corrupts the
    /// accelerometer's gravity direction, as on the real robot).
    pub fn read<R: Rng>(
        &self,
        rng: &mut R,
        theta: f64,
        theta_dot: f64,
        accel_x_m_s2: f64,
        g_m_s2: f64,
    ) -> ImuReading {
        let gn = Normal::new(0.0, self.gyro_noise_rad_s.max(0.0)).ok();
        let an = Normal::new(0.0, self.accel_noise_m_s2.max(0.0)).ok();
        let mut noise = |d: &Option<Normal<f64>>| d.map_or(0.0, |d| d.sample(rng));
        let (s, c) = theta.sin_cos();
        // Specific force (acceleration minus gravity) in the body frame, the x axis
        // mounted so that atan2(ax, az) reads +theta at rest: a forward acceleration
        // reads as a backward tilt.
        let ax = g_m_s2 * s - accel_x_m_s2 * c;
        let az = g_m_s2 * c + accel_x_m_s2 * s;
        ImuReading {
            gyro_rad_s: quantise(
                theta_dot + self.gyro_bias_rad_s + noise(&gn),
                self.gyro_lsb_rad_s,
            ),
            ax_m_s2: quantise(ax + noise(&an), self.accel_lsb_m_s2),
            az_m_s2: quantise(az + noise(&an), self.accel_lsb_m_s2),
        }
    }
}

/// The complementary filter of Fig. 4.9: `theta = k (theta + gyro Ts) + (1 - k) atan2(ax, az)`,
/// `k = tau / (tau + Ts)`, i.e. a high-pass on the integrated gyro and a low-pass on the
/// accelerometer angle with the common time constant `tau`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComplementaryFilter {
    k: f64,
    ts_s: f64,
    angle_rad: f64,
}

impl ComplementaryFilter {
    /// Filter with time constant `tau_s`, update period `ts_s`, initial angle `angle0_rad`.
    pub fn new(tau_s: f64, ts_s: f64, angle0_rad: f64) -> Self {
        Self {
            k: tau_s / (tau_s + ts_s),
            ts_s,
            angle_rad: angle0_rad,
        }
    }

    /// One update; returns the angle estimate \[rad\].
    pub fn update(&mut self, reading: &ImuReading) -> f64 {
        let acc_angle = reading.ax_m_s2.atan2(reading.az_m_s2);
        self.angle_rad =
            self.k * (self.angle_rad + reading.gyro_rad_s * self.ts_s) + (1.0 - self.k) * acc_angle;
        self.angle_rad
    }

    /// Current estimate \[rad\].
    pub fn angle_rad(&self) -> f64 {
        self.angle_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hold::{Amplitude, Hold};
    use approx::assert_abs_diff_eq;
    use rand::SeedableRng;

    #[test]
    fn quantiser_rounds_to_counts() {
        assert_abs_diff_eq!(quantise(0.0334, 0.023), 0.023, epsilon = 1e-12);
        assert_abs_diff_eq!(quantise(0.0346, 0.023), 0.046, epsilon = 1e-12);
        assert_eq!(quantise(0.1, 0.0), 0.1);
    }

    #[test]
    fn filtered_derivative_of_a_ramp_converges_to_slope() {
        let ts = 0.002;
        let mut f = FilteredDerivative::new(2.0 * std::f64::consts::PI * 20.0, ts, 0.0);
        let mut y = 0.0;
        for k in 1..=500 {
            y = f.update(3.0 * k as f64 * ts);
        }
        assert_abs_diff_eq!(y, 3.0, epsilon = 1e-9);
    }

    #[test]
    fn tick_averages_preserve_pulse_area() -> Result<(), crate::Error> {
        for hold in [Hold::Spshi, Hold::Ftshi, Hold::Btshi] {
            for duty in [0.2, 0.35, 0.8, 1.0] {
                let shape = hold.shape(0.3, duty, Amplitude::UnitHeight)?;
                let ts = 0.002;
                let area: f64 = (0..150)
                    .map(|i| hold_tick_average(&shape, i as f64 * ts, (i + 1) as f64 * ts) * ts)
                    .sum();
                let exact = shape.on_s * (shape.c0 + 0.5 * shape.c1);
                assert_abs_diff_eq!(area, exact, epsilon = 1e-12);
            }
        }
        Ok(())
    }

    #[test]
    fn complementary_filter_rejects_gyro_bias_and_tracks_tilt() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let imu = Mpu6050::default();
        let ts = 0.01;
        let mut cf = ComplementaryFilter::new(0.02 * 49.0, ts, 0.0);
        let theta = 0.05;
        for _ in 0..2000 {
            let r = imu.read(&mut rng, theta, 0.0, 0.0, 9.81);
            cf.update(&r);
        }
        // Steady-state error = bias * tau (the known complementary-filter offset).
        let tau = 0.02 * 49.0;
        assert_abs_diff_eq!(
            cf.angle_rad(),
            theta + imu.gyro_bias_rad_s * tau,
            epsilon = 3e-3
        );
    }
}
