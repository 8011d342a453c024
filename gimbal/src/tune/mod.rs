//! Auto-tuners, all run on the same simulated plant, one axis at a time
//! (the other axes hold with safe low gains meanwhile):
//!
//! - [`Method::Relay`]: biased relay feedback with hysteresis on the rate
//!   loop (K. J. Astrom and T. Hagglund, Automatica 1984), a ring-down check
//!   that tells the bracket resonance from the rigid-body critical point, a
//!   notch on the resonance, then an Astrom-Hagglund phase/gain-margin design
//!   on the critical point (or the Ziegler-Nichols / Tyreus-Luyben rules) and
//!   a margin check that backs the gains off to PM >= 45 deg, GM >= 6 dB.
//! - [`Method::Sweep`]: chirp identification 1-150 Hz of the torque-to-gyro
//!   response, inertia and latency fit, automatic notch placement at the
//!   resonances, then loop shaping on the measured response (the idea of
//!   BaseCam's AutoPID2).
//! - [`Method::Optimize`]: Nelder-Mead (argmin) on the ITAE of simulated
//!   10 deg steps with overshoot, effort and margin penalties, over the rate
//!   PID, the angle gain and the notch centre.

mod optimize;
mod relay;
mod sweep;

use std::time::Instant;

use orchard_common::Progress;
use serde::Serialize;

use crate::Error;
use crate::config::{AXIS_NAMES, AxisGains, GimbalConfig};
use crate::linear::{AxisModel, LoopAnalysis};

pub use relay::RelayRule;

/// A tuning method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Relay feedback with a PID rule and the margin check.
    Relay(RelayRule),
    /// Chirp identification and loop shaping.
    Sweep,
    /// ITAE optimisation.
    Optimize,
}

impl Method {
    /// The method's name.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Relay(RelayRule::AstromHagglund) => "relay (Astrom-Hagglund margins)",
            Method::Relay(RelayRule::ZieglerNichols) => "relay (Ziegler-Nichols)",
            Method::Relay(RelayRule::TyreusLuyben) => "relay (Tyreus-Luyben)",
            Method::Sweep => "sweep",
            Method::Optimize => "optimize",
        }
    }
}

/// Safe holding gains used on the axes not being tuned: a rate-loop
/// crossover of a few hertz on any camera of this class, far below the
/// bracket resonances.
pub fn safe_gains() -> AxisGains {
    AxisGains {
        angle_kp: 5.0,
        rate_kp: 0.005,
        rate_ki: 0.05,
        rate_kd: 0.0,
        d_filter_hz: 200.0,
        notches: Vec::new(),
    }
}

/// `cfg` with every axis on safe gains except `axis`, which gets `gains`.
pub fn isolate(cfg: &GimbalConfig, axis: usize, gains: &AxisGains) -> GimbalConfig {
    let mut c = cfg.clone();
    for i in 0..3 {
        *c.controller.axis.get_mut(i) = if i == axis {
            gains.clone()
        } else {
            safe_gains()
        };
    }
    c
}

/// The result of tuning one axis.
#[derive(Debug, Clone, Serialize)]
pub struct AxisTuning {
    /// Axis name.
    pub axis: String,
    /// The gains found.
    pub gains: AxisGains,
    /// Linear analysis of the tuned axis on the plant model.
    pub analysis: LoopAnalysis,
    /// What the method measured or found (method-specific numbers).
    pub details: serde_json::Value,
    /// Wall time spent, s.
    pub elapsed_s: f64,
}

/// The result of a tuning run.
#[derive(Debug, Clone, Serialize)]
pub struct TuneResult {
    /// Method name.
    pub method: String,
    /// Per-axis results.
    pub axes: Vec<AxisTuning>,
    /// The input config with the tuned gains.
    #[serde(skip)]
    pub config: GimbalConfig,
}

/// Tunes every axis of `cfg` with `method`; `progress.update(done, 3)` is
/// called as each axis is done (`done` = 1, 2, 3).
///
/// # Errors
/// [`Error::InvalidConfig`] for a bad config, [`Error::Tuning`] when a method
/// cannot produce gains (e.g. no relay oscillation).
pub fn tune(
    cfg: &GimbalConfig,
    method: Method,
    progress: &dyn Progress,
) -> Result<TuneResult, Error> {
    cfg.validate()?;
    let mut out = cfg.clone();
    let mut axes = Vec::new();
    for (i, name) in AXIS_NAMES.iter().enumerate() {
        let t0 = Instant::now();
        let (gains, details) = tune_axis(cfg, i, method)?;
        let tuned = isolate(cfg, i, &gains);
        let analysis = AxisModel::new(&tuned, i).analyse();
        *out.controller.axis.get_mut(i) = gains.clone();
        axes.push(AxisTuning {
            axis: name.to_string(),
            gains,
            analysis,
            details,
            elapsed_s: t0.elapsed().as_secs_f64(),
        });
        progress.update(i as u64 + 1, AXIS_NAMES.len() as u64);
    }
    Ok(TuneResult {
        method: method.name().to_string(),
        axes,
        config: out,
    })
}

/// Tunes one axis (0 roll, 1 pitch, 2 yaw).
///
/// # Errors
/// As [`tune`].
pub fn tune_axis(
    cfg: &GimbalConfig,
    axis: usize,
    method: Method,
) -> Result<(AxisGains, serde_json::Value), Error> {
    match method {
        Method::Relay(rule) => relay::tune(cfg, axis, rule),
        Method::Sweep => sweep::tune(cfg, axis),
        Method::Optimize => optimize::tune(cfg, axis),
    }
}

/// Rounds a gain to 4 significant digits (readable configs).
pub(crate) fn sig4(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    // Through the decimal form, so the value prints as 4 digits.
    format!("{x:.3e}").parse().unwrap_or(x)
}
