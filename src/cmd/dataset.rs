//! `orchard dataset ...`: synthetic flights with ground truth.

use std::process::ExitCode;

/// Arguments of `orchard dataset`.
#[derive(clap::Args)]
pub struct DatasetArgs {}

/// Runs `orchard dataset`.
pub fn run(_args: DatasetArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard dataset: not built yet")
}
