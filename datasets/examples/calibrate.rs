//! Fits the score calibration of `orchard inspect`
//! (`pipeline/src/classify/calibrate.rs`) on a scene-family sweep and prints
//! it as the Rust source of `calibrate::SHIPPED`.
//!
//! ```sh
//! OUT=/tmp/lofo/final scripts/family-sweep.sh      # inspects with ORCHARD_RAW_SCORES=1
//! cargo run -p orchard-datasets --example calibrate -- /tmp/lofo/final
//! ```
//!
//! Every conclusive call of every family is a sample (its raw score, and
//! whether the truth has exactly the called status); each family is fitted on
//! its own (per-kind PAV with a Beta prior, see the module's Method) and the
//! table keeps the worst family's probability at every raw score
//! (`Calibration::fit_worst_of`). The leave-one-family-out check of the same
//! fit is `family_table`'s reliability table.

use std::path::PathBuf;

#[allow(dead_code)]
#[path = "../../pipeline/src/classify/calibrate.rs"]
mod calibrate;
#[allow(dead_code)]
#[path = "lofo/samples.rs"]
mod samples;

use calibrate::{Calibration, Sample};

type BoxResult<T> = Result<T, Box<dyn std::error::Error>>;

fn main() -> BoxResult<()> {
    let root = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: calibrate SWEEP_DIR")?,
    );
    let flights = samples::flights(&root)?;
    let mut groups: std::collections::BTreeMap<String, Vec<Sample>> = Default::default();
    for f in &flights {
        groups
            .entry(f.family.clone())
            .or_default()
            .extend(samples::calls(f).into_iter().map(|c| Sample {
                status: c.status,
                raw: c.score,
                right: c.right,
            }));
    }
    let n: usize = groups.values().map(Vec::len).sum();
    if n == 0 {
        return Err(format!("no scored calls under {}", root.display()).into());
    }
    let groups_v: Vec<Vec<Sample>> = groups.values().cloned().collect();
    let cal = Calibration::fit_worst_of(&groups_v);
    eprintln!(
        "{} flights, {n} conclusive calls ({}); worst of the per-family fits",
        flights.len(),
        groups
            .iter()
            .map(|(f, g)| format!("{f} {}", g.len()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    print!("{}", cal.to_rust());
    Ok(())
}
