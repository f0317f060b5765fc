//! Signal routing: `SSW`, REXYGEN's simple switch between two real signals.

use rexy_runtime::{Block, BlockSpec, InitCtx, InitError, Io, PortSpec, StepCtx};

/// `SSW`: y = SW ? u2 : u1.
pub struct Ssw;

static SSW_SPEC: BlockSpec = BlockSpec {
    name: "SSW",
    summary: "Simple switch (REXYGEN SSW): y = u1 when SW = off, u2 when SW = on.",
    doc: "Selects one of two real inputs on every tick, with no transition (REXYGEN's SWR is \
          the variant that ramps between them): `SW = off` (or unconnected) selects `u1`, \
          `SW = on` selects `u2`. The SW convention is REXYGEN's.",
    inputs: &[
        PortSpec::real("u1", "selected when SW = off"),
        PortSpec::real("u2", "selected when SW = on"),
        PortSpec::boolean("SW", "the selector"),
    ],
    outputs: &[PortSpec::real("y", "the selected input")],
    params: &[],
};

impl Block for Ssw {
    fn spec() -> &'static BlockSpec {
        &SSW_SPEC
    }
    fn init(_ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        Ok(Ssw)
    }
    fn step(&mut self, _ctx: &StepCtx, io: &mut Io<'_>) {
        let y = if io.boolean(2) { io.real(1) } else { io.real(0) };
        io.set_real(0, y);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rexy_runtime::testing::Harness;

    #[test]
    fn ssw_selects_by_sw() {
        let mut h = Harness::new::<Ssw>(&[], 0.01).unwrap();
        h.set_real("u1", 1.0);
        h.set_real("u2", 2.0);
        h.step();
        assert_eq!(h.real("y"), 1.0);
        h.set_bool("SW", true);
        h.step();
        assert_eq!(h.real("y"), 2.0);
    }
}
