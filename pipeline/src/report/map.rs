//! The offline map of the block in `report.html`: an inline SVG drawn from the
//! report's own positions (rows from their `start`/`end`, fault pins from the
//! emitters' `lat_deg`/`lon_deg`), with a north arrow and a scale bar in metres
//! and feet. No tile server and no network: the page stays self-contained.
//!
//! # Method
//! WGS-84 positions are projected onto the local tangent plane at the centre of
//! what is drawn: east `x = dlon * N(lat0) * cos(lat0)`, north
//! `y = dlat * M(lat0)`, with `M` and `N` the ellipsoid's meridional and
//! prime-vertical radii of curvature at the centre latitude. Across a block of
//! a kilometre the distances are right to better than 0.01 % (the east scale
//! changes with `cos(lat)`, by `tan(lat) * 500 m / 6371 km` at the edges), far
//! below what the scale bar shows. Up is true north (the plane's axes are east
//! and north), so the north arrow points straight up.

use std::fmt::Write as _;

use orchard_formats::faults::{GeoFault, geo_faults, valid_lat_lon};
use orchard_formats::{FT_PER_M, Report, Status};

use super::html::{esc, status_colour, status_words, zone_words};

/// WGS-84 semi-major axis, metres.
const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// Width of the map's SVG coordinate system (it scales to the page width).
const MAP_WIDTH: f64 = 640.0;
/// The tallest the drawn area may get, SVG units (a block long north-south is
/// scaled down to fit).
const MAP_MAX_DRAW_HEIGHT: f64 = 560.0;
/// Side margins, SVG units (room for row labels).
const MAP_PAD_X: f64 = 48.0;
/// Top margin (north arrow) and bottom margin (scale bars), SVG units.
const MAP_PAD_TOP: f64 = 44.0;
const MAP_PAD_BOTTOM: f64 = 64.0;
/// A single point or a one-row block is drawn as at least this many metres across.
const MIN_EXTENT_M: f64 = 30.0;
/// Each scale bar is about this share of the drawn width, before rounding.
const SCALE_BAR_SHARE: f64 = 0.28;
/// Emitter ids are written beside the pins when there are at most this many.
const MAX_PIN_LABELS: usize = 40;
/// Decimal places of the `geo:` URIs (1e-7 deg is about 1 cm).
const GEO_URI_DECIMALS: usize = 7;

/// The local tangent plane at one point of the WGS-84 ellipsoid.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TangentPlane {
    lat0_deg: f64,
    lon0_deg: f64,
    /// Metres per radian of latitude (meridional radius `M`).
    m_per_rad_north: f64,
    /// Metres per radian of longitude (`N * cos(lat0)`).
    m_per_rad_east: f64,
}

impl TangentPlane {
    /// The plane touching the ellipsoid at `(lat0_deg, lon0_deg)`.
    pub(crate) fn new(lat0_deg: f64, lon0_deg: f64) -> Self {
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let phi = lat0_deg.to_radians();
        let w2 = 1.0 - e2 * phi.sin().powi(2);
        let n = WGS84_A_M / w2.sqrt();
        let m = WGS84_A_M * (1.0 - e2) / (w2 * w2.sqrt());
        Self {
            lat0_deg,
            lon0_deg,
            m_per_rad_north: m,
            m_per_rad_east: n * phi.cos(),
        }
    }

    /// `(east, north)` of a position, metres from the touching point.
    pub(crate) fn east_north_m(&self, lat_deg: f64, lon_deg: f64) -> (f64, f64) {
        (
            (lon_deg - self.lon0_deg).to_radians() * self.m_per_rad_east,
            (lat_deg - self.lat0_deg).to_radians() * self.m_per_rad_north,
        )
    }
}

/// The largest of 1, 2, 5 times a power of ten that is at most `x` (`x > 0`).
pub(crate) fn nice_floor(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * p)
        .find(|v| *v <= x * (1.0 + 1e-9))
        .unwrap_or(p)
}

/// A `geo:` URI (RFC 5870) of a WGS-84 position.
pub(crate) fn geo_uri(lat_deg: f64, lon_deg: f64) -> String {
    format!("geo:{lat_deg:.GEO_URI_DECIMALS$},{lon_deg:.GEO_URI_DECIMALS$}")
}

/// The "navigate" link of an emitter, or `None` without a valid position.
pub(crate) fn navigate_link(lat: Option<f64>, lon: Option<f64>, label: &str) -> Option<String> {
    match (lat, lon) {
        (Some(lat), Some(lon)) if valid_lat_lon(lat, lon) => Some(format!(
            r#"<a class="nav" href="{}" title="Open {} in a maps app">Navigate</a><span class="ll">{lat:.6}, {lon:.6}</span>"#,
            geo_uri(lat, lon),
            esc(label)
        )),
        _ => None,
    }
}

/// A drawable row: id and its two ends.
struct RowLine<'a> {
    id: &'a str,
    start: (f64, f64),
    end: (f64, f64),
}

/// The map section of the page (heading, SVG, legend, notes); one line saying
/// there is no map when the report has no positions.
pub(crate) fn map_section(report: &Report) -> String {
    let mut h = String::from(r#"<section class="map" id="map"><h2>Map of the block</h2>"#);
    let rows: Vec<RowLine<'_>> = report
        .rows
        .iter()
        .filter_map(|r| match (r.start, r.end) {
            (Some(s), Some(e))
                if valid_lat_lon(s.lat_deg, s.lon_deg) && valid_lat_lon(e.lat_deg, e.lon_deg) =>
            {
                Some(RowLine {
                    id: &r.id,
                    start: (s.lat_deg, s.lon_deg),
                    end: (e.lat_deg, e.lon_deg),
                })
            }
            _ => None,
        })
        .collect();
    let pins: Vec<GeoFault<'_>> = geo_faults(report);
    let mut points: Vec<(f64, f64)> = rows.iter().flat_map(|r| [r.start, r.end]).collect();
    points.extend(pins.iter().map(|p| (p.lat_deg, p.lon_deg)));
    if points.is_empty() {
        h.push_str(r#"<p class="nomap">No map: this report has no GPS positions (it was inspected without an orchard map and telemetry).</p></section>"#);
        return h;
    }
    // Tangent plane at the centre of the lat/lon box.
    let (mut lat_lo, mut lat_hi, mut lon_lo, mut lon_hi) = (90.0f64, -90.0f64, 180.0f64, -180.0f64);
    for &(lat, lon) in &points {
        lat_lo = lat_lo.min(lat);
        lat_hi = lat_hi.max(lat);
        lon_lo = lon_lo.min(lon);
        lon_hi = lon_hi.max(lon);
    }
    let plane = TangentPlane::new((lat_lo + lat_hi) / 2.0, (lon_lo + lon_hi) / 2.0);
    let xy: Vec<(f64, f64)> = points
        .iter()
        .map(|&(lat, lon)| plane.east_north_m(lat, lon))
        .collect();
    let (mut x_lo, mut x_hi, mut y_lo, mut y_hi) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in &xy {
        x_lo = x_lo.min(x);
        x_hi = x_hi.max(x);
        y_lo = y_lo.min(y);
        y_hi = y_hi.max(y);
    }
    let ex = (x_hi - x_lo).max(MIN_EXTENT_M);
    let ey = (y_hi - y_lo).max(MIN_EXTENT_M.min(ex));
    let draw_w = MAP_WIDTH - 2.0 * MAP_PAD_X;
    // SVG units per metre.
    let s = (draw_w / ex).min(MAP_MAX_DRAW_HEIGHT / ey);
    let draw_h = (y_hi - y_lo).max(0.0) * s;
    let height = (MAP_PAD_TOP + draw_h + MAP_PAD_BOTTOM).max(MAP_PAD_TOP + MAP_PAD_BOTTOM + 60.0);
    let (cx, cy) = ((x_lo + x_hi) / 2.0, (y_lo + y_hi) / 2.0);
    let mid_y = MAP_PAD_TOP + (height - MAP_PAD_TOP - MAP_PAD_BOTTOM) / 2.0;
    let to_svg = |lat: f64, lon: f64| {
        let (x, y) = plane.east_north_m(lat, lon);
        (MAP_WIDTH / 2.0 + (x - cx) * s, mid_y - (y - cy) * s)
    };
    let _ = write!(
        h,
        r##"<svg class="mapsvg" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {MAP_WIDTH} {height:.0}" role="img" aria-label="Map of the block: rows and the emitters to visit"><rect x="0" y="0" width="{MAP_WIDTH}" height="{height:.0}" fill="#eef3ea"/>"##
    );
    // Rows: the line, the 0 ft end marked and labelled, the row id beyond it.
    for r in &rows {
        let (x0, y0) = to_svg(r.start.0, r.start.1);
        let (x1, y1) = to_svg(r.end.0, r.end.1);
        let (dx, dy) = (x0 - x1, y0 - y1);
        let len = dx.hypot(dy).max(1e-9);
        let (ux, uy) = (dx / len, dy / len);
        let anchor = if ux < -0.3 {
            "end"
        } else if ux > 0.3 {
            "start"
        } else {
            "middle"
        };
        let (lx, ly) = (x0 + ux * 12.0, y0 + uy * 12.0 + 4.0);
        let _ = write!(
            h,
            r##"<g class="maprow"><line x1="{x0:.1}" y1="{y0:.1}" x2="{x1:.1}" y2="{y1:.1}" stroke="#6a8f71" stroke-width="4" stroke-linecap="round"/><circle cx="{x1:.1}" cy="{y1:.1}" r="3" fill="#6a8f71"/><circle class="zero" cx="{x0:.1}" cy="{y0:.1}" r="6" fill="#1f2a22"><title>Row {} 0 ft end</title></circle><text x="{lx:.1}" y="{ly:.1}" text-anchor="{anchor}" font-size="13" fill="#1f2a22"><tspan font-weight="700">{}</tspan> 0 ft</text></g>"##,
            esc(r.id),
            esc(r.id),
        );
    }
    // Fault pins, linked to the phone's maps app.
    for p in &pins {
        let (x, y) = to_svg(p.lat_deg, p.lon_deg);
        let e = p.emitter;
        let colour = status_colour(e.status);
        let _ = write!(
            h,
            r#"<a class="pinlink" href="{}"><g class="pin" data-status="{}"><title>{} (row {}, {:.1} ft): {} {}</title><path d="M{x:.1} {y:.1} l-7 -14 a8 8 0 1 1 14 0 z" fill="{colour}" stroke="white" stroke-width="1.5"/><circle cx="{x:.1}" cy="{:.1}" r="2.5" fill="white"/>"#,
            geo_uri(p.lat_deg, p.lon_deg),
            e.status.as_str(),
            esc(&e.id),
            esc(&p.row.id),
            e.position_ft,
            status_words(e.status),
            zone_words(e.zone),
            y - 17.0,
        );
        if pins.len() <= MAX_PIN_LABELS {
            let _ = write!(
                h,
                r#"<text x="{:.1}" y="{:.1}" font-size="12" font-weight="700" fill="{colour}" stroke="white" stroke-width="3" paint-order="stroke">{}</text>"#,
                x + 9.0,
                y - 14.0,
                esc(&e.id)
            );
        }
        h.push_str("</g></a>");
    }
    // North arrow, top right.
    let (nx, ny) = (MAP_WIDTH - 26.0, 10.0);
    let _ = write!(
        h,
        r##"<g class="north" aria-label="north"><path d="M{nx} {ny} l9 26 l-9 -6 l-9 6 z" fill="#1f2a22"/><text x="{nx}" y="{:.0}" text-anchor="middle" font-size="12" font-weight="700" fill="#1f2a22">N</text></g>"##,
        ny + 40.0
    );
    // Scale bars, bottom left: metres above, feet below.
    let target_m = SCALE_BAR_SHARE * draw_w / s;
    let bar_m = nice_floor(target_m);
    let bar_ft = nice_floor(target_m * FT_PER_M);
    let bx = MAP_PAD_X - 30.0;
    let by = height - MAP_PAD_BOTTOM + 26.0;
    for (i, (len_svg, label)) in [
        (bar_m * s, format!("{bar_m} m")),
        (bar_ft / FT_PER_M * s, format!("{bar_ft} ft")),
    ]
    .into_iter()
    .enumerate()
    {
        let y = by + 18.0 * i as f64;
        let _ = write!(
            h,
            r##"<g class="scalebar"><path d="M{bx} {:.1} v5 h{len_svg:.1} v-5" fill="none" stroke="#1f2a22" stroke-width="2"/><text x="{:.1}" y="{:.1}" font-size="12" fill="#1f2a22">{label}</text></g>"##,
            y - 5.0,
            bx + len_svg + 6.0,
            y + 4.0,
        );
    }
    h.push_str("</svg>");
    // Legend.
    h.push_str(r##"<div class="legend maplegend"><span><i class="sw" style="background:#6a8f71"></i>row</span><span><i class="sw round" style="background:#1f2a22"></i>0 ft end of the row</span>"##);
    for st in Status::ALL {
        if pins.iter().any(|p| p.emitter.status == st) {
            let _ = write!(
                h,
                r#"<span><i class="sw round" style="background:{}"></i>{}</span>"#,
                status_colour(st),
                status_words(st)
            );
        }
    }
    h.push_str("</div>");
    let unplaced: Vec<&str> = report
        .rows
        .iter()
        .filter(|r| !rows.iter().any(|l| l.id == r.id))
        .map(|r| r.id.as_str())
        .collect();
    if !unplaced.is_empty() && !rows.is_empty() {
        let _ = write!(
            h,
            r#"<p class="note">Rows without a position on the map: {}.</p>"#,
            esc(&unplaced.join(", "))
        );
    }
    let missing = report
        .rows
        .iter()
        .flat_map(|r| &r.emitters)
        .filter(|e| e.status != Status::Ok)
        .count()
        .saturating_sub(pins.len());
    if missing > 0 {
        let _ = write!(
            h,
            r#"<p class="note">{missing} emitter(s) to check have no trustworthy position and are not on the map; find them by row and feet.</p>"#
        );
    }
    h.push_str(r#"<p class="note">Tap a pin or a "Navigate" link to open the position in a maps app. Drawn from the report's WGS-84 positions on a local flat projection (tangent plane at the block's centre; distances right to better than 0.01 % across a kilometre). Up is north.</p></section>"#);
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Length of one degree of latitude and of longitude on WGS-84, from the
    /// textbook series (e.g. the "length of a degree" tables:
    /// 111132.92 - 559.82 cos 2φ + 1.175 cos 4φ - 0.0023 cos 6φ and
    /// 111412.84 cos φ - 93.5 cos 3φ + 0.118 cos 5φ metres), an independent
    /// reference for the radii of curvature.
    fn degree_lengths_m(lat_deg: f64) -> (f64, f64) {
        let p = lat_deg.to_radians();
        (
            111_132.92 - 559.82 * (2.0 * p).cos() + 1.175 * (4.0 * p).cos()
                - 0.0023 * (6.0 * p).cos(),
            111_412.84 * p.cos() - 93.5 * (3.0 * p).cos() + 0.118 * (5.0 * p).cos(),
        )
    }

    #[test]
    fn tangent_plane_matches_the_degree_lengths() {
        for lat in [0.0, 36.75, 45.0, -33.9, 60.0] {
            let t = TangentPlane::new(lat, -119.77);
            let (lat_m, lon_m) = degree_lengths_m(lat);
            // A small step scaled up, so the linear plane is exact to the series'
            // precision (its truncation leaves up to 3e-7 of the length: 0.05 m).
            let (e, n) = t.east_north_m(lat + 1e-4, -119.77 + 1e-4);
            assert!(
                (n * 1e4 - lat_m).abs() < 0.05,
                "{lat}: {} vs {lat_m}",
                n * 1e4
            );
            assert!(
                (e * 1e4 - lon_m).abs() < 0.05,
                "{lat}: {} vs {lon_m}",
                e * 1e4
            );
        }
    }

    #[test]
    fn nice_numbers_and_geo_uris() {
        assert_eq!(nice_floor(73.0), 50.0);
        assert_eq!(nice_floor(20.0), 20.0);
        assert_eq!(nice_floor(199.0), 100.0);
        assert_eq!(nice_floor(0.34), 0.2);
        assert_eq!(geo_uri(36.7502, -119.7703), "geo:36.7502000,-119.7703000");
        assert_eq!(navigate_link(Some(f64::NAN), Some(1.0), "x"), None);
        assert_eq!(navigate_link(Some(1.0), None, "x"), None);
    }
}
