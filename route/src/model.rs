//! The orchard geometry: a local plane around home, rows and their sections.
//!
//! # Section ids
//! Section `k` (1-based) of row `R` is `"R-k"` and covers row positions
//! `[(k-1) L, k L)` from the row's start end, `L = trees_per_section x tree_spacing_ft`
//! (the last one may be shorter). A section is what one in-line flow sensor watches:
//! three manifolds of three emitters (thesis 5.2.4), i.e. the manifolds
//! `R(3k-2)`, `R(3k-1)`, `R(3k)` in the thermal pipeline's emitter numbering
//! (FORMATS.md section 1: row `A`, manifolds `A1..A13`). See [`section_emitters`].

use std::path::Path;

use crate::Error;
use crate::config::{BlockConfig, LatLon, OrchardConfig, RowSide};
pub use crate::geo::{LocalFrame, M_PER_FT, Xy};
use crate::geo::{RowLine, destination};

/// Manifolds watched by one in-line sensor (thesis 5.2.4).
pub const MANIFOLDS_PER_SECTION: u32 = 3;

/// One orchard row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Row id (`"A"`, `"B"`, ... or `"N1"`, ...).
    pub id: String,
    /// Id of the block the row belongs to.
    pub block: String,
    /// The row on the WGS-84 ellipsoid (start end = row position 0 ft).
    pub line: RowLine,
    /// Start end in the local plane.
    pub start: Xy,
    /// Far end in the local plane.
    pub end: Xy,
    /// Section length (ft).
    pub section_length_ft: f64,
    /// Number of sections.
    pub sections: u32,
    /// Emitter type of the row (its block's `emitter`).
    pub emitter: orchard_formats::EmitterKind,
}

impl Row {
    /// Row length: the geodesic between its ends (ft).
    pub fn length_ft(&self) -> f64 {
        self.line.length_ft()
    }
    /// Row positions (ft from the start end) of the two ends of section `k`
    /// (1-based). `None` when `k` is not a section of this row.
    pub fn section_range_ft(&self, k: u32) -> Option<(f64, f64)> {
        if k == 0 || k > self.sections {
            return None;
        }
        let len = self.length_ft();
        let a = (f64::from(k - 1) * self.section_length_ft).min(len);
        let b = (f64::from(k) * self.section_length_ft).min(len);
        Some((a, b))
    }
    /// The two ends of section `k` (1-based) in the local plane, from the start end
    /// outwards. `None` when `k` is not a section of this row.
    pub fn section_span(&self, k: u32, frame: &LocalFrame) -> Option<(Xy, Xy)> {
        let (a, b) = self.section_range_ft(k)?;
        Some((
            frame.to_xy(self.line.point_at(a, 0.0)),
            frame.to_xy(self.line.point_at(b, 0.0)),
        ))
    }
}

/// The id of section `k` of row `row`: `"A-3"`.
pub fn section_id(row: &str, k: u32) -> String {
    format!("{row}-{k}")
}

/// The manifold ids (thermal report emitter ids) an in-line sensor of section `k`
/// watches: `section_emitters("A", 2) == ["A4", "A5", "A6"]`.
pub fn section_emitters(row: &str, k: u32) -> Vec<String> {
    let first = (k.saturating_sub(1)) * MANIFOLDS_PER_SECTION + 1;
    (first..first + MANIFOLDS_PER_SECTION)
        .map(|m| format!("{row}{m}"))
        .collect()
}

/// The section (1-based) holding manifold number `m` (1-based): the inverse of [`section_emitters`].
pub fn section_of_manifold(m: u32) -> u32 {
    m.saturating_sub(1) / MANIFOLDS_PER_SECTION + 1
}

/// Row ids of a block: a one-letter prefix counts in letters (A, B, ..., Z, AA, ...);
/// any other prefix is followed by 1, 2, ....
pub fn row_ids(prefix: &str, count: usize) -> Vec<String> {
    let mut chars = prefix.chars();
    match (chars.next(), chars.next()) {
        (Some(c), None) if c.is_ascii_uppercase() => {
            let first = (c as u8 - b'A') as usize;
            (0..count).map(|i| letters(first + i)).collect()
        }
        _ => (1..=count).map(|i| format!("{prefix}{i}")).collect(),
    }
}

/// Spreadsheet column name of index `n` (0 = A, 25 = Z, 26 = AA).
fn letters(mut n: usize) -> String {
    let mut s = Vec::new();
    loop {
        s.push(b'A' + (n % 26) as u8);
        if n < 26 {
            break;
        }
        n = n / 26 - 1;
    }
    s.reverse();
    String::from_utf8_lossy(&s).into_owned()
}

/// The orchard in local coordinates.
#[derive(Debug, Clone)]
pub struct Orchard {
    /// The parsed description.
    pub config: OrchardConfig,
    /// Local plane centred on home (home is `Xy { x: 0, y: 0 }`).
    pub frame: LocalFrame,
    /// Every row of every block, in flight order.
    pub rows: Vec<Row>,
}

impl Orchard {
    /// Builds the rows; `base_dir` is where relative `rows_geojson` paths are read from.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] on degenerate geometry or duplicate row ids,
    /// [`Error::Parse`] on a bad rows GeoJSON, [`Error::Io`] when it cannot be read.
    pub fn new(config: OrchardConfig, base_dir: &Path) -> Result<Self, Error> {
        config.validate()?;
        let frame = LocalFrame::new(config.home);
        let mut rows = Vec::new();
        for b in &config.blocks {
            let lines = block_lines(b, base_dir)?;
            let section_length_ft = b.tree_spacing_ft * f64::from(b.trees_per_section);
            for (id, (a, z)) in lines {
                let line = RowLine::new(a, z)
                    .ok()
                    .filter(|l| l.length_ft() > MIN_ROW_FT);
                let Some(line) = line else {
                    return Err(Error::InvalidConfig {
                        field: format!("block {}: row {id}", b.id),
                        reason: format!(
                            "row is {:.2} ft long; its two ends must differ",
                            crate::geo::distance_ft(a, z)
                        ),
                    });
                };
                let len = line.length_ft();
                // The same limit as a flight manifest's rows (FORMATS.md section 1).
                if len > MAX_ROW_LENGTH_FT {
                    return Err(Error::InvalidConfig {
                        field: format!("block {}: row {id}", b.id),
                        reason: format!(
                            "row is {len:.0} ft long; a row may be at most {MAX_ROW_LENGTH_FT} ft"
                        ),
                    });
                }
                let sections_f = (len / section_length_ft - 1e-9).ceil().max(1.0);
                if sections_f > f64::from(MAX_SECTIONS_PER_ROW) {
                    return Err(Error::InvalidConfig {
                        field: format!("block {}: tree_spacing_ft", b.id),
                        reason: format!(
                            "row {id} would have {sections_f:.0} sections; at most {MAX_SECTIONS_PER_ROW}"
                        ),
                    });
                }
                if rows.iter().any(|r: &Row| r.id == id) {
                    return Err(Error::InvalidConfig {
                        field: format!("block {}: row_prefix", b.id),
                        reason: format!("row id {id} is used twice; row ids must be unique"),
                    });
                }
                let sections = sections_f as u32;
                rows.push(Row {
                    id,
                    block: b.id.clone(),
                    start: frame.to_xy(line.start()),
                    end: frame.to_xy(line.end()),
                    line,
                    section_length_ft,
                    sections,
                    emitter: b.emitter,
                });
            }
        }
        Ok(Self {
            config,
            frame,
            rows,
        })
    }

    /// Index of row `id`.
    pub fn row_index(&self, id: &str) -> Option<usize> {
        self.rows.iter().position(|r| r.id == id)
    }
}

/// The longest row (ft): the flight manifest's limit.
pub use orchard_formats::manifest::MAX_ROW_LENGTH_FT;
/// The most sections one row may have (checked before any per-section work).
pub const MAX_SECTIONS_PER_ROW: u32 = 10_000;

/// Shortest row (ft): a row must have a direction.
const MIN_ROW_FT: f64 = 1.0;

/// A row id and its two ends.
type RowEnds = (String, (LatLon, LatLon));

/// The rows of a block on the ellipsoid. AB-line rows: row `i` (0-based) starts
/// `i x row_spacing_ft` from `row_start` along the geodesic perpendicular to the
/// first row there, and ends likewise from `row_end` (perpendicular to the first
/// row at its far end), so the rows stay `row_spacing_ft` apart at both ends.
fn block_lines(b: &BlockConfig, base_dir: &Path) -> Result<Vec<RowEnds>, Error> {
    if let Some(path) = &b.rows_geojson {
        let full = base_dir.join(path);
        let text = std::fs::read_to_string(&full)?;
        let lines = parse_row_lines(&text, &full.display().to_string())?;
        let ids = row_ids(&b.row_prefix, lines.len());
        return Ok(lines
            .into_iter()
            .zip(ids)
            .map(|((id, a, z), auto)| (id.unwrap_or(auto), (a, z)))
            .collect());
    }
    let (Some(s), Some(e), Some(spacing), Some(n)) =
        (b.row_start, b.row_end, b.row_spacing_ft, b.rows)
    else {
        return Err(Error::InvalidConfig {
            field: format!("block {}", b.id),
            reason: "needs row_start, row_end, row_spacing_ft and rows".into(),
        });
    };
    let Some(first) = RowLine::new(s, e)
        .ok()
        .filter(|l| l.length_ft() > MIN_ROW_FT)
    else {
        return Err(Error::InvalidConfig {
            field: format!("block {}: row_end", b.id),
            reason: "row_start and row_end are the same point".into(),
        });
    };
    // Right of the direction of travel is the azimuth + 90 deg.
    let side_deg = match b.row_side {
        RowSide::Right => 90.0,
        RowSide::Left => -90.0,
    };
    let az_start = first.azimuth_deg() + side_deg;
    let az_end = first.heading_deg_at(first.length_ft()) + side_deg;
    Ok(row_ids(&b.row_prefix, n)
        .into_iter()
        .enumerate()
        .map(|(i, id)| {
            let o = i as f64 * spacing;
            (id, (destination(s, az_start, o), destination(e, az_end, o)))
        })
        .collect())
}

/// Reads row lines from a GeoJSON FeatureCollection of LineStrings (`[lon, lat]`).
fn parse_row_lines(text: &str, file: &str) -> Result<Vec<(Option<String>, LatLon, LatLon)>, Error> {
    let err = |m: String| Error::Parse {
        file: file.to_string(),
        message: m,
    };
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| err(e.to_string()))?;
    let features = v
        .get("features")
        .and_then(|f| f.as_array())
        .ok_or_else(|| err("expected a FeatureCollection with \"features\"".into()))?;
    let mut out = Vec::new();
    for (i, f) in features.iter().enumerate() {
        let geom = f
            .get("geometry")
            .ok_or_else(|| err(format!("feature {i}: no geometry")))?;
        if geom.get("type").and_then(|t| t.as_str()) != Some("LineString") {
            return Err(err(format!("feature {i}: geometry must be a LineString")));
        }
        let coords = geom
            .get("coordinates")
            .and_then(|c| c.as_array())
            .filter(|c| c.len() >= 2)
            .ok_or_else(|| err(format!("feature {i}: needs at least two coordinates")))?;
        let pt = |c: &serde_json::Value| -> Result<LatLon, Error> {
            let lon = c.get(0).and_then(|x| x.as_f64());
            let lat = c.get(1).and_then(|x| x.as_f64());
            match (lon, lat) {
                (Some(lon), Some(lat)) => Ok(LatLon { lat, lon }),
                _ => Err(err(format!("feature {i}: coordinates must be [lon, lat]"))),
            }
        };
        let a = pt(&coords[0])?;
        let z = pt(&coords[coords.len() - 1])?;
        let id = f
            .get("properties")
            .and_then(|p| p.get("id"))
            .and_then(|x| x.as_str())
            .map(str::to_string);
        out.push((id, a, z));
    }
    if out.is_empty() {
        return Err(err("no row lines".into()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn row_ids_letters_and_numbers() {
        assert_eq!(row_ids("A", 3), ["A", "B", "C"]);
        assert_eq!(row_ids("Y", 4), ["Y", "Z", "AA", "AB"]);
        assert_eq!(row_ids("N", 2), ["N", "O"]);
        assert_eq!(row_ids("east-", 2), ["east-1", "east-2"]);
        assert_eq!(letters(26 + 26 * 26), "AAA");
    }

    #[test]
    fn section_emitters_round_trip() {
        assert_eq!(section_emitters("A", 1), ["A1", "A2", "A3"]);
        assert_eq!(section_emitters("A", 5), ["A13", "A14", "A15"]);
        for m in 1..40 {
            let k = section_of_manifold(m);
            assert!(section_emitters("B", k).contains(&format!("B{m}")));
        }
    }

    #[test]
    fn local_frame_round_trip_and_scale() {
        let f = LocalFrame::new(LatLon {
            lat: 42.873,
            lon: -85.258,
        });
        let p = LatLon {
            lat: 42.8735,
            lon: -85.2578,
        };
        let q = f.to_latlon(f.to_xy(p));
        assert_relative_eq!(q.lat, p.lat, epsilon = 1e-12);
        assert_relative_eq!(q.lon, p.lon, epsilon = 1e-12);
        // One arc minute of latitude north of home on WGS-84: 6074.498281701749 ft
        // (Python geographiclib 2.1, Geodesic.WGS84.Inverse(42.873, -85.258,
        // 42.873 + 1/60, -85.258)); a sphere of mean radius gives 6078.9 ft.
        let d = f.to_xy(LatLon {
            lat: 42.873 + 1.0 / 60.0,
            lon: -85.258,
        });
        assert_relative_eq!(d.y, 6_074.498_281_701_749, epsilon = 1e-6);
        assert!(d.x.abs() < 1e-9);
    }

    #[test]
    fn ab_line_rows_are_parallel_and_spaced() -> Result<(), Error> {
        let cfg = OrchardConfig::from_toml(include_str!("../data/ORCHARD.toml"), "x")?;
        let o = Orchard::new(cfg, Path::new("."))?;
        assert_eq!(o.rows.len(), 8);
        assert_eq!(o.rows[7].id, "H");
        for w in o.rows.windows(2) {
            assert_relative_eq!(w[0].start.dist(w[1].start), 12.0, epsilon = 1e-6);
            assert_relative_eq!(w[0].length_ft(), w[1].length_ft(), epsilon = 1e-6);
        }
        // Row A runs east; "right" is south, so row B is south of row A.
        assert!(o.rows[1].start.y < o.rows[0].start.y);
        let r = &o.rows[0];
        // WGS-84 geodesic length of the FORMATS.md example row (see geo::tests).
        assert_relative_eq!(r.length_ft(), 321.685_216_520_049_95, epsilon = 1e-6);
        // Every row's ends are 12 ft from the first row's, on the ellipsoid too.
        let h = &o.rows[7];
        assert_relative_eq!(
            crate::geo::distance_ft(r.line.start(), h.line.start()),
            84.0,
            epsilon = 1e-6
        );
        assert_relative_eq!(
            r.line.cross_row_ft(h.line.end().lat, h.line.end().lon),
            84.0,
            epsilon = 1e-4
        );
        assert_eq!(r.sections, (r.length_ft() / 27.0).ceil() as u32);
        let (a, b) = r
            .section_span(1, &o.frame)
            .ok_or(Error::Plot("span".into()))?;
        assert_relative_eq!(a.dist(b), 27.0, epsilon = 1e-6);
        assert!(r.section_span(r.sections + 1, &o.frame).is_none());
        Ok(())
    }

    #[test]
    fn rows_from_geojson_lines() -> Result<(), Error> {
        let dir = tempfile::tempdir()?;
        let rows = r#"{"type": "FeatureCollection", "features": [
          {"type": "Feature", "properties": {"id": "W1"},
           "geometry": {"type": "LineString", "coordinates": [[-85.2590, 42.8735], [-85.2584, 42.8735], [-85.2578, 42.8735]]}},
          {"type": "Feature", "properties": {},
           "geometry": {"type": "LineString", "coordinates": [[-85.2590, 42.87340], [-85.2578, 42.87340]]}}]}"#;
        std::fs::write(dir.path().join("rows.geojson"), rows)?;
        let text = r#"
[home]
lat = 42.873
lon = -85.258
[[block]]
id = "west"
rows_geojson = "rows.geojson"
row_prefix = "W"
"#;
        let o = Orchard::new(OrchardConfig::from_toml(text, "t")?, dir.path())?;
        assert_eq!(o.rows.len(), 2);
        assert_eq!(o.rows[0].id, "W1");
        assert_eq!(o.rows[1].id, "X");
        // The row runs from the first to the last coordinate, [lon, lat] order.
        let a = o.frame.to_latlon(o.rows[0].start);
        assert_relative_eq!(a.lon, -85.2590, epsilon = 1e-9);
        assert_relative_eq!(a.lat, 42.8735, epsilon = 1e-9);
        // Geodesic lengths (Python geographiclib 2.1, Geodesic.WGS84.Inverse): the
        // rows at 42.8735 and 42.8734 N differ by 1.6e-6 (the parallel shrinks
        // northwards), which a local plane with one scale would hide.
        assert_relative_eq!(
            o.rows[0].length_ft(),
            321.685_216_520_049_95,
            epsilon = 1e-6
        );
        assert_relative_eq!(o.rows[1].length_ft(), 321.685_735_884_328_3, epsilon = 1e-6);
        let both = text.replace("row_prefix", "rows = 3\nrow_prefix");
        assert!(OrchardConfig::from_toml(&both, "t").is_err());
        Ok(())
    }
}
