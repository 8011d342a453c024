//! End-to-end tests of `orchard sip ...` and `orchard segway ...` (issue 6): the JSON
//! contracts of FORMATS.md section 5, the reproduced thesis gains, and clean errors.

use serde_json::Value;

use crate::util::{run, run_ok};

fn json(args: &[&str]) -> Value {
    serde_json::from_str(&run_ok(args)).expect("stdout is one JSON object")
}

fn row(v: &Value, r: usize) -> Vec<f64> {
    v[r].as_array()
        .expect("a matrix row")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

#[test]
fn sip_design_reproduces_printed_k_and_kd() {
    let v = json(&["sip", "design", "--json"]);
    for key in ["A", "B", "K", "closed_loop_poles"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let k = row(&v["K"], 0);
    assert_eq!(k.len(), 4);
    // Printed K = [41.83 -189.84 47.85 -28.09] for the closed loop A + BK: K here is its negative.
    for (got, printed) in k.iter().zip([41.83, -189.84, 47.85, -28.09]) {
        assert!((got + printed).abs() < 6e-3, "K {k:?}");
    }
    assert_eq!(v["closed_loop_poles"].as_array().map(Vec::len), Some(4));
    assert!(v["closed_loop_poles"][0][0].as_f64().unwrap_or(0.0) < 0.0);
    let kd = row(&v["outer"]["Kd"], 0);
    for (got, printed) in kd.iter().zip([-8.63, 12.80, -11.99, 5.45]) {
        assert!((got - printed).abs() < 6e-3, "Kd {kd:?}");
    }
}

#[test]
fn segway_design_reproduces_printed_kci() {
    let v = json(&["segway", "design", "--gain-rc", "1", "--json"]);
    let k0 = row(&v["K"], 0);
    let k1 = row(&v["K"], 1);
    assert_eq!((k0.len(), k1.len()), (6, 6));
    for (got, printed) in k0.iter().zip([-7.07, -9.49, -14.64, -0.91, 2.24, 0.08]) {
        assert!((got - printed).abs() < 6e-3, "K {k0:?}");
    }
    assert!((k1[4] + 2.24).abs() < 6e-3);
    assert_eq!(v["closed_loop_poles"].as_array().map(Vec::len), Some(6));
    // A different G_Rc changes the gain.
    let v = json(&["segway", "design", "--gain-rc", "0.6", "--json"]);
    assert!((row(&v["K"], 0)[1] + 9.49).abs() > 0.1);
}

#[test]
fn sip_simulate_default_protocol() {
    let v = json(&["sip", "simulate", "--json"]);
    let segs = v["segments"].as_array().expect("segments");
    assert_eq!(segs.len(), 6);
    assert_eq!(segs[0]["duty"], Value::Null);
    assert_eq!(segs[1]["duty"].as_f64(), Some(0.2));
    for s in segs {
        for key in ["label", "duty", "x_abs_avg_mm", "u_abs_avg_v"] {
            assert!(s.get(key).is_some(), "segment lacks {key}");
        }
    }
    let best = v["best_reduction_pct"].as_f64().expect("number");
    let base = segs[0]["x_abs_avg_mm"].as_f64().unwrap_or(0.0);
    let min = segs[1..]
        .iter()
        .filter_map(|s| s["x_abs_avg_mm"].as_f64())
        .fold(f64::INFINITY, f64::min);
    assert!((best - 100.0 * (1.0 - min / base)).abs() < 1e-9);
    assert!(best > 30.0, "best reduction {best}");
    assert_eq!(v["hold"], "spshi");
}

#[test]
fn sip_simulate_ftshi_04_writes_csv_and_plot() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let csv = dir.path().join("t.csv");
    let png = dir.path().join("t.png");
    let v = json(&[
        "sip",
        "simulate",
        "--hold",
        "ftshi",
        "--period",
        "0.4",
        "--segment",
        "10",
        "--json",
        "--csv",
        csv.to_str().unwrap_or_default(),
        "--plot",
        png.to_str().unwrap_or_default(),
    ]);
    assert_eq!(v["hold"], "ftshi");
    assert_eq!(v["period_s"].as_f64(), Some(0.4));
    let text = std::fs::read_to_string(&csv)?;
    assert!(text.starts_with("t_s,x_mm,angle_deg,u_v,w_v"));
    assert!(text.lines().count() > 100);
    assert!(std::fs::metadata(&png)?.len() > 10_000);
    Ok(())
}

#[test]
fn sip_region_both_outputs() {
    let v = json(&[
        "sip", "region", "--hold", "spshi", "--duty", "0.1:1:10", "--period", "0.1:1:10", "--json",
    ]);
    for key in [
        "hold",
        "duty",
        "period",
        "feasible",
        "smallest_period_by_duty",
        "largest_duty_by_period",
        "cart",
        "angle",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    // Section 3.3.2: largest SPSHI duty 0.656 at 0.3 s, 0.798 at 0.4 s.
    let largest = v["largest_duty_by_period"].as_array().expect("list");
    assert!((largest[2].as_f64().unwrap_or(0.0) - 0.656).abs() < 6e-3);
    assert!((largest[3].as_f64().unwrap_or(0.0) - 0.798).abs() < 6e-3);
}

#[test]
fn sip_region_zoh_line_starts_at_0_89_s() {
    // Fig. 3.6's ZOH line (SPSHI, p = 1): the angle path's structural z = 1 zero is
    // factored out (the thesis' convention), so both outputs are feasible from 0.89 s.
    let v = json(&[
        "sip",
        "region",
        "--hold",
        "spshi",
        "--duty",
        "1:1:1",
        "--period",
        "0.5:2:151",
        "--json",
    ]);
    let first = v["smallest_period_by_duty"][0].as_f64().unwrap_or(0.0);
    assert!((first - 0.8904).abs() < 2e-4, "{first}");
}

#[test]
fn segway_simulate_default_sweeps_g_rd() {
    let v = json(&["segway", "simulate", "--segment", "10", "--json"]);
    let segs = v["segments"].as_array().expect("segments");
    assert_eq!(segs.len(), 6);
    let g: Vec<f64> = segs[1..]
        .iter()
        .filter_map(|s| s["gain_rd"].as_f64())
        .collect();
    assert_eq!(g, vec![0.3, 0.5, 0.7, 0.9, 1.1]);
    assert!(v["best_reduction_pct"].as_f64().is_some());
    assert_eq!(v["gain_rc"].as_f64(), Some(0.9));
}

#[test]
fn segway_tune_small_sweep() {
    let v = json(&[
        "segway",
        "tune",
        "--gain-rc",
        "0.8,1.0",
        "--gain-rd",
        "0.3",
        "--segment",
        "5",
        "--json",
    ]);
    assert_eq!(v["cells"].as_array().map(Vec::len), Some(4));
    assert_eq!(v["by_gain_rc"].as_array().map(Vec::len), Some(2));
}

#[test]
fn bad_input_is_one_clear_line() {
    for args in [
        vec!["sip", "simulate", "--period", "0.3333"],
        vec!["sip", "simulate", "--mu", "-1"],
        vec!["sip", "simulate", "--duties", "0.2,1.5"],
        vec!["sip", "design", "--period", "0"],
        vec!["sip", "region", "--duty", "0:1"],
        vec!["segway", "design", "--gain-rc", "-0.5"],
        vec!["segway", "tune", "--gain-rd", "nan"],
        vec!["sip", "simulate", "--plot", "/tmp/x.jpg", "--segment", "1"],
    ] {
        let out = run(&args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(err.trim().lines().count() <= 2, "{args:?}: {err}");
    }
}

#[test]
fn sip_simulate_plot_best_writes_fig_3_14() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let png = dir.path().join("best.png");
    let v = json(&[
        "sip",
        "simulate",
        "--segment",
        "5",
        "--json",
        "--plot-best",
        png.to_str().unwrap_or_default(),
    ]);
    assert_eq!(v["hold"], "spshi");
    assert!(std::fs::metadata(&png)?.len() > 10_000);
    Ok(())
}

#[test]
fn table_3_2_cases_and_their_best_reduction() {
    let v = json(&["sip", "simulate", "--all", "--segment", "2", "--json"]);
    let cases = v["cases"].as_array().expect("cases");
    let ids: Vec<(String, f64)> = cases
        .iter()
        .map(|c| {
            (
                c["hold"].as_str().unwrap_or_default().to_string(),
                c["period_s"].as_f64().unwrap_or(f64::NAN),
            )
        })
        .collect();
    assert_eq!(
        ids,
        [
            ("spshi", 0.3),
            ("spshi", 0.4),
            ("ftshi", 0.3),
            ("ftshi", 0.4)
        ]
        .map(|(h, p)| (h.to_string(), p))
    );
    // The overall best is the best of the cases, each computed from its segments.
    let mut best = f64::NEG_INFINITY;
    for c in cases {
        let segs = c["segments"].as_array().expect("segments");
        let base = segs[0]["x_abs_avg_mm"].as_f64().expect("number");
        let min = segs[1..]
            .iter()
            .filter_map(|s| s["x_abs_avg_mm"].as_f64())
            .fold(f64::INFINITY, f64::min);
        let own = c["best_reduction_pct"].as_f64().expect("number");
        assert!((own - 100.0 * (1.0 - min / base)).abs() < 1e-9);
        best = best.max(own);
    }
    assert_eq!(v["best_reduction_pct"].as_f64(), Some(best));
}

#[test]
fn segway_region_reports_its_smallest_period() {
    let v = json(&[
        "segway",
        "region",
        "--gain-rc",
        "0.9",
        "--duty",
        "0.1:1:4",
        "--period",
        "0.05:1:20",
        "--json",
    ]);
    let r = &v["regions"][0];
    assert_eq!(r["gain_rc"].as_f64(), Some(0.9));
    let smallest = r["smallest_period_by_duty"]
        .as_array()
        .expect("list")
        .iter()
        .filter_map(Value::as_f64)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(r["smallest_feasible_period_s"].as_f64(), Some(smallest));
    for key in [
        "hold",
        "duty",
        "period",
        "feasible",
        "largest_duty_by_period",
    ] {
        assert!(r.get(key).is_some(), "missing {key}");
    }
}

#[test]
fn without_json_sip_and_segway_print_tables() {
    let out = run_ok(&["sip", "design"]);
    assert!(out.contains("Kd = ["), "{out}");
    assert!(serde_json::from_str::<Value>(&out).is_err());
    let out = run_ok(&[
        "segway",
        "tune",
        "--gain-rc",
        "0.9",
        "--gain-rd",
        "0.3",
        "--segment",
        "2",
    ]);
    assert!(out.contains("G_Rc = 0.9: best reduction"), "{out}");
    let out = run_ok(&[
        "sip", "region", "--hold", "spshi", "--duty", "0.1:1:5", "--period", "0.1:1:5",
    ]);
    assert!(out.starts_with("spshi: smallest feasible period"), "{out}");
}

// Issue 18: the friction elements of the "What sets the size of the reduction"
// table (controls/REPRODUCTION.md) are reachable from the CLI.
#[test]
fn sip_friction_flags_reach_the_model() {
    let inner = |v: &Value| {
        v["segments"][0]["x_abs_avg_mm"]
            .as_f64()
            .unwrap_or(f64::NAN)
    };
    let base = json(&["sip", "simulate", "--json"]);
    // The flags' defaults are the library's: the same run to the last digit.
    let same = json(&[
        "sip",
        "simulate",
        "--json",
        "--static-friction-ratio",
        "1",
        "--stribeck-velocity",
        "0",
        "--dead-zone",
        "0",
    ]);
    assert_eq!(base["segments"], same["segments"]);
    // A Stribeck curve (F_s/F_c 1.5, v_s 10 mm/s) and a dead zone both enlarge
    // the friction limit cycle; the figures are the table's rows.
    let stribeck = json(&[
        "sip",
        "simulate",
        "--json",
        "--static-friction-ratio",
        "1.5",
        "--stribeck-velocity",
        "0.01",
    ]);
    let dz = json(&["sip", "simulate", "--json", "--dead-zone", "0.3"]);
    assert!(inner(&stribeck) > inner(&base) && inner(&dz) > inner(&base));
    for (v, x_mm, best_pct) in [(&stribeck, 22.73, 63.9), (&dz, 21.55, 52.9)] {
        assert!((inner(v) - x_mm).abs() < 0.01, "{}", inner(v));
        let best = v["best_reduction_pct"].as_f64().unwrap_or(f64::NAN);
        assert!((best - best_pct).abs() < 0.1, "{best}");
    }
    for args in [
        ["--static-friction-ratio", "0.5"],
        ["--stribeck-velocity", "-0.01"],
        ["--dead-zone", "nan"],
    ] {
        let out = run(&["sip", "simulate", args[0], args[1]]);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}
