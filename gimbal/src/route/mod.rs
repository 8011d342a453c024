//! Orchard route planner (battery- and wind-aware).
//!
//! Reads `ORCHARD.toml` ([`OrchardConfig`]), builds the rows and sections
//! ([`Orchard`]), plans full coverage ([`plan_coverage`]) or a visit of the
//! sections flagged by the in-line alarms ([`plan_targeted`]), and writes each
//! sortie as a QGroundControl `.plan`, a QGC WPL 110 `.waypoints`, a Litchi CSV
//! and a KML, plus `route.geojson`, `summary.json` and a map ([`export`]).

pub mod config;
pub mod export;
pub mod map;
pub mod model;
pub mod plan;

pub use config::{CameraConfig, FlightConfig, LatLon, OrchardConfig};
pub use model::{Orchard, Row, Xy, section_emitters, section_id, section_of_manifold};
pub use plan::{
    FlightModel, Leg, Method, Plan, PlanMode, SectionRef, Sortie, heuristic_gap, plan_coverage,
    plan_targeted,
};
