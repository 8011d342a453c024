//! Thermal row stitching: one video of a row in, one float panorama and the
//! transform of every frame out.
//!
//! # Method
//! 1. **Streaming decode** ([`crate::video::FrameReader`]). Every 2nd frame
//!    (and the last) is kept as a small box-downsampled copy (about 112 px
//!    wide); every `candidate_every`-th frame is also kept at full resolution
//!    (within a memory budget). The run's flat field is accumulated on the fly.
//! 2. **Chained motion**: sub-pixel phase correlation of the small frames after
//!    subtracting the flat field (fixed-pattern noise would otherwise pull
//!    every estimate to zero); phase correlation ignores the AGC's global gain
//!    and offset. A rough pass between every 8th frame picks *anchor* frames
//!    about 0.08 widths apart, and every small frame is measured against the
//!    anchor before it (anchors against each other), so the bias of tiny
//!    sub-pixel shifts does not add up frame by frame; weak estimates fall back
//!    to the rough motion (the motion model: a steady along-row translation);
//!    frames without a small copy are interpolated.
//! 3. **Keyframes** are chosen among the full-resolution frames every
//!    `keyframe_step_frac` of the frame width of chained motion. Each keyframe is
//!    linked to the next `link_span` keyframes (adjacent and non-adjacent
//!    links) by full-resolution phase correlation on the predicted overlap;
//!    links that disagree with the prediction are rejected. The shifts of the
//!    overlap's left/right and top/bottom halves give the link's in-plane
//!    rotation. With [`StitchConfig::feature_links`] each link is also
//!    measured by ORB features on the contrast-stretched keyframes and a
//!    RANSAC similarity ([`features`]); the feature link is used when it
//!    agrees with phase correlation (or phase correlation failed), phase
//!    correlation is the fallback, and a disagreement is decided by inlier
//!    support against the correlation peak ([`StitchResult::link_sources`]
//!    counts each case).
//! 4. **Global refinement**: least squares over the keyframe graph
//!    ([`graph`]) for the keyframe rotations (mean zero), then for the
//!    positions (link shifts moved from the overlap centre to the frame
//!    centres and turned by the roll), each with one robust re-solve without
//!    links whose residual is large.
//! 5. **Every frame** gets its transform: the chained motion between two
//!    keyframes, corrected linearly to meet the refined keyframe positions; the
//!    rotation linear between keyframes.
//! 6. **Gain compensation**: the AGC is modelled as an affine grey-level
//!    change between overlapping frames, fitted on their overlap without
//!    clipped pixels, chained from the first frame (the panorama's units are
//!    the first frame's grey levels).
//! 7. **Compositing** from a subset of frames (one every `composite_step_frac`
//!    of the width), each rotated about its centre: feathered weighted mean,
//!    after removing the along-row fixed pattern
//!    ([`crate::preprocess::FlatField::along_row_pattern`]).
//! 8. **Orientation**: panorama x grows with row position; when the canopy
//!    runs the other way through the image the panorama is mirrored (and the
//!    frame transforms with it).
//!
//! The frame model is a rotation about the frame centre plus a translation
//! (gimbal roll of a degree turns the frame edge by ~3 px, which the
//! registration between runs would otherwise see as misalignment);
//! `to_panorama` is written as a full 3x3 homography so that a richer model
//! can replace it without a format change.

mod composite;
pub mod features;
pub mod graph;

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use crate::Error;
use crate::correlate::phase_shift;
use crate::panorama::Panorama;
use crate::preprocess::{FlatField, GreyMap, box_downsample, centred, fit_grey_map, unclipped};
use crate::video::{FrameReader, GrayFrame};
use composite::FramePose;
pub use orchard_formats::Direction;

/// Progress callback: `(frames_done, frames_total)`; `frames_total` is 0 when the
/// container does not announce its frame count.
pub type Progress<'a> = &'a (dyn Fn(u64, u64) + Sync);

/// A progress callback that does nothing.
pub fn no_progress(_done: u64, _total: u64) {}

/// Settings of [`stitch_video`].
#[derive(Debug, Clone, PartialEq)]
pub struct StitchConfig {
    /// Flight direction: the panorama's x grows with row position. By default `Forward`
    /// (row position grows as the video plays).
    pub direction: Direction,
    /// Width of the small frames used for chained motion, pixels. By default 112.
    pub motion_width_px: usize,
    /// Keyframe spacing as a fraction of the frame width. By default 0.2.
    pub keyframe_step_frac: f64,
    /// Each keyframe is linked to this many following keyframes. By default 3.
    pub link_span: usize,
    /// Spacing of the frames composited, as a fraction of the frame width. By default 1/16.
    pub composite_step_frac: f64,
    /// Memory for full-resolution frames, bytes. By default 256 MiB.
    pub full_frame_budget_bytes: usize,
    /// Keep at least every this many frames at full resolution. By default 4.
    pub candidate_every: usize,
    /// Smallest frame accepted, pixels (each side). By default 32.
    pub min_frame_px: usize,
    /// Frame size the video must have, when set (e.g. from a manifest). By default `None`.
    pub expect_size: Option<[usize; 2]>,
    /// Register keyframe links by ORB features and a RANSAC similarity
    /// ([`features`]), with phase correlation as the fallback and the check.
    /// By default `false`: on the rendered 300 ft row it was slower (4.9x
    /// instead of 2.3x decode-only) and drifted slightly more (pipeline/README.md).
    pub feature_links: bool,
    /// Give every frame an in-plane rotation (gimbal roll), measured on the
    /// keyframe links and solved over the keyframe graph. By default `true`;
    /// `false` keeps the translation-only model.
    pub rotation: bool,
}

impl Default for StitchConfig {
    fn default() -> Self {
        Self {
            direction: Direction::Forward,
            motion_width_px: 112,
            keyframe_step_frac: 0.2,
            link_span: 3,
            composite_step_frac: 1.0 / 16.0,
            full_frame_budget_bytes: 256 << 20,
            candidate_every: 4,
            min_frame_px: 32,
            expect_size: None,
            feature_links: false,
            rotation: true,
        }
    }
}

impl StitchConfig {
    fn validate(&self) -> Result<(), Error> {
        let bad = |name: &'static str, reason: String| Err(Error::InvalidConfig { name, reason });
        if self.motion_width_px < 16 {
            return bad("motion_width_px", format!("{} < 16", self.motion_width_px));
        }
        if !(self.keyframe_step_frac > 0.0 && self.keyframe_step_frac <= 0.5) {
            return bad(
                "keyframe_step_frac",
                format!("{} not in (0, 0.5]", self.keyframe_step_frac),
            );
        }
        if !(self.composite_step_frac > 0.0 && self.composite_step_frac <= 0.5) {
            return bad(
                "composite_step_frac",
                format!("{} not in (0, 0.5]", self.composite_step_frac),
            );
        }
        if self.link_span == 0 || self.candidate_every == 0 {
            return bad("link_span/candidate_every", "must be at least 1".into());
        }
        Ok(())
    }
}

/// Where one decoded frame lands in the panorama.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    /// Index among the decoded frames.
    pub index: usize,
    /// Presentation time, seconds since the first frame.
    #[serde(rename = "t")]
    pub t_s: f64,
    /// Whether the frame was a keyframe of the global refinement.
    pub keyframe: bool,
    /// Row-major 3x3 homography from frame pixel `(x, y)` to panorama pixel;
    /// `None` when the frame could not be placed.
    pub to_panorama: Option<[f64; 9]>,
}

impl FrameTransform {
    /// Maps a frame pixel to panorama coordinates.
    pub fn map(&self, x: f64, y: f64) -> Option<[f64; 2]> {
        let h = self.to_panorama?;
        let wz = h[6] * x + h[7] * y + h[8];
        Some([
            (h[0] * x + h[1] * y + h[2]) / wz,
            (h[3] * x + h[4] * y + h[5]) / wz,
        ])
    }
}

/// What [`stitch_video`] found.
#[derive(Debug, Clone)]
pub struct StitchResult {
    /// The video stitched.
    pub video: PathBuf,
    /// Frame width, pixels.
    pub width: usize,
    /// Frame height, pixels.
    pub height: usize,
    /// Frames per second of the video.
    pub fps: f64,
    /// The float panorama (gain-compensated grey units, NaN uncovered).
    pub panorama: Panorama,
    /// One entry per decoded frame, in order.
    pub frames: Vec<FrameTransform>,
    /// Whether the panorama was mirrored so that x grows with row position.
    pub mirrored: bool,
    /// Number of keyframes.
    pub keyframes: usize,
    /// Number of frames composited.
    pub composited: usize,
    /// Median and maximum residual of the accepted keyframe links after the
    /// global refinement, pixels (a consistency check of the registration).
    pub link_residual_px: [f64; 2],
    /// Links rejected (prediction mismatch, weak peak or graph outliers).
    pub rejected_links: usize,
    /// How the keyframe links were measured (before the graph's outlier rejection).
    pub link_sources: LinkSources,
    /// In-plane rotation measured on each keyframe link: `(frame a, frame b,
    /// degrees of b relative to a)`, from the feature fit when the features
    /// gave the link, else from the overlap halves' phase correlation. The
    /// frame rotations in `frames` are solved from these.
    pub link_rotations_deg: Vec<(usize, usize, f64)>,
    /// Problems met (lost frames, rejected links, weak motion estimates).
    pub warnings: Vec<String>,
}

impl StitchResult {
    /// Panorama x of the first frame's image centre (anchors [`crate::geometry::RowGeometry`]).
    pub fn first_centre_x_px(&self) -> f64 {
        self.frame_centre(0).map_or(0.0, |c| c[0])
    }

    /// Panorama position of frame `index`'s image centre.
    pub fn frame_centre(&self, index: usize) -> Option<[f64; 2]> {
        let c = (
            (self.width as f64 - 1.0) / 2.0,
            (self.height as f64 - 1.0) / 2.0,
        );
        self.frames.get(index)?.map(c.0, c.1)
    }

    /// The `frames.json` document of FORMATS.md section 4.
    pub fn frames_json(&self, ft_per_px: Option<f64>) -> serde_json::Value {
        serde_json::json!({
            "video": self.video.display().to_string(),
            "width": self.width,
            "height": self.height,
            "fps": self.fps,
            "panorama_size": [self.panorama.width, self.panorama.height],
            "ft_per_px": ft_per_px,
            "mirrored": self.mirrored,
            "keyframes": self.keyframes,
            "link_sources": self.link_sources,
            "frames": self.frames,
            "warnings": self.warnings,
        })
    }

    /// Writes `frames.json`.
    ///
    /// # Errors
    /// [`Error::Json`] or [`Error::Io`].
    pub fn write_frames_json(
        &self,
        path: impl AsRef<Path>,
        ft_per_px: Option<f64>,
    ) -> Result<(), Error> {
        let text = serde_json::to_string_pretty(&self.frames_json(ft_per_px))?;
        std::fs::write(path, text)?;
        Ok(())
    }
}

/// Minimum phase-correlation peak for a small-frame motion estimate.
const MIN_CHAIN_RESPONSE: f64 = 0.03;
/// Largest plausible motion between consecutive frames, fraction of the width.
const MAX_STEP_FRAC: f64 = 0.2;
/// Motion is measured on every this many frames (and the last); frames in
/// between are interpolated. Keep it a divisor of the default `candidate_every`.
const MOTION_STRIDE: usize = 2;
/// The rough motion that picks the anchors is measured between every this
/// many motion frames.
const ROUGH_STRIDE: usize = 4;
/// Spacing of the anchor frames of the chained motion, fraction of the width.
const ANCHOR_STEP_FRAC: f64 = 0.08;
/// Longest run of frames measured against one anchor (a hovering drone).
const ANCHOR_MAX_GAP: usize = 90;
/// Largest plausible motion between a frame and its anchor, fraction of the width.
const MAX_ANCHORED_STEP_FRAC: f64 = 0.3;
/// Half window of the median that replaces a rejected motion estimate, frames.
const MOTION_MEDIAN_HALF: usize = 7;
/// Minimum phase-correlation peak for a keyframe link.
const MIN_LINK_RESPONSE: f64 = 0.02;
/// A keyframe link may correct the chained prediction by at most this, pixels
/// (plus a share of the chained distance, see `LINK_TOLERANCE_FRAC`).
const LINK_TOLERANCE_PX: f64 = 4.0;
/// Share of the chained distance a link may correct.
const LINK_TOLERANCE_FRAC: f64 = 0.3;
/// Smallest overlap of a link, fraction of the frame width.
const MIN_LINK_OVERLAP_FRAC: f64 = 0.35;
/// Weight of the chained motion between consecutive keyframes (keeps the graph connected).
const CHAIN_LINK_WEIGHT: f64 = 0.02;
/// Links with a residual above this after the first solve are dropped, pixels.
const MAX_LINK_RESIDUAL_PX: f64 = 1.5;
/// Radius of the blur whose removal leaves the fine fixed pattern, small-frame pixels.
const SMALL_FLAT_BLUR_PX: usize = 4;
/// Runs longer than this many frame widths use the along-row flat field for compositing.
const LONG_RUN_WIDTHS: f64 = 8.0;
/// Largest plausible rotation between two keyframes, radians (3 degrees).
const MAX_LINK_ROTATION_RAD: f64 = 0.052;
/// Weight of "no rotation change" between consecutive keyframes, against 1 for a measured link.
const CHAIN_ROTATION_WEIGHT: f64 = 0.02;
/// Rotation links off the solved rotations by more than this are dropped, radians (0.3 degrees).
const MAX_ROTATION_RESIDUAL_RAD: f64 = 0.005;
/// Sampling step of the grey-level fit on overlaps, pixels.
const GREY_SAMPLE_STEP: usize = 2;

/// Feature and phase-correlation links agreeing within this are the same, pixels.
const FEATURE_PHASE_AGREE_PX: f64 = 2.0;
/// A feature link with this many inliers beats a disagreeing weak phase peak.
const STRONG_FEATURE_INLIERS: usize = 40;
/// A phase-correlation peak at least this strong is kept over disagreeing features.
const STRONG_PHASE_RESPONSE: f64 = 0.15;
/// Inliers giving a feature link full weight in the graph.
const FULL_WEIGHT_INLIERS: f64 = 100.0;

/// Which registration gave a keyframe link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LinkSource {
    /// No usable measurement.
    None,
    /// Phase correlation only (no feature fit).
    Phase,
    /// Features (agreeing with phase correlation, or without it).
    Feature,
    /// Features and phase correlation disagree; the features won.
    DisagreeFeature,
    /// Features and phase correlation disagree; phase correlation won.
    DisagreePhase,
}

/// How the keyframe links were measured (see [`StitchConfig::feature_links`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LinkSources {
    /// Links from features (agreeing with phase correlation or without it).
    pub feature: usize,
    /// Links from phase correlation alone (the feature fit failed).
    pub phase: usize,
    /// Disagreements decided for the features.
    pub disagree_feature: usize,
    /// Disagreements decided for phase correlation.
    pub disagree_phase: usize,
}

/// A keyframe link as measured.
#[derive(Debug, Clone, Copy)]
struct MeasuredLink {
    /// The translation link, `None` when no measurement passed.
    link: Option<graph::Link>,
    /// Which registration gave it.
    source: LinkSource,
    /// Rotation of the later keyframe relative to the earlier one, radians.
    rotation_rad: Option<f64>,
    /// Where in the earlier keyframe the translation was measured (its
    /// overlap's centre); `None` for a link between the frame centres.
    centre_a: Option<[f64; 2]>,
}

/// Keyframe rotations (radians, mean zero) from the links' relative
/// rotations by least squares over the keyframe graph, with weak "no change"
/// links between consecutive keyframes and one robust re-solve.
fn solve_rotations(nk: usize, measured: &[MeasuredLink]) -> Vec<f64> {
    let links: Vec<graph::Link> = measured
        .iter()
        .filter_map(|m| {
            let (l, r) = (m.link?, m.rotation_rad?);
            Some(graph::Link {
                delta: [r, 0.0],
                weight: 1.0,
                ..l
            })
        })
        .collect();
    let chain: Vec<graph::Link> = (1..nk)
        .map(|b| graph::Link {
            from: b - 1,
            to: b,
            delta: [0.0, 0.0],
            weight: CHAIN_ROTATION_WEIGHT,
        })
        .collect();
    let init = vec![[0.0; 2]; nk];
    let (rot, _) = graph::solve_robust(nk, links, &chain, &init, MAX_ROTATION_RESIDUAL_RAD);
    let mean = rot.iter().map(|r| r[0]).sum::<f64>() / nk.max(1) as f64;
    rot.iter().map(|r| r[0] - mean).collect()
}

/// Graph weight of a feature link, from its inlier support.
fn feature_weight(f: &features::FeatureLink) -> f64 {
    (f.inliers as f64 / FULL_WEIGHT_INLIERS).clamp(0.05, 1.0)
}

/// Decides a keyframe link from its phase-correlation measurement
/// `(delta, peak)` and its feature fit: `(delta, graph weight, source)`.
/// Features are used when they agree with phase correlation or it failed;
/// phase correlation is the fallback; a disagreement goes to the features only
/// with strong inlier support against a weak correlation peak.
fn choose_link(
    phase: Option<([f64; 2], f64)>,
    feature: Option<features::FeatureLink>,
) -> Option<([f64; 2], f64, LinkSource)> {
    Some(match (phase, feature) {
        (None, None) => return None,
        (Some((m, resp)), None) => (m, resp.clamp(0.05, 1.0), LinkSource::Phase),
        (None, Some(f)) => (f.delta, feature_weight(&f), LinkSource::Feature),
        (Some((m, resp)), Some(f)) => {
            let gap = (m[0] - f.delta[0]).hypot(m[1] - f.delta[1]);
            if gap <= FEATURE_PHASE_AGREE_PX {
                (f.delta, feature_weight(&f), LinkSource::Feature)
            } else if f.inliers >= STRONG_FEATURE_INLIERS && resp < STRONG_PHASE_RESPONSE {
                (f.delta, feature_weight(&f), LinkSource::DisagreeFeature)
            } else {
                (m, resp.clamp(0.05, 1.0), LinkSource::DisagreePhase)
            }
        }
    })
}

/// Stitches one row video into a panorama.
///
/// # Arguments
/// * `path` - the video.
/// * `config` - settings; `StitchConfig::default()` suits FLIR Vue Pro R row videos.
/// * `progress` - called with `(frames decoded, frames announced)`.
///
/// # Errors
/// Video errors ([`Error::VideoOpen`], [`Error::NoFrames`], ...), [`Error::BadVideo`]
/// for frames too small or of an unexpected size, [`Error::InvalidConfig`].
///
/// # Example
/// ```no_run
/// use orchard_pipeline::stitch::{stitch_video, StitchConfig, no_progress};
/// let result = stitch_video("A-inspection.mp4", &StitchConfig::default(), &no_progress)?;
/// result.panorama.write_tiff("panorama.tiff")?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn stitch_video(
    path: impl AsRef<Path>,
    config: &StitchConfig,
    progress: Progress<'_>,
) -> Result<StitchResult, Error> {
    config.validate()?;
    let path = path.as_ref();
    let mut reader = FrameReader::open(path)?;
    let (w, h) = (reader.width(), reader.height());
    if w < config.min_frame_px || h < config.min_frame_px {
        return Err(Error::BadVideo {
            path: path.to_path_buf(),
            reason: format!(
                "frames are {w}x{h}, at least {0}x{0} needed",
                config.min_frame_px
            ),
        });
    }
    if let Some([ew, eh]) = config.expect_size
        && (ew, eh) != (w, h)
    {
        return Err(Error::BadVideo {
            path: path.to_path_buf(),
            reason: format!("frames are {w}x{h}, expected {ew}x{eh}"),
        });
    }
    let decoded = decode(&mut reader, config, progress)?;
    let mut warnings: Vec<String> = reader.warnings().to_vec();
    let mut result = stitch_decoded(path, &decoded, config, &mut warnings)?;
    result.fps = reader.fps();
    result.warnings = warnings;
    Ok(result)
}

/// Everything kept from the streaming pass.
struct Decoded {
    w: usize,
    h: usize,
    factor: usize,
    sw: usize,
    sh: usize,
    /// Presentation time of every decoded frame (its length is the frame count).
    times: Vec<f64>,
    /// Small copies of the motion frames: every `MOTION_STRIDE`-th frame and the last.
    small: Vec<(usize, Vec<u8>)>,
    small_flat: Vec<f32>,
    /// Full-resolution frames by index, sorted.
    full: Vec<(usize, Vec<u8>)>,
}

fn decode(
    reader: &mut FrameReader,
    config: &StitchConfig,
    progress: Progress<'_>,
) -> Result<Decoded, Error> {
    let (w, h) = (reader.width(), reader.height());
    let factor = (w / config.motion_width_px).max(1);
    let (sw, sh) = (w / factor, h / factor);
    let total = reader.frame_count().unwrap_or(0);
    let frame_bytes = w * h;
    let mut every = config.candidate_every;
    if total > 0 {
        let need = total as usize * frame_bytes;
        every = every.max(need.div_ceil(config.full_frame_budget_bytes.max(1)));
    }
    let mut small = Vec::with_capacity((total as usize).div_ceil(MOTION_STRIDE) + 1);
    let mut times = Vec::with_capacity(total as usize);
    let mut flat = FlatField::new(sw, sh);
    let mut full: Vec<(usize, Vec<u8>)> = Vec::new();
    let mut frame = GrayFrame {
        index: 0,
        t_s: 0.0,
        width: w,
        height: h,
        data: Vec::new(),
    };
    // The latest frame when `full` does not hold it (so the last frame of the
    // video is always at hand).
    let mut last: Option<(usize, Vec<u8>)> = None;
    while reader.next_frame_into(&mut frame)? {
        if frame.index.is_multiple_of(MOTION_STRIDE) {
            let (s, _, _) = box_downsample(&frame.data, w, h, factor);
            flat.add(&centred(&s));
            small.push((frame.index, s));
        }
        times.push(frame.t_s);
        if frame.index.is_multiple_of(every) {
            full.push((frame.index, frame.data.clone()));
            last = None;
            if full.len() * frame_bytes > config.full_frame_budget_bytes {
                // Unknown length and over budget: keep every other candidate.
                every *= 2;
                full.retain(|(i, _)| i % every == 0);
                if full.last().map(|f| f.0) != Some(frame.index) {
                    last = Some((frame.index, frame.data.clone()));
                }
            }
        } else {
            match &mut last {
                Some((i, buf)) => {
                    *i = frame.index;
                    buf.copy_from_slice(&frame.data);
                }
                None => last = Some((frame.index, frame.data.clone())),
            }
        }
        if frame.index.is_multiple_of(16) {
            progress(frame.index as u64 + 1, total);
        }
    }
    progress(times.len() as u64, total.max(times.len() as u64));
    // The last frame always gets its own motion estimate and is kept at full
    // resolution (coverage of the row's end).
    if let Some((i, data)) = last.as_ref().or(full.last())
        && !i.is_multiple_of(MOTION_STRIDE)
    {
        let (s, _, _) = box_downsample(data, w, h, factor);
        flat.add(&centred(&s));
        small.push((*i, s));
    }
    if let Some(l) = last {
        full.push(l);
    }
    Ok(Decoded {
        w,
        h,
        factor,
        sw,
        sh,
        times,
        small,
        small_flat: flat.fine_pattern(SMALL_FLAT_BLUR_PX),
        full,
    })
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let m = v.len() / 2;
    let (_, x, _) = v.select_nth_unstable_by(m, f64::total_cmp);
    *x
}

/// Motion between consecutive small frames, in full-resolution pixels of
/// content displacement (`d[i]`: content moves by `d[i]` from frame i-1 to i; `d[0] = 0`).
///
/// Consecutive frames of a slow flight move by a third of a small-frame pixel,
/// where phase correlation's sub-pixel estimate is biased toward zero; chained
/// over a row that bias shrank the travel by up to 25 % on rendered flights.
/// So consecutive estimates only give a rough chain that picks *anchor* frames
/// about `ANCHOR_STEP_FRAC` of the width apart, and every frame is measured
/// against the anchor before it (each anchor against the previous anchor):
/// the estimate errors no longer add up frame by frame.
fn chained_motion(d: &Decoded, warnings: &mut Vec<String>) -> Result<Vec<[f64; 2]>, Error> {
    let n = d.times.len();
    let m = d.small.len(); // motion frames
    let prep = |k: usize| -> Vec<f32> {
        let mut s = centred(&d.small[k].1);
        for (v, f) in s.iter_mut().zip(&d.small_flat) {
            *v -= f;
        }
        s
    };
    let prepped: Vec<Vec<f32>> = (0..m).into_par_iter().map(prep).collect();
    let measure = |a: usize, b: usize, max_step: f64| -> Result<Option<[f64; 2]>, Error> {
        let s = phase_shift(&prepped[a], &prepped[b], d.sw, d.sh)?;
        let max_step = max_step * d.sw as f64;
        if s.response < MIN_CHAIN_RESPONSE || s.dx.abs() > max_step || s.dy.abs() > max_step {
            return Ok(None);
        }
        Ok(Some([s.dx * d.factor as f64, s.dy * d.factor as f64]))
    };
    // 1. Rough motion between every `ROUGH_STRIDE`-th motion frame (weak
    //    estimates replaced by the local median), spread evenly over the
    //    motion frames in between: it only picks the anchors and fills in for
    //    a weak anchored estimate.
    let samples: Vec<usize> = (0..m)
        .step_by(ROUGH_STRIDE)
        .chain((m > 1 && !(m - 1).is_multiple_of(ROUGH_STRIDE)).then_some(m - 1))
        .collect();
    let est: Vec<Option<[f64; 2]>> = (1..samples.len())
        .into_par_iter()
        .map(|j| measure(samples[j - 1], samples[j], MAX_STEP_FRAC))
        .collect::<Result<_, _>>()?;
    let ns = samples.len();
    // Motion per motion frame of each sample span.
    let per: Vec<Option<[f64; 2]>> = est
        .iter()
        .enumerate()
        .map(|(j, e)| {
            let span = (samples[j + 1] - samples[j]) as f64;
            e.map(|v| [v[0] / span, v[1] / span])
        })
        .collect();
    let mut rough = vec![[0.0; 2]; m];
    for j in 1..ns {
        let v = match per[j - 1] {
            Some(v) => v,
            None => {
                let lo = (j - 1).saturating_sub(MOTION_MEDIAN_HALF);
                let hi = (j - 1 + MOTION_MEDIAN_HALF + 1).min(ns - 1);
                let good: Vec<[f64; 2]> = per[lo..hi].iter().flatten().copied().collect();
                let mut xs: Vec<f64> = good.iter().map(|g| g[0]).collect();
                let mut ys: Vec<f64> = good.iter().map(|g| g[1]).collect();
                [median(&mut xs), median(&mut ys)]
            }
        };
        for r in rough
            .iter_mut()
            .take(samples[j] + 1)
            .skip(samples[j - 1] + 1)
        {
            *r = v;
        }
    }
    // 2. Anchors along the rough chain.
    let step_px = ANCHOR_STEP_FRAC * d.w as f64;
    let mut anchor_of = vec![0usize; m]; // the anchor motion frame k is measured against
    let mut anchor = 0usize;
    let mut travel = [0.0f64; 2];
    for k in 1..m {
        anchor_of[k] = anchor;
        travel[0] += rough[k][0];
        travel[1] += rough[k][1];
        if travel[0].hypot(travel[1]) >= step_px
            || d.small[k].0 - d.small[anchor].0 >= ANCHOR_MAX_GAP
        {
            anchor = k;
            travel = [0.0; 2];
        }
    }
    // 3. Every motion frame against its anchor.
    let anchored: Vec<Option<[f64; 2]>> = (1..m)
        .into_par_iter()
        .map(|k| measure(anchor_of[k], k, MAX_ANCHORED_STEP_FRAC))
        .collect::<Result<_, _>>()?;
    // 4. Content positions: anchors chain on each other; frames hang off their anchor.
    let mut content = vec![[0.0f64; 2]; m];
    let mut bad = 0usize;
    for k in 1..m {
        let a = anchor_of[k];
        content[k] = match anchored[k - 1] {
            Some(v) => [content[a][0] + v[0], content[a][1] + v[1]],
            None => {
                bad += 1;
                [
                    content[k - 1][0] + rough[k][0],
                    content[k - 1][1] + rough[k][1],
                ]
            }
        };
    }
    if bad > 0 {
        warnings.push(format!(
            "{bad} of {} frame motion estimates were weak and replaced by the frame-to-frame motion",
            m.saturating_sub(1)
        ));
    }
    // 5. Every frame: linear between the motion frames around it.
    let mut all = vec![[0.0f64; 2]; n];
    for k in 1..m {
        let (i0, i1) = (d.small[k - 1].0, d.small[k].0);
        for (i, p) in all.iter_mut().enumerate().take(i1 + 1).skip(i0) {
            let t = (i - i0) as f64 / (i1 - i0) as f64;
            *p = [
                content[k - 1][0] + t * (content[k][0] - content[k - 1][0]),
                content[k - 1][1] + t * (content[k][1] - content[k - 1][1]),
            ];
        }
    }
    let mut out = vec![[0.0; 2]; n];
    for i in 1..n {
        out[i] = [all[i][0] - all[i - 1][0], all[i][1] - all[i - 1][1]];
    }
    Ok(out)
}

/// Full-resolution centred frame minus the fine flat field.
fn prep_full(data: &[u8], flat: &[f32]) -> Vec<f32> {
    let mut s = centred(data);
    for (v, f) in s.iter_mut().zip(flat) {
        *v -= f;
    }
    s
}

/// A keyframe link measured by phase correlation.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PhaseLink {
    /// `pos[b] - pos[a]` at the overlap's centre, full-resolution pixels.
    delta: [f64; 2],
    /// Correlation peak of the whole overlap.
    response: f64,
    /// Overlap centre in frame a's pixels.
    centre_a: [f64; 2],
    /// In-plane rotation of frame b relative to frame a, radians, from the
    /// shifts of the overlap's halves; `None` when a half has no clear peak.
    rotation_rad: Option<f64>,
}

/// Measures `pos[b] - pos[a]` (frame placement, full-res pixels) given the
/// prediction, by phase correlation of the predicted overlap, and the relative
/// rotation from the overlap's left/right and top/bottom halves. `None` when
/// the overlap is too small or the peak is weak.
fn measure_link(
    a: &[f32],
    b: &[f32],
    w: usize,
    h: usize,
    pred: [f64; 2],
) -> Result<Option<PhaseLink>, Error> {
    let (sx, sy) = (pred[0].round() as isize, pred[1].round() as isize);
    let ow = w as isize - sx.abs();
    let oh = h as isize - sy.abs();
    if (ow as f64) < MIN_LINK_OVERLAP_FRAC * w as f64 || oh < (h as isize) / 2 {
        return Ok(None);
    }
    let (ow, oh) = (ow as usize, oh as usize);
    // Frame a pixel x shows the point frame b shows at x - pred.
    let (ax0, bx0) = if sx >= 0 {
        (sx as usize, 0)
    } else {
        (0, (-sx) as usize)
    };
    let (ay0, by0) = if sy >= 0 {
        (sy as usize, 0)
    } else {
        (0, (-sy) as usize)
    };
    // Sub-rectangle (x, y, width, height) of the overlap, in both frames.
    let crop = |src: &[f32], x0: usize, y0: usize, r: [usize; 4]| -> Vec<f32> {
        let mut out = Vec::with_capacity(r[2] * r[3]);
        for y in y0 + r[1]..y0 + r[1] + r[3] {
            out.extend_from_slice(&src[y * w + x0 + r[0]..y * w + x0 + r[0] + r[2]]);
        }
        out
    };
    let shift = |r: [usize; 4]| -> Result<crate::correlate::Shift, Error> {
        phase_shift(&crop(a, ax0, ay0, r), &crop(b, bx0, by0, r), r[2], r[3])
    };
    let s = shift([0, 0, ow, oh])?;
    if s.response < MIN_LINK_RESPONSE {
        return Ok(None);
    }
    // Halves: t(p) = t0 + phi J (p - c) for a small rotation phi (J = [[0, -1], [1, 0]]),
    // so the right half's dy exceeds the left's by phi * dx_sep, and the
    // bottom half's dx falls short of the top's by phi * dy_sep.
    let (hw, hh) = (ow / 2, oh / 2);
    let halves = [
        shift([0, 0, hw, oh])?,
        shift([ow - hw, 0, hw, oh])?,
        shift([0, 0, ow, hh])?,
        shift([0, oh - hh, ow, hh])?,
    ];
    let rotation_rad = if halves.iter().all(|q| q.response >= MIN_LINK_RESPONSE) {
        // Shifts are of content (b = a moved by s), the link is -s: t = -s.
        let (sep_x, sep_y) = ((ow - hw) as f64, (oh - hh) as f64);
        let d_lr = -(halves[1].dy - halves[0].dy); // phi * sep_x
        let d_tb = -(halves[3].dx - halves[2].dx); // -phi * sep_y
        let phi = (sep_x * d_lr - sep_y * d_tb) / (sep_x * sep_x + sep_y * sep_y);
        (phi.abs() <= MAX_LINK_ROTATION_RAD).then_some(phi)
    } else {
        None
    };
    Ok(Some(PhaseLink {
        delta: [sx as f64 - s.dx, sy as f64 - s.dy],
        response: s.response,
        centre_a: [ax0 as f64 + ow as f64 / 2.0, ay0 as f64 + oh as f64 / 2.0],
        rotation_rad,
    }))
}

fn stitch_decoded(
    path: &Path,
    d: &Decoded,
    config: &StitchConfig,
    warnings: &mut Vec<String>,
) -> Result<StitchResult, Error> {
    let (w, h) = (d.w, d.h);
    let n = d.times.len();
    // 2. Chained motion -> chained placement c[i] (placement = -content motion).
    let motion = chained_motion(d, warnings)?;
    let mut chain = vec![[0.0f64; 2]; n];
    for i in 1..n {
        chain[i] = [
            chain[i - 1][0] - motion[i][0],
            chain[i - 1][1] - motion[i][1],
        ];
    }
    // Full-resolution flat field from the kept frames.
    let mut flat_full = FlatField::new(w, h);
    for (_, f) in &d.full {
        flat_full.add(&centred(f));
    }
    let flat_mean = flat_full.fine_pattern(SMALL_FLAT_BLUR_PX * d.factor);
    // 3. Keyframes among the full-resolution frames.
    let step = config.keyframe_step_frac * w as f64;
    let mut keys: Vec<usize> = Vec::new(); // positions in d.full
    for (k, (i, _)) in d.full.iter().enumerate() {
        match keys.last() {
            None => keys.push(k),
            Some(&last) => {
                let j = d.full[last].0;
                let dist = (chain[*i][0] - chain[j][0]).hypot(chain[*i][1] - chain[j][1]);
                if dist >= step || k + 1 == d.full.len() {
                    keys.push(k);
                }
            }
        }
    }
    let key_frames: Vec<usize> = keys.iter().map(|&k| d.full[k].0).collect();
    let nk = keys.len();
    let prepped: Vec<Vec<f32>> = keys
        .par_iter()
        .map(|&k| prep_full(&d.full[k].1, &flat_mean))
        .collect();
    // Links.
    let pairs: Vec<(usize, usize)> = (0..nk)
        .flat_map(|a| ((a + 1)..(a + 1 + config.link_span).min(nk)).map(move |b| (a, b)))
        .collect();
    // Features of the stretched keyframes (only when the feature path is on).
    let feats: Vec<Option<features::Features>> = if config.feature_links {
        prepped
            .par_iter()
            .map(|p| -> Result<_, Error> {
                Ok(Some(features::detect(&features::stretch(p, w, h)?)?))
            })
            .collect::<Result<_, _>>()?
    } else {
        (0..nk).map(|_| None).collect()
    };
    let measured: Vec<MeasuredLink> = pairs
        .par_iter()
        .map(|&(a, b)| -> Result<MeasuredLink, Error> {
            let (ia, ib) = (key_frames[a], key_frames[b]);
            let pred = [chain[ib][0] - chain[ia][0], chain[ib][1] - chain[ia][1]];
            let tol = LINK_TOLERANCE_PX + LINK_TOLERANCE_FRAC * pred[0].hypot(pred[1]);
            let phase = measure_link(&prepped[a], &prepped[b], w, h, pred)?
                .filter(|p| (p.delta[0] - pred[0]).hypot(p.delta[1] - pred[1]) <= tol);
            let feature = match (&feats[a], &feats[b]) {
                (Some(fa), Some(fb)) => features::match_pair(fa, fb, w, h, pred, tol)?,
                _ => None,
            };
            let none = MeasuredLink {
                link: None,
                source: LinkSource::None,
                rotation_rad: None,
                centre_a: None,
            };
            let Some((delta, weight, source)) =
                choose_link(phase.map(|p| (p.delta, p.response)), feature)
            else {
                return Ok(none);
            };
            // Feature deltas are between frame centres already; phase
            // correlation measures the overlap's centre.
            let by_features = matches!(source, LinkSource::Feature | LinkSource::DisagreeFeature);
            let (rotation_rad, centre_a) = match (by_features, feature, phase) {
                (true, Some(f), _) => (Some(f.rotation_rad), None),
                (_, _, Some(p)) => (p.rotation_rad, Some(p.centre_a)),
                _ => (None, None),
            };
            Ok(MeasuredLink {
                link: Some(graph::Link {
                    from: a,
                    to: b,
                    delta,
                    weight,
                }),
                source,
                rotation_rad,
                centre_a,
            })
        })
        .collect::<Result<_, _>>()?;
    let link_rotations_deg: Vec<(usize, usize, f64)> = pairs
        .iter()
        .zip(&measured)
        .filter_map(|(&(a, b), m)| {
            m.rotation_rad
                .map(|r| (key_frames[a], key_frames[b], r.to_degrees()))
        })
        .collect();
    // Keyframe rotations from the rotation links (least squares over the same
    // graph, "no change" as a weak chain link, mean rotation zero: the row's
    // average roll is not observable and a level camera is the expectation).
    let key_rot: Vec<f64> = if config.rotation {
        solve_rotations(nk, &measured)
    } else {
        vec![0.0; nk]
    };
    // Links between frame centres in panorama axes. With frame poses
    // P = c + R(theta) (p - c0), phase correlation at the overlap's centre q_a
    // measures t = R(-theta_b) dc + phi J (q_a - c0) (phi = theta_b - theta_a,
    // J = [[0, -1], [1, 0]]), so dc = R(theta_b) (t - phi J (q_a - c0)); a
    // feature link is b's centre in a's pixels, dc = R(theta_a) delta. (A
    // rolled camera sees the along-row motion turned by its roll.)
    let c0 = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
    let rotate = |v: [f64; 2], th: f64| {
        let (c, s) = (th.cos(), th.sin());
        [c * v[0] - s * v[1], s * v[0] + c * v[1]]
    };
    let measured: Vec<MeasuredLink> = measured
        .into_iter()
        .map(|mut m| {
            if let Some(l) = m.link.as_mut() {
                let (ta, tb) = (key_rot[l.from], key_rot[l.to]);
                l.delta = match m.centre_a {
                    Some(q) => {
                        let phi = tb - ta;
                        let v = [
                            l.delta[0] + phi * (q[1] - c0[1]),
                            l.delta[1] - phi * (q[0] - c0[0]),
                        ];
                        rotate(v, tb)
                    }
                    None => rotate(l.delta, ta),
                };
            }
            m
        })
        .collect();
    let count = |s: LinkSource| measured.iter().filter(|m| m.source == s).count();
    let link_sources = LinkSources {
        feature: count(LinkSource::Feature),
        phase: count(LinkSource::Phase),
        disagree_feature: count(LinkSource::DisagreeFeature),
        disagree_phase: count(LinkSource::DisagreePhase),
    };
    if config.feature_links {
        let disagree = link_sources.disagree_feature + link_sources.disagree_phase;
        if disagree > 0 {
            warnings.push(format!(
                "{disagree} of {} keyframe links: features and phase correlation disagree by more than {FEATURE_PHASE_AGREE_PX} px ({} kept the features, {} the phase correlation)",
                pairs.len(),
                link_sources.disagree_feature,
                link_sources.disagree_phase
            ));
        }
        if link_sources.phase > 0 {
            warnings.push(format!(
                "{} of {} keyframe links fell back to phase correlation (too few feature inliers)",
                link_sources.phase,
                pairs.len()
            ));
        }
    }
    let mut rejected = measured.iter().filter(|m| m.link.is_none()).count();
    let links: Vec<graph::Link> = measured.into_iter().filter_map(|m| m.link).collect();
    let chain_links: Vec<graph::Link> = (1..nk)
        .map(|b| {
            let (ia, ib) = (key_frames[b - 1], key_frames[b]);
            graph::Link {
                from: b - 1,
                to: b,
                delta: [chain[ib][0] - chain[ia][0], chain[ib][1] - chain[ia][1]],
                weight: CHAIN_LINK_WEIGHT,
            }
        })
        .collect();
    let init: Vec<[f64; 2]> = key_frames.iter().map(|&i| chain[i]).collect();
    let before = links.len();
    let (key_pos, links) =
        graph::solve_robust(nk, links, &chain_links, &init, MAX_LINK_RESIDUAL_PX);
    rejected += before - links.len();
    let mut res = graph::residuals(&key_pos, &links);
    let link_residual_px = [
        median(&mut res.clone()),
        res.iter().copied().fold(0.0, f64::max),
    ];
    res.clear();
    if rejected > 0 {
        warnings.push(format!(
            "{rejected} of {} keyframe links rejected (weak peak, mismatch with the motion or graph outlier)",
            pairs.len()
        ));
    }
    // Keyframes with no measured link at all rely on the chained motion.
    let mut linked = vec![false; nk];
    for l in &links {
        linked[l.from] = true;
        linked[l.to] = true;
    }
    let unlinked = if nk > 1 {
        linked.iter().filter(|l| !**l).count()
    } else {
        0
    };
    if unlinked > 0 {
        warnings.push(format!("{unlinked} of {nk} keyframes have no verified link; their placement uses the chained motion"));
    }
    // 5. Every frame: chain corrected linearly between keyframes.
    let mut pos = chain.clone();
    let corr: Vec<[f64; 2]> = (0..nk)
        .map(|k| {
            let i = key_frames[k];
            [key_pos[k][0] - chain[i][0], key_pos[k][1] - chain[i][1]]
        })
        .collect();
    // Frame rotations: linear between keyframes.
    let mut theta = vec![0.0f64; n];
    let mut seg = 0;
    for (i, (p, th)) in pos.iter_mut().zip(theta.iter_mut()).enumerate() {
        while seg + 1 < nk && key_frames[seg + 1] <= i {
            seg += 1;
        }
        let (c, r) = if i <= key_frames[0] {
            (corr[0], key_rot[0])
        } else if seg + 1 >= nk {
            (corr[nk - 1], key_rot[nk - 1])
        } else {
            let (a, b) = (key_frames[seg], key_frames[seg + 1]);
            let t = (i - a) as f64 / (b - a) as f64;
            (
                [
                    corr[seg][0] + t * (corr[seg + 1][0] - corr[seg][0]),
                    corr[seg][1] + t * (corr[seg + 1][1] - corr[seg][1]),
                ],
                key_rot[seg] + t * (key_rot[seg + 1] - key_rot[seg]),
            )
        };
        p[0] += c[0];
        p[1] += c[1];
        *th = r;
    }
    // 6-7. Frames to composite, their grey maps, the composite.
    let comp_step = config.composite_step_frac * w as f64;
    let mut comp: Vec<usize> = Vec::new(); // positions in d.full
    for (k, (i, _)) in d.full.iter().enumerate() {
        let take = match comp.last() {
            None => true,
            Some(&l) => {
                let j = d.full[l].0;
                (pos[*i][0] - pos[j][0]).hypot(pos[*i][1] - pos[j][1]) >= comp_step
                    || k + 1 == d.full.len()
            }
        };
        if take {
            comp.push(k);
        }
    }
    // A long run averages the scene out along x, so the along-row pattern
    // (fixed pattern + vignetting) is clean; a short one still holds scene
    // structure there, and only the fine pattern can be trusted.
    let travel_px = (pos[n - 1][0] - pos[0][0]).abs();
    let pattern = if travel_px >= LONG_RUN_WIDTHS * w as f64 {
        flat_full.along_row_pattern()
    } else {
        flat_full.fine_pattern(SMALL_FLAT_BLUR_PX * d.factor)
    };
    let patterns: Vec<Vec<f32>> = comp.iter().map(|_| pattern.clone()).collect();
    // Relative maps: frame c -> frame c-1 grey levels.
    let rel: Vec<Option<GreyMap>> = (1..comp.len())
        .into_par_iter()
        .map(|c| {
            let (ka, kb) = (comp[c - 1], comp[c]);
            let (ia, ib) = (d.full[ka].0, d.full[kb].0);
            let b_to_a = FramePose::new(pos[ia], theta[ia], c0)
                .map_from(&FramePose::new(pos[ib], theta[ib], c0));
            let (fa, fb) = (&d.full[ka].1, &d.full[kb].1);
            let (mut from, mut to) = (Vec::new(), Vec::new());
            for y in (0..h).step_by(GREY_SAMPLE_STEP) {
                for x in (0..w).step_by(GREY_SAMPLE_STEP) {
                    let vb = fb[y * w + x];
                    if !unclipped(vb) {
                        continue;
                    }
                    let [xa, ya] = b_to_a.apply(x as f64, y as f64);
                    if let Some(va) = composite::sample_u8(fa, w, h, xa, ya) {
                        let pa = composite::sample_f32(&patterns[c - 1], w, h, xa, ya) as f32;
                        from.push(vb as f32 - patterns[c][y * w + x]);
                        to.push(va as f32 - pa);
                    }
                }
            }
            fit_grey_map(&from, &to)
        })
        .collect();
    let failed = rel.iter().filter(|r| r.is_none()).count();
    if failed > 0 {
        warnings.push(format!(
            "{failed} grey-level (AGC) fits failed; those frames keep the previous gain"
        ));
    }
    let mut greys = vec![GreyMap::IDENTITY; comp.len()];
    for c in 1..comp.len() {
        greys[c] = match rel[c - 1] {
            Some(r) => greys[c - 1].compose(&r),
            None => greys[c - 1],
        };
    }
    // Panorama frame: the bounding box of every (rotated) frame.
    let poses: Vec<FramePose> = (0..n)
        .map(|i| FramePose::new(pos[i], theta[i], c0))
        .collect();
    let (mut xmin, mut ymin) = (f64::INFINITY, f64::INFINITY);
    let (mut xmax, mut ymax) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in &poses {
        for (x, y) in [
            (0.0, 0.0),
            (w as f64 - 1.0, 0.0),
            (0.0, h as f64 - 1.0),
            (w as f64 - 1.0, h as f64 - 1.0),
        ] {
            let [px, py] = p.frame_to_panorama(x, y);
            xmin = xmin.min(px);
            xmax = xmax.max(px);
            ymin = ymin.min(py);
            ymax = ymax.max(py);
        }
    }
    let (xmin, ymin) = (xmin.floor(), ymin.floor());
    let pano_w = (xmax - xmin).ceil() as usize + 1;
    let pano_h = (ymax - ymin).ceil() as usize + 1;
    let placed: Vec<composite::Placed<'_>> = comp
        .iter()
        .zip(greys)
        .zip(patterns)
        .map(|((&k, grey), pattern_grey)| {
            let i = d.full[k].0;
            composite::Placed {
                data: &d.full[k].1,
                pose: poses[i].shifted(-xmin, -ymin),
                grey,
                pattern_grey,
            }
        })
        .collect();
    let mut panorama = composite::composite(&placed, w, h, pano_w, pano_h);
    // 8. Orientation.
    let moving_right = pos[n - 1][0] >= pos[0][0];
    let mirrored = moving_right != (config.direction == Direction::Forward);
    if mirrored {
        composite::mirror(&mut panorama);
    }
    let is_key: std::collections::HashSet<usize> = key_frames.iter().copied().collect();
    let frames = (0..n)
        .map(|i| {
            let a = poses[i].shifted(-xmin, -ymin).affine();
            let hmat = if mirrored {
                [
                    -a[0],
                    -a[1],
                    (pano_w - 1) as f64 - a[2],
                    a[3],
                    a[4],
                    a[5],
                    0.0,
                    0.0,
                    1.0,
                ]
            } else {
                [a[0], a[1], a[2], a[3], a[4], a[5], 0.0, 0.0, 1.0]
            };
            FrameTransform {
                index: i,
                t_s: d.times[i],
                keyframe: is_key.contains(&i),
                to_panorama: Some(hmat),
            }
        })
        .collect();
    Ok(StitchResult {
        video: path.to_path_buf(),
        width: w,
        height: h,
        fps: 0.0,
        panorama,
        frames,
        mirrored,
        keyframes: nk,
        composited: comp.len(),
        link_residual_px,
        rejected_links: rejected,
        link_sources,
        link_rotations_deg,
        warnings: Vec::new(),
    })
}

#[cfg(test)]
mod tests;
