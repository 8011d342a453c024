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
// Scene families: seed sweep of short rows (`orchard dataset render --family`).
#[cfg(feature = "vision")]
mod families;
// Golden reports and mosaics that pin the product (`REGENERATE=1` rewrites them).
#[cfg(feature = "vision")]
mod golden;
// Batch at scale: shards, resume, merge, SIGKILL safety (`orchard batch`).
#[cfg(feature = "vision")]
mod batch;
// Runs that do not belong together, interrupted runs and output sets (issue 16).
#[cfg(feature = "vision")]
mod bad_runs;
// report.html laid out by headless Chromium at 1400 and 412 px (map, pins, no overflow).
#[cfg(feature = "vision")]
mod report_layout;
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
// Geo-referenced flights: SRT + ORCHARD.toml, `orchard import`, emitter lat/lon (issue 14).
#[cfg(all(feature = "vision", feature = "route", feature = "camera"))]
mod geo;
// Stills as runs: TIFF/PNG/R-JPEG sequences and real R-JPEGs (`orchard stitch PATH`).
#[cfg(all(feature = "vision", feature = "camera"))]
mod real_inputs;
// Bad inputs (issue 16): exit codes, one-line messages, inputs never modified.
mod bad_inputs;
