//! `orchard stitch VIDEO --out DIR`.

use std::process::ExitCode;

/// Arguments of `orchard stitch`.
#[derive(clap::Args)]
pub struct StitchArgs {}

/// Runs `orchard stitch`.
pub fn run(_args: StitchArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard stitch: not built yet")
}
