//! `orchard route plan` and `orchard inline simulate|detect`.

use std::process::ExitCode;

/// Arguments of `orchard route`.
#[derive(clap::Args)]
pub struct RouteArgs {}
/// Arguments of `orchard inline`.
#[derive(clap::Args)]
pub struct InlineArgs {}

/// Runs `orchard route`.
pub fn run_route(_args: RouteArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard route: not built yet")
}
/// Runs `orchard inline`.
pub fn run_inline(_args: InlineArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard inline: not built yet")
}
