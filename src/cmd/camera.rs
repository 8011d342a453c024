//! `orchard radiometry` and `orchard telemetry`: real camera files
//! (FORMATS.md section 5.1), through `orchard-camera`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use orchard_camera::radiometry::{LinearScale, write_tiff_f32};
use orchard_camera::srt::{Record, SrtOptions};
use orchard_camera::{RadiometryOptions, Unit};
use serde::Serialize;

/// Writes `text` to stdout; a closed stdout ends the output quietly.
fn emit(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("writing to stdout"),
    }
}

fn emit_json<T: Serialize>(value: &T) -> anyhow::Result<()> {
    emit(&(serde_json::to_string_pretty(value).context("serialising JSON output")? + "\n"))
}

fn warn_all(warnings: &[String]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

/// Output temperature unit.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum UnitArg {
    /// Degrees Fahrenheit.
    #[value(name = "degF")]
    DegF,
    /// Degrees Celsius.
    #[value(name = "degC")]
    DegC,
}

/// Scale of 16-bit TIFF/PNG counts.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ScaleArg {
    /// Raw counts (no scale).
    Raw,
    /// FLIR TLinear high resolution: counts x 0.04 - 273.15 deg C.
    FlirHigh,
    /// FLIR TLinear low resolution: counts x 0.4 - 273.15 deg C.
    FlirLow,
}

/// `orchard radiometry FILE --out OUT.tiff`.
#[derive(Debug, Args)]
pub struct RadiometryArgs {
    /// A radiometric still: FLIR FFF or DJI R-JPEG, 16-bit or float TIFF, 16-bit PNG.
    pub file: PathBuf,
    /// One-band float32 TIFF to write (temperatures, or raw counts when the
    /// camera has no validated temperature model).
    #[arg(long)]
    pub out: PathBuf,
    /// Temperature unit of the output.
    #[arg(long, value_enum, default_value = "degF")]
    pub unit: UnitArg,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
    /// Object emissivity (FLIR; files often say 1.00: set ~0.95-0.98 for leaves).
    #[arg(long)]
    pub emissivity: Option<f64>,
    /// Camera-to-object distance in metres (FLIR; files often carry a default).
    #[arg(long)]
    pub distance_m: Option<f64>,
    /// Reflected apparent temperature, deg C (FLIR).
    #[arg(long)]
    pub reflected_c: Option<f64>,
    /// Air temperature, deg C (FLIR).
    #[arg(long)]
    pub air_c: Option<f64>,
    /// Relative humidity in percent (FLIR).
    #[arg(long)]
    pub humidity_pct: Option<f64>,
    /// Scale of 16-bit TIFF/PNG counts.
    #[arg(long, value_enum, default_value = "raw")]
    pub scale: ScaleArg,
}

#[derive(Serialize)]
struct RadiometryJson<'a> {
    file: String,
    format: &'static str,
    camera: Option<&'a str>,
    width: u32,
    height: u32,
    unit: &'static str,
    min: Option<f64>,
    max: Option<f64>,
    mean: Option<f64>,
    parameters: &'a orchard_camera::radiometry::Parameters,
    out: String,
    warnings: &'a [String],
}

/// Runs `orchard radiometry`.
///
/// # Errors
/// Unreadable or non-radiometric input, or the TIFF cannot be written.
pub fn run_radiometry(a: RadiometryArgs) -> anyhow::Result<ExitCode> {
    let options = RadiometryOptions {
        emissivity: a.emissivity,
        object_distance_m: a.distance_m,
        reflected_temp_c: a.reflected_c,
        atmospheric_temp_c: a.air_c,
        relative_humidity: a.humidity_pct.map(|h| h / 100.0),
        scale: match a.scale {
            ScaleArg::Raw => None,
            ScaleArg::FlirHigh => Some(LinearScale::FLIR_TLINEAR_HIGH_RES),
            ScaleArg::FlirLow => Some(LinearScale::FLIR_TLINEAR_LOW_RES),
        },
        ..RadiometryOptions::default()
    };
    let mut frame = orchard_camera::read_radiometric_with(&a.file, &options)?;
    let want = match a.unit {
        UnitArg::DegF => Unit::DegF,
        UnitArg::DegC => Unit::DegC,
    };
    if frame.unit.is_temperature() {
        frame.convert_to(want)?;
    } else {
        frame.warnings.push(format!(
            "{}: no validated temperature model for this file: {} written in {}",
            a.file.display(),
            a.out.display(),
            frame.unit.name()
        ));
    }
    write_tiff_f32(&a.out, &frame)?;
    warn_all(&frame.warnings);
    let stats = frame.stats();
    if a.json {
        emit_json(&RadiometryJson {
            file: a.file.display().to_string(),
            format: frame.format.name(),
            camera: frame.camera.as_deref(),
            width: frame.width,
            height: frame.height,
            unit: frame.unit.name(),
            min: stats.map(|s| s.min),
            max: stats.map(|s| s.max),
            mean: stats.map(|s| s.mean),
            parameters: &frame.parameters,
            out: a.out.display().to_string(),
            warnings: &frame.warnings,
        })?;
    } else {
        let range = stats.map_or("no finite value".to_string(), |s| {
            format!("{:.2}..{:.2} (mean {:.2})", s.min, s.max, s.mean)
        });
        emit(&format!(
            "{} ({}, {}x{}): {} {range} -> {}\n",
            a.file.display(),
            frame.format.name(),
            frame.width,
            frame.height,
            frame.unit.name(),
            a.out.display()
        ))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// `orchard telemetry FILE`.
#[derive(Debug, Args)]
pub struct TelemetryArgs {
    /// A DJI `.SRT`, a video with its `.SRT` beside it, a still with EXIF/XMP,
    /// or a folder / glob of stills.
    pub file: String,
    /// Print the records as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct TelemetryJson<'a> {
    source: String,
    dialect: &'static str,
    records: &'a [Record],
    warnings: &'a [String],
}

fn has_ext(p: &Path, exts: &[&str]) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| exts.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// The `.SRT` beside a video (same stem, `.SRT` or `.srt`).
fn srt_beside(video: &Path) -> Option<PathBuf> {
    ["SRT", "srt", "Srt"]
        .iter()
        .map(|e| video.with_extension(e))
        .find(|p| p.is_file())
}

/// Runs `orchard telemetry`.
///
/// # Errors
/// No telemetry in the file (e.g. an SRT without a cue), unreadable input.
pub fn run_telemetry(a: TelemetryArgs) -> anyhow::Result<ExitCode> {
    let path = Path::new(&a.file);
    let (source, dialect, records, warnings) = if path.is_file() && has_ext(path, &["srt"]) {
        let t = orchard_camera::srt::read_srt(path, &SrtOptions::default())?;
        (t.source, t.dialect.name(), t.records, t.warnings)
    } else if path.is_file() && has_ext(path, &["mp4", "mov", "m4v"]) {
        let Some(srt) = srt_beside(path) else {
            bail!(
                "{}: no .SRT telemetry beside the video (looked for {})",
                path.display(),
                path.with_extension("SRT").display()
            );
        };
        let t = orchard_camera::srt::read_srt(&srt, &SrtOptions::default())?;
        (t.source, t.dialect.name(), t.records, t.warnings)
    } else {
        let files = orchard_camera::list_stills(&a.file)?;
        let (stills, mut warnings) = orchard_camera::exif::records_from_stills(&files)?;
        for s in &stills {
            warnings.extend(s.warnings.iter().cloned());
        }
        let records: Vec<Record> = stills.into_iter().map(|s| s.record).collect();
        (PathBuf::from(&a.file), "exif", records, warnings)
    };
    warn_all(&warnings);
    if a.json {
        emit_json(&TelemetryJson {
            source: source.display().to_string(),
            dialect,
            records: &records,
            warnings: &warnings,
        })?;
    } else {
        let fixes = records.iter().filter(|r| r.lat_deg.is_some()).count();
        let mut text = format!(
            "{}: {} records ({dialect}), {fixes} with a position fix\n",
            source.display(),
            records.len()
        );
        let fmt = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |x| format!("{x:.d$}"));
        for r in records.iter().take(5).chain(records.iter().skip(5).last()) {
            text.push_str(&format!(
                "  t {:>9.3} s  lat {:>11}  lon {:>11}  rel {:>7} m  abs {:>8} m  gimbal p/y/r {}/{}/{}\n",
                r.t_s,
                fmt(r.lat_deg, 6),
                fmt(r.lon_deg, 6),
                fmt(r.rel_alt_m, 1),
                fmt(r.abs_alt_m, 1),
                fmt(r.gimbal_pitch_deg, 1),
                fmt(r.gimbal_yaw_deg, 1),
                fmt(r.gimbal_roll_deg, 1)
            ));
        }
        emit(&text)?;
    }
    Ok(ExitCode::SUCCESS)
}
