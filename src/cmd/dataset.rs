//! `orchard dataset ...`: synthetic flights with ground truth.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::ValueEnum;
use orchard_datasets::camera::CameraModel;
use orchard_datasets::formats::{Direction, Palette};
use orchard_datasets::render::AgcKind;
use orchard_datasets::scenario::Scenario;
use orchard_datasets::{RenderConfig, Strength, family, render_flight};

use super::util;

/// Arguments of `orchard dataset`.
#[derive(clap::Args)]
pub struct DatasetArgs {
    #[command(subcommand)]
    command: DatasetCommand,
}

#[derive(clap::Subcommand)]
enum DatasetCommand {
    /// Render a synthetic flight: DIR/flight.toml, the videos and DIR/truth.json.
    Render(RenderArgs),
    /// List the built-in scenarios.
    List,
}

#[derive(Clone, Copy, ValueEnum)]
enum PaletteArg {
    WhiteHot,
    BlackHot,
}

#[derive(Clone, Copy, ValueEnum)]
enum StrengthArg {
    None,
    Normal,
    Strong,
}

impl From<StrengthArg> for Strength {
    fn from(s: StrengthArg) -> Self {
        match s {
            StrengthArg::None => Strength::None,
            StrengthArg::Normal => Strength::Normal,
            StrengthArg::Strong => Strength::Strong,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum AgcKindArg {
    /// Linear between smoothed percentiles.
    Linear,
    /// Plateau histogram equalisation.
    Plateau,
}

#[derive(Clone, Copy, ValueEnum)]
enum ResolutionArg {
    #[value(name = "336x256")]
    R336,
    #[value(name = "640x512")]
    R640,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Scenario: hadar-hot, hadar-cold, spinner-cold, spinner-hot, clean, mixed-long.
    #[arg(long)]
    scenario: String,
    /// RNG seed: the same seed and options give the same files.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Row section length in feet (default: the scenario's, e.g. 78 ft for hadar-hot).
    #[arg(long, allow_negative_numbers = true)]
    length_ft: Option<f64>,
    /// Thermal palette.
    #[arg(long, value_enum, default_value = "white-hot")]
    palette: PaletteArg,
    /// Camera resolution (FLIR Vue Pro R 336 or 640).
    #[arg(long, value_enum, default_value = "336x256")]
    resolution: ResolutionArg,
    /// Fly the row from its far end back to its start.
    #[arg(long)]
    reverse: bool,
    /// Gimbal jitter and altitude drift.
    #[arg(long, value_enum, default_value = "normal")]
    jitter: StrengthArg,
    /// Automatic gain control: none (fixed mapping), normal, strong (fast, clipping).
    #[arg(long, value_enum, default_value = "normal")]
    agc: StrengthArg,
    /// Kind of automatic gain control: linear percentiles or plateau histogram equalisation.
    #[arg(long, value_enum, default_value = "linear")]
    agc_kind: AgcKindArg,
    /// Scene family: orchard (the original model), trellis, drift (see datasets/README.md).
    #[arg(long, default_value = "orchard")]
    family: String,
    /// Rows in the flight (A, B, ...); every second row is flown the other way.
    #[arg(long, default_value_t = 1)]
    rows: usize,
    /// Also write the visible-light video of the inspection pass (A-rgb.mp4).
    #[arg(long)]
    rgb: bool,
    /// Skip the clear (no spray) run.
    #[arg(long)]
    no_clear: bool,
    /// Camera-to-canopy distance, feet.
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    standoff_ft: f64,
    /// Mean ground speed, feet per second.
    #[arg(long, default_value_t = 1.5, allow_negative_numbers = true)]
    speed_ft_s: f64,
    /// GPS noise of the .SRT written beside each video, metres (1 sigma per axis).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    srt_noise_m: f64,
    /// Row A's 0 ft end as LAT,LON degrees (default: drawn from the seed).
    #[arg(long, value_parser = parse_lat_lon, allow_negative_numbers = true)]
    geo_origin: Option<(f64, f64)>,
    /// Row A's geodesic azimuth, degrees clockwise from north (default: drawn from the seed).
    #[arg(long, allow_negative_numbers = true)]
    row_bearing_deg: Option<f64>,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `orchard dataset`.
pub fn run(args: DatasetArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        DatasetCommand::Render(a) => render(a),
        DatasetCommand::List => {
            for s in Scenario::all() {
                println!(
                    "{:<13} {:>5} ft  {}",
                    s.name, s.default_length_ft, s.description
                );
            }
            println!(
                "scene families (--family): {} (default {})",
                family::NAMES.join(", "),
                family::DEFAULT_FAMILY
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `LAT,LON` in degrees.
fn parse_lat_lon(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: expected LAT,LON (e.g. 42.8735,-85.2590)"))?;
    let p = |v: &str| {
        v.trim()
            .parse::<f64>()
            .map_err(|e| format!("{s:?}: {v:?} is not a number ({e})"))
    };
    Ok((p(a)?, p(b)?))
}

fn render(a: RenderArgs) -> anyhow::Result<ExitCode> {
    let scenario = Scenario::by_name(&a.scenario)?;
    let config = RenderConfig {
        camera: match a.resolution {
            ResolutionArg::R336 => CameraModel::vue_pro_336(),
            ResolutionArg::R640 => CameraModel::vue_pro_640(),
        },
        palette: match a.palette {
            PaletteArg::WhiteHot => Palette::WhiteHot,
            PaletteArg::BlackHot => Palette::BlackHot,
        },
        direction: if a.reverse {
            Direction::Reverse
        } else {
            Direction::Forward
        },
        length_ft: a.length_ft,
        standoff_ft: a.standoff_ft,
        speed_ft_s: a.speed_ft_s,
        jitter: a.jitter.into(),
        agc: a.agc.into(),
        rgb: a.rgb,
        clear: !a.no_clear,
        family: family::check_name(&a.family)?.to_string(),
        rows: a.rows,
        agc_kind: match a.agc_kind {
            AgcKindArg::Linear => AgcKind::Linear,
            AgcKindArg::Plateau => AgcKind::Plateau,
        },
        srt_noise_m: a.srt_noise_m,
        geo_origin: a.geo_origin,
        row_bearing_deg: a.row_bearing_deg,
        ..RenderConfig::default()
    };
    let bar = util::BarProgress(util::progress_bar(0, scenario.name));
    let summary = render_flight(&scenario, a.seed, &a.out, &config, &bar)
        .with_context(|| format!("rendering {} into {}", scenario.name, a.out.display()))?;
    drop(bar);
    let rows = &summary.truth.rows;
    let row = &rows[0];
    let faults: Vec<String> = rows
        .iter()
        .flat_map(|r| r.emitters.iter())
        .filter(|e| e.zone.is_some())
        .map(|e| {
            format!(
                "{} {}{}",
                e.id,
                e.status.as_str(),
                e.zone
                    .map(|z| format!(" ({})", z.as_str()))
                    .unwrap_or_default()
            )
        })
        .collect();
    if a.json {
        util::print_json(&serde_json::json!({
            "out": a.out,
            "scenario": scenario.name,
            "seed": a.seed,
            "family": config.family,
            "rows": rows.len(),
            "files": summary.files,
            "frames": summary.frames_written,
            "inspection_frames": row.runs.inspection.frames.len(),
            "emitters": rows.iter().map(|r| r.emitters.len()).sum::<usize>(),
            "faults": faults,
        }))?;
    } else {
        println!(
            "{}: {} emitters, faults: {}; {} frames in {} videos; wrote {}",
            scenario.name,
            rows.iter().map(|r| r.emitters.len()).sum::<usize>(),
            if faults.is_empty() {
                "none".to_string()
            } else {
                faults.join(", ")
            },
            summary.frames_written,
            summary.files.iter().filter(|f| f.ends_with(".mp4")).count(),
            a.out.join("flight.toml").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
