//! Interval shots: large known motion cut from a real photograph (both image
//! axes), the real HIT-UAV thermal sequences checked against an independent
//! ORB + RANSAC registration, and frames that cannot be chained.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::super::{StitchConfig, StitchResult, features, no_progress, stitch_video};
use crate::Error;
use crate::video::{FrameKind, Mp4Writer, WriterConfig};

/// The grey test photograph (jpeg-decoder's `large_image.jpg`, 1512 x 1008).
fn photo() -> (Vec<u8>, usize, usize) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/real-photo.jpg");
    let img = image::open(path)
        .expect("the test photo decodes")
        .to_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    (img.into_raw(), w, h)
}

/// Writes `frames` (`w x h` grey) as an H.264 MP4 at `fps`.
fn write_mp4(path: &Path, frames: &[Vec<u8>], w: usize, h: usize, fps: u32) -> Result<(), Error> {
    let cfg = WriterConfig {
        kind: FrameKind::GreyFullRange,
        fps,
        ..WriterConfig::default()
    };
    let mut wr = Mp4Writer::create_with(path, w as u32, h as u32, &cfg)?;
    for f in frames {
        wr.push(f)?;
    }
    wr.finish()?;
    Ok(())
}

/// `w x h` frames cut from the photo at top-left `corners`, each seen
/// through its own AGC (gain about grey 128, offset) with noise (sd 2).
fn cut(corners: &[[usize; 2]], w: usize, h: usize, seed: u64) -> Vec<Vec<u8>> {
    let (img, pw, _) = photo();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    corners
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let gain = [1.0, 0.85, 1.15, 0.92, 1.1][k % 5];
            let offset = [0.0, 12.0, -10.0, 5.0, -4.0][k % 5];
            (0..w * h)
                .map(|i| {
                    let v = f64::from(img[(c[1] + i / w) * pw + c[0] + i % w]);
                    let noise: f64 = rng.random_range(-3.5..3.5);
                    ((v - 128.0) * gain + 128.0 + offset + noise).clamp(0.0, 255.0) as u8
                })
                .collect()
        })
        .collect()
}

/// Panorama centre of frame `i` minus frame 0's, un-mirrored.
fn centre_delta(res: &StitchResult, i: usize, j: usize) -> [f64; 2] {
    let sign = if res.mirrored { -1.0 } else { 1.0 };
    let (a, b) = (
        res.frame_centre(i).expect("frame placed"),
        res.frame_centre(j).expect("frame placed"),
    );
    [sign * (b[0] - a[0]), b[1] - a[1]]
}

#[test]
fn eighty_percent_motion_along_either_axis_is_chained_within_a_pixel() -> Result<(), Error> {
    let (w, h) = (336, 256);
    // Along x: 268 px a frame (79.8 % of the width), vertical jitter (the
    // photo's right end is out-of-focus bokeh with too little texture).
    let along_x: Vec<[usize; 2]> = (0..4)
        .map(|k| [20 + 268 * k, [300, 309, 294, 304, 297][k]])
        .collect();
    // Along y: 204 px a frame (79.7 % of the height), horizontal jitter.
    let along_y: Vec<[usize; 2]> = (0..4)
        .map(|k| [[500, 493, 505, 511][k], 20 + 204 * k])
        .collect();
    let dir = tempfile::tempdir()?;
    for (name, corners) in [("along-x", along_x), ("along-y", along_y)] {
        let path = dir.path().join(format!("{name}.mp4"));
        write_mp4(&path, &cut(&corners, w, h, 7), w, h, 1)?;
        let res = stitch_video(&path, &StitchConfig::default(), &no_progress)?;
        eprintln!(
            "{name}: panorama {}x{}, keyframes {}, links {:?}, residual {:?}, warnings {:?}",
            res.panorama.width,
            res.panorama.height,
            res.keyframes,
            res.link_sources,
            res.link_residual_px,
            res.warnings
        );
        assert!(
            res.frames.iter().all(|f| f.to_panorama.is_some()),
            "{name}: every frame placed"
        );
        let mut worst = 0.0f64;
        for i in 1..corners.len() {
            let got = centre_delta(&res, 0, i);
            let want = [
                corners[i][0] as f64 - corners[0][0] as f64,
                corners[i][1] as f64 - corners[0][1] as f64,
            ];
            worst = worst.max((got[0] - want[0]).hypot(got[1] - want[1]));
        }
        eprintln!("{name}: largest placement error {worst:.3} px");
        // Measured: 0.2-0.4 px.
        assert!(worst < 1.0, "{name}: placement error {worst} px");
        let xs = corners.iter().map(|c| c[0]);
        let ys = corners.iter().map(|c| c[1]);
        let want_w = xs.clone().max().unwrap_or(0) - xs.min().unwrap_or(0) + w;
        let want_h = ys.clone().max().unwrap_or(0) - ys.min().unwrap_or(0) + h;
        assert!(
            res.panorama.width.abs_diff(want_w) <= 4 && res.panorama.height.abs_diff(want_h) <= 4,
            "{name}: panorama {}x{} vs {want_w}x{want_h}",
            res.panorama.width,
            res.panorama.height
        );
    }
    Ok(())
}

#[test]
fn frames_that_do_not_overlap_are_refused_not_collapsed() -> Result<(), Error> {
    let (w, h) = (336, 256);
    let dir = tempfile::tempdir()?;
    // Interval shots of four places of the photo that share nothing.
    let apart = [[0, 0], [1150, 700], [0, 720], [1160, 10]];
    let path = dir.path().join("apart.mp4");
    write_mp4(&path, &cut(&apart, w, h, 3), w, h, 1)?;
    let err = stitch_video(&path, &StitchConfig::default(), &no_progress).unwrap_err();
    eprintln!("{err}");
    assert!(
        matches!(
            err,
            Error::CannotChain {
                from_frame: 0,
                to_frame: 1,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("apart.mp4"), "{err}");
    assert_eq!(err.to_string().lines().count(), 1);
    // A 30 fps video of unrelated frames (independent smoothed noise).
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let frames: Vec<Vec<u8>> = (0..60)
        .map(|_| {
            let raw: Vec<f32> = (0..w * h).map(|_| rng.random_range(0.0..255.0)).collect();
            crate::preprocess::box_blur(&raw, w, h, 2)
                .iter()
                .map(|&v| v.clamp(0.0, 255.0) as u8)
                .collect()
        })
        .collect();
    let noise = dir.path().join("noise.mp4");
    write_mp4(&noise, &frames, w, h, 30)?;
    let err = stitch_video(&noise, &StitchConfig::default(), &no_progress).unwrap_err();
    eprintln!("{err}");
    assert!(matches!(err, Error::CannotChain { .. }), "{err}");
    assert!(err.to_string().contains("noise.mp4"), "{err}");
    Ok(())
}

/// The HIT-UAV sequence folder `name` (Suo et al., Scientific Data 10, 227
/// (2023), CC BY 4.0) as grey frames.
fn hit_uav(name: &str) -> (Vec<Vec<u8>>, usize, usize) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/real/hit-uav-sequences")
        .join(name);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "jpg"))
        .collect();
    files.sort();
    let mut size = (0, 0);
    let frames = files
        .iter()
        .map(|p| {
            let g = image::open(p).expect("a HIT-UAV frame decodes").to_luma8();
            size = (g.width() as usize, g.height() as usize);
            g.into_raw()
        })
        .collect();
    (frames, size.0, size.1)
}

/// ORB + RANSAC similarity of frame `b` to frame `a` with no motion prior
/// (the independent reference): `pos[b] - pos[a]` of the centres and inliers.
fn orb(a: &[u8], b: &[u8], w: usize, h: usize) -> Result<Option<([f64; 2], usize)>, Error> {
    let f = |v: &[u8]| -> Result<features::Features, Error> {
        let g: Vec<f32> = v.iter().map(|&x| f32::from(x)).collect();
        features::detect(&features::stretch(&g, w, h)?)
    };
    let link = features::match_pair(&f(a)?, &f(b)?, w, h, [0.0, 0.0], f64::INFINITY)?;
    Ok(link.map(|l| (l.delta, l.inliers)))
}

#[test]
fn real_hit_uav_sequences_stitch_and_agree_with_orb() -> Result<(), Error> {
    let dir = tempfile::tempdir()?;
    for name in [
        "prefix_1_130_50_0_frames03889-03930",
        "prefix_1_60_30_0_frames00000-00040",
    ] {
        let (frames, w, h) = hit_uav(name);
        let path = dir.path().join(format!("{name}.mp4"));
        write_mp4(&path, &frames, w, h, 1)?;
        let res = stitch_video(&path, &StitchConfig::default(), &no_progress)?;
        let placed: Vec<usize> = (0..frames.len())
            .filter(|&i| res.frames[i].to_panorama.is_some())
            .collect();
        eprintln!(
            "{name}: {} of {} frames placed, panorama {}x{}, keyframes {}, residual {:?}, warnings {:?}",
            placed.len(),
            frames.len(),
            res.panorama.width,
            res.panorama.height,
            res.keyframes,
            res.link_residual_px,
            res.warnings
        );
        // Every consecutive placed pair against ORB: same displacement.
        let mut worst = 0.0f64;
        for p in placed.windows(2) {
            let (i, j) = (p[0], p[1]);
            let (want, inliers) = orb(&frames[i], &frames[j], w, h)?
                .unwrap_or_else(|| panic!("{name}: ORB registers placed frames {i} and {j}"));
            let got = centre_delta(&res, i, j);
            let e = (got[0] - want[0]).hypot(got[1] - want[1]);
            if e > worst {
                eprintln!("{name}: {i}->{j}: stitch {got:.2?} ORB {want:.2?} ({inliers} inliers)");
            }
            worst = worst.max(e);
        }
        eprintln!("{name}: largest disagreement with ORB {worst:.2} px");
        // Measured on run 1_130_50_0: 6.0 px, at frames 30-32 only, where the
        // chain split a 12 px step as 0 + 12 px instead of ORB's 6 + 6 (the
        // frames around them agree within 1.1 px).
        assert!(worst < 8.0, "{name}: {worst} px from ORB");
        // Frames left out do not register to the placed frame before them.
        for i in (0..frames.len()).filter(|i| !placed.contains(i)) {
            let before = placed.iter().rev().find(|&&p| p < i).copied();
            let after = placed.iter().find(|&&p| p > i).copied();
            for j in [before, after].into_iter().flatten() {
                let link = orb(&frames[j], &frames[i], w, h)?;
                eprintln!("{name}: left out {i}, ORB against {j}: {link:?}");
                assert!(
                    link.is_none_or(|(_, n)| n < 15),
                    "{name}: frame {i} matches {j}"
                );
            }
        }
        assert!(
            placed.len() * 5 >= frames.len() * 4,
            "{name}: most frames placed"
        );
    }
    Ok(())
}
