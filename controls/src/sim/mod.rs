//! Simulations of the study's experiments (chapters 3-4).
//!
//! # Brief overview
//! - [`pendulum`]: the Quanser SIP model (Table 3.1, (3.26)-(3.36)).
//! - [`sip`]: the SIP dual-loop design and the 300 s protocol (section 3.4).
//! - [`segway`]: the mini-Segway model (Table 4.1, (4.25)-(4.32)).
//! - [`segway_experiment`]: its dual-loop design, protocol and G_Rc/G_Rd sweeps.
//! - [`plots`]: time series and tuning-trend figures.
//! - [`sensors`]: encoders, filtered velocities, MPU-6050, complementary filter.

use nalgebra::DMatrix;
use num_complex::Complex64;

pub mod pendulum;
pub mod plots;
pub mod segway;
pub mod segway_experiment;
pub mod sensors;
pub mod sip;

/// Statistics of one protocol segment (a row of Tables 3.2 / 4.3-4.4).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Segment {
    /// Human-readable label (`"inner-loop"`, `"spshi p=0.2"`, `"G_Rd=0.3"`).
    pub label: String,
    /// Duty cycle of the outer hold, `None` for the inner-loop-only segment.
    pub duty: Option<f64>,
    /// Mean absolute cart displacement \[mm\].
    pub x_abs_avg_mm: f64,
    /// Mean absolute total control voltage \[V\].
    pub u_abs_avg_v: f64,
    /// Mean absolute outer (SHI) voltage \[V\].
    pub w_abs_avg_v: f64,
    /// Mean absolute pendulum / body pitch angle \[deg\].
    pub angle_abs_avg_deg: f64,
    /// Segway only: the outer weight gain G_Rd of the segment.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain_rd: Option<f64>,
}

/// Decimated time series of a run (SI units).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Trace {
    /// Time \[s\].
    pub t_s: Vec<f64>,
    /// Cart displacement \[m\].
    pub x_m: Vec<f64>,
    /// Pendulum / body pitch angle \[rad\].
    pub angle_rad: Vec<f64>,
    /// Total control voltage \[V\] (first motor for the Segway).
    pub u_v: Vec<f64>,
    /// Outer-loop SHI voltage \[V\].
    pub w_v: Vec<f64>,
}

pub(crate) fn mean_abs(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().map(|x| x.abs()).sum::<f64>() / v.len() as f64
    }
}

/// Builds a [`Segment`] from its samples (x in metres).
pub(crate) fn segment_stats(
    label: String,
    duty: Option<f64>,
    x_m: &[f64],
    u_v: &[f64],
    w_v: &[f64],
) -> Segment {
    Segment {
        label,
        duty,
        x_abs_avg_mm: 1e3 * mean_abs(x_m),
        u_abs_avg_v: mean_abs(u_v),
        w_abs_avg_v: mean_abs(w_v),
        angle_abs_avg_deg: 0.0,
        gain_rd: None,
    }
}

/// −3 dB bandwidth \[Hz\] of the SISO path `c (sI − A)⁻¹ b` of a stable system: the
/// lowest frequency above the magnitude's maximum where it has fallen to `1/√2` of
/// that maximum (for a low-pass path the maximum is the DC gain, so this is the usual
/// bandwidth; for a band-pass path, such as the stabilised pendulum angle whose DC gain
/// is 0, it is the upper −3 dB frequency). `None` if the magnitude never falls that
/// far below 10 kHz or the matrices do not fit.
pub fn bandwidth_hz(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<f64> {
    let n = a.nrows();
    if !a.is_square() || b.shape() != (n, 1) || c.shape() != (1, n) {
        return None;
    }
    let mag = |w: f64| -> Option<f64> {
        let m = DMatrix::<Complex64>::from_fn(n, n, |i, j| {
            let d = if i == j {
                Complex64::new(0.0, w)
            } else {
                Complex64::new(0.0, 0.0)
            };
            d - Complex64::new(a[(i, j)], 0.0)
        });
        let rhs = DMatrix::<Complex64>::from_fn(n, 1, |i, _| Complex64::new(b[(i, 0)], 0.0));
        let x = m.lu().solve(&rhs)?;
        let y: Complex64 = (0..n).map(|i| x[(i, 0)] * c[(0, i)]).sum();
        Some(y.norm())
    };
    // Log-spaced scan from 1 mrad/s to 2π·10 kHz.
    const POINTS: usize = 2000;
    let (lo, hi) = (1e-3f64.ln(), (std::f64::consts::TAU * 1e4).ln());
    let ws: Vec<f64> = (0..POINTS)
        .map(|k| (lo + (hi - lo) * k as f64 / (POINTS - 1) as f64).exp())
        .collect();
    let mags: Vec<f64> = ws.iter().map(|w| mag(*w)).collect::<Option<_>>()?;
    let (kmax, peak) =
        mags.iter().enumerate().fold(
            (0, f64::MIN),
            |acc, (k, m)| if *m > acc.1 { (k, *m) } else { acc },
        );
    let level = peak / std::f64::consts::SQRT_2;
    let k = (kmax..POINTS).find(|&k| mags[k] < level)?;
    if k == 0 {
        return None;
    }
    // Bisection between the bracketing scan points.
    let (mut w0, mut w1) = (ws[k - 1], ws[k]);
    for _ in 0..60 {
        let wm = (w0 * w1).sqrt();
        if mag(wm)? < level {
            w1 = wm;
        } else {
            w0 = wm;
        }
    }
    Some(w0 / std::f64::consts::TAU)
}
