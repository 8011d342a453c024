//! Simulations of the study's experiments (chapters 3-4).
//!
//! # Brief overview
//! - [`pendulum`]: the Quanser SIP model (Table 3.1, (3.26)-(3.36)).
//! - [`sip`]: the SIP dual-loop design and the 300 s protocol (section 3.4).
//! - [`segway`]: the mini-Segway model (Table 4.1, (4.25)-(4.32)).
//! - [`segway_experiment`]: its dual-loop design, protocol and G_Rc/G_Rd sweeps.
//! - [`plots`]: time series and tuning-trend figures.
//! - [`sensors`]: encoders, filtered velocities, MPU-6050, complementary filter.

pub mod pendulum;
pub mod plots;
pub mod segway;
pub mod segway_experiment;
pub mod sensors;
pub mod sip;

/// Statistics of one protocol segment (a row of Tables 3.2 / 4.3-4.4).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Segment {
    /// Human-readable label (`"inner-loop"`, `"spshi p=0.2"`, `"G_Rd=0.3"`).
    pub label: String,
    /// Duty cycle of the outer hold, `None` for the inner-loop-only segment.
    pub duty: Option<f64>,
    /// Mean absolute cart displacement [mm].
    pub x_abs_avg_mm: f64,
    /// Mean absolute total control voltage [V].
    pub u_abs_avg_v: f64,
    /// Mean absolute outer (SHI) voltage [V].
    pub w_abs_avg_v: f64,
    /// Mean absolute pendulum / body pitch angle [deg].
    pub angle_abs_avg_deg: f64,
    /// Segway only: the outer weight gain G_Rd of the segment.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain_rd: Option<f64>,
}

/// Decimated time series of a run (SI units).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Trace {
    /// Time [s].
    pub t_s: Vec<f64>,
    /// Cart displacement [m].
    pub x_m: Vec<f64>,
    /// Pendulum / body pitch angle [rad].
    pub angle_rad: Vec<f64>,
    /// Total control voltage [V] (first motor for the Segway).
    pub u_v: Vec<f64>,
    /// Outer-loop SHI voltage [V].
    pub w_v: Vec<f64>,
}

pub(crate) fn mean_abs(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().map(|x| x.abs()).sum::<f64>() / v.len() as f64
    }
}

/// Builds a [`Segment`] from its samples (x in metres).
pub(crate) fn segment_stats(
    label: String,
    duty: Option<f64>,
    x_m: &[f64],
    u_v: &[f64],
    w_v: &[f64],
) -> Segment {
    Segment {
        label,
        duty,
        x_abs_avg_mm: 1e3 * mean_abs(x_m),
        u_abs_avg_v: mean_abs(u_v),
        w_abs_avg_v: mean_abs(w_v),
        angle_abs_avg_deg: 0.0,
        gain_rd: None,
    }
}
