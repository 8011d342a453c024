//! `orchard stitch PATH --out DIR [--standoff-ft F --hfov-deg D]`: PATH is a video, a folder
//! of stills, a glob in quotes or a `f%04d.tiff` sequence (FORMATS.md 5.1).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use orchard_pipeline::geometry;
use orchard_pipeline::stitch::source::{LinearScale, Palette, RadiometryOptions};
use orchard_pipeline::stitch::{Direction, SourceOptions, StitchConfig, stitch_path};

use super::util;

/// Flight direction flag.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum DirectionArg {
    /// Row position grows as the video plays.
    Forward,
    /// Row position shrinks as the video plays.
    Reverse,
}

/// Scale of 16-bit TIFF/PNG counts.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum CountsScaleArg {
    /// Raw counts as stored.
    Raw,
    /// FLIR TLinear high resolution: counts x 0.04 - 273.15 deg C.
    FlirHigh,
    /// FLIR TLinear low resolution: counts x 0.4 - 273.15 deg C.
    FlirLow,
}

/// The palette a run must be in.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum PaletteArg {
    /// Grey (white-hot or black-hot).
    Grey,
    /// FLIR/DJI iron-red.
    Ironred,
    /// Rainbow.
    Rainbow,
    /// Turbo.
    Turbo,
}

/// Arguments of `orchard stitch`.
#[derive(clap::Args)]
pub struct StitchArgs {
    /// The thermal row video (MP4/MOV, H.264/H.265/MPEG-4, yuv420p or gray), a folder of
    /// stills (FLIR/DJI R-JPEG, 16-bit or float TIFF, 16-bit PNG), a glob in quotes
    /// ("A/*.jpg") or a numbered sequence (A/f%04d.tiff).
    pub video: PathBuf,
    /// Output folder: panorama.png, panorama.tiff, frames.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Camera-to-canopy distance, feet (with --hfov-deg gives ft_per_px).
    #[arg(long, requires = "hfov_deg")]
    pub standoff_ft: Option<f64>,
    /// Horizontal field of view of the camera, degrees.
    #[arg(long, requires = "standoff_ft")]
    pub hfov_deg: Option<f64>,
    /// Which way the row position runs as the video plays (panorama x grows with row position).
    #[arg(long, value_enum, default_value = "forward")]
    pub direction: DirectionArg,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
    /// FLIR stills: object emissivity (files often carry 1.00; a canopy is about 0.95-0.98).
    #[arg(long)]
    pub emissivity: Option<f64>,
    /// FLIR stills: reflected apparent temperature, deg F (the sky's).
    #[arg(long)]
    pub reflected_temp_f: Option<f64>,
    /// FLIR stills: air temperature, deg F.
    #[arg(long)]
    pub air_temp_f: Option<f64>,
    /// FLIR stills: relative humidity, percent.
    #[arg(long)]
    pub humidity_pct: Option<f64>,
    /// Scale of 16-bit TIFF/PNG counts.
    #[arg(long, value_enum, default_value = "raw")]
    pub counts_scale: CountsScaleArg,
    /// The palette the input must be in (default: grey or any known palette, with a warning).
    #[arg(long, value_enum)]
    pub palette: Option<PaletteArg>,
}

fn f_to_c(f: f64) -> f64 {
    (f - 32.0) / 1.8
}

/// The still-reading options of the arguments (FLIR distance = the standoff when given).
fn source_options(args: &StitchArgs) -> SourceOptions {
    SourceOptions {
        radiometry: RadiometryOptions {
            emissivity: args.emissivity,
            object_distance_m: args.standoff_ft.map(|f| f * 0.3048),
            reflected_temp_c: args.reflected_temp_f.map(f_to_c),
            atmospheric_temp_c: args.air_temp_f.map(f_to_c),
            relative_humidity: args.humidity_pct.map(|h| h / 100.0),
            scale: match args.counts_scale {
                CountsScaleArg::Raw => None,
                CountsScaleArg::FlirHigh => Some(LinearScale::FLIR_TLINEAR_HIGH_RES),
                CountsScaleArg::FlirLow => Some(LinearScale::FLIR_TLINEAR_LOW_RES),
            },
            ..RadiometryOptions::default()
        },
        expected_palette: args.palette.map(|p| match p {
            PaletteArg::Grey => Palette::Grey,
            PaletteArg::Ironred => Palette::IronRed,
            PaletteArg::Rainbow => Palette::Rainbow,
            PaletteArg::Turbo => Palette::Turbo,
        }),
        check_video_palette: true,
    }
}

/// Runs `orchard stitch`.
pub fn run(args: StitchArgs) -> anyhow::Result<ExitCode> {
    let config = StitchConfig {
        direction: match args.direction {
            DirectionArg::Forward => Direction::Forward,
            DirectionArg::Reverse => Direction::Reverse,
        },
        ..StitchConfig::default()
    };
    let bar = util::BarProgress(util::progress_bar(0, "stitching"));
    let result = stitch_path(&args.video, &config, &source_options(&args), &bar);
    drop(bar);
    let result = result?;
    let ft_per_px = match (args.standoff_ft, args.hfov_deg) {
        (Some(s), Some(h)) => Some(geometry::ft_per_px(s, h, result.width)?),
        _ => None,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let png = args.out.join("panorama.png");
    let tiff = args.out.join("panorama.tiff");
    let frames = args.out.join("frames.json");
    result.panorama.write_png(&png)?;
    result.panorama.write_tiff(&tiff)?;
    let doc = result.frames_json(ft_per_px);
    util::write_atomic(&frames, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    for w in &result.warnings {
        eprintln!("warning: {w}");
    }
    let summary = serde_json::json!({
        "video": args.video.display().to_string(),
        "frames": result.frames.len(),
        "keyframes": result.keyframes,
        "panorama_size": [result.panorama.width, result.panorama.height],
        "ft_per_px": ft_per_px,
        "mirrored": result.mirrored,
        "units": result.units,
        "link_residual_px": result.link_residual_px,
        "out": args.out.display().to_string(),
        "warnings": result.warnings,
    });
    if args.json {
        util::print_json(&summary)?;
    } else {
        println!(
            "stitched {} frames ({} keyframes) into a {}x{} panorama in {}: {}",
            result.frames.len(),
            result.keyframes,
            result.panorama.width,
            result.panorama.height,
            result.units.name(),
            args.out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
