//! `orchard gimbal simulate|tune|track`.

use std::process::ExitCode;

/// Arguments of `orchard gimbal`.
#[derive(clap::Args)]
pub struct GimbalArgs {}

/// Runs `orchard gimbal`.
pub fn run(_args: GimbalArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard gimbal: not built yet")
}
