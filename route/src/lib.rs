//! Orchard route planner (WGS-84, battery- and wind-aware), mission exports and the
//! in-line flow-sensor alarms.
//!
//! # Brief overview
//! - [`OrchardConfig`]: `ORCHARD.toml` (FORMATS.md section 6), with the flight model
//!   ([`FlightConfig`]) and the thermal camera ([`CameraConfig`]).
//! - [`Orchard`]: the rows and sections of every block, in a local plane around home.
//! - [`plan_coverage`] / [`plan_targeted`]: full coverage, or a visit of the sections
//!   flagged by the in-line alarms ([`inline`]).
//! - [`export`]: QGroundControl `.plan`, QGC WPL 110 `.waypoints`, Litchi CSV, KML,
//!   `route.geojson`, `summary.json` and the draft flight manifest;
//!   [`wpml`]: DJI WPML `sortie-N.kmz` for DJI Pilot 2; [`map`]: the plan drawn.
//! - [`geo`]: WGS-84 geodesy (Karney's algorithms via `geographiclib-rs`) and the
//!   row-line API ([`geo::RowLine`]: along-row and cross-row distances, points at a
//!   row position and offset).
//!
//! # One camera and one flight config
//! This crate's [`CameraConfig`] is the thermal camera's *optics* (field of view,
//! frame rate, model name for the manifest) and its [`FlightConfig`] is the *flight
//! plan* model (altitude, speeds, battery, wind limits). `orchard-gimbal` keeps its
//! own `CameraConfig` (the camera as a rigid body: mass, size, balance) and
//! `FlightConfig` (the drone as a disturbance: wind gusts, manoeuvres, vibration) for
//! the gimbal simulation. The two pairs share no field, so neither crate re-uses the
//! other's; each crate has exactly one of each.
//!
//! ```
//! use orchard_route::{Orchard, OrchardConfig, plan_coverage};
//! let text = r#"
//! [home]
//! lat = 42.873
//! lon = -85.258
//! [[block]]
//! id = "north"
//! row_start = { lat = 42.8735, lon = -85.2590 }
//! row_end = { lat = 42.8735, lon = -85.2578 }
//! row_spacing_ft = 12.0
//! rows = 8
//! "#;
//! let orchard = Orchard::new(OrchardConfig::from_toml(text, "ORCHARD.toml")?, std::path::Path::new("."))?;
//! // The first row is 321.69 ft long on the WGS-84 ellipsoid.
//! assert!((orchard.rows[0].length_ft() - 321.69).abs() < 0.01);
//! let plan = plan_coverage(&orchard, 0.0)?;
//! assert_eq!(plan.sorties.len(), 2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod error;
pub use error::Error;

pub mod config;
pub mod export;
pub mod geo;
pub mod georef;
pub mod import;
pub mod inline;
pub mod map;
pub mod model;
pub mod plan;
pub mod wpml;
pub mod xml;

pub use config::{CameraConfig, FlightConfig, LatLon, OrchardConfig};
pub use model::{Orchard, Row, Xy, section_emitters, section_id, section_of_manifold};
pub use plan::{
    FlightModel, Leg, Method, Plan, PlanMode, SectionRef, Sortie, heuristic_gap, plan_coverage,
    plan_targeted,
};
