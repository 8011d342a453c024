//! `orchard`: the command-line front end.
//!
//! This binary is thin: it parses flags, calls the library crates, prints
//! results and draws progress bars. Every subcommand family lives in its own
//! file under `src/cmd/`. Errors are printed on one line to stderr and give a
//! non-zero exit code: 1 for usage and setup errors, 2 when a run completed
//! but some rows or flights failed (see `EXIT_CODES`).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
    /// Inspect many flights, or one shard of them; resumable; `batch merge DIR` combines shards (exit 2 if any failed).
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
    }
}

/// The exit codes, for `--help`.
const EXIT_CODES: &str = "\
Exit status:
  0  success
  1  error: usage (a bad flag or argument), bad input, I/O, setup
  2  completed, but some rows or flights failed or are missing (inspect, batch, batch merge)";

fn main() -> ExitCode {
    // clap exits 2 on a usage error; here 2 means "some rows or flights failed",
    // so usage errors exit 1 and help/version requests 0.
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) => {
            use clap::error::ErrorKind;
            // `print` writes help/version to stdout and errors to stderr.
            let _ = err.print();
            return match err.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => ExitCode::SUCCESS,
                _ => ExitCode::FAILURE,
            };
        }
    };
    cmd::util::install_signal_handlers();
    match run(cli) {
        Ok(code) => code,
        Err(err) => {
            // One line: the chain of causes joined by ": ".
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
