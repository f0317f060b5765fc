//! `rexy`: the command line of the rexy block-diagram runtime.
//!
//! Each subcommand lives in its own module: `run`, `check` and `blocks` in [`diagram_cmds`],
//! `fk`, `ik` and `bench` in [`robot_cmds`], `replay` in [`replay`]. Every module returns
//! `anyhow::Result`; an error wrapping [`Invalid`] exits 2 (bad input), any other exits 1.

/// `println!` that ignores a closed standard output (`rexy replay info LOG | head`) instead of
/// panicking. Defined before the modules so that all of them can use it.
macro_rules! outln {
    () => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout());
    }};
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// `print!` that ignores a closed standard output.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($arg)*);
    }};
}

mod diagram_cmds;
mod registry;
mod replay;
mod robot_cmds;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Bad input of any kind (command line, diagram, CSV file, parameter): exit code 2.
#[derive(Debug)]
pub struct Invalid(pub String);

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for Invalid {}

/// Shorthand: an `Invalid` error as an `anyhow::Error`.
pub fn invalid(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(Invalid(msg.into()))
}

#[derive(Parser)]
#[command(
    name = "rexy",
    version,
    about = "A real-time block-diagram runtime that emulates REXYGEN function blocks.",
    long_about = "rexy runs block diagrams described in TOML: tasks at multiples of a base tick, \
each on its own real-time thread (or all in simulated time with --sim), blocks executed in \
signal-flow order, every signal logged to MCAP.\n\nStart with `rexy check diagrams/demo.toml`, \
then `rexy run diagrams/demo.toml --sim --duration 10 --log demo.mcap`."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a diagram, in real time or in simulated time (--sim).
    Run(diagram_cmds::RunArgs),
    /// Validate a diagram and everything it loads; print each task's blocks in execution order.
    Check(diagram_cmds::CheckArgs),
    /// List the block types with their inputs, outputs and parameters.
    Blocks(diagram_cmds::BlocksArgs),
    /// Forward kinematics and Jacobian of one configuration, as JSON.
    Fk(robot_cmds::FkArgs),
    /// Minimum-norm joint velocity for a Cartesian velocity at one configuration, as JSON.
    Ik(robot_cmds::IkArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(robot_cmds::BenchCmd),
    /// Inspect, export, plot and re-run MCAP logs.
    Replay(replay::ReplayArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match cli.cmd {
        Cmd::Run(a) => diagram_cmds::run(a),
        Cmd::Check(a) => diagram_cmds::check(a),
        Cmd::Blocks(a) => diagram_cmds::blocks(a),
        Cmd::Fk(a) => robot_cmds::fk(a),
        Cmd::Ik(a) => robot_cmds::ik(a),
        Cmd::Bench(c) => robot_cmds::bench(c),
        Cmd::Replay(a) => replay::replay(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<Invalid>().is_some() { ExitCode::from(2) } else { ExitCode::from(1) }
        }
    }
}
