//! Lock-free latest-value hand-offs between tasks (REXYGEN's Outport → Inport pairs).
//!
//! Each writer→reader pair is a wait-free triple buffer: the writer copies the new value into
//! its back buffer and publishes; the reader picks up the newest published value when its tick
//! starts. Neither side waits, locks or allocates (values are pre-sized at load and copied in
//! place).

use crate::signal::Value;

/// The writing end, owned by the Outport's task.
pub struct Writer {
    input: triple_buffer::Input<Value>,
}

/// The reading end, owned by the Inport's task.
pub struct Reader {
    output: triple_buffer::Output<Value>,
    /// Number of publications seen (0 until the writer first publishes).
    pub updates: u64,
}

/// A hand-off channel initialised with `initial` (the value the reader sees until the writer
/// publishes).
pub fn channel(initial: &Value) -> (Writer, Reader) {
    let (input, output) = triple_buffer::triple_buffer(initial);
    (Writer { input }, Reader { output, updates: 0 })
}

impl Writer {
    /// Publishes a copy of `v` (no allocation: same type and size as the channel's value).
    pub fn publish(&mut self, v: &Value) {
        self.input.input_buffer_mut().copy_from(v);
        self.input.publish();
    }
}

impl Reader {
    /// Copies the newest published value into `dst`. Returns true if it was new.
    pub fn read_into(&mut self, dst: &mut Value) -> bool {
        let fresh = self.output.update();
        if fresh {
            self.updates += 1;
        }
        dst.copy_from(self.output.output_buffer());
        fresh
    }
}
