//! End-to-end tests: `orchard route plan` and `orchard inline simulate|detect|eval`.
//! Golden files live in `tests/golden/route/`; `REGENERATE=1` rewrites them.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::util::{run, run_ok};

fn sample_orchard() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("gimbal/data/ORCHARD.toml")
}

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/route")
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()))
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&read(p)).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Compares `got` with the golden file `name` (rewritten when REGENERATE=1).
fn golden(name: &str, got: &str) {
    let path = golden_dir().join(name);
    if std::env::var_os("REGENERATE").is_some() {
        std::fs::create_dir_all(golden_dir()).expect("golden dir");
        std::fs::write(&path, got).expect("writing golden");
        return;
    }
    let want = read(&path);
    assert!(
        want == got,
        "{name} differs from its golden file (REGENERATE=1 rewrites it)"
    );
}

/// Default flight model of the sample ORCHARD.toml (FORMATS.md section 6 values).
const ALT_FT: f64 = 30.0;
const CLIMB_FT_S: f64 = 6.5;
const DESCENT_FT_S: f64 = 5.0;
const TURN_S: f64 = 5.0;
const M_PER_FT: f64 = 0.3048;

/// Flight time recomputed from a written `.waypoints` file alone: great-circle
/// distances (haversine) between successive positions at the speeds the
/// DO_CHANGE_SPEED items set, plus climb, descent and one turn per filmed leg.
fn time_from_waypoints(text: &str) -> f64 {
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("QGC WPL 110"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            let f: Vec<f64> = l.split('\t').map(|x| x.parse().expect("number")).collect();
            assert_eq!(f.len(), 12, "{l}");
            f
        })
        .collect();
    assert_eq!(rows[0][0], 0.0, "row 0 is home");
    let home = (rows[0][8], rows[0][9]);
    let hav = |a: (f64, f64), b: (f64, f64)| {
        let r = 6_371_008.8 / M_PER_FT;
        let (p1, p2) = (a.0.to_radians(), b.0.to_radians());
        let dp = p2 - p1;
        let dl = (b.1 - a.1).to_radians();
        let h = (dp / 2.0).sin().powi(2) + p1.cos() * p2.cos() * (dl / 2.0).sin().powi(2);
        2.0 * r * h.sqrt().asin()
    };
    let mut t = ALT_FT / CLIMB_FT_S + ALT_FT / DESCENT_FT_S;
    let mut at = home;
    let mut speed = f64::NAN;
    for r in &rows[1..] {
        match r[3] as u32 {
            178 => speed = r[5] / M_PER_FT,
            16 => {
                assert_eq!(r[2], 3.0, "waypoints use relative altitude");
                assert!((r[10] - ALT_FT * M_PER_FT).abs() < 1e-3);
                t += hav(at, (r[8], r[9])) / speed;
                at = (r[8], r[9]);
            }
            2500 => t += TURN_S,
            20 => t += hav(at, home) / speed,
            _ => {}
        }
    }
    t
}

#[test]
fn coverage_plan_files_and_constraints() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("plan");
    run_ok(&[
        "route",
        "plan",
        sample_orchard().to_str().unwrap_or(""),
        "--out",
        out.to_str().unwrap_or(""),
    ]);
    let s = json(&out.join("summary.json"));
    let sorties = s["sorties"].as_array().expect("sorties");
    assert!(!sorties.is_empty());
    let battery = s["battery_s"].as_f64().expect("battery_s");
    let reserve = s["reserve_s"].as_f64().expect("reserve_s");
    assert_eq!(s["wind_mps"], 0.0);
    let mut rows: Vec<String> = Vec::new();
    for (i, so) in sorties.iter().enumerate() {
        let n = i + 1;
        assert_eq!(so["index"], n);
        for ext in ["plan", "waypoints", "litchi.csv", "kml"] {
            assert!(
                out.join(format!("sortie-{n}.{ext}")).is_file(),
                "sortie-{n}.{ext}"
            );
        }
        let t = so["flight_time_s"].as_f64().expect("time");
        assert!(
            t + reserve <= battery,
            "sortie {n}: {t} s + reserve over {battery} s"
        );
        assert!(so["battery_margin_s"].as_f64().expect("margin") >= 0.0);
        let from_file = time_from_waypoints(&read(&out.join(format!("sortie-{n}.waypoints"))));
        assert!(
            (from_file - t).abs() < 0.5,
            "sortie {n}: file says {from_file} s, summary {t} s"
        );
        rows.extend(
            so["rows"]
                .as_array()
                .expect("rows")
                .iter()
                .map(|r| r.as_str().unwrap_or("").to_string()),
        );
        let litchi = read(&out.join(format!("sortie-{n}.litchi.csv")));
        assert!(litchi.lines().count() - 1 <= 99);
    }
    rows.sort();
    assert_eq!(rows, ["A", "B", "C", "D", "E", "F", "G", "H"]);
    assert!(out.join("map.svg").is_file() && out.join("map.png").is_file());
    for name in [
        "summary.json",
        "sortie-1.plan",
        "sortie-1.waypoints",
        "sortie-1.litchi.csv",
        "sortie-1.kml",
        "sortie-1.manifest.toml",
        "route.geojson",
    ] {
        golden(&format!("coverage-{name}"), &read(&out.join(name)));
    }
}

#[test]
fn litchi_header_is_the_real_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("p");
    run_ok(&[
        "route",
        "plan",
        sample_orchard().to_str().unwrap_or(""),
        "--out",
        out.to_str().unwrap_or(""),
    ]);
    let text = read(&out.join("sortie-1.litchi.csv"));
    let header = text.lines().next().unwrap_or("");
    let mut want = String::from(
        "latitude,longitude,altitude(m),heading(deg),curvesize(m),rotationdir,gimbalmode,gimbalpitchangle",
    );
    for i in 1..=15 {
        want += &format!(",actiontype{i},actionparam{i}");
    }
    want += ",altitudemode,speed(m/s),poi_latitude,poi_longitude,poi_altitude(m),poi_altitudemode,photo_timeinterval,photo_distinterval";
    assert_eq!(header, want);
    for l in text.lines().skip(1) {
        assert_eq!(l.split(',').count(), 46, "{l}");
    }
}

#[test]
fn qgc_plan_structure() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("p");
    run_ok(&[
        "route",
        "plan",
        sample_orchard().to_str().unwrap_or(""),
        "--out",
        out.to_str().unwrap_or(""),
    ]);
    let p = json(&out.join("sortie-1.plan"));
    assert_eq!(p["fileType"], "Plan");
    assert_eq!(p["version"], 1);
    assert_eq!(p["groundStation"], "QGroundControl");
    let m = &p["mission"];
    assert_eq!(m["version"], 2);
    assert_eq!(m["plannedHomePosition"][0], 42.873);
    assert_eq!(m["plannedHomePosition"][1], -85.258);
    let items = m["items"].as_array().expect("items");
    let cmds: Vec<u64> = items
        .iter()
        .map(|i| i["command"].as_u64().unwrap_or(0))
        .collect();
    assert_eq!(cmds.first(), Some(&22));
    assert_eq!(cmds.last(), Some(&20));
    for c in [16, 178, 205, 2500, 2501] {
        assert!(cmds.contains(&c), "command {c} missing");
    }
    for (k, it) in items.iter().enumerate() {
        assert_eq!(it["type"], "SimpleItem");
        assert_eq!(it["doJumpId"], k + 1);
        assert_eq!(it["params"].as_array().map(Vec::len), Some(7));
        if it["command"] == 16 {
            assert_eq!(it["frame"], 3);
            let yaw = it["params"][3].as_f64().expect("yaw");
            assert!((0.0..360.0).contains(&yaw));
        }
    }
    assert!(p["geoFence"].is_object() && p["rallyPoints"].is_object());
}

#[test]
fn bad_input_fails_with_one_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let typo = dir.path().join("typo.toml");
    std::fs::write(
        &typo,
        read(&sample_orchard()).replace("row_spacing_ft", "row_spacng_ft"),
    )
    .expect("write");
    let o = run(&[
        "route",
        "plan",
        typo.to_str().unwrap_or(""),
        "--out",
        dir.path().join("x").to_str().unwrap_or(""),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("row_spacng_ft") && !err.contains("panicked"),
        "{err}"
    );
    let o = run(&[
        "route",
        "plan",
        sample_orchard().to_str().unwrap_or(""),
        "--out",
        dir.path().join("y").to_str().unwrap_or(""),
        "--wind-mps",
        "12",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("wind") && err.lines().count() == 1,
        "{err}"
    );
    let alarms = dir.path().join("alarms.csv");
    std::fs::write(&alarms, "row,section,status,score\nZ,1,low_flow,0.9\n").expect("write");
    let o = run(&[
        "route",
        "plan",
        sample_orchard().to_str().unwrap_or(""),
        "--out",
        dir.path().join("z").to_str().unwrap_or(""),
        "--alarms",
        alarms.to_str().unwrap_or(""),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("\"Z\""), "{err}");
    let flow = dir.path().join("flow.csv");
    std::fs::write(&flow, "time_s,row,section\n1,A,1\n").expect("write");
    let o = run(&[
        "inline",
        "detect",
        flow.to_str().unwrap_or(""),
        "--baseline",
        flow.to_str().unwrap_or(""),
        "--out",
        alarms.to_str().unwrap_or(""),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("voltage_v"), "{err}");
}

#[test]
fn windy_plan_warns_and_keeps_the_battery() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("w");
    let o = run(&[
        "route",
        "plan",
        sample_orchard().to_str().unwrap_or(""),
        "--out",
        out.to_str().unwrap_or(""),
        "--wind-mps",
        "8",
    ]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("stable-video"));
    let s = json(&out.join("summary.json"));
    assert_eq!(s["wind_mps"], 8.0);
    let battery = s["battery_s"].as_f64().unwrap_or(0.0);
    assert!(battery < 1200.0);
    for so in s["sorties"].as_array().expect("sorties") {
        assert!(so["flight_time_s"].as_f64().unwrap_or(f64::MAX) + 180.0 <= battery);
    }
}

/// Scheme 1 feeds scheme 2: simulated sensor data -> alarms -> a targeted flight
/// that films exactly the flagged sections, whose ids name the faulty emitter.
#[test]
fn alarms_feed_a_targeted_plan() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = |n: &str| dir.path().join(n).to_str().unwrap_or("").to_string();
    let orchard = sample_orchard();
    run_ok(&[
        "inline",
        "simulate",
        "--orchard",
        orchard.to_str().unwrap_or(""),
        "--seed",
        "31",
        "--plug-prob",
        "0.1",
        "--out",
        &d("sim"),
    ]);
    run_ok(&[
        "inline",
        "detect",
        &d("sim/flow.csv"),
        "--baseline",
        &d("sim/healthy.csv"),
        "--out",
        &d("alarms.csv"),
    ]);
    run_ok(&[
        "route",
        "plan",
        orchard.to_str().unwrap_or(""),
        "--out",
        &d("t"),
        "--alarms",
        &d("alarms.csv"),
    ]);
    let alarms = read(&dir.path().join("alarms.csv"));
    let mut flagged: Vec<String> = alarms
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(2) != Some("ok"))
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            format!("{}-{}", f[0], f[1])
        })
        .collect();
    flagged.sort();
    assert!(!flagged.is_empty(), "seed 31 has faults");
    let s = json(&dir.path().join("t/summary.json"));
    assert_eq!(s["mode"], "targeted");
    let mut visited: Vec<String> = s["sorties"]
        .as_array()
        .expect("sorties")
        .iter()
        .flat_map(|so| so["sections"].as_array().cloned().unwrap_or_default())
        .map(|v| v.as_str().unwrap_or("").to_string())
        .collect();
    visited.sort();
    assert_eq!(visited, flagged);
    // The draft thermal manifests of the sorties list every faulty emitter.
    let manifests: String = (1..=s["sorties"].as_array().map_or(0, Vec::len))
        .map(|n| read(&dir.path().join(format!("t/sortie-{n}.manifest.toml"))))
        .collect();
    // The drafts are manifests the thermal pipeline accepts as they are.
    #[cfg(feature = "vision")]
    for n in 1..=s["sorties"].as_array().map_or(0, Vec::len) {
        let path = dir.path().join(format!("t/sortie-{n}.manifest.toml"));
        let m = orchard_datasets::formats::Manifest::load(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(m.rows.iter().all(|r| !r.emitter_positions().is_empty()));
    }
    // Each faulty emitter of the truth is one of its section's listed emitters.
    let truth = read(&dir.path().join("sim/truth.csv"));
    for l in truth.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        if f[3] == "plug" || f[3] == "gusher" {
            let line = alarms
                .lines()
                .find(|a| a.starts_with(&format!("{},{},", f[0], f[1])))
                .expect("alarm line");
            assert!(
                line.split(',')
                    .nth(5)
                    .unwrap_or("")
                    .split(' ')
                    .any(|e| e == f[4]),
                "{line} vs {l}"
            );
            assert!(
                manifests.contains(&format!("id = \"{}\"", f[4])),
                "{} not in the manifests",
                f[4]
            );
        }
    }
}

/// Detector targets through the CLI on a seed no test was tuned on.
#[test]
fn inline_eval_meets_targets() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = |n: &str| dir.path().join(n).to_str().unwrap_or("").to_string();
    run_ok(&[
        "inline",
        "simulate",
        "--rows",
        "30",
        "--sections",
        "13",
        "--seed",
        "86420",
        "--out",
        &d("s"),
    ]);
    run_ok(&[
        "inline",
        "detect",
        &d("s/flow.csv"),
        "--baseline",
        &d("s/healthy.csv"),
        "--out",
        &d("a.csv"),
    ]);
    let v: Value = serde_json::from_str(&run_ok(&[
        "inline",
        "eval",
        &d("a.csv"),
        "--truth",
        &d("s/truth.csv"),
        "--json",
    ]))
    .expect("json");
    assert!(v["plug_recall"].as_f64().unwrap_or(0.0) >= 0.95, "{v}");
    assert!(v["gusher_recall"].as_f64().unwrap_or(0.0) >= 0.95, "{v}");
    assert!(v["false_alarm_rate"].as_f64().unwrap_or(1.0) <= 0.02, "{v}");
    assert!(v["counts"]["plugs"].as_u64().unwrap_or(0) >= 15, "{v}");
}
