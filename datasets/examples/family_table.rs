//! Aggregates a scene-family sweep (`scripts/family-sweep.sh`) into the
//! tables of `pipeline/README.md` ("Transfer across scene families").
//!
//! ```sh
//! cargo run -p orchard-datasets --example family_table -- SWEEP_DIR
//! ```
//!
//! `SWEEP_DIR/<family>/<scenario>/seed-<n>/` holds `flight/truth.json`,
//! `flight/family.json` (not for `orchard`), `options.txt`, `inspect.rc`,
//! `out/report.json` (inspected with `ORCHARD_RAW_SCORES=1`: raw scores) and
//! `eval.json` (`orchard eval --json`). Prints, per family and scenario
//! (pooled over seeds): any-fault F1 on conclusive calls, recall per fault
//! kind, zone accuracy, clean-row false alarms, inconclusive share (all
//! flights, and flights whose spray effect is at least 1x the pixel noise),
//! id shifts, failed rows and failed flights; the same per family and flight
//! options; then the leave-one-family-out reliability table.
//!
//! # Method
//! Counts are pooled, not averaged: F1 from the summed true positives,
//! false positives and false negatives of every flight of the cell; a
//! recall from the summed `correct` and `truth` of `per_status`; zone
//! accuracy from `zone_accuracy x true_positives` summed over flights. A
//! flight failed when it has no `eval.json` or a row of it failed (inspect
//! exit 3). The `orchard` family records no spray effect: its renders are
//! strong (counted as >= 1x).
//!
//! Reliability: for each family F, the calibration of
//! `pipeline/src/classify/calibrate.rs` is fitted on the calls of every other
//! family and applied to F's raw scores; F's calls are then binned by that
//! calibrated score and the bin's fraction right is printed (right = the truth
//! has exactly the called status; "any" = the truth agrees on faulty or not).
//! With `FIT_DIR=OTHER_SWEEP` the other families' calls are taken from that
//! sweep instead (fit on development seeds, score the held-out ones).
//! Two fits: the worst of the other families' own fits
//! (`Calibration::fit_worst_of`, what `orchard inspect` ships) and all their
//! calls pooled (`Calibration::fit`); and the raw scores for comparison.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

#[allow(dead_code)]
#[path = "../../pipeline/src/classify/calibrate.rs"]
mod calibrate;
#[path = "lofo/samples.rs"]
mod samples;

use calibrate::{Calibration, Sample};
use samples::Call;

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
    effect: Option<(f64, f64)>,
}

impl Cell {
    fn add(&mut self, c: &Cell) {
        self.flights += c.flights;
        self.failed_flights += c.failed_flights;
        self.tp += c.tp;
        self.fp += c.fp;
        self.fn_ += c.fn_;
        self.zone_ok += c.zone_ok;
        for (k, v) in &c.per {
            let e = self.per.entry(k).or_default();
            e.0 += v.0;
            e.1 += v.1;
        }
        self.clean_false += c.clean_false;
        self.inconclusive += c.inconclusive;
        self.emitters += c.emitters;
        self.strong_inconclusive += c.strong_inconclusive;
        self.strong_emitters += c.strong_emitters;
        self.id_shifts += c.id_shifts;
        self.failed_rows += c.failed_rows;
        if let Some((lo, hi)) = c.effect {
            self.add_effect(lo);
            self.add_effect(hi);
        }
    }

    fn add_effect(&mut self, e: f64) {
        self.effect = Some(match self.effect {
            None => (e, e),
            Some((lo, hi)) => (lo.min(e), hi.max(e)),
        });
    }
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

/// The flight's spray effect: its weakest row, in pixel-noise units (`None`: not recorded).
fn effect_of(dir: &Path) -> Option<f64> {
    let f = read_json(&dir.join("flight/family.json")).ok()?;
    let e = f["rows"]
        .as_array()?
        .iter()
        .filter_map(|r| r["effect_x_noise"].as_f64())
        .fold(f64::INFINITY, f64::min);
    e.is_finite().then_some(e)
}

/// Adds one flight's `eval.json` to the cell.
fn add_flight(cell: &mut Cell, dir: &Path) {
    cell.flights += 1;
    let Ok(ev) = read_json(&dir.join("eval.json")) else {
        cell.failed_flights += 1;
        return;
    };
    let effect = effect_of(dir);
    if let Some(e) = effect {
        cell.add_effect(e);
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
    if effect.is_none_or(|e| e >= 1.0) {
        cell.strong_inconclusive += inc;
        cell.strong_emitters += n;
    }
    cell.id_shifts += usize_at(&ev, "/id_shifts");
    let failed_rows = ev["failed_rows"].as_array().map_or(0, Vec::len);
    cell.failed_rows += failed_rows;
    if failed_rows > 0 {
        cell.failed_flights += 1;
    }
}

/// Score bins of the reliability table: `[lo, hi)`, the last one closed.
const BINS: [(f64, f64); 6] = [
    (0.0, 0.5),
    (0.5, 0.6),
    (0.6, 0.7),
    (0.7, 0.8),
    (0.8, 0.9),
    (0.9, 1.0),
];

fn bin_of(score: f64) -> usize {
    BINS.iter()
        .position(|&(lo, hi)| score >= lo && score < hi)
        .unwrap_or(BINS.len() - 1)
}

#[derive(Default, Clone, Copy)]
struct Bin {
    calls: usize,
    right: usize,
    right_any: usize,
}

impl Bin {
    fn add(&mut self, c: &Call) {
        self.calls += 1;
        self.right += usize::from(c.right);
        self.right_any += usize::from(c.right_any);
    }
}

/// By bin: fault calls and ok calls of the worst-family fit, fault calls of
/// the pooled fit, fault calls by raw score.
type Bins = ([Bin; 6], [Bin; 6], [Bin; 6], [Bin; 6]);

fn to_samples(calls: &[Call]) -> Vec<Sample> {
    calls
        .iter()
        .map(|c| Sample {
            status: c.status,
            raw: c.score,
            right: c.right,
        })
        .collect()
}

fn main() -> BoxResult<()> {
    let root = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: family_table SWEEP_DIR")?,
    );
    let flights = samples::flights(&root)?;
    let mut cells: BTreeMap<(String, String), Cell> = BTreeMap::new();
    let mut by_option: BTreeMap<(String, String), Cell> = BTreeMap::new();
    let mut family_calls: BTreeMap<String, Vec<Call>> = BTreeMap::new();
    for f in &flights {
        add_flight(
            cells
                .entry((f.family.clone(), f.scenario.clone()))
                .or_default(),
            &f.dir,
        );
        let opts = std::fs::read_to_string(f.dir.join("options.txt"))
            .map(|s| s.trim().to_string())
            .unwrap_or_default();
        let opts = if opts.is_empty() {
            "defaults".to_string()
        } else {
            opts
        };
        add_flight(
            by_option.entry((f.family.clone(), opts)).or_default(),
            &f.dir,
        );
        family_calls
            .entry(f.family.clone())
            .or_default()
            .extend(samples::calls(f));
    }

    println!(
        "| family | scenario | flights | effect (x noise) | any-fault F1 | recall plug | recall partial | recall gusher | zone acc. | clean-row false alarms | inconclusive | inconclusive (effect >= 1x) | id shifts | failed rows | failed flights |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut totals: BTreeMap<String, Cell> = BTreeMap::new();
    for ((family, scenario), c) in &cells {
        print_row(family, scenario, c);
        totals.entry(family.clone()).or_default().add(c);
    }
    for (family, t) in &totals {
        print_row(family, "**all**", t);
    }
    println!();
    println!("By flight options (all scenarios pooled):");
    println!();
    println!(
        "| family | options | flights | effect (x noise) | any-fault F1 | recall plug | recall partial | recall gusher | zone acc. | clean-row false alarms | inconclusive | inconclusive (effect >= 1x) | id shifts | failed rows | failed flights |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for ((family, opts), c) in &by_option {
        print_row(family, opts, c);
    }

    // Leave-one-family-out reliability: each family's calls scored by the two
    // calibrations fitted on the other families (pooled, and worst family);
    // with FIT_DIR, fitted on that sweep's other families instead (seeds that
    // were not used for anything else stay out of every fit).
    let fit_calls: BTreeMap<String, Vec<Call>> = match std::env::var_os("FIT_DIR") {
        Some(d) => {
            let mut m: BTreeMap<String, Vec<Call>> = BTreeMap::new();
            for f in &samples::flights(Path::new(&d))? {
                m.entry(f.family.clone())
                    .or_default()
                    .extend(samples::calls(f));
            }
            m
        }
        None => family_calls.clone(),
    };
    let mut table: BTreeMap<String, Bins> = BTreeMap::new();
    let mut pooled: Bins = Default::default();
    for (family, calls) in &family_calls {
        let groups: Vec<Vec<Sample>> = fit_calls
            .iter()
            .filter(|(f, _)| *f != family)
            .map(|(_, c)| to_samples(c))
            .collect();
        let all_others: Vec<Sample> = groups.iter().flatten().copied().collect();
        let pooled_fit = Calibration::fit(&all_others);
        let worst_fit = Calibration::fit_worst_of(&groups);
        let bins = table.entry(family.clone()).or_default();
        for c in calls {
            let (pw, pp) = (
                worst_fit.apply(c.status, c.score),
                pooled_fit.apply(c.status, c.score),
            );
            for b in [&mut *bins, &mut pooled] {
                if c.status.is_fault() {
                    b.0[bin_of(pw)].add(c);
                    b.2[bin_of(pp)].add(c);
                    b.3[bin_of(c.score)].add(c);
                } else {
                    b.1[bin_of(pw)].add(c);
                }
            }
        }
    }
    table.insert("**all, each left out**".to_string(), pooled);
    println!();
    println!(
        "Reliability, leave one family out: each family's calls binned by the score of the \
         calibration fitted on the other families (worst family: the shipped method; pooled: \
         all their calls as one set), and by their raw score (right = exact status; any = \
         faulty or not):"
    );
    println!();
    println!(
        "| left-out family | score bin | fault calls (worst-family fit) | right | right (any) | ok calls | ok right | fault calls (pooled fit) | right | fault calls (raw score) | right |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for (family, (fault, ok, pool, raw)) in &table {
        for (i, &(lo, hi)) in BINS.iter().enumerate() {
            let r = |b: &Bin| fmt_ratio(b.right as f64, b.calls as f64);
            println!(
                "| {family} | {lo:.1}-{hi:.1} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                fault[i].calls,
                r(&fault[i]),
                fmt_ratio(fault[i].right_any as f64, fault[i].calls as f64),
                ok[i].calls,
                r(&ok[i]),
                pool[i].calls,
                r(&pool[i]),
                raw[i].calls,
                r(&raw[i]),
            );
        }
    }
    let top = |b: &[Bin; 6]| {
        let t = b[BINS.len() - 1];
        format!(
            "{} of {} right ({})",
            t.right,
            t.calls,
            fmt_ratio(t.right as f64, t.calls as f64)
        )
    };
    println!();
    println!(
        "0.9-1.0 bin, all left-out families (target: right >= 0.90): fault calls, worst-family \
         fit {}; pooled fit {}; raw score {}; ok calls, worst-family fit {}",
        top(&pooled.0),
        top(&pooled.2),
        top(&pooled.3),
        top(&pooled.1),
    );
    Ok(())
}

fn print_row(family: &str, label: &str, c: &Cell) {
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
    let effect = c
        .effect
        .map_or("strong".to_string(), |(lo, hi)| format!("{lo:.1}-{hi:.1}"));
    println!(
        "| {family} | {label} | {} | {effect} | {f1} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
        c.flights,
        rec("plug"),
        rec("partial_plug"),
        rec("gusher"),
        fmt_ratio(c.zone_ok, c.tp as f64),
        c.clean_false,
        fmt_ratio(c.inconclusive as f64, c.emitters as f64),
        fmt_ratio(c.strong_inconclusive as f64, c.strong_emitters as f64),
        c.id_shifts,
        c.failed_rows,
        c.failed_flights,
    );
}
