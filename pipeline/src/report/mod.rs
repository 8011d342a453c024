//! The fault report files of FORMATS.md sections 2 and 5.2: `report.json`,
//! `report.csv`, the row panoramas as PNG, `faults.geojson` and `faults.kml`
//! (written by [`orchard_formats::faults`]), and one self-contained
//! `report.html` a grower opens offline, with a map of the block when the
//! report is geo-referenced.
//!
//! Every file is written atomically (a temporary file in the same folder, then
//! a rename), so a reader never sees a half-written report.
//!
//! # Example
//! ```
//! use orchard_formats::{Report, SprayPolarity};
//! use orchard_pipeline::report::report_csv;
//! let report = Report { tool: "orchard 0.1.0".into(), manifest: "flight.toml".into(),
//!     spray_polarity: SprayPolarity::Cooling, rows: vec![], flown_at: None, weather: None };
//! assert_eq!(report_csv(&report)?, "row,emitter,position_ft,status,zone,score,lat_deg,lon_deg\n");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod html;
mod map;
mod png;

use std::path::{Path, PathBuf};

use ndarray::Array2;
use orchard_formats::{PanoramaRef, Report, ReportRow};

use crate::Error;

pub use html::{PHONE_BREAK_PX, report_html, report_html_from_strips, row_strips_html};
pub use png::{difference_rgba, grey_rgba, png_bytes};

/// The columns of `report.csv`, in order (`lat_deg`, `lon_deg` empty when the
/// emitter has no position).
pub const REPORT_CSV_COLUMNS: [&str; 8] = [
    "row",
    "emitter",
    "position_ft",
    "status",
    "zone",
    "score",
    "lat_deg",
    "lon_deg",
];

/// Decimal places of `lat_deg`/`lon_deg` in `report.csv` (1e-7 deg is about 1 cm).
const CSV_LAT_LON_DECIMALS: usize = 7;

/// The rectangle of one emitter zone on the inspection panorama, pixels, for
/// drawing; `emitter` indexes the row's `emitters`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneMark {
    /// Index into the report row's `emitters`.
    pub emitter: usize,
    /// Left column.
    pub x0: f64,
    /// Right column.
    pub x1: f64,
    /// Top row.
    pub y0: f64,
    /// Bottom row.
    pub y1: f64,
}

/// The images of one processed row, all in the inspection panorama's frame.
#[derive(Debug, Clone)]
pub struct RowImages {
    /// Inspection panorama, gain-compensated float grey levels, NaN uncovered.
    pub inspection: Array2<f32>,
    /// Baseline panorama registered into the inspection frame.
    pub baseline: Array2<f32>,
    /// Clear-run panorama registered into the inspection frame, when given.
    pub clear: Option<Array2<f32>>,
    /// Visible-light (luminance) panorama registered into the inspection frame, when given.
    pub rgb: Option<Array2<f32>>,
    /// Loss of spray effect against the baseline as a fraction of the local spray
    /// contrast: 0 = as the baseline, +1 = no spray at all, negative = more
    /// water than the baseline (a gusher). NaN where unknown.
    pub difference: Option<Array2<f32>>,
    /// Zone rectangles of the faulty emitters (and of any others worth drawing).
    pub marks: Vec<ZoneMark>,
}

/// The folder name of a row's images inside the report folder: the row id when
/// it is made of ASCII letters, digits, `-` and `_` only; otherwise the id with
/// every other character replaced by `_` and a hash of the id appended, so
/// distinct ids never share a folder.
pub fn row_dir_name(row_id: &str) -> String {
    let s: String = row_id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if !s.is_empty() && s == row_id {
        return s;
    }
    // The id had characters a folder name cannot safely carry: keep the readable
    // part and add a hash of the whole id, so that two ids ("A/1", "A_1") never
    // share a folder. FNV-1a (64 bit), written out: a dozen lines, no crate needed
    // for a stable non-cryptographic name.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in row_id.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{}-{:08x}", if s.is_empty() { "_" } else { &s }, h >> 32)
}

/// The [`PanoramaRef`] of a row whose images [`write_report`] writes.
pub fn panorama_ref(row_id: &str, images: &RowImages, ft_per_px: f64, x0_px: f64) -> PanoramaRef {
    let d = row_dir_name(row_id);
    PanoramaRef {
        inspection: format!("{d}/inspection.png"),
        baseline: format!("{d}/baseline.png"),
        clear: images.clear.as_ref().map(|_| format!("{d}/clear.png")),
        difference: images
            .difference
            .as_ref()
            .map(|_| format!("{d}/difference.png")),
        rgb: images.rgb.as_ref().map(|_| format!("{d}/rgb.png")),
        ft_per_px,
        x0_px,
        units: Some("grey".into()),
    }
}

/// Writes `bytes` to `path` atomically ([`orchard_formats::write_atomic`]).
///
/// # Errors
/// [`Error::File`] naming the file when creating the folder, writing or renaming fails.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    orchard_formats::write_atomic(path, bytes).map_err(|e| match e {
        orchard_formats::Error::Write { path, source } => Error::File { path, source },
        other => Error::Format(other),
    })
}

/// `report.csv`: a header and one line per emitter,
/// `row,emitter,position_ft,status,zone,score,lat_deg,lon_deg` ([`REPORT_CSV_COLUMNS`];
/// `zone` empty when ok, `lat_deg`/`lon_deg` empty when the emitter has no valid
/// WGS-84 position).
///
/// # Errors
/// [`Error::Report`] if the CSV writer fails (it does not for in-memory output).
pub fn report_csv(report: &Report) -> Result<String, Error> {
    let err = |e: &dyn std::fmt::Display| Error::Report {
        path: PathBuf::from("report.csv"),
        message: e.to_string(),
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(REPORT_CSV_COLUMNS).map_err(|e| err(&e))?;
    for row in &report.rows {
        for e in &row.emitters {
            let (lat, lon) = match (e.lat_deg, e.lon_deg) {
                (Some(lat), Some(lon)) if orchard_formats::faults::valid_lat_lon(lat, lon) => (
                    format!("{lat:.CSV_LAT_LON_DECIMALS$}"),
                    format!("{lon:.CSV_LAT_LON_DECIMALS$}"),
                ),
                _ => (String::new(), String::new()),
            };
            w.write_record([
                row.id.as_str(),
                e.id.as_str(),
                &format!("{}", e.position_ft),
                e.status.as_str(),
                e.zone.map_or("", |z| z.as_str()),
                &format!("{:.3}", e.score),
                &lat,
                &lon,
            ])
            .map_err(|e| err(&e))?;
        }
    }
    let bytes = w.into_inner().map_err(|e| err(&e))?;
    String::from_utf8(bytes).map_err(|e| err(&e))
}

/// Writes the whole report into `dir`: the row PNGs (`<row>/inspection.png`,
/// `baseline.png`, `clear.png`, `rgb.png`, `difference.png`) and the files of
/// [`write_report_files`]. `images[i]` belongs to `report.rows[i]` (`None` for a
/// failed row).
///
/// # Errors
/// [`Error::File`] / [`Error::Image`] / [`Error::Report`] naming the file that failed.
pub fn write_report(
    dir: &Path,
    report: &Report,
    images: &[Option<RowImages>],
) -> Result<(), Error> {
    let mut strips = Vec::with_capacity(report.rows.len());
    for (i, row) in report.rows.iter().enumerate() {
        let img = images.get(i).and_then(Option::as_ref);
        if let Some(img) = img {
            write_row_images(dir, row, img)?;
        }
        strips.push(img.map(|img| row_strips_html(row, img)).transpose()?);
    }
    write_report_files(dir, report, &strips)
}

/// Writes the report's own files into `dir`, each atomically: `report.json`,
/// `report.csv`, `faults.geojson`, `faults.kml` (empty collections when nothing
/// is geo-referenced) and `report.html` from the rows' [`row_strips_html`]
/// (`strips[i]` belongs to `report.rows[i]`). A writer that streams rows (as
/// `inspect` does) writes the row images as rows finish and calls this at the end.
///
/// # Errors
/// [`Error::File`] / [`Error::Report`] / [`Error::Format`] naming the file that failed.
pub fn write_report_files(
    dir: &Path,
    report: &Report,
    strips: &[Option<String>],
) -> Result<(), Error> {
    let json = serde_json::to_string_pretty(report).map_err(|e| Error::Report {
        path: dir.join("report.json"),
        message: e.to_string(),
    })?;
    write_atomic(&dir.join("report.json"), format!("{json}\n").as_bytes())?;
    write_atomic(&dir.join("report.csv"), report_csv(report)?.as_bytes())?;
    orchard_formats::faults::write_faults(dir, report).map_err(|e| match e {
        orchard_formats::Error::Write { path, source } => Error::File { path, source },
        other => Error::Format(other),
    })?;
    let html = report_html_from_strips(report, strips)?;
    write_atomic(&dir.join("report.html"), html.as_bytes())?;
    Ok(())
}

/// Writes one row's PNGs (the paths of its `panorama` entry) into `dir`; a row
/// without a `panorama` has none.
///
/// # Errors
/// [`Error::Image`] when a PNG cannot be encoded, [`Error::File`] when it cannot be written.
pub fn write_row_images(dir: &Path, row: &ReportRow, img: &RowImages) -> Result<(), Error> {
    let Some(pano) = &row.panorama else {
        return Ok(());
    };
    let write_png = |rel: &str, rgba: (u32, u32, Vec<u8>)| -> Result<(), Error> {
        let path = dir.join(rel);
        let bytes = png_bytes(rgba.0, rgba.1, &rgba.2).map_err(|message| Error::Image {
            path: path.clone(),
            message,
        })?;
        write_atomic(&path, &bytes)
    };
    write_png(&pano.inspection, grey_rgba(&img.inspection))?;
    write_png(&pano.baseline, grey_rgba(&img.baseline))?;
    if let (Some(rel), Some(c)) = (&pano.clear, &img.clear) {
        write_png(rel, grey_rgba(c))?;
    }
    if let (Some(rel), Some(r)) = (&pano.rgb, &img.rgb) {
        write_png(rel, grey_rgba(r))?;
    }
    if let (Some(rel), Some(d)) = (&pano.difference, &img.difference) {
        write_png(rel, difference_rgba(d))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use orchard_formats::{EmitterReport, ReportRow, SprayPolarity, Status, Zone};

    pub(crate) fn sample_report() -> (Report, Vec<Option<RowImages>>) {
        let (w, h) = (120usize, 40usize);
        let inspection = Array2::from_shape_fn((h, w), |(y, x)| {
            if x < 3 {
                f32::NAN
            } else {
                (x as f32 * 0.1).sin() + y as f32 * 0.01
            }
        });
        let images = RowImages {
            baseline: inspection.mapv(|v| v * 2.0 + 1.0),
            difference: Some(inspection.mapv(|v| v * 0.5)),
            clear: None,
            rgb: None,
            inspection,
            marks: vec![ZoneMark {
                emitter: 1,
                x0: 50.0,
                x1: 70.0,
                y0: 5.0,
                y1: 20.0,
            }],
        };
        let row = ReportRow {
            id: "A 1".into(),
            panorama: Some(panorama_ref("A 1", &images, 0.1, 10.0)),
            emitters: vec![
                EmitterReport::new("A1", 3.0, Status::Ok, None, 0.04, Some([40.0, 20.0])),
                EmitterReport::new(
                    "A2",
                    5.0,
                    Status::Plug,
                    Some(Zone::Upper),
                    0.91,
                    Some([60.0, 12.0]),
                ),
            ],
            ..ReportRow::failed("A 1", "a <warning> & more".into())
        };
        let failed = ReportRow::failed("B", "B-baseline.mp4: no such file".into());
        let report = Report {
            tool: "orchard 0.1.0".into(),
            manifest: "flight.toml".into(),
            spray_polarity: SprayPolarity::Cooling,
            rows: vec![row, failed],
            flown_at: None,
            weather: None,
        };
        (report, vec![Some(images), None])
    }

    #[test]
    fn csv_has_one_line_per_emitter() -> Result<(), Error> {
        let (report, _) = sample_report();
        let csv = report_csv(&report)?;
        assert_eq!(
            csv,
            "row,emitter,position_ft,status,zone,score,lat_deg,lon_deg\nA 1,A1,3,ok,,0.040,,\nA 1,A2,5,plug,upper,0.910,,\n"
        );
        // Positions, when known, in the last two columns; a broken one stays empty.
        let (mut report, _) = sample_report();
        report.rows[0].emitters[0].lat_deg = Some(36.75);
        report.rows[0].emitters[0].lon_deg = Some(-119.770_123_456);
        report.rows[0].emitters[1].lat_deg = Some(91.0);
        report.rows[0].emitters[1].lon_deg = Some(-119.77);
        let text = report_csv(&report)?;
        let mut r = csv::Reader::from_reader(text.as_bytes());
        assert_eq!(
            r.headers().map_err(|e| Error::Report {
                path: "h".into(),
                message: e.to_string()
            })?,
            REPORT_CSV_COLUMNS.as_slice()
        );
        let lines: Vec<csv::StringRecord> =
            r.records()
                .collect::<Result<_, _>>()
                .map_err(|e| Error::Report {
                    path: "r".into(),
                    message: e.to_string(),
                })?;
        assert_eq!((&lines[0][6], &lines[0][7]), ("36.7500000", "-119.7701235"));
        assert_eq!((&lines[1][6], &lines[1][7]), ("", ""));
        Ok(())
    }

    #[test]
    fn writes_every_file_and_json_round_trips() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let (report, images) = sample_report();
        write_report(dir.path(), &report, &images)?;
        let d = row_dir_name("A 1");
        for f in [
            "report.json".to_string(),
            "report.csv".into(),
            "report.html".into(),
            "faults.geojson".into(),
            "faults.kml".into(),
            format!("{d}/inspection.png"),
            format!("{d}/baseline.png"),
            format!("{d}/difference.png"),
        ] {
            assert!(dir.path().join(&f).is_file(), "{f} missing");
        }
        let back = Report::load(&dir.path().join("report.json"))?;
        assert_eq!(back, report);
        let png = image::open(dir.path().join(&d).join("inspection.png"))?.to_rgba8();
        assert_eq!(png.dimensions(), (120, 40));
        assert_eq!(png.get_pixel(0, 0).0[3], 0, "NaN is transparent");
        assert_eq!(png.get_pixel(50, 10).0[3], 255);
        // No temporary files are left behind.
        let leftovers = std::fs::read_dir(dir.path())?
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
            .count();
        assert_eq!(leftovers, 0);
        Ok(())
    }

    #[test]
    fn row_dir_names_are_safe() {
        assert_eq!(row_dir_name("A"), "A");
        assert_eq!(row_dir_name("A_1"), "A_1");
        let d = row_dir_name("../x y");
        assert!(
            d.starts_with("___x_y-") && d.len() == "___x_y-".len() + 8,
            "{d}"
        );
        assert!(row_dir_name("").starts_with("_-"));
        // Ids that sanitise alike still get their own folders.
        assert_ne!(row_dir_name("A/1"), row_dir_name("A_1"));
        assert_ne!(row_dir_name("A/1"), row_dir_name("A 1"));
    }
}
