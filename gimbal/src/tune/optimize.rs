//! ITAE optimisation of one axis with Nelder-Mead (argmin).

use std::f64::consts::PI;

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use serde_json::json;

use crate::Error;
use crate::config::{AxisGains, GimbalConfig, NotchConfig};
use crate::linear::AxisModel;
use crate::metrics::{STEP_DEG, step_response};

use super::{isolate, sig4};

/// Nelder-Mead iterations.
const MAX_ITERS: u64 = 90;
/// Phase margin below which the cost rises, deg.
const PM_FLOOR_DEG: f64 = 48.0;
/// Gain margin below which the cost rises, dB.
const GM_FLOOR_DB: f64 = 7.0;
/// Overshoot above which the cost rises, %.
const OS_FREE_PCT: f64 = 5.0;
/// Settling time above which the cost rises, ms.
const SETTLE_FREE_MS: f64 = 100.0;
/// Weight of the control effort relative to the initial point's.
const EFFORT_WEIGHT: f64 = 0.1;
/// Notch quality factor.
const NOTCH_Q: f64 = 3.0;

struct Problem<'a> {
    cfg: &'a GimbalConfig,
    axis: usize,
    d_filter_hz: f64,
    itae_ref: f64,
    effort_ref: f64,
}

impl Problem<'_> {
    fn gains(&self, p: &[f64]) -> AxisGains {
        AxisGains {
            angle_kp: sig4(p[0].exp()),
            rate_kp: sig4(p[1].exp()),
            rate_ki: sig4(p[2].exp()),
            rate_kd: sig4(p[3].exp()),
            d_filter_hz: self.d_filter_hz,
            notches: vec![NotchConfig {
                freq_hz: sig4(p[4].exp()),
                q: NOTCH_Q,
            }],
        }
    }

    fn evaluate(&self, p: &[f64]) -> (f64, f64, f64) {
        let g = self.gains(p);
        let nyq = 0.45 * self.cfg.sim.control_rate_hz;
        if !p.iter().all(|v| v.is_finite()) || g.notches[0].freq_hz >= nyq || g.angle_kp > 1e4 {
            return (1e6, 0.0, 0.0);
        }
        let c = isolate(self.cfg, self.axis, &g);
        let a = AxisModel::new(&c, self.axis).analyse();
        let mut pen = 0.0;
        if a.phase_margin_deg < PM_FLOOR_DEG {
            pen += ((PM_FLOOR_DEG - a.phase_margin_deg) / 2.5).powi(2);
        }
        if a.gain_margin_db < GM_FLOOR_DB {
            pen += (2.0 * (GM_FLOOR_DB - a.gain_margin_db)).powi(2);
        }
        if a.phase_margin_deg <= 0.0 || a.gain_margin_db <= 0.0 {
            // Skip the simulation of a loop the model already calls unstable.
            return (1e3 + pen, 0.0, 0.0);
        }
        let s = step_response(&c, self.axis, STEP_DEG, false);
        if s.diverged.is_some() {
            return (1e4, 0.0, 0.0);
        }
        let os = (s.overshoot_pct - OS_FREE_PCT).max(0.0);
        let st = (s.settling_ms - SETTLE_FREE_MS).max(0.0);
        let cost = s.itae_deg_s2 / self.itae_ref
            + EFFORT_WEIGHT * s.effort_nm2_s / self.effort_ref
            + 0.05 * os * os
            + 0.05 * st
            + pen;
        (cost, s.itae_deg_s2, s.effort_nm2_s)
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        Ok(self.evaluate(p).0)
    }
}

pub(super) fn tune(
    cfg: &GimbalConfig,
    axis: usize,
) -> Result<(AxisGains, serde_json::Value), Error> {
    // Model-based start: the two-mass resonance in closed form, a rate
    // crossover a fifth of it, a notch on it.
    let m = AxisModel::new(cfg, axis);
    let f_res = (m.k * (1.0 / m.j_rotor + 1.0 / m.j_cam)).sqrt() / (2.0 * PI);
    let wc = 2.0 * PI * f_res / 5.0;
    let kp = (m.j_cam + m.j_rotor) * wc;
    let x0 = vec![
        (0.2 * wc).ln(),
        kp.ln(),
        (kp * 0.2 * wc).ln(),
        (kp * 1e-4).ln(),
        f_res.ln(),
    ];
    let mut prob = Problem {
        cfg,
        axis,
        d_filter_hz: cfg.controller.axis.get(axis).d_filter_hz,
        itae_ref: 1.0,
        effort_ref: 1.0,
    };
    let (_, itae0, eff0) = prob.evaluate(&x0);
    prob.itae_ref = if itae0 > 0.0 { itae0 } else { 1.0 };
    prob.effort_ref = if eff0 > 0.0 { eff0 } else { 1.0 };
    let steps = [0.4, 0.4, 0.6, 1.0, 0.15];
    let mut simplex = vec![x0.clone()];
    for (i, d) in steps.iter().enumerate() {
        let mut x = x0.clone();
        x[i] += d;
        simplex.push(x);
    }
    let fail = |e: argmin::core::Error| Error::Tuning {
        method: "optimize",
        reason: e.to_string(),
    };
    let solver = NelderMead::new(simplex)
        .with_sd_tolerance(1e-4)
        .map_err(fail)?;
    let res = Executor::new(prob, solver)
        .configure(|s| s.max_iters(MAX_ITERS))
        .run()
        .map_err(fail)?;
    let best = res.state().get_best_param().cloned().unwrap_or(x0);
    let cost = res.state().get_best_cost();
    let iters = res.state().get_iter();
    let prob = res.problem.problem.as_ref().ok_or(Error::Tuning {
        method: "optimize",
        reason: "solver lost its problem".into(),
    })?;
    let g = prob.gains(&best);
    Ok((
        g,
        json!({
            "model_resonance_hz": f_res,
            "cost": cost,
            "iterations": iters,
        }),
    ))
}
