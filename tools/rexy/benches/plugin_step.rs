//! The cost of calling a block through the plugin ABI: one `step` of `y = gain * u`
//! - as rexy-std's built-in `GAIN` (a `Block`),
//! - as the scaffold's template block compiled in (`Registry::add_compiled`, no ABI),
//! - as the same source built by `rexy new-block` into a plugin library and loaded
//!   (`Registry::load_plugin`: the host's tables over `Io`, `extern "C"` calls, the plugin's
//!   `catch_unwind`).
//!
//! The overhead of a loaded plugin is the third figure minus the second.
//!
//!     cargo bench -p rexy --bench plugin_step

#[path = "../tests/plugin_util/mod.rs"]
mod plugin_util;

// The template's unit tests are not run here (its `use`s for them would look unused).
#[allow(dead_code, unused_imports)]
#[path = "../templates/plugin/src/lib.rs"]
mod template;

use criterion::{Criterion, criterion_group, criterion_main};
use rexy_runtime::block::{Block, DiskFiles, InitCtx, Io, StepCtx, params_with_defaults};
use rexy_runtime::{ParamValue, Registry, Value};
use std::hint::black_box;
use std::path::Path;

/// The scaffold's block built as a plugin library (once, into target/plugin-tests/bench).
fn plugin_library() -> std::path::PathBuf {
    let root = plugin_util::plugin_target().join("bench");
    let src = root.join("benchgain");
    if !src.join("Cargo.toml").is_file() {
        let _ = std::fs::remove_dir_all(&src);
        let out = plugin_util::rexy(&["new-block", "BENCHGAIN", "--dir", src.to_str().unwrap()]);
        assert!(out.status.success(), "{}", plugin_util::text(&out.stderr));
    }
    plugin_util::build_plugin(&src, "benchgain", &root.join("target"))
}

fn build(registry: &Registry, type_name: &str, param: &str) -> Box<dyn Block> {
    let e = registry.get(type_name).unwrap_or_else(|| panic!("{type_name}"));
    let params = params_with_defaults(e.spec, &[(param, ParamValue::Real(1.5))]);
    let mut ctx = InitCtx::new("b", e.spec, 0.001, &params, Path::new("."), &DiskFiles);
    (e.build)(&mut ctx).unwrap_or_else(|err| panic!("{err}"))
}

fn bench(c: &mut Criterion) {
    let mut registry = rexy::registry::assemble(
        |r| {
            r.add_compiled::<template::NewBlock>("template").unwrap();
        },
        &[],
    )
    .unwrap();
    registry.load_plugin(&plugin_library(), "benchgain", false).unwrap();
    let mut g = c.benchmark_group("plugin_step");
    for (label, type_name, param) in
        [("builtin_GAIN", "GAIN", "k"), ("compiled_in", "NEW_BLOCK", "gain"), ("plugin_abi", "BENCHGAIN", "gain")]
    {
        let mut block = build(&registry, type_name, param);
        let mut signals = vec![Value::Real(0.25), Value::Real(0.0)];
        let inputs = [0usize];
        let mut ctx = StepCtx { tick: 0, t_ns: 0, period_s: 0.001 };
        g.bench_function(label, |b| {
            b.iter(|| {
                ctx.tick += 1;
                let mut io = Io::new(black_box(&mut signals), 1, 2, &inputs);
                block.step(black_box(&ctx), &mut io);
            })
        });
        assert_eq!(signals[1].as_real(), 1.5 * 0.25, "{label} computed y");
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().without_plots().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
