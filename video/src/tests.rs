//! Round trips writer -> reader, damaged files, and the inputs that are not videos.

use std::path::{Path, PathBuf};

use rand::{RngCore, SeedableRng};

use super::*;

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// A checkerboard of 4-pixel squares at grey levels 40 and 200 that moves
/// 2 px a frame.
fn pattern(w: usize, h: usize, k: usize) -> Vec<u8> {
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            (((x + 2 * k) / 4 + y / 4) % 2 * 160 + 40) as u8
        })
        .collect()
}

fn mean_abs_error(a: &[u8], b: &[u8]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&p, &q)| (f64::from(p) - f64::from(q)).abs())
        .sum::<f64>()
        / a.len() as f64
}

/// Y of a full-range grey level in limited range (ITU-R BT.601: 16 + 219 v / 255).
fn limited(v: u8) -> u8 {
    (16.0 + 219.0 * f64::from(v) / 255.0).round() as u8
}

/// Y of an RGB colour, ITU-R BT.601 limited range (the matrix swscale uses).
fn bt601_y(rgb: [u8; 3]) -> f64 {
    16.0 + (65.481 * f64::from(rgb[0]) + 128.553 * f64::from(rgb[1]) + 24.966 * f64::from(rgb[2]))
        / 255.0
}

fn write_pattern(path: &Path, kind: FrameKind, frames: usize) -> Result<u64, Error> {
    let (w, h) = (64, 48);
    let mut writer = Mp4Writer::create(path, w as u32, h as u32, kind)?;
    for k in 0..frames {
        let grey = pattern(w, h, k);
        match kind {
            FrameKind::Rgb => {
                let rgb: Vec<u8> = grey.iter().flat_map(|&v| [v, v, v]).collect();
                writer.push(&rgb)?;
            }
            _ => writer.push(&grey)?,
        }
    }
    writer.finish()
}

/// Reads every frame, checking index, time stamp and size as it goes.
fn read_all(path: &Path, luma: Luma) -> Result<(VideoInfo, Vec<Vec<u8>>), Error> {
    let mut reader = FrameReader::open_with(path, &ReaderConfig { luma })?;
    let mut frames = Vec::new();
    while let Some(f) = reader.next_frame()? {
        assert_eq!(f.index, frames.len());
        assert!(
            (f.t_s - f.index as f64 / 30.0).abs() < 1e-3,
            "t {} at frame {}",
            f.t_s,
            f.index
        );
        assert_eq!((f.width, f.height, f.data.len()), (64, 48, 64 * 48));
        frames.push(f.data);
    }
    assert!(reader.warnings().is_empty(), "{:?}", reader.warnings());
    Ok((reader.info(), frames))
}

#[test]
fn round_trip_keeps_count_size_rate_and_grey_levels() -> TestResult {
    let dir = tempfile::tempdir()?;
    // (kind, container, luma read, expected grey level of a written level v).
    type Case = (FrameKind, &'static str, Luma, fn(u8) -> u8);
    let cases: [Case; 5] = [
        (FrameKind::GreyFullRange, "mp4", Luma::AsStored, |v| v),
        (FrameKind::GreyFullRange, "mov", Luma::FullRange, |v| v),
        (FrameKind::Grey, "mp4", Luma::AsStored, limited),
        (FrameKind::Grey, "mp4", Luma::FullRange, |v| v),
        (FrameKind::Rgb, "mp4", Luma::AsStored, |v| {
            bt601_y([v, v, v]).round() as u8
        }),
    ];
    for (kind, ext, luma, expect) in cases {
        let case = format!("{kind:?} .{ext} read {luma:?}");
        let path = dir.path().join(format!("v-{kind:?}-{luma:?}.{ext}"));
        assert_eq!(write_pattern(&path, kind, 20)?, 20, "{case}");
        let (info, frames) = read_all(&path, luma)?;
        assert_eq!(
            (info.width, info.height, info.frames),
            (64, 48, 20),
            "{case}"
        );
        assert!((info.fps - 30.0).abs() < 1e-6, "{case}: fps {}", info.fps);
        assert_eq!(frames.len(), 20, "{case}");
        for (k, got) in frames.iter().enumerate() {
            let want: Vec<u8> = pattern(64, 48, k).into_iter().map(expect).collect();
            let mae = mean_abs_error(got, &want);
            assert!(mae < 4.0, "{case} frame {k}: mean abs error {mae}");
        }
        assert_eq!(count_frames(&path)?, 20, "{case}");
    }
    Ok(())
}

#[test]
fn flat_frames_come_back_within_one_grey_level() -> TestResult {
    // Flat frames code almost exactly: a tight check of each level mapping.
    let dir = tempfile::tempdir()?;
    let levels = [0u8, 17, 64, 128, 200, 255];
    for kind in [FrameKind::Grey, FrameKind::GreyFullRange] {
        let path = dir.path().join(format!("flat-{kind:?}.mp4"));
        let mut w = Mp4Writer::create_with_crf(&path, 32, 32, kind, 0)?;
        for &v in &levels {
            w.push(&[v; 32 * 32])?;
        }
        w.finish()?;
        for luma in [Luma::AsStored, Luma::FullRange] {
            let mut r = FrameReader::open_with(&path, &ReaderConfig { luma })?;
            for &v in &levels {
                let f = r.next_frame()?.ok_or("frame missing")?;
                let want = match (kind, luma) {
                    (FrameKind::Grey, Luma::AsStored) => limited(v),
                    _ => v,
                };
                for &p in &f.data {
                    assert!(
                        p.abs_diff(want) <= 1,
                        "{kind:?} read {luma:?}: level {v} came back {p}, want {want}"
                    );
                }
            }
            assert!(r.next_frame()?.is_none());
        }
    }
    Ok(())
}

/// The flat colour frames of the RGB tests, one a colour.
const COLOURS: [[u8; 3]; 4] = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [200, 120, 40]];

/// Writes [`COLOURS`] as 32x16 flat RGB frames (CRF 0); returns the frames written.
fn write_flat_colours(path: &std::path::Path) -> Result<u64, Box<dyn std::error::Error>> {
    let mut w = Mp4Writer::create_with_crf(path, 32, 16, FrameKind::Rgb, 0)?;
    for c in COLOURS {
        let rgb: Vec<u8> = std::iter::repeat_n(c, 32 * 16).flatten().collect();
        w.push(&rgb)?;
    }
    Ok(w.finish()?)
}

#[test]
fn rgb_frames_follow_bt601_luma() -> TestResult {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("rgb.mp4");
    assert_eq!(write_flat_colours(&path)?, 4);
    let mut r = FrameReader::open(&path)?;
    for c in COLOURS {
        let f = r.next_frame()?.ok_or("frame missing")?;
        let mean = f.data.iter().map(|&v| f64::from(v)).sum::<f64>() / f.data.len() as f64;
        assert!(
            (mean - bt601_y(c)).abs() < 1.5,
            "{c:?}: Y {mean}, BT.601 {}",
            bt601_y(c)
        );
    }
    Ok(())
}

/// Colour frames come back in colour (flat frames, so yuv420p's halved
/// chroma loses nothing but the encoder's rounding), and a grey video as R = G = B.
#[test]
fn rgb_frames_come_back_in_colour() -> TestResult {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("rgb.mp4");
    write_flat_colours(&path)?;
    let first = first_frame_rgb(&path)?;
    assert_eq!((first.index, first.width, first.height), (0, 32, 16));
    let mut r = FrameReader::open(&path)?;
    for c in COLOURS {
        let f = r.next_rgb_frame()?.ok_or("frame missing")?;
        assert_eq!(f.data.len(), 32 * 16 * 3);
        for (ch, &want) in c.iter().enumerate() {
            let mean = f
                .data
                .iter()
                .skip(ch)
                .step_by(3)
                .map(|&v| f64::from(v))
                .sum::<f64>()
                / (32.0 * 16.0);
            assert!(
                (mean - f64::from(want)).abs() < 12.0,
                "{c:?}: channel {ch} {mean}"
            );
        }
    }
    assert!(r.next_rgb_frame()?.is_none());
    let grey = dir.path().join("grey.mp4");
    write_pattern(&grey, FrameKind::Grey, 2)?;
    let g = first_frame_rgb(&grey)?;
    let spread = g
        .data
        .chunks_exact(3)
        .map(|p| p.iter().max().unwrap_or(&0) - p.iter().min().unwrap_or(&0))
        .max()
        .unwrap_or(0);
    assert!(spread <= 2, "a grey video has no colour (spread {spread})");
    Ok(())
}

#[test]
fn the_same_frames_give_the_same_bytes() -> TestResult {
    // The golden tests pin rendered videos: the writer must be deterministic.
    let dir = tempfile::tempdir()?;
    let (a, b) = (dir.path().join("a.mp4"), dir.path().join("b.mp4"));
    write_pattern(&a, FrameKind::Grey, 40)?;
    write_pattern(&b, FrameKind::Grey, 40)?;
    assert!(std::fs::read(&a)? == std::fs::read(&b)?);
    Ok(())
}

#[test]
fn full_range_table_matches_the_closed_form() {
    let lut = reader::full_range_lut();
    for y in 0..=255u8 {
        let want = ((f64::from(y) - 16.0) * 255.0 / 219.0)
            .round()
            .clamp(0.0, 255.0);
        assert_eq!(f64::from(lut[usize::from(y)]), want, "Y {y}");
    }
}

#[test]
fn truncated_file_decodes_up_to_the_damage_and_counts_lost_frames() -> TestResult {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("full.mp4");
    write_pattern(&path, FrameKind::Grey, 90)?;
    let bytes = std::fs::read(&path)?;
    let cut = dir.path().join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10])?;
    let mut r = FrameReader::open(&cut)?;
    assert_eq!(r.frame_count(), Some(90));
    let mut n = 0;
    while r.next_frame()?.is_some() {
        n += 1;
    }
    assert!(n > 20 && n < 90, "decoded {n}");
    let warn = r.warnings().join("\n");
    assert!(warn.contains(&format!("{} frames lost", 90 - n)), "{warn}");
    assert!(warn.contains("cut.mp4"), "{warn}");
    // Cut inside the index: no frame at all, a clear error naming the file.
    let stub = dir.path().join("stub.mp4");
    std::fs::write(&stub, &bytes[..200])?;
    let e = first_error(&stub).ok_or("a 200-byte stub was read as a video")?;
    assert!(
        e.to_string().starts_with(&stub.display().to_string()),
        "{e}"
    );
    assert!(
        matches!(
            e.kind(),
            ErrorKind::Open { .. } | ErrorKind::NoFrames { .. }
        ),
        "{e}"
    );
    Ok(())
}

/// The error of opening `path` and decoding it to the end, if any.
fn first_error(path: &Path) -> Option<Error> {
    match FrameReader::open(path) {
        Err(e) => Some(e),
        Ok(mut r) => loop {
            match r.next_frame() {
                Err(e) => return Some(e),
                Ok(None) => return None,
                Ok(Some(_)) => {}
            }
        },
    }
}

/// Opening `path` fails with one line that starts with the path and contains `phrase`.
fn assert_refused(path: &Path, phrase: &str) -> Result<Error, String> {
    let e = match FrameReader::open(path) {
        Ok(_) => return Err(format!("{} was opened as a video", path.display())),
        Err(e) => e,
    };
    let msg = e.to_string();
    assert!(!msg.contains('\n'), "{msg:?} is more than one line");
    assert!(
        msg.starts_with(&format!("{}: ", path.display())),
        "{msg:?} does not name the file"
    );
    assert!(msg.contains(phrase), "{msg:?} lacks {phrase:?}");
    assert_eq!(e.path(), path);
    Ok(e)
}

#[test]
fn paths_that_are_not_video_files_are_refused_before_ffmpeg() -> TestResult {
    let dir = tempfile::tempdir()?;
    let missing = dir.path().join("nope.mp4");
    assert!(matches!(
        assert_refused(&missing, "no such file")?.kind(),
        ErrorKind::NotFound
    ));
    let folder = dir.path().join("row-A.mp4");
    std::fs::create_dir(&folder)?;
    assert!(matches!(
        assert_refused(&folder, "is a directory, not a video file")?.kind(),
        ErrorKind::Directory
    ));
    let empty = dir.path().join("empty.mp4");
    std::fs::write(&empty, b"")?;
    assert!(matches!(
        assert_refused(&empty, "is empty (0 bytes)")?.kind(),
        ErrorKind::Empty
    ));
    // A socket, and (where it exists) /dev/zero directly and through a link:
    // never read, so never a hang or an endless probe.
    let socket = dir.path().join("sock.mp4");
    let _listener = std::os::unix::net::UnixListener::bind(&socket)?;
    let mut specials = vec![socket];
    let zero = PathBuf::from("/dev/zero");
    if zero.exists() {
        let link = dir.path().join("zero.mp4");
        std::os::unix::fs::symlink(&zero, &link)?;
        specials.extend([zero, link]);
    }
    for p in specials {
        assert!(matches!(
            assert_refused(&p, "not a regular file")?.kind(),
            ErrorKind::NotRegularFile
        ));
    }
    Ok(())
}

#[test]
fn still_images_are_not_one_frame_videos() -> TestResult {
    let dir = tempfile::tempdir()?;
    let img = image::GrayImage::from_fn(64, 48, |x, y| image::Luma([(x * 3 + y) as u8]));
    for (file, format) in [
        ("still.png", "PNG"),
        ("still.jpg", "JPEG"),
        ("still.tiff", "TIFF"),
    ] {
        let path = dir.path().join(file);
        img.save(&path)?;
        let e = assert_refused(&path, &format!("is a still image ({format}), not a video"))?;
        assert!(matches!(e.kind(), ErrorKind::StillImage { .. }), "{file}");
        // The same bytes under a video's name.
        let disguised = dir.path().join(format!("{file}.mp4"));
        std::fs::copy(&path, &disguised)?;
        assert_refused(&disguised, &format!("is a still image ({format})"))?;
    }
    Ok(())
}

#[test]
fn audio_only_file_has_no_video_stream() -> TestResult {
    // A 0.1 s mono 16-bit 8 kHz WAV: the RIFF header written field by field.
    let samples = 800u32;
    let mut wav = Vec::new();
    wav.extend(b"RIFF");
    wav.extend((36 + 2 * samples).to_le_bytes());
    wav.extend(b"WAVEfmt ");
    wav.extend(16u32.to_le_bytes()); // fmt chunk size
    wav.extend(1u16.to_le_bytes()); // PCM
    wav.extend(1u16.to_le_bytes()); // channels
    wav.extend(8000u32.to_le_bytes()); // sample rate
    wav.extend(16000u32.to_le_bytes()); // byte rate
    wav.extend(2u16.to_le_bytes()); // block align
    wav.extend(16u16.to_le_bytes()); // bits per sample
    wav.extend(b"data");
    wav.extend((2 * samples).to_le_bytes());
    wav.extend((0..samples).flat_map(|i| ((i % 40) as i16 * 500).to_le_bytes()));
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("sound.mp4");
    std::fs::write(&path, wav)?;
    assert!(matches!(
        assert_refused(&path, "has no video stream")?.kind(),
        ErrorKind::NoVideoStream
    ));
    Ok(())
}

#[test]
fn random_bytes_are_a_clear_error_naming_the_file() -> TestResult {
    let dir = tempfile::tempdir()?;
    for seed in 0..12u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let len = [16usize, 1000, 10_000, 300_000][seed as usize % 4];
        let mut bytes = vec![0u8; len];
        rng.fill_bytes(&mut bytes);
        let path = dir.path().join(format!("random-{seed}.mp4"));
        std::fs::write(&path, &bytes)?;
        let e = first_error(&path).ok_or(format!("{} decoded as a video", path.display()))?;
        let msg = e.to_string();
        assert!(msg.starts_with(&path.display().to_string()), "{msg}");
        assert!(!msg.contains('\n'), "{msg:?}");
    }
    // A constant byte (the old pipeline test's junk file).
    let junk = dir.path().join("junk.mp4");
    std::fs::write(&junk, vec![0x5a_u8; 10_000])?;
    let e = first_error(&junk).ok_or("junk decoded as a video")?;
    assert!(e.to_string().contains("junk.mp4"), "{e}");
    Ok(())
}

#[test]
fn writer_refuses_bad_sizes_rates_and_buffers_naming_the_file() -> TestResult {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("w.mp4");
    let refused = |r: Result<Mp4Writer, Error>, what: &str| match r {
        Ok(_) => panic!("{what} accepted"),
        Err(e) => {
            assert!(matches!(e.kind(), ErrorKind::Write { .. }), "{what}: {e}");
            assert!(e.to_string().contains("w.mp4"), "{what}: {e}");
        }
    };
    refused(
        Mp4Writer::create(&path, 63, 48, FrameKind::Grey),
        "odd width",
    );
    refused(
        Mp4Writer::create(&path, 64, 0, FrameKind::Grey),
        "zero height",
    );
    let zero_fps = WriterConfig {
        fps: 0,
        ..WriterConfig::default()
    };
    refused(Mp4Writer::create_with(&path, 64, 48, &zero_fps), "0 fps");
    let nowhere = dir.path().join("no-such-folder").join("w.mp4");
    assert!(Mp4Writer::create(&nowhere, 64, 48, FrameKind::Grey).is_err());
    let mut w = Mp4Writer::create(&path, 64, 48, FrameKind::Rgb)?;
    let e = w
        .push(&[0u8; 64 * 48])
        .err()
        .ok_or("short RGB frame accepted")?;
    assert!(e.to_string().contains("expected 9216"), "{e}");
    Ok(())
}
