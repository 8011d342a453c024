//! Stages 4-5, poses: keyframe rotations and positions by least squares over
//! the keyframe graph ([`graph`]), then every frame's pose from the chained
//! motion corrected to meet the keyframes.

use orchard_common::stats::{Quantile, median};

use super::graph;
use super::keyframes::Keyframes;
use super::links::MeasuredLinks;
use super::motion::ChainedPlacement;

/// Weight of the chained motion between consecutive keyframes (keeps the
/// graph connected), against up to 1 for a measured link: the chain only
/// places keyframes that no measured link reaches.
const CHAIN_LINK_WEIGHT: f64 = 0.02;
/// Links with a residual above this after the first solve are dropped, pixels.
const MAX_LINK_RESIDUAL_PX: f64 = 1.5;
/// Weight of "no rotation change" between consecutive keyframes, against 1 for a measured link.
const CHAIN_ROTATION_WEIGHT: f64 = 0.02;
/// Rotation links off the solved rotations by more than this are dropped, radians (0.3 degrees).
const MAX_ROTATION_RESIDUAL_RAD: f64 = 0.005;

/// The refined keyframe poses.
pub(super) struct KeyPoses {
    /// Rotation of each keyframe, radians (mean zero).
    pub(super) rotation_rad: Vec<f64>,
    /// Top-left corner of each (unrotated) keyframe, panorama pixels.
    pub(super) pos: Vec<[f64; 2]>,
    /// Median and maximum residual of the accepted links, pixels.
    pub(super) link_residual_px: [f64; 2],
    /// Links rejected: no measurement, or graph outliers.
    pub(super) rejected: usize,
}

impl KeyPoses {
    /// Solves the keyframe poses from the measured links (`rotation`: solve
    /// the rotations, else keep them zero). `c0` is the frame centre.
    pub(super) fn solve(
        keys: &Keyframes,
        chain: &ChainedPlacement,
        measured: MeasuredLinks,
        rotation: bool,
        c0: [f64; 2],
        warnings: &mut Vec<String>,
    ) -> Self {
        let nk = keys.len();
        let tried = measured.pairs.len();
        // Keyframe rotations from the rotation links (least squares over the same
        // graph, "no change" as a weak chain link, mean rotation zero: the row's
        // average roll is not observable and a level camera is the expectation).
        let rotation_rad: Vec<f64> = if rotation {
            solve_rotations(nk, &measured)
        } else {
            vec![0.0; nk]
        };
        let measured = centre_links(measured, &rotation_rad, c0);
        let mut rejected = measured.iter().filter(|m| m.is_none()).count();
        let links: Vec<graph::Link> = measured.into_iter().flatten().collect();
        let chain_links: Vec<graph::Link> = (1..nk)
            .map(|b| graph::Link {
                from: b - 1,
                to: b,
                delta: chain.delta(keys.frames[b - 1], keys.frames[b]),
                weight: CHAIN_LINK_WEIGHT,
            })
            .collect();
        let init: Vec<[f64; 2]> = keys.frames.iter().map(|&i| chain.pos[i]).collect();
        let before = links.len();
        let (pos, links) =
            graph::solve_robust(nk, links, &chain_links, &init, MAX_LINK_RESIDUAL_PX);
        rejected += before - links.len();
        let mut res = graph::residuals(&pos, &links);
        let max_residual_px = res.iter().copied().fold(0.0, f64::max);
        // No accepted link: no residual.
        let median_residual_px = median(&mut res, Quantile::NearestRank).unwrap_or(0.0);
        if rejected > 0 {
            warnings.push(format!(
                "{rejected} of {tried} keyframe links rejected (weak peak, mismatch with the motion or graph outlier)",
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
        Self {
            rotation_rad,
            pos,
            link_residual_px: [median_residual_px, max_residual_px],
            rejected,
        }
    }
}

/// Keyframe rotations (radians, mean zero) from the links' relative
/// rotations by least squares over the keyframe graph, with weak "no change"
/// links between consecutive keyframes and one robust re-solve.
fn solve_rotations(nk: usize, measured: &MeasuredLinks) -> Vec<f64> {
    let links: Vec<graph::Link> = measured
        .links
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

/// The measured translation links moved to the frame centres, in panorama
/// axes (`None` for a link without a measurement).
///
/// With frame poses `P = c + R(theta) (p - c0)`, phase correlation at the
/// overlap's centre `q_a` measures `t = R(-theta_b) dc + phi J (q_a - c0)`
/// (`phi = theta_b - theta_a`, `J = [[0, -1], [1, 0]]`), so
/// `dc = R(theta_b) (t - phi J (q_a - c0))`; a feature link is b's centre in
/// a's pixels, `dc = R(theta_a) delta`. (A rolled camera sees the along-row
/// motion turned by its roll.)
fn centre_links(
    measured: MeasuredLinks,
    rotation_rad: &[f64],
    c0: [f64; 2],
) -> Vec<Option<graph::Link>> {
    let rotate = |v: [f64; 2], th: f64| {
        let (c, s) = (th.cos(), th.sin());
        [c * v[0] - s * v[1], s * v[0] + c * v[1]]
    };
    measured
        .links
        .into_iter()
        .map(|m| {
            let mut l = m.link?;
            let (ta, tb) = (rotation_rad[l.from], rotation_rad[l.to]);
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
            Some(l)
        })
        .collect()
}

/// The pose of every decoded frame.
pub(super) struct Poses {
    /// Top-left corner of each (unrotated) frame, panorama pixels.
    pub(super) pos: Vec<[f64; 2]>,
    /// Rotation of each frame about its centre, radians.
    pub(super) theta: Vec<f64>,
    /// Whether each frame belongs to the run's chain
    /// ([`ChainedPlacement::placed`]); the others get no transform.
    pub(super) placed: Vec<bool>,
    /// Whether the fixed pattern may be removed ([`ChainedPlacement::pattern_usable`]).
    pub(super) pattern_usable: bool,
}

impl Poses {
    /// Every frame: the chained placement corrected linearly between the
    /// keyframes to meet their refined positions, the rotation linear
    /// between keyframes (held beyond the first and last).
    pub(super) fn interpolate(chain: &ChainedPlacement, keys: &Keyframes, kp: &KeyPoses) -> Self {
        let [w, h] = keys.frame_size;
        let (nk, key_frames) = (keys.len(), &keys.frames);
        let (key_pos, key_rot) = (&kp.pos, &kp.rotation_rad);
        let n = chain.pos.len();
        let mut pos = chain.pos.clone();
        let corr: Vec<[f64; 2]> = (0..nk)
            .map(|k| {
                let i = key_frames[k];
                [
                    key_pos[k][0] - chain.pos[i][0],
                    key_pos[k][1] - chain.pos[i][1],
                ]
            })
            .collect();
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
        Self {
            pos,
            theta,
            placed: chain.placed.clone(),
            pattern_usable: chain.pattern_usable(w, h),
        }
    }

    /// Along-row travel between the first and the last frame, pixels.
    pub(super) fn travel_x_px(&self) -> f64 {
        let n = self.pos.len();
        (self.pos[n - 1][0] - self.pos[0][0]).abs()
    }

    /// Whether the frames move toward larger panorama x.
    pub(super) fn moving_right(&self) -> bool {
        let n = self.pos.len();
        self.pos[n - 1][0] >= self.pos[0][0]
    }
}
