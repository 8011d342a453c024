//! A whole flight, manifest to report: stitch every run of every row,
//! register the clear and baseline panoramas into the inspection frame, read
//! the flight's spray polarity, classify every emitter, write the report.
//!
//! A row that fails (a missing video, a stitch that cannot be placed) is
//! reported with `emitters: []` and the reason in its `warnings`; the other
//! rows go on. Only a manifest that cannot be read fails the whole flight.
//! Input files are only read; outputs go to the report folder, atomically.
//!
//! # Example
//! ```no_run
//! use orchard_pipeline::inspect::{inspect_to_dir, InspectConfig};
//! let report = inspect_to_dir("flight.toml".as_ref(), "out".as_ref(), &InspectConfig::default(), &|_| {})?;
//! println!("{} rows, polarity {:?}", report.rows.len(), report.spray_polarity);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::path::Path;

use ndarray::Array2;
use orchard_formats::{Manifest, Report, ReportRow, RowSpec, SprayPolarity};

use crate::Error;
use crate::classify::{
    ClassifierConfig, EmitterFeatures, PolarityEstimate, RowEffects, RowInput, classify_row,
    flight_polarity, row_effects,
};
use crate::geometry::RowGeometry;
use crate::panorama::Panorama;
use crate::register::{RegisterConfig, register, register_cross_modal};
use crate::report::{RowImages, panorama_ref, write_report};
use crate::stitch::{StitchConfig, StitchResult, stitch_video};

/// Settings of a flight inspection.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct InspectConfig {
    /// Stitcher settings (the flight direction is taken from each row).
    pub stitch: StitchConfig,
    /// Registration of the clear and baseline panoramas onto the inspection.
    pub register: RegisterConfig,
    /// Classifier thresholds.
    pub classifier: ClassifierConfig,
}

/// What is being worked on, for progress display.
#[derive(Debug, Clone, PartialEq)]
pub struct InspectEvent {
    /// Index of the row in the manifest.
    pub row: usize,
    /// Number of rows.
    pub rows: usize,
    /// Row id.
    pub row_id: String,
    /// `"clear"`, `"baseline"`, `"inspection"`, `"rgb"`, `"register"` or `"classify"`.
    pub stage: &'static str,
    /// Frames (or steps) done in this stage.
    pub done: u64,
    /// Frames (or steps) in this stage; 0 when unknown.
    pub total: u64,
}

/// Progress callback of [`inspect_manifest`].
pub type InspectProgress<'a> = &'a (dyn Fn(InspectEvent) + Sync);

/// A flight's report and the images of its processed rows.
#[derive(Debug, Clone)]
pub struct InspectOutput {
    /// The report (FORMATS.md section 2).
    pub report: Report,
    /// `images[i]` belongs to `report.rows[i]`; `None` for a failed row.
    pub images: Vec<Option<RowImages>>,
    /// The classifier's features of each row's emitters (empty for a failed row).
    pub features: Vec<Vec<EmitterFeatures>>,
}

/// The tool string of reports.
pub fn tool_name() -> String {
    format!("orchard {}", env!("CARGO_PKG_VERSION"))
}

/// A panorama as an (rows, columns) array for the classifier.
pub(crate) fn to_array(p: &Panorama) -> Result<Array2<f32>, Error> {
    Array2::from_shape_vec((p.height, p.width), p.data.clone()).map_err(|e| Error::BadPanoramas {
        row: String::new(),
        message: e.to_string(),
    })
}

/// A row whose panoramas are stitched and registered, before classification.
struct Prepared {
    inspection: Array2<f32>,
    baseline: Array2<f32>,
    clear: Option<Array2<f32>>,
    rgb: Option<Array2<f32>>,
    geometry: RowGeometry,
    effects: Option<RowEffects>,
    warnings: Vec<String>,
}

fn prepare_row(
    manifest_path: &Path,
    manifest: &Manifest,
    index: usize,
    row: &RowSpec,
    cfg: &InspectConfig,
    progress: InspectProgress<'_>,
) -> Result<Prepared, String> {
    let rows = manifest.rows.len();
    let mut warnings = Vec::new();
    let stitch_cfg = StitchConfig {
        direction: row.direction,
        ..cfg.stitch.clone()
    };
    let stitch = |video: &Path, stage: &'static str| {
        let path = Manifest::resolve(manifest_path, video);
        let cb = |done: u64, total: u64| {
            progress(InspectEvent {
                row: index,
                rows,
                row_id: row.id.clone(),
                stage,
                done,
                total,
            })
        };
        stitch_video(&path, &stitch_cfg, &cb)
            .map_err(|e| format!("{stage} video {}: {e}", video.display()))
    };
    // The runs are stitched at the same time, each on its own thread: each
    // decode is one sequential stream, so with a thread per video every
    // decode runs while the others wait on their decoders, and the parallel
    // parts of each stitch share the rayon pool (measured on the 300 ft
    // bench row: 8.7-9.3 s against 9.8-10.5 s with the runs as rayon tasks,
    // where one decode waited for a free worker). Peak memory is about the
    // sum of the single stitches.
    let (insp, rgb, base, clear) = std::thread::scope(|scope| {
        let rgb = row.rgb.as_ref().map(|v| scope.spawn(|| stitch(v, "rgb")));
        let base = scope.spawn(|| stitch(&row.baseline, "baseline"));
        let clear = row
            .clear
            .as_ref()
            .map(|c| scope.spawn(|| stitch(c, "clear")));
        let insp = stitch(&row.inspection, "inspection");
        let join = |h: std::thread::ScopedJoinHandle<'_, Result<StitchResult, String>>| {
            h.join()
                .unwrap_or_else(|_| Err("the stitching thread panicked".to_string()))
        };
        (insp, rgb.map(join), join(base), clear.map(join))
    });
    let insp = insp?;
    warnings.extend(
        insp.warnings
            .iter()
            .map(|w| format!("inspection stitch: {w}")),
    );
    let geometry = RowGeometry::new(
        row.standoff_ft,
        manifest.camera.hfov_deg,
        insp.width,
        insp.first_centre_x_px(),
        row.start_ft,
    )
    .map_err(|e| e.to_string())?;
    let base = base?;
    warnings.extend(
        base.warnings
            .iter()
            .map(|w| format!("baseline stitch: {w}")),
    );
    let clear = match clear {
        Some(r) => {
            let r = r?;
            warnings.extend(r.warnings.iter().map(|w| format!("clear stitch: {w}")));
            Some(r)
        }
        None => None,
    };
    let event = |done| {
        progress(InspectEvent {
            row: index,
            rows,
            row_id: row.id.clone(),
            stage: "register",
            done,
            total: 2,
        })
    };
    event(0);
    let fixed = &insp.panorama;
    // Both registrations onto the inspection at once (independent).
    let (reg_b, reg_c) = rayon::join(
        || register(&base.panorama, fixed, &cfg.register),
        || {
            clear
                .as_ref()
                .map(|c| register(&c.panorama, fixed, &cfg.register))
        },
    );
    let reg_b = reg_b.map_err(|e| format!("registering the baseline onto the inspection: {e}"))?;
    warnings.extend(
        reg_b
            .warnings
            .iter()
            .map(|w| format!("baseline registration: {w}")),
    );
    let baseline = to_array(&reg_b.resample(&base.panorama)).map_err(|e| e.to_string())?;
    event(1);
    let clear_arr = match (&clear, reg_c) {
        (Some(c), Some(reg_c)) => {
            let reg_c =
                reg_c.map_err(|e| format!("registering the clear run onto the inspection: {e}"))?;
            warnings.extend(
                reg_c
                    .warnings
                    .iter()
                    .map(|w| format!("clear registration: {w}")),
            );
            Some(to_array(&reg_c.resample(&c.panorama)).map_err(|e| e.to_string())?)
        }
        _ => None,
    };
    // The visible-light pass: registered onto the thermal inspection by its
    // edges; a failure here only costs the picture, not the row.
    let rgb_arr = match rgb {
        None => None,
        Some(Err(e)) => {
            warnings.push(format!("rgb video skipped: {e}"));
            None
        }
        Some(Ok(r)) => {
            warnings.extend(r.warnings.iter().map(|w| format!("rgb stitch: {w}")));
            match register_cross_modal(&r.panorama, fixed, &cfg.register) {
                Ok(reg) => {
                    warnings.extend(
                        reg.warnings
                            .iter()
                            .map(|w| format!("rgb registration: {w}")),
                    );
                    to_array(&reg.resample(&r.panorama)).ok()
                }
                Err(e) => {
                    warnings.push(format!(
                        "rgb panorama not registered onto the inspection: {e}"
                    ));
                    None
                }
            }
        }
    };
    event(2);
    let inspection = to_array(fixed).map_err(|e| e.to_string())?;
    Ok(Prepared {
        inspection,
        baseline,
        clear: clear_arr,
        rgb: rgb_arr,
        geometry,
        effects: None,
        warnings,
    })
}

fn row_input<'a>(
    manifest: &'a Manifest,
    row: &'a RowSpec,
    emitters: &'a [orchard_formats::EmitterSpec],
    p: &'a Prepared,
) -> RowInput<'a> {
    RowInput {
        id: &row.id,
        kind: row.emitter,
        emitters,
        inspection: p.inspection.view(),
        baseline: p.baseline.view(),
        clear: p.clear.as_ref().map(|c| c.view()),
        ft_per_px: p.geometry.ft_per_px,
        x0_px: p.geometry.x0_px,
        palette: manifest.camera.palette,
    }
}

/// Inspects every row of the manifest at `manifest_path`.
///
/// # Errors
/// [`Error::Format`] when the manifest cannot be read or is invalid. Problems
/// of single rows are not errors: they are reported in the row's `warnings`.
pub fn inspect_manifest(
    manifest_path: &Path,
    cfg: &InspectConfig,
    progress: InspectProgress<'_>,
) -> Result<InspectOutput, Error> {
    let manifest = Manifest::load(manifest_path).map_err(Error::Format)?;
    let emitters: Vec<_> = manifest
        .rows
        .iter()
        .map(|r| r.emitter_positions())
        .collect();
    let mut prepared: Vec<Result<Prepared, String>> = manifest
        .rows
        .iter()
        .enumerate()
        .map(|(i, row)| prepare_row(manifest_path, &manifest, i, row, cfg, progress))
        .collect();
    // Normalise each row and read its polarity.
    let mut readings: Vec<PolarityEstimate> = Vec::new();
    for (i, p) in prepared.iter_mut().enumerate() {
        let Ok(prep) = p else { continue };
        let fx = row_effects(&row_input(&manifest, &manifest.rows[i], &emitters[i], prep));
        match fx {
            Ok(fx) => {
                readings.push(fx.polarity);
                prep.effects = Some(fx);
            }
            Err(e) => *p = Err(e.to_string()),
        }
    }
    let mut flight_warnings = Vec::new();
    let polarity = match (flight_polarity(&readings), manifest.weather) {
        (Some(est), Some(w)) => {
            if est.polarity != w.expected_polarity() {
                flight_warnings.push(format!(
                    "the videos show a {} spray but [weather] (air {} F, water {} F) implies {}; using the videos",
                    est.polarity.as_str(),
                    w.air_temp_f,
                    w.water_temp_f,
                    w.expected_polarity().as_str()
                ));
            }
            est.polarity
        }
        (Some(est), None) => est.polarity,
        (None, Some(w)) => w.expected_polarity(),
        (None, None) => SprayPolarity::Cooling,
    };
    for r in &readings {
        if r.polarity != polarity {
            flight_warnings.push(format!(
                "one row looks {} while the flight looks {}",
                r.polarity.as_str(),
                polarity.as_str()
            ));
        }
    }

    let mut rows = Vec::with_capacity(manifest.rows.len());
    let mut images = Vec::with_capacity(manifest.rows.len());
    let mut features = vec![Vec::new(); manifest.rows.len()];
    for (i, (row, p)) in manifest.rows.iter().zip(prepared).enumerate() {
        progress(InspectEvent {
            row: i,
            rows: manifest.rows.len(),
            row_id: row.id.clone(),
            stage: "classify",
            done: 0,
            total: 1,
        });
        let prep = match p {
            Ok(p) => p,
            Err(reason) => {
                rows.push(ReportRow::failed(&row.id, reason));
                images.push(None);
                continue;
            }
        };
        let input = row_input(&manifest, row, &emitters[i], &prep);
        let Some(fx) = prep.effects.as_ref() else {
            rows.push(ReportRow::failed(
                &row.id,
                "no spray effect could be measured".into(),
            ));
            images.push(None);
            continue;
        };
        match classify_row(&input, fx, polarity, &cfg.classifier) {
            Ok(c) => {
                let mut warnings = prep.warnings.clone();
                if i == 0 {
                    warnings.extend(flight_warnings.iter().cloned());
                }
                warnings.extend(c.warnings);
                features[i] = c.features;
                let img = RowImages {
                    inspection: prep.inspection.clone(),
                    baseline: prep.baseline.clone(),
                    clear: prep.clear.clone(),
                    rgb: prep.rgb.clone(),
                    difference: Some(c.difference),
                    marks: c.marks,
                };
                rows.push(ReportRow {
                    id: row.id.clone(),
                    panorama: Some(panorama_ref(
                        &row.id,
                        &img,
                        prep.geometry.ft_per_px,
                        prep.geometry.x0_px,
                    )),
                    emitters: c.emitters,
                    warnings,
                    verdict: c.verdict,
                    verdict_reason: c.verdict_reason,
                    start: None,
                    end: None,
                });
                images.push(Some(img));
            }
            Err(e) => {
                rows.push(ReportRow::failed(&row.id, e.to_string()));
                images.push(None);
            }
        }
    }
    let report = Report {
        tool: tool_name(),
        manifest: manifest_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        spray_polarity: polarity,
        rows,
        flown_at: None,
        weather: manifest.weather,
    };
    Ok(InspectOutput {
        report,
        images,
        features,
    })
}

/// Inspects a flight and writes `report.json`, `report.csv`, `report.html` and
/// the row PNGs into `out_dir`, as one set ([`crate::outdir`]: checked before
/// any work, written to a hidden sibling and renamed into place).
///
/// # Errors
/// [`Error::OutputFolder`] when `out_dir` cannot take the outputs; as
/// [`inspect_manifest`]; [`Error::File`]/[`Error::Image`] when writing fails.
pub fn inspect_to_dir(
    manifest_path: &Path,
    out_dir: &Path,
    cfg: &InspectConfig,
    progress: InspectProgress<'_>,
) -> Result<Report, Error> {
    crate::outdir::check_out_dir(out_dir)?;
    let out = inspect_manifest(manifest_path, cfg, progress)?;
    // Everything goes to a hidden staging folder that is renamed into place at the end.
    let staging = crate::outdir::Staging::new(out_dir)?;
    let out_dir = staging.path();
    write_report(out_dir, &out.report, &out.images)?;
    // The classifier's evidence next to each row's images, for diagnosis.
    for (row, f) in out.report.rows.iter().zip(&out.features) {
        if f.is_empty() {
            continue;
        }
        let text = serde_json::to_string_pretty(f).map_err(|e| Error::Report {
            path: out_dir.join("features.json"),
            message: e.to_string(),
        })?;
        let path = out_dir
            .join(crate::report::row_dir_name(&row.id))
            .join("features.json");
        crate::report::write_atomic(&path, format!("{text}\n").as_bytes())?;
    }
    staging.publish()?;
    Ok(out.report)
}
