//! Thermal row stitching: one video (or run of stills) of a row in, one float
//! panorama and the transform of every frame out.
//!
//! # Method
//! 0. **Frame source** ([`source`]): a video, a folder, glob or numbered
//!    sequence of stills, or one still ([`stitch_path`] dispatches). Frames
//!    come in float in a working grey scale; radiometric stills (FLIR in
//!    deg F, DJI and 16-bit files in raw counts) are mapped onto it by one
//!    affine map per run and the panorama is mapped back: it is in the
//!    input's [`Units`] ([`StitchResult::units`]).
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
//!    the first frame's grey levels). Radiometric input has no AGC: its
//!    values are absolute, and every frame keeps the identity map.
//! 7. **Compositing** from a subset of frames (one every `composite_step_frac`
//!    of the width), each rotated about its centre: feathered weighted mean,
//!    after removing the along-row fixed pattern
//!    ([`crate::preprocess::FlatField::along_row_pattern`]).
//! 8. **Orientation**: panorama x grows with row position; when the canopy
//!    runs the other way through the image the panorama is mirrored (and the
//!    frame transforms with it).
//!
//! Each stage is a module of its own, and [`stitch_video`] is the sequence of
//! their calls over named intermediate results: `decode` (1, `Decoded`),
//! `motion` (2, `ChainedPlacement`), `keyframes` and `links` (3, `Keyframes`,
//! `MeasuredLinks`), `poses` (4-5, `KeyPoses`, `Poses`, over [`graph`]),
//! `gain` (6, `Composited`), `composite` and `layout` (7-8, `Layout`);
//! `config` holds [`StitchConfig`] and `result` the public results.
//!
//! The frame model is a rotation about the frame centre plus a translation
//! (gimbal roll of a degree turns the frame edge by ~3 px, which the
//! registration between runs would otherwise see as misalignment);
//! `to_panorama` is written as a full 3x3 homography so that a richer model
//! can replace it without a format change.

mod composite;
mod config;
mod decode;
pub mod features;
mod gain;
pub mod graph;
mod interval;
mod keyframes;
mod layout;
mod links;
mod motion;
mod poses;
mod result;
pub mod source;

use std::path::Path;

use crate::Error;
use crate::preprocess::GreyMap;
pub use config::{Direction, StitchConfig};
use decode::{Decoded, decode};
use gain::Composited;
use keyframes::Keyframes;
use layout::Layout;
pub use links::LinkSources;
use links::MeasuredLinks;
use motion::chained_placement;
use poses::{KeyPoses, Poses};
pub use result::{FrameTransform, StitchResult};
use source::{FrameSource, WorkingScale};
pub use source::{SourceOptions, Units, is_stills};

/// Progress callback: `(frames_done, frames_total)`; `frames_total` is 0 when the
/// container does not announce its frame count. Any `Fn(u64, u64) + Sync`
/// closure or fn is one (see [`orchard_common::Progress`]).
pub type Progress<'a> = &'a dyn orchard_common::Progress;

/// A progress callback that does nothing.
pub fn no_progress(_done: u64, _total: u64) {}

/// Stitches one row video into a panorama.
///
/// # Arguments
/// * `path` - the video.
/// * `config` - settings; `StitchConfig::default()` suits FLIR Vue Pro R row videos.
/// * `progress` - called with `(frames decoded, frames announced)`.
///
/// # Errors
/// Video errors ([`Error::Video`]: the file cannot be opened, holds no frame, ...), [`Error::BadVideo`]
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
    let mut reader = FrameSource::open(path, &SourceOptions::default())?;
    stitch_source(&mut reader, config, progress)
}

/// Stitches one run given as a video, a folder of stills, a glob in quotes
/// (`"A/*.jpg"`), a numbered sequence (`A/f%04d.tiff`) or one still
/// (FORMATS.md section 5.1; [`source`] says how each is read).
///
/// # Arguments
/// * `path` - the video or still spec.
/// * `config` - stitcher settings.
/// * `options` - radiometric parameters of the stills and the expected palette.
/// * `progress` - called with `(frames read, frames announced)`.
///
/// # Errors
/// As [`stitch_video`]; [`Error::Camera`] for a still spec that matches
/// nothing, a sequence with a gap or a still that cannot be read (truncated,
/// not radiometric and not a picture); [`Error::BadInput`] for stills that
/// differ in size or unit, or a palette that is unknown or not the one expected.
///
/// # Example
/// ```no_run
/// use orchard_pipeline::stitch::{stitch_path, SourceOptions, StitchConfig, no_progress};
/// let result = stitch_path("A-inspection/f%04d.tiff", &StitchConfig::default(), &SourceOptions::default(), &no_progress)?;
/// println!("panorama in {}", result.units.name());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn stitch_path(
    path: impl AsRef<Path>,
    config: &StitchConfig,
    options: &SourceOptions,
    progress: Progress<'_>,
) -> Result<StitchResult, Error> {
    config.validate()?;
    let mut reader = FrameSource::open(path.as_ref(), options)?;
    stitch_source(&mut reader, config, progress)
}

/// Stages 1-8 over an opened frame source.
fn stitch_source(
    reader: &mut FrameSource,
    config: &StitchConfig,
    progress: Progress<'_>,
) -> Result<StitchResult, Error> {
    let path = reader.path().to_path_buf();
    let path = path.as_path();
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
    let decoded = decode(reader, config, progress)?;
    let mut warnings: Vec<String> = reader.warnings();
    let units = reader.units();
    let mut result = stitch_decoded(path, &decoded, config, units, &mut warnings)?;
    result.fps = reader.fps();
    result.warnings = warnings;
    result.units = units;
    to_units(&mut result.panorama, reader.scale());
    Ok(result)
}

/// Maps a working-scale panorama back to the input's units.
fn to_units(p: &mut crate::panorama::Panorama, scale: WorkingScale) {
    for v in &mut p.data {
        *v = scale.to_units(*v);
    }
}

/// Stages 2-8 over the decoded frames (see the module docs).
fn stitch_decoded(
    path: &Path,
    d: &Decoded,
    config: &StitchConfig,
    units: Units,
    warnings: &mut Vec<String>,
) -> Result<StitchResult, Error> {
    let chain = chained_placement(d, path, warnings)?;
    let flat = d.full_flat_field();
    let fine_pattern = d.full_fine_pattern(&flat);
    let keys = Keyframes::select(d, &chain, config.keyframe_step_frac, &fine_pattern);
    let measured = MeasuredLinks::measure(&keys, &chain, d.w, d.h, config)?;
    let link_sources = measured.sources();
    if config.feature_links {
        measured.warn_feature_sources(&link_sources, warnings);
    }
    let link_rotations_deg = measured.rotations_deg(&keys);
    let key_poses = KeyPoses::solve(
        &keys,
        &chain,
        measured,
        config.rotation,
        d.centre(),
        warnings,
    );
    let poses = Poses::interpolate(&chain, &keys, &key_poses);
    // Absolute units have no AGC: the gain fits are not made (nor warned about).
    let mut gain_warnings = Vec::new();
    let mut comp = Composited::fit(
        d,
        &poses,
        config.composite_step_frac,
        &flat,
        fine_pattern,
        if units.is_radiometric() {
            &mut gain_warnings
        } else {
            warnings
        },
    );
    if units.is_radiometric() {
        comp.greys.iter_mut().for_each(|g| *g = GreyMap::IDENTITY);
    }
    let composited = comp.slots.len();
    let forward = config.direction == Direction::Forward;
    let layout = Layout::build(d, &poses, comp, &keys.frames, forward);
    Ok(StitchResult {
        video: path.to_path_buf(),
        width: d.w,
        height: d.h,
        fps: 0.0,
        panorama: layout.panorama,
        frames: layout.frames,
        mirrored: layout.mirrored,
        keyframes: keys.len(),
        composited,
        link_residual_px: key_poses.link_residual_px,
        rejected_links: key_poses.rejected,
        link_sources,
        link_rotations_deg,
        warnings: Vec::new(),
        units,
    })
}

#[cfg(test)]
use links::{FULL_WEIGHT_INLIERS, LinkSource, choose_link, measure_link};
#[cfg(test)]
mod tests;
