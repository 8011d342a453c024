//! Real polynomials and eigenvalues: the helpers [`crate::lti`], [`crate::zeros`],
//! [`crate::parse`] and [`crate::region`] share.
//!
//! Polynomials are coefficient vectors in **descending** powers, as in MATLAB and
//! python-control: `[1.0, 3.0, 2.0]` is `s^2 + 3 s + 2`.
//!
//! # Method
//! Roots are the eigenvalues of the companion matrix (MATLAB's `roots`), found by
//! nalgebra's real Schur iteration with an iteration cap, so a polynomial with
//! huge or non-finite coefficients ends in [`Error::Numerical`], never in a loop.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::Error;

/// Relative tolerance under which leading polynomial coefficients count as zero.
pub(crate) const POLY_TRIM_REL_TOL: f64 = 1e-10;
/// Convergence tolerance of the Schur iteration used for eigenvalues.
const SCHUR_EPS: f64 = 1e-14;
/// Iteration cap of the Schur iteration (0 would mean "no cap" in nalgebra).
const SCHUR_MAX_ITER: usize = 10_000;

/// Eigenvalues of a real square matrix, sorted by decreasing real part then imaginary part.
///
/// # Errors
/// [`Error::Numerical`] for a non-finite entry or when the Schur iteration does
/// not converge within its cap.
pub(crate) fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex64>, Error> {
    if a.nrows() == 0 {
        return Ok(Vec::new());
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(Error::Numerical {
            what: "eigenvalues of a matrix with a non-finite entry (an overflow upstream)".into(),
        });
    }
    let schur = nalgebra::linalg::Schur::try_new(a.clone(), SCHUR_EPS, SCHUR_MAX_ITER).ok_or_else(
        || Error::Numerical {
            what: "the Schur iteration for eigenvalues did not converge".into(),
        },
    )?;
    let mut ev: Vec<Complex64> = schur.complex_eigenvalues().iter().copied().collect();
    sort_complex(&mut ev);
    Ok(ev)
}

/// Sorts by decreasing real part, then decreasing imaginary part.
pub(crate) fn sort_complex(v: &mut [Complex64]) {
    v.sort_by(|x, y| y.re.total_cmp(&x.re).then(y.im.total_cmp(&x.im)));
}

/// Drops exactly-zero leading coefficients.
pub(crate) fn strip_leading_zeros(p: &[f64]) -> Vec<f64> {
    let first = p.iter().position(|&v| v != 0.0).unwrap_or(p.len());
    p[first..].to_vec()
}

/// Drops leading coefficients that are negligible relative to the largest one.
pub(crate) fn trim_poly(p: &[f64]) -> Vec<f64> {
    let max = p.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    if max == 0.0 {
        return Vec::new();
    }
    let first = p
        .iter()
        .position(|v| v.abs() > POLY_TRIM_REL_TOL * max)
        .unwrap_or(p.len());
    p[first..].to_vec()
}

/// Product of two polynomials (descending coefficients).
///
/// # Example
/// ```
/// use orchard_controls::poly::poly_mul;
/// // (s + 1)(s + 2) = s^2 + 3 s + 2
/// assert_eq!(poly_mul(&[1.0, 1.0], &[1.0, 2.0]), vec![1.0, 3.0, 2.0]);
/// ```
pub fn poly_mul(p: &[f64], q: &[f64]) -> Vec<f64> {
    if p.is_empty() || q.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0.0; p.len() + q.len() - 1];
    for (i, a) in p.iter().enumerate() {
        for (j, b) in q.iter().enumerate() {
            out[i + j] += a * b;
        }
    }
    out
}

/// Sum of two polynomials (descending coefficients).
pub fn poly_add(p: &[f64], q: &[f64]) -> Vec<f64> {
    let n = p.len().max(q.len());
    let mut out = vec![0.0; n];
    for (i, a) in p.iter().enumerate() {
        out[n - p.len() + i] += a;
    }
    for (i, b) in q.iter().enumerate() {
        out[n - q.len() + i] += b;
    }
    out
}

/// Evaluates a real polynomial at a complex point (Horner).
pub fn poly_eval_c(p: &[f64], s: Complex64) -> Complex64 {
    p.iter()
        .fold(Complex64::new(0.0, 0.0), |acc, &c| acc * s + c)
}

/// The real monic polynomial with the given roots (complex roots should come in
/// conjugate pairs; the imaginary rounding residue is dropped).
pub fn poly_from_roots(roots: &[Complex64]) -> Vec<f64> {
    let mut p = vec![Complex64::new(1.0, 0.0)];
    for r in roots {
        let mut next = vec![Complex64::new(0.0, 0.0); p.len() + 1];
        for (i, c) in p.iter().enumerate() {
            next[i] += c;
            next[i + 1] -= c * r;
        }
        p = next;
    }
    p.iter().map(|c| c.re).collect()
}

/// Roots of a real polynomial (descending coefficients) as eigenvalues of its
/// companion matrix; leading zeros are ignored. Sorted by decreasing real part,
/// then imaginary part (like [`crate::lti::StateSpace::poles`]).
///
/// # Errors
/// [`Error::Numerical`] for non-finite coefficients (or a companion matrix that
/// overflows) or if the eigenvalue iteration fails.
///
/// # Example
/// ```
/// use orchard_controls::poly::poly_roots;
/// let r = poly_roots(&[1.0, 3.0, 2.0])?; // s^2 + 3 s + 2
/// assert!((r[0].re + 1.0).abs() < 1e-12 && (r[1].re + 2.0).abs() < 1e-12);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn poly_roots(p: &[f64]) -> Result<Vec<Complex64>, Error> {
    let p = strip_leading_zeros(p);
    if p.len() <= 1 {
        return Ok(Vec::new());
    }
    let n = p.len() - 1;
    let mut comp = DMatrix::zeros(n, n);
    for j in 0..n {
        comp[(0, j)] = -p[j + 1] / p[0];
    }
    for i in 1..n {
        comp[(i, i - 1)] = 1.0;
    }
    eigenvalues(&comp)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn roots_of_known_polynomial() -> Result<(), Error> {
        let p = poly_mul(&[1.0, -5.0], &[1.0, 0.0, 1.0]);
        let r = poly_roots(&p)?;
        assert_relative_eq!(r[0].re, 5.0, epsilon = 1e-12);
        assert_relative_eq!(r[1].im.abs(), 1.0, epsilon = 1e-12);
        assert_relative_eq!(r[1].re, 0.0, epsilon = 1e-12);
        Ok(())
    }

    #[test]
    fn from_roots_inverts_roots() -> Result<(), Error> {
        let p = vec![1.0, -2.0, 5.0, -4.0];
        let back = poly_from_roots(&poly_roots(&p)?);
        for (a, b) in back.iter().zip(&p) {
            assert_relative_eq!(a, b, epsilon = 1e-10);
        }
        Ok(())
    }

    #[test]
    fn overflowing_coefficients_are_an_error_not_a_loop() {
        // -p[j+1]/p[0] overflows to -inf: the companion matrix is not finite.
        assert!(matches!(
            poly_roots(&[1e-300, 1e300, 1.0]),
            Err(Error::Numerical { .. })
        ));
        assert!(matches!(
            poly_roots(&[1.0, f64::NAN]),
            Err(Error::Numerical { .. })
        ));
    }

    #[test]
    fn trim_drops_negligible_leading_terms() {
        assert_eq!(trim_poly(&[1e-14, 2.0, 1.0]), vec![2.0, 1.0]);
        assert!(trim_poly(&[0.0, 0.0]).is_empty());
        assert_eq!(strip_leading_zeros(&[0.0, 1e-14, 1.0]), vec![1e-14, 1.0]);
    }
}
