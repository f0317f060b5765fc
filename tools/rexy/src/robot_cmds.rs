//! `rexy fk`, `rexy ik` and `rexy bench jog`: robot kinematics from the command line.

use clap::{Args, Subcommand};
use std::process::ExitCode;

#[derive(Args)]
pub struct FkArgs {}

#[derive(Args)]
pub struct IkArgs {}

#[derive(Subcommand)]
pub enum BenchCmd {
    /// Time the JOG block's whole step.
    Jog,
}

pub fn fk(_a: FkArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("rexy fk is not built yet")
}
pub fn ik(_a: IkArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("rexy ik is not built yet")
}
pub fn bench(_c: BenchCmd) -> anyhow::Result<ExitCode> {
    anyhow::bail!("rexy bench is not built yet")
}
