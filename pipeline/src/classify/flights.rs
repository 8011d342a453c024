//! End-to-end check of the classifier on rendered flights (`#[ignore]`d: it
//! needs flights rendered by `orchard dataset render`, see
//! `pipeline/README.md`, "No clear run").
//!
//! `ORCHARD_FLIGHTS` lists flight folders (whitespace separated); each goes
//! through [`crate::inspect::inspect_manifest`] (what `orchard inspect`
//! runs), is scored with [`orchard_datasets::eval::evaluate`], and the figures are
//! printed per scenario and pooled. Every row of a flight without a clear run
//! must carry the "no clear run" warning. For tuning, `ORCHARD_CACHED=1`
//! stitches and registers each flight once (cached as `cache-*.tif` next to
//! it) and re-runs only the classifier; `ORCHARD_DROP_CLEAR=1` (cached mode)
//! withholds a flight's clear run; `ORCHARD_VERBOSE=1` prints the mistakes.

use std::path::Path;

use ndarray::Array2;
use orchard_formats::{Manifest, Report, ReportRow, Truth};

use super::*;
use crate::geometry::RowGeometry;
use crate::inspect::to_array;
use crate::panorama::Panorama;
use crate::register::{RegisterConfig, register};
use crate::stitch::{StitchConfig, stitch_video};
use orchard_datasets::eval::{Evaluation, evaluate};

/// Registered (inspection, baseline, clear) panoramas and the row geometry of
/// the flight's first row, from the cache or stitched and registered now.
type Prepared = (Array2<f32>, Array2<f32>, Option<Array2<f32>>, f64, f64);

fn prepare(dir: &Path, manifest: &Manifest) -> Result<Prepared, Error> {
    let (ci, cb, cc, cg) = (
        dir.join("cache-inspection.tif"),
        dir.join("cache-baseline.tif"),
        dir.join("cache-clear.tif"),
        dir.join("cache-geometry.txt"),
    );
    let row = &manifest.rows[0];
    if let Ok(text) = std::fs::read_to_string(&cg) {
        let v: Vec<f64> = text
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
        let clear = if row.clear.is_some() {
            Some(to_array(&Panorama::read_tiff(&cc)?)?)
        } else {
            None
        };
        return Ok((
            to_array(&Panorama::read_tiff(&ci)?)?,
            to_array(&Panorama::read_tiff(&cb)?)?,
            clear,
            v[0],
            v[1],
        ));
    }
    let path = dir.join("flight.toml");
    let cfg = StitchConfig {
        direction: row.direction,
        ..StitchConfig::default()
    };
    let run = |video: &Path| stitch_video(Manifest::resolve(&path, video), &cfg, &|_, _| {});
    let insp = run(&row.inspection)?;
    let base = run(&row.baseline)?;
    let geo = RowGeometry::new(
        row.standoff_ft,
        manifest.camera.hfov_deg,
        insp.width,
        insp.first_centre_x_px(),
        row.start_ft,
    )?;
    let reg = register(&base.panorama, &insp.panorama, &RegisterConfig::default())?;
    let baseline = reg.resample(&base.panorama);
    let clear = match &row.clear {
        Some(c) => {
            let cl = run(c)?;
            let reg_c = register(&cl.panorama, &insp.panorama, &RegisterConfig::default())?;
            let p = reg_c.resample(&cl.panorama);
            p.write_tiff(&cc)?;
            Some(to_array(&p)?)
        }
        None => None,
    };
    insp.panorama.write_tiff(&ci)?;
    baseline.write_tiff(&cb)?;
    std::fs::write(&cg, format!("{} {}\n", geo.ft_per_px, geo.x0_px))?;
    Ok((
        to_array(&insp.panorama)?,
        to_array(&baseline)?,
        clear,
        geo.ft_per_px,
        geo.x0_px,
    ))
}

/// Classifies the flight in `dir` as `orchard inspect` would (one row) and scores it.
pub(crate) fn evaluate_flight(dir: &Path, drop_clear: bool) -> Result<(Evaluation, Report), Error> {
    let manifest = Manifest::load(&dir.join("flight.toml")).map_err(Error::Format)?;
    let truth = Truth::load(&dir.join("truth.json")).map_err(Error::Format)?;
    let row = &manifest.rows[0];
    let emitters = row.emitter_positions();
    let (insp, base, clear, fpp, x0) = prepare(dir, &manifest)?;
    let input = RowInput {
        id: &row.id,
        kind: row.emitter,
        emitters: &emitters,
        inspection: insp.view(),
        baseline: base.view(),
        clear: if drop_clear {
            None
        } else {
            clear.as_ref().map(|c| c.view())
        },
        ft_per_px: fpp,
        x0_px: x0,
        palette: manifest.camera.palette,
    };
    let (rows, polarity) = match row_effects(&input) {
        Ok(fx) => {
            let polarity = fx.polarity.polarity;
            match classify_row(&input, &fx, polarity, &ClassifierConfig::default()) {
                Ok(c) => {
                    if std::env::var("ORCHARD_GUSHER_STATS").is_ok() {
                        let mut pk: Vec<f64> = c.features.iter().map(|f| f.excess_peak).collect();
                        let typical = orchard_common::stats::median(
                            &mut pk,
                            orchard_common::stats::Quantile::NearestRank,
                        )
                        .unwrap_or(0.0);
                        for (t, f) in truth.rows[0].emitters.iter().zip(&c.features) {
                            println!(
                                "GS {} {} {:?} {:.3} {:.3}",
                                dir.display(),
                                t.id,
                                t.status,
                                f.excess_peak,
                                f.excess_peak / typical.max(1e-9)
                            );
                        }
                    }
                    if std::env::var("ORCHARD_VERBOSE").is_ok() {
                        let truth_row = &truth.rows[0];
                        for ((t, r), f) in
                            truth_row.emitters.iter().zip(&c.emitters).zip(&c.features)
                        {
                            if t.status != r.status
                                || t.zone != r.zone
                                || std::env::var("ORCHARD_ALL").is_ok()
                            {
                                println!("  {} {f:?}", t.id);
                            }
                        }
                    }
                    (
                        ReportRow {
                            emitters: c.emitters,
                            warnings: c.warnings,
                            verdict: c.verdict,
                            verdict_reason: c.verdict_reason,
                            ..ReportRow::failed(&row.id, String::new())
                        },
                        polarity,
                    )
                }
                Err(e) => (failed(&row.id, e), polarity),
            }
        }
        Err(e) => (failed(&row.id, e), SprayPolarity::Cooling),
    };
    let report = Report {
        tool: "test".into(),
        manifest: "flight.toml".into(),
        spray_polarity: polarity,
        rows: vec![rows],
        flown_at: None,
        weather: None,
    };
    Ok((evaluate(&truth, &report), report))
}

fn failed(id: &str, e: Error) -> ReportRow {
    ReportRow::failed(id, e.to_string())
}

/// The flight in `dir` through [`crate::inspect::inspect_manifest`] (the
/// `orchard inspect` path, no cache), scored.
fn evaluate_flight_inspect(dir: &Path) -> Result<(Evaluation, Report), Error> {
    let truth = Truth::load(&dir.join("truth.json")).map_err(Error::Format)?;
    let out = crate::inspect::inspect_manifest(
        &dir.join("flight.toml"),
        &crate::inspect::InspectConfig::default(),
        &orchard_common::NoProgress,
    )?;
    Ok((evaluate(&truth, &out.report), out.report))
}

#[test]
#[ignore = "needs rendered flights in ORCHARD_FLIGHTS (see pipeline/README.md, No clear run)"]
fn rendered_flights_without_clear_run() -> Result<(), Error> {
    let dirs = std::env::var("ORCHARD_FLIGHTS").unwrap_or_default();
    let drop_clear = std::env::var("ORCHARD_DROP_CLEAR").is_ok();
    let verbose = std::env::var("ORCHARD_VERBOSE").is_ok();
    let mut by_scenario: std::collections::BTreeMap<String, Vec<Evaluation>> = Default::default();
    for d in dirs.split_whitespace() {
        let (e, report) = if std::env::var("ORCHARD_CACHED").is_ok() || drop_clear {
            evaluate_flight(Path::new(d), drop_clear)?
        } else {
            evaluate_flight_inspect(Path::new(d))?
        };
        let mistakes: Vec<String> = if verbose {
            let truth = Truth::load(&Path::new(d).join("truth.json")).map_err(Error::Format)?;
            truth.rows[0]
                .emitters
                .iter()
                .zip(&report.rows[0].emitters)
                .filter(|(t, r)| t.status != r.status || t.zone != r.zone)
                .map(|(t, r)| {
                    format!(
                        "{} {:?}/{:?}->{:?}/{:?}",
                        t.id, t.status, t.zone, r.status, r.zone
                    )
                })
                .collect()
        } else {
            Vec::new()
        };
        let corr = report.rows[0]
            .warnings
            .iter()
            .find_map(|w| w.split("pattern correlation ").nth(1))
            .map(|t| t.chars().take(4).collect::<String>())
            .unwrap_or_default();
        println!(
            "{d}: F1 {:.2} polarity {} failed {:?} clean alarms {} corr {corr} {mistakes:?}",
            e.any_fault.f1, e.polarity_correct, e.failed_rows, e.clean_row_false_alarms
        );
        // Every row of a flight without a clear run says so.
        if input_lacks_clear(d, drop_clear)? && e.failed_rows.is_empty() {
            assert!(
                report.rows[0]
                    .warnings
                    .iter()
                    .any(|w| w.starts_with("no clear run")),
                "{d}: {:?}",
                report.rows[0].warnings
            );
        }
        by_scenario.entry(e.scenario.clone()).or_default().push(e);
    }
    let mut all = Vec::new();
    for (name, evs) in &by_scenario {
        if let Some(p) = Evaluation::pooled(evs) {
            println!("== {name} ({} flights)\n{}", evs.len(), p.to_text());
        }
        all.extend(evs.iter().cloned());
    }
    if let Some(p) = Evaluation::pooled(&all) {
        println!("== all ({} flights)\n{}", all.len(), p.to_text());
    }
    Ok(())
}

fn input_lacks_clear(dir: &str, drop_clear: bool) -> Result<bool, Error> {
    let m = Manifest::load(&Path::new(dir).join("flight.toml")).map_err(Error::Format)?;
    Ok(drop_clear || m.rows[0].clear.is_none())
}
