//! Scoring a fault report against a dataset's ground truth (`orchard eval`).
//!
//! Emitters are matched by row id and emitter id. The figures are the ones the
//! accuracy targets of the classifier are stated in: any-fault F1, per-status
//! recall, zone accuracy on detected faults, false alarms on rows whose truth
//! has no fault, and emitter id shifts (a report whose id at a position is not
//! the truth's id there).
//!
//! Only conclusive calls are scored: an emitter the report calls
//! `inconclusive` (every emitter of a `not_judgeable` row is) is left out of
//! the F1, the per-status recalls, the zone accuracy and the clean-row false
//! alarms, and counted in [`Evaluation::inconclusive`] and
//! [`Evaluation::inconclusive_share`] instead. An emitter missing from the
//! report (a failed row) is not a call either, but it is a fault the grower
//! was not told about: it counts as reported ok (a false negative when it is
//! faulty), and the row is listed in [`Evaluation::failed_rows`]. With no
//! fault among the conclusive calls and none in their truth, precision,
//! recall and F1 read 1 in the figures and "n/a" in the text.
//!
//! # Example
//! ```
//! use orchard_formats::{Report, Truth};
//! use orchard_datasets::eval::evaluate;
//! let truth: Truth = serde_json::from_str(r#"{"tool": "t", "scenario": "s", "seed": 1,
//!   "spray_polarity": "cooling", "frames": [],
//!   "rows": [{"id": "A", "emitter": "hadar-7110", "standoff_ft": 20.0,
//!     "runs": {"baseline": {"frames": []}, "inspection": {"frames": []}},
//!     "emitters": [{"id": "A1", "position_ft": 3.0, "status": "plug", "zone": "upper"},
//!                  {"id": "A2", "position_ft": 9.0, "status": "ok", "zone": null}]}]}"#)?;
//! let report: Report = serde_json::from_str(r#"{"tool": "t", "manifest": "f.toml",
//!   "spray_polarity": "cooling", "rows": [{"id": "A", "panorama": null, "warnings": [],
//!     "emitters": [{"id": "A1", "position_ft": 3.0, "status": "plug", "zone": "upper", "score": 0.9},
//!                  {"id": "A2", "position_ft": 9.0, "status": "ok", "zone": null, "score": 0.1}]}]}"#)?;
//! let e = evaluate(&truth, &report);
//! assert_eq!(e.any_fault.f1, 1.0);
//! assert_eq!(e.zone_accuracy, Some(1.0));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::collections::HashMap;

use orchard_formats::{Report, SprayPolarity, Status, Truth};
use serde::Serialize;

/// Two row positions closer than this are the same emitter, feet.
const SAME_POSITION_FT: f64 = 1e-6;

/// Precision, recall and F1 of "is this emitter faulty at all".
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Detection {
    /// Truly faulty emitters reported faulty (any fault status).
    pub true_positives: usize,
    /// Working emitters reported faulty.
    pub false_positives: usize,
    /// Faulty emitters reported ok (or missing from the report).
    pub false_negatives: usize,
    /// `tp / (tp + fp)`; 1 when nothing was reported faulty.
    pub precision: f64,
    /// `tp / (tp + fn)`; 1 when nothing is faulty.
    pub recall: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
}

/// Recall of one fault status: truly `status` emitters reported with exactly that status.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatusRecall {
    /// The status (`"plug"`, `"partial_plug"`, `"gusher"`).
    pub status: Status,
    /// Emitters with this true status.
    pub truth: usize,
    /// Of those, reported with the same status.
    pub correct: usize,
    /// Of those, reported with any fault status.
    pub detected: usize,
    /// `correct / truth`; `None` when the truth has none.
    pub recall: Option<f64>,
}

/// Everything `orchard eval` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Scenario name from the truth.
    pub scenario: String,
    /// Seed from the truth.
    pub seed: u64,
    /// Emitters in the truth.
    pub emitters: usize,
    /// Any-fault detection figures.
    pub any_fault: Detection,
    /// Per fault status, in the order plug, partial plug, gusher.
    pub per_status: Vec<StatusRecall>,
    /// Fraction of true positives whose zone is right; `None` without true positives.
    pub zone_accuracy: Option<f64>,
    /// Faults reported on rows whose truth has no fault.
    pub clean_row_false_alarms: usize,
    /// Truth emitters the report lists under another id at that position, lists
    /// out of order, or does not list at all (rows that failed excepted).
    pub id_shifts: usize,
    /// Truth rows the report has no emitters for (failed or missing rows).
    pub failed_rows: Vec<String>,
    /// Report rows the truth does not have (a mismatched report or truth).
    pub unknown_report_rows: Vec<String>,
    /// Truth emitters the report calls `inconclusive` (left out of every other figure).
    pub inconclusive: usize,
    /// `inconclusive / emitters` (0 when there are no emitters).
    pub inconclusive_share: f64,
    /// Whether the report's spray polarity is the truth's.
    pub polarity_correct: bool,
    /// The report's polarity.
    pub reported_polarity: SprayPolarity,
    /// The true polarity.
    pub true_polarity: SprayPolarity,
}

fn ratio(num: usize, den: usize) -> Option<f64> {
    (den > 0).then(|| num as f64 / den as f64)
}

/// Scores `report` against `truth` (see the module docs for the matching rules).
pub fn evaluate(truth: &Truth, report: &Report) -> Evaluation {
    let rows_by_id: HashMap<&str, _> = report.rows.iter().map(|r| (r.id.as_str(), r)).collect();
    let (mut tp, mut fp, mut fn_) = (0usize, 0usize, 0usize);
    let mut zone_ok = 0usize;
    let mut per: HashMap<Status, (usize, usize, usize)> = HashMap::new();
    let mut clean_false = 0usize;
    let mut shifts = 0usize;
    let mut failed = Vec::new();
    let mut n_emitters = 0usize;
    let mut inconclusive = 0usize;
    let truth_ids: std::collections::HashSet<&str> =
        truth.rows.iter().map(|r| r.id.as_str()).collect();
    let unknown_report_rows: Vec<String> = report
        .rows
        .iter()
        .filter(|r| !truth_ids.contains(r.id.as_str()))
        .map(|r| r.id.clone())
        .collect();

    for trow in &truth.rows {
        n_emitters += trow.emitters.len();
        let rrow = rows_by_id.get(trow.id.as_str());
        let rems = rrow.map(|r| r.emitters.as_slice()).unwrap_or(&[]);
        if rems.is_empty() {
            failed.push(trow.id.clone());
        } else {
            // Id shifts: the report must list the truth's ids, at the truth's positions, in order.
            for (i, te) in trow.emitters.iter().enumerate() {
                let same = rems.get(i).is_some_and(|re| {
                    re.id == te.id && (re.position_ft - te.position_ft).abs() < SAME_POSITION_FT
                });
                if !same {
                    shifts += 1;
                }
            }
            shifts += rems.len().saturating_sub(trow.emitters.len());
        }
        let by_id: HashMap<&str, _> = rems.iter().map(|e| (e.id.as_str(), e)).collect();
        let row_is_clean = trow.emitters.iter().all(|e| e.status == Status::Ok);
        for te in &trow.emitters {
            let reported = by_id.get(te.id.as_str());
            let r_status = reported.map(|e| e.status).unwrap_or(Status::Ok);
            if r_status == Status::Inconclusive {
                // Neither a fault call nor an all-clear: scored separately.
                inconclusive += 1;
                continue;
            }
            let t_fault = te.status.is_fault();
            let r_fault = r_status.is_fault();
            match (t_fault, r_fault) {
                (true, true) => {
                    tp += 1;
                    if reported.and_then(|e| e.zone) == te.zone {
                        zone_ok += 1;
                    }
                }
                (false, true) => {
                    fp += 1;
                    if row_is_clean {
                        clean_false += 1;
                    }
                }
                (true, false) => fn_ += 1,
                (false, false) => {}
            }
            if t_fault {
                let entry = per.entry(te.status).or_default();
                entry.0 += 1;
                if r_status == te.status {
                    entry.1 += 1;
                }
                if r_fault {
                    entry.2 += 1;
                }
            }
        }
    }
    let precision = ratio(tp, tp + fp).unwrap_or(1.0);
    let recall = ratio(tp, tp + fn_).unwrap_or(1.0);
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    let per_status = [Status::Plug, Status::PartialPlug, Status::Gusher]
        .into_iter()
        .map(|s| {
            let (n, c, d) = per.get(&s).copied().unwrap_or_default();
            StatusRecall {
                status: s,
                truth: n,
                correct: c,
                detected: d,
                recall: ratio(c, n),
            }
        })
        .collect();
    Evaluation {
        scenario: truth.scenario.clone(),
        seed: truth.seed,
        emitters: n_emitters,
        any_fault: Detection {
            true_positives: tp,
            false_positives: fp,
            false_negatives: fn_,
            precision,
            recall,
            f1,
        },
        per_status,
        zone_accuracy: ratio(zone_ok, tp),
        clean_row_false_alarms: clean_false,
        id_shifts: shifts,
        failed_rows: failed,
        unknown_report_rows,
        inconclusive,
        inconclusive_share: ratio(inconclusive, n_emitters).unwrap_or(0.0),
        polarity_correct: report.spray_polarity == truth.spray_polarity,
        reported_polarity: report.spray_polarity,
        true_polarity: truth.spray_polarity,
    }
}

impl Evaluation {
    /// Combines the evaluations of several flights into one, as if they were one flight.
    ///
    /// Returns `None` for an empty slice.
    pub fn pooled(all: &[Evaluation]) -> Option<Evaluation> {
        let first = all.first()?;
        let (mut tp, mut fp, mut fn_, mut zone_ok) = (0usize, 0usize, 0usize, 0.0f64);
        let mut per = [(0usize, 0usize, 0usize); 3];
        let mut out = first.clone();
        out.scenario = "pooled".into();
        out.emitters = 0;
        out.clean_row_false_alarms = 0;
        out.id_shifts = 0;
        out.failed_rows.clear();
        out.unknown_report_rows.clear();
        out.inconclusive = 0;
        out.polarity_correct = true;
        for e in all {
            tp += e.any_fault.true_positives;
            fp += e.any_fault.false_positives;
            fn_ += e.any_fault.false_negatives;
            zone_ok += e.zone_accuracy.unwrap_or(0.0) * e.any_fault.true_positives as f64;
            for (acc, s) in per.iter_mut().zip(&e.per_status) {
                acc.0 += s.truth;
                acc.1 += s.correct;
                acc.2 += s.detected;
            }
            out.emitters += e.emitters;
            out.clean_row_false_alarms += e.clean_row_false_alarms;
            out.id_shifts += e.id_shifts;
            out.inconclusive += e.inconclusive;
            out.unknown_report_rows
                .extend(e.unknown_report_rows.iter().cloned());
            out.failed_rows.extend(
                e.failed_rows
                    .iter()
                    .map(|r| format!("{}/{}:{r}", e.scenario, e.seed)),
            );
            out.polarity_correct &= e.polarity_correct;
        }
        let precision = ratio(tp, tp + fp).unwrap_or(1.0);
        let recall = ratio(tp, tp + fn_).unwrap_or(1.0);
        let f1 = if precision + recall > 0.0 {
            2.0 * precision * recall / (precision + recall)
        } else {
            0.0
        };
        out.any_fault = Detection {
            true_positives: tp,
            false_positives: fp,
            false_negatives: fn_,
            precision,
            recall,
            f1,
        };
        for (s, acc) in out.per_status.iter_mut().zip(per) {
            s.truth = acc.0;
            s.correct = acc.1;
            s.detected = acc.2;
            s.recall = ratio(acc.1, acc.0);
        }
        out.zone_accuracy = (tp > 0).then(|| zone_ok.round() / tp as f64);
        out.inconclusive_share = ratio(out.inconclusive, out.emitters).unwrap_or(0.0);
        Some(out)
    }

    /// A short human-readable summary, one figure per line.
    pub fn to_text(&self) -> String {
        let pct = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{:.1} %", v * 100.0));
        let d = &self.any_fault;
        let mut s = format!(
            "scenario {} seed {}: {} emitters\n",
            self.scenario, self.seed, self.emitters
        );
        if d.true_positives + d.false_positives + d.false_negatives == 0 {
            s += "any-fault F1      n/a  (no fault among the conclusive calls or their truth)\n";
        } else {
            s += &format!(
                "any-fault F1      {:.3}  (precision {:.3}, recall {:.3}; tp {}, fp {}, fn {}; \
                 conclusive calls only)\n",
                d.f1, d.precision, d.recall, d.true_positives, d.false_positives, d.false_negatives,
            );
        }
        for r in &self.per_status {
            s += &format!(
                "{:<17} {}  ({} of {} exact, {} detected as a fault)\n",
                format!("{} recall", r.status.as_str()),
                pct(r.recall),
                r.correct,
                r.truth,
                r.detected
            );
        }
        s += &format!("zone accuracy     {}\n", pct(self.zone_accuracy));
        s += &format!("clean-row alarms  {}\n", self.clean_row_false_alarms);
        s += &format!("id shifts         {}\n", self.id_shifts);
        s += &format!(
            "inconclusive      {} ({:.1} % of emitters; not scored)\n",
            self.inconclusive,
            self.inconclusive_share * 100.0
        );
        s += &format!(
            "spray polarity    {} (truth {}){}\n",
            polarity_name(self.reported_polarity),
            polarity_name(self.true_polarity),
            if self.polarity_correct { "" } else { "  WRONG" }
        );
        if !self.failed_rows.is_empty() {
            s += &format!("failed rows       {}\n", self.failed_rows.join(", "));
        }
        s
    }

    /// What the figures leave out and a reader should know (for stderr):
    /// report rows absent from the truth, which are not scored.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if !self.unknown_report_rows.is_empty() {
            w.push(format!(
                "report rows not in the truth (not scored): {}",
                self.unknown_report_rows.join(", ")
            ));
        }
        w
    }
}

/// `"cooling"` or `"warming"` (kept for callers; the same as [`SprayPolarity::as_str`]).
pub fn polarity_name(p: SprayPolarity) -> &'static str {
    p.as_str()
}

#[cfg(test)]
mod tests {
    use super::*;
    use orchard_formats::{
        EmitterKind, EmitterReport, ReportRow, RunTruth, Runs, TruthEmitter, TruthRow, Zone,
    };

    fn truth(statuses: &[(Status, Option<Zone>)]) -> Truth {
        Truth {
            tool: "t".into(),
            scenario: "unit".into(),
            family: None,
            seed: 7,
            spray_polarity: SprayPolarity::Cooling,
            frames: vec![],
            geo: None,
            rows: vec![TruthRow {
                id: "A".into(),
                emitter: EmitterKind::Hadar7110,
                standoff_ft: 20.0,
                runs: Runs {
                    clear: None,
                    baseline: RunTruth {
                        video: None,
                        frames: vec![],
                    },
                    inspection: RunTruth {
                        video: None,
                        frames: vec![],
                    },
                },
                emitters: statuses
                    .iter()
                    .enumerate()
                    .map(|(i, &(status, zone))| TruthEmitter {
                        id: format!("A{}", i + 1),
                        position_ft: 3.0 + 6.0 * i as f64,
                        status,
                        zone,
                        score: None,
                        flow_fraction: None,
                        lat_deg: None,
                        lon_deg: None,
                    })
                    .collect(),
            }],
        }
    }

    fn report(statuses: &[(Status, Option<Zone>)]) -> Report {
        Report {
            tool: "t".into(),
            manifest: "f.toml".into(),
            spray_polarity: SprayPolarity::Cooling,
            rows: vec![ReportRow {
                emitters: statuses
                    .iter()
                    .enumerate()
                    .map(|(i, &(status, zone))| {
                        EmitterReport::new(
                            &format!("A{}", i + 1),
                            3.0 + 6.0 * i as f64,
                            status,
                            zone,
                            0.5,
                            None,
                        )
                    })
                    .collect(),
                warnings: vec![],
                ..ReportRow::failed("A", String::new())
            }],
            flown_at: None,
            weather: None,
        }
    }

    const OK: (Status, Option<Zone>) = (Status::Ok, None);
    const PLUG_U: (Status, Option<Zone>) = (Status::Plug, Some(Zone::Upper));
    const PLUG_L: (Status, Option<Zone>) = (Status::Plug, Some(Zone::Lower));
    const PART_W: (Status, Option<Zone>) = (Status::PartialPlug, Some(Zone::Whole));
    const GUSH_L: (Status, Option<Zone>) = (Status::Gusher, Some(Zone::Lower));

    #[test]
    fn counts_match_a_hand_worked_case() {
        // truth: plug, ok, partial, gusher, ok ; report: plug(wrong zone), plug, ok, gusher, ok
        let t = truth(&[PLUG_U, OK, PART_W, GUSH_L, OK]);
        let r = report(&[PLUG_L, PLUG_U, OK, GUSH_L, OK]);
        let e = evaluate(&t, &r);
        assert_eq!(e.any_fault.true_positives, 2);
        assert_eq!(e.any_fault.false_positives, 1);
        assert_eq!(e.any_fault.false_negatives, 1);
        approx::assert_relative_eq!(e.any_fault.precision, 2.0 / 3.0);
        approx::assert_relative_eq!(e.any_fault.f1, 2.0 / 3.0);
        assert_eq!(e.per_status[0].recall, Some(1.0));
        assert_eq!(e.per_status[1].recall, Some(0.0));
        assert_eq!(e.per_status[2].recall, Some(1.0));
        assert_eq!(e.zone_accuracy, Some(0.5));
        assert_eq!(e.clean_row_false_alarms, 0);
        assert_eq!(e.id_shifts, 0);
    }

    #[test]
    fn clean_rows_and_shifts_are_counted() {
        let t = truth(&[OK, OK, OK]);
        let mut r = report(&[OK, PLUG_U, OK]);
        let e = evaluate(&t, &r);
        assert_eq!(e.clean_row_false_alarms, 1);
        assert_eq!(e.any_fault.f1, 0.0);
        r.rows[0].emitters[0].id = "A2".into();
        r.rows[0].emitters[1].id = "A1".into();
        assert_eq!(evaluate(&t, &r).id_shifts, 2);
        r.rows[0].emitters.clear();
        let e = evaluate(&t, &r);
        assert_eq!(e.failed_rows, vec!["A".to_string()]);
        assert_eq!(e.id_shifts, 0);
    }

    #[test]
    fn inconclusive_calls_are_not_scored() {
        const INC: (Status, Option<Zone>) = (Status::Inconclusive, None);
        // truth: plug, ok, ok ; report: inconclusive, plug (false alarm), inconclusive.
        let t = truth(&[PLUG_U, OK, OK]);
        let e = evaluate(&t, &report(&[INC, PLUG_U, INC]));
        assert_eq!(e.inconclusive, 2);
        approx::assert_relative_eq!(e.inconclusive_share, 2.0 / 3.0);
        assert_eq!(e.any_fault.true_positives, 0);
        assert_eq!(e.any_fault.false_positives, 1);
        // The abstained plug is neither found nor missed.
        assert_eq!(e.any_fault.false_negatives, 0);
        assert_eq!(e.per_status[0].truth, 0);
        assert_eq!(e.zone_accuracy, None);
        // A clean row judged nowhere: no false alarm, F1 undefined ("n/a").
        let t = truth(&[OK, OK]);
        let e = evaluate(&t, &report(&[INC, INC]));
        assert_eq!(e.clean_row_false_alarms, 0);
        assert_eq!(e.inconclusive, 2);
        assert!(
            e.to_text().contains("any-fault F1      n/a"),
            "{}",
            e.to_text()
        );
        assert!(
            e.to_text()
                .contains("inconclusive      2 (100.0 % of emitters")
        );
        // A failed row (no emitters reported) counts its faults as missed.
        let t = truth(&[PLUG_U, OK]);
        let mut r = report(&[OK, OK]);
        r.rows[0].emitters.clear();
        let e = evaluate(&t, &r);
        assert_eq!(e.any_fault.false_negatives, 1);
        assert_eq!(e.inconclusive, 0);
        assert_eq!(e.failed_rows, vec!["A".to_string()]);
    }

    #[test]
    fn pooling_two_flights_adds_counts() {
        let t = truth(&[PLUG_U, OK]);
        let a = evaluate(&t, &report(&[PLUG_U, OK]));
        let b = evaluate(&t, &report(&[OK, OK]));
        let p = Evaluation::pooled(&[a, b]).expect("non-empty");
        assert_eq!(p.any_fault.true_positives, 1);
        assert_eq!(p.any_fault.false_negatives, 1);
        assert_eq!(p.per_status[0].recall, Some(0.5));
        assert_eq!(p.zone_accuracy, Some(1.0));
        assert_eq!(p.emitters, 4);
    }
}
