//! Exact discretisation of a continuous plant driven by a sample-and-hold input:
//! the DT systems (2.12)-(2.15) and the DE systems (2.7), (2.9), (2.10).
//!
//! # Method
//! Over the on-phase `0 < tau <= T = p delta` the input is `u_k (c0 + c1 tau / T)`
//! ([`crate::hold::HoldShape`]). With the augmented matrix
//! ```text
//!     M = [[A, B, 0], [0, 0, I], [0, 0, 0]]      ((n + 2m) x (n + 2m))
//! ```
//! one exponential `exp(M T)` holds, in its first block row,
//! `e^{AT}`, `Phi1 = int_0^T e^{A s} B ds` and `Phi2 = int_0^T e^{A s} B (T - s) ds`,
//! so that `x(T) = e^{AT} x_k + (c0 Phi1 + c1 Phi2 / T) u_k`. The off-phase is a free
//! response, `x_{k+1} = e^{A (delta - T)} x(T)` (a second, plain exponential). Nothing
//! is inverted, so a singular A (an integrator, a zero at the origin) and large
//! periods (where `I - e^{-A delta}` is nearly singular) are handled exactly; the
//! closed forms of the study need both inverses.

use nalgebra::DMatrix;

use crate::Error;
use crate::hold::{Amplitude, Hold};
use crate::lti::{StateSpace, Timebase};

fn require_continuous(sys: &StateSpace, what: &str) -> Result<(), Error> {
    if sys.timebase != Timebase::Continuous {
        return Err(Error::WrongTimebase {
            what: format!("{what} needs a continuous-time plant"),
        });
    }
    Ok(())
}

/// Largest `||M||_1` handed to nalgebra's scaling-and-squaring exponential:
/// `2^MAX_SQUARINGS` times its Padé-13 radius `theta_13 = 4.25`.
///
/// nalgebra picks its number of squarings from norms of `M^4 .. M^10`; far beyond
/// this norm (around 1e30) those overflow to infinity and the count becomes
/// `u64::MAX`, a loop that never ends. A plant with `||A|| delta` this large is
/// sampled at a period some 1e19 times its fastest time constant: the sampled
/// state carries nothing of that mode, so it is refused instead.
pub const EXPM_MAX_NORM: f64 = 4.25 * (1u128 << MAX_SQUARINGS) as f64;
/// Squarings the exponential may need (see [`EXPM_MAX_NORM`]).
const MAX_SQUARINGS: u32 = 64;

/// `||M t||_1` (the largest absolute column sum), or an error naming it when it
/// exceeds [`EXPM_MAX_NORM`]: `e^{M t}` would not be computed. `M` must be finite.
///
/// # Errors
/// [`Error::Numerical`] over the limit.
pub(crate) fn check_expm_norm(m: &DMatrix<f64>, t: f64) -> Result<f64, Error> {
    let norm = (0..m.ncols())
        .map(|j| m.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0_f64, f64::max)
        * t.abs();
    // The norm is finite here (every entry is), so `>` also covers the limit.
    if norm > EXPM_MAX_NORM {
        return Err(Error::Numerical {
            what: format!(
                "matrix exponential: ||A delta||_1 = {norm:.1e} exceeds {EXPM_MAX_NORM:.1e} \
                 (the plant is some 1e19 times faster than the sampling period; rescale it)"
            ),
        });
    }
    Ok(norm)
}

/// `e^M` by nalgebra's Padé scaling and squaring, refused (instead of looping or
/// returning infinities) when `M` is not finite, its norm exceeds
/// [`EXPM_MAX_NORM`], or the result overflows.
///
/// # Errors
/// [`Error::Numerical`] naming the problem.
pub(crate) fn expm(m: &DMatrix<f64>) -> Result<DMatrix<f64>, Error> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(Error::Numerical {
            what: "matrix exponential of a matrix with a non-finite entry".into(),
        });
    }
    let norm = check_expm_norm(m, 1.0)?;
    let e = m.exp();
    if e.iter().any(|v| !v.is_finite()) {
        return Err(Error::Numerical {
            what: format!(
                "matrix exponential overflows (||A delta||_1 = {norm:.1e}): the plant grows \
                 beyond the floating-point range within one period"
            ),
        });
    }
    Ok(e)
}

/// `(e^{AT}, Phi1, Phi2)` of the on-phase.
type OnPhase = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// `e^{AT}`, `Phi1` and `Phi2` (see the module docs) from one augmented exponential.
fn on_phase_integrals(a: &DMatrix<f64>, b: &DMatrix<f64>, on_s: f64) -> Result<OnPhase, Error> {
    let (n, m) = (a.nrows(), b.ncols());
    let mut aug = DMatrix::zeros(n + 2 * m, n + 2 * m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * on_s));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * on_s));
    for i in 0..m {
        aug[(n + i, n + m + i)] = on_s;
    }
    let e = expm(&aug)?;
    let ea = e.view((0, 0), (n, n)).into_owned();
    let phi1 = e.view((0, n), (n, m)).into_owned();
    // `aug` is M T, and the (0, 2) block of exp(M T) is int_0^T e^{As} B (T - s) ds.
    let phi2 = e.view((0, n + m), (n, m)).into_owned();
    Ok((ea, phi1, phi2))
}

/// The exact DT system of a continuous plant driven by a hold.
///
/// `x[k+1] = Ad x[k] + Bd u[k]`, `y[k] = Cd x[k] + Dd u[k]` with the state matching
/// the continuous plant's at every sampling instant. `Cd = C`; `Dd = D h(0+)`
/// (the input just after the sampling instant: `D` for ZOSHI, SPSHI and FTSHI,
/// 0 for BTSHI under unit height).
///
/// # Arguments
/// * `sys` - continuous-time plant (SISO or MIMO)
/// * `hold` - the hold shape
/// * `period_s` - sampling period delta in seconds
/// * `duty` - duty cycle p in (0, 1] (ignored by the ZOSHI, but still checked)
/// * `amplitude` - hold height convention; it scales `Bd` only
///
/// # Errors
/// [`Error::WrongTimebase`] for a discrete `sys`, [`Error::InvalidPeriod`],
/// [`Error::InvalidDuty`]; [`Error::Numerical`] when `||A delta||` exceeds
/// [`EXPM_MAX_NORM`] or the sampled system overflows.
///
/// # Example
/// ```
/// use orchard_controls::{discretize::shi_c2d, hold::{Amplitude, Hold}, parse::parse_tf};
/// let g = parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?.to_ss()?;
/// let dt = shi_c2d(&g, Hold::Ftshi, 0.5, 0.8, Amplitude::UnitHeight)?;
/// assert!(orchard_controls::zeros::is_minimum_phase(&dt)?);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// See also [`zoh_c2d`], [`de_system`].
pub fn shi_c2d(
    sys: &StateSpace,
    hold: Hold,
    period_s: f64,
    duty: f64,
    amplitude: Amplitude,
) -> Result<StateSpace, Error> {
    require_continuous(sys, "shi_c2d")?;
    let shape = hold.shape(period_s, duty, amplitude)?;
    let (e_on, phi1, phi2) = on_phase_integrals(&sys.a, &sys.b, shape.on_s)?;
    let mut bd = phi1 * shape.c0 + phi2 * (shape.c1 / shape.on_s);
    let mut ad = e_on;
    let off_s = period_s - shape.on_s;
    if off_s > 0.0 {
        let e_off = expm(&(&sys.a * off_s))?;
        bd = &e_off * bd;
        ad = e_off * ad;
    }
    StateSpace::with_timebase(
        ad,
        bd,
        sys.c.clone(),
        &sys.d * shape.c0,
        Timebase::Discrete { period_s },
    )
}

/// Zero-order-hold discretisation (the ZOSHI-DT system (2.15)).
///
/// # Errors
/// As [`shi_c2d`].
pub fn zoh_c2d(sys: &StateSpace, period_s: f64) -> Result<StateSpace, Error> {
    shi_c2d(sys, Hold::Zoshi, period_s, 1.0, Amplitude::UnitHeight)
}

/// The discrete-equivalent (DE) continuous system (2.7), (2.9), (2.10): `A_bar = A`
/// and the `B_bar` for which the plain ZOSHI drive of `(A, B_bar)` gives the same
/// states at the sampling instants as the hold drive of `(A, B)`.
///
/// Computed as the solution of `Gamma B_bar = Bd` with
/// `Gamma = int_0^delta e^{As} ds` (the ZOH input matrix for B = I), which equals
/// `(I - e^{-A delta})^{-1}`-based closed forms when A is invertible.
///
/// # Errors
/// As [`shi_c2d`], plus [`Error::Numerical`] when `Gamma` is singular (A has an
/// eigenvalue `2 pi i k / delta`, k != 0): then no DE system exists.
pub fn de_system(
    sys: &StateSpace,
    hold: Hold,
    period_s: f64,
    duty: f64,
    amplitude: Amplitude,
) -> Result<StateSpace, Error> {
    let dt = shi_c2d(sys, hold, period_s, duty, amplitude)?;
    let n = sys.order();
    let (_, gamma, _) = on_phase_integrals(&sys.a, &DMatrix::identity(n, n), period_s)?;
    let b_bar = gamma.lu().solve(&dt.b).ok_or_else(|| Error::Numerical {
        what: format!(
            "no DE system: int_0^delta e^(As) ds is singular for delta = {period_s} s \
             (A has an eigenvalue 2 pi i k / delta)"
        ),
    })?;
    StateSpace::new(sys.a.clone(), b_bar, sys.c.clone(), dt.d)
}

/// The study's closed-form `Bd` (2.12)-(2.15), unit-height convention. Needs an
/// invertible A and `I - e^{-A delta}`; used to cross-check [`shi_c2d`].
///
/// # Errors
/// [`Error::Numerical`] if A or `I - e^{-A delta}` is singular; otherwise as [`shi_c2d`].
pub fn closed_form_bd(
    sys: &StateSpace,
    hold: Hold,
    period_s: f64,
    duty: f64,
) -> Result<DMatrix<f64>, Error> {
    require_continuous(sys, "closed_form_bd")?;
    crate::hold::check_period_duty(period_s, duty)?;
    let singular = |what: &str| Error::Numerical {
        what: format!("{what} is singular"),
    };
    let n = sys.order();
    let eye = DMatrix::<f64>::identity(n, n);
    let a_inv = sys.a.clone().try_inverse().ok_or_else(|| singular("A"))?;
    let e = expm(&(&sys.a * period_s))?;
    let pd = duty * period_s;
    let e_mp = expm(&(&sys.a * -pd))?;
    let inv_1me = (&eye - expm(&(&sys.a * -period_s))?)
        .try_inverse()
        .ok_or_else(|| singular("I - e^{-A delta}"))?;
    let lead = &a_inv * (&e - &eye) * inv_1me;
    let bracket = match hold {
        Hold::Zoshi => return Ok(&a_inv * (&e - &eye) * &sys.b),
        Hold::Spshi => &eye - &e_mp,
        Hold::Ftshi => &a_inv * (&e_mp - &eye) / pd + &eye,
        Hold::Btshi => &a_inv * (&eye - &e_mp) / pd - &e_mp,
    };
    Ok(lead * bracket * &sys.b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse_tf;
    use approx::assert_relative_eq;

    fn example_1() -> Result<StateSpace, Error> {
        parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?.to_ss()
    }

    #[test]
    fn augmented_exponential_matches_closed_forms() -> Result<(), Error> {
        let g = example_1()?;
        for hold in Hold::ALL {
            for (period, duty) in [(0.5, 0.8), (0.3, 0.3), (1.2, 1.0), (2.0, 0.05)] {
                let bd = shi_c2d(&g, hold, period, duty, Amplitude::UnitHeight)?.b;
                let reference = closed_form_bd(&g, hold, period, duty)?;
                let err = (&bd - &reference).norm() / reference.norm();
                assert!(err < 1e-10, "{hold} delta={period} p={duty}: rel err {err}");
            }
        }
        Ok(())
    }

    #[test]
    fn zoh_of_integrator_is_t_over_z_minus_1() -> Result<(), Error> {
        let g = parse_tf("1/s")?.to_ss()?;
        let period = 0.25;
        let tf = zoh_c2d(&g, period)?.to_tf(0, 0)?;
        // T / (z - 1)
        assert_eq!(tf.num.len(), 1);
        assert_relative_eq!(tf.num[0], period, epsilon = 1e-12);
        assert_relative_eq!(tf.den[0], 1.0, epsilon = 1e-12);
        assert_relative_eq!(tf.den[1], -1.0, epsilon = 1e-12);
        Ok(())
    }

    #[test]
    fn first_order_lag_spshi_closed_form() -> Result<(), Error> {
        // a/(s+a): Bd = e^{-a delta (1-p)} (1 - e^{-a p delta}) (unit height).
        let a = 3.0;
        let g = parse_tf("3/(s+3)")?.to_ss()?;
        let (period, duty) = (0.4, 0.35);
        let dt = shi_c2d(&g, Hold::Spshi, period, duty, Amplitude::UnitHeight)?;
        let gain = (dt.c.clone() * &dt.b)[(0, 0)];
        let expected = (-a * period * (1.0 - duty)).exp() * (1.0 - (-a * duty * period).exp());
        assert_relative_eq!(gain, expected, epsilon = 1e-13);
        // Unit area divides by p.
        let dt_area = shi_c2d(&g, Hold::Spshi, period, duty, Amplitude::UnitArea)?;
        assert_relative_eq!(
            (dt_area.c * &dt_area.b)[(0, 0)],
            expected / duty,
            epsilon = 1e-12
        );
        assert_relative_eq!(dt.a[(0, 0)], (-a * period).exp(), epsilon = 1e-14);
        Ok(())
    }

    #[test]
    fn singular_a_and_large_period_work() -> Result<(), Error> {
        // Double integrator: A singular, so the closed forms fail but the exact method works.
        let g = parse_tf("1/s^2")?.to_ss()?;
        assert!(closed_form_bd(&g, Hold::Ftshi, 1.0, 0.5).is_err());
        let (period, duty) = (1.0_f64, 0.5_f64);
        let dt = shi_c2d(&g, Hold::Ftshi, period, duty, Amplitude::UnitHeight)?;
        // Position after one period for u = 1 - tau/T on [0, T], T = 0.5, then coasting:
        // v(T) = T/2, x(T) = T^2/3; x(1) = x(T) + v(T)(1 - T).
        let t = duty * period;
        let x_end = t * t / 3.0 + t / 2.0 * (period - t);
        let y = (dt.c.clone() * &dt.b)[(0, 0)];
        assert_relative_eq!(y, x_end, epsilon = 1e-13);
        // A very long period with a stable plant stays finite and matches the DC gain.
        let lag = parse_tf("1/(s+1)")?.to_ss()?;
        let long = zoh_c2d(&lag, 200.0)?;
        assert_relative_eq!((long.c * long.b)[(0, 0)], 1.0, epsilon = 1e-12);
        Ok(())
    }

    #[test]
    fn de_system_reproduces_the_dt_states() -> Result<(), Error> {
        let g = example_1()?;
        for hold in Hold::SWITCHED {
            let de = de_system(&g, hold, 0.5, 0.8, Amplitude::UnitHeight)?;
            let via_de = zoh_c2d(&de, 0.5)?;
            let direct = shi_c2d(&g, hold, 0.5, 0.8, Amplitude::UnitHeight)?;
            assert!((via_de.b - direct.b).norm() < 1e-12, "{hold}");
        }
        Ok(())
    }

    #[test]
    fn discrete_input_is_rejected() -> Result<(), Error> {
        let dt = zoh_c2d(&example_1()?, 0.5)?;
        assert!(matches!(
            zoh_c2d(&dt, 0.5),
            Err(Error::WrongTimebase { .. })
        ));
        Ok(())
    }

    #[test]
    fn amplitude_convention_scales_bd_and_leaves_zeros_alone() -> Result<(), Error> {
        let g = example_1()?;
        for hold in Hold::SWITCHED {
            let (period, duty) = (0.5, 0.3);
            let h = shi_c2d(&g, hold, period, duty, Amplitude::UnitHeight)?;
            let a = shi_c2d(&g, hold, period, duty, Amplitude::UnitArea)?;
            let factor = if hold == Hold::Spshi {
                1.0 / duty
            } else {
                2.0 / duty
            };
            assert!((&a.b - &h.b * factor).norm() < 1e-12 * a.b.norm(), "{hold}");
            let (zh, za) = (
                crate::zeros::transmission_zeros(&h)?,
                crate::zeros::transmission_zeros(&a)?,
            );
            for (x, y) in zh.iter().zip(&za) {
                assert!((x - y).norm() < 1e-9, "{hold}: {zh:?} vs {za:?}");
            }
        }
        Ok(())
    }

    mod proptests {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]
            /// A stable plant's hold-driven DT system is stable (|e^{lambda delta}| < 1),
            /// for every hold, period and duty.
            #[test]
            fn discretisation_of_a_stable_plant_is_stable(
                poles in proptest::collection::vec(0.05f64..20.0, 1..5),
                period in 0.01f64..5.0,
                duty in 0.01f64..1.0,
                hold_index in 0usize..4,
            ) {
                let n = poles.len();
                let mut a = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(n, poles.iter().map(|p| -p)));
                // Couple the modes so A is not diagonal.
                for i in 1..n {
                    a[(i, i - 1)] = 0.7;
                }
                let sys = StateSpace::new(a, DMatrix::from_element(n, 1, 1.0), DMatrix::from_element(1, n, 1.0), DMatrix::zeros(1, 1))
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                let dt = shi_c2d(&sys, Hold::ALL[hold_index], period, duty, Amplitude::UnitArea)
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                prop_assert!(dt.is_stable());
                for (p, l) in dt.poles().iter().zip(sys.poles()) {
                    prop_assert!((p.norm() - (l.re * period).exp()).abs() < 1e-9);
                }
            }
        }
    }
}
