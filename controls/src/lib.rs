//! Sample-and-hold input (SHI) control theory, after the source study's chapter 2,
//! and the inverted-pendulum and mini-Segway dual-loop experiments of chapters 3-4.
//!
//! # Brief overview
//! (filled in as the modules land)

pub mod error;
pub use error::Error;

// Chapter 2: LTI systems, holds, discretisation, zeros, regions, identification.
pub mod discretize;
pub mod hil;
pub mod hold;
pub mod lti;
pub mod parse;
pub mod plot;
pub mod prbs;
pub mod region;
pub mod sysid;
pub mod zeros;

// Chapters 3-4: Riccati solvers and the experiments.
pub mod lqr;
pub mod sim;
