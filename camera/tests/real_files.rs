//! The readers on real camera files from `../shared/data/real/` (not made by
//! this project; each folder keeps its licence file):
//!
//! - `dji-srt-samples/`: DJI SRT telemetry from JuanIrache/DJI_SRT_Parser
//!   (MIT, Copyright (c) 2018 JuanIrache) and the clip-style files of the DJI
//!   Drone Metadata Embedder (MIT, Copyright (c) 2025-2026 Marcus Westermark).
//! - `flir-rjpeg-samples/`: FLIR FFF R-JPEGs (Zenmuse XT2, XT R, FLIR E40)
//!   and their exiftool dumps, from SanNianYiSi/thermal_parser (MIT).
//! - `dji-rjpeg-samples/`: DJI H20T and M3T R-JPEGs from
//!   SanNianYiSi/thermal_parser (MIT; DJI Thermal SDK sample provenance).
//!
//! References are independent of this crate: exiftool (raw values, tags),
//! a Python implementation of the published raw2temp model
//! (`tests/reference/flir_raw2temp.py`), and values read off the files by eye.

use std::path::{Path, PathBuf};
use std::process::Command;

use orchard_camera::palette::{self, Palette};
use orchard_camera::srt::{Dialect, SrtOptions, read_srt};
use orchard_camera::{Error, Format, Unit, read_radiometric};

type R = Result<(), Box<dyn std::error::Error>>;

fn real(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/real")
        .join(sub)
}

fn srt(name: &str) -> Result<orchard_camera::srt::Track, Error> {
    read_srt(&real("dji-srt-samples").join(name), &SrtOptions::default())
}

fn close(a: Option<f64>, b: f64) -> bool {
    a.is_some_and(|a| (a - b).abs() < 1e-9)
}

/// Every sample parses, or fails clearly where it is broken. Expected values
/// are read off the files by eye.
#[test]
fn every_srt_sample_parses() -> R {
    // (file, records, dialect, first lat/lon)
    type Case = (&'static str, usize, Dialect, Option<(f64, f64)>);
    let cases: [Case; 12] = [
        (
            "TRUNCATED300_m2zoom.SRT",
            300,
            Dialect::Bracket,
            Some((31.452012, 74.398751)),
        ),
        (
            "air2s.srt",
            17,
            Dialect::Bracket,
            Some((41.424724, 2.234156)),
        ),
        (
            "air3_clip.SRT",
            2,
            Dialect::Bracket,
            Some((59.1111, 18.2222)),
        ),
        (
            "avata2_clip.SRT",
            2,
            Dialect::Fpv,
            Some((39.906217, 116.391305)),
        ),
        (
            "matrice_300.srt",
            381,
            Dialect::GpsBarometer,
            Some((36.6146, -6.1120)),
        ),
        ("mavic_air.SRT", 2, Dialect::NoPosition, None),
        (
            "mavic_air2.srt",
            25,
            Dialect::Bracket,
            Some((41.420684, 2.162162)),
        ),
        (
            "mavic_mini.SRT",
            117,
            Dialect::Compact,
            Some((48.0771, -121.7458)),
        ),
        (
            "mavic_pro.SRT",
            468,
            Dialect::HomeGps,
            Some((-20.2533, 149.0251)),
        ),
        ("mini4pro_clip.SRT", 2, Dialect::Bracket, Some((59.0, 18.0))),
        (
            "neo2_clip.SRT",
            5,
            Dialect::Bracket,
            Some((45.607181, 13.753860)),
        ),
        (
            "p4_rtk.SRT",
            55,
            Dialect::Compact,
            Some((-34.237922, -58.851745)),
        ),
    ];
    for (name, n, dialect, first) in cases {
        let t = srt(name)?;
        assert_eq!(t.records.len(), n, "{name}");
        assert_eq!(t.dialect, dialect, "{name}");
        let r = &t.records[0];
        match first {
            Some((lat, lon)) => {
                assert!(
                    close(r.lat_deg, lat) && close(r.lon_deg, lon),
                    "{name}: {r:?}"
                );
            }
            None => assert!(r.lat_deg.is_none() && r.lon_deg.is_none(), "{name}"),
        }
        assert!(
            t.records.windows(2).all(|w| w[0].t_s <= w[1].t_s),
            "{name}: time order"
        );
    }
    // Field details.
    let t = srt("air3_clip.SRT")?;
    assert_eq!(
        (t.records[1].rel_alt_m, t.records[1].abs_alt_m),
        (Some(5.1), Some(105.1))
    );
    assert_eq!(
        t.records[1].captured_at.as_deref(),
        Some("2024-01-01T12:00:00.033")
    );
    let t = srt("TRUNCATED300_m2zoom.SRT")?;
    let r = &t.records[299];
    assert_eq!(
        (r.frame_count, r.abs_alt_m, r.focal_length_mm),
        (Some(300), Some(214.078003), Some(24.0))
    );
    assert!((r.t_s - 4.988).abs() < 1e-9 && (r.t_end_s - 5.004).abs() < 1e-9);
    let t = srt("p4_rtk.SRT")?;
    let r = &t.records[0];
    assert_eq!(
        (r.gimbal_pitch_deg, r.gimbal_roll_deg, r.gimbal_yaw_deg),
        (Some(-24.4), Some(0.0), Some(110.4))
    );
    assert_eq!(r.rel_alt_m, Some(85.8));
    let t = srt("matrice_300.srt")?;
    assert_eq!(t.records[0].rel_alt_m, Some(0.3));
    assert_eq!(
        t.records[0].captured_at.as_deref(),
        Some("2022-06-21T16:06:17")
    );
    let t = srt("neo2_clip.SRT")?;
    assert_eq!(t.records[4].rel_alt_m, Some(0.1));
    assert_eq!(
        t.records[4].captured_at.as_deref(),
        Some("2026-05-15T08:24:18.757")
    );
    // Mavic Mini writes "H.S n/a": not a height, and not a zero.
    let t = srt("mavic_mini.SRT")?;
    assert_eq!(t.records[0].rel_alt_m, Some(200.7));
    let t = srt("mavic_air.SRT")?;
    assert!(
        t.warnings
            .iter()
            .any(|w| w.contains("mavic_air.SRT") && w.contains("no cue carries a position"))
    );
    Ok(())
}

#[test]
fn broken_srt_samples_fail_or_warn_clearly() -> R {
    match srt("broken_empty.SRT") {
        Err(e @ Error::NoTelemetry { .. }) => {
            let m = e.to_string();
            assert!(m.contains("broken_empty.SRT") && m.contains("empty"), "{m}");
        }
        other => panic!("broken_empty.SRT: {other:?}"),
    }
    // Cue 20 stops after its HOME line: a partial track of 19 + a warning.
    let t = srt("broken_incomplete.SRT")?;
    assert_eq!(t.records.len(), 19);
    assert!(
        t.warnings
            .iter()
            .any(|w| w.contains("broken_incomplete.SRT") && w.contains("ends half-way")),
        "{:?}",
        t.warnings
    );
    assert!(t.records.iter().all(|r| r.lat_deg.is_some()));
    assert_eq!(
        (t.records[0].lat_deg, t.records[0].lon_deg),
        (Some(-34.7383), Some(-58.4563))
    );
    Ok(())
}

fn exiftool() -> bool {
    Command::new("exiftool")
        .arg("-ver")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// FNV-1a of little-endian u16 pixels, to pin exiftool's output when exiftool
/// itself is not installed.
fn fnv(v: &[u16]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for x in v {
        for b in x.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    h
}

/// Pixels of the image exiftool extracts with `-b -TAG`.
fn exiftool_pixels(
    file: &Path,
    tag: &str,
    dims: (u32, u32),
) -> Result<Vec<u16>, Box<dyn std::error::Error>> {
    let out = Command::new("exiftool")
        .args(["-b", &format!("-{tag}")])
        .arg(file)
        .output()?;
    let bytes = out.stdout;
    if bytes.starts_with(b"II*\0") {
        let mut dec = tiff::decoder::Decoder::new(std::io::Cursor::new(bytes))?;
        match dec.read_image()? {
            tiff::decoder::DecodingResult::U16(v) => Ok(v),
            _ => Err("exiftool TIFF not 16-bit".into()),
        }
    } else {
        // DJI ThermalData: bare little-endian u16.
        let n = (dims.0 * dims.1) as usize;
        if bytes.len() != 2 * n {
            return Err(format!("exiftool gave {} bytes for {tag}", bytes.len()).into());
        }
        Ok(bytes
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect())
    }
}

/// (file, raw size, FNV of exiftool's `-b -RawThermalImage` pixels)
const FLIR_FILES: [(&str, (u32, u32), u64); 3] = [
    ("DJI_XT2", (640, 512), 0x56cce07534a3d699),
    ("DJI_XTR", (640, 512), 0xae45358f0ccc336e),
    ("FLIR_E40", (160, 120), 0x30e3a4efaf594fbb),
];

#[test]
fn flir_raw_values_match_exiftool_pixel_for_pixel() -> R {
    for (name, dims, hash) in FLIR_FILES {
        let p = real("flir-rjpeg-samples").join(format!("{name}.jpg"));
        let f = read_radiometric(&p)?;
        assert_eq!(f.format, Format::FlirFff);
        assert_eq!((f.width, f.height), dims, "{name}");
        let raw = f.raw.as_ref().ok_or("no raw")?;
        if exiftool() {
            let want = exiftool_pixels(&p, "RawThermalImage", dims)?;
            assert_eq!(raw.len(), want.len(), "{name}");
            let diff = raw.iter().zip(&want).filter(|(a, b)| a != b).count();
            assert_eq!(diff, 0, "{name}: {diff} pixels differ from exiftool");
            eprintln!("{name}: exiftool fnv {:#x}", fnv(&want));
        }
        if hash != 0 {
            assert_eq!(
                fnv(raw),
                hash,
                "{name}: pixels differ from exiftool's recorded output"
            );
        }
    }
    Ok(())
}

/// The constants the decoder reads equal exiftool's dump of the same file.
#[test]
fn flir_parameters_match_the_exiftool_dumps() -> R {
    for (name, _, _) in FLIR_FILES {
        let p = real("flir-rjpeg-samples").join(format!("{name}.jpg"));
        let f = read_radiometric(&p)?;
        let dump = read_dump(&real("flir-rjpeg-samples").join(format!("{name}.exiftool.txt")))?;
        let q = &f.parameters;
        let pl = q.planck.ok_or("planck")?;
        let at = q.atmosphere.ok_or("atmosphere")?;
        let checks: [(&str, f64, f64); 17] = [
            ("Emissivity", q.emissivity.unwrap_or(f64::NAN), 0.005),
            (
                "Object Distance",
                q.object_distance_m.unwrap_or(f64::NAN),
                0.005,
            ),
            (
                "Reflected Apparent Temperature",
                q.reflected_temp_c.unwrap_or(f64::NAN),
                0.05,
            ),
            (
                "Atmospheric Temperature",
                q.atmospheric_temp_c.unwrap_or(f64::NAN),
                0.05,
            ),
            (
                "IR Window Temperature",
                q.ir_window_temp_c.unwrap_or(f64::NAN),
                0.05,
            ),
            (
                "IR Window Transmission",
                q.ir_window_transmission.unwrap_or(f64::NAN),
                0.005,
            ),
            (
                "Relative Humidity",
                q.relative_humidity.unwrap_or(f64::NAN) * 100.0,
                0.05,
            ),
            ("Planck R1", pl.r1, 5e-4),
            ("Planck R2", pl.r2, 5e-9),
            ("Planck B", pl.b, 5e-4),
            ("Planck F", pl.f, 5e-4),
            ("Planck O", pl.o, 0.0),
            ("Atmospheric Trans Alpha 1", at.alpha1, 5e-7),
            ("Atmospheric Trans Alpha 2", at.alpha2, 5e-7),
            ("Atmospheric Trans Beta 1", at.beta1, 5e-7),
            ("Atmospheric Trans Beta 2", at.beta2, 5e-7),
            ("Atmospheric Trans X", at.x, 5e-7),
        ];
        for (tag, got, tol) in checks {
            let want = dump_num(&dump, tag).ok_or(format!("{name}: no {tag} in dump"))?;
            assert!(
                (got - want).abs() <= tol,
                "{name} {tag}: {got} vs exiftool {want}"
            );
        }
    }
    Ok(())
}

fn read_dump(p: &Path) -> Result<Vec<(String, String)>, Box<dyn std::error::Error>> {
    let b = std::fs::read(p)?;
    let text = if b.starts_with(&[0xFF, 0xFE]) {
        let u: Vec<u16> = b[2..]
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect();
        String::from_utf16_lossy(&u)
    } else {
        String::from_utf8_lossy(&b).into_owned()
    };
    Ok(text
        .lines()
        .filter_map(|l| {
            l.split_once(':')
                .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        })
        .collect())
}

fn dump_num(d: &[(String, String)], tag: &str) -> Option<f64> {
    let v = &d.iter().find(|(k, _)| k == tag)?.1;
    let end = v
        .char_indices()
        .find(|&(i, c)| !(c.is_ascii_digit() || c == '.' || (c == '-' && i == 0)))
        .map_or(v.len(), |(i, _)| i);
    v[..end].parse().ok()
}

/// Temperatures at a few pixels against the independent Python raw2temp
/// computed from exiftool's tag values.
#[test]
fn flir_temperatures_match_an_independent_python_raw2temp() -> R {
    let py = Command::new("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(py, "python3 is needed for the reference computation");
    for (name, (w, h), _) in FLIR_FILES {
        let p = real("flir-rjpeg-samples").join(format!("{name}.jpg"));
        let f = read_radiometric(&p)?;
        assert_eq!(f.unit, Unit::DegC);
        let raw = f.raw.as_ref().ok_or("raw")?;
        let (w, h) = (w as usize, h as usize);
        let pixels = [
            0,
            w / 2 + w * (h / 2),
            w * h - 1,
            17 * w + 33,
            w * (h / 3) + w / 5,
        ];
        let out = Command::new("python3")
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/flir_raw2temp.py"))
            .arg(real("flir-rjpeg-samples").join(format!("{name}.exiftool.txt")))
            .args(pixels.iter().map(|&i| raw[i].to_string()))
            .output()?;
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let want: Vec<f64> = String::from_utf8(out.stdout)?
            .lines()
            .map(str::parse)
            .collect::<Result<_, _>>()?;
        for (&i, want) in pixels.iter().zip(&want) {
            let got = f64::from(f.data[i]);
            // f32 output; the dump rounds the constants to 6-8 digits.
            assert!(
                (got - want).abs() < 0.01,
                "{name} pixel {i} (raw {}): {got} vs {want}",
                raw[i]
            );
        }
        eprintln!("{name}: T[centre] = {:.2} C", f.data[pixels[1]]);
    }
    Ok(())
}

#[test]
fn dji_raw_counts_match_exiftool_thermal_data() -> R {
    for name in ["H20T_DJI_0001_R.JPG", "M3T_DJI_0001_R.JPG"] {
        let p = real("dji-rjpeg-samples").join(name);
        let f = read_radiometric(&p)?;
        assert_eq!((f.format, f.unit), (Format::Dji, Unit::RawCounts), "{name}");
        assert_eq!((f.width, f.height), (640, 512));
        assert!(
            f.warnings.iter().any(|w| w.contains("raw counts")),
            "{:?}",
            f.warnings
        );
        let raw = f.raw.as_ref().ok_or("raw")?;
        if exiftool() {
            let want = exiftool_pixels(&p, "ThermalData", (640, 512))?;
            assert_eq!(raw, &want, "{name}");
        }
        let s = f.stats().ok_or("stats")?;
        assert!(s.max > s.min, "{name}");
    }
    // H20T APP4 parameters, as exiftool prints them (ObjectDistance 5,
    // RelativeHumidity 70, Emissivity 100).
    let f = read_radiometric(&real("dji-rjpeg-samples").join("H20T_DJI_0001_R.JPG"))?;
    assert_eq!(f.parameters.object_distance_m, Some(5.0));
    assert_eq!(f.parameters.relative_humidity, Some(0.7));
    assert_eq!(f.parameters.emissivity, Some(1.0));
    assert_eq!(f.camera.as_deref(), Some("DJI ZH20T"));
    Ok(())
}

/// The H20T's 8-bit preview is in the ironred palette: detection finds it,
/// and the inverted scalar is monotonic in the raw counts.
#[test]
fn ironred_preview_inverts_monotonically_with_the_raw_counts() -> R {
    let p = real("dji-rjpeg-samples").join("H20T_DJI_0001_R.JPG");
    let f = read_radiometric(&p)?;
    let img = image::open(&p)?.to_rgb8();
    assert_eq!((img.width(), img.height()), (f.width, f.height));
    let rgb = img.into_raw();
    let (det, scalar) = palette::to_scalar(&rgb)?;
    assert_eq!(det.palette, Palette::IronRed, "{det:?}");
    let raw: Vec<f64> = f.data.iter().map(|&v| f64::from(v)).collect();
    let inv: Vec<f64> = scalar.iter().map(|&v| f64::from(v)).collect();
    let rho = palette::spearman(&raw, &inv).ok_or("rho")?;
    // The ceiling of any pointwise colour -> scalar map on this file: each
    // colour (5 bits per channel) mapped to the mean raw count of the pixels
    // that have it, fitted on this very image. The preview is not a pointwise
    // function of the raw counts (DJI filters and JPEG-compresses it), so even
    // this oracle stays below 1.
    let cell = |c: &[u8]| {
        (usize::from(c[0] >> 3) << 10) | (usize::from(c[1] >> 3) << 5) | usize::from(c[2] >> 3)
    };
    let (mut sum, mut cnt) = (vec![0.0; 1 << 15], vec![0.0; 1 << 15]);
    for (c, r) in rgb.chunks_exact(3).zip(&raw) {
        sum[cell(c)] += r;
        cnt[cell(c)] += 1.0;
    }
    let oracle: Vec<f64> = rgb
        .chunks_exact(3)
        .map(|c| sum[cell(c)] / cnt[cell(c)])
        .collect();
    let ceiling = palette::spearman(&raw, &oracle).ok_or("rho")?;
    eprintln!(
        "H20T ironred: mean colour error {:.1}, Spearman inverted {rho:.4}, oracle ceiling {ceiling:.4}",
        det.mean_error
    );
    assert!(rho > 0.96, "Spearman {rho}");
    assert!(rho > ceiling - 0.02, "Spearman {rho} vs ceiling {ceiling}");
    // The M3T preview is white-hot grey.
    let m3t = image::open(real("dji-rjpeg-samples").join("M3T_DJI_0001_R.JPG"))?
        .to_rgb8()
        .into_raw();
    assert_eq!(palette::detect(&m3t)?.palette, Palette::Grey);
    Ok(())
}

#[test]
fn exif_and_dji_xmp_of_a_zenmuse_xt2_still() -> R {
    // exiftool: 9 deg 58' 19.77" N, 76 deg 22' 40.03" E, Gimbal Yaw 82.400002,
    // Relative Altitude 1.9, Absolute Altitude 39.156853, Focal Length 19.0 mm,
    // Date/Time Original 2018:07:27 14:51:54.481.
    let s = orchard_camera::exif::read_still(&real("flir-rjpeg-samples").join("DJI_XT2.jpg"))?;
    let r = &s.record;
    let lat = 9.0 + 58.0 / 60.0 + 19.77 / 3600.0;
    let lon = 76.0 + 22.0 / 60.0 + 40.03 / 3600.0;
    assert!((r.lat_deg.ok_or("lat")? - lat).abs() < 1e-5, "{r:?}");
    assert!((r.lon_deg.ok_or("lon")? - lon).abs() < 1e-5);
    assert_eq!(
        (r.gimbal_yaw_deg, r.gimbal_pitch_deg, r.gimbal_roll_deg),
        (Some(82.400002), Some(0.0), Some(0.0))
    );
    assert_eq!((r.rel_alt_m, r.abs_alt_m), (Some(1.9), Some(39.156853)));
    assert_eq!(r.focal_length_mm, Some(19.0));
    assert_eq!(r.captured_at.as_deref(), Some("2018-07-27T14:51:54.481"));
    // XT R: southern and western hemispheres.
    let s = orchard_camera::exif::read_still(&real("flir-rjpeg-samples").join("DJI_XTR.jpg"))?;
    assert!(
        s.record.lat_deg.is_some_and(|v| v < -20.0) && s.record.lon_deg.is_some_and(|v| v < -43.0)
    );
    assert_eq!(s.record.gimbal_pitch_deg, Some(-8.3));
    // H20T: no GPS in this sample: None, not 0.
    let s =
        orchard_camera::exif::read_still(&real("dji-rjpeg-samples").join("H20T_DJI_0001_R.JPG"))?;
    assert!(s.record.lat_deg.is_none() && s.record.lon_deg.is_none());
    assert_eq!(s.record.focal_length_mm, Some(13.5));
    Ok(())
}

#[test]
fn bad_radiometric_inputs_give_clear_errors() -> R {
    let dir = tempfile::tempdir()?;
    let src = std::fs::read(real("flir-rjpeg-samples").join("DJI_XT2.jpg"))?;
    // Truncated R-JPEG (cut inside the FLIR segments).
    let cut = dir.path().join("cut.jpg");
    std::fs::write(&cut, &src[..src.len() / 3])?;
    match read_radiometric(&cut) {
        Err(e @ Error::Truncated { .. }) => assert!(e.to_string().contains("cut.jpg"), "{e}"),
        other => panic!("truncated: {other:?}"),
    }
    // A JPEG without radiometric segments.
    let plain = dir.path().join("plain.jpg");
    image::RgbImage::from_fn(32, 16, |x, y| image::Rgb([x as u8 * 8, y as u8 * 16, 100]))
        .save(&plain)?;
    match read_radiometric(&plain) {
        Err(e @ Error::NotRadiometric { .. }) => {
            assert!(e.to_string().contains("plain.jpg"), "{e}")
        }
        other => panic!("plain: {other:?}"),
    }
    // A constant 16-bit image: read, with a warning naming the file.
    let flat = dir.path().join("flat.png");
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(8, 8, vec![3000; 64])
        .ok_or("buf")?
        .save(&flat)?;
    let f = read_radiometric(&flat)?;
    assert!(
        f.warnings
            .iter()
            .any(|w| w.contains("flat.png") && w.contains("constant")),
        "{:?}",
        f.warnings
    );
    // Every prefix of a DJI R-JPEG: an error or a frame, never a panic.
    let dji = std::fs::read(real("dji-rjpeg-samples").join("M3T_DJI_0001_R.JPG"))?;
    for n in (0..dji.len()).step_by(9973) {
        let _ = orchard_camera::radiometry::read_radiometric_bytes(
            &dji[..n],
            Path::new("m3t-prefix.jpg"),
            &Default::default(),
        );
    }
    Ok(())
}

/// A folder of stills is ordered by capture time, not by name, and the
/// capture time read from the file's first 256 KiB equals the full read.
#[test]
fn still_folder_is_ordered_by_capture_time() -> R {
    let dir = tempfile::tempdir()?;
    // XT R 2018-05-16, XT2 2018-07-27; names in the other order.
    std::fs::copy(
        real("flir-rjpeg-samples").join("DJI_XT2.jpg"),
        dir.path().join("a.jpg"),
    )?;
    std::fs::copy(
        real("flir-rjpeg-samples").join("DJI_XTR.jpg"),
        dir.path().join("b.jpg"),
    )?;
    let files = orchard_camera::list_stills(dir.path().to_str().ok_or("path")?)?;
    let names: Vec<_> = files
        .iter()
        .filter_map(|p| p.file_name()?.to_str())
        .collect();
    assert_eq!(names, ["b.jpg", "a.jpg"]);
    for f in &files {
        let full = orchard_camera::exif::read_still(f)?.record.captured_at;
        assert_eq!(orchard_camera::exif::capture_time(f), full);
        assert!(full.is_some());
    }
    Ok(())
}
