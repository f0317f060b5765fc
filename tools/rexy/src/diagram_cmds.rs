//! `rexy run`, `rexy check` and `rexy blocks`: loading, validating, running diagrams and
//! describing block types.

use crate::invalid;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rexy_runtime::diagram::{Plan, load_file};
use rexy_runtime::exec::{RunOptions, run_realtime, run_sim_observed};
use rexy_runtime::record::RunRecorder;
use rexy_runtime::stats::RunStats;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

#[derive(Args)]
pub struct RunArgs {
    /// The diagram (TOML).
    pub diagram: PathBuf,
    /// Run in simulated time: as fast as possible, deterministic. Needs --duration.
    #[arg(long)]
    pub sim: bool,
    /// Nominal duration in seconds (without it, a real-time run goes on until SIGINT/SIGTERM).
    #[arg(long, value_name = "SECONDS")]
    pub duration: Option<f64>,
    /// Record every signal to this MCAP file.
    #[arg(long, value_name = "FILE.mcap")]
    pub log: Option<PathBuf>,
    /// Write the timing report (per task: ticks, overruns, lateness and execution time) as JSON.
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,
    /// Real time without SCHED_FIFO priorities or mlockall (plain threads).
    #[arg(long)]
    pub no_rt: bool,
    /// Print nothing but warnings and errors.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args)]
pub struct CheckArgs {
    /// The diagram (TOML).
    pub diagram: PathBuf,
}

#[derive(Args)]
pub struct BlocksArgs {
    /// Show one block type in full (inputs, outputs, parameters, behaviour).
    pub type_name: Option<String>,
    /// Print the whole block reference as Markdown (docs/blocks.md is made with this).
    #[arg(long)]
    pub markdown: bool,
}

fn load(path: &Path) -> anyhow::Result<Plan> {
    let registry = crate::registry::all();
    let plan = load_file(path, &registry).map_err(|e| invalid(e.to_string()))?;
    for w in &plan.warnings {
        eprintln!("warning: {w}");
    }
    Ok(plan)
}

fn ms(ns: u64) -> String {
    let v = ns as f64 * 1e-6;
    if v >= 1.0 { format!("{v:.3} ms") } else { format!("{:.1} µs", ns as f64 * 1e-3) }
}

/// Opens the MCAP recorder for `--log`.
/// `start_wall_ns`: the wall-clock instant of nominal time 0 of a real-time run.
fn open_recorder(path: &Path, plan: &Plan, sim: bool, start_wall_ns: u64) -> anyhow::Result<Box<dyn RunRecorder>> {
    let opts = if sim {
        rexy_log::LogOptions::sim()
    } else {
        rexy_log::LogOptions { start_wall_ns: Some(start_wall_ns), ..rexy_log::LogOptions::realtime() }
    };
    let rec = rexy_log::McapRecorder::create_with(path, plan, &opts).map_err(|e| invalid(e.to_string()))?;
    Ok(Box::new(rec))
}

/// The longest `--duration` (about 31 years): nanosecond times stay far from overflow.
const MAX_DURATION_S: f64 = 1e9;

pub fn run(a: RunArgs) -> anyhow::Result<ExitCode> {
    let duration_ns = match a.duration {
        Some(d) if !(d.is_finite() && d > 0.0) => {
            return Err(invalid(format!("--duration {d}: give a positive number of seconds")));
        }
        Some(d) if d > MAX_DURATION_S => {
            return Err(invalid(format!(
                "--duration {d}: at most {MAX_DURATION_S} s; leave it out to run until Ctrl-C"
            )));
        }
        Some(d) => Some((d * 1e9).round() as u64),
        None if a.sim => return Err(invalid("--sim needs --duration SECONDS")),
        None => None,
    };
    // Bad output paths are bad input: say so before running, not after.
    if let Some(p) = &a.stats_json {
        std::fs::File::create(p).map_err(|e| invalid(format!("{}: cannot write the statistics: {e}", p.display())))?;
    }
    let plan = load(&a.diagram)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // A second signal while stopping ends the process at once.
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())
            .context("installing signal handlers")?;
        signal_hook::flag::register(sig, stop.clone()).context("installing signal handlers")?;
    }
    // Real time starts a little after set-up, on a wall-clock instant the log shares.
    let start_wall_ns = rexy_runtime::exec::clock::wall_ns() + 50_000_000;
    let recorder = match &a.log {
        Some(p) => Some(open_recorder(p, &plan, a.sim, start_wall_ns)?),
        None => None,
    };
    let opts = RunOptions {
        duration_ns,
        stop: Some(stop),
        realtime: !a.no_rt,
        start_wall_ns: (!a.sim).then_some(start_wall_ns),
    };
    let stats = if a.sim {
        let total = duration_ns.unwrap_or(0);
        let bar = if a.quiet || total < 10_000_000_000 { ProgressBar::hidden() } else { ProgressBar::new(total) };
        bar.set_style(
            ProgressStyle::with_template("{spinner} simulated {msg} [{bar:30}] {percent}% eta {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let stats = run_sim_observed(plan, &opts, recorder, &mut |t| {
            bar.set_position(t);
            bar.set_message(format!("{:.1} s", t as f64 * 1e-9));
        });
        bar.finish_and_clear();
        stats?
    } else {
        if !a.quiet {
            eprintln!(
                "running {} in real time{}; Ctrl-C stops",
                a.diagram.display(),
                duration_ns.map(|d| format!(" for {:.3} s", d as f64 * 1e-9)).unwrap_or_default()
            );
        }
        run_realtime(plan, &opts, recorder)?
    };
    for w in &stats.warnings {
        eprintln!("warning: {w}");
    }
    if !a.quiet {
        print_stats(&stats);
    }
    if let Some(p) = &a.stats_json {
        std::fs::write(p, stats.to_json()).with_context(|| format!("writing {}", p.display()))?;
    }
    for f in &stats.faults {
        eprintln!("error: {f}");
    }
    Ok(if stats.faults.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn print_stats(stats: &RunStats) {
    outln!(
        "{} run: {:.3} s nominal in {:.3} s wall ({:.0}x real time)",
        stats.mode,
        stats.nominal_ns as f64 * 1e-9,
        stats.wall_ns as f64 * 1e-9,
        stats.nominal_ns as f64 / (stats.wall_ns.max(1) as f64)
    );
    outln!(
        "{:<12} {:>10} {:>9} {:>9}  {:>30}  {:>30}",
        "task",
        "period",
        "ticks",
        "overruns",
        "lateness p50 / p99 / max",
        "exec p50 / p99 / max"
    );
    for t in &stats.tasks {
        outln!(
            "{:<12} {:>10} {:>9} {:>9}  {:>30}  {:>30}",
            t.name,
            ms(t.period_ns),
            t.ticks,
            t.overruns,
            format!("{} / {} / {}", ms(t.lateness_ns.p50), ms(t.lateness_ns.p99), ms(t.lateness_ns.max)),
            format!("{} / {} / {}", ms(t.exec_ns.p50), ms(t.exec_ns.p99), ms(t.exec_ns.max)),
        );
    }
}

pub fn check(a: CheckArgs) -> anyhow::Result<ExitCode> {
    let plan = load(&a.diagram)?;
    out!("{}", describe(&plan));
    Ok(ExitCode::SUCCESS)
}

/// The text `rexy check` prints: each task with its blocks in execution order and where every
/// connected input comes from.
pub fn describe(plan: &Plan) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "{}: valid; tick {}, {} task(s)", plan.path.display(), ms(plan.tick_ns), plan.tasks.len());
    for t in &plan.tasks {
        let _ = writeln!(
            s,
            "\ntask {}: period {} (factor {}), priority {}, offset {}",
            t.name,
            ms(t.period_ns),
            t.factor,
            t.priority,
            ms(t.offset_ns)
        );
        // Which block and port writes each slot.
        let owner = |slot: usize| {
            t.blocks
                .iter()
                .find(|b| b.outputs.contains(&slot))
                .map(|b| (b.name.as_str(), b.spec.outputs[slot - b.outputs.start].name))
        };
        let w = t.blocks.iter().map(|b| b.name.len()).max().unwrap_or(4);
        let tw = t.blocks.iter().map(|b| b.spec.name.len()).max().unwrap_or(4);
        for (i, b) in t.blocks.iter().enumerate() {
            let srcs: Vec<String> = b
                .spec
                .inputs
                .iter()
                .zip(&b.inputs)
                .filter_map(|(p, &slot)| owner(slot).map(|(bn, pn)| format!("{} <- {bn}.{pn}", p.name)))
                .collect();
            let _ = writeln!(s, "  {:>3}. {:<w$}  {:<tw$}  {}", i + 1, b.name, b.spec.name, srcs.join(", "));
        }
    }
    if !plan.files.is_empty() {
        let _ = writeln!(s, "\nfiles loaded:");
        for f in &plan.files {
            let _ = writeln!(s, "  {} ({} bytes)", f.path.display(), f.contents.len());
        }
    }
    s
}

pub fn blocks(a: BlocksArgs) -> anyhow::Result<ExitCode> {
    let registry = crate::registry::all();
    if a.markdown {
        out!("{}", rexy_runtime::docs::reference_markdown(&registry));
        return Ok(ExitCode::SUCCESS);
    }
    match a.type_name {
        None => out!("{}", rexy_runtime::docs::block_list(&registry)),
        Some(t) => {
            let (spec, origin) = match t.as_str() {
                "Inport" => (&rexy_runtime::handoff::INPORT_SPEC, "rexy-runtime"),
                "Outport" => (&rexy_runtime::handoff::OUTPORT_SPEC, "rexy-runtime"),
                _ => match registry.get(&t) {
                    Some(e) => (e.spec, e.origin),
                    None => {
                        let hint = registry.closest(&t).map(|c| format!(" (did you mean `{c}`?)")).unwrap_or_default();
                        return Err(invalid(format!("unknown block type `{t}`{hint}; `rexy blocks` lists them")));
                    }
                },
            };
            out!("{}", rexy_runtime::docs::block_markdown(spec, origin));
        }
    }
    Ok(ExitCode::SUCCESS)
}
