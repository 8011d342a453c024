//! Calibrated confidence: an emitter call's raw score mapped to the
//! estimated probability that the call is right (issue 12, item 4).
//!
//! The classifier's raw score (a logistic of the margin to the nearest
//! decision boundary, see `decide`) orders calls by how sure they are, but its
//! values were never measured against outcomes. This module maps it, per kind
//! of call, to the fraction of such calls that were right on rendered flights
//! of every scene family. "Right" is exact: an `ok` call is right when the
//! emitter works, a fault call when the truth has that very status (a plug
//! called on a partly plugged emitter is wrong). `inconclusive` is not a call
//! and keeps its score.
//!
//! # Method
//! For each kind of call (`ok`, `plug`, `partial_plug`, `gusher`) the (raw
//! score, right 0/1) pairs of the sweep are sorted by raw score and fitted by
//! weighted isotonic regression, with the pool-adjacent-violators algorithm
//! ([`pav`]; ties in the raw score are pooled first, so equal raw scores map to
//! equal probabilities). Each pooled block's rate is then shrunk toward the
//! kind's overall rate by [`PRIOR_CALLS`] pseudo-calls (a Beta prior: a block
//! of 3 right calls out of 3 is not called certain), and PAV runs again on the
//! shrunk rates so the result stays monotone. A kind with fewer than
//! [`MIN_CALLS_PER_KIND`] calls uses the curve of all fault calls pooled. The
//! calibrated score is a step function: the rate of the last block whose lowest
//! raw score is at most the call's raw score (the first block's rate below it).
//!
//! Families differ (a raw 0.95 plug call was right nearly always on the
//! renderer the rules were designed on, and far less often on the others), so
//! one curve fitted on all calls pooled is over-confident on the harder
//! families. The shipped table ([`SHIPPED`]) is therefore the worst family's:
//! each scene family of the sweep is fitted on its own and, per kind and raw
//! score, the lowest probability is kept ([`Calibration::fit_worst_of`],
//! [`min_curve`]). `pipeline/README.md` ("Transfer across scene families")
//! scores both ways leave-one-family-out: each family's calls are calibrated
//! by a table fitted on the other families only. Setting the environment variable
//! `ORCHARD_RAW_SCORES=1` makes `orchard inspect` write the raw scores instead
//! (what the sweep records, so it can refit).
//!
//! Written here rather than taken from a crate: the one maintained PAV crate
//! (`pav_regression`) is LGPL-3.0, which this MIT/Apache workspace does not
//! link, and it has neither the tie pooling nor the prior; the algorithm is
//! twenty lines.

use orchard_formats::Status;

/// Pseudo-calls at the kind's overall rate added to every block before the
/// second PAV pass. 4 keeps a block of a few calls from reading as 0 or 1 (3 of
/// 3 right reads (3 + 4 p) / 7) while a block of 50 moves by under 8 %.
pub const PRIOR_CALLS: f64 = 4.0;

/// A kind of call with fewer calls than this in the fit uses the pooled fault
/// curve (all fault kinds together) instead of its own.
pub const MIN_CALLS_PER_KIND: usize = 20;

/// One scored call of a fit: its kind, raw score and whether it was right.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The call (`ok`, `plug`, `partial_plug` or `gusher`).
    pub status: Status,
    /// The classifier's raw score, 0..1.
    pub raw: f64,
    /// Whether the truth agrees exactly.
    pub right: bool,
}

/// A monotone step curve: `(lowest raw score of the block, probability right)`,
/// in increasing raw score and non-decreasing probability.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Curve {
    /// The steps.
    pub steps: Vec<(f64, f64)>,
    /// Calls the curve was fitted on.
    pub calls: usize,
}

impl Curve {
    /// The probability at raw score `raw` (NaN stays NaN; an empty curve
    /// returns `raw` unchanged).
    pub fn at(&self, raw: f64) -> f64 {
        step_at(&self.steps, raw)
    }
}

fn step_at(steps: &[(f64, f64)], raw: f64) -> f64 {
    let Some(first) = steps.first() else {
        return raw;
    };
    if raw.is_nan() {
        return raw;
    }
    let i = steps.partition_point(|&(lo, _)| lo <= raw);
    if i == 0 { first.1 } else { steps[i - 1].1 }
}

/// The pointwise minimum of monotone step curves (empty ones ignored): again
/// a monotone step curve, with a step at every step of any of them.
pub fn min_curve(curves: &[&Curve]) -> Curve {
    let live: Vec<&Curve> = curves
        .iter()
        .copied()
        .filter(|c| !c.steps.is_empty())
        .collect();
    let mut xs: Vec<f64> = live
        .iter()
        .flat_map(|c| c.steps.iter().map(|s| s.0))
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let mut steps: Vec<(f64, f64)> = Vec::with_capacity(xs.len());
    for x in xs {
        let p = live.iter().map(|c| c.at(x)).fold(f64::INFINITY, f64::min);
        match steps.last() {
            Some(&(_, last)) if last == p => {}
            _ => steps.push((x, p)),
        }
    }
    Curve {
        steps,
        calls: live.iter().map(|c| c.calls).sum(),
    }
}

/// A fitted calibration: one curve per kind of call, and the pooled fault curve.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Calibration {
    /// `ok` calls.
    pub ok: Curve,
    /// `plug` calls (empty: use `fault`).
    pub plug: Curve,
    /// `partial_plug` calls (empty: use `fault`).
    pub partial_plug: Curve,
    /// `gusher` calls (empty: use `fault`).
    pub gusher: Curve,
    /// All fault calls pooled.
    pub fault: Curve,
}

/// Pool-adjacent-violators: the non-decreasing sequence closest to `values`
/// in weighted least squares, as blocks `(first index, last index, value,
/// weight)`. Weights must be positive.
pub fn pav(values: &[f64], weights: &[f64]) -> Vec<(usize, usize, f64, f64)> {
    let mut blocks: Vec<(usize, usize, f64, f64)> = Vec::with_capacity(values.len());
    for (i, (&v, &w)) in values.iter().zip(weights).enumerate() {
        blocks.push((i, i, v, w));
        // Merge backwards while the last two blocks violate the order.
        while blocks.len() > 1 {
            let n = blocks.len();
            let (b, a) = (blocks[n - 1], blocks[n - 2]);
            if a.2 <= b.2 {
                break;
            }
            let w = a.3 + b.3;
            blocks[n - 2] = (a.0, b.1, (a.2 * a.3 + b.2 * b.3) / w, w);
            blocks.pop();
        }
    }
    blocks
}

/// Fits the curve of one set of calls (see the module's Method).
pub fn fit_curve(samples: &[(f64, bool)]) -> Curve {
    let mut s: Vec<(f64, bool)> = samples
        .iter()
        .copied()
        .filter(|p| p.0.is_finite())
        .collect();
    if s.is_empty() {
        return Curve::default();
    }
    s.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Equal raw scores are one point (their mean outcome, their count as weight).
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    let mut ws: Vec<f64> = Vec::new();
    for &(x, right) in &s {
        let y = f64::from(u8::from(right));
        match xs.last() {
            Some(&last) if last == x => {
                let (Some(yl), Some(wl)) = (ys.last_mut(), ws.last_mut()) else {
                    continue;
                };
                *yl = (*yl * *wl + y) / (*wl + 1.0);
                *wl += 1.0;
            }
            _ => {
                xs.push(x);
                ys.push(y);
                ws.push(1.0);
            }
        }
    }
    let overall = s.iter().filter(|p| p.1).count() as f64 / s.len() as f64;
    let first = pav(&ys, &ws);
    let shrunk: Vec<f64> = first
        .iter()
        .map(|&(_, _, v, w)| (v * w + PRIOR_CALLS * overall) / (w + PRIOR_CALLS))
        .collect();
    let shrunk_w: Vec<f64> = first.iter().map(|b| b.3 + PRIOR_CALLS).collect();
    let second = pav(&shrunk, &shrunk_w);
    let steps = second
        .iter()
        .map(|&(i0, _, v, _)| (xs[first[i0].0], v))
        .collect();
    Curve {
        steps,
        calls: s.len(),
    }
}

impl Calibration {
    /// Fits every kind's curve on `samples` (inconclusive samples are ignored).
    pub fn fit(samples: &[Sample]) -> Self {
        let of = |st: Status| -> Vec<(f64, bool)> {
            samples
                .iter()
                .filter(|s| s.status == st)
                .map(|s| (s.raw, s.right))
                .collect()
        };
        let own = |st: Status| {
            let v = of(st);
            if v.len() >= MIN_CALLS_PER_KIND {
                fit_curve(&v)
            } else {
                Curve::default()
            }
        };
        let faults: Vec<(f64, bool)> = samples
            .iter()
            .filter(|s| s.status.is_fault())
            .map(|s| (s.raw, s.right))
            .collect();
        Self {
            ok: fit_curve(&of(Status::Ok)),
            plug: own(Status::Plug),
            partial_plug: own(Status::PartialPlug),
            gusher: own(Status::Gusher),
            fault: fit_curve(&faults),
        }
    }

    /// Fits one calibration per group (a scene family) and keeps, per kind
    /// and raw score, the lowest of their probabilities: the calibration of
    /// the worst family seen. A group without a curve for a kind does not
    /// constrain it.
    pub fn fit_worst_of(groups: &[Vec<Sample>]) -> Self {
        let fits: Vec<Calibration> = groups.iter().map(|g| Calibration::fit(g)).collect();
        let worst = |pick: fn(&Calibration) -> &Curve| {
            let curves: Vec<&Curve> = fits.iter().map(pick).collect();
            min_curve(&curves)
        };
        Self {
            ok: worst(|c| &c.ok),
            plug: worst(|c| &c.plug),
            partial_plug: worst(|c| &c.partial_plug),
            gusher: worst(|c| &c.gusher),
            fault: worst(|c| &c.fault),
        }
    }

    /// The curve that calibrates calls of `status` (`None` for `inconclusive`).
    pub fn curve(&self, status: Status) -> Option<&Curve> {
        let own = match status {
            Status::Ok => return Some(&self.ok),
            Status::Inconclusive => return None,
            Status::Plug => &self.plug,
            Status::PartialPlug => &self.partial_plug,
            Status::Gusher => &self.gusher,
        };
        Some(if own.steps.is_empty() {
            &self.fault
        } else {
            own
        })
    }

    /// The calibrated score of a call (`inconclusive` and kinds without data
    /// keep `raw`).
    pub fn apply(&self, status: Status, raw: f64) -> f64 {
        self.curve(status).map_or(raw, |c| c.at(raw))
    }

    /// The calibration as the Rust source of [`SHIPPED`] (what the `calibrate`
    /// example prints).
    pub fn to_rust(&self) -> String {
        let mut s = String::from("pub const SHIPPED: ShippedTable = ShippedTable {\n");
        for (name, c) in [
            ("ok", &self.ok),
            ("plug", &self.plug),
            ("partial_plug", &self.partial_plug),
            ("gusher", &self.gusher),
            ("fault", &self.fault),
        ] {
            s += &format!("    // {} calls\n    {name}: &[", c.calls);
            for (i, (lo, p)) in c.steps.iter().enumerate() {
                if i > 0 {
                    s += ", ";
                }
                s += &format!("({lo:.4}, {p:.4})");
            }
            s += "],\n";
        }
        s += "};\n";
        s
    }
}

/// The shipped calibration's steps per kind (see [`Curve::steps`]; an empty
/// kind uses `fault`).
#[derive(Debug, Clone, Copy)]
pub struct ShippedTable {
    /// `ok` calls.
    pub ok: &'static [(f64, f64)],
    /// `plug` calls.
    pub plug: &'static [(f64, f64)],
    /// `partial_plug` calls.
    pub partial_plug: &'static [(f64, f64)],
    /// `gusher` calls.
    pub gusher: &'static [(f64, f64)],
    /// All fault calls pooled.
    pub fault: &'static [(f64, f64)],
}

// Fitted on the development sweep of every family (orchard, trellis, drift;
// seeds 601-604, 30 ft rows, hadar-hot, clean and spinner-cold; 36 flights, 127
// ok calls and 23 fault calls; pipeline/README.md, "Transfer across scene
// families", has the commands) by
//   cargo run -p orchard-datasets --example calibrate -- /tmp/cls/devA
// Too few calls of each fault kind (under MIN_CALLS_PER_KIND) for their own
// curves: every fault call uses the pooled fault curve. Checked leave one
// family out on seeds 801-805, which no fit used (same README section).
/// The calibration `orchard inspect` applies: the worst family's, fitted on
/// every scene family of the development sweep (the command that printed it
/// is in the comment above it).
pub const SHIPPED: ShippedTable = ShippedTable {
    ok: &[(0.6873, 0.9853)],
    plug: &[],
    partial_plug: &[],
    gusher: &[],
    fault: &[(0.6726, 0.3429), (0.8742, 0.4000), (0.9842, 0.5714)],
};

impl ShippedTable {
    /// The calibrated score of a call of `status` with raw score `raw`.
    pub fn apply(&self, status: Status, raw: f64) -> f64 {
        let own = match status {
            Status::Inconclusive => return raw,
            Status::Ok => self.ok,
            Status::Plug => self.plug,
            Status::PartialPlug => self.partial_plug,
            Status::Gusher => self.gusher,
        };
        let steps = if own.is_empty() && status.is_fault() {
            self.fault
        } else {
            own
        };
        step_at(steps, raw)
    }
}

/// The score `orchard inspect` reports for a call: [`SHIPPED`] applied to the
/// raw score, or the raw score when `ORCHARD_RAW_SCORES=1` is set.
pub fn calibrated_score(status: Status, raw: f64) -> f64 {
    static RAW: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    if *RAW.get_or_init(|| std::env::var_os("ORCHARD_RAW_SCORES").is_some_and(|v| v == "1")) {
        raw
    } else {
        SHIPPED.apply(status, raw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn calibrate_pav_matches_a_hand_worked_example() {
        // 1, 3, 2, 2, 5 with unit weights: 3 > 2 pools to 2.5; 2.5 > 2 pools
        // (3, 2, 2) to 7/3; 1 <= 7/3 <= 5 stands.
        let b = pav(&[1.0, 3.0, 2.0, 2.0, 5.0], &[1.0; 5]);
        assert_eq!(b.len(), 3);
        assert_eq!((b[0].0, b[0].1, b[0].2), (0, 0, 1.0));
        assert_eq!((b[1].0, b[1].1), (1, 3));
        approx::assert_relative_eq!(b[1].2, 7.0 / 3.0);
        assert_eq!(b[1].3, 3.0);
        assert_eq!((b[2].0, b[2].1, b[2].2), (4, 4, 5.0));
        // Weights: 4 (w 3) then 1 (w 1) pool to (12 + 1) / 4.
        let b = pav(&[4.0, 1.0], &[3.0, 1.0]);
        assert_eq!(b.len(), 1);
        approx::assert_relative_eq!(b[0].2, 13.0 / 4.0);
    }

    #[test]
    fn calibrate_curve_of_a_hand_worked_fit() {
        // Raw 0.6: wrong, right; 0.7: wrong; 0.9: right, right, right.
        // Tie pooling: 0.6 -> 0.5 (w 2), 0.7 -> 0 (w 1), 0.9 -> 1 (w 3).
        // PAV: 0.5 > 0 pools to 1/3 (w 3); 1 stands. Overall rate 4/6.
        // Prior (4 calls at 2/3): (1 + 8/3) / 7 = 11/21 and (3 + 8/3) / 7 = 17/21.
        let c = fit_curve(&[
            (0.6, false),
            (0.6, true),
            (0.7, false),
            (0.9, true),
            (0.9, true),
            (0.9, true),
        ]);
        assert_eq!(c.calls, 6);
        assert_eq!(c.steps.len(), 2);
        assert_eq!(c.steps[0].0, 0.6);
        assert_eq!(c.steps[1].0, 0.9);
        approx::assert_relative_eq!(c.steps[0].1, 11.0 / 21.0);
        approx::assert_relative_eq!(c.steps[1].1, 17.0 / 21.0);
        // Step lookup: below the first block, inside, at and past the last.
        approx::assert_relative_eq!(c.at(0.1), 11.0 / 21.0);
        approx::assert_relative_eq!(c.at(0.8), 11.0 / 21.0);
        approx::assert_relative_eq!(c.at(0.9), 17.0 / 21.0);
        approx::assert_relative_eq!(c.at(1.0), 17.0 / 21.0);
    }

    #[test]
    fn calibrate_falls_back_to_the_pooled_fault_curve() {
        // 30 ok calls, 5 plug calls (too few for their own curve), 25 gushers.
        let mut s = Vec::new();
        for i in 0..30 {
            s.push(Sample {
                status: Status::Ok,
                raw: 0.5 + 0.01 * f64::from(i),
                right: i % 10 != 0,
            });
        }
        for i in 0..5 {
            s.push(Sample {
                status: Status::Plug,
                raw: 0.9,
                right: i < 2,
            });
        }
        for i in 0..25 {
            s.push(Sample {
                status: Status::Gusher,
                raw: 0.95,
                right: i < 20,
            });
        }
        let cal = Calibration::fit(&s);
        assert!(cal.plug.steps.is_empty());
        assert_eq!(cal.gusher.calls, 25);
        assert_eq!(cal.fault.calls, 30);
        // Plug at 0.9 uses the pooled curve; the pooled fit is one block
        // (0.4 at 0.9, 0.8 at 0.95 is already increasing): two steps.
        assert_eq!(cal.fault.steps.len(), 2);
        let overall = 22.0 / 30.0;
        approx::assert_relative_eq!(
            cal.apply(Status::Plug, 0.9),
            (2.0 + 4.0 * overall) / (5.0 + 4.0)
        );
        // A lone gusher curve: one block, 20 of 25, shrunk to itself.
        approx::assert_relative_eq!(cal.apply(Status::Gusher, 0.99), 0.8);
        assert_eq!(cal.apply(Status::Inconclusive, 0.5), 0.5);
        // The printed table holds the gusher step.
        assert!(cal.to_rust().contains("gusher: &[(0.9500, 0.8000)]"));
    }

    #[test]
    fn calibrate_shipped_table_is_monotone_and_bounded() {
        for steps in [
            SHIPPED.ok,
            SHIPPED.plug,
            SHIPPED.partial_plug,
            SHIPPED.gusher,
            SHIPPED.fault,
        ] {
            for w in steps.windows(2) {
                assert!(w[0].0 < w[1].0 && w[0].1 <= w[1].1, "{steps:?}");
            }
            assert!(steps.iter().all(|s| (0.0..=1.0).contains(&s.1)));
        }
    }

    #[test]
    fn calibrate_worst_of_takes_the_lower_curve_everywhere() {
        let a = Curve {
            steps: vec![(0.5, 0.2), (0.8, 0.9)],
            calls: 10,
        };
        let b = Curve {
            steps: vec![(0.6, 0.5), (0.9, 0.7)],
            calls: 5,
        };
        let m = min_curve(&[&a, &b, &Curve::default()]);
        // 0.5: min(0.2, 0.5 (b below its first step)) = 0.2; 0.6: 0.2;
        // 0.8: min(0.9, 0.5) = 0.5; 0.9: min(0.9, 0.7) = 0.7.
        assert_eq!(m.steps, vec![(0.5, 0.2), (0.8, 0.5), (0.9, 0.7)]);
        assert_eq!(m.calls, 15);
        for x in [0.0, 0.55, 0.65, 0.85, 0.95, 1.0] {
            approx::assert_relative_eq!(m.at(x), a.at(x).min(b.at(x)));
        }
    }

    proptest! {
        #[test]
        fn calibrate_fit_is_monotone_and_a_probability(
            pts in prop::collection::vec((0.5f64..1.0, any::<bool>()), 1..200),
            probe in prop::collection::vec(0.0f64..1.0, 2..20),
        ) {
            let c = fit_curve(&pts);
            let mut probe = probe;
            probe.sort_by(f64::total_cmp);
            let vals: Vec<f64> = probe.iter().map(|&x| c.at(x)).collect();
            for w in vals.windows(2) {
                prop_assert!(w[0] <= w[1] + 1e-12);
            }
            prop_assert!(vals.iter().all(|v| (0.0..=1.0).contains(v)));
            // Within the range of the observed rates at single raw scores.
            let lo = c.steps.first().map_or(0.0, |s| s.1);
            let hi = c.steps.last().map_or(1.0, |s| s.1);
            prop_assert!(vals.iter().all(|v| *v >= lo - 1e-12 && *v <= hi + 1e-12));
        }

        #[test]
        fn calibrate_pav_is_the_least_squares_monotone_fit(
            v in prop::collection::vec(-5.0f64..5.0, 1..12),
        ) {
            // Against the closed form of the isotonic fit (unit weights):
            // fit_i = max over j <= i of min over k >= i of mean(v[j..=k]).
            let blocks = pav(&v, &vec![1.0; v.len()]);
            let fit: Vec<f64> = blocks
                .iter()
                .flat_map(|&(a, b, x, _)| std::iter::repeat_n(x, b - a + 1))
                .collect();
            prop_assert_eq!(fit.len(), v.len());
            let mean = |j: usize, k: usize| v[j..=k].iter().sum::<f64>() / (k - j + 1) as f64;
            for (i, f) in fit.iter().enumerate() {
                let want = (0..=i)
                    .map(|j| (i..v.len()).map(|k| mean(j, k)).fold(f64::INFINITY, f64::min))
                    .fold(f64::NEG_INFINITY, f64::max);
                prop_assert!((f - want).abs() < 1e-9, "at {}: {} vs {}", i, f, want);
            }
        }
    }
}
