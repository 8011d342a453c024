//! `orchard sip ...` and `orchard segway ...`.

use std::process::ExitCode;

/// Arguments of `orchard sip`.
#[derive(clap::Args)]
pub struct SipArgs {}
/// Arguments of `orchard segway`.
#[derive(clap::Args)]
pub struct SegwayArgs {}

/// Runs `orchard sip`.
pub fn run_sip(_args: SipArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard sip: not built yet")
}
/// Runs `orchard segway`.
pub fn run_segway(_args: SegwayArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard segway: not built yet")
}
