//! `orchard inspect`, `orchard batch`, `orchard eval`, `orchard demo`.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use orchard_datasets::formats::{Report, Status, Truth};
use orchard_pipeline::eval::{Evaluation, evaluate, polarity_name};
use orchard_pipeline::inspect::{InspectConfig, InspectEvent, inspect_to_dir};
use serde::Serialize;

use super::util::{print_json, write_atomic};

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

/// Arguments of `orchard batch`.
#[derive(clap::Args)]
pub struct BatchArgs {
    /// Manifests, or folders searched for `*.toml` manifests (two levels deep).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output folder: one sub-folder per manifest, plus summary.json.
    #[arg(long)]
    out: PathBuf,
    /// Print summary.json on stdout.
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
        .filter(|e| e.status != Status::Ok)
        .count()
}

fn failed_rows(r: &Report) -> Vec<String> {
    r.rows
        .iter()
        .filter(|row| row.emitters.is_empty())
        .map(|row| row.id.clone())
        .collect()
}

/// Prints the one-screen summary of a report.
fn print_summary(report: &Report, out: &Path, elapsed_s: f64) {
    println!(
        "{}: {} rows, spray {}, {} fault(s) in {:.1} s",
        report.manifest,
        report.rows.len(),
        polarity_name(report.spray_polarity),
        fault_count(report),
        elapsed_s
    );
    for row in &report.rows {
        for e in row.emitters.iter().filter(|e| e.status != Status::Ok) {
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
            println!("  row {}: warning: {w}", row.id);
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
    Ok(ExitCode::SUCCESS)
}

/// One flight in `summary.json`.
#[derive(Serialize)]
struct FlightSummary {
    manifest: String,
    out: String,
    ok: bool,
    error: Option<String>,
    rows: usize,
    failed_rows: Vec<String>,
    faults: usize,
    spray_polarity: Option<&'static str>,
    seconds: f64,
}

/// `summary.json` of a batch.
#[derive(Serialize)]
struct BatchSummary {
    tool: String,
    flights: Vec<FlightSummary>,
    flights_ok: usize,
    flights_failed: usize,
    rows_failed: usize,
    faults: usize,
}

/// The manifests named by the batch inputs: files as given, folders searched
/// for `*.toml` two levels deep, in sorted order.
fn collect_manifests(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    fn walk(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("reading folder {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() && depth > 0 {
                walk(&p, depth - 1, out)?;
            } else if p.extension().is_some_and(|e| e == "toml") {
                out.push(p);
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let before = out.len();
            walk(input, 2, &mut out)?;
            if out.len() == before {
                bail!("{}: no flight manifest (*.toml) found", input.display());
            }
        } else {
            out.push(input.clone());
        }
    }
    Ok(out)
}

/// A sub-folder name per manifest: its folder's name (or its file stem when
/// it is not `flight.toml`), made unique with `-2`, `-3`...
fn flight_names(manifests: &[PathBuf]) -> Vec<String> {
    let mut seen = HashSet::new();
    manifests
        .iter()
        .map(|m| {
            let stem = m
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "flight".into());
            let base = if stem == "flight" {
                m.parent()
                    .and_then(|p| p.file_name())
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or(stem)
            } else {
                stem
            };
            let base = orchard_pipeline::report::row_dir_name(&base);
            let mut name = base.clone();
            let mut k = 2;
            while !seen.insert(name.clone()) {
                name = format!("{base}-{k}");
                k += 1;
            }
            name
        })
        .collect()
}

/// Runs `orchard batch`.
pub fn run_batch(args: BatchArgs) -> anyhow::Result<ExitCode> {
    let manifests = collect_manifests(&args.inputs)?;
    let names = flight_names(&manifests);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mp = MultiProgress::new();
    let overall = mp.add(ProgressBar::new(manifests.len() as u64));
    overall.set_style(style(
        "{prefix:>12} {msg:<22} [{bar:30.green/white}] {pos}/{len} flights ({elapsed})",
    ));
    overall.set_prefix("batch");
    let summaries = Mutex::new(Vec::new());
    for (m, name) in manifests.iter().zip(&names) {
        overall.set_message(name.clone());
        let out_dir = args.out.join(name);
        let pb = flight_bar(Some(&mp), name);
        let cb = on_event(&pb);
        let t0 = Instant::now();
        let result = inspect_to_dir(m, &out_dir, &InspectConfig::default(), &cb);
        let seconds = t0.elapsed().as_secs_f64();
        let summary = match result {
            Ok(report) => {
                let failed = failed_rows(&report);
                pb.finish_with_message(if failed.is_empty() {
                    format!("done, {} fault(s)", fault_count(&report))
                } else {
                    format!("{} row(s) FAILED", failed.len())
                });
                FlightSummary {
                    manifest: m.display().to_string(),
                    out: out_dir.display().to_string(),
                    ok: failed.is_empty(),
                    error: None,
                    rows: report.rows.len(),
                    failed_rows: failed,
                    faults: fault_count(&report),
                    spray_polarity: Some(polarity_name(report.spray_polarity)),
                    seconds,
                }
            }
            Err(e) => {
                pb.finish_with_message("FAILED");
                let _ = mp.println(format!("{name}: {e}"));
                FlightSummary {
                    manifest: m.display().to_string(),
                    out: out_dir.display().to_string(),
                    ok: false,
                    error: Some(e.to_string()),
                    rows: 0,
                    failed_rows: Vec::new(),
                    faults: 0,
                    spray_polarity: None,
                    seconds,
                }
            }
        };
        if let Ok(mut s) = summaries.lock() {
            s.push(summary);
        }
        overall.inc(1);
    }
    overall.finish_with_message("done");
    let flights = summaries.into_inner().unwrap_or_default();
    let flights_failed = flights.iter().filter(|f| !f.ok).count();
    let summary = BatchSummary {
        tool: orchard_pipeline::inspect::tool_name(),
        flights_ok: flights.len() - flights_failed,
        flights_failed,
        rows_failed: flights.iter().map(|f| f.failed_rows.len()).sum(),
        faults: flights.iter().map(|f| f.faults).sum(),
        flights,
    };
    let text = serde_json::to_string_pretty(&summary)?;
    write_atomic(
        &args.out.join("summary.json"),
        format!("{text}\n").as_bytes(),
    )?;
    if args.json {
        print_json(&summary)?;
    } else {
        for f in &summary.flights {
            let state = if f.ok { "ok" } else { "FAILED" };
            let detail = match (&f.error, f.failed_rows.is_empty()) {
                (Some(e), _) => format!(": {e}"),
                (None, false) => format!(": rows {} failed", f.failed_rows.join(", ")),
                (None, true) => format!(", {} fault(s)", f.faults),
            };
            println!("{state:>6}  {}{detail}", f.manifest);
        }
        println!(
            "{} flight(s) ok, {} failed; summary: {}",
            summary.flights_ok,
            summary.flights_failed,
            args.out.join("summary.json").display()
        );
    }
    Ok(if summary.flights_failed > 0 {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    })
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
