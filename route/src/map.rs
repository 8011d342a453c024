//! Map plot of a plan (rows, sortie paths, filmed legs, home) with plotters.

use std::path::Path;

use plotters::prelude::*;

use crate::Error;
use crate::model::{Orchard, Xy};
use crate::plan::Plan;

/// Colours cycled over sorties.
const SORTIE_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];
/// Image size (px).
const SIZE_PX: (u32, u32) = (1000, 800);

/// Draws the plan to `path`: SVG when it ends in `.svg`, PNG otherwise.
///
/// # Errors
/// [`Error::Plot`] when drawing or writing fails.
pub fn draw_map(plan: &Plan, orchard: &Orchard, path: &Path) -> Result<(), Error> {
    let svg = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if svg {
        let root = SVGBackend::new(path, SIZE_PX).into_drawing_area();
        draw(plan, orchard, root)
    } else {
        let root = BitMapBackend::new(path, SIZE_PX).into_drawing_area();
        draw(plan, orchard, root)
    }
}

fn draw<DB: DrawingBackend>(
    plan: &Plan,
    orchard: &Orchard,
    root: DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), Error> {
    let e = |x: &dyn std::fmt::Display| Error::Plot(x.to_string());
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut pts: Vec<Xy> = vec![Xy::default()];
    for r in &orchard.rows {
        pts.push(r.start);
        pts.push(r.end);
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &pts {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    // Equal scale on both axes, with a margin.
    let span = (x1 - x0).max(y1 - y0).max(10.0) * 1.1;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let aspect = f64::from(SIZE_PX.1) / f64::from(SIZE_PX.0);
    let (hx, hy) = (span / 2.0, span / 2.0 * aspect.max(0.5));
    let (hx, hy) = if hy < span / 2.0 {
        (span / 2.0 / aspect, span / 2.0)
    } else {
        (hx, hy)
    };
    let title = format!(
        "{} plan: {} sorties, wind {} m/s",
        match plan.mode {
            crate::plan::PlanMode::Coverage => "coverage",
            crate::plan::PlanMode::Targeted => "targeted",
        },
        plan.sorties.len(),
        plan.flight.wind_mps
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((cx - hx)..(cx + hx), (cy - hy)..(cy + hy))
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("ft east of home")
        .y_desc("ft north of home")
        .light_line_style(WHITE)
        .draw()
        .map_err(|x| e(&x))?;
    chart
        .draw_series(orchard.rows.iter().map(|r| {
            PathElement::new(
                vec![(r.start.x, r.start.y), (r.end.x, r.end.y)],
                RGBColor(190, 190, 190).stroke_width(2),
            )
        }))
        .map_err(|x| e(&x))?;
    for s in &plan.sorties {
        let c = SORTIE_COLOURS[(s.index - 1) % SORTIE_COLOURS.len()];
        let mut path = vec![(0.0, 0.0)];
        for l in &s.legs {
            path.push((l.entry.x, l.entry.y));
            path.push((l.exit.x, l.exit.y));
        }
        path.push((0.0, 0.0));
        chart
            .draw_series(std::iter::once(PathElement::new(
                path,
                c.mix(0.5).stroke_width(1),
            )))
            .map_err(|x| e(&x))?
            .label(format!("sortie {} ({:.0} s)", s.index, s.flight_time_s))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
        chart
            .draw_series(s.legs.iter().map(|l| {
                PathElement::new(
                    vec![(l.entry.x, l.entry.y), (l.exit.x, l.exit.y)],
                    c.stroke_width(4),
                )
            }))
            .map_err(|x| e(&x))?;
        chart
            .draw_series(
                s.legs
                    .iter()
                    .map(|l| Circle::new((l.entry.x, l.entry.y), 4, c.filled())),
            )
            .map_err(|x| e(&x))?;
    }
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (0.0, 0.0),
            9,
            RED.filled(),
        )))
        .map_err(|x| e(&x))?
        .label("home")
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, RED.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
