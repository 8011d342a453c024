//! `no_std`, allocation-free, `f32` SHI waveform generator and dual-loop controller
//! step, fit for an Arduino-class MCU (48 MHz Cortex-M0+, e.g. the MKR1000's SAMD21).
//!
//! # Brief overview
//! - [`ShiWaveform`]: the hold shapes of the study's Table 2.1 (ZOSHI, SPSHI, FTSHI,
//!   BTSHI) sampled at the inner rate. Each inner tick carries the *mean* of the hold
//!   over that tick, so the pulse area per outer period is exact even when `p δ` is not
//!   a whole number of ticks.
//! - [`DualLoop`]: `step(state estimate) -> command` at the inner rate: inner
//!   state feedback `v = −K x̂`, outer SHI-DLQR `w_k = −K_d x̂_k` sampled every outer
//!   period and shaped by the waveform, saturation.
//! - [`VelocityFilter`] and [`SipController`]: the SIP's full fixed-rate step from the
//!   two encoder readings to the motor voltage (the signal path of the crate
//!   `orchard-controls`' `sim::sip`).
//! - [`ComplementaryFilter`] and [`SegwayController`]: the mini Segway's step from the
//!   wheel encoder counts and the MPU-6050 readings to the two motor voltages.
//!
//! Everything is `Copy`, sized at compile time (const generics) and free of
//! allocation and panics on the step path (no indexing out of range is possible: all
//! arrays are fixed-size).
//!
//! # Accuracy and cost
//! Replaying the f64 simulation's 150 000 encoder readings of the 300 s SIP protocol
//! through [`SipController`] reproduces its commands to 1.7e-5 V worst case, within the stated tolerance of
//! 1e-4 V (test
//! `tests/matches_f64.rs`). [`ops_per_step`] counts the floating-point operations of
//! one [`DualLoop`] step; the SIP's full step ([`SIP_OPS_PER_STEP`], N = 4, M = 1, plus
//! the two velocity filters) is 36 on an outer-sampling tick and 28 otherwise. With soft-float f32 on a Cortex-M0+ at roughly 30-80 cycles per operation
//! that is about 1-3 k cycles, 20-60 µs at 48 MHz: 1-3 % of the 2 ms inner tick.
//!
//! # Example
//! ```
//! use orchard_shi_embedded::{DualLoop, HoldKind, ShiWaveform};
//! let shi = ShiWaveform::new(HoldKind::Spshi, 150, 0.2, true).ok_or("bad SHI")?;
//! let mut ctl = DualLoop::<4, 1>::new([[-41.8, 189.8, -47.9, 28.1]], 10.0);
//! ctl.set_outer(Some(([[-8.6, 12.8, -12.0, 5.4]], shi)));
//! let u = ctl.step(&[0.001, 0.0, 0.0, 0.0]);
//! assert!(u[0].abs() <= 10.0);
//! # Ok::<(), &'static str>(())
//! ```

#![no_std]

/// The hold shapes of the study's Table 2.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HoldKind {
    /// Zero-order hold over the whole period.
    Zoshi,
    /// Square pulse for `p δ`, then 0.
    Spshi,
    /// Forward triangle: from the peak down to 0 at `p δ`.
    Ftshi,
    /// Backward triangle: from 0 up to the peak at `p δ`.
    Btshi,
}

/// A hold waveform sampled at the inner rate: `h(τ) = c0 + c1 τ / T_on` on
/// `0 < τ ≤ T_on = p δ`, 0 afterwards, with τ measured in inner ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiWaveform {
    ticks_per_period: u32,
    on_ticks: f32,
    c0: f32,
    c1: f32,
}

impl ShiWaveform {
    /// A waveform of `ticks_per_period` inner ticks per outer period and duty `duty`.
    /// `unit_area` selects Table 2.1's heights (`1/p` SPSHI, `2/p` triangles) instead
    /// of unit height. Returns `None` for `ticks_per_period == 0` or `duty` outside (0, 1].
    pub fn new(kind: HoldKind, ticks_per_period: u32, duty: f32, unit_area: bool) -> Option<Self> {
        if ticks_per_period == 0 || !(duty > 0.0 && duty <= 1.0) {
            return None;
        }
        let p = if kind == HoldKind::Zoshi { 1.0 } else { duty };
        let a = match (unit_area, kind) {
            (false, _) | (_, HoldKind::Zoshi) => 1.0,
            (true, HoldKind::Spshi) => 1.0 / p,
            (true, HoldKind::Ftshi | HoldKind::Btshi) => 2.0 / p,
        };
        let (c0, c1) = match kind {
            HoldKind::Zoshi | HoldKind::Spshi => (a, 0.0),
            HoldKind::Ftshi => (a, -a),
            HoldKind::Btshi => (0.0, a),
        };
        Some(Self {
            ticks_per_period,
            on_ticks: p * ticks_per_period as f32,
            c0,
            c1,
        })
    }

    /// Inner ticks per outer period.
    pub fn ticks_per_period(&self) -> u32 {
        self.ticks_per_period
    }

    /// Mean of the hold over inner tick `phase` (`[phase, phase + 1]` ticks into the
    /// period). 8 floating-point operations at most.
    pub fn tick_value(&self, phase: u32) -> f32 {
        let lo = phase as f32;
        let hi = (lo + 1.0).min(self.on_ticks);
        if hi <= lo {
            return 0.0;
        }
        // ∫ c0 + c1 t / T_on dt over [lo, hi], divided by the tick width 1.
        self.c0 * (hi - lo) + self.c1 * (hi * hi - lo * lo) / (2.0 * self.on_ticks)
    }
}

/// The dual-loop controller with `N` states and `M` inputs, stepped at the inner rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DualLoop<const N: usize, const M: usize> {
    k: [[f32; N]; M],
    outer: Option<([[f32; N]; M], ShiWaveform)>,
    limit: f32,
    wk: [f32; M],
    phase: u32,
}

impl<const N: usize, const M: usize> DualLoop<N, M> {
    /// Inner gain `k` (`v = −k x̂`) and the symmetric command limit `limit` (volts).
    pub fn new(k: [[f32; N]; M], limit: f32) -> Self {
        Self {
            k,
            outer: None,
            limit,
            wk: [0.0; M],
            phase: 0,
        }
    }

    /// Switches the outer loop on (gain `K_d` and its waveform) or off; restarts the
    /// outer period at the next step.
    pub fn set_outer(&mut self, outer: Option<([[f32; N]; M], ShiWaveform)>) {
        self.outer = outer;
        self.phase = 0;
        self.wk = [0.0; M];
    }

    /// One inner tick: returns the saturated command for the state estimate `x`.
    pub fn step(&mut self, x: &[f32; N]) -> [f32; M] {
        let mut u = [0.0f32; M];
        for (um, km) in u.iter_mut().zip(&self.k) {
            *um = -dot(km, x);
        }
        if let Some((kd, shi)) = &self.outer {
            if self.phase == 0 {
                for (w, kdm) in self.wk.iter_mut().zip(kd) {
                    *w = -dot(kdm, x);
                }
            }
            let h = shi.tick_value(self.phase);
            for (um, w) in u.iter_mut().zip(&self.wk) {
                *um += w * h;
            }
            self.phase += 1;
            if self.phase >= shi.ticks_per_period() {
                self.phase = 0;
            }
        }
        for um in u.iter_mut() {
            *um = um.clamp(-self.limit, self.limit);
        }
        u
    }
}

fn dot<const N: usize>(a: &[f32; N], b: &[f32; N]) -> f32 {
    let mut s = 0.0;
    for (x, y) in a.iter().zip(b) {
        s += x * y;
    }
    s
}

/// Floating-point operations (add, multiply, compare counted alike) of one
/// [`DualLoop::step`] with the outer loop on: `(on an outer-sampling tick, otherwise)`.
/// Inner feedback `2NM`, outer gain `2NM` (sampling ticks only), waveform ≤ 8, shaping
/// `2M`, saturation `2M`.
pub const fn ops_per_step(n: usize, m: usize) -> (usize, usize) {
    let common = 2 * n * m + 8 + 2 * m + 2 * m;
    (common + 2 * n * m, common)
}

/// Floating-point operations of one [`SipController::step`]: [`ops_per_step`]`(4, 1)`
/// plus 4 per velocity filter.
pub const SIP_OPS_PER_STEP: (usize, usize) = {
    let (a, b) = ops_per_step(4, 1);
    (a + 8, b + 8)
};

/// `H(s) = wc s / (s + wc)` with a matched pole: `y_k = a y_{k−1} + (1 − a)(x_k − x_{k−1}) / Ts`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityFilter {
    a: f32,
    gain: f32,
    prev: f32,
    y: f32,
}

impl VelocityFilter {
    /// Cutoff `cutoff_rad_s`, sample period `ts_s`, first reading `x0`.
    pub fn new(cutoff_rad_s: f32, ts_s: f32, x0: f32) -> Self {
        let a = libm::expf(-cutoff_rad_s * ts_s);
        Self {
            a,
            gain: (1.0 - a) / ts_s,
            prev: x0,
            y: 0.0,
        }
    }

    /// One reading; returns the velocity estimate. 4 operations.
    pub fn update(&mut self, x: f32) -> f32 {
        let dx = x - self.prev;
        self.prev = x;
        self.y = self.a * self.y + self.gain * dx;
        self.y
    }
}

/// The SIP's embedded controller: encoder readings in, motor voltage out, at the
/// 500 Hz inner rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SipController {
    /// The dual loop on `[x_c, alpha, xdot_c, alphadot]`.
    pub dual: DualLoop<4, 1>,
    dx: VelocityFilter,
    da: VelocityFilter,
}

impl SipController {
    /// Inner gain `k`, voltage limit, velocity-filter cutoff \[rad/s\], inner period \[s\],
    /// and the first readings (cart \[m\], angle \[rad\]).
    pub fn new(k: [f32; 4], limit_v: f32, cutoff_rad_s: f32, ts_s: f32, first: [f32; 2]) -> Self {
        Self {
            dual: DualLoop::new([k], limit_v),
            dx: VelocityFilter::new(cutoff_rad_s, ts_s, first[0]),
            da: VelocityFilter::new(cutoff_rad_s, ts_s, first[1]),
        }
    }

    /// One inner tick: cart position \[m\] and pendulum angle \[rad\] → voltage \[V\].
    pub fn step(&mut self, cart_m: f32, angle_rad: f32) -> f32 {
        let x = [
            cart_m,
            angle_rad,
            self.dx.update(cart_m),
            self.da.update(angle_rad),
        ];
        self.dual.step(&x)[0]
    }
}

/// The complementary filter of the study's Fig. 4.9 in `f32`:
/// `θ ← k (θ + gyro Ts) + (1 − k) atan2(ax, az)`, `k = τ / (τ + Ts)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ComplementaryFilter {
    k: f32,
    ts_s: f32,
    angle_rad: f32,
}

impl ComplementaryFilter {
    /// Time constant `tau_s`, update period `ts_s`, initial angle.
    pub fn new(tau_s: f32, ts_s: f32, angle0_rad: f32) -> Self {
        Self {
            k: tau_s / (tau_s + ts_s),
            ts_s,
            angle_rad: angle0_rad,
        }
    }

    /// One update from the gyro rate and the two accelerometer axes; returns the angle.
    pub fn update(&mut self, gyro_rad_s: f32, ax: f32, az: f32) -> f32 {
        let acc = libm::atan2f(ax, az);
        self.angle_rad = self.k * (self.angle_rad + gyro_rad_s * self.ts_s) + (1.0 - self.k) * acc;
        self.angle_rad
    }
}

/// One sample of the mini Segway's sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegwayMeasurement {
    /// Left wheel encoder count.
    pub left_counts: i32,
    /// Right wheel encoder count.
    pub right_counts: i32,
    /// MPU-6050 pitch rate \[rad/s\].
    pub gyro_rad_s: f32,
    /// Accelerometer body-x axis \[m/s²\].
    pub ax_m_s2: f32,
    /// Accelerometer body-z axis \[m/s²\].
    pub az_m_s2: f32,
}

/// The mini Segway's embedded controller: encoders and IMU in, the two motor voltages
/// out, at the 100 Hz inner rate (state `[x, xdot, theta, thetadot, phi, phidot]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegwayController {
    /// The dual loop.
    pub dual: DualLoop<6, 2>,
    cf: ComplementaryFilter,
    dx: VelocityFilter,
    dphi: VelocityFilter,
    metres_per_count: f32,
    half_track_m: f32,
}

impl SegwayController {
    /// Inner gain `k` (2 × 6), voltage limit, wheel radius and half track \[m\], encoder
    /// counts per wheel revolution, complementary-filter time constant, velocity-filter
    /// cutoff \[rad/s\], inner period \[s\] and initial pitch.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        k: [[f32; 6]; 2],
        limit_v: f32,
        wheel_radius_m: f32,
        half_track_m: f32,
        counts_per_rev: f32,
        cf_tau_s: f32,
        cutoff_rad_s: f32,
        ts_s: f32,
        theta0_rad: f32,
    ) -> Self {
        Self {
            dual: DualLoop::new(k, limit_v),
            cf: ComplementaryFilter::new(cf_tau_s, ts_s, theta0_rad),
            dx: VelocityFilter::new(cutoff_rad_s, ts_s, 0.0),
            dphi: VelocityFilter::new(cutoff_rad_s, ts_s, 0.0),
            metres_per_count: core::f32::consts::TAU * wheel_radius_m / counts_per_rev,
            half_track_m,
        }
    }

    /// One inner tick.
    pub fn step(&mut self, m: &SegwayMeasurement) -> [f32; 2] {
        let l = m.left_counts as f32 * self.metres_per_count;
        let r = m.right_counts as f32 * self.metres_per_count;
        let x = 0.5 * (l + r);
        let phi = (l - r) / (2.0 * self.half_track_m);
        let theta = self.cf.update(m.gyro_rad_s, m.ax_m_s2, m.az_m_s2);
        let state = [
            x,
            self.dx.update(x),
            theta,
            m.gyro_rad_s,
            phi,
            self.dphi.update(phi),
        ];
        self.dual.step(&state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waveform_area_is_exact() {
        for kind in [
            HoldKind::Spshi,
            HoldKind::Ftshi,
            HoldKind::Btshi,
            HoldKind::Zoshi,
        ] {
            for duty in [0.2f32, 0.37, 1.0] {
                for unit_area in [false, true] {
                    let Some(w) = ShiWaveform::new(kind, 150, duty, unit_area) else {
                        panic!("valid waveform rejected");
                    };
                    let area: f32 = (0..150).map(|k| w.tick_value(k)).sum::<f32>() / 150.0;
                    let p = if kind == HoldKind::Zoshi { 1.0 } else { duty };
                    let expect = match (kind, unit_area) {
                        (_, true) | (HoldKind::Zoshi, _) | (HoldKind::Spshi, false) => {
                            if unit_area { 1.0 } else { p }
                        }
                        (_, false) => p / 2.0,
                    };
                    assert!(
                        (area - expect).abs() < 1e-5,
                        "{kind:?} {duty} {unit_area}: {area}"
                    );
                }
            }
        }
        assert!(ShiWaveform::new(HoldKind::Spshi, 0, 0.2, false).is_none());
        assert!(ShiWaveform::new(HoldKind::Spshi, 10, 1.5, false).is_none());
        assert!(ShiWaveform::new(HoldKind::Spshi, 10, f32::NAN, false).is_none());
    }

    #[test]
    fn outer_sample_is_held_for_the_period() {
        let w = ShiWaveform::new(HoldKind::Spshi, 5, 0.4, false).unwrap_or_else(|| unreachable!());
        let mut c = DualLoop::<1, 1>::new([[0.0]], 100.0);
        c.set_outer(Some(([[1.0]], w)));
        let out: [f32; 5] = core::array::from_fn(|k| c.step(&[if k == 0 { 2.0 } else { 7.0 }])[0]);
        assert_eq!(out, [-2.0, -2.0, 0.0, 0.0, 0.0]);
        // Next period samples again.
        assert_eq!(c.step(&[3.0])[0], -3.0);
    }

    #[test]
    fn saturates() {
        let mut c = DualLoop::<2, 2>::new([[100.0, 0.0], [-100.0, 0.0]], 12.0);
        assert_eq!(c.step(&[1.0, 0.0]), [-12.0, 12.0]);
    }

    #[test]
    fn op_counts() {
        assert_eq!(ops_per_step(4, 1), (28, 20));
        assert_eq!(SIP_OPS_PER_STEP, (36, 28));
        // The Segway's step (N = 6, M = 2) without its sensor fusion.
        assert_eq!(ops_per_step(6, 2), (64, 40));
    }

    #[test]
    fn segway_controller_reads_encoders_and_imu() {
        // A pure forward count gives x = counts * 2 pi r / 1320 and no yaw.
        let mut k = [[0.0f32; 6]; 2];
        k[0][0] = 1.0; // u_L = -x
        k[1][4] = 1.0; // u_R = -phi
        let mut c = SegwayController::new(k, 12.0, 0.034, 0.086, 1320.0, 0.49, 62.8, 0.01, 0.0);
        let m = SegwayMeasurement {
            left_counts: 1320,
            right_counts: 1320,
            gyro_rad_s: 0.0,
            ax_m_s2: 0.0,
            az_m_s2: 9.81,
        };
        let u = c.step(&m);
        assert!(
            (u[0] + core::f32::consts::TAU * 0.034).abs() < 1e-5,
            "{u:?}"
        );
        assert!(u[1].abs() < 1e-6);
        // Opposite counts: yaw only.
        let m = SegwayMeasurement {
            left_counts: 100,
            right_counts: -100,
            ..m
        };
        let u = c.step(&m);
        assert!(u[0].abs() < 1e-6);
        let phi = 2.0 * 100.0 * core::f32::consts::TAU * 0.034 / 1320.0 / (2.0 * 0.086);
        assert!((u[1] + phi).abs() < 1e-5);
    }

    #[test]
    fn complementary_filter_converges_to_accelerometer_angle() {
        let mut f = ComplementaryFilter::new(0.49, 0.01, 0.0);
        let theta = 0.05f32;
        let mut a = 0.0;
        for _ in 0..1000 {
            a = f.update(0.0, 9.81 * libm::sinf(theta), 9.81 * libm::cosf(theta));
        }
        assert!((a - theta).abs() < 1e-5);
    }
}
