//! The alarm detector: compares an inspection spray with a healthy calibration spray.
//!
//! # Method
//! A section's trapped volume is the same on every spray, so its flow shows twice:
//! in the turbine's plateau voltage (flow x sensor gain) and in the spray's
//! duration (volume / flow, independent of the gain). For every section:
//! 1. the plateau level `L` (median voltage over the middle 60 % of the spray,
//!    which ignores the pressure rise, noise and lost samples) and the duration `D`
//!    (first to last sample above half the plateau);
//! 2. log-ratios against the healthy spray, `x_L = ln(L/L_0)`, `x_D = ln(D/D_0)`,
//!    minus their median over the row's sections (the sensors age together and the
//!    compressor's pressure is common to the row: this removes drift);
//! 3. the flow change estimate `s = (x_L / var_L - x_D / var_D) / (1/var_L + 1/var_D)`,
//!    the variances measured robustly (MAD) over all sections. The weights are
//!    bounded: a channel whose sections all agree exactly (zero spread, e.g. a
//!    hand-made or coarsely timed file where every section has the same spray
//!    duration) has an unmeasured noise, not a zero one, so it gets the other
//!    channel's width; and neither channel gets more than [`MAX_WEIGHT_RATIO`]
//!    times the other's weight (measured on the simulator the level channel has
//!    0.38-0.44 of the weight, well inside the bound);
//! 4. `low_flow` if `s < -threshold`, `high_flow` if `s > threshold`, `no_signal`
//!    when either spray has too few samples (dead transmitter, or no flow at all)
//!    or the inspection spray's sample rate is under half the healthy one.
//!
//! The default threshold is half the effect of one plugged emitter in nine:
//! `ln(9/8)/2`. The score is the confidence in the reported status,
//! `Phi(±(|s| - threshold)/sigma_s)` (logistic approximation of the normal CDF).

use std::collections::BTreeMap;

use orchard_common::stats::{self, Quantile};

use crate::Error;
use crate::inline::sim::FlowSample;

/// Status of a section in `alarms.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Flow as in the healthy spray.
    Ok,
    /// Less flow: a plugged emitter (or several).
    LowFlow,
    /// More flow: a gusher (an emitter fell off or a pipe broke).
    HighFlow,
    /// The sensor sent too little to judge.
    NoSignal,
}

impl Status {
    /// The `alarms.csv` spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::LowFlow => "low_flow",
            Status::HighFlow => "high_flow",
            Status::NoSignal => "no_signal",
        }
    }
    /// Parses the `alarms.csv` spelling.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "ok" => Status::Ok,
            "low_flow" => Status::LowFlow,
            "high_flow" => Status::HighFlow,
            "no_signal" => Status::NoSignal,
            _ => return None,
        })
    }
}

/// One line of `alarms.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Alarm {
    /// Row id.
    pub row: String,
    /// Section number (1-based).
    pub section: u32,
    /// Status.
    pub status: Status,
    /// Confidence in `status`, 0..1.
    pub score: f64,
    /// Estimated flow change against the healthy spray (%), when measurable.
    pub flow_change_pct: Option<f64>,
}

/// Detector settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectConfig {
    /// Alarm threshold on the log flow ratio. By default, `ln(9/8)/2` (half a plugged emitter in nine).
    pub threshold: f64,
    /// Also require `|s| >= min_z sigma_s`. By default, 3.
    pub min_z: f64,
    /// Fewest samples above the transmitter threshold for a verdict. By default, 10.
    pub min_samples: usize,
    /// Rows with fewer measurable sections use the median over all rows. By default, 6.
    pub min_row_sections: usize,
    /// `no_signal` when a section's sample rate is below this fraction of its
    /// healthy-spray rate (an intermittent transmitter). By default, 0.5.
    pub min_rate_fraction: f64,
}

impl Default for DetectConfig {
    fn default() -> Self {
        Self {
            threshold: (9.0f64 / 8.0).ln() / 2.0,
            min_z: 3.0,
            min_samples: 10,
            min_row_sections: 6,
            min_rate_fraction: 0.5,
        }
    }
}

/// Noise floors of the two log-ratios (relative), so a clean file cannot make them 0.
const SIGMA_LEVEL_FLOOR: f64 = 0.01;
const SIGMA_DURATION_FLOOR: f64 = 0.005;
/// The largest ratio of the two channels' weights (inverse variances): neither
/// the level nor the duration channel gets more than 4/5 of the combined weight.
pub const MAX_WEIGHT_RATIO: f64 = 4.0;

/// The noise widths `(sigma_level, sigma_duration)` used as weights, from the
/// measured spreads (MAD-based sigmas, 0 when the sections all agree): a zero
/// spread borrows the other channel's width (both zero: the larger floor for
/// both), then the floors apply, then the ratio bound [`MAX_WEIGHT_RATIO`].
fn channel_sigmas(level: f64, duration: f64) -> (f64, f64) {
    let measured = |x: f64| x.is_finite() && x > 0.0;
    let (l, d) = match (measured(level), measured(duration)) {
        (true, true) => (level, duration),
        (true, false) => (level, level),
        (false, true) => (duration, duration),
        (false, false) => {
            let f = SIGMA_LEVEL_FLOOR.max(SIGMA_DURATION_FLOOR);
            (f, f)
        }
    };
    let (l, d) = (l.max(SIGMA_LEVEL_FLOOR), d.max(SIGMA_DURATION_FLOOR));
    // Weight ratio (l/d)^2 bounded by MAX_WEIGHT_RATIO both ways.
    let k = MAX_WEIGHT_RATIO.sqrt();
    (l.max(d / k), d.max(l / k))
}
/// MAD to sigma for a normal distribution.
const MAD_TO_SIGMA: f64 = 1.4826;

/// Plateau level (V) and duration (s) of one section's samples, sorted by time.
fn features(samples: &[(f64, f64)]) -> Option<(f64, f64)> {
    let mut v: Vec<f64> = samples.iter().map(|s| s.1).collect();
    v.sort_by(f64::total_cmp);
    let p75 = *v.get(v.len() * 3 / 4)?;
    let half = p75 / 2.0;
    let above: Vec<&(f64, f64)> = samples.iter().filter(|s| s.1 >= half).collect();
    let (t0, t1) = (above.first()?.0, above.last()?.0);
    let d = t1 - t0;
    if d <= 0.0 {
        return None;
    }
    let mut mid: Vec<f64> = above
        .iter()
        .filter(|s| s.0 >= t0 + 0.2 * d && s.0 <= t1 - 0.2 * d)
        .map(|s| s.1)
        .collect();
    if mid.is_empty() {
        return None;
    }
    let l = median(&mut mid);
    (l > 0.0).then_some((l, d))
}

/// The textbook median (mean of the two middle values of an even sample); 0 when empty.
fn median(v: &mut [f64]) -> f64 {
    stats::median(v, Quantile::Linear).unwrap_or(0.0)
}

type Groups = BTreeMap<(usize, u32), Vec<(f64, f64)>>;

/// Groups samples per (row, section); rows indexed by first appearance.
fn group(samples: &[FlowSample], rows: &mut Vec<String>) -> Groups {
    let mut g: Groups = BTreeMap::new();
    for s in samples {
        let ri = match rows.iter().position(|r| *r == s.row) {
            Some(i) => i,
            None => {
                rows.push(s.row.clone());
                rows.len() - 1
            }
        };
        g.entry((ri, s.section))
            .or_default()
            .push((s.time_s, s.voltage_v));
    }
    for v in g.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    g
}

/// Logistic approximation of the standard normal CDF (max error 0.01).
fn phi(z: f64) -> f64 {
    1.0 / (1.0 + (-1.702 * z).exp())
}

/// Detects flow alarms in `flow` against the healthy spray `baseline`.
/// Every section present in either file gets one alarm line, in row order (first
/// appearance) and section order.
///
/// # Errors
/// [`Error::InvalidConfig`] when `threshold` is not positive;
/// [`Error::NoSamples`] when `baseline` or `flow` has no sample at all (a
/// header-only file: there is nothing to compare, which is not "no signal" in
/// every section).
pub fn detect(
    flow: &[FlowSample],
    baseline: &[FlowSample],
    cfg: &DetectConfig,
) -> Result<Vec<Alarm>, Error> {
    if !(cfg.threshold > 0.0 && cfg.threshold.is_finite()) {
        return Err(Error::InvalidConfig {
            field: "threshold".into(),
            reason: "must be > 0".into(),
        });
    }
    if baseline.is_empty() {
        return Err(Error::NoSamples { input: "baseline" });
    }
    if flow.is_empty() {
        return Err(Error::NoSamples {
            input: "inspection",
        });
    }
    let mut rows = Vec::new();
    let gb = group(baseline, &mut rows);
    let gf = group(flow, &mut rows);
    let mut keys: Vec<(usize, u32)> = gb.keys().chain(gf.keys()).copied().collect();
    keys.sort_unstable();
    keys.dedup();
    // Raw log-ratios of the measurable sections.
    let mut raw: BTreeMap<(usize, u32), (f64, f64)> = BTreeMap::new();
    for k in &keys {
        let (Some(b), Some(f)) = (gb.get(k), gf.get(k)) else {
            continue;
        };
        if b.len() < cfg.min_samples || f.len() < cfg.min_samples {
            continue;
        }
        let (Some((lb, db)), Some((lf, df))) = (features(b), features(f)) else {
            continue;
        };
        // An intermittent transmitter (less than half the healthy sample rate)
        // cannot be trusted for the spray's edges.
        let rate = |n: usize, d: f64| n as f64 / d.max(f64::MIN_POSITIVE);
        if rate(f.len(), df) < cfg.min_rate_fraction * rate(b.len(), db) {
            continue;
        }
        raw.insert(*k, ((lf / lb).ln(), (df / db).ln()));
    }
    // Median per row (or over everything for short rows).
    let all_l: Vec<f64> = raw.values().map(|x| x.0).collect();
    let all_d: Vec<f64> = raw.values().map(|x| x.1).collect();
    let global = (median(&mut all_l.clone()), median(&mut all_d.clone()));
    let mut row_med = vec![global; rows.len()];
    for (ri, m) in row_med.iter_mut().enumerate() {
        let mut l: Vec<f64> = raw
            .iter()
            .filter(|(k, _)| k.0 == ri)
            .map(|(_, x)| x.0)
            .collect();
        let mut d: Vec<f64> = raw
            .iter()
            .filter(|(k, _)| k.0 == ri)
            .map(|(_, x)| x.1)
            .collect();
        if l.len() >= cfg.min_row_sections {
            *m = (median(&mut l), median(&mut d));
        }
    }
    let norm: BTreeMap<(usize, u32), (f64, f64)> = raw
        .iter()
        .map(|(k, x)| (*k, (x.0 - row_med[k.0].0, x.1 - row_med[k.0].1)))
        .collect();
    let mad = |v: Vec<f64>| {
        let mut a: Vec<f64> = v.iter().map(|x| x.abs()).collect();
        MAD_TO_SIGMA * median(&mut a)
    };
    let (sl, sd) = channel_sigmas(
        mad(norm.values().map(|x| x.0).collect()),
        mad(norm.values().map(|x| x.1).collect()),
    );
    let (wl, wd) = (1.0 / (sl * sl), 1.0 / (sd * sd));
    let sigma_s = 1.0 / (wl + wd).sqrt();
    Ok(keys
        .iter()
        .map(|k| {
            let row = rows[k.0].clone();
            let Some(&(xl, xd)) = norm.get(k) else {
                return Alarm {
                    row,
                    section: k.1,
                    status: Status::NoSignal,
                    score: 1.0,
                    flow_change_pct: None,
                };
            };
            let s = (wl * xl - wd * xd) / (wl + wd);
            let flagged = s.abs() > cfg.threshold && s.abs() >= cfg.min_z * sigma_s;
            let status = match (flagged, s < 0.0) {
                (false, _) => Status::Ok,
                (true, true) => Status::LowFlow,
                (true, false) => Status::HighFlow,
            };
            let z = (s.abs() - cfg.threshold) / sigma_s;
            let score = if flagged { phi(z) } else { phi(-z) };
            Alarm {
                row,
                section: k.1,
                status,
                score: (score * 1000.0).round() / 1000.0,
                flow_change_pct: Some(((s.exp() - 1.0) * 1000.0).round() / 10.0),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inline::eval::evaluate;
    use crate::inline::sim::{Fault, FaultConfig, Installation, SprayConfig, simulate};

    #[test]
    fn features_of_a_clean_box() -> Result<(), Error> {
        let s: Vec<(f64, f64)> = (0..=100).map(|i| (f64::from(i) * 0.2, 6.0)).collect();
        let (l, d) = features(&s).ok_or(Error::Plot("features".into()))?;
        assert_eq!(l, 6.0);
        approx::assert_relative_eq!(d, 20.0, epsilon = 1e-9);
        Ok(())
    }

    #[test]
    fn identical_sprays_raise_no_alarm() -> Result<(), Error> {
        let cfg = SprayConfig::default();
        let inst = Installation::new(vec![("A".into(), 13), ("B".into(), 13)], &cfg, 9);
        let none = FaultConfig {
            plug_prob: 0.0,
            gusher_prob: 0.0,
            dead_prob: 0.0,
            ..FaultConfig::default()
        };
        let sim = simulate(&inst, &cfg, &none, 10)?;
        let alarms = detect(&sim.healthy, &sim.healthy, &DetectConfig::default())?;
        assert_eq!(alarms.len(), 26);
        assert!(alarms.iter().all(|a| a.status == Status::Ok));
        Ok(())
    }

    #[test]
    fn intermittent_and_missing_sensors_are_no_signal() -> Result<(), Error> {
        let cfg = SprayConfig::default();
        let inst = Installation::new(vec![("A".into(), 10)], &cfg, 21);
        let none = FaultConfig {
            plug_prob: 0.0,
            gusher_prob: 0.0,
            dead_prob: 0.0,
            ..FaultConfig::default()
        };
        let sim = simulate(&inst, &cfg, &none, 22)?;
        // Section 3 keeps one sample in four; section 5 is gone.
        let mut n = 0;
        let flow: Vec<FlowSample> = sim
            .flow
            .iter()
            .filter(|s| {
                n += 1;
                s.section != 5 && (s.section != 3 || n % 4 == 0)
            })
            .cloned()
            .collect();
        let a = detect(&flow, &sim.healthy, &DetectConfig::default())?;
        let st = |k: u32| a.iter().find(|x| x.section == k).map(|x| x.status);
        assert_eq!(st(3), Some(Status::NoSignal));
        assert_eq!(st(5), Some(Status::NoSignal));
        assert!(
            a.iter()
                .filter(|x| x.section != 3 && x.section != 5)
                .all(|x| x.status == Status::Ok)
        );
        Ok(())
    }

    /// A box-shaped spray: `level_v` for `duration_s` at 5 Hz, starting at `t0_s`.
    fn boxed(row: &str, section: u32, t0_s: f64, duration_s: f64, level_v: f64) -> Vec<FlowSample> {
        let n = (duration_s * 5.0).round() as u32;
        (0..=n)
            .map(|i| FlowSample {
                time_s: t0_s + f64::from(i) * 0.2,
                row: row.into(),
                section,
                voltage_v: level_v,
            })
            .collect()
    }

    // See: issue 16, item 8 (a zero-spread channel got the whole weight).
    #[test]
    fn a_zero_spread_duration_channel_does_not_outvote_the_level() -> Result<(), Error> {
        // Every section sprays exactly 20 s in both files; section 4's level
        // drops by 20 % (a plugged emitter in five): the duration channel says
        // "no change" with zero spread and must not silence the level channel.
        let gains = [6.0, 6.3, 5.8, 6.1, 5.9, 6.2, 6.05, 5.95, 6.15, 5.85];
        let mut baseline = Vec::new();
        let mut flow = Vec::new();
        for (k, g) in (1u32..).zip(gains) {
            let t0 = 30.0 * f64::from(k);
            baseline.extend(boxed("A", k, t0, 20.0, g));
            let level = if k == 4 { 0.8 * g } else { g };
            flow.extend(boxed("A", k, t0, 20.0, level));
        }
        let a = detect(&flow, &baseline, &DetectConfig::default())?;
        assert_eq!(a.len(), 10);
        for x in &a {
            let want = if x.section == 4 {
                Status::LowFlow
            } else {
                Status::Ok
            };
            assert_eq!(x.status, want, "{x:?}");
        }
        // The weights stay bounded whatever the spreads.
        for (l, d) in [
            (0.0, 0.0),
            (0.03, 0.0),
            (0.0, 0.02),
            (1.0, 1e-9),
            (1e-9, 1.0),
        ] {
            let (sl, sd) = channel_sigmas(l, d);
            let ratio = (sd / sl).powi(2);
            assert!(
                (1.0 / MAX_WEIGHT_RATIO - 1e-12..=MAX_WEIGHT_RATIO + 1e-12).contains(&ratio),
                "{l} {d}: {ratio}"
            );
        }
        Ok(())
    }

    // See: issue 16, item 8 (a header-only baseline gave no_signal everywhere).
    #[test]
    fn an_empty_spray_is_an_error_not_no_signal() {
        let flow = boxed("A", 1, 0.0, 20.0, 6.0);
        let r = detect(&flow, &[], &DetectConfig::default());
        assert!(
            matches!(r, Err(Error::NoSamples { input: "baseline" })),
            "{r:?}"
        );
        let r = detect(&[], &flow, &DetectConfig::default());
        assert!(
            matches!(
                r,
                Err(Error::NoSamples {
                    input: "inspection"
                })
            ),
            "{r:?}"
        );
    }

    /// The targets on seeds this test was not tuned on (drawn from the time
    /// the detector was written, never changed): recall >= 0.95 for one plug in
    /// nine and for gushers, false alarms <= 2 %.
    #[test]
    fn meets_targets_on_fresh_seeds() -> Result<(), Error> {
        let cfg = SprayConfig::default();
        let rows: Vec<(String, u32)> = crate::model::row_ids("A", 20)
            .into_iter()
            .map(|r| (r, 13))
            .collect();
        let mut total = crate::inline::eval::Scores::default();
        for seed in [7_301u64, 7_302, 7_303, 7_304] {
            let inst = Installation::new(rows.clone(), &cfg, seed);
            let sim = simulate(&inst, &cfg, &FaultConfig::default(), seed + 1)?;
            let alarms = detect(&sim.flow, &sim.healthy, &DetectConfig::default())?;
            assert_eq!(alarms.len(), sim.truth.len());
            total.add(&evaluate(&alarms, &sim.truth));
            assert!(sim.truth.iter().any(|t| t.fault == Fault::Plug));
        }
        assert!(total.plug_recall() >= 0.95, "{total:?}");
        assert!(total.gusher_recall() >= 0.95, "{total:?}");
        assert!(total.false_alarm_rate() <= 0.02, "{total:?}");
        assert_eq!(total.dead_found, total.dead, "{total:?}");
        Ok(())
    }
}
