//! The built-in scenarios: which emitters, what weather, which faults.
//!
//! `hadar-hot` and `spinner-cold` are the two experiments of the source study
//! (thesis section 5.3.2: Tables 5.4-5.7); the others vary them.
//!
//! ```
//! use orchard_datasets::scenario::Scenario;
//! use orchard_datasets::formats::{Status, Zone};
//! let s = Scenario::by_name("hadar-hot")?;
//! let faults = s.faults(3, 13);
//! assert_eq!(faults.len(), 5);
//! assert_eq!((faults[2].index, faults[2].status, faults[2].zone), (6, Status::Plug, Zone::Whole)); // A7
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Error;
use crate::formats::{EmitterKind, Status, Zone};

/// The weather of a flight day: temperatures vary within these ranges between runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Day {
    /// Air temperature range, degrees F.
    pub air_temp_f: (f64, f64),
    /// Spray water temperature range, degrees F.
    pub water_temp_f: (f64, f64),
    /// Whether the sun is out (sun/shade contrast on the canopy).
    pub sunny: bool,
}

impl Day {
    /// Experiment 1 (Table 5.4): a hot windy day, water colder than the air.
    pub const HOT: Day = Day {
        air_temp_f: (76.0, 80.0),
        water_temp_f: (65.0, 67.0),
        sunny: true,
    };
    /// Experiment 2 (Table 5.6): a cold still day, water warmer than the air.
    pub const COLD: Day = Day {
        air_temp_f: (48.8, 49.2),
        water_temp_f: (54.8, 55.2),
        sunny: false,
    };

    /// The middle of the air range, degrees F.
    pub fn air_mid_f(&self) -> f64 {
        0.5 * (self.air_temp_f.0 + self.air_temp_f.1)
    }

    /// The middle of the water range, degrees F.
    pub fn water_mid_f(&self) -> f64 {
        0.5 * (self.water_temp_f.0 + self.water_temp_f.1)
    }
}

/// One fault of a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// Index of the emitter unit (manifold or Spinner) along the row, from 0.
    pub index: usize,
    /// Fault type.
    pub status: Status,
    /// Where on the unit.
    pub zone: Zone,
    /// Fraction of the nominal flow the faulty nozzle(s) deliver: 0 for a plug,
    /// 0.3-0.7 for a partial plug, above 1 for a gusher.
    pub flow_fraction: f64,
}

/// Range of the delivered flow fraction of a partial plug (the "30-70 %" of the issue).
pub const PARTIAL_PLUG_FLOW: (f64, f64) = (0.35, 0.65);
/// Flow of a broken Hadar nozzle relative to nominal (open orifice).
pub const HADAR_GUSHER_FLOW: f64 = 3.0;
/// Flow of a broken Spinner relative to nominal.
pub const SPINNER_GUSHER_FLOW: f64 = 2.2;

#[derive(Debug, Clone, PartialEq)]
enum FaultPlan {
    /// Fixed faults: (unit index, status, zone).
    Fixed(Vec<(usize, Status, Zone)>),
    /// Seeded random faults of every type, at least `gap` healthy units apart.
    Random { count: usize, gap: usize },
}

/// A built-in scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Its name, e.g. `"hadar-hot"`.
    pub name: &'static str,
    /// One line on what it is.
    pub description: &'static str,
    /// Emitter type of the row.
    pub emitter: EmitterKind,
    /// The weather.
    pub day: Day,
    /// Row length flown when none is given, feet.
    pub default_length_ft: f64,
    plan: FaultPlan,
}

/// The names of the built-in scenarios.
pub const NAMES: [&str; 6] = [
    "hadar-hot",
    "hadar-cold",
    "spinner-cold",
    "spinner-hot",
    "clean",
    "mixed-long",
];

// Experiment 1, Table 5.5: A2 upper plug, A6 partial plug, A7 manifold plug,
// A9 lower gusher, A13 upper gusher (ids are 1-based, indices 0-based).
fn experiment_1() -> FaultPlan {
    FaultPlan::Fixed(vec![
        (1, Status::Plug, Zone::Upper),
        (5, Status::PartialPlug, Zone::Upper),
        (6, Status::Plug, Zone::Whole),
        (8, Status::Gusher, Zone::Lower),
        (12, Status::Gusher, Zone::Upper),
    ])
}

// Experiment 2, Table 5.7: B1 plug, B2 gusher, B3 plug, B4 gusher, "placed
// randomly along the orchard"; here at Spinners 3, 7, 12 and 16 of 20.
fn experiment_2() -> FaultPlan {
    FaultPlan::Fixed(vec![
        (2, Status::Plug, Zone::Whole),
        (6, Status::Gusher, Zone::Whole),
        (11, Status::Plug, Zone::Whole),
        (15, Status::Gusher, Zone::Whole),
    ])
}

impl Scenario {
    /// Every built-in scenario, in [`NAMES`] order.
    pub fn all() -> Vec<Scenario> {
        vec![
            Scenario {
                name: "hadar-hot",
                description: "experiment 1: Hadar 7110, hot day, 13 manifolds, Table 5.5 faults",
                emitter: EmitterKind::Hadar7110,
                day: Day::HOT,
                default_length_ft: 78.0,
                plan: experiment_1(),
            },
            Scenario {
                name: "hadar-cold",
                description: "experiment 1's faults on a cold day (the spray warms the canopy)",
                emitter: EmitterKind::Hadar7110,
                day: Day::COLD,
                default_length_ft: 78.0,
                plan: experiment_1(),
            },
            Scenario {
                name: "spinner-cold",
                description: "experiment 2: Spinners, cold day, 2 plugs and 2 gushers",
                emitter: EmitterKind::Spinner,
                day: Day::COLD,
                default_length_ft: 60.0,
                plan: experiment_2(),
            },
            Scenario {
                name: "spinner-hot",
                description: "experiment 2's faults on a hot day (the spray cools the canopy)",
                emitter: EmitterKind::Spinner,
                day: Day::HOT,
                default_length_ft: 60.0,
                plan: experiment_2(),
            },
            Scenario {
                name: "clean",
                description: "Hadar 7110, hot day, no faults",
                emitter: EmitterKind::Hadar7110,
                day: Day::HOT,
                default_length_ft: 48.0,
                plan: FaultPlan::Fixed(Vec::new()),
            },
            Scenario {
                name: "mixed-long",
                description: "a 300 ft Hadar row, hot day, seeded faults of every type",
                emitter: EmitterKind::Hadar7110,
                day: Day::HOT,
                default_length_ft: 300.0,
                plan: FaultPlan::Random { count: 10, gap: 2 },
            },
        ]
    }

    /// The scenario called `name`.
    ///
    /// # Errors
    /// [`Error::UnknownScenario`] naming the known ones.
    pub fn by_name(name: &str) -> Result<Scenario, Error> {
        Self::all()
            .into_iter()
            .find(|s| s.name == name)
            .ok_or_else(|| Error::UnknownScenario {
                name: name.to_string(),
                known: NAMES.join(", "),
            })
    }

    /// The faults of a row with `units` emitter units, for `seed`, in
    /// increasing unit index. Faults beyond the row (a short `--length-ft`)
    /// are dropped; partial-plug flows are drawn from [`PARTIAL_PLUG_FLOW`].
    pub fn faults(&self, seed: u64, units: usize) -> Vec<FaultSpec> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xFA17_5EED);
        let gusher_flow = match self.emitter {
            EmitterKind::Hadar7110 => HADAR_GUSHER_FLOW,
            EmitterKind::Spinner => SPINNER_GUSHER_FLOW,
        };
        let planned: Vec<(usize, Status, Zone)> = match &self.plan {
            FaultPlan::Fixed(v) => v.clone(),
            FaultPlan::Random { count, gap } => {
                let kinds: Vec<(Status, Zone)> = match self.emitter {
                    EmitterKind::Hadar7110 => vec![
                        (Status::Plug, Zone::Upper),
                        (Status::Plug, Zone::Lower),
                        (Status::Plug, Zone::Whole),
                        (Status::PartialPlug, Zone::Upper),
                        (Status::PartialPlug, Zone::Lower),
                        (Status::PartialPlug, Zone::Whole),
                        (Status::Gusher, Zone::Upper),
                        (Status::Gusher, Zone::Lower),
                    ],
                    EmitterKind::Spinner => vec![
                        (Status::Plug, Zone::Whole),
                        (Status::PartialPlug, Zone::Whole),
                        (Status::Gusher, Zone::Whole),
                    ],
                };
                // Every type once, then random types, in random order.
                let mut types: Vec<(Status, Zone)> = (0..*count)
                    .map(|i| {
                        if i < kinds.len() {
                            kinds[i]
                        } else {
                            kinds[rng.random_range(0..kinds.len())]
                        }
                    })
                    .collect();
                types.shuffle(&mut rng);
                // Random units, each at least `gap` healthy units from the next.
                let mut free: Vec<usize> = (1..units.saturating_sub(1)).collect();
                free.shuffle(&mut rng);
                let mut chosen: Vec<usize> = Vec::new();
                for u in free {
                    if chosen.len() == types.len() {
                        break;
                    }
                    if chosen.iter().all(|&c| c.abs_diff(u) > *gap) {
                        chosen.push(u);
                    }
                }
                chosen.sort_unstable();
                chosen
                    .into_iter()
                    .zip(types)
                    .map(|(u, (s, z))| (u, s, z))
                    .collect()
            }
        };
        let mut out: Vec<FaultSpec> = planned
            .into_iter()
            .filter(|(i, _, _)| *i < units)
            .map(|(index, status, zone)| FaultSpec {
                index,
                status,
                zone,
                flow_fraction: match status {
                    Status::Ok | Status::Inconclusive => 1.0,
                    Status::Plug => 0.0,
                    Status::PartialPlug => {
                        rng.random_range(PARTIAL_PLUG_FLOW.0..PARTIAL_PLUG_FLOW.1)
                    }
                    Status::Gusher => gusher_flow,
                },
            })
            .collect();
        out.sort_by_key(|f| f.index);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn experiment_1_matches_table_5_5() -> Result<(), Error> {
        let f = Scenario::by_name("hadar-hot")?.faults(1, 13);
        let got: Vec<(String, Status, Zone)> = f
            .iter()
            .map(|f| (format!("A{}", f.index + 1), f.status, f.zone))
            .collect();
        let want = vec![
            ("A2".to_string(), Status::Plug, Zone::Upper),
            ("A6".to_string(), Status::PartialPlug, Zone::Upper),
            ("A7".to_string(), Status::Plug, Zone::Whole),
            ("A9".to_string(), Status::Gusher, Zone::Lower),
            ("A13".to_string(), Status::Gusher, Zone::Upper),
        ];
        assert_eq!(got, want);
        let partial = f[1].flow_fraction;
        assert!((0.3..=0.7).contains(&partial), "{partial}");
        Ok(())
    }

    #[test]
    fn experiment_2_has_two_plugs_and_two_gushers() -> Result<(), Error> {
        let f = Scenario::by_name("spinner-cold")?.faults(1, 20);
        assert_eq!(f.iter().filter(|f| f.status == Status::Plug).count(), 2);
        assert_eq!(f.iter().filter(|f| f.status == Status::Gusher).count(), 2);
        Ok(())
    }

    #[test]
    fn mixed_long_has_every_type_spaced_apart() -> Result<(), Error> {
        let s = Scenario::by_name("mixed-long")?;
        let f = s.faults(9, 50);
        assert_eq!(f.len(), 10);
        let kinds: HashSet<(Status, Zone)> = f.iter().map(|f| (f.status, f.zone)).collect();
        assert_eq!(kinds.len(), 8, "{kinds:?}");
        for w in f.windows(2) {
            assert!(w[1].index - w[0].index > 2, "{w:?}");
        }
        assert_eq!(f, s.faults(9, 50), "seeded");
        assert_ne!(f, s.faults(10, 50), "depends on the seed");
        Ok(())
    }

    #[test]
    fn short_rows_drop_faults_beyond_them() -> Result<(), Error> {
        // Six manifolds keep A2 and A6 only.
        let f = Scenario::by_name("hadar-hot")?.faults(1, 6);
        assert_eq!(f.iter().map(|f| f.index).collect::<Vec<_>>(), vec![1, 5]);
        Ok(())
    }

    #[test]
    fn unknown_scenario_names_the_known_ones() {
        let e = Scenario::by_name("hadar-warm").expect_err("unknown");
        let msg = e.to_string();
        assert!(
            msg.contains("hadar-warm") && msg.contains("spinner-cold"),
            "{msg}"
        );
    }
}
