//! Linear time-invariant systems: state space (SISO and MIMO), transfer functions,
//! conversions and poles.
//!
//! Polynomials are coefficient vectors in **descending** powers ([`crate::poly`]).

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::Error;
use crate::poly::{
    eigenvalues, poly_eval_c, poly_from_roots, poly_roots, strip_leading_zeros, trim_poly,
};

/// Gain drop that defines the bandwidth, in dB.
const BANDWIDTH_DROP_DB: f64 = -3.0;
/// Most halvings of the bandwidth bisection (each bracket is one 0.2 % scan step).
const BANDWIDTH_BISECT_STEPS: usize = 64;

/// Whether a system is continuous or sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timebase {
    /// Continuous time (`s` domain).
    Continuous,
    /// Discrete time (`z` domain) with the given sampling period.
    Discrete {
        /// Sampling period in seconds.
        period_s: f64,
    },
}

/// A state-space system `x' = A x + B u, y = C x + D u` (or `x[k+1] = ...` when discrete).
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    /// State matrix, n x n.
    pub a: DMatrix<f64>,
    /// Input matrix, n x m.
    pub b: DMatrix<f64>,
    /// Output matrix, p x n.
    pub c: DMatrix<f64>,
    /// Feedthrough matrix, p x m.
    pub d: DMatrix<f64>,
    /// Continuous or discrete.
    pub timebase: Timebase,
}

impl StateSpace {
    /// A continuous-time system; checks that the four matrices fit together.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if A is not square or B, C, D do not match it,
    /// [`Error::InvalidArgument`] if an entry is not finite.
    ///
    /// # Example
    /// ```
    /// use nalgebra::DMatrix;
    /// use orchard_controls::lti::StateSpace;
    /// let sys = StateSpace::new(
    ///     DMatrix::from_row_slice(1, 1, &[-1.0]),
    ///     DMatrix::from_row_slice(1, 1, &[1.0]),
    ///     DMatrix::from_row_slice(1, 1, &[1.0]),
    ///     DMatrix::zeros(1, 1),
    /// )?;
    /// assert_eq!(sys.poles()[0].re, -1.0);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: DMatrix<f64>,
    ) -> Result<Self, Error> {
        Self::with_timebase(a, b, c, d, Timebase::Continuous)
    }

    /// A system with an explicit timebase; same checks as [`StateSpace::new`].
    ///
    /// # Errors
    /// As [`StateSpace::new`], plus [`Error::InvalidPeriod`] for a bad discrete period.
    pub fn with_timebase(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DMatrix<f64>,
        d: DMatrix<f64>,
        timebase: Timebase,
    ) -> Result<Self, Error> {
        let n = a.nrows();
        let mismatch = |what: String| Err(Error::DimensionMismatch { what });
        if a.ncols() != n {
            return mismatch(format!("A must be square, got {}x{}", n, a.ncols()));
        }
        if b.nrows() != n {
            return mismatch(format!(
                "B must have {n} rows (A is {n}x{n}), got {}",
                b.nrows()
            ));
        }
        if c.ncols() != n {
            return mismatch(format!(
                "C must have {n} columns (A is {n}x{n}), got {}",
                c.ncols()
            ));
        }
        if d.nrows() != c.nrows() || d.ncols() != b.ncols() {
            return mismatch(format!(
                "D must be {}x{} (outputs x inputs), got {}x{}",
                c.nrows(),
                b.ncols(),
                d.nrows(),
                d.ncols()
            ));
        }
        if b.ncols() == 0 || c.nrows() == 0 {
            return mismatch("a system needs at least one input and one output".into());
        }
        if [&a, &b, &c, &d]
            .iter()
            .any(|m| m.iter().any(|v| !v.is_finite()))
        {
            return Err(Error::InvalidArgument {
                what: "state-space matrices contain a non-finite entry".into(),
            });
        }
        if let Timebase::Discrete { period_s } = timebase
            && !(period_s.is_finite() && period_s > 0.0)
        {
            return Err(Error::InvalidPeriod { period_s });
        }
        Ok(Self {
            a,
            b,
            c,
            d,
            timebase,
        })
    }

    /// Reads `{"A": [[..]], "B": [[..]], "C": [[..]], "D": [[..]]}` (FORMATS.md
    /// section 5; `D` may be left out and is then zero). Rows are arrays of numbers.
    ///
    /// # Errors
    /// [`Error::StateSpaceJson`] for malformed JSON, an unknown key, an empty or
    /// ragged matrix, or a number out of the f64 range; then as [`StateSpace::new`]
    /// (dimension mismatch, non-finite entries).
    ///
    /// # Example
    /// ```
    /// use orchard_controls::lti::StateSpace;
    /// let sys = StateSpace::from_json(r#"{"A": [[-1]], "B": [[1]], "C": [[2]]}"#)?;
    /// assert_eq!(sys.d[(0, 0)], 0.0);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn from_json(text: &str) -> Result<Self, Error> {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct SsFile {
            #[serde(rename = "A")]
            a: Vec<Vec<f64>>,
            #[serde(rename = "B")]
            b: Vec<Vec<f64>>,
            #[serde(rename = "C")]
            c: Vec<Vec<f64>>,
            #[serde(rename = "D", default)]
            d: Option<Vec<Vec<f64>>>,
        }
        fn to_matrix(name: &str, rows: &[Vec<f64>]) -> Result<DMatrix<f64>, Error> {
            let ncols = rows.first().map_or(0, Vec::len);
            if ncols == 0 {
                return Err(Error::StateSpaceJson {
                    message: format!("matrix {name} is empty"),
                });
            }
            if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != ncols) {
                return Err(Error::DimensionMismatch {
                    what: format!(
                        "row {i} of {name} has {} entries, row 0 has {ncols}",
                        r.len()
                    ),
                });
            }
            Ok(DMatrix::from_fn(rows.len(), ncols, |i, j| rows[i][j]))
        }
        let f: SsFile = serde_json::from_str(text).map_err(|e| Error::StateSpaceJson {
            message: e.to_string(),
        })?;
        let a = to_matrix("A", &f.a)?;
        let b = to_matrix("B", &f.b)?;
        let c = to_matrix("C", &f.c)?;
        let d = match &f.d {
            Some(d) => to_matrix("D", d)?,
            None => DMatrix::zeros(c.nrows(), b.ncols()),
        };
        Self::new(a, b, c, d)
    }

    /// Number of states n.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inputs m.
    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }

    /// Number of outputs p.
    pub fn outputs(&self) -> usize {
        self.c.nrows()
    }

    /// Poles: the eigenvalues of A (continuous: `s` plane; discrete: `z` plane).
    ///
    /// Sorted by decreasing real part, then imaginary part. Returns an empty vector
    /// for a static gain. If the Schur iteration does not converge (practically
    /// never for finite matrices) the result is NaN-filled; use
    /// [`StateSpace::try_poles`] to get an error instead.
    ///
    /// See also [`crate::zeros::transmission_zeros`].
    pub fn poles(&self) -> Vec<Complex64> {
        self.try_poles()
            .unwrap_or_else(|_| vec![Complex64::new(f64::NAN, f64::NAN); self.order()])
    }

    /// Poles, with an error when the eigenvalue iteration fails.
    ///
    /// # Errors
    /// [`Error::Numerical`] if the Schur iteration does not converge.
    pub fn try_poles(&self) -> Result<Vec<Complex64>, Error> {
        eigenvalues(&self.a)
    }

    /// True if every pole is strictly inside the stability region
    /// (left half plane, or unit disc when discrete).
    pub fn is_stable(&self) -> bool {
        self.poles().iter().all(|p| match self.timebase {
            Timebase::Continuous => p.re < 0.0,
            Timebase::Discrete { .. } => p.norm() < 1.0,
        })
    }

    /// Errors with [`Error::UnstablePlant`] unless the system is asymptotically stable;
    /// `what` names the operation that needs stability.
    ///
    /// # Errors
    /// See above.
    pub fn require_stable(&self, what: &str) -> Result<(), Error> {
        for p in self.try_poles()? {
            let bad = match self.timebase {
                Timebase::Continuous => p.re >= 0.0,
                Timebase::Discrete { .. } => p.norm() >= 1.0,
            };
            if bad || !p.re.is_finite() {
                return Err(Error::UnstablePlant {
                    what: what.to_string(),
                    pole: format_complex(p),
                });
            }
        }
        Ok(())
    }

    /// The single-output system made of output row `k` (0-based).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `k` is not an output.
    pub fn select_output(&self, k: usize) -> Result<Self, Error> {
        if k >= self.outputs() {
            return Err(Error::DimensionMismatch {
                what: format!(
                    "output {k} requested, system has {} outputs",
                    self.outputs()
                ),
            });
        }
        Ok(Self {
            a: self.a.clone(),
            b: self.b.clone(),
            c: self.c.rows(k, 1).into_owned(),
            d: self.d.rows(k, 1).into_owned(),
            timebase: self.timebase,
        })
    }

    /// The transfer function from input `input` to output `output`.
    ///
    /// The denominator is the characteristic polynomial of A (no pole-zero
    /// cancellation is done), the numerator is `det [[sI - A, -b], [c, d]]`,
    /// obtained by evaluating that determinant on a circle and interpolating
    /// (see [`crate::zeros`] for why).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for a bad channel, [`Error::Numerical`] if an
    /// eigenvalue iteration fails.
    pub fn to_tf(&self, output: usize, input: usize) -> Result<TransferFunction, Error> {
        if output >= self.outputs() || input >= self.inputs() {
            return Err(Error::DimensionMismatch {
                what: format!(
                    "channel ({output}, {input}) requested from a {}-output {}-input system",
                    self.outputs(),
                    self.inputs()
                ),
            });
        }
        let den = poly_from_roots(&self.try_poles()?);
        let siso = Self {
            a: self.a.clone(),
            b: self.b.columns(input, 1).into_owned(),
            c: self.c.rows(output, 1).into_owned(),
            d: self.d.view((output, input), (1, 1)).into_owned(),
            timebase: self.timebase,
        };
        let num = rosenbrock_determinant_poly(&siso)?;
        let mut num = trim_poly(&num);
        if num.is_empty() {
            num = vec![0.0];
        }
        Ok(TransferFunction {
            num,
            den,
            timebase: self.timebase,
        })
    }
}

/// A SISO transfer function `num(s) / den(s)` (or in `z` when discrete).
///
/// Coefficients are in descending powers.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    /// Numerator coefficients, descending powers.
    pub num: Vec<f64>,
    /// Denominator coefficients, descending powers.
    pub den: Vec<f64>,
    /// Continuous or discrete.
    pub timebase: Timebase,
}

impl TransferFunction {
    /// A continuous-time transfer function. Leading zero coefficients are dropped.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for an empty or zero denominator or non-finite
    /// coefficients.
    pub fn new(num: Vec<f64>, den: Vec<f64>) -> Result<Self, Error> {
        let num = strip_leading_zeros(&num);
        let den = strip_leading_zeros(&den);
        if den.is_empty() {
            return Err(Error::InvalidArgument {
                what: "the denominator is zero".into(),
            });
        }
        if num.iter().chain(&den).any(|v| !v.is_finite()) {
            return Err(Error::InvalidArgument {
                what: "transfer function has a non-finite coefficient".into(),
            });
        }
        let num = if num.is_empty() { vec![0.0] } else { num };
        Ok(Self {
            num,
            den,
            timebase: Timebase::Continuous,
        })
    }

    /// Degree of the numerator.
    pub fn num_degree(&self) -> usize {
        self.num.len().saturating_sub(1)
    }

    /// Degree of the denominator.
    pub fn den_degree(&self) -> usize {
        self.den.len().saturating_sub(1)
    }

    /// Poles: the roots of the denominator.
    ///
    /// # Errors
    /// [`Error::Numerical`] if the root finder fails.
    pub fn poles(&self) -> Result<Vec<Complex64>, Error> {
        poly_roots(&self.den)
    }

    /// Zeros: the roots of the numerator.
    ///
    /// # Errors
    /// [`Error::Numerical`] if the root finder fails.
    pub fn zeros(&self) -> Result<Vec<Complex64>, Error> {
        poly_roots(&self.num)
    }

    /// Evaluates the transfer function at a complex point.
    pub fn eval(&self, s: Complex64) -> Complex64 {
        poly_eval_c(&self.num, s) / poly_eval_c(&self.den, s)
    }

    /// The -3 dB bandwidth in rad/s: the first frequency at which `|G(j w)|` falls
    /// below `|G(0)| 10^(-3/20)` (MATLAB's `bandwidth` and python-control's
    /// definition: exactly 3 dB, not the half-power 1/sqrt(2)).
    ///
    /// None for a discrete system, a zero or infinite DC gain, or when the gain
    /// never drops that low below `1e6` times the largest pole/zero magnitude.
    pub fn bandwidth_rad_s(&self) -> Option<f64> {
        if self.timebase != Timebase::Continuous {
            return None;
        }
        let dc = self.eval(Complex64::new(0.0, 0.0)).norm();
        if !(dc.is_finite() && dc > 0.0) {
            return None;
        }
        let level = dc * 10f64.powf(BANDWIDTH_DROP_DB / 20.0);
        let scale = self
            .poles()
            .ok()?
            .iter()
            .chain(self.zeros().ok()?.iter())
            .fold(1.0_f64, |m, z| m.max(z.norm()));
        let below = |w: f64| self.eval(Complex64::new(0.0, w)).norm() < level;
        // Log scan (a notch can dip below the level between grid points only if it
        // is narrower than 0.1 % in frequency), then bisection.
        let (lo, hi) = (1e-6 * scale, 1e6 * scale);
        let steps = 12_000;
        let ratio = (hi / lo).powf(1.0 / steps as f64);
        let mut prev = lo;
        for k in 1..=steps {
            let w = lo * ratio.powi(k);
            if below(w) {
                // Capped: 64 halvings shrink the bracket below 1e-12 of it.
                let (mut a, mut b) = (prev, w);
                for _ in 0..BANDWIDTH_BISECT_STEPS {
                    if b - a <= 1e-12 * b {
                        break;
                    }
                    let m = 0.5 * (a + b);
                    if below(m) { b = m } else { a = m }
                }
                return Some(b);
            }
            prev = w;
        }
        None
    }

    /// Controllable canonical state-space realisation (python-control's `tf2ss` form).
    ///
    /// # Errors
    /// [`Error::ImproperTransferFunction`] if the numerator degree exceeds the
    /// denominator degree.
    pub fn to_ss(&self) -> Result<StateSpace, Error> {
        if self.num_degree() > self.den_degree() && self.num.iter().any(|&v| v != 0.0) {
            return Err(Error::ImproperTransferFunction {
                num_degree: self.num_degree(),
                den_degree: self.den_degree(),
            });
        }
        let n = self.den_degree();
        let lead = self.den[0];
        let den: Vec<f64> = self.den.iter().map(|v| v / lead).collect();
        let mut num = vec![0.0; n + 1 - self.num.len().min(n + 1)];
        num.extend(self.num.iter().map(|v| v / lead));
        let d0 = num[0];
        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, 1);
        let mut c = DMatrix::zeros(1, n);
        for j in 0..n {
            a[(0, j)] = -den[j + 1];
            c[(0, j)] = num[j + 1] - d0 * den[j + 1];
        }
        for i in 1..n {
            a[(i, i - 1)] = 1.0;
        }
        if n > 0 {
            b[(0, 0)] = 1.0;
        }
        let d = DMatrix::from_element(1, 1, d0);
        StateSpace::with_timebase(a, b, c, d, self.timebase)
    }
}

/// Coefficients (descending powers, degree <= n) of `det [[sI - A, -B], [C, D]]`
/// for a square system (the method is in [`crate::zeros`]). For SISO systems this is the transfer-function numerator
/// over the monic characteristic polynomial of A.
pub(crate) fn rosenbrock_determinant_poly(sys: &StateSpace) -> Result<Vec<f64>, Error> {
    let n = sys.order();
    let m = sys.inputs();
    if sys.outputs() != m {
        return Err(Error::NonSquareSystem {
            what: "transmission_zeros".into(),
            inputs: m,
            outputs: sys.outputs(),
        });
    }
    let rho = sys
        .try_poles()?
        .iter()
        .fold(1.0_f64, |r, p| r.max(p.norm()));
    let npts = n + 1;
    let mut values = Vec::with_capacity(npts);
    for j in 0..npts {
        let w = Complex64::from_polar(1.0, std::f64::consts::TAU * j as f64 / npts as f64);
        let s = w * rho;
        let mut p = DMatrix::<Complex64>::zeros(n + m, n + m);
        for r in 0..n {
            for c in 0..n {
                p[(r, c)] = Complex64::new(-sys.a[(r, c)], 0.0);
            }
            p[(r, r)] += s;
            for c in 0..m {
                p[(r, n + c)] = Complex64::new(-sys.b[(r, c)], 0.0);
            }
        }
        for r in 0..m {
            for c in 0..n {
                p[(n + r, c)] = Complex64::new(sys.c[(r, c)], 0.0);
            }
            for c in 0..m {
                p[(n + r, n + c)] = Complex64::new(sys.d[(r, c)], 0.0);
            }
        }
        values.push(p.lu().determinant());
    }
    // Inverse DFT: ascending coefficient k = (1/N) sum_j v_j w^{-jk} / rho^k.
    let mut ascending = vec![0.0; npts];
    for (k, coef) in ascending.iter_mut().enumerate() {
        let mut acc = Complex64::new(0.0, 0.0);
        for (j, v) in values.iter().enumerate() {
            let w =
                Complex64::from_polar(1.0, -std::f64::consts::TAU * (j * k) as f64 / npts as f64);
            acc += v * w;
        }
        *coef = acc.re / (npts as f64 * rho.powi(k as i32));
    }
    // Scale-aware trimming happens on the circle: coefficient k contributes c_k rho^k.
    let contrib: Vec<f64> = ascending
        .iter()
        .enumerate()
        .map(|(k, c)| c * rho.powi(k as i32))
        .rev()
        .collect();
    let kept = trim_poly(&contrib).len();
    let mut descending: Vec<f64> = ascending.iter().rev().copied().collect();
    descending.drain(..descending.len() - kept);
    Ok(descending)
}

/// Formats a complex number as `a+bi`.
pub fn format_complex(z: Complex64) -> String {
    if z.im == 0.0 {
        format!("{}", z.re)
    } else {
        format!("{}{:+}i", z.re, z.im)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn tf_to_ss_round_trip() -> Result<(), Error> {
        // (s - 5) / ((s + 2)(s + 1)) = (s - 5) / (s^2 + 3 s + 2)
        let tf = TransferFunction::new(vec![1.0, -5.0], vec![1.0, 3.0, 2.0])?;
        let ss = tf.to_ss()?;
        let poles = ss.poles();
        assert_relative_eq!(poles[0].re, -1.0, epsilon = 1e-12);
        assert_relative_eq!(poles[1].re, -2.0, epsilon = 1e-12);
        let back = ss.to_tf(0, 0)?;
        assert_eq!(back.num.len(), 2);
        assert_relative_eq!(back.num[1] / back.num[0], -5.0, epsilon = 1e-10);
        assert_relative_eq!(back.den[2], 2.0, epsilon = 1e-12);
        // Frequency response agrees at an arbitrary point.
        let s = Complex64::new(0.3, 1.7);
        assert_relative_eq!((tf.eval(s) - back.eval(s)).norm(), 0.0, epsilon = 1e-12);
        Ok(())
    }

    #[test]
    fn biproper_tf_has_feedthrough() -> Result<(), Error> {
        let tf = TransferFunction::new(vec![2.0, 1.0], vec![1.0, 3.0])?;
        let ss = tf.to_ss()?;
        assert_relative_eq!(ss.d[(0, 0)], 2.0);
        assert_relative_eq!(ss.c[(0, 0)], 1.0 - 6.0);
        Ok(())
    }

    #[test]
    fn bandwidth_of_example_2_is_1_227_hz() -> Result<(), Error> {
        // Section 2.2.2: "the bandwidth of system (2.17) is 1.227 Hz".
        let g = TransferFunction::new(vec![-6.0, 6.0], vec![1.0, 5.0, 6.0])?;
        let bw_hz = g.bandwidth_rad_s().unwrap_or(f64::NAN) / std::f64::consts::TAU;
        assert_relative_eq!(bw_hz, 1.227, epsilon = 5e-4);
        // First-order lag a/(s+a): a sqrt(10^0.3 - 1) (= a to 0.2 %).
        let lag = TransferFunction::new(vec![3.0], vec![1.0, 3.0])?;
        let expected = 3.0 * (10f64.powf(0.3) - 1.0).sqrt();
        assert_relative_eq!(
            lag.bandwidth_rad_s().unwrap_or(f64::NAN),
            expected,
            epsilon = 1e-9
        );
        Ok(())
    }

    #[test]
    fn improper_tf_is_an_error() -> Result<(), Error> {
        let tf = TransferFunction::new(vec![1.0, 0.0, 0.0], vec![1.0, 1.0])?;
        assert!(matches!(
            tf.to_ss(),
            Err(Error::ImproperTransferFunction { .. })
        ));
        Ok(())
    }

    #[test]
    fn dimension_mismatch_is_an_error() {
        let r = StateSpace::new(
            DMatrix::zeros(2, 2),
            DMatrix::zeros(3, 1),
            DMatrix::zeros(1, 2),
            DMatrix::zeros(1, 1),
        );
        assert!(matches!(r, Err(Error::DimensionMismatch { .. })));
    }

    #[test]
    fn state_space_json_reads_the_formats_shape() -> Result<(), Error> {
        let sys = StateSpace::from_json(
            r#"{"A": [[-1, 0], [1, -2]], "B": [[1], [0]], "C": [[0, 1]], "D": [[0.5]]}"#,
        )?;
        assert_eq!((sys.order(), sys.inputs(), sys.outputs()), (2, 1, 1));
        assert_eq!(sys.a[(1, 0)], 1.0);
        assert_eq!(sys.d[(0, 0)], 0.5);
        for (text, is_expected) in [
            (
                r#"{"A": [[-1]], "B": [[1]], "C": [[1]], "E": [[0]]}"#,
                "unknown field",
            ),
            (
                r#"{"A": [[-1, 0], [1]], "B": [[1], [0]], "C": [[0, 1]]}"#,
                "row 1 of A",
            ),
            (r#"{"A": [], "B": [[1]], "C": [[1]]}"#, "empty"),
            (
                r#"{"A": [[1e400]], "B": [[1]], "C": [[1]]}"#,
                "state-space JSON",
            ),
            (r#"{"A": [[-1]], "B": [[1]]"#, "state-space JSON"),
        ] {
            match StateSpace::from_json(text) {
                Err(e) => assert!(e.to_string().contains(is_expected), "{text}: {e}"),
                Ok(_) => panic!("{text} was accepted"),
            }
        }
        Ok(())
    }
}

/// Fuzzing of the `--ss` reader (bounded: a few hundred cases, well under a
/// second): random text and near-JSON text give a system or a typed error, never
/// a panic. ([`crate::summary`]'s fuzz test feeds random matrices through it.)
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

    proptest! {
        #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

        #[test]
        fn random_text_is_a_typed_error(text in any::<String>()) {
            match StateSpace::from_json(&text) {
                Ok(_) => {}
                Err(e) => prop_assert!(typed(&e), "{e:?}"),
            }
        }

        #[test]
        fn near_json_text_is_a_typed_error(text in r#"\{("[ABCDE]": ?\[\[[-0-9.e, \]\[]{0,12}\]\],? ?){0,5}\}"#) {
            match StateSpace::from_json(&text) {
                Ok(_) => {}
                Err(e) => prop_assert!(typed(&e), "{text}: {e:?}"),
            }
        }
    }
}
