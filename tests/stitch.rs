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

#[test]
fn writes_panorama_png_tiff_and_frames_json() {
    let dir = tempfile::tempdir().unwrap();
    let video = sweep(dir.path(), "row.mp4", 240);
    let out = dir.path().join("out");
    let stdout = util::run_ok(&[
        "stitch",
        video.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--standoff-ft",
        "20",
        "--hfov-deg",
        "45",
        "--json",
    ]);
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
