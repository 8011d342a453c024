//! Small helpers every `orchard` crate shares, with no dependencies of their own
//! (so the pure-Rust crates `route`, `gimbal` and `camera` can use them as well as
//! the OpenCV/FFmpeg ones).
//!
//! - [`stats`]: the one quantile/median implementation of the workspace
//!   (nearest-rank and linearly interpolated, NaN-aware variants).
//! - [`progress`]: the one progress-report trait the libraries call and the CLI
//!   draws (as indicatif bars).

pub mod progress;
pub mod stats;

pub use progress::{NoProgress, Progress};
pub use stats::{Quantile, finite_quantile, median, quantile};
