//! Serialisable results of the chapter-2 analyses, in the shape `orchard shi` and
//! `orchard sysid` print them (FORMATS.md section 5): matrices as arrays of rows,
//! complex numbers as `[re, im]`, non-finite numbers as `null` (serde_json's
//! rule). Each type also implements [`std::fmt::Display`] as a short human summary.
//!
//! # Method
//! Every function here only composes the crate's analyses
//! ([`crate::discretize::shi_c2d`], [`crate::zeros`], [`crate::sysid`]) and checks
//! and defaults its inputs once, so the CLI stays a thin layer of flags.

use std::collections::BTreeMap;
use std::fmt;

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use crate::Error;
use crate::discretize::shi_c2d;
use crate::hold::{Amplitude, Hold};
use crate::lti::{StateSpace, Timebase, format_complex};
use crate::prbs::Prbs;
use crate::sysid::{self, Experiment, Feedthrough, IoData};
use crate::zeros::{is_minimum_phase, is_stable_zero, transmission_zeros};

/// A matrix as an array of rows.
pub fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}

/// Complex numbers as `[re, im]` pairs.
pub fn pairs(v: &[Complex64]) -> Vec<[f64; 2]> {
    v.iter().map(|z| [z.re, z.im]).collect()
}

fn abs(v: &[Complex64]) -> Vec<f64> {
    v.iter().map(|z| z.norm()).collect()
}

fn list(v: &[Complex64]) -> String {
    if v.is_empty() {
        return "none".into();
    }
    v.iter()
        .map(|z| format_complex(*z))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The four matrices of a state-space system, named as FORMATS.md prints them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Matrices {
    /// State matrix, rows.
    #[serde(rename = "Ad")]
    pub a: Vec<Vec<f64>>,
    /// Input matrix, rows.
    #[serde(rename = "Bd")]
    pub b: Vec<Vec<f64>>,
    /// Output matrix, rows.
    #[serde(rename = "Cd")]
    pub c: Vec<Vec<f64>>,
    /// Feedthrough matrix, rows.
    #[serde(rename = "Dd")]
    pub d: Vec<Vec<f64>>,
}

impl Matrices {
    /// The matrices of `sys`.
    pub fn of(sys: &StateSpace) -> Self {
        Self {
            a: rows(&sys.a),
            b: rows(&sys.b),
            c: rows(&sys.c),
            d: rows(&sys.d),
        }
    }
}

/// `orchard shi discretize`: the exact DT system of a hold-driven plant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Discretization {
    /// The hold.
    pub hold: Hold,
    /// Sampling period in seconds.
    pub period_s: f64,
    /// The duty cycle in effect (1 for the ZOSHI).
    pub duty: f64,
    /// Height convention of the hold.
    pub amplitude: Amplitude,
    /// `Ad, Bd, Cd, Dd`.
    #[serde(flatten)]
    pub matrices: Matrices,
    /// Poles (eigenvalues of Ad).
    pub poles: Vec<[f64; 2]>,
    /// Transmission zeros; None when they are not defined (non-square system).
    pub zeros: Option<Vec<[f64; 2]>>,
    /// Every zero strictly inside the unit circle; None for a non-square system.
    pub minimum_phase: Option<bool>,
}

/// The DT system of `sys` driven by `hold` ([`shi_c2d`]) with its poles and zeros.
///
/// # Errors
/// As [`shi_c2d`]; [`Error::Numerical`] if the poles cannot be computed.
///
/// # Example
/// ```
/// use orchard_controls::{hold::{Amplitude, Hold}, parse::parse_tf, summary::discretization};
/// let g = parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?.to_ss()?;
/// let d = discretization(&g, Hold::Ftshi, 0.5, 0.8, Amplitude::UnitHeight)?;
/// assert_eq!(d.minimum_phase, Some(true));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn discretization(
    sys: &StateSpace,
    hold: Hold,
    period_s: f64,
    duty: f64,
    amplitude: Amplitude,
) -> Result<Discretization, Error> {
    let dt = shi_c2d(sys, hold, period_s, duty, amplitude)?;
    let poles = dt.try_poles()?;
    let (zeros, minimum_phase) = match transmission_zeros(&dt) {
        Ok(z) => {
            let mp = z.iter().all(|&z| is_stable_zero(z, dt.timebase));
            (Some(pairs(&z)), Some(mp))
        }
        // Non-square, or not of full normal rank: zeros are not defined.
        Err(_) => (None, None),
    };
    Ok(Discretization {
        hold,
        period_s,
        duty: hold.effective_duty(duty),
        amplitude,
        matrices: Matrices::of(&dt),
        poles: pairs(&poles),
        zeros,
        minimum_phase,
    })
}

fn pair_list(v: &[[f64; 2]]) -> String {
    let c: Vec<Complex64> = v.iter().map(|p| Complex64::new(p[0], p[1])).collect();
    list(&c)
}

fn yes_no(v: Option<bool>) -> &'static str {
    match v {
        Some(true) => "yes",
        Some(false) => "no",
        None => "undefined (non-square system)",
    }
}

impl fmt::Display for Discretization {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} DT system, delta = {} s, p = {}",
            self.hold, self.period_s, self.duty
        )?;
        writeln!(f, "  poles: {}", pair_list(&self.poles))?;
        if let Some(z) = &self.zeros {
            writeln!(f, "  zeros: {}", pair_list(z))?;
        }
        write!(f, "  minimum phase: {}", yes_no(self.minimum_phase))
    }
}

/// A list of regions (or region reports), printed as `{"regions": [..]}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Regions<T> {
    /// The regions, in the order asked for.
    pub regions: Vec<T>,
}

/// `orchard shi zeros`: zeros, poles and bandwidth of a (CT or DT) system.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZerosReport {
    /// The -3 dB bandwidth in Hz of a continuous SISO system, else None.
    pub bandwidth_hz: Option<f64>,
    /// `"continuous"` or `"discrete"`.
    pub timebase: &'static str,
    /// Transmission zeros.
    pub zeros: Vec<[f64; 2]>,
    /// Their magnitudes.
    pub zeros_abs: Vec<f64>,
    /// Poles.
    pub poles: Vec<[f64; 2]>,
    /// Minimum phase.
    pub minimum_phase: bool,
}

/// Zeros, poles, minimum phase and (continuous SISO) bandwidth of `sys`.
///
/// # Errors
/// As [`transmission_zeros`].
pub fn zeros_report(sys: &StateSpace) -> Result<ZerosReport, Error> {
    let z = transmission_zeros(sys)?;
    let bandwidth_hz = match (sys.timebase, sys.inputs(), sys.outputs()) {
        (Timebase::Continuous, 1, 1) => sys
            .to_tf(0, 0)?
            .bandwidth_rad_s()
            .map(|w| w / std::f64::consts::TAU),
        _ => None,
    };
    Ok(ZerosReport {
        bandwidth_hz,
        timebase: match sys.timebase {
            Timebase::Continuous => "continuous",
            Timebase::Discrete { .. } => "discrete",
        },
        zeros: pairs(&z),
        zeros_abs: abs(&z),
        poles: pairs(&sys.try_poles()?),
        minimum_phase: is_minimum_phase(sys)?,
    })
}

impl fmt::Display for ZerosReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{} system", self.timebase)?;
        writeln!(f, "  zeros: {}", pair_list(&self.zeros))?;
        writeln!(f, "  poles: {}", pair_list(&self.poles))?;
        if let Some(b) = self.bandwidth_hz {
            writeln!(f, "  bandwidth: {b:.4} Hz")?;
        }
        write!(f, "  minimum phase: {}", yes_no(Some(self.minimum_phase)))
    }
}

/// Zeros of one DT system, with magnitudes and minimum phase.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZeroSummary {
    /// Transmission zeros.
    pub zeros: Vec<[f64; 2]>,
    /// Their magnitudes.
    pub zeros_abs: Vec<f64>,
    /// Minimum phase.
    pub minimum_phase: bool,
}

/// `orchard shi pzmap`: every hold's DT zeros at one (period, duty) (Fig. 2.3).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoleZeroMap {
    /// Per hold name: its zeros.
    #[serde(flatten)]
    pub holds: BTreeMap<&'static str, ZeroSummary>,
    /// The DT poles (the same for every hold).
    pub poles: Vec<[f64; 2]>,
    /// Sampling period in seconds.
    pub period_s: f64,
    /// Duty cycle of the switched holds.
    pub duty: f64,
    /// The zeros per hold as complex numbers (for plotting).
    #[serde(skip)]
    pub zero_sets: Vec<(Hold, Vec<Complex64>)>,
    /// The poles as complex numbers (for plotting).
    #[serde(skip)]
    pub pole_values: Vec<Complex64>,
}

/// The DT zeros of every hold (SPSHI, FTSHI, BTSHI, ZOSHI) at `period_s`, `duty`.
///
/// # Errors
/// As [`shi_c2d`] and [`transmission_zeros`].
pub fn pole_zero_map(sys: &StateSpace, period_s: f64, duty: f64) -> Result<PoleZeroMap, Error> {
    let mut map = PoleZeroMap {
        holds: BTreeMap::new(),
        poles: Vec::new(),
        period_s,
        duty,
        zero_sets: Vec::new(),
        pole_values: Vec::new(),
    };
    for hold in [Hold::Spshi, Hold::Ftshi, Hold::Btshi, Hold::Zoshi] {
        let dt = shi_c2d(sys, hold, period_s, duty, Amplitude::UnitHeight)?;
        let z = transmission_zeros(&dt)?;
        map.pole_values = dt.try_poles()?;
        map.holds.insert(
            hold.name(),
            ZeroSummary {
                zeros: pairs(&z),
                zeros_abs: abs(&z),
                minimum_phase: is_minimum_phase(&dt)?,
            },
        );
        map.zero_sets.push((hold, z));
    }
    map.poles = pairs(&map.pole_values);
    Ok(map)
}

impl fmt::Display for PoleZeroMap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "delta = {} s, p = {}; poles: {}",
            self.period_s,
            self.duty,
            list(&self.pole_values)
        )?;
        for (hold, z) in &self.zero_sets {
            let mp = self.holds.get(hold.name()).map(|s| s.minimum_phase);
            write!(
                f,
                "\n  {hold}: zeros {}; minimum phase: {}",
                list(z),
                yes_no(mp)
            )?;
        }
        Ok(())
    }
}

/// Poles, zeros (with magnitudes) and minimum phase of a DT model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelSummary {
    /// Poles.
    pub poles: Vec<[f64; 2]>,
    /// Their magnitudes.
    pub poles_abs: Vec<f64>,
    /// Transmission zeros.
    pub zeros: Vec<[f64; 2]>,
    /// Their magnitudes.
    pub zeros_abs: Vec<f64>,
    /// Minimum phase.
    pub minimum_phase: bool,
}

impl ModelSummary {
    /// The summary of `sys`.
    ///
    /// # Errors
    /// As [`transmission_zeros`].
    pub fn of(sys: &StateSpace) -> Result<Self, Error> {
        let p = sys.try_poles()?;
        let z = transmission_zeros(sys)?;
        Ok(Self {
            poles: pairs(&p),
            poles_abs: abs(&p),
            zeros: pairs(&z),
            zeros_abs: abs(&z),
            minimum_phase: is_minimum_phase(sys)?,
        })
    }
}

impl fmt::Display for ModelSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "poles {}; zeros {}; minimum phase: {}",
            pair_list(&self.poles),
            pair_list(&self.zeros),
            yes_no(Some(self.minimum_phase))
        )
    }
}

/// `orchard sysid prbs`: a maximal-length PRBS.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrbsReport {
    /// LFSR order.
    pub order: u32,
    /// Sequence period `2^order - 1`.
    pub period: usize,
    /// Feedback taps.
    pub taps: &'static [u32],
    /// Sum of the printed samples (+1 over one period).
    pub balance: f64,
    /// The samples (+-1).
    pub sequence: Vec<f64>,
}

/// Most samples [`prbs_report`] returns: 2^24 (128 MiB of samples, some 220 MB
/// of printed JSON), eight periods of the longest sequence.
pub const MAX_PRBS_SAMPLES: usize = 1 << 24;

/// The first `samples` values (default: one period) of the order-`order` PRBS.
///
/// # Errors
/// [`Error::InvalidArgument`] for an order outside 2..=20 or more than
/// [`MAX_PRBS_SAMPLES`] samples (checked before anything is allocated).
pub fn prbs_report(order: u32, samples: Option<usize>) -> Result<PrbsReport, Error> {
    if let Some(n) = samples.filter(|&n| n > MAX_PRBS_SAMPLES) {
        return Err(Error::InvalidArgument {
            what: format!(
                "{n} PRBS samples would need {} MiB; at most {MAX_PRBS_SAMPLES} are printed",
                (n as u128 * 8) >> 20
            ),
        });
    }
    let seq = Prbs::new(order)?;
    let sequence = seq.sequence(samples.unwrap_or(seq.period()));
    Ok(PrbsReport {
        order,
        period: seq.period(),
        taps: seq.taps(),
        balance: sequence.iter().sum(),
        sequence,
    })
}

impl fmt::Display for PrbsReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let bits: String = self
            .sequence
            .iter()
            .map(|&v| if v > 0.0 { '+' } else { '-' })
            .collect();
        write!(
            f,
            "PRBS order {} (period {}, taps {:?}, balance {}): {bits}",
            self.order, self.period, self.taps, self.balance
        )
    }
}

/// `orchard sysid qmarkov | identify`: an identified model (q-Markov COVER), its
/// ERA counterpart and, for a simulated experiment, the analytic DT system.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identification {
    /// The hold of a simulated experiment.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hold: Option<Hold>,
    /// Sampling period in seconds.
    pub period_s: f64,
    /// The duty cycle in effect of a simulated experiment.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duty: Option<f64>,
    /// PRBS order of a simulated experiment.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prbs_order: Option<u32>,
    /// Model order.
    pub order: usize,
    /// Matched Markov/covariance parameters.
    pub q: usize,
    /// Number of samples used.
    pub samples: usize,
    /// The q-Markov COVER model's matrices.
    #[serde(flatten)]
    pub matrices: Matrices,
    /// The q-Markov COVER model.
    pub identified: ModelSummary,
    /// The ERA model of the same data.
    pub era: ModelSummary,
    /// The exact DT system of a simulated experiment.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub analytic: Option<ModelSummary>,
}

/// Identifies an order-`order` model from `u`, `y` sampled at `period_s`
/// (q-Markov COVER and ERA); `q` defaults to [`sysid::default_q`].
///
/// # Errors
/// [`Error::InvalidPeriod`] for a bad period, [`Error::InvalidArgument`] for
/// order 0; as [`sysid::qmarkov_cover_with`] and [`sysid::era_with`].
pub fn identify(
    u: &[f64],
    y: &[f64],
    order: usize,
    q: Option<usize>,
    period_s: f64,
    feedthrough: Feedthrough,
) -> Result<Identification, Error> {
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(Error::InvalidPeriod { period_s });
    }
    if order == 0 {
        return Err(Error::InvalidArgument {
            what: "identification needs a model order >= 1 (pass --order)".into(),
        });
    }
    let q = q.unwrap_or(sysid::default_q(order));
    let model = sysid::qmarkov_cover_with(u, y, order, q, period_s, feedthrough)?;
    let era = sysid::era_with(u, y, order, period_s, feedthrough)?;
    Ok(Identification {
        hold: None,
        period_s,
        duty: None,
        prbs_order: None,
        order,
        q,
        samples: u.len(),
        matrices: Matrices::of(&model),
        identified: ModelSummary::of(&model)?,
        era: ModelSummary::of(&era)?,
        analytic: None,
    })
}

/// Simulates the PRBS experiment `exp` on `sys` and identifies it; `order`
/// defaults to the plant's order, and D is fixed at 0 when the plant is strictly
/// proper. Returns the identification and the simulated data.
///
/// # Errors
/// As [`sysid::simulate_experiment`] and [`identify`].
pub fn identify_experiment(
    sys: &StateSpace,
    exp: &Experiment,
    order: Option<usize>,
    q: Option<usize>,
) -> Result<(Identification, IoData), Error> {
    let data = sysid::simulate_experiment(sys, exp)?;
    let order = order.unwrap_or(sys.order());
    // A strictly proper plant gives strictly proper DT systems: fix D = 0.
    let feedthrough = if sys.d.iter().all(|&v| v == 0.0) {
        Feedthrough::Zero
    } else {
        Feedthrough::Estimate
    };
    let mut id = identify(&data.u, &data.y, order, q, exp.period_s, feedthrough)?;
    let analytic = shi_c2d(sys, exp.hold, exp.period_s, exp.duty, Amplitude::UnitHeight)?;
    id.hold = Some(exp.hold);
    id.duty = Some(exp.hold.effective_duty(exp.duty));
    id.prbs_order = Some(exp.prbs_order);
    id.analytic = Some(ModelSummary::of(&analytic)?);
    Ok((id, data))
}

impl fmt::Display for Identification {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "order {} model from {} samples (q = {}, delta = {} s)\n  q-Markov COVER: {}\n  ERA: {}",
            self.order, self.samples, self.q, self.period_s, self.identified, self.era
        )?;
        if let Some(a) = &self.analytic {
            write!(f, "\n  analytic: {a}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse_tf;

    #[test]
    fn discretization_of_a_lag_matches_the_closed_form() -> Result<(), Error> {
        // ZOH of a/(s+a): Ad = e^{-a T}, Bd = 1 - e^{-a T} (with C = a).
        let g = parse_tf("2/(s+2)")?.to_ss()?;
        let d = discretization(&g, Hold::Zoshi, 0.5, 0.3, Amplitude::UnitHeight)?;
        let e = (-1.0f64).exp();
        assert!((d.matrices.a[0][0] - e).abs() < 1e-12);
        assert!((d.matrices.b[0][0] * d.matrices.c[0][0] - 2.0 * (1.0 - e) / 2.0).abs() < 1e-12);
        assert_eq!(d.duty, 1.0, "the ZOSHI ignores the duty");
        assert_eq!(d.zeros.as_ref().map(Vec::len), Some(0));
        let v = serde_json::to_value(&d).map_err(|e| Error::InvalidArgument {
            what: e.to_string(),
        })?;
        for key in [
            "Ad",
            "Bd",
            "Cd",
            "Dd",
            "poles",
            "zeros",
            "minimum_phase",
            "hold",
            "amplitude",
        ] {
            assert!(v.get(key).is_some(), "missing {key}");
        }
        assert_eq!(v["hold"], "zoshi");
        assert_eq!(v["amplitude"], "unit-height");
        Ok(())
    }

    #[test]
    fn non_square_system_has_no_zeros() -> Result<(), Error> {
        let g = StateSpace::new(
            DMatrix::from_row_slice(1, 1, &[-1.0]),
            DMatrix::from_row_slice(1, 1, &[1.0]),
            DMatrix::from_row_slice(2, 1, &[1.0, 2.0]),
            DMatrix::zeros(2, 1),
        )?;
        let d = discretization(&g, Hold::Spshi, 0.5, 0.5, Amplitude::UnitArea)?;
        assert_eq!((d.zeros, d.minimum_phase), (None, None));
        Ok(())
    }

    #[test]
    fn prbs_balance_is_plus_one_per_period() -> Result<(), Error> {
        let r = prbs_report(5, None)?;
        assert_eq!((r.period, r.sequence.len(), r.balance), (31, 31, 1.0));
        // Two periods: balance +2. A huge count is refused before allocating.
        assert_eq!(prbs_report(5, Some(62))?.balance, 2.0);
        assert!(matches!(
            prbs_report(5, Some(usize::MAX)),
            Err(Error::InvalidArgument { .. })
        ));
        Ok(())
    }
}

/// Fuzzing: random small systems (entries from 1e-300 to 1e300) read through
/// [`StateSpace::from_json`] are discretised and their zeros found with a result
/// or a typed error, never a panic or a hang (the exponential and the eigenvalue
/// iterations are capped). Bounded to a thousand cases, about a second.
#[cfg(test)]
mod fuzz {
    use super::*;
    use proptest::prelude::*;

    fn typed(e: &Error) -> bool {
        matches!(
            e,
            Error::StateSpaceJson { .. }
                | Error::DimensionMismatch { .. }
                | Error::InvalidArgument { .. }
        )
    }

    fn matrix_json(rows: &[Vec<f64>]) -> String {
        let r: Vec<String> = rows
            .iter()
            .map(|r| {
                let v: Vec<String> = r.iter().map(|x| format!("{x:e}")).collect();
                format!("[{}]", v.join(", "))
            })
            .collect();
        format!("[{}]", r.join(", "))
    }

    fn entry() -> impl Strategy<Value = f64> {
        prop_oneof![
            -10.0f64..10.0,
            (-300i32..300).prop_map(|e| 10f64.powi(e)),
            (-300i32..300).prop_map(|e| -(10f64.powi(e))),
            Just(0.0),
        ]
    }

    fn matrix(max_rows: usize, max_cols: usize) -> impl Strategy<Value = Vec<Vec<f64>>> {
        (1..=max_rows, 1..=max_cols).prop_flat_map(|(r, c)| {
            proptest::collection::vec(proptest::collection::vec(entry(), c..=c), r..=r)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

        #[test]
        fn random_systems_discretise_or_fail_cleanly(
            a in matrix(3, 3),
            b in matrix(3, 2),
            c in matrix(2, 3),
            period in 1e-3f64..10.0,
        ) {
            let text = format!(
                r#"{{"A": {}, "B": {}, "C": {}}}"#,
                matrix_json(&a),
                matrix_json(&b),
                matrix_json(&c)
            );
            match StateSpace::from_json(&text) {
                Err(e) => prop_assert!(typed(&e), "{e:?}"),
                Ok(sys) => {
                    // Any outcome but a panic or a hang: a result or a typed error.
                    let _ = discretization(
                        &sys, Hold::Ftshi, period, 0.5, Amplitude::UnitHeight,
                    );
                    let _ = zeros_report(&sys);
                }
            }
        }
    }
}
