//! End-to-end tests of the `orchard` binary: one integration test binary with a
//! module per area (ripgrep's layout). Each module runs the real CLI.

mod util;

// Synthetic flights (`orchard dataset render`).
#[cfg(feature = "vision")]
mod dataset;
// Thermal stitching (`orchard stitch`).
#[cfg(feature = "vision")]
mod stitch;
// Fault reports (`orchard inspect|batch|eval|demo`).
#[cfg(feature = "vision")]
mod inspect;
// Sample-and-hold theory and identification (`orchard shi|sysid`).
#[cfg(feature = "controls")]
mod shi;
// Pendulum and Segway experiments (`orchard sip|segway`).
#[cfg(feature = "controls")]
mod sip;
// Gimbal simulation and tuning (`orchard gimbal`).
#[cfg(feature = "gimbal")]
mod gimbal;
// Route planner and in-line alarms (`orchard route|inline`).
#[cfg(feature = "route")]
mod route;
// Real camera files: radiometry and telemetry (`orchard radiometry|telemetry`).
#[cfg(feature = "camera")]
mod camera;
