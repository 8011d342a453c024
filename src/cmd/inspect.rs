//! `orchard inspect`, `orchard batch`, `orchard eval`, `orchard demo`.

use std::process::ExitCode;

/// Arguments of `orchard demo`.
#[derive(clap::Args)]
pub struct DemoArgs {}
/// Arguments of `orchard inspect`.
#[derive(clap::Args)]
pub struct InspectArgs {}
/// Arguments of `orchard batch`.
#[derive(clap::Args)]
pub struct BatchArgs {}
/// Arguments of `orchard eval`.
#[derive(clap::Args)]
pub struct EvalArgs {}

/// Runs `orchard demo`.
pub fn run_demo(_args: DemoArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard demo: not built yet")
}
/// Runs `orchard inspect`.
pub fn run_inspect(_args: InspectArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard inspect: not built yet")
}
/// Runs `orchard batch`.
pub fn run_batch(_args: BatchArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard batch: not built yet")
}
/// Runs `orchard eval`.
pub fn run_eval(_args: EvalArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("orchard eval: not built yet")
}
