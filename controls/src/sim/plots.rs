//! Figures of chapters 3-4 (plotters via [`crate::plot::plot_panels`], PNG or SVG by
//! extension): time series like Figs. 3.10-3.13 / 4.19 and tuning trends like
//! Figs. 3.15, 4.16 and 4.21.

use std::path::Path;

use crate::Error;
use crate::plot::{Series, plot_panels};
use crate::sim::segway_experiment::TuneCell;
use crate::sim::{Segment, Trace};

const BLUE: (u8, u8, u8) = (31, 119, 180);
const RED: (u8, u8, u8) = (214, 39, 40);
const GREEN: (u8, u8, u8) = (44, 160, 44);
const GREY: (u8, u8, u8) = (110, 110, 110);
/// Colours cycled through for several curves.
const PALETTE: [(u8, u8, u8); 8] = [
    BLUE,
    RED,
    GREEN,
    (255, 127, 14),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    GREY,
];

fn series(label: &str, points: Vec<(f64, f64)>, color: (u8, u8, u8), markers: bool) -> Series {
    Series {
        label: label.to_string(),
        points,
        color,
        markers,
    }
}

/// Time series of a protocol run: cart displacement \[mm\], angle \[deg\], total and
/// outer voltage \[V\] (Figs. 3.10-3.13, 4.19). `angle_name` names the angle panel.
///
/// # Errors
/// [`Error::Plot`] from the backend or a bad extension.
pub fn plot_run(path: &Path, title: &str, trace: &Trace, angle_name: &str) -> Result<(), Error> {
    let pts = |v: &[f64], scale: f64| -> Vec<(f64, f64)> {
        trace
            .t_s
            .iter()
            .zip(v)
            .map(|(t, y)| (*t, y * scale))
            .collect()
    };
    let panels = vec![
        (
            "(a) cart displacement [mm]".to_string(),
            vec![series("", pts(&trace.x_m, 1e3), BLUE, false)],
        ),
        (
            format!("(b) {angle_name} [deg]"),
            vec![series(
                "",
                pts(&trace.angle_rad, 180.0 / std::f64::consts::PI),
                BLUE,
                false,
            )],
        ),
        (
            "(c) control voltage u [V]".to_string(),
            vec![series("", pts(&trace.u_v, 1.0), BLUE, false)],
        ),
        (
            "(d) outer-loop SHI voltage w [V]".to_string(),
            vec![series("", pts(&trace.w_v, 1.0), RED, false)],
        ),
    ];
    plot_panels(path, title, "time [s]", &panels, false)
}

/// One curve of a trend plot: label and its protocol segments.
#[derive(Debug, Clone)]
pub struct TrendCase<'a> {
    /// Legend label, e.g. "SPSHI δ = 0.3 s".
    pub label: String,
    /// Segments: the first is the inner-loop-only baseline, the rest carry a duty.
    pub segments: &'a [Segment],
}

/// Fig. 3.15: |x|avg and |u|avg against the duty cycle for each case, with each
/// case's inner-loop baseline as a flat grey line.
///
/// # Errors
/// [`Error::Plot`].
pub fn plot_duty_trend(path: &Path, title: &str, cases: &[TrendCase<'_>]) -> Result<(), Error> {
    let mut x_panel = Vec::new();
    let mut u_panel = Vec::new();
    for (k, case) in cases.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let pts = |f: &dyn Fn(&Segment) -> f64| -> Vec<(f64, f64)> {
            case.segments
                .iter()
                .filter_map(|s| s.duty.map(|d| (d, f(s))))
                .collect()
        };
        x_panel.push(series(&case.label, pts(&|s| s.x_abs_avg_mm), color, true));
        u_panel.push(series(&case.label, pts(&|s| s.u_abs_avg_v), color, true));
    }
    // The baseline does not depend on the outer loop: one flat line for all cases.
    if let Some(base) = cases.first().and_then(|c| c.segments.first()) {
        let flat = |y: f64| vec![(0.2, y), (1.0, y)];
        x_panel.push(series(
            "inner loop only",
            flat(base.x_abs_avg_mm),
            GREY,
            false,
        ));
        u_panel.push(series(
            "inner loop only",
            flat(base.u_abs_avg_v),
            GREY,
            false,
        ));
    }
    let panels = vec![
        ("(a) |x_c|avg [mm]".to_string(), x_panel),
        ("(b) |u|avg [V]".to_string(), u_panel),
    ];
    plot_panels(path, title, "duty cycle p", &panels, false)
}

/// Figs. 4.16 / 4.21: |x|avg, |theta|avg, |u|avg and |w|avg of a sweep against G_Rd,
/// one curve per G_Rc (the inner-loop-only cells are plotted at G_Rd = 0), or against
/// G_Rc when every cell is inner-loop only. Unstable cells are left out.
///
/// # Errors
/// [`Error::Plot`].
pub fn plot_tune(path: &Path, title: &str, cells: &[TuneCell]) -> Result<(), Error> {
    let inner_only = cells.iter().all(|c| c.g_rd.is_none());
    let mut g_rcs: Vec<f64> = cells.iter().map(|c| c.g_rc).collect();
    g_rcs.sort_by(f64::total_cmp);
    g_rcs.dedup();
    let finite = |v: f64| if v.is_finite() { v } else { f64::NAN };
    type Metric = (&'static str, fn(&Segment) -> f64);
    let metrics: [Metric; 4] = [
        ("(a) |x_cart|avg [mm]", |s| s.x_abs_avg_mm),
        ("(b) |theta_p|avg [deg]", |s| s.angle_abs_avg_deg),
        ("(c) |u|avg [V]", |s| s.u_abs_avg_v),
        ("(d) |w|avg [V]", |s| s.w_abs_avg_v),
    ];
    let mut panels = Vec::new();
    for (name, f) in metrics {
        let mut curves = Vec::new();
        if inner_only {
            let pts = cells
                .iter()
                .filter(|c| c.stable)
                .map(|c| (c.g_rc, finite(f(&c.segment))))
                .collect();
            curves.push(series("inner loop only", pts, BLUE, true));
        } else {
            for (k, g) in g_rcs.iter().enumerate() {
                let mut pts: Vec<(f64, f64)> = cells
                    .iter()
                    .filter(|c| c.g_rc == *g && c.stable)
                    .map(|c| (c.g_rd.unwrap_or(0.0), finite(f(&c.segment))))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                curves.push(series(
                    &format!("G_Rc = {g}"),
                    pts,
                    PALETTE[k % PALETTE.len()],
                    true,
                ));
            }
        }
        panels.push((name.to_string(), curves));
    }
    let x_label = if inner_only {
        "G_Rc"
    } else {
        "G_Rd (0 = inner loop only)"
    };
    plot_panels(path, title, x_label, &panels, false)
}

/// One curve of [`plot_comparison`]: a label and a time window `[t0, t1)` of a run's
/// trace, drawn against the time since `t0`.
#[derive(Debug, Clone)]
pub struct ComparisonCase<'a> {
    /// Legend label, e.g. "SPSHI δ = 0.3 s, p = 0.4".
    pub label: String,
    /// The run's trace.
    pub trace: &'a Trace,
    /// Window start \[s\].
    pub t0_s: f64,
    /// Window end \[s\].
    pub t1_s: f64,
}

/// Cart displacement \[mm\] and total control voltage \[V\] of several protocol
/// segments overlaid on a common time axis (Fig. 3.14: the best dual-loop cases
/// against the inner loop only).
///
/// # Errors
/// [`Error::Plot`] from the backend or a bad extension; [`Error::InvalidArgument`] for
/// no cases or an empty window.
pub fn plot_comparison(
    path: &Path,
    title: &str,
    cases: &[ComparisonCase<'_>],
) -> Result<(), Error> {
    if cases.is_empty() {
        return Err(Error::InvalidArgument {
            what: "no case to compare".into(),
        });
    }
    let window = |c: &ComparisonCase<'_>, v: &[f64], scale: f64| -> Vec<(f64, f64)> {
        c.trace
            .t_s
            .iter()
            .zip(v)
            .filter(|(t, _)| **t >= c.t0_s && **t < c.t1_s)
            .map(|(t, y)| (t - c.t0_s, y * scale))
            .collect()
    };
    let (mut xs, mut us) = (Vec::new(), Vec::new());
    for (k, c) in cases.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let x = window(c, &c.trace.x_m, 1e3);
        if x.is_empty() {
            return Err(Error::InvalidArgument {
                what: format!("no trace samples in [{}, {}) s", c.t0_s, c.t1_s),
            });
        }
        xs.push(series(&c.label, x, color, false));
        us.push(series(&c.label, window(c, &c.trace.u_v, 1.0), color, false));
    }
    let panels = vec![
        ("(a) cart displacement [mm]".to_string(), xs),
        ("(b) control voltage u [V]".to_string(), us),
    ];
    plot_panels(path, title, "time in segment [s]", &panels, false)
}
