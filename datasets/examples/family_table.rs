//! Aggregates a scene-family sweep (`scripts/family-sweep.sh`) into the
//! tables of `pipeline/README.md` ("Transfer across scene families").
//!
//! ```sh
//! cargo run --release -p orchard-datasets --example family_table -- SWEEP_DIR
//! ```
//!
//! `SWEEP_DIR/<family>/<scenario>/seed-<n>/` holds `flight/truth.json`,
//! `flight/family.json` (not for `orchard`), `out/report.json` and
//! `eval.json` (`orchard eval --json`). Prints, per family and scenario
//! (pooled over seeds): any-fault F1 on conclusive calls, recall per fault
//! kind, zone accuracy, clean-row false alarms, inconclusive share (all
//! flights, and flights whose spray effect is at least 1x the pixel noise),
//! id shifts and failed rows; then per family a reliability table: fault
//! calls by score bin against the fraction that were right.
//!
//! # Method
//! Counts are pooled, not averaged: F1 from the summed true positives,
//! false positives and false negatives of every flight of the cell; a
//! recall from the summed `correct` and `truth` of `per_status`; zone
//! accuracy from `zone_accuracy x true_positives` summed over flights. A
//! fault call is "right" in the reliability table when the truth emitter is
//! faulty (any fault) and, in the second column, has the called status.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use orchard_datasets::formats::{Report, Status, Truth};
use serde_json::Value;

type BoxResult<T> = Result<T, Box<dyn std::error::Error>>;

#[derive(Default)]
struct Cell {
    flights: usize,
    failed_flights: usize,
    tp: usize,
    fp: usize,
    fn_: usize,
    zone_ok: f64,
    per: BTreeMap<&'static str, (usize, usize)>,
    clean_false: usize,
    inconclusive: usize,
    emitters: usize,
    strong_inconclusive: usize,
    strong_emitters: usize,
    id_shifts: usize,
    failed_rows: usize,
    effect: (f64, f64),
}

#[derive(Default, Clone, Copy)]
struct Bin {
    calls: usize,
    right_any: usize,
    right_exact: usize,
}

fn read_json(path: &Path) -> BoxResult<Value> {
    Ok(serde_json::from_str(&std::fs::read_to_string(path)?)?)
}

fn usize_at(v: &Value, ptr: &str) -> usize {
    v.pointer(ptr).and_then(Value::as_u64).unwrap_or(0) as usize
}

fn fmt_ratio(num: f64, den: f64) -> String {
    if den > 0.0 {
        format!("{:.2}", num / den)
    } else {
        "-".to_string()
    }
}

fn dirs(path: &Path) -> BoxResult<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(path)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    v.sort();
    Ok(v)
}

fn main() -> BoxResult<()> {
    let root = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: family_table SWEEP_DIR")?,
    );
    let noise_cut = 1.0;
    let mut cells: BTreeMap<(String, String), Cell> = BTreeMap::new();
    let mut bins: BTreeMap<String, [Bin; 5]> = BTreeMap::new();
    for fam_dir in dirs(&root)? {
        let family = fam_dir
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for sc_dir in dirs(&fam_dir)? {
            let scenario = sc_dir
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            for seed_dir in dirs(&sc_dir)? {
                let cell = cells.entry((family.clone(), scenario.clone())).or_default();
                cell.flights += 1;
                let Ok(ev) = read_json(&seed_dir.join("eval.json")) else {
                    cell.failed_flights += 1;
                    continue;
                };
                // Spray effect of the flight: the weakest row (orchard: strong, not recorded).
                let effect = read_json(&seed_dir.join("flight/family.json"))
                    .ok()
                    .and_then(|f| {
                        f["rows"].as_array().map(|rows| {
                            rows.iter()
                                .filter_map(|r| r["effect_x_noise"].as_f64())
                                .fold(f64::MAX, f64::min)
                        })
                    })
                    .unwrap_or(f64::NAN);
                if effect.is_finite() {
                    cell.effect.0 = if cell.effect.0 == 0.0 {
                        effect
                    } else {
                        cell.effect.0.min(effect)
                    };
                    cell.effect.1 = cell.effect.1.max(effect);
                }
                let tp = usize_at(&ev, "/any_fault/true_positives");
                cell.tp += tp;
                cell.fp += usize_at(&ev, "/any_fault/false_positives");
                cell.fn_ += usize_at(&ev, "/any_fault/false_negatives");
                cell.zone_ok += ev["zone_accuracy"].as_f64().unwrap_or(0.0) * tp as f64;
                for s in ev["per_status"].as_array().into_iter().flatten() {
                    let key = match s["status"].as_str() {
                        Some("plug") => "plug",
                        Some("partial_plug") => "partial_plug",
                        Some("gusher") => "gusher",
                        _ => continue,
                    };
                    let e = cell.per.entry(key).or_default();
                    e.0 += usize_at(s, "/correct");
                    e.1 += usize_at(s, "/truth");
                }
                cell.clean_false += usize_at(&ev, "/clean_row_false_alarms");
                let inc = usize_at(&ev, "/inconclusive");
                let n = usize_at(&ev, "/emitters");
                cell.inconclusive += inc;
                cell.emitters += n;
                if effect.is_nan() || effect >= noise_cut {
                    cell.strong_inconclusive += inc;
                    cell.strong_emitters += n;
                }
                cell.id_shifts += usize_at(&ev, "/id_shifts");
                cell.failed_rows += ev["failed_rows"].as_array().map_or(0, Vec::len);
                // Reliability: every fault call with its score.
                let (Ok(truth), Ok(report)) = (
                    Truth::load(&seed_dir.join("flight/truth.json")),
                    Report::load(&seed_dir.join("out/report.json")),
                ) else {
                    continue;
                };
                let fam_bins = bins.entry(family.clone()).or_default();
                for row in &report.rows {
                    let Some(trow) = truth.rows.iter().find(|t| t.id == row.id) else {
                        continue;
                    };
                    for e in row.emitters.iter().filter(|e| e.status.is_fault()) {
                        let score = e.score;
                        if score < 0.5 {
                            continue;
                        }
                        let b = (((score - 0.5) * 10.0).floor() as usize).min(4);
                        let t = trow.emitters.iter().find(|t| t.id == e.id);
                        let t_status = t.map_or(Status::Ok, |t| t.status);
                        fam_bins[b].calls += 1;
                        fam_bins[b].right_any += usize::from(t_status.is_fault());
                        fam_bins[b].right_exact += usize::from(t_status == e.status);
                    }
                }
            }
        }
    }

    println!(
        "| family | scenario | flights | effect (x noise) | any-fault F1 | recall plug | recall partial | recall gusher | zone acc. | clean-row false alarms | inconclusive | inconclusive (effect >= 1x) | id shifts | failed |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut totals: BTreeMap<String, Cell> = BTreeMap::new();
    for ((family, scenario), c) in &cells {
        print_row(family, scenario, c);
        let t = totals.entry(family.clone()).or_default();
        t.flights += c.flights;
        t.failed_flights += c.failed_flights;
        t.tp += c.tp;
        t.fp += c.fp;
        t.fn_ += c.fn_;
        t.zone_ok += c.zone_ok;
        for (k, v) in &c.per {
            let e = t.per.entry(k).or_default();
            e.0 += v.0;
            e.1 += v.1;
        }
        t.clean_false += c.clean_false;
        t.inconclusive += c.inconclusive;
        t.emitters += c.emitters;
        t.strong_inconclusive += c.strong_inconclusive;
        t.strong_emitters += c.strong_emitters;
        t.id_shifts += c.id_shifts;
        t.failed_rows += c.failed_rows;
        if c.effect.1 > 0.0 {
            t.effect.0 = if t.effect.0 == 0.0 {
                c.effect.0
            } else {
                t.effect.0.min(c.effect.0)
            };
            t.effect.1 = t.effect.1.max(c.effect.1);
        }
    }
    for (family, t) in &totals {
        print_row(family, "**all**", t);
    }
    println!();
    println!("Reliability of fault calls (score bin vs fraction right), per family:");
    println!();
    println!("| family | bin | calls | right (any fault) | right (exact status) |");
    println!("|---|---|---|---|---|");
    for (family, b) in &bins {
        for (i, bin) in b.iter().enumerate() {
            let lo = 0.5 + 0.1 * i as f64;
            println!(
                "| {family} | {lo:.1}-{:.1} | {} | {} | {} |",
                lo + 0.1,
                bin.calls,
                fmt_ratio(bin.right_any as f64, bin.calls as f64),
                fmt_ratio(bin.right_exact as f64, bin.calls as f64)
            );
        }
    }
    Ok(())
}

fn print_row(family: &str, scenario: &str, c: &Cell) {
    let p = c.tp as f64 / ((c.tp + c.fp) as f64).max(1.0);
    let r = c.tp as f64 / ((c.tp + c.fn_) as f64).max(1.0);
    let f1 = if c.tp + c.fn_ == 0 && c.fp == 0 {
        "-".to_string()
    } else if p + r > 0.0 {
        format!("{:.2}", 2.0 * p * r / (p + r))
    } else {
        "0.00".to_string()
    };
    let rec = |k: &str| {
        c.per.get(k).map_or("-".to_string(), |(ok, n)| {
            if *n == 0 {
                "-".to_string()
            } else {
                format!("{:.2} ({ok}/{n})", *ok as f64 / *n as f64)
            }
        })
    };
    let effect = if c.effect.1 > 0.0 {
        format!("{:.1}-{:.1}", c.effect.0, c.effect.1)
    } else {
        "strong".to_string()
    };
    println!(
        "| {family} | {scenario} | {}{} | {effect} | {f1} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
        c.flights,
        if c.failed_flights > 0 {
            format!(" ({} no eval)", c.failed_flights)
        } else {
            String::new()
        },
        rec("plug"),
        rec("partial_plug"),
        rec("gusher"),
        fmt_ratio(c.zone_ok, c.tp as f64),
        c.clean_false,
        fmt_ratio(c.inconclusive as f64, c.emitters as f64),
        fmt_ratio(c.strong_inconclusive as f64, c.strong_emitters as f64),
        c.id_shifts,
        c.failed_rows
    );
}
