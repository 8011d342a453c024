//! `orchard`: the command-line front end.
//!
//! This binary is thin: it parses flags, calls the library crates, prints
//! results and draws progress bars. Every subcommand family lives in its own
//! file under `src/cmd/`. Errors are printed on one line to stderr and give a
//! non-zero exit code: 1 for an error (bad input, I/O, setup), 2 for a usage
//! error (clap's own code), 3 when a run completed but some rows or flights
//! failed (see `EXIT_CODES` and [`cmd::util::EXIT_SOME_FAILED`]).

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

mod cmd;

/// Spray-fault inspection of solid-set orchard sprayers from drone thermal video,
/// flight planning and gimbal tuning, and the sample-and-hold control theory
/// the camera work grew out of.
#[derive(Parser)]
#[command(name = "orchard", version, about, long_about = None, propagate_version = true,
    after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a built-in demo flight and inspect it; prints where the report is.
    #[cfg(feature = "vision")]
    Demo(cmd::inspect::DemoArgs),
    /// Synthetic flights with ground truth.
    #[cfg(feature = "vision")]
    Dataset(cmd::dataset::DatasetArgs),
    /// Stitch one thermal row video into a panorama.
    #[cfg(feature = "vision")]
    Stitch(cmd::stitch::StitchArgs),
    /// Inspect every row of a flight manifest and write the fault report.
    #[cfg(feature = "vision")]
    Inspect(cmd::inspect::InspectArgs),
    /// Inspect many flights, or one shard of them; resumable; `batch merge DIR` combines shards (exit 3 if any failed).
    #[cfg(feature = "vision")]
    Batch(cmd::batch::BatchArgs),
    /// Score a fault report against a dataset's ground truth.
    #[cfg(feature = "vision")]
    Eval(cmd::inspect::EvalArgs),
    /// Sample-and-hold inputs: discretisation, zeros, feasible regions, HIL study.
    #[cfg(feature = "controls")]
    Shi(cmd::shi::ShiArgs),
    /// System identification: PRBS excitation and q-Markov COVER.
    #[cfg(feature = "controls")]
    Sysid(cmd::sysid::SysidArgs),
    /// Quanser single inverted pendulum dual-loop experiment.
    #[cfg(feature = "controls")]
    Sip(cmd::sip::SipArgs),
    /// Mini Segway dual-loop experiment.
    #[cfg(feature = "controls")]
    Segway(cmd::segway::SegwayArgs),
    /// 3-axis camera gimbal: simulate, auto-tune, track trees.
    #[cfg(feature = "gimbal")]
    Gimbal(cmd::gimbal::GimbalArgs),
    /// One radiometric still to a float TIFF of temperatures (or raw counts).
    #[cfg(feature = "camera")]
    Radiometry(cmd::camera::RadiometryArgs),
    /// Per-frame telemetry of a DJI .SRT, a video with its .SRT, or stills (EXIF/XMP).
    #[cfg(feature = "camera")]
    Telemetry(cmd::camera::TelemetryArgs),
    /// Orchard flight route planner.
    #[cfg(feature = "route")]
    Route(cmd::route::RouteArgs),
    /// In-line flow-sensor alarms: simulate and detect.
    #[cfg(feature = "route")]
    Inline(cmd::route::InlineArgs),
    /// A flight manifest from folders of recordings (videos + .SRT) and the orchard map (exit 3 if some could not be placed).
    #[cfg(feature = "route")]
    Import(cmd::import::ImportArgs),
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        #[cfg(feature = "vision")]
        Command::Demo(a) => cmd::inspect::run_demo(a),
        #[cfg(feature = "vision")]
        Command::Dataset(a) => cmd::dataset::run(a),
        #[cfg(feature = "vision")]
        Command::Stitch(a) => cmd::stitch::run(a),
        #[cfg(feature = "vision")]
        Command::Inspect(a) => cmd::inspect::run_inspect(a),
        #[cfg(feature = "vision")]
        Command::Batch(a) => cmd::batch::run(a),
        #[cfg(feature = "vision")]
        Command::Eval(a) => cmd::inspect::run_eval(a),
        #[cfg(feature = "controls")]
        Command::Shi(a) => cmd::shi::run_shi(a),
        #[cfg(feature = "controls")]
        Command::Sysid(a) => cmd::sysid::run_sysid(a),
        #[cfg(feature = "controls")]
        Command::Sip(a) => cmd::sip::run_sip(a),
        #[cfg(feature = "controls")]
        Command::Segway(a) => cmd::segway::run_segway(a),
        #[cfg(feature = "gimbal")]
        Command::Gimbal(a) => cmd::gimbal::run(a),
        #[cfg(feature = "camera")]
        Command::Radiometry(a) => cmd::camera::run_radiometry(a),
        #[cfg(feature = "camera")]
        Command::Telemetry(a) => cmd::camera::run_telemetry(a),
        #[cfg(feature = "route")]
        Command::Route(a) => cmd::route::run_route(a),
        #[cfg(feature = "route")]
        Command::Inline(a) => cmd::route::run_inline(a),
        #[cfg(feature = "route")]
        Command::Import(a) => cmd::import::run(a),
    }
}

/// The exit codes, for `--help`.
const EXIT_CODES: &str = "\
Exit status:
  0  success
  1  error: bad input, I/O, setup (one line on stderr naming the file and the problem)
  2  usage error: an unknown flag, a missing or malformed argument
  3  completed, but some rows or flights failed or are missing (inspect, batch,
     batch merge), or the simulated loop is unstable (gimbal simulate|tune|track);
     the outputs are written and the failures named on stderr";

/// Lets every option that takes a value accept a negative number
/// (`--threshold -1`, `--start-ft -3`) instead of taking it for a flag; the
/// value's own parser then accepts or refuses it with a message.
fn allow_negative_values(cmd: clap::Command) -> clap::Command {
    cmd.mut_args(|a| {
        if a.get_action().takes_values() {
            a.allow_negative_numbers(true)
        } else {
            a
        }
    })
    .mut_subcommands(allow_negative_values)
}

/// A usage error in two lines: clap's `error: ...` line and the usage line
/// (clap's own rendering runs to five or more lines with tips and blanks).
fn short_usage_error(err: &clap::Error) -> String {
    let text = err.render().to_string();
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines.next().unwrap_or("error: invalid usage");
    let usage = lines.find(|l| l.starts_with("Usage:"));
    match usage {
        Some(u) => format!("{first}\n{u} (more: --help)"),
        None => format!("{first} (more: --help)"),
    }
}

fn main() -> ExitCode {
    // First, so that even `orchard --help | head -1` ends quietly.
    cmd::util::install_signal_handlers();
    let mut command = allow_negative_values(Cli::command());
    let parsed = command
        .try_get_matches_from_mut(std::env::args_os())
        .and_then(|m| Cli::from_arg_matches(&m));
    let cli = match parsed {
        Ok(cli) => cli,
        Err(err) => {
            use clap::error::ErrorKind;
            let err = err.format(&mut command);
            match err.kind() {
                // Help and version on stdout with 0; a bare `orchard shi` prints
                // its help on stderr with 2: clap's own behaviour.
                ErrorKind::DisplayHelp
                | ErrorKind::DisplayVersion
                | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => err.exit(),
                _ => {
                    eprintln!("{}", short_usage_error(&err));
                    return ExitCode::from(u8::try_from(err.exit_code()).unwrap_or(2));
                }
            }
        }
    };
    match run(cli) {
        Ok(code) => code,
        Err(err) => {
            // One line: the chain of causes joined by ": ".
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
