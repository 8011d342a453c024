//! End-to-end tests of `orchard inspect`, `orchard batch`, `orchard eval` and
//! `orchard demo`: render a flight with ground truth, inspect it, score it.
//!
//! Rendering and stitching are slow in debug builds, so the per-scenario runs
//! use short rows; the full-length flights are `#[ignore]`d (run them with
//! `--release -- --ignored`).

use std::path::Path;

use serde_json::Value;

use crate::util::{self, run, run_ok};

/// Renders `scenario` with `seed` at `length_ft` into `dir`.
fn render(scenario: &str, seed: u64, length_ft: f64, dir: &Path) {
    util::render(scenario, seed, length_ft, dir, &[]);
}

/// Render -> inspect -> eval, returning the `--json` evaluation.
fn render_inspect_eval(scenario: &str, seed: u64, length_ft: f64) -> Value {
    render_inspect_eval_with(scenario, seed, length_ft, &[]).0
}

/// As [`render_inspect_eval`] with extra render options; also returns the report.
fn render_inspect_eval_with(
    scenario: &str,
    seed: u64,
    length_ft: f64,
    extra: &[&str],
) -> (Value, Value) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let flight = tmp.path().join("flight");
    let out = tmp.path().join("out");
    util::render(scenario, seed, length_ft, &flight, extra);
    let manifest = flight.join("flight.toml");
    let before = std::fs::read(&manifest).expect("manifest");
    let report = inspect_ok(&flight, &out);
    assert_eq!(
        std::fs::read(&manifest).expect("manifest"),
        before,
        "inputs are never modified"
    );
    for f in [
        "report.json",
        "report.csv",
        "report.html",
        "A/inspection.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let text = run_ok(&[
        "eval",
        "--truth",
        flight.join("truth.json").to_str().expect("utf-8"),
        "--report",
        out.join("report.json").to_str().expect("utf-8"),
        "--json",
    ]);
    (
        serde_json::from_str(&text).expect("eval prints JSON"),
        report,
    )
}

/// `orchard inspect FLIGHT/flight.toml --out OUT`, returning `report.json`.
fn inspect_ok(flight: &Path, out: &Path) -> Value {
    run_ok(&[
        "inspect",
        flight.join("flight.toml").to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let report = std::fs::read_to_string(out.join("report.json")).expect("report.json");
    serde_json::from_str(&report).expect("report.json is JSON")
}

fn check_targets(scenario: &str, e: &Value) {
    let ctx = format!("{scenario}: {e:#}");
    assert_eq!(e["id_shifts"], 0, "{ctx}");
    assert_eq!(e["polarity_correct"], true, "{ctx}");
    assert!(
        e["failed_rows"].as_array().is_some_and(|a| a.is_empty()),
        "{ctx}"
    );
    assert_eq!(e["clean_row_false_alarms"], 0, "{ctx}");
    let f1 = e["any_fault"]["f1"].as_f64().unwrap_or(0.0);
    assert!(f1 >= 0.95, "{ctx}");
    if let Some(z) = e["zone_accuracy"].as_f64() {
        assert!(z >= 0.9, "{ctx}");
    }
}

// Every scenario at a short length: render -> inspect -> eval.
macro_rules! scenario_test {
    ($name:ident, $scenario:expr, $seed:expr, $len:expr) => {
        #[test]
        fn $name() {
            let e = render_inspect_eval($scenario, $seed, $len);
            check_targets($scenario, &e);
        }
    };
}

scenario_test!(hadar_hot_short, "hadar-hot", 101, 60.0);
scenario_test!(hadar_cold_short, "hadar-cold", 102, 60.0);
scenario_test!(spinner_hot_short, "spinner-hot", 103, 36.0);
scenario_test!(spinner_cold_short, "spinner-cold", 104, 51.0);
scenario_test!(clean_short, "clean", 105, 36.0);
scenario_test!(mixed_long_short, "mixed-long", 106, 90.0);

// A row without a clear run: the unsprayed canopy comes from the baseline
// itself; the targets still hold and the report says how it was done.
#[test]
fn a_flight_without_clear_run_is_inspected_from_the_baseline() {
    let (e, report) = render_inspect_eval_with("hadar-cold", 108, 48.0, &["--no-clear"]);
    check_targets("hadar-cold --no-clear", &e);
    let warnings = report["rows"][0]["warnings"]
        .as_array()
        .expect("row warnings");
    assert!(
        warnings
            .iter()
            .any(|w| w.as_str().is_some_and(|w| w.starts_with("no clear run"))),
        "{warnings:?}"
    );
}

// The visible-light video of the inspection pass is stitched, registered onto
// the thermal inspection by its edges and shown with the row.
#[test]
fn an_rgb_video_is_registered_and_reported() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (flight, out) = (tmp.path().join("flight"), tmp.path().join("out"));
    util::render("spinner-hot", 109, 24.0, &flight, &["--rgb"]);
    let report = inspect_ok(&flight, &out);
    let row = &report["rows"][0];
    assert_eq!(row["panorama"]["rgb"], "A/rgb.png", "{row:#}");
    let warnings = row["warnings"].as_array().expect("warnings");
    assert!(
        !warnings
            .iter()
            .any(|w| w.as_str().is_some_and(|w| w.starts_with("rgb"))),
        "{warnings:?}"
    );
    // Registered into the inspection frame: the same size as the inspection panorama.
    let size = |name: &str| {
        // PNG IHDR: width and height, big-endian, at bytes 16..24.
        let b = std::fs::read(out.join("A").join(name)).expect("png");
        let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        (be(16), be(20))
    };
    assert_eq!(size("rgb.png"), size("inspection.png"));
    let html = std::fs::read_to_string(out.join("report.html")).expect("html");
    assert!(html.contains("Visible light"));
}

#[test]
#[ignore = "a 300 ft row: minutes in a debug build; run with --release"]
fn mixed_long_full_length() {
    let e = render_inspect_eval("mixed-long", 107, 300.0);
    check_targets("mixed-long", &e);
}

#[test]
fn missing_manifest_is_one_clear_line() {
    let out = run(&["inspect", "/nonexistent/flight.toml", "--out", "/tmp/x"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/flight.toml"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn bad_manifest_field_is_named() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let m = tmp.path().join("flight.toml");
    std::fs::write(
        &m,
        "[camera]\nhfov_deg = 45.0\npalette = \"white-hot\"\n[[row]]\nid = \"A\"\nemitter = \"hadar-7110\"\n\
         baseline = \"b.mp4\"\ninspection = \"i.mp4\"\nstandof_ft = 20.0\n[row.layout]\nfirst_ft = 3.0\n\
         spacing_ft = 6.0\ncount = 3\nprefix = \"A\"\n",
    )
    .expect("write");
    let out = run(&[
        "inspect",
        m.to_str().expect("utf-8"),
        "--out",
        tmp.path().join("o").to_str().expect("utf-8"),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("standof_ft"), "{err}");
}

#[test]
fn a_row_with_a_missing_video_is_reported_and_batch_exits_3() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let good = tmp.path().join("good");
    render("clean", 7, 24.0, &good);
    // A second flight whose manifest names a video that does not exist, and a
    // second row with a missing video in the good one's copy.
    let bad = tmp.path().join("bad");
    std::fs::create_dir_all(&bad).expect("mkdir");
    let text = std::fs::read_to_string(good.join("flight.toml")).expect("manifest");
    let with_missing_row = format!(
        "{text}\n[[row]]\nid = \"B\"\nemitter = \"spinner\"\nbaseline = \"nope-b.mp4\"\n\
         inspection = \"nope-i.mp4\"\nstandoff_ft = 20.0\n[row.layout]\nfirst_ft = 1.5\n\
         spacing_ft = 3.0\ncount = 4\nprefix = \"B\"\n"
    );
    let two_rows = good.join("two-rows.toml");
    std::fs::write(&two_rows, with_missing_row).expect("write");
    std::fs::write(bad.join("flight.toml"), "[camera]\nhfov_deg = 45.0\n").expect("write");

    let out_dir = tmp.path().join("out");
    let out = run(&[
        "batch",
        good.to_str().expect("utf-8"),
        bad.join("flight.toml").to_str().expect("utf-8"),
        "--out",
        out_dir.to_str().expect("utf-8"),
    ]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("summary.json")).expect("summary.json"),
    )
    .expect("json");
    let flights = summary["flights"].as_array().expect("flights");
    assert_eq!(flights.len(), 3, "{summary:#}");
    // good/flight.toml fully ok; two-rows.toml has row B failed; bad fails.
    let by_manifest = |suffix: &str| {
        flights
            .iter()
            .find(|f| f["manifest"].as_str().is_some_and(|m| m.ends_with(suffix)))
            .unwrap_or_else(|| panic!("{suffix} in {summary:#}"))
    };
    assert_eq!(by_manifest("good/flight.toml")["ok"], true);
    assert_eq!(by_manifest("two-rows.toml")["failed_rows"][0], "B");
    assert_eq!(by_manifest("bad/flight.toml")["ok"], false);
    // The failed row is still in its report, with the reason.
    let report: Value = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("two-rows/report.json")).expect("report"),
    )
    .expect("json");
    assert_eq!(report["rows"][1]["id"], "B");
    assert!(
        report["rows"][1]["emitters"]
            .as_array()
            .is_some_and(|a| a.is_empty())
    );
    assert!(
        report["rows"][1]["warnings"][0]
            .as_str()
            .is_some_and(|w| w.contains("nope")),
        "{report:#}"
    );
    assert_eq!(
        report["rows"][0]["emitters"].as_array().map(|a| a.len()),
        Some(4)
    );
}

#[test]
fn eval_prints_the_figures() {
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/inspect");
    let text = run_ok(&[
        "eval",
        "--truth",
        golden.join("truth.json").to_str().expect("utf-8"),
        "--report",
        golden.join("report.json").to_str().expect("utf-8"),
    ]);
    for needle in [
        "any-fault F1",
        "plug recall",
        "partial_plug recall",
        "gusher recall",
        "zone accuracy",
        "clean-row alarms",
        "id shifts",
    ] {
        assert!(text.contains(needle), "{needle} missing in\n{text}");
    }
    let e: Value = serde_json::from_str(&run_ok(&[
        "eval",
        "--truth",
        golden.join("truth.json").to_str().expect("utf-8"),
        "--report",
        golden.join("report.json").to_str().expect("utf-8"),
        "--json",
    ]))
    .expect("json");
    // The golden report misses the partial plug and calls the gusher a plug:
    // 4 of 5 faults found (tp 4, fn 1, fp 0), F1 = 8/9.
    assert_eq!(e["any_fault"]["true_positives"], 4);
    assert_eq!(e["any_fault"]["false_negatives"], 1);
    let f1 = e["any_fault"]["f1"].as_f64().expect("f1");
    assert!((f1 - 8.0 / 9.0).abs() < 1e-9, "{f1}");
    assert_eq!(e["per_status"][2]["recall"], 0.5);
}

/// `orchard demo`, the README's quick start: the rendered flight goes through
/// `orchard import` (start, direction and standoff measured from its SRT and
/// map) and `orchard inspect`; the study's five faults are found with the
/// true kinds, every emitter has lat/lon near the truth, and the faults are in
/// `faults.geojson` and on the report's map.
#[test]
fn demo_imports_its_flight_and_puts_its_five_faults_on_the_map() {
    use orchard_formats::{Report, Status, Truth};
    let tmp = tempfile::tempdir().expect("tempdir");
    let stdout = run_ok(&["demo", "--out", tmp.path().to_str().expect("utf-8")]);
    let flight = tmp.path().join("flight");
    let imported =
        orchard_formats::Manifest::load(&flight.join("imported.toml")).expect("imported.toml");
    assert!(imported.orchard.is_some(), "the map is named");
    let truth = Truth::load(&flight.join("truth.json")).expect("truth");
    let report = Report::load(&tmp.path().join("report/report.json")).expect("report");
    let (t, r) = (&truth.rows[0], &report.rows[0]);
    let faults = |s: &mut dyn Iterator<Item = (&str, Status)>| -> Vec<(String, Status)> {
        s.filter(|(_, st)| st.is_fault())
            .map(|(id, st)| (id.to_string(), st))
            .collect()
    };
    let want = faults(&mut t.emitters.iter().map(|e| (e.id.as_str(), e.status)));
    let got = faults(&mut r.emitters.iter().map(|e| (e.id.as_str(), e.status)));
    assert_eq!(want.len(), 5, "the demo flight has the study's five faults");
    assert_eq!(got, want, "{stdout}");
    for (e, te) in r.emitters.iter().zip(&t.emitters) {
        let (Some(lat), Some(lon)) = (e.lat_deg, e.lon_deg) else {
            panic!("{} has no position: {:?}", e.id, r.warnings);
        };
        let (tlat, tlon) = (
            te.lat_deg.expect("truth lat"),
            te.lon_deg.expect("truth lon"),
        );
        // Metres on the local tangent plane (a few hundred feet: flat is exact enough).
        let dn_m = (lat - tlat).to_radians() * 6_371_000.0;
        let de_m = (lon - tlon).to_radians() * 6_371_000.0 * tlat.to_radians().cos();
        assert!(
            dn_m.hypot(de_m) < 1.5,
            "{}: {dn_m:.2} m N, {de_m:.2} m E",
            e.id
        );
    }
    let fc: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("report/faults.geojson")).expect("geojson"),
    )
    .expect("json");
    assert_eq!(fc["features"].as_array().map(Vec::len), Some(5));
    let html = std::fs::read_to_string(tmp.path().join("report/report.html")).expect("html");
    assert!(
        html.contains(r#"class="mapsvg""#),
        "the report has the block map"
    );
    assert!(stdout.contains("5 fault(s) on the map"), "{stdout}");
}

/// Grey levels through `palette`'s colour ramp, interleaved RGB.
fn in_palette(grey: &[u8], palette: orchard_camera::palette::Palette) -> Vec<u8> {
    grey.iter()
        .flat_map(|&g| palette.color(f64::from(g) / 255.0))
        .collect()
}

/// Every frame of the grey video `src` through `palette`'s colour ramp as an
/// RGB PNG still `dst/f%04d.png` (what a camera set to that palette saves).
fn recolour_to_stills(src: &Path, dst: &Path, palette: orchard_camera::palette::Palette) {
    std::fs::create_dir_all(dst).expect("folder");
    let mut reader = orchard_pipeline::video::FrameReader::open(src).expect("the video opens");
    while let Some(f) = reader.next_frame().expect("decodes") {
        let rgb = in_palette(&f.data, palette);
        image::RgbImage::from_raw(f.width as u32, f.height as u32, rgb)
            .expect("frame size")
            .save(dst.join(format!("f{:04}.png", f.index)))
            .expect("png written");
    }
}

/// Rewrites the grey video `src` through `palette`'s colour ramp into the
/// H.264 (yuv420p) video `dst`, as a camera set to that palette records.
fn recolour_video(src: &Path, dst: &Path, palette: orchard_camera::palette::Palette) {
    use orchard_pipeline::video::{FrameKind, FrameReader, Mp4Writer, WriterConfig};
    let mut reader = FrameReader::open(src).expect("the rendered video opens");
    let (w, h) = (reader.width() as u32, reader.height() as u32);
    let cfg = WriterConfig {
        kind: FrameKind::Rgb,
        ..WriterConfig::default()
    };
    let mut writer = Mp4Writer::create_with(dst, w, h, &cfg).expect("writer");
    while let Some(f) = reader.next_frame().expect("decodes") {
        let rgb = in_palette(&f.data, palette);
        writer.push(&rgb).expect("frame written");
    }
    writer.finish().expect("video finished");
}

/// A flight saved as ironred stills (issue 13.2): every frame of a rendered
/// flight's three runs through the ironred ramp. With `palette = "ironred"`
/// in the manifest it gives the grey video flight's fault calls and spray
/// direction, and so does the same flight as ironred H.264 video; with `palette = "white-hot"` the row fails with a palette
/// mismatch naming the still and the palette found (exit 3).
#[cfg(feature = "camera")]
#[test]
fn an_ironred_flight_inspects_like_the_grey_one_and_a_wrong_palette_is_an_error() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let flight = tmp.path().join("flight");
    util::render("hadar-hot", 31, 24.0, &flight, &[]);
    let grey = inspect_ok(&flight, &tmp.path().join("grey"));
    let mut text = std::fs::read_to_string(flight.join("flight.toml")).expect("flight.toml");
    for run in ["clear", "baseline", "inspection"] {
        recolour_to_stills(
            &flight.join(format!("A-{run}.mp4")),
            &flight.join(format!("{run}-ironred")),
            orchard_camera::palette::Palette::IronRed,
        );
        text = text.replace(&format!("\"A-{run}.mp4\""), &format!("\"{run}-ironred\""));
    }
    assert!(text.contains("palette = \"white-hot\""), "{text}");
    let wrong = flight.join("wrong.toml");
    std::fs::write(&wrong, &text).expect("write");
    let faults = |r: &Value| -> Vec<(String, String)> {
        r["rows"][0]["emitters"]
            .as_array()
            .expect("emitters")
            .iter()
            .filter(|e| !matches!(e["status"].as_str(), Some("ok" | "inconclusive")))
            .map(|e| (e["id"].to_string(), e["status"].to_string()))
            .collect()
    };
    assert!(!faults(&grey).is_empty(), "the grey flight has faults");
    // `manifest` with the ironred palette: the grey flight's calls and direction.
    let same_as_grey = |manifest: &str, name: &str| {
        let path = flight.join(format!("{name}.toml"));
        let text = manifest.replace("palette = \"white-hot\"", "palette = \"ironred\"");
        std::fs::write(&path, text).expect("write");
        let out = tmp.path().join(name);
        run_ok(&[
            "inspect",
            path.to_str().expect("utf-8"),
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        let r: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("json"))
                .expect("report.json");
        let why = &r["rows"][0]["warnings"];
        assert_eq!(faults(&r), faults(&grey), "{name}: {why:#}");
        assert_eq!(r["spray_polarity"], grey["spray_polarity"], "{name}");
    };
    same_as_grey(&text, "stills");
    // The same flight recorded as ironred H.264 video.
    let mut vtext = std::fs::read_to_string(flight.join("flight.toml")).expect("flight.toml");
    for run in ["clear", "baseline", "inspection"] {
        let (from, to) = (format!("A-{run}.mp4"), format!("A-{run}-ironred.mp4"));
        recolour_video(
            &flight.join(&from),
            &flight.join(&to),
            orchard_camera::palette::Palette::IronRed,
        );
        vtext = vtext.replace(&format!("\"{from}\""), &format!("\"{to}\""));
    }
    same_as_grey(&vtext, "video");
    let w = tmp.path().join("w");
    let o = run(&[
        "inspect",
        wrong.to_str().expect("utf-8"),
        "--out",
        w.to_str().expect("utf-8"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(w.join("report.json")).expect("json"))
            .expect("report.json");
    // A failed row: no emitters, the reason as its warning.
    assert_eq!(r["rows"][0]["emitters"], serde_json::json!([]));
    let why = r["rows"][0]["warnings"].to_string();
    assert!(
        why.contains("palette mismatch")
            && why.contains("the ironred palette")
            && why.contains("f0000.png"),
        "{why} / {err}"
    );
}
