//! Telemetry of stills: EXIF (GPS, altitude, capture time, focal length,
//! camera) with `kamadak-exif`, and DJI's XMP `drone-dji:*` attributes
//! (gimbal pitch/yaw/roll, relative and absolute altitude, GPS on some models).
//!
//! # Method
//! The APP1 `Exif\0\0` payload is handed to `kamadak-exif` (continuing past
//! broken maker notes, which DJI thermal JPEGs have). GPS rationals become
//! signed degrees with their `N/S/E/W` references. The XMP packet (APP1
//! `http://ns.adobe.com/xap/1.0/\0`) is scanned for `drone-dji:Name="value"`
//! attributes or `<drone-dji:Name>value</drone-dji:Name>` elements: no XML
//! tree is needed for flat values. XMP altitudes and attitude take precedence
//! over EXIF's GPS altitude when both exist; a 0,0 position is "no fix".

use std::path::Path;

use ::exif::{In, Reader, Tag, Value};
use serde::Serialize;

use crate::Error;
use crate::jpeg::{self, Segments};
use crate::srt::Record;

/// What a still says about where and when it was taken.
#[derive(Debug, Clone, Serialize)]
pub struct StillTelemetry {
    /// The file read.
    pub source: std::path::PathBuf,
    /// The telemetry as a record (`t_s` = 0; see [`records_from_stills`]).
    pub record: Record,
    /// Camera make and model (`DJI ZH20T`), when written.
    pub camera: Option<String>,
    /// Problems found (each names the file).
    pub warnings: Vec<String>,
}

const XMP_PREFIX: &[u8] = b"http://ns.adobe.com/xap/1.0/\0";

/// `Make Model` from the EXIF segment, if any.
pub(crate) fn camera_from_segments(segs: &Segments<'_>) -> Option<String> {
    let exif = parse_exif(segs).ok()??;
    camera_of(&exif)
}

fn camera_of(exif: &::exif::Exif) -> Option<String> {
    let s = |tag| {
        exif.get_field(tag, In::PRIMARY)
            .and_then(|f| match &f.value {
                Value::Ascii(v) => v
                    .first()
                    .map(|b| {
                        String::from_utf8_lossy(b)
                            .trim_matches(['\0', ' '])
                            .to_string()
                    })
                    .filter(|s| !s.is_empty()),
                _ => None,
            })
    };
    match (s(Tag::Make), s(Tag::Model)) {
        (Some(a), Some(b)) if b.starts_with(&a) => Some(b),
        (Some(a), Some(b)) => Some(format!("{a} {b}")),
        (a, b) => a.or(b),
    }
}

fn parse_exif(segs: &Segments<'_>) -> Result<Option<::exif::Exif>, ::exif::Error> {
    let Some(payload) = segs
        .with_marker(0xE1)
        .find_map(|d| d.strip_prefix(b"Exif\0\0"))
    else {
        return Ok(None);
    };
    let r = Reader::new()
        .continue_on_error(true)
        .read_raw(payload.to_vec())
        .or_else(|e| e.distill_partial_result(|_| {}));
    r.map(Some)
}

fn rational_deg(v: &Value) -> Option<f64> {
    match v {
        Value::Rational(r) if !r.is_empty() => {
            let mut deg = 0.0;
            for (k, x) in r.iter().take(3).enumerate() {
                if x.denom == 0 {
                    return None;
                }
                deg += x.to_f64() / [1.0, 60.0, 3600.0][k];
            }
            Some(deg)
        }
        _ => None,
    }
}

fn ascii(v: &Value) -> Option<String> {
    match v {
        Value::Ascii(a) => a.first().map(|b| {
            String::from_utf8_lossy(b)
                .trim_matches(['\0', ' '])
                .to_string()
        }),
        _ => None,
    }
}

/// Value of `drone-dji:NAME` in an XMP packet (attribute or element form).
fn xmp_value(xmp: &str, name: &str) -> Option<String> {
    let key = format!("drone-dji:{name}");
    let mut from = 0;
    while let Some(i) = xmp[from..].find(&key) {
        let at = from + i;
        from = at + key.len();
        let rest = &xmp[from..];
        let t = rest.trim_start();
        if let Some(t) = t.strip_prefix('=') {
            let t = t.trim_start();
            let q = t.chars().next()?;
            if q == '"' || q == '\'' {
                let inner = &t[1..];
                return inner.find(q).map(|e| inner[..e].trim().to_string());
            }
        } else if let Some(t) = rest.strip_prefix('>') {
            return t.find('<').map(|e| t[..e].trim().to_string());
        }
    }
    None
}

fn xmp_f64(xmp: &str, names: &[&str]) -> Option<f64> {
    names
        .iter()
        .find_map(|n| xmp_value(xmp, n))
        .and_then(|v| v.trim_start_matches('+').parse::<f64>().ok())
        .filter(|v| v.is_finite())
}

/// Converts an EXIF date `2022:07:23 15:12:19` (or `2020-06-23 15:17:15`) and
/// optional sub-seconds to ISO 8601.
fn iso_datetime(s: &str, subsec: Option<&str>) -> Option<String> {
    let s = s.trim();
    if s.len() < 19 {
        return None;
    }
    let b = s.as_bytes();
    let ok = b[..4].iter().all(u8::is_ascii_digit) && b[10] == b' ';
    if !ok {
        return None;
    }
    let mut out = format!("{}-{}-{}T{}", &s[..4], &s[5..7], &s[8..10], &s[11..19]);
    if let Some(ss) = subsec
        .map(str::trim)
        .filter(|x| !x.is_empty() && x.chars().all(|c| c.is_ascii_digit()))
    {
        out.push('.');
        out.push_str(ss);
    }
    Some(out)
}

/// Seconds since 1970-01-01 of an ISO date-time written by [`iso_datetime`]
/// (the camera's clock, no zone): used only for differences between stills.
pub(crate) fn iso_seconds(s: &str) -> Option<f64> {
    let num = |a: usize, b: usize| s.get(a..b)?.parse::<i64>().ok();
    let (y, mo, d) = (num(0, 4)?, num(5, 7)?, num(8, 10)?);
    let (h, mi, se) = (num(11, 13)?, num(14, 16)?, num(17, 19)?);
    let frac = s
        .get(19..)
        .and_then(|f| f.strip_prefix('.'))
        .and_then(|f| format!("0.{f}").parse::<f64>().ok())
        .unwrap_or(0.0);
    // Days from civil (H. Hinnant's algorithm).
    let y2 = if mo <= 2 { y - 1 } else { y };
    let era = y2.div_euclid(400);
    let yoe = y2 - era * 400;
    let mp = (mo + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some((days * 86_400 + h * 3600 + mi * 60 + se) as f64 + frac)
}

/// Capture time (ISO 8601) of a JPEG still from its first 256 KiB only
/// (EXIF sits at the start), for ordering large folders cheaply.
pub fn capture_time(path: &Path) -> Option<String> {
    use std::io::Read;
    const PREFIX: u64 = 256 * 1024;
    let mut buf = Vec::new();
    std::fs::File::open(path)
        .ok()?
        .take(PREFIX)
        .read_to_end(&mut buf)
        .ok()?;
    if !jpeg::is_jpeg(&buf) {
        return None;
    }
    let segs = jpeg::segments_of_prefix(&buf, path);
    let ex = parse_exif(&segs).ok()??;
    let field = |t| ex.get_field(t, In::PRIMARY).map(|f| &f.value);
    let subsec = field(Tag::SubSecTimeOriginal).and_then(ascii);
    field(Tag::DateTimeOriginal)
        .or(field(Tag::DateTime))
        .and_then(ascii)
        .and_then(|d| iso_datetime(&d, subsec.as_deref()))
}

/// Reads the telemetry of a still (JPEG with EXIF and/or DJI XMP).
///
/// # Errors
/// [`Error::Io`] when it cannot be read, [`Error::Invalid`]/[`Error::Truncated`]
/// for a broken JPEG, [`Error::NoTelemetry`] when it carries neither EXIF nor XMP.
pub fn read_still(path: &Path) -> Result<StillTelemetry, Error> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if !jpeg::is_jpeg(&bytes) {
        return Err(Error::Unsupported {
            path: path.to_path_buf(),
            reason: "still telemetry is read from JPEG EXIF/XMP only".into(),
        });
    }
    let segs = jpeg::segments(&bytes, path)?;
    let mut warnings = Vec::new();
    let exif = match parse_exif(&segs) {
        Ok(e) => e,
        Err(e) => {
            warnings.push(format!("{}: unreadable EXIF: {e}", path.display()));
            None
        }
    };
    let xmp: Option<String> = segs
        .with_marker(0xE1)
        .find_map(|d| d.strip_prefix(XMP_PREFIX))
        .map(|d| String::from_utf8_lossy(d).into_owned());
    if exif.is_none() && xmp.is_none() {
        return Err(Error::NoTelemetry {
            path: path.to_path_buf(),
            reason: "the JPEG has neither EXIF nor XMP metadata".into(),
        });
    }
    let mut rec = Record::default();
    let mut camera = None;
    if let Some(ex) = &exif {
        let field = |t| ex.get_field(t, In::PRIMARY).map(|f| &f.value);
        let signed = |v: Option<f64>, r: Option<String>, neg: char| {
            v.map(|d| {
                if r.is_some_and(|r| r.starts_with(neg)) {
                    -d
                } else {
                    d
                }
            })
        };
        rec.lat_deg = signed(
            field(Tag::GPSLatitude).and_then(rational_deg),
            field(Tag::GPSLatitudeRef).and_then(ascii),
            'S',
        );
        rec.lon_deg = signed(
            field(Tag::GPSLongitude).and_then(rational_deg),
            field(Tag::GPSLongitudeRef).and_then(ascii),
            'W',
        );
        rec.abs_alt_m = field(Tag::GPSAltitude).and_then(rational_deg).map(|a| {
            let below =
                matches!(field(Tag::GPSAltitudeRef), Some(Value::Byte(b)) if b.first() == Some(&1));
            if below { -a } else { a }
        });
        rec.focal_length_mm = field(Tag::FocalLength).and_then(rational_deg);
        let subsec = field(Tag::SubSecTimeOriginal).and_then(ascii);
        rec.captured_at = field(Tag::DateTimeOriginal)
            .or(field(Tag::DateTime))
            .and_then(ascii)
            .and_then(|d| iso_datetime(&d, subsec.as_deref()));
        camera = camera_of(ex);
    }
    if let Some(x) = &xmp {
        if let Some(v) = xmp_f64(x, &["GimbalPitchDegree"]) {
            rec.gimbal_pitch_deg = Some(v);
        }
        if let Some(v) = xmp_f64(x, &["GimbalYawDegree"]) {
            rec.gimbal_yaw_deg = Some(v);
        }
        if let Some(v) = xmp_f64(x, &["GimbalRollDegree"]) {
            rec.gimbal_roll_deg = Some(v);
        }
        if let Some(v) = xmp_f64(x, &["RelativeAltitude"]) {
            rec.rel_alt_m = Some(v);
        }
        if let Some(v) = xmp_f64(x, &["AbsoluteAltitude"]) {
            rec.abs_alt_m = Some(v);
        }
        if rec.lat_deg.is_none() {
            rec.lat_deg = xmp_f64(x, &["GpsLatitude", "Latitude"]);
        }
        if rec.lon_deg.is_none() {
            rec.lon_deg = xmp_f64(x, &["GpsLongitude", "GpsLongtitude", "Longitude"]);
        }
    }
    let fix = matches!((rec.lat_deg, rec.lon_deg), (Some(a), Some(b)) if !(a == 0.0 && b == 0.0));
    if !fix {
        if rec.lat_deg.is_some() {
            warnings.push(format!("{}: GPS position 0,0 (no fix)", path.display()));
        }
        rec.lat_deg = None;
        rec.lon_deg = None;
    }
    Ok(StillTelemetry {
        source: path.to_path_buf(),
        record: rec,
        camera,
        warnings,
    })
}

/// Reads many stills and returns their records in capture-time order, with
/// `t_s` = seconds after the earliest capture time (0 for stills without
/// one, which keep their given order after the timed ones).
///
/// # Errors
/// The first [`read_still`] error.
pub fn records_from_stills(
    paths: &[std::path::PathBuf],
) -> Result<(Vec<StillTelemetry>, Vec<String>), Error> {
    let mut stills: Vec<StillTelemetry> = paths
        .iter()
        .map(|p| read_still(p))
        .collect::<Result<_, _>>()?;
    let secs: Vec<Option<f64>> = stills
        .iter()
        .map(|s| s.record.captured_at.as_deref().and_then(iso_seconds))
        .collect();
    let t0 = secs.iter().flatten().copied().fold(f64::INFINITY, f64::min);
    let mut warnings = Vec::new();
    let untimed = secs.iter().filter(|s| s.is_none()).count();
    if untimed > 0 {
        warnings.push(format!(
            "{untimed} of {} stills have no capture time; t_s = 0 for them",
            stills.len()
        ));
    }
    for (s, t) in stills.iter_mut().zip(&secs) {
        let t = t.map_or(0.0, |t| t - t0);
        s.record.t_s = t;
        s.record.t_end_s = t;
    }
    let mut order: Vec<usize> = (0..stills.len()).collect();
    order.sort_by(|&a, &b| match (secs[a], secs[b]) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => a.cmp(&b),
    });
    let mut sorted = Vec::with_capacity(stills.len());
    let mut slots: Vec<Option<StillTelemetry>> = stills.into_iter().map(Some).collect();
    for i in order {
        if let Some(s) = slots[i].take() {
            sorted.push(s);
        }
    }
    Ok((sorted, warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xmp_attribute_and_element_forms() {
        let x = r#"<rdf:Description drone-dji:GimbalPitchDegree="-90.0" drone-dji:RelativeAltitude = '+45.2'>
                   <drone-dji:GimbalYawDegree>12.5</drone-dji:GimbalYawDegree>"#;
        assert_eq!(xmp_f64(x, &["GimbalPitchDegree"]), Some(-90.0));
        assert_eq!(xmp_f64(x, &["RelativeAltitude"]), Some(45.2));
        assert_eq!(xmp_f64(x, &["GimbalYawDegree"]), Some(12.5));
        assert_eq!(xmp_f64(x, &["GimbalRollDegree"]), None);
    }

    #[test]
    fn iso_dates_and_seconds() {
        assert_eq!(
            iso_datetime("2018:07:27 14:51:54", Some("481")).as_deref(),
            Some("2018-07-27T14:51:54.481")
        );
        assert_eq!(
            iso_datetime("2020-06-23 15:17:15", None).as_deref(),
            Some("2020-06-23T15:17:15")
        );
        // 2000-03-01T00:00:00 is 951868800 s after the epoch (a known value).
        assert_eq!(iso_seconds("2000-03-01T00:00:00"), Some(951_868_800.0));
        let a = iso_seconds("2018-12-31T23:59:59.5").unwrap_or(0.0);
        let b = iso_seconds("2019-01-01T00:00:01").unwrap_or(0.0);
        assert!((b - a - 1.5).abs() < 1e-9);
    }
}
