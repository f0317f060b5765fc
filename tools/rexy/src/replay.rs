//! `rexy replay`: reading MCAP logs.

use clap::Args;
use std::process::ExitCode;

#[derive(Args)]
pub struct ReplayArgs {}

pub fn replay(_a: ReplayArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("rexy replay is not built yet")
}
