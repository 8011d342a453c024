//! Stages 7-8, layout: the panorama frame (the bounding box of every rotated
//! frame), the composite of the chosen frames, the orientation (x grows with
//! row position) and every frame's transform into the final panorama.

use std::collections::HashSet;

use super::composite::{self, FramePose};
use super::decode::Decoded;
use super::gain::Composited;
use super::poses::Poses;
use super::result::FrameTransform;
use crate::panorama::Panorama;

/// The composited panorama and where every frame landed in it.
pub(super) struct Layout {
    /// The panorama, already mirrored when `mirrored`.
    pub(super) panorama: Panorama,
    /// One transform per decoded frame.
    pub(super) frames: Vec<FrameTransform>,
    /// Whether the panorama was mirrored so that x grows with row position.
    pub(super) mirrored: bool,
}

impl Layout {
    /// Composites `comp` into the bounding box of every frame of `poses`;
    /// mirrors the result when the frames move toward smaller x but
    /// `forward` (row position grows as the video plays) wants larger x, or
    /// the other way round. `key_frames` marks the keyframes.
    pub(super) fn build(
        d: &Decoded,
        poses: &Poses,
        comp: Composited,
        key_frames: &[usize],
        forward: bool,
    ) -> Self {
        let (w, h) = (d.w, d.h);
        let n = d.frame_count();
        let c0 = d.centre();
        // Panorama frame: the bounding box of every (rotated) frame.
        let frame_poses: Vec<FramePose> = (0..n)
            .map(|i| FramePose::new(poses.pos[i], poses.theta[i], c0))
            .collect();
        let (mut xmin, mut ymin) = (f64::INFINITY, f64::INFINITY);
        let (mut xmax, mut ymax) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        let placed = frame_poses.iter().zip(&poses.placed).filter(|(_, p)| **p);
        for (p, _) in placed {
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
            .slots
            .iter()
            .zip(comp.greys)
            .map(|(&k, grey)| {
                let i = d.full[k].0;
                composite::Placed {
                    data: &d.full[k].1,
                    pose: frame_poses[i].shifted(-xmin, -ymin),
                    grey,
                    pattern_grey: &comp.pattern,
                }
            })
            .collect();
        let mut panorama = composite::composite(&placed, w, h, pano_w, pano_h);
        // Orientation.
        let mirrored = poses.moving_right() != forward;
        if mirrored {
            composite::mirror(&mut panorama);
        }
        let is_key: HashSet<usize> = key_frames.iter().copied().collect();
        let frames = (0..n)
            .map(|i| {
                let a = frame_poses[i].shifted(-xmin, -ymin).affine();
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
                    to_panorama: poses.placed[i].then_some(hmat),
                }
            })
            .collect();
        Self {
            panorama,
            frames,
            mirrored,
        }
    }
}
