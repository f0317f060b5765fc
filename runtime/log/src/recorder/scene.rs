//! Scene extensions on the consumer's thread: a block's [`SceneFn`], called with the outputs a
//! tick recorded (decimated to the recorder's scene period), becomes Foxglove messages on any
//! [`MessageSink`]: one `foxglove.FrameTransform` per frame on `/{task}/{block}/tf/{child}`,
//! and the block's cylinders as one `foxglove.SceneUpdate` on `/{task}/{block}/scene` when
//! they change, and once a second of nominal time. Channels are announced when first drawn.

use super::messages::{ChannelDef, MessageSink, PortEnc, frame_topic, scene_topic};
use super::task::restore_value;
use crate::foxglove;
use rexy_runtime::scene::{SceneFn, SceneItem};
use rexy_runtime::{SignalType, Value};
use std::collections::BTreeMap;

/// The scene state of one block.
pub(super) struct SceneEnc<C> {
    task: String,
    block: String,
    f: SceneFn,
    /// Draw every this many ticks.
    every: u64,
    counter: u64,
    /// The block's outputs, restored from a sample.
    values: Vec<Value>,
    items: Vec<SceneItem>,
    frames_channels: BTreeMap<String, C>,
    scene_channel: Option<C>,
    last_cylinders: Vec<SceneItem>,
    last_scene_t: Option<u64>,
    msg: Vec<u8>,
}

impl<C: Copy> SceneEnc<C> {
    /// The scene of block `block` of task `task` with outputs `outputs`, drawn every `every` ticks.
    pub fn new(task: &str, block: &str, f: SceneFn, every: u64, outputs: &[(&'static str, SignalType)]) -> Self {
        SceneEnc {
            task: task.to_string(),
            block: block.to_string(),
            f,
            every,
            counter: 0,
            values: outputs.iter().map(|(_, ty)| Value::zero(*ty)).collect(),
            items: Vec::new(),
            frames_channels: BTreeMap::new(),
            scene_channel: None,
            last_cylinders: Vec::new(),
            last_scene_t: None,
            msg: Vec::new(),
        }
    }

    /// One recorded tick of the block (`data`: the sample's bits, `ports`: where its outputs
    /// are): draws when due. `seq`: the sequence number the block's messages carry now.
    pub fn tick<S: MessageSink<Channel = C>>(
        &mut self,
        sink: &mut S,
        ports: &[PortEnc],
        data: &[u64],
        seq: u32,
        t: u64,
    ) -> Result<(), S::Error> {
        let due = self.counter.is_multiple_of(self.every);
        self.counter += 1;
        if !due {
            return Ok(());
        }
        for (p, v) in ports.iter().zip(self.values.iter_mut()) {
            restore_value(v, p.bits(data));
        }
        self.items.clear();
        (self.f)(&self.block, &self.values, &mut self.items);
        // Frames: one FrameTransform message per frame.
        for item in &self.items {
            if !foxglove::frame_transform(&mut self.msg, t, item) {
                continue;
            }
            let SceneItem::Frame { child, .. } = item else { continue };
            let channel = match self.frames_channels.get(child) {
                Some(c) => *c,
                None => {
                    let c = sink.add_channel(&ChannelDef {
                        topic: &frame_topic(&self.task, &self.block, child),
                        schema_name: foxglove::FRAME_TRANSFORM_NAME,
                        schema: foxglove::FRAME_TRANSFORM_SCHEMA.as_bytes(),
                    })?;
                    *self.frames_channels.entry(child.clone()).or_insert(c)
                }
            };
            sink.write(channel, seq, t, &self.msg)?;
        }
        // Cylinders: when they change, and once a second of nominal time.
        let cylinders: Vec<SceneItem> =
            self.items.iter().filter(|i| matches!(i, SceneItem::Cylinder { .. })).cloned().collect();
        let stale = self.last_scene_t.is_none_or(|t0| t >= t0 + 1_000_000_000);
        if !cylinders.is_empty() && (stale || cylinders != self.last_cylinders) {
            if foxglove::scene_update(&mut self.msg, t, &cylinders) > 0 {
                let channel = match self.scene_channel {
                    Some(c) => c,
                    None => {
                        let c = sink.add_channel(&ChannelDef {
                            topic: &scene_topic(&self.task, &self.block),
                            schema_name: foxglove::SCENE_UPDATE_NAME,
                            schema: foxglove::SCENE_UPDATE_SCHEMA.as_bytes(),
                        })?;
                        *self.scene_channel.insert(c)
                    }
                };
                sink.write(channel, seq, t, &self.msg)?;
            }
            self.last_scene_t = Some(t);
            self.last_cylinders = cylinders;
        }
        Ok(())
    }
}
