//! 3-axis camera gimbal simulation, PID control and auto-tuning, tree tracking;
//! the orchard route planner and the in-line flow-sensor alarms.

pub mod error;
pub use error::Error;

// Gimbal simulation, control and tuning.

// Route planning and in-line flow alarms.
pub mod inline;
pub mod route;
