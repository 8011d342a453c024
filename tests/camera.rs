//! `orchard radiometry` and `orchard telemetry` on real camera files from
//! `../shared/data/real/` (not made by this project; licences kept there):
//! FLIR FFF R-JPEGs (Zenmuse XT2, FLIR E40) and DJI R-JPEGs (H20T) from
//! SanNianYiSi/thermal_parser (MIT); DJI SRT files from
//! JuanIrache/DJI_SRT_Parser (MIT, (c) 2018 JuanIrache) and the DJI Drone
//! Metadata Embedder clips (MIT, (c) 2025-2026 Marcus Westermark).

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::util::{run, run_ok};

fn real(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/real")
        .join(sub)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

fn json(out: &str) -> Value {
    serde_json::from_str(out).expect("one JSON object on stdout")
}

/// Reads back a float TIFF written by the CLI: size, values, unit.
fn read_back(p: &Path) -> (u32, u32, Vec<f32>, &'static str) {
    let f = orchard_camera::read_radiometric(p).expect("the TIFF reads back");
    assert_eq!(f.format, orchard_camera::Format::Tiff);
    (f.width, f.height, f.data, f.unit.name())
}

/// A JPEG without radiometric segments: the XT2 R-JPEG with its FLIR APP1
/// segments stripped (what a photo editor leaves).
fn strip_flir_segments(jpeg: &[u8]) -> Vec<u8> {
    let mut out = jpeg[..2].to_vec();
    let mut pos = 2;
    while pos + 4 <= jpeg.len() && jpeg[pos] == 0xFF && jpeg[pos + 1] != 0xDA {
        let len = usize::from(u16::from_be_bytes([jpeg[pos + 2], jpeg[pos + 3]]));
        let seg = &jpeg[pos..pos + 2 + len];
        if !(seg[1] == 0xE1 && seg[4..].starts_with(b"FLIR\0")) {
            out.extend_from_slice(seg);
        }
        pos += 2 + len;
    }
    out.extend_from_slice(&jpeg[pos..]);
    out
}

/// A minimal uncompressed 16-bit grey TIFF, written by hand (TIFF 6.0
/// baseline: one strip, little-endian).
fn tiff_u16(w: u16, h: u16, value: u16) -> Vec<u8> {
    let n = usize::from(w) * usize::from(h);
    let data_off: u32 = 8;
    let ifd_off = data_off + 2 * n as u32;
    let mut b = b"II*\0".to_vec();
    b.extend(ifd_off.to_le_bytes());
    for _ in 0..n {
        b.extend(value.to_le_bytes());
    }
    // (tag, type 3 = SHORT / 4 = LONG, value)
    let entries: [(u16, u16, u32); 9] = [
        (256, 3, u32::from(w)),
        (257, 3, u32::from(h)),
        (258, 3, 16),
        (259, 3, 1),
        (262, 3, 1),
        (273, 4, data_off),
        (277, 3, 1),
        (278, 3, u32::from(h)),
        (279, 4, 2 * n as u32),
    ];
    b.extend((entries.len() as u16).to_le_bytes());
    for (tag, ty, v) in entries {
        b.extend(tag.to_le_bytes());
        b.extend(ty.to_le_bytes());
        b.extend(1u32.to_le_bytes());
        if ty == 3 {
            b.extend((v as u16).to_le_bytes());
            b.extend([0, 0]);
        } else {
            b.extend(v.to_le_bytes());
        }
    }
    b.extend(0u32.to_le_bytes());
    b
}

#[test]
fn radiometry_flir_xt2_to_degf_tiff_with_json() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("xt2.tiff");
    let file = real("flir-rjpeg-samples/DJI_XT2.jpg");
    let stdout = run_ok(&[
        "radiometry",
        s(&file),
        "--out",
        s(&out),
        "--unit",
        "degF",
        "--json",
    ]);
    let j = json(&stdout);
    assert_eq!(j["format"], "flir-fff");
    assert_eq!(j["unit"], "degF");
    assert_eq!(
        (j["width"].as_u64(), j["height"].as_u64()),
        (Some(640), Some(512))
    );
    // exiftool's dump of the file: E 1.00, 20 m, reflected 22.0 C, air 40.0 C, RH 50 %.
    let p = &j["parameters"];
    assert_eq!(p["emissivity"].as_f64(), Some(1.0));
    assert_eq!(p["object_distance_m"].as_f64(), Some(20.0));
    assert!((p["reflected_temp_c"].as_f64().unwrap_or(0.0) - 22.0).abs() < 0.05);
    assert!((p["atmospheric_temp_c"].as_f64().unwrap_or(0.0) - 40.0).abs() < 0.05);
    assert!((p["relative_humidity"].as_f64().unwrap_or(0.0) - 0.5).abs() < 1e-6);
    let (w, h, data, unit) = read_back(&out);
    assert_eq!((w, h, unit), (640, 512, "degF"));
    // The camera's own XMP says the centre is 34 C (FLIR:CentralTemperature).
    let centre_f = data[(256 * 640 + 320) as usize];
    let centre_c = (centre_f - 32.0) / 1.8;
    assert!((centre_c - 34.0).abs() < 1.0, "centre {centre_c} C");
    let (min, max) = (
        j["min"].as_f64().unwrap_or(0.0),
        j["max"].as_f64().unwrap_or(0.0),
    );
    assert!(min < max && min > 32.0 && max < 300.0, "{min}..{max}");
}

#[test]
fn radiometry_emissivity_override_changes_the_reading() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = real("flir-rjpeg-samples/FLIR_E40.jpg");
    let a = json(&run_ok(&[
        "radiometry",
        s(&file),
        "--out",
        s(&dir.path().join("a.tiff")),
        "--unit",
        "degC",
        "--json",
    ]));
    let b = json(&run_ok(&[
        "radiometry",
        s(&file),
        "--out",
        s(&dir.path().join("b.tiff")),
        "--unit",
        "degC",
        "--emissivity",
        "0.80",
        "--json",
    ]));
    assert_eq!(
        a["parameters"]["emissivity"].as_f64(),
        Some(0.949999988079071)
    );
    assert_eq!(b["parameters"]["emissivity"].as_f64(), Some(0.8));
    // Scene above the reflected temperature (21 C): lower E reads hotter.
    assert!(b["max"].as_f64() > a["max"].as_f64());
    // E40: 160x120 raw behind a 320x240 preview.
    assert_eq!(a["width"].as_u64(), Some(160));
    assert_eq!(
        a["parameters"]["preview_size"],
        serde_json::json!([320, 240])
    );
}

#[test]
fn radiometry_dji_h20t_stays_in_raw_counts() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("h20t.tiff");
    let file = real("dji-rjpeg-samples/H20T_DJI_0001_R.JPG");
    let o = run(&["radiometry", s(&file), "--out", s(&out), "--json"]);
    assert!(o.status.success());
    let j = json(&String::from_utf8_lossy(&o.stdout));
    assert_eq!(j["format"], "dji");
    assert_eq!(j["unit"], "raw_counts");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("raw counts") && stderr.contains("H20T_DJI_0001_R.JPG"),
        "{stderr}"
    );
    let (w, h, data, unit) = read_back(&out);
    assert_eq!((w, h, unit), (640, 512, "raw_counts"));
    // Counts, not temperatures: the 16-bit range of this sample.
    let max = data.iter().copied().fold(0.0f32, f32::max);
    assert!(max > 10_000.0 && max < 65_536.0, "{max}");
}

#[test]
fn radiometry_bad_inputs_fail_clearly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = std::fs::read(real("flir-rjpeg-samples/DJI_XT2.jpg")).expect("sample");
    let cut = dir.path().join("cut.jpg");
    std::fs::write(&cut, &src[..200_000]).expect("write");
    let out = dir.path().join("o.tiff");
    let o = run(&["radiometry", s(&cut), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("cut.jpg") && e.contains("truncated"), "{e}");
    assert!(!e.contains("panicked"));
    // A JPEG without radiometric segments.
    let plain = dir.path().join("plain.jpg");
    std::fs::write(&plain, strip_flir_segments(&src)).expect("write");
    let o = run(&["radiometry", s(&plain), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("plain.jpg") && e.contains("not a radiometric image"),
        "{e}"
    );
    // A constant 16-bit image: written, with a warning naming the file.
    let flat = dir.path().join("flat.tiff");
    std::fs::write(&flat, tiff_u16(16, 8, 4242)).expect("write");
    let o = run(&["radiometry", s(&flat), "--out", s(&out), "--json"]);
    assert!(o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("flat.tiff") && e.contains("constant image"),
        "{e}"
    );
    assert_eq!(
        json(&String::from_utf8_lossy(&o.stdout))["unit"],
        "raw_counts"
    );
}

#[test]
fn telemetry_srt_dialects_as_json() {
    // Longitude-first 2017 firmware.
    let j = json(&run_ok(&[
        "telemetry",
        s(&real("dji-srt-samples/mavic_pro.SRT")),
        "--json",
    ]));
    assert_eq!(j["dialect"], "home-gps");
    let r = &j["records"];
    assert_eq!(r.as_array().map(Vec::len), Some(468));
    assert_eq!(r[0]["lat_deg"].as_f64(), Some(-20.2533));
    assert_eq!(r[0]["lon_deg"].as_f64(), Some(149.0251));
    assert_eq!(r[0]["t_s"].as_f64(), Some(1.0));
    assert!(r[0]["gimbal_pitch_deg"].is_null());
    // "longtitude" spelling, `</font>` endings.
    let j = json(&run_ok(&[
        "telemetry",
        s(&real("dji-srt-samples/TRUNCATED300_m2zoom.SRT")),
        "--json",
    ]));
    assert_eq!(j["records"][0]["lon_deg"].as_f64(), Some(74.398751));
    assert_eq!(j["records"][0]["abs_alt_m"].as_f64(), Some(213.983002));
    // rel_alt/abs_alt without altitude.
    let j = json(&run_ok(&[
        "telemetry",
        s(&real("dji-srt-samples/mini4pro_clip.SRT")),
        "--json",
    ]));
    assert_eq!(j["records"][1]["rel_alt_m"].as_f64(), Some(2.0));
    assert_eq!(j["records"][1]["abs_alt_m"].as_f64(), Some(101.0));
}

#[test]
fn telemetry_bad_srts_fail_or_warn_naming_the_file() {
    let o = run(&[
        "telemetry",
        s(&real("dji-srt-samples/broken_empty.SRT")),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("broken_empty.SRT"), "{e}");
    // Records that end half-way: a partial track and a warning.
    let o = run(&[
        "telemetry",
        s(&real("dji-srt-samples/broken_incomplete.SRT")),
        "--json",
    ]);
    assert!(o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("broken_incomplete.SRT") && e.contains("half-way"),
        "{e}"
    );
    let j = json(&String::from_utf8_lossy(&o.stdout));
    assert_eq!(j["records"].as_array().map(Vec::len), Some(19));
    // Times out of order.
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("shuffled.SRT");
    std::fs::write(
        &p,
        "1\n00:00:02,000 --> 00:00:03,000\nGPS(36.6,-6.1,0.0M) BAROMETER:1.0M\n\n\
         2\n00:00:01,000 --> 00:00:02,000\nGPS(36.7,-6.2,0.0M) BAROMETER:2.0M\n",
    )
    .expect("write");
    let o = run(&["telemetry", s(&p), "--json"]);
    assert!(o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("shuffled.SRT") && e.contains("out of order"),
        "{e}"
    );
    let j = json(&String::from_utf8_lossy(&o.stdout));
    assert_eq!(j["records"][0]["t_s"].as_f64(), Some(1.0));
}

#[test]
fn telemetry_of_a_video_finds_its_srt_and_of_stills_reads_exif() {
    let dir = tempfile::tempdir().expect("tempdir");
    let video = dir.path().join("DJI_0001.MP4");
    std::fs::write(&video, b"not really a video").expect("write");
    let o = run(&["telemetry", s(&video)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no .SRT"));
    std::fs::copy(
        real("dji-srt-samples/p4_rtk.SRT"),
        dir.path().join("DJI_0001.SRT"),
    )
    .expect("copy");
    let j = json(&run_ok(&["telemetry", s(&video), "--json"]));
    assert_eq!(j["dialect"], "compact");
    assert_eq!(j["records"][0]["gimbal_pitch_deg"].as_f64(), Some(-24.4));
    // Stills: one record per still, in capture-time order.
    let stills = dir.path().join("stills");
    std::fs::create_dir(&stills).expect("mkdir");
    // XT R (2018-05-16) sorts before XT2 (2018-07-27) whatever the names.
    std::fs::copy(real("flir-rjpeg-samples/DJI_XTR.jpg"), stills.join("b.jpg")).expect("copy");
    std::fs::copy(real("flir-rjpeg-samples/DJI_XT2.jpg"), stills.join("a.jpg")).expect("copy");
    let j = json(&run_ok(&["telemetry", s(&stills), "--json"]));
    assert_eq!(j["dialect"], "exif");
    let r = &j["records"];
    assert_eq!(r.as_array().map(Vec::len), Some(2));
    assert_eq!(r[0]["captured_at"], "2018-05-16T10:22:57.047");
    assert_eq!(r[1]["gimbal_yaw_deg"].as_f64(), Some(82.400002));
    assert!(r[1]["t_s"].as_f64().unwrap_or(0.0) > 86_400.0 * 70.0);
}
