//! The rendered flight's telemetry and map: a DJI-style `.SRT` beside every
//! video, an `ORCHARD.toml` of the rendered rows (FORMATS.md section 6) and
//! each emitter's true WGS-84 position.
//!
//! # Method
//! Each render is placed on the Earth by its seed ([`GeoPlacement::from_seed`]):
//! row A's 0 ft end at a latitude in [-55, 60] deg and any longitude, its
//! geodesic azimuth anywhere in [0, 360) deg, and the capture date and time
//! (2026, drone local clock). Rows lie side by side to the right of row A
//! (the AB-line rule of the route planner: row `k` starts `k x spacing` along
//! the geodesic perpendicular to row A at its start, and ends likewise at its
//! far end), `standoff + 12 ft` apart so the drone of one row never films
//! another. The map's row lines are the canopy faces the camera films.
//!
//! The drone flies on the left of its row (start -> end), looking right at
//! it (gimbal yaw = row heading + 90 deg, minus the camera's yaw disturbance:
//! a positive truth yaw turns the camera toward growing row position, i.e.
//! counter-clockwise seen from the left). Its position in frame `i` is
//! the truth track's: `row_ft - axis offset` along the row (the image centre
//! minus the optical axis' lean), `standoff` to the left, both by WGS-84
//! direct geodesic problems (Karney, `geographiclib-rs`). GPS noise is added
//! as independent Gaussian steps north and east of `srt_noise_m` (1 sigma per
//! axis) per cue, and the positions are written with 6 decimals as DJI does.
//!
//! The SRT dialect is the bracket one of DJI's 2020+ firmware (Mavic 3
//! Enterprise / M3T, Air 2S), one cue per frame at the video's 30 Hz:
//! ```text
//! 1
//! 00:00:00,000 --> 00:00:00,033
//! <font size="28">FrameCnt: 1, DiffTime: 33ms
//! 2026-05-03 10:14:07.123
//! [iso: 100] [shutter: 1/60.0] [fnum: 1.0] [ev: 0] [focal_len: 9.10] [latitude: 42.873512] [longitude: -85.259012] [rel_alt: 1.753 abs_alt: 231.456] [gb_yaw: 12.3 gb_pitch: -0.2 gb_roll: 0.1] </font>
//! ```

use geographiclib_rs::{DirectGeodesic, Geodesic, InverseGeodesic};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::formats::{EmitterKind, FrameTruth};
use crate::noise;

/// Metres per foot (international foot).
const M_PER_FT: f64 = 0.3048;
/// Tree spacing of the rendered rows, ft.
const RENDER_TREE_SPACING_FT: f64 = 3.0;
/// Extra distance between neighbouring rows beyond the standoff, ft.
const ROW_GAP_FT: f64 = 12.0;

/// Where a render lies on the Earth and when it was flown.
#[derive(Debug, Clone, PartialEq)]
pub struct GeoPlacement {
    /// Latitude of row A's 0 ft end, degrees.
    pub origin_lat_deg: f64,
    /// Longitude of row A's 0 ft end, degrees.
    pub origin_lon_deg: f64,
    /// Geodesic azimuth of row A at its 0 ft end, degrees clockwise from north.
    pub row_bearing_deg: f64,
    /// Ground altitude above sea level, m (the SRT's `abs_alt` minus `rel_alt`).
    pub ground_alt_m: f64,
    /// Day of the year 2026 (0-based) of the flight.
    pub day: u32,
    /// Start of the first run, seconds after local midnight.
    pub start_s: f64,
}

impl GeoPlacement {
    /// The seed's placement (its own random stream: the rest of the render
    /// does not change). `origin` and `bearing_deg` override the drawn ones.
    pub fn from_seed(seed: u64, origin: Option<(f64, f64)>, bearing_deg: Option<f64>) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(noise::mix64(seed ^ 0x6E0_5EED));
        let lat = rng.random_range(-55.0..60.0);
        let lon = rng.random_range(-180.0..180.0);
        let bearing = rng.random_range(0.0..360.0);
        let ground_alt_m = rng.random_range(20.0..600.0);
        let day = rng.random_range(90..270);
        let start_s = rng.random_range(7.0 * 3600.0..16.0 * 3600.0);
        let (lat, lon) = origin.unwrap_or((lat, lon));
        GeoPlacement {
            origin_lat_deg: lat,
            origin_lon_deg: lon,
            row_bearing_deg: bearing_deg.unwrap_or(bearing).rem_euclid(360.0),
            ground_alt_m,
            day,
            start_s,
        }
    }

    /// Distance between neighbouring rows for a render at `standoff_ft`, ft.
    pub fn row_spacing_ft(standoff_ft: f64) -> f64 {
        standoff_ft + ROW_GAP_FT
    }

    /// The geodesic of row `k` (0 = A) of a flight of rows `length_ft` long.
    pub fn row_line(&self, k: usize, length_ft: f64, spacing_ft: f64) -> GeoRow {
        let g = Geodesic::wgs84();
        let (a_lat, a_lon) = (self.origin_lat_deg, self.origin_lon_deg);
        let (z_lat, z_lon, az_end): (f64, f64, f64) =
            g.direct(a_lat, a_lon, self.row_bearing_deg, length_ft * M_PER_FT);
        let o = k as f64 * spacing_ft * M_PER_FT;
        let (s_lat, s_lon): (f64, f64) = g.direct(a_lat, a_lon, self.row_bearing_deg + 90.0, o);
        let (e_lat, e_lon): (f64, f64) = g.direct(z_lat, z_lon, az_end + 90.0, o);
        GeoRow::new((s_lat, s_lon), (e_lat, e_lon))
    }

    /// ISO 8601 capture time `t_s` seconds after the first run's start
    /// (`YYYY-MM-DD HH:MM:SS.mmm` as DJI writes it when `dji`, else with a `T`).
    pub fn timestamp(&self, t_s: f64, dji: bool) -> String {
        let total_ms = ((self.start_s + t_s) * 1000.0).round() as u64;
        let (ms, s) = (total_ms % 1000, total_ms / 1000);
        let (hh, mm, ss) = ((s / 3600) % 24, (s / 60) % 60, s % 60);
        let (month, dom) = month_day(self.day + (s / 86_400) as u32);
        let sep = if dji { ' ' } else { 'T' };
        format!("2026-{month:02}-{dom:02}{sep}{hh:02}:{mm:02}:{ss:02}.{ms:03}")
    }
}

/// Month and day of month of day `d` (0-based) of 2026 (not a leap year).
fn month_day(d: u32) -> (u32, u32) {
    const DAYS: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    let mut d = d % 365;
    for (m, &n) in DAYS.iter().enumerate() {
        if d < n {
            return (m as u32 + 1, d + 1);
        }
        d -= n;
    }
    (12, 31)
}

/// A rendered row on the ellipsoid: the geodesic from its 0 ft end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoRow {
    /// 0 ft end (lat, lon), degrees.
    pub start: (f64, f64),
    /// Far end (lat, lon), degrees.
    pub end: (f64, f64),
    azimuth_deg: f64,
}

impl GeoRow {
    fn new(start: (f64, f64), end: (f64, f64)) -> Self {
        let (_s, azi1, _azi2, _a): (f64, f64, f64, f64) =
            Geodesic::wgs84().inverse(start.0, start.1, end.0, end.1);
        GeoRow {
            start,
            end,
            azimuth_deg: azi1,
        }
    }

    /// The point `row_ft` along the row and `right_ft` to the right of it
    /// (negative: left), with the row's heading there.
    pub fn point(&self, row_ft: f64, right_ft: f64) -> ((f64, f64), f64) {
        let g = Geodesic::wgs84();
        let (lat, lon, azi): (f64, f64, f64) = g.direct(
            self.start.0,
            self.start.1,
            self.azimuth_deg,
            row_ft * M_PER_FT,
        );
        if right_ft == 0.0 {
            return ((lat, lon), azi);
        }
        let (plat, plon): (f64, f64) = g.direct(lat, lon, azi + 90.0, right_ft * M_PER_FT);
        ((plat, plon), azi)
    }
}

/// What the SRT writer needs of a run.
pub struct SrtRun<'a> {
    /// The run's true camera track (one entry per video frame).
    pub frames: &'a [FrameTruth],
    /// The row it films.
    pub row: &'a GeoRow,
    /// Camera-to-canopy distance, ft.
    pub standoff_ft: f64,
    /// Along-row lean of the optical axis in each frame, ft (image centre
    /// minus the camera's own row position).
    pub axis_offset_ft: &'a [f64],
    /// Seconds after the flight's first run at which this video starts.
    pub start_offset_s: f64,
    /// Noise seed.
    pub seed: u64,
}

/// The `.SRT` text of one run (see the module docs for the dialect).
pub fn srt_text(run: &SrtRun<'_>, place: &GeoPlacement, noise_m: f64, fps: f64) -> String {
    use std::fmt::Write as _;
    let g = Geodesic::wgs84();
    let mut rng = ChaCha8Rng::seed_from_u64(noise::mix64(run.seed ^ 0x5A7));
    let normal = Normal::new(0.0, noise_m.max(0.0)).ok();
    let mut out = String::with_capacity(run.frames.len() * 330);
    let ms = |i: usize| ((i as f64) * 1000.0 / fps).round() as u64;
    let stamp = |t: u64| {
        format!(
            "{:02}:{:02}:{:02},{:03}",
            t / 3_600_000,
            (t / 60_000) % 60,
            (t / 1000) % 60,
            t % 1000
        )
    };
    for (i, f) in run.frames.iter().enumerate() {
        let lean = run.axis_offset_ft.get(i).copied().unwrap_or(0.0);
        let ((mut lat, mut lon), heading) = run.row.point(f.row_ft - lean, -run.standoff_ft);
        if let Some(n) = normal {
            let (north, east) = (n.sample(&mut rng), n.sample(&mut rng));
            let (a, b): (f64, f64) = g.direct(lat, lon, 0.0, north);
            let (c, d): (f64, f64) = g.direct(a, b, 90.0, east);
            (lat, lon) = (c, d);
        }
        let yaw = (heading + 90.0 - f.yaw_deg + 180.0).rem_euclid(360.0) - 180.0;
        let rel_alt = f.height_ft * M_PER_FT;
        let (t0, t1) = (ms(i), ms(i + 1));
        let _ = write!(
            out,
            "{}\n{} --> {}\n<font size=\"28\">FrameCnt: {}, DiffTime: {}ms\n{}\n\
             [iso: 100] [shutter: 1/60.0] [fnum: 1.0] [ev: 0] [focal_len: 9.10] \
             [latitude: {lat:.6}] [longitude: {lon:.6}] [rel_alt: {rel_alt:.3} abs_alt: {:.3}] \
             [gb_yaw: {yaw:.1} gb_pitch: {:.1} gb_roll: {:.1}] </font>\n\n",
            i + 1,
            stamp(t0),
            stamp(t1),
            i + 1,
            t1 - t0,
            place.timestamp(run.start_offset_s + t0 as f64 / 1000.0, true),
            place.ground_alt_m + rel_alt,
            f.pitch_deg,
            f.roll_deg,
        );
    }
    out
}

/// The `ORCHARD.toml` of a rendered flight (FORMATS.md section 6).
pub fn orchard_toml(
    place: &GeoPlacement,
    length_ft: f64,
    rows: usize,
    spacing_ft: f64,
    emitter: EmitterKind,
    emitter_spacing_ft: f64,
) -> Result<String, toml::ser::Error> {
    #[derive(serde::Serialize)]
    struct LatLon {
        lat: f64,
        lon: f64,
    }
    #[derive(serde::Serialize)]
    struct Block {
        id: String,
        row_start: LatLon,
        row_end: LatLon,
        row_spacing_ft: f64,
        rows: usize,
        row_prefix: String,
        tree_spacing_ft: f64,
        trees_per_section: u32,
        emitter: EmitterKind,
    }
    #[derive(serde::Serialize)]
    struct Doc {
        home: LatLon,
        block: Vec<Block>,
    }
    let a = place.row_line(0, length_ft, spacing_ft);
    // The planner's draft manifest puts three manifolds per section, L/3
    // apart from L/6 (`route::export::thermal_manifest`): a section of three
    // emitter spacings gives the rendered layout (first at half a spacing).
    let section_ft = 3.0 * emitter_spacing_ft;
    let trees = (section_ft / RENDER_TREE_SPACING_FT).round();
    let (tree_spacing_ft, trees_per_section) =
        if trees >= 1.0 && (trees * RENDER_TREE_SPACING_FT - section_ft).abs() < 1e-9 {
            (RENDER_TREE_SPACING_FT, trees as u32)
        } else {
            (section_ft / 9.0, 9)
        };
    // Home: 30 ft behind row A's start, on the drone's side.
    let ((hlat, hlon), _) = a.point(-30.0, -30.0);
    let doc = Doc {
        home: LatLon {
            lat: hlat,
            lon: hlon,
        },
        block: vec![Block {
            id: "rendered".into(),
            row_start: LatLon {
                lat: a.start.0,
                lon: a.start.1,
            },
            row_end: LatLon {
                lat: a.end.0,
                lon: a.end.1,
            },
            row_spacing_ft: spacing_ft,
            rows,
            row_prefix: "A".into(),
            tree_spacing_ft,
            trees_per_section,
            emitter,
        }],
    };
    let body = toml::to_string(&doc)?;
    Ok(format!(
        "# The rows of a flight rendered by `orchard dataset render` (FORMATS.md section 6).\n\
         # Each row line is the canopy face the camera films; rows lie to the right of row A.\n\n{body}"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_and_times_are_iso_8601() {
        let p = GeoPlacement {
            origin_lat_deg: 0.0,
            origin_lon_deg: 0.0,
            row_bearing_deg: 0.0,
            ground_alt_m: 0.0,
            day: 31 + 28 + 1,
            start_s: 10.0 * 3600.0 + 59.0 * 60.0 + 59.5,
        };
        assert_eq!(p.timestamp(0.0, false), "2026-03-02T10:59:59.500");
        assert_eq!(p.timestamp(0.6, true), "2026-03-02 11:00:00.100");
    }

    #[test]
    fn rows_are_parallel_and_spaced() {
        let p = GeoPlacement::from_seed(3, Some((42.8735, -85.2590)), Some(90.0));
        let a = p.row_line(0, 300.0, 32.0);
        let b = p.row_line(1, 300.0, 32.0);
        let g = Geodesic::wgs84();
        let d = |x: (f64, f64), y: (f64, f64)| -> f64 {
            let s: f64 = g.inverse(x.0, x.1, y.0, y.1);
            s / M_PER_FT
        };
        assert!((d(a.start, a.end) - 300.0).abs() < 1e-6);
        assert!((d(a.start, b.start) - 32.0).abs() < 1e-6);
        assert!((d(a.end, b.end) - 32.0).abs() < 1e-6);
        // Row B is to the right of an eastward row A: south.
        assert!(b.start.0 < a.start.0);
        // A point 20 ft left of A at 100 ft is 20 ft from A's point at 100 ft.
        let (on, _) = a.point(100.0, 0.0);
        let (left, _) = a.point(100.0, -20.0);
        assert!((d(on, left) - 20.0).abs() < 1e-6);
        assert!(left.0 > on.0);
    }
}
