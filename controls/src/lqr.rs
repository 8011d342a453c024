//! Riccati solvers and linear-quadratic regulators (python-control's `lqr`/`dlqr`).
//!
//! # Brief overview
//! - [`lqr`]: continuous-time LQR, `u = -K x` minimising `∫ xᵀQx + uᵀRu dt`, from the
//!   stabilising solution of the CARE `AᵀS + SA − SBR⁻¹BᵀS + Q = 0` ([`care`]).
//! - [`dlqr`]: discrete-time LQR minimising `Σ xᵀQx + uᵀRu`, from the stabilising
//!   solution of the DARE `S = AᵀSA − AᵀSB(R + BᵀSB)⁻¹BᵀSA + Q` ([`dare`]).
//! - Both return an [`LqrSolution`] `{ gain, riccati, closed_loop_poles }`, the named
//!   form of python-control's `K, S, E = lqr(A, B, Q, R)`.
//!
//! # Method (and why)
//! nalgebra has no ordered real Schur form and no QZ, so the textbook Schur-vector
//! (Laub) method is not available. We use two structure-exploiting iterations that
//! need only LU/QR factorisations, each followed by Newton refinement:
//! - **CARE**: the Newton iteration for the matrix sign function of the Hamiltonian
//!   `H = [[A, −G], [−Q, −Aᵀ]]`, `G = BR⁻¹Bᵀ`, with determinant scaling (Byers 1987;
//!   Gardiner & Laub 1986). The stable invariant subspace is `ker(sign(H) + I)`, whose
//!   basis `[I; S]` gives `S` by a least-squares solve. Then Newton–Kleinman steps
//!   (Kleinman 1968), each a Lyapunov equation, polish `S` to working precision.
//! - **DARE**: the structure-preserving doubling algorithm (SDA; Chu, Fan, Lin, Wang
//!   2004), quadratically convergent, which does not need `A` to be invertible. Then
//!   Hewer (1971) Newton steps, each a Stein equation.
//!
//! The Lyapunov and Stein equations of the refinement are solved by Kronecker
//! products (`n² × n²` LU), which is exact and cheap for the state sizes of this crate
//! (n ≤ 6 for the pendulum and the Segway); above [`MAX_REFINE_STATES`] states the
//! refinement is skipped and the iteration's own answer is returned.
//!
//! # Example
//! ```
//! use nalgebra::DMatrix;
//! use orchard_controls::lqr::lqr;
//! // Scalar integrator: S = sqrt(Q R), K = S / R.
//! let one = DMatrix::from_element(1, 1, 1.0);
//! let sol = lqr(&DMatrix::zeros(1, 1), &one, &DMatrix::from_element(1, 1, 4.0), &one)?;
//! assert!((sol.riccati[(0, 0)] - 2.0).abs() < 1e-12);
//! assert!((sol.gain[(0, 0)] - 2.0).abs() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::Error;

/// Above this many states the Kronecker-product Newton refinement (`n² × n²` LU) is
/// skipped: its cost grows as `n⁶`.
pub const MAX_REFINE_STATES: usize = 30;
/// Iteration cap of the sign-function and doubling iterations (both converge
/// quadratically; 100 is far beyond what any well-posed problem needs).
const MAX_ITERATIONS: usize = 100;
/// Relative step size at which the sign/doubling iterations stop.
const ITERATION_TOL: f64 = 1e-13;
/// Newton refinement steps at most.
const MAX_REFINE_STEPS: usize = 4;
/// Relative asymmetry tolerated in `Q` and `R`.
const SYMMETRY_TOL: f64 = 1e-9;

/// The result of an LQR design (python-control's `K, S, E`).
#[derive(Debug, Clone, PartialEq)]
pub struct LqrSolution {
    /// State-feedback gain `K` (m × n) of `u = −K x`.
    pub gain: DMatrix<f64>,
    /// Stabilising solution `S` (n × n, symmetric, positive semidefinite) of the Riccati equation.
    pub riccati: DMatrix<f64>,
    /// Eigenvalues of `A − B K` (continuous: in the open left half plane; discrete:
    /// inside the unit circle).
    pub closed_loop_poles: Vec<Complex64>,
}

/// Continuous-time linear-quadratic regulator.
///
/// Minimises `∫ (xᵀQx + uᵀRu) dt` for `ẋ = Ax + Bu` with `u = −Kx`.
///
/// # Arguments
/// * `a` — n × n state matrix, `b` — n × m input matrix.
/// * `q` — n × n symmetric positive semidefinite state weight.
/// * `r` — m × m symmetric positive definite input weight.
///
/// # Errors
/// [`Error::DimensionMismatch`] for inconsistent shapes, [`Error::InvalidWeight`] for a
/// non-symmetric `Q`/`R`, an `R` that is not positive definite or non-finite entries,
/// [`Error::NoStabilisingSolution`] when the Hamiltonian has eigenvalues on the
/// imaginary axis ((A, B) not stabilisable or (Q, A) with unobservable modes there).
///
/// See also [`dlqr`], [`care`].
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<LqrSolution, Error> {
    let s = care(a, b, q, r)?;
    let r_inv_bt = solve_spd(r, &b.transpose(), "R")?;
    let gain = &r_inv_bt * &s;
    let closed = a - b * &gain;
    let closed_loop_poles = eigenvalues(&closed)?;
    if closed_loop_poles.iter().any(|p| p.re >= 0.0) {
        return Err(Error::NoStabilisingSolution {
            reason: "the computed closed loop is not Hurwitz".into(),
        });
    }
    Ok(LqrSolution {
        gain,
        riccati: s,
        closed_loop_poles,
    })
}

/// Discrete-time linear-quadratic regulator.
///
/// Minimises `Σ (x_kᵀQx_k + u_kᵀRu_k)` for `x_{k+1} = Ax_k + Bu_k` with `u_k = −Kx_k`,
/// `K = (R + BᵀSB)⁻¹BᵀSA`.
///
/// # Errors
/// As [`lqr`]; [`Error::NoStabilisingSolution`] when the symplectic pencil has
/// eigenvalues on the unit circle or the doubling iteration does not converge.
///
/// See also [`lqr`], [`dare`].
pub fn dlqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<LqrSolution, Error> {
    let s = dare(a, b, q, r)?;
    let gain = dlqr_gain(a, b, r, &s)?;
    let closed = a - b * &gain;
    let closed_loop_poles = eigenvalues(&closed)?;
    if closed_loop_poles.iter().any(|p| p.norm() >= 1.0) {
        return Err(Error::NoStabilisingSolution {
            reason: "the computed closed loop has poles on or outside the unit circle".into(),
        });
    }
    Ok(LqrSolution {
        gain,
        riccati: s,
        closed_loop_poles,
    })
}

/// Stabilising solution of the continuous algebraic Riccati equation
/// `AᵀS + SA − SBR⁻¹BᵀS + Q = 0` (sign function, then Newton–Kleinman).
///
/// # Errors
/// As [`lqr`].
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, Error> {
    let n = check_problem(a, b, q, r)?;
    let g = b * solve_spd(r, &b.transpose(), "R")?;
    let g = symmetrise(&g);
    // Hamiltonian H = [[A, -G], [-Q, -A^T]].
    let mut h = DMatrix::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let w = matrix_sign(h)?;
    // ker(W + I) = span [I; S]:  [W12; W22 + I] S = -[W11 + I; W21].
    let eye = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&w.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(w.view((n, n), (n, n)) + &eye));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(w.view((0, 0), (n, n)) + &eye)));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-w.view((n, 0), (n, n))));
    let s = least_squares(&lhs, &rhs)?;
    let mut s = symmetrise(&s);
    // Newton-Kleinman: (A - G S)^T X + X (A - G S) = -(Q + S G S).
    if n <= MAX_REFINE_STATES {
        let mut res = care_residual_norm(a, &g, q, &s);
        for _ in 0..MAX_REFINE_STEPS {
            let acl = a - &g * &s;
            let rhs = -(q + &s * &g * &s);
            let Some(x) = lyapunov(&acl, &rhs) else { break };
            let x = symmetrise(&x);
            let new_res = care_residual_norm(a, &g, q, &x);
            // Also stops on NaN.
            if new_res.partial_cmp(&res) != Some(std::cmp::Ordering::Less) {
                break;
            }
            s = x;
            res = new_res;
        }
    }
    if s.iter().any(|v| !v.is_finite()) {
        return Err(Error::NoStabilisingSolution {
            reason: "the Riccati solution is not finite".into(),
        });
    }
    Ok(s)
}

/// Stabilising solution of the discrete algebraic Riccati equation
/// `S = AᵀSA − AᵀSB(R + BᵀSB)⁻¹BᵀSA + Q` (doubling, then Hewer's Newton steps).
///
/// # Errors
/// As [`dlqr`].
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, Error> {
    let n = check_problem(a, b, q, r)?;
    let eye = DMatrix::<f64>::identity(n, n);
    let mut ak = a.clone();
    let mut gk = symmetrise(&(b * solve_spd(r, &b.transpose(), "R")?));
    let mut hk = q.clone();
    let mut converged = false;
    for _ in 0..MAX_ITERATIONS {
        // W = I + G H; A_{k+1} = A W^-1 A, G_{k+1} = G + A W^-1 G A^T,
        // H_{k+1} = H + A^T H W^-1 A.
        let w = (&eye + &gk * &hk).lu();
        let (Some(w_inv_a), Some(w_inv_g)) = (w.solve(&ak), w.solve(&gk)) else {
            return Err(Error::NoStabilisingSolution {
                reason: "doubling iteration met a singular I + G H".into(),
            });
        };
        let a_next = &ak * &w_inv_a;
        let g_next = symmetrise(&(&gk + &ak * &w_inv_g * ak.transpose()));
        let h_next = symmetrise(&(&hk + ak.transpose() * &hk * &w_inv_a));
        let step = (&h_next - &hk).norm();
        let scale = h_next.norm().max(f64::MIN_POSITIVE);
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if hk.iter().any(|v| !v.is_finite()) {
            break;
        }
        if step <= ITERATION_TOL * scale {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(Error::NoStabilisingSolution {
            reason: "doubling iteration did not converge (unit-circle eigenvalues?)".into(),
        });
    }
    let mut s = hk;
    if n <= MAX_REFINE_STATES {
        let mut res = dare_residual_norm(a, b, q, r, &s);
        for _ in 0..MAX_REFINE_STEPS {
            let Ok(k) = dlqr_gain(a, b, r, &s) else { break };
            let acl = a - b * &k;
            let rhs = q + k.transpose() * r * &k;
            let Some(x) = stein(&acl, &rhs) else { break };
            let x = symmetrise(&x);
            let new_res = dare_residual_norm(a, b, q, r, &x);
            // Also stops on NaN.
            if new_res.partial_cmp(&res) != Some(std::cmp::Ordering::Less) {
                break;
            }
            s = x;
            res = new_res;
        }
    }
    Ok(s)
}

/// Relative residual `‖AᵀS + SA − SBR⁻¹BᵀS + Q‖_F / (‖Q‖_F + 2‖AᵀS‖_F + ‖SGS‖_F)` of a
/// CARE solution (0 for an exact solution).
///
/// # Errors
/// As [`lqr`] for bad shapes or weights.
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> Result<f64, Error> {
    check_problem(a, b, q, r)?;
    let g = b * solve_spd(r, &b.transpose(), "R")?;
    let res = care_residual_norm(a, &g, q, s);
    let scale = q.norm() + 2.0 * (a.transpose() * s).norm() + (s * &g * s).norm();
    Ok(res / scale.max(f64::MIN_POSITIVE))
}

/// Relative residual of a DARE solution, scaled like [`care_residual`].
///
/// # Errors
/// As [`dlqr`] for bad shapes or weights.
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> Result<f64, Error> {
    check_problem(a, b, q, r)?;
    let res = dare_residual_norm(a, b, q, r, s);
    let scale = q.norm() + s.norm() + (a.transpose() * s * a).norm();
    Ok(res / scale.max(f64::MIN_POSITIVE))
}

/// Eigenvalues of a real square matrix, sorted by increasing real part, then
/// imaginary part (the one Schur routine is [`crate::poly`]'s, with its
/// iteration cap, so a pathological input cannot hang).
///
/// # Errors
/// [`Error::DimensionMismatch`] for a non-square matrix; [`Error::EigenvalueFailure`]
/// for non-finite entries or no convergence.
pub fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex64>, Error> {
    if !m.is_square() {
        return Err(Error::DimensionMismatch {
            what: format!("eigenvalues of a {}x{} matrix", m.nrows(), m.ncols()),
        });
    }
    let mut ev = crate::poly::eigenvalues(m).map_err(|e| Error::EigenvalueFailure {
        reason: e.to_string(),
    })?;
    // poly sorts by decreasing real part, then imaginary part: reversed, increasing.
    ev.reverse();
    Ok(ev)
}

/// `K = (R + BᵀSB)⁻¹BᵀSA`.
fn dlqr_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> Result<DMatrix<f64>, Error> {
    let bts = b.transpose() * s;
    let m = symmetrise(&(r + &bts * b));
    solve_spd(&m, &(bts * a), "R + BᵀSB")
}

fn care_residual_norm(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> f64 {
    (a.transpose() * s + s * a - s * g * s + q).norm()
}

fn dare_residual_norm(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: &DMatrix<f64>,
) -> f64 {
    let Ok(k) = dlqr_gain(a, b, r, s) else {
        return f64::INFINITY;
    };
    let bts_a = b.transpose() * s * a;
    (a.transpose() * s * a - bts_a.transpose() * k + q - s).norm()
}

/// Checks shapes, finiteness and symmetry; returns the state dimension.
fn check_problem(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<usize, Error> {
    let n = a.nrows();
    let m = b.ncols();
    if !a.is_square() || n == 0 {
        return Err(Error::DimensionMismatch {
            what: format!(
                "A must be square and non-empty, got {}x{}",
                a.nrows(),
                a.ncols()
            ),
        });
    }
    if b.nrows() != n || m == 0 {
        return Err(Error::DimensionMismatch {
            what: format!(
                "B must be {n}xm with m >= 1, got {}x{}",
                b.nrows(),
                b.ncols()
            ),
        });
    }
    if q.shape() != (n, n) {
        return Err(Error::DimensionMismatch {
            what: format!("Q must be {n}x{n}, got {}x{}", q.nrows(), q.ncols()),
        });
    }
    if r.shape() != (m, m) {
        return Err(Error::DimensionMismatch {
            what: format!("R must be {m}x{m}, got {}x{}", r.nrows(), r.ncols()),
        });
    }
    for (name, mat) in [("A", a), ("B", b), ("Q", q), ("R", r)] {
        if mat.iter().any(|v| !v.is_finite()) {
            return Err(Error::InvalidWeight {
                what: format!("{name} has non-finite entries"),
            });
        }
    }
    for (name, mat) in [("Q", q), ("R", r)] {
        let asym = (mat - mat.transpose()).norm();
        if asym > SYMMETRY_TOL * mat.norm().max(1.0) {
            return Err(Error::InvalidWeight {
                what: format!("{name} is not symmetric"),
            });
        }
    }
    if r.clone().cholesky().is_none() {
        return Err(Error::InvalidWeight {
            what: "R is not positive definite".into(),
        });
    }
    Ok(n)
}

/// Solves `M X = Y` for symmetric positive definite `M` (Cholesky).
fn solve_spd(m: &DMatrix<f64>, y: &DMatrix<f64>, name: &str) -> Result<DMatrix<f64>, Error> {
    let chol = symmetrise(m)
        .cholesky()
        .ok_or_else(|| Error::InvalidWeight {
            what: format!("{name} is not positive definite"),
        })?;
    Ok(chol.solve(y))
}

fn symmetrise(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// Matrix sign function by the scaled Newton iteration `Z ← (cZ + (cZ)⁻¹)/2`,
/// `c = |det Z|^(−1/N)`.
fn matrix_sign(mut z: DMatrix<f64>) -> Result<DMatrix<f64>, Error> {
    let dim = z.nrows();
    for _ in 0..MAX_ITERATIONS {
        let lu = z.clone().lu();
        let det = lu.determinant();
        let Some(z_inv) = lu.try_inverse() else {
            return Err(Error::NoStabilisingSolution {
                reason: "the Hamiltonian has eigenvalues on the imaginary axis".into(),
            });
        };
        // Determinant scaling; computed in logs to avoid overflow.
        let c = if det.is_finite() && det != 0.0 {
            (-det.abs().ln() / dim as f64).exp()
        } else {
            1.0
        };
        let next = (&z * c + z_inv * (1.0 / c)) * 0.5;
        let step = (&next - &z).norm();
        let scale = next.norm();
        z = next;
        if z.iter().any(|v| !v.is_finite()) {
            break;
        }
        if step <= ITERATION_TOL.sqrt() * scale {
            // Quadratic convergence: one more unscaled step reaches full precision.
            if let Some(inv) = z.clone().try_inverse() {
                z = (&z + inv) * 0.5;
            }
            return Ok(z);
        }
    }
    Err(Error::NoStabilisingSolution {
        reason: "sign iteration did not converge (imaginary-axis eigenvalues?)".into(),
    })
}

/// Least-squares solution of a full-column-rank `L X = R` by QR.
fn least_squares(l: &DMatrix<f64>, r: &DMatrix<f64>) -> Result<DMatrix<f64>, Error> {
    let qr = l.clone().qr();
    let qt_r = qr.q().transpose() * r;
    qr.r()
        .solve_upper_triangular(&qt_r)
        .ok_or(Error::NoStabilisingSolution {
            reason: "the stable invariant subspace is not a graph [I; S]".into(),
        })
}

/// Solves the Lyapunov equation `AᵀX + XA = C` by the Kronecker form.
fn lyapunov(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let at = a.transpose();
    // vec(AᵀX) = (I ⊗ Aᵀ) vec X; vec(XA) = (Aᵀ ⊗ I) vec X (column-major vec).
    let k = eye.kronecker(&at) + at.kronecker(&eye);
    let v = DMatrix::from_column_slice(n * n, 1, c.as_slice());
    let x = k.lu().solve(&v)?;
    Some(DMatrix::from_column_slice(n, n, x.as_slice()))
}

/// Solves the Stein equation `X = AᵀXA + C` by the Kronecker form.
fn stein(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let at = a.transpose();
    // vec(AᵀXA) = (Aᵀ ⊗ Aᵀ) vec X.
    let k = DMatrix::<f64>::identity(n * n, n * n) - at.kronecker(&at);
    let v = DMatrix::from_column_slice(n * n, 1, c.as_slice());
    let x = k.lu().solve(&v)?;
    Some(DMatrix::from_column_slice(n, n, x.as_slice()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn scalar(v: f64) -> DMatrix<f64> {
        DMatrix::from_element(1, 1, v)
    }

    #[test]
    fn scalar_integrator_known_answer() -> Result<(), Error> {
        // python-control statefbk_test check_LQR: S = sqrt(QR), K = S/R.
        for (q, r) in [(1.0, 1.0), (4.0, 0.25), (35.0, 0.02), (1e-4, 3.0)] {
            let sol = lqr(&scalar(0.0), &scalar(1.0), &scalar(q), &scalar(r))?;
            let s = (q * r).sqrt();
            assert_relative_eq!(sol.riccati[(0, 0)], s, max_relative = 1e-12);
            assert_relative_eq!(sol.gain[(0, 0)], s / r, max_relative = 1e-12);
            assert_relative_eq!(sol.closed_loop_poles[0].re, -s / r, max_relative = 1e-12);
        }
        Ok(())
    }

    #[test]
    fn scalar_dare_known_answer() -> Result<(), Error> {
        // x+ = a x + b u: S = q + a² S r / (r + b² S) -> b² S² + (r - a² r - q b²) S - q r = 0.
        for (a, b, q, r) in [
            (1.0, 1.0, 1.0, 1.0),
            (2.0, 0.5, 3.0, 0.1),
            (0.5, 1.0, 1.0, 2.0),
        ] {
            let sol = dlqr(&scalar(a), &scalar(b), &scalar(q), &scalar(r))?;
            let bb = b * b;
            let p = r - a * a * r - q * bb;
            let s = (-p + (p * p + 4.0 * bb * q * r).sqrt()) / (2.0 * bb);
            assert_relative_eq!(sol.riccati[(0, 0)], s, max_relative = 1e-12);
            assert_relative_eq!(
                sol.gain[(0, 0)],
                a * b * s / (r + bb * s),
                max_relative = 1e-12
            );
        }
        Ok(())
    }

    #[test]
    fn double_integrator_closed_form() -> Result<(), Error> {
        // ẍ = u, Q = I, R = 1: K = [1, sqrt(3)].
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let sol = lqr(&a, &b, &DMatrix::identity(2, 2), &scalar(1.0))?;
        assert_relative_eq!(sol.gain[(0, 0)], 1.0, max_relative = 1e-12);
        assert_relative_eq!(sol.gain[(0, 1)], 3f64.sqrt(), max_relative = 1e-12);
        Ok(())
    }

    fn random_system(rng: &mut ChaCha8Rng, n: usize, m: usize) -> [DMatrix<f64>; 4] {
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-2.0..2.0));
        let b = DMatrix::from_fn(n, m, |_, _| rng.random_range(-1.0..1.0));
        let c = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let q = c.transpose() * c + DMatrix::identity(n, n) * 1e-3;
        let rr = DMatrix::from_fn(m, m, |_, _| rng.random_range(-1.0..1.0));
        let r = rr.transpose() * rr + DMatrix::identity(m, m) * 0.1;
        [a, b, q, r]
    }

    #[test]
    fn random_care_residual_and_stability() -> Result<(), Error> {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for trial in 0..50 {
            let n = 2 + trial % 6;
            let m = 1 + trial % 3;
            let [a, b, q, r] = random_system(&mut rng, n, m);
            let sol = lqr(&a, &b, &q, &r)?;
            let res = care_residual(&a, &b, &q, &r, &sol.riccati)?;
            assert!(res < 1e-9, "trial {trial}: residual {res}");
            assert!(sol.closed_loop_poles.iter().all(|p| p.re < 0.0));
            // S is positive semidefinite (Q > 0 makes it definite).
            assert!(sol.riccati.clone().cholesky().is_some(), "trial {trial}");
        }
        Ok(())
    }

    #[test]
    fn random_dare_matches_value_iteration() -> Result<(), Error> {
        let mut rng = ChaCha8Rng::seed_from_u64(60);
        for trial in 0..50 {
            let n = 2 + trial % 6;
            let m = 1 + trial % 3;
            let [a, b, q, r] = random_system(&mut rng, n, m);
            let a = a * 0.6; // keep spectral radius moderate so value iteration converges fast
            let sol = dlqr(&a, &b, &q, &r)?;
            let res = dare_residual(&a, &b, &q, &r, &sol.riccati)?;
            assert!(res < 1e-9, "trial {trial}: residual {res}");
            assert!(sol.closed_loop_poles.iter().all(|p| p.norm() < 1.0));
            // Independent reference: the Riccati difference equation from S = 0.
            let mut s = DMatrix::zeros(n, n);
            for _ in 0..5000 {
                let k = dlqr_gain(&a, &b, &r, &s)?;
                let next = a.transpose() * &s * &a - a.transpose() * &s * &b * &k + &q;
                let done = (&next - &s).norm() < 1e-13 * next.norm();
                s = symmetrise(&next);
                if done {
                    break;
                }
            }
            assert_relative_eq!(sol.riccati, s, max_relative = 1e-7, epsilon = 1e-9);
        }
        Ok(())
    }

    #[test]
    fn ill_conditioned_pendulum_like_system() -> Result<(), Error> {
        // Fast unstable pole, slow integrator and weights spanning 4 decades (the SIP's
        // Q = diag(35, 350, 0.1, 0.1), R = 0.02 on a cart-pendulum).
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.522, -11.633, -0.005, 0.0, 26.11,
                -26.81, -0.084,
            ],
        );
        let b = DMatrix::from_row_slice(4, 1, &[0.0, 0.0, 1.528, 3.521]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![35.0, 350.0, 0.1, 0.1]));
        let sol = lqr(&a, &b, &q, &scalar(0.02))?;
        assert!(care_residual(&a, &b, &q, &scalar(0.02), &sol.riccati)? < 1e-12);
        Ok(())
    }

    #[test]
    fn rejects_bad_input() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        assert!(matches!(
            lqr(&a, &b, &q, &scalar(-1.0)),
            Err(Error::InvalidWeight { .. })
        ));
        assert!(matches!(
            lqr(&a, &b, &DMatrix::identity(3, 3), &scalar(1.0)),
            Err(Error::DimensionMismatch { .. })
        ));
        assert!(matches!(
            lqr(
                &a,
                &b,
                &DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0]),
                &scalar(1.0)
            ),
            Err(Error::InvalidWeight { .. })
        ));
        // Uncontrollable, unstable mode: no stabilising solution.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        assert!(lqr(&a, &b, &q, &scalar(1.0)).is_err());
        assert!(dlqr(&(a * 2.0), &b, &q, &scalar(1.0)).is_err());
        // NaN never panics.
        let bad = DMatrix::from_element(2, 2, f64::NAN);
        assert!(lqr(&bad, &b, &q, &scalar(1.0)).is_err());
    }
}
