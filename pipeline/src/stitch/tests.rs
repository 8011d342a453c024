//! Stitching sweeps with known motion: a procedural canopy and a real photograph.

use super::*;
use orchard_datasets::synth::{Scene, SweepConfig, SweepTruth, fit_offset_scale, sweep_video};

/// The issue's bound on the along-row error of the frame centres, feet.
const MAX_ALONG_ROW_ERR_FT: f64 = 0.5;
/// Feet per pixel of a 336 px, 45 degree camera at 20 ft (the FLIR Vue Pro R row geometry).
const FT_PER_PX_336: f64 = 0.049_311;
/// The issue's bound on the scale error.
const MAX_SCALE_ERR: f64 = 0.01;

struct Scored {
    scale: f64,
    max_err_px: f64,
    max_err_y_px: f64,
    grey_rms: f64,
    /// Largest frame rotation found (the sweeps have none), degrees.
    max_rotation_deg: f64,
}

/// Scores a stitch against the sweep truth: along-row placement after one
/// offset+scale fit, vertical placement, and the panorama's grey levels against
/// the scene seen through the first frame's AGC.
fn score(res: &StitchResult, truth: &SweepTruth, scene: &Scene, cfg: &SweepConfig) -> Scored {
    let sign = if res.mirrored { -1.0 } else { 1.0 };
    // The sweep moves without rotation, so every frame point moves as the
    // corner does; the estimate is read at the frame centre, the pivot of its
    // (small, noisy) rotation.
    let c = (
        (res.width as f64 - 1.0) / 2.0,
        (res.height as f64 - 1.0) / 2.0,
    );
    let tx: Vec<f64> = truth.corner_px.iter().map(|c| c[0]).collect();
    let ex: Vec<f64> = res
        .frames
        .iter()
        .map(|f| sign * f.map(c.0, c.1).unwrap()[0])
        .collect();
    let (scale, max_err_px) = fit_offset_scale(&tx, &ex);
    let ty: Vec<f64> = truth.corner_px.iter().map(|c| c[1]).collect();
    let ey: Vec<f64> = res
        .frames
        .iter()
        .map(|f| f.map(c.0, c.1).unwrap()[1])
        .collect();
    let max_rotation_deg = res
        .frames
        .iter()
        .filter_map(|f| f.to_panorama)
        .map(|h| h[3].atan2(h[4]).to_degrees().abs())
        .fold(0.0, f64::max);
    let oy = ey.iter().zip(&ty).map(|(e, t)| e - t).sum::<f64>() / ty.len() as f64;
    let max_err_y_px = ey
        .iter()
        .zip(&ty)
        .map(|(e, t)| (e - t - oy).abs())
        .fold(0.0, f64::max);
    // Grey levels: panorama pixel -> scene point via frame 0's transform.
    let f0 = &res.frames[0];
    let h = f0.to_panorama.unwrap();
    let (g0, o0) = truth.agc[0];
    let c0 = truth.corner_px[0];
    let (mut se, mut n) = (0.0, 0usize);
    for py in (10..res.panorama.height - 10).step_by(7) {
        for px in (10..res.panorama.width - 10).step_by(7) {
            let v = res.panorama.at(px, py) as f64;
            if !v.is_finite() {
                continue;
            }
            // Invert the affine x_p = h0 x + h1 y + h2, y_p = h3 x + h4 y + h5.
            let det = h[0] * h[4] - h[1] * h[3];
            let (u, w) = (px as f64 - h[2], py as f64 - h[5]);
            let fx = (h[4] * u - h[1] * w) / det;
            let fy = (-h[3] * u + h[0] * w) / det;
            let sx = (c0[0] + fx) * cfg.scene_px_per_frame_px;
            let sy = (c0[1] + fy) * cfg.scene_px_per_frame_px;
            let want = g0 * (scene.sample_at(sx, sy) as f64 - 128.0) + 128.0 + o0;
            if !(8.0..247.0).contains(&want) {
                continue;
            }
            se += (v - want).powi(2);
            n += 1;
        }
    }
    Scored {
        scale,
        max_err_px,
        max_err_y_px,
        grey_rms: (se / n.max(1) as f64).sqrt(),
        max_rotation_deg,
    }
}

fn run(
    scene: &Scene,
    cfg: &SweepConfig,
    direction: Direction,
) -> Result<(StitchResult, Scored), Error> {
    run_with(scene, cfg, direction, false)
}

fn run_with(
    scene: &Scene,
    cfg: &SweepConfig,
    direction: Direction,
    feature_links: bool,
) -> Result<(StitchResult, Scored), Error> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("sweep.mp4");
    let truth = sweep_video(scene, cfg, &path)?;
    let config = StitchConfig {
        direction,
        feature_links,
        ..StitchConfig::default()
    };
    let res = stitch_video(&path, &config, &no_progress)?;
    let s = score(&res, &truth, scene, cfg);
    Ok((res, s))
}

#[test]
fn procedural_canopy_with_strong_agc_fpn_and_jitter() -> Result<(), Error> {
    let scene = Scene::canopy(1400, 300, 7);
    let cfg = SweepConfig::strong(700, 11);
    let (res, s) = run(&scene, &cfg, Direction::Forward)?;
    eprintln!(
        "procedural canopy: scale {:.4}, max {:.2} px, vertical {:.2} px, grey RMS {:.2}, rotation max {:.3} deg",
        s.scale, s.max_err_px, s.max_err_y_px, s.grey_rms, s.max_rotation_deg
    );
    assert_eq!(res.frames.len(), cfg.frames);
    assert!(
        res.frames.iter().all(|f| f.to_panorama.is_some()),
        "every frame placed"
    );
    assert!(!res.mirrored);
    // Measured: scale 0.9997, max 1.2 px (0.06 ft), vertical 0.9 px, grey RMS 5.3 (translation model);
    // with rotation and motion on every 2nd frame: scale 0.9992, max 1.07 px, vertical 0.72 px,
    // grey RMS 5.4, largest rotation 0.10 deg.
    assert!(
        (s.scale - 1.0).abs() < MAX_SCALE_ERR / 2.0,
        "scale {}",
        s.scale
    );
    assert!(
        s.max_err_px * FT_PER_PX_336 < MAX_ALONG_ROW_ERR_FT / 4.0,
        "max along-row error {} px",
        s.max_err_px
    );
    assert!(
        s.max_err_y_px < 2.0,
        "max vertical error {} px",
        s.max_err_y_px
    );
    // No rotation in the sweep: the rotation estimate's noise stays small.
    assert!(
        s.max_rotation_deg < 0.2,
        "rotation {} deg",
        s.max_rotation_deg
    );
    assert!(
        s.grey_rms < 7.0,
        "panorama grey RMS vs scene {}",
        s.grey_rms
    );
    assert!(res.panorama.coverage() > 0.8);
    Ok(())
}

#[test]
fn real_photograph_sweep_both_directions() -> Result<(), Error> {
    // Both image directions with a forward flight: the second one must be mirrored.
    // (The reverse-flight case is the same rule with the other sign; it is covered
    // on a rendered `--reverse` flight by `rendered_flight_meets_the_issue_targets`.)
    let scene = Scene::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/real-photo.jpg"
    ))?;
    for (speed, direction) in [(1.3, Direction::Forward), (-1.3, Direction::Forward)] {
        let cfg = SweepConfig {
            frames: 850,
            speed_px: speed,
            seed: 5,
            ..SweepConfig::default()
        };
        let (res, s) = run(&scene, &cfg, direction)?;
        let want_mirror = (speed < 0.0) == (direction == Direction::Forward);
        assert_eq!(res.mirrored, want_mirror, "speed {speed} {direction:?}");
        // Measured: scale 0.999, max 3.1 px (0.15 ft), grey RMS 14 (the blurred
        // bokeh half of the photo has little contrast to fit the AGC on).
        assert!(
            (s.scale - 1.0).abs() < MAX_SCALE_ERR,
            "speed {speed}: scale {}",
            s.scale
        );
        assert!(
            s.max_err_px * FT_PER_PX_336 < MAX_ALONG_ROW_ERR_FT,
            "speed {speed}: max along-row error {} px",
            s.max_err_px
        );
        assert!(s.grey_rms < 20.0, "speed {speed}: grey RMS {}", s.grey_rms);
    }
    Ok(())
}

#[test]
fn too_small_and_wrong_size_videos_are_rejected() -> Result<(), Error> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("tiny.mp4");
    let mut w =
        crate::video::Mp4Writer::create(&path, 16, 16, crate::video::FrameKind::GreyFullRange)?;
    for _ in 0..5 {
        w.push(&[100u8; 256])?;
    }
    w.finish()?;
    assert!(matches!(
        stitch_video(&path, &StitchConfig::default(), &no_progress),
        Err(Error::BadVideo { .. })
    ));
    let scene = Scene::canopy(600, 300, 1);
    let cfg = SweepConfig {
        frames: 20,
        ..SweepConfig::default()
    };
    let p2 = dir.path().join("ok.mp4");
    sweep_video(&scene, &cfg, &p2)?;
    let strict = StitchConfig {
        expect_size: Some([640, 512]),
        ..StitchConfig::default()
    };
    let err = stitch_video(&p2, &strict, &no_progress).unwrap_err();
    assert!(err.to_string().contains("expected 640x512"), "{err}");
    Ok(())
}

/// Scores every run of a rendered flight (`orchard dataset render ... --out DIR`)
/// against its truth: along-row error of the frame centres after one offset and
/// scale fit, the scale against the standoff, and the inspection-to-baseline
/// registration residual. Run with
/// `ORCHARD_FLIGHT=DIR cargo test -p orchard-pipeline --release --lib -- --ignored rendered_flight --nocapture`.
#[test]
#[ignore = "needs a rendered flight in ORCHARD_FLIGHT (slow in debug builds)"]
fn rendered_flight_meets_the_issue_targets() -> Result<(), Error> {
    use orchard_formats::{Manifest, Truth};
    let Some(dir) = std::env::var_os("ORCHARD_FLIGHT") else {
        return Ok(());
    };
    let dir = std::path::PathBuf::from(dir);
    let manifest = Manifest::load(&dir.join("flight.toml")).map_err(|e| Error::InvalidConfig {
        name: "manifest",
        reason: e.to_string(),
    })?;
    let truth = Truth::load(&dir.join("truth.json")).map_err(|e| Error::InvalidConfig {
        name: "truth",
        reason: e.to_string(),
    })?;
    let row = &manifest.rows[0];
    let truth_row = &truth.rows[0];
    // ORCHARD_FEATURE_LINKS=1 measures the opt-in feature links for comparison.
    let feature_links = std::env::var("ORCHARD_FEATURE_LINKS").is_ok_and(|v| v == "1");
    // ORCHARD_NO_ROTATION=1 measures the translation-only frame model.
    let rotation = !std::env::var("ORCHARD_NO_ROTATION").is_ok_and(|v| v == "1");
    let config = StitchConfig {
        direction: row.direction,
        feature_links,
        rotation,
        ..StitchConfig::default()
    };
    let mut panoramas = Vec::new();
    let runs = [
        (
            "baseline",
            Some(&row.baseline),
            Some(&truth_row.runs.baseline),
        ),
        (
            "inspection",
            Some(&row.inspection),
            Some(&truth_row.runs.inspection),
        ),
        ("clear", row.clear.as_ref(), truth_row.runs.clear.as_ref()),
    ];
    for (name, video, run) in runs {
        let (Some(video), Some(run)) = (video, run) else {
            continue;
        };
        let t0 = std::time::Instant::now();
        let res = stitch_video(dir.join(video), &config, &no_progress)?;
        let secs = t0.elapsed().as_secs_f64();
        let ft: Vec<f64> = run.frames.iter().map(|f| f.row_ft).collect();
        let n = ft.len().min(res.frames.len());
        let px: Vec<f64> = (0..n)
            .map(|i| res.frame_centre(i).map_or(f64::NAN, |c| c[0]))
            .collect();
        let (px_per_ft, max_px) = fit_offset_scale(&ft[..n], &px);
        let expected =
            1.0 / crate::geometry::ft_per_px(row.standoff_ft, manifest.camera.hfov_deg, res.width)?;
        let max_ft = max_px / px_per_ft;
        eprintln!(
            "{name}: {} frames ({} decoded of {} true) in {secs:.2} s, {} keyframes, max along-row error {max_ft:.3} ft, scale {:.4} of standoff's, mirrored {}, links {:?}, link residual {:?} px, warnings {:?}",
            res.frames.len(),
            n,
            ft.len(),
            res.keyframes,
            px_per_ft / expected,
            res.mirrored,
            res.link_sources,
            res.link_residual_px,
            res.warnings
        );
        {
            // Frame rotations (from the transforms) against the renderer's roll, means removed.
            let rot: Vec<f64> = res
                .frames
                .iter()
                .take(n)
                .map(|f| f.to_panorama.map_or(0.0, |h| h[3].atan2(h[4]).to_degrees()))
                .collect();
            let roll: Vec<f64> = run.frames.iter().take(n).map(|f| f.roll_deg).collect();
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
            let (mr, mt) = (mean(&rot), mean(&roll));
            let rms = |sign: f64| {
                (rot.iter()
                    .zip(&roll)
                    .map(|(r, t)| (r - mr - sign * (t - mt)).powi(2))
                    .sum::<f64>()
                    / n.max(1) as f64)
                    .sqrt()
            };
            let spread =
                (roll.iter().map(|t| (t - mt).powi(2)).sum::<f64>() / n.max(1) as f64).sqrt();
            eprintln!(
                "{name}: frame rotation vs truth roll: rms error {:.3} deg (sign +), {:.3} deg (sign -); roll spread {spread:.3} deg",
                rms(1.0),
                rms(-1.0)
            );
        }
        if !res.link_rotations_deg.is_empty() {
            // Feature rotations against the renderer's roll difference (either sign convention).
            let roll: Vec<f64> = run.frames.iter().map(|f| f.roll_deg).collect();
            let rms = |sign: f64| {
                let e: f64 = res
                    .link_rotations_deg
                    .iter()
                    .map(|&(a, b, r)| (r - sign * (roll[b] - roll[a])).powi(2))
                    .sum();
                (e / res.link_rotations_deg.len() as f64).sqrt()
            };
            let spread = (res
                .link_rotations_deg
                .iter()
                .map(|&(a, b, _)| (roll[b] - roll[a]).powi(2))
                .sum::<f64>()
                / res.link_rotations_deg.len() as f64)
                .sqrt();
            eprintln!(
                "{name}: {} feature rotations vs truth roll difference: rms error {:.3} deg (sign +), {:.3} deg (sign -); rms roll difference {spread:.3} deg",
                res.link_rotations_deg.len(),
                rms(1.0),
                rms(-1.0)
            );
        }
        assert_eq!(res.frames.len(), ft.len(), "{name}: every frame placed");
        assert!(
            max_ft < MAX_ALONG_ROW_ERR_FT,
            "{name}: max error {max_ft} ft"
        );
        assert!(
            (px_per_ft / expected - 1.0).abs() < MAX_SCALE_ERR,
            "{name}: scale {}",
            px_per_ft / expected
        );
        panoramas.push((name, res.panorama));
    }
    let fixed = &panoramas
        .iter()
        .find(|p| p.0 == "baseline")
        .ok_or(Error::InvalidConfig {
            name: "runs",
            reason: "no baseline".into(),
        })?
        .1;
    for (name, moving) in panoramas.iter().filter(|p| p.0 != "baseline") {
        let reg =
            crate::register::register(moving, fixed, &crate::register::RegisterConfig::default())?;
        eprintln!(
            "{name} -> baseline: residual median {:.3} px, p95 {:.3} px, {:?}, tiles {:?}, grey {:?}",
            reg.residual_median_px, reg.residual_p95_px, reg.global, reg.tiles_used, reg.grey
        );
        if *name == "inspection" {
            // The issue's target is inspection to baseline; the clear run has no spray
            // and differs more from the baseline (measured: median 0.5 px, p95 2.0 px).
            assert!(
                reg.residual_median_px < 1.0 && reg.residual_p95_px < 2.0,
                "{name}: median {} p95 {}",
                reg.residual_median_px,
                reg.residual_p95_px
            );
        }
    }
    Ok(())
}

#[test]
fn feature_and_phase_links_fall_back_and_check_each_other() {
    let feature = |delta: [f64; 2], inliers: usize| features::FeatureLink {
        delta,
        rotation_rad: 0.0,
        scale: 1.0,
        inliers,
        candidates: inliers,
    };
    let phase = Some(([60.0, 1.0], 0.3));
    // Agreement within the tolerance: the feature link, weighted by its inliers.
    let (d, wgt, src) = choose_link(phase, Some(feature([60.8, 0.5], 50))).unwrap();
    assert_eq!((d, src), ([60.8, 0.5], LinkSource::Feature));
    assert!((wgt - 50.0 / FULL_WEIGHT_INLIERS).abs() < 1e-12);
    // No feature fit: phase correlation is the fallback.
    assert_eq!(
        choose_link(phase, None).map(|c| (c.0, c.2)),
        Some(([60.0, 1.0], LinkSource::Phase))
    );
    // No phase peak: the features alone.
    assert_eq!(
        choose_link(None, Some(feature([59.0, 0.0], 20))).map(|c| c.2),
        Some(LinkSource::Feature)
    );
    // Disagreement against a strong peak: phase correlation wins, even with many inliers.
    assert_eq!(
        choose_link(phase, Some(feature([66.0, 0.0], 200))).map(|c| (c.0, c.2)),
        Some(([60.0, 1.0], LinkSource::DisagreePhase))
    );
    // Disagreement against a weak peak: well-supported features win, weak ones do not.
    let weak = Some(([60.0, 1.0], 0.05));
    assert_eq!(
        choose_link(weak, Some(feature([66.0, 0.0], 200))).map(|c| (c.0, c.2)),
        Some(([66.0, 0.0], LinkSource::DisagreeFeature))
    );
    assert_eq!(
        choose_link(weak, Some(feature([66.0, 0.0], 15))).map(|c| c.2),
        Some(LinkSource::DisagreePhase)
    );
    assert_eq!(choose_link(None, None), None);
}

#[test]
fn feature_links_stitch_a_procedural_canopy_within_the_bounds() -> Result<(), Error> {
    let scene = Scene::canopy(1000, 300, 5);
    let cfg = SweepConfig::strong(400, 13);
    let (res, s) = run_with(&scene, &cfg, Direction::Forward, true)?;
    eprintln!(
        "feature sweep: scale {:.4}, max {:.2} px, links {:?}",
        s.scale, s.max_err_px, res.link_sources
    );
    assert_eq!(res.frames.len(), cfg.frames);
    assert!(
        res.link_sources.feature > 0,
        "features used: {:?}",
        res.link_sources
    );
    assert!((s.scale - 1.0).abs() < MAX_SCALE_ERR, "scale {}", s.scale);
    assert!(
        s.max_err_px * FT_PER_PX_336 < MAX_ALONG_ROW_ERR_FT,
        "max {} px",
        s.max_err_px
    );
    Ok(())
}

/// A textured frame pair: b is a rotated by `phi` about the frame centre and
/// its pixels moved by `t`: `p_a = c0 + R(phi) (p_b + t - c0)`.
fn rotated_pair(w: usize, h: usize, t: [f64; 2], phi: f64) -> (Vec<f32>, Vec<f32>) {
    let tex = |x: f64, y: f64| -> f32 {
        (orchard_datasets::synth::value_noise(x, y, 4.0, 3)
            + 0.6 * orchard_datasets::synth::value_noise(x, y, 11.0, 4)) as f32
    };
    let c0 = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
    let a: Vec<f32> = (0..w * h)
        .map(|i| tex((i % w) as f64, (i / w) as f64))
        .collect();
    // b at p_b shows a at p_a = c0 + R(phi) (p_b + t - c0).
    let (c, s) = (phi.cos(), phi.sin());
    let b: Vec<f32> = (0..w * h)
        .map(|i| {
            let (dx, dy) = ((i % w) as f64 + t[0] - c0[0], (i / w) as f64 + t[1] - c0[1]);
            tex(c0[0] + c * dx - s * dy, c0[1] + s * dx + c * dy)
        })
        .collect();
    (a, b)
}

#[test]
fn links_measure_the_rotation_between_keyframes() -> Result<(), Error> {
    let (w, h) = (336, 256);
    for (t, phi_deg) in [
        ([67.0, 2.0], 0.8),
        ([-60.0, -3.0], -1.5),
        ([70.0, 0.0], 0.0),
    ] {
        let phi = f64::to_radians(phi_deg);
        let (a, b) = rotated_pair(w, h, t, phi);
        let link = measure_link(&a, &b, w, h, t, None)?.expect("a clear peak");
        let got = link.rotation_rad.expect("rotation measured");
        assert!(
            (got - phi).to_degrees().abs() < 0.1,
            "rotation {} deg vs {phi_deg}",
            got.to_degrees()
        );
        // The centre-to-centre delta after removing the rotation's share at the overlap centre.
        let c0 = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
        let q = link.centre_a;
        let v = [
            link.delta[0] + got * (q[1] - c0[1]),
            link.delta[1] - got * (q[0] - c0[0]),
        ];
        // Frame a unrotated, frame b turned by phi: the centre moved by R(phi) t.
        let (c, s) = (got.cos(), got.sin());
        let dc = [c * v[0] - s * v[1], s * v[0] + c * v[1]];
        let want = [
            phi.cos() * t[0] - phi.sin() * t[1],
            phi.sin() * t[0] + phi.cos() * t[1],
        ];
        // Measured: within 0.05 px at 0.8 degrees, 0.3 px at 1.5 degrees.
        assert!(
            (dc[0] - want[0]).abs() < 0.4 && (dc[1] - want[1]).abs() < 0.4,
            "centre delta {dc:?} vs {want:?} (raw {:?})",
            link.delta
        );
    }
    Ok(())
}

#[test]
fn frame_poses_map_both_ways() {
    let c0 = [167.5, 127.5];
    let a = composite::FramePose::new([10.0, -3.0], 0.02, c0);
    let b = composite::FramePose::new([75.0, 1.5], -0.01, c0);
    for (x, y) in [(0.0, 0.0), (335.0, 12.0), (100.0, 255.0)] {
        let p = a.frame_to_panorama(x, y);
        let back = a.panorama_to_frame(p[0], p[1]);
        assert!((back[0] - x).abs() < 1e-9 && (back[1] - y).abs() < 1e-9);
        let via = b.frame_to_panorama(x, y);
        let in_a = a.panorama_to_frame(via[0], via[1]);
        let direct = a.map_from(&b).apply(x, y);
        assert!((in_a[0] - direct[0]).abs() < 1e-9 && (in_a[1] - direct[1]).abs() < 1e-9);
    }
    // The centre maps to the placed centre.
    let p = a.frame_to_panorama(c0[0], c0[1]);
    assert!((p[0] - 177.5).abs() < 1e-9 && (p[1] - 124.5).abs() < 1e-9);
}
