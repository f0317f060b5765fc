//! Criterion benchmarks: kinematics alone, the factorisation, and the whole JOG core step on
//! the KUKA LBR iiwa (7 joints) and the 6-axis industrial arm, with changing joint positions.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{SMatrix, SVector};
use rexy_robot::jog::{JogCore, JogInput, JogParams};
use rexy_robot::model;
use rexy_robot::solve::Factor;
use std::hint::black_box;
use std::path::Path;

fn robot(name: &str) -> model::Robot {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../diagrams/robots").join(name);
    model::load(&dir.join("dh.csv"), Some(&dir.join("comp.csv")), Some(&dir.join("limits.csv"))).unwrap()
}

fn bench_step<const N: usize>(c: &mut Criterion, name: &str, optimize: bool) {
    let r = robot(name);
    let mut jog = JogCore::<N>::new(&r, JogParams { optimize, ..JogParams::default() }).unwrap();
    let q0 = SVector::<f64, N>::from_fn(|i, _| 0.4 * ((i + 1) as f64).sin());
    jog.set_q(&q0);
    let g = [0.01; N];
    let mut j = SMatrix::<f64, 6, N>::zeros();
    c.bench_function(&format!("{name}: fk_jac"), |b| b.iter(|| black_box(jog.kin.fk_jac(black_box(&q0), &mut j))));
    jog.kin.fk_jac(&q0, &mut j);
    c.bench_function(&format!("{name}: factor J J^T"), |b| b.iter(|| black_box(Factor::new(black_box(&j), 6, 0.0))));
    let mut k = 0u64;
    c.bench_function(&format!("{name}: JOG step (optimize={optimize})"), |b| {
        b.iter(|| {
            k += 1;
            let s = if (k / 1000).is_multiple_of(2) { 1.0 } else { -1.0 };
            let dx = [0.05 * s, -0.03 * s, 0.04 * s, 0.1 * s, -0.1 * s, 0.05 * s];
            let inp = JogInput {
                q_init: &[],
                dx: &dx,
                enable: true,
                reset: false,
                critfcn_w: 0.0,
                dw_dq: &g,
                gradient_age: 0,
                int_stop: false,
                p: &[],
            };
            black_box(jog.step(&inp, 0.001).dq[0])
        })
    });
}

fn benches(c: &mut Criterion) {
    bench_step::<7>(c, "iiwa7", false);
    bench_step::<7>(c, "iiwa7", true);
    bench_step::<6>(c, "industrial6", false);
}

criterion_group! {
    name = jog;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = benches
}
criterion_main!(jog);
