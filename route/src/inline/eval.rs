//! Scoring alarms against the simulation's truth.

use std::collections::HashMap;

use crate::inline::detect::{Alarm, Status};
use crate::inline::sim::{Fault, SectionTruth};

/// Counts behind the detector's figures; add several runs with [`Scores::add`].
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Scores {
    /// Sections with one plugged emitter.
    pub plugs: usize,
    /// ... reported `low_flow`.
    pub plugs_found: usize,
    /// Sections with a gusher.
    pub gushers: usize,
    /// ... reported `high_flow`.
    pub gushers_found: usize,
    /// Sections with a dead transmitter.
    pub dead: usize,
    /// ... reported `no_signal`.
    pub dead_found: usize,
    /// Healthy sections.
    pub healthy: usize,
    /// ... reported anything but `ok`.
    pub false_alarms: usize,
    /// Truth sections with no alarm line at all.
    pub missing: usize,
}

impl Scores {
    /// Adds another run's counts.
    pub fn add(&mut self, o: &Scores) {
        self.plugs += o.plugs;
        self.plugs_found += o.plugs_found;
        self.gushers += o.gushers;
        self.gushers_found += o.gushers_found;
        self.dead += o.dead;
        self.dead_found += o.dead_found;
        self.healthy += o.healthy;
        self.false_alarms += o.false_alarms;
        self.missing += o.missing;
    }
    /// Recall of plugged sections (1 when there are none).
    pub fn plug_recall(&self) -> f64 {
        ratio(self.plugs_found, self.plugs, 1.0)
    }
    /// Recall of gusher sections (1 when there are none).
    pub fn gusher_recall(&self) -> f64 {
        ratio(self.gushers_found, self.gushers, 1.0)
    }
    /// Fraction of healthy sections flagged (0 when there are none).
    pub fn false_alarm_rate(&self) -> f64 {
        ratio(self.false_alarms, self.healthy, 0.0)
    }
}

fn ratio(a: usize, b: usize, empty: f64) -> f64 {
    if b == 0 { empty } else { a as f64 / b as f64 }
}

/// Scores `alarms` against `truth`.
pub fn evaluate(alarms: &[Alarm], truth: &[SectionTruth]) -> Scores {
    let by: HashMap<(&str, u32), Status> = alarms
        .iter()
        .map(|a| ((a.row.as_str(), a.section), a.status))
        .collect();
    let mut s = Scores::default();
    for t in truth {
        let Some(&st) = by.get(&(t.row.as_str(), t.section)) else {
            s.missing += 1;
            continue;
        };
        match t.fault {
            Fault::Plug => {
                s.plugs += 1;
                s.plugs_found += usize::from(st == Status::LowFlow);
            }
            Fault::Gusher => {
                s.gushers += 1;
                s.gushers_found += usize::from(st == Status::HighFlow);
            }
            Fault::DeadSensor => {
                s.dead += 1;
                s.dead_found += usize::from(st == Status::NoSignal);
            }
            Fault::None => {
                s.healthy += 1;
                s.false_alarms += usize::from(st != Status::Ok);
            }
        }
    }
    s
}
