//! DJI `.SRT` video telemetry: one [`Record`] per subtitle cue.
//!
//! # Method
//! A cue runs from one timing line (`HH:MM:SS,mmm --> HH:MM:SS,mmm`) to the
//! next; the cue-number line just before a timing line is dropped, and so are
//! blank lines, so a blank line inside a cue does not split it. HTML tags
//! (`<font ...>`, `</font>`) are removed. Each cue body is then read with three
//! small scanners that between them cover every firmware dialect seen so far:
//!
//! - `key : value` pairs, bracketed or not (`[latitude : 31.45]`,
//!   `[longtitude: 74.39]`, `[rel_alt: 5.0 abs_alt: 105.0]`, `FrameCnt : 1`,
//!   `BAROMETER:20.1`, `[gb_pitch: -90.0 ...]`);
//! - call-style groups `GPS(a, b, alt)`, `BAROMETER(91.2)`, `G.PRY (p°, r°, y°)`;
//! - comma-separated `H 85.80m` (height above home) of the compact dialect.
//!
//! `GPS(a, b, alt)` is latitude-first on some firmware (M300, Avata 2) and
//! longitude-first on others (2017 Mavic Pro/P4 with `HOME(...)` lines, the
//! compact `F/2.8, SS .., GPS (..), D .., H ..` dialect of the Mavic Mini and
//! P4 RTK). The order is decided once per file: a value beyond ±90° settles it;
//! otherwise the dialect's known order is used ([`SrtOptions::gps_order`]
//! overrides both). A fix of exactly 0,0 (ATTI mode) and `N/A` are "no fix"
//! (`None`), never a position.
//!
//! Cue times are parsed as integers of milliseconds, so a millisecond field of
//! 1000 or more (a known firmware bug) carries into the seconds, with a warning.
//! Times that go backwards are sorted, with a warning naming the cue. A last cue
//! that carries fewer fields than the one before (the file ends half-way) is
//! dropped, with a warning. A file with no cue is an error.
//!
//! Checked on real files of the M300, Mavic Pro, Mavic Air, Mavic Air 2,
//! Air 2S, Mavic 2 Zoom, Mavic Mini and P4 RTK (DJI_SRT_Parser samples) and on
//! clip-style files of the Air 3, Avata 2, Mini 4 Pro and Neo 2.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::Error;

/// One telemetry record (one SRT cue, or one still).
///
/// A field the file does not carry is `None` (JSON `null`), never zero.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Record {
    /// Start of the cue, seconds from the start of the video (for stills:
    /// seconds after the first still's capture time, or 0).
    pub t_s: f64,
    /// End of the cue, seconds (for stills equal to `t_s`).
    pub t_end_s: f64,
    /// WGS-84 latitude, degrees; `None` without a fix.
    pub lat_deg: Option<f64>,
    /// WGS-84 longitude, degrees; `None` without a fix.
    pub lon_deg: Option<f64>,
    /// Height above the take-off point, metres (`rel_alt`, `BAROMETER`, `H`).
    pub rel_alt_m: Option<f64>,
    /// Altitude above sea level (or the GPS ellipsoid, as the drone writes it), metres.
    pub abs_alt_m: Option<f64>,
    /// Gimbal pitch, degrees (negative = looking down; -90 = nadir).
    pub gimbal_pitch_deg: Option<f64>,
    /// Gimbal yaw, degrees (clockwise from north).
    pub gimbal_yaw_deg: Option<f64>,
    /// Gimbal roll, degrees.
    pub gimbal_roll_deg: Option<f64>,
    /// The drone's frame counter (`FrameCnt` / `SrtCnt`), when written.
    pub frame_count: Option<u64>,
    /// Capture date and time as written by the drone, in ISO 8601 form
    /// without a zone (`2022-08-07T13:40:40.774808`): the drone's local clock.
    pub captured_at: Option<String>,
    /// Focal length in mm (SRT `focal_len` is in tenths of a 35 mm-equivalent
    /// mm, e.g. 240 = 24 mm; EXIF gives the real focal length).
    pub focal_length_mm: Option<f64>,
}

/// The SRT firmware dialect a file was read as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Dialect {
    /// `[latitude: ..] [longitude: ..] [rel_alt: .. abs_alt: ..]` (2019+ firmware).
    Bracket,
    /// `GPS(lat,lon,alt) BAROMETER:x` (M300 and other enterprise firmware).
    GpsBarometer,
    /// `HOME(lon,lat) date` + `GPS(lon,lat,alt) BAROMETER:x` (2017 Mavic Pro, P4).
    HomeGps,
    /// `F/2.8, SS .., GPS (lon, lat, alt), D ..m, H ..m` (Mavic Mini, P4 RTK).
    Compact,
    /// `GPS(lat,lon,alt) BAROMETER(x) HOME(..)` (FPV, Avata).
    Fpv,
    /// No position field in any cue (e.g. only camera settings).
    NoPosition,
}

impl Dialect {
    /// The name used in JSON (`"bracket"`, `"gps-barometer"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Dialect::Bracket => "bracket",
            Dialect::GpsBarometer => "gps-barometer",
            Dialect::HomeGps => "home-gps",
            Dialect::Compact => "compact",
            Dialect::Fpv => "fpv",
            Dialect::NoPosition => "no-position",
        }
    }
}

/// Order of the two coordinates inside `GPS(a, b, alt)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GpsOrder {
    /// Latitude first.
    LatLon,
    /// Longitude first.
    LonLat,
}

/// Options of the SRT reader.
#[derive(Debug, Clone, Default)]
pub struct SrtOptions {
    /// Forces the coordinate order of `GPS(a, b, ..)`. By default (`None`) it is
    /// decided per file from the values (|v| > 90 is a longitude) and the dialect.
    pub gps_order: Option<GpsOrder>,
}

/// A parsed telemetry file.
#[derive(Debug, Clone, Serialize)]
pub struct Track {
    /// The file read.
    pub source: PathBuf,
    /// The dialect it was read as.
    pub dialect: Dialect,
    /// One record per cue, in time order.
    pub records: Vec<Record>,
    /// Problems found (each names the file); the records are still usable.
    pub warnings: Vec<String>,
}

/// Reads a DJI `.SRT` file.
///
/// # Errors
/// [`Error::Io`] when it cannot be read, [`Error::NoTelemetry`] when it holds
/// no cue (empty file, not an SRT).
///
/// # Example
/// ```
/// let t = orchard_camera::srt::parse_srt(
///     "1\n00:00:00,000 --> 00:00:00,033\n[latitude: 59.1] [longitude: 18.2] [rel_alt: 5.0 abs_alt: 105.0]\n",
///     std::path::Path::new("clip.SRT"),
///     &Default::default(),
/// )?;
/// assert_eq!(t.records[0].lat_deg, Some(59.1));
/// assert_eq!(t.records[0].rel_alt_m, Some(5.0));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn read_srt(path: &Path, options: &SrtOptions) -> Result<Track, Error> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let text = decode_text(&bytes);
    parse_srt(&text, path, options)
}

/// Decodes SRT bytes: UTF-8 (BOM stripped, invalid bytes replaced) or UTF-16
/// with a BOM.
fn decode_text(bytes: &[u8]) -> String {
    if bytes.len() >= 2 && (bytes[..2] == [0xFF, 0xFE] || bytes[..2] == [0xFE, 0xFF]) {
        let le = bytes[0] == 0xFF;
        let units: Vec<u16> = bytes[2..]
            .chunks_exact(2)
            .map(|c| {
                if le {
                    u16::from_le_bytes([c[0], c[1]])
                } else {
                    u16::from_be_bytes([c[0], c[1]])
                }
            })
            .collect();
        return String::from_utf16_lossy(&units);
    }
    let b = bytes.strip_prefix(&[0xEF, 0xBB, 0xBF]).unwrap_or(bytes);
    String::from_utf8_lossy(b).into_owned()
}

/// What one cue body yielded, before the coordinate order is known.
#[derive(Debug, Default, Clone)]
struct CueFields {
    lat: Field,
    lon: Field,
    gps: Option<(Field, Field)>,
    gps_alt: Field,
    altitude: Field,
    rel_alt: Field,
    abs_alt: Field,
    height_h: Field,
    barometer: Field,
    pitch: Field,
    yaw: Field,
    roll: Field,
    frame_count: Option<u64>,
    captured_at: Option<String>,
    focal_len: Field,
    has_home: bool,
    compact: bool,
    baro_call: bool,
}

/// A numeric field: absent, present without a value (`N/A`), or a value.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
enum Field {
    #[default]
    Absent,
    NotAvailable,
    Value(f64),
}

impl Field {
    fn parse(s: &str) -> Field {
        let t = s.trim().trim_end_matches([',', ';']);
        if t.eq_ignore_ascii_case("n/a") || t.eq_ignore_ascii_case("na") || t == "-" {
            return Field::NotAvailable;
        }
        // Strip a unit suffix (`0.3M`, `85.80m`, `16ms`, `2.7°`).
        let end = t
            .char_indices()
            .find(|&(i, c)| !(c.is_ascii_digit() || c == '.' || ((c == '-' || c == '+') && i == 0)))
            .map_or(t.len(), |(i, _)| i);
        match t[..end].parse::<f64>() {
            Ok(v) if v.is_finite() => Field::Value(v),
            _ => Field::Absent,
        }
    }
    fn value(self) -> Option<f64> {
        match self {
            Field::Value(v) => Some(v),
            _ => None,
        }
    }
    fn present(self) -> bool {
        self != Field::Absent
    }
    fn or(self, other: Field) -> Field {
        if self.present() { self } else { other }
    }
}

impl CueFields {
    /// How many distinct fields the cue carried (to spot a cut-off last cue).
    fn count(&self) -> usize {
        let fields = [
            self.lat,
            self.lon,
            self.gps_alt,
            self.altitude,
            self.rel_alt,
            self.abs_alt,
            self.height_h,
            self.barometer,
            self.pitch,
            self.yaw,
            self.roll,
            self.focal_len,
        ];
        fields.iter().filter(|f| f.present()).count()
            + usize::from(self.gps.is_some()) * 2
            + usize::from(self.frame_count.is_some())
            + usize::from(self.captured_at.is_some())
    }
}

/// Parses a cue timestamp `HH:MM:SS,mmm` (or `.mmm`). Returns seconds and
/// whether the millisecond field overflowed (>= 1000).
fn parse_time(s: &str) -> Option<(f64, bool)> {
    let s = s.trim();
    let mut parts = s.splitn(3, ':');
    let h: u64 = parts.next()?.trim().parse().ok()?;
    let m: u64 = parts.next()?.trim().parse().ok()?;
    let rest = parts.next()?.trim();
    let (sec, ms) = match rest.find([',', '.']) {
        Some(i) => (&rest[..i], &rest[i + 1..]),
        None => (rest, "0"),
    };
    let sec: u64 = sec.parse().ok()?;
    let ms_digits: String = ms.chars().take_while(char::is_ascii_digit).collect();
    if ms_digits.is_empty() || ms_digits.len() > 6 {
        return None;
    }
    let ms: u64 = ms_digits.parse().ok()?;
    let total_ms = ((h * 60 + m) * 60 + sec) * 1000 + ms;
    Some((total_ms as f64 / 1000.0, ms >= 1000))
}

/// A timing line: `start --> end`.
fn parse_timing(line: &str) -> Option<(f64, f64, bool)> {
    let i = line.find("-->")?;
    let (a, ov_a) = parse_time(&line[..i])?;
    let (b, ov_b) = parse_time(&line[i + 3..])?;
    Some((a, b, ov_a || ov_b))
}

/// Removes `<...>` tags (each becomes a space).
fn strip_tags(s: &str, out: &mut String) {
    let mut rest = s;
    while let Some(i) = rest.find('<') {
        out.push_str(&rest[..i]);
        match rest[i..].find('>') {
            Some(j) => {
                out.push(' ');
                rest = &rest[i + j + 1..];
            }
            None => return,
        }
    }
    out.push_str(rest);
}

/// Finds `NAME(` / `NAME (` groups and returns their comma-separated values
/// (only groups closed by `)`: a cut-off group is ignored).
fn call_groups<'a>(body: &'a str, name: &str) -> Vec<Vec<&'a str>> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = body[from..].find(name) {
        let start = from + i;
        from = start + name.len();
        // The name must start a word (so `F.PRY` is not `G.PRY`'s tail etc.).
        if start > 0 {
            let prev = body[..start].chars().next_back().unwrap_or(' ');
            if prev.is_ascii_alphanumeric() || prev == '.' || prev == '_' {
                continue;
            }
        }
        let rest = body[from..].trim_start();
        let Some(inner) = rest.strip_prefix('(') else {
            continue;
        };
        let Some(close) = inner.find(')') else {
            continue;
        };
        out.push(inner[..close].split(',').map(str::trim).collect());
    }
    out
}

/// `key : value` pairs: a key is the identifier right before a colon; the
/// value is the next whitespace-separated token.
fn key_values(body: &str, mut f: impl FnMut(&str, &str)) {
    // Delimiters are ASCII, so every split point is a char boundary.
    let tokens: Vec<&str> = body
        .split(|c: char| c.is_ascii_whitespace() || matches!(c, '[' | ']' | ','))
        .filter(|t| !t.is_empty())
        .collect();
    let mut i = 0;
    while i < tokens.len() {
        let tok = tokens[i];
        if tok == ":" {
            if i > 0 && i + 1 < tokens.len() {
                f(tokens[i - 1], tokens[i + 1]);
            }
            i += 2;
            continue;
        }
        if let Some(key) = tok.strip_suffix(':') {
            if !key.contains(':') && i + 1 < tokens.len() {
                f(key, tokens[i + 1]);
                i += 2;
                continue;
            }
        } else if let Some((k, v)) = tok.split_once(':')
            && !k.is_empty()
            && !v.is_empty()
            && !v.contains(':')
        {
            f(k, v);
        }
        i += 1;
    }
}

/// Finds a date-time `YYYY-MM-DD HH:MM:SS[,.]frac[,micro]` (or with dots in
/// the date) and returns it in ISO 8601 form.
fn find_datetime(body: &str) -> Option<String> {
    let b = body.as_bytes();
    let digit = |i: usize| b.get(i).is_some_and(u8::is_ascii_digit);
    for (p, _) in body.match_indices(['-', '.']) {
        if p < 4 || p - 4 + 19 > b.len() {
            continue;
        }
        let i = p - 4;
        let date_ok = (0..4).all(|k| digit(i + k))
            && matches!(b[i + 4], b'-' | b'.')
            && digit(i + 5)
            && digit(i + 6)
            && b[i + 7] == b[i + 4]
            && digit(i + 8)
            && digit(i + 9)
            && b[i + 10] == b' '
            && digit(i + 11)
            && digit(i + 12)
            && b[i + 13] == b':'
            && digit(i + 14)
            && digit(i + 15)
            && b[i + 16] == b':'
            && digit(i + 17)
            && digit(i + 18);
        if date_ok && (i == 0 || !digit(i - 1)) {
            let date = format!(
                "{}-{}-{}T{}",
                &body[i..i + 4],
                &body[i + 5..i + 7],
                &body[i + 8..i + 10],
                &body[i + 11..i + 19]
            );
            // Fraction: `,720,764` (ms, µs) or `.623`.
            let mut frac = String::new();
            let mut j = i + 19;
            while j < b.len() && matches!(b[j], b',' | b'.') && digit(j + 1) {
                let mut k = j + 1;
                while k < b.len() && b[k].is_ascii_digit() {
                    k += 1;
                }
                frac.push_str(&body[j + 1..k]);
                j = k;
            }
            return Some(if frac.is_empty() {
                date
            } else {
                format!("{date}.{frac}")
            });
        }
    }
    None
}

/// Reads the fields of one cue body (tags already removed).
fn read_cue(body: &str) -> CueFields {
    let mut c = CueFields::default();
    key_values(body, |k, v| {
        if k.len() > 12 {
            return;
        }
        let mut low = [0u8; 12];
        for (d, s) in low.iter_mut().zip(k.bytes()) {
            *d = s.to_ascii_lowercase();
        }
        let k = std::str::from_utf8(&low[..k.len()]).unwrap_or("");
        match k {
            "latitude" | "lat" => c.lat = Field::parse(v),
            "longitude" | "longtitude" | "lon" | "lng" => c.lon = Field::parse(v),
            "altitude" | "alt" => c.altitude = Field::parse(v),
            "rel_alt" => c.rel_alt = Field::parse(v),
            "abs_alt" => c.abs_alt = Field::parse(v),
            "barometer" => c.barometer = Field::parse(v),
            "focal_len" => c.focal_len = Field::parse(v),
            "gb_pitch" | "gimbal_pitch" => c.pitch = Field::parse(v),
            "gb_yaw" | "gimbal_yaw" => c.yaw = Field::parse(v),
            "gb_roll" | "gimbal_roll" => c.roll = Field::parse(v),
            "framecnt" | "srtcnt" => {
                c.frame_count = v.trim_end_matches(',').parse().ok();
            }
            _ => {}
        }
    });
    if !body.contains('(') {
        c.captured_at = find_datetime(body);
        return c;
    }
    if let Some(g) = call_groups(body, "GPS").into_iter().next()
        && g.len() >= 2
    {
        c.gps = Some((Field::parse(g[0]), Field::parse(g[1])));
        if let Some(a) = g.get(2) {
            c.gps_alt = Field::parse(a);
        }
    }
    if let Some(g) = call_groups(body, "BAROMETER").into_iter().next()
        && let Some(v) = g.first()
    {
        c.barometer = Field::parse(v);
        c.baro_call = true;
    }
    if let Some(g) = call_groups(body, "G.PRY").into_iter().next() {
        // G.PRY (pitch, roll, yaw)
        if g.len() == 3 {
            c.pitch = Field::parse(g[0]);
            c.roll = Field::parse(g[1]);
            c.yaw = Field::parse(g[2]);
        }
    }
    c.has_home = body.contains("HOME(") || body.contains("HOME (");
    // Compact dialect: comma-separated `H 85.80m`, `D 698.70m`.
    if body.contains(", D ") || body.contains(", H ") {
        c.compact = true;
        for piece in body.split(',') {
            let p = piece.trim();
            if let Some(v) = p.strip_prefix("H ")
                && (v.trim_end().ends_with('m') || Field::parse(v) == Field::NotAvailable)
            {
                c.height_h = Field::parse(v);
            }
        }
    }
    c.captured_at = find_datetime(body);
    c
}

/// Parses the text of a DJI `.SRT` file; `path` only names it in messages.
///
/// # Errors
/// [`Error::NoTelemetry`] when the text holds no cue.
pub fn parse_srt(text: &str, path: &Path, options: &SrtOptions) -> Result<Track, Error> {
    let name = path.display().to_string();
    let lines: Vec<&str> = text.lines().collect();
    let mut timings: Vec<(usize, f64, f64, bool)> = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        if l.contains("-->")
            && let Some((a, b, ov)) = parse_timing(l)
        {
            timings.push((i, a, b, ov));
        }
    }
    if timings.is_empty() {
        let reason = if text.trim().is_empty() {
            "the file is empty".to_string()
        } else {
            "no subtitle cue (`HH:MM:SS,mmm --> HH:MM:SS,mmm`) found".to_string()
        };
        return Err(Error::NoTelemetry {
            path: path.to_path_buf(),
            reason,
        });
    }
    let mut warnings = Vec::new();
    let mut cues: Vec<(f64, f64, CueFields)> = Vec::with_capacity(timings.len());
    let mut body = String::new();
    let mut overflow = 0usize;
    for (k, &(line, a, b, ov)) in timings.iter().enumerate() {
        overflow += usize::from(ov);
        let end = timings.get(k + 1).map_or(lines.len(), |t| t.0);
        let mut last = end;
        // Drop the next cue's number line (and blank lines before it).
        while last > line + 1 && lines[last - 1].trim().is_empty() {
            last -= 1;
        }
        if k + 1 < timings.len()
            && last > line + 1
            && lines[last - 1].trim().chars().all(|c| c.is_ascii_digit())
        {
            last -= 1;
        }
        body.clear();
        for l in &lines[line + 1..last] {
            if !l.trim().is_empty() {
                strip_tags(l, &mut body);
                body.push(' ');
            }
        }
        cues.push((a, b, read_cue(&body)));
    }
    if overflow > 0 {
        warnings.push(format!(
            "{name}: {overflow} cue time(s) have a millisecond field of 1000 or more; carried into the seconds"
        ));
    }
    // A last cue with fewer fields than the one before: the file ends half-way.
    if cues.len() >= 2 {
        let n = cues.len();
        if cues[n - 1].2.count() < cues[n - 2].2.count() {
            warnings.push(format!(
                "{name}: the file ends half-way through cue {n} (t = {:.3} s): it carries {} of the {} fields of the cue before; that record was dropped",
                cues[n - 1].0,
                cues[n - 1].2.count(),
                cues[n - 2].2.count()
            ));
            cues.pop();
        }
    }
    if let Some((li, last)) = lines
        .iter()
        .enumerate()
        .rev()
        .find(|(_, l)| !l.trim().is_empty())
    {
        let l = last.trim();
        let cut_timing = l.contains("-->") && parse_timing(l).is_none();
        let cut_index =
            l.chars().all(|c| c.is_ascii_digit()) && timings.last().is_some_and(|t| t.0 < li);
        if cut_timing || cut_index {
            warnings.push(format!(
                "{name}: the file ends half-way through a cue after t = {:.3} s (last line `{l}`)",
                cues.last().map_or(0.0, |c| c.0)
            ));
        }
    }

    // Coordinate order of GPS(a, b): values beyond ±90 settle it.
    let has_gps = cues.iter().any(|c| c.2.gps.is_some());
    let has_bracket = cues.iter().any(|c| c.2.lat.present() || c.2.lon.present());
    let dialect = if has_bracket {
        Dialect::Bracket
    } else if has_gps {
        let home = cues.iter().any(|c| c.2.has_home);
        let compact = cues.iter().any(|c| c.2.compact);
        let baro_call = cues.iter().any(|c| c.2.baro_call);
        if compact {
            Dialect::Compact
        } else if baro_call {
            Dialect::Fpv
        } else if home {
            Dialect::HomeGps
        } else {
            Dialect::GpsBarometer
        }
    } else {
        Dialect::NoPosition
    };
    let order = options.gps_order.unwrap_or_else(|| {
        let (mut first_big, mut second_big) = (0usize, 0usize);
        for c in &cues {
            if let Some((Field::Value(a), Field::Value(b))) = c.2.gps {
                first_big += usize::from(a.abs() > 90.0);
                second_big += usize::from(b.abs() > 90.0);
            }
        }
        if first_big > second_big {
            GpsOrder::LonLat
        } else if second_big > first_big {
            GpsOrder::LatLon
        } else {
            match dialect {
                Dialect::HomeGps | Dialect::Compact => GpsOrder::LonLat,
                _ => GpsOrder::LatLon,
            }
        }
    });

    let mut records = Vec::with_capacity(cues.len());
    let mut no_fix = 0usize;
    for (a, b, c) in &cues {
        let (lat, lon) = match c.gps {
            _ if c.lat.present() || c.lon.present() => (c.lat, c.lon),
            Some((x, y)) => match order {
                GpsOrder::LatLon => (x, y),
                GpsOrder::LonLat => (y, x),
            },
            None => (Field::Absent, Field::Absent),
        };
        let (mut lat, mut lon) = (lat.value(), lon.value());
        let valid = matches!((lat, lon), (Some(la), Some(lo))
            if !(la == 0.0 && lo == 0.0) && la.abs() <= 90.0 && lo.abs() <= 180.0);
        if !valid {
            if dialect != Dialect::NoPosition {
                no_fix += 1;
            }
            lat = None;
            lon = None;
        }
        records.push(Record {
            t_s: *a,
            t_end_s: *b,
            lat_deg: lat,
            lon_deg: lon,
            rel_alt_m: c.rel_alt.or(c.barometer).or(c.height_h).value(),
            abs_alt_m: c.abs_alt.or(c.altitude).or(c.gps_alt).value(),
            gimbal_pitch_deg: c.pitch.value(),
            gimbal_yaw_deg: c.yaw.value(),
            gimbal_roll_deg: c.roll.value(),
            frame_count: c.frame_count,
            captured_at: c.captured_at.clone(),
            focal_length_mm: c.focal_len.value().map(|v| v / 10.0),
        });
    }
    if dialect == Dialect::NoPosition {
        warnings.push(format!(
            "{name}: no cue carries a position (camera settings only)"
        ));
    } else if no_fix > 0 {
        warnings.push(format!(
            "{name}: {no_fix} of {} records have no position fix (N/A, 0,0 in ATTI mode, or out of range)",
            records.len()
        ));
    }
    // Time order.
    let mut first_bad = None;
    for i in 1..records.len() {
        if records[i].t_s < records[i - 1].t_s {
            first_bad.get_or_insert(i);
        }
    }
    if let Some(i) = first_bad {
        warnings.push(format!(
            "{name}: times out of order: cue {} starts at {:.3} s, before cue {} ({:.3} s); records sorted by time",
            i + 1,
            records[i].t_s,
            i,
            records[i - 1].t_s
        ));
        records.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    }
    Ok(Track {
        source: path.to_path_buf(),
        dialect,
        records,
        warnings,
    })
}

/// The record matched to each video frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameMatch {
    /// Per frame, the index of its record (`None` before the first cue or
    /// well after the last).
    pub record: Vec<Option<usize>>,
    /// Problems found (more frames than records, frames outside the track).
    pub warnings: Vec<String>,
}

/// Matches video frames to records by time: frame time `t` gets the last
/// record whose cue starts at or before `t` (cue times are the frames'
/// presentation times on DJI firmware).
///
/// Frames before the first cue get `None`, and so do frames later than the
/// last cue's end plus one cue length. A warning is given when the video has
/// more frames than the track has records (records are then shared).
///
/// # Arguments
/// * `track`: the telemetry, in time order.
/// * `frame_times_s`: presentation time of each frame, seconds from the start.
///
/// # Example
/// ```
/// use orchard_camera::srt::{parse_srt, match_frames};
/// let t = parse_srt("1\n00:00:00,000 --> 00:00:01,000\nGPS(1.5,2.5,3)\n\n2\n00:00:01,000 --> 00:00:02,000\nGPS(1.6,2.6,3)\n",
///     std::path::Path::new("a.SRT"), &Default::default())?;
/// let m = match_frames(&t, &[0.0, 0.5, 1.2, 1.9]);
/// assert_eq!(m.record, vec![Some(0), Some(0), Some(1), Some(1)]);
/// assert_eq!(m.warnings.len(), 1); // 4 frames, 2 records
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn match_frames(track: &Track, frame_times_s: &[f64]) -> FrameMatch {
    const EPS_S: f64 = 1e-6;
    let recs = &track.records;
    let name = track.source.display();
    let mut warnings = Vec::new();
    let mut record = Vec::with_capacity(frame_times_s.len());
    let (mut before, mut after) = (0usize, 0usize);
    for &t in frame_times_s {
        let n = recs.partition_point(|r| r.t_s <= t + EPS_S);
        if n == 0 {
            before += 1;
            record.push(None);
            continue;
        }
        let i = n - 1;
        let r = &recs[i];
        let len = (r.t_end_s - r.t_s).max(0.0);
        if i + 1 == recs.len() && t > r.t_end_s + len + EPS_S {
            after += 1;
            record.push(None);
        } else {
            record.push(Some(i));
        }
    }
    if frame_times_s.len() > recs.len() {
        warnings.push(format!(
            "{name}: the video has {} frames but the telemetry only {} records; frames share records",
            frame_times_s.len(),
            recs.len()
        ));
    }
    if before > 0 {
        warnings.push(format!(
            "{name}: {before} frame(s) come before the first record"
        ));
    }
    if after > 0 {
        warnings.push(format!(
            "{name}: {after} frame(s) come after the last record"
        ));
    }
    FrameMatch { record, warnings }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Track, Error> {
        parse_srt(s, Path::new("t.SRT"), &SrtOptions::default())
    }

    #[test]
    fn time_parsing_carries_millisecond_overflow() {
        assert_eq!(parse_time("00:00:01,500"), Some((1.5, false)));
        assert_eq!(parse_time("01:02:03.004"), Some((3723.004, false)));
        assert_eq!(parse_time("00:00:59,1000"), Some((60.0, true)));
        assert_eq!(parse_time("00:00:xx,000"), None);
    }

    #[test]
    fn blank_line_inside_a_cue_does_not_split_it() -> Result<(), Error> {
        let t = parse(
            "1\n00:00:00,000 --> 00:00:00,033\n<font size=\"36\">FrameCnt : 1, DiffTime : 33ms\n\n\
             [latitude: 10.5] [longtitude: 20.25] [altitude: 30.0] </font>\n\n\
             2\n00:00:00,033 --> 00:00:00,066\n<font>FrameCnt : 2\n[latitude: 10.6] [longtitude: 20.35] [altitude: 31.0]</font>\n",
        )?;
        assert_eq!(t.records.len(), 2);
        assert_eq!(t.records[0].lat_deg, Some(10.5));
        assert_eq!(t.records[0].lon_deg, Some(20.25));
        assert_eq!(t.records[0].abs_alt_m, Some(30.0));
        assert_eq!(t.records[0].frame_count, Some(1));
        assert_eq!(t.records[1].t_s, 0.033);
        assert_eq!(t.dialect, Dialect::Bracket);
        Ok(())
    }

    #[test]
    fn atti_zero_and_na_are_no_fix() -> Result<(), Error> {
        let t = parse(
            "1\n00:00:00,000 --> 00:00:01,000\n[latitude: 0.000000] [longitude: 0.000000] [rel_alt: 1.0 abs_alt: 2.0]\n\n\
             2\n00:00:01,000 --> 00:00:02,000\n[latitude: N/A] [longitude: N/A] [rel_alt: 1.0 abs_alt: 2.0]\n",
        )?;
        assert!(
            t.records
                .iter()
                .all(|r| r.lat_deg.is_none() && r.lon_deg.is_none())
        );
        assert_eq!(t.records[1].rel_alt_m, Some(1.0));
        assert!(
            t.warnings
                .iter()
                .any(|w| w.contains("2 of 2 records have no position"))
        );
        Ok(())
    }

    #[test]
    fn gps_order_from_magnitude_and_dialect() -> Result<(), Error> {
        // Longitude > 90 first: lon-first whatever the dialect.
        let t =
            parse("1\n00:00:00,000 --> 00:00:01,000\nGPS(149.0251,-20.2533,16) BAROMETER:1.9\n")?;
        assert_eq!(t.records[0].lat_deg, Some(-20.2533));
        assert_eq!(t.records[0].lon_deg, Some(149.0251));
        assert_eq!(t.records[0].rel_alt_m, Some(1.9));
        // Ambiguous values: the M300 dialect is lat-first ...
        let t = parse(
            "1\n00:00:00,000 --> 00:00:01,000\n2022.06.21 16:06:17\nGPS(36.6146,-6.1120,0.0M) BAROMETER:0.3M\n",
        )?;
        assert_eq!(t.dialect, Dialect::GpsBarometer);
        assert_eq!(
            (t.records[0].lat_deg, t.records[0].lon_deg),
            (Some(36.6146), Some(-6.112))
        );
        assert_eq!(
            t.records[0].captured_at.as_deref(),
            Some("2022-06-21T16:06:17")
        );
        // ... the 2017 HOME dialect lon-first.
        let t = parse(
            "1\n00:00:01,000 --> 00:00:02,000\nHOME(-58.4563,-34.7386) 2017.07.03 10:15:03\nGPS(-58.4563,-34.7383,19) BAROMETER:20.1\n",
        )?;
        assert_eq!(t.dialect, Dialect::HomeGps);
        assert_eq!(
            (t.records[0].lat_deg, t.records[0].lon_deg),
            (Some(-34.7383), Some(-58.4563))
        );
        Ok(())
    }

    #[test]
    fn compact_dialect_reads_height_and_gimbal() -> Result<(), Error> {
        let t = parse(
            "1\n00:00:00,000 --> 00:00:01,000\nF/5.6, SS 400, ISO 100, EV 0, GPS (-58.851745, -34.237922, 15), HOME (-58.847509, -34.232707, -57.98m), D 698.70m, H 85.80m, H.S 0.00m/s, V.S 0.00m/s, F.PRY (2.7°, -7.0°, 110.1°), G.PRY (-24.4°, 0.0°, 110.4°)\n",
        )?;
        let r = &t.records[0];
        assert_eq!(t.dialect, Dialect::Compact);
        assert_eq!((r.lat_deg, r.lon_deg), (Some(-34.237922), Some(-58.851745)));
        assert_eq!(r.rel_alt_m, Some(85.8));
        assert_eq!(r.abs_alt_m, Some(15.0));
        assert_eq!(
            (r.gimbal_pitch_deg, r.gimbal_roll_deg, r.gimbal_yaw_deg),
            (Some(-24.4), Some(0.0), Some(110.4))
        );
        Ok(())
    }

    #[test]
    fn out_of_order_times_are_sorted_with_a_warning() -> Result<(), Error> {
        let t = parse(
            "1\n00:00:02,000 --> 00:00:03,000\nGPS(1.0,2.0,3)\n\n2\n00:00:01,000 --> 00:00:02,000\nGPS(1.1,2.1,3)\n",
        )?;
        assert_eq!(t.records[0].t_s, 1.0);
        assert!(
            t.warnings
                .iter()
                .any(|w| w.starts_with("t.SRT: times out of order")),
            "{:?}",
            t.warnings
        );
        Ok(())
    }

    #[test]
    fn empty_and_foreign_text_are_errors() {
        assert!(matches!(parse(""), Err(Error::NoTelemetry { .. })));
        assert!(matches!(
            parse("hello\nworld\n"),
            Err(Error::NoTelemetry { .. })
        ));
    }

    #[test]
    fn cut_off_group_is_not_read_as_a_value() -> Result<(), Error> {
        let t = parse(
            "1\n00:00:00,000 --> 00:00:01,000\nGPS(10.25,20.5,3) BAROMETER:1.0\n\n2\n00:00:01,000 --> 00:00:02,000\nGPS(10.3",
        )?;
        assert_eq!(t.records.len(), 1);
        assert!(t.warnings.iter().any(|w| w.contains("ends half-way")));
        Ok(())
    }

    #[test]
    fn frames_before_and_after_the_track() -> Result<(), Error> {
        let t = parse("1\n00:00:01,000 --> 00:00:02,000\nGPS(1.0,2.0,3)\n")?;
        let m = match_frames(&t, &[0.5, 1.0, 2.5, 3.5]);
        assert_eq!(m.record, vec![None, Some(0), Some(0), None]);
        assert_eq!(m.warnings.len(), 3);
        Ok(())
    }
}
