//! Feasible p-delta regions: the (duty cycle, sampling period) pairs for which the
//! DT system of a hold-driven plant is minimum phase (Figs. 2.2, 2.4, 3.6, 4.7).
//!
//! # Fast path
//! Evaluating a region means deciding minimum phase at 10^4..10^6 points, so the
//! grid is not run through [`crate::discretize::shi_c2d`] + [`crate::zeros`] (a dense
//! matrix exponential and an eigenvalue iteration per point). Instead, for a SISO
//! plant with distinct poles `lambda_i` and residues `r_i`,
//! `G(s) = sum_i r_i / (s - lambda_i) + D`, every hold's `Bd` is an analytic
//! function of A applied to B, so the DT transfer function is
//! ```text
//! G(z) = sum_i r_i g_i / (z - mu_i) + D h(0+),   mu_i = e^{lambda_i delta},
//! g_i  = e^{lambda_i (delta - T)} T K(lambda_i T),   T = p delta,
//! K    = phi1 (SPSHI, ZOSHI), phi1 - phi2 (FTSHI), phi2 (BTSHI),
//! phi1(x) = (e^x - 1)/x,  phi2(x) = (e^x - 1 - x)/x^2   (series near 0).
//! ```
//! Its numerator `N(z) = sum_i r_i g_i prod_{j != i}(z - mu_j) + ...` has all roots
//! inside the unit circle iff the Schur-Cohn recursion accepts it (no root finding).
//! The polynomials `prod_{j != i}(z - mu_j)` depend on delta only and are shared by a
//! whole grid column. The reference path ([`Method::Reference`]) runs the exact
//! augmented exponential and the Rosenbrock zeros; tests cross-check the two.
//! Plants with repeated poles use the reference path.
//!
//! # Zeros on the unit circle, and the structural zero at z = 1
//! Both paths use the same criterion: every zero with `|z| < 1 - m`,
//! `m = `[`MINIMUM_PHASE_MARGIN`] (`1e-6`); a zero on the unit circle is *not*
//! strictly inside, so it is not minimum phase. The fast path tests
//! `N((1 - m) z)` with Schur-Cohn, the exact path compares `|z|` with `1 - m`.
//!
//! A continuous zero at s = 0 (DC gain 0, e.g. the SIP's pendulum angle) has an
//! image *exactly* at z = 1 under a constant hold (ZOSHI, or SPSHI at p = 1): the
//! hold keeps the DC gain, `G_d(1) = G(0) = 0`, for every period. The switched
//! holds (p < 1, or FTSHI/BTSHI) keep no such zero. [`StructuralZero`] chooses
//! what to do with it:
//! - [`StructuralZero::Count`] (default): it is on the circle, so a constant hold
//!   is never feasible for such a plant.
//! - [`StructuralZero::FactorOut`]: the known factor `(z - 1)` is divided out of
//!   the DT numerator (fast path) or the one zero nearest z = 1 is dropped (exact
//!   path) before the test, only for a constant hold and only when `|G(0)|` is
//!   negligible ([`DC_ZERO_REL_TOL`]). This is the convention of the study's
//!   Fig. 3.6, whose ZOH line starts at 0.89 s: with the strict count the angle
//!   path has no ZOH line at all. `orchard sip region` uses it.

use num_complex::Complex64;
use rayon::prelude::*;

use crate::Error;
use crate::discretize::shi_c2d;
use crate::hold::{Amplitude, Hold};
use crate::lti::{StateSpace, Timebase};
use crate::poly::{POLY_TRIM_REL_TOL, poly_eval_c};
use crate::zeros::{MINIMUM_PHASE_MARGIN, is_minimum_phase, is_stable_zero, transmission_zeros};

/// Default bisection tolerance for the refined boundaries (period in seconds, duty).
pub const DEFAULT_BOUNDARY_TOL: f64 = 1e-4;
/// Largest number of points per grid axis (and [`MAX_REGION_POINTS`] in total).
pub const MAX_GRID_POINTS: usize = 100_000;
/// Largest number of grid points of one region: 4e6 (a 2000 x 2000 grid) takes
/// about [`REGION_CPU_S_PER_POINT`] x 4e6 = 5 s of CPU. The boundaries are bisected
/// past the grid, so a finer grid only sharpens the picture, not the boundaries.
pub const MAX_REGION_POINTS: usize = 4_000_000;
/// Memory budget of one region (2 GiB), checked before anything is allocated.
pub const REGION_MEMORY_BUDGET_BYTES: u64 = 2 << 30;
/// Bytes one grid point costs: its `bool` plus its line in the pretty-printed
/// JSON of `orchard shi region` (`"          false,\n"`), rounded up.
pub const REGION_BYTES_PER_POINT: u64 = 16;
/// CPU time of one grid point with its share of the boundary bisection
/// (1.26 us measured, `BENCHMARKS.md`, `grid_plus_bisected_boundaries`).
pub const REGION_CPU_S_PER_POINT: f64 = 1.3e-6;
/// Most halvings of [`bisect`]: 2^-1100 shrinks any finite bracket below the
/// spacing of doubles.
pub const BISECT_MAX_STEPS: usize = 1100;
/// Poles closer than this (relative to max(1, |lambda|)) count as repeated.
const REPEATED_POLE_REL_TOL: f64 = 1e-7;
/// Below this |x| the phi functions use their Taylor series.
const PHI_SERIES_RADIUS: f64 = 0.5;
/// Taylor terms of the phi series (0.5^18 / 18! is far below 1e-16).
const PHI_SERIES_TERMS: usize = 18;

/// `|G(0)|` below this fraction of the plant's gain scale (`max |G(j|lambda_i|)|`
/// over its poles) means a zero at s = 0 ([`StructuralZero::FactorOut`]).
pub const DC_ZERO_REL_TOL: f64 = 1e-9;

/// What to do with the structural zero at z = 1 of a constant hold applied to a
/// plant with a zero at s = 0 (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StructuralZero {
    /// Count it: it lies on the unit circle, so the point is not minimum phase.
    #[default]
    Count,
    /// Divide it out before the minimum-phase test (the study's Fig. 3.6 convention).
    FactorOut,
}

/// How minimum phase is decided at each point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Modal closed forms + Schur-Cohn when the plant has distinct poles, else reference.
    #[default]
    Auto,
    /// Exact augmented exponential ([`shi_c2d`]) + transmission zeros at every point.
    Reference,
}

/// A uniform grid `lo, ..., hi` with `n` points (`n = 1` gives just `lo`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// First value.
    pub lo: f64,
    /// Last value.
    pub hi: f64,
    /// Number of points (>= 1).
    pub n: usize,
}

impl Grid {
    /// A grid; see [`Grid::values`].
    pub fn new(lo: f64, hi: f64, n: usize) -> Self {
        Self { lo, hi, n }
    }

    /// Parses `"LO:HI:N"` (the CLI syntax).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for malformed text or `n = 0` or `hi < lo`.
    pub fn parse(text: &str) -> Result<Self, Error> {
        let bad = || Error::InvalidArgument {
            what: format!("grid {text:?} must be LO:HI:N with LO <= HI and N >= 1"),
        };
        let parts: Vec<&str> = text.split(':').collect();
        let [lo, hi, n] = parts.as_slice() else {
            return Err(bad());
        };
        let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
        let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        let g = Self { lo, hi, n };
        g.check("the")?;
        Ok(g)
    }

    fn check(&self, what: &str) -> Result<(), Error> {
        if self.n > MAX_GRID_POINTS {
            return Err(Error::InvalidArgument {
                what: format!(
                    "{what} grid {}:{}:{} has {} points, more than the {MAX_GRID_POINTS} allowed per axis",
                    self.lo, self.hi, self.n, self.n
                ),
            });
        }
        if self.n == 0 || !self.lo.is_finite() || !self.hi.is_finite() || self.hi < self.lo {
            return Err(Error::InvalidArgument {
                what: format!(
                    "{what} grid {}:{}:{} needs LO <= HI and N >= 1",
                    self.lo, self.hi, self.n
                ),
            });
        }
        Ok(())
    }

    /// The grid values.
    pub fn values(&self) -> Vec<f64> {
        if self.n == 1 {
            return vec![self.lo];
        }
        let step = (self.hi - self.lo) / (self.n - 1) as f64;
        (0..self.n).map(|i| self.lo + step * i as f64).collect()
    }
}

/// Options of [`feasible_region`].
#[derive(Debug, Clone, PartialEq)]
pub struct RegionConfig {
    /// The hold.
    pub hold: Hold,
    /// Duty-cycle grid, values in (0, 1].
    pub duty: Grid,
    /// Sampling-period grid in seconds, values > 0.
    pub period_s: Grid,
    /// Bisection tolerance of the refined boundaries. By default, [`DEFAULT_BOUNDARY_TOL`].
    pub boundary_tol: f64,
    /// Evaluation method. By default, [`Method::Auto`].
    pub method: Method,
    /// The structural z = 1 zero convention. By default, [`StructuralZero::Count`].
    pub structural_zero: StructuralZero,
}

impl RegionConfig {
    /// A config with the default tolerance and method.
    pub fn new(hold: Hold, duty: Grid, period_s: Grid) -> Self {
        Self {
            hold,
            duty,
            period_s,
            boundary_tol: DEFAULT_BOUNDARY_TOL,
            method: Method::Auto,
            structural_zero: StructuralZero::Count,
        }
    }
}

/// A feasible region on a grid, with boundaries refined past the grid.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Region {
    /// The hold.
    pub hold: Hold,
    /// Duty-cycle grid.
    pub duty: Vec<f64>,
    /// Period grid in seconds.
    pub period: Vec<f64>,
    /// `feasible[i][j]`: minimum phase at `duty[i]`, `period[j]`.
    pub feasible: Vec<Vec<bool>>,
    /// Per duty: the lowest feasible period (bisected), or None.
    pub smallest_period_by_duty: Vec<Option<f64>>,
    /// Per period: the highest feasible duty (bisected), or None.
    pub largest_duty_by_period: Vec<Option<f64>>,
    /// Per duty: the feasible period intervals `[lo, hi]`, each end bisected
    /// (an end on the grid's edge is the grid's edge).
    pub period_intervals_by_duty: Vec<Vec<[f64; 2]>>,
}

impl std::fmt::Display for Region {
    /// One line per duty: its lowest feasible period (the human form of the JSON).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} feasible region on a {} x {} (duty x period) grid",
            self.hold,
            self.duty.len(),
            self.period.len()
        )?;
        for (p, s) in self.duty.iter().zip(&self.smallest_period_by_duty) {
            match s {
                Some(s) => write!(f, "\n  p = {p:.4}: feasible from {s:.4} s")?,
                None => write!(f, "\n  p = {p:.4}: nowhere on the grid")?,
            }
        }
        Ok(())
    }
}

/// Decides minimum phase of the hold-driven DT system at (p, delta).
#[derive(Debug, Clone)]
pub enum Oracle {
    /// Modal closed forms + Schur-Cohn.
    Modal(ModalPlant),
    /// Exact discretisation + Rosenbrock zeros.
    Reference {
        /// The continuous plant.
        sys: StateSpace,
        /// Drop the structural z = 1 zero of a constant hold ([`StructuralZero::FactorOut`]
        /// on a plant with a zero at s = 0).
        factor_unit_zero: bool,
    },
    /// A single-input, multi-output plant: feasible when the DT transfer function
    /// of *every* output is minimum phase (the common area of Fig. 3.6).
    AllOutputs(Vec<Oracle>),
}

impl Oracle {
    /// Builds the oracle for a continuous, single-input, asymptotically stable
    /// plant. With several outputs a point is feasible when every output's DT
    /// transfer function is minimum phase.
    ///
    /// # Errors
    /// [`Error::WrongTimebase`], [`Error::DimensionMismatch`] (several inputs),
    /// [`Error::UnstablePlant`] (the study's feasible regions are for stable plants).
    pub fn new(sys: &StateSpace, method: Method) -> Result<Self, Error> {
        Self::with_structural_zero(sys, method, StructuralZero::Count)
    }

    /// [`Oracle::new`] with a choice of the structural z = 1 zero convention.
    ///
    /// # Errors
    /// As [`Oracle::new`].
    pub fn with_structural_zero(
        sys: &StateSpace,
        method: Method,
        structural_zero: StructuralZero,
    ) -> Result<Self, Error> {
        if sys.timebase != Timebase::Continuous {
            return Err(Error::WrongTimebase {
                what: "feasible regions need a continuous-time plant".into(),
            });
        }
        if sys.inputs() != 1 {
            return Err(Error::DimensionMismatch {
                what: format!(
                    "feasible regions need a single-input plant, got {} inputs",
                    sys.inputs()
                ),
            });
        }
        sys.require_stable("the feasible-region analysis")?;
        if sys.outputs() > 1 {
            let each = (0..sys.outputs())
                .map(|k| {
                    Self::with_structural_zero(&sys.select_output(k)?, method, structural_zero)
                })
                .collect::<Result<Vec<_>, Error>>()?;
            return Ok(Self::AllOutputs(each));
        }
        let factor_unit_zero =
            structural_zero == StructuralZero::FactorOut && has_zero_at_origin(sys)?;
        let reference = || Self::Reference {
            sys: sys.clone(),
            factor_unit_zero,
        };
        match method {
            Method::Reference => Ok(reference()),
            Method::Auto => match ModalPlant::new(sys) {
                Ok(mut m) => {
                    m.factor_unit_zero = factor_unit_zero;
                    Ok(Self::Modal(m))
                }
                Err(Error::Numerical { .. }) => Ok(reference()),
                Err(e) => Err(e),
            },
        }
    }

    /// True if the DT system at this point is minimum phase. Invalid points
    /// (delta <= 0, p outside (0, 1]) are infeasible.
    pub fn is_feasible(&self, hold: Hold, duty: f64, period_s: f64) -> bool {
        match self {
            Self::Modal(m) => m.period(period_s).is_feasible(hold, duty),
            Self::AllOutputs(each) => each.iter().all(|o| o.is_feasible(hold, duty, period_s)),
            Self::Reference {
                sys,
                factor_unit_zero,
            } => {
                let factor = *factor_unit_zero && is_constant_hold(hold, duty);
                shi_c2d(sys, hold, period_s, duty, Amplitude::UnitHeight)
                    .and_then(|dt| {
                        if !factor {
                            return is_minimum_phase(&dt);
                        }
                        let mut z = transmission_zeros(&dt)?;
                        // Drop the one zero nearest z = 1 (the structural one).
                        if let Some(k) = (0..z.len())
                            .min_by(|&a, &b| (z[a] - 1.0).norm().total_cmp(&(z[b] - 1.0).norm()))
                        {
                            z.swap_remove(k);
                        }
                        Ok(z.iter().all(|&z| is_stable_zero(z, dt.timebase)))
                    })
                    .unwrap_or(false)
            }
        }
    }

    /// Feasibility on a grid, `[duty index][period index]`, columns in parallel (rayon).
    pub fn grid(&self, hold: Hold, duties: &[f64], periods_s: &[f64]) -> Vec<Vec<bool>> {
        let columns: Vec<Vec<bool>> = periods_s
            .par_iter()
            .map(|&d| self.column(hold, duties, d))
            .collect();
        (0..duties.len())
            .map(|i| columns.iter().map(|col| col[i]).collect())
            .collect()
    }

    /// A whole grid column (fixed period, every duty).
    fn column(&self, hold: Hold, duties: &[f64], period_s: f64) -> Vec<bool> {
        match self {
            Self::Modal(m) => m.period(period_s).column(hold, duties),
            Self::AllOutputs(each) => {
                let mut col = vec![true; duties.len()];
                for o in each {
                    for (c, f) in col.iter_mut().zip(o.column(hold, duties, period_s)) {
                        *c &= f;
                    }
                }
                col
            }
            Self::Reference { .. } => duties
                .iter()
                .map(|&p| self.is_feasible(hold, p, period_s))
                .collect(),
        }
    }
}

/// A SISO plant in modal (partial-fraction) form: `G(s) = sum r_i / (s - lambda_i) + d`.
#[derive(Debug, Clone)]
pub struct ModalPlant {
    /// Poles (distinct).
    pub poles: Vec<Complex64>,
    /// Residues at the poles.
    pub residues: Vec<Complex64>,
    /// Feedthrough.
    pub d: f64,
    /// Real poles and their (real) residues.
    real_modes: Vec<(f64, f64)>,
    /// One pole of each complex-conjugate pair (Im > 0) and its residue; the
    /// partner contributes the complex conjugate, so only the real part is kept.
    pair_modes: Vec<(Complex64, Complex64)>,
    /// Divide `(z - 1)` out of the numerator of a constant hold
    /// ([`StructuralZero::FactorOut`] on a plant with a zero at s = 0).
    factor_unit_zero: bool,
}

impl ModalPlant {
    /// Partial-fraction form of a continuous SISO plant.
    ///
    /// # Errors
    /// [`Error::Numerical`] for repeated poles (use [`Method::Reference`]),
    /// [`Error::DimensionMismatch`] if not SISO.
    pub fn new(sys: &StateSpace) -> Result<Self, Error> {
        let tf = sys.to_tf(0, 0)?;
        let poles = sys.try_poles()?;
        for (i, a) in poles.iter().enumerate() {
            for b in &poles[i + 1..] {
                if (a - b).norm() <= REPEATED_POLE_REL_TOL * a.norm().max(1.0) {
                    return Err(Error::Numerical {
                        what: "the plant has repeated poles".into(),
                    });
                }
            }
        }
        // num over monic den; strictly proper part residue = N(l) / D'(l).
        let d = sys.d[(0, 0)];
        let dden: Vec<f64> = {
            let n = tf.den.len() - 1;
            tf.den[..n]
                .iter()
                .enumerate()
                .map(|(k, c)| c * (n - k) as f64)
                .collect()
        };
        let residues: Vec<Complex64> = poles
            .iter()
            .map(|&l| {
                let full = poly_eval_c(&tf.num, l) - d * poly_eval_c(&tf.den, l);
                full / poly_eval_c(&dden, l)
            })
            .collect();
        // Eigenvalues of a real matrix come in exact conjugate pairs (2x2 Schur blocks).
        let mut real_modes = Vec::new();
        let mut pair_modes = Vec::new();
        let (mut upper, mut lower) = (0usize, 0usize);
        for (&l, &r) in poles.iter().zip(&residues) {
            if l.im == 0.0 {
                real_modes.push((l.re, r.re));
            } else if l.im > 0.0 {
                pair_modes.push((l, r));
                upper += 1;
            } else {
                lower += 1;
            }
        }
        if upper != lower {
            return Err(Error::Numerical {
                what: "complex poles do not come in conjugate pairs".into(),
            });
        }
        Ok(Self {
            poles,
            residues,
            d,
            real_modes,
            pair_modes,
            factor_unit_zero: false,
        })
    }

    /// Everything about one sampling period that the duty cycle does not change.
    pub fn period(&self, period_s: f64) -> PeriodContext<'_> {
        let mu_real: Vec<f64> = self
            .real_modes
            .iter()
            .map(|&(l, _)| (l * period_s).exp())
            .collect();
        let mu_pair: Vec<Complex64> = self
            .pair_modes
            .iter()
            .map(|&(l, _)| (l * period_s).exp())
            .collect();
        // prod_j (z - mu_j), ascending coefficients, real (pairs multiplied out).
        let mut full = vec![1.0];
        let mul = |p: &[f64], q: &[f64]| -> Vec<f64> {
            let mut out = vec![0.0; p.len() + q.len() - 1];
            for (i, a) in p.iter().enumerate() {
                for (j, b) in q.iter().enumerate() {
                    out[i + j] += a * b;
                }
            }
            out
        };
        for &m in &mu_real {
            full = mul(&full, &[-m, 1.0]);
        }
        for m in &mu_pair {
            full = mul(&full, &[m.norm_sqr(), -2.0 * m.re, 1.0]);
        }
        let n = full.len() - 1;
        // Deflate by (z - mu_i): synthetic division from the top.
        let real_q = mu_real
            .iter()
            .map(|&m| {
                let mut q = vec![0.0; n];
                let mut carry = 0.0;
                for k in (1..=n).rev() {
                    carry = full[k] + carry * m;
                    q[k - 1] = carry;
                }
                q
            })
            .collect();
        let pair_q = mu_pair
            .iter()
            .map(|&m| {
                let mut q = vec![Complex64::new(0.0, 0.0); n];
                let mut carry = Complex64::new(0.0, 0.0);
                for k in (1..=n).rev() {
                    carry = carry * m + full[k];
                    q[k - 1] = carry;
                }
                q
            })
            .collect();
        PeriodContext {
            plant: self,
            period_s,
            mu_real,
            mu_pair,
            full,
            real_q,
            pair_q,
        }
    }
}

/// Precomputed data for one sampling period (see [`ModalPlant::period`]).
#[derive(Debug, Clone)]
pub struct PeriodContext<'a> {
    plant: &'a ModalPlant,
    period_s: f64,
    mu_real: Vec<f64>,
    mu_pair: Vec<Complex64>,
    full: Vec<f64>,
    real_q: Vec<Vec<f64>>,
    pair_q: Vec<Vec<Complex64>>,
}

/// Below this magnitude `e^{lambda T}` is not used as a divisor (underflow guard).
const MIN_DIVISOR: f64 = 1e-250;

impl PeriodContext<'_> {
    /// Ascending real coefficients of the DT numerator `N(z)` (unit-height hold).
    pub fn numerator(&self, hold: Hold, duty: f64) -> Vec<f64> {
        let mut num = vec![0.0; self.full.len()];
        self.numerator_into(hold, duty, &mut num);
        num
    }

    /// [`PeriodContext::numerator`] into a buffer of length n + 1.
    fn numerator_into(&self, hold: Hold, duty: f64, num: &mut [f64]) {
        let p = hold.effective_duty(duty);
        let on_s = p * self.period_s;
        let off_s = self.period_s - on_s;
        num.iter_mut().for_each(|v| *v = 0.0);
        for ((&(l, r), &mu), q) in self
            .plant
            .real_modes
            .iter()
            .zip(&self.mu_real)
            .zip(&self.real_q)
        {
            let x = l * on_s;
            let ex = x.exp();
            let (phi1, phi2) = phi12_real(x, ex);
            let kernel = match hold {
                Hold::Zoshi | Hold::Spshi => phi1,
                Hold::Ftshi => phi1 - phi2,
                Hold::Btshi => phi2,
            };
            // e^{l (delta - T)} = e^{l delta} / e^{l T}: one exponential saved.
            let off = if ex > MIN_DIVISOR {
                mu / ex
            } else {
                (l * off_s).exp()
            };
            let g = off * kernel * on_s * r;
            for (v, c) in num.iter_mut().zip(q) {
                *v += g * c;
            }
        }
        for ((&(l, r), &mu), q) in self
            .plant
            .pair_modes
            .iter()
            .zip(&self.mu_pair)
            .zip(&self.pair_q)
        {
            let x = l * on_s;
            let ex = x.exp();
            let (phi1, phi2) = phi12(x, ex);
            let kernel = match hold {
                Hold::Zoshi | Hold::Spshi => phi1,
                Hold::Ftshi => phi1 - phi2,
                Hold::Btshi => phi2,
            };
            let off = if ex.norm() > MIN_DIVISOR {
                mu / ex
            } else {
                (l * off_s).exp()
            };
            // The conjugate partner adds the conjugate: 2 Re(g q).
            let g = off * kernel * r * (2.0 * on_s);
            for (v, c) in num.iter_mut().zip(q) {
                *v += g.re * c.re - g.im * c.im;
            }
        }
        let d0 = if hold == Hold::Btshi {
            0.0
        } else {
            self.plant.d
        };
        if d0 != 0.0 {
            for (v, c) in num.iter_mut().zip(&self.full) {
                *v += c * d0;
            }
        }
    }

    /// Minimum phase of the DT system at this period and `duty`
    /// (false for a duty outside (0, 1] or a non-positive period).
    pub fn is_feasible(&self, hold: Hold, duty: f64) -> bool {
        let mut num = vec![0.0; self.full.len()];
        let mut tmp = vec![0.0; self.full.len()];
        self.is_feasible_with(hold, duty, &mut num, &mut tmp)
    }

    /// [`PeriodContext::is_feasible`] with caller-provided scratch buffers of length n + 1
    /// (no allocation in the grid loop).
    fn is_feasible_with(&self, hold: Hold, duty: f64, num: &mut [f64], tmp: &mut [f64]) -> bool {
        if !(duty > 0.0 && duty <= 1.0 && self.period_s > 0.0 && self.period_s.is_finite()) {
            return false;
        }
        self.numerator_into(hold, duty, num);
        let mut len = num.len();
        if self.plant.factor_unit_zero && is_constant_hold(hold, duty) && len > 1 {
            // N(z) = (z - 1) Q(z): synthetic division from the top (ascending
            // coefficients); the remainder N(1) ~ 0 is dropped.
            let mut carry = 0.0;
            for k in (1..len).rev() {
                carry += num[k];
                num[k] = carry;
            }
            num.copy_within(1..len, 0);
            len -= 1;
        }
        let num = &mut num[..len];
        // Roots strictly inside radius 1 - margin: test N((1 - margin) z) instead.
        let r = 1.0 - MINIMUM_PHASE_MARGIN;
        let mut rk = 1.0;
        for v in num.iter_mut() {
            *v *= rk;
            rk *= r;
        }
        schur_stable_in(num, &mut tmp[..len])
    }

    /// Feasibility for every duty of a column, reusing two scratch buffers.
    fn column(&self, hold: Hold, duties: &[f64]) -> Vec<bool> {
        let mut num = vec![0.0; self.full.len()];
        let mut tmp = vec![0.0; self.full.len()];
        duties
            .iter()
            .map(|&p| self.is_feasible_with(hold, p, &mut num, &mut tmp))
            .collect()
    }
}

/// A hold that is constant over the whole period (ZOSHI, or SPSHI at p = 1): it
/// keeps the DC gain, so a zero at s = 0 maps exactly to z = 1.
fn is_constant_hold(hold: Hold, duty: f64) -> bool {
    match hold {
        Hold::Zoshi => true,
        Hold::Spshi => duty >= 1.0,
        Hold::Ftshi | Hold::Btshi => false,
    }
}

/// True when the SISO plant's DC gain is negligible against its gain scale
/// (`max |G(j|lambda_i|)|` over the poles, and `|D|`): a zero at s = 0.
fn has_zero_at_origin(sys: &StateSpace) -> Result<bool, Error> {
    let tf = sys.to_tf(0, 0)?;
    let gain = |s: Complex64| (poly_eval_c(&tf.num, s) / poly_eval_c(&tf.den, s)).norm();
    let scale = sys
        .try_poles()?
        .iter()
        .map(|l| gain(Complex64::new(0.0, l.norm().max(f64::MIN_POSITIVE))))
        .fold(sys.d[(0, 0)].abs(), f64::max);
    Ok(gain(Complex64::new(0.0, 0.0)) <= DC_ZERO_REL_TOL * scale)
}

/// `phi1(x) = (e^x - 1)/x` and `phi2(x) = (e^x - 1 - x)/x^2`, given `ex = e^x`.
fn phi12(x: Complex64, ex: Complex64) -> (Complex64, Complex64) {
    if x.norm() < PHI_SERIES_RADIUS {
        // phi1 = sum x^k/(k+1)!, phi2 = sum x^k/(k+2)!
        let mut phi1 = Complex64::new(0.0, 0.0);
        let mut phi2 = Complex64::new(0.0, 0.0);
        let mut term = Complex64::new(1.0, 0.0); // x^k / (k+1)!
        for k in 0..PHI_SERIES_TERMS {
            phi1 += term;
            let t2 = term / (k as f64 + 2.0);
            phi2 += t2;
            term = t2 * x;
        }
        (phi1, phi2)
    } else {
        let phi1 = (ex - 1.0) / x;
        (phi1, (phi1 - 1.0) / x)
    }
}

/// Real-argument [`phi12`].
fn phi12_real(x: f64, ex: f64) -> (f64, f64) {
    if x.abs() < PHI_SERIES_RADIUS {
        let (mut phi1, mut phi2, mut term) = (0.0, 0.0, 1.0);
        for k in 0..PHI_SERIES_TERMS {
            phi1 += term;
            let t2 = term / (k as f64 + 2.0);
            phi2 += t2;
            term = t2 * x;
        }
        (phi1, phi2)
    } else {
        let phi1 = (ex - 1.0) / x;
        (phi1, (phi1 - 1.0) / x)
    }
}

/// Schur-Cohn test on a real polynomial with **ascending** coefficients (modified
/// in place): true iff every root lies strictly inside the unit circle. A nonzero
/// constant (no zeros) passes; the zero polynomial fails.
///
/// Written by hand because it replaces root finding in the hot loop: it needs
/// O(n^2) flops and no iteration.
pub fn schur_stable(c: &mut [f64]) -> bool {
    let mut tmp = vec![0.0; c.len()];
    schur_stable_in(c, &mut tmp)
}

/// [`schur_stable`] on a slice with a scratch buffer of the same length.
fn schur_stable_in(c: &mut [f64], tmp: &mut [f64]) -> bool {
    let mut cur: &mut [f64] = c;
    let mut next: &mut [f64] = tmp;
    let mut len = cur.len();
    loop {
        let max = cur[..len].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        if max == 0.0 || !max.is_finite() {
            return false;
        }
        // Drop negligible leading (highest-power) coefficients: zeros at infinity.
        while len > 1 && cur[len - 1].abs() <= POLY_TRIM_REL_TOL * max {
            len -= 1;
        }
        let k = len - 1;
        if k == 0 {
            return true;
        }
        let (c0, ck) = (cur[0], cur[k]);
        if ck.abs() <= c0.abs() {
            return false;
        }
        // t_j = ck c_j - c0 c_{k-j}, j = 1..=k, divided by z (and scaled by 1/max).
        for j in 1..=k {
            next[j - 1] = (ck * cur[j] - c0 * cur[k - j]) / max;
        }
        std::mem::swap(&mut cur, &mut next);
        len = k;
    }
}

/// Checks a duty x period grid against the limits ([`MAX_GRID_POINTS`] per axis,
/// [`MAX_REGION_POINTS`] in all, [`REGION_MEMORY_BUDGET_BYTES`]) before anything
/// is allocated; the error says what the grid would need.
///
/// # Errors
/// [`Error::InvalidArgument`] for a grid over a limit or a malformed grid.
pub fn check_grid_budget(duty: &Grid, period_s: &Grid) -> Result<(), Error> {
    duty.check("duty")?;
    period_s.check("period")?;
    let points = duty.n as u64 * period_s.n as u64;
    let bytes = points.saturating_mul(REGION_BYTES_PER_POINT);
    if points > MAX_REGION_POINTS as u64 || bytes > REGION_MEMORY_BUDGET_BYTES {
        return Err(Error::InvalidArgument {
            what: format!(
                "a {} x {} grid has {points} points, more than the {MAX_REGION_POINTS} a region \
                 may have (it would need about {:.1} GiB of memory, the budget is {} GiB, \
                 and {:.0} s of CPU); use a coarser grid: the boundaries are bisected past it",
                duty.n,
                period_s.n,
                bytes as f64 / (1u64 << 30) as f64,
                REGION_MEMORY_BUDGET_BYTES >> 30,
                points as f64 * REGION_CPU_S_PER_POINT,
            ),
        });
    }
    Ok(())
}

/// Evaluates the feasible region on the grid (in parallel) and refines its boundaries.
///
/// # Errors
/// As [`Oracle::new`]; [`Error::InvalidArgument`] for an empty grid, a duty outside
/// (0, 1] or a non-positive period in the grid, a bad tolerance, or a grid over
/// the budget ([`check_grid_budget`]); [`Error::Numerical`] when `||A||` times the
/// largest period exceeds [`crate::discretize::EXPM_MAX_NORM`].
///
/// # Example
/// ```
/// use orchard_controls::{hold::Hold, parse::parse_tf, region::{feasible_region, Grid, RegionConfig}};
/// let g = parse_tf("6(1-s)/((s+2)(s+3))")?.to_ss()?;
/// let cfg = RegionConfig::new(Hold::Spshi, Grid::new(1.0, 1.0, 1), Grid::new(0.5, 3.0, 26));
/// let r = feasible_region(&g, &cfg)?;
/// // ZOH (p = 1) is minimum phase from delta = 1.2485 s on (Example 2).
/// assert!((r.smallest_period_by_duty[0].unwrap() - 1.2485).abs() < 2e-4);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn feasible_region(sys: &StateSpace, cfg: &RegionConfig) -> Result<Region, Error> {
    check_grid_budget(&cfg.duty, &cfg.period_s)?;
    if !(cfg.duty.lo > 0.0 && cfg.duty.hi <= 1.0) {
        return Err(Error::InvalidDuty {
            duty: if cfg.duty.lo <= 0.0 {
                cfg.duty.lo
            } else {
                cfg.duty.hi
            },
        });
    }
    if cfg.period_s.lo <= 0.0 {
        return Err(Error::InvalidPeriod {
            period_s: cfg.period_s.lo,
        });
    }
    if !(cfg.boundary_tol > 0.0 && cfg.boundary_tol.is_finite()) {
        return Err(Error::InvalidArgument {
            what: format!("boundary tolerance {} must be > 0", cfg.boundary_tol),
        });
    }
    // Every grid point samples the plant over at most the largest period: refuse a
    // plant too fast to sample there instead of marking its points infeasible.
    crate::discretize::check_expm_norm(&sys.a, cfg.period_s.hi)?;
    let oracle = Oracle::with_structural_zero(sys, cfg.method, cfg.structural_zero)?;
    let hold = cfg.hold;
    let duty = cfg.duty.values();
    let period = cfg.period_s.values();
    let feasible = oracle.grid(hold, &duty, &period);
    let tol = cfg.boundary_tol;

    let period_intervals_by_duty: Vec<Vec<[f64; 2]>> = duty
        .par_iter()
        .zip(feasible.par_iter())
        .map(|(&p, row)| {
            runs(row)
                .into_iter()
                .map(|(j0, j1)| {
                    let lo = if j0 == 0 {
                        period[0]
                    } else {
                        bisect(
                            |d| oracle.is_feasible(hold, p, d),
                            period[j0 - 1],
                            period[j0],
                            tol,
                        )
                    };
                    let hi = if j1 + 1 == period.len() {
                        period[j1]
                    } else {
                        bisect(
                            |d| oracle.is_feasible(hold, p, d),
                            period[j1 + 1],
                            period[j1],
                            tol,
                        )
                    };
                    [lo, hi]
                })
                .collect()
        })
        .collect();
    let smallest_period_by_duty = period_intervals_by_duty
        .iter()
        .map(|iv| iv.first().map(|v| v[0]))
        .collect();

    let largest_duty_by_period = period
        .par_iter()
        .enumerate()
        .map(|(j, &d)| {
            let col: Vec<bool> = feasible.iter().map(|row| row[j]).collect();
            let top = col.iter().rposition(|&f| f)?;
            Some(if top + 1 == duty.len() {
                duty[top]
            } else {
                bisect(
                    |p| oracle.is_feasible(hold, p, d),
                    duty[top + 1],
                    duty[top],
                    tol,
                )
            })
        })
        .collect();

    Ok(Region {
        hold,
        duty,
        period,
        feasible,
        smallest_period_by_duty,
        largest_duty_by_period,
        period_intervals_by_duty,
    })
}

/// Maximal runs of `true` as inclusive index pairs.
fn runs(row: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (j, &f) in row.iter().enumerate() {
        match (f, start) {
            (true, None) => start = Some(j),
            (false, Some(s)) => {
                out.push((s, j - 1));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, row.len() - 1));
    }
    out
}

/// Bisection between an infeasible and a feasible point; returns the feasible end
/// once the bracket is shorter than `tol`, or after [`BISECT_MAX_STEPS`] halvings
/// (a `tol` below the floating-point spacing of the bracket would otherwise never
/// be met).
pub fn bisect(f: impl Fn(f64) -> bool, mut bad: f64, mut good: f64, tol: f64) -> f64 {
    for _ in 0..BISECT_MAX_STEPS {
        // `tol` is checked finite and positive by the callers; a NaN bracket stops too.
        if (good - bad).abs() <= tol || (good - bad).is_nan() {
            break;
        }
        let mid = 0.5 * (good + bad);
        if mid == good || mid == bad {
            break;
        }
        if f(mid) {
            good = mid;
        } else {
            bad = mid;
        }
    }
    good
}

/// The smallest feasible period for one duty cycle, searched on a fine scan of
/// `[lo, hi]` (`n` points) and bisected to `tol`. None if nothing is feasible.
///
/// # Errors
/// As [`Oracle::new`].
pub fn smallest_feasible_period(
    sys: &StateSpace,
    hold: Hold,
    duty: f64,
    period_s: Grid,
    tol: f64,
) -> Result<Option<f64>, Error> {
    let cfg = RegionConfig {
        boundary_tol: tol,
        ..RegionConfig::new(hold, Grid::new(duty, duty, 1), period_s)
    };
    Ok(feasible_region(sys, &cfg)?.smallest_period_by_duty[0])
}

/// The largest feasible duty cycle for one period, searched on a scan of `duty`
/// and bisected to `tol`. None if nothing is feasible.
///
/// # Errors
/// As [`Oracle::new`].
pub fn largest_feasible_duty(
    sys: &StateSpace,
    hold: Hold,
    period_s: f64,
    duty: Grid,
    tol: f64,
) -> Result<Option<f64>, Error> {
    let cfg = RegionConfig {
        boundary_tol: tol,
        ..RegionConfig::new(hold, duty, Grid::new(period_s, period_s, 1))
    };
    Ok(feasible_region(sys, &cfg)?.largest_duty_by_period[0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse_tf;
    use crate::poly::poly_roots;
    use rand::{Rng, SeedableRng};

    pub(crate) const EXAMPLE_1: &str = "(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))";
    pub(crate) const EXAMPLE_2: &str = "6(1-s)/((s+2)(s+3))";

    #[test]
    fn schur_cohn_agrees_with_root_finding() -> Result<(), Error> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..2000 {
            let deg = rng.random_range(1..=6);
            let asc: Vec<f64> = (0..=deg).map(|_| rng.random_range(-1.0..1.0)).collect();
            let desc: Vec<f64> = asc.iter().rev().copied().collect();
            let roots = poly_roots(&desc)?;
            let max_abs = roots.iter().fold(0.0_f64, |m, r| m.max(r.norm()));
            if (max_abs - 1.0).abs() < 1e-6 {
                continue;
            }
            let mut c = asc.clone();
            assert_eq!(
                schur_stable(&mut c),
                max_abs < 1.0,
                "{asc:?}: max |root| = {max_abs}"
            );
        }
        Ok(())
    }

    #[test]
    fn modal_numerator_matches_exact_discretisation() -> Result<(), Error> {
        for expr in [EXAMPLE_1, EXAMPLE_2, "(s+3)/((s+1)*(s+2)) + 0.5"] {
            let sys = parse_tf(expr)?.to_ss()?;
            let modal = ModalPlant::new(&sys)?;
            for hold in Hold::ALL {
                for (period, duty) in [(0.5, 0.8), (0.3, 0.3), (1.7, 1.0), (0.05, 0.01)] {
                    let dt = shi_c2d(&sys, hold, period, duty, Amplitude::UnitHeight)?;
                    let reference = crate::lti::rosenbrock_determinant_poly(&dt)?;
                    let fast = modal.period(period).numerator(hold, duty);
                    let fast_desc: Vec<f64> =
                        crate::poly::trim_poly(&fast.iter().rev().copied().collect::<Vec<_>>());
                    assert_eq!(
                        fast_desc.len(),
                        reference.len(),
                        "{expr} {hold} {period} {duty}"
                    );
                    let scale = reference.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                    for (a, b) in fast_desc.iter().zip(&reference) {
                        assert!(
                            (a - b).abs() <= 1e-9 * scale,
                            "{expr} {hold} {period} {duty}: {fast_desc:?} vs {reference:?}"
                        );
                    }
                }
            }
        }
        Ok(())
    }

    #[test]
    fn fast_and_reference_regions_agree_on_a_coarse_grid() -> Result<(), Error> {
        let sys = parse_tf(EXAMPLE_1)?.to_ss()?;
        for hold in Hold::SWITCHED {
            let grid = (Grid::new(0.05, 1.0, 12), Grid::new(0.1, 2.5, 17));
            let fast = feasible_region(&sys, &RegionConfig::new(hold, grid.0, grid.1))?;
            let cfg = RegionConfig {
                method: Method::Reference,
                ..RegionConfig::new(hold, grid.0, grid.1)
            };
            let reference = feasible_region(&sys, &cfg)?;
            assert_eq!(fast.feasible, reference.feasible, "{hold}");
        }
        Ok(())
    }

    #[test]
    fn unstable_plant_is_rejected() -> Result<(), Error> {
        let sys = parse_tf("(s-5)/((s-1)*(s+2))")?.to_ss()?;
        let cfg = RegionConfig::new(Hold::Ftshi, Grid::new(0.1, 1.0, 3), Grid::new(0.1, 1.0, 3));
        assert!(matches!(
            feasible_region(&sys, &cfg),
            Err(Error::UnstablePlant { .. })
        ));
        Ok(())
    }

    #[test]
    fn zero_at_origin_maps_to_z_one_under_zoh() -> Result<(), Error> {
        // G(s) = s/((s+1)(s+2)): a ZOH-sampled system keeps the zero of the DC gain,
        // exactly on z = 1, so it is never minimum phase. (Switched holds do not keep
        // it: a constant sample gives a pulse train whose sampled response is not 0.)
        let sys = parse_tf("s/((s+1)*(s+2))")?.to_ss()?;
        for hold in [Hold::Zoshi, Hold::Spshi] {
            let r = feasible_region(
                &sys,
                &RegionConfig::new(hold, Grid::new(1.0, 1.0, 1), Grid::new(0.1, 3.0, 30)),
            )?;
            assert!(r.feasible.iter().flatten().all(|f| !f), "{hold}");
        }
        let dt = crate::discretize::zoh_c2d(&sys, 0.7)?;
        let z = crate::zeros::transmission_zeros(&dt)?;
        assert_eq!(z.len(), 1);
        assert!((z[0] - 1.0).norm() < 1e-12, "{z:?}");
        Ok(())
    }

    /// Smallest feasible period at one duty, scanning 0.05..3 s finely.
    fn smallest(expr: &str, hold: Hold, duty: f64) -> Result<Option<f64>, Error> {
        let sys = parse_tf(expr)?.to_ss()?;
        smallest_feasible_period(
            &sys,
            hold,
            duty,
            Grid::new(0.05, 3.0, 600),
            DEFAULT_BOUNDARY_TOL,
        )
    }

    // Section 2.2.1: the thesis rounds to 0.01 s; our values are bisected to 1e-4.
    #[test]
    fn thesis_example_1_periods() -> Result<(), Error> {
        let sys = parse_tf(EXAMPLE_1)?.to_ss()?;
        // ZOSHI feasible between 0.69 s and 1.76 s.
        let r = feasible_region(
            &sys,
            &RegionConfig::new(
                Hold::Zoshi,
                Grid::new(1.0, 1.0, 1),
                Grid::new(0.05, 2.5, 500),
            ),
        )?;
        let first = r.period_intervals_by_duty[0][0];
        assert!(
            (first[0] - 0.6881).abs() < 2e-4 && (first[1] - 1.7675).abs() < 2e-4,
            "{first:?}"
        );
        // FTSHI as low as 0.38 s (p = 1).
        let v = smallest(EXAMPLE_1, Hold::Ftshi, 1.0)?.unwrap_or(f64::NAN);
        assert!((v - 0.3812).abs() < 2e-4, "{v}");
        // p = 0.8: FTSHI 0.32 s, SPSHI 0.42 s (we get 0.434: see REPRODUCTION.md), BTSHI 0.55 s.
        for (hold, expected) in [
            (Hold::Ftshi, 0.3243),
            (Hold::Spshi, 0.4337),
            (Hold::Btshi, 0.5510),
        ] {
            let v = smallest(EXAMPLE_1, hold, 0.8)?.unwrap_or(f64::NAN);
            assert!((v - expected).abs() < 2e-4, "{hold}: {v}");
        }
        Ok(())
    }

    #[test]
    fn thesis_example_1_duties_at_0_3_s() -> Result<(), Error> {
        let sys = parse_tf(EXAMPLE_1)?.to_ss()?;
        // Thesis: FTSHI 67.9 %, SPSHI 48.5 %, BTSHI 35.4 % (we: 68.95, 47.17, 36.57).
        for (hold, expected) in [
            (Hold::Ftshi, 0.6895),
            (Hold::Spshi, 0.4717),
            (Hold::Btshi, 0.3657),
        ] {
            let v = largest_feasible_duty(
                &sys,
                hold,
                0.3,
                Grid::new(0.01, 1.0, 100),
                DEFAULT_BOUNDARY_TOL,
            )?
            .unwrap_or(f64::NAN);
            assert!((v - expected).abs() < 2e-4, "{hold}: {v}");
        }
        Ok(())
    }

    // Section 2.2.2.
    #[test]
    fn thesis_example_2_periods() -> Result<(), Error> {
        // ZOH minimum phase from 1.2485 s ([9]); FTSHI at p = 1 from 0.69 s (we: 0.7007);
        // lower boundary 0.4 s for small duty.
        let v = smallest(EXAMPLE_2, Hold::Zoshi, 1.0)?.unwrap_or(f64::NAN);
        assert!((v - 1.2485).abs() < 2e-4, "{v}");
        let v = smallest(EXAMPLE_2, Hold::Ftshi, 1.0)?.unwrap_or(f64::NAN);
        assert!((v - 0.7007).abs() < 2e-4, "{v}");
        for hold in Hold::SWITCHED {
            let v = smallest(EXAMPLE_2, hold, 0.01)?.unwrap_or(f64::NAN);
            assert!((v - 0.397).abs() < 2e-3, "{hold}: {v}");
        }
        Ok(())
    }

    #[test]
    fn multi_output_region_is_the_intersection() -> Result<(), Error> {
        // Outputs: example 2's numerator on one row, a minimum-phase one on the other.
        let a = parse_tf(EXAMPLE_2)?.to_ss()?;
        let mut c = nalgebra::DMatrix::zeros(2, 2);
        c.row_mut(0).copy_from(&a.c.row(0));
        c[(1, 0)] = 1.0; // x1 alone: no finite zero.
        let two = StateSpace::new(a.a.clone(), a.b.clone(), c, nalgebra::DMatrix::zeros(2, 1))?;
        let grid = (Grid::new(0.1, 1.0, 10), Grid::new(0.1, 3.0, 30));
        let both = feasible_region(&two, &RegionConfig::new(Hold::Ftshi, grid.0, grid.1))?;
        let mut expected = vec![vec![true; 30]; 10];
        for k in 0..2 {
            let r = feasible_region(
                &two.select_output(k)?,
                &RegionConfig::new(Hold::Ftshi, grid.0, grid.1),
            )?;
            for (e, row) in expected.iter_mut().zip(&r.feasible) {
                for (x, f) in e.iter_mut().zip(row) {
                    *x &= *f;
                }
            }
        }
        assert_eq!(both.feasible, expected);
        Ok(())
    }

    #[test]
    fn fast_and_reference_agree_at_random_points() -> Result<(), Error> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for expr in [EXAMPLE_1, EXAMPLE_2] {
            let sys = parse_tf(expr)?.to_ss()?;
            let fast = Oracle::new(&sys, Method::Auto)?;
            assert!(matches!(fast, Oracle::Modal(_)));
            for hold in Hold::ALL {
                for _ in 0..150 {
                    let (duty, period) =
                        (rng.random_range(0.001..1.0), rng.random_range(0.02..4.0));
                    let dt = shi_c2d(&sys, hold, period, duty, Amplitude::UnitHeight)?;
                    let z = crate::zeros::transmission_zeros(&dt)?;
                    let worst = z.iter().fold(0.0_f64, |m, z| m.max(z.norm()));
                    if (worst - 1.0).abs() < 1e-6 {
                        continue; // on the boundary: either answer is right
                    }
                    assert_eq!(
                        fast.is_feasible(hold, duty, period),
                        worst < 1.0,
                        "{expr} {hold} p={duty} delta={period}"
                    );
                }
            }
        }
        Ok(())
    }

    #[test]
    fn zero_at_origin_gives_z_one_under_every_constant_hold() -> Result<(), Error> {
        // A continuous zero at s = 0 keeps G_d(1) = G(0) = 0 under a constant hold
        // (ZOSHI at any duty, SPSHI at p = 1) for every period; the switched holds
        // (p < 1, FTSHI, BTSHI) do not keep it.
        let sys = parse_tf("s*(s+3)/((s+1)*(s+2)*(s+4))")?.to_ss()?;
        let nearest = |hold: Hold, duty: f64, period: f64| -> Result<f64, Error> {
            let dt = shi_c2d(&sys, hold, period, duty, Amplitude::UnitHeight)?;
            let z = crate::zeros::transmission_zeros(&dt)?;
            Ok(z.iter()
                .map(|z| (z - 1.0).norm())
                .fold(f64::INFINITY, f64::min))
        };
        for k in 1..=40 {
            let period = 0.05 * k as f64;
            for (hold, duty) in [(Hold::Zoshi, 0.3), (Hold::Zoshi, 1.0), (Hold::Spshi, 1.0)] {
                let d = nearest(hold, duty, period)?;
                assert!(d < 1e-9, "{hold} p={duty} delta={period}: {d}");
            }
            for hold in [Hold::Spshi, Hold::Ftshi, Hold::Btshi] {
                let d = nearest(hold, 0.5, period)?;
                assert!(d > 1e-4, "{hold} p=0.5 delta={period}: {d}");
            }
        }
        // Strict count: never feasible; factored out: the remaining zero (-3 maps
        // to e^{-3 delta}, plus the sampling zero) decides.
        let strict = Oracle::new(&sys, Method::Auto)?;
        let factored = Oracle::with_structural_zero(&sys, Method::Auto, StructuralZero::FactorOut)?;
        let exact =
            Oracle::with_structural_zero(&sys, Method::Reference, StructuralZero::FactorOut)?;
        let mut feasible = 0;
        for k in 1..=40 {
            let period = 0.05 * k as f64;
            assert!(!strict.is_feasible(Hold::Zoshi, 1.0, period));
            let f = factored.is_feasible(Hold::Zoshi, 1.0, period);
            assert_eq!(
                f,
                exact.is_feasible(Hold::Zoshi, 1.0, period),
                "delta={period}"
            );
            feasible += usize::from(f);
        }
        assert!(feasible > 0);
        Ok(())
    }
}
