//! Real-time set-up seen from outside: the CPU wake-up latency request is in force while held
//! (read back from `/dev/cpu_dma_latency`, where this process may open it), and a task with
//! `cpu = N` runs every tick on CPU N (the CPU each tick ran on, as the kernel reports it).

mod common;

use rexy_runtime::block::DiskFiles;
use rexy_runtime::diagram::load_str;
use rexy_runtime::exec::realtime::{CpuLatency, allowed_cpus};
use rexy_runtime::exec::{RunOptions, run_realtime};
use rexy_runtime::{Block, BlockSpec, InitCtx, InitError, Io, PortSpec, StepCtx, ports};
use std::io::Read;
use std::path::Path;

fn current_request() -> Option<i32> {
    let mut b = [0u8; 4];
    std::fs::File::open("/dev/cpu_dma_latency").ok()?.read_exact(&mut b).ok()?;
    Some(i32::from_ne_bytes(b))
}

#[test]
fn the_latency_request_is_zero_while_held() {
    match CpuLatency::hold() {
        Ok(held) => {
            assert_eq!(current_request(), Some(0), "the kernel's PM QoS request while held");
            drop(held);
        }
        // Not allowed here (not root, no such file): the reason names the file.
        Err(e) => assert!(e.contains("/dev/cpu_dma_latency"), "{e}"),
    }
}

/// Outputs the CPU its step ran on.
struct TCpu;
static TCPU: BlockSpec = BlockSpec { name: "TCPU", summary: "cpu", doc: "", inputs: &[], outputs: CPU, params: &[] };
ports! { outputs CPU { CPU_Y: Real = PortSpec::real("y", "CPU of this step") } }
impl Block for TCpu {
    fn spec() -> &'static BlockSpec {
        &TCPU
    }
    fn init(_: &mut InitCtx<'_>) -> Result<Self, InitError> {
        Ok(TCpu)
    }
    fn step(&mut self, _: &StepCtx, io: &mut Io<'_>) {
        // SAFETY: sched_getcpu has no preconditions.
        io.set(CPU_Y, f64::from(unsafe { libc::sched_getcpu() }));
    }
}

#[test]
fn a_task_with_a_cpu_runs_on_it() {
    let cpu = *allowed_cpus().last().unwrap();
    let text = format!(
        "[executive]\ntick = 0.001\n[[task]]\nname = \"fast\"\ncpu = {cpu}\n[[task.block]]\nname = \"c\"\ntype = \"TCPU\"\n"
    );
    let mut registry = common::registry();
    registry.add::<TCpu>("test").unwrap();
    let plan = load_str(Path::new("cpu.toml"), &text, &registry, &DiskFiles).unwrap();
    let (recorder, trace, _) = common::mem_recorder();
    let opts = RunOptions { duration_ns: Some(100_000_000), realtime: true, ..Default::default() };
    let stats = run_realtime(plan, &opts, vec![recorder]).unwrap();
    let refused = format!("CPU {cpu} refused");
    assert!(!stats.warnings.iter().any(|w| w.contains(&refused)), "{:?}", stats.warnings);
    let cpus: Vec<f64> = trace.lock().unwrap().iter().map(|(_, _, s)| s[0].as_real()).collect();
    assert!(cpus.len() > 10);
    assert!(cpus.iter().all(|&c| c == cpu as f64), "ticks ran on {cpus:?}, not only CPU {cpu}");
}
