//! Signal model and simulator of the in-line flow sensors (SSCDS scheme 1).
//!
//! # Model (thesis 5.2.3-5.2.4)
//! Each section (three manifolds of three Hadar 7110 emitters) has a micro-hydro
//! turbine generator in its water line whose unregulated voltage tracks the flow,
//! sent by a 315/433 MHz transmitter the turbine powers (so nothing is sent while
//! it stands still). A row sprays section after section, in section order: the
//! air line fills to 60 psi; when it reaches 35 psi the first valve box opens and
//! the air pushes the solution trapped in that section's water line out through
//! its emitters; when the section is empty the valve closes and, after a short
//! switch time, the next one opens. Emitters sit behind stop-drip valves that open
//! at 32 psi and close at 25 psi.
//!
//! * Line pressure after a valve opens: `P(t) = P_air - (P_air - P_valve) e^{-t/tau}`.
//! * Emitter flow: `q = q_nom sqrt((P - P_close) / (P_air - P_close))` (orifice law),
//!   `q_nom` = 8.7 gal/h at line pressure; a plugged emitter gives 0, a gusher
//!   (fallen-off emitter, open tube) `gusher_factor` times `q`.
//! * The section sprays until its trapped volume `V` is out, so a plug lowers the
//!   flow **and** lengthens the spray; a gusher does the opposite.
//! * Voltage: `v = g v_nom (Q/Q_nom - f_start) / (1 - f_start)`, clipped at `v_max`;
//!   the sensor gain `g` has an installation spread, ages between the healthy
//!   calibration spray and the inspection spray (a common part and a per-sensor
//!   part) and drifts linearly within a run. Gaussian noise; samples below the
//!   transmitter's supply voltage are not sent; random and burst dropouts; a few
//!   transmitters dead.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::Error;
use crate::model::{MANIFOLDS_PER_SECTION, section_emitters};

/// Emitters per manifold (Hadar 7110 triangle).
pub const EMITTERS_PER_MANIFOLD: u32 = 3;

/// A sample of `FLOW.csv`: `time_s,row,section,voltage_v`.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowSample {
    /// Time since the start of the spray (s).
    pub time_s: f64,
    /// Row id.
    pub row: String,
    /// Section number (1-based, spray order).
    pub section: u32,
    /// Turbine voltage (V).
    pub voltage_v: f64,
}

/// Parameters of the spray and the sensors. Defaults describe the study's Hadar
/// 7110 rows and a Yosoo 12 V micro-hydro generator.
#[derive(Debug, Clone, PartialEq)]
pub struct SprayConfig {
    /// Air line pressure at run time (psi). By default, 60.
    pub air_line_psi: f64,
    /// Air pressure at which a valve box opens (psi). By default, 35.
    pub valve_open_psi: f64,
    /// Stop-drip closing pressure (psi). By default, 25.
    pub stop_drip_close_psi: f64,
    /// Pressure rise time constant after a valve opens (s). By default, 1.5.
    pub pressure_tau_s: f64,
    /// Time for the air line to reach `valve_open_psi` at the start of a row (s). By default, 8.
    pub air_fill_s: f64,
    /// Valve switch time between sections (s). By default, 2.
    pub valve_switch_s: f64,
    /// Pause between rows (s). By default, 30.
    pub row_gap_s: f64,
    /// Emitter flow at line pressure (gal/h). By default, 8.7 (Hadar 7110).
    pub emitter_flow_gph: f64,
    /// Mean volume trapped in a section's water line (gal). By default, 0.6.
    pub section_volume_gal: f64,
    /// Relative spread of the section volumes between sections (fixed per orchard). By default, 0.08.
    pub volume_spread: f64,
    /// Relative run-to-run variation of a section's volume. By default, 0.012.
    pub fill_variation: f64,
    /// Relative run-to-run variation of the air pressure, common to a row. By default, 0.02.
    pub pressure_variation: f64,
    /// Voltage at nominal section flow (V). By default, 8.
    pub volts_nominal: f64,
    /// Output clips here (V). By default, 12.5.
    pub volts_max: f64,
    /// Flow fraction below which the turbine does not turn. By default, 0.1.
    pub start_flow_fraction: f64,
    /// Transmitter needs this much to send (V). By default, 1.0.
    pub transmit_min_v: f64,
    /// Sample rate of the transmitters (Hz). By default, 5.
    pub sample_hz: f64,
    /// Voltage noise, one sigma (V). By default, 0.2.
    pub noise_v: f64,
    /// Probability that a sample is lost. By default, 0.05.
    pub dropout_prob: f64,
    /// Probability per sample that a burst of losses starts. By default, 0.003.
    pub burst_prob: f64,
    /// Length of a dropout burst (s). By default, 1.5.
    pub burst_s: f64,
    /// Sensor gain installation spread (relative, one sigma). By default, 0.1.
    pub gain_spread: f64,
    /// Common ageing: the gain is multiplied by a factor uniform in `[1 - ageing, 1]`. By default, 0.15.
    pub ageing: f64,
    /// Per-sensor ageing spread (relative, one sigma). By default, 0.02.
    pub ageing_spread: f64,
    /// Per-sensor linear gain drift within a run, uniform in `±drift` over a row. By default, 0.02.
    pub drift: f64,
}

impl Default for SprayConfig {
    fn default() -> Self {
        Self {
            air_line_psi: 60.0,
            valve_open_psi: 35.0,
            stop_drip_close_psi: 25.0,
            pressure_tau_s: 1.5,
            air_fill_s: 8.0,
            valve_switch_s: 2.0,
            row_gap_s: 30.0,
            emitter_flow_gph: 8.7,
            section_volume_gal: 0.6,
            volume_spread: 0.08,
            fill_variation: 0.012,
            pressure_variation: 0.02,
            volts_nominal: 8.0,
            volts_max: 12.5,
            start_flow_fraction: 0.1,
            transmit_min_v: 1.0,
            sample_hz: 5.0,
            noise_v: 0.2,
            dropout_prob: 0.05,
            burst_prob: 0.003,
            burst_s: 1.5,
            gain_spread: 0.1,
            ageing: 0.15,
            ageing_spread: 0.02,
            drift: 0.02,
        }
    }
}

impl SprayConfig {
    /// A harsher setting for stress tests: 2.5x the noise, three times the random
    /// and ten times the burst dropouts, twice the run-to-run volume and pressure
    /// variation, 2.5x the in-run drift and twice the ageing.
    pub fn harsh() -> Self {
        let d = Self::default();
        Self {
            noise_v: 2.5 * d.noise_v,
            dropout_prob: 3.0 * d.dropout_prob,
            burst_prob: 10.0 * d.burst_prob,
            fill_variation: 2.0 * d.fill_variation,
            pressure_variation: 2.0 * d.pressure_variation,
            drift: 2.5 * d.drift,
            ageing: 2.0 * d.ageing,
            ageing_spread: 2.0 * d.ageing_spread,
            ..d
        }
    }
}

/// Fault probabilities of the inspection spray.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultConfig {
    /// Probability that a section has one plugged emitter. By default, 0.08.
    pub plug_prob: f64,
    /// Probability that a section has one gusher. By default, 0.04.
    pub gusher_prob: f64,
    /// Gusher flow as a multiple of a working emitter's, uniform in this range. By default, 4..8.
    pub gusher_factor: (f64, f64),
    /// Probability that a section's transmitter is dead. By default, 0.01.
    pub dead_prob: f64,
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            plug_prob: 0.08,
            gusher_prob: 0.04,
            gusher_factor: (4.0, 8.0),
            dead_prob: 0.01,
        }
    }
}

/// What is wrong with a section in the simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fault {
    /// Every emitter works.
    None,
    /// One emitter is plugged.
    Plug,
    /// One emitter fell off.
    Gusher,
    /// The transmitter is dead (no signal).
    DeadSensor,
}

/// The truth of one section: `truth.csv` row.
#[derive(Debug, Clone, PartialEq)]
pub struct SectionTruth {
    /// Row id.
    pub row: String,
    /// Section number.
    pub section: u32,
    /// The fault.
    pub fault: Fault,
    /// Manifold id of the faulty emitter (thermal report emitter id), when there is one.
    pub emitter: Option<String>,
    /// Emitter of that manifold (1..=3).
    pub emitter_in_manifold: Option<u32>,
    /// Section flow relative to healthy.
    pub flow_ratio: f64,
}

/// A simulated orchard installation: per-section volumes and sensor gains.
#[derive(Debug, Clone)]
pub struct Installation {
    /// `(row id, sections)` in spray order.
    pub rows: Vec<(String, u32)>,
    volume: Vec<Vec<f64>>,
    gain: Vec<Vec<f64>>,
    seed: u64,
}

/// Output of [`simulate`].
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The healthy calibration spray (fresh sensors, no faults).
    pub healthy: Vec<FlowSample>,
    /// The inspection spray (aged sensors, faults).
    pub flow: Vec<FlowSample>,
    /// Per-section truth of the inspection spray.
    pub truth: Vec<SectionTruth>,
}

impl Installation {
    /// Draws an installation of `rows` (id, section count) from `seed`.
    pub fn new(rows: Vec<(String, u32)>, cfg: &SprayConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = |sd: f64| Normal::new(0.0, sd).map_or(0.0, |n| n.sample(&mut rng));
        let volume = rows
            .iter()
            .map(|(_, n)| {
                (0..*n)
                    .map(|_| cfg.section_volume_gal * (1.0 + normal(cfg.volume_spread)).max(0.5))
                    .collect()
            })
            .collect();
        let gain = rows
            .iter()
            .map(|(_, n)| {
                (0..*n)
                    .map(|_| (1.0 + normal(cfg.gain_spread)).max(0.5))
                    .collect()
            })
            .collect();
        Self {
            rows,
            volume,
            gain,
            seed,
        }
    }
}

/// Per-section state of one run.
struct SectionRun {
    flow_mult: f64,
    gain: f64,
    drift: f64,
    volume: f64,
    dead: bool,
}

/// Simulates one spray of every row; returns the received samples.
fn spray(
    inst: &Installation,
    cfg: &SprayConfig,
    runs: &[Vec<SectionRun>],
    rng: &mut ChaCha8Rng,
) -> Vec<FlowSample> {
    let dt = 1.0 / cfg.sample_hz;
    let q_nom =
        f64::from(MANIFOLDS_PER_SECTION * EMITTERS_PER_MANIFOLD) * cfg.emitter_flow_gph / 3600.0;
    let noise = Normal::new(0.0, cfg.noise_v).ok();
    let mut out = Vec::new();
    let mut t_row = 0.0;
    // Dropout bursts are shared by every transmitter (radio interference).
    let mut burst_until = f64::NEG_INFINITY;
    for (ri, (row, _)) in inst.rows.iter().enumerate() {
        let p_air =
            cfg.air_line_psi * (1.0 + cfg.pressure_variation * (rng.random::<f64>() * 2.0 - 1.0));
        let mut t = t_row + cfg.air_fill_s;
        let row_span: f64 = runs[ri]
            .iter()
            .map(|s| s.volume / q_nom + cfg.valve_switch_s)
            .sum();
        for (si, s) in runs[ri].iter().enumerate() {
            let t_open = t;
            let mut left = s.volume;
            // Integrate in small steps; sample on the transmitter's clock.
            let h = dt / 10.0;
            let mut tt = t_open;
            let mut next_sample = (t_open / dt).ceil() * dt;
            while left > 0.0 {
                let p = p_air
                    - (p_air - cfg.valve_open_psi) * (-(tt - t_open) / cfg.pressure_tau_s).exp();
                let frac = ((p - cfg.stop_drip_close_psi)
                    / (cfg.air_line_psi - cfg.stop_drip_close_psi))
                    .max(0.0)
                    .sqrt();
                let q = q_nom * frac * s.flow_mult;
                left -= q * h;
                tt += h;
                if tt >= next_sample {
                    let ts = next_sample;
                    next_sample += dt;
                    if rng.random::<f64>() < cfg.burst_prob {
                        burst_until = ts + cfg.burst_s;
                    }
                    let lost = s.dead || ts < burst_until || rng.random::<f64>() < cfg.dropout_prob;
                    let g = s.gain * (1.0 + s.drift * (ts - t_row) / row_span.max(1.0));
                    let ratio = q / q_nom;
                    let v = g
                        * cfg.volts_nominal
                        * ((ratio - cfg.start_flow_fraction) / (1.0 - cfg.start_flow_fraction))
                            .max(0.0);
                    let v = (v + noise.map_or(0.0, |n| n.sample(rng))).clamp(0.0, cfg.volts_max);
                    if !lost && v >= cfg.transmit_min_v {
                        out.push(FlowSample {
                            time_s: (ts * 1000.0).round() / 1000.0,
                            row: row.clone(),
                            section: si as u32 + 1,
                            voltage_v: (v * 1000.0).round() / 1000.0,
                        });
                    }
                }
                if tt - t_open > 3600.0 {
                    break;
                }
            }
            t = tt + cfg.valve_switch_s;
        }
        t_row = t + cfg.row_gap_s;
    }
    out
}

/// Simulates the healthy calibration spray and a later inspection spray with faults.
///
/// # Errors
/// [`Error::InvalidConfig`] for probabilities outside [0, 1] or a non-positive rate.
pub fn simulate(
    inst: &Installation,
    cfg: &SprayConfig,
    faults: &FaultConfig,
    seed: u64,
) -> Result<Simulation, Error> {
    for (name, p) in [
        ("plug_prob", faults.plug_prob),
        ("gusher_prob", faults.gusher_prob),
        ("dead_prob", faults.dead_prob),
        ("dropout_prob", cfg.dropout_prob),
        ("burst_prob", cfg.burst_prob),
    ] {
        if !(0.0..=1.0).contains(&p) {
            return Err(Error::InvalidConfig {
                field: name.into(),
                reason: format!("{p} is not a probability"),
            });
        }
    }
    if faults.plug_prob + faults.gusher_prob + faults.dead_prob > 1.0 {
        return Err(Error::InvalidConfig {
            field: "plug_prob + gusher_prob + dead_prob".into(),
            reason: "must not exceed 1".into(),
        });
    }
    if !(cfg.sample_hz > 0.0 && cfg.section_volume_gal > 0.0 && cfg.emitter_flow_gph > 0.0) {
        return Err(Error::InvalidConfig {
            field: "sample_hz".into(),
            reason: "rates and volumes must be > 0".into(),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ inst.seed.rotate_left(17) ^ 0x5EED);
    let emitters = f64::from(MANIFOLDS_PER_SECTION * EMITTERS_PER_MANIFOLD);
    let n01 = Normal::new(0.0, 1.0).ok();
    let gauss = |rng: &mut ChaCha8Rng| n01.map_or(0.0, |n| n.sample(rng));
    let drift = |rng: &mut ChaCha8Rng| cfg.drift * (rng.random::<f64>() * 2.0 - 1.0);
    // Healthy run: fresh sensors.
    let healthy_runs: Vec<Vec<SectionRun>> = inst
        .volume
        .iter()
        .zip(&inst.gain)
        .map(|(vs, gs)| {
            vs.iter()
                .zip(gs)
                .map(|(&v, &g)| SectionRun {
                    flow_mult: 1.0,
                    gain: g,
                    drift: drift(&mut rng),
                    volume: v * (1.0 + cfg.fill_variation * gauss(&mut rng)),
                    dead: false,
                })
                .collect()
        })
        .collect();
    let healthy = spray(inst, cfg, &healthy_runs, &mut rng);
    // Inspection run: aged sensors and faults.
    let common_age = 1.0 - cfg.ageing * rng.random::<f64>();
    let mut truth = Vec::new();
    let mut runs = Vec::new();
    for (ri, (row, _)) in inst.rows.iter().enumerate() {
        let mut row_runs = Vec::new();
        for (si, (&v, &g)) in inst.volume[ri].iter().zip(&inst.gain[ri]).enumerate() {
            let k = si as u32 + 1;
            let u: f64 = rng.random();
            let (fault, mult) = if u < faults.plug_prob {
                (Fault::Plug, (emitters - 1.0) / emitters)
            } else if u < faults.plug_prob + faults.gusher_prob {
                let f = rng.random_range(
                    faults.gusher_factor.0..=faults.gusher_factor.1.max(faults.gusher_factor.0),
                );
                (Fault::Gusher, (emitters - 1.0 + f) / emitters)
            } else if u < faults.plug_prob + faults.gusher_prob + faults.dead_prob {
                (Fault::DeadSensor, 1.0)
            } else {
                (Fault::None, 1.0)
            };
            let (emitter, in_manifold) = if matches!(fault, Fault::Plug | Fault::Gusher) {
                let m = rng.random_range(0..MANIFOLDS_PER_SECTION) as usize;
                let e = rng.random_range(1..=EMITTERS_PER_MANIFOLD);
                (section_emitters(row, k).get(m).cloned(), Some(e))
            } else {
                (None, None)
            };
            truth.push(SectionTruth {
                row: row.clone(),
                section: k,
                fault,
                emitter,
                emitter_in_manifold: in_manifold,
                flow_ratio: mult,
            });
            row_runs.push(SectionRun {
                flow_mult: mult,
                gain: g * common_age * (1.0 + cfg.ageing_spread * gauss(&mut rng)),
                drift: drift(&mut rng),
                volume: v * (1.0 + cfg.fill_variation * gauss(&mut rng)),
                dead: fault == Fault::DeadSensor,
            });
        }
        runs.push(row_runs);
    }
    let flow = spray(inst, cfg, &runs, &mut rng);
    Ok(Simulation {
        healthy,
        flow,
        truth,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn healthy_spray_duration_is_volume_over_flow() -> Result<(), Error> {
        let cfg = SprayConfig {
            dropout_prob: 0.0,
            burst_prob: 0.0,
            noise_v: 0.0,
            volume_spread: 0.0,
            fill_variation: 0.0,
            pressure_variation: 0.0,
            ..SprayConfig::default()
        };
        let inst = Installation::new(vec![("A".into(), 4)], &cfg, 1);
        let sim = simulate(
            &inst,
            &cfg,
            &FaultConfig {
                plug_prob: 0.0,
                gusher_prob: 0.0,
                dead_prob: 0.0,
                ..FaultConfig::default()
            },
            2,
        )?;
        let q_nom = 9.0 * 8.7 / 3600.0;
        for k in 1..=4 {
            let s: Vec<&FlowSample> = sim.healthy.iter().filter(|s| s.section == k).collect();
            let dur = s.last().map_or(0.0, |l| l.time_s) - s.first().map_or(0.0, |f| f.time_s);
            // Spray lasts V / Q plus the slower start while the pressure rises:
            // the flow deficit integrates to about tau x (1 - mean start fraction).
            let ideal = 0.6 / q_nom;
            assert!(
                dur > ideal && dur < ideal + 2.0 * 1.5,
                "section {k}: {dur} s vs {ideal} s"
            );
            let plateau = s[s.len() / 2].voltage_v;
            let g = inst.gain[0][(k - 1) as usize];
            approx::assert_relative_eq!(plateau, (g * 8.0).min(12.5), max_relative = 0.02);
        }
        Ok(())
    }

    #[test]
    fn faults_change_flow_in_the_right_direction() -> Result<(), Error> {
        let cfg = SprayConfig::default();
        let inst = Installation::new(vec![("A".into(), 60)], &cfg, 3);
        let sim = simulate(&inst, &cfg, &FaultConfig::default(), 4)?;
        let dur = |v: &[FlowSample], k: u32| {
            let s: Vec<f64> = v
                .iter()
                .filter(|s| s.section == k)
                .map(|s| s.time_s)
                .collect();
            s.last().copied().unwrap_or(0.0) - s.first().copied().unwrap_or(0.0)
        };
        for t in &sim.truth {
            let r = dur(&sim.flow, t.section) / dur(&sim.healthy, t.section).max(1e-9);
            match t.fault {
                Fault::Plug => assert!(r > 1.05, "plug lengthens the spray: {r}"),
                Fault::Gusher => assert!(r < 0.85, "gusher shortens it: {r}"),
                Fault::DeadSensor => assert!(r == 0.0),
                Fault::None => {}
            }
        }
        Ok(())
    }
}
