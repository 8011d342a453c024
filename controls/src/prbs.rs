//! Pseudo-random binary sequences (maximal-length LFSR, orders 2..=20; the study
//! uses order 11), shaped by a hold, and exact simulation of a hold-driven plant.

use std::path::Path;

use nalgebra::{DMatrix, DVector};

use crate::Error;
use crate::discretize::shi_c2d;
use crate::hold::{Amplitude, Hold};
use crate::lti::{StateSpace, Timebase};

/// Smallest supported LFSR order.
pub const MIN_ORDER: u32 = 2;
/// Largest supported LFSR order.
pub const MAX_ORDER: u32 = 20;

/// Feedback taps (1-based bit positions) of a maximal-length Fibonacci LFSR for
/// orders 2..=20: primitive polynomials from the standard table (Xilinx XAPP052).
/// A test checks that every order really has period 2^n - 1.
const TAPS: [&[u32]; 19] = [
    &[2, 1],
    &[3, 2],
    &[4, 3],
    &[5, 3],
    &[6, 5],
    &[7, 6],
    &[8, 6, 5, 4],
    &[9, 5],
    &[10, 7],
    &[11, 9],
    &[12, 6, 4, 1],
    &[13, 4, 3, 1],
    &[14, 5, 3, 1],
    &[15, 14],
    &[16, 15, 13, 4],
    &[17, 14],
    &[18, 11],
    &[19, 6, 2, 1],
    &[20, 17],
];

/// A maximal-length PRBS generator with values +1 / -1.
#[derive(Debug, Clone)]
pub struct Prbs {
    order: u32,
    state: u32,
}

impl Prbs {
    /// A generator of the given order, started from the all-ones state.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] unless `2 <= order <= 20`.
    ///
    /// # Example
    /// ```
    /// use orchard_controls::prbs::Prbs;
    /// let s = Prbs::new(11)?.sequence(2047);
    /// // A maximal-length sequence has one more +1 than -1 per period.
    /// assert_eq!(s.iter().sum::<f64>(), 1.0);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn new(order: u32) -> Result<Self, Error> {
        if !(MIN_ORDER..=MAX_ORDER).contains(&order) {
            return Err(Error::InvalidArgument {
                what: format!("PRBS order {order} is outside {MIN_ORDER}..={MAX_ORDER}"),
            });
        }
        Ok(Self {
            order,
            state: (1u32 << order) - 1,
        })
    }

    /// The order n.
    pub fn order(&self) -> u32 {
        self.order
    }

    /// The period 2^n - 1.
    pub fn period(&self) -> usize {
        (1usize << self.order) - 1
    }

    /// The feedback taps (1-based bit positions).
    pub fn taps(&self) -> &'static [u32] {
        TAPS[(self.order - MIN_ORDER) as usize]
    }

    /// The next bit (0 or 1).
    pub fn next_bit(&mut self) -> u32 {
        let bit = self
            .taps()
            .iter()
            .fold(0, |acc, &t| acc ^ ((self.state >> (t - 1)) & 1));
        let mask = (1u32 << self.order) - 1;
        self.state = ((self.state << 1) | bit) & mask;
        bit
    }

    /// The next `n` values as +1 (bit 1) / -1 (bit 0), from a fresh generator.
    pub fn sequence(&self, n: usize) -> Vec<f64> {
        let mut g = self.clone();
        (0..n)
            .map(|_| if g.next_bit() == 1 { 1.0 } else { -1.0 })
            .collect()
    }
}

/// Output samples `y[k] = C x[k] + D u[k]` of a discrete SISO system from a zero
/// state: exact at the sampling instants when `dt` comes from [`shi_c2d`].
///
/// # Errors
/// [`Error::WrongTimebase`] for a continuous system, [`Error::DimensionMismatch`]
/// unless single input (all outputs: row `k` of the result is `y[k]`).
pub fn simulate_dt(dt: &StateSpace, u: &[f64]) -> Result<Vec<DVector<f64>>, Error> {
    if dt.timebase == Timebase::Continuous {
        return Err(Error::WrongTimebase {
            what: "simulate_dt needs a discrete-time system".into(),
        });
    }
    if dt.inputs() != 1 {
        return Err(Error::DimensionMismatch {
            what: format!("simulate_dt needs one input, got {}", dt.inputs()),
        });
    }
    let mut x = DVector::zeros(dt.order());
    let b = dt.b.column(0).into_owned();
    let d = dt.d.column(0).into_owned();
    let mut out = Vec::with_capacity(u.len());
    for &uk in u {
        out.push(&dt.c * &x + &d * uk);
        x = &dt.a * x + &b * uk;
    }
    Ok(out)
}

/// The hold-shaped waveform of a sample sequence, for plots: `points_per_period`
/// samples per period plus the jumps at the switching instants.
///
/// # Errors
/// As [`Hold::shape`].
pub fn shaped_waveform(
    u: &[f64],
    hold: Hold,
    period_s: f64,
    duty: f64,
    amplitude: Amplitude,
    points_per_period: usize,
) -> Result<Vec<(f64, f64)>, Error> {
    let shape = hold.shape(period_s, duty, amplitude)?;
    let m = points_per_period.max(2);
    let mut pts = Vec::with_capacity(u.len() * (m + 3));
    for (k, &uk) in u.iter().enumerate() {
        let t0 = k as f64 * period_s;
        // Start of the on-phase (just after the sampling instant).
        pts.push((t0, uk * shape.c0));
        for i in 1..=m {
            let tau = shape.on_s * i as f64 / m as f64;
            pts.push((t0 + tau, uk * shape.value(tau)));
        }
        if shape.on_s < period_s {
            pts.push((t0 + shape.on_s, 0.0));
            pts.push((t0 + period_s, 0.0));
        }
    }
    Ok(pts)
}

/// States at the sampling instants and the `(t, y)` output trace of [`simulate_fine`].
pub type FineSimulation = (Vec<DVector<f64>>, Vec<(f64, f64)>);

/// Fine-step simulation of the *continuous* plant driven by the actual hold
/// waveform (classic RK4, `substeps` steps on the on-phase and on the off-phase
/// of every period, so the switching instants are step boundaries). Independent of
/// the matrix-exponential discretisation; used to check it and to draw Fig. 2.7.
///
/// Returns the state at every sampling instant (k = 0..=u.len()) and the
/// output trace `(t, y)` of output 0 at every step.
///
/// # Errors
/// As [`Hold::shape`]; [`Error::DimensionMismatch`] unless single input;
/// [`Error::WrongTimebase`] for a discrete system.
pub fn simulate_fine(
    sys: &StateSpace,
    hold: Hold,
    period_s: f64,
    duty: f64,
    amplitude: Amplitude,
    u: &[f64],
    substeps: usize,
) -> Result<FineSimulation, Error> {
    if sys.timebase != Timebase::Continuous {
        return Err(Error::WrongTimebase {
            what: "simulate_fine needs a continuous plant".into(),
        });
    }
    if sys.inputs() != 1 {
        return Err(Error::DimensionMismatch {
            what: format!("simulate_fine needs one input, got {}", sys.inputs()),
        });
    }
    let shape = hold.shape(period_s, duty, amplitude)?;
    let m = substeps.max(1);
    let b = sys.b.column(0).into_owned();
    let f = |x: &DVector<f64>, v: f64| &sys.a * x + &b * v;
    let mut x = DVector::zeros(sys.order());
    let mut states = vec![x.clone()];
    let mut trace = vec![(0.0, (sys.c.row(0) * &x)[(0, 0)])];
    for (k, &uk) in u.iter().enumerate() {
        let t0 = k as f64 * period_s;
        let phases = [(0.0, shape.on_s, true), (shape.on_s, period_s, false)];
        for (a, bnd, on) in phases {
            if bnd <= a {
                continue;
            }
            let h = (bnd - a) / m as f64;
            for i in 0..m {
                let tau = a + h * i as f64;
                let inp = |t: f64| {
                    if on {
                        uk * (shape.c0 + shape.c1 * t / shape.on_s)
                    } else {
                        0.0
                    }
                };
                let k1 = f(&x, inp(tau));
                let k2 = f(&(&x + &k1 * (h / 2.0)), inp(tau + h / 2.0));
                let k3 = f(&(&x + &k2 * (h / 2.0)), inp(tau + h / 2.0));
                let k4 = f(&(&x + &k3 * h), inp(tau + h));
                x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
                trace.push((t0 + tau + h, (sys.c.row(0) * &x)[(0, 0)]));
            }
        }
        states.push(x.clone());
    }
    Ok((states, trace))
}

/// The shaped PRBS for each hold (Fig. 2.6) and, with a plant, its response (Fig. 2.7).
///
/// # Errors
/// As [`shaped_waveform`] and [`crate::plot::plot_panels`].
pub fn plot_shaped(
    path: &Path,
    u: &[f64],
    holds: &[Hold],
    period_s: f64,
    duty: f64,
    plant: Option<&StateSpace>,
) -> Result<(), Error> {
    use crate::plot::{Series, hold_color, hold_label};
    let mut panels = Vec::new();
    for &hold in holds {
        let c = hold_color(hold);
        let pts = shaped_waveform(u, hold, period_s, duty, Amplitude::UnitArea, 2)?;
        panels.push((
            format!(
                "PRBS held by {} (\u{3b4} = {period_s} s, p = {})",
                hold_label(hold),
                hold.effective_duty(duty)
            ),
            vec![Series {
                label: String::new(),
                points: pts,
                color: (c.0, c.1, c.2),
                markers: false,
            }],
        ));
    }
    if let Some(sys) = plant {
        let mut series = Vec::new();
        for &hold in holds {
            let c = hold_color(hold);
            let (_, trace) = simulate_fine(sys, hold, period_s, duty, Amplitude::UnitArea, u, 50)?;
            series.push(Series {
                label: hold_label(hold),
                points: trace,
                color: (c.0, c.1, c.2),
                markers: false,
            });
        }
        panels.push(("plant response".to_string(), series));
    }
    crate::plot::plot_panels(path, "PRBS sampled and held", "time [s]", &panels, false)
}

/// Convenience: the exact sampled outputs (output 0) of a continuous plant driven
/// by the hold-shaped sequence `u`.
///
/// # Errors
/// As [`shi_c2d`] and [`simulate_dt`].
pub fn simulate_sampled(
    sys: &StateSpace,
    hold: Hold,
    period_s: f64,
    duty: f64,
    amplitude: Amplitude,
    u: &[f64],
) -> Result<Vec<f64>, Error> {
    let dt = shi_c2d(sys, hold, period_s, duty, amplitude)?;
    Ok(simulate_dt(&dt, u)?.iter().map(|y| y[0]).collect())
}

/// A dense copy of the state trajectory as an n x (K+1) matrix (handy in tests).
pub fn states_matrix(states: &[DVector<f64>]) -> DMatrix<f64> {
    let n = states.first().map_or(0, |s| s.len());
    DMatrix::from_fn(n, states.len(), |i, j| states[j][i])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse_tf;

    #[test]
    fn every_order_is_maximal_length() -> Result<(), Error> {
        for order in MIN_ORDER..=MAX_ORDER {
            let mut g = Prbs::new(order)?;
            let start = g.state;
            let mut n = 0usize;
            loop {
                g.next_bit();
                n += 1;
                if g.state == start || n > (1 << order) {
                    break;
                }
            }
            assert_eq!(n, (1usize << order) - 1, "order {order}");
        }
        assert!(Prbs::new(1).is_err() && Prbs::new(21).is_err());
        Ok(())
    }

    #[test]
    fn autocorrelation_is_two_valued() -> Result<(), Error> {
        let g = Prbs::new(7)?;
        let n = g.period();
        let s = g.sequence(n);
        for lag in 0..n {
            let r: f64 = (0..n).map(|k| s[k] * s[(k + lag) % n]).sum();
            let expected = if lag == 0 { n as f64 } else { -1.0 };
            assert_eq!(r, expected, "lag {lag}");
        }
        Ok(())
    }

    #[test]
    fn exact_discretisation_matches_fine_simulation() -> Result<(), Error> {
        // The state of the continuous plant driven by the real waveform, integrated by
        // RK4 with small steps, matches the DT system at every sampling instant.
        let sys = parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?.to_ss()?;
        let u = Prbs::new(6)?.sequence(40);
        for hold in Hold::ALL {
            for amplitude in [Amplitude::UnitHeight, Amplitude::UnitArea] {
                let (period, duty) = (0.5, 0.3);
                let (fine, _) = simulate_fine(&sys, hold, period, duty, amplitude, &u, 200)?;
                let dt = shi_c2d(&sys, hold, period, duty, amplitude)?;
                let mut x = DVector::zeros(sys.order());
                for (k, &uk) in u.iter().enumerate() {
                    x = &dt.a * x + dt.b.column(0) * uk;
                    let err = (&x - &fine[k + 1]).norm();
                    assert!(err < 1e-9 * (1.0 + x.norm()), "{hold} k={k}: {err}");
                }
            }
        }
        Ok(())
    }
}
