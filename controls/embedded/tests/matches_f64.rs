//! The f32 embedded controller against the f64 simulation of `orchard-controls`:
//! replay the simulation's encoder readings, compare the commands.

use orchard_controls::hold::{Amplitude, Hold};
use orchard_controls::sim::sip::{SipConfig, simulate};
use orchard_shi_embedded::{HoldKind, ShiWaveform, SipController};

/// The stated tolerance on the command [V].
const TOLERANCE_V: f32 = 1e-4;

fn check(
    hold: Hold,
    period_s: f64,
    amplitude: Amplitude,
) -> Result<f32, Box<dyn std::error::Error>> {
    let cfg = SipConfig {
        hold,
        period_s,
        applied_amplitude: amplitude,
        record_io: true,
        trace_decimation: 0,
        ..SipConfig::default()
    };
    let run = simulate(&cfg)?;
    let io = run.io.ok_or("no recording")?;
    let ts = 1.0 / cfg.inner_rate_hz;
    let ticks_per_segment = (cfg.segment_s * cfg.inner_rate_hz).round() as usize;
    let ticks_per_period = (period_s * cfg.inner_rate_hz).round() as u32;
    let k: [f32; 4] = std::array::from_fn(|i| run.inner_gain[i] as f32);
    let first = io.measurements[0];
    // The f64 filters start at x0 = 0 (cart) and the quantised initial angle.
    let mut ctl = SipController::new(
        k,
        cfg.voltage_limit_v as f32,
        cfg.velocity_cutoff_rad_s as f32,
        ts as f32,
        [0.0, first[1] as f32],
    );
    let kind = match hold {
        Hold::Spshi => HoldKind::Spshi,
        Hold::Ftshi => HoldKind::Ftshi,
        Hold::Btshi => HoldKind::Btshi,
        Hold::Zoshi => HoldKind::Zoshi,
    };
    let mut worst = 0.0f32;
    for (i, (m, u64)) in io.measurements.iter().zip(&io.commands).enumerate() {
        if i % ticks_per_segment == 0 {
            let seg = i / ticks_per_segment;
            if seg == 0 {
                ctl.dual.set_outer(None);
            } else {
                let duty = cfg.duties[seg - 1] as f32;
                let shi = ShiWaveform::new(
                    kind,
                    ticks_per_period,
                    duty,
                    amplitude == Amplitude::UnitArea,
                )
                .ok_or("bad waveform")?;
                let kd: [f32; 4] = std::array::from_fn(|j| run.outer_gains[seg - 1][j] as f32);
                ctl.dual.set_outer(Some(([kd], shi)));
            }
        }
        let u32v = ctl.step(m[0] as f32, m[1] as f32);
        worst = worst.max((u32v - *u64 as f32).abs());
    }
    Ok(worst)
}

#[test]
fn replayed_commands_match_within_tolerance() -> Result<(), Box<dyn std::error::Error>> {
    for (hold, period) in [(Hold::Spshi, 0.3), (Hold::Ftshi, 0.4)] {
        for amp in [Amplitude::UnitArea, Amplitude::UnitHeight] {
            let worst = check(hold, period, amp)?;
            eprintln!("{hold:?} {period} {amp:?}: worst command difference {worst:e} V");
            assert!(worst < TOLERANCE_V, "{hold:?} {period} {amp:?}: {worst} V");
        }
    }
    Ok(())
}

/// The Segway step (encoder counts and MPU-6050 readings in, two motor voltages out)
/// replayed on the f64 Segway simulation's sensor readings; returns the worst
/// command difference [V] over the whole protocol (inner loop + five G_Rd segments).
fn check_segway(amplitude: Amplitude) -> Result<f32, Box<dyn std::error::Error>> {
    use orchard_controls::sim::segway_experiment::{SegwayConfig, simulate as simulate_segway};
    use orchard_shi_embedded::{SegwayController, SegwayMeasurement};
    let cfg = SegwayConfig {
        applied_amplitude: amplitude,
        record_io: true,
        trace_decimation: 0,
        ..SegwayConfig::default()
    };
    let run = simulate_segway(&cfg)?;
    assert!(run.stable);
    let io = run.io.ok_or("no recording")?;
    let ts = 1.0 / cfg.inner_rate_hz;
    let ticks_per_segment = (cfg.segment_s * cfg.inner_rate_hz).round() as usize;
    let ticks_per_period = (cfg.period_s * cfg.inner_rate_hz).round() as u32;
    let k: [[f32; 6]; 2] =
        std::array::from_fn(|r| std::array::from_fn(|c| run.inner_gain[r][c] as f32));
    let p = &cfg.params;
    let mut ctl = SegwayController::new(
        k,
        cfg.voltage_limit_v as f32,
        p.r_m as f32,
        p.h_m as f32,
        cfg.encoder_counts as f32,
        cfg.cf_tau_s as f32,
        cfg.velocity_cutoff_rad_s as f32,
        ts as f32,
        cfg.theta0_rad as f32,
    );
    let mut worst = 0.0f32;
    for (i, ((c, imu), u64)) in io.counts.iter().zip(&io.imu).zip(&io.commands).enumerate() {
        if i % ticks_per_segment == 0 {
            let seg = i / ticks_per_segment;
            if seg == 0 {
                ctl.dual.set_outer(None);
            } else {
                let shi = ShiWaveform::new(
                    HoldKind::Spshi,
                    ticks_per_period,
                    cfg.duty as f32,
                    amplitude == Amplitude::UnitArea,
                )
                .ok_or("bad waveform")?;
                let kd = io.outer_gains[seg - 1];
                let kd: [[f32; 6]; 2] =
                    std::array::from_fn(|r| std::array::from_fn(|c| kd[r][c] as f32));
                ctl.dual.set_outer(Some((kd, shi)));
            }
        }
        let m = SegwayMeasurement {
            left_counts: i32::try_from(c[0])?,
            right_counts: i32::try_from(c[1])?,
            gyro_rad_s: imu[0] as f32,
            ax_m_s2: imu[1] as f32,
            az_m_s2: imu[2] as f32,
        };
        let u = ctl.step(&m);
        for (a, b) in u.iter().zip(u64) {
            worst = worst.max((a - *b as f32).abs());
        }
    }
    Ok(worst)
}

/// The stated tolerance on the Segway's commands [V].
const SEGWAY_TOLERANCE_V: f32 = 1e-4;

#[test]
fn segway_replay_matches_within_tolerance() -> Result<(), Box<dyn std::error::Error>> {
    for amp in [Amplitude::UnitArea, Amplitude::UnitHeight] {
        let worst = check_segway(amp)?;
        eprintln!("Segway {amp:?}: worst command difference {worst:e} V");
        assert!(worst < SEGWAY_TOLERANCE_V, "{amp:?}: {worst} V");
    }
    Ok(())
}
