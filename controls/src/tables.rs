//! The chapter 3-4 tables and summaries, built from the experiments of
//! [`crate::sim`] as serialisable results (the shape `orchard sip` and
//! `orchard segway` print, FORMATS.md section 5): the design reports, the
//! Table 3.2 cases, best segments, region minima and the Table 4.3 tuner ranking.
//! Each type also implements [`std::fmt::Display`] as the human-readable table.
//!
//! # Method
//! Nothing here simulates: it designs through [`crate::sim::sip`] and
//! [`crate::sim::segway_experiment`] and ranks their results. The best segment of
//! a protocol run is the dual-loop segment with the lowest mean absolute cart
//! displacement; the Table 4.3 ranking takes, per G_Rc, the stable outer-loop cell
//! with the lowest `|x|avg` and its reduction against the inner-loop-only cell.

use std::fmt;

use serde::Serialize;

use crate::Error;
use crate::hold::Hold;
use crate::region::Region;
use crate::sim::Segment;
use crate::sim::pendulum::{InputModel, SipParams};
use crate::sim::segway::{SegwayModel, SegwayParams};
use crate::sim::segway_experiment::{self as ms, SegwayConfig, SegwayRun, TuneCell};
use crate::sim::sip::{self, SipConfig, SipRun};
use crate::summary::{pairs, rows};

/// The four cases of Table 3.2 / Fig. 3.15: (outer hold, period in seconds).
pub const TABLE_3_2_CASES: [(Hold, f64); 4] = [
    (Hold::Spshi, 0.3),
    (Hold::Spshi, 0.4),
    (Hold::Ftshi, 0.3),
    (Hold::Ftshi, 0.4),
];

fn positive(name: &str, v: f64) -> Result<(), Error> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Error::InvalidSimParameter {
            what: format!("{name} must be a positive number, got {v}"),
        })
    }
}

fn rounded(v: impl Iterator<Item = f64>) -> Vec<f64> {
    v.map(|x| (x * 1e3).round() / 1e3).collect()
}

fn fmt_poles(p: &[[f64; 2]]) -> String {
    p.iter()
        .map(|z| {
            if z[1].abs() < 1e-12 {
                format!("{:.4}", z[0])
            } else {
                format!("{:.4}{:+.4}i", z[0], z[1])
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A state-space pair `{"A", "B"}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Linearisation {
    /// State matrix, rows.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Input matrix, rows.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
}

/// Bandwidths in Hz of the stabilised plant's paths.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bandwidths {
    /// Cart (or Segway) displacement path.
    pub cart: Option<f64>,
    /// Pendulum angle path (SIP).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle: Option<f64>,
    /// Body pitch path (Segway).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pitch: Option<f64>,
}

/// The outer DLQR of a design report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OuterDesign {
    /// Outer hold.
    pub hold: Hold,
    /// Outer period in seconds.
    pub period_s: f64,
    /// Outer duty cycle.
    pub duty: f64,
    /// Outer weight gain G_Rd (Segway).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain_rd: Option<f64>,
    /// The DLQR gain, rows.
    #[serde(rename = "Kd")]
    pub kd: Vec<Vec<f64>>,
    /// Closed-loop DT poles `[re, im]`.
    pub closed_loop_poles: Vec<[f64; 2]>,
}

/// `orchard sip design`: inner LQR (3.38)-(3.39) and the outer SHI DLQR.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SipDesignReport {
    /// Voltage-input `A`.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Voltage-input `B`.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
    /// Inner gain (1 x 4 row, `u = -K x`).
    #[serde(rename = "K")]
    pub k: Vec<Vec<f64>>,
    /// Inner closed-loop poles.
    pub closed_loop_poles: Vec<[f64; 2]>,
    /// `"voltage"`.
    pub input: &'static str,
    /// State names.
    pub state: [&'static str; 4],
    /// The sign convention of `K`.
    pub sign_convention: &'static str,
    /// `A - B K`.
    #[serde(rename = "closed_loop_A")]
    pub closed_loop_a: Vec<Vec<f64>>,
    /// Bandwidths of the stabilised plant.
    pub bandwidth_hz: Bandwidths,
    /// The force-input linearisation (3.36).
    pub force_input_model: Linearisation,
    /// The outer DLQR.
    pub outer: OuterDesign,
}

/// Designs the SIP's inner LQR (Q = diag(35, 350, 0.1, 0.1), R = 0.02) and the
/// outer DLQR for `hold` at `period_s`, `duty`.
///
/// # Errors
/// From [`sip::design`] and [`sip::outer_design`] (bad period or duty).
pub fn sip_design_report(hold: Hold, period_s: f64, duty: f64) -> Result<SipDesignReport, Error> {
    let params = SipParams::default();
    let d = sip::design(&params, sip::INNER_Q_DIAG, sip::INNER_R)?;
    let kd = sip::outer_design(&d, hold, period_s, duty, sip::OUTER_Q_DIAG, sip::OUTER_R)?;
    let (af, bf) = params.linearise(InputModel::Force);
    let [cart, angle] = d.bandwidths_hz();
    Ok(SipDesignReport {
        a: rows(&d.a),
        b: rows(&d.b),
        k: rows(&d.inner.gain),
        closed_loop_poles: pairs(&d.inner.closed_loop_poles),
        input: "voltage",
        state: ["x_c", "alpha", "xdot_c", "alphadot"],
        sign_convention: "u = -K x (the thesis prints -K)",
        closed_loop_a: rows(&d.closed_loop.a),
        bandwidth_hz: Bandwidths {
            cart,
            angle,
            pitch: None,
        },
        force_input_model: Linearisation {
            a: rows(&af),
            b: rows(&bf),
        },
        outer: OuterDesign {
            hold,
            period_s,
            duty,
            gain_rd: None,
            kd: rows(&kd.gain),
            closed_loop_poles: pairs(&kd.closed_loop_poles),
        },
    })
}

impl fmt::Display for SipDesignReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let row0 = |m: &[Vec<f64>]| rounded(m.first().into_iter().flatten().copied());
        writeln!(f, "SIP inner loop (voltage input, u = -K x)")?;
        writeln!(f, "  K = {:?}", row0(&self.k))?;
        writeln!(
            f,
            "  closed-loop poles: {}",
            fmt_poles(&self.closed_loop_poles)
        )?;
        let o = &self.outer;
        writeln!(
            f,
            "outer DLQR, {} delta = {} s, p = {}",
            o.hold, o.period_s, o.duty
        )?;
        writeln!(f, "  Kd = {:?}", row0(&o.kd))?;
        write!(
            f,
            "  closed-loop poles: {}",
            fmt_poles(&o.closed_loop_poles)
        )
    }
}

/// `orchard segway design`: LQR_c (4.33) and the outer SPSHI LQR_d.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegwayDesignReport {
    /// Design-model `A`.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Design-model `B`.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
    /// LQR_c gain (2 x 6 rows, `v = -K x`).
    #[serde(rename = "K")]
    pub k: Vec<Vec<f64>>,
    /// Inner closed-loop poles.
    pub closed_loop_poles: Vec<[f64; 2]>,
    /// State names.
    pub state: [&'static str; 6],
    /// Inner weight gain G_Rc.
    pub gain_rc: f64,
    /// Bandwidths of the stabilised plant.
    pub bandwidth_hz: Bandwidths,
    /// The outer LQR_d.
    pub outer: OuterDesign,
}

/// Designs the Segway's LQR_c (`R_c = g_rc I`) on `model` and the SPSHI LQR_d
/// (`R_d = g_rd I`) at `period_s`, `duty`.
///
/// # Errors
/// [`Error::InvalidSimParameter`] for a gain that is not positive; from
/// [`ms::design`] and [`ms::outer_design`].
pub fn segway_design_report(
    g_rc: f64,
    g_rd: f64,
    period_s: f64,
    duty: f64,
    model: SegwayModel,
) -> Result<SegwayDesignReport, Error> {
    positive("G_Rc (--gain-rc)", g_rc)?;
    positive("G_Rd (--gain-rd)", g_rd)?;
    let d = ms::design(&SegwayParams::default(), model, g_rc)?;
    let kd = ms::outer_design(&d, Hold::Spshi, period_s, duty, g_rd)?;
    let [cart, pitch] = d.bandwidths_hz();
    Ok(SegwayDesignReport {
        a: rows(&d.a),
        b: rows(&d.b),
        k: rows(&d.inner.gain),
        closed_loop_poles: pairs(&d.inner.closed_loop_poles),
        state: ["x", "xdot", "theta", "thetadot", "phi", "phidot"],
        gain_rc: g_rc,
        bandwidth_hz: Bandwidths {
            cart,
            angle: None,
            pitch,
        },
        outer: OuterDesign {
            hold: Hold::Spshi,
            period_s,
            duty,
            gain_rd: Some(g_rd),
            kd: rows(&kd.gain),
            closed_loop_poles: pairs(&kd.closed_loop_poles),
        },
    })
}

impl fmt::Display for SegwayDesignReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "mini Segway LQR_c, G_Rc = {} (v = -K x)", self.gain_rc)?;
        for (r, k) in self.k.iter().enumerate() {
            writeln!(f, "  K[{r}] = {:?}", rounded(k.iter().copied()))?;
        }
        writeln!(
            f,
            "  closed-loop poles: {}",
            fmt_poles(&self.closed_loop_poles)
        )?;
        let o = &self.outer;
        write!(
            f,
            "LQR_d, SPSHI delta = {} s, p = {}, G_Rd = {}",
            o.period_s,
            o.duty,
            o.gain_rd.unwrap_or(f64::NAN)
        )?;
        for (r, k) in o.kd.iter().enumerate() {
            write!(f, "\n  Kd[{r}] = {:?}", rounded(k.iter().copied()))?;
        }
        Ok(())
    }
}

/// The dual-loop segment (any after the first, inner-loop-only one) with the
/// lowest mean absolute cart displacement, with its index; None without one.
pub fn best_segment(segments: &[Segment]) -> Option<(usize, &Segment)> {
    segments
        .iter()
        .enumerate()
        .skip(1)
        .min_by(|a, b| a.1.x_abs_avg_mm.total_cmp(&b.1.x_abs_avg_mm))
}

/// Writes a segment table (the layout of Tables 3.2 and 4.4).
fn segment_table(
    f: &mut fmt::Formatter<'_>,
    title: &str,
    segments: &[Segment],
    best: f64,
) -> fmt::Result {
    writeln!(f, "{title}")?;
    writeln!(
        f,
        "  {:<16} {:>6} {:>12} {:>10} {:>10} {:>11}",
        "segment", "p", "|x|avg mm", "|u|avg V", "|w|avg V", "|angle| deg"
    )?;
    for s in segments {
        let p = s.duty.map_or("-".to_string(), |d| format!("{d}"));
        writeln!(
            f,
            "  {:<16} {:>6} {:>12.3} {:>10.3} {:>10.4} {:>11.3}",
            s.label, p, s.x_abs_avg_mm, s.u_abs_avg_v, s.w_abs_avg_v, s.angle_abs_avg_deg
        )?;
    }
    write!(f, "  best reduction of |x|avg vs inner loop: {best:.2} %")
}

/// One SIP protocol run with its case (`orchard sip simulate`).
#[derive(Debug, Clone, Serialize)]
pub struct SipRunSummary<'a> {
    /// The run: segments, best reduction, gains, upright flag.
    #[serde(flatten)]
    pub run: &'a SipRun,
    /// Outer hold.
    pub hold: Hold,
    /// Outer period in seconds.
    pub period_s: f64,
    /// Coulomb friction coefficient.
    pub mu: f64,
}

impl<'a> SipRunSummary<'a> {
    /// The summary of `run`, simulated with `cfg`.
    pub fn new(run: &'a SipRun, cfg: &SipConfig) -> Self {
        Self {
            run,
            hold: cfg.hold,
            period_s: cfg.period_s,
            mu: cfg.params.mu,
        }
    }
}

impl fmt::Display for SipRunSummary<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let title = format!(
            "SIP 300 s protocol, {} delta = {} s, mu = {}",
            self.hold, self.period_s, self.mu
        );
        segment_table(f, &title, &self.run.segments, self.run.best_reduction_pct)?;
        if !self.run.stayed_upright {
            write!(f, "\n  the pendulum fell")?;
        }
        Ok(())
    }
}

/// The Table 3.2 cases (`orchard sip simulate --all`).
#[derive(Debug, Clone, Serialize)]
pub struct SipCases<'a> {
    /// One summary per case.
    pub cases: Vec<SipRunSummary<'a>>,
    /// The best reduction over all cases (%).
    pub best_reduction_pct: f64,
}

impl<'a> SipCases<'a> {
    /// The cases of `runs`, simulated with `configs` (same order).
    pub fn new(configs: &[SipConfig], runs: &'a [SipRun]) -> Self {
        Self {
            cases: configs
                .iter()
                .zip(runs)
                .map(|(c, r)| SipRunSummary::new(r, c))
                .collect(),
            best_reduction_pct: runs
                .iter()
                .map(|r| r.best_reduction_pct)
                .fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

impl fmt::Display for SipCases<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, c) in self.cases.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            let title = format!("{} delta = {} s", c.hold, c.period_s);
            segment_table(f, &title, &c.run.segments, c.run.best_reduction_pct)?;
        }
        Ok(())
    }
}

/// One Segway protocol run (`orchard segway simulate`).
#[derive(Debug, Clone, Serialize)]
pub struct SegwayRunSummary<'a> {
    /// The run: segments, best reduction, gain, stability.
    #[serde(flatten)]
    pub run: &'a SegwayRun,
    /// Inner weight gain G_Rc.
    pub gain_rc: f64,
}

impl fmt::Display for SegwayRunSummary<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let title = format!("mini Segway, G_Rc = {}", self.gain_rc);
        segment_table(f, &title, &self.run.segments, self.run.best_reduction_pct)?;
        if !self.run.stable {
            write!(f, "\n  the robot fell or ran away")?;
        }
        Ok(())
    }
}

/// Checks the Segway options [`ms::simulate`] leaves to its caller (the Coulomb
/// torque) and returns the config.
///
/// # Errors
/// [`Error::InvalidSimParameter`] for a negative or non-finite Coulomb torque.
pub fn checked_segway_config(cfg: SegwayConfig) -> Result<SegwayConfig, Error> {
    let c = cfg.params.coulomb_nm;
    if !(c.is_finite() && c >= 0.0) {
        return Err(Error::InvalidSimParameter {
            what: format!("the Coulomb torque must be a non-negative number of N m, got {c}"),
        });
    }
    Ok(cfg)
}

/// One cell of the tuning sweep as a table row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneRow {
    /// Inner gain G_Rc.
    pub gain_rc: f64,
    /// Outer gain G_Rd (None: inner loop only).
    pub gain_rd: Option<f64>,
    /// Stayed up and bounded.
    pub stable: bool,
    /// Mean absolute displacement in mm (null when it ran away).
    pub x_abs_avg_mm: f64,
    /// Mean absolute body pitch in degrees.
    pub theta_abs_avg_deg: f64,
    /// Mean absolute total voltage.
    pub u_abs_avg_v: f64,
    /// Mean absolute outer voltage.
    pub w_abs_avg_v: f64,
}

impl From<&TuneCell> for TuneRow {
    fn from(c: &TuneCell) -> Self {
        Self {
            gain_rc: c.g_rc,
            gain_rd: c.g_rd,
            stable: c.stable,
            x_abs_avg_mm: c.segment.x_abs_avg_mm,
            theta_abs_avg_deg: c.segment.angle_abs_avg_deg,
            u_abs_avg_v: c.segment.u_abs_avg_v,
            w_abs_avg_v: c.segment.w_abs_avg_v,
        }
    }
}

/// Table 4.3's summary of one G_Rc: the inner-only `|x|avg`, the best G_Rd and
/// its reduction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneSummary {
    /// Inner gain G_Rc.
    pub gain_rc: f64,
    /// `|x|avg` of the inner-loop-only cell (None if it ran away).
    pub inner_x_abs_avg_mm: Option<f64>,
    /// The G_Rd of the stable cell with the lowest `|x|avg`.
    pub best_gain_rd: Option<f64>,
    /// Its reduction of `|x|avg` against the inner-loop-only cell (%).
    pub best_reduction_pct: Option<f64>,
}

/// `orchard segway tune`: every cell and the Table 4.3 ranking per G_Rc.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneReport {
    /// The cells, in the sweep's order.
    pub cells: Vec<TuneRow>,
    /// One ranking per G_Rc, in the order given.
    pub by_gain_rc: Vec<TuneSummary>,
    /// Segment length of the cells in seconds.
    #[serde(skip)]
    pub segment_s: f64,
}

/// Ranks the sweep `cells` per G_Rc (see the module docs).
pub fn tune_report(g_rc: &[f64], cells: &[TuneCell], segment_s: f64) -> TuneReport {
    let by_gain_rc = g_rc
        .iter()
        .map(|&g| {
            let inner = cells
                .iter()
                .find(|c| c.g_rc == g && c.g_rd.is_none())
                .map(|c| c.segment.x_abs_avg_mm);
            let best = cells
                .iter()
                .filter(|c| c.g_rc == g && c.g_rd.is_some() && c.stable)
                .min_by(|a, b| a.segment.x_abs_avg_mm.total_cmp(&b.segment.x_abs_avg_mm));
            let best_reduction_pct = match (inner, best) {
                (Some(i), Some(b)) if i.is_finite() && i > 0.0 => {
                    Some(100.0 * (1.0 - b.segment.x_abs_avg_mm / i))
                }
                _ => None,
            };
            TuneSummary {
                gain_rc: g,
                inner_x_abs_avg_mm: inner.filter(|v| v.is_finite()),
                best_gain_rd: best.and_then(|b| b.g_rd),
                best_reduction_pct,
            }
        })
        .collect();
    TuneReport {
        cells: cells.iter().map(TuneRow::from).collect(),
        by_gain_rc,
        segment_s,
    }
}

impl fmt::Display for TuneReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "mini Segway tuning, {} cells of {} s",
            self.cells.len(),
            self.segment_s
        )?;
        write!(
            f,
            "  {:>6} {:>6} {:>7} {:>12} {:>12} {:>10} {:>10}",
            "G_Rc", "G_Rd", "stable", "|x|avg mm", "|theta| deg", "|u|avg V", "|w|avg V"
        )?;
        for c in &self.cells {
            write!(
                f,
                "\n  {:>6} {:>6} {:>7} {:>12.3} {:>12.3} {:>10.3} {:>10.4}",
                c.gain_rc,
                c.gain_rd.map_or("-".into(), |g| g.to_string()),
                c.stable,
                c.x_abs_avg_mm,
                c.theta_abs_avg_deg,
                c.u_abs_avg_v,
                c.w_abs_avg_v
            )?;
        }
        if self.cells.iter().all(|c| c.gain_rd.is_none()) {
            return Ok(());
        }
        for s in &self.by_gain_rc {
            match (s.best_reduction_pct, s.best_gain_rd) {
                (Some(r), Some(g)) => write!(
                    f,
                    "\n  G_Rc = {}: best reduction {r:.1} % at G_Rd = {g}",
                    s.gain_rc
                )?,
                _ => write!(f, "\n  G_Rc = {}: no stable outer-loop cell", s.gain_rc)?,
            }
        }
        Ok(())
    }
}

/// The lowest feasible period of a region (over all duties), or None.
pub fn smallest_feasible_period(r: &Region) -> Option<f64> {
    r.smallest_period_by_duty
        .iter()
        .flatten()
        .copied()
        .reduce(f64::min)
}

fn period_text(v: Option<f64>) -> String {
    v.map_or("none".into(), |v| format!("{v:.4} s"))
}

/// One hold's SIP region for both outputs (`orchard sip region`): the combined
/// region's fields, plus each output's region.
#[derive(Debug, Clone, Serialize)]
pub struct SipRegionReport<'a> {
    /// Both outputs minimum phase.
    #[serde(flatten)]
    pub both: &'a Region,
    /// Cart displacement path.
    pub cart: &'a Region,
    /// Pendulum angle path.
    pub angle: &'a Region,
}

impl<'a> From<&'a sip::SipRegion> for SipRegionReport<'a> {
    fn from(r: &'a sip::SipRegion) -> Self {
        Self {
            both: &r.both,
            cart: &r.cart,
            angle: &r.angle,
        }
    }
}

impl fmt::Display for SipRegionReport<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let at_p1 = self.both.smallest_period_by_duty.last().copied().flatten();
        write!(
            f,
            "{}: smallest feasible period {} (cart {}, angle {}); at p = 1: {}",
            self.both.hold,
            period_text(smallest_feasible_period(self.both)),
            period_text(smallest_feasible_period(self.cart)),
            period_text(smallest_feasible_period(self.angle)),
            period_text(at_p1),
        )
    }
}

/// One G_Rc's Segway region (`orchard segway region`).
#[derive(Debug, Clone, Serialize)]
pub struct SegwayRegionReport<'a> {
    /// The cart-displacement path's region.
    #[serde(flatten)]
    pub region: &'a Region,
    /// Inner weight gain G_Rc.
    pub gain_rc: f64,
    /// Lowest feasible period over all duties.
    pub smallest_feasible_period_s: Option<f64>,
}

impl<'a> SegwayRegionReport<'a> {
    /// The report of `region`, designed with `g_rc`.
    pub fn new(region: &'a Region, g_rc: f64) -> Self {
        Self {
            region,
            gain_rc: g_rc,
            smallest_feasible_period_s: smallest_feasible_period(region),
        }
    }
}

impl fmt::Display for SegwayRegionReport<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let zoh = self
            .region
            .smallest_period_by_duty
            .last()
            .copied()
            .flatten();
        write!(
            f,
            "G_Rc = {}: smallest feasible period {}; ZOH (p = 1): {}",
            self.gain_rc,
            period_text(self.smallest_feasible_period_s),
            period_text(zoh)
        )
    }
}

/// The Segway's SPSHI region of the cart path for one G_Rc (Figs. 4.7, 4.17).
///
/// # Errors
/// [`Error::InvalidSimParameter`] for a G_Rc that is not positive; from
/// [`ms::design`] and [`crate::region::feasible_region`].
pub fn segway_region(
    g_rc: f64,
    duty: crate::region::Grid,
    period_s: crate::region::Grid,
) -> Result<Region, Error> {
    positive("G_Rc (--gain-rc)", g_rc)?;
    let d = ms::design(&SegwayParams::default(), SegwayModel::Printed, g_rc)?;
    let sys = ms::cart_path(&d)?;
    crate::region::feasible_region(
        &sys,
        &crate::region::RegionConfig::new(Hold::Spshi, duty, period_s),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(x: f64, duty: Option<f64>) -> Segment {
        Segment {
            label: format!("x={x}"),
            duty,
            x_abs_avg_mm: x,
            u_abs_avg_v: 0.0,
            w_abs_avg_v: 0.0,
            angle_abs_avg_deg: 0.0,
            gain_rd: None,
        }
    }

    fn cell(g_rc: f64, g_rd: Option<f64>, x: f64, stable: bool) -> TuneCell {
        TuneCell {
            g_rc,
            g_rd,
            stable,
            segment: seg(x, None),
        }
    }

    #[test]
    fn best_segment_skips_the_inner_loop_segment() {
        let s = [
            seg(1.0, None),
            seg(5.0, Some(0.2)),
            seg(3.0, Some(0.4)),
            seg(4.0, Some(0.6)),
        ];
        let (k, b) = best_segment(&s)
            .map(|(k, b)| (k, b.x_abs_avg_mm))
            .unwrap_or_default();
        assert_eq!((k, b), (2, 3.0));
        assert!(best_segment(&s[..1]).is_none());
    }

    #[test]
    fn tune_ranking_takes_the_lowest_stable_cell() {
        // G_Rc 0.8: inner 10 mm; G_Rd 0.3 -> 6 mm (stable), 0.5 -> 2 mm (unstable): 40 %.
        // G_Rc 1.0: every outer cell unstable: no ranking.
        let cells = [
            cell(0.8, None, 10.0, true),
            cell(0.8, Some(0.3), 6.0, true),
            cell(0.8, Some(0.5), 2.0, false),
            cell(1.0, None, 8.0, true),
            cell(1.0, Some(0.3), 1.0, false),
        ];
        let r = tune_report(&[0.8, 1.0], &cells, 5.0);
        assert_eq!(r.by_gain_rc[0].best_gain_rd, Some(0.3));
        let pct = r.by_gain_rc[0].best_reduction_pct.unwrap_or(f64::NAN);
        assert!((pct - 40.0).abs() < 1e-12, "{pct}");
        assert_eq!(r.by_gain_rc[1].best_gain_rd, None);
        assert_eq!(r.by_gain_rc[1].inner_x_abs_avg_mm, Some(8.0));
        assert_eq!(r.cells.len(), 5);
    }

    #[test]
    fn a_runaway_inner_cell_has_no_reduction_and_prints_null() -> Result<(), serde_json::Error> {
        let cells = [
            cell(0.8, None, f64::INFINITY, false),
            cell(0.8, Some(0.3), 6.0, true),
        ];
        let r = tune_report(&[0.8], &cells, 5.0);
        assert_eq!(r.by_gain_rc[0].best_reduction_pct, None);
        let v = serde_json::to_value(&r)?;
        assert!(v["cells"][0]["x_abs_avg_mm"].is_null());
        assert!(v["by_gain_rc"][0]["inner_x_abs_avg_mm"].is_null());
        Ok(())
    }

    #[test]
    fn smallest_feasible_period_is_the_minimum_over_duties() {
        let r = Region {
            hold: Hold::Spshi,
            duty: vec![0.5, 1.0],
            period: vec![0.1],
            feasible: vec![vec![true], vec![false]],
            smallest_period_by_duty: vec![Some(0.7), None],
            largest_duty_by_period: vec![None],
            period_intervals_by_duty: vec![vec![], vec![]],
        };
        assert_eq!(smallest_feasible_period(&r), Some(0.7));
        let empty = Region {
            smallest_period_by_duty: vec![None, None],
            ..r
        };
        assert_eq!(smallest_feasible_period(&empty), None);
    }
}
