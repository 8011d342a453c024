//! 3-axis camera gimbal simulation, PID control and auto-tuning, tree tracking
//! (the route planner and in-line alarms live in `orchard-route`).
//!
//! # Brief overview (gimbal)
//! - [`config::GimbalConfig`]: the plant, sensors, flight and controller (TOML).
//! - [`plant`]: rigid camera on a yaw-roll-pitch chain with flexible brackets,
//!   friction, cogging and mechanical stops (RK4).
//! - [`sim::run`]: the closed loop with estimator, controller, latency and base motion.
//! - [`metrics::evaluate`]: every metric of a config (flight, steps, margins).
//! - [`tune`]: relay, chirp-sweep and ITAE-optimisation auto-tuners.
//! - [`track`]: tree tracking from image-derived pointing errors.
//!
//! ```
//! use orchard_gimbal::config::GimbalConfig;
//! let mut cfg = GimbalConfig::default();
//! cfg.sim.duration_s = 2.0;
//! let report = orchard_gimbal::metrics::evaluate(&cfg)?;
//! assert!(report.stable);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod error;
pub use error::Error;

// Gimbal simulation, control and tuning.
pub mod config;
pub mod disturbance;
pub mod estimator;
pub mod filters;
pub mod linear;
pub mod metrics;
pub mod pid;
pub mod plant;
pub mod plot;
pub mod sim;
pub mod track;
pub mod tune;
