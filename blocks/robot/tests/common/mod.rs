//! Helpers shared by the integration tests.
#![allow(dead_code)]

use rexy_robot::model::{self, Robot};
use std::path::{Path, PathBuf};

pub fn robot_dir(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../diagrams/robots").join(name)
}

pub fn shipped(name: &str) -> Robot {
    let dir = robot_dir(name);
    model::load(&dir.join("dh.csv"), Some(&dir.join("comp.csv")), Some(&dir.join("limits.csv"))).unwrap()
}

/// A JOG sample with command `dx`, enabled, every other input empty (zero).
pub fn input<'a>(dx: &'a [f64]) -> rexy_robot::jog::JogInput<'a> {
    rexy_robot::jog::JogInput {
        q_init: &[],
        dx,
        enable: true,
        reset: false,
        critfcn_w: 0.0,
        dw_dq: &[],
        int_stop: false,
        p: &[],
    }
}
