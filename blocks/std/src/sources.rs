//! Sources: blocks without inputs. Constants (`CNR`, `CNB`, `CNI` as in REXYGEN, and rexy's
//! vector constant `CNV`) and time signals for jog commands (`STEP`, `RAMP`, `SINE`, `PULSE`,
//! rexy's own), which read the tick's nominal time `StepCtx::t_ns` (0 at the first tick of a
//! run), so they are exact and deterministic in `--sim`.

use crate::util::{s_to_ns, t_s};
use rexy_runtime::{
    Block, BlockSpec, InitCtx, InitError, Io, ParamDefault, ParamKind, ParamSpec, PortSpec, SignalType, StepCtx, ports,
};

// ---------------------------------------------------------------- CNR, CNB, CNI

/// `CNR`: a real constant.
pub struct Cnr {
    ycn: f64,
}

impl Cnr {
    ports! {
        outputs OUTPUTS {
            Y: Real = PortSpec::real("y", "the constant `ycn`").constant()
        }
    }
}

static CNR_SPEC: BlockSpec = BlockSpec {
    name: "CNR",
    summary: "Real constant (REXYGEN CNR): y = ycn.",
    doc: "Outputs the value of parameter `ycn` on every tick.\n\n\
          As REXYGEN's CNR. Name instances with a suffix saying what they hold (`CNR_sp`).",
    inputs: &[],
    outputs: Cnr::OUTPUTS,
    params: &[ParamSpec::new("ycn", ParamKind::Real, ParamDefault::Real(0.0), "the value")],
};

impl Block for Cnr {
    fn spec() -> &'static BlockSpec {
        &CNR_SPEC
    }
    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        Ok(Cnr { ycn: ctx.real("ycn") })
    }
    fn step(&mut self, _ctx: &StepCtx, io: &mut Io<'_>) {
        io.set(Self::Y, self.ycn);
    }
}

/// `CNB`: a Boolean constant.
pub struct Cnb {
    ycn: bool,
}

impl Cnb {
    ports! {
        outputs OUTPUTS {
            Y: Bool = PortSpec::boolean("Y", "the constant `YCN`").constant()
        }
    }
}

static CNB_SPEC: BlockSpec = BlockSpec {
    name: "CNB",
    summary: "Boolean constant (REXYGEN CNB): Y = YCN.",
    doc: "Outputs the value of parameter `YCN` on every tick. As REXYGEN's CNB.",
    inputs: &[],
    outputs: Cnb::OUTPUTS,
    params: &[ParamSpec::new("YCN", ParamKind::Bool, ParamDefault::Bool(false), "the value")],
};

impl Block for Cnb {
    fn spec() -> &'static BlockSpec {
        &CNB_SPEC
    }
    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        Ok(Cnb { ycn: ctx.boolean("YCN") })
    }
    fn step(&mut self, _ctx: &StepCtx, io: &mut Io<'_>) {
        io.set(Self::Y, self.ycn);
    }
}

/// `CNI`: an integer constant.
pub struct Cni {
    icn: i64,
}

impl Cni {
    ports! {
        outputs OUTPUTS {
            Y: Int = PortSpec::int("y", "the constant `icn`").constant()
        }
    }
}

static CNI_SPEC: BlockSpec = BlockSpec {
    name: "CNI",
    summary: "Integer constant (REXYGEN CNI): y = icn.",
    doc: "Outputs the value of parameter `icn` on every tick. As REXYGEN's CNI (rexy's integers \
          are 64-bit).",
    inputs: &[],
    outputs: Cni::OUTPUTS,
    params: &[ParamSpec::new("icn", ParamKind::Int, ParamDefault::Int(0), "the value")],
};

impl Block for Cni {
    fn spec() -> &'static BlockSpec {
        &CNI_SPEC
    }
    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        Ok(Cni { icn: ctx.int("icn") })
    }
    fn step(&mut self, _ctx: &StepCtx, io: &mut Io<'_>) {
        io.set(Self::Y, self.icn);
    }
}

// ---------------------------------------------------------------- CNV

/// `CNV`: a vector constant.
pub struct Cnv {
    vcn: Vec<f64>,
}

impl Cnv {
    ports! {
        outputs OUTPUTS {
            Y_VEC: Vector = PortSpec::vector("yVec", "len(vcn)", "the constant vector `vcn`").constant()
        }
    }
}

static CNV_SPEC: BlockSpec = BlockSpec {
    name: "CNV",
    summary: "Vector constant (rexy's): yVec = vcn.",
    doc: "Outputs the list `vcn` as a column vector of `len(vcn)` elements on every tick.\n\n\
          rexy's own block; REXYGEN builds vector constants with CNA (`acn`) over shared memory. \
          An empty list is rejected (a vector port needs at least one element).",
    inputs: &[],
    outputs: Cnv::OUTPUTS,
    params: &[ParamSpec::new(
        "vcn",
        ParamKind::RealVec,
        ParamDefault::Required,
        "the elements, e.g. `[0.1, 0.0, 0.0]`",
    )],
};

impl Block for Cnv {
    fn spec() -> &'static BlockSpec {
        &CNV_SPEC
    }
    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        let vcn = ctx.real_vec("vcn").to_vec();
        if vcn.is_empty() {
            return Err(InitError::param("vcn", "give at least one element, e.g. `vcn = [0.0]`"));
        }
        ctx.set_output_type(Self::Y_VEC, SignalType::Vector(vcn.len()));
        Ok(Cnv { vcn })
    }
    fn step(&mut self, _ctx: &StepCtx, io: &mut Io<'_>) {
        io.set(Self::Y_VEC, &self.vcn);
    }
}

// ---------------------------------------------------------------- STEP

/// `STEP`: y0 before `t0`, y1 from `t0` on.
pub struct Step {
    t0_ns: u64,
    y0: f64,
    y1: f64,
}

impl Step {
    ports! {
        outputs OUTPUTS {
            Y: Real = PortSpec::real("y", "the step signal")
        }
    }
}

static STEP_SPEC: BlockSpec = BlockSpec {
    name: "STEP",
    summary: "Step signal (rexy's): y = y0 for t < t0, y1 from t0 on.",
    doc: "`t` is the tick's nominal time since the start of the run (`StepCtx::t_ns`), so the \
          step happens on the first tick whose time is at or after `t0` (compared in whole \
          nanoseconds, `t0` rounded to the nearest nanosecond). `t0 <= 0` gives `y1` from the \
          first tick.\n\nrexy's own source for jog commands (REXYGEN has no STEP block).",
    inputs: &[],
    outputs: Step::OUTPUTS,
    params: &[
        ParamSpec::new("t0", ParamKind::Real, ParamDefault::Real(0.0), "time of the step").unit("s"),
        ParamSpec::new("y0", ParamKind::Real, ParamDefault::Real(0.0), "value before `t0`"),
        ParamSpec::new("y1", ParamKind::Real, ParamDefault::Real(1.0), "value from `t0` on"),
    ],
};

impl Block for Step {
    fn spec() -> &'static BlockSpec {
        &STEP_SPEC
    }
    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        Ok(Step { t0_ns: s_to_ns(ctx.real("t0")), y0: ctx.real("y0"), y1: ctx.real("y1") })
    }
    fn step(&mut self, ctx: &StepCtx, io: &mut Io<'_>) {
        io.set(Self::Y, if ctx.t_ns >= self.t0_ns { self.y1 } else { self.y0 });
    }
}

// ---------------------------------------------------------------- RAMP

/// `RAMP`: y0 until `t0`, then slope `k` until `t1`, then hold.
pub struct Ramp {
    t0: f64,
    t1: f64,
    k: f64,
    y0: f64,
}

impl Ramp {
    ports! {
        outputs OUTPUTS {
            Y: Real = PortSpec::real("y", "the ramp signal")
        }
    }
}

static RAMP_SPEC: BlockSpec = BlockSpec {
    name: "RAMP",
    summary: "Ramp signal (rexy's): y = y0 + k (clamp(t, t0, t1) - t0).",
    doc: "`y = y0` for `t <= t0`; `y = y0 + k (t - t0)` for `t0 < t < t1`; \
          `y = y0 + k (t1 - t0)` (held) for `t >= t1`. `t1` left out means the ramp never \
          stops. `t` is the tick's nominal time since the start of the run, in seconds.\n\n\
          `t1 < t0` is rejected. rexy's own source for jog commands.",
    inputs: &[],
    outputs: Ramp::OUTPUTS,
    params: &[
        ParamSpec::new("t0", ParamKind::Real, ParamDefault::Real(0.0), "start of the ramp").unit("s"),
        ParamSpec::new("t1", ParamKind::Real, ParamDefault::Optional, "end of the ramp (then hold); never if left out")
            .unit("s"),
        ParamSpec::new("k", ParamKind::Real, ParamDefault::Real(1.0), "slope").unit("1/s"),
        ParamSpec::new("y0", ParamKind::Real, ParamDefault::Real(0.0), "initial value"),
    ],
};

impl Block for Ramp {
    fn spec() -> &'static BlockSpec {
        &RAMP_SPEC
    }
    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        let t0 = ctx.real("t0");
        let t1 = if ctx.param("t1").is_some() { ctx.real("t1") } else { f64::INFINITY };
        if t1 < t0 {
            return Err(InitError::param("t1", format!("must not be before t0 = {t0} s")));
        }
        Ok(Ramp { t0, t1, k: ctx.real("k"), y0: ctx.real("y0") })
    }
    fn step(&mut self, ctx: &StepCtx, io: &mut Io<'_>) {
        let t = t_s(ctx).clamp(self.t0, self.t1);
        io.set(Self::Y, self.y0 + self.k * (t - self.t0));
    }
}

// ---------------------------------------------------------------- SINE

/// `SINE`: offset + amp sin(2 pi freq t + phase).
pub struct Sine {
    amp: f64,
    omega: f64,
    phase: f64,
    offset: f64,
}

impl Sine {
    ports! {
        outputs OUTPUTS {
            Y: Real = PortSpec::real("y", "the sine signal")
        }
    }
}

static SINE_SPEC: BlockSpec = BlockSpec {
    name: "SINE",
    summary: "Sine signal (rexy's): y = offset + amp sin(2 pi freq t + phase).",
    doc: "`t` is the tick's nominal time since the start of the run, in seconds; at the first \
          tick `y = offset + amp sin(phase)`. A negative `freq` is rejected (use `phase` or a \
          negative `amp`).\n\nrexy's own source (REXYGEN's SG generator has a different \
          interface).",
    inputs: &[],
    outputs: Sine::OUTPUTS,
    params: &[
        ParamSpec::new("amp", ParamKind::Real, ParamDefault::Real(1.0), "amplitude"),
        ParamSpec::new("freq", ParamKind::Real, ParamDefault::Real(1.0), "frequency").unit("Hz").min(0.0),
        ParamSpec::new("phase", ParamKind::Real, ParamDefault::Real(0.0), "phase at t = 0").unit("rad"),
        ParamSpec::new("offset", ParamKind::Real, ParamDefault::Real(0.0), "value added"),
    ],
};

impl Block for Sine {
    fn spec() -> &'static BlockSpec {
        &SINE_SPEC
    }
    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        let freq = ctx.real("freq");
        if freq.is_nan() || freq < 0.0 {
            return Err(InitError::param("freq", "must be zero or positive"));
        }
        Ok(Sine {
            amp: ctx.real("amp"),
            omega: 2.0 * std::f64::consts::PI * freq,
            phase: ctx.real("phase"),
            offset: ctx.real("offset"),
        })
    }
    fn step(&mut self, ctx: &StepCtx, io: &mut Io<'_>) {
        io.set(Self::Y, self.offset + self.amp * (self.omega * t_s(ctx) + self.phase).sin());
    }
}

// ---------------------------------------------------------------- PULSE

/// `PULSE`: a train of rectangular pulses.
pub struct Pulse {
    amp: f64,
    offset: f64,
    period_ns: u64,
    width_ns: u64,
    delay_ns: u64,
    n: u64,
}

impl Pulse {
    ports! {
        outputs OUTPUTS {
            Y: Real = PortSpec::real("y", "the pulse signal"),
            ON: Bool = PortSpec::boolean("Y", "a pulse is on"),
        }
    }
}

static PULSE_SPEC: BlockSpec = BlockSpec {
    name: "PULSE",
    summary: "Pulse train (rexy's): y = offset + amp while a pulse is on, Y says when.",
    doc: "Pulse `j` (from 0) is on for `delay + j period <= t < delay + j period + width`; \
          `n > 0` limits the train to `n` pulses, `n = 0` repeats forever. While on: \
          `y = offset + amp`, `Y = on`; otherwise `y = offset`, `Y = off`. Times are compared \
          in whole nanoseconds (parameters rounded to the nearest nanosecond), so pulses on \
          the tick grid are exact.\n\n`width > period` is rejected; `width = period` is on \
          all the time once started. rexy's own source, e.g. for a jog command that pushes a \
          jog key repeatedly.",
    inputs: &[],
    outputs: Pulse::OUTPUTS,
    params: &[
        ParamSpec::new("amp", ParamKind::Real, ParamDefault::Real(1.0), "pulse height"),
        ParamSpec::new("offset", ParamKind::Real, ParamDefault::Real(0.0), "value between pulses"),
        ParamSpec::new("period", ParamKind::Real, ParamDefault::Real(1.0), "period of the train").unit("s").min(0.0),
        ParamSpec::new("width", ParamKind::Real, ParamDefault::Real(0.5), "duration of each pulse").unit("s").min(0.0),
        ParamSpec::new("delay", ParamKind::Real, ParamDefault::Real(0.0), "start of the first pulse")
            .unit("s")
            .min(0.0),
        ParamSpec::new("n", ParamKind::Int, ParamDefault::Int(0), "number of pulses, 0 = forever").min(0.0),
    ],
};

impl Block for Pulse {
    fn spec() -> &'static BlockSpec {
        &PULSE_SPEC
    }
    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        let (period, width) = (ctx.real("period"), ctx.real("width"));
        let period_ns = s_to_ns(period);
        if period_ns == 0 {
            return Err(InitError::param("period", "must be positive"));
        }
        let width_ns = s_to_ns(width);
        if width_ns > period_ns {
            return Err(InitError::param("width", format!("must not exceed the period ({period} s)")));
        }
        Ok(Pulse {
            amp: ctx.real("amp"),
            offset: ctx.real("offset"),
            period_ns,
            width_ns,
            delay_ns: s_to_ns(ctx.real("delay")),
            n: u64::try_from(ctx.int("n")).unwrap_or(0),
        })
    }
    fn step(&mut self, ctx: &StepCtx, io: &mut Io<'_>) {
        let on = match ctx.t_ns.checked_sub(self.delay_ns) {
            None => false,
            Some(since) => {
                let j = since / self.period_ns;
                (self.n == 0 || j < self.n) && since % self.period_ns < self.width_ns
            }
        };
        io.set(Self::Y, if on { self.offset + self.amp } else { self.offset });
        io.set(Self::ON, on);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rexy_runtime::ParamValue as P;
    use rexy_runtime::testing::Harness;

    #[test]
    fn constants_output_their_parameters() {
        let mut h = Harness::new::<Cnr>(&[("ycn", P::Real(-2.5))], 0.01).unwrap();
        h.step();
        assert_eq!(h.real("y"), -2.5);
        let mut h = Harness::new::<Cnb>(&[("YCN", P::Bool(true))], 0.01).unwrap();
        h.step();
        assert!(h.boolean("Y"));
        let mut h = Harness::new::<Cni>(&[("icn", P::Int(-7))], 0.01).unwrap();
        h.step();
        assert_eq!(h.int("y"), -7);
        let mut h = Harness::new::<Cnv>(&[("vcn", P::RealVec(vec![1.0, 2.0, 3.0]))], 0.01).unwrap();
        h.step();
        assert_eq!(h.vector("yVec"), &[1.0, 2.0, 3.0]);
    }

    #[test]
    fn cnv_rejects_an_empty_list() {
        let e = Harness::new::<Cnv>(&[("vcn", P::RealVec(vec![]))], 0.01).err().unwrap();
        assert!(e.to_string().contains("vcn"), "{e}");
    }

    #[test]
    fn step_switches_on_the_first_tick_at_t0() {
        let mut h =
            Harness::new::<Step>(&[("t0", P::Real(0.03)), ("y0", P::Real(-1.0)), ("y1", P::Real(2.0))], 0.01).unwrap();
        let ys: Vec<f64> = (0..5)
            .map(|_| {
                h.step();
                h.real("y")
            })
            .collect();
        assert_eq!(ys, [-1.0, -1.0, -1.0, 2.0, 2.0]);
    }

    #[test]
    fn ramp_starts_at_t0_and_holds_after_t1() {
        let mut h = Harness::new::<Ramp>(
            &[("t0", P::Real(0.1)), ("t1", P::Real(0.3)), ("k", P::Real(2.0)), ("y0", P::Real(1.0))],
            0.1,
        )
        .unwrap();
        let ys: Vec<f64> = (0..6)
            .map(|_| {
                h.step();
                h.real("y")
            })
            .collect();
        let want = [1.0, 1.0, 1.2, 1.4, 1.4, 1.4];
        for (y, w) in ys.iter().zip(want) {
            assert!((y - w).abs() < 1e-12, "{ys:?}");
        }
        assert!(Harness::new::<Ramp>(&[("t0", P::Real(1.0)), ("t1", P::Real(0.5))], 0.1).is_err());
    }

    #[test]
    fn ramp_without_t1_never_stops() {
        let mut h = Harness::new::<Ramp>(&[("k", P::Real(-0.5))], 1.0).unwrap();
        for _ in 0..101 {
            h.step();
        }
        assert_eq!(h.real("y"), -50.0);
    }

    #[test]
    fn sine_follows_the_formula() {
        let mut h = Harness::new::<Sine>(
            &[("amp", P::Real(2.0)), ("freq", P::Real(0.5)), ("phase", P::Real(0.3)), ("offset", P::Real(1.0))],
            0.05,
        )
        .unwrap();
        for k in 0..40 {
            h.step();
            let t = k as f64 * 0.05;
            let want = 1.0 + 2.0 * (std::f64::consts::PI * t + 0.3).sin();
            assert!((h.real("y") - want).abs() < 1e-9);
        }
        assert!(Harness::new::<Sine>(&[("freq", P::Real(-1.0))], 0.05).is_err());
    }

    #[test]
    fn pulse_width_equal_to_period_stays_on_and_n_zero_repeats_forever() {
        // width = period: on from `delay` on, for good.
        let mut h =
            Harness::new::<Pulse>(&[("period", P::Real(0.2)), ("width", P::Real(0.2)), ("delay", P::Real(0.3))], 0.1)
                .unwrap();
        let on: Vec<bool> = (0..30)
            .map(|_| {
                h.step();
                h.boolean("Y")
            })
            .collect();
        assert!(on[..3].iter().all(|b| !b) && on[3..].iter().all(|b| *b), "{on:?}");
        // n = 0 (the default): still pulsing after many periods, with the same duty cycle.
        let mut h = Harness::new::<Pulse>(&[("period", P::Real(0.4)), ("width", P::Real(0.1))], 0.1).unwrap();
        let on: Vec<bool> = (0..400)
            .map(|_| {
                h.step();
                h.boolean("Y")
            })
            .collect();
        for (k, b) in on.iter().enumerate() {
            assert_eq!(*b, k % 4 == 0, "tick {k}");
        }
    }

    #[test]
    fn pulse_train_counts_and_widths() {
        let mut h = Harness::new::<Pulse>(
            &[
                ("amp", P::Real(3.0)),
                ("offset", P::Real(-1.0)),
                ("period", P::Real(0.4)),
                ("width", P::Real(0.2)),
                ("delay", P::Real(0.1)),
                ("n", P::Int(2)),
            ],
            0.1,
        )
        .unwrap();
        let on: Vec<bool> = (0..12)
            .map(|_| {
                h.step();
                h.boolean("Y")
            })
            .collect();
        // t = 0.0 .. 1.1: pulses at [0.1, 0.3) and [0.5, 0.7), none after n = 2.
        let want = [false, true, true, false, false, true, true, false, false, false, false, false];
        assert_eq!(on, want);
        assert_eq!(h.real("y"), -1.0);
        assert!(Harness::new::<Pulse>(&[("width", P::Real(2.0))], 0.1).is_err());
        assert!(Harness::new::<Pulse>(&[("period", P::Real(0.0)), ("width", P::Real(0.0))], 0.1).is_err());
    }
}
