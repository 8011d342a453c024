//! Reading a scene-family sweep (`scripts/family-sweep.sh`): its flight
//! folders and every conclusive call with its raw score and outcome (shared
//! by the `family_table` and `calibrate` examples).

use std::path::{Path, PathBuf};

use orchard_datasets::formats::{Report, Status, Truth};

/// One flight folder `SWEEP/<family>/<scenario>/seed-<n>/`.
pub struct Flight {
    /// Scene family (the folder name).
    pub family: String,
    /// Scenario (the folder name).
    pub scenario: String,
    /// The seed folder.
    pub dir: PathBuf,
}

/// One conclusive call of a sweep, scored against the truth.
#[derive(Clone, Copy)]
pub struct Call {
    /// The call.
    pub status: Status,
    /// The report's score (raw when the sweep ran with `ORCHARD_RAW_SCORES=1`).
    pub score: f64,
    /// The truth has exactly this status.
    pub right: bool,
    /// The truth agrees on "faulty or not".
    pub right_any: bool,
}

fn dirs(path: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(path)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    v.sort();
    Ok(v)
}

fn name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Every flight folder of the sweep, in family, scenario, seed order.
pub fn flights(root: &Path) -> std::io::Result<Vec<Flight>> {
    let mut out = Vec::new();
    for fam in dirs(root)? {
        for sc in dirs(&fam)? {
            for seed in dirs(&sc)? {
                if !name(&seed).starts_with("seed-") {
                    continue;
                }
                out.push(Flight {
                    family: name(&fam),
                    scenario: name(&sc),
                    dir: seed,
                });
            }
        }
    }
    Ok(out)
}

/// The conclusive calls of one flight (none when its report or truth is missing).
pub fn calls(flight: &Flight) -> Vec<Call> {
    let (Ok(truth), Ok(report)) = (
        Truth::load(&flight.dir.join("flight/truth.json")),
        Report::load(&flight.dir.join("out/report.json")),
    ) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for row in &report.rows {
        let Some(trow) = truth.rows.iter().find(|t| t.id == row.id) else {
            continue;
        };
        for e in row
            .emitters
            .iter()
            .filter(|e| e.status != Status::Inconclusive)
        {
            let Some(t) = trow.emitters.iter().find(|t| t.id == e.id) else {
                continue;
            };
            out.push(Call {
                status: e.status,
                score: e.score,
                right: t.status == e.status,
                right_any: t.status.is_fault() == e.status.is_fault(),
            });
        }
    }
    out
}
