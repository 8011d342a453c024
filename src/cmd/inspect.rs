//! `orchard inspect`, `orchard eval`, `orchard demo` (`orchard batch` is in `batch.rs`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use orchard_datasets::eval::{Evaluation, evaluate, polarity_name};
use orchard_datasets::formats::{Report, Status, Truth};
use orchard_pipeline::inspect::{InspectConfig, inspect_to_dir};

use super::util::{BarProgress, print_json};

/// The built-in demo flight: the study's experiment 1 (Hadar 7110, hot day).
const DEMO_SCENARIO: &str = "hadar-hot";
/// Its seed.
const DEMO_SEED: u64 = 3;
/// Default output folder of `orchard demo`.
const DEMO_OUT: &str = "orchard-demo";

/// Arguments of `orchard demo`.
#[derive(clap::Args)]
pub struct DemoArgs {
    /// Folder for the rendered flight and the report.
    #[arg(long, default_value = DEMO_OUT)]
    out: PathBuf,
}

/// Arguments of `orchard inspect`.
#[derive(clap::Args)]
pub struct InspectArgs {
    /// The flight manifest (FORMATS.md section 1).
    manifest: PathBuf,
    /// Folder for report.json, report.csv, report.html and the panoramas.
    #[arg(long)]
    out: PathBuf,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// Arguments of `orchard eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// The dataset's truth.json.
    #[arg(long)]
    truth: PathBuf,
    /// The report.json to score.
    #[arg(long)]
    report: PathBuf,
    /// Print the figures as JSON.
    #[arg(long)]
    json: bool,
}

fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// A progress bar with a label, on `mp` when given.
fn flight_bar(mp: Option<&MultiProgress>, name: &str) -> ProgressBar {
    let pb = ProgressBar::new(0);
    let pb = match mp {
        Some(mp) => mp.add(pb),
        None => pb,
    };
    pb.set_style(style(
        "{prefix:>12} {msg:<22} [{bar:30.cyan/blue}] {pos}/{len} ({eta})",
    ));
    pb.set_prefix(name.to_string());
    pb
}

/// The progress display of an inspection: one bar counting the flight's rows
/// and, under it, one bar per running task (the runs of a row decoding side
/// by side, the registration), each with its own count; a task's bar goes
/// when the task ends.
pub struct Bars {
    mp: MultiProgress,
    rows: ProgressBar,
    prefix: String,
}

impl Bars {
    /// A display on `mp` for the flight called `name`.
    pub fn new(mp: &MultiProgress, name: &str) -> Self {
        let rows = flight_bar(Some(mp), name);
        rows.set_style(style(
            "{prefix:>12} {msg:<22} [{bar:30.green/white}] {pos}/{len} rows ({elapsed})",
        ));
        rows.set_message("rows");
        Self {
            mp: mp.clone(),
            rows,
            prefix: name.to_string(),
        }
    }

    /// Removes the display.
    pub fn finish(&self) {
        self.rows.finish_and_clear();
    }
}

impl orchard_common::Progress for Bars {
    fn update(&self, done: u64, total: u64) {
        self.rows.set_length(total);
        self.rows.set_position(done);
    }

    fn task(&self, name: &str) -> Box<dyn orchard_common::Progress + '_> {
        let pb = flight_bar(Some(&self.mp), &self.prefix);
        pb.set_message(name.to_string());
        Box::new(BarProgress(pb))
    }
}

fn fault_count(r: &Report) -> usize {
    r.rows
        .iter()
        .flat_map(|row| &row.emitters)
        .filter(|e| e.status.is_fault())
        .count()
}

fn inconclusive_count(r: &Report) -> usize {
    r.rows
        .iter()
        .flat_map(|row| &row.emitters)
        .filter(|e| e.status == Status::Inconclusive)
        .count()
}

/// Rows that could not be processed at all (no emitters reported).
fn failed_row_ids(r: &Report) -> Vec<&str> {
    r.rows
        .iter()
        .filter(|row| row.emitters.is_empty())
        .map(|row| row.id.as_str())
        .collect()
}

/// Prints the one-screen summary of a report.
fn print_summary(report: &Report, out: &Path, elapsed_s: f64) {
    let failed = failed_row_ids(report).len();
    if failed == report.rows.len() {
        // No row inspected: "0 fault(s)" would read as an all-clear.
        println!(
            "{}: none of its {} row(s) could be inspected (the reasons are on stderr), in {:.1} s",
            report.manifest,
            report.rows.len(),
            elapsed_s
        );
    } else {
        print_counts(report, elapsed_s);
    }
    print_rows(report);
    println!("report: {}", out.join("report.html").display());
}

/// The counts line of [`print_summary`].
fn print_counts(report: &Report, elapsed_s: f64) {
    println!(
        "{}: {} rows, spray {}, {} fault(s), {} not judged, in {:.1} s",
        report.manifest,
        report.rows.len(),
        polarity_name(report.spray_polarity),
        fault_count(report),
        inconclusive_count(report),
        elapsed_s
    );
}

/// The fault lines (stdout) and the row notes (stderr) of [`print_summary`].
fn print_rows(report: &Report) {
    for row in &report.rows {
        if let Some(reason) = &row.verdict_reason {
            eprintln!("row {}: NOT JUDGED: {reason}", row.id);
        }
        for e in row.emitters.iter().filter(|e| e.status.is_fault()) {
            println!(
                "  row {:<4} {:<6} {:>7.1} ft  {:<12} {:<6} score {:.2}",
                row.id,
                e.id,
                e.position_ft,
                e.status.as_str(),
                e.zone.map_or("", |z| z.as_str()),
                e.score
            );
        }
        for w in &row.warnings {
            eprintln!("row {}: warning: {w}", row.id);
        }
    }
}

/// Runs `orchard demo`.
pub fn run_demo(args: DemoArgs) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let flight = args.out.join("flight");
    let scenario = orchard_datasets::Scenario::by_name(DEMO_SCENARIO)?;
    let pb = flight_bar(None, "render");
    pb.set_message(format!("{DEMO_SCENARIO} seed {DEMO_SEED}"));
    let pb = BarProgress(pb);
    orchard_datasets::render_flight(
        &scenario,
        DEMO_SEED,
        &flight,
        &orchard_datasets::RenderConfig::default(),
        &pb,
    )
    .with_context(|| format!("rendering the demo flight into {}", flight.display()))?;
    drop(pb);
    eprintln!(
        "rendered the demo flight ({}: {}) into {} in {:.1} s",
        DEMO_SCENARIO,
        scenario.description,
        flight.display(),
        t0.elapsed().as_secs_f64()
    );
    let manifest = import_demo(&flight)?;
    let t1 = Instant::now();
    let mp = MultiProgress::new();
    let bars = Bars::new(&mp, "inspect");
    let report_dir = args.out.join("report");
    let report = inspect_to_dir(&manifest, &report_dir, &InspectConfig::default(), &bars)?;
    bars.finish();
    print_summary(&report, &report_dir, t1.elapsed().as_secs_f64());
    if let Ok(truth) = Truth::load(&flight.join("truth.json")) {
        let e = evaluate(&truth, &report);
        println!(
            "against the truth: any-fault F1 {:.2}, {} of {} faults found, zone accuracy {}",
            e.any_fault.f1,
            e.any_fault.true_positives,
            e.any_fault.true_positives + e.any_fault.false_negatives,
            e.zone_accuracy
                .map_or("n/a".into(), |z| format!("{:.0} %", z * 100.0))
        );
    }
    let located = report
        .rows
        .iter()
        .flat_map(|r| &r.emitters)
        .filter(|e| e.status.is_fault() && e.lat_deg.is_some())
        .count();
    println!(
        "{located} fault(s) on the map: {} (GeoJSON), {} (KML)",
        report_dir.join("faults.geojson").display(),
        report_dir.join("faults.kml").display()
    );
    println!(
        "open {} in a browser (block map, fault pins, navigate links)",
        report_dir.join("report.html").display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The field workflow on the demo flight: `orchard import` of the rendered
/// folder (videos, their `.SRT` telemetry and `ORCHARD.toml`) writes
/// `imported.toml` with start, direction and standoff measured, and the
/// report is made from it, so its faults carry lat/lon. The rendered
/// manifest's `[weather]` is copied over (a crew types it in; the telemetry
/// has none). Returns the manifest to inspect.
fn import_demo(flight: &Path) -> anyhow::Result<PathBuf> {
    let out = flight.join("imported.toml");
    let opts = orchard_route::import::ImportOptions {
        orchard: flight.join(orchard_datasets::render::ORCHARD_FILE),
        inspection: flight.to_path_buf(),
        baseline: None,
        clear: None,
        out: out.clone(),
        georef: orchard_route::georef::GeorefConfig::default(),
    };
    let mut imported = orchard_route::import::import(&opts)
        .with_context(|| format!("importing the demo flight in {}", flight.display()))?;
    for w in &imported.warnings {
        eprintln!("import: warning: {w}");
    }
    for u in &imported.unplaced {
        eprintln!("import: not placed: {}: {}", u.path.display(), u.reason);
    }
    let rendered = orchard_datasets::formats::Manifest::load(&flight.join("flight.toml"))?;
    imported.manifest.weather = rendered.weather;
    super::util::write_atomic(&out, imported.to_toml()?.as_bytes())
        .with_context(|| format!("writing {}", out.display()))?;
    for r in &imported.manifest.rows {
        eprintln!(
            "imported row {}: start {:.1} ft, {:?}, standoff {:.1} ft (measured from the SRT and the map) into {}",
            r.id,
            r.start_ft,
            r.direction,
            r.standoff_ft,
            out.display()
        );
    }
    Ok(out)
}

/// Runs `orchard inspect`.
pub fn run_inspect(args: InspectArgs) -> anyhow::Result<ExitCode> {
    if args.manifest.is_dir() {
        bail!(
            "{}: is a folder, not a manifest file",
            args.manifest.display()
        );
    }
    if !args.manifest.is_file() {
        bail!("{}: no such manifest file", args.manifest.display());
    }
    let t0 = Instant::now();
    let mp = MultiProgress::new();
    let bars = Bars::new(&mp, "inspect");
    let report = inspect_to_dir(&args.manifest, &args.out, &InspectConfig::default(), &bars)?;
    bars.finish();
    if args.json {
        print_json(&report)?;
        // The data is on stdout; the warnings a person should see, on stderr.
        for row in &report.rows {
            for w in &row.warnings {
                eprintln!("row {}: warning: {w}", row.id);
            }
        }
    } else {
        print_summary(&report, &args.out, t0.elapsed().as_secs_f64());
    }
    let failed = failed_row_ids(&report);
    if !failed.is_empty() {
        eprintln!(
            "error: {} of {} row(s) could not be inspected: {} (the others are reported)",
            failed.len(),
            report.rows.len(),
            failed.join(", ")
        );
        return Ok(ExitCode::from(super::util::EXIT_SOME_FAILED));
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `orchard eval`.
pub fn run_eval(args: EvalArgs) -> anyhow::Result<ExitCode> {
    let truth = Truth::load(&args.truth)?;
    let report = Report::load(&args.report)?;
    let e: Evaluation = evaluate(&truth, &report);
    for w in e.warnings() {
        eprintln!("warning: {w}");
    }
    if args.json {
        print_json(&e)?;
    } else {
        print!("{}", e.to_text());
    }
    Ok(ExitCode::SUCCESS)
}
