//! Sample-and-hold input (SHI) control theory, after the source study's chapter 2,
//! and the inverted-pendulum and mini-Segway dual-loop experiments of chapters 3-4.
//!
//! # Brief overview
//! - [`lti`]: [`lti::StateSpace`] (SISO and MIMO, with a [`lti::Timebase`]) and
//!   [`lti::TransferFunction`], conversions, poles; [`parse::parse_tf`] reads
//!   rational expressions in `s`; [`poly`]: the polynomial helpers and roots.
//! - [`hold`]: the four holds of Table 2.1 ([`hold::Hold`]) and the two amplitude
//!   conventions ([`hold::Amplitude`]).
//! - [`discretize`]: the exact DT system of a hold-driven plant
//!   ([`discretize::shi_c2d`], one augmented matrix exponential, no inverses), the
//!   DE systems and the study's closed forms.
//! - [`zeros`]: transmission zeros and the minimum-phase test.
//! - [`region`]: feasible p-delta regions on a grid (rayon), boundaries bisected.
//! - [`prbs`], [`sysid`]: maximal-length PRBS, exact sampled simulation, q-Markov
//!   COVER and ERA identification.
//! - [`hil`]: the RC-filter robustness study (Table 2.3, Fig. 2.10).
//! - [`plot`]: the chapter's figures (PNG/SVG); [`summary`]: the serialisable
//!   results `orchard shi` / `orchard sysid` print.
//! - [`lqr`]: continuous and discrete LQR ([`lqr::lqr`], [`lqr::dlqr`]); Riccati
//!   solvers without a Schur form ([`lqr::care`]: matrix sign function,
//!   [`lqr::dare`]: structure-preserving doubling), each polished by Newton steps.
//! - [`sim`]: the experiments of chapters 3-4: the Quanser SIP
//!   ([`sim::pendulum`], [`sim::sip`]: inner LQR (3.39), outer SHI DLQR, the 300 s
//!   protocol of Table 3.2, Fig. 3.6 regions), the mini Segway ([`sim::segway`],
//!   [`sim::segway_experiment`]: (4.32), Tables 4.2-4.4, Figs. 4.7/4.17), their
//!   sensors ([`sim::sensors`]) and figures ([`sim::plots`]); [`tables`]: their
//!   design reports, Table 3.2 cases, best segments and the Table 4.3 ranking.
//!
//! ```
//! use orchard_controls::{discretize::shi_c2d, hold::{Amplitude, Hold}, parse::parse_tf, zeros};
//! // Example 1 of the study: a stable non-minimum-phase plant.
//! let g = parse_tf("(s-5)*(s^2+1)/((s+2)*(s+1)*(s^2+2*s+5))")?.to_ss()?;
//! // With a ZOH at 0.5 s the sampled system is non-minimum phase ...
//! let zoh = shi_c2d(&g, Hold::Zoshi, 0.5, 1.0, Amplitude::UnitHeight)?;
//! assert!(!zeros::is_minimum_phase(&zoh)?);
//! // ... but with a forward-triangle hold at 80 % duty it is minimum phase.
//! let ft = shi_c2d(&g, Hold::Ftshi, 0.5, 0.8, Amplitude::UnitHeight)?;
//! assert!(zeros::is_minimum_phase(&ft)?);
//!
//! // Chapter 3: the SIP's inner LQR reproduces the printed gain (3.38)
//! // (the thesis prints -K: 41.83, -189.84, 47.85, -28.09).
//! use orchard_controls::sim::{pendulum::SipParams, sip};
//! let d = sip::design(&SipParams::default(), sip::INNER_Q_DIAG, sip::INNER_R)?;
//! assert!((d.inner.gain[(0, 1)] - 189.84).abs() < 0.01);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

/// Re-export: the matrix type of every public signature.
pub use nalgebra;
/// Re-export: the complex type of poles and zeros.
pub use num_complex;

pub mod error;
pub use error::Error;

// Chapter 2: LTI systems, holds, discretisation, zeros, regions, identification.
pub mod discretize;
pub mod hil;
pub mod hold;
pub mod lti;
pub mod parse;
pub mod plot;
pub mod poly;
pub mod prbs;
pub mod region;
pub mod summary;
pub mod sysid;
pub mod zeros;

// Chapters 3-4: Riccati solvers and the experiments.
pub mod lqr;
pub mod sim;
pub mod tables;
