//! The settings of the stitcher and their checks.

use crate::Error;
pub use orchard_formats::Direction;

/// Smallest accepted [`StitchConfig::motion_width_px`]: below it the small
/// frames hold too few texture cells for phase correlation to lock on.
const MIN_MOTION_WIDTH_PX: usize = 16;
/// Largest accepted keyframe and composite spacing, fraction of the frame
/// width: beyond half a width, consecutive frames may not overlap enough for
/// a link (the link overlap needs `links::MIN_LINK_OVERLAP_FRAC`).
const MAX_SPACING_FRAC: f64 = 0.5;
/// Runs below this frame rate (and stills, which have none) are interval
/// shots: every frame is kept at full resolution and registered to the next
/// without a motion prior ([`super::interval`]). Thermal video runs at 8.6 Hz
/// and more; interval shooting at 1 frame every 0.5-3 s.
pub(super) const INTERVAL_MAX_FPS: f64 = 5.0;

/// Settings of [`stitch_video`](super::stitch_video).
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
    /// ([`features`](super::features)), with phase correlation as the fallback and the check.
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
    /// Every how many frames the decode keeps one at full resolution for a
    /// run at `fps` frames per second: `candidate_every`, or 1 for interval
    /// shots (below [`INTERVAL_MAX_FPS`], or no frame rate: stills).
    pub(super) fn full_frame_stride(&self, fps: f64) -> usize {
        // INTERVAL_MAX_FPS is positive: no frame rate (0 or NaN) is interval shots.
        if fps >= INTERVAL_MAX_FPS {
            self.candidate_every
        } else {
            1
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the first bad setting.
    pub(super) fn validate(&self) -> Result<(), Error> {
        let bad = |name: &'static str, reason: String| Err(Error::InvalidConfig { name, reason });
        if self.motion_width_px < MIN_MOTION_WIDTH_PX {
            return bad(
                "motion_width_px",
                format!("{} < {MIN_MOTION_WIDTH_PX}", self.motion_width_px),
            );
        }
        if !(self.keyframe_step_frac > 0.0 && self.keyframe_step_frac <= MAX_SPACING_FRAC) {
            return bad(
                "keyframe_step_frac",
                format!("{} not in (0, {MAX_SPACING_FRAC}]", self.keyframe_step_frac),
            );
        }
        if !(self.composite_step_frac > 0.0 && self.composite_step_frac <= MAX_SPACING_FRAC) {
            return bad(
                "composite_step_frac",
                format!(
                    "{} not in (0, {MAX_SPACING_FRAC}]",
                    self.composite_step_frac
                ),
            );
        }
        if self.link_span == 0 || self.candidate_every == 0 {
            return bad("link_span/candidate_every", "must be at least 1".into());
        }
        Ok(())
    }
}
