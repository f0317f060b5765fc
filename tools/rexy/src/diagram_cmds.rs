//! `rexy run`, `rexy check` and `rexy blocks`.

use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct RunArgs {
    /// The diagram (TOML).
    pub diagram: PathBuf,
}
#[derive(Args)]
pub struct CheckArgs {
    pub diagram: PathBuf,
}
#[derive(Args)]
pub struct BlocksArgs {
    /// Show one block type in full.
    pub type_name: Option<String>,
}

pub fn run(_a: RunArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
pub fn check(_a: CheckArgs) -> anyhow::Result<ExitCode> {
    let _ = crate::registry::all();
    anyhow::bail!("not built yet")
}
pub fn blocks(_a: BlocksArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not built yet")
}
