//! Geo-referenced flights (issue 14): the renderer's `.SRT` and
//! `ORCHARD.toml`, `orchard import`, and `orchard inspect` of a manifest that
//! names the map (start, direction and standoff measured; emitter lat/lon).

use std::path::Path;

use orchard_formats::{Manifest, Report, Truth};
use orchard_route::LatLon;
use orchard_route::geo::{RowLine, distance_ft};
use serde_json::Value;

use crate::util::{render, run, run_ok};

const M_PER_FT: f64 = 0.3048;

fn georef_json(out: &Path, row: &str) -> Value {
    let text = std::fs::read_to_string(out.join(row).join("georef.json")).expect("georef.json");
    serde_json::from_str(&text).expect("georef.json is JSON")
}

/// Checks a geo-referenced report against the truth; returns the emitter
/// position errors, metres.
///
/// An emitter reported at row position `p` is looked for in the panorama at
/// `(p - start_m) / ft_per_px_m` pixels from the first frame; that column
/// truly shows row position `start_t + (p - start_m) standoff_t / standoff_m`
/// (the panorama scale is proportional to the standoff). Its error is the
/// distance between that point and `p`, plus the distance between the
/// reported lat/lon and the renderer's true lat/lon of the emitter (two
/// independent geodesic computations).
fn check_report(out: &Path, truth: &Truth) -> Vec<f64> {
    let report = Report::load(&out.join("report.json")).expect("report.json");
    let geo = truth.geo.as_ref().expect("truth geo");
    assert_eq!(report.flown_at.as_deref(), Some(geo.flown_at.as_str()));
    let mut errs = Vec::new();
    for (row, t) in report.rows.iter().zip(&truth.rows) {
        assert_eq!(row.id, t.id);
        assert!(
            row.start.is_some() && row.end.is_some(),
            "{:?}",
            row.warnings
        );
        let g = georef_json(out, &row.id);
        let fused = &g["fused"];
        let start_m = fused["start_ft"].as_f64().expect("start");
        let standoff_m = fused["standoff_ft"].as_f64().expect("standoff");
        let track = &t.runs.inspection.frames;
        let start_t = track[0].row_ft;
        let want_dir = if track[track.len() - 1].row_ft > start_t {
            "forward"
        } else {
            "reverse"
        };
        assert_eq!(fused["direction"], want_dir, "row {}", row.id);
        assert!(
            (start_m - start_t).abs() < 1.0,
            "row {} start {start_m} vs {start_t}",
            row.id
        );
        assert!(
            (standoff_m - t.standoff_ft).abs() < 1.0,
            "row {} standoff {standoff_m} vs {}",
            row.id,
            t.standoff_ft
        );
        let ids: Vec<&str> = row.emitters.iter().map(|e| e.id.as_str()).collect();
        let want: Vec<&str> = t.emitters.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, want);
        for (e, te) in row.emitters.iter().zip(&t.emitters) {
            let (Some(lat), Some(lon)) = (e.lat_deg, e.lon_deg) else {
                panic!(
                    "row {} emitter {} has no lat/lon: {:?}",
                    row.id, e.id, row.warnings
                );
            };
            let truth_at = LatLon {
                lat: te.lat_deg.expect("truth lat"),
                lon: te.lon_deg.expect("truth lon"),
            };
            let map_ft = distance_ft(LatLon { lat, lon }, truth_at);
            let seen_ft = start_t + (e.position_ft - start_m) * t.standoff_ft / standoff_m;
            errs.push((map_ft + (seen_ft - te.position_ft).abs()) * M_PER_FT);
        }
    }
    errs
}

fn p95(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * 0.95).round() as usize]
}

/// A rendered two-row flight (A forward, B reverse) with 1 m SRT noise goes
/// through `orchard import` (reproducing the rendered manifest's rows) and
/// `orchard inspect` (every emitter on the map within 0.5 m, p95); the
/// rendered manifest with the map named and start, direction and standoff
/// left out is measured the same way.
#[test]
fn import_then_inspect_puts_every_emitter_on_the_map() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let flight = tmp.path().join("flight");
    render(
        "hadar-hot",
        11,
        30.0,
        &flight,
        &["--rows", "2", "--no-clear"],
    );
    for f in ["ORCHARD.toml", "A-inspection.SRT", "B-baseline.SRT"] {
        assert!(flight.join(f).is_file(), "{f} written");
    }
    let truth = Truth::load(&flight.join("truth.json")).expect("truth");
    // The SRT parses with orchard_camera and has one record a frame.
    let srt = orchard_camera::srt::read_srt(
        &flight.join("A-inspection.SRT"),
        &orchard_camera::srt::SrtOptions::default(),
    )
    .expect("SRT parses");
    assert_eq!(
        srt.records.len(),
        truth.rows[0].runs.inspection.frames.len()
    );
    assert!(srt.warnings.is_empty(), "{:?}", srt.warnings);

    // 1. import reproduces the rendered rows.
    let imported = flight.join("imported.toml");
    run_ok(&[
        "import",
        "--orchard",
        flight.join("ORCHARD.toml").to_str().expect("utf-8"),
        "--inspection",
        flight.to_str().expect("utf-8"),
        "--out",
        imported.to_str().expect("utf-8"),
    ]);
    let rendered = Manifest::load(&flight.join("flight.toml")).expect("rendered manifest");
    let m = Manifest::load(&imported).expect("imported manifest parses");
    assert_eq!(m.orchard.as_deref(), Some(Path::new("ORCHARD.toml")));
    assert_eq!(m.rows.len(), rendered.rows.len());
    for (a, b) in m.rows.iter().zip(&rendered.rows) {
        assert_eq!(
            (&a.id, &a.inspection, &a.baseline),
            (&b.id, &b.inspection, &b.baseline)
        );
        assert_eq!(
            (a.emitter, a.direction),
            (b.emitter, b.direction),
            "row {}",
            a.id
        );
        assert!(
            (a.start_ft - b.start_ft).abs() < 1.0,
            "row {}: {} vs {}",
            a.id,
            a.start_ft,
            b.start_ft
        );
        assert!((a.standoff_ft - b.standoff_ft).abs() < 1.0, "row {}", a.id);
        let (ea, eb) = (a.emitter_positions(), b.emitter_positions());
        assert_eq!(ea, eb, "row {} emitters", a.id);
    }

    // 2. inspect of the imported manifest: every emitter on the map.
    let out = tmp.path().join("out");
    run_ok(&[
        "inspect",
        imported.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let mut errs = check_report(&out, &truth);

    // 3. The rendered manifest naming the map, values left out (row B) or
    // one off by 5 ft (row A's start: a warning, the measured value used).
    let text = std::fs::read_to_string(flight.join("flight.toml")).expect("flight.toml");
    let (head, tail) = text.split_at(text.find("id = \"B\"").expect("row B"));
    let head = head.replacen("start_ft = 0.0", "start_ft = 5.0", 1);
    let tail: String = tail
        .lines()
        .filter(|l| {
            !(l.starts_with("start_ft")
                || l.starts_with("direction")
                || l.starts_with("standoff_ft"))
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let measured = flight.join("measured.toml");
    std::fs::write(
        &measured,
        format!("orchard = \"ORCHARD.toml\"\n{head}{tail}"),
    )
    .expect("write");
    let out2 = tmp.path().join("out2");
    run_ok(&[
        "inspect",
        measured.to_str().expect("utf-8"),
        "--out",
        out2.to_str().expect("utf-8"),
    ]);
    errs.extend(check_report(&out2, &truth));
    let worst = p95(&mut errs);
    eprintln!(
        "emitter position error p95 {worst:.3} m over {} emitters",
        errs.len()
    );
    assert!(worst < 0.5, "p95 {worst} m");
    let r = Report::load(&out2.join("report.json")).expect("report");
    assert!(
        r.rows[0]
            .warnings
            .iter()
            .any(|w| w.contains("start_ft is given as 5.0 ft")),
        "{:?}",
        r.rows[0].warnings
    );
    assert!(
        !r.rows[1].warnings.iter().any(|w| w.contains("is given as")),
        "{:?}",
        r.rows[1].warnings
    );
}

/// A bracket-dialect SRT of `n` cues along `row`, `left_ft` left of it, from
/// `from_ft` at `speed` ft/s, looking at the row; `fix = false` writes `N/A`.
fn srt_along(row: &RowLine, from_ft: f64, speed: f64, left_ft: f64, n: usize, fix: bool) -> String {
    let mut s = String::new();
    for i in 0..n {
        let t = i as f64 / 30.0;
        let p = row.point_at(from_ft + speed * t, -left_ft);
        let yaw = row.azimuth_deg() + 90.0;
        let (lat, lon) = if fix {
            (format!("{:.7}", p.lat), format!("{:.7}", p.lon))
        } else {
            ("N/A".into(), "N/A".into())
        };
        let ms = |k: usize| (k as f64 * 1000.0 / 30.0).round() as u64;
        let stamp = |m: u64| format!("00:00:{:02},{:03}", m / 1000, m % 1000);
        s.push_str(&format!(
            "{}\n{} --> {}\n<font size=\"28\">FrameCnt: {}\n2026-05-03 10:14:07.123\n\
             [latitude: {lat}] [longitude: {lon}] [rel_alt: 1.8 abs_alt: 200.0] \
             [gb_yaw: {yaw:.1} gb_pitch: 0.0 gb_roll: 0.0] </font>\n\n",
            i + 1,
            stamp(ms(i)),
            stamp(ms(i + 1)),
            i + 1
        ));
    }
    s
}

/// Bad input to `orchard import`: a row id with quotes and unicode, crossing
/// map rows, telemetry off every row, telemetry without a fix, a video
/// without telemetry. Each is named with its file; the rest is imported.
#[test]
fn import_names_what_it_cannot_place() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let d = tmp.path();
    let a = LatLon {
        lat: 42.8735,
        lon: -85.2590,
    };
    let z = orchard_route::geo::destination(a, 90.0, 200.0);
    let row = RowLine::new(a, z).expect("row");
    let c1 = orchard_route::geo::destination(a, 0.0, 300.0);
    let c2 = orchard_route::geo::destination(z, 0.0, 400.0);
    let x1 = orchard_route::geo::destination(c1, 180.0, 0.0);
    let geo = serde_json::json!({
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": {"id": "Ré\"1"},
             "geometry": {"type": "LineString", "coordinates": [[a.lon, a.lat], [z.lon, z.lat]]}},
            {"type": "Feature", "properties": {"id": "X"},
             "geometry": {"type": "LineString", "coordinates": [[x1.lon, x1.lat], [c2.lon - 0.003, c2.lat]]}},
            {"type": "Feature", "properties": {"id": "Y"},
             "geometry": {"type": "LineString", "coordinates": [[c1.lon - 0.003, c1.lat], [c2.lon, c2.lat]]}}
        ]
    });
    std::fs::write(d.join("rows.geojson"), geo.to_string()).expect("write");
    std::fs::write(
        d.join("ORCHARD.toml"),
        "[home]\nlat = 42.873\nlon = -85.258\n[[block]]\nid = \"b\"\nrows_geojson = \"rows.geojson\"\n",
    )
    .expect("write");
    let rec = d.join("rec");
    std::fs::create_dir(&rec).expect("mkdir");
    let put = |name: &str, srt: Option<String>| {
        std::fs::write(rec.join(format!("{name}.mp4")), b"").expect("video");
        if let Some(s) = srt {
            std::fs::write(rec.join(format!("{name}.SRT")), s).expect("srt");
        }
    };
    put(
        "good-inspection",
        Some(srt_along(&row, 10.0, 1.5, 20.0, 600, true)),
    );
    put(
        "good-baseline",
        Some(srt_along(&row, 10.5, 1.5, 20.0, 600, true)),
    );
    let far = RowLine::new(
        orchard_route::geo::destination(a, 180.0, 3000.0),
        orchard_route::geo::destination(z, 180.0, 3000.0),
    )
    .expect("far");
    put(
        "far-inspection",
        Some(srt_along(&far, 10.0, 1.5, 20.0, 300, true)),
    );
    put(
        "nofix-inspection",
        Some(srt_along(&row, 10.0, 1.5, 20.0, 300, false)),
    );
    put("bare-inspection", None);
    let out = d.join("flight.toml");
    let o = run(&[
        "import",
        "--orchard",
        d.join("ORCHARD.toml").to_str().expect("utf-8"),
        "--inspection",
        rec.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("far-inspection.SRT") && err.contains("off every mapped row"),
        "{err}"
    );
    assert!(
        err.contains("nofix-inspection.SRT") && err.contains("position fix"),
        "{err}"
    );
    assert!(
        err.contains("bare-inspection.mp4") && err.contains("no telemetry"),
        "{err}"
    );
    assert!(err.contains("\"X\" and \"Y\" cross"), "{err}");
    let m = Manifest::load(&out).expect("the manifest with a quoted unicode id parses");
    assert_eq!(m.rows.len(), 1);
    assert_eq!(m.rows[0].id, "Ré\"1");
    assert!(
        (m.rows[0].start_ft - 10.0).abs() < 0.1,
        "{}",
        m.rows[0].start_ft
    );
    assert!((m.rows[0].standoff_ft - 20.0).abs() < 0.1);
    // Nothing placed at all: exit 1, naming why.
    let o = run(&[
        "import",
        "--orchard",
        d.join("ORCHARD.toml").to_str().expect("utf-8"),
        "--inspection",
        d.to_str().expect("utf-8"),
        "--out",
        d.join("none.toml").to_str().expect("utf-8"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no inspection recording"));
    assert!(!d.join("none.toml").exists());
}

/// Bad telemetry given to `orchard inspect` (issue 14, bad input): row A's
/// SRT ends half-way through its video (a warning naming it; its emitters
/// still placed by the image track past the end), row B's SRT lies 1 km off
/// its mapped row (a warning naming it; row B judged but without lat/lon,
/// nothing invented); both rows reported, exit 0.
#[test]
fn inspect_with_short_or_off_map_telemetry_reports_every_row() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let flight = tmp.path().join("flight");
    render(
        "hadar-hot",
        23,
        20.0,
        &flight,
        &["--rows", "2", "--no-clear"],
    );
    // Row A: the first half of the cues only.
    let a = flight.join("A-inspection.SRT");
    let text = std::fs::read_to_string(&a).expect("A srt");
    let cues: Vec<&str> = text.split("\n\n").collect();
    std::fs::write(&a, cues[..cues.len() / 2].join("\n\n") + "\n").expect("cut A");
    // Row B: every latitude 0.01 deg (about 1.1 km) north.
    let b = flight.join("B-inspection.SRT");
    let shifted: String = std::fs::read_to_string(&b)
        .expect("B srt")
        .lines()
        .map(|l| match l.find("[latitude: ") {
            Some(i) => {
                let rest = &l[i + 11..];
                let end = rest.find(']').expect("]");
                let lat: f64 = rest[..end].trim().parse().expect("lat");
                format!("{}[latitude: {:.6}{}\n", &l[..i], lat + 0.01, &rest[end..])
            }
            None => format!("{l}\n"),
        })
        .collect();
    std::fs::write(&b, shifted).expect("shift B");
    let text = std::fs::read_to_string(flight.join("flight.toml")).expect("flight.toml");
    let manifest = flight.join("geo.toml");
    std::fs::write(&manifest, format!("orchard = \"ORCHARD.toml\"\n{text}")).expect("write");
    let out = tmp.path().join("out");
    let o = run(&[
        "inspect",
        manifest.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let r = Report::load(&out.join("report.json")).expect("report");
    assert_eq!(r.rows.len(), 2);
    let (ra, rb) = (&r.rows[0], &r.rows[1]);
    assert!(
        ra.warnings
            .iter()
            .any(|w| w.contains("A-inspection.SRT") && w.contains("image track alone")),
        "{:?}",
        ra.warnings
    );
    assert!(
        ra.emitters.iter().all(|e| e.lat_deg.is_some()),
        "{:?}",
        ra.warnings
    );
    assert!(
        rb.warnings.iter().any(|w| w.contains("not geo-referenced")
            && w.contains("B-inspection.SRT")
            && w.contains("does not run along mapped row \"B\"")),
        "{:?}",
        rb.warnings
    );
    assert!(
        rb.emitters
            .iter()
            .all(|e| e.lat_deg.is_none() && e.lon_deg.is_none())
    );
    assert!(rb.start.is_none() && rb.end.is_none());
    assert_eq!(
        rb.verdict,
        orchard_formats::Verdict::Judged,
        "{:?}",
        rb.verdict_reason
    );
}
