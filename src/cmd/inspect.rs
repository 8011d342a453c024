//! `orchard inspect`, `orchard eval`, `orchard demo` (`orchard batch` is in `batch.rs`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use orchard_datasets::eval::{Evaluation, evaluate, polarity_name};
use orchard_datasets::formats::{Report, Status, Truth};
use orchard_pipeline::inspect::{InspectConfig, InspectEvent, inspect_to_dir};

use super::util::print_json;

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

/// A progress bar for one flight: frames of the run being stitched.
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

fn on_event(pb: &ProgressBar) -> impl Fn(InspectEvent) + Sync + '_ {
    move |e: InspectEvent| {
        let msg = format!("row {} {}", e.row_id, e.stage);
        if pb.message() != msg {
            pb.set_message(msg);
            pb.set_length(e.total);
        }
        if e.total > 0 && pb.length() != Some(e.total) {
            pb.set_length(e.total);
        }
        pb.set_position(e.done);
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
    println!(
        "{}: {} rows, spray {}, {} fault(s), {} not judged, in {:.1} s",
        report.manifest,
        report.rows.len(),
        polarity_name(report.spray_polarity),
        fault_count(report),
        inconclusive_count(report),
        elapsed_s
    );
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
    println!("report: {}", out.join("report.html").display());
}

/// Runs `orchard demo`.
pub fn run_demo(args: DemoArgs) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let flight = args.out.join("flight");
    let scenario = orchard_datasets::Scenario::by_name(DEMO_SCENARIO)?;
    let pb = flight_bar(None, "render");
    pb.set_message(format!("{DEMO_SCENARIO} seed {DEMO_SEED}"));
    let progress = |done: u64, total: u64| {
        pb.set_length(total);
        pb.set_position(done);
    };
    orchard_datasets::render_flight(
        &scenario,
        DEMO_SEED,
        &flight,
        &orchard_datasets::RenderConfig::default(),
        &progress,
    )
    .with_context(|| format!("rendering the demo flight into {}", flight.display()))?;
    pb.finish_and_clear();
    eprintln!(
        "rendered the demo flight ({}: {}) into {} in {:.1} s",
        DEMO_SCENARIO,
        scenario.description,
        flight.display(),
        t0.elapsed().as_secs_f64()
    );
    let t1 = Instant::now();
    let pb = flight_bar(None, "inspect");
    let cb = on_event(&pb);
    let report_dir = args.out.join("report");
    let report = inspect_to_dir(
        &flight.join("flight.toml"),
        &report_dir,
        &InspectConfig::default(),
        &cb,
    )?;
    pb.finish_and_clear();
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
    println!(
        "open {} in a browser",
        report_dir.join("report.html").display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs `orchard inspect`.
pub fn run_inspect(args: InspectArgs) -> anyhow::Result<ExitCode> {
    if !args.manifest.is_file() {
        bail!("{}: no such manifest file", args.manifest.display());
    }
    let t0 = Instant::now();
    let pb = flight_bar(None, "inspect");
    let cb = on_event(&pb);
    let report = inspect_to_dir(&args.manifest, &args.out, &InspectConfig::default(), &cb)?;
    pb.finish_and_clear();
    if args.json {
        print_json(&report)?;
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
    if args.json {
        print_json(&e)?;
    } else {
        print!("{}", e.to_text());
    }
    Ok(ExitCode::SUCCESS)
}
