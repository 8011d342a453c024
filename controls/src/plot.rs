//! Figures of chapter 2 with plotters, PNG or SVG by file extension: feasible
//! regions (Figs. 2.2, 2.4, 3.6, 4.7), pole-zero maps (Fig. 2.3), signals
//! (Figs. 2.6, 2.7, 2.9) and line charts (Fig. 2.10).

use std::path::Path;

use num_complex::Complex64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::Error;
use crate::hold::Hold;
use crate::region::Region;

/// Figure size in pixels.
const SIZE: (u32, u32) = (900, 640);
/// Font family of all text.
const FONT: &str = "sans-serif";

type DrawResult = Result<(), String>;

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Renders with the backend chosen by the extension of `path` (`.png` or `.svg`).
fn render(
    path: &Path,
    size: (u32, u32),
    draw_png: impl FnOnce(DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
    draw_svg: impl FnOnce(DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult,
) -> Result<(), Error> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let plot_err = |message: String| Error::Plot {
        path: path.display().to_string(),
        message,
    };
    match ext.as_deref() {
        Some("png") => {
            draw_png(BitMapBackend::new(path, size).into_drawing_area()).map_err(plot_err)
        }
        Some("svg") => draw_svg(SVGBackend::new(path, size).into_drawing_area()).map_err(plot_err),
        _ => Err(plot_err("the file name must end in .png or .svg".into())),
    }
}

/// The study's colour of each hold.
pub fn hold_color(hold: Hold) -> RGBColor {
    match hold {
        Hold::Zoshi => RGBColor(40, 40, 40),
        Hold::Spshi => RGBColor(31, 119, 180),
        Hold::Ftshi => RGBColor(214, 39, 40),
        Hold::Btshi => RGBColor(44, 160, 44),
    }
}

/// Upper-case label of a hold (`"FTSHI"`).
pub fn hold_label(hold: Hold) -> String {
    hold.name().to_ascii_uppercase()
}

/// Feasible regions as shaded cells (x: sampling period, y: duty cycle), one
/// colour per region; several regions are overlaid (Fig. 2.2 (d), Fig. 2.4).
///
/// # Errors
/// [`Error::Plot`] for a bad extension or a drawing failure; [`Error::InvalidArgument`]
/// for no regions.
pub fn plot_regions(path: &Path, regions: &[Region], title: &str) -> Result<(), Error> {
    if regions.is_empty() {
        return Err(Error::InvalidArgument {
            what: "no region to plot".into(),
        });
    }
    render(
        path,
        SIZE,
        |r| draw_regions(r, regions, None, title),
        |r| draw_regions(r, regions, None, title),
    )
}

/// Distinct colours of [`plot_labelled_regions`] (cycled).
const REGION_PALETTE: [(u8, u8, u8); 6] = [
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (255, 127, 14),
    (148, 103, 189),
    (140, 86, 75),
];

/// [`plot_regions`] with one legend label and a distinct colour per region (e.g.
/// regions of one hold for several gains, Figs. 4.7 / 4.17).
///
/// # Errors
/// As [`plot_regions`]; [`Error::InvalidArgument`] unless there is one label per region.
pub fn plot_labelled_regions(
    path: &Path,
    regions: &[Region],
    labels: &[String],
    title: &str,
) -> Result<(), Error> {
    if regions.is_empty() || labels.len() != regions.len() {
        return Err(Error::InvalidArgument {
            what: format!(
                "{} regions need as many labels, got {}",
                regions.len(),
                labels.len()
            ),
        });
    }
    render(
        path,
        SIZE,
        |r| draw_regions(r, regions, Some(labels), title),
        |r| draw_regions(r, regions, Some(labels), title),
    )
}

fn cell_edges(v: &[f64]) -> Vec<f64> {
    // Cell boundaries halfway between grid points, extended half a step at the ends.
    if v.len() == 1 {
        return vec![v[0] - 0.005, v[0] + 0.005];
    }
    let mut e = Vec::with_capacity(v.len() + 1);
    e.push(v[0] - 0.5 * (v[1] - v[0]));
    for w in v.windows(2) {
        e.push(0.5 * (w[0] + w[1]));
    }
    let n = v.len();
    e.push(v[n - 1] + 0.5 * (v[n - 1] - v[n - 2]));
    e
}

fn draw_regions<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    regions: &[Region],
    labels: Option<&[String]>,
    title: &str,
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for r in regions {
        let xe = cell_edges(&r.period);
        let ye = cell_edges(&r.duty);
        x0 = x0.min(xe[0]);
        x1 = x1.max(xe[xe.len() - 1]);
        y0 = y0.min(ye[0].max(0.0));
        y1 = y1.max(ye[ye.len() - 1]);
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 24))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("sampling period \u{3b4} [s]")
        .y_desc("duty cycle p")
        .axis_desc_style((FONT, 18))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    let alpha = if regions.len() > 1 { 0.35 } else { 0.7 };
    for (k, r) in regions.iter().enumerate() {
        let (color, label) = match labels {
            Some(l) => {
                let c = REGION_PALETTE[k % REGION_PALETTE.len()];
                (RGBColor(c.0, c.1, c.2), l[k].clone())
            }
            None => (hold_color(r.hold), hold_label(r.hold)),
        };
        let xe = cell_edges(&r.period);
        let ye = cell_edges(&r.duty);
        let mut cells = Vec::new();
        for (i, row) in r.feasible.iter().enumerate() {
            // Merge horizontal runs into one rectangle each (fewer SVG elements).
            let mut j = 0;
            while j < row.len() {
                if row[j] {
                    let start = j;
                    while j < row.len() && row[j] {
                        j += 1;
                    }
                    cells.push(Rectangle::new(
                        [(xe[start], ye[i]), (xe[j], ye[i + 1])],
                        color.mix(alpha).filled(),
                    ));
                } else {
                    j += 1;
                }
            }
        }
        chart
            .draw_series(cells)
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 6), (x + 16, y + 6)], color.mix(alpha).filled())
            });
        // Refined lower boundary.
        let boundary: Vec<(f64, f64)> = r
            .smallest_period_by_duty
            .iter()
            .zip(&r.duty)
            .filter_map(|(d, &p)| d.map(|d| (d, p)))
            .collect();
        chart
            .draw_series(LineSeries::new(boundary, color.stroke_width(2)))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 16))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// One set of zeros on a pole-zero map.
#[derive(Debug, Clone)]
pub struct ZeroSet {
    /// Legend label.
    pub label: String,
    /// Zeros in the z plane.
    pub zeros: Vec<Complex64>,
    /// The hold (colour and marker).
    pub hold: Hold,
}

/// Pole-zero map in the z plane with the unit circle (Fig. 2.3): poles as
/// crosses; zeros as circles (SPSHI), triangles (FTSHI), squares (BTSHI) and
/// stars (ZOSHI).
///
/// # Errors
/// [`Error::Plot`].
pub fn plot_pole_zero(
    path: &Path,
    poles: &[Complex64],
    zeros: &[ZeroSet],
    title: &str,
) -> Result<(), Error> {
    render(
        path,
        (720, 680),
        |r| draw_pz(r, poles, zeros, title),
        |r| draw_pz(r, poles, zeros, title),
    )
}

fn draw_pz<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    poles: &[Complex64],
    zeros: &[ZeroSet],
    title: &str,
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let extent = poles
        .iter()
        .chain(zeros.iter().flat_map(|z| z.zeros.iter()))
        .fold(1.2_f64, |m, z| {
            m.max(z.re.abs() * 1.1).max(z.im.abs() * 1.1)
        });
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(-extent..extent, -extent..extent)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("Re z")
        .y_desc("Im z")
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(err)?;
    let circle: Vec<(f64, f64)> = (0..=360)
        .map(|k| {
            let t = (k as f64).to_radians();
            (t.cos(), t.sin())
        })
        .collect();
    chart
        .draw_series(LineSeries::new(circle, BLACK.mix(0.6)))
        .map_err(err)?;
    chart
        .draw_series(
            poles
                .iter()
                .map(|p| Cross::new((p.re, p.im), 7, BLACK.stroke_width(2))),
        )
        .map_err(err)?
        .label("poles")
        .legend(|(x, y)| Cross::new((x + 8, y), 6, BLACK.stroke_width(2)));
    for set in zeros {
        let color = hold_color(set.hold);
        let pts: Vec<(f64, f64)> = set.zeros.iter().map(|z| (z.re, z.im)).collect();
        let style = color.stroke_width(2);
        let label = set.label.clone();
        match set.hold {
            Hold::Spshi => {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 6, style)))
                    .map_err(err)?
                    .label(label)
                    .legend(move |(x, y)| Circle::new((x + 8, y), 5, style));
            }
            Hold::Ftshi => {
                chart
                    .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 7, style)))
                    .map_err(err)?
                    .label(label)
                    .legend(move |(x, y)| TriangleMarker::new((x + 8, y), 6, style));
            }
            Hold::Btshi => {
                chart
                    .draw_series(
                        pts.iter().map(|&p| {
                            EmptyElement::at(p) + Rectangle::new([(-5, -5), (5, 5)], style)
                        }),
                    )
                    .map_err(err)?
                    .label(label)
                    .legend(move |(x, y)| Rectangle::new([(x + 3, y - 5), (x + 13, y + 5)], style));
            }
            Hold::Zoshi => {
                chart
                    .draw_series(pts.iter().map(|&p| {
                        EmptyElement::at(p) + Polygon::new(star_points(7.0), color.filled())
                    }))
                    .map_err(err)?
                    .label(label)
                    .legend(move |(x, y)| {
                        EmptyElement::at((x + 8, y))
                            + Polygon::new(star_points(6.0), color.filled())
                    });
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 15))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// A five-pointed star (pentagram) around the origin, in pixels.
fn star_points(radius: f64) -> Vec<(i32, i32)> {
    (0..10)
        .map(|k| {
            let r = if k % 2 == 0 { radius } else { radius * 0.45 };
            let t = std::f64::consts::PI * (k as f64 / 5.0) - std::f64::consts::FRAC_PI_2;
            ((r * t.cos()).round() as i32, (r * t.sin()).round() as i32)
        })
        .collect()
}

/// One curve of a line chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// RGB colour.
    pub color: (u8, u8, u8),
    /// Dashed line (drawn as markers at every point when true).
    pub markers: bool,
}

/// Stacked panels of curves sharing the x axis (Figs. 2.6, 2.7, 2.9), or one
/// panel (Fig. 2.10 with `log_x`).
///
/// # Errors
/// [`Error::Plot`]; [`Error::InvalidArgument`] for no panels.
pub fn plot_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[(String, Vec<Series>)],
    log_x: bool,
) -> Result<(), Error> {
    if panels.is_empty() {
        return Err(Error::InvalidArgument {
            what: "no panel to plot".into(),
        });
    }
    let height = (220 * panels.len() as u32).clamp(480, 1400);
    let size = (1000, height);
    render(
        path,
        size,
        |r| draw_panels(r, title, x_label, panels, log_x),
        |r| draw_panels(r, title, x_label, panels, log_x),
    )
}

fn bounds(series: &[Series]) -> (f64, f64, f64, f64) {
    let mut b = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
            }
        }
    }
    if !b.0.is_finite() {
        return (0.0, 1.0, 0.0, 1.0);
    }
    if b.1 <= b.0 {
        b.1 = b.0 + 1.0;
    }
    let pad = ((b.3 - b.2) * 0.08).max(1e-9);
    (b.0, b.1, b.2 - pad, b.3 + pad)
}

/// A tick label with as many decimals as the axis range needs, and no "-0.0".
fn tick_label(v: f64, range: f64) -> String {
    let decimals = if range > 0.0 && range.is_finite() {
        (1.0 - range.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        1
    };
    let text = format!("{v:.decimals$}");
    if text.parse::<f64>().is_ok_and(|x| x == 0.0) {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    panels: &[(String, Vec<Series>)],
    log_x: bool,
) -> DrawResult {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, (FONT, 24)).map_err(err)?;
    let areas = root.split_evenly((panels.len(), 1));
    for (k, (area, (name, series))) in areas.iter().zip(panels).enumerate() {
        let (x0, x1, y0, y1) = bounds(series);
        let last = k + 1 == panels.len();
        let mut builder = ChartBuilder::on(area);
        builder
            .caption(name, (FONT, 17))
            .margin(8)
            .margin_right(22)
            .x_label_area_size(if last { 42 } else { 22 })
            .y_label_area_size(64);
        macro_rules! finish {
            ($chart:expr) => {{
                let mut chart = $chart;
                let mut mesh = chart.configure_mesh();
                let y_fmt = |v: &f64| tick_label(*v, y1 - y0);
                mesh.axis_desc_style((FONT, 15))
                    .light_line_style(WHITE.mix(0.0))
                    .y_label_formatter(&y_fmt);
                if last {
                    mesh.x_desc(x_label);
                }
                mesh.draw().map_err(err)?;
                for s in series {
                    let c = RGBColor(s.color.0, s.color.1, s.color.2);
                    // One path per segment: plotters joins the segments of a thick
                    // polyline with miters, which at the acute corners of the hold
                    // waveforms (vertical edge, then a steep ramp back) leave stray
                    // spikes and broken edges.
                    let drawn = chart
                        .draw_series(
                            s.points
                                .windows(2)
                                .map(|w| PathElement::new(vec![w[0], w[1]], c.stroke_width(2))),
                        )
                        .map_err(err)?;
                    drawn.label(s.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    });
                    if s.markers {
                        chart
                            .draw_series(s.points.iter().map(|&p| Circle::new(p, 4, c.filled())))
                            .map_err(err)?;
                    }
                }
                if series.iter().any(|s| !s.label.is_empty()) {
                    chart
                        .configure_series_labels()
                        .position(SeriesLabelPosition::UpperRight)
                        .background_style(WHITE.mix(0.85))
                        .border_style(BLACK)
                        .label_font((FONT, 13))
                        .draw()
                        .map_err(err)?;
                }
            }};
        }
        if log_x {
            let lo = x0.max(1e-12);
            finish!(
                builder
                    .build_cartesian_2d((lo..x1.max(lo * 10.0)).log_scale(), y0..y1)
                    .map_err(err)?
            );
        } else {
            finish!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?);
        }
    }
    root.present().map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::region::{Grid, RegionConfig, feasible_region};

    #[test]
    fn region_png_and_svg_are_written() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let sys = crate::parse::parse_tf("6(1-s)/((s+2)(s+3))")?.to_ss()?;
        let r = feasible_region(
            &sys,
            &RegionConfig::new(
                Hold::Ftshi,
                Grid::new(0.05, 1.0, 20),
                Grid::new(0.2, 2.0, 30),
            ),
        )?;
        for name in ["r.png", "r.svg"] {
            let p = dir.path().join(name);
            plot_regions(&p, std::slice::from_ref(&r), "test")?;
            assert!(std::fs::metadata(&p)?.len() > 1000);
        }
        assert!(matches!(
            plot_regions(&dir.path().join("r.jpg"), &[r], "x"),
            Err(Error::Plot { .. })
        ));
        Ok(())
    }
}
