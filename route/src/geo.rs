//! WGS-84 geodesy for the planner and the pipeline: distances, bearings,
//! destination points, the local plane around home and row lines.
//!
//! # Method
//! Every computation is on the WGS-84 ellipsoid with Karney's geodesic algorithms
//! (C. F. F. Karney, "Algorithms for geodesics", J. Geodesy 87, 43-55, 2013), as
//! ported by `geographiclib-rs`; they are accurate to about 15 nm. A sphere would
//! make an east-west row at 42.87 N about 0.27 % short (320.83 ft instead of
//! 321.69 ft for the FORMATS.md section 6 example row).
//!
//! * [`distance_ft`], [`bearing_deg`]: the inverse problem (geodesic length, initial
//!   azimuth); [`destination`]: the direct problem.
//! * [`LocalFrame`]: the ellipsoidal azimuthal equidistant projection centred on
//!   home (the construction of GeographicLib's `AzimuthalEquidistant`): a point is
//!   placed at its geodesic distance from home along its geodesic azimuth. Distances
//!   from home are exact; any other distance in the plane is off by about
//!   `(r / R)^2 / 6` relative at `r` from home (`R` = 6371 km), i.e. 4e-8 at 3 km,
//!   so the optimisers work in this plane without losing WGS-84 accuracy.
//! * [`RowLine`]: a row as the geodesic between its two ends. A row position and an
//!   offset map to a point by two direct problems (along the row, then along the
//!   geodesic perpendicular to it, positive to the right of start -> end). A point
//!   maps back by the iterative projection of Baselga and Martinez-Llario (2018,
//!   "Intersection and point-to-line solutions for geodesics on the ellipsoid",
//!   Stud. Geophys. Geod. 62): at the current foot `P(s)`, solve the inverse problem
//!   to the point and move `s` by the distance times the cosine of the angle between
//!   the row and the geodesic to the point, until the step is below a micrometre.

use std::sync::LazyLock;

use geographiclib_rs::{DirectGeodesic, Geodesic, InverseGeodesic};

use crate::Error;
use crate::config::LatLon;

/// Metres per foot (exact, international foot).
pub const M_PER_FT: f64 = 0.3048;

/// Largest number of projection steps in [`RowLine::project`] (it converges in 2-4
/// for points within a few hundred metres of a row).
const PROJECT_MAX_STEPS: usize = 30;
/// Projection stops when a step is below this (m).
const PROJECT_TOL_M: f64 = 1e-6;
/// A row shorter than this (ft) has no direction.
const MIN_ROW_FT: f64 = 1e-3;

/// The WGS-84 ellipsoid (a = 6378137 m, f = 1/298.257223563).
static WGS84: LazyLock<Geodesic> = LazyLock::new(Geodesic::wgs84);

/// Geodesic distance between `a` and `b` on WGS-84 (ft).
///
/// # Example
/// ```
/// use orchard_route::{LatLon, geo::distance_ft};
/// let a = LatLon { lat: 42.8735, lon: -85.2590 };
/// let b = LatLon { lat: 42.8735, lon: -85.2578 };
/// assert!((distance_ft(a, b) - 321.69).abs() < 0.01);
/// ```
pub fn distance_ft(a: LatLon, b: LatLon) -> f64 {
    let s_m: f64 = WGS84.inverse(a.lat, a.lon, b.lat, b.lon);
    s_m / M_PER_FT
}

/// Initial bearing (geodesic azimuth at `a`) from `a` to `b`, degrees clockwise
/// from north in `[0, 360)`; 0 when the points coincide.
pub fn bearing_deg(a: LatLon, b: LatLon) -> f64 {
    let (azi1, _azi2, _a12): (f64, f64, f64) = WGS84.inverse(a.lat, a.lon, b.lat, b.lon);
    azi1.rem_euclid(360.0)
}

/// The point `dist_ft` from `a` along the geodesic leaving `a` at `bearing_deg`
/// (clockwise from north).
pub fn destination(a: LatLon, bearing_deg: f64, dist_ft: f64) -> LatLon {
    let (lat, lon): (f64, f64) = WGS84.direct(a.lat, a.lon, bearing_deg, dist_ft * M_PER_FT);
    LatLon { lat, lon }
}

/// [`destination`] plus the forward azimuth at the far point (deg).
fn destination_azi(a: LatLon, bearing_deg: f64, dist_ft: f64) -> (LatLon, f64) {
    let (lat, lon, azi2): (f64, f64, f64) =
        WGS84.direct(a.lat, a.lon, bearing_deg, dist_ft * M_PER_FT);
    (LatLon { lat, lon }, azi2)
}

/// Geodesic distance (m) and the azimuths at both ends (deg).
fn inverse_m(a: LatLon, b: LatLon) -> (f64, f64, f64) {
    let (s12, azi1, azi2, _a12): (f64, f64, f64, f64) = WGS84.inverse(a.lat, a.lon, b.lat, b.lon);
    (s12, azi1, azi2)
}

/// A point of the local plane: feet east and north of home.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Xy {
    /// Feet east of home.
    pub x: f64,
    /// Feet north of home.
    pub y: f64,
}

impl Xy {
    /// Distance to `o` (ft).
    pub fn dist(self, o: Xy) -> f64 {
        (self.x - o.x).hypot(self.y - o.y)
    }
    /// `self + t (o - self)`.
    pub fn lerp(self, o: Xy, t: f64) -> Xy {
        Xy {
            x: self.x + t * (o.x - self.x),
            y: self.y + t * (o.y - self.y),
        }
    }
}

/// The local plane around home: the ellipsoidal azimuthal equidistant projection
/// (see the module docs for its accuracy).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    origin: LatLon,
}

impl LocalFrame {
    /// The frame centred on `origin`.
    pub fn new(origin: LatLon) -> Self {
        Self { origin }
    }
    /// The frame's centre (home).
    pub fn origin(&self) -> LatLon {
        self.origin
    }
    /// Lat/lon to local feet (east, north).
    pub fn to_xy(&self, p: LatLon) -> Xy {
        let (s_m, azi1, _) = inverse_m(self.origin, p);
        let (sin, cos) = azi1.to_radians().sin_cos();
        let r_ft = s_m / M_PER_FT;
        Xy {
            x: r_ft * sin,
            y: r_ft * cos,
        }
    }
    /// Local feet to lat/lon.
    pub fn to_latlon(&self, p: Xy) -> LatLon {
        let r_ft = p.x.hypot(p.y);
        if r_ft == 0.0 {
            return self.origin;
        }
        destination(self.origin, p.x.atan2(p.y).to_degrees(), r_ft)
    }
}

/// Where a point lies relative to a row line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowPosition {
    /// Distance along the row from its start end to the foot of the perpendicular
    /// geodesic (ft); negative before the start, above the length past the end.
    pub along_ft: f64,
    /// Length of the perpendicular geodesic (ft), positive to the right of the
    /// direction start -> end.
    pub cross_ft: f64,
}

/// A row as the WGS-84 geodesic from its start end (row position 0 ft) to its far end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowLine {
    start: LatLon,
    end: LatLon,
    length_ft: f64,
    azimuth_deg: f64,
}

impl RowLine {
    /// The row from `start` (0 ft) to `end`.
    ///
    /// # Errors
    /// [`Error::Geodesy`] when an end is not a valid lat/lon or the ends coincide.
    ///
    /// # Example
    /// ```
    /// use orchard_route::{LatLon, geo::RowLine};
    /// let row = RowLine::new(
    ///     LatLon { lat: 42.8735, lon: -85.2590 },
    ///     LatLon { lat: 42.8735, lon: -85.2578 },
    /// )?;
    /// let p = row.point_at(100.0, 6.0); // 100 ft along, 6 ft right of the row
    /// assert!((row.along_row_ft(p.lat, p.lon) - 100.0).abs() < 1e-6);
    /// assert!((row.cross_row_ft(p.lat, p.lon) - 6.0).abs() < 1e-6);
    /// # Ok::<(), orchard_route::Error>(())
    /// ```
    pub fn new(start: LatLon, end: LatLon) -> Result<Self, Error> {
        for p in [start, end] {
            if !(p.lat.is_finite() && p.lat.abs() <= 90.0 && p.lon.is_finite()) {
                return Err(Error::Geodesy(format!(
                    "({}, {}) is not a valid lat/lon",
                    p.lat, p.lon
                )));
            }
        }
        let (s_m, azi1, _) = inverse_m(start, end);
        let length_ft = s_m / M_PER_FT;
        if length_ft.is_nan() || length_ft < MIN_ROW_FT {
            return Err(Error::Geodesy(format!(
                "row ends ({}, {}) and ({}, {}) coincide",
                start.lat, start.lon, end.lat, end.lon
            )));
        }
        Ok(Self {
            start,
            end,
            length_ft,
            azimuth_deg: azi1,
        })
    }
    /// The start end (row position 0 ft).
    pub fn start(&self) -> LatLon {
        self.start
    }
    /// The far end.
    pub fn end(&self) -> LatLon {
        self.end
    }
    /// Geodesic length of the row (ft).
    pub fn length_ft(&self) -> f64 {
        self.length_ft
    }
    /// Azimuth of the row at its start end, degrees clockwise from north in `[0, 360)`.
    pub fn azimuth_deg(&self) -> f64 {
        self.azimuth_deg.rem_euclid(360.0)
    }
    /// The point on the row `row_ft` from the start (with its forward azimuth).
    fn foot(&self, row_ft: f64) -> (LatLon, f64) {
        destination_azi(self.start, self.azimuth_deg, row_ft)
    }
    /// Direction of travel along the row at row position `row_ft`, degrees clockwise
    /// from north in `[0, 360)`.
    pub fn heading_deg_at(&self, row_ft: f64) -> f64 {
        self.foot(row_ft).1.rem_euclid(360.0)
    }
    /// The point at row position `row_ft` and `offset_ft` to the right of the
    /// direction start -> end (negative: left), along the geodesic perpendicular to
    /// the row. Positions outside `[0, length]` extend the row's geodesic.
    pub fn point_at(&self, row_ft: f64, offset_ft: f64) -> LatLon {
        let (p, azi) = self.foot(row_ft);
        if offset_ft == 0.0 {
            return p;
        }
        destination(p, azi + 90.0, offset_ft)
    }
    /// Row position (along) and signed offset (cross) of the point `p`.
    pub fn project(&self, p: LatLon) -> RowPosition {
        let mut s_ft = 0.0;
        let mut cross_ft = 0.0;
        for _ in 0..PROJECT_MAX_STEPS {
            let (foot, azi_row) = self.foot(s_ft);
            let (d_m, azi_p, _) = inverse_m(foot, p);
            let (sin, cos) = (azi_p - azi_row).to_radians().sin_cos();
            let step_m = d_m * cos;
            cross_ft = d_m * sin / M_PER_FT;
            s_ft += step_m / M_PER_FT;
            if step_m.abs() < PROJECT_TOL_M {
                break;
            }
        }
        RowPosition {
            along_ft: s_ft,
            cross_ft,
        }
    }
    /// Row position of the point (`lat`, `lon`) (ft from the start end); see [`Self::project`].
    pub fn along_row_ft(&self, lat: f64, lon: f64) -> f64 {
        self.project(LatLon { lat, lon }).along_ft
    }
    /// Signed distance of the point (`lat`, `lon`) from the row (ft, positive to the
    /// right of start -> end); see [`Self::project`].
    pub fn cross_row_ft(&self, lat: f64, lon: f64) -> f64 {
        self.project(LatLon { lat, lon }).cross_ft
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    const START: LatLon = LatLon {
        lat: 42.8735,
        lon: -85.2590,
    };
    const END: LatLon = LatLon {
        lat: 42.8735,
        lon: -85.2578,
    };

    /// The FORMATS.md section 6 example row. Reference: Python `geographiclib` 2.1
    /// (Karney's own implementation), `Geodesic.WGS84.Inverse(42.8735, -85.2590,
    /// 42.8735, -85.2578)`: s12 = 98.04965399531123 m = 321.68521652004995 ft,
    /// azi1 = 89.99959177080834 deg, azi2 = 90.00040822919166 deg.
    #[test]
    fn formats_example_row_is_321_69_ft() -> Result<(), Error> {
        let row = RowLine::new(START, END)?;
        assert_abs_diff_eq!(row.length_ft(), 321.69, epsilon = 0.01);
        assert_abs_diff_eq!(row.length_ft(), 321.685_216_520_049_95, epsilon = 1e-8);
        assert_abs_diff_eq!(
            distance_ft(START, END),
            321.685_216_520_049_95,
            epsilon = 1e-8
        );
        assert_abs_diff_eq!(row.azimuth_deg(), 89.999_591_770_808_34, epsilon = 1e-9);
        assert_abs_diff_eq!(
            bearing_deg(START, END),
            89.999_591_770_808_34,
            epsilon = 1e-9
        );
        assert_abs_diff_eq!(
            row.heading_deg_at(row.length_ft()),
            90.000_408_229_191_66,
            epsilon = 1e-9
        );
        Ok(())
    }

    /// Reference points from Python `geographiclib` 2.1: `Direct(42.8735, -85.2590,
    /// azi1, 100 ft)` then `Direct(foot, azi2 + 90, 6 ft)` (and -6 ft).
    #[test]
    fn point_at_matches_geographiclib() -> Result<(), Error> {
        let row = RowLine::new(START, END)?;
        let cases = [
            (100.0, 0.0, 42.873_500_001_347_18, -85.258_626_964_517_38),
            (100.0, 6.0, 42.873_483_539_059_63, -85.258_626_964_457_05),
            (100.0, -6.0, 42.873_516_463_634_694, -85.258_626_964_577_7),
        ];
        for (s, d, lat, lon) in cases {
            let p = row.point_at(s, d);
            assert_abs_diff_eq!(p.lat, lat, epsilon = 1e-11);
            assert_abs_diff_eq!(p.lon, lon, epsilon = 1e-11);
        }
        Ok(())
    }

    /// Along/cross of an arbitrary point against a brute-force reference: Python
    /// `geographiclib` 2.1, the row position minimising the geodesic distance from the
    /// point to `Direct(start, azi1, s)` (ternary search over s), and that distance.
    /// The minimum is flat (the distance changes by 4e-11 m for a 4e-5 m step in s,
    /// below the solver's noise), so the search fixes the foot only to about 3e-4 ft,
    /// but the distance to 1e-9 ft.
    #[test]
    fn projection_matches_brute_force_minimum() -> Result<(), Error> {
        let row = RowLine::new(START, END)?;
        // 42.8733 N, -85.2581: south of the row (right of eastbound travel).
        let q = LatLon {
            lat: 42.8733,
            lon: -85.2581,
        };
        let pos = row.project(q);
        assert_abs_diff_eq!(pos.along_ft, 241.264_018_330_751_75, epsilon = 5e-4);
        assert_abs_diff_eq!(pos.cross_ft, 72.894_307_737_726_99, epsilon = 1e-7);
        assert_abs_diff_eq!(
            row.along_row_ft(q.lat, q.lon),
            pos.along_ft,
            epsilon = 1e-12
        );
        assert_abs_diff_eq!(
            row.cross_row_ft(q.lat, q.lon),
            pos.cross_ft,
            epsilon = 1e-12
        );
        // Left of the row is negative.
        let north = row.project(LatLon {
            lat: 42.8737,
            lon: -85.2581,
        });
        assert!(north.cross_ft < -70.0, "{north:?}");
        Ok(())
    }

    #[test]
    fn point_at_and_project_round_trip() -> Result<(), Error> {
        // A diagonal row, a few hundred metres long, and offsets on both sides.
        let row = RowLine::new(
            LatLon {
                lat: -33.95,
                lon: 18.42,
            },
            LatLon {
                lat: -33.947,
                lon: 18.4245,
            },
        )?;
        for s in [-20.0, 0.0, 137.5, row.length_ft(), row.length_ft() + 30.0] {
            for d in [-40.0, -6.0, 0.0, 3.0, 25.0] {
                let p = row.point_at(s, d);
                let pos = row.project(p);
                assert_abs_diff_eq!(pos.along_ft, s, epsilon = 1e-6);
                assert_abs_diff_eq!(pos.cross_ft, d, epsilon = 1e-6);
            }
        }
        let e = row.point_at(row.length_ft(), 0.0);
        assert_abs_diff_eq!(distance_ft(e, row.end()), 0.0, epsilon = 1e-6);
        Ok(())
    }

    #[test]
    fn local_frame_is_azimuthal_equidistant() {
        let home = LatLon {
            lat: 42.873,
            lon: -85.258,
        };
        let f = LocalFrame::new(home);
        let p = f.to_xy(END);
        // Distance from home in the plane is the geodesic distance.
        assert_abs_diff_eq!(
            p.dist(Xy::default()),
            distance_ft(home, END),
            epsilon = 1e-9
        );
        let q = f.to_latlon(p);
        assert_abs_diff_eq!(q.lat, END.lat, epsilon = 1e-12);
        assert_abs_diff_eq!(q.lon, END.lon, epsilon = 1e-12);
        // Between two points away from home the plane distance is within 1e-8 of the geodesic.
        let a = f.to_xy(START);
        let rel = (a.dist(p) - distance_ft(START, END)) / distance_ft(START, END);
        assert!(rel.abs() < 1e-8, "{rel}");
        assert_eq!(f.to_latlon(Xy::default()), home);
    }

    #[test]
    fn degenerate_rows_are_refused() {
        assert!(RowLine::new(START, START).is_err());
        assert!(
            RowLine::new(
                LatLon {
                    lat: f64::NAN,
                    lon: 0.0
                },
                END
            )
            .is_err()
        );
    }
}
