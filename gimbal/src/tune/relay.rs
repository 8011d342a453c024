//! Relay-feedback auto-tuning of the rate loop.

use nalgebra::Vector3;
use serde_json::json;

use crate::Error;
use crate::config::{AxisGains, GimbalConfig, NotchConfig};
use crate::disturbance::Disturbances;
use crate::sim::{Hook, Observation, RunOptions, run};

use super::{isolate, safe_gains, sig4};

/// Relay amplitude, N m.
const RELAY_NM: f64 = 0.01;
/// Relay hysteresis, rad/s.
const HYSTERESIS_RAD_S: f64 = 0.005;
/// Length of the relay experiment, s; the first third is discarded.
const RELAY_S: f64 = 1.2;
/// Quality factor of the notch placed at the first relay frequency.
const NOTCH_Q: f64 = 2.0;
/// Angle-loop gain as a fraction of the ultimate frequency.
const ANGLE_PER_WU: f64 = 1.0 / 20.0;

/// The PID rule applied to the ultimate gain and period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RelayRule {
    /// Ziegler-Nichols: `Kp = 0.6 Ku, Ti = Pu/2, Td = Pu/8`.
    ZieglerNichols,
    /// Tyreus-Luyben: `Kp = Ku/2.2, Ti = 2.2 Pu, Td = Pu/6.3` (more damping).
    TyreusLuyben,
}

struct RelayHook {
    axis: usize,
    out: f64,
    t_start: f64,
    samples: Vec<(f64, f64)>,
}

impl Hook for RelayHook {
    fn torque(&mut self, _t: f64, gyro: &Vector3<f64>, body: &mut Vector3<f64>) {
        let y = gyro[self.axis];
        if y > HYSTERESIS_RAD_S {
            self.out = -RELAY_NM;
        } else if y < -HYSTERESIS_RAD_S {
            self.out = RELAY_NM;
        }
        body[self.axis] = self.out;
    }
    fn observe(&mut self, o: &Observation) -> bool {
        if o.t >= self.t_start {
            self.samples.push((o.t, o.gyro[self.axis]));
        }
        true
    }
}

/// Ultimate gain (N m/(rad/s)) and period (s) from a relay experiment.
///
/// # Errors
/// [`Error::Tuning`] when no sustained oscillation forms.
pub fn relay_experiment(
    cfg: &GimbalConfig,
    axis: usize,
    notches: &[NotchConfig],
) -> Result<(f64, f64), Error> {
    let mut g = safe_gains();
    g.notches = notches.to_vec();
    let c = isolate(cfg, axis, &g);
    let mut h = RelayHook {
        axis,
        out: RELAY_NM,
        t_start: RELAY_S / 3.0,
        samples: Vec::with_capacity((RELAY_S * c.sim.control_rate_hz) as usize),
    };
    let opts = RunOptions {
        duration_s: RELAY_S,
        disturbances: Disturbances::NONE,
        sensor_noise: true,
        seed: 500 + axis as u64,
    };
    let s = run(&c, &opts, &mut h);
    let fail = |reason: String| Error::Tuning {
        method: "relay",
        reason,
    };
    if let Some(d) = s.diverged {
        return Err(fail(format!("relay experiment diverged: {d}")));
    }
    // Upward zero crossings of the rate give the period.
    let mut ups = Vec::new();
    for w in h.samples.windows(2) {
        if w[0].1 < 0.0 && w[1].1 >= 0.0 {
            let x = w[0].1 / (w[0].1 - w[1].1);
            ups.push(w[0].0 + x * (w[1].0 - w[0].0));
        }
    }
    if ups.len() < 4 {
        return Err(fail(format!(
            "no sustained oscillation ({} crossings)",
            ups.len()
        )));
    }
    let pu = (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64;
    let (lo, hi) = h
        .samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
            (lo.min(s.1), hi.max(s.1))
        });
    let a = (hi - lo) / 2.0;
    if a <= HYSTERESIS_RAD_S {
        return Err(fail("oscillation amplitude below the hysteresis".into()));
    }
    // Describing function of a relay with hysteresis.
    let ku = 4.0 * RELAY_NM
        / (std::f64::consts::PI * (a * a - HYSTERESIS_RAD_S * HYSTERESIS_RAD_S).sqrt());
    Ok((ku, pu))
}

pub(super) fn tune(
    cfg: &GimbalConfig,
    axis: usize,
    rule: RelayRule,
) -> Result<(AxisGains, serde_json::Value), Error> {
    // First experiment: with the gyro on the camera (non-collocated), the
    // relay locks onto the bracket resonance, where the phase first reaches
    // -180 deg. A second experiment with a notch there finds the rigid loop's
    // ultimate point (set by latency), which the PID rule is applied to.
    let (ku1, pu1) = relay_experiment(cfg, axis, &[])?;
    let notch = NotchConfig {
        freq_hz: sig4(1.0 / pu1),
        q: NOTCH_Q,
    };
    let (ku, pu) = relay_experiment(cfg, axis, &[notch])?;
    let (kp, ti, td) = match rule {
        RelayRule::ZieglerNichols => (0.6 * ku, pu / 2.0, pu / 8.0),
        RelayRule::TyreusLuyben => (ku / 2.2, 2.2 * pu, pu / 6.3),
    };
    let wu = 2.0 * std::f64::consts::PI / pu;
    let base = cfg.controller.axis.get(axis);
    let gains = AxisGains {
        angle_kp: sig4(wu * ANGLE_PER_WU),
        rate_kp: sig4(kp),
        rate_ki: sig4(kp / ti),
        rate_kd: sig4(kp * td),
        d_filter_hz: base.d_filter_hz,
        notches: vec![notch],
    };
    Ok((
        gains,
        json!({
            "first_relay_freq_hz": 1.0 / pu1,
            "first_relay_gain_nm_per_rad_s": ku1,
            "notch_hz": notch.freq_hz,
            "ultimate_gain_nm_per_rad_s": ku,
            "ultimate_period_s": pu,
            "ultimate_freq_hz": 1.0 / pu
        }),
    ))
}
