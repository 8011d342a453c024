//! `report.html` in a real browser (issue 14 item 3): headless Chromium lays the
//! page out at 1400 px and at 412 px (a phone) and a script injected into a copy
//! of the page measures every element's box against the viewport. Nothing may
//! stick out of the page (an element inside a box that scrolls or clips, such as
//! the panorama strips, counts as inside), the page may not scroll sideways, and
//! the map, its pins, the `geo:` links and the foot rulers must be there.
//!
//! The report is built here from `Report` values with positions (a library call
//! of the report writer), so this test does not depend on how `inspect` finds
//! positions. Screenshots are saved too (`ORCHARD_LAYOUT_DIR=DIR` keeps them).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ndarray::Array2;
use orchard_formats::{
    EmitterReport, GeoPoint, Report, ReportRow, SprayPolarity, Status, Verdict, Weather, Zone,
};
use orchard_pipeline::report::{RowImages, ZoneMark, panorama_ref, write_report};

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// Chromium's own limit for one page load, wall clock.
const CHROMIUM_TIMEOUT: Duration = Duration::from_secs(90);

/// Metres per degree of latitude near 36.75 N (for placing the test emitters).
const M_PER_DEG_LAT: f64 = 111_000.0;

/// A row of `n` emitters every 6 ft running east from `(lat, lon)`, with the
/// given statuses by index, positions along the row, and panorama images.
fn row(
    id: &str,
    lat: f64,
    lon: f64,
    n: usize,
    faults: &[(usize, Status)],
) -> (ReportRow, RowImages) {
    let ft_per_px = 0.05;
    let x0_px = 40.0;
    let len_ft = 6.0 * n as f64;
    let w = (x0_px + len_ft / ft_per_px + 40.0) as usize;
    let h = 120;
    let inspection = Array2::from_shape_fn((h, w), |(y, x)| {
        ((x as f32) * 0.05).sin() * 10.0 + (y as f32) * 0.1 + 100.0
    });
    let m_per_deg_lon = M_PER_DEG_LAT * lat.to_radians().cos();
    let ft_to_lon = |ft: f64| lon + ft * 0.3048 / m_per_deg_lon;
    let mut emitters = Vec::new();
    let mut marks = Vec::new();
    for i in 0..n {
        let pos = 3.0 + 6.0 * i as f64;
        let status = faults
            .iter()
            .find(|(k, _)| *k == i)
            .map_or(Status::Ok, |(_, s)| *s);
        let zone = match status {
            Status::Plug | Status::PartialPlug => Some(Zone::Upper),
            Status::Gusher => Some(Zone::Whole),
            _ => None,
        };
        let x = x0_px + pos / ft_per_px;
        let mut e = EmitterReport::new(
            &format!("{id}{}", i + 1),
            pos,
            status,
            zone,
            0.9,
            Some([x, 60.0]),
        );
        e.lat_deg = Some(lat);
        e.lon_deg = Some(ft_to_lon(pos));
        if status == Status::Inconclusive {
            e.reason = Some("the inspection pass did not film this emitter's canopy".into());
        }
        if status.is_fault() {
            marks.push(ZoneMark {
                emitter: i,
                x0: x - 20.0,
                x1: x + 20.0,
                y0: 20.0,
                y1: 80.0,
            });
        }
        emitters.push(e);
    }
    let images = RowImages {
        baseline: inspection.mapv(|v| v * 0.9),
        difference: Some(inspection.mapv(|v| (v - 100.0) / 20.0)),
        clear: None,
        rgb: None,
        inspection,
        marks,
    };
    let r = ReportRow {
        id: id.into(),
        panorama: Some(panorama_ref(id, &images, ft_per_px, x0_px)),
        emitters,
        warnings: vec![],
        verdict: Verdict::Judged,
        verdict_reason: None,
        start: Some(GeoPoint {
            lat_deg: lat,
            lon_deg: lon,
        }),
        end: Some(GeoPoint {
            lat_deg: lat,
            lon_deg: ft_to_lon(len_ft),
        }),
    };
    (r, images)
}

/// Three judged rows 6 m apart (faults of every kind, an inconclusive emitter),
/// a not-judgeable row, and a row that failed.
fn geo_report() -> (Report, Vec<Option<RowImages>>, usize) {
    let (lat0, lon0) = (36.75, -119.77);
    let dlat = 6.0 / M_PER_DEG_LAT;
    let (a, ia) = row(
        "A",
        lat0,
        lon0,
        40,
        &[
            (3, Status::Plug),
            (17, Status::PartialPlug),
            (30, Status::Gusher),
        ],
    );
    let (b, ib) = row(
        "B",
        lat0 + dlat,
        lon0,
        40,
        &[(8, Status::Inconclusive), (25, Status::Plug)],
    );
    let (c, ic) = row(
        "C with a rather long row name",
        lat0 + 2.0 * dlat,
        lon0,
        36,
        &[],
    );
    let (mut d, id) = row("D", lat0 + 3.0 * dlat, lon0, 20, &[]);
    d.verdict = Verdict::NotJudgeable;
    d.verdict_reason = Some("the spray effect is below what the video can show".into());
    for e in &mut d.emitters {
        e.status = Status::Inconclusive;
        e.reason = Some("row not judgeable".into());
    }
    let failed = ReportRow::failed("E", "E-baseline.mp4: no such file".into());
    let report = Report {
        tool: "orchard 0.1.0".into(),
        manifest: "flight.toml".into(),
        spray_polarity: SprayPolarity::Cooling,
        rows: vec![a, b, c, d, failed],
        flown_at: Some("2026-07-14T10:32:05Z".into()),
        weather: Some(Weather {
            air_temp_f: 91.0,
            water_temp_f: 64.0,
        }),
    };
    // Pins: the non-ok emitters with positions (A: 3, B: 2, D: 20).
    (
        report,
        vec![Some(ia), Some(ib), Some(ic), Some(id), None],
        25,
    )
}

/// Chromium, or an error saying how to install it.
fn chromium() -> Result<PathBuf, String> {
    for p in ["/usr/bin/chromium", "/usr/bin/chromium-browser"] {
        if Path::new(p).is_file() {
            return Ok(PathBuf::from(p));
        }
    }
    Err("chromium not found: run scripts/install-deps.sh (Debian package `chromium`)".into())
}

/// Runs headless Chromium on `page` at `width` x `height` CSS px with `extra`
/// arguments and returns its stdout.
fn run_chromium(
    page: &Path,
    width: u32,
    height: u32,
    extra: &[String],
) -> Result<String, Box<dyn std::error::Error>> {
    let profile = tempfile::tempdir()?;
    let mut cmd = Command::new(chromium()?);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        "--virtual-time-budget=3000",
    ])
    .arg(format!("--user-data-dir={}", profile.path().display()))
    .arg(format!("--window-size={width},{height}"))
    .args(extra)
    .arg(format!("file://{}", page.display()))
    .stdin(Stdio::null())
    // To files: a DOM dump of megabytes would fill a pipe nobody reads while waiting.
    .stdout(std::fs::File::create(profile.path().join("stdout"))?)
    .stderr(std::fs::File::create(profile.path().join("stderr"))?);
    let mut child = cmd.spawn()?;
    let t0 = Instant::now();
    loop {
        if child.try_wait()?.is_some() {
            break;
        }
        if t0.elapsed() > CHROMIUM_TIMEOUT {
            let _ = child.kill();
            return Err(format!("chromium did not finish in {CHROMIUM_TIMEOUT:?}").into());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let status = child.wait()?;
    if !status.success() {
        return Err(format!(
            "chromium failed ({status}): {}",
            std::fs::read_to_string(profile.path().join("stderr")).unwrap_or_default()
        )
        .into());
    }
    Ok(String::from_utf8_lossy(&std::fs::read(profile.path().join("stdout"))?).into_owned())
}

/// Measures the laid-out page and writes the result, as JSON, into a hidden
/// `<pre id="layout-result">` that `--dump-dom` prints.
const MEASURE_JS: &str = r#"<script>
window.addEventListener('load', function () {
  var vw = window.innerWidth;
  function clipped(el) {
    for (var p = el.parentElement; p && p !== document.documentElement; p = p.parentElement) {
      var o = getComputedStyle(p).overflowX;
      if (o === 'auto' || o === 'scroll' || o === 'hidden' || o === 'clip') return true;
    }
    return false;
  }
  var wide = [];
  document.querySelectorAll('body *').forEach(function (el) {
    var r = el.getBoundingClientRect();
    if (r.width === 0 && r.height === 0) return;
    if ((r.right > vw + 0.5 || r.left < -0.5) && !clipped(el)) {
      wide.push(el.tagName + '.' + (el.getAttribute('class') || '') + ' ' + Math.round(r.left) + '..' + Math.round(r.right));
    }
  });
  function box(sel) {
    var e = document.querySelector(sel);
    if (!e) return null;
    var r = e.getBoundingClientRect();
    return [r.left, r.right, r.width, r.height, r.top];
  }
  var tr = document.querySelector('table.faults tbody tr');
  var res = {
    vw: vw,
    scrollWidth: document.documentElement.scrollWidth,
    wide: wide,
    pins: document.querySelectorAll('svg.mapsvg .pin').length,
    geoLinks: document.querySelectorAll('a[href^="geo:"]').length,
    navButtons: document.querySelectorAll('table.faults a.nav').length,
    rulers: document.querySelectorAll('svg .ftruler').length,
    map: box('svg.mapsvg'),
    faultTable: box('table.faults'),
    faultRowDisplay: tr ? getComputedStyle(tr).display : null,
    notJudgedTop: box('#not-judged'),
    mapTop: box('#map'),
    north: document.querySelectorAll('svg.mapsvg .north').length,
    scalebars: Array.prototype.map.call(document.querySelectorAll('svg.mapsvg .scalebar text'), function (t) { return t.textContent; })
  };
  var pre = document.createElement('pre');
  pre.id = 'layout-result';
  pre.style.display = 'none';
  pre.textContent = JSON.stringify(res);
  window.parent.document.body.appendChild(pre);
});
</script>"#;

/// The measurement written by [`MEASURE_JS`] from Chromium's DOM dump.
fn measurement(dom: &str) -> Result<serde_json::Value, Box<dyn std::error::Error>> {
    let start = dom
        .find(r#"<pre id="layout-result""#)
        .ok_or("no layout result in the DOM (the script did not run)")?;
    let body = &dom[start..];
    let open = body.find('>').ok_or("bad pre")? + 1;
    let close = body.find("</pre>").ok_or("bad pre")?;
    let text = body[open..close]
        .replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&");
    Ok(serde_json::from_str(&text)?)
}

#[test]
fn report_fits_a_phone_and_a_desktop() -> TestResult {
    let keep = std::env::var_os("ORCHARD_LAYOUT_DIR").map(PathBuf::from);
    let tmp = tempfile::tempdir()?;
    let dir = keep.clone().unwrap_or_else(|| tmp.path().to_path_buf());
    std::fs::create_dir_all(&dir)?;
    let (report, images, n_pins) = geo_report();
    write_report(&dir, &report, &images)?;
    let html = std::fs::read_to_string(dir.join("report.html"))?;
    // The page itself has no script; the measuring one goes into a copy.
    assert!(!html.contains("<script"));
    // Headless Chromium's window is at least 500 px wide, so the page is laid out
    // in an iframe of the tested width (a srcdoc frame: same origin as its host,
    // so the measurement lands in the host's DOM that --dump-dom prints).
    let measured = html.replace("</body>", &format!("{MEASURE_JS}</body>"));
    let srcdoc = measured.replace('&', "&amp;").replace('"', "&quot;");
    let n_faults = report
        .rows
        .iter()
        .flat_map(|r| &r.emitters)
        .filter(|e| e.status.is_fault())
        .count();
    for (width, display) in [(1400u32, "table-row"), (412, "block")] {
        let page = dir.join(format!("layout-{width}.html"));
        std::fs::write(
            &page,
            format!(
                r#"<!DOCTYPE html><html><body style="margin:0"><iframe style="border:0;display:block" width="{width}" height="2400" srcdoc="{srcdoc}"></iframe></body></html>"#
            ),
        )?;
        let dom = run_chromium(&page, width, 2400, &["--dump-dom".to_string()])?;
        let m = measurement(&dom)?;
        let vw = m["vw"].as_f64().ok_or("vw")?;
        assert_eq!(vw, f64::from(width), "viewport width");
        assert_eq!(
            m["wide"],
            serde_json::json!([]),
            "{width} px: elements wider than the page"
        );
        assert!(
            m["scrollWidth"].as_f64().ok_or("scrollWidth")? <= vw,
            "{width} px: the page scrolls sideways: {m}"
        );
        // The map with a pin per emitter to visit, the north arrow and both scale bars.
        assert_eq!(m["pins"].as_u64(), Some(n_pins as u64), "{m}");
        assert_eq!(m["north"].as_u64(), Some(1));
        let bars: Vec<&str> = m["scalebars"]
            .as_array()
            .ok_or("scalebars")?
            .iter()
            .filter_map(|v| v.as_str())
            .collect();
        assert_eq!(bars.len(), 2, "{bars:?}");
        assert!(
            bars[0].ends_with(" m") && bars[1].ends_with(" ft"),
            "{bars:?}"
        );
        let map = m["map"].as_array().ok_or("no map svg")?;
        let map_w = map[2].as_f64().ok_or("map width")?;
        assert!(
            map_w > 0.5 * vw.min(900.0) && map_w <= vw,
            "map {map_w} px wide at {vw}"
        );
        // A navigate link per fault in the table, geo: links on pins, rows and tables.
        assert_eq!(m["navButtons"].as_u64(), Some(n_faults as u64));
        assert!(m["geoLinks"].as_u64().ok_or("geo")? >= (n_pins + n_faults) as u64);
        // A foot ruler under each panorama.
        assert_eq!(m["rulers"].as_u64(), Some(4));
        // The fault table: a table on a desktop, one card per fault on a phone.
        assert_eq!(m["faultRowDisplay"].as_str(), Some(display), "{m}");
        let t = m["faultTable"].as_array().ok_or("no fault table")?;
        assert!(t[1].as_f64().ok_or("right")? <= vw);
        // What could not be judged stays above the map.
        let top = |k: &str| m[k].get(4).and_then(serde_json::Value::as_f64);
        let (nj, mp) = (
            top("notJudgedTop").ok_or("not-judged")?,
            top("mapTop").ok_or("map")?,
        );
        assert!(nj < mp, "not-judged at {nj} px, map at {mp} px");
        // Screenshot for a look by eye.
        let shot = dir.join(format!("report-{width}.png"));
        run_chromium(
            &page,
            width,
            2400,
            &[format!("--screenshot={}", shot.display())],
        )?;
        let png = image::open(&shot)?;
        assert!(png.width() >= width);
    }
    // The page order: not judged, then the fault table, then the map.
    let nj = html.find(r#"id="not-judged""#).ok_or("not-judged")?;
    let tbl = html.find(r#"<table class="faults""#).ok_or("fault table")?;
    let map = html.find(r#"id="map""#).ok_or("map")?;
    assert!(nj < tbl && tbl < map);
    Ok(())
}

#[test]
fn report_without_positions_says_so_in_one_line() -> TestResult {
    let tmp = tempfile::tempdir()?;
    let (mut report, images, _) = geo_report();
    for r in &mut report.rows {
        r.start = None;
        r.end = None;
        for e in &mut r.emitters {
            e.lat_deg = None;
            e.lon_deg = None;
        }
    }
    report.flown_at = None;
    write_report(tmp.path(), &report, &images)?;
    let html = std::fs::read_to_string(tmp.path().join("report.html"))?;
    assert!(!html.contains(r#"class="mapsvg""#) && !html.contains("href=\"geo:"));
    assert_eq!(html.matches(r#"class="nomap""#).count(), 1);
    assert!(html.contains("Flight time not recorded"));
    // The fault files are still written, empty.
    let fc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("faults.geojson"))?)?;
    assert_eq!(fc["features"], serde_json::json!([]));
    let kml = orchard_formats::kml_check::check_kml(&std::fs::read_to_string(
        tmp.path().join("faults.kml"),
    )?)?;
    assert!(kml.placemarks.is_empty());
    Ok(())
}
