//! `orchard gimbal track` from a row video's frames, `gimbal measure` and
//! `gimbal render-row`: the CLI side of tracking from frames (issue 18).

use super::*;
#[cfg(feature = "vision")]
use crate::cmd::util::BarProgress;

#[cfg(feature = "vision")]
#[derive(clap::Args)]
pub(super) struct RenderRowArgs {
    /// Output folder (flight.toml, A-baseline.mp4, A-inspection.mp4, truth.json, A-canopy.csv).
    #[arg(long)]
    out: PathBuf,
    /// Scenario (see `orchard dataset list`).
    #[arg(long, default_value = "hadar-hot")]
    scenario: String,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Row section length, ft.
    #[arg(long, default_value_t = 10.0)]
    length_ft: f64,
    /// Camera-to-canopy distance, ft.
    #[arg(long, default_value_t = 30.0)]
    standoff_ft: f64,
    /// Terrain grade along the row, % (ft of rise per 100 ft).
    #[arg(long, default_value_t = 15.0)]
    ground_slope_pct: f64,
    /// Terrain wave amplitude, ft.
    #[arg(long, default_value_t = 0.5)]
    ground_wave_ft: f64,
    /// Terrain wavelength, ft.
    #[arg(long, default_value_t = 10.0)]
    ground_wave_length_ft: f64,
    /// Drone pitch disturbance on the camera, deg (main component's amplitude).
    #[arg(long, default_value_t = 2.5)]
    pitch_deg: f64,
    /// Main period of the pitch disturbance, s.
    #[arg(long, default_value_t = 3.0)]
    pitch_period_s: f64,
}

#[cfg(feature = "vision")]
#[derive(clap::Args)]
pub(super) struct MeasureArgs {
    /// The row video (any container/codec FFmpeg reads).
    video: PathBuf,
    /// Output file: JSON when it ends in .json, CSV otherwise.
    #[arg(long)]
    out: PathBuf,
    /// Horizontal field of view of the camera, deg (FLIR Vue Pro R: 45).
    #[arg(long, default_value_t = 45.0)]
    hfov_deg: f64,
    /// The recording camera's attitude log: CSV with `t_s` and
    /// `camera_tilt_down_deg` columns (the renderer's A-canopy.csv has them).
    /// Without it the camera is taken as level.
    #[arg(long, value_name = "CSV")]
    attitude: Option<PathBuf>,
    /// Palette of the video.
    #[arg(long, value_enum, default_value_t = PaletteArg::WhiteHot)]
    palette: PaletteArg,
}

#[cfg(feature = "vision")]
#[derive(Clone, Copy, ValueEnum)]
pub(super) enum PaletteArg {
    WhiteHot,
    BlackHot,
}

pub(super) fn run_track_frames(
    cfg: &GimbalConfig,
    tc: &TrackConfig,
    log: &FrameLog,
    a: &TrackArgs,
) -> anyhow::Result<ExitCode> {
    let truth = match &a.truth {
        Some(p) => Some(
            FrameLog::read(p, log.image_height_px, log.vfov_deg)
                .with_context(|| p.display().to_string())?,
        ),
        None => None,
    };
    let r = track_frames_scored(
        cfg,
        tc,
        log,
        truth.as_ref().map(|t| t as &dyn CanopyMeasurements),
    )?;
    if let Some(out) = &a.series {
        let mut text = String::from(
            "t_s,hold_px,servo_px,adaptive_px,hold_true_px,servo_true_px,adaptive_true_px\n",
        );
        let cell = |v: f64| {
            if v.is_finite() {
                format!("{v:.3}")
            } else {
                String::new()
            }
        };
        for ((h, s), ad) in r
            .hold
            .series
            .iter()
            .zip(&r.servo.series)
            .zip(&r.adaptive.series)
        {
            text.push_str(&format!(
                "{:.3},{:.3},{:.3},{:.3},{},{},{}\n",
                h[0],
                h[3],
                s[3],
                ad[3],
                cell(h[5]),
                cell(s[5]),
                cell(ad[5])
            ));
        }
        write_atomic(out, text.as_bytes())?;
    }
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        plot::track_frames(&r, &dir.join(format!("track_frames.{}", a.format.ext())))?;
    }
    if a.json {
        print_json(&r)?;
    } else {
        println!(
            "{} frames ({} with the canopy band), {:.1} s",
            r.frames, r.frames_found, r.duration_s
        );
        if let Some(rec) = &r.recorded {
            println!(
                "{:<9} canopy band offset from the image centre: RMS {:6.2} px, peak {:6.2} px (the video as filmed, fixed camera){}",
                "recorded",
                rec.rms_px,
                rec.peak_px,
                r.recorded_true
                    .map(|t| format!("; true: RMS {:6.2} px, peak {:6.2} px", t.rms_px, t.peak_px))
                    .unwrap_or_default()
            );
        }
        for run in [&r.hold, &r.servo, &r.adaptive] {
            let truth = match (run.rms_true_offset_px, run.peak_true_offset_px) {
                (Some(rms), Some(peak)) => format!("; true: RMS {rms:6.2} px, peak {peak:6.2} px"),
                _ => String::new(),
            };
            println!(
                "{:<9} canopy band offset from the image centre: RMS {:6.2} px, peak {:6.2} px{truth}",
                format!("{:?}", run.strategy).to_lowercase(),
                run.rms_offset_px,
                run.peak_offset_px
            );
        }
        if let Some(e) = &r.measure_error {
            println!(
                "measure error (measured - true row): RMS {:.2} px, peak {:.2} px over {} frames",
                e.rms_px, e.peak_px, e.n
            );
        }
        println!(
            "improvement of the RMS offset over no tracking: {:.0} %{}",
            r.improvement_pct,
            r.improvement_true_pct
                .map(|p| format!(" (true: {p:.0} %)"))
                .unwrap_or_default()
        );
    }
    let diverged = [&r.hold, &r.servo, &r.adaptive]
        .into_iter()
        .find_map(|x| x.diverged.as_ref());
    if let Some(d) = diverged {
        eprintln!("error: unstable: {d}");
        return Ok(ExitCode::from(EXIT_UNSTABLE));
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(feature = "vision")]
pub(super) fn render_row(a: RenderRowArgs) -> anyhow::Result<ExitCode> {
    use orchard_datasets::{RenderConfig, Scenario, render_flight};
    let scenario = Scenario::by_name(&a.scenario)?;
    let config = RenderConfig {
        length_ft: Some(a.length_ft),
        standoff_ft: a.standoff_ft,
        clear: false,
        ground_slope_pct: a.ground_slope_pct,
        ground_wave_ft: a.ground_wave_ft,
        ground_wave_length_ft: a.ground_wave_length_ft,
        pitch_disturbance_deg: a.pitch_deg,
        pitch_disturbance_period_s: a.pitch_period_s,
        canopy_truth: true,
        ..RenderConfig::default()
    };
    let bar = BarProgress(progress_bar(0, "render"));
    let summary = render_flight(&scenario, a.seed, &a.out, &config, &bar)
        .with_context(|| format!("rendering into {}", a.out.display()))?;
    drop(bar);
    let frames = summary.truth.rows[0].runs.inspection.frames.len();
    println!(
        "{}: {frames} inspection frames; wrote {} ({})",
        scenario.name,
        a.out.display(),
        summary.files.join(", ")
    );
    Ok(ExitCode::SUCCESS)
}

/// Reads `t_s` and `camera_tilt_down_deg` from a CSV attitude log.
#[cfg(feature = "vision")]
fn read_attitude(path: &Path) -> anyhow::Result<Vec<(f64, f64)>> {
    let mut r = csv::Reader::from_path(path).with_context(|| path.display().to_string())?;
    let head = r.headers()?.clone();
    let col = |name: &str| {
        head.iter()
            .position(|h| h.trim() == name)
            .with_context(|| format!("{}: no `{name}` column", path.display()))
    };
    let (it, ia) = (col("t_s")?, col("camera_tilt_down_deg")?);
    let mut out = Vec::new();
    for (n, rec) in r.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: line {}", path.display(), n + 2))?;
        let num = |i: usize| -> anyhow::Result<f64> {
            rec.get(i)
                .unwrap_or("")
                .trim()
                .parse::<f64>()
                .with_context(|| format!("{}: line {}: not a number", path.display(), n + 2))
        };
        out.push((num(it)?, num(ia)?));
    }
    Ok(out)
}

#[cfg(feature = "vision")]
pub(super) fn measure_video(
    video: &Path,
    hfov_deg: f64,
    attitude: Option<&Path>,
    palette: PaletteArg,
) -> anyhow::Result<FrameLog> {
    use orchard_pipeline::canopy_track::{BandConfig, measure_video as measure};
    let attitude = attitude.map(read_attitude).transpose()?;
    let cfg = BandConfig {
        palette: match palette {
            PaletteArg::WhiteHot => orchard_formats::Palette::WhiteHot,
            PaletteArg::BlackHot => orchard_formats::Palette::BlackHot,
        },
        ..BandConfig::default()
    };
    let m = measure(video, hfov_deg, attitude.as_deref(), &cfg)
        .with_context(|| video.display().to_string())?;
    for w in &m.warnings {
        eprintln!("warning: {w}");
    }
    let text = m.to_json()?;
    FrameLog::from_json(&text).with_context(|| format!("measuring {}", video.display()))
}

#[cfg(feature = "vision")]
pub(super) fn measure(a: MeasureArgs) -> anyhow::Result<ExitCode> {
    let log = measure_video(&a.video, a.hfov_deg, a.attitude.as_deref(), a.palette)?;
    let json = a
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let text = if json {
        serde_json::to_string_pretty(&log)?
    } else {
        log.to_csv()
    };
    write_atomic(&a.out, text.as_bytes())?;
    let found = log
        .frames
        .iter()
        .filter(|f| f.canopy_row_px.is_some())
        .count();
    println!(
        "{}: canopy band found in {found} of {} frames ({} px high, {:.2} deg vertical field of view); wrote {}",
        a.video.display(),
        log.frames.len(),
        log.image_height_px,
        log.vfov_deg,
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
