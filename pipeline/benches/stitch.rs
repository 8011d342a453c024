//! Stitching speed and accuracy, measured in one run (a bench binary, `harness = false`):
//!
//! 1. decode-only time of the video with ffmpeg-next (`video::count_frames`);
//! 2. `orchard`'s `stitch_video` on the same video (2 cores via rayon), its
//!    along-row drift against the truth and the process' peak RSS;
//! 3. OpenCV's own `Stitcher` in SCANS mode on the same keyframes: time,
//!    status and drift against the truth.
//!
//! ```sh
//! cargo bench -p orchard-pipeline --bench stitch
//! # a rendered flight instead of the built-in sweep:
//! ORCHARD_BENCH_VIDEO=flight/A-inspection.mp4 ORCHARD_BENCH_TRUTH=flight/truth.json \
//!   cargo bench -p orchard-pipeline --bench stitch
//! ```
//! The built-in input is a 6000-frame 336x256 sweep over a procedural canopy
//! (about 1.45 px per frame, strong AGC, fixed-pattern noise, jitter), cached in
//! `target/bench-data/`.

use std::path::{Path, PathBuf};
use std::time::Instant;

#[cfg(feature = "opencv-stitcher")]
use opencv::core::{Mat, Vector};
#[cfg(feature = "opencv-stitcher")]
use opencv::prelude::*;
#[cfg(feature = "opencv-stitcher")]
use opencv::{imgproc, stitching};
use orchard_datasets::synth::{Scene, SweepConfig, fit_offset_scale, sweep_video};
use orchard_pipeline::stitch::{StitchConfig, StitchResult, no_progress, stitch_video};
#[cfg(feature = "opencv-stitcher")]
use orchard_pipeline::video::FrameReader;
use orchard_pipeline::video::count_frames;

type BoxResult<T> = Result<T, Box<dyn std::error::Error>>;
/// OpenCV Stitcher outcome: seconds, status, and (keyframe, panorama x) of each placed frame.
#[cfg(feature = "opencv-stitcher")]
type ScansOutcome = (f64, String, Vec<(usize, f64)>);

/// Frames of the built-in sweep (a 300 ft row at 1.5 ft/s and 30 fps).
const SWEEP_FRAMES: usize = 6000;
/// Timed repetitions; the minimum is reported.
const REPEATS: usize = 3;
/// At most this many keyframes go to OpenCV's Stitcher (its pairwise matching is quadratic).
#[cfg(feature = "opencv-stitcher")]
const DEFAULT_CV_MAX_KEYFRAMES: usize = 80;

/// Truth: the x of each frame's reference point along the row, in one unit per frame.
fn builtin_video(dir: &Path) -> BoxResult<(PathBuf, Vec<f64>)> {
    std::fs::create_dir_all(dir)?;
    let video = dir.join("sweep-6000.mp4");
    let truth_path = dir.join("sweep-6000.truth.json");
    if video.is_file() && truth_path.is_file() {
        let truth: Vec<f64> = serde_json::from_str(&std::fs::read_to_string(&truth_path)?)?;
        return Ok((video, truth));
    }
    let cfg = SweepConfig::strong(SWEEP_FRAMES, 2026);
    let scene_w = (SWEEP_FRAMES as f64 * cfg.speed_px * 1.3) as usize + cfg.frame_w + 64;
    let scene = Scene::canopy(scene_w, 300, 99);
    let truth = sweep_video(&scene, &cfg, &video)?;
    let xs: Vec<f64> = truth.corner_px.iter().map(|c| c[0]).collect();
    std::fs::write(&truth_path, serde_json::to_string(&xs)?)?;
    Ok((video, xs))
}

/// Truth from a dataset's truth.json: the first row's run whose video matches.
fn dataset_truth(path: &Path, video: &Path) -> BoxResult<Vec<f64>> {
    let truth = orchard_datasets::formats::Truth::load(path)?;
    let name = video
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    for row in &truth.rows {
        let runs = [
            Some(&row.runs.baseline),
            Some(&row.runs.inspection),
            row.runs.clear.as_ref(),
        ];
        for run in runs.into_iter().flatten() {
            if run.video.as_deref().is_some_and(|v| v.ends_with(&name)) {
                return Ok(run.frames.iter().map(|f| f.row_ft).collect());
            }
        }
    }
    Ok(truth.frames.iter().map(|f| f.row_ft).collect())
}

/// Fits `est = a + b * truth`, returns (b, max |residual| in truth units).
fn drift(truth: &[f64], est: &[f64]) -> (f64, f64) {
    let (b, max_est) = fit_offset_scale(truth, est);
    (b, max_est / b.abs())
}

fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn centre_x(res: &StitchResult, i: usize) -> f64 {
    let sign = if res.mirrored { -1.0 } else { 1.0 };
    sign * res.frame_centre(i).map_or(f64::NAN, |c| c[0])
}

#[cfg(feature = "opencv-stitcher")]
fn opencv_scans(
    video: &Path,
    keys: &[usize],
    w: usize,
    h: usize,
    clahe: bool,
) -> BoxResult<ScansOutcome> {
    let mut eq = imgproc::create_clahe(2.0, opencv::core::Size::new(8, 8))?;
    // Decode the keyframes as BGR (the Stitcher wants 3 channels).
    let mut images: Vector<Mat> = Vector::new();
    let mut reader = FrameReader::open(video)?;
    let mut next = 0;
    while let Some(f) = reader.next_frame()? {
        if next < keys.len() && f.index == keys[next] {
            let grey = Mat::new_rows_cols_with_data(h as i32, w as i32, &f.data)?;
            let mut stretched = Mat::default();
            if clahe {
                eq.apply(&grey, &mut stretched)?;
            } else {
                stretched = grey.try_clone()?;
            }
            let mut bgr = Mat::default();
            imgproc::cvt_color_def(&stretched, &mut bgr, imgproc::COLOR_GRAY2BGR)?;
            images.push(bgr);
            next += 1;
        }
    }
    let t0 = Instant::now();
    let mut stitcher = stitching::Stitcher::create(stitching::Stitcher_Mode::SCANS)?;
    let mut pano = Mat::default();
    let status = stitcher.stitch(&images, &mut pano);
    let secs = t0.elapsed().as_secs_f64();
    let status = match status {
        Ok(s) => format!("{s:?}"),
        Err(e) => format!("error: {e}"),
    };
    let mut centres = Vec::new();
    if status == "OK" {
        let comp = stitcher.component()?;
        let cams = stitcher.cameras()?;
        for (k, cam) in comp.iter().zip(cams.iter()) {
            let r = cam.r();
            let mut rr = Mat::default();
            r.convert_to_def(&mut rr, opencv::core::CV_64F)?;
            let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
            let at = |i: i32, j: i32| -> f64 { rr.at_2d::<f64>(i, j).copied().unwrap_or(f64::NAN) };
            let x = at(0, 0) * cx + at(0, 1) * cy + at(0, 2);
            let z = at(2, 0) * cx + at(2, 1) * cy + at(2, 2);
            centres.push((keys[k as usize], x / z));
        }
    }
    Ok((secs, status, centres))
}

fn main() -> BoxResult<()> {
    // `cargo bench` passes `--bench`; nothing else is read from the command line.
    let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target"),
        PathBuf::from,
    );
    let (video, truth) = match std::env::var_os("ORCHARD_BENCH_VIDEO") {
        Some(v) => {
            let v = PathBuf::from(v);
            let truth = match std::env::var_os("ORCHARD_BENCH_TRUTH") {
                Some(t) => dataset_truth(Path::new(&t), &v)?,
                None => Vec::new(),
            };
            (v, truth)
        }
        None => builtin_video(&target.join("bench-data"))?,
    };
    // ORCHARD_BENCH_FEATURES=1 measures the opt-in feature links.
    let config = StitchConfig {
        feature_links: std::env::var("ORCHARD_BENCH_FEATURES").is_ok_and(|v| v == "1"),
        ..StitchConfig::default()
    };
    println!("feature links: {}", config.feature_links);
    println!("video: {}", video.display());
    println!("rayon threads: {}", rayon::current_num_threads());

    let mut decode_s = f64::INFINITY;
    let mut frames = 0;
    for _ in 0..REPEATS {
        let t0 = Instant::now();
        frames = count_frames(&video)?;
        decode_s = decode_s.min(t0.elapsed().as_secs_f64());
    }
    println!(
        "decode only: {frames} frames in {decode_s:.3} s ({:.0} frames/s)",
        frames as f64 / decode_s
    );

    let mut stitch_s = f64::INFINITY;
    let mut result = None;
    for _ in 0..REPEATS {
        let t0 = Instant::now();
        let r = stitch_video(&video, &config, &no_progress)?;
        stitch_s = stitch_s.min(t0.elapsed().as_secs_f64());
        result = Some(r);
    }
    let res = result.ok_or("no stitch run")?;
    println!(
        "orchard stitch: {} frames in {stitch_s:.3} s ({:.3} ms/frame), {:.2}x decode-only; {} keyframes, {} composited, panorama {}x{}",
        res.frames.len(),
        1e3 * stitch_s / res.frames.len() as f64,
        stitch_s / decode_s,
        res.keyframes,
        res.composited,
        res.panorama.width,
        res.panorama.height
    );
    if let Some(rss) = peak_rss_mib() {
        println!("peak RSS of this process: {rss:.0} MiB");
    }
    let n = truth.len().min(res.frames.len());
    if n > 1 {
        let est: Vec<f64> = (0..n).map(|i| centre_x(&res, i)).collect();
        let (scale, max) = drift(&truth[..n], &est);
        println!(
            "orchard drift vs truth, all frames: max {max:.3} truth units after offset+scale fit (scale {scale:.5} px per unit)"
        );
    }
    #[cfg(feature = "opencv-stitcher")]
    opencv_comparison(&video, &res, stitch_s, &truth)?;
    #[cfg(not(feature = "opencv-stitcher"))]
    println!("OpenCV Stitcher comparison skipped (build with --features opencv-stitcher)");
    Ok(())
}

/// OpenCV's `Stitcher` (SCANS) on our keyframes: time, status and drift
/// against the truth, next to ours on the same frame span.
#[cfg(feature = "opencv-stitcher")]
fn opencv_comparison(
    video: &Path,
    res: &StitchResult,
    stitch_s: f64,
    truth: &[f64],
) -> BoxResult<()> {
    let cv_max: usize = std::env::var("ORCHARD_BENCH_CV_MAX")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_CV_MAX_KEYFRAMES);
    let keys: Vec<usize> = res
        .frames
        .iter()
        .filter(|f| f.keyframe)
        .map(|f| f.index)
        .take(cv_max)
        .collect();
    let (mut cv_s, mut status, mut cv_centres) =
        opencv_scans(video, &keys, res.width, res.height, false)?;
    println!(
        "OpenCV Stitcher SCANS on {} raw keyframes: {cv_s:.3} s, status {status}, {} placed",
        keys.len(),
        cv_centres.len()
    );
    if cv_centres.is_empty() {
        (cv_s, status, cv_centres) = opencv_scans(video, &keys, res.width, res.height, true)?;
        println!(
            "OpenCV Stitcher SCANS on {} CLAHE-stretched keyframes: {cv_s:.3} s, status {status}, {} placed",
            keys.len(),
            cv_centres.len()
        );
    }
    // Our time on the same frames: the share of the whole-video time those keyframes span.
    let span = keys.last().map_or(0, |&k| k + 1);
    let ours_same = stitch_s * span as f64 / res.frames.len().max(1) as f64;
    println!(
        "speed: orchard stitches the {span} frames those keyframes span in ~{ours_same:.3} s: {:.1}x faster than OpenCV",
        cv_s / ours_same.max(1e-9)
    );
    if cv_centres.len() > 2 && !truth.is_empty() {
        let t: Vec<f64> = cv_centres.iter().map(|(i, _)| truth[*i]).collect();
        let e: Vec<f64> = cv_centres.iter().map(|(_, x)| *x).collect();
        let (scale, max) = drift(&t, &e);
        let ours_e: Vec<f64> = cv_centres.iter().map(|(i, _)| centre_x(res, *i)).collect();
        let (oscale, omax) = drift(&t, &ours_e);
        println!(
            "drift on those keyframes: OpenCV max {max:.3} (scale {scale:.5}), orchard max {omax:.3} (scale {oscale:.5}) truth units"
        );
    }
    Ok(())
}
