//! A whole flight, manifest to report: stitch every run of every row,
//! check that the runs belong together, register the clear and baseline
//! panoramas into the inspection frame, read the flight's spray polarity,
//! classify every emitter, write the report.
//!
//! # Method
//! - **One row at a time.** A row's three runs (clear, baseline, inspection)
//!   are stitched side by side, each on its own thread, each reported as its
//!   own [`Progress::task`]. The row is then checked, registered and
//!   classified, its outputs are handed on (written into the report's staging
//!   folder by [`inspect_to_dir`]) and its panoramas dropped, so a long
//!   manifest needs the memory of one row, and its outputs appear as the rows
//!   finish. The top-level progress counts rows.
//! - **Polarity.** Classification needs the flight's spray polarity, a vote
//!   of every row's own reading ([`flight_polarity`]). A row is classified
//!   with the vote of the rows read so far; when the final vote differs from
//!   the one a row was classified with (rows that disagree, rare), that row is
//!   inspected again with the final polarity, so the report is the same as if
//!   every row had waited for the whole flight.
//! - **Runs that do not belong together** (a video of another row, a
//!   time-reversed or other-way video, another camera or resolution) are
//!   found before any fault is called: first by what the stitches say (frame
//!   size; which way the canopy moves through the image, which is the same
//!   for every run of a row flown the declared way), then by the registration
//!   onto the inspection ([`RunMatch`]: the share of local tiles that
//!   register, the scale between the runs and the residual misalignment,
//!   against [`MIN_MATCHED_TILE_SHARE`], [`MAX_SCALE_DIFFERENCE`] and
//!   [`MAX_RESIDUAL_MEDIAN_PX`]). With three runs the odd one out is named
//!   (when the baseline and the inspection disagree, the clear run decides;
//!   it is registered onto the baseline for that). A baseline or inspection
//!   that does not fit fails the row with that reason; a clear run that does
//!   not fit, or cannot be read, is left out and the row is classified by the
//!   no-clear method, with a warning.
//!
//! A row that fails is reported with `emitters: []` and the reason in its
//! `warnings`; the other rows go on. Only a manifest that cannot be read fails
//! the whole flight. Input files are only read; outputs go to the report
//! folder, as one set ([`crate::outdir`]).
//!
//! # Example
//! ```no_run
//! use orchard_common::NoProgress;
//! use orchard_pipeline::inspect::{inspect_to_dir, InspectConfig};
//! let report = inspect_to_dir("flight.toml".as_ref(), "out".as_ref(), &InspectConfig::default(), &NoProgress)?;
//! println!("{} rows, polarity {:?}", report.rows.len(), report.spray_polarity);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::collections::HashMap;
use std::path::Path;

use ndarray::Array2;
use orchard_common::Progress;
use orchard_formats::{Manifest, Report, ReportRow, RowSpec, SprayPolarity, Weather};
use serde::Serialize;

use crate::Error;
use crate::classify::{
    ClassifierConfig, EmitterFeatures, PolarityEstimate, RowEffects, RowInput, classify_row,
    flight_polarity, row_effects,
};
use crate::geometry::RowGeometry;
use crate::panorama::Panorama;
use crate::register::{RegisterConfig, Registration, register, register_cross_modal};
use crate::report::{
    RowImages, panorama_ref, report_csv, report_html_from_strips, row_dir_name, row_strips_html,
    write_atomic, write_row_images,
};
use crate::stitch::source::{Palette, RadiometryOptions};
use crate::stitch::{Direction, SourceOptions, StitchConfig, StitchResult, Units, stitch_path};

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

/// Two runs of the same row register with at least this share of the local
/// registration tiles ([`Registration::tiles_used`]); below it they are taken
/// for runs of different rows. Set from rendered flights (RELIABILITY.md,
/// "Pipeline runs"; debug build, 36-60 ft rows of the six scenarios): a
/// baseline onto its own row's inspection matched 0.79-0.90 of its tiles, a
/// baseline onto the inspection of another row (another seed) 0.10-0.24.
pub const MIN_MATCHED_TILE_SHARE: f64 = 0.6;

/// As [`MIN_MATCHED_TILE_SHARE`] for a clear run registered onto the
/// sprayed inspection: the spray changes the canopy's look, so fewer tiles
/// register between them (0.45-0.80 on the same six rendered rows, lowest on
/// cold days); a clear video of another row matched 0.09-0.25.
pub const MIN_MATCHED_TILE_SHARE_CLEAR: f64 = 0.35;

/// Two runs of the same row differ in scale ([`crate::register::GlobalModel::scale_x`])
/// by at most this fraction: a standoff change of 4 ft at 20 ft. A larger
/// difference is another camera, lens or resolution, or a very different
/// standoff, which the classifier's geometry does not follow. Runs of the
/// same row measured within 0.002.
pub const MAX_SCALE_DIFFERENCE: f64 = 0.2;

/// Two runs of the same row, once registered, are at most this far apart
/// (median residual misalignment, pixels of a 336x256 camera's panorama; a
/// taller panorama scales it). Runs of the same row came within 0.13-0.76 px;
/// a clear run of another row was 9-13 px off.
pub const MAX_RESIDUAL_MEDIAN_PX: f64 = 2.0;

/// Panorama height the residual limit is stated for, pixels (as in
/// [`crate::register`]).
const REFERENCE_HEIGHT_PX: f64 = 300.0;

/// What the registration of one run onto another says about whether they
/// are runs of the same row; written to `<row>/registration.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMatch {
    /// The run registered (`"baseline"`, `"clear"`).
    pub run: String,
    /// The run it was registered onto (`"inspection"`, `"baseline"`).
    pub onto: String,
    /// Local tiles that registered.
    pub tiles_matched: usize,
    /// Local tiles tried.
    pub tiles_tried: usize,
    /// `tiles_matched / tiles_tried` (0 when none was tried); at least
    /// [`MIN_MATCHED_TILE_SHARE`] ([`MIN_MATCHED_TILE_SHARE_CLEAR`] for a clear run) for runs of one row.
    pub matched_tile_share: f64,
    /// Relative scale between the runs (0 = the same scale).
    pub scale_difference: f64,
    /// Median residual misalignment after registration, pixels.
    pub residual_median_px: f64,
    /// 95th-percentile residual misalignment, pixels.
    pub residual_p95_px: f64,
    /// Why the two are not runs of the same row, when they are not.
    pub problem: Option<String>,
}

impl RunMatch {
    /// The figures of `reg` (`run` registered onto `onto`, panorama `height_px`
    /// high) and their verdict against the limits of this module (a `run`
    /// called `"clear"` is held to [`MIN_MATCHED_TILE_SHARE_CLEAR`]).
    pub fn of(run: &str, onto: &str, reg: &Registration, height_px: usize) -> Self {
        let min_share = if run == "clear" {
            MIN_MATCHED_TILE_SHARE_CLEAR
        } else {
            MIN_MATCHED_TILE_SHARE
        };
        let [matched, tried] = reg.tiles_used;
        let share = if tried > 0 {
            matched as f64 / tried as f64
        } else {
            0.0
        };
        let max_residual_px =
            MAX_RESIDUAL_MEDIAN_PX * (height_px as f64 / REFERENCE_HEIGHT_PX).max(1.0);
        let scale = reg.global.scale_x;
        let problem = if share.is_nan() || share < min_share {
            Some(format!(
                "only {:.0} % of tiles register (need {:.0} %)",
                share * 100.0,
                min_share * 100.0
            ))
        } else if scale.is_nan() || scale.abs() > MAX_SCALE_DIFFERENCE {
            Some(format!(
                "the scales differ by {:.0} % (at most {:.0} %)",
                scale.abs() * 100.0,
                MAX_SCALE_DIFFERENCE * 100.0
            ))
        } else if reg.residual_median_px.is_nan() || reg.residual_median_px > max_residual_px {
            Some(format!(
                "registered, they are still {:.1} px apart (median; at most {:.1} px)",
                reg.residual_median_px, max_residual_px
            ))
        } else {
            None
        };
        RunMatch {
            run: run.into(),
            onto: onto.into(),
            tiles_matched: matched,
            tiles_tried: tried,
            matched_tile_share: share,
            scale_difference: scale,
            residual_median_px: reg.residual_median_px,
            residual_p95_px: reg.residual_p95_px,
            problem,
        }
    }

    /// A registration that failed outright.
    fn failed(run: &str, onto: &str, e: &Error) -> Self {
        RunMatch {
            run: run.into(),
            onto: onto.into(),
            tiles_matched: 0,
            tiles_tried: 0,
            matched_tile_share: 0.0,
            scale_difference: 0.0,
            residual_median_px: f64::NAN,
            residual_p95_px: f64::NAN,
            problem: Some(format!("no part of them registers ({e})")),
        }
    }
}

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

/// One finished row, as handed to the writer.
#[derive(Debug, Clone)]
pub struct RowOutcome {
    /// The row's report entry (its warnings may still gain the flight's own).
    pub row: ReportRow,
    /// Its images (`None` for a failed row).
    pub images: Option<RowImages>,
    /// The classifier's features of its emitters (empty for a failed row).
    pub features: Vec<EmitterFeatures>,
    /// The registration checks of its runs (empty when it failed before them).
    pub matches: Vec<RunMatch>,
    /// What the join to the orchard map measured (`<row>/georef.json`), when geo-referenced.
    pub georef: Option<serde_json::Value>,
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
    warnings: Vec<String>,
    matches: Vec<RunMatch>,
    /// The units of the row's panoramas (every run's).
    units: Units,
}

/// What a video's stitch says about the camera and the way it was flown.
fn shape_of(r: &StitchResult, direction: Direction) -> ([usize; 2], bool) {
    // `mirrored` is "the canopy moved the other way than `direction` implies";
    // every run of a row has the same `direction`, so this is image motion.
    let moving_right = r.mirrored != (direction == Direction::Forward);
    ([r.width, r.height], moving_right)
}

/// Why the run `a` (named `name_a`) cannot be a run of the same row as `b`,
/// judged from the stitches alone, or `None`.
fn shape_problem(
    a: &StitchResult,
    b: &StitchResult,
    name_b: &str,
    direction: Direction,
) -> Option<String> {
    let (size_a, right_a) = shape_of(a, direction);
    let (size_b, right_b) = shape_of(b, direction);
    let way = |right: bool| {
        if right {
            "left to right"
        } else {
            "right to left"
        }
    };
    if size_a != size_b {
        Some(format!(
            "its frames are {}x{}, the {name_b}'s {}x{} (another camera or resolution)",
            size_a[0], size_a[1], size_b[0], size_b[1]
        ))
    } else if right_a != right_b {
        Some(format!(
            "it runs the other way along the row (the canopy moves {} through its frames, {} through the {name_b}'s): \
             a time-reversed video, or one flown the other way",
            way(right_a),
            way(right_b)
        ))
    } else {
        None
    }
}

/// The row-failing message for the run that does not belong.
fn mismatch(run: &str, video: &Path, others: &str, problem: &str) -> String {
    format!(
        "the {run} video {} does not match the {others}: {problem}; check that every video of this row is of this row, \
         flown the same way, with the same camera",
        video.display()
    )
}

/// The frame-reading palette of a manifest palette: both grey palettes read
/// as grey (black-hot is turned over by the classifier), a colour palette as
/// itself (inverted to hotter = brighter).
fn camera_palette(p: orchard_formats::Palette) -> Palette {
    match p {
        orchard_formats::Palette::WhiteHot | orchard_formats::Palette::BlackHot => Palette::Grey,
        orchard_formats::Palette::IronRed => Palette::IronRed,
        orchard_formats::Palette::Rainbow => Palette::Rainbow,
        orchard_formats::Palette::Turbo => Palette::Turbo,
    }
}

fn stitch_warnings(warnings: &mut Vec<String>, run: &str, r: &StitchResult) {
    warnings.extend(r.warnings.iter().map(|w| format!("{run} stitch: {w}")));
}

fn prepare_row(
    manifest_path: &Path,
    manifest: &Manifest,
    plan: &crate::georef::RowPlan,
    cfg: &InspectConfig,
    progress: &dyn Progress,
    matches: &mut Vec<RunMatch>,
) -> Result<Prepared, String> {
    let row = &plan.row;
    let mut warnings = Vec::new();
    let direction = row.direction;
    let stitch_cfg = StitchConfig {
        direction,
        ..cfg.stitch.clone()
    };
    // A run is a video or stills (FORMATS.md 5.1); FLIR stills are converted
    // at the row's standoff; frames in another palette than the manifest's
    // are refused (a mismatch is an error, not a guess).
    let source_opts = SourceOptions {
        radiometry: RadiometryOptions {
            object_distance_m: Some(row.standoff_ft * 0.3048),
            ..RadiometryOptions::default()
        },
        expected_palette: Some(camera_palette(manifest.camera.palette)),
        check_video_palette: true,
    };
    // The visible-light video is colour by nature: its luma is used, no
    // thermal palette is looked for.
    let visible_opts = SourceOptions {
        expected_palette: None,
        check_video_palette: false,
        ..source_opts.clone()
    };
    let stitch = |video: &Path, run: &'static str, opts: &SourceOptions| {
        let path = Manifest::resolve(manifest_path, video);
        let task = progress.task(&format!("row {} {run}", row.id));
        let cb = |done: u64, total: u64| task.update(done, total);
        stitch_path(&path, &stitch_cfg, opts, &cb)
            .map_err(|e| format!("{run} video {}: {e}", video.display()))
    };
    // The runs are stitched at the same time, each on its own thread: each
    // decode is one sequential stream, so with a thread per video every
    // decode runs while the others wait on their decoders, and the parallel
    // parts of each stitch share the rayon pool (measured on the 300 ft
    // bench row: 8.7-9.3 s against 9.8-10.5 s with the runs as rayon tasks,
    // where one decode waited for a free worker). Peak memory is about the
    // sum of the single stitches.
    let (insp, rgb, base, clear) = std::thread::scope(|scope| {
        let rgb = row
            .rgb
            .as_ref()
            .map(|v| scope.spawn(|| stitch(v, "rgb", &visible_opts)));
        let base = scope.spawn(|| stitch(&row.baseline, "baseline", &source_opts));
        let clear = row
            .clear
            .as_ref()
            .map(|c| scope.spawn(|| stitch(c, "clear", &source_opts)));
        let insp = stitch(&row.inspection, "inspection", &source_opts);
        let join = |h: std::thread::ScopedJoinHandle<'_, Result<StitchResult, String>>| {
            h.join()
                .unwrap_or_else(|_| Err("the stitching thread panicked".to_string()))
        };
        (insp, rgb.map(join), join(base), clear.map(join))
    });
    let insp = insp?;
    stitch_warnings(&mut warnings, "inspection", &insp);
    // With a map and telemetry: measured, fused with the image track (georef).
    let (standoff_ft, start_ft) = plan.refine(&insp, manifest.camera.hfov_deg);
    let geometry = RowGeometry::new(
        standoff_ft,
        manifest.camera.hfov_deg,
        insp.width,
        insp.first_centre_x_px(),
        start_ft,
    )
    .map_err(|e| e.to_string())?;
    let base = base?;
    stitch_warnings(&mut warnings, "baseline", &base);
    if base.units != insp.units {
        return Err(format!(
            "the baseline run is in {} and the inspection run in {}: the runs of a row must be the same kind of input",
            base.units.name(),
            insp.units.name()
        ));
    }
    // The clear run is optional: one that cannot be used leaves the row to
    // the no-clear method, said in view ("no clear run" leads the warning).
    let no_clear = |why: String| {
        format!("no clear run: {why}; this row is classified without it, from the baseline alone")
    };
    let clear_video = row.clear.as_deref().unwrap_or(Path::new(""));
    let mut clear = match clear {
        None => None,
        Some(Ok(c)) => {
            stitch_warnings(&mut warnings, "clear", &c);
            Some(c)
        }
        Some(Err(e)) => {
            warnings.push(no_clear(e));
            None
        }
    };

    // 1. What the stitches say: frame size and the way the canopy moves.
    if let Some(p) = shape_problem(&base, &insp, "inspection", direction) {
        let clear_fits_insp = clear
            .as_ref()
            .is_some_and(|c| shape_problem(c, &insp, "inspection", direction).is_none());
        let clear_fits_base = clear
            .as_ref()
            .is_some_and(|c| shape_problem(c, &base, "baseline", direction).is_none());
        return Err(if clear_fits_insp {
            mismatch("baseline", &row.baseline, "inspection and clear runs", &p)
        } else {
            let p = shape_problem(&insp, &base, "baseline", direction).unwrap_or(p);
            let others = if clear_fits_base {
                "baseline and clear runs (which match each other)"
            } else {
                "baseline"
            };
            mismatch("inspection", &row.inspection, others, &p)
        });
    }
    if let Some(p) = clear
        .as_ref()
        .and_then(|c| shape_problem(c, &insp, "inspection", direction))
    {
        warnings.push(no_clear(format!(
            "the clear video {} does not match the inspection and baseline runs: {p}",
            clear_video.display()
        )));
        clear = None;
    }

    // 2. Both registrations onto the inspection at once (independent).
    let fixed = &insp.panorama;
    let task = progress.task(&format!("row {} register", row.id));
    task.update(0, 2);
    let (reg_b, reg_c) = rayon::join(
        || register(&base.panorama, fixed, &cfg.register),
        || {
            clear
                .as_ref()
                .map(|c| register(&c.panorama, fixed, &cfg.register))
        },
    );
    let h = fixed.height;
    let match_b = match &reg_b {
        Ok(r) => RunMatch::of("baseline", "inspection", r, h),
        Err(e) => RunMatch::failed("baseline", "inspection", e),
    };
    let match_c = reg_c.as_ref().map(|r| match r {
        Ok(r) => RunMatch::of("clear", "inspection", r, h),
        Err(e) => RunMatch::failed("clear", "inspection", e),
    });
    matches.push(match_b.clone());
    if let Some(m) = &match_c {
        matches.push(m.clone());
    }
    if let Some(p) = &match_b.problem {
        let clear_fits_insp = match_c.as_ref().is_some_and(|m| m.problem.is_none());
        if clear_fits_insp {
            return Err(mismatch(
                "baseline",
                &row.baseline,
                "inspection and clear runs",
                p,
            ));
        }
        // The clear run decides between the baseline and the inspection.
        let clear_fits_base = clear.as_ref().is_some_and(|c| {
            let m = match register(&c.panorama, &base.panorama, &cfg.register) {
                Ok(r) => RunMatch::of("clear", "baseline", &r, base.panorama.height),
                Err(e) => RunMatch::failed("clear", "baseline", &e),
            };
            let fits = m.problem.is_none();
            matches.push(m);
            fits
        });
        let others = if clear_fits_base {
            "baseline and clear runs (which match each other)"
        } else {
            "baseline"
        };
        return Err(mismatch("inspection", &row.inspection, others, p));
    }
    let Ok(reg_b) = reg_b else {
        return Err("the baseline registration failed".into());
    };
    warnings.extend(
        reg_b
            .warnings
            .iter()
            .map(|w| format!("baseline registration: {w}")),
    );
    let baseline = to_array(&reg_b.resample(&base.panorama)).map_err(|e| e.to_string())?;
    drop(base);
    task.update(1, 2);
    let clear_arr = match (&clear, reg_c, &match_c) {
        (
            Some(_),
            Some(_),
            Some(RunMatch {
                problem: Some(p), ..
            }),
        ) => {
            warnings.push(no_clear(format!(
                "the clear video {} does not match the inspection and baseline runs: {p}",
                clear_video.display()
            )));
            None
        }
        (Some(c), Some(Ok(reg_c)), _) => {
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
    drop(clear);
    // The visible-light pass: registered onto the thermal inspection by its
    // edges; a failure here only costs the picture, not the row.
    let rgb_arr = match rgb {
        None => None,
        Some(Err(e)) => {
            warnings.push(format!("rgb video skipped: {e}"));
            None
        }
        Some(Ok(r)) => {
            stitch_warnings(&mut warnings, "rgb", &r);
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
    task.update(2, 2);
    let inspection = to_array(fixed).map_err(|e| e.to_string())?;
    Ok(Prepared {
        inspection,
        baseline,
        clear: clear_arr,
        rgb: rgb_arr,
        geometry,
        warnings,
        matches: std::mem::take(matches),
        units: insp.units,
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

/// The flight's polarity from the rows' readings (and the weather), and the
/// flight-level warnings that go with it.
fn decide_polarity(
    readings: &[PolarityEstimate],
    weather: Option<Weather>,
) -> (SprayPolarity, Vec<String>) {
    let mut warnings = Vec::new();
    let polarity = match (flight_polarity(readings), weather) {
        (Some(est), Some(w)) => {
            if est.polarity != w.expected_polarity() {
                warnings.push(format!(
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
    for r in readings {
        if r.polarity != polarity {
            warnings.push(format!(
                "one row looks {} while the flight looks {}",
                r.polarity.as_str(),
                polarity.as_str()
            ));
        }
    }
    (polarity, warnings)
}

/// A stitched and registered row with its spray effects, ready to classify.
struct Measured {
    prep: Prepared,
    effects: RowEffects,
}

fn measure_row(
    manifest_path: &Path,
    manifest: &Manifest,
    plan: &crate::georef::RowPlan,
    emitters: &[orchard_formats::EmitterSpec],
    cfg: &InspectConfig,
    progress: &dyn Progress,
) -> Result<Measured, (String, Vec<RunMatch>)> {
    let row = &plan.row;
    let mut matches = Vec::new();
    let prep = prepare_row(manifest_path, manifest, plan, cfg, progress, &mut matches)
        .map_err(|e| (e, matches))?;
    match row_effects(&row_input(manifest, row, emitters, &prep)) {
        Ok(effects) => Ok(Measured { prep, effects }),
        Err(e) => Err((e.to_string(), prep.matches)),
    }
}

fn classify_measured(
    manifest: &Manifest,
    row: &RowSpec,
    emitters: &[orchard_formats::EmitterSpec],
    m: Measured,
    polarity: SprayPolarity,
    cfg: &InspectConfig,
) -> RowOutcome {
    let Measured { prep, effects } = m;
    let input = row_input(manifest, row, emitters, &prep);
    match classify_row(&input, &effects, polarity, &cfg.classifier) {
        Ok(c) => {
            let mut warnings = prep.warnings.clone();
            warnings.extend(c.warnings);
            let matches = prep.matches;
            let img = RowImages {
                inspection: prep.inspection,
                baseline: prep.baseline,
                clear: prep.clear,
                rgb: prep.rgb,
                difference: Some(c.difference),
                marks: c.marks,
            };
            RowOutcome {
                row: ReportRow {
                    id: row.id.clone(),
                    panorama: Some({
                        let mut p = panorama_ref(
                            &row.id,
                            &img,
                            prep.geometry.ft_per_px,
                            prep.geometry.x0_px,
                        );
                        p.units = Some(prep.units.name().into());
                        p
                    }),
                    emitters: c.emitters,
                    warnings,
                    verdict: c.verdict,
                    verdict_reason: c.verdict_reason,
                    start: None,
                    end: None,
                },
                images: Some(img),
                features: c.features,
                matches,
                georef: None,
            }
        }
        Err(e) => failed_outcome(&row.id, e.to_string(), prep.matches),
    }
}

fn failed_outcome(id: &str, reason: String, matches: Vec<RunMatch>) -> RowOutcome {
    RowOutcome {
        row: ReportRow::failed(id, reason),
        images: None,
        features: Vec::new(),
        matches,
        georef: None,
    }
}

/// Where a row stands in the streaming loop.
struct RowState {
    /// Its report entry.
    row: ReportRow,
    /// The polarity it was classified with (`None`: it failed before).
    polarity: Option<SprayPolarity>,
    /// Where the flight's warnings go in its warnings (after the stitch and
    /// registration warnings, before the classifier's).
    flight_warnings_at: usize,
}

/// Inspects every row of `manifest` one after another and hands each
/// finished row to `sink` (again, when a row is redone with the final
/// polarity; see the module docs). Returns the report.
fn inspect_rows(
    manifest_path: &Path,
    manifest: &Manifest,
    cfg: &InspectConfig,
    progress: &dyn Progress,
    sink: &mut dyn FnMut(usize, RowOutcome) -> Result<(), Error>,
) -> Result<Report, Error> {
    let n = manifest.rows.len() as u64;
    let emitters: Vec<_> = manifest
        .rows
        .iter()
        .map(|r| r.emitter_positions())
        .collect();
    let mut readings: Vec<Option<PolarityEstimate>> = vec![None; manifest.rows.len()];
    let mut states: Vec<RowState> = Vec::with_capacity(manifest.rows.len());
    let known = |readings: &[Option<PolarityEstimate>]| -> Vec<PolarityEstimate> {
        readings.iter().flatten().copied().collect()
    };
    let map = crate::georef::FlightMap::load(manifest_path, manifest);
    let mut flown_at: Option<String> = None;
    let mut run_row = |i: usize,
                       fixed_polarity: Option<SprayPolarity>,
                       readings: &mut Vec<Option<PolarityEstimate>>|
     -> Result<RowState, Error> {
        let plan = map.plan(manifest_path, &manifest.rows[i]);
        let measured = match &plan {
            Ok(p) => measure_row(manifest_path, manifest, p, &emitters[i], cfg, progress),
            Err(e) => Err((e.clone(), Vec::new())),
        };
        let row = plan.as_ref().map_or(&manifest.rows[i], |p| &p.row);
        let (mut outcome, polarity, at) = match measured {
            Err((reason, matches)) => (failed_outcome(&row.id, reason, matches), None, 0),
            Ok(m) => {
                readings[i] = Some(m.effects.polarity);
                let polarity = fixed_polarity
                    .unwrap_or_else(|| decide_polarity(&known(readings), manifest.weather).0);
                let at = m.prep.warnings.len();
                let o = classify_measured(manifest, row, &emitters[i], m, polarity, cfg);
                let classified = o.images.is_some();
                (o, classified.then_some(polarity), at)
            }
        };
        if let Ok(p) = &plan {
            p.annotate(&mut outcome.row);
            outcome.georef = p.summary_json();
            if flown_at.is_none() && p.is_georeferenced() {
                flown_at.clone_from(&p.flown_at);
            }
        }
        let state = RowState {
            row: outcome.row.clone(),
            polarity,
            flight_warnings_at: at,
        };
        sink(i, outcome)?;
        Ok(state)
    };
    for i in 0..manifest.rows.len() {
        progress.update(i as u64, n);
        let state = run_row(i, None, &mut readings)?;
        states.push(state);
    }
    let (polarity, flight_warnings) = decide_polarity(&known(&readings), manifest.weather);
    // Rows classified with a vote the rest of the flight overturned.
    for (i, state) in states.iter_mut().enumerate() {
        if state.polarity.is_some_and(|p| p != polarity) {
            *state = run_row(i, Some(polarity), &mut readings)?;
        }
    }
    progress.update(n, n);
    let mut rows: Vec<ReportRow> = Vec::with_capacity(states.len());
    for (i, s) in states.into_iter().enumerate() {
        let mut row = s.row;
        if i == 0 && s.polarity.is_some() {
            let at = s.flight_warnings_at.min(row.warnings.len());
            row.warnings.splice(at..at, flight_warnings.iter().cloned());
        }
        rows.push(row);
    }
    Ok(Report {
        tool: tool_name(),
        manifest: manifest_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        spray_polarity: polarity,
        rows,
        flown_at,
        weather: manifest.weather,
    })
}

/// Inspects every row of the manifest at `manifest_path`, keeping every row's
/// images in memory (see [`inspect_to_dir`] for the streaming writer).
///
/// # Errors
/// [`Error::Format`] when the manifest cannot be read or is invalid. Problems
/// of single rows are not errors: they are reported in the row's `warnings`.
pub fn inspect_manifest(
    manifest_path: &Path,
    cfg: &InspectConfig,
    progress: &dyn Progress,
) -> Result<InspectOutput, Error> {
    let manifest = Manifest::load(manifest_path).map_err(Error::Format)?;
    let mut images = vec![None; manifest.rows.len()];
    let mut features = vec![Vec::new(); manifest.rows.len()];
    let report = inspect_rows(manifest_path, &manifest, cfg, progress, &mut |i, o| {
        images[i] = o.images;
        features[i] = o.features;
        Ok(())
    })?;
    Ok(InspectOutput {
        report,
        images,
        features,
    })
}

/// Refuses a manifest whose rows would share an image folder: the folder
/// names of [`row_dir_name`] are distinct, but a case-insensitive file
/// system (macOS, Windows) would still merge `a` and `A`.
fn check_row_folders(manifest: &Manifest, out_dir: &Path) -> Result<(), Error> {
    let mut seen: HashMap<String, &str> = HashMap::new();
    for row in &manifest.rows {
        let folder = row_dir_name(&row.id);
        if let Some(other) = seen.insert(folder.to_lowercase(), &row.id) {
            return Err(Error::OutputFolder {
                path: out_dir.to_path_buf(),
                message: format!(
                    "rows {other:?} and {:?} would share the image folder {folder:?} on a case-insensitive \
                     file system; give one of them another id",
                    row.id
                ),
            });
        }
    }
    Ok(())
}

fn json_file<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), Error> {
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::Report {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    write_atomic(path, format!("{text}\n").as_bytes())
}

/// Inspects a flight and writes `report.json`, `report.csv`, `report.html` and
/// the row folders (PNGs, `features.json`, `registration.json`) into
/// `out_dir`, as one set ([`crate::outdir`]: checked before any work, written
/// to a hidden sibling and renamed into place). Each row's folder is written
/// as soon as the row is done and its images are dropped then.
///
/// # Errors
/// [`Error::OutputFolder`] when `out_dir` cannot take the outputs (checked
/// before any work); as [`inspect_manifest`]; [`Error::File`]/[`Error::Image`]
/// when writing fails.
pub fn inspect_to_dir(
    manifest_path: &Path,
    out_dir: &Path,
    cfg: &InspectConfig,
    progress: &dyn Progress,
) -> Result<Report, Error> {
    crate::outdir::check_out_dir(out_dir)?;
    let manifest = Manifest::load(manifest_path).map_err(Error::Format)?;
    check_row_folders(&manifest, out_dir)?;
    // Everything goes to a hidden staging folder that is renamed into place at the end.
    let staging = crate::outdir::Staging::new(out_dir)?;
    let dir = staging.path();
    let mut strips: Vec<Option<String>> = vec![None; manifest.rows.len()];
    let report = inspect_rows(manifest_path, &manifest, cfg, progress, &mut |i, o| {
        let row_dir = dir.join(row_dir_name(&o.row.id));
        // A row done again replaces its folder.
        if row_dir.exists() {
            std::fs::remove_dir_all(&row_dir).map_err(|source| Error::File {
                path: row_dir.clone(),
                source,
            })?;
        }
        strips[i] = None;
        if let Some(img) = &o.images {
            write_row_images(dir, &o.row, img)?;
            strips[i] = Some(row_strips_html(&o.row, img)?);
        }
        if !o.features.is_empty() {
            json_file(&row_dir.join("features.json"), &o.features)?;
        }
        if !o.matches.is_empty() {
            json_file(&row_dir.join("registration.json"), &o.matches)?;
        }
        if let (Some(g), Some(_)) = (&o.georef, &o.images) {
            json_file(&row_dir.join("georef.json"), g)?;
        }
        Ok(())
    })?;
    json_file(&dir.join("report.json"), &report)?;
    write_atomic(&dir.join("report.csv"), report_csv(&report)?.as_bytes())?;
    let html = report_html_from_strips(&report, &strips)?;
    write_atomic(&dir.join("report.html"), html.as_bytes())?;
    orchard_formats::faults::write_faults(dir, &report).map_err(Error::Format)?;
    staging.publish()?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reg(matched: usize, tried: usize, scale: f64, residual: f64) -> Registration {
        Registration {
            fixed_size: [100, 100],
            global: crate::register::GlobalModel {
                scale_x: scale,
                shift_x: 0.0,
                shift_y: 0.0,
                tilt: 0.0,
            },
            profile: Default::default(),
            field: crate::register::DisplacementField {
                origin: [0.0, 0.0],
                step: 1.0,
                nx: 0,
                ny: 0,
                d: Vec::new(),
            },
            grey: crate::preprocess::GreyMap::IDENTITY,
            residual_median_px: residual,
            residual_p95_px: residual,
            tiles_used: [matched, tried],
            residual_tiles: tried,
            warnings: Vec::new(),
        }
    }

    #[test]
    fn run_match_names_the_first_limit_crossed() {
        let ok = RunMatch::of("baseline", "inspection", &reg(90, 100, 0.02, 0.3), 260);
        assert_eq!(ok.problem, None);
        assert!((ok.matched_tile_share - 0.9).abs() < 1e-12);
        let few = RunMatch::of("baseline", "inspection", &reg(12, 100, 0.0, 0.3), 260);
        assert_eq!(
            few.problem.as_deref(),
            Some("only 12 % of tiles register (need 60 %)")
        );
        let none = RunMatch::of("baseline", "inspection", &reg(0, 0, 0.0, 0.0), 260);
        assert!(none.problem.is_some());
        let scale = RunMatch::of("baseline", "inspection", &reg(90, 100, -0.45, 0.3), 260);
        assert!(
            scale.problem.as_deref().is_some_and(|p| p.contains("45 %")),
            "{scale:?}"
        );
        let far = RunMatch::of("baseline", "inspection", &reg(90, 100, 0.0, 3.5), 260);
        assert!(
            far.problem.as_deref().is_some_and(|p| p.contains("3.5 px")),
            "{far:?}"
        );
        // A 640x512 camera's panorama is twice as tall: twice the tolerance.
        let tall = RunMatch::of("baseline", "inspection", &reg(90, 100, 0.0, 3.5), 600);
        assert_eq!(tall.problem, None);
        // NaN figures never pass.
        let nan = RunMatch::of("baseline", "inspection", &reg(90, 100, f64::NAN, 0.3), 260);
        assert!(nan.problem.is_some());
    }

    #[test]
    fn polarity_vote_matches_the_flight_rule() {
        let cool = PolarityEstimate {
            polarity: SprayPolarity::Cooling,
            confidence: 0.9,
        };
        let warm = PolarityEstimate {
            polarity: SprayPolarity::Warming,
            confidence: 0.2,
        };
        let (p, w) = decide_polarity(&[cool, warm], None);
        assert_eq!(p, SprayPolarity::Cooling);
        assert_eq!(
            w,
            vec!["one row looks warming while the flight looks cooling"]
        );
        let weather = Weather {
            air_temp_f: 60.0,
            water_temp_f: 80.0,
        };
        let (p, w) = decide_polarity(&[], Some(weather));
        assert_eq!((p, w.len()), (SprayPolarity::Warming, 0));
        let (p, w) = decide_polarity(&[cool], Some(weather));
        assert_eq!(p, SprayPolarity::Cooling);
        assert!(w[0].contains("using the videos"), "{w:?}");
    }
}
