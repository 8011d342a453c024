//! The four sample-and-hold inputs of the study (Table 2.1) and their amplitude
//! conventions.
//!
//! Over one sampling period `(t_k, t_k + delta]`, with `tau = t - t_k` and the
//! held sample `u_k`, each hold applies `u(t) = u_k * h(tau)`:
//!
//! | hold   | `0 < tau <= p delta`               | `p delta < tau <= delta` |
//! |--------|-------------------------------------|--------------------------|
//! | ZOSHI  | `h = 1` (duty ignored: p = 1)       | -                        |
//! | SPSHI  | `h = a`                             | 0                        |
//! | FTSHI  | `h = a (1 - tau / (p delta))`       | 0                        |
//! | BTSHI  | `h = a tau / (p delta)`             | 0                        |
//!
//! The height `a` depends on the [`Amplitude`] convention:
//! - [`Amplitude::UnitArea`]: Table 2.1 of the study, `a = 1/p` (SPSHI) and `a = 2/p`
//!   (FTSHI, BTSHI), so each pulse carries the same area `u_k delta` as the ZOSHI.
//! - [`Amplitude::UnitHeight`]: `a = 1`. This is the convention of the study's
//!   closed-form DT systems (2.5), (2.12)-(2.14), which carry no 1/p or 2/p factor.
//!
//! The two differ by the scalar `a` only, so the DT `Bd` matrices differ by that
//! factor and **poles, zeros and feasible regions are identical** under both; only
//! gains (and the input's peak magnitude, see Table 2.1) change.

use std::fmt;
use std::str::FromStr;

use crate::Error;

/// A sample-and-hold input shape (Fig. 2.1 (b)-(e)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hold {
    /// Zero-order sample and hold: the classic ZOH (SPSHI with p = 1).
    Zoshi,
    /// Square-pulse sample and hold: the sample for a fraction p of the period, then 0.
    Spshi,
    /// Forward-triangle sample and hold: starts at the peak, falls linearly to 0 at p delta.
    Ftshi,
    /// Backward-triangle sample and hold: rises linearly from 0 to the peak at p delta.
    Btshi,
}

/// Amplitude convention of the hold shapes (see the module docs). Serialised as
/// `"unit-area"` / `"unit-height"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Amplitude {
    /// Table 2.1 heights: 1/p for SPSHI, 2/p for FTSHI and BTSHI (unit pulse area).
    UnitArea,
    /// Unit peak height, as in the closed forms (2.12)-(2.14). The default.
    #[default]
    UnitHeight,
}

/// The on-phase of a hold: `h(tau) = c0 + c1 * tau / on_s` for `0 < tau <= on_s`,
/// and 0 for the rest of the period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldShape {
    /// Value just after the sampling instant.
    pub c0: f64,
    /// Change of the value over the on-phase.
    pub c1: f64,
    /// Length of the on-phase in seconds (p delta, or delta for ZOSHI).
    pub on_s: f64,
}

impl Hold {
    /// All four holds, in the study's order.
    pub const ALL: [Hold; 4] = [Hold::Zoshi, Hold::Spshi, Hold::Ftshi, Hold::Btshi];
    /// The three switched holds whose duty cycle matters.
    pub const SWITCHED: [Hold; 3] = [Hold::Spshi, Hold::Ftshi, Hold::Btshi];

    /// Lower-case name as used on the command line (`"ftshi"`).
    pub fn name(self) -> &'static str {
        match self {
            Hold::Zoshi => "zoshi",
            Hold::Spshi => "spshi",
            Hold::Ftshi => "ftshi",
            Hold::Btshi => "btshi",
        }
    }

    /// The effective duty cycle: `duty`, or 1 for the ZOSHI.
    pub fn effective_duty(self, duty: f64) -> f64 {
        if self == Hold::Zoshi { 1.0 } else { duty }
    }

    /// The on-phase shape for a period and duty cycle.
    ///
    /// # Errors
    /// [`Error::InvalidPeriod`] unless `period_s > 0` is finite,
    /// [`Error::InvalidDuty`] unless `0 < duty <= 1` (checked for every hold,
    /// although the ZOSHI ignores it).
    pub fn shape(self, period_s: f64, duty: f64, amplitude: Amplitude) -> Result<HoldShape, Error> {
        check_period_duty(period_s, duty)?;
        let p = self.effective_duty(duty);
        let a = match (amplitude, self) {
            (Amplitude::UnitHeight, _) | (_, Hold::Zoshi) => 1.0,
            (Amplitude::UnitArea, Hold::Spshi) => 1.0 / p,
            (Amplitude::UnitArea, Hold::Ftshi | Hold::Btshi) => 2.0 / p,
        };
        let (c0, c1) = match self {
            Hold::Zoshi | Hold::Spshi => (a, 0.0),
            Hold::Ftshi => (a, -a),
            Hold::Btshi => (0.0, a),
        };
        Ok(HoldShape {
            c0,
            c1,
            on_s: p * period_s,
        })
    }

    /// The hold waveform `h(tau)` at time `tau` into the period (the input is
    /// `u_k * h(tau)`); `tau` is taken modulo the period. At the switching instant
    /// `tau = p delta` the on-phase value is returned (intervals are `(.., ..]`).
    ///
    /// # Errors
    /// As [`Hold::shape`].
    pub fn value(
        self,
        tau_s: f64,
        period_s: f64,
        duty: f64,
        amplitude: Amplitude,
    ) -> Result<f64, Error> {
        let s = self.shape(period_s, duty, amplitude)?;
        Ok(s.value(tau_s.rem_euclid(period_s)))
    }
}

impl HoldShape {
    /// `h(tau)` for `0 <= tau <= period`.
    pub fn value(&self, tau_s: f64) -> f64 {
        if tau_s <= self.on_s {
            self.c0 + self.c1 * tau_s / self.on_s
        } else {
            0.0
        }
    }
}

/// Checks a sampling period and duty cycle.
///
/// # Errors
/// [`Error::InvalidPeriod`], [`Error::InvalidDuty`].
pub fn check_period_duty(period_s: f64, duty: f64) -> Result<(), Error> {
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(Error::InvalidPeriod { period_s });
    }
    if !(duty > 0.0 && duty <= 1.0) {
        return Err(Error::InvalidDuty { duty });
    }
    Ok(())
}

impl fmt::Display for Hold {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Hold {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        match s.to_ascii_lowercase().as_str() {
            "zoshi" | "zoh" => Ok(Hold::Zoshi),
            "spshi" => Ok(Hold::Spshi),
            "ftshi" => Ok(Hold::Ftshi),
            "btshi" => Ok(Hold::Btshi),
            _ => Err(Error::InvalidArgument {
                what: format!("unknown hold {s:?} (expected zoshi, spshi, ftshi or btshi)"),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn unit_area_pulses_carry_the_zoh_area() -> Result<(), Error> {
        let (period, duty, steps) = (0.5, 0.3, 30_000);
        for hold in Hold::ALL {
            let dt = period / steps as f64;
            // Midpoint rule on a piecewise-linear waveform: exact up to the one
            // step that straddles the switch.
            let area: f64 = (0..steps)
                .map(|i| hold.value((i as f64 + 0.5) * dt, period, duty, Amplitude::UnitArea))
                .sum::<Result<f64, Error>>()?
                * dt;
            assert_relative_eq!(area, period, max_relative = 1e-3);
        }
        Ok(())
    }

    #[test]
    fn bad_duty_and_period_are_errors() {
        assert!(matches!(
            Hold::Ftshi.shape(0.5, 0.0, Amplitude::UnitArea),
            Err(Error::InvalidDuty { .. })
        ));
        assert!(matches!(
            Hold::Ftshi.shape(0.5, 1.5, Amplitude::UnitArea),
            Err(Error::InvalidDuty { .. })
        ));
        assert!(matches!(
            Hold::Spshi.shape(0.0, 0.5, Amplitude::UnitArea),
            Err(Error::InvalidPeriod { .. })
        ));
        assert!(matches!(
            Hold::Spshi.shape(-1.0, 0.5, Amplitude::UnitArea),
            Err(Error::InvalidPeriod { .. })
        ));
    }

    #[test]
    fn shapes_match_table_2_1() -> Result<(), Error> {
        let ft = Hold::Ftshi.shape(1.0, 0.5, Amplitude::UnitArea)?;
        assert_relative_eq!(ft.value(0.0), 4.0);
        assert_relative_eq!(ft.value(0.25), 2.0);
        assert_relative_eq!(ft.value(0.75), 0.0);
        let bt = Hold::Btshi.shape(1.0, 0.5, Amplitude::UnitHeight)?;
        assert_relative_eq!(bt.value(0.5), 1.0);
        assert_relative_eq!(bt.value(0.25), 0.5);
        Ok(())
    }
}
