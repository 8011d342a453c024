//! Stills as runs (issue 13, FORMATS.md 5.1): a 16-bit TIFF sequence, a folder
//! of float32 TIFFs, a glob of 16-bit PNGs and project-made DJI-style R-JPEGs
//! of one synthetic pass go through `orchard stitch`; the panorama's geometry
//! is checked against the known camera motion and its values against the
//! input, in the input's units. The real FLIR and DJI stills in
//! `../shared/data/real/` give one-frame panoramas whose values match
//! `orchard radiometry` on the same file.

use std::path::{Path, PathBuf};

use orchard_camera::radiometry::{Parameters, RadiometricFrame, Unit, write_tiff_f32};
use orchard_datasets::synth::Scene;
use orchard_pipeline::panorama::Panorama;
use serde_json::Value;

use crate::util;

/// Frame size of the synthetic pass.
const W: usize = 160;
const H: usize = 128;
/// Frames and the camera's motion per frame, pixels (the scene slides left).
const FRAMES: usize = 12;
const STEP_PX: usize = 6;

/// One synthetic pass: frame `k` shows the scene from x = `k * STEP_PX`, as
/// a temperature in deg C (15-35 deg C over the scene's grey range).
fn pass() -> Vec<Vec<f32>> {
    let scene = Scene::canopy(W + FRAMES * STEP_PX + 8, H, 7);
    (0..FRAMES)
        .map(|k| {
            let mut f = Vec::with_capacity(W * H);
            for y in 0..H {
                for x in 0..W {
                    let v = scene.sample_at((x + k * STEP_PX) as f64, y as f64);
                    f.push(15.0 + (v - 50.0) * 0.16);
                }
            }
            f
        })
        .collect()
}

/// Temperature (deg C) to 16-bit counts (0.04 K per count, FLIR TLinear).
fn counts(t_c: f32) -> u16 {
    ((f64::from(t_c) + 273.15) / 0.04).round() as u16
}

fn stitch(spec: &str, out: &Path) -> (Value, Panorama) {
    util::run_ok(&["stitch", spec, "--out", out.to_str().unwrap(), "--json"]);
    let frames: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("frames.json")).unwrap()).unwrap();
    let pano = Panorama::read_tiff(out.join("panorama.tiff")).unwrap();
    (frames, pano)
}

fn to_pano(f: &Value, x: f64, y: f64) -> [f64; 2] {
    let h: Vec<f64> = f["to_panorama"]
        .as_array()
        .expect("placed")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    [h[0] * x + h[1] * y + h[2], h[3] * x + h[4] * y + h[5]]
}

/// Checks geometry against the known motion and values against `input`
/// (each frame's values in the panorama's units); returns the median
/// absolute value error.
fn check(frames: &Value, pano: &Panorama, input: &[Vec<f32>], units: &str) -> f64 {
    assert_eq!(frames["units"], units);
    assert_eq!(frames["width"], W);
    assert_eq!(frames["height"], H);
    let list = frames["frames"].as_array().unwrap();
    assert_eq!(list.len(), FRAMES);
    // Geometry: the frame centres advance by STEP_PX each (panorama x grows
    // with row position: the scene slides left, the camera moves right).
    let c = ((W - 1) as f64 / 2.0, (H - 1) as f64 / 2.0);
    let x0 = to_pano(&list[0], c.0, c.1);
    for (k, f) in list.iter().enumerate() {
        let p = to_pano(f, c.0, c.1);
        let dx = (p[0] - x0[0]).abs();
        assert!(
            (dx - (k * STEP_PX) as f64).abs() < 1.0 && (p[1] - x0[1]).abs() < 1.0,
            "frame {k}: centre moved {dx:.2} px, {:.2} px down (truth {} px along)",
            p[1] - x0[1],
            k * STEP_PX
        );
    }
    let want_w = W + (FRAMES - 1) * STEP_PX;
    assert!(
        pano.width.abs_diff(want_w) <= 3 && pano.height.abs_diff(H) <= 3,
        "panorama {}x{}, truth {want_w}x{H}",
        pano.width,
        pano.height
    );
    assert!(pano.coverage() > 0.95, "coverage {}", pano.coverage());
    // Values: each frame's interior pixels against the panorama where they land.
    let mut err = Vec::new();
    for (k, f) in list.iter().enumerate().step_by(3) {
        for y in (12..H - 12).step_by(5) {
            for x in (12..W - 12).step_by(5) {
                let [px, py] = to_pano(f, x as f64, y as f64);
                let v = pano.sample(px, py);
                assert!(v.is_finite(), "frame {k} ({x}, {y}) lands on NaN");
                err.push((f64::from(v) - f64::from(input[k][y * W + x])).abs());
            }
        }
    }
    err.sort_by(f64::total_cmp);
    err[err.len() / 2]
}

fn range(input: &[Vec<f32>]) -> f64 {
    let (lo, hi) = input
        .iter()
        .flatten()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    f64::from(hi - lo)
}

#[test]
fn tiff_sequence_float_tiffs_png_glob_and_dji_rjpegs_stitch_in_their_units() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let frames = pass();
    let deg_f: Vec<Vec<f32>> = frames
        .iter()
        .map(|f| f.iter().map(|&c| c * 1.8 + 32.0).collect())
        .collect();
    let raw: Vec<Vec<u16>> = frames
        .iter()
        .map(|f| f.iter().map(|&c| counts(c)).collect())
        .collect();
    let raw_f32: Vec<Vec<f32>> = raw
        .iter()
        .map(|f| f.iter().map(|&v| f32::from(v)).collect())
        .collect();
    for sub in ["tiff16", "float", "png16", "rjpeg"] {
        std::fs::create_dir_all(d.join(sub)).unwrap();
    }
    for (k, f) in raw.iter().enumerate() {
        let img =
            image::ImageBuffer::<image::Luma<u16>, _>::from_raw(W as u32, H as u32, f.clone())
                .unwrap();
        img.save(d.join(format!("tiff16/f{k:04}.tiff"))).unwrap();
        img.save(d.join(format!("png16/frame_{k:02}.png"))).unwrap();
        std::fs::write(d.join(format!("rjpeg/DJI_{k:04}_R.JPG")), dji_rjpeg(f)).unwrap();
        let frame = RadiometricFrame {
            source: PathBuf::new(),
            width: W as u32,
            height: H as u32,
            data: frames[k].clone(),
            raw: None,
            unit: Unit::DegC,
            format: orchard_camera::Format::Tiff,
            camera: None,
            parameters: Parameters::default(),
            warnings: Vec::new(),
        };
        write_tiff_f32(&d.join(format!("float/t{k:02}.tif")), &frame).unwrap();
    }
    let r = range(&frames);
    // 16-bit TIFF sequence: raw counts (no scale chosen).
    let spec = d.join("tiff16/f%04d.tiff");
    let (fj, pano) = stitch(spec.to_str().unwrap(), &d.join("out-tiff16"));
    let e = check(&fj, &pano, &raw_f32, "raw_counts");
    assert!(e < 0.03 * range(&raw_f32), "tiff16 median error {e} counts");
    // Float TIFFs in deg C: a deg F panorama.
    let (fj, pano) = stitch(d.join("float").to_str().unwrap(), &d.join("out-float"));
    let e = check(&fj, &pano, &deg_f, "degF");
    assert!(e < 0.03 * r * 1.8, "float median error {e} deg F");
    // A glob of 16-bit PNGs.
    let glob = d.join("png16/*.png");
    let (fj, pano) = stitch(glob.to_str().unwrap(), &d.join("out-png"));
    let e = check(&fj, &pano, &raw_f32, "raw_counts");
    assert!(e < 0.03 * range(&raw_f32), "png median error {e} counts");
    // DJI-style R-JPEGs: the raw counts of APP3, not the 8-bit preview.
    let (fj, pano) = stitch(d.join("rjpeg").to_str().unwrap(), &d.join("out-rjpeg"));
    let e = check(&fj, &pano, &raw_f32, "raw_counts");
    assert!(e < 0.03 * range(&raw_f32), "rjpeg median error {e} counts");
}

/// A DJI-style R-JPEG: an 8-bit preview with the raw counts (little-endian
/// u16) in APP3 segments and a DJI EXIF marker (camera/src/radiometry/dji.rs).
fn dji_rjpeg(raw: &[u16]) -> Vec<u8> {
    let (lo, hi) = (
        *raw.iter().min().unwrap() as f32,
        *raw.iter().max().unwrap() as f32,
    );
    let preview: Vec<u8> = raw
        .iter()
        .map(|&v| ((f32::from(v) - lo) / (hi - lo).max(1.0) * 255.0) as u8)
        .collect();
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
        .encode(&preview, W as u32, H as u32, image::ExtendedColorType::L8)
        .unwrap();
    let seg = |marker: u8, payload: &[u8]| {
        let mut v = vec![0xFF, marker];
        v.extend_from_slice(&((payload.len() + 2) as u16).to_be_bytes());
        v.extend_from_slice(payload);
        v
    };
    let bytes: Vec<u8> = raw.iter().flat_map(|v| v.to_le_bytes()).collect();
    let mut out = vec![0xFF, 0xD8];
    out.extend(seg(0xE1, b"Exif\0\0II*\0 Make DJI\0"));
    for chunk in bytes.chunks(65_000) {
        out.extend(seg(0xE3, chunk));
    }
    out.extend_from_slice(&jpeg[2..]);
    out
}

fn real(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/real")
        .join(sub)
}

/// Mean, min and max of the finite values.
fn stats(v: &[f32]) -> [f64; 3] {
    let f: Vec<f64> = v
        .iter()
        .filter(|x| x.is_finite())
        .map(|&x| f64::from(x))
        .collect();
    let mean = f.iter().sum::<f64>() / f.len() as f64;
    let lo = f.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = f.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [mean, lo, hi]
}

#[test]
fn real_flir_and_dji_stills_give_one_frame_panoramas_matching_radiometry() {
    let dir = tempfile::tempdir().unwrap();
    for (file, units) in [
        ("flir-rjpeg-samples/DJI_XT2.jpg", "degF"),
        ("flir-rjpeg-samples/FLIR_E40.jpg", "degF"),
        ("dji-rjpeg-samples/M3T_DJI_0001_R.JPG", "raw_counts"),
    ] {
        let path = real(file);
        if !path.exists() {
            eprintln!("skipping {file}: not present");
            continue;
        }
        let name = path.file_stem().unwrap().to_str().unwrap().to_string();
        let out = dir.path().join(&name);
        let (fj, pano) = stitch(path.to_str().unwrap(), &out);
        assert_eq!(fj["units"], units, "{file}");
        assert_eq!(fj["frames"].as_array().unwrap().len(), 1, "{file}");
        let tiff = dir.path().join(format!("{name}-radiometry.tiff"));
        let stdout = util::run_ok(&[
            "radiometry",
            path.to_str().unwrap(),
            "--out",
            tiff.to_str().unwrap(),
            "--unit",
            "degF",
            "--json",
        ]);
        let rad: Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(rad["unit"], units, "{file}");
        let (w, h) = (
            rad["width"].as_u64().unwrap() as usize,
            rad["height"].as_u64().unwrap() as usize,
        );
        // One frame, no motion: the panorama is the frame, pixel for pixel.
        assert_eq!((pano.width, pano.height), (w, h), "{file}");
        let want = Panorama::read_tiff(&tiff).unwrap();
        let diffs: Vec<f64> = pano
            .data
            .iter()
            .zip(&want.data)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .map(|(a, b)| f64::from((a - b).abs()))
            .collect();
        let max = diffs.iter().copied().fold(0.0, f64::max);
        let span = rad["max"].as_f64().unwrap() - rad["min"].as_f64().unwrap();
        // Not a blurred copy: every pixel within 0.1 % of the image's range.
        assert!(
            diffs.len() > w * h * 9 / 10 && max < 1e-3 * span,
            "{file}: max |stitch - radiometry| {max} of a range {span}"
        );
        let [mean, lo, hi] = stats(&pano.data);
        assert!(
            (mean - rad["mean"].as_f64().unwrap()).abs() < 1e-3 * span
                && (lo - rad["min"].as_f64().unwrap()).abs() < 1e-3 * span
                && (hi - rad["max"].as_f64().unwrap()).abs() < 1e-3 * span,
            "{file}: stitch mean/min/max {mean} {lo} {hi} vs {rad}"
        );
    }
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Every frame of `video` as an 8-bit grey PNG (`bits = 8`) or as 16-bit
/// counts `1000 + 16 * grey` (`bits = 16`) into `dir/f%04d.png`.
fn video_to_pngs(video: &Path, dir: &Path, bits: u8) -> usize {
    std::fs::create_dir_all(dir).unwrap();
    let mut reader = orchard_pipeline::video::FrameReader::open(video).unwrap();
    let mut n = 0;
    while let Some(f) = reader.next_frame().unwrap() {
        let (w, h) = (f.width as u32, f.height as u32);
        let path = dir.join(format!("f{:04}.png", f.index));
        if bits == 8 {
            image::GrayImage::from_raw(w, h, f.data)
                .unwrap()
                .save(&path)
                .unwrap();
        } else {
            let v: Vec<u16> = f.data.iter().map(|&g| 1000 + 16 * u16::from(g)).collect();
            image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, v)
                .unwrap()
                .save(&path)
                .unwrap();
        }
        n += 1;
    }
    n
}

/// `inspect` of a manifest whose runs are still folders: 8-bit grey stills of
/// the rendered videos give the video row's report; 16-bit counts are
/// reported in raw counts; a row whose still sequence has a gap fails naming
/// the missing file while the other rows are reported (exit 3).
#[test]
fn inspect_runs_given_as_still_folders() {
    let tmp = tempfile::tempdir().unwrap();
    let flight = tmp.path().join("a");
    util::render("clean", 11, 24.0, &flight, &["--no-clear"]);
    for run in ["baseline", "inspection"] {
        let video = flight.join(format!("A-{run}.mp4"));
        video_to_pngs(&video, &flight.join(format!("grey-{run}")), 8);
        video_to_pngs(&video, &flight.join(format!("counts-{run}")), 16);
    }
    // The gap: a copy of the inspection stills without its 6th frame.
    let gap = flight.join("gap-inspection");
    std::fs::create_dir_all(&gap).unwrap();
    for e in std::fs::read_dir(flight.join("grey-inspection"))
        .unwrap()
        .flatten()
    {
        std::fs::copy(e.path(), gap.join(e.file_name())).unwrap();
    }
    std::fs::remove_file(gap.join("f0005.png")).unwrap();
    let text = std::fs::read_to_string(flight.join("flight.toml")).unwrap();
    let at = text.find("[[row]]").unwrap();
    let (head, row) = text.split_at(at);
    let with = |id: &str, base: &str, insp: &str| {
        let mut r = row.replacen("id = \"A\"", &format!("id = {id:?}"), 1);
        if !base.is_empty() {
            r = r.replacen("\"A-baseline.mp4\"", &format!("{base:?}"), 1);
            r = r.replacen("\"A-inspection.mp4\"", &format!("{insp:?}"), 1);
        }
        r
    };
    let rows = [
        with("A", "", ""),
        with("grey", "grey-baseline", "grey-inspection"),
        with("counts", "counts-baseline", "counts-inspection/f%04d.png"),
        with("gap", "grey-baseline", "gap-inspection/f%04d.png"),
    ];
    let manifest = flight.join("stills.toml");
    std::fs::write(&manifest, format!("{head}{}", rows.concat())).unwrap();
    let out = tmp.path().join("out");
    let o = util::run(&["inspect", s(&manifest), "--out", s(&out)]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let rows = report["rows"].as_array().unwrap();
    let by_id = |id: &str| {
        rows.iter()
            .find(|r| r["id"] == id)
            .unwrap_or_else(|| panic!("row {id}"))
    };
    let statuses = |r: &Value| -> Vec<String> {
        r["emitters"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["status"].as_str().unwrap_or("").to_string())
            .collect()
    };
    let video = by_id("A");
    let grey = by_id("grey");
    assert_eq!(video["panorama"]["units"], "grey");
    assert_eq!(grey["panorama"]["units"], "grey");
    assert_eq!(statuses(grey), statuses(video), "stills vs video");
    let counts = by_id("counts");
    assert_eq!(counts["panorama"]["units"], "raw_counts", "{counts}");
    assert_eq!(statuses(counts).len(), statuses(video).len());
    let gap = by_id("gap").to_string();
    assert!(gap.contains("f0005.png"), "the gap is named: {gap}");
}

/// Bad stills: one-line errors naming the file, warnings where the still is
/// usable, never a panic.
#[test]
fn bad_stills_give_clear_errors_or_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out");
    let frames = pass();
    let raw: Vec<u16> = frames[0].iter().map(|&c| counts(c)).collect();
    // A truncated R-JPEG: an error naming it.
    let full = dji_rjpeg(&raw);
    let cut = d.join("cut_R.JPG");
    std::fs::write(&cut, &full[..full.len() / 3]).unwrap();
    // An R-JPEG without its thermal segments (DJI EXIF, no APP3): its
    // picture, with a warning.
    let plain = d.join("plain.jpg");
    let mut img = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut img, 90)
        .encode(
            &frames[0]
                .iter()
                .map(|&c| (c * 6.0) as u8)
                .collect::<Vec<u8>>(),
            W as u32,
            H as u32,
            image::ExtendedColorType::L8,
        )
        .unwrap();
    let mut stripped = vec![0xFF, 0xD8];
    let exif = b"Exif\0\0II*\0 Make DJI\0";
    stripped.extend_from_slice(&[0xFF, 0xE1]);
    stripped.extend_from_slice(&((exif.len() + 2) as u16).to_be_bytes());
    stripped.extend_from_slice(exif);
    stripped.extend_from_slice(&img[2..]);
    std::fs::write(&plain, &stripped).unwrap();
    // A constant 16-bit image.
    let flat = d.join("flat.png");
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(W as u32, H as u32, vec![3000u16; W * H])
        .unwrap()
        .save(&flat)
        .unwrap();
    let run = |p: &Path| util::run(&["stitch", s(p), "--out", s(&out)]);
    let o = run(&cut);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cut_R.JPG") && !err.contains("panicked"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let o = run(&plain);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("plain.jpg") && err.contains("no radiometry"),
        "{err}"
    );
    let o = run(&flat);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("flat.png") && err.contains("constant"),
        "{err}"
    );
    // A still of another size in a run.
    let mixed = d.join("mixed");
    std::fs::create_dir_all(&mixed).unwrap();
    for (k, frame) in frames.iter().take(3).enumerate() {
        let f: Vec<u16> = frame.iter().map(|&c| counts(c)).collect();
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(W as u32, H as u32, f)
            .unwrap()
            .save(mixed.join(format!("f{k}.png")))
            .unwrap();
    }
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(8 * 4, 8 * 4, vec![1u16; 1024])
        .unwrap()
        .save(mixed.join("f3.png"))
        .unwrap();
    let o = run(&mixed);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("f3.png") && err.contains("32x32"), "{err}");
}

/// Colour-palette stills (issue 13.2): a pass rendered in ironred stitches to
/// a grey panorama that follows the temperatures (the palette inverted, with a
/// warning); the same stills refused when `--palette grey` is asked for (a
/// mismatch is an error, not a guess); colours of no known palette refused
/// with a message naming the palette problem and the file.
#[test]
fn colour_palette_stills_are_inverted_or_refused() {
    use orchard_camera::palette::Palette as Pal;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let frames = pass();
    let (lo, r) = {
        let lo = frames
            .iter()
            .flatten()
            .fold(f32::INFINITY, |a, &v| a.min(v));
        (lo, range(&frames) as f32)
    };
    let t: Vec<Vec<f32>> = frames
        .iter()
        .map(|f| f.iter().map(|&c| (c - lo) / r).collect())
        .collect();
    let write_rgb = |sub: &str, colour: &dyn Fn(f32) -> [u8; 3]| {
        std::fs::create_dir_all(d.join(sub)).unwrap();
        for (k, f) in t.iter().enumerate() {
            let rgb: Vec<u8> = f.iter().flat_map(|&v| colour(v)).collect();
            image::RgbImage::from_raw(W as u32, H as u32, rgb)
                .unwrap()
                .save(d.join(format!("{sub}/c{k:02}.png")))
                .unwrap();
        }
    };
    write_rgb("ironred", &|v| Pal::IronRed.color(f64::from(v)));
    // Green to magenta through grey: no thermal palette looks like it.
    write_rgb("unknown", &|v| {
        let g = (255.0 * (1.0 - v)) as u8;
        let m = (255.0 * v) as u8;
        [m, g, m]
    });
    let out = d.join("out-ironred");
    let o = util::run(&["stitch", s(&d.join("ironred")), "--out", s(&out), "--json"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("ironred") && err.contains("inverted"), "{err}");
    let fj: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("frames.json")).unwrap()).unwrap();
    let pano = Panorama::read_tiff(out.join("panorama.tiff")).unwrap();
    let levels: Vec<Vec<f32>> = t
        .iter()
        .map(|f| f.iter().map(|&v| v * 255.0).collect())
        .collect();
    let e = check(&fj, &pano, &levels, "grey");
    assert!(e < 0.04 * 255.0, "ironred median error {e} grey levels");

    let o = util::run(&[
        "stitch",
        s(&d.join("ironred")),
        "--out",
        s(&d.join("out-grey")),
        "--palette",
        "grey",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("palette mismatch") && err.contains("ironred") && err.contains("c00.png"),
        "{err}"
    );
    assert!(!d.join("out-grey/panorama.tiff").exists());

    let o = util::run(&[
        "stitch",
        s(&d.join("unknown")),
        "--out",
        s(&d.join("out-unknown")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("palette problem") && err.contains("c00.png") && !err.contains("panicked"),
        "{err}"
    );
}

/// The real HIT-UAV thermal runs (Suo et al., Scientific Data 10, 227 (2023),
/// CC BY 4.0; `../shared/data/real/hit-uav-sequences/`) given to `orchard
/// stitch` as folders of stills: each stitches, with at most a quarter of the
/// frames (the other view after the abrupt change) left out and named.
#[test]
fn real_hit_uav_folders_stitch_from_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "prefix_1_130_50_0_frames03889-03930",
        "prefix_1_60_30_0_frames00000-00040",
    ] {
        let src = real(&format!("hit-uav-sequences/{name}"));
        if !src.exists() {
            eprintln!("{}: not present, skipped", src.display());
            continue;
        }
        let n_files = std::fs::read_dir(&src)
            .unwrap()
            .flatten()
            .filter(|e| e.path().extension().is_some_and(|x| x == "jpg"))
            .count();
        let out = dir.path().join(name);
        let o = util::run(&["stitch", s(&src), "--out", s(&out)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{name}: {err}");
        let fj: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("frames.json")).unwrap())
                .unwrap();
        assert_eq!(fj["units"], "grey");
        let list = fj["frames"].as_array().unwrap();
        assert_eq!(list.len(), n_files, "{name}: one record per still");
        let placed = list.iter().filter(|f| f["to_panorama"].is_array()).count();
        assert!(
            4 * placed >= 3 * n_files,
            "{name}: {placed} of {n_files} placed"
        );
        if placed < n_files {
            assert!(err.contains("left out"), "{name}: {err}");
        }
        let pano = Panorama::read_tiff(out.join("panorama.tiff")).unwrap();
        assert!(
            pano.width >= 640 && pano.height >= 512,
            "{name}: {}x{}",
            pano.width,
            pano.height
        );
    }
}

/// DJI's Thermal SDK loaded at run time (issue 13.1): `ORCHARD_DJI_TSDK`
/// names a `libdirp.so`. The real SDK cannot be shipped, so the test builds
/// a stand-in with DJI's C entry points (`tests/fixtures/dirp_stub.c`: t =
/// 0.01 x counts - 20 deg C, not DJI's calibration) and checks that orchard
/// calls it and uses its temperatures; a library whose temperatures fall as
/// the counts rise, or a path that is no library, leaves the file in raw
/// counts with a warning naming the file and the reason.
#[test]
fn dji_thermal_sdk_is_loaded_at_run_time_and_checked() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let lib = d.join("libdirp.so");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/dirp_stub.c");
    let cc = std::process::Command::new("cc")
        .args(["-shared", "-fPIC", "-O1", "-o"])
        .arg(&lib)
        .arg(&src)
        .output()
        .expect("cc (build-essential, scripts/install-deps.sh)");
    assert!(
        cc.status.success(),
        "{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let frames = pass();
    let raw: Vec<u16> = frames[0].iter().map(|&c| counts(c)).collect();
    let good = d.join("DJI_0001_R.JPG");
    std::fs::write(&good, dji_rjpeg(&raw)).unwrap();
    let mut flipped = raw.clone();
    flipped[0] = 0xBEEF;
    let bad = d.join("DJI_0002_R.JPG");
    std::fs::write(&bad, dji_rjpeg(&flipped)).unwrap();
    let radiometry = |file: &Path, sdk: &Path| {
        let o = util::orchard()
            .env("ORCHARD_DJI_TSDK", sdk)
            .args(["radiometry", s(file), "--out", s(&d.join("t.tiff"))])
            .args(["--unit", "degC", "--json"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{err}");
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        (v, err)
    };
    let (v, err) = radiometry(&good, &lib);
    assert_eq!(v["unit"], "degC", "{err}");
    let want = |c: u16| 0.01 * f64::from(c) - 20.0;
    let (lo, hi) = (
        want(*raw.iter().min().unwrap()),
        want(*raw.iter().max().unwrap()),
    );
    assert!((v["min"].as_f64().unwrap() - lo).abs() < 1e-3, "{v}");
    assert!((v["max"].as_f64().unwrap() - hi).abs() < 1e-3, "{v}");
    assert!(!err.contains("raw counts"), "{err}");
    // Temperatures that fall with the counts: refused, raw counts kept.
    let (v, err) = radiometry(&bad, &lib);
    assert_eq!(v["unit"], "raw_counts");
    assert!(
        err.contains("DJI_0002_R.JPG") && err.contains("do not rise with the raw counts"),
        "{err}"
    );
    // A path that is no library.
    let (v, err) = radiometry(&good, &d.join("missing.so"));
    assert_eq!(v["unit"], "raw_counts");
    assert!(
        err.contains("DJI_0001_R.JPG")
            && err.contains("missing.so")
            && err.contains("cannot be used"),
        "{err}"
    );
}
