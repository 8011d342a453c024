//! Discrete-time identification from input/output data: q-Markov COVER
//! (q-Markov COVariance Equivalent Realization, Liu and Skelton; the study's
//! \[51\], \[52\]) and, as a cross-check, the Eigensystem Realization Algorithm (ERA).
//!
//! # q-Markov COVER as implemented
//! 1. Markov parameters `h_0..h_L` by least squares on the data,
//!    `y[k] = sum_{i<=L} h_i u[k-i]` (zero initial state; L = [`MARKOV_LAGS`]).
//! 2. The output covariances of the system under unit white noise,
//!    `R_i = sum_j h_{j+i} h_j` — the "covariance parameters" the realisation must match.
//! 3. With `R_q` the q x q Toeplitz matrix of `R_0..R_{q-1}` and `H_q` the lower
//!    triangular Toeplitz matrix of `h_0..h_{q-1}`, `R_q - H_q H_q^T = O_q X O_q^T`
//!    (O_q the observability matrix, X the state covariance). Its rank-n
//!    factorisation `O_q = U_n S_n^{1/2}` gives C (first row) and A (shift
//!    invariance, least squares); B solves `O_{q-1} B = [h_1 .. h_{q-1}]`; D = h_0.
//!
//! The realisation matches the first q Markov parameters and the first q
//! covariance parameters of the data (exactly when the data are noise free and
//! the model order is the true one).

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use crate::Error;
use crate::hold::{Amplitude, Hold};
use crate::lti::{StateSpace, Timebase};
use crate::prbs::{Prbs, simulate_sampled};

/// Length L of the least-squares FIR fit of the Markov parameters.
pub const MARKOV_LAGS: usize = 80;
/// Relative singular-value cut-off of the least-squares solves.
const SVD_EPS: f64 = 1e-13;

/// A PRBS identification experiment on a hold-driven plant (Fig. 2.5).
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// The hold that shapes the PRBS. By default, FTSHI.
    pub hold: Hold,
    /// Sampling period in seconds. By default, 0.5 s (the study's).
    pub period_s: f64,
    /// Duty cycle. By default, 0.3 (the study's).
    pub duty: f64,
    /// Hold height convention. By default, unit height.
    pub amplitude: Amplitude,
    /// PRBS order. By default, 11 (the study's).
    pub prbs_order: u32,
    /// Number of PRBS periods applied. By default, 2.
    pub prbs_periods: usize,
    /// Standard deviation of white noise added to the output. By default, 0.
    pub noise_std: f64,
    /// Noise seed. By default, 1.
    pub seed: u64,
}

impl Default for Experiment {
    fn default() -> Self {
        Self {
            hold: Hold::Ftshi,
            period_s: 0.5,
            duty: 0.3,
            amplitude: Amplitude::UnitHeight,
            prbs_order: 11,
            prbs_periods: 2,
            noise_std: 0.0,
            seed: 1,
        }
    }
}

/// Sampled input/output data.
#[derive(Debug, Clone, PartialEq)]
pub struct IoData {
    /// The PRBS samples `u[k]`.
    pub u: Vec<f64>,
    /// The sampled output `y[k] = y(t_k)`.
    pub y: Vec<f64>,
    /// Sampling period in seconds.
    pub period_s: f64,
}

/// Simulates the experiment exactly (the DT system of [`crate::discretize::shi_c2d`]
/// is exact at the sampling instants; see the fine-step cross-check in
/// [`crate::prbs`]). Uses output 0 of the plant.
///
/// # Errors
/// [`Error::UnstablePlant`] (identification needs a stable plant), bad PRBS
/// order, period or duty, [`Error::InvalidArgument`] for a negative noise level.
pub fn simulate_experiment(sys: &StateSpace, exp: &Experiment) -> Result<IoData, Error> {
    sys.require_stable("PRBS identification")?;
    if !(exp.noise_std >= 0.0 && exp.noise_std.is_finite()) {
        return Err(Error::InvalidArgument {
            what: format!("noise level {} must be >= 0", exp.noise_std),
        });
    }
    let g = Prbs::new(exp.prbs_order)?;
    let u = g.sequence(g.period() * exp.prbs_periods.max(1));
    let mut y = simulate_sampled(
        &sys.select_output(0)?,
        exp.hold,
        exp.period_s,
        exp.duty,
        exp.amplitude,
        &u,
    )?;
    if exp.noise_std > 0.0 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(exp.seed);
        let normal = Normal::new(0.0, exp.noise_std).map_err(|e| Error::InvalidArgument {
            what: e.to_string(),
        })?;
        for v in &mut y {
            *v += normal.sample(&mut rng);
        }
    }
    Ok(IoData {
        u,
        y,
        period_s: exp.period_s,
    })
}

/// The default number q of matched Markov/covariance parameters for a model order.
pub fn default_q(order: usize) -> usize {
    (3 * order).max(12)
}

fn check_data(u: &[f64], y: &[f64], need: usize) -> Result<(), Error> {
    if u.len() != y.len() {
        return Err(Error::DimensionMismatch {
            what: format!("{} input samples but {} output samples", u.len(), y.len()),
        });
    }
    if u.len() < need {
        return Err(Error::InvalidArgument {
            what: format!("{} samples are too few (need >= {need})", u.len()),
        });
    }
    if u.iter().chain(y).any(|v| !v.is_finite()) {
        return Err(Error::InvalidArgument {
            what: "the data contain a non-finite sample".into(),
        });
    }
    Ok(())
}

/// Whether an identified model may have a direct feedthrough `D`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Feedthrough {
    /// Estimate `D = h_0` from the data. The default.
    #[default]
    Estimate,
    /// Force `D = 0` (strictly proper model, as for every hold-driven strictly
    /// proper plant); noise then cannot create a spurious zero at infinity's side.
    Zero,
}

/// Least-squares Markov parameters `h_0..=h_lags` from data with a zero initial state.
///
/// # Errors
/// [`Error::InvalidArgument`] for too little or non-finite data,
/// [`Error::DimensionMismatch`] for unequal lengths, [`Error::Numerical`] if the
/// input is not persistently exciting.
pub fn markov_parameters(u: &[f64], y: &[f64], lags: usize) -> Result<Vec<f64>, Error> {
    markov_parameters_with(u, y, lags, Feedthrough::Estimate)
}

/// [`markov_parameters`] with `h_0` either estimated or fixed at 0.
///
/// # Errors
/// As [`markov_parameters`].
pub fn markov_parameters_with(
    u: &[f64],
    y: &[f64],
    lags: usize,
    feedthrough: Feedthrough,
) -> Result<Vec<f64>, Error> {
    check_data(u, y, 2 * (lags + 1))?;
    let n = u.len();
    let first = usize::from(feedthrough == Feedthrough::Zero);
    let phi = DMatrix::from_fn(n, lags + 1 - first, |k, c| {
        let i = c + first;
        if k >= i { u[k - i] } else { 0.0 }
    });
    let yv = DVector::from_column_slice(y);
    // Normal equations are fine here: a PRBS regressor is nearly orthogonal.
    let gram = phi.transpose() * &phi;
    let rhs = phi.transpose() * yv;
    let h = gram
        .cholesky()
        .map(|c| c.solve(&rhs))
        .ok_or_else(|| Error::Numerical {
            what: "the input is not persistently exciting for the Markov-parameter fit".into(),
        })?;
    let mut out = vec![0.0; first];
    out.extend(h.iter().copied());
    Ok(out)
}

fn pinv_solve(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<DMatrix<f64>, Error> {
    let svd = a.clone().svd(true, true);
    let tol = SVD_EPS * svd.singular_values.max();
    svd.solve(b, tol).map_err(|e| Error::Numerical {
        what: format!("least squares: {e}"),
    })
}

/// q-Markov COVER identification: a DT model of `order` states that matches the
/// first `q` Markov and covariance parameters of the data (module docs).
///
/// # Errors
/// [`Error::InvalidArgument`] unless `1 <= order < q` and the data are long
/// enough; [`Error::Numerical`] if the covariance matrix has rank below `order`.
pub fn qmarkov_cover(
    u: &[f64],
    y: &[f64],
    order: usize,
    q: usize,
    period_s: f64,
) -> Result<StateSpace, Error> {
    qmarkov_cover_with(u, y, order, q, period_s, Feedthrough::Estimate)
}

/// [`qmarkov_cover`] with the choice of [`Feedthrough`].
///
/// # Errors
/// As [`qmarkov_cover`].
pub fn qmarkov_cover_with(
    u: &[f64],
    y: &[f64],
    order: usize,
    q: usize,
    period_s: f64,
    feedthrough: Feedthrough,
) -> Result<StateSpace, Error> {
    if order == 0 || q <= order || q > MARKOV_LAGS {
        return Err(Error::InvalidArgument {
            what: format!(
                "q-Markov COVER needs 1 <= order < q <= {MARKOV_LAGS}, got order {order}, q {q}"
            ),
        });
    }
    let h = markov_parameters_with(u, y, MARKOV_LAGS, feedthrough)?;
    let cov = |i: usize| -> f64 { (0..h.len() - i).map(|j| h[j + i] * h[j]).sum() };
    let r: Vec<f64> = (0..q).map(cov).collect();
    let rq = DMatrix::from_fn(q, q, |a, b| r[a.abs_diff(b)]);
    let hq = DMatrix::from_fn(q, q, |a, b| if a >= b { h[a - b] } else { 0.0 });
    let qm = rq - &hq * hq.transpose();
    let qm = (&qm + qm.transpose()) * 0.5;
    let eig = nalgebra::linalg::SymmetricEigen::new(qm);
    let mut idx: Vec<usize> = (0..q).collect();
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let top = eig.eigenvalues[idx[0]];
    if top.is_nan() || top <= 0.0 || eig.eigenvalues[idx[order - 1]] <= SVD_EPS * top {
        return Err(Error::Numerical {
            what: format!("the data support fewer than {order} states (covariance rank too low)"),
        });
    }
    let obs = DMatrix::from_fn(q, order, |i, j| {
        eig.eigenvectors[(i, idx[j])] * eig.eigenvalues[idx[j]].sqrt()
    });
    realise_from_observability(&obs, &h, period_s)
}

/// A, B, C, D from an observability matrix (q x n) and the Markov parameters.
fn realise_from_observability(
    obs: &DMatrix<f64>,
    h: &[f64],
    period_s: f64,
) -> Result<StateSpace, Error> {
    let (q, n) = obs.shape();
    let c = obs.rows(0, 1).into_owned();
    let a = pinv_solve(
        &obs.rows(0, q - 1).into_owned(),
        &obs.rows(1, q - 1).into_owned(),
    )?;
    let markov = DMatrix::from_fn(q - 1, 1, |i, _| h[i + 1]);
    let b = pinv_solve(&obs.rows(0, q - 1).into_owned(), &markov)?;
    let d = DMatrix::from_element(1, 1, h[0]);
    debug_assert_eq!(a.shape(), (n, n));
    StateSpace::with_timebase(a, b, c, d, Timebase::Discrete { period_s })
}

/// The Eigensystem Realization Algorithm (Juang and Pappa) on the Hankel matrix
/// of the least-squares Markov parameters, as a cross-check of [`qmarkov_cover`].
///
/// # Errors
/// As [`qmarkov_cover`].
pub fn era(u: &[f64], y: &[f64], order: usize, period_s: f64) -> Result<StateSpace, Error> {
    era_with(u, y, order, period_s, Feedthrough::Estimate)
}

/// [`era`] with the choice of [`Feedthrough`].
///
/// # Errors
/// As [`qmarkov_cover`].
pub fn era_with(
    u: &[f64],
    y: &[f64],
    order: usize,
    period_s: f64,
    feedthrough: Feedthrough,
) -> Result<StateSpace, Error> {
    let rows = default_q(order).min(MARKOV_LAGS / 2 - 1);
    if order == 0 || order >= rows {
        return Err(Error::InvalidArgument {
            what: format!("ERA order {order} must be in 1..{rows}"),
        });
    }
    let h = markov_parameters_with(u, y, MARKOV_LAGS, feedthrough)?;
    let h0 = DMatrix::from_fn(rows, rows, |i, j| h[i + j + 1]);
    let h1 = DMatrix::from_fn(rows, rows, |i, j| h[i + j + 2]);
    let svd = h0.svd(true, true);
    let (Some(uu), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(Error::Numerical {
            what: "ERA: SVD failed".into(),
        });
    };
    let s = &svd.singular_values;
    if s[order - 1] <= SVD_EPS * s[0] {
        return Err(Error::Numerical {
            what: format!("ERA: the Hankel matrix has rank below {order}"),
        });
    }
    let un = uu.columns(0, order);
    let vn = vt.rows(0, order);
    let s_half = DMatrix::from_diagonal(&s.rows(0, order).map(f64::sqrt));
    let s_mhalf = DMatrix::from_diagonal(&s.rows(0, order).map(|v| 1.0 / v.sqrt()));
    let a = &s_mhalf * un.transpose() * h1 * vn.transpose() * &s_mhalf;
    let b = (&s_half * vn).columns(0, 1).into_owned();
    let c = (un * &s_half).rows(0, 1).into_owned();
    let d = DMatrix::from_element(1, 1, h[0]);
    StateSpace::with_timebase(a, b, c, d, Timebase::Discrete { period_s })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discretize::shi_c2d;
    use crate::parse::parse_tf;
    use crate::zeros::transmission_zeros;

    fn sorted_abs(v: &[num_complex::Complex64]) -> Vec<f64> {
        let mut a: Vec<f64> = v.iter().map(|z| z.norm()).collect();
        a.sort_by(|x, y| y.total_cmp(x));
        a
    }

    #[test]
    fn recovers_the_exact_dt_system_from_noise_free_data() -> Result<(), Error> {
        let sys = parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?.to_ss()?;
        for hold in Hold::ALL {
            let exp = Experiment {
                hold,
                ..Experiment::default()
            };
            let data = simulate_experiment(&sys, &exp)?;
            let truth = shi_c2d(&sys, hold, exp.period_s, exp.duty, exp.amplitude)?;
            for model in [
                qmarkov_cover(&data.u, &data.y, 4, default_q(4), 0.5)?,
                era(&data.u, &data.y, 4, 0.5)?,
            ] {
                let (p, pt) = (sorted_abs(&model.poles()), sorted_abs(&truth.poles()));
                let (z, zt) = (
                    sorted_abs(&transmission_zeros(&model)?),
                    sorted_abs(&transmission_zeros(&truth)?),
                );
                for (a, b) in p.iter().zip(&pt).chain(z.iter().zip(&zt)) {
                    assert!(
                        (a - b).abs() < 1e-6,
                        "{hold}: {p:?} vs {pt:?}, {z:?} vs {zt:?}"
                    );
                }
            }
        }
        Ok(())
    }

    #[test]
    fn noisy_data_still_give_close_poles() -> Result<(), Error> {
        let sys = parse_tf("6(1-s)/((s+2)(s+3))")?.to_ss()?;
        let exp = Experiment {
            noise_std: 0.01,
            hold: Hold::Spshi,
            ..Experiment::default()
        };
        let data = simulate_experiment(&sys, &exp)?;
        let model = qmarkov_cover(&data.u, &data.y, 2, 12, 0.5)?;
        let truth = shi_c2d(&sys, Hold::Spshi, 0.5, 0.3, Amplitude::UnitHeight)?;
        for (a, b) in sorted_abs(&model.poles())
            .iter()
            .zip(sorted_abs(&truth.poles()))
        {
            assert!((a - b).abs() < 0.02, "{a} vs {b}");
        }
        Ok(())
    }

    #[test]
    fn bad_arguments_are_errors() -> Result<(), Error> {
        let unstable = parse_tf("1/(s-1)")?.to_ss()?;
        assert!(matches!(
            simulate_experiment(&unstable, &Experiment::default()),
            Err(Error::UnstablePlant { .. })
        ));
        assert!(qmarkov_cover(&[1.0; 10], &[1.0; 9], 2, 8, 0.5).is_err());
        assert!(qmarkov_cover(&[1.0; 1000], &[1.0; 1000], 4, 4, 0.5).is_err());
        Ok(())
    }
}
