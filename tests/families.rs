//! End-to-end tests of the scene families (`orchard dataset render --family`,
//! issue 12): a small seed sweep of short rows of every family that asserts
//! what holds today without tuning to it: the renders succeed, the truth is
//! consistent with the manifest and with `family.json`, `orchard inspect`
//! runs on every flight (a row it cannot judge is `not_judgeable`, never
//! failed), it never calls a fault on a clean row and never shifts an id
//! ([`family_seed_sweep_holds_the_targets_that_hold`]; the targets that do
//! not hold are listed there).
//!
//! The full leave-one-family-out sweep (long enough to score F1 per fault
//! kind) is `scripts/family-sweep.sh`; its table is in `pipeline/README.md`.

use std::path::Path;

use serde_json::Value;

use crate::util::{self, run, run_ok};

const FAMILIES: [&str; 2] = ["trellis", "drift"];

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn render(family: &str, scenario: &str, seed: u64, length_ft: f64, dir: &Path, extra: &[&str]) {
    let mut args = vec!["--family", family];
    args.extend_from_slice(extra);
    util::render(scenario, seed, length_ft, dir, &args);
}

/// The truth of a family flight agrees with its manifest and `family.json`.
fn check_truth(family: &str, dir: &Path) -> Value {
    let truth = read_json(&dir.join("truth.json"));
    let fam = read_json(&dir.join("family.json"));
    let manifest = std::fs::read_to_string(dir.join("flight.toml")).expect("flight.toml");
    assert_eq!(truth["family"], family);
    assert_eq!(fam["family"], family);
    let rows = truth["rows"].as_array().expect("rows");
    let fam_rows = fam["rows"].as_array().expect("family rows");
    assert_eq!(rows.len(), fam_rows.len());
    for (row, frow) in rows.iter().zip(fam_rows) {
        let id = row["id"].as_str().expect("row id");
        assert!(
            manifest.contains(&format!("id = \"{id}\"")),
            "{id} not in the manifest"
        );
        let emitters = row["emitters"].as_array().expect("emitters");
        assert!(!emitters.is_empty());
        let faults: Vec<&Value> = emitters.iter().filter(|e| e["status"] != "ok").collect();
        let detail = frow["spray"]["faults"].as_array().expect("fault details");
        assert_eq!(
            faults.len(),
            detail.len(),
            "{id}: truth vs family.json faults"
        );
        for (t, d) in faults.iter().zip(detail) {
            assert_eq!(
                (&t["status"], &t["zone"]),
                (&d["status"], &d["zone"]),
                "{t} vs {d}"
            );
            let flow = t["flow_fraction"].as_f64().expect("flow");
            match t["status"].as_str() {
                Some("plug") => assert_eq!(flow, 0.0),
                Some("partial_plug") => assert!((0.3..=0.7).contains(&flow), "{flow}"),
                Some("gusher") => assert!(flow > 1.0, "{flow}"),
                other => panic!("unexpected truth status {other:?}"),
            }
            let zones = frow["spray"]["nozzle_zones"].as_array().expect("zones");
            for k in d["nozzles"].as_array().expect("nozzles") {
                let z = &zones[k.as_u64().expect("index") as usize];
                assert!(
                    t["zone"] == "whole" || *z == t["zone"],
                    "{t}: nozzle {k} is {z}"
                );
            }
        }
        let effect = frow["effect_x_noise"].as_f64().expect("effect");
        assert!(effect > 0.0 && effect.is_finite());
        let insp = row["runs"]["inspection"]["frames"]
            .as_array()
            .expect("frames");
        assert!(insp.len() > 100, "{id}: {} frames", insp.len());
    }
    truth
}

fn inspect_eval(dir: &Path, out: &Path) -> (Value, Value) {
    run_ok(&[
        "inspect",
        dir.join("flight.toml").to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let report = read_json(&out.join("report.json"));
    let text = run_ok(&[
        "eval",
        "--truth",
        dir.join("truth.json").to_str().expect("utf-8"),
        "--report",
        out.join("report.json").to_str().expect("utf-8"),
        "--json",
    ]);
    (report, serde_json::from_str(&text).expect("eval JSON"))
}

/// Renders and inspects a faulty short row of every family (truth checks,
/// inspect runs and reports every emitter). Without a clear run a family row
/// whose wetting pattern does not show is `not_judgeable` (exit 0), never a
/// failed row.
#[test]
fn every_family_renders_consistent_truth_and_inspects() {
    for (k, family) in FAMILIES.iter().enumerate() {
        for (scenario, seed, extra) in [
            ("hadar-hot", 21 + k as u64, &["--no-clear"][..]),
            (
                "spinner-cold",
                31 + k as u64,
                &["--rows", "2", "--agc-kind", "plateau"][..],
            ),
        ] {
            let tmp = tempfile::tempdir().expect("tempdir");
            let flight = tmp.path().join("flight");
            render(family, scenario, seed, 14.0, &flight, extra);
            let truth = check_truth(family, &flight);
            let (report, eval) = inspect_eval(&flight, &tmp.path().join("out"));
            let n: usize = truth["rows"].as_array().map_or(0, |r| {
                r.iter()
                    .map(|r| r["emitters"].as_array().map_or(0, Vec::len))
                    .sum()
            });
            assert_eq!(
                eval["emitters"].as_u64(),
                Some(n as u64),
                "{family} {scenario}"
            );
            assert_eq!(
                report["rows"].as_array().map(Vec::len),
                truth["rows"].as_array().map(Vec::len),
                "{family} {scenario}: a report row per truth row"
            );
        }
    }
}

/// Same seed, same family: the same truth; another family: another scene.
#[test]
fn family_renders_are_seeded_and_unknown_families_fail() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("c"),
    );
    render("drift", "clean", 5, 9.0, &a, &["--no-clear"]);
    render("drift", "clean", 5, 9.0, &b, &["--no-clear"]);
    render("trellis", "clean", 5, 9.0, &c, &["--no-clear"]);
    for f in ["truth.json", "family.json", "A-inspection.mp4"] {
        assert!(
            std::fs::read(a.join(f)).ok() == std::fs::read(b.join(f)).ok(),
            "{f}"
        );
    }
    assert!(std::fs::read(a.join("family.json")).ok() != std::fs::read(c.join("family.json")).ok());
    let out = run(&[
        "dataset",
        "render",
        "--family",
        "vineyard",
        "--scenario",
        "clean",
        "--out",
        tmp.path().join("x").to_str().expect("utf-8"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("vineyard") && err.contains("trellis"), "{err}");
}

/// A clean row of any family: `inspect` never calls a fault (inconclusive is allowed).
#[test]
fn clean_rows_of_every_family_get_no_fault_call() {
    let mut failures = Vec::new();
    for family in ["orchard", "trellis", "drift"] {
        for seed in 41..=43u64 {
            let tmp = tempfile::tempdir().expect("tempdir");
            let flight = tmp.path().join("flight");
            render(family, "clean", seed, 15.0, &flight, &["--no-clear"]);
            let (_, eval) = inspect_eval(&flight, &tmp.path().join("out"));
            let alarms = eval["clean_row_false_alarms"].as_u64().unwrap_or(u64::MAX);
            if alarms != 0 {
                failures.push(format!("{family} seed {seed}: {alarms} fault calls"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "fault calls on clean rows: {failures:?}"
    );
}

/// Flight options by a seed's position in the sweep, the same for every
/// family and scenario (as `scripts/family-sweep.sh`, 640x512 left to the
/// long sweep for time): defaults; black-hot + plateau AGC; no clear run;
/// reverse + strong AGC; two rows (row B reversed) + plateau AGC + black-hot.
fn sweep_options(position: usize) -> &'static [&'static str] {
    match position % 5 {
        0 => &[],
        1 => &["--palette", "black-hot", "--agc-kind", "plateau"],
        2 => &["--no-clear"],
        3 => &["--reverse", "--agc", "strong"],
        _ => &[
            "--rows",
            "2",
            "--agc-kind",
            "plateau",
            "--palette",
            "black-hot",
        ],
    }
}

/// Pooled counts of a sweep cell (family x scenario), from `orchard eval --json`.
#[derive(Default, Debug)]
struct Pool {
    flights: usize,
    emitters: u64,
    inconclusive: u64,
    tp: u64,
    fp: u64,
    fn_: u64,
    clean_false: u64,
    id_shifts: u64,
    failed_rows: usize,
    not_judged_rows: usize,
    rows: usize,
}

impl Pool {
    fn add(&mut self, report: &Value, eval: &Value) {
        let u = |v: &Value| v.as_u64().unwrap_or(0);
        self.flights += 1;
        self.emitters += u(&eval["emitters"]);
        self.inconclusive += u(&eval["inconclusive"]);
        self.tp += u(&eval["any_fault"]["true_positives"]);
        self.fp += u(&eval["any_fault"]["false_positives"]);
        self.fn_ += u(&eval["any_fault"]["false_negatives"]);
        self.clean_false += u(&eval["clean_row_false_alarms"]);
        self.id_shifts += u(&eval["id_shifts"]);
        self.failed_rows += eval["failed_rows"].as_array().map_or(0, Vec::len);
        for r in report["rows"].as_array().into_iter().flatten() {
            self.rows += 1;
            if r["verdict"] == "not_judgeable" {
                self.not_judged_rows += 1;
            }
        }
    }
}

/// The default suite's seed sweep of the scene families (issue 12): 5 seeds x
/// {clean, hadar-hot, spinner-cold} x {trellis, drift}, 14 ft rows, the flight
/// options cycled by seed position ([`sweep_options`]: one seed without a
/// clear run, one reversed, one two-row flight, both palettes and AGC kinds).
/// Seeds 651-655 lie in the development range (601-699) and were not used to
/// set any rule; the leave-one-family-out tables on seeds 801+ are in
/// `pipeline/README.md`.
///
/// Asserted (targets that hold on this sweep): every flight is inspected
/// (exit 0, no failed row: a row whose spray cannot be judged is
/// `not_judgeable`, never failed); a report row per truth row; a clean row
/// gets zero fault calls; emitter ids are never off by one; every
/// `not_judgeable` row has only `inconclusive` emitters.
///
/// NOT asserted, because they do not hold today (the pooled figures are
/// printed; see `pipeline/README.md`, "Transfer across scene families"):
/// any-fault F1 >= 0.95 on conclusive calls, the per-kind recalls, zone
/// accuracy >= 0.90 and inconclusive <= 5 % at effects >= 1x the noise.
#[test]
fn family_seed_sweep_holds_the_targets_that_hold() {
    let mut problems = Vec::new();
    let mut table = Vec::new();
    for family in FAMILIES {
        for scenario in ["clean", "hadar-hot", "spinner-cold"] {
            let mut pool = Pool::default();
            for (k, seed) in (651..=655u64).enumerate() {
                let tmp = tempfile::tempdir().expect("tempdir");
                let flight = tmp.path().join("flight");
                render(family, scenario, seed, 14.0, &flight, sweep_options(k));
                let (report, eval) = inspect_eval(&flight, &tmp.path().join("out"));
                let tag = format!("{family} {scenario} seed {seed}");
                let truth = read_json(&flight.join("truth.json"));
                if report["rows"].as_array().map(Vec::len) != truth["rows"].as_array().map(Vec::len)
                {
                    problems.push(format!("{tag}: report rows differ from the truth's"));
                }
                for r in report["rows"].as_array().into_iter().flatten() {
                    let judged = r["verdict"] != "not_judgeable";
                    let calls = r["emitters"].as_array().into_iter().flatten();
                    if !judged && calls.clone().any(|e| e["status"] != "inconclusive") {
                        problems.push(format!("{tag}: a not_judgeable row with calls"));
                    }
                }
                let before = (pool.clean_false, pool.id_shifts, pool.failed_rows);
                pool.add(&report, &eval);
                if (pool.clean_false, pool.id_shifts, pool.failed_rows) != before {
                    problems.push(format!(
                        "{tag}: clean-row false alarms {}, id shifts {}, failed rows {}",
                        pool.clean_false - before.0,
                        pool.id_shifts - before.1,
                        pool.failed_rows - before.2
                    ));
                }
            }
            let f1 = if pool.tp == 0 {
                f64::NAN
            } else {
                2.0 * pool.tp as f64 / (2 * pool.tp + pool.fp + pool.fn_) as f64
            };
            table.push(format!(
                "{family:8} {scenario:13} flights {} rows {} (not judged {}) F1 {f1:.2} \
                 (tp {} fp {} fn {}) inconclusive {}/{}",
                pool.flights,
                pool.rows,
                pool.not_judged_rows,
                pool.tp,
                pool.fp,
                pool.fn_,
                pool.inconclusive,
                pool.emitters
            ));
        }
    }
    println!("{}", table.join("\n"));
    assert!(problems.is_empty(), "{problems:#?}\n{}", table.join("\n"));
}
