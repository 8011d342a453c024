//! End-to-end tests: `orchard route plan` and `orchard inline simulate|detect|eval`.
//! Golden files live in `tests/golden/route/`; `REGENERATE=1` rewrites them.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::util::{run, run_ok};

fn sample_orchard() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("route/data/ORCHARD.toml")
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

/// Geodesic distance (ft) on the WGS-84 ellipsoid by Vincenty's inverse formula
/// (T. Vincenty, Survey Review 23(176), 1975): an implementation independent of the
/// planner's (Karney's algorithms via geographiclib-rs), iterated to 1e-12 rad,
/// far below a millimetre for points a few km apart.
fn vincenty_ft(a: (f64, f64), b: (f64, f64)) -> f64 {
    let (sa, sf) = (6_378_137.0_f64, 1.0 / 298.257_223_563);
    let sb = sa * (1.0 - sf);
    let u1 = ((1.0 - sf) * a.0.to_radians().tan()).atan();
    let u2 = ((1.0 - sf) * b.0.to_radians().tan()).atan();
    let l = (b.1 - a.1).to_radians();
    let (su1, cu1, su2, cu2) = (u1.sin(), u1.cos(), u2.sin(), u2.cos());
    let mut lambda = l;
    let (mut ss, mut cs, mut sigma, mut c2a, mut c2sm) = (0.0, 1.0, 0.0, 1.0, 1.0);
    for _ in 0..200 {
        let (sl, cl) = lambda.sin_cos();
        ss = ((cu2 * sl).powi(2) + (cu1 * su2 - su1 * cu2 * cl).powi(2)).sqrt();
        if ss == 0.0 {
            return 0.0;
        }
        cs = su1 * su2 + cu1 * cu2 * cl;
        sigma = ss.atan2(cs);
        let sin_alpha = cu1 * cu2 * sl / ss;
        c2a = 1.0 - sin_alpha * sin_alpha;
        c2sm = if c2a == 0.0 {
            0.0
        } else {
            cs - 2.0 * su1 * su2 / c2a
        };
        let c = sf / 16.0 * c2a * (4.0 + sf * (4.0 - 3.0 * c2a));
        let prev = lambda;
        lambda = l
            + (1.0 - c)
                * sf
                * sin_alpha
                * (sigma + c * ss * (c2sm + c * cs * (-1.0 + 2.0 * c2sm * c2sm)));
        if (lambda - prev).abs() < 1e-12 {
            break;
        }
    }
    let u_sq = c2a * (sa * sa - sb * sb) / (sb * sb);
    let big_a = 1.0 + u_sq / 16384.0 * (4096.0 + u_sq * (-768.0 + u_sq * (320.0 - 175.0 * u_sq)));
    let big_b = u_sq / 1024.0 * (256.0 + u_sq * (-128.0 + u_sq * (74.0 - 47.0 * u_sq)));
    let ds = big_b
        * ss
        * (c2sm
            + big_b / 4.0
                * (cs * (-1.0 + 2.0 * c2sm * c2sm)
                    - big_b / 6.0 * c2sm * (-3.0 + 4.0 * ss * ss) * (-3.0 + 4.0 * c2sm * c2sm)));
    sb * big_a * (sigma - ds) / M_PER_FT
}

#[test]
fn vincenty_reference_is_right() {
    // FORMATS.md section 6 example row: 321.68521652004995 ft (Python geographiclib 2.1).
    let d = vincenty_ft((42.8735, -85.2590), (42.8735, -85.2578));
    assert!((d - 321.685_216_520_05).abs() < 1e-5, "{d}");
}

/// Flight time recomputed from a written `.waypoints` file alone: WGS-84 geodesic
/// distances ([`vincenty_ft`]) between successive positions at the speeds the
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
    let dist = vincenty_ft;
    let mut t = ALT_FT / CLIMB_FT_S + ALT_FT / DESCENT_FT_S;
    let mut at = home;
    let mut speed = f64::NAN;
    for r in &rows[1..] {
        match r[3] as u32 {
            178 => speed = r[5] / M_PER_FT,
            16 => {
                assert_eq!(r[2], 3.0, "waypoints use relative altitude");
                assert!((r[10] - ALT_FT * M_PER_FT).abs() < 1e-3);
                t += dist(at, (r[8], r[9])) / speed;
                at = (r[8], r[9]);
            }
            2500 => t += TURN_S,
            20 => t += dist(at, home) / speed,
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
        for ext in ["plan", "waypoints", "litchi.csv", "kml", "kmz"] {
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
        // The DJI WPML KMZ flies the same waypoints as the .waypoints file.
        let kmz = std::fs::read(out.join(format!("sortie-{n}.kmz"))).expect("kmz");
        let m = orchard_route::wpml::read_kmz(&kmz).expect("valid kmz");
        let wpl: Vec<(f64, f64)> = read(&out.join(format!("sortie-{n}.waypoints")))
            .lines()
            .skip(2)
            .filter(|l| l.split('\t').nth(3) == Some("16"))
            .map(|l| {
                let f: Vec<f64> = l.split('\t').map(|x| x.parse().expect("number")).collect();
                (f[8], f[9])
            })
            .collect();
        assert_eq!(m.waylines.len(), wpl.len());
        for (w, (lat, lon)) in m.waylines.iter().zip(&wpl) {
            assert!((w.pos.lat - lat).abs() < 1e-9 && (w.pos.lon - lon).abs() < 1e-9);
            assert!((w.height_m - ALT_FT * M_PER_FT).abs() < 1e-9);
        }
        let has = |a: &str| {
            m.waylines
                .iter()
                .filter(|w| w.actions.iter().any(|x| x == a))
                .count()
        };
        assert_eq!(has("startRecord"), wpl.len() / 2);
        assert_eq!(has("stopRecord"), wpl.len() / 2);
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
    // The drafts are manifests the thermal pipeline accepts as they are (the
    // manifest parser `orchard inspect` uses).
    for n in 1..=s["sorties"].as_array().map_or(0, Vec::len) {
        let path = dir.path().join(format!("t/sortie-{n}.manifest.toml"));
        let m = orchard_formats::Manifest::load(&path)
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

/// Issue 14, bad input: a row id with a quote and unicode gives a draft manifest the
/// manifest parser of `orchard inspect` reads back with the same id, emitter type
/// and camera as the orchard declares.
#[test]
fn draft_manifest_keeps_quoted_unicode_row_ids() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(
        dir.path().join("rows.geojson"),
        r#"{"type": "FeatureCollection", "features": [
          {"type": "Feature", "properties": {"id": "A\"1 é"},
           "geometry": {"type": "LineString", "coordinates": [[-85.2590, 42.8735], [-85.2578, 42.8735]]}}]}"#,
    )
    .expect("write");
    let orchard = dir.path().join("ORCHARD.toml");
    std::fs::write(
        &orchard,
        "[home]\nlat = 42.873\nlon = -85.258\n[camera]\nmodel = \"flir-vue-pro-r-640\"\n\
         palette = \"black-hot\"\n[[block]]\nid = \"w\"\nrows_geojson = \"rows.geojson\"\n\
         emitter = \"spinner\"\n",
    )
    .expect("write");
    let out = dir.path().join("p");
    run_ok(&[
        "route",
        "plan",
        orchard.to_str().unwrap_or(""),
        "--out",
        out.to_str().unwrap_or(""),
    ]);
    let path = out.join("sortie-1.manifest.toml");
    let m = orchard_formats::Manifest::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.rows[0].id, "A\"1 é");
    assert_eq!(m.rows[0].emitter, orchard_formats::EmitterKind::Spinner);
    assert_eq!(m.camera.model.as_deref(), Some("flir-vue-pro-r-640"));
    assert_eq!(m.camera.palette, orchard_formats::Palette::BlackHot);
    // The KML names the waypoints after the row, escaped: it still parses.
    let kml = read(&out.join("sortie-1.kml"));
    let root = orchard_route::xml::parse(&kml, "sortie-1.kml").expect("well-formed KML");
    assert!(
        root.descendants()
            .iter()
            .any(|e| e.name == "name" && e.text.contains("A\"1 é"))
    );
}

/// A closed stdout (`orchard route plan ... | head -1`) ends the command quietly:
/// no panic, no error message; success, or the default SIGPIPE action.
#[test]
fn closed_stdout_is_not_a_panic() {
    use std::process::Stdio;
    let dir = tempfile::tempdir().expect("tempdir");
    for (i, extra) in [&[][..], &["--json"][..]].iter().enumerate() {
        let out = dir.path().join(format!("p{i}"));
        let mut args = vec![
            "route".to_string(),
            "plan".into(),
            sample_orchard().display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        let mut child = crate::util::orchard()
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        // Close the reading end before the command prints anything.
        drop(child.stdout.take());
        let o = child.wait_with_output().expect("wait");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked") && !err.contains("error"), "{err}");
        #[cfg(unix)]
        {
            use std::os::unix::process::ExitStatusExt;
            assert!(
                o.status.success() || o.status.signal() == Some(13),
                "{:?}",
                o.status
            );
        }
        // The plan itself is complete.
        assert!(out.join("summary.json").is_file() && out.join("sortie-1.kmz").is_file());
    }
}
