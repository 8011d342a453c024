//! End-to-end tests of `orchard stitch` (FORMATS.md sections 4-5).

use std::path::Path;

use orchard_datasets::synth::{Scene, SweepConfig, sweep_video};
use orchard_pipeline::panorama::Panorama;

use crate::util;

/// Renders a short sweep with known motion into `dir/name`.
fn sweep(dir: &Path, name: &str, frames: usize) -> std::path::PathBuf {
    let path = dir.join(name);
    let scene = Scene::canopy(900, 300, 3);
    let cfg = SweepConfig {
        frames,
        speed_px: 1.5,
        seed: 4,
        ..SweepConfig::default()
    };
    sweep_video(&scene, &cfg, &path).expect("sweep renders");
    path
}

/// `orchard stitch VIDEO --out OUT` at the renderer's 20 ft standoff and 45 deg
/// field of view, with `extra` arguments; returns stdout.
fn stitch_scaled(video: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "stitch",
        video.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--standoff-ft",
        "20",
        "--hfov-deg",
        "45",
    ];
    args.extend_from_slice(extra);
    util::run_ok(&args)
}

#[test]
fn writes_panorama_png_tiff_and_frames_json() {
    let dir = tempfile::tempdir().unwrap();
    let video = sweep(dir.path(), "row.mp4", 240);
    let out = dir.path().join("out");
    let stdout = stitch_scaled(&video, &out, &["--json"]);
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(summary["frames"], 240);

    let frames: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("frames.json")).unwrap()).unwrap();
    assert_eq!(frames["width"], 336);
    assert_eq!(frames["height"], 256);
    assert!((frames["fps"].as_f64().unwrap() - 30.0).abs() < 1e-6);
    // 2 * 20 ft * tan(22.5 deg) / 336 px.
    let ft_per_px = frames["ft_per_px"].as_f64().unwrap();
    assert!((ft_per_px - 0.049_311).abs() < 1e-5, "{ft_per_px}");
    let list = frames["frames"].as_array().unwrap();
    assert_eq!(list.len(), 240);
    assert!(list.iter().any(|f| f["keyframe"] == true));
    for (i, f) in list.iter().enumerate() {
        assert_eq!(f["index"], i);
        let h = f["to_panorama"].as_array().expect("every frame placed");
        assert_eq!(h.len(), 9);
        assert!((f["t"].as_f64().unwrap() - i as f64 / 30.0).abs() < 1e-3);
    }
    // 240 frames at 1.5 px/frame: the first and last frame centres are ~358 px apart.
    let x = |f: &serde_json::Value| {
        let h = f["to_panorama"].as_array().unwrap();
        // The frame centre (167.5, 127.5) through the affine part of the matrix.
        h[0].as_f64().unwrap() * 167.5 + h[1].as_f64().unwrap() * 127.5 + h[2].as_f64().unwrap()
    };
    let travel = x(&list[239]) - x(&list[0]);
    assert!((travel - 239.0 * 1.5).abs() < 25.0, "travel {travel}");

    let size = frames["panorama_size"].as_array().unwrap();
    let pano = Panorama::read_tiff(out.join("panorama.tiff")).unwrap();
    assert_eq!(
        [pano.width as u64, pano.height as u64],
        [size[0].as_u64().unwrap(), size[1].as_u64().unwrap()]
    );
    assert!(
        pano.data.iter().any(|v| v.is_nan()),
        "uncovered corners are NaN"
    );
    assert!(pano.coverage() > 0.8);
    let png = image_size(&out.join("panorama.png"));
    assert_eq!(png, [pano.width as u32, pano.height as u32]);
}

/// Width and height from a PNG header.
fn image_size(path: &Path) -> [u32; 2] {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    [be(16), be(20)]
}

#[test]
fn bad_videos_give_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let missing = dir.path().join("missing.mp4");
    let junk = dir.path().join("junk.mp4");
    std::fs::write(&junk, vec![0x42u8; 5000]).unwrap();
    for video in [&missing, &junk] {
        let o = util::run(&[
            "stitch",
            video.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        assert!(
            err.contains(video.file_name().unwrap().to_str().unwrap()),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    // --standoff-ft needs --hfov-deg.
    let video = sweep(dir.path(), "ok.mp4", 30);
    let o = util::run(&[
        "stitch",
        video.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--standoff-ft",
        "20",
    ]);
    assert!(!o.status.success());
}

#[test]
fn truncated_video_stitches_up_to_the_damage_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let video = sweep(dir.path(), "full.mp4", 240);
    let bytes = std::fs::read(&video).unwrap();
    let cut = dir.path().join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = dir.path().join("out");
    let o = util::run(&[
        "stitch",
        cut.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("frames lost"), "{err}");
    let frames: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("frames.json")).unwrap()).unwrap();
    let n = frames["frames"].as_array().unwrap().len();
    assert!(n > 50 && n < 240, "{n} frames");
    assert!(err.contains(&format!("{} frames lost", 240 - n)), "{err}");
}

/// Keeps every `every`-th frame of `video` and writes them at 1 fps to `out`
/// (interval shots: one frame every `every / 30` s of a 30 fps pass); returns
/// the kept frame indices.
fn interval_sample(video: &Path, every: usize, out: &Path) -> Vec<usize> {
    use orchard_pipeline::video::{FrameKind, FrameReader, Mp4Writer, WriterConfig};
    let mut reader = FrameReader::open(video).expect("the rendered video opens");
    let (w, h) = (reader.width() as u32, reader.height() as u32);
    let cfg = WriterConfig {
        kind: FrameKind::GreyFullRange,
        fps: 1,
        ..WriterConfig::default()
    };
    let mut writer = Mp4Writer::create_with(out, w, h, &cfg).expect("writer");
    let mut kept = Vec::new();
    while let Some(f) = reader.next_frame().expect("decodes") {
        if f.index.is_multiple_of(every) {
            writer.push(&f.data).expect("frame written");
            kept.push(f.index);
        }
    }
    writer.finish().expect("video finished");
    kept
}

/// Along-row error (ft) and scale (against the standoff's) of a stitch's
/// frame centres (`frames.json` in `out`) against the truth `row_ft` of the
/// kept frames: one offset + scale fit, as for video.
fn score_against_truth(out: &Path, row_ft: &[f64]) -> (f64, f64, usize) {
    let frames: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("frames.json")).unwrap()).unwrap();
    let (w, h) = (
        frames["width"].as_f64().unwrap(),
        frames["height"].as_f64().unwrap(),
    );
    let (cx, cy) = ((w - 1.0) / 2.0, (h - 1.0) / 2.0);
    let list = frames["frames"].as_array().unwrap();
    assert_eq!(list.len(), row_ft.len());
    let (mut t, mut e) = (Vec::new(), Vec::new());
    for (f, &ft) in list.iter().zip(row_ft) {
        if let Some(m) = f["to_panorama"].as_array() {
            let m: Vec<f64> = m.iter().map(|v| v.as_f64().unwrap()).collect();
            t.push(ft);
            e.push(m[0] * cx + m[1] * cy + m[2]);
        }
    }
    let (px_per_ft, max_px) = orchard_datasets::synth::fit_offset_scale(&t, &e);
    let want = 1.0 / frames["ft_per_px"].as_f64().unwrap();
    (max_px / px_per_ft, px_per_ft / want, t.len())
}

/// Issue 13.3: rendered passes kept at 1 frame per 1 s and per 2 s (and a
/// 6 ft/s pass at 1 frame per 2 s: 72 % of the frame width between frames)
/// stitch within the video targets (max along-row error < 0.5 ft, scale
/// within 1 %). Before interval shots were handled, the 2 s pass came out
/// 414 px wide instead of ~1,150 px.
#[test]
fn interval_sampled_rendered_passes_meet_the_video_targets() {
    let dir = tempfile::tempdir().unwrap();
    for (speed, length, every_frames) in [("1.5", 48.0, [30, 60].as_slice()), ("6", 72.0, &[60])] {
        let flight = dir.path().join(format!("flight-{speed}"));
        util::render(
            "hadar-hot",
            43,
            length,
            &flight,
            &["--no-clear", "--speed-ft-s", speed],
        );
        let truth: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(flight.join("truth.json")).unwrap())
                .unwrap();
        let truth_ft: Vec<f64> = truth["rows"][0]["runs"]["inspection"]["frames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["row_ft"].as_f64().unwrap())
            .collect();
        for &every in every_frames {
            let kept_video = dir.path().join(format!("kept-{speed}-{every}.mp4"));
            let kept = interval_sample(&flight.join("A-inspection.mp4"), every, &kept_video);
            let out = dir.path().join(format!("out-{speed}-{every}"));
            stitch_scaled(&kept_video, &out, &[]);
            let row_ft: Vec<f64> = kept.iter().map(|&i| truth_ft[i]).collect();
            let step_frac = (row_ft[1] - row_ft[0]).abs() / (336.0 * 0.049_311);
            let (max_ft, scale, placed) = score_against_truth(&out, &row_ft);
            eprintln!(
                "{speed} ft/s, 1 frame in {every}: {} frames {:.0} % of the width apart, {placed} placed, max along-row error {max_ft:.3} ft, scale {scale:.4}",
                kept.len(),
                100.0 * step_frac
            );
            assert_eq!(placed, kept.len(), "every frame placed");
            assert!(max_ft < 0.5, "max along-row error {max_ft} ft");
            assert!((scale - 1.0).abs() < 0.01, "scale {scale}");
        }
    }
}

/// Frames that share nothing are refused with a one-line error naming the
/// file and exit 1, not written as a collapsed panorama.
#[test]
fn frames_that_cannot_be_chained_exit_1_naming_the_file() {
    use orchard_pipeline::video::{FrameKind, Mp4Writer, WriterConfig};
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("unrelated.mp4");
    let (w, h) = (336usize, 256usize);
    let cfg = WriterConfig {
        kind: FrameKind::GreyFullRange,
        fps: 1,
        ..WriterConfig::default()
    };
    let mut writer = Mp4Writer::create_with(&video, w as u32, h as u32, &cfg).unwrap();
    // Independent blocky noise per frame (an xorshift generator).
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..6 {
        let cells: Vec<u8> = (0..(w / 8) * (h / 8))
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 56) as u8
            })
            .collect();
        let frame: Vec<u8> = (0..w * h)
            .map(|i| cells[(i / w / 8) * (w / 8) + (i % w) / 8])
            .collect();
        writer.push(&frame).unwrap();
    }
    writer.finish().unwrap();
    let out = dir.path().join("out");
    let o = util::run(&[
        "stitch",
        video.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(err.contains("unrelated.mp4"), "{err}");
    assert!(err.contains("cannot be chained"), "{err}");
    assert!(!out.join("panorama.png").exists(), "no panorama written");
}
