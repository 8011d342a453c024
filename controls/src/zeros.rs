//! Transmission zeros (SISO and square MIMO, finite zeros only) and the
//! minimum-phase test.
//!
//! # Method, and why not QZ
//! The finite zeros of a square system are the roots of the polynomial
//! `z(s) = det P(s)`, `P(s) = [[sI - A, -B], [C, D]]` (the Rosenbrock system
//! matrix), whose degree is at most n. nalgebra has no QZ (generalized Schur)
//! decomposition, so instead of the pencil's generalized eigenvalues we sample
//! `det P` at n + 1 points on a circle of radius `rho` (LU determinants), recover
//! the coefficients by an inverse DFT (a unitary, perfectly conditioned map) and
//! take the roots of the polynomial as companion-matrix eigenvalues. Coefficients
//! that contribute less than [`crate::poly`]'s relative tolerance on that circle are
//! zeros at infinity and are dropped. For the small plants of this crate (n <= ~10)
//! this is accurate to ~1e-10; it gives the *invariant* zeros, which are the
//! transmission zeros of a minimal realisation (no cancellation is attempted).
//! For a continuous zero at s = 0 the sampled image lies exactly on z = 1: the
//! minimum-phase test uses a margin ([`MINIMUM_PHASE_MARGIN`]) so that such a
//! zero is never classified as inside the unit circle by rounding.

use num_complex::Complex64;

use crate::Error;
use crate::lti::{StateSpace, Timebase, rosenbrock_determinant_poly};
use crate::poly::poly_roots;

/// Zeros within this distance of the stability boundary (|z| = 1, or Re s = 0
/// relative to max(1, |s|)) count as *not* minimum phase.
///
/// 1e-6, not a few ulps: a *double* continuous zero at s = 0 (the SIP's pendulum
/// angle) samples to a pair within 1e-9..1e-5 of z = 1 at small periods, and a
/// double root is only resolved to about `sqrt(eps) * scale` (1e-8 here). With a
/// margin in that noise band the fast and the exact region paths decided such
/// points differently; at 1e-6 the decision radius lies well outside it.
/// Boundaries move by less than the bisection tolerance.
pub const MINIMUM_PHASE_MARGIN: f64 = 1e-6;

/// Finite transmission zeros of a SISO or square MIMO system, sorted by
/// decreasing real part.
///
/// # Errors
/// [`Error::NonSquareSystem`] for non-square systems, [`Error::Numerical`] if the
/// system matrix is singular for every `s` (normal rank deficient) or an
/// eigenvalue iteration fails.
///
/// # Example
/// ```
/// use orchard_controls::{parse::parse_tf, zeros::transmission_zeros};
/// let sys = parse_tf("(s-5)/((s+1)*(s+2))")?.to_ss()?;
/// let z = transmission_zeros(&sys)?;
/// assert!((z[0].re - 5.0).abs() < 1e-9);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// See also [`StateSpace::poles`], [`is_minimum_phase`].
pub fn transmission_zeros(sys: &StateSpace) -> Result<Vec<Complex64>, Error> {
    let poly = rosenbrock_determinant_poly(sys)?;
    if poly.is_empty() {
        return Err(Error::Numerical {
            what: "det [[sI-A, -B], [C, D]] vanishes identically (the system is not \
                   of full normal rank), so its zeros are not defined"
                .into(),
        });
    }
    poly_roots(&poly)
}

/// True when `zero` lies strictly inside the stability region of `timebase`, by at
/// least [`MINIMUM_PHASE_MARGIN`].
pub fn is_stable_zero(zero: Complex64, timebase: Timebase) -> bool {
    match timebase {
        Timebase::Continuous => zero.re < -MINIMUM_PHASE_MARGIN * zero.norm().max(1.0),
        Timebase::Discrete { .. } => zero.norm() < 1.0 - MINIMUM_PHASE_MARGIN,
    }
}

/// Minimum phase: every finite transmission zero strictly inside the left half
/// plane (continuous) or the unit disc (discrete). A system without finite zeros
/// is minimum phase.
///
/// # Errors
/// As [`transmission_zeros`].
pub fn is_minimum_phase(sys: &StateSpace) -> Result<bool, Error> {
    Ok(transmission_zeros(sys)?
        .iter()
        .all(|&z| is_stable_zero(z, sys.timebase)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse_tf;
    use approx::assert_relative_eq;
    use nalgebra::DMatrix;

    #[test]
    fn example_1_continuous_zeros() -> Result<(), Error> {
        let sys = parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?.to_ss()?;
        let z = transmission_zeros(&sys)?;
        assert_eq!(z.len(), 3);
        assert_relative_eq!(z[0].re, 5.0, epsilon = 1e-9);
        for zi in &z[1..] {
            assert_relative_eq!(zi.re, 0.0, epsilon = 1e-9);
            assert_relative_eq!(zi.im.abs(), 1.0, epsilon = 1e-9);
        }
        assert!(!is_minimum_phase(&sys)?);
        Ok(())
    }

    #[test]
    fn mimo_zero_with_invertible_d_matches_closed_form() -> Result<(), Error> {
        // With D invertible the zeros are eig(A - B D^-1 C): an independent reference.
        let a = DMatrix::from_row_slice(3, 3, &[-1.0, 0.5, 0.0, 0.0, -2.0, 1.0, 0.3, 0.0, -3.0]);
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        let c = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 1.0, 0.0, 1.0, 0.0]);
        let d = DMatrix::from_row_slice(2, 2, &[1.0, 0.2, 0.0, 2.0]);
        let sys = StateSpace::new(a.clone(), b.clone(), c.clone(), d.clone())?;
        let dinv = d
            .try_inverse()
            .ok_or(Error::Numerical { what: "D".into() })?;
        let reference = crate::poly::eigenvalues(&(a - b * dinv * c))?;
        let z = transmission_zeros(&sys)?;
        assert_eq!(z.len(), reference.len());
        for (zi, ri) in z.iter().zip(&reference) {
            assert_relative_eq!((zi - ri).norm(), 0.0, epsilon = 1e-9);
        }
        Ok(())
    }

    #[test]
    fn non_square_is_an_error() -> Result<(), Error> {
        let sys = StateSpace::new(
            DMatrix::from_row_slice(1, 1, &[-1.0]),
            DMatrix::from_row_slice(1, 2, &[1.0, 1.0]),
            DMatrix::from_row_slice(1, 1, &[1.0]),
            DMatrix::zeros(1, 2),
        )?;
        assert!(matches!(
            transmission_zeros(&sys),
            Err(Error::NonSquareSystem { .. })
        ));
        Ok(())
    }

    #[test]
    fn zero_at_origin_is_not_minimum_phase() -> Result<(), Error> {
        let sys = parse_tf("s/((s+1)*(s+2))")?.to_ss()?;
        let z = transmission_zeros(&sys)?;
        assert_eq!(z.len(), 1);
        assert!(z[0].norm() < 1e-12);
        assert!(!is_minimum_phase(&sys)?);
        Ok(())
    }
}
