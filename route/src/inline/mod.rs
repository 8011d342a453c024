//! In-line flow-sensor (micro-hydro turbine) signal model and alarm detector.
//!
//! [`sim`] simulates the per-section turbine voltage during the spray sequence;
//! [`detect`](detect::detect) turns an inspection spray and a healthy calibration
//! spray into per-section alarms; [`csvio`] reads and writes `FLOW.csv`,
//! `alarms.csv` and the simulation's `truth.csv`; [`eval`] scores alarms.
//!
//! Sections are numbered as in the route planner: section `k` of row `A` is
//! `A-k` and watches manifolds `A(3k-2)..A(3k)` of the thermal pipeline
//! ([`crate::section_emitters`]), so `alarms.csv` feeds
//! `orchard route plan --alarms` and the thermal report names the emitter.

pub mod csvio;
pub mod detect;
pub mod eval;
pub mod sim;

pub use detect::{Alarm, DetectConfig, Status, detect};
pub use eval::{Scores, evaluate};
pub use sim::{
    Fault, FaultConfig, FlowSample, Installation, SectionTruth, Simulation, SprayConfig, simulate,
};
