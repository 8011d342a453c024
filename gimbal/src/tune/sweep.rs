//! Chirp identification and loop shaping with automatic notch placement.

use std::f64::consts::PI;

use nalgebra::Vector3;
use num_complex::Complex64;
use serde_json::json;

use crate::Error;
use crate::config::{AxisGains, GimbalConfig, NotchConfig};
use crate::disturbance::Disturbances;
use crate::linear::{AxisModel, analyse_response};
use crate::sim::{Hook, Observation, RunOptions, run};

use super::{isolate, safe_gains, sig4};

/// Chirp band, Hz (the 1-150 Hz).
pub const CHIRP_F0_HZ: f64 = 1.0;
/// Upper end of the chirp band, Hz.
pub const CHIRP_F1_HZ: f64 = 150.0;
/// Chirp length, s.
const CHIRP_S: f64 = 6.0;
/// Settling before the chirp, s.
const LEAD_S: f64 = 0.3;
/// Chirp torque amplitude at 1 Hz, N m; it grows as sqrt(f) up to [`CHIRP_MAX_NM`]
/// so the response stays well above the bearing friction at high frequency
/// while the camera excursion stays small at low frequency.
const CHIRP_NM: f64 = 0.004;
/// Largest chirp torque amplitude, N m.
const CHIRP_MAX_NM: f64 = 0.03;
/// Half-width of the analysis window around each frequency (ratio).
const WINDOW_RATIO: f64 = 1.2;
/// Frequencies of the identified response.
const ID_POINTS: usize = 240;
/// A resonance is a peak this far above the rigid-body line (ratio).
const PEAK_RATIO: f64 = 1.4;
/// Quality factor of the placed notches.
const NOTCH_Q: f64 = 2.0;
/// Margins the loop shaping asks for (above the targets, for model error).
const PM_WANT_DEG: f64 = 50.0;
/// Gain margin the loop shaping asks for, dB.
const GM_WANT_DB: f64 = 8.0;
/// Integral corner as a fraction of the crossover.
const KI_CORNER: f64 = 0.2;
/// Angle-loop gain as a fraction of the rate crossover (0.4 settles faster
/// but costs about 4 deg of phase margin on this plant).
const ANGLE_RATIO: f64 = 0.33;

struct ChirpHook {
    axis: usize,
    k: f64,
    u: Vec<f64>,
    y: Vec<f64>,
    last_u: f64,
}

impl ChirpHook {
    fn phase(&self, t: f64) -> f64 {
        // Logarithmic sweep f(t) = f0 e^{k t}: phase = 2 pi f0 (e^{k t} - 1) / k.
        2.0 * PI * CHIRP_F0_HZ * ((self.k * t).exp() - 1.0) / self.k
    }
}

impl Hook for ChirpHook {
    fn torque(&mut self, t: f64, _gyro: &Vector3<f64>, body: &mut Vector3<f64>) {
        if t >= LEAD_S {
            let tc = t - LEAD_S;
            let f = CHIRP_F0_HZ * (self.k * tc).exp();
            let amp = (CHIRP_NM * f.sqrt()).min(CHIRP_MAX_NM);
            body[self.axis] += amp * self.phase(tc).sin();
        }
        self.last_u = body[self.axis];
    }
    fn observe(&mut self, o: &Observation) -> bool {
        if o.t >= LEAD_S {
            self.u.push(self.last_u);
            self.y.push(o.gyro_raw[self.axis]);
        }
        true
    }
}

/// The identified torque-to-gyro response of one axis.
#[derive(Debug, Clone)]
pub struct Identified {
    /// Frequencies, Hz.
    pub f_hz: Vec<f64>,
    /// Response (rad/s)/(N m), including hold and latency.
    pub h: Vec<Complex64>,
    /// Fitted rigid-body inertia, kg m^2.
    pub inertia: f64,
    /// Fitted latency (hold + delay), s.
    pub delay_s: f64,
    /// Resonances found: (frequency Hz, peak ratio over the rigid line).
    pub resonances: Vec<(f64, f64)>,
}

/// Runs the chirp on `axis` and identifies its response.
///
/// # Errors
/// [`Error::Tuning`] if the experiment diverges or the data are degenerate.
pub fn identify(cfg: &GimbalConfig, axis: usize) -> Result<Identified, Error> {
    let c = isolate(cfg, axis, &safe_gains());
    let fs = c.sim.control_rate_hz;
    let n = (CHIRP_S * fs) as usize;
    let mut h = ChirpHook {
        axis,
        k: (CHIRP_F1_HZ / CHIRP_F0_HZ).ln() / CHIRP_S,
        u: Vec::with_capacity(n + 2),
        y: Vec::with_capacity(n + 2),
        last_u: 0.0,
    };
    let opts = RunOptions {
        duration_s: LEAD_S + CHIRP_S,
        disturbances: Disturbances::NONE,
        sensor_noise: true,
        seed: 700 + axis as u64,
    };
    let s = run(&c, &opts, &mut h);
    let fail = |reason: String| Error::Tuning {
        method: "sweep",
        reason,
    };
    if let Some(d) = s.diverged {
        return Err(fail(format!("chirp experiment diverged: {d}")));
    }
    // The output lags the torque by the hold and latency, which the DFT
    // ratio captures as phase: H(f) = Y(f) / U(f).
    let (a, b) = (CHIRP_F0_HZ.ln(), CHIRP_F1_HZ.ln());
    let f_hz: Vec<f64> = (0..ID_POINTS)
        .map(|k| (a + (b - a) * k as f64 / (ID_POINTS - 1) as f64).exp())
        .collect();
    // Each frequency is estimated from the part of the record where the
    // sweep passes it (Hann-windowed), which keeps friction harmonics and
    // noise from the rest of the record out of the estimate.
    let k_sweep = h.k;
    let mut resp = Vec::with_capacity(ID_POINTS);
    for &f in &f_hz {
        let t_of = |x: f64| (x / CHIRP_F0_HZ).max(1.0).ln() / k_sweep;
        let (mut t0, mut t1) = (t_of(f / WINDOW_RATIO), t_of(f * WINDOW_RATIO));
        // At least 8 periods.
        let min_len = 8.0 / f;
        if t1 - t0 < min_len {
            let mid = 0.5 * (t0 + t1);
            t0 = mid - min_len / 2.0;
            t1 = mid + min_len / 2.0;
        }
        let k0 = ((t0 * fs).floor().max(0.0)) as usize;
        let k1 = ((t1 * fs).ceil() as usize).min(h.u.len());
        let mut yu = Complex64::new(0.0, 0.0);
        let mut uu = Complex64::new(0.0, 0.0);
        let len = (k1.saturating_sub(k0)).max(1) as f64;
        for k in k0..k1 {
            let x = (k - k0) as f64 / len;
            let win = 0.5 - 0.5 * (2.0 * PI * x).cos();
            let e = Complex64::from_polar(win, -2.0 * PI * f * k as f64 / fs);
            yu += e * h.y[k];
            uu += e * h.u[k];
        }
        resp.push(if uu.norm() > 0.0 {
            yu / uu
        } else {
            Complex64::new(0.0, 0.0)
        });
    }
    // Rigid-body fit over 5-40 Hz: |H| = 1/(J w), phase = -90 deg - w tau
    // (friction adds some phase lead here, so the latency is underestimated).
    let mut js = Vec::new();
    let (mut num, mut den) = (0.0, 0.0);
    for (f, hh) in f_hz.iter().zip(&resp) {
        if (5.0..=40.0).contains(f) && hh.norm() > 0.0 {
            let w = 2.0 * PI * f;
            js.push(1.0 / (hh.norm() * w));
            let lag = -(hh.arg() + PI / 2.0);
            let lag = (lag + PI).rem_euclid(2.0 * PI) - PI;
            num += lag * w;
            den += w * w;
        }
    }
    if js.is_empty() {
        return Err(fail("no usable response between 5 and 40 Hz".into()));
    }
    js.sort_by(|a, b| a.total_cmp(b));
    let inertia = js[js.len() / 2];
    let delay_s = (num / den).max(0.0);
    if !(inertia.is_finite() && inertia > 0.0) {
        return Err(fail("inertia fit failed".into()));
    }
    // Resonances: local maxima of |H| J w above PEAK_RATIO, from 20 Hz up.
    let ratio: Vec<f64> = f_hz
        .iter()
        .zip(&resp)
        .map(|(f, hh)| hh.norm() * inertia * 2.0 * PI * f)
        .collect();
    // Candidates: local maxima; kept if they stand PEAK_RATIO above the
    // response 25 % below and above them (prominence) and are not within
    // 25 % of a higher peak already kept.
    let at = |x: f64| -> f64 {
        let k = f_hz.iter().position(|&v| v >= x).unwrap_or(f_hz.len() - 1);
        ratio[k]
    };
    let mut cand: Vec<(f64, f64)> = Vec::new();
    for k in 1..ratio.len() - 1 {
        let (f, r) = (f_hz[k], ratio[k]);
        if f >= 20.0 && r >= ratio[k - 1] && r >= ratio[k + 1] {
            let side = at(f / 1.25).max(at((f * 1.25).min(CHIRP_F1_HZ)));
            if r > PEAK_RATIO * side && r > PEAK_RATIO {
                cand.push((f, r));
            }
        }
    }
    cand.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut res: Vec<(f64, f64)> = Vec::new();
    for c in cand {
        if res.iter().all(|r| (c.0 / r.0).ln().abs() > 1.25f64.ln()) {
            res.push(c);
        }
    }
    res.sort_by(|a, b| b.1.total_cmp(&a.1));
    res.truncate(crate::pid::MAX_NOTCHES);
    Ok(Identified {
        f_hz,
        h: resp,
        inertia,
        delay_s,
        resonances: res,
    })
}

pub(super) fn tune(
    cfg: &GimbalConfig,
    axis: usize,
) -> Result<(AxisGains, serde_json::Value), Error> {
    let id = identify(cfg, axis)?;
    let notches: Vec<NotchConfig> = id
        .resonances
        .iter()
        .map(|&(f, _)| NotchConfig {
            freq_hz: sig4(f),
            q: NOTCH_Q,
        })
        .collect();
    let base = cfg.controller.axis.get(axis);
    // Above the chirp band the response is extrapolated with the fitted
    // rigid body and latency (a resonance above 150 Hz would be unseen).
    let f_top = *id.f_hz.last().unwrap_or(&CHIRP_F1_HZ);
    let measured = |f: f64| -> Complex64 {
        if f <= f_top {
            interp(&id.f_hz, &id.h, f)
        } else {
            let w = 2.0 * PI * f;
            Complex64::from_polar(1.0, -w * id.delay_s) / Complex64::new(0.0, w * id.inertia)
        }
    };
    let first_res = id
        .resonances
        .iter()
        .map(|r| r.0)
        .fold(f64::INFINITY, f64::min);
    let mut f_c = (first_res / 2.0).min(80.0);
    let mut chosen = None;
    while f_c >= 3.0 {
        let wc = 2.0 * PI * f_c;
        let kp = id.inertia * wc;
        let g = AxisGains {
            angle_kp: sig4(ANGLE_RATIO * wc),
            rate_kp: sig4(kp),
            rate_ki: sig4(kp * KI_CORNER * wc),
            rate_kd: 0.0,
            d_filter_hz: base.d_filter_hz,
            notches: notches.clone(),
        };
        let model = AxisModel::new(&isolate(cfg, axis, &g), axis);
        let grid: Vec<f64> = model.grid();
        let a = analyse_response(
            &grid,
            |f| model.controller(f) * measured(f),
            |f| model.closed_loop(f),
        );
        if a.phase_margin_deg >= PM_WANT_DEG
            && a.gain_margin_db >= GM_WANT_DB
            && a.crossover_hz > 0.0
        {
            chosen = Some((g, a));
            break;
        }
        f_c *= 0.92;
    }
    let (g, a) = chosen.ok_or(Error::Tuning {
        method: "sweep",
        reason: "no crossover down to 3 Hz meets the margins on the measured response".into(),
    })?;
    Ok((
        g,
        json!({
            "inertia_kgm2": id.inertia,
            "latency_ms": id.delay_s * 1e3,
            "resonances_hz": id.resonances.iter().map(|r| r.0).collect::<Vec<_>>(),
            "resonance_peaks_db": id.resonances.iter().map(|r| 20.0 * r.1.log10()).collect::<Vec<_>>(),
            "measured_phase_margin_deg": a.phase_margin_deg,
            "measured_gain_margin_db": a.gain_margin_db,
            "crossover_hz": a.crossover_hz,
        }),
    ))
}

/// Linear interpolation of a complex response on a log-frequency grid.
fn interp(f: &[f64], h: &[Complex64], x: f64) -> Complex64 {
    if x <= f[0] {
        return h[0];
    }
    for k in 1..f.len() {
        if x <= f[k] {
            let t = (x.ln() - f[k - 1].ln()) / (f[k].ln() - f[k - 1].ln());
            // Interpolate magnitude (log) and phase separately.
            let (m0, m1) = (h[k - 1].norm().max(1e-300), h[k].norm().max(1e-300));
            let p0 = h[k - 1].arg();
            let mut p1 = h[k].arg();
            if p1 - p0 > PI {
                p1 -= 2.0 * PI;
            } else if p0 - p1 > PI {
                p1 += 2.0 * PI;
            }
            return Complex64::from_polar(
                (m0.ln() + t * (m1.ln() - m0.ln())).exp(),
                p0 + t * (p1 - p0),
            );
        }
    }
    h[h.len() - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chirp_identifies_inertia_and_the_bracket_resonance() -> Result<(), Error> {
        let cfg = GimbalConfig::default();
        let id = identify(&cfg, 1)?;
        let m = AxisModel::new(&cfg, 1);
        let j = m.j_cam + m.j_rotor;
        assert!(
            (id.inertia / j - 1.0).abs() < 0.15,
            "inertia {} vs {j}",
            id.inertia
        );
        // Two-mass resonance sqrt(k (1/J_m + 1/J_c)) / 2 pi.
        let f_res = (m.k * (1.0 / m.j_rotor + 1.0 / m.j_cam)).sqrt() / (2.0 * PI);
        let found = id.resonances.first().map(|r| r.0).unwrap_or(0.0);
        assert!(
            (found / f_res - 1.0).abs() < 0.05,
            "resonance {found} vs {f_res}"
        );
        // Exactly one resonance in the chirp band (the bracket mode).
        assert_eq!(id.resonances.len(), 1, "{:?}", id.resonances);
        Ok(())
    }
}
