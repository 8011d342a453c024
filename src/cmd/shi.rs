//! `orchard shi ...` and `orchard sysid ...`.

use std::process::ExitCode;

/// Arguments of `orchard shi`.
#[derive(clap::Args)]
pub struct ShiArgs {}
/// Arguments of `orchard sysid`.
#[derive(clap::Args)]
pub struct SysidArgs {}

/// Runs `orchard shi`.
pub fn run_shi(_args: ShiArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard shi: not built yet")
}
/// Runs `orchard sysid`.
pub fn run_sysid(_args: SysidArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard sysid: not built yet")
}
