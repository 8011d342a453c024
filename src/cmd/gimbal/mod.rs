//! `orchard gimbal simulate|tune|track|config`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Subcommand, ValueEnum};
use orchard_gimbal::config::{AXIS_NAMES, GimbalConfig};
use orchard_gimbal::metrics::{self, EvalOptions, Report, STEP_DEG};
use orchard_gimbal::plot;
use orchard_gimbal::track::frames::{CanopyMeasurements, FrameLog};
use orchard_gimbal::track::{TrackConfig, track, track_frames_scored};
use orchard_gimbal::tune::{self, Method, RelayRule};

use super::util::{print_json, progress_bar, write_atomic};

mod frames;

use frames::run_track_frames;
#[cfg(feature = "vision")]
use frames::{MeasureArgs, PaletteArg, RenderRowArgs, measure, measure_video, render_row};

/// Exit code of a run whose verdict is "unstable" (the report is still printed).
const EXIT_UNSTABLE: u8 = 3;
/// Recording rate of the flight run for plots, Hz.
const RECORD_HZ: f64 = 2000.0;

/// Arguments of `orchard gimbal`.
#[derive(clap::Args)]
pub struct GimbalArgs {
    #[command(subcommand)]
    command: GimbalCommand,
}

#[derive(Subcommand)]
enum GimbalCommand {
    /// Simulate the flight profile, 10 deg steps and the linear margins; check the targets.
    Simulate(SimulateArgs),
    /// Auto-tune every axis (relay, chirp sweep or ITAE optimisation) and evaluate the result.
    Tune(TuneArgs),
    /// Tree tracking: image-derived pointing error with online drift estimation
    /// (synthetic drone, or per-frame canopy measurements of a row video with --frames).
    Track(TrackArgs),
    /// Print the built-in default config (the study's camera and drone) as TOML.
    Config,
    /// Render a row video for tracking from frames: terrain that moves the canopy
    /// in the image and a drone pitch disturbance on a hard-mounted camera, with
    /// the canopy's true row in every frame (DIR/A-canopy.csv).
    #[cfg(feature = "vision")]
    RenderRow(RenderRowArgs),
    /// Measure the canopy band's row (and a confidence) in every frame of a row
    /// video: the per-frame file `track --measurements` reads.
    #[cfg(feature = "vision")]
    Measure(MeasureArgs),
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// Config TOML (partial: merged onto the default); the built-in default when absent.
    config: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Write plots (time series, spectra, Bode, steps) into this folder.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// Plot format.
    #[arg(long, value_enum, default_value_t = PlotFormat::Png)]
    format: PlotFormat,
    /// Override the flight duration, s.
    #[arg(long)]
    duration: Option<f64>,
}

#[derive(Clone, Copy, ValueEnum)]
enum PlotFormat {
    Png,
    Svg,
}

impl PlotFormat {
    fn ext(self) -> &'static str {
        match self {
            PlotFormat::Png => "png",
            PlotFormat::Svg => "svg",
        }
    }
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum MethodArg {
    /// Relay feedback + PID rule (see --rule); every rule ends with a margin check.
    Relay,
    /// Chirp identification 1-150 Hz + loop shaping with automatic notches.
    Sweep,
    /// Nelder-Mead on the ITAE of simulated steps with penalties.
    Optimize,
    /// All three, side by side.
    All,
}

#[derive(Clone, Copy, ValueEnum)]
enum RuleArg {
    /// Astrom-Hagglund phase/gain-margin design on the critical point's model.
    Ah,
    /// Ziegler-Nichols.
    Zn,
    /// Tyreus-Luyben.
    Tl,
}

#[derive(clap::Args)]
struct TuneArgs {
    /// Config TOML (its plant is tuned; its gains are ignored); the default when absent.
    config: Option<PathBuf>,
    /// Tuning method.
    #[arg(long, value_enum, default_value_t = MethodArg::Optimize)]
    method: MethodArg,
    /// PID rule of the relay method.
    #[arg(long, value_enum, default_value_t = RuleArg::Ah)]
    rule: RuleArg,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Write the tuned config (input config with the new gains) to this TOML file
    /// (with --method all: the best method's).
    #[arg(long, value_name = "FILE")]
    write: Option<PathBuf>,
    /// Write comparison plots (steps, Bode) into this folder.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// Plot format.
    #[arg(long, value_enum, default_value_t = PlotFormat::Png)]
    format: PlotFormat,
}

#[derive(clap::Args)]
struct TrackArgs {
    /// Gimbal config TOML; the default when absent.
    config: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Write the tracking plot into this folder.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// Plot format.
    #[arg(long, value_enum, default_value_t = PlotFormat::Png)]
    format: PlotFormat,
    /// Duration, s.
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Mean vertical drift of the drone, m/s.
    #[arg(long, default_value_t = 0.03)]
    drift_mps: f64,
    /// Camera-to-canopy standoff, ft.
    #[arg(long, default_value_t = 20.0)]
    standoff_ft: f64,
    /// Image latency, ms.
    #[arg(long, default_value_t = 66.0)]
    latency_ms: f64,
    /// Seed of the drone drift and pixel noise.
    #[arg(long, default_value_t = 11)]
    seed: u64,
    /// Per-frame canopy measurements of a row video (CSV `t_s,canopy_row_px[,camera_tilt_down_deg]`
    /// or JSON, format in `orchard_gimbal::track::frames`): replayed through the gimbal
    /// simulation with no tracking, the servo and the adaptive loop.
    #[arg(long, value_name = "FILE", visible_alias = "measurements")]
    frames: Option<PathBuf>,
    /// A row video: its canopy band is measured in every frame (as `orchard gimbal
    /// measure` does) and replayed like --frames.
    #[cfg(feature = "vision")]
    #[arg(long, value_name = "VIDEO", conflicts_with = "frames")]
    video: Option<PathBuf>,
    /// With --video: horizontal field of view, deg.
    #[cfg(feature = "vision")]
    #[arg(long, default_value_t = 45.0)]
    hfov_deg: f64,
    /// With --video: the recording camera's attitude log (CSV `t_s,camera_tilt_down_deg`,
    /// e.g. the renderer's A-canopy.csv).
    #[cfg(feature = "vision")]
    #[arg(long, value_name = "CSV")]
    attitude: Option<PathBuf>,
    /// With --frames or --video: the band's true row in each frame (the renderer's
    /// A-canopy.csv) to score the runs against (true offsets, measure error).
    #[arg(long, value_name = "FILE")]
    truth: Option<PathBuf>,
    /// Image height of a CSV --frames file, px.
    #[arg(long, default_value_t = 512.0)]
    image_height_px: f64,
    /// Vertical field of view of a CSV --frames file, deg.
    #[arg(long, default_value_t = 35.0)]
    vfov_deg: f64,
    /// With --frames: write the band's offset from the image centre along the row
    /// (CSV `t_s,hold_px,servo_px,adaptive_px`, 100 Hz) to this file.
    #[arg(long, value_name = "FILE")]
    series: Option<PathBuf>,
}

/// Runs `orchard gimbal`.
pub fn run(args: GimbalArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        GimbalCommand::Simulate(a) => simulate(a),
        GimbalCommand::Tune(a) => run_tune(a),
        GimbalCommand::Track(a) => run_track(a),
        GimbalCommand::Config => {
            print!("{}", orchard_gimbal::config::DEFAULT_TOML);
            Ok(ExitCode::SUCCESS)
        }
        #[cfg(feature = "vision")]
        GimbalCommand::RenderRow(a) => render_row(a),
        #[cfg(feature = "vision")]
        GimbalCommand::Measure(a) => measure(a),
    }
}

fn load(path: Option<&Path>) -> anyhow::Result<GimbalConfig> {
    match path {
        None => Ok(GimbalConfig::default()),
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            GimbalConfig::from_toml(&text).with_context(|| p.display().to_string())
        }
    }
}

fn print_report(r: &Report) {
    println!("verdict: {}", r.verdict);
    println!("{:<34} {:>12} {:>10}  met", "target", "value", "bound");
    for (k, t) in &r.targets {
        println!(
            "{:<34} {:>12.4} {:>10}  {}",
            k,
            t.value,
            t.target,
            if t.met { "yes" } else { "NO" }
        );
    }
    println!(
        "transmissibility (drone frame -> camera, dB): {:?}",
        r.transmissibility_db
    );
    println!(
        "gimbal alone (plate -> camera, dB):          {:?}",
        r.flight.gimbal_transmissibility_db
    );
    println!(
        "closed-loop bandwidth (min over axes): {:.1} Hz",
        r.bandwidth_hz
    );
    for (axis, m) in &r.margins {
        println!(
            "  {axis:<5} PM {:6.1} deg at {:6.1} Hz, GM {:5.1} dB at {:6.1} Hz, bandwidth {:5.1} Hz",
            m.phase_margin_deg,
            m.crossover_hz,
            m.gain_margin_db,
            m.phase_crossover_hz,
            m.bandwidth_hz
        );
    }
}

fn exit_for(r: &Report) -> ExitCode {
    if r.stable {
        ExitCode::SUCCESS
    } else {
        eprintln!("error: {}", r.verdict);
        ExitCode::from(EXIT_UNSTABLE)
    }
}

fn simulate(a: SimulateArgs) -> anyhow::Result<ExitCode> {
    let mut cfg = load(a.config.as_deref())?;
    if let Some(d) = a.duration {
        cfg.sim.duration_s = d;
        cfg.sim.settle_s = cfg.sim.settle_s.min(d / 2.0);
    }
    let opts = EvalOptions {
        record_hz: a.plot.as_ref().map(|_| RECORD_HZ),
        trace_steps: a.plot.is_some(),
    };
    let (report, rec) = metrics::evaluate_with(&cfg, opts)?;
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let ext = a.format.ext();
        if let Some(rec) = &rec {
            plot::time_series(rec, &dir.join(format!("time_series.{ext}")))?;
            plot::spectra(rec, &dir.join(format!("spectra.{ext}")))?;
        }
        for (i, name) in AXIS_NAMES.iter().enumerate() {
            plot::bode(
                &[("config", &cfg)],
                i,
                &dir.join(format!("bode_{name}.{ext}")),
            )?;
        }
        let traces: Vec<(&str, &[(f64, f64)])> = AXIS_NAMES
            .iter()
            .filter_map(|n| {
                report
                    .steps
                    .get(*n)
                    .and_then(|s| s.trace.as_deref())
                    .map(|t| (*n, t))
            })
            .collect();
        plot::steps(
            &traces,
            &format!("{STEP_DEG} deg steps"),
            &dir.join(format!("steps.{ext}")),
        )?;
    }
    if a.json {
        print_json(&report)?;
    } else {
        print_report(&report);
    }
    Ok(exit_for(&report))
}

fn run_tune(a: TuneArgs) -> anyhow::Result<ExitCode> {
    let cfg = load(a.config.as_deref())?;
    let rule = match a.rule {
        RuleArg::Ah => RelayRule::AstromHagglund,
        RuleArg::Zn => RelayRule::ZieglerNichols,
        RuleArg::Tl => RelayRule::TyreusLuyben,
    };
    let methods: Vec<Method> = match a.method {
        MethodArg::Relay => vec![Method::Relay(rule)],
        MethodArg::Sweep => vec![Method::Sweep],
        MethodArg::Optimize => vec![Method::Optimize],
        MethodArg::All => vec![Method::Relay(rule), Method::Sweep, Method::Optimize],
    };
    let pb = progress_bar((methods.len() * 3) as u64, "tuning");
    let mut results = Vec::new();
    for (k, m) in methods.iter().enumerate() {
        pb.set_message(m.name().to_string());
        let base = (k * AXIS_NAMES.len()) as u64;
        let r = tune::tune(&cfg, *m, &|done: u64, _total: u64| {
            pb.set_position(base + done)
        })?;
        let rep = metrics::evaluate_with(
            &r.config,
            EvalOptions {
                record_hz: None,
                trace_steps: a.plot.is_some(),
            },
        )?
        .0;
        results.push((r, rep));
    }
    pb.finish_and_clear();
    // The best: stable, most targets met, then lowest worst ITAE.
    let score = |r: &Report| {
        (
            r.stable,
            r.targets.values().filter(|t| t.met).count(),
            -r.itae_deg_s2,
        )
    };
    let best = results
        .iter()
        .enumerate()
        .max_by(|x, y| {
            score(&x.1.1)
                .partial_cmp(&score(&y.1.1))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .map(|(i, _)| i)
        .unwrap_or(0);
    if let Some(path) = &a.write {
        let text = format!(
            "# Tuned by `orchard gimbal tune --method {}`.\n{}",
            results[best].0.method,
            results[best].0.config.to_toml()
        );
        write_atomic(path, text.as_bytes())?;
    }
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let ext = a.format.ext();
        for (i, name) in AXIS_NAMES.iter().enumerate() {
            let cases: Vec<(&str, &GimbalConfig)> = results
                .iter()
                .map(|(r, _)| (r.method.as_str(), &r.config))
                .collect();
            plot::bode(&cases, i, &dir.join(format!("tune_bode_{name}.{ext}")))?;
            let traces: Vec<(&str, &[(f64, f64)])> = results
                .iter()
                .filter_map(|(r, rep)| {
                    rep.steps
                        .get(*name)
                        .and_then(|s| s.trace.as_deref())
                        .map(|t| (r.method.as_str(), t))
                })
                .collect();
            plot::steps(
                &traces,
                &format!("{STEP_DEG} deg {name} steps by tuner"),
                &dir.join(format!("tune_steps_{name}.{ext}")),
            )?;
        }
    }
    if a.json {
        let out: Vec<serde_json::Value> = results
            .iter()
            .map(|(r, rep)| serde_json::json!({"tuning": r, "metrics": rep}))
            .collect();
        if out.len() == 1 {
            print_json(&out[0])?;
        } else {
            print_json(&serde_json::json!({"methods": out, "best": results[best].0.method}))?;
        }
    } else {
        for (r, rep) in &results {
            println!("== {}", r.method);
            for ax in &r.axes {
                let g = &ax.gains;
                let notches: Vec<String> = g
                    .notches
                    .iter()
                    .map(|n| format!("{:.1} Hz Q {:.1}", n.freq_hz, n.q))
                    .collect();
                println!(
                    "  {:<5} angle_kp {:8.3}  rate kp {:.4e} ki {:.4e} kd {:.4e}  notches [{}]  ({:.2} s)",
                    ax.axis,
                    g.angle_kp,
                    g.rate_kp,
                    g.rate_ki,
                    g.rate_kd,
                    notches.join(", "),
                    ax.elapsed_s
                );
            }
            print_report(rep);
        }
        if results.len() > 1 {
            println!("best: {}", results[best].0.method);
        }
    }
    Ok(exit_for(&results[best].1))
}

fn run_track(a: TrackArgs) -> anyhow::Result<ExitCode> {
    let cfg = load(a.config.as_deref())?;
    let tc = TrackConfig {
        duration_s: a.duration,
        drift_mps: a.drift_mps,
        standoff_m: a.standoff_ft * 0.3048,
        latency_s: a.latency_ms * 1e-3,
        seed: a.seed,
        ..TrackConfig::default()
    };
    if let Some(path) = &a.frames {
        let log = FrameLog::read(path, a.image_height_px, a.vfov_deg)
            .with_context(|| path.display().to_string())?;
        return run_track_frames(&cfg, &tc, &log, &a);
    }
    #[cfg(feature = "vision")]
    if let Some(video) = &a.video {
        let log = measure_video(
            video,
            a.hfov_deg,
            a.attitude.as_deref(),
            PaletteArg::WhiteHot,
        )?;
        return run_track_frames(&cfg, &tc, &log, &a);
    }
    let r = track(&cfg, &tc)?;
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        plot::track(&r, &dir.join(format!("track.{}", a.format.ext())))?;
    }
    if a.json {
        print_json(&r)?;
    } else {
        println!("pixel pitch {:.3} deg/px", r.deg_per_px);
        for run in [&r.adaptive, &r.servo] {
            println!(
                "{:<9} RMS band offset {:6.2} px, peak {:6.2} px, drift estimate {:+.4} deg/s (true {:+.4})",
                format!("{:?}", run.strategy).to_lowercase(),
                run.rms_offset_px,
                run.peak_offset_px,
                run.drift_estimate_deg_s,
                run.drift_true_deg_s
            );
        }
        println!("improvement of the RMS offset: {:.0} %", r.improvement_pct);
    }
    let diverged = r.adaptive.diverged.as_ref().or(r.servo.diverged.as_ref());
    if let Some(d) = diverged {
        eprintln!("error: unstable: {d}");
        return Ok(ExitCode::from(EXIT_UNSTABLE));
    }
    Ok(ExitCode::SUCCESS)
}
