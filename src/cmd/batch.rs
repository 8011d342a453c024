//! `orchard batch` (one machine, or one shard of a cluster's array job) and
//! `orchard batch merge`. The work is `orchard_pipeline::batch`; this file
//! parses flags, draws progress and prints the per-flight lines.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use orchard_pipeline::batch::{self, FlightState, FlightStatus, Shard, Summary};
use orchard_pipeline::inspect::InspectConfig;

use super::inspect::Bars;

use super::util::print_json;

/// The exit codes, for `--help`.
pub const EXIT_CODES: &str = "\
Exit status:
  0  every flight is complete and ok
  1  setup error (missing input, output not writable)
  2  usage error (bad flag or argument)
  3  the run finished, but a flight failed, has failed rows, or is missing (named on stderr)";

/// Arguments of `orchard batch`.
#[derive(clap::Args)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = EXIT_CODES,
    long_about = "Inspect many flights. Each flight's outputs appear in DIR/<flight>/ \
        atomically (status.json is written last); a re-run skips complete flights. \
        Without --shard every flight is done and then merged (DIR/summary.json, \
        DIR/report.csv); with --shard I/N only the flights whose name hashes to \
        shard I are done, and `orchard batch merge DIR` combines the shards."
)]
pub struct BatchArgs {
    #[command(subcommand)]
    command: Option<BatchCommand>,
    /// Manifests, or folders searched for `*.toml` manifests (two levels deep).
    #[arg(required = true, value_name = "INPUTS")]
    inputs: Vec<PathBuf>,
    /// Output folder: `DIR/<flight>/` per flight, plan.json, and after the merge summary.json and report.csv.
    #[arg(long, required = true, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Do only shard I of N (0 <= I < N; a flight's shard is the FNV-1a hash of its name mod N); no merge.
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// Redo flights that are already complete.
    #[arg(long)]
    force: bool,
    /// Print the shard's flights (name, shard, manifest) and exit without inspecting.
    #[arg(long)]
    list: bool,
    /// Print summary.json on stdout (without --shard).
    #[arg(long)]
    json: bool,
}

#[derive(clap::Subcommand)]
enum BatchCommand {
    /// Combine the shards' outputs in DIR: summary.json and one report.csv with a leading `flight` column.
    #[command(after_help = EXIT_CODES)]
    Merge(MergeArgs),
}

/// Arguments of `orchard batch merge`.
#[derive(clap::Args)]
struct MergeArgs {
    /// The output folder of the batch (`--out` of every shard).
    dir: PathBuf,
    /// Print summary.json on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `orchard batch` or `orchard batch merge`.
pub fn run(args: BatchArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        Some(BatchCommand::Merge(m)) => run_merge(&m.dir, m.json, true),
        None => run_shard(args),
    }
}

fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// Writes one line on stdout; a closed stdout does not stop the batch.
fn say(line: &str) {
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

/// A flight's line: on stdout when it is ok, on stderr (with its reason) when not.
fn say_flight(ok: bool, line: &str) {
    if ok {
        say(line);
    } else {
        let _ = writeln!(std::io::stderr().lock(), "{line}");
    }
}

/// One line per flight on stdout: state, name, and what is worth knowing.
fn flight_line(verb: &str, s: &FlightStatus) -> String {
    let detail = match (&s.error, s.failed_rows.is_empty()) {
        (Some(e), _) => format!(": {e}"),
        (None, false) => format!(": rows {} failed", s.failed_rows.join(", ")),
        (None, true) => format!(", {} fault(s), {:.1} s", s.faults, s.seconds),
    };
    format!("{verb:>8}  {}{detail}", s.name)
}

fn run_shard(args: BatchArgs) -> anyhow::Result<ExitCode> {
    let out = args.out.context("--out DIR is required")?;
    let flights = batch::discover_flights(&args.inputs)?;
    let shard = args.shard.unwrap_or(Shard::ALL);
    let mine: Vec<&batch::Flight> = flights.iter().filter(|f| shard.contains(&f.name)).collect();
    if args.list {
        for f in &mine {
            say(&format!(
                "{}\t{}\t{}",
                f.name,
                Shard::of(&f.name, shard.count),
                f.manifest.display()
            ));
        }
        return Ok(ExitCode::SUCCESS);
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    batch::write_plan(&out, &flights)?;
    eprintln!(
        "batch: shard {shard}: {} of {} flight(s) into {}",
        mine.len(),
        flights.len(),
        out.display()
    );

    let mp = MultiProgress::new();
    let overall = mp.add(ProgressBar::new(mine.len() as u64));
    overall.set_style(style(
        "{prefix:>12} {msg:<22} [{bar:30.green/white}] {pos}/{len} flights ({elapsed})",
    ));
    overall.set_prefix("batch");
    let cfg = InspectConfig::default();
    let mut not_ok = 0usize;
    for f in mine {
        overall.set_message(f.name.clone());
        if !args.force
            && let Some(s) = batch::complete_status(&out, f)
        {
            batch::remove_leftovers(&out, &f.name)?;
            mp.suspend(|| say_flight(s.ok, &flight_line("skip", &s)));
            not_ok += usize::from(!s.ok);
            overall.inc(1);
            continue;
        }
        let bars = Bars::new(&mp, &f.name);
        let status = batch::process_flight(f, &out, &cfg, &bars)?;
        bars.finish();
        let verb = match status.state {
            FlightState::Complete if status.ok => "ok",
            _ => "FAILED",
        };
        not_ok += usize::from(!status.ok);
        mp.suspend(|| say_flight(status.ok, &flight_line(verb, &status)));
        overall.inc(1);
    }
    overall.finish_and_clear();

    if args.shard.is_some() {
        // One shard of many: the merge job combines them.
        return Ok(if not_ok > 0 {
            ExitCode::from(super::util::EXIT_SOME_FAILED)
        } else {
            ExitCode::SUCCESS
        });
    }
    // Every flight has had its line; the merge adds only the not-ok ones.
    run_merge(&out, args.json, false)
}

/// Merges `dir`, prints a line per flight (only the not-ok ones unless
/// `every_flight`) and the totals, and returns 0, or 3 naming the problems.
fn run_merge(dir: &Path, json: bool, every_flight: bool) -> anyhow::Result<ExitCode> {
    let summary: Summary = batch::merge(dir)?;
    if json {
        print_json(&summary)?;
    } else {
        for f in summary
            .flights
            .iter()
            .filter(|f| every_flight || !f.status.ok)
        {
            let s = &f.status;
            let verb = match s.state {
                FlightState::Complete if s.ok => "ok",
                FlightState::Missing => "MISSING",
                _ => "FAILED",
            };
            say_flight(s.ok, &flight_line(verb, s));
        }
        say(&format!(
            "{} flight(s) ok, {} failed, {} missing; summary: {}",
            summary.flights_ok,
            summary.flights_failed,
            summary.flights_missing,
            dir.join(batch::SUMMARY_FILE).display()
        ));
    }
    let problems: Vec<String> = summary
        .problems()
        .map(|s| format!("{} ({})", s.name, s.state.as_str()))
        .collect();
    if problems.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!("batch: not ok: {}", problems.join(", "));
        Ok(ExitCode::from(super::util::EXIT_SOME_FAILED))
    }
}
