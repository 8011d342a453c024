//! End-to-end tests of `orchard shi ...` and `orchard sysid ...` (issue 5):
//! the FORMATS.md section 5 contract, the thesis' chapter-2 numbers and bad input.

use serde_json::Value;

use crate::util;

const EX1: &str = "(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))";
const EX2: &str = "6(1-s)/((s+2)(s+3))";

fn json(args: &[&str]) -> Value {
    let out = util::run_ok(args);
    serde_json::from_str(&out).expect("stdout is one JSON object")
}

fn abs_sorted(v: &Value) -> Vec<f64> {
    let mut a: Vec<f64> = v
        .as_array()
        .expect("array of [re, im]")
        .iter()
        .map(|z| {
            let re = z[0].as_f64().expect("re");
            let im = z[1].as_f64().expect("im");
            re.hypot(im)
        })
        .collect();
    a.sort_by(|x, y| y.total_cmp(x));
    a
}

/// A failing command: non-zero exit, one line on stderr that mentions `needle`, no panic.
fn fails_with(args: &[&str], needle: &str) {
    let out = util::run(args);
    assert!(!out.status.success(), "{args:?} should fail");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(needle),
        "{args:?}: stderr {err:?} lacks {needle:?}"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

#[test]
fn discretize_contract_and_table_2_2_analytic_zeros() {
    // Table 2.2 "AN" rows: delta = 0.5 s, p = 0.3.
    for (hold, zeros) in [
        ("zoshi", [1.51, 1.00, 1.00]),
        ("spshi", [0.95, 0.95, 0.23]),
        ("ftshi", [0.95, 0.95, 0.19]),
        ("btshi", [0.94, 0.94, 0.28]),
    ] {
        let v = json(&[
            "shi",
            "discretize",
            "--tf",
            EX1,
            "--hold",
            hold,
            "--period",
            "0.5",
            "--duty",
            "0.3",
            "--json",
        ]);
        for key in ["Ad", "Bd", "Cd", "Dd", "poles", "zeros", "minimum_phase"] {
            assert!(v.get(key).is_some(), "{hold}: missing {key}");
        }
        assert_eq!(v["Ad"].as_array().map(Vec::len), Some(4));
        let z = abs_sorted(&v["zeros"]);
        for (a, b) in z.iter().zip(zeros) {
            assert!(
                (a - b).abs() <= 0.005 + 1e-9,
                "{hold}: |zeros| {z:?} vs {zeros:?}"
            );
        }
        let p = abs_sorted(&v["poles"]);
        for (a, b) in p.iter().zip([0.61, 0.61, 0.61, 0.37]) {
            assert!((a - b).abs() <= 0.005, "{hold}: |poles| {p:?}");
        }
        assert_eq!(v["minimum_phase"], Value::Bool(hold != "zoshi"), "{hold}");
    }
}

#[test]
fn discretize_reads_a_state_space_file_and_picks_an_output() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("sys.json");
    // Two outputs: x1 and x2 of a 2-state lag chain.
    std::fs::write(
        &path,
        r#"{"A": [[-1, 0], [1, -2]], "B": [[1], [0]], "C": [[1, 0], [0, 1]], "D": [[0], [0]]}"#,
    )
    .expect("write");
    let p = path.to_str().expect("utf-8 path");
    let v = json(&[
        "shi",
        "discretize",
        "--ss",
        p,
        "--hold",
        "spshi",
        "--period",
        "0.4",
        "--duty",
        "0.5",
        "--output",
        "1",
        "--json",
    ]);
    assert_eq!(v["Cd"], serde_json::json!([[0.0, 1.0]]));
    // x2 = 1/((s+1)(s+2)) has no finite zeros; the DT system has one sampling zero.
    assert_eq!(v["zeros"].as_array().map(Vec::len), Some(1));
    fails_with(
        &[
            "shi",
            "discretize",
            "--ss",
            p,
            "--hold",
            "spshi",
            "--period",
            "0.4",
            "--output",
            "2",
            "--json",
        ],
        "output 2",
    );
    std::fs::write(
        &path,
        r#"{"A": [[-1, 0], [1, -2]], "B": [[1], [0], [3]], "C": [[1, 0]]}"#,
    )
    .expect("write");
    fails_with(
        &[
            "shi",
            "discretize",
            "--ss",
            p,
            "--hold",
            "zoshi",
            "--period",
            "0.4",
            "--json",
        ],
        "dimension",
    );
    std::fs::write(
        &path,
        r#"{"A": [[-1]], "B": [[1]], "C": [[1]], "E": [[0]]}"#,
    )
    .expect("write");
    fails_with(
        &[
            "shi",
            "discretize",
            "--ss",
            p,
            "--hold",
            "zoshi",
            "--period",
            "0.4",
            "--json",
        ],
        "E",
    );
}

#[test]
fn region_contract_and_example_1_values() {
    // ZOSHI (SPSHI with p = 1) is feasible between 0.69 s and 1.76 s; FTSHI from 0.38 s.
    let v = json(&[
        "shi",
        "region",
        "--tf",
        EX1,
        "--hold",
        "spshi",
        "--duty",
        "0.8:1:3",
        "--period",
        "0.1:2.5:25",
        "--json",
    ]);
    for key in [
        "hold",
        "duty",
        "period",
        "feasible",
        "smallest_period_by_duty",
        "largest_duty_by_period",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["feasible"].as_array().map(Vec::len), Some(3));
    assert_eq!(v["feasible"][0].as_array().map(Vec::len), Some(25));
    let small = v["smallest_period_by_duty"].as_array().expect("array");
    // p = 0.8 (thesis 0.42 s, we get 0.434 s; see REPRODUCTION.md) and p = 1 (0.69 s).
    assert!(
        (small[0].as_f64().expect("number") - 0.4337).abs() < 2e-4,
        "{small:?}"
    );
    assert!(
        (small[2].as_f64().expect("number") - 0.6881).abs() < 2e-4,
        "{small:?}"
    );
    let v = json(&[
        "shi",
        "region",
        "--tf",
        EX1,
        "--hold",
        "ftshi",
        "--duty",
        "0.8:1:2",
        "--period",
        "0.1:2.5:13",
        "--json",
    ]);
    let small = v["smallest_period_by_duty"].as_array().expect("array");
    assert!(
        (small[0].as_f64().expect("number") - 0.3243).abs() < 2e-4,
        "{small:?}"
    );
    assert!(
        (small[1].as_f64().expect("number") - 0.3812).abs() < 2e-4,
        "{small:?}"
    );
}

#[test]
fn region_boundaries_do_not_depend_on_the_grid_step() {
    // Largest duty at delta = 0.3 s (thesis: FTSHI 67.9 %, SPSHI 48.5 %, BTSHI 35.4 %).
    for (hold, expected) in [("ftshi", 0.6895), ("spshi", 0.4717), ("btshi", 0.3657)] {
        for n in ["11", "37"] {
            let duty = format!("0.01:1:{n}");
            let v = json(&[
                "shi",
                "region",
                "--tf",
                EX1,
                "--hold",
                hold,
                "--duty",
                &duty,
                "--period",
                "0.3:0.3:1",
                "--json",
            ]);
            let d = v["largest_duty_by_period"][0].as_f64().expect("number");
            assert!((d - expected).abs() < 2e-4, "{hold} n={n}: {d}");
        }
    }
}

#[test]
fn example_2_zoh_bound_and_plot() {
    let dir = tempfile::tempdir().expect("tempdir");
    let png = dir.path().join("fig2_4.png");
    let svg = dir.path().join("ftshi.svg");
    let v = json(&[
        "shi",
        "overlay",
        "--tf",
        EX2,
        "--duty",
        "0.05:1:20",
        "--period",
        "0.1:3:30",
        "--plot",
        png.to_str().expect("utf-8"),
        "--json",
    ]);
    assert_eq!(v["regions"].as_array().map(Vec::len), Some(3));
    let v = json(&[
        "shi",
        "region",
        "--tf",
        EX2,
        "--hold",
        "zoshi",
        "--duty",
        "1:1:1",
        "--period",
        "0.1:3:30",
        "--plot",
        svg.to_str().expect("utf-8"),
        "--json",
    ]);
    let d = v["smallest_period_by_duty"][0].as_f64().expect("number");
    assert!((d - 1.2485).abs() < 2e-4, "{d}");
    assert!(std::fs::metadata(&png).expect("png written").len() > 1000);
    assert!(
        std::fs::read_to_string(&svg)
            .expect("svg written")
            .contains("<svg")
    );
}

#[test]
fn qmarkov_identifies_table_2_2() {
    let v = json(&[
        "sysid", "qmarkov", "--tf", EX1, "--hold", "ftshi", "--period", "0.5", "--duty", "0.3",
        "--json",
    ]);
    let zid: Vec<f64> = v["identified"]["zeros_abs"]
        .as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect();
    let mut zid = zid;
    zid.sort_by(|a, b| b.total_cmp(a));
    for (a, b) in zid.iter().zip([0.95, 0.95, 0.19]) {
        assert!((a - b).abs() <= 0.005, "{zid:?}");
    }
    assert_eq!(v["identified"]["minimum_phase"], Value::Bool(true));
    assert_eq!(v["era"]["minimum_phase"], Value::Bool(true));
}

#[test]
fn prbs_orders() {
    let v = json(&["sysid", "prbs", "--order", "5", "--json"]);
    assert_eq!(v["period"], 31);
    assert_eq!(v["balance"].as_f64(), Some(1.0));
    fails_with(&["sysid", "prbs", "--order", "21", "--json"], "PRBS order");
    fails_with(&["sysid", "prbs", "--order", "1", "--json"], "PRBS order");
}

#[test]
fn hil_table_2_3_trend() {
    let v = json(&["shi", "hil", "--tf", EX1, "--prbs-order", "9", "--json"]);
    let cases = v["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 3 * 2 * 5);
    let real = |hold: &str, duty: f64, c: f64| -> f64 {
        cases
            .iter()
            .find(|k| {
                k["hold"] == hold
                    && k["duty"].as_f64() == Some(duty)
                    && k["capacitance_uf"].as_f64() == Some(c)
            })
            .and_then(|k| k["identified_real_zero"].as_f64())
            .expect("case with a real zero")
    };
    // Table 2.3 at 1 uF and 100 uF (thesis: FTSHI p=0.3 -0.21 / -0.46, BTSHI p=0.6 -0.62 / -1.70).
    assert!((real("ftshi", 0.3, 1.0) + 0.19).abs() < 0.01);
    assert!((real("ftshi", 0.3, 100.0) + 0.45).abs() < 0.01);
    assert!((real("btshi", 0.6, 1.0) + 0.63).abs() < 0.01);
    assert!((real("btshi", 0.6, 100.0) + 1.69).abs() < 0.01);
    // The smaller duty is more robust, and FTSHI beats BTSHI.
    for c in [1.0, 3.3, 10.0, 47.0, 100.0] {
        for hold in ["spshi", "ftshi", "btshi"] {
            assert!(real(hold, 0.3, c) > real(hold, 0.6, c), "{hold} C={c}");
        }
        assert!(real("ftshi", 0.6, c) > real("btshi", 0.6, c));
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let base = ["shi", "discretize", "--hold", "ftshi", "--json"];
    let with = |extra: &[&str]| -> Vec<String> {
        base.iter().chain(extra).map(|s| s.to_string()).collect()
    };
    let cases: [(&[&str], &str); 6] = [
        (&["--tf", "s^2/(s+1)", "--period", "0.5"], "improper"),
        (&["--tf", "(s+1", "--period", "0.5"], "cannot parse"),
        (
            &["--tf", "1/(s+1)", "--period", "0.5", "--duty", "0"],
            "duty",
        ),
        (
            &["--tf", "1/(s+1)", "--period", "0.5", "--duty", "1.2"],
            "duty",
        ),
        (&["--tf", "1/(s+1)", "--period", "0"], "period"),
        (&["--tf", "1/(s+1)", "--period", "-1"], "period"),
    ];
    for (extra, needle) in cases {
        let args = with(extra);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        fails_with(&args, needle);
    }
    fails_with(
        &[
            "shi",
            "region",
            "--tf",
            "(s-5)/((s-1)*(s+2))",
            "--hold",
            "ftshi",
            "--duty",
            "0.1:1:3",
            "--period",
            "0.1:1:3",
            "--json",
        ],
        "stable",
    );
    fails_with(
        &[
            "sysid", "qmarkov", "--tf", "1/(s-1)", "--hold", "ftshi", "--period", "0.5", "--json",
        ],
        "stable",
    );
    fails_with(
        &[
            "shi", "region", "--tf", EX1, "--hold", "ftshi", "--duty", "0.1:1", "--period",
            "0.1:1:3", "--json",
        ],
        "LO:HI:N",
    );
}

#[test]
fn identify_from_a_csv_round_trip() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("exp.csv");
    let c = csv.to_str().expect("utf-8");
    let sim = json(&[
        "sysid",
        "qmarkov",
        "--tf",
        EX2,
        "--hold",
        "spshi",
        "--period",
        "0.5",
        "--duty",
        "0.3",
        "--prbs-order",
        "9",
        "--out",
        c,
        "--json",
    ]);
    let id = json(&[
        "sysid", "identify", "--data", c, "--period", "0.5", "--order", "2", "--json",
    ]);
    assert_eq!(id["samples"], 2 * 511);
    let a = abs_sorted(&id["identified"]["zeros"]);
    let b = abs_sorted(&sim["analytic"]["zeros"]);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-6, "{a:?} vs {b:?}");
    }
    std::fs::write(&csv, "k,u\n0,1\n").expect("write");
    fails_with(
        &[
            "sysid", "identify", "--data", c, "--period", "0.5", "--order", "2", "--json",
        ],
        "column",
    );
}

#[test]
fn region_factor_unit_zero_flag() {
    // s = 0 is a zero: the ZOH's DT zero sits on z = 1, so the strict count finds no
    // feasible period; dividing the structural zero out leaves a minimum-phase system.
    let tf = "s*(s+3)/((s+1)*(s+2)*(s+4))";
    let args = [
        "shi", "region", "--tf", tf, "--hold", "zoshi", "--duty", "1:1:1", "--period", "0.1:2:20",
        "--json",
    ];
    let strict: Value = serde_json::from_str(&util::run_ok(&args)).expect("JSON");
    assert!(strict["smallest_period_by_duty"][0].is_null());
    let mut factored_args = args.to_vec();
    factored_args.push("--factor-unit-zero");
    let factored: Value = serde_json::from_str(&util::run_ok(&factored_args)).expect("JSON");
    assert!(factored["smallest_period_by_duty"][0].as_f64().is_some());
}

/// Runs `orchard` but kills it after `limit_s` (a hang fails the test instead of
/// stalling the suite); returns the exit code and stderr.
fn run_bounded(args: &[&str], limit_s: u64) -> (Option<i32>, String) {
    use std::io::Read;
    let mut child = util::orchard()
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the orchard binary runs");
    let start = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                e.read_to_string(&mut err).expect("stderr");
            }
            return (status.code(), err);
        }
        if start.elapsed().as_secs() >= limit_s {
            let _ = child.kill();
            let _ = child.wait();
            panic!("orchard {args:?} still ran after {limit_s} s (a hang)");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Exit 1 with one line on stderr naming `needle`, within the hang guard.
fn exits_1_with(args: &[&str], needle: &str) {
    let (code, err) = run_bounded(args, 60);
    assert_eq!(code, Some(1), "{args:?}: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: stderr {err:?} lacks {needle:?}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
}

// See: issue 16, item 3 (these spun at full CPU for minutes).
#[test]
fn r16_huge_plants_are_refused_not_a_hang() {
    let fast = "1/(s+1e40)";
    exits_1_with(
        &[
            "shi",
            "discretize",
            "--tf",
            fast,
            "--hold",
            "zoshi",
            "--period",
            "0.3",
            "--json",
        ],
        "matrix exponential",
    );
    exits_1_with(
        &[
            "shi", "zeros", "--tf", fast, "--hold", "spshi", "--period", "0.3", "--json",
        ],
        "matrix exponential",
    );
    // A region of such a plant is refused too, not silently infeasible everywhere.
    exits_1_with(
        &[
            "shi",
            "region",
            "--tf",
            fast,
            "--hold",
            "ftshi",
            "--duty",
            "0.1:1:3",
            "--period",
            "0.1:1:3",
            "--reference",
            "--json",
        ],
        "matrix exponential",
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("huge.json");
    std::fs::write(
        &path,
        r#"{"A": [[1e100, 1], [0, -1e100]], "B": [[1], [1]], "C": [[1, 1]]}"#,
    )
    .expect("write");
    let p = path.to_str().expect("utf-8 path");
    exits_1_with(
        &[
            "shi",
            "discretize",
            "--ss",
            p,
            "--hold",
            "ftshi",
            "--period",
            "0.5",
            "--json",
        ],
        "matrix exponential",
    );
    exits_1_with(
        &[
            "sysid", "qmarkov", "--ss", p, "--hold", "ftshi", "--period", "0.5", "--json",
        ],
        "stable",
    );
    // Without a hold the continuous zeros of the same file are still computed.
    let (code, err) = run_bounded(&["shi", "zeros", "--ss", p, "--json"], 60);
    assert_eq!(code, Some(0), "{err}");
}

// See: issue 16, item 2 (a 10000 x 10000 grid passed 4 GB).
#[test]
fn r16_region_grids_are_checked_against_the_budget() {
    exits_1_with(
        &[
            "shi",
            "region",
            "--tf",
            EX2,
            "--hold",
            "spshi",
            "--duty",
            "0.01:1:10000",
            "--period",
            "0.1:3:10000",
            "--json",
        ],
        "GiB",
    );
    exits_1_with(
        &[
            "shi",
            "region",
            "--tf",
            EX2,
            "--hold",
            "spshi",
            "--duty",
            "0.01:1:3",
            "--period",
            "0.1:3:1000000",
            "--json",
        ],
        "per axis",
    );
    // The sip and segway regions use the same parser and limits.
    exits_1_with(
        &[
            "sip",
            "region",
            "--duty",
            "0.01:1:5000",
            "--period",
            "0.1:1:5000",
            "--json",
        ],
        "GiB",
    );
    exits_1_with(
        &[
            "segway", "region", "--duty", "0.01:1:3", "--period", "0.1:1", "--json",
        ],
        "LO:HI:N",
    );
}

// See: issue 16, items 2 and 6.
#[test]
fn r16_nan_inf_and_negative_values_are_clear_errors() {
    let base = [
        "shi",
        "discretize",
        "--tf",
        EX2,
        "--hold",
        "ftshi",
        "--json",
    ];
    for (extra, needle) in [
        (["--period", "nan"], "period"),
        (["--period", "inf"], "period"),
        (["--period", "-0.5"], "period"),
        (["--duty", "nan"], "duty"),
        (["--duty", "-1"], "duty"),
    ] {
        let mut args = base.to_vec();
        args.extend(extra);
        if !args.contains(&"--period") {
            args.extend(["--period", "0.5"]);
        }
        exits_1_with(&args, needle);
    }
    exits_1_with(
        &[
            "shi", "region", "--tf", EX2, "--hold", "spshi", "--duty", "-1:1:3", "--period",
            "0.1:1:3", "--json",
        ],
        "duty",
    );
    exits_1_with(
        &[
            "shi", "region", "--tf", EX2, "--hold", "spshi", "--duty", "nan:1:3", "--period",
            "0.1:1:3", "--json",
        ],
        "grid",
    );
    exits_1_with(
        &[
            "shi", "region", "--tf", EX2, "--hold", "spshi", "--duty", "0.1:1:3", "--period",
            "0.1:1:3", "--tol", "-1", "--json",
        ],
        "tolerance",
    );
    exits_1_with(&["sysid", "prbs", "--period", "nan", "--json"], "period");
    // Used to abort with "memory allocation of 800000000000 bytes failed".
    exits_1_with(
        &[
            "sysid",
            "prbs",
            "--order",
            "5",
            "--samples",
            "100000000000",
            "--json",
        ],
        "MiB",
    );
    exits_1_with(
        &[
            "shi",
            "hil",
            "--tf",
            EX2,
            "--resistance-ohm",
            "-1000",
            "--json",
        ],
        "resistance",
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("inf.json");
    std::fs::write(&path, r#"{"A": [[1e400]], "B": [[1]], "C": [[1]]}"#).expect("write");
    exits_1_with(
        &[
            "shi",
            "discretize",
            "--ss",
            path.to_str().expect("utf-8"),
            "--hold",
            "zoshi",
            "--period",
            "0.5",
            "--json",
        ],
        "state-space JSON",
    );
}

#[test]
fn without_json_the_commands_print_a_summary() {
    let out = util::run_ok(&[
        "shi",
        "discretize",
        "--tf",
        EX1,
        "--hold",
        "ftshi",
        "--period",
        "0.5",
        "--duty",
        "0.8",
    ]);
    assert!(serde_json::from_str::<Value>(&out).is_err(), "{out}");
    assert!(out.contains("minimum phase: yes"), "{out}");
    let out = util::run_ok(&["shi", "zeros", "--tf", EX2]);
    assert!(out.contains("bandwidth: 1.2270 Hz"), "{out}");
    let out = util::run_ok(&["sysid", "prbs", "--order", "3"]);
    assert!(out.contains("period 7"), "{out}");
    let out = util::run_ok(&[
        "shi", "region", "--tf", EX2, "--hold", "zoshi", "--duty", "1:1:1", "--period", "0.5:3:26",
    ]);
    assert!(out.contains("feasible from 1.248"), "{out}");
}
