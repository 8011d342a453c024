//! The stitcher's results: every frame's transform and the run's summary.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::links::LinkSources;
use super::source::Units;
use crate::Error;
use crate::panorama::Panorama;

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

/// What [`stitch_video`](super::stitch_video) found.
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
    /// The units of the panorama's values (`frames.json` `"units"`).
    pub units: Units,
}

impl StitchResult {
    /// Panorama x of the first frame's image centre (anchors [`crate::geometry::RowGeometry`]).
    /// (the first frame placed, when interval shots left the first ones out).
    pub fn first_centre_x_px(&self) -> f64 {
        (0..self.frames.len())
            .find_map(|i| self.frame_centre(i))
            .map_or(0.0, |c| c[0])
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
            "units": self.units,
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
