//! The geo-referenced fault files beside `report.json` (FORMATS.md section 5.2):
//! `faults.geojson` (RFC 7946) and `faults.kml` (OGC KML 2.2), one point per
//! emitter that is not `ok` and has a WGS-84 position.
//!
//! # Method
//! [`geo_faults`] picks the emitters: status other than `ok` (faults and
//! `inconclusive`: both need someone to walk there), with both `lat_deg` and
//! `lon_deg` given, finite and inside the WGS-84 ranges; an emitter without a
//! trustworthy position is left out, never placed. Coordinates are rounded to
//! 7 decimals (about 1 cm, well below the metre-level accuracy of the position).
//!
//! - GeoJSON is built with the `geojson` crate's types: a FeatureCollection of
//!   Point features, positions `[lon, lat]` (RFC 7946 section 3.1.1), WGS-84
//!   without a `crs` member (section 4), properties `row`, `emitter`, `status`,
//!   `zone` (null when none), `score`, `position_ft`.
//! - KML is written with `quick_xml` (text escaped): a Document with one `Style`
//!   per status present (`id` = the status name, the report's colours), then one
//!   Placemark per emitter (`name` = emitter id, a `description` for people,
//!   `styleUrl`, the same six properties as `ExtendedData`, a `Point` with
//!   `lon,lat` coordinates clamped to the ground).
//!
//! When nothing is geo-referenced (no map or telemetry, or no emitter needs a
//! visit) the files are still written: an empty FeatureCollection and a Document
//! without Placemarks, so that a reader never mistakes a missing file for "no
//! faults" or an old file for the current flight.

use std::path::Path;

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};

use crate::kml_check::KML_NS;
use crate::{EmitterReport, Error, Report, ReportRow, Status};

/// File name of the GeoJSON fault file.
pub const FAULTS_GEOJSON: &str = "faults.geojson";
/// File name of the KML fault file.
pub const FAULTS_KML: &str = "faults.kml";

/// Decimal places kept in the coordinates (1e-7 deg is about 1.1 cm).
const COORD_DECIMALS: i32 = 7;

/// One emitter placed on the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoFault<'a> {
    /// The emitter's row.
    pub row: &'a ReportRow,
    /// The emitter.
    pub emitter: &'a EmitterReport,
    /// WGS-84 latitude, degrees.
    pub lat_deg: f64,
    /// WGS-84 longitude, degrees.
    pub lon_deg: f64,
}

/// Whether `(lat, lon)` is a usable WGS-84 position.
pub fn valid_lat_lon(lat_deg: f64, lon_deg: f64) -> bool {
    lat_deg.is_finite()
        && lon_deg.is_finite()
        && (-90.0..=90.0).contains(&lat_deg)
        && (-180.0..=180.0).contains(&lon_deg)
}

/// The emitters of `report` that are not `ok` and have a valid position, in
/// report order.
pub fn geo_faults(report: &Report) -> Vec<GeoFault<'_>> {
    report
        .rows
        .iter()
        .flat_map(|row| row.emitters.iter().map(move |e| (row, e)))
        .filter(|(_, e)| e.status != Status::Ok)
        .filter_map(|(row, emitter)| match (emitter.lat_deg, emitter.lon_deg) {
            (Some(lat_deg), Some(lon_deg)) if valid_lat_lon(lat_deg, lon_deg) => Some(GeoFault {
                row,
                emitter,
                lat_deg,
                lon_deg,
            }),
            _ => None,
        })
        .collect()
}

fn round(x: f64) -> f64 {
    let k = 10f64.powi(COORD_DECIMALS);
    (x * k).round() / k
}

/// `faults.geojson`: an RFC 7946 FeatureCollection of the [`geo_faults`].
///
/// ```
/// use orchard_formats::{EmitterReport, Report, ReportRow, SprayPolarity, Status, Zone};
/// let mut e = EmitterReport::new("A2", 9.0, Status::Plug, Some(Zone::Upper), 0.91, None);
/// (e.lat_deg, e.lon_deg) = (Some(36.75), Some(-120.5));
/// let row = ReportRow { emitters: vec![e], ..ReportRow::failed("A", String::new()) };
/// let report = Report { tool: "orchard".into(), manifest: "f.toml".into(),
///     spray_polarity: SprayPolarity::Cooling, rows: vec![row], flown_at: None, weather: None };
/// let fc: geojson::FeatureCollection = orchard_formats::faults::faults_geojson(&report)?.parse()?;
/// let geojson::GeometryValue::Point { coordinates } = &fc.features[0].geometry.as_ref().unwrap().value
///     else { panic!() };
/// assert_eq!(coordinates.as_slice(), [-120.5, 36.75]); // [lon, lat]
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
///
/// # Errors
/// [`Error::Serialize`] if serialising fails (it does not for finite values).
pub fn faults_geojson(report: &Report) -> Result<String, Error> {
    let features = geo_faults(report).into_iter().map(|f| {
        let e = f.emitter;
        let mut props = geojson::JsonObject::new();
        props.insert("row".into(), f.row.id.clone().into());
        props.insert("emitter".into(), e.id.clone().into());
        props.insert("status".into(), e.status.as_str().into());
        props.insert(
            "zone".into(),
            e.zone
                .map_or(serde_json::Value::Null, |z| z.as_str().into()),
        );
        props.insert("score".into(), e.score.into());
        props.insert("position_ft".into(), e.position_ft.into());
        geojson::Feature {
            bbox: None,
            geometry: Some(geojson::Geometry::new_point([
                round(f.lon_deg),
                round(f.lat_deg),
            ])),
            id: None,
            properties: Some(props),
            foreign_members: None,
        }
    });
    // Built field by field: `FeatureCollection::new` of no features sets
    // `"bbox": []`, which RFC 7946 section 5 does not allow (2*n numbers).
    let fc = geojson::FeatureCollection {
        bbox: None,
        features: features.collect(),
        foreign_members: None,
    };
    let text = serde_json::to_string_pretty(&fc).map_err(|e| Error::Serialize {
        message: format!("{FAULTS_GEOJSON}: {e}"),
    })?;
    Ok(format!("{text}\n"))
}

/// KML `aabbggrr` colour of a status (the HTML report's colours, opaque).
pub fn kml_colour(status: Status) -> &'static str {
    match status {
        Status::Ok => "ff327d2e",
        Status::Plug => "ff2828c6",
        Status::PartialPlug => "ff007be0",
        Status::Gusher => "ffc06515",
        Status::Inconclusive => "ff6d6d6d",
    }
}

/// A small indenting XML writer over `quick_xml`.
struct Kml {
    w: Writer<Vec<u8>>,
}

impl Kml {
    fn event(&mut self, e: Event<'_>) -> Result<(), Error> {
        self.w.write_event(e).map_err(|e| Error::Serialize {
            message: format!("{FAULTS_KML}: {e}"),
        })
    }
    fn open(&mut self, name: &str, attrs: &[(&str, &str)]) -> Result<(), Error> {
        let mut s = BytesStart::new(name);
        for &a in attrs {
            s.push_attribute(a);
        }
        self.event(Event::Start(s))
    }
    fn close(&mut self, name: &str) -> Result<(), Error> {
        self.event(Event::End(BytesEnd::new(name)))
    }
    fn text(&mut self, name: &str, text: &str) -> Result<(), Error> {
        self.open(name, &[])?;
        self.event(Event::Text(BytesText::new(text)))?;
        self.close(name)
    }
}

/// What a crew reads in a Placemark's balloon.
fn description(f: &GeoFault<'_>) -> String {
    let e = f.emitter;
    let mut d = format!(
        "Row {}, {:.1} ft from the row's 0 ft end: {}",
        f.row.id,
        e.position_ft,
        e.status.as_str()
    );
    if let Some(z) = e.zone {
        d.push_str(&format!(" ({})", z.as_str()));
    }
    d.push_str(&format!(", score {:.2}", e.score));
    if let Some(r) = &e.reason {
        d.push_str(&format!(". {r}"));
    }
    d
}

/// `faults.kml`: an OGC KML 2.2 Document of the [`geo_faults`].
///
/// # Errors
/// [`Error::Serialize`] if writing fails.
pub fn faults_kml(report: &Report) -> Result<String, Error> {
    let faults = geo_faults(report);
    let mut x = Kml {
        w: Writer::new_with_indent(Vec::new(), b' ', 2),
    };
    x.event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    x.open("kml", &[("xmlns", KML_NS)])?;
    x.open("Document", &[])?;
    x.text("name", &format!("Spray faults: {}", report.manifest))?;
    let mut about = match &report.flown_at {
        Some(t) => format!("Flown {t}. "),
        None => String::new(),
    };
    about.push_str(&if faults.is_empty() {
        "No emitter with a position on the map needs a visit.".to_string()
    } else {
        format!("{} emitter(s) to visit ({}).", faults.len(), report.tool)
    });
    x.text("description", &about)?;
    for s in Status::ALL {
        if !faults.iter().any(|f| f.emitter.status == s) {
            continue;
        }
        x.open("Style", &[("id", s.as_str())])?;
        x.open("IconStyle", &[])?;
        x.text("color", kml_colour(s))?;
        x.text("scale", "1.1")?;
        x.close("IconStyle")?;
        x.open("LabelStyle", &[])?;
        x.text("color", kml_colour(s))?;
        x.close("LabelStyle")?;
        x.close("Style")?;
    }
    for f in &faults {
        let e = f.emitter;
        x.open("Placemark", &[])?;
        x.text("name", &e.id)?;
        x.text("description", &description(f))?;
        x.text("styleUrl", &format!("#{}", e.status.as_str()))?;
        x.open("ExtendedData", &[])?;
        let data = [
            ("row", f.row.id.clone()),
            ("emitter", e.id.clone()),
            ("status", e.status.as_str().to_string()),
            ("zone", e.zone.map_or("", |z| z.as_str()).to_string()),
            ("score", format!("{}", e.score)),
            ("position_ft", format!("{}", e.position_ft)),
        ];
        for (k, v) in &data {
            x.open("Data", &[("name", k)])?;
            x.text("value", v)?;
            x.close("Data")?;
        }
        x.close("ExtendedData")?;
        x.open("Point", &[])?;
        x.text(
            "coordinates",
            &format!("{},{}", round(f.lon_deg), round(f.lat_deg)),
        )?;
        x.close("Point")?;
        x.close("Placemark")?;
    }
    x.close("Document")?;
    x.close("kml")?;
    let mut bytes = x.w.into_inner();
    bytes.push(b'\n');
    String::from_utf8(bytes).map_err(|e| Error::Serialize {
        message: format!("{FAULTS_KML}: {e}"),
    })
}

/// Writes `faults.geojson` and `faults.kml` into `dir`, each atomically
/// ([`crate::write_atomic`]).
///
/// # Errors
/// [`Error::Serialize`] as the writers, [`Error::Write`] naming the file that
/// could not be written.
pub fn write_faults(dir: &Path, report: &Report) -> Result<(), Error> {
    crate::write_atomic(
        &dir.join(FAULTS_GEOJSON),
        faults_geojson(report)?.as_bytes(),
    )?;
    crate::write_atomic(&dir.join(FAULTS_KML), faults_kml(report)?.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kml_check::check_kml;
    use crate::{SprayPolarity, Zone};

    fn emitter(id: &str, pos: f64, status: Status, geo: Option<(f64, f64)>) -> EmitterReport {
        let zone = match status {
            Status::Ok | Status::Inconclusive => None,
            Status::Gusher => Some(Zone::Whole),
            _ => Some(Zone::Upper),
        };
        let mut e = EmitterReport::new(id, pos, status, zone, 0.875, None);
        if let Some((lat, lon)) = geo {
            e.lat_deg = Some(lat);
            e.lon_deg = Some(lon);
        }
        e
    }

    /// Two rows near Fresno (west longitudes, north latitudes: a swapped order
    /// would put lat outside [-90, 90]) and one row without positions.
    fn report() -> Report {
        let a = ReportRow {
            emitters: vec![
                emitter("A1", 3.0, Status::Ok, Some((36.7501, -119.7702))),
                emitter("A2", 9.0, Status::Plug, Some((36.7502, -119.7703))),
                emitter(
                    "A3",
                    15.0,
                    Status::Gusher,
                    Some((36.75031234567, -119.7704)),
                ),
                // Inconclusive with a reason, and markup in it.
                EmitterReport {
                    reason: Some("canopy <gap> & glare".into()),
                    ..emitter("A4", 21.0, Status::Inconclusive, Some((36.7504, -119.7705)))
                },
                // A fault without a position is left out, as is a broken one.
                emitter("A5", 27.0, Status::PartialPlug, None),
                emitter("A6", 33.0, Status::Plug, Some((f64::NAN, -119.7))),
                emitter("A7", 39.0, Status::Plug, Some((119.7, 36.75))),
            ],
            ..ReportRow::failed("A \"north\" é", String::new())
        };
        let b = ReportRow {
            emitters: vec![emitter("B1", 3.0, Status::PartialPlug, None)],
            ..ReportRow::failed("B", String::new())
        };
        Report {
            tool: "orchard 0.1.0".into(),
            manifest: "flight.toml".into(),
            spray_polarity: SprayPolarity::Cooling,
            rows: vec![a, b],
            flown_at: Some("2026-07-14T10:32:05Z".into()),
            weather: None,
        }
    }

    /// (row, emitter, status, zone, lon, lat).
    type Expected = (
        &'static str,
        &'static str,
        &'static str,
        Option<&'static str>,
        f64,
        f64,
    );

    /// The expected (row, emitter, status, zone, lon, lat) of the test report,
    /// written out by hand.
    fn expected() -> Vec<Expected> {
        vec![
            (
                "A \"north\" é",
                "A2",
                "plug",
                Some("upper"),
                -119.7703,
                36.7502,
            ),
            (
                "A \"north\" é",
                "A3",
                "gusher",
                Some("whole"),
                -119.7704,
                36.7503123,
            ),
            (
                "A \"north\" é",
                "A4",
                "inconclusive",
                None,
                -119.7705,
                36.7504,
            ),
        ]
    }

    /// RFC 7946 section 5: a `bbox`, where present, holds 2*n numbers (n = 2
    /// here), the minima first. The geojson crate's parser does not check it.
    fn check_bbox(raw: &serde_json::Value) -> Result<(), String> {
        let Some(b) = raw.get("bbox") else {
            return Ok(());
        };
        let v: Vec<f64> = b
            .as_array()
            .ok_or("bbox is not an array")?
            .iter()
            .map(|x| x.as_f64().ok_or("bbox member is not a number"))
            .collect::<Result<_, _>>()?;
        if v.len() != 4 || v[0] > v[2] || v[1] > v[3] {
            return Err(format!("bbox {v:?} is not [west, south, east, north]"));
        }
        Ok(())
    }

    #[test]
    fn geojson_follows_rfc_7946() -> Result<(), Box<dyn std::error::Error>> {
        let text = faults_geojson(&report())?;
        // Parsed back with the geojson crate as a FeatureCollection.
        let gj: geojson::GeoJson = text.parse()?;
        let geojson::GeoJson::FeatureCollection(fc) = gj else {
            return Err("not a FeatureCollection".into());
        };
        // Section 4: no crs member anywhere; no foreign members at all.
        let raw: serde_json::Value = serde_json::from_str(&text)?;
        assert_eq!(raw["type"], "FeatureCollection");
        assert!(raw.get("crs").is_none() && fc.foreign_members.is_none());
        check_bbox(&raw)?;
        let want = expected();
        assert_eq!(fc.features.len(), want.len());
        for (f, (row, id, status, zone, lon, lat)) in fc.features.iter().zip(&want) {
            assert!(f.foreign_members.is_none());
            assert!(raw.to_string().find("\"crs\"").is_none());
            let Some(geojson::Geometry {
                value: geojson::GeometryValue::Point { coordinates },
                ..
            }) = &f.geometry
            else {
                return Err(format!("{id}: not a Point").into());
            };
            // Section 3.1.1: [longitude, latitude], in range.
            let c = coordinates.as_slice();
            assert_eq!(c.len(), 2);
            assert!((-180.0..=180.0).contains(&c[0]) && (-90.0..=90.0).contains(&c[1]));
            assert_eq!(c, [*lon, *lat], "{id}");
            let p = f.properties.as_ref().ok_or("no properties")?;
            let mut keys: Vec<&str> = p.keys().map(String::as_str).collect();
            keys.sort_unstable();
            assert_eq!(
                keys,
                ["emitter", "position_ft", "row", "score", "status", "zone"]
            );
            assert_eq!(p["row"], *row);
            assert_eq!(p["emitter"], *id);
            assert_eq!(p["status"], *status);
            assert_eq!(p["zone"], zone.map_or(serde_json::Value::Null, Into::into));
            assert_eq!(p["score"], 0.875);
        }
        assert_eq!(
            fc.features[1]
                .properties
                .as_ref()
                .map(|p| p["position_ft"].clone()),
            Some(15.0.into())
        );
        Ok(())
    }

    #[test]
    fn kml_follows_the_kml_2_2_schema() -> Result<(), Box<dyn std::error::Error>> {
        let text = faults_kml(&report())?;
        let s = check_kml(&text)?;
        assert_eq!(
            s.document_name.as_deref(),
            Some("Spray faults: flight.toml")
        );
        // One Style per status present, in status order; every Placemark uses its own.
        assert_eq!(s.style_ids, ["plug", "gusher", "inconclusive"]);
        let want = expected();
        assert_eq!(s.placemarks.len(), want.len());
        for (p, (row, id, status, zone, lon, lat)) in s.placemarks.iter().zip(&want) {
            assert_eq!(p.name.as_deref(), Some(*id));
            assert_eq!(p.style_url.as_deref(), Some(format!("#{status}").as_str()));
            assert_eq!(p.coordinates, vec![vec![*lon, *lat]]);
            let get = |k: &str| p.data.iter().find(|(n, _)| n == k).map(|(_, v)| v.as_str());
            assert_eq!(get("row"), Some(*row));
            assert_eq!(get("status"), Some(*status));
            assert_eq!(get("zone"), Some(zone.unwrap_or("")));
            assert_eq!(get("score"), Some("0.875"));
        }
        assert_eq!(s.placemarks[1].data[5], ("position_ft".into(), "15".into()));
        let d = s.placemarks[2].description.as_deref().unwrap_or_default();
        assert!(d.ends_with("canopy <gap> & glare"), "{d}");
        Ok(())
    }

    #[test]
    fn nothing_geo_referenced_gives_empty_files() -> Result<(), Box<dyn std::error::Error>> {
        let mut r = report();
        for row in &mut r.rows {
            for e in &mut row.emitters {
                e.lat_deg = None;
            }
        }
        let text = faults_geojson(&r)?;
        let fc: geojson::FeatureCollection = text.parse()?;
        assert!(fc.features.is_empty());
        // No `"bbox": []` (what the geojson crate's collector writes for no features).
        check_bbox(&serde_json::from_str(&text)?)?;
        let s = check_kml(&faults_kml(&r)?)?;
        assert!(s.placemarks.is_empty() && s.style_ids.is_empty());
        Ok(())
    }

    #[test]
    fn write_faults_writes_both_files() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let r = report();
        write_faults(dir.path(), &r)?;
        assert_eq!(
            std::fs::read_to_string(dir.path().join(FAULTS_GEOJSON))?,
            faults_geojson(&r)?
        );
        assert_eq!(
            std::fs::read_to_string(dir.path().join(FAULTS_KML))?,
            faults_kml(&r)?
        );
        assert_eq!(
            std::fs::read_dir(dir.path())?.count(),
            2,
            "no temporary left"
        );
        Ok(())
    }
}
