//! Per-frame canopy-band measurements of a row video, for tree tracking
//! (`orchard gimbal track`, issue 18).
//!
//! [`measure_video`] decodes a row video with [`crate::video::FrameReader`] and
//! finds the canopy band's vertical position in every frame with
//! [`BandMeasure`], a small image measure; [`CanopyTrack`] writes the result
//! in the per-frame format `orchard_gimbal::track::frames` reads (JSON
//! `{"image_height_px", "vfov_deg", "frames": [{"t_s", "canopy_row_px",
//! "camera_tilt_down_deg", "confidence"}]}`, or the CSV form).
//!
//! # Method
//! A thermal frame of an apple row seen from the side has two horizontal
//! edges that do not depend on the spray: the **sky line** at the top of the
//! canopy (clear sky is 6-9 deg F colder than the leaves in LWIR) and the
//! **ground line** at the foot of the trees (sunlit or bare ground is warmer
//! than the leaves and the rows behind; on a cold still day by about 1 deg F).
//! The canopy's lower edge itself shows little contrast (the trunks and the
//! rows behind are at about the leaves' temperature), so it is not measured.
//! Per frame:
//! 1. The **row profile** `w(v)`: the mean grey of each image row over the
//!    middle half of the columns (poles and trunks are narrow; the middle
//!    half is where the canopy band is judged), turned so warmer is larger
//!    (black-hot inverted), smoothed over 5 rows.
//! 2. **Edges**: the steps `g(v) = w(v + 3) - w(v - 3)` (warmer below is
//!    positive, both edges are positive steps). The strongest local maximum
//!    and the strongest one at least a quarter of the image height from it,
//!    each at least `min_step_grey`, placed to a tenth of a pixel by a
//!    parabola through the three samples around the maximum. The upper one is
//!    the sky line `S`, the lower one the ground line `G`.
//! 3. The **band centre**: `S + k (G - S)`, `k` = [`CANOPY_CENTRE_FRACTION`]:
//!    the orchard's canopy runs from 1.4 to 10.8 ft above a grass line at
//!    about 0.5 ft (the emitter geometry of `orchard-formats`), so its
//!    centre is `(10.8 - 6.1) / (10.8 - 0.5) = 0.455` of the way from the sky
//!    line down to the ground line, at any range and pitch (a pinhole maps
//!    the vertical canopy plane linearly).
//! 4. **One edge only** (the other left the image): the centre is placed from
//!    that edge with the band height `G - S` of the recent frames (an
//!    exponential average); which edge it is follows from which side's grey
//!    matches the recent canopy level. No band height known yet, or no edge:
//!    the band is not found in the frame.
//! 5. **Confidence**: each edge scores `min(1, step / (2 min_step_grey))`; two
//!    edges give the lower score, one edge half of its score.
//!
//! The frame's row is reported from the image's top edge (pixel row `j`
//! spans `j..j + 1`). The vertical field of view follows from the
//! horizontal one and the resolution (square pixels). The recording camera's
//! downward tilt at each frame comes from an attitude log (`t_s`, tilt),
//! interpolated at the frame's time; without one the camera is taken as level.
//!
//! ```
//! use orchard_pipeline::canopy_track::{BandConfig, BandMeasure};
//! use orchard_pipeline::video::GrayFrame;
//! // Sky (dark) above row 60, canopy (grey) down to row 200, ground (bright) below.
//! let (w, h) = (64, 256);
//! let data = (0..h)
//!     .flat_map(|v| std::iter::repeat_n(if v < 60 { 40 } else if v < 200 { 120 } else { 200 }, w))
//!     .collect();
//! let frame = GrayFrame { index: 0, t_s: 0.0, width: w, height: h, data };
//! let m = BandMeasure::new(BandConfig::default()).measure(&frame);
//! let row = m.row_px.ok_or("band not found")?;
//! assert!((row - (60.0 + 0.455 * 140.0)).abs() < 0.6);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::path::Path;

use orchard_formats::Palette;
use serde::Serialize;

use crate::Error;
use crate::video::{FrameReader, GrayFrame};

/// Where the canopy band's centre lies between the sky line (0) and the
/// ground line (1): `(10.8 - 6.1) / (10.8 - 0.5)` for the orchard's canopy of
/// 1.4-10.8 ft over a grass line at 0.5 ft.
pub const CANOPY_CENTRE_FRACTION: f64 = 0.455;

/// Half the span of the edge step `w(v + d) - w(v - d)`, rows.
const STEP_HALF_ROWS: usize = 3;

/// Options of [`BandMeasure`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandConfig {
    /// Palette of the video. Default: white-hot.
    pub palette: Palette,
    /// Middle fraction of the columns the row profile averages. Default: 0.5.
    pub columns_fraction: f64,
    /// Half width of the profile's box smoothing, rows. Default: 2.
    pub smooth_rows: usize,
    /// Smallest grey step that counts as an edge. Default: 6.
    pub min_step_grey: f64,
    /// Smallest distance between the sky and the ground line, as a fraction
    /// of the image height. Default: 0.25.
    pub min_band_fraction: f64,
    /// The band centre's place between the sky line and the ground line.
    /// Default: [`CANOPY_CENTRE_FRACTION`].
    pub centre_fraction: f64,
    /// Weight of a new frame in the running band height and canopy level.
    /// Default: 0.1.
    pub memory_weight: f64,
}

impl Default for BandConfig {
    fn default() -> Self {
        Self {
            palette: Palette::WhiteHot,
            columns_fraction: 0.5,
            smooth_rows: 2,
            min_step_grey: 6.0,
            min_band_fraction: 0.25,
            centre_fraction: CANOPY_CENTRE_FRACTION,
            memory_weight: 0.1,
        }
    }
}

impl BandConfig {
    /// Checks the options.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] naming the bad option.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |name: &'static str, reason: &str| {
            Err(Error::InvalidConfig {
                name,
                reason: reason.to_string(),
            })
        };
        if !(self.columns_fraction > 0.0 && self.columns_fraction <= 1.0) {
            return bad("columns_fraction", "must be within (0, 1]");
        }
        if !(self.min_step_grey.is_finite() && self.min_step_grey > 0.0) {
            return bad("min_step_grey", "must be positive");
        }
        if !(self.min_band_fraction > 0.0 && self.min_band_fraction < 1.0) {
            return bad("min_band_fraction", "must be within (0, 1)");
        }
        if !(0.0..=1.0).contains(&self.centre_fraction) {
            return bad("centre_fraction", "must be within 0..1");
        }
        if !(self.memory_weight > 0.0 && self.memory_weight <= 1.0) {
            return bad("memory_weight", "must be within (0, 1]");
        }
        Ok(())
    }
}

/// The band found in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BandMeasurement {
    /// Row of the band's centre, px from the image's top edge (`None`: not found).
    pub row_px: Option<f64>,
    /// Confidence, 0..1 (0 when not found).
    pub confidence: f64,
    /// The sky line's row, px (`None`: not seen).
    pub sky_row_px: Option<f64>,
    /// The ground line's row, px (`None`: not seen).
    pub ground_row_px: Option<f64>,
}

/// The band measure with its memory of the recent band height and canopy
/// level (see the module's Method).
#[derive(Debug, Clone)]
pub struct BandMeasure {
    cfg: BandConfig,
    band_px: Option<f64>,
    canopy_level: Option<f64>,
    profile: Vec<f64>,
}

/// One edge: row (profile index, sub-pixel) and step.
#[derive(Debug, Clone, Copy)]
struct Edge {
    v: f64,
    step: f64,
}

impl BandMeasure {
    /// A measure with no memory yet.
    pub fn new(cfg: BandConfig) -> Self {
        Self {
            cfg,
            band_px: None,
            canopy_level: None,
            profile: Vec::new(),
        }
    }

    /// The smoothed, warmer-is-larger row profile of `frame`.
    fn row_profile(&mut self, frame: &GrayFrame) {
        let (w, h) = (frame.width, frame.height);
        let keep = ((w as f64 * self.cfg.columns_fraction).round() as usize).clamp(1, w.max(1));
        let c0 = (w - keep.min(w)) / 2;
        let mut raw = vec![0.0; h];
        for (v, r) in raw.iter_mut().enumerate() {
            let row = &frame.data[v * w + c0..v * w + c0 + keep];
            let mean = row.iter().map(|&p| f64::from(p)).sum::<f64>() / keep as f64;
            *r = if self.cfg.palette.hot_is_bright() {
                mean
            } else {
                255.0 - mean
            };
        }
        let s = self.cfg.smooth_rows;
        self.profile.clear();
        self.profile.extend((0..h).map(|v| {
            let (a, b) = (v.saturating_sub(s), (v + s + 1).min(h));
            raw[a..b].iter().sum::<f64>() / (b - a) as f64
        }));
    }

    /// The two strongest positive steps at least `min_gap` apart, in row order.
    fn edges(&self, min_gap: f64) -> (Option<Edge>, Option<Edge>) {
        let p = &self.profile;
        let d = STEP_HALF_ROWS;
        if p.len() < 2 * d + 3 {
            return (None, None);
        }
        let g: Vec<f64> = (0..p.len())
            .map(|v| {
                if v >= d && v + d < p.len() {
                    p[v + d] - p[v - d]
                } else {
                    0.0
                }
            })
            .collect();
        let mut peaks: Vec<Edge> = (1..g.len() - 1)
            .filter(|&v| g[v] >= self.cfg.min_step_grey && g[v] >= g[v - 1] && g[v] > g[v + 1])
            .map(|v| {
                // Parabola through the three samples around the maximum.
                let (a, b, c) = (g[v - 1], g[v], g[v + 1]);
                let den = a - 2.0 * b + c;
                let off = if den < 0.0 {
                    (0.5 * (a - c) / den).clamp(-0.5, 0.5)
                } else {
                    0.0
                };
                Edge {
                    v: v as f64 + off,
                    step: b,
                }
            })
            .collect();
        peaks.sort_by(|x, y| y.step.total_cmp(&x.step));
        let Some(&first) = peaks.first() else {
            return (None, None);
        };
        let second = peaks
            .iter()
            .find(|e| (e.v - first.v).abs() >= min_gap)
            .copied();
        match second {
            Some(s) if s.v < first.v => (Some(s), Some(first)),
            Some(s) => (Some(first), Some(s)),
            None => (Some(first), None),
        }
    }

    /// Mean of the profile over rows `a..b` (clamped), `None` when empty.
    fn level(&self, a: f64, b: f64) -> Option<f64> {
        let n = self.profile.len() as f64;
        let (a, b) = (a.clamp(0.0, n) as usize, b.clamp(0.0, n) as usize);
        (b > a).then(|| self.profile[a..b].iter().sum::<f64>() / (b - a) as f64)
    }

    /// Measures one frame (and updates the memory).
    pub fn measure(&mut self, frame: &GrayFrame) -> BandMeasurement {
        let none = BandMeasurement {
            row_px: None,
            confidence: 0.0,
            sky_row_px: None,
            ground_row_px: None,
        };
        if frame.width == 0 || frame.data.len() < frame.width * frame.height {
            return none;
        }
        self.row_profile(frame);
        let h = frame.height as f64;
        let k = self.cfg.centre_fraction;
        let score = |e: Edge| (e.step / (2.0 * self.cfg.min_step_grey)).min(1.0);
        let margin = (STEP_HALF_ROWS + self.cfg.smooth_rows) as f64;
        let mix = |old: Option<f64>, new: f64, w: f64| Some(old.map_or(new, |o| o + w * (new - o)));
        let wgt = self.cfg.memory_weight;
        // Profile index v is pixel row v, whose centre is v + 0.5 from the top edge.
        match self.edges(self.cfg.min_band_fraction * h) {
            (Some(s), Some(g)) => {
                self.band_px = mix(self.band_px, g.v - s.v, wgt);
                if let Some(l) = self.level(s.v + margin, g.v - margin) {
                    self.canopy_level = mix(self.canopy_level, l, wgt);
                }
                BandMeasurement {
                    row_px: Some(s.v + k * (g.v - s.v) + 0.5),
                    confidence: score(s).min(score(g)),
                    sky_row_px: Some(s.v + 0.5),
                    ground_row_px: Some(g.v + 0.5),
                }
            }
            (Some(e), None) => {
                let (Some(band), Some(canopy)) = (self.band_px, self.canopy_level) else {
                    return none;
                };
                let above = self.level(e.v - 4.0 * margin, e.v - margin);
                let below = self.level(e.v + margin, e.v + 4.0 * margin);
                // The side at the canopy's level is the band's side.
                let is_sky = match (above, below) {
                    (Some(a), Some(b)) => (b - canopy).abs() <= (a - canopy).abs(),
                    (None, _) => false,
                    (_, None) => true,
                };
                let row = if is_sky {
                    e.v + k * band
                } else {
                    e.v - (1.0 - k) * band
                };
                BandMeasurement {
                    row_px: (0.0..h).contains(&row).then_some(row + 0.5),
                    confidence: 0.5 * score(e),
                    sky_row_px: is_sky.then_some(e.v + 0.5),
                    ground_row_px: (!is_sky).then_some(e.v + 0.5),
                }
            }
            _ => none,
        }
    }
}

/// One frame of a [`CanopyTrack`] (the field names of the gimbal's format).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CanopyTrackFrame {
    /// Presentation time, s.
    pub t_s: f64,
    /// Row of the band's centre, px from the top edge (`None`: not found).
    pub canopy_row_px: Option<f64>,
    /// The recording camera's downward tilt at the frame, deg.
    pub camera_tilt_down_deg: f64,
    /// The measure's confidence, 0..1.
    pub confidence: f64,
}

/// The canopy band of every frame of a row video.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CanopyTrack {
    /// Image height, px.
    pub image_height_px: f64,
    /// Vertical field of view, deg.
    pub vfov_deg: f64,
    /// The frames in order.
    pub frames: Vec<CanopyTrackFrame>,
    /// Decoder warnings (lost frames of a damaged file).
    #[serde(skip)]
    pub warnings: Vec<String>,
}

impl CanopyTrack {
    /// The JSON form (the gimbal's `FrameLog`).
    ///
    /// # Errors
    /// [`Error::Json`] if serialisation fails.
    pub fn to_json(&self) -> Result<String, Error> {
        Ok(serde_json::to_string_pretty(self)?)
    }

    /// The CSV form `t_s,canopy_row_px,camera_tilt_down_deg,confidence`.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("t_s,canopy_row_px,camera_tilt_down_deg,confidence\n");
        for f in &self.frames {
            let row = f
                .canopy_row_px
                .map(|r| format!("{r:.3}"))
                .unwrap_or_default();
            s.push_str(&format!(
                "{:.6},{row},{:.5},{:.3}\n",
                f.t_s, f.camera_tilt_down_deg, f.confidence
            ));
        }
        s
    }
}

/// Linear interpolation in `(t, value)` samples sorted by time, held at the ends.
fn interpolate(samples: &[(f64, f64)], t: f64) -> f64 {
    let k = samples.partition_point(|s| s.0 <= t);
    match (
        k.checked_sub(1).and_then(|i| samples.get(i)),
        samples.get(k),
    ) {
        (Some(a), Some(b)) if b.0 > a.0 => a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0),
        (Some(a), _) => a.1,
        (None, Some(b)) => b.1,
        (None, None) => 0.0,
    }
}

/// The vertical field of view of square pixels, deg, from the horizontal one.
pub fn vertical_fov_deg(hfov_deg: f64, width_px: usize, height_px: usize) -> f64 {
    let f = 0.5 * width_px as f64 / (0.5 * hfov_deg.to_radians()).tan();
    2.0 * (0.5 * height_px as f64 / f).atan().to_degrees()
}

/// Measures the canopy band in every frame of `video` (see the module's
/// Method). `hfov_deg` is the camera's horizontal field of view; `attitude`
/// the recording camera's downward tilt `(t_s, deg)` over time (`None`: level).
///
/// # Errors
/// [`Error::InvalidConfig`] for bad options or an attitude log that is not
/// finite and increasing in time, the errors of [`FrameReader`], and
/// [`Error::BadVideo`] when the band is found in no frame.
pub fn measure_video(
    video: &Path,
    hfov_deg: f64,
    attitude: Option<&[(f64, f64)]>,
    cfg: &BandConfig,
) -> Result<CanopyTrack, Error> {
    cfg.validate()?;
    if !(hfov_deg.is_finite() && hfov_deg > 0.0 && hfov_deg < 170.0) {
        return Err(Error::InvalidConfig {
            name: "hfov_deg",
            reason: format!("must be within (0, 170) deg, got {hfov_deg}"),
        });
    }
    if let Some(a) = attitude {
        let ok = a.iter().all(|s| s.0.is_finite() && s.1.is_finite())
            && a.windows(2).all(|w| w[1].0 > w[0].0)
            && !a.is_empty();
        if !ok {
            return Err(Error::InvalidConfig {
                name: "attitude",
                reason: "times must be finite and increasing, tilts finite".into(),
            });
        }
    }
    let mut reader = FrameReader::open(video)?;
    let (w, h) = (reader.width(), reader.height());
    let mut measure = BandMeasure::new(*cfg);
    let mut frames = Vec::new();
    let mut frame = GrayFrame {
        index: 0,
        t_s: 0.0,
        width: w,
        height: h,
        data: Vec::new(),
    };
    while reader.next_frame_into(&mut frame)? {
        let m = measure.measure(&frame);
        frames.push(CanopyTrackFrame {
            t_s: frame.t_s,
            canopy_row_px: m.row_px,
            camera_tilt_down_deg: attitude.map_or(0.0, |a| interpolate(a, frame.t_s)),
            confidence: m.confidence,
        });
    }
    if frames.iter().all(|f| f.canopy_row_px.is_none()) {
        return Err(Error::BadVideo {
            path: video.to_path_buf(),
            reason: "the canopy band (sky line and ground line) was found in no frame".into(),
        });
    }
    Ok(CanopyTrack {
        image_height_px: h as f64,
        vfov_deg: vertical_fov_deg(hfov_deg, w, h),
        frames,
        warnings: reader.warnings().to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A synthetic frame: sky (cold) above row `sky`, a textured canopy band
    /// with gaps down to row `ground`, warm ground below; grey noise; the
    /// palette's polarity.
    fn frame(sky: usize, ground: usize, palette: Palette, seed: u64) -> GrayFrame {
        let (w, h) = (336, 256);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut data = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let warmth: f64 = if v < sky {
                    40.0
                } else if v < ground {
                    // Leaf clusters and a few gaps, texture of +-15 grey.
                    let leaf = 120.0 + 15.0 * ((u as f64 * 0.37).sin() * (v as f64 * 0.23).cos());
                    if rng.random_range(0.0..1.0) < 0.05 {
                        60.0
                    } else {
                        leaf
                    }
                } else {
                    190.0
                };
                let g = (warmth + rng.random_range(-4.0..4.0)).clamp(0.0, 255.0);
                data.push(if palette.hot_is_bright() {
                    g as u8
                } else {
                    255 - g as u8
                });
            }
        }
        GrayFrame {
            index: 0,
            t_s: 0.0,
            width: w,
            height: h,
            data,
        }
    }

    #[test]
    fn finds_both_edges_and_the_centre_in_either_palette() {
        for palette in [Palette::WhiteHot, Palette::BlackHot] {
            for (k, (sky, ground)) in [(40, 200), (70, 230), (25, 160)].into_iter().enumerate() {
                let cfg = BandConfig {
                    palette,
                    ..BandConfig::default()
                };
                let m = BandMeasure::new(cfg).measure(&frame(sky, ground, palette, k as u64));
                // The edges lie between rows sky - 1 and sky (top-edge coordinate `sky`).
                let s = m.sky_row_px.unwrap_or(f64::NAN);
                let g = m.ground_row_px.unwrap_or(f64::NAN);
                assert!(
                    (s - sky as f64).abs() < 1.0,
                    "{palette:?}: sky {s} vs {sky}"
                );
                assert!(
                    (g - ground as f64).abs() < 1.0,
                    "{palette:?}: ground {g} vs {ground}"
                );
                let want = sky as f64 + CANOPY_CENTRE_FRACTION * (ground - sky) as f64;
                let row = m.row_px.unwrap_or(f64::NAN);
                assert!((row - want).abs() < 1.0, "{palette:?}: {row} vs {want}");
                assert!(m.confidence > 0.9, "{m:?}");
            }
        }
    }

    #[test]
    fn one_edge_uses_the_remembered_band_height() {
        let mut m = BandMeasure::new(BandConfig::default());
        // Learn the band (160 px high) on frames with both edges.
        for k in 0..20 {
            m.measure(&frame(40, 200, Palette::WhiteHot, k));
        }
        // The ground line has left the image: only the sky line at 120.
        let one = m.measure(&frame(120, 400, Palette::WhiteHot, 99));
        let want = 120.0 + CANOPY_CENTRE_FRACTION * 160.0;
        let row = one.row_px.unwrap_or(f64::NAN);
        assert!((row - want).abs() < 1.5, "{row} vs {want}");
        assert!(one.ground_row_px.is_none());
        assert!(one.confidence <= 0.5 && one.confidence > 0.4, "{one:?}");
        // The sky has left the image: the ground line at 150.
        let one = m.measure(&frame(0, 150, Palette::WhiteHot, 98));
        let want = 150.0 - (1.0 - CANOPY_CENTRE_FRACTION) * 160.0;
        assert!(
            (one.row_px.unwrap_or(f64::NAN) - want).abs() < 1.5,
            "{one:?}"
        );
        // A uniform frame has no band; a fresh measure with one edge neither.
        let flat = GrayFrame {
            data: vec![100; 336 * 256],
            ..frame(40, 200, Palette::WhiteHot, 0)
        };
        assert_eq!(m.measure(&flat).row_px, None);
        let fresh =
            BandMeasure::new(BandConfig::default()).measure(&frame(120, 400, Palette::WhiteHot, 1));
        assert_eq!(fresh.row_px, None);
    }

    #[test]
    fn vertical_fov_of_the_vue_pro() {
        // 336 x 256 at 45 deg: f = 168 / tan(22.5 deg) = 405.6 px, 2 atan(128 / f) = 35.03 deg.
        let v = vertical_fov_deg(45.0, 336, 256);
        assert!((v - 35.03).abs() < 0.01, "{v}");
        // 640 x 512 (aspect 1.25, not 1.3125): f = 320 / tan(22.5 deg) = 772.5 px, 36.67 deg.
        assert!((vertical_fov_deg(45.0, 640, 512) - 36.67).abs() < 0.01);
    }

    #[test]
    fn attitude_interpolates_and_bad_options_are_rejected() {
        let a = [(0.0, 1.0), (1.0, 3.0)];
        assert_eq!(interpolate(&a, 0.25), 1.5);
        assert_eq!(interpolate(&a, 5.0), 3.0);
        let e = measure_video(
            Path::new("/nonexistent.mp4"),
            0.0,
            None,
            &BandConfig::default(),
        );
        assert!(matches!(
            e,
            Err(Error::InvalidConfig {
                name: "hfov_deg",
                ..
            })
        ));
        let e = measure_video(
            Path::new("/nonexistent.mp4"),
            45.0,
            Some(&[(1.0, 0.0), (0.5, 0.0)]),
            &BandConfig::default(),
        );
        assert!(matches!(
            e,
            Err(Error::InvalidConfig {
                name: "attitude",
                ..
            })
        ));
    }
}
