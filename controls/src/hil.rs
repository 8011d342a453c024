//! The hardware-in-the-loop robustness study of section 2.4: the hold signal passes
//! through an RC low-pass (R = 1 kOhm, C = 1 .. 100 uF) before the plant, as the
//! dSPACE D/A -> RC -> A/D loop of Fig. 2.8 does.
//!
//! For each hold, duty cycle and capacitance the DT model is obtained two ways:
//! - **analytic**: the exact DT system of the augmented plant
//!   `[x; v]' = [[A, B], [0, -1/RC]] [x; v] + [0; 1/RC] u` (n + 1 states), and
//! - **identified**: q-Markov COVER of order n (the plant's order, as in the study,
//!   which did not model the RC dynamics) from the exactly simulated PRBS
//!   experiment on the augmented plant.
//!
//! The "third zero" of Table 2.3 / Fig. 2.10 is the real zero of the model.

use std::path::Path;

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::Error;
use crate::discretize::shi_c2d;
use crate::hold::{Amplitude, Hold};
use crate::lti::{StateSpace, Timebase};
use crate::prbs::{Prbs, simulate_fine};
use crate::sysid::{Experiment, Feedthrough, default_q, qmarkov_cover_with, simulate_experiment};
use crate::zeros::{is_stable_zero, transmission_zeros};

/// Microfarads to farads.
const FARAD_PER_UF: f64 = 1e-6;
/// A zero counts as real when |Im z| is below this (relative to max(1, |z|)).
const REAL_ZERO_TOL: f64 = 1e-6;
/// Periods of the shaped PRBS drawn in the filtered-signal figure.
const SIGNAL_PLOT_PERIODS: usize = 8;
/// Leading PRBS samples left out of the filtered-signal figure.
const SIGNAL_PLOT_SKIP: usize = 6;
/// RK4 steps per phase in the filtered-signal figure (h < RC for C = 1 uF).
const SIGNAL_PLOT_SUBSTEPS: usize = 400;

/// Options of [`hil_study`].
#[derive(Debug, Clone, PartialEq)]
pub struct HilConfig {
    /// Sampling period in seconds. By default, 0.5 s.
    pub period_s: f64,
    /// Duty cycles. By default, 0.6 and 0.3 (Table 2.3).
    pub duties: Vec<f64>,
    /// Capacitances in microfarads. By default, 1, 3.3, 10, 47, 100.
    pub capacitances_uf: Vec<f64>,
    /// Resistance in ohms. By default, 1000.
    pub resistance_ohm: f64,
    /// Holds studied. By default, SPSHI, FTSHI, BTSHI.
    pub holds: Vec<Hold>,
    /// PRBS order of the identification. By default, 11.
    pub prbs_order: u32,
}

impl Default for HilConfig {
    fn default() -> Self {
        Self {
            period_s: 0.5,
            duties: vec![0.6, 0.3],
            capacitances_uf: vec![1.0, 3.3, 10.0, 47.0, 100.0],
            resistance_ohm: 1000.0,
            holds: Hold::SWITCHED.to_vec(),
            prbs_order: 11,
        }
    }
}

/// One (hold, duty, capacitance) case.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HilCase {
    /// The hold.
    pub hold: Hold,
    /// Duty cycle.
    pub duty: f64,
    /// Capacitance in microfarads (0 = no filter, R = C = 0).
    pub capacitance_uf: f64,
    /// RC time constant in seconds.
    pub time_constant_s: f64,
    /// Zeros `[re, im]` of the exact DT model of plant + RC (n + 1 states).
    pub analytic_zeros: Vec<[f64; 2]>,
    /// The real zero of the analytic model that continues the unfiltered one.
    pub analytic_real_zero: Option<f64>,
    /// Zeros of the identified order-n model.
    pub identified_zeros: Vec<[f64; 2]>,
    /// |poles| of the identified model, descending.
    pub identified_poles_abs: Vec<f64>,
    /// The real zero of the identified model (the "third zero" of Table 2.3).
    pub identified_real_zero: Option<f64>,
    /// Whether the identified model is minimum phase.
    pub identified_minimum_phase: bool,
}

/// The whole study.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HilStudy {
    /// Sampling period in seconds.
    pub period_s: f64,
    /// Resistance in ohms.
    pub resistance_ohm: f64,
    /// Cases without the filter (R = C = 0), one per hold and duty (Table 2.2's HIL-ID rows).
    pub no_filter: Vec<HilCase>,
    /// Cases with the filter, by hold, duty and capacitance.
    pub cases: Vec<HilCase>,
}

impl std::fmt::Display for HilStudy {
    /// One line per case: hold, duty, C and the identified real zero (Table 2.3).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "HIL study, delta = {} s, R = {} ohm: identified real zero per case",
            self.period_s, self.resistance_ohm
        )?;
        for c in self.no_filter.iter().chain(&self.cases) {
            let z = c
                .identified_real_zero
                .map_or("none".to_string(), |z| format!("{z:.3}"));
            write!(
                f,
                "\n  {} p = {} C = {} uF: {z} (minimum phase: {})",
                c.hold, c.duty, c.capacitance_uf, c.identified_minimum_phase
            )?;
        }
        Ok(())
    }
}

/// The plant preceded by an RC low-pass `1 / (tau s + 1)`, `tau = R C`.
///
/// # Errors
/// [`Error::InvalidArgument`] for a non-positive time constant;
/// [`Error::DimensionMismatch`] unless the plant has one input;
/// [`Error::WrongTimebase`] for a discrete plant.
pub fn with_rc_filter(sys: &StateSpace, time_constant_s: f64) -> Result<StateSpace, Error> {
    if sys.timebase != Timebase::Continuous {
        return Err(Error::WrongTimebase {
            what: "the RC filter needs a continuous plant".into(),
        });
    }
    if sys.inputs() != 1 {
        return Err(Error::DimensionMismatch {
            what: format!("the RC filter needs one input, got {}", sys.inputs()),
        });
    }
    if !(time_constant_s > 0.0 && time_constant_s.is_finite()) {
        return Err(Error::InvalidArgument {
            what: format!("RC time constant {time_constant_s} s must be > 0"),
        });
    }
    let n = sys.order();
    let mut a = DMatrix::zeros(n + 1, n + 1);
    a.view_mut((0, 0), (n, n)).copy_from(&sys.a);
    a.view_mut((0, n), (n, 1)).copy_from(&sys.b);
    a[(n, n)] = -1.0 / time_constant_s;
    let mut b = DMatrix::zeros(n + 1, 1);
    b[(n, 0)] = 1.0 / time_constant_s;
    let mut c = DMatrix::zeros(sys.outputs(), n + 1);
    c.view_mut((0, 0), (sys.outputs(), n)).copy_from(&sys.c);
    // The filter's output feeds the plant, so the feedthrough moves into the states:
    // y = C x + D v.
    c.view_mut((0, n), (sys.outputs(), 1)).copy_from(&sys.d);
    StateSpace::new(a, b, c, DMatrix::zeros(sys.outputs(), 1))
}

fn as_pairs(z: &[Complex64]) -> Vec<[f64; 2]> {
    z.iter().map(|z| [z.re, z.im]).collect()
}

/// The real zero nearest to `reference` (or the only/most negative real zero when
/// there is no reference).
pub fn real_zero_near(zeros: &[Complex64], reference: Option<f64>) -> Option<f64> {
    let real: Vec<f64> = zeros
        .iter()
        .filter(|z| z.im.abs() <= REAL_ZERO_TOL * z.norm().max(1.0))
        .map(|z| z.re)
        .collect();
    match reference {
        Some(r) => real
            .into_iter()
            .min_by(|a, b| (a - r).abs().total_cmp(&(b - r).abs())),
        None => real.into_iter().min_by(f64::total_cmp),
    }
}

fn identify(
    sys: &StateSpace,
    hold: Hold,
    cfg: &HilConfig,
    duty: f64,
    order: usize,
) -> Result<StateSpace, Error> {
    let exp = Experiment {
        hold,
        period_s: cfg.period_s,
        duty,
        prbs_order: cfg.prbs_order,
        ..Experiment::default()
    };
    let data = simulate_experiment(sys, &exp)?;
    // The hold-driven DT systems of a strictly proper plant are strictly proper.
    let feedthrough = if sys.d.iter().all(|&v| v == 0.0) {
        Feedthrough::Zero
    } else {
        Feedthrough::Estimate
    };
    qmarkov_cover_with(
        &data.u,
        &data.y,
        order,
        default_q(order),
        cfg.period_s,
        feedthrough,
    )
}

/// Runs the study: every hold x duty x capacitance, plus the unfiltered cases.
///
/// # Errors
/// [`Error::UnstablePlant`] (the study needs a stable plant), bad periods/duties,
/// [`Error::InvalidArgument`] for an empty list or a non-positive R or C.
pub fn hil_study(sys: &StateSpace, cfg: &HilConfig) -> Result<HilStudy, Error> {
    let sys = sys.select_output(0)?;
    sys.require_stable("the HIL study")?;
    if cfg.duties.is_empty() || cfg.capacitances_uf.is_empty() || cfg.holds.is_empty() {
        return Err(Error::InvalidArgument {
            what: "the HIL study needs holds, duties and capacitances".into(),
        });
    }
    if !(cfg.resistance_ohm > 0.0 && cfg.resistance_ohm.is_finite()) {
        return Err(Error::InvalidArgument {
            what: format!("resistance {} ohm must be > 0", cfg.resistance_ohm),
        });
    }
    let order = sys.order();
    if order == 0 {
        return Err(Error::InvalidArgument {
            what: "the HIL study needs a dynamic plant (at least one state)".into(),
        });
    }
    let mut no_filter = Vec::new();
    let mut cases = Vec::new();
    for &hold in &cfg.holds {
        for &duty in &cfg.duties {
            let dt = shi_c2d(&sys, hold, cfg.period_s, duty, Amplitude::UnitHeight)?;
            let z0 = transmission_zeros(&dt)?;
            let real0 = real_zero_near(&z0, None);
            let id0 = identify(&sys, hold, cfg, duty, order)?;
            let zid0 = transmission_zeros(&id0)?;
            no_filter.push(case(hold, duty, 0.0, 0.0, &z0, real0, &id0, &zid0, real0)?);
            let mut prev = real0;
            for &c_uf in &cfg.capacitances_uf {
                let tau = cfg.resistance_ohm * c_uf * FARAD_PER_UF;
                let aug = with_rc_filter(&sys, tau)?;
                let dt = shi_c2d(&aug, hold, cfg.period_s, duty, Amplitude::UnitHeight)?;
                let za = transmission_zeros(&dt)?;
                let real_a = real_zero_near(&za, prev);
                prev = real_a.or(prev);
                let id = identify(&aug, hold, cfg, duty, order)?;
                let zid = transmission_zeros(&id)?;
                cases.push(case(hold, duty, c_uf, tau, &za, real_a, &id, &zid, real0)?);
            }
        }
    }
    Ok(HilStudy {
        period_s: cfg.period_s,
        resistance_ohm: cfg.resistance_ohm,
        no_filter,
        cases,
    })
}

#[allow(clippy::too_many_arguments)]
fn case(
    hold: Hold,
    duty: f64,
    capacitance_uf: f64,
    time_constant_s: f64,
    analytic: &[Complex64],
    analytic_real_zero: Option<f64>,
    id: &StateSpace,
    zid: &[Complex64],
    reference: Option<f64>,
) -> Result<HilCase, Error> {
    let mut poles_abs: Vec<f64> = id.try_poles()?.iter().map(|p| p.norm()).collect();
    poles_abs.sort_by(|a, b| b.total_cmp(a));
    Ok(HilCase {
        hold,
        duty,
        capacitance_uf,
        time_constant_s,
        analytic_zeros: as_pairs(analytic),
        analytic_real_zero,
        identified_zeros: as_pairs(zid),
        identified_poles_abs: poles_abs,
        identified_real_zero: real_zero_near(zid, reference),
        identified_minimum_phase: zid.iter().all(|&z| is_stable_zero(z, id.timebase)),
    })
}

/// Fig. 2.10: the real zero of the identified (markers) and analytic (lines)
/// models against the capacitance, per hold and duty.
///
/// # Errors
/// [`Error::Plot`].
pub fn plot_real_zeros(path: &Path, study: &HilStudy) -> Result<(), Error> {
    use crate::plot::{Series, hold_color, hold_label};
    let mut identified = Vec::new();
    let mut analytic = Vec::new();
    let mut keys: Vec<(Hold, u64)> = Vec::new();
    for c in &study.cases {
        let key = (c.hold, c.duty.to_bits());
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    for (hold, duty_bits) in keys {
        let duty = f64::from_bits(duty_bits);
        let col = hold_color(hold);
        // Lighter shade for the larger duty.
        let shade = |v: u8| {
            if duty > 0.45 {
                v
            } else {
                ((v as u16 + 255) / 2) as u8
            }
        };
        let color = (shade(col.0), shade(col.1), shade(col.2));
        let pick = |f: &dyn Fn(&HilCase) -> Option<f64>| -> Vec<(f64, f64)> {
            study
                .cases
                .iter()
                .filter(|c| c.hold == hold && c.duty == duty)
                .filter_map(|c| f(c).map(|z| (c.capacitance_uf, z)))
                .collect()
        };
        let label = format!("{} p = {duty}", hold_label(hold));
        identified.push(Series {
            label: label.clone(),
            points: pick(&|c| c.identified_real_zero),
            color,
            markers: true,
        });
        analytic.push(Series {
            label,
            points: pick(&|c| c.analytic_real_zero),
            color,
            markers: true,
        });
    }
    let panels = vec![
        (
            format!("identified order-n models (\u{3b4} = {} s)", study.period_s),
            identified,
        ),
        ("analytic plant + RC models".to_string(), analytic),
    ];
    crate::plot::plot_panels(
        path,
        "Real zero vs unmodelled actuator dynamics",
        "capacitance C [\u{3bc}F] (R = 1 k\u{3a9})",
        &panels,
        true,
    )
}

/// Fig. 2.9: the first periods of the PRBS held by each switched hold (smallest
/// duty of `cfg`) after the RC filter, one curve per capacitance.
///
/// # Errors
/// As [`simulate_fine`] and [`crate::plot::plot_panels`].
pub fn plot_filtered_signals(path: &Path, cfg: &HilConfig) -> Result<(), Error> {
    use crate::plot::{Series, hold_label};
    let duty = cfg.duties.iter().copied().fold(f64::INFINITY, f64::min);
    // Skip the PRBS's opening run of -1s so both signs show.
    let u = Prbs::new(cfg.prbs_order)?.sequence(SIGNAL_PLOT_SKIP + SIGNAL_PLOT_PERIODS)
        [SIGNAL_PLOT_SKIP..]
        .to_vec();
    let palette = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
    ];
    let mut panels = Vec::new();
    for &hold in &cfg.holds {
        let mut series = Vec::new();
        for (k, &c_uf) in cfg.capacitances_uf.iter().enumerate() {
            let tau = cfg.resistance_ohm * c_uf * FARAD_PER_UF;
            let rc = crate::parse::parse_tf("1")?.to_ss()?;
            let rc = with_rc_filter(&rc, tau)?;
            let (_, trace) = simulate_fine(
                &rc,
                hold,
                cfg.period_s,
                duty,
                Amplitude::UnitArea,
                &u,
                SIGNAL_PLOT_SUBSTEPS,
            )?;
            series.push(Series {
                label: format!("C = {c_uf} \u{3bc}F"),
                points: trace,
                color: palette[k % palette.len()],
                markers: false,
            });
        }
        panels.push((
            format!("{} (p = {duty}), filtered", hold_label(hold)),
            series,
        ));
    }
    crate::plot::plot_panels(
        path,
        "Filtered PRBS sampled and held",
        "time [s]",
        &panels,
        false,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse_tf;

    #[test]
    fn tiny_rc_changes_nothing_and_large_rc_moves_the_real_zero() -> Result<(), Error> {
        let sys = parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?.to_ss()?;
        let cfg = HilConfig {
            holds: vec![Hold::Ftshi],
            duties: vec![0.3],
            capacitances_uf: vec![0.01, 100.0],
            prbs_order: 9,
            ..HilConfig::default()
        };
        let study = hil_study(&sys, &cfg)?;
        let base = study.no_filter[0].identified_real_zero.unwrap_or(f64::NAN);
        let tiny = study.cases[0].identified_real_zero.unwrap_or(f64::NAN);
        let big = study.cases[1].identified_real_zero.unwrap_or(f64::NAN);
        assert!((tiny - base).abs() < 1e-3, "{tiny} vs {base}");
        assert!(
            big < base - 0.05,
            "the real zero moves left: {big} vs {base}"
        );
        Ok(())
    }

    #[test]
    fn rc_filter_dc_gain_is_one() -> Result<(), Error> {
        let rc = with_rc_filter(&parse_tf("1")?.to_ss()?, 0.01)?;
        let tf = rc.to_tf(0, 0)?;
        assert!((tf.num[0] / tf.den[1] - 1.0).abs() < 1e-12);
        assert!(with_rc_filter(&rc, 0.0).is_err());
        Ok(())
    }

    /// Table 2.3 of the study: real zero of the HIL-ID models, columns
    /// SPSHI p=0.6, 0.3, FTSHI p=0.6, 0.3, BTSHI p=0.6, 0.3; rows C = 1, 3.3, 10, 47, 100 uF.
    const TABLE_2_3: [[f64; 6]; 5] = [
        [-0.45, -0.25, -0.32, -0.21, -0.62, -0.29],
        [-0.46, -0.25, -0.32, -0.21, -0.64, -0.30],
        [-0.49, -0.27, -0.34, -0.22, -0.67, -0.32],
        [-0.95, -0.35, -0.58, -0.30, -0.99, -0.42],
        [-1.05, -0.55, -0.74, -0.46, -1.70, -0.65],
    ];

    #[test]
    fn table_2_3_is_reproduced_except_three_documented_entries() -> Result<(), Error> {
        let sys = parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?.to_ss()?;
        let study = hil_study(&sys, &HilConfig::default())?;
        // (row, column) pairs that REPRODUCTION.md explains as not reproduced.
        let exceptions = [(3, 0), (3, 2), (4, 2)];
        for (row, c_uf) in [1.0, 3.3, 10.0, 47.0, 100.0].iter().enumerate() {
            for (col, (hold, duty)) in [
                (Hold::Spshi, 0.6),
                (Hold::Spshi, 0.3),
                (Hold::Ftshi, 0.6),
                (Hold::Ftshi, 0.3),
                (Hold::Btshi, 0.6),
                (Hold::Btshi, 0.3),
            ]
            .into_iter()
            .enumerate()
            {
                let case = study
                    .cases
                    .iter()
                    .find(|k| k.hold == hold && k.duty == duty && k.capacitance_uf == *c_uf)
                    .ok_or(Error::Numerical {
                        what: "missing case".into(),
                    })?;
                let z = case.identified_real_zero.unwrap_or(f64::NAN);
                let err = (z - TABLE_2_3[row][col]).abs();
                if exceptions.contains(&(row, col)) {
                    assert!(
                        err > 0.05,
                        "{hold} p={duty} C={c_uf}: now reproduced ({z}), update the docs"
                    );
                } else {
                    // The thesis rounds to 0.01 and its rig adds ~0.02 of its own (see Table 2.2).
                    assert!(
                        err <= 0.021,
                        "{hold} p={duty} C={c_uf}: {z} vs {}",
                        TABLE_2_3[row][col]
                    );
                }
            }
        }
        Ok(())
    }
}
