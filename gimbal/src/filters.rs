//! Discrete filters of the controller: biquads (notch, low-pass) and a
//! first-order low-pass, with their exact frequency responses.
//!
//! Written by hand (a few lines each) because the inner loop must not allocate
//! and the coefficients come straight from the RBJ "Audio EQ Cookbook"
//! (R. Bristow-Johnson), which is also what BaseCam and Betaflight use.

use std::f64::consts::PI;

use num_complex::Complex64;

/// A biquad `H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)` in
/// transposed direct form II.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    s1: f64,
    s2: f64,
}

impl Biquad {
    /// The identity filter.
    pub fn identity() -> Self {
        Self::from_coefficients(1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    }

    fn from_coefficients(b0: f64, b1: f64, b2: f64, a0: f64, a1: f64, a2: f64) -> Self {
        Self {
            b0: b0 / a0,
            b1: b1 / a0,
            b2: b2 / a0,
            a1: a1 / a0,
            a2: a2 / a0,
            s1: 0.0,
            s2: 0.0,
        }
    }

    /// A notch at `f0_hz` with quality factor `q` (centre / -3 dB bandwidth)
    /// for sample rate `fs_hz`; unit gain at DC and Nyquist, zero gain at `f0_hz`.
    pub fn notch(f0_hz: f64, q: f64, fs_hz: f64) -> Self {
        let w0 = 2.0 * PI * f0_hz / fs_hz;
        let alpha = w0.sin() / (2.0 * q);
        let c = w0.cos();
        Self::from_coefficients(1.0, -2.0 * c, 1.0, 1.0 + alpha, -2.0 * c, 1.0 - alpha)
    }

    /// A second-order low-pass at `f0_hz` with quality factor `q`
    /// (`1/sqrt(2)` is Butterworth).
    pub fn lowpass(f0_hz: f64, q: f64, fs_hz: f64) -> Self {
        let w0 = 2.0 * PI * f0_hz / fs_hz;
        let alpha = w0.sin() / (2.0 * q);
        let c = w0.cos();
        let b = (1.0 - c) / 2.0;
        Self::from_coefficients(b, 2.0 * b, b, 1.0 + alpha, -2.0 * c, 1.0 - alpha)
    }

    /// Filters one sample.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.s1;
        self.s1 = self.b1 * x - self.a1 * y + self.s2;
        self.s2 = self.b2 * x - self.a2 * y;
        y
    }

    /// Sets the state to the steady state for a constant input `x`.
    pub fn reset_to(&mut self, x: f64) {
        let dc = (self.b0 + self.b1 + self.b2) / (1.0 + self.a1 + self.a2);
        let y = dc * x;
        self.s2 = self.b2 * x - self.a2 * y;
        self.s1 = self.b1 * x - self.a1 * y + self.s2;
    }

    /// Frequency response at `f_hz` for sample rate `fs_hz`.
    pub fn response(&self, f_hz: f64, fs_hz: f64) -> Complex64 {
        let z1 = Complex64::from_polar(1.0, -2.0 * PI * f_hz / fs_hz);
        let z2 = z1 * z1;
        (self.b0 + self.b1 * z1 + self.b2 * z2) / (1.0 + self.a1 * z1 + self.a2 * z2)
    }
}

/// First-order low-pass `y += a (x - y)`, the discrete equivalent (matched
/// pole) of `1 / (1 + s / w0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass1 {
    a: f64,
    y: f64,
}

impl LowPass1 {
    /// A low-pass with cut-off `fc_hz` at sample rate `fs_hz`.
    pub fn new(fc_hz: f64, fs_hz: f64) -> Self {
        Self {
            a: 1.0 - (-2.0 * PI * fc_hz / fs_hz).exp(),
            y: 0.0,
        }
    }
    /// Filters one sample.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        self.y += self.a * (x - self.y);
        self.y
    }
    /// The last output.
    pub fn value(&self) -> f64 {
        self.y
    }
    /// Frequency response at `f_hz` for sample rate `fs_hz`.
    pub fn response(&self, f_hz: f64, fs_hz: f64) -> Complex64 {
        let z1 = Complex64::from_polar(1.0, -2.0 * PI * f_hz / fs_hz);
        self.a / (1.0 - (1.0 - self.a) * z1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Amplitude of a filter's steady-state response to a unit sine, measured
    /// by simulation (independent of `response`).
    fn measured_gain(mut f: Biquad, f_hz: f64, fs_hz: f64) -> f64 {
        let n = (fs_hz * 4.0) as usize;
        let mut peak: f64 = 0.0;
        for k in 0..n {
            let y = f.step((2.0 * PI * f_hz * k as f64 / fs_hz).sin());
            if k > n / 2 {
                peak = peak.max(y.abs());
            }
        }
        peak
    }

    #[test]
    fn notch_attenuates_its_centre_and_passes_elsewhere() {
        let fs = 4000.0;
        let notch = Biquad::notch(110.0, 4.0, fs);
        assert!(notch.response(110.0, fs).norm() < 1e-9);
        // Simulated attenuation at the centre: below -40 dB.
        let g = measured_gain(notch, 110.0, fs);
        assert!(20.0 * g.log10() < -40.0, "centre gain {g}");
        // Far from the centre: within 0.5 dB of unity.
        for f in [5.0, 20.0, 600.0] {
            let g = measured_gain(notch, f, fs);
            assert!((20.0 * g.log10()).abs() < 0.5, "{f} Hz: {g}");
            assert!((notch.response(f, fs).norm() - g).abs() < 0.01);
        }
        // -3 dB at f0 (1 +- 1/(2Q)) approximately (bandwidth definition).
        let edge = notch.response(110.0 * (1.0 + 1.0 / 8.0), fs).norm();
        assert!((edge - 0.707).abs() < 0.08, "edge {edge}");
    }

    #[test]
    fn butterworth_lowpass_is_minus_3_db_at_cutoff() {
        let fs = 4000.0;
        let lp = Biquad::lowpass(200.0, std::f64::consts::FRAC_1_SQRT_2, fs);
        let g = measured_gain(lp, 200.0, fs);
        assert!((20.0 * g.log10() + 3.01).abs() < 0.1, "{g}");
        assert!((lp.response(0.0, fs).norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn first_order_matches_continuous_at_low_frequency() {
        let lp = LowPass1::new(50.0, 8000.0);
        let h = lp.response(50.0, 8000.0).norm();
        assert!((h - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.01, "{h}");
    }
}
