//! Scene extensions: what a block type can add to a log beyond its signals, so a viewer can
//! draw the robot (joint frames) and its world (obstacles).
//!
//! A block type registers a [`SceneFn`] beside its constructor ([`crate::Registry::add_scene`]).
//! The logger calls it on its own thread, never on the task's, with the outputs a tick
//! recorded, and writes the items as Foxglove `FrameTransform` and `SceneUpdate` messages.

use crate::signal::Value;

/// Something to draw.
#[derive(Debug, Clone, PartialEq)]
pub enum SceneItem {
    /// A coordinate frame `child` placed in `parent`: `parent_from_child`.
    Frame {
        parent: String,
        child: String,
        translation: [f64; 3],
        /// Quaternion x, y, z, w.
        rotation: [f64; 4],
    },
    /// An infinite-looking cylinder (drawn with a finite `height`), centred at `center` in
    /// `frame`, its axis along the local z of `rotation`.
    Cylinder {
        id: String,
        frame: String,
        center: [f64; 3],
        rotation: [f64; 4],
        diameter: f64,
        height: f64,
        /// RGBA in 0..1.
        color: [f64; 4],
    },
}

/// Builds scene items for block `block_name` from one tick's outputs (in the block's port
/// order). Runs on the logger thread; may allocate.
pub type SceneFn = fn(block_name: &str, outputs: &[Value], out: &mut Vec<SceneItem>);
