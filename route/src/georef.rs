//! A flight pass joined to the orchard map: which mapped row a recording
//! films, where along it the camera looks in each frame, and from that the
//! row's `start_ft`, `direction` and `standoff_ft` (FORMATS.md section 5.2).
//!
//! # Method
//! The camera flies beside the row and looks sideways at the canopy from
//! about `standoff_ft` off the row line. Two sources say where it looks:
//!
//! * **GPS** (the SRT or EXIF records, [`Fix`]): noisy at the metre level
//!   but unbiased. Each fix is projected onto the mapped row's WGS-84
//!   geodesic ([`RowLine::project`]): the foot of the perpendicular gives the
//!   drone's row position `a`, the perpendicular's length its signed offset
//!   `c` (positive to the right of start -> end). The camera should look
//!   across the row: the nominal look azimuth is the row's heading at `a`
//!   minus 90 deg when the drone is right of the row (plus 90 when left). The
//!   gimbal yaw's deviation `d` from it (clockwise) moves the point under the
//!   image centre along the row by `c tan d`, so the look point is
//!   `g = a + c tan d`. The camera-to-canopy distance along the optical axis
//!   is `(|c| - canopy_offset_ft) / (cos d cos p)` (`p`: gimbal pitch). A fix
//!   whose camera looks more than [`GeorefConfig::max_look_error_deg`] away
//!   from the row, that lies beyond [`GeorefConfig::max_standoff_ft`], or more
//!   than [`GeorefConfig::end_margin_ft`] past a row end, is not of this row
//!   and is left out.
//! * **The image track** ([`ImageTrack`]): the stitcher's frame transforms
//!   give each frame's image centre along the panorama, in feet of row from
//!   the first frame: precise from frame to frame (a few hundredths of a
//!   foot) but it drifts over a pass and has no absolute position.
//!
//! They are fused by what each is good at ([`measure_pass`]):
//!
//! * **direction**: the sign of the Theil-Sen slope of `g` against time (the
//!   median of the slopes between fixes half a pass apart): robust to
//!   outliers, and a pass of a few tens of feet moves several GPS sigmas.
//! * **standoff_ft**: the median of the per-fix optical-axis distances.
//! * **start_ft** (row position under the image centre in the first frame):
//!   with an image track, every fix gives `g - u` (`u`: the image track at the
//!   fix's time), one independent estimate of the first frame's position
//!   per fix; their Huber M-estimate of location (start: median; scale:
//!   1.4826 MAD; weight `min(1, 1.345 s / |r|)`) averages the GPS noise down
//!   by the square root of the fix count (30 Hz over a pass: hundreds) while
//!   outliers get little weight. The Theil-Sen slope of `g` against `u` is the
//!   scale check (1 when standoff, field of view and stitch agree): beyond
//!   [`GeorefConfig::max_scale_error`] it is a warning, and a negative slope
//!   (the image track runs against the GPS) an error. Without an image track
//!   (`orchard import`), `g(t)` is fitted by a quadratic in time over the
//!   first [`GeorefConfig::start_window_s`] seconds with Huber weights
//!   (iteratively reweighted least squares) and evaluated at the first
//!   frame's time.
//!
//! Emitters are placed on the map at their row position on the row's
//! geodesic ([`RowLine::point_at`]). The residual spread of `g - u` is
//! reported as the GPS noise actually seen ([`PassGeometry::gps_sigma_ft`]).

use orchard_common::stats::{Quantile, median};

use crate::LatLon;
use crate::geo::{LocalFrame, RowLine};
use orchard_formats::Direction;

/// Settings of the map join. Every default is stated on its field.
#[derive(Debug, Clone, PartialEq)]
pub struct GeorefConfig {
    /// The farthest a filmed row may be from the camera, ft. Default: 100.
    pub max_standoff_ft: f64,
    /// The gimbal yaw may deviate at most this much from looking straight
    /// across the row, degrees. Default: 45.
    pub max_look_error_deg: f64,
    /// Fixes up to this far before the start end or past the far end still
    /// count as along the row, ft. Default: 30.
    pub end_margin_ft: f64,
    /// Fewest usable fixes for a measurement. Default: 10.
    pub min_fixes: usize,
    /// Largest relative disagreement between the image track's scale and the
    /// GPS before a warning. Default: 0.05.
    pub max_scale_error: f64,
    /// Distance from the mapped row line to the canopy face the camera films,
    /// ft (0: the map's rows are drawn on the canopy face, as the renderer's
    /// are; a trunk-line map of a 6 ft wide canopy would use 3). Default: 0.
    pub canopy_offset_ft: f64,
    /// A manifest value that differs from the measured one by more than this
    /// is a warning, ft (FORMATS.md 5.2). Default: 3.
    pub disagree_ft: f64,
    /// Fixes of the first this many seconds fit the start when there is no
    /// image track, s. Default: 20.
    pub start_window_s: f64,
    /// Share of a recording's fixes that must lie along one mapped row for
    /// the recording to be of that row. Default: 0.5.
    pub min_row_share: f64,
}

impl Default for GeorefConfig {
    fn default() -> Self {
        GeorefConfig {
            max_standoff_ft: 100.0,
            max_look_error_deg: 45.0,
            end_margin_ft: 30.0,
            min_fixes: 10,
            max_scale_error: 0.05,
            canopy_offset_ft: 0.0,
            disagree_ft: 3.0,
            start_window_s: 20.0,
            min_row_share: 0.5,
        }
    }
}

/// What can go wrong joining a pass to the map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeorefError {
    /// Too few records with a position fix.
    #[error("only {fixes} of {records} telemetry records have a position fix (need {needed})")]
    NoFix {
        /// Records with a fix.
        fixes: usize,
        /// Records in all.
        records: usize,
        /// Fixes needed.
        needed: usize,
    },
    /// The fixes do not lie along the row (or the camera looks away from it).
    #[error(
        "the telemetry does not run along mapped row {row:?}: {used} of {fixes} fixes lie within \
         {max_standoff_ft} ft of it with the camera looking at it"
    )]
    OffRow {
        /// The mapped row.
        row: String,
        /// Fixes usable for this row.
        used: usize,
        /// Fixes in all.
        fixes: usize,
        /// [`GeorefConfig::max_standoff_ft`].
        max_standoff_ft: f64,
    },
    /// No mapped row has enough of the fixes along it.
    #[error("the telemetry lies off every mapped row ({0})")]
    OffEveryRow(String),
    /// The drone does not move along the row.
    #[error(
        "the camera does not move along the row (it moved {moved_ft:.1} ft while the GPS noise is {noise_ft:.1} ft)"
    )]
    NoMotion {
        /// Along-row distance covered, ft.
        moved_ft: f64,
        /// Robust spread of the GPS along-row positions about the fit, ft.
        noise_ft: f64,
    },
    /// The image track runs against the GPS.
    #[error(
        "the image track runs against the GPS along the row (scale {scale:.2}): the video does not match its telemetry"
    )]
    AgainstGps {
        /// Slope of the GPS positions against the image track.
        scale: f64,
    },
}

/// One telemetry record with a position fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// Seconds from the start of the video.
    pub t_s: f64,
    /// WGS-84 latitude, degrees.
    pub lat_deg: f64,
    /// WGS-84 longitude, degrees.
    pub lon_deg: f64,
    /// Gimbal yaw, degrees clockwise from north, when recorded.
    pub gimbal_yaw_deg: Option<f64>,
    /// Gimbal pitch, degrees (0 level, negative down), when recorded.
    pub gimbal_pitch_deg: Option<f64>,
}

impl Fix {
    /// The records of a telemetry track that have a fix (others are left
    /// out: nothing is invented for them).
    pub fn from_records(records: &[orchard_camera::srt::Record]) -> Vec<Fix> {
        records
            .iter()
            .filter_map(|r| {
                Some(Fix {
                    t_s: r.t_s,
                    lat_deg: r.lat_deg?,
                    lon_deg: r.lon_deg?,
                    gimbal_yaw_deg: r.gimbal_yaw_deg,
                    gimbal_pitch_deg: r.gimbal_pitch_deg,
                })
            })
            .filter(|f| f.t_s.is_finite() && f.lat_deg.is_finite() && f.lon_deg.is_finite())
            .collect()
    }
}

/// Where one fix's camera looks, relative to a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LookSample {
    /// Time, s.
    pub t_s: f64,
    /// Row position under the image centre (yaw-corrected), ft.
    pub look_ft: f64,
    /// Row position of the drone, ft.
    pub drone_ft: f64,
    /// Signed offset of the drone from the row line, ft (positive right of start -> end).
    pub cross_ft: f64,
    /// Camera-to-canopy distance along the optical axis, ft.
    pub standoff_ft: f64,
}

/// The look points of the fixes that film `row` (see the module docs for
/// which are left out), in time order.
pub fn look_samples(row: &RowLine, fixes: &[Fix], cfg: &GeorefConfig) -> Vec<LookSample> {
    let len = row.length_ft();
    let mut out: Vec<LookSample> = fixes
        .iter()
        .filter_map(|f| {
            let p = row.project(LatLon {
                lat: f.lat_deg,
                lon: f.lon_deg,
            });
            let (a, c) = (p.along_ft, p.cross_ft);
            if !(a.is_finite() && c.is_finite())
                || a < -cfg.end_margin_ft
                || a > len + cfg.end_margin_ft
            {
                return None;
            }
            let face_ft = c.abs() - cfg.canopy_offset_ft;
            if face_ft <= 0.0 || face_ft > cfg.max_standoff_ft {
                return None;
            }
            let heading = row.heading_deg_at(a.clamp(0.0, len));
            let nominal = if c > 0.0 {
                heading - 90.0
            } else {
                heading + 90.0
            };
            let d = f
                .gimbal_yaw_deg
                .map_or(0.0, |y| (y - nominal + 180.0).rem_euclid(360.0) - 180.0);
            if d.abs() > cfg.max_look_error_deg {
                return None;
            }
            let pitch = f.gimbal_pitch_deg.unwrap_or(0.0).clamp(-89.0, 89.0);
            let dr = d.to_radians();
            let look_ft = a + c.signum() * face_ft * dr.tan();
            let standoff_ft = face_ft / (dr.cos() * pitch.to_radians().cos());
            Some(LookSample {
                t_s: f.t_s,
                look_ft,
                drone_ft: a,
                cross_ft: c,
                standoff_ft,
            })
        })
        .collect();
    out.sort_by(|x, y| x.t_s.total_cmp(&y.t_s));
    out
}

/// The stitcher's along-row image track: per frame its time and the row
/// distance of its image centre from the first frame's, ft, positive where
/// the panorama's row position grows (as oriented for the flown direction).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImageTrack {
    /// Frame times, s, increasing.
    pub t_s: Vec<f64>,
    /// Image-centre row offset from the first frame, ft (NaN: frame not placed).
    pub offset_ft: Vec<f64>,
}

impl ImageTrack {
    /// The offset at time `t` (linear between frames; `None` outside the
    /// track or next to an unplaced frame).
    pub fn at(&self, t: f64) -> Option<f64> {
        let n = self.t_s.len().min(self.offset_ft.len());
        if n == 0 || t.is_nan() || t < self.t_s[0] - 1e-6 || t > self.t_s[n - 1] + 1e-6 {
            return None;
        }
        let i = self.t_s[..n].partition_point(|&x| x <= t).clamp(1, n) - 1;
        let j = (i + 1).min(n - 1);
        let (a, b) = (self.offset_ft[i], self.offset_ft[j]);
        let span = self.t_s[j] - self.t_s[i];
        let w = if span > 0.0 {
            ((t - self.t_s[i]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let v = a + w * (b - a);
        v.is_finite().then_some(v)
    }
}

/// The row geometry of one pass, measured.
#[derive(Debug, Clone, PartialEq)]
pub struct PassGeometry {
    /// Which way the row position runs as the video plays.
    pub direction: Direction,
    /// Row position under the image centre in the first frame, ft.
    pub start_ft: f64,
    /// Camera-to-canopy distance along the optical axis, ft.
    pub standoff_ft: f64,
    /// Mean speed along the row, ft/s (signed: negative in reverse).
    pub speed_ft_s: f64,
    /// Slope of the GPS positions against the image track (1: they agree);
    /// `None` without an image track.
    pub scale: Option<f64>,
    /// Robust spread of the GPS look positions about the fit, ft.
    pub gps_sigma_ft: f64,
    /// Fixes used.
    pub fixes_used: usize,
    /// Time span the fixes cover, s (first, last).
    pub span_s: (f64, f64),
    /// Problems found (scale disagreement, few fixes).
    pub warnings: Vec<String>,
}

/// Median (nearest rank) of `v`, 0 for an empty slice.
fn med(v: &mut [f64]) -> f64 {
    median(v, Quantile::Linear).unwrap_or(0.0)
}

/// Huber M-estimate of location and the robust scale (1.4826 MAD).
fn huber_location(v: &[f64]) -> (f64, f64) {
    let mut w: Vec<f64> = v.to_vec();
    let mut m = med(&mut w);
    let mut dev: Vec<f64> = v.iter().map(|x| (x - m).abs()).collect();
    let s = (1.4826 * med(&mut dev)).max(1e-9);
    for _ in 0..20 {
        let (mut num, mut den) = (0.0, 0.0);
        for &x in v {
            let r = (x - m).abs();
            let wt = if r <= 1.345 * s { 1.0 } else { 1.345 * s / r };
            num += wt * x;
            den += wt;
        }
        let next = if den > 0.0 { num / den } else { m };
        let done = (next - m).abs() < 1e-9 * s.max(1.0);
        m = next;
        if done {
            break;
        }
    }
    (m, s)
}

/// Theil-Sen slope of `y` against `x` over pairs half the sample apart.
fn theil_sen(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len().min(y.len());
    let h = n / 2;
    if h == 0 {
        return None;
    }
    let mut slopes: Vec<f64> = (0..n - h)
        .filter_map(|i| {
            let dx = x[i + h] - x[i];
            (dx.abs() > 1e-12).then(|| (y[i + h] - y[i]) / dx)
        })
        .collect();
    median(&mut slopes, Quantile::Linear)
}

/// Robust quadratic fit `y = b0 + b1 x + b2 x^2` (Huber IRLS); returns the
/// coefficients.
fn huber_quadratic(x: &[f64], y: &[f64]) -> Option<[f64; 3]> {
    let solve = |w: &[f64]| -> Option<[f64; 3]> {
        let mut ata = nalgebra::Matrix3::<f64>::zeros();
        let mut aty = nalgebra::Vector3::<f64>::zeros();
        for ((&xi, &yi), &wi) in x.iter().zip(y).zip(w) {
            let row = nalgebra::Vector3::new(1.0, xi, xi * xi);
            ata += wi * row * row.transpose();
            aty += wi * yi * row;
        }
        let b = ata.lu().solve(&aty)?;
        Some([b[0], b[1], b[2]])
    };
    let mut w = vec![1.0; x.len()];
    let mut b = solve(&w)?;
    for _ in 0..10 {
        let r: Vec<f64> = x
            .iter()
            .zip(y)
            .map(|(&xi, &yi)| yi - (b[0] + b[1] * xi + b[2] * xi * xi))
            .collect();
        let mut a: Vec<f64> = r.iter().map(|v| v.abs()).collect();
        let s = (1.4826 * med(&mut a)).max(1e-9);
        for (wi, ri) in w.iter_mut().zip(&r) {
            *wi = if ri.abs() <= 1.345 * s {
                1.0
            } else {
                1.345 * s / ri.abs()
            };
        }
        b = solve(&w)?;
    }
    Some(b)
}

/// Measures direction, start and standoff of one pass along `row` (see the
/// module docs). `first_frame_s` is the time of the video's first frame
/// (0 for a video; the first still's time for stills).
///
/// # Errors
/// [`GeorefError::NoFix`] with fewer than [`GeorefConfig::min_fixes`] fixes,
/// [`GeorefError::OffRow`] when too few of them film this row,
/// [`GeorefError::NoMotion`] when the camera does not move along it,
/// [`GeorefError::AgainstGps`] when the image track runs against the GPS.
pub fn measure_pass(
    row_id: &str,
    row: &RowLine,
    fixes: &[Fix],
    image: Option<&ImageTrack>,
    first_frame_s: f64,
    cfg: &GeorefConfig,
) -> Result<PassGeometry, GeorefError> {
    if fixes.len() < cfg.min_fixes {
        return Err(GeorefError::NoFix {
            fixes: fixes.len(),
            records: fixes.len(),
            needed: cfg.min_fixes,
        });
    }
    let samples = look_samples(row, fixes, cfg);
    if samples.len() < cfg.min_fixes
        || (samples.len() as f64) < cfg.min_row_share * fixes.len() as f64
    {
        return Err(GeorefError::OffRow {
            row: row_id.to_string(),
            used: samples.len(),
            fixes: fixes.len(),
            max_standoff_ft: cfg.max_standoff_ft,
        });
    }
    let mut warnings = Vec::new();
    if samples.len() < fixes.len() {
        warnings.push(format!(
            "{} of {} fixes were left out (off the row, or the camera looking away from it)",
            fixes.len() - samples.len(),
            fixes.len()
        ));
    }
    let t: Vec<f64> = samples.iter().map(|s| s.t_s).collect();
    let g: Vec<f64> = samples.iter().map(|s| s.look_ft).collect();
    let speed = theil_sen(&t, &g).unwrap_or(0.0);
    let span = (t[0], t[t.len() - 1]);
    // Spread about the line, to judge whether the motion is real.
    let resid: Vec<f64> = t.iter().zip(&g).map(|(ti, gi)| gi - speed * ti).collect();
    let (_, line_sigma) = huber_location(&resid);
    let moved = (speed * (span.1 - span.0)).abs();
    if !(moved > 3.0 * line_sigma && moved > 1.0) {
        return Err(GeorefError::NoMotion {
            moved_ft: moved,
            noise_ft: line_sigma,
        });
    }
    let direction = if speed >= 0.0 {
        Direction::Forward
    } else {
        Direction::Reverse
    };
    let mut st: Vec<f64> = samples.iter().map(|s| s.standoff_ft).collect();
    let standoff_ft = med(&mut st);
    let (start_ft, scale, gps_sigma_ft) = match image {
        Some(track) => {
            let pairs: Vec<(f64, f64)> = samples
                .iter()
                .filter_map(|s| Some((track.at(s.t_s)?, s.look_ft)))
                .collect();
            if pairs.len() < cfg.min_fixes {
                warnings.push(format!(
                    "only {} fixes fall within the image track; start from the GPS alone",
                    pairs.len()
                ));
                let (s0, sig) = gps_start(&t, &g, first_frame_s, cfg);
                (s0, None, sig)
            } else {
                let u: Vec<f64> = pairs.iter().map(|p| p.0).collect();
                let gg: Vec<f64> = pairs.iter().map(|p| p.1).collect();
                let k = theil_sen(&u, &gg).unwrap_or(f64::NAN);
                if k.is_finite() && k < 0.0 {
                    return Err(GeorefError::AgainstGps { scale: k });
                }
                if !(k.is_finite() && (k - 1.0).abs() <= cfg.max_scale_error) {
                    warnings.push(format!(
                        "the image track and the GPS disagree in scale by {:.1} % (at most {:.0} %): \
                         check the standoff and the camera's field of view",
                        (k - 1.0) * 100.0,
                        cfg.max_scale_error * 100.0
                    ));
                }
                let d: Vec<f64> = u.iter().zip(&gg).map(|(ui, gi)| gi - ui).collect();
                let (s0, sig) = huber_location(&d);
                let at0 = track.at(first_frame_s).unwrap_or(0.0);
                (s0 + at0, Some(k), sig)
            }
        }
        None => {
            let (s0, sig) = gps_start(&t, &g, first_frame_s, cfg);
            (s0, None, sig)
        }
    };
    Ok(PassGeometry {
        direction,
        start_ft,
        standoff_ft,
        speed_ft_s: speed,
        scale,
        gps_sigma_ft,
        fixes_used: samples.len(),
        span_s: span,
        warnings,
    })
}

/// The start from the GPS alone: a robust quadratic in time over the first
/// [`GeorefConfig::start_window_s`], at `t0`; and the residual spread.
fn gps_start(t: &[f64], g: &[f64], t0: f64, cfg: &GeorefConfig) -> (f64, f64) {
    let end = t[0] + cfg.start_window_s;
    let n = t
        .partition_point(|&x| x <= end)
        .max(cfg.min_fixes.min(t.len()));
    let x: Vec<f64> = t[..n].iter().map(|v| v - t0).collect();
    let y = &g[..n];
    match huber_quadratic(&x, y) {
        Some(b) => {
            let r: Vec<f64> = x
                .iter()
                .zip(y)
                .map(|(&xi, &yi)| yi - (b[0] + b[1] * xi + b[2] * xi * xi))
                .collect();
            (b[0], huber_location(&r).1)
        }
        None => huber_location(y),
    }
}

/// How well a recording's fixes fit one mapped row.
#[derive(Debug, Clone, PartialEq)]
pub struct RowCandidate {
    /// Index of the row in the list given to [`assign_row`].
    pub index: usize,
    /// Fixes that film it.
    pub fixes_used: usize,
    /// Median optical-axis distance of those fixes, ft.
    pub median_standoff_ft: f64,
}

/// The mapped row a recording films: the row with the most fixes that film
/// it (ties: the nearest), with at least [`GeorefConfig::min_row_share`] of
/// the fixes.
///
/// # Errors
/// [`GeorefError::NoFix`] with too few fixes, [`GeorefError::OffEveryRow`]
/// (naming the nearest row and its share) when no row qualifies.
pub fn assign_row(
    rows: &[(&str, &RowLine)],
    fixes: &[Fix],
    cfg: &GeorefConfig,
) -> Result<RowCandidate, GeorefError> {
    if fixes.len() < cfg.min_fixes {
        return Err(GeorefError::NoFix {
            fixes: fixes.len(),
            records: fixes.len(),
            needed: cfg.min_fixes,
        });
    }
    let mut best: Option<RowCandidate> = None;
    for (i, (_, line)) in rows.iter().enumerate() {
        let s = look_samples(line, fixes, cfg);
        let mut st: Vec<f64> = s.iter().map(|x| x.standoff_ft).collect();
        let c = RowCandidate {
            index: i,
            fixes_used: s.len(),
            median_standoff_ft: if st.is_empty() {
                f64::INFINITY
            } else {
                med(&mut st)
            },
        };
        let better = best.as_ref().is_none_or(|b| {
            c.fixes_used > b.fixes_used
                || (c.fixes_used == b.fixes_used && c.median_standoff_ft < b.median_standoff_ft)
        });
        if better {
            best = Some(c);
        }
    }
    match best {
        Some(b)
            if b.fixes_used >= cfg.min_fixes
                && b.fixes_used as f64 >= cfg.min_row_share * fixes.len() as f64 =>
        {
            Ok(b)
        }
        Some(b) => Err(GeorefError::OffEveryRow(format!(
            "the best, row {:?}, has {} of {} fixes along it within {} ft, the camera looking at it",
            rows[b.index].0,
            b.fixes_used,
            fixes.len(),
            cfg.max_standoff_ft
        ))),
        None => Err(GeorefError::OffEveryRow("the map has no row".into())),
    }
}

/// Pairs of mapped rows whose lines cross (a map error: rows of an orchard
/// are parallel), by the segment intersection of their ends in the local
/// plane around the first row's start.
pub fn crossing_rows(rows: &[(&str, &RowLine)]) -> Vec<(String, String)> {
    let Some((_, first)) = rows.first() else {
        return Vec::new();
    };
    let frame = LocalFrame::new(first.start());
    let seg: Vec<_> = rows
        .iter()
        .map(|(_, l)| (frame.to_xy(l.start()), frame.to_xy(l.end())))
        .collect();
    let cross = |o: crate::Xy, a: crate::Xy, b: crate::Xy| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut out = Vec::new();
    for i in 0..seg.len() {
        for j in i + 1..seg.len() {
            let (p, q) = seg[i];
            let (r, s) = seg[j];
            let d1 = cross(p, q, r);
            let d2 = cross(p, q, s);
            let d3 = cross(r, s, p);
            let d4 = cross(r, s, q);
            if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
                out.push((rows[i].0.to_string(), rows[j].0.to_string()));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    const M_PER_FT: f64 = 0.3048;

    fn row() -> RowLine {
        let a = LatLon {
            lat: -33.45,
            lon: 148.12,
        };
        let b = crate::geo::destination(a, 37.0, 300.0);
        RowLine::new(a, b).expect("row")
    }

    /// A synthetic pass: the look point runs from `start` at `speed` (ft/s)
    /// with a 0.1 ft/s speed wave; the drone is `side * standoff` off the
    /// row; gimbal yaw off by `yaw_err` deg; GPS noise `sigma_m` per axis.
    #[allow(clippy::too_many_arguments)]
    fn pass(
        line: &RowLine,
        start: f64,
        speed: f64,
        standoff: f64,
        side: f64,
        yaw_err: f64,
        sigma_m: f64,
        seed: u64,
    ) -> (Vec<Fix>, Vec<f64>, ImageTrack) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = Normal::new(0.0, sigma_m).expect("normal");
        let (mut fixes, mut truth, mut track) = (Vec::new(), Vec::new(), ImageTrack::default());
        let mut look = start;
        for i in 0..900 {
            let t = i as f64 / 30.0;
            let yaw = yaw_err * (0.3 * t).sin();
            // look = drone + side*standoff*tan(d)  =>  drone = look - ...
            let drone = look - side * standoff * yaw.to_radians().tan();
            let heading = line.heading_deg_at(drone.clamp(0.0, line.length_ft()));
            let nominal = if side > 0.0 {
                heading - 90.0
            } else {
                heading + 90.0
            };
            let p = line.point_at(drone, side * standoff);
            let p = crate::geo::destination(p, 0.0, n.sample(&mut rng) / M_PER_FT);
            let p = crate::geo::destination(p, 90.0, n.sample(&mut rng) / M_PER_FT);
            fixes.push(Fix {
                t_s: t,
                lat_deg: p.lat,
                lon_deg: p.lon,
                gimbal_yaw_deg: Some(nominal + yaw),
                gimbal_pitch_deg: Some(0.0),
            });
            truth.push(look);
            track.t_s.push(t);
            // The image track: precise, drifting 0.5 % in scale, relative to frame 0.
            track.offset_ft.push((look - start) * 1.005);
            look += (speed + 0.1 * speed.signum() * (0.4 * t).sin()) / 30.0;
        }
        (fixes, truth, track)
    }

    #[test]
    fn measures_start_direction_and_standoff_within_targets() -> Result<(), GeorefError> {
        let line = row();
        let cfg = GeorefConfig::default();
        let mut worst = [0.0f64; 2];
        for seed in 0..20u64 {
            let (dir, start, speed) = if seed % 2 == 0 {
                (Direction::Forward, 12.0 + seed as f64, 1.5)
            } else {
                (Direction::Reverse, 250.0 - seed as f64, -1.5)
            };
            let side = if seed % 3 == 0 { 1.0 } else { -1.0 };
            let (fixes, _, track) = pass(&line, start, speed, 20.0, side, 2.0, 1.0, seed);
            let g = measure_pass("A", &line, &fixes, Some(&track), 0.0, &cfg)?;
            assert_eq!(g.direction, dir, "seed {seed}");
            worst[0] = worst[0].max((g.start_ft - start).abs());
            worst[1] = worst[1].max((g.standoff_ft - 20.0).abs());
            let k = g.scale.unwrap_or(0.0);
            // 450 pairs half a pass apart, 3.3 ft noise over ~20 ft: sd ~0.015.
            assert!((k - 1.0 / 1.005).abs() < 0.05, "scale {k}");
            // GPS alone (import): looser, still within a foot.
            let g = measure_pass("A", &line, &fixes, None, 0.0, &cfg)?;
            assert_eq!(g.direction, dir);
            assert!(
                (g.start_ft - start).abs() < 1.0,
                "seed {seed}: {}",
                g.start_ft
            );
        }
        // 1 m GPS noise (3.28 ft) averaged over 900 fixes: ~0.14 ft.
        assert!(worst[0] < 0.5, "start error {}", worst[0]);
        assert!(worst[1] < 0.5, "standoff error {}", worst[1]);
        Ok(())
    }

    #[test]
    fn yaw_correction_matters() -> Result<(), GeorefError> {
        // A constant 10 deg yaw at 20 ft shifts the look point 3.5 ft.
        let line = row();
        let cfg = GeorefConfig::default();
        let (mut fixes, truth, mut track) = pass(&line, 20.0, 1.5, 20.0, -1.0, 0.0, 0.0, 1);
        // An image track without scale drift.
        track.offset_ft = truth.iter().map(|v| v - truth[0]).collect();
        let (fixes_yawed, _, _) = {
            let mut f = fixes.clone();
            for x in &mut f {
                // Drone really 3.527 ft behind, camera turned 10 deg forward.
                let p = line.project(LatLon {
                    lat: x.lat_deg,
                    lon: x.lon_deg,
                });
                let q = line.point_at(p.along_ft - 20.0 * 10f64.to_radians().tan(), p.cross_ft);
                x.lat_deg = q.lat;
                x.lon_deg = q.lon;
                // Left of the row looking right: forward is counter-clockwise.
                x.gimbal_yaw_deg = x.gimbal_yaw_deg.map(|y| y - 10.0);
            }
            (f, (), ())
        };
        let g = measure_pass("A", &line, &fixes_yawed, Some(&track), 0.0, &cfg)?;
        assert!((g.start_ft - 20.0).abs() < 1e-3, "{}", g.start_ft);
        assert!((g.standoff_ft - 20.0 / 10f64.to_radians().cos()).abs() < 1e-3);
        // Without the yaw the same fixes put the start 3.5 ft back.
        let mut unyawed = fixes_yawed.clone();
        for x in &mut unyawed {
            x.gimbal_yaw_deg = None;
        }
        let g = measure_pass("A", &line, &unyawed, Some(&track), 0.0, &cfg)?;
        assert!((g.start_ft - (20.0 - 20.0 * 10f64.to_radians().tan())).abs() < 1e-3);
        // And the perpendicular fixes without yaw are unchanged.
        for x in &mut fixes {
            x.gimbal_yaw_deg = None;
        }
        let g = measure_pass("A", &line, &fixes, Some(&track), 0.0, &cfg)?;
        assert!((g.start_ft - 20.0).abs() < 1e-3);
        Ok(())
    }

    #[test]
    fn off_row_no_fix_and_no_motion_are_errors() {
        let line = row();
        let cfg = GeorefConfig::default();
        let (fixes, _, _) = pass(&line, 20.0, 1.5, 20.0, 1.0, 0.0, 1.0, 3);
        // 500 ft off the row.
        let far: Vec<Fix> = fixes
            .iter()
            .map(|f| {
                let p = crate::geo::destination(
                    LatLon {
                        lat: f.lat_deg,
                        lon: f.lon_deg,
                    },
                    line.azimuth_deg() + 90.0,
                    500.0,
                );
                Fix {
                    lat_deg: p.lat,
                    lon_deg: p.lon,
                    ..*f
                }
            })
            .collect();
        assert!(matches!(
            measure_pass("A", &line, &far, None, 0.0, &cfg),
            Err(GeorefError::OffRow { .. })
        ));
        assert!(matches!(
            measure_pass("A", &line, &fixes[..3], None, 0.0, &cfg),
            Err(GeorefError::NoFix { .. })
        ));
        // Hovering: no along-row motion.
        let still: Vec<Fix> = fixes.iter().map(|f| fixes[0].with_t(f.t_s)).collect();
        assert!(matches!(
            measure_pass("A", &line, &still, None, 0.0, &cfg),
            Err(GeorefError::NoMotion { .. })
        ));
        // The camera looking away from the row (yaw turned 180 deg).
        let away: Vec<Fix> = fixes
            .iter()
            .map(|f| Fix {
                gimbal_yaw_deg: f.gimbal_yaw_deg.map(|y| y + 180.0),
                ..*f
            })
            .collect();
        assert!(measure_pass("A", &line, &away, None, 0.0, &cfg).is_err());
    }

    impl Fix {
        fn with_t(mut self, t: f64) -> Fix {
            self.t_s = t;
            self
        }
    }

    #[test]
    fn image_track_against_gps_is_an_error() {
        let line = row();
        let (fixes, _, mut track) = pass(&line, 20.0, 1.5, 20.0, 1.0, 0.0, 1.0, 4);
        for v in &mut track.offset_ft {
            *v = -*v;
        }
        assert!(matches!(
            measure_pass(
                "A",
                &line,
                &fixes,
                Some(&track),
                0.0,
                &GeorefConfig::default()
            ),
            Err(GeorefError::AgainstGps { .. })
        ));
    }

    #[test]
    fn assigns_the_filmed_row_and_finds_crossings() -> Result<(), GeorefError> {
        let a = row();
        // Row B 32 ft right of A, parallel; the drone flies 20 ft left of B
        // (12 ft right of A), looking right at B: B is filmed, not A.
        let b = RowLine::new(
            crate::geo::destination(a.start(), a.azimuth_deg() + 90.0, 32.0),
            crate::geo::destination(a.end(), a.heading_deg_at(a.length_ft()) + 90.0, 32.0),
        )
        .expect("row b");
        let (fixes, _, _) = pass(&b, 20.0, 1.5, 20.0, -1.0, 0.0, 1.0, 5);
        let rows = [("A", &a), ("B", &b)];
        let c = assign_row(&rows, &fixes, &GeorefConfig::default())?;
        assert_eq!(c.index, 1);
        assert!((c.median_standoff_ft - 20.0).abs() < 0.5);
        assert!(crossing_rows(&rows).is_empty());
        // A diagonal row across both.
        let x = RowLine::new(a.start(), b.end()).expect("diagonal");
        let y = RowLine::new(b.start(), a.end()).expect("diagonal");
        let rows = [("A", &a), ("X", &x), ("Y", &y)];
        assert_eq!(
            crossing_rows(&rows),
            vec![("X".to_string(), "Y".to_string())]
        );
        Ok(())
    }

    #[test]
    fn huber_and_theil_sen_match_closed_forms() {
        // Symmetric data: the location is the centre; an outlier barely moves it.
        let (m, _) = huber_location(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert!((m - 3.0).abs() < 1e-9);
        let (m, _) = huber_location(&[1.0, 2.0, 3.0, 4.0, 5.0, 1000.0]);
        assert!((m - 3.5).abs() < 1.0, "{m}");
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let y: Vec<f64> = x.iter().map(|v| 2.0 * v + 1.0).collect();
        assert_eq!(theil_sen(&x, &y), Some(2.0));
        let b = huber_quadratic(
            &x,
            &x.iter().map(|v| 1.0 - v + 0.5 * v * v).collect::<Vec<_>>(),
        )
        .expect("fit");
        assert!(
            (b[0] - 1.0).abs() < 1e-9 && (b[1] + 1.0).abs() < 1e-9 && (b[2] - 0.5).abs() < 1e-9
        );
    }
}
