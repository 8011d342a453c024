//! Feature registration of keyframe pairs (OpenCV features2d + calib3d).
//!
//! Each keyframe is contrast-stretched (1st..99th percentile to 0..255, then
//! CLAHE: thermal frames use a few grey levels of the 8 bits, and ORB finds
//! nothing on them unstretched), ORB keypoints and descriptors are taken, and
//! a pair of keyframes is matched by brute-force Hamming kNN with Lowe's ratio
//! test. Matches whose displacement disagrees with the motion model (the
//! predicted shift from the chained phase correlation, mostly along the row)
//! are dropped before a robust similarity fit (`estimateAffinePartial2D`,
//! RANSAC with Levenberg-Marquardt refinement: rotation + uniform scale +
//! translation). A fit with implausible scale or rotation is rejected.

use opencv::core::{self, KeyPoint, Mat, Point2f, Size, Vector};
use opencv::prelude::*;
use opencv::{calib3d, features2d, imgproc};
use orchard_common::stats::{Quantile, quantile};

use crate::Error;

/// Percentiles of the contrast stretch before features.
const STRETCH_PERCENTILES: [f64; 2] = [0.01, 0.99];
/// CLAHE clip limit and tile grid.
const CLAHE_CLIP: f64 = 2.0;
/// CLAHE tiles per side.
const CLAHE_TILES: i32 = 8;
/// ORB keypoints per keyframe.
const ORB_FEATURES: i32 = 500;
/// ORB pyramid: few levels, since the standoff is constant (no scale change to
/// cover) and keypoints of coarse levels are placed less precisely.
const ORB_LEVELS: i32 = 1;
/// ORB pyramid decimation ratio.
const ORB_SCALE_FACTOR: f32 = 1.2;
/// ORB FAST threshold (low: stretched thermal frames are soft).
const ORB_FAST_THRESHOLD: i32 = 10;
/// ORB border without keypoints and descriptor patch size, pixels (OpenCV's
/// defaults: the patch must fit inside the frame).
const ORB_PATCH_PX: i32 = 31;
/// ORB pyramid level of the source image (OpenCV's default).
const ORB_FIRST_LEVEL: i32 = 0;
/// Points compared per ORB descriptor element (OpenCV's default 2: one bit,
/// matched by Hamming distance).
const ORB_WTA_K: i32 = 2;
/// Lowe ratio test on the two nearest Hamming neighbours.
const RATIO: f32 = 0.8;
/// RANSAC reprojection threshold, pixels.
const RANSAC_THRESHOLD_PX: f64 = 1.5;
/// RANSAC iterations.
const RANSAC_ITERS: usize = 2000;
/// RANSAC confidence.
const RANSAC_CONFIDENCE: f64 = 0.995;
/// Levenberg-Marquardt refinement iterations of the inlier fit.
const REFINE_ITERS: usize = 10;
/// Fewest inliers for a similarity to be accepted.
const MIN_INLIERS: usize = 12;
/// Largest accepted deviation of the scale from 1 (constant standoff).
const MAX_SCALE_DEV: f64 = 0.03;
/// Largest accepted in-plane rotation between two keyframes, degrees.
const MAX_ROTATION_DEG: f64 = 3.0;

/// Keypoints and descriptors of one stretched keyframe (plain Rust data, so
/// that keyframes can be matched from several threads).
pub struct Features {
    points: Vec<Point2f>,
    /// `points.len()` rows of `desc_cols` bytes.
    descriptors: Vec<u8>,
    desc_cols: usize,
}

impl Features {
    /// Number of keypoints found.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no keypoint was found.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn descriptor_mat(&self) -> Result<Mat, Error> {
        Ok(Mat::new_rows_cols_with_data(
            self.len() as i32,
            self.desc_cols as i32,
            &self.descriptors,
        )?
        .try_clone()?)
    }
}

/// A similarity between two keyframes found by feature matching.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureLink {
    /// `pos[b] - pos[a]` of the frame centres (the displacement of frame b's
    /// centre in frame a's pixels), pixels.
    pub delta: [f64; 2],
    /// Rotation of frame b relative to frame a (b's pixels turned by this angle
    /// land on a's), radians, counter-clockwise in image axes (x right, y down).
    pub rotation_rad: f64,
    /// Scale of frame b relative to frame a.
    pub scale: f64,
    /// RANSAC inliers.
    pub inliers: usize,
    /// Matches that passed the ratio test and the motion-model gate.
    pub candidates: usize,
}

/// Contrast-stretches a float frame (percentiles to 0..255) and applies CLAHE.
///
/// # Errors
/// [`Error::OpenCv`] from OpenCV; [`Error::InvalidConfig`] on a size mismatch.
pub fn stretch(src: &[f32], w: usize, h: usize) -> Result<Mat, Error> {
    if src.len() != w * h || w == 0 || h == 0 {
        return Err(Error::InvalidConfig {
            name: "feature stretch input",
            reason: format!("{} values for {w}x{h}", src.len()),
        });
    }
    // Nearest rank: each end of the stretch is an actual pixel value (exact
    // in f32 after the round trip through f64); no finite pixel: no stretch.
    let mut finite: Vec<f64> = src
        .iter()
        .filter(|v| v.is_finite())
        .map(|&v| f64::from(v))
        .collect();
    let mut q = |p: f64| quantile(&mut finite, p, Quantile::NearestRank).unwrap_or(0.0) as f32;
    let lo = q(STRETCH_PERCENTILES[0]);
    let hi = q(STRETCH_PERCENTILES[1]);
    let scale = if hi > lo { 255.0 / (hi - lo) } else { 0.0 };
    let bytes: Vec<u8> = src
        .iter()
        .map(|&v| ((v - lo) * scale).clamp(0.0, 255.0).round() as u8)
        .collect();
    let m = Mat::new_rows_cols_with_data(h as i32, w as i32, &bytes)?;
    let mut clahe = imgproc::create_clahe(CLAHE_CLIP, Size::new(CLAHE_TILES, CLAHE_TILES))?;
    let mut out = Mat::default();
    clahe.apply(&m, &mut out)?;
    Ok(out)
}

/// ORB keypoints and descriptors of a stretched frame (see [`stretch`]).
///
/// # Errors
/// [`Error::OpenCv`] from OpenCV.
pub fn detect(stretched: &Mat) -> Result<Features, Error> {
    let mut orb = features2d::ORB::create(
        ORB_FEATURES,
        ORB_SCALE_FACTOR,
        ORB_LEVELS,
        ORB_PATCH_PX,
        ORB_FIRST_LEVEL,
        ORB_WTA_K,
        features2d::ORB_ScoreType::HARRIS_SCORE,
        ORB_PATCH_PX,
        ORB_FAST_THRESHOLD,
    )?;
    let mut keypoints = Vector::<KeyPoint>::new();
    let mut descriptors = Mat::default();
    orb.detect_and_compute_def(
        stretched,
        &core::no_array(),
        &mut keypoints,
        &mut descriptors,
    )?;
    let points: Vec<Point2f> = keypoints.iter().map(|k| k.pt()).collect();
    if points.is_empty() || descriptors.empty() {
        return Ok(Features {
            points: Vec::new(),
            descriptors: Vec::new(),
            desc_cols: 0,
        });
    }
    let desc_cols = descriptors.cols() as usize;
    let bytes = descriptors.data_bytes()?.to_vec();
    Ok(Features {
        points,
        descriptors: bytes,
        desc_cols,
    })
}

/// Matches keyframe `b` against keyframe `a` (both `w x h`) and fits a
/// similarity mapping b's pixels to a's.
///
/// `pred` is the predicted `pos[b] - pos[a]` (a point at `x` in a is near
/// `x - pred` in b); matches whose displacement is further than `gate_px` from
/// it are dropped before RANSAC. `None` when too few inliers remain or the
/// fitted scale or rotation is implausible for a gimbal camera at constant
/// standoff.
///
/// # Errors
/// [`Error::OpenCv`] from OpenCV.
pub fn match_pair(
    a: &Features,
    b: &Features,
    w: usize,
    h: usize,
    pred: [f64; 2],
    gate_px: f64,
) -> Result<Option<FeatureLink>, Error> {
    if a.len() < MIN_INLIERS || b.len() < MIN_INLIERS {
        return Ok(None);
    }
    let matcher = features2d::BFMatcher::new(core::NORM_HAMMING, false)?;
    let mut knn = Vector::<Vector<core::DMatch>>::new();
    matcher.knn_train_match_def(&b.descriptor_mat()?, &a.descriptor_mat()?, &mut knn, 2)?;
    let mut from = Vector::<Point2f>::new(); // in b
    let mut to = Vector::<Point2f>::new(); // in a
    for pair in &knn {
        if pair.len() < 2 {
            continue;
        }
        let (m0, m1) = (pair.get(0)?, pair.get(1)?);
        if m0.distance >= RATIO * m1.distance {
            continue;
        }
        let (Some(&pb), Some(&pa)) = (
            b.points.get(m0.query_idx as usize),
            a.points.get(m0.train_idx as usize),
        ) else {
            continue;
        };
        // Motion-model gate: pa - pb should be close to the predicted shift.
        let d = [(pa.x - pb.x) as f64, (pa.y - pb.y) as f64];
        if (d[0] - pred[0]).hypot(d[1] - pred[1]) > gate_px {
            continue;
        }
        from.push(pb);
        to.push(pa);
    }
    let candidates = from.len();
    if candidates < MIN_INLIERS {
        return Ok(None);
    }
    let mut mask = Mat::default();
    let m = calib3d::estimate_affine_partial_2d(
        &from,
        &to,
        &mut mask,
        calib3d::RANSAC,
        RANSAC_THRESHOLD_PX,
        RANSAC_ITERS,
        RANSAC_CONFIDENCE,
        REFINE_ITERS,
    )?;
    if m.empty() {
        return Ok(None);
    }
    let inliers = core::count_non_zero(&mask)? as usize;
    if inliers < MIN_INLIERS {
        return Ok(None);
    }
    let g = |r: i32, c: i32| -> Result<f64, Error> { Ok(*m.at_2d::<f64>(r, c)?) };
    let (a00, a01, a02) = (g(0, 0)?, g(0, 1)?, g(0, 2)?);
    let (a10, a11, a12) = (g(1, 0)?, g(1, 1)?, g(1, 2)?);
    let scale = a00.hypot(a10);
    let rotation_rad = a10.atan2(a00);
    if (scale - 1.0).abs() > MAX_SCALE_DEV || rotation_rad.abs() > MAX_ROTATION_DEG.to_radians() {
        return Ok(None);
    }
    let c = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
    let mapped = [a00 * c[0] + a01 * c[1] + a02, a10 * c[0] + a11 * c[1] + a12];
    Ok(Some(FeatureLink {
        delta: [mapped[0] - c[0], mapped[1] - c[1]],
        rotation_rad,
        scale,
        inliers,
        candidates,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use orchard_datasets::synth::value_noise;

    /// Thermal-like texture: smooth blobs plus fine leaf detail.
    fn thermal(x: f64, y: f64) -> f64 {
        40.0 * value_noise(x, y, 24.0, 7)
            + 25.0 * value_noise(x, y, 7.0, 8)
            + 12.0 * value_noise(x, y, 2.5, 9)
    }

    /// Frame b of a pair: b(p) = gain * scene(S^-1 (p - c) + c + t), i.e. b's
    /// pixel p shows the scene point R s (p - c) + c + t of frame a.
    fn render(w: usize, h: usize, t: [f64; 2], rot_rad: f64, scale: f64, gain: f64) -> Vec<f32> {
        let c = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
        let (cs, sn) = (rot_rad.cos() * scale, rot_rad.sin() * scale);
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64 - c[0], (i / w) as f64 - c[1]);
                let (sx, sy) = (cs * x - sn * y + c[0] + t[0], sn * x + cs * y + c[1] + t[1]);
                (gain * thermal(sx, sy) + 20.0) as f32
            })
            .collect()
    }

    #[test]
    fn recovers_a_known_similarity_on_a_stretched_thermal_pair() -> Result<(), Error> {
        let (w, h) = (336, 256);
        let (t, rot_deg, scale): ([f64; 2], f64, f64) = ([61.3, -2.4], 0.7, 1.004);
        let a = render(w, h, [0.0, 0.0], 0.0, 1.0, 1.0);
        // AGC: frame b is seen through another gain.
        let b = render(w, h, t, rot_deg.to_radians(), scale, 0.8);
        let fa = detect(&stretch(&a, w, h)?)?;
        let fb = detect(&stretch(&b, w, h)?)?;
        assert!(
            fa.len() > 200 && fb.len() > 200,
            "{} / {}",
            fa.len(),
            fb.len()
        );
        // A rough prediction (as the chained phase correlation gives).
        let link = match_pair(&fa, &fb, w, h, [58.0, 0.0], 12.0)?.expect("a similarity");
        eprintln!("recovered {link:?}");
        assert!(
            (link.delta[0] - t[0]).abs() < 0.3 && (link.delta[1] - t[1]).abs() < 0.3,
            "delta {:?} vs {t:?}",
            link.delta
        );
        assert!(
            (link.rotation_rad.to_degrees() - rot_deg).abs() < 0.05,
            "rotation {} deg vs {rot_deg}",
            link.rotation_rad.to_degrees()
        );
        assert!((link.scale - scale).abs() < 0.002, "scale {}", link.scale);
        assert!(link.inliers >= MIN_INLIERS * 4, "{} inliers", link.inliers);
        Ok(())
    }

    #[test]
    fn a_prediction_far_from_the_truth_gates_every_match_out() -> Result<(), Error> {
        let (w, h) = (336, 256);
        let a = render(w, h, [0.0, 0.0], 0.0, 1.0, 1.0);
        let b = render(w, h, [60.0, 0.0], 0.0, 1.0, 1.0);
        let fa = detect(&stretch(&a, w, h)?)?;
        let fb = detect(&stretch(&b, w, h)?)?;
        assert!(match_pair(&fa, &fb, w, h, [60.0, 0.0], 8.0)?.is_some());
        assert!(match_pair(&fa, &fb, w, h, [100.0, 0.0], 8.0)?.is_none());
        Ok(())
    }
}
