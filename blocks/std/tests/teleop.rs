//! TELEOP from outside: twists delivered through the client-input hub (as the live server's
//! network thread does) become `dX`, `ENABLE` and `age` tick by tick; a command not refreshed
//! within `timeout` ends; without a hub nothing arrives. (That its `step` allocates nothing
//! while another thread delivers is in tests/no_alloc.rs.)

use rexy_runtime::block::{DiskFiles, Io, params_with_defaults};
use rexy_runtime::external::ClientInputs;
use rexy_runtime::{Block, InitCtx, ParamValue as P, SignalType, StepCtx, Value};
use rexy_std::teleop::{AGE_NEVER, Teleop};
use std::path::Path;

/// The block (on `hub`, if any) and its three outputs.
fn teleop(hub: Option<&ClientInputs>, timeout: f64) -> (Teleop, Vec<Value>) {
    let params = params_with_defaults(Teleop::spec(), &[("timeout", P::Real(timeout))]);
    let mut ctx = InitCtx::new("TELEOP", Teleop::spec(), 0.001, &params, Path::new("."), &DiskFiles).with_inputs(hub);
    let block = Teleop::init(&mut ctx).unwrap();
    let (_, outs) = ctx.port_types().unwrap();
    assert_eq!(outs, [SignalType::Vector(6), SignalType::Bool, SignalType::Real]);
    (block, outs.into_iter().map(Value::zero).collect())
}

fn step(b: &mut Teleop, signals: &mut [Value], tick: u64) -> (Vec<f64>, bool, f64) {
    let ctx = StepCtx { tick, t_ns: tick * 1_000_000, period_s: 0.001 };
    b.step(&ctx, &mut Io::new(signals, 0, 3, &[]));
    (signals[0].as_slice().to_vec(), signals[1].as_bool(), signals[2].as_real())
}

#[test]
fn twists_become_dx_while_fresh_and_end_after_the_timeout() {
    let hub = ClientInputs::new();
    let (mut b, mut s) = teleop(Some(&hub), 0.25);
    assert_eq!(step(&mut b, &mut s, 0), (vec![0.0; 6], false, AGE_NEVER), "nothing before the first message");
    hub.deliver("/teleop", br#"{"linear":{"x":0.1,"y":-0.2},"angular":{"z":0.3}}"#);
    hub.deliver("/teleop", br#"{"linear":{"x":0.05}}"#); // newer: wins
    let twist = vec![0.05, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(step(&mut b, &mut s, 10), (twist.clone(), true, 0.0));
    let (dx, en, age) = step(&mut b, &mut s, 260);
    assert_eq!((dx, en), (twist.clone(), true), "250 ms old: still within the timeout");
    assert!((age - 0.25).abs() < 1e-12, "{age}");
    assert_eq!(step(&mut b, &mut s, 261), (vec![0.0; 6], false, 0.251), "ended");
    hub.deliver("/teleop", b"not json");
    hub.deliver("/elsewhere", br#"{"linear":{"x":1}}"#);
    assert!(!step(&mut b, &mut s, 300).1, "a bad message or another topic does not refresh the command");
    hub.deliver("/teleop", br#"{"angular":{"x":-1}}"#);
    assert_eq!(step(&mut b, &mut s, 400), (vec![0.0, 0.0, 0.0, -1.0, 0.0, 0.0], true, 0.0));
    b.reset();
    assert_eq!(step(&mut b, &mut s, 401), (vec![0.0; 6], false, AGE_NEVER));
}

#[test]
fn without_a_live_connection_teleop_outputs_zeros_and_enable_false() {
    let (mut b, mut s) = teleop(None, 0.25);
    for k in 0..100 {
        assert_eq!(step(&mut b, &mut s, k), (vec![0.0; 6], false, AGE_NEVER));
    }
}
