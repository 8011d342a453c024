//! Stage 3: where each emitter sits on the panorama.
//!
//! # Method
//! The baseline's effect averaged over the canopy band is the along-row
//! wetting pattern. Each emitter is searched within
//! [`ClassifierConfig::position_search_ft`] of its manifest column for the
//! best match (zero-mean correlation) with one unit's wetting profile; a
//! robust line through all found positions then fixes the row's scale and
//! offset (the stitch's residual error), and each emitter may sit at most
//! [`ClassifierConfig::position_refine_ft`] off that line.

use ndarray::Array2;
use orchard_common::stats::{Quantile::NearestRank, median};

use super::band::Band;
use super::filters::robust_line;
use super::{ClassifierConfig, RowInput, ZoneGeometry, wetting_profile};

/// Every this many rows of the band are averaged into the along-row pattern
/// (neighbouring rows are smoothed together already): a cost choice.
const ALONG_ROW_ROW_STEP: usize = 2;
/// Fewest found emitters for a fitted row line (fewer: manifest scale, fitted offset).
const MIN_LINE_EMITTERS: usize = 3;
/// Iterations of the robust (Tukey) row-line fit.
const LINE_FIT_ITERATIONS: usize = 10;
/// A fitted scale further than this (relative) from the manifest's is
/// implausible and is replaced by the manifest scale.
const MAX_SCALE_ERROR: f64 = 0.15;
/// A fitted scale further than this (relative) from the manifest's gets a
/// warning (a wrong `standoff_ft`).
const WARN_SCALE_ERROR: f64 = 0.03;

/// The emitters' panorama columns.
#[derive(Debug, Clone)]
pub(super) struct EmitterColumns {
    /// Column of each manifest emitter, in emitter order.
    pub x_px: Vec<f64>,
    /// Why the found spacing is doubtful, if it is.
    pub warning: Option<String>,
}

impl EmitterColumns {
    /// Finds the emitters of `input` on the baseline's smoothed,
    /// water-positive effect `eb` within the canopy `band`.
    pub fn locate(
        input: &RowInput<'_>,
        eb: &Array2<f32>,
        band: &Band,
        geo: ZoneGeometry,
        cfg: &ClassifierConfig,
    ) -> Self {
        let fpp = input.ft_per_px;
        let along = along_row_pattern(eb, band.rows_px());
        let template = unit_template(geo, fpp);
        let search = (cfg.position_search_ft / fpp).round() as i64;
        let found: Vec<Option<f64>> = input
            .nominal_columns()
            .iter()
            .map(|&xn| best_match(&along, &template, xn, search))
            .collect();
        let pairs: Vec<(f64, f64)> = input
            .emitters
            .iter()
            .zip(&found)
            .filter_map(|(e, f)| f.map(|x| (e.position_ft, x)))
            .collect();
        let (line, warning) = row_line(input, &pairs);
        let refine = cfg.position_refine_ft / fpp;
        let x_px = input
            .emitters
            .iter()
            .zip(&found)
            .map(|(e, f)| {
                let on_line = line.intercept + line.slope * e.position_ft;
                match f {
                    Some(x) => on_line + (x - on_line).clamp(-refine, refine),
                    None => on_line,
                }
            })
            .collect();
        Self { x_px, warning }
    }
}

/// Mean of the finite values of `eb` in each column over every
/// [`ALONG_ROW_ROW_STEP`]-th row of `rows` (NaN where none).
fn along_row_pattern(eb: &Array2<f32>, rows: (usize, usize)) -> Vec<f64> {
    let (y_lo, y_hi) = rows;
    (0..eb.ncols())
        .map(|x| {
            let (mut sum, mut n) = (0.0, 0usize);
            for y in (y_lo..y_hi).step_by(ALONG_ROW_ROW_STEP) {
                let v = eb[(y, x)];
                if v.is_finite() {
                    sum += f64::from(v);
                    n += 1;
                }
            }
            if n > 0 { sum / n as f64 } else { f64::NAN }
        })
        .collect()
}

/// One unit's wetting profile over one spacing, centred (`2 half + 1` samples).
struct Template {
    /// The profile's samples.
    values: Vec<f64>,
    /// Their mean (subtracted: the match is a zero-mean correlation).
    mean: f64,
    /// Samples on each side of the centre.
    half: i64,
}

/// The wetting profile of one unit of `geo` at `fpp` feet per pixel.
fn unit_template(geo: ZoneGeometry, fpp: f64) -> Template {
    let half = (0.5 * geo.spacing_ft / fpp).round() as i64;
    let values: Vec<f64> = (-half..=half)
        .map(|k| wetting_profile((k as f64 * fpp).abs() / geo.profile_width_ft))
        .collect();
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    Template { values, mean, half }
}

/// The column within `search` of `nominal` where `along` best matches the
/// template, `None` when no placement has more than half its samples finite.
fn best_match(along: &[f64], t: &Template, nominal: f64, search: i64) -> Option<f64> {
    let w = along.len() as i64;
    let mut best_score = f64::MIN;
    let mut best_x = None;
    for dx in -search..=search {
        let c = nominal.round() as i64 + dx;
        let (mut sc, mut n) = (0.0, 0usize);
        for (k, tv) in t.values.iter().enumerate() {
            let x = c - t.half + k as i64;
            if x < 0 || x >= w {
                continue;
            }
            let v = along[x as usize];
            if v.is_finite() {
                sc += v * (tv - t.mean);
                n += 1;
            }
        }
        if n * 2 > t.values.len() && sc > best_score {
            best_score = sc;
            best_x = Some(c as f64);
        }
    }
    best_x
}

/// Panorama column as a line of the row position: `slope * ft + intercept`.
#[derive(Debug, Clone, Copy)]
struct RowLine {
    slope: f64,
    intercept: f64,
}

/// The row line through the found `(position_ft, column)` pairs, and a
/// warning when its scale is off the manifest's; the manifest scale with a
/// fitted offset when the fit is impossible or implausible.
fn row_line(input: &RowInput<'_>, pairs: &[(f64, f64)]) -> (RowLine, Option<String>) {
    let fpp = input.ft_per_px;
    let fit = if pairs.len() >= MIN_LINE_EMITTERS {
        let (px, xx): (Vec<f64>, Vec<f64>) = pairs.iter().copied().unzip();
        robust_line(&px, &xx, (1.0 / fpp, input.x0_px), LINE_FIT_ITERATIONS)
    } else {
        None
    };
    match fit {
        Some(f) if (f.slope * fpp - 1.0).abs() < MAX_SCALE_ERROR => {
            let warning = ((f.slope * fpp - 1.0).abs() > WARN_SCALE_ERROR).then(|| {
                format!(
                    "emitters sit {:+.1} % off the manifest spacing: check standoff_ft",
                    (f.slope * fpp - 1.0) * 100.0
                )
            });
            (
                RowLine {
                    slope: f.slope,
                    intercept: f.intercept,
                },
                warning,
            )
        }
        _ => {
            // Too few emitters or an implausible fit: keep the manifest scale, fit the offset.
            let mut offs: Vec<f64> = pairs
                .iter()
                .map(|(p, x)| x - (input.x0_px + p / fpp))
                .collect();
            (
                RowLine {
                    slope: 1.0 / fpp,
                    intercept: input.x0_px + median(&mut offs, NearestRank).unwrap_or(0.0),
                },
                None,
            )
        }
    }
}
