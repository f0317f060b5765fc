//! The `JOG` block: the paper's ports and parameters around [`crate::jog`]. `init` reads the
//! robot files ([`crate::model::load_robot`], through [`InitCtx::read_file`], so they are
//! logged), sizes the ports and builds the fixed-size core; `step` copies inputs in, steps the
//! core, copies outputs out. The ports are declared once with [`ports!`]: their handles
//! ([`Q_INIT`], ..., [`MANIP`]) are what `step` and the scene read and write.

use crate::jog::{AnyJog, JogInput, JogMode, JogParams};
use crate::model::{self, Robot, load_robot};
use crate::userframe::UserFrame;
use rexy_runtime::param::{ParamDefault as D, ParamKind as K};
use rexy_runtime::port::{Matrix, Out};
use rexy_runtime::{
    Block, BlockSpec, InitCtx, InitError, Io, ParamSpec, PortDefault, PortSpec, SignalType, StepCtx, ports,
};

ports! {
    /// JOG's inputs, the paper's names.
    pub inputs INPUTS {
        Q_INIT: Vector = PortSpec::vector("Q_init", "numOfJoints", "initial joint positions for the integration (taken at the first step and while RESET)").unit("rad | m"),
        DX: Vector = PortSpec::vector("dX", "6", "end-effector jogging velocity in the JOGmode frame (vx vy vz wx wy wz; the first numOfCtrDoFs entries are used)").unit("m/s, rad/s"),
        ENABLE: Bool = PortSpec::boolean("ENABLE", "enable the motion; false holds Q with dQ = 0").default(PortDefault::Bool(true)),
        RESET: Bool = PortSpec::boolean("RESET", "reset: Q = Q_init, dQ = 0, singularity latch cleared"),
        CRIT_W: Real = PortSpec::real("critFcn_W", "value of the objective w (from critFcn; checked for finiteness when optimize)"),
        CRIT_DW: Vector = PortSpec::vector("critFcn_dW_dQ", "numOfJoints", "gradient dw/dQ projected into the null space when optimize (eq. 8)"),
        INT_STOP: Bool = PortSpec::boolean("intStop", "stop integrating Q (dQ is still computed; for testing)"),
        P: Matrix = PortSpec::matrix("P", "6x6", "JOGmode 3 (user-defined): maps the base-frame twist to the controlled rates, J = P J_e^b"),
    }
    /// JOG's outputs, the paper's names.
    pub outputs OUTPUTS {
        Q: Vector = PortSpec::vector("Q", "numOfJoints", "demanded joint positions (integrated dQ)").unit("rad | m"),
        DQ: Vector = PortSpec::vector("dQ", "numOfJoints", "demanded joint velocities").unit("rad/s | m/s"),
        X: Vector = PortSpec::vector("X", "6", "end-effector pose at Q: x, y, z, gamma, beta, alpha (R = Rz Ry Rx)").unit("m, rad"),
        SING_STOP: Bool = PortSpec::boolean(
            "singularityStop",
            "true while the motion is stopped near a singularity (k_s < factor_min and not leaving)",
        ),
        LIMIT_STOP: Vector = PortSpec::vector("jointsLimitStop", "numOfJoints", "per joint: +1 blocked at qmax, -1 blocked at qmin, 0 free"),
        FACTOR_SING: Real = PortSpec::real("factor_singularity", "k_s = min(1, min_i dqmax_i / |dq_i|) for the commanded motion (eq. 11)"),
        T_EB: Matrix = PortSpec::matrix("T_eb", "4x4", "end-effector pose T_e^b at Q"),
        DHPAR: Matrix = PortSpec::matrix("DHpar", "numOfJoints x 5", "DH table: d, a, alpha, theta, type (0 revolute, 1 prismatic)").constant(),
        COMP: Matrix = PortSpec::matrix("baseEndEffComp", "2 x 6", "rows base, endEff: x, y, z, gamma, beta, alpha").constant(),
        LIMITS: Matrix = PortSpec::matrix("jointsLimits", "numOfJoints x 3", "qmin, qmax, dqmax per joint (+-inf without a limits file)").constant(),
        IE: Int = PortSpec::int("iE", "error code: 0 none, 1 dX, 2 Q_init, 3 P, 4 critFcn input not finite, 5 numerical failure"),
        STATUS: Int = PortSpec::int(
            "iStatus",
            "0 ok, 1 velocity-limited, 2 singularity approached, 3 singularity stop, 4 leaving a singularity, 5 joint-limit stop, 6 joint lands on its limit, 7 disabled/reset, 8 input fault",
        ),
        JOINT: Int = PortSpec::int("iJoint", "1-based joint that limits or stops the motion (0 none)"),
        FACTOR: Real = PortSpec::real("factor", "overall factor applied to dX this sample (0 when stopped)"),
        MANIP: Real = PortSpec::real("manipulability", "sqrt(det(J J^T)) of the controlled Jacobian"),
    }
}

const PARAMS: &[ParamSpec] = &[
    ParamSpec::new("numOfJoints", K::Int, D::Required, "number of robot joints (1..9)").min(1.0).max(9.0),
    ParamSpec::new("DHpar_CSVfile", K::File, D::Required, "DH table (CSV: d, a, alpha, [theta, type, joint])"),
    ParamSpec::new(
        "baseEndEffComp_CSVfile",
        K::File,
        D::Optional,
        "base and end-effector compensation (CSV: frame, x, y, z, gamma, beta, alpha)",
    ),
    ParamSpec::new("jointsLimit", K::File, D::Optional, "joint limits (CSV: joint, qmin, qmax, [dqmax])"),
    ParamSpec::new(
        "numOfCtrDoFs",
        K::Int,
        D::Int(6),
        "number of controlled end-effector DoFs (rows of J_f^f), at most numOfJoints",
    )
    .min(1.0)
    .max(6.0),
    ParamSpec::new(
        "JOGmode",
        K::Int,
        D::Int(0),
        "0 world, 1 tool, 2 world translation + tool orientation, 3 user-defined (input P)",
    )
    .min(0.0)
    .max(3.0),
    ParamSpec::new("dQ_max", K::Real, D::Real(1.0), "joint velocity limit where the limits file gives no dqmax (> 0)")
        .unit("rad/s | m/s")
        .min(0.0),
    ParamSpec::new("factor_min", K::Real, D::Real(0.1), "k_min: stop when k_s falls below it (singularity)")
        .min(0.0)
        .max(1.0),
    ParamSpec::new("checkJointsLimit", K::Bool, D::Bool(true), "enable joint position limit checking"),
    ParamSpec::new("checkSingularity", K::Bool, D::Bool(true), "enable the singularity stop"),
    ParamSpec::new("optimize", K::Bool, D::Bool(false), "add the null-space gradient term of critFcn_dW_dQ (eq. 8)"),
    ParamSpec::new(
        "factor_hysteresis",
        K::Real,
        D::Real(0.2),
        "a singularity stop stays latched until k_s >= factor_min (1 + factor_hysteresis)",
    )
    .min(0.0)
    .max(100.0),
    ParamSpec::new(
        "dls_lambda",
        K::Real,
        D::Real(0.0),
        "damped least squares: maximal damping (0 = exact pseudo-inverse)",
    )
    .min(0.0),
    ParamSpec::new(
        "dls_sigma",
        K::Real,
        D::Real(0.05),
        "damping ramps in as sigma_min of the controlled Jacobian falls below this",
    )
    .min(0.0),
    ParamSpec::new(
        "userFrame",
        K::Choice(&["P", "laserPlane", "pipe"]),
        D::Str("P"),
        "JOGmode 3: P from the input, or computed each sample: laser spot on a plane (ROBIN 1), pipe cylindrical coordinates (ROBIN 2)",
    ),
    ParamSpec::new(
        "planeOrigin",
        K::RealVec,
        D::RealVec(&[0.0, 0.0, 0.0]),
        "laserPlane: a point O_r of the plane (base frame)",
    )
    .unit("m"),
    ParamSpec::new("planeNormal", K::RealVec, D::RealVec(&[0.0, 0.0, 1.0]), "laserPlane: the plane's normal z_r"),
    ParamSpec::new(
        "planeX",
        K::RealVec,
        D::RealVec(&[1.0, 0.0, 0.0]),
        "laserPlane: the plane's x axis x_r (dX[0], dX[1] jog the spot along x_r, z_r x x_r)",
    ),
    ParamSpec::new(
        "pipeAxisPoint",
        K::RealVec,
        D::RealVec(&[0.0, 0.0, 0.0]),
        "pipe: a point on the pipe axis (base frame)",
    )
    .unit("m"),
    ParamSpec::new(
        "pipeAxisDir",
        K::RealVec,
        D::RealVec(&[0.0, 0.0, 1.0]),
        "pipe: the pipe axis direction (dX: along, around, away from the axis; heading rate)",
    ),
];

static SPEC: BlockSpec = BlockSpec {
    name: "JOG",
    summary: "Coordinated jogging of a general serial robot (DH) in world, tool or user frames.",
    doc: "The paper's JOG block (full reference: docs/jog.md). Each sample: integrate \
`Q += dQ_prev Ts` (Q_init on the first step and while RESET); at Q compute T_e^b and J_e^b, the \
controlled Jacobian J (first numOfCtrDoFs rows of P^-1 J_e^b for JOGmode 0 world, 1 tool, \
2 world-tool, 3 user), `dq = J+ dX + (I - J+ J) dW/dQ` (eq. 8, null-space term when optimize), \
the factor `k = min(1, min_i dqmax_i / |dq_i|)` (eq. 11) and `dQ = k dq`, so the end effector \
keeps the direction of dX. Below factor_min the motion stops (singularityStop) unless the factor \
predicted one sample ahead grows (leaving); the stop reopens above factor_min (1 + \
factor_hysteresis). A joint that would pass its limit within the sample is slowed to land on \
it and then stopped (jointsLimitStop) until the command moves it back. A non-finite input \
stops the motion, sets iE and keeps the last good Q; no output is ever NaN.",
    inputs: INPUTS,
    outputs: OUTPUTS,
    params: PARAMS,
};

/// Static tables (DH, compensation, limits) as row-major rows.
/// DH rows, compensation rows, limit rows.
pub(crate) type Tables = (Vec<[f64; 5]>, [[f64; 6]; 2], Vec<[f64; 3]>);

pub(crate) fn tables(robot: &Robot, dq_max: f64) -> Tables {
    let dh = robot
        .dh
        .iter()
        .map(|r| [r.d, r.a, r.alpha, r.theta, if r.kind == model::JointType::Prismatic { 1.0 } else { 0.0 }])
        .collect();
    let pose = |p: &model::Pose| [p.xyz[0], p.xyz[1], p.xyz[2], p.zyx[0], p.zyx[1], p.zyx[2]];
    let comp = [pose(&robot.comp.base), pose(&robot.comp.end_eff)];
    let lim = (0..robot.joints())
        .map(|i| match robot.limits.as_ref().and_then(|l| l.get(i)) {
            Some(l) => [l.qmin, l.qmax, l.dqmax.unwrap_or(dq_max)],
            None => [f64::NEG_INFINITY, f64::INFINITY, dq_max],
        })
        .collect();
    (dh, comp, lim)
}

/// Writes row-major `rows` into a matrix output (column-major storage).
fn write_rows<const C: usize>(io: &mut Io<'_>, port: Out<Matrix>, rows: &[[f64; C]]) {
    let n = rows.len();
    let dst = io.out_mut(port);
    if dst.len() != n * C {
        return;
    }
    for (r, row) in rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            dst[c * n + r] = *v;
        }
    }
}

/// The JOG block.
pub struct Jog {
    core: AnyJog,
    dh: Vec<[f64; 5]>,
    comp: [[f64; 6]; 2],
    limits: Vec<[f64; 3]>,
    /// The constant tables are written on the first step of a run only.
    tables_written: bool,
}

impl Jog {
    /// The parameters as the core wants them.
    fn params(ctx: &InitCtx<'_>, n: usize) -> Result<JogParams, InitError> {
        let m = ctx.int("numOfCtrDoFs");
        let m = usize::try_from(m)
            .ok()
            .filter(|m| (1..=6).contains(m))
            .ok_or_else(|| InitError::param("numOfCtrDoFs", "must be 1..6"))?;
        if m > n {
            return Err(InitError::param(
                "numOfCtrDoFs",
                format!("{m} controlled DoFs need at least {m} joints, but numOfJoints is {n}: lower numOfCtrDoFs"),
            ));
        }
        let mode = JogMode::from_index(ctx.int("JOGmode"))
            .ok_or_else(|| InitError::param("JOGmode", "must be 0 (world), 1 (tool), 2 (world-tool) or 3 (user)"))?;
        let p = JogParams {
            ctrl_dofs: m,
            mode,
            dq_max: ctx.real("dQ_max"),
            factor_min: ctx.real("factor_min"),
            check_joints_limit: ctx.boolean("checkJointsLimit"),
            check_singularity: ctx.boolean("checkSingularity"),
            optimize: ctx.boolean("optimize"),
            factor_hysteresis: ctx.real("factor_hysteresis"),
            dls_lambda: ctx.real("dls_lambda"),
            dls_sigma: ctx.real("dls_sigma"),
            user_frame: Self::user_frame(ctx)?,
        };
        if p.user_frame != UserFrame::Input && p.mode != JogMode::User {
            return Err(InitError::param("userFrame", "a built-in user frame needs JOGmode = 3 (user-defined)"));
        }
        for (name, v) in [
            ("dQ_max", p.dq_max),
            ("factor_min", p.factor_min),
            ("factor_hysteresis", p.factor_hysteresis),
            ("dls_lambda", p.dls_lambda),
            ("dls_sigma", p.dls_sigma),
        ] {
            if !v.is_finite() {
                return Err(InitError::param(name, "must be a finite number"));
            }
        }
        if p.dq_max <= 0.0 {
            return Err(InitError::param("dQ_max", "must be positive"));
        }
        Ok(p)
    }
}

impl Jog {
    fn vec3(ctx: &InitCtx<'_>, name: &str) -> Result<[f64; 3], InitError> {
        let v = ctx.real_vec(name);
        match v {
            [a, b, c] if v.iter().all(|x| x.is_finite()) => Ok([*a, *b, *c]),
            _ => Err(InitError::param(name, format!("needs 3 finite numbers, got {v:?}"))),
        }
    }
    fn user_frame(ctx: &InitCtx<'_>) -> Result<UserFrame, InitError> {
        Ok(match ctx.string("userFrame") {
            "laserPlane" => UserFrame::laser_plane(
                Self::vec3(ctx, "planeOrigin")?,
                Self::vec3(ctx, "planeNormal")?,
                Self::vec3(ctx, "planeX")?,
            )
            .ok_or_else(|| InitError::param("planeX", "planeNormal must be non-zero and planeX not parallel to it"))?,
            "pipe" => UserFrame::pipe(Self::vec3(ctx, "pipeAxisPoint")?, Self::vec3(ctx, "pipeAxisDir")?)
                .ok_or_else(|| InitError::param("pipeAxisDir", "must be non-zero"))?,
            _ => UserFrame::Input,
        })
    }
}

impl Block for Jog {
    fn spec() -> &'static BlockSpec {
        &SPEC
    }

    fn init(ctx: &mut InitCtx<'_>) -> Result<Self, InitError> {
        let robot = load_robot(ctx)?;
        let n = robot.joints();
        let params = Self::params(ctx, n)?;
        let core =
            AnyJog::new(&robot, params).ok_or_else(|| InitError::param("numOfJoints", "unsupported joint count"))?;
        let (dh, comp, limits) = tables(&robot, params.dq_max);
        ctx.set_input_type(Q_INIT, SignalType::Vector(n));
        ctx.set_input_type(DX, SignalType::Vector(6));
        ctx.set_input_type(CRIT_DW, SignalType::Vector(n));
        ctx.set_input_type(P, SignalType::Matrix(6, 6));
        ctx.set_output_type(Q, SignalType::Vector(n));
        ctx.set_output_type(DQ, SignalType::Vector(n));
        ctx.set_output_type(X, SignalType::Vector(6));
        ctx.set_output_type(LIMIT_STOP, SignalType::Vector(n));
        ctx.set_output_type(T_EB, SignalType::Matrix(4, 4));
        ctx.set_output_type(DHPAR, SignalType::Matrix(n, 5));
        ctx.set_output_type(COMP, SignalType::Matrix(2, 6));
        ctx.set_output_type(LIMITS, SignalType::Matrix(n, 3));
        Ok(Jog { core, dh, comp, limits, tables_written: false })
    }

    fn step(&mut self, ctx: &StepCtx, io: &mut Io<'_>) {
        {
            let inp = JogInput {
                q_init: io.get(Q_INIT),
                dx: io.get(DX),
                enable: io.get(ENABLE),
                reset: io.get(RESET),
                critfcn_w: io.get(CRIT_W),
                dw_dq: io.get(CRIT_DW),
                int_stop: io.get(INT_STOP),
                p: io.get(P),
            };
            self.core.step(&inp, ctx.period_s);
        }
        let o = self.core.out();
        io.set(Q, o.q);
        io.set(DQ, o.dq);
        io.set(X, o.x);
        io.set(SING_STOP, o.singularity_stop);
        io.set(LIMIT_STOP, o.joints_limit_stop);
        io.set(FACTOR_SING, o.factor_singularity);
        io.set(T_EB, o.t_eb.to_matrix().as_slice());
        io.set(IE, o.ie);
        io.set(STATUS, o.status as i64);
        io.set(JOINT, o.joint as i64);
        io.set(FACTOR, o.factor);
        io.set(MANIP, o.manipulability);
        if !self.tables_written {
            write_rows(io, DHPAR, &self.dh);
            write_rows(io, COMP, &self.comp);
            write_rows(io, LIMITS, &self.limits);
            self.tables_written = true;
        }
    }

    fn reset(&mut self) {
        self.core.reset();
        self.tables_written = false;
    }
}
