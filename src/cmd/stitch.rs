//! `orchard stitch VIDEO --out DIR [--standoff-ft F --hfov-deg D]`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use orchard_pipeline::geometry;
use orchard_pipeline::stitch::{Direction, StitchConfig, stitch_video};

use super::util;

/// Flight direction flag.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum DirectionArg {
    /// Row position grows as the video plays.
    Forward,
    /// Row position shrinks as the video plays.
    Reverse,
}

/// Arguments of `orchard stitch`.
#[derive(clap::Args)]
pub struct StitchArgs {
    /// The thermal row video (MP4/MOV, H.264/H.265/MPEG-4, yuv420p or gray).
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
    let result = stitch_video(&args.video, &config, &bar);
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
        "link_residual_px": result.link_residual_px,
        "out": args.out.display().to_string(),
        "warnings": result.warnings,
    });
    if args.json {
        util::print_json(&summary)?;
    } else {
        println!(
            "stitched {} frames ({} keyframes) into a {}x{} panorama: {}",
            result.frames.len(),
            result.keyframes,
            result.panorama.width,
            result.panorama.height,
            args.out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
