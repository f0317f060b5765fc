//! A plugin block's step and update, called through the ABI, allocate nothing on the
//! executive's side: a counting global allocator (the host's; a plugin has its own standard
//! library and allocator) over many ticks of a diagram with the test plugin's blocks (reals, a
//! vector output sized at init from a file read through the host) and the scaffold's template
//! block compiled in through the `PluginBlock` adapter.

mod plugin_util;

#[allow(dead_code)]
#[path = "../templates/plugin/src/lib.rs"]
mod template;

use rexy_runtime::Value;
use rexy_runtime::block::DiskFiles;
use rexy_runtime::diagram::load_str;
use rexy_runtime::exec::task::TaskRunner;
use rexy_runtime::testing::CountingAlloc;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc::new();

#[test]
fn plugin_blocks_allocate_nothing_per_tick() {
    let lib = plugin_util::fixture("test_blocks");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("numbers.txt"), "1\n2\n3\n4\n5\n6\n").unwrap();
    let mut registry = rexy::registry::assemble(
        |r| {
            r.add_compiled::<template::NewBlock>("template").unwrap();
        },
        &[],
    )
    .unwrap();
    registry.load_plugin(&lib, "test_blocks", false).unwrap();
    let text = "[executive]\ntick = 0.001\n[[task]]\nname = \"fast\"\n\
        [[task.block]]\nname = \"s\"\ntype = \"SINE\"\nparams = { freq = 3.0 }\n\
        [[task.block]]\nname = \"p\"\ntype = \"PANICKY\"\n\
        [[task.block]]\nname = \"f\"\ntype = \"FILESUM\"\nparams = { file = \"numbers.txt\" }\n\
        [[task.block]]\nname = \"n\"\ntype = \"NEW_BLOCK\"\nparams = { gain = 3.0 }\n\
        [[task.block]]\nname = \"g\"\ntype = \"GAIN\"\nparams = { k = 2.0 }\n\
        [[task.link]]\nfrom = \"s.y\"\nto = [\"p.u\", \"f.scale\", \"n.u\"]\n\
        [[task.link]]\nfrom = \"p.y\"\nto = \"g.u\"\n";
    let plan = load_str(&dir.path().join("t.toml"), text, &registry, &DiskFiles).unwrap_or_else(|e| panic!("{e}"));
    let mut runners: Vec<TaskRunner> =
        plan.tasks.into_iter().map(|t| TaskRunner::new(t, Vec::new(), rexy_runtime::record::RunMode::Sim)).collect();
    let r = &mut runners[0];
    r.reset();
    r.step_blocks(0, 0);
    r.finish_tick(0, 0, 0, 0);
    let before = ALLOC.count();
    let mut faults = 0;
    for k in 1..20_000u64 {
        faults += r.step_blocks(k, k * 1_000_000);
        r.finish_tick(k, k * 1_000_000, 0, 0);
    }
    let after = ALLOC.count();
    assert_eq!(faults, 0);
    assert_eq!(after - before, 0, "allocations during 20000 ticks");
    // The counter does count.
    drop(std::hint::black_box(vec![0u8; 16]));
    assert!(ALLOC.count() > after, "the counting allocator missed an allocation");
    // The blocks really ran: outputs follow the sine of the last tick.
    let out = |name: &str, port: usize| {
        let b = r.plan.blocks.iter().find(|b| b.name == name).unwrap();
        r.plan.signals[b.outputs.start + port].clone()
    };
    let s = out("s", 0).as_real();
    assert!(s != 0.0);
    assert_eq!(out("p", 0).as_real(), s);
    assert_eq!(out("g", 0).as_real(), 2.0 * s);
    assert_eq!(out("n", 0).as_real(), 3.0 * s);
    match out("f", 0) {
        Value::Vector(v) => assert_eq!(v.as_slice(), &[s, 2.0 * s, 3.0 * s, 4.0 * s, 5.0 * s, 6.0 * s]),
        v => panic!("{v:?}"),
    }
    assert_eq!(out("f", 1).as_real(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0].iter().map(|x| x * s).sum::<f64>());
}
