"""Independent reference kinematics for the KDL comparison tests.

What lives here: a CSV reader for the robot files of interface.md written from the spec alone
(it shares no code with rexy), a numpy-free 4x4 homogeneous-matrix product of the interface.md
DH and compensation matrices, the Orocos KDL chain built from the same files, small dense
linear-algebra helpers (the smallest singular value, for skipping ill-conditioned Jacobians),
and the runner that calls the `rexy` binary and parses its JSON.

Nothing here imports numpy: the system python that carries PyKDL (Debian python3-pykdl) has
no numpy, and plain lists keep the reference obviously independent.
"""

import json
import math
import os
import subprocess
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
ROBOTS_DIR = Path(__file__).resolve().parent / "robots"


# --------------------------------------------------------------------------- CSV files

def read_table(path):
    """Rows of a robot CSV file as dicts keyed by header name (comments and blanks skipped)."""
    header = None
    rows = []
    for raw in Path(path).read_text().splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            header = cells
            continue
        if len(cells) != len(header):
            raise ValueError(f"{path}: row {line!r} has {len(cells)} cells, header {len(header)}")
        rows.append(dict(zip(header, cells)))
    if header is None:
        raise ValueError(f"{path}: no header row")
    return rows


class Robot:
    """One test robot: DH rows, base and end-effector compensation, joint limits."""

    def __init__(self, directory):
        directory = Path(directory)
        self.name = directory.name
        self.dh_path = directory / "dh.csv"
        self.comp_path = directory / "comp.csv"
        self.limits_path = directory / "limits.csv"
        self.joints = []
        for row in read_table(self.dh_path):
            self.joints.append({
                "d": float(row["d"]),
                "a": float(row["a"]),
                "alpha": float(row["alpha"]),
                "theta": float(row.get("theta") or 0.0),
                "type": (row.get("type") or "R").upper(),
            })
        comp = {row["frame"]: row for row in read_table(self.comp_path)}
        keys = ("x", "y", "z", "gamma", "beta", "alpha")
        self.base = tuple(float(comp["base"][k]) for k in keys)
        self.end_eff = tuple(float(comp["endEff"][k]) for k in keys)
        self.limits = [(float(r["qmin"]), float(r["qmax"])) for r in read_table(self.limits_path)]
        if len(self.limits) != len(self.joints):
            raise ValueError(f"{self.limits_path}: {len(self.limits)} rows for {self.n} joints")

    @property
    def n(self):
        return len(self.joints)

    def random_q(self, rng):
        return [rng.uniform(lo, hi) for lo, hi in self.limits]


def all_robots():
    return [Robot(d) for d in sorted(ROBOTS_DIR.iterdir()) if (d / "dh.csv").exists()]


# --------------------------------------------------------------------------- 4x4 matrices

def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(len(b))) for j in range(len(b[0]))]
            for i in range(len(a))]


def transpose(a):
    return [list(col) for col in zip(*a)]


def rot_x(t):
    c, s = math.cos(t), math.sin(t)
    return [[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]]


def rot_y(t):
    c, s = math.cos(t), math.sin(t)
    return [[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]]


def rot_z(t):
    c, s = math.cos(t), math.sin(t)
    return [[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]


def trans(x, y, z):
    return [[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]]


def chain_product(*mats):
    out = mats[0]
    for m in mats[1:]:
        out = matmul(out, m)
    return out


def comp_matrix(c):
    """interface.md: translation (x, y, z), R = Rz(gamma) Ry(beta) Rx(alpha)."""
    x, y, z, gamma, beta, alpha = c
    return chain_product(trans(x, y, z), rot_z(gamma), rot_y(beta), rot_x(alpha))


def dh_matrix(joint, q):
    """interface.md: T_i^{i-1} = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)."""
    theta, d = joint["theta"], joint["d"]
    if joint["type"] == "P":
        d += q
    else:
        theta += q
    return chain_product(rot_z(theta), trans(0, 0, d), trans(joint["a"], 0, 0),
                         rot_x(joint["alpha"]))


def hand_fk(robot, q):
    """T_e^b = T_base * prod T_i^{i-1} * T_endEff, straight from interface.md."""
    t = comp_matrix(robot.base)
    for joint, qi in zip(robot.joints, q):
        t = matmul(t, dh_matrix(joint, qi))
    return matmul(t, comp_matrix(robot.end_eff))


def hand_jacobian(robot, q):
    """Geometric Jacobian from the joint axes: joint i moves about / along z of frame i-1."""
    t = comp_matrix(robot.base)
    axes = []
    for joint, qi in zip(robot.joints, q):
        axes.append(([t[r][2] for r in range(3)], [t[r][3] for r in range(3)], joint["type"]))
        t = matmul(t, dh_matrix(joint, qi))
    t = matmul(t, comp_matrix(robot.end_eff))
    p_e = [t[r][3] for r in range(3)]
    cols = []
    for z, p, kind in axes:
        if kind == "P":
            cols.append(z + [0.0, 0.0, 0.0])
        else:
            r = [p_e[k] - p[k] for k in range(3)]
            v = [z[1] * r[2] - z[2] * r[1], z[2] * r[0] - z[0] * r[2], z[0] * r[1] - z[1] * r[0]]
            cols.append(v + z)
    return transpose(cols)


def zyx_from_rotation(r):
    """(gamma, beta, alpha) with R = Rz(gamma) Ry(beta) Rx(alpha), beta in [-pi/2, pi/2]."""
    beta = math.atan2(-r[2][0], math.hypot(r[0][0], r[1][0]))
    gamma = math.atan2(r[1][0], r[0][0])
    alpha = math.atan2(r[2][1], r[2][2])
    return gamma, beta, alpha


def angle_diff(a, b):
    """a - b wrapped to [-pi, pi)."""
    return (a - b + math.pi) % (2.0 * math.pi) - math.pi


def max_abs_diff(a, b):
    if isinstance(a[0], list):
        return max(max_abs_diff(ra, rb) for ra, rb in zip(a, b))
    return max(abs(x - y) for x, y in zip(a, b))


# --------------------------------------------------------------------------- linear algebra

def sym_eigenvalues(a, sweeps=100):
    """Eigenvalues of a small symmetric matrix by cyclic Jacobi rotations."""
    n = len(a)
    a = [row[:] for row in a]
    for _ in range(sweeps):
        off = sum(a[i][j] ** 2 for i in range(n) for j in range(n) if i != j)
        if off < 1e-30:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                if abs(a[p][q]) < 1e-300:
                    continue
                theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q])
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp, akq = a[k][p], a[k][q]
                    a[k][p], a[k][q] = c * akp - s * akq, s * akp + c * akq
                for k in range(n):
                    apk, aqk = a[p][k], a[q][k]
                    a[p][k], a[q][k] = c * apk - s * aqk, s * apk + c * aqk
    return sorted(a[i][i] for i in range(n))


def solve(a, b):
    """x with a x = b, by Gaussian elimination with partial pivoting."""
    n = len(a)
    m = [list(map(float, a[i])) + [float(b[i])] for i in range(n)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        if abs(m[piv][col]) < 1e-300:
            raise ValueError("singular matrix")
        m[col], m[piv] = m[piv], m[col]
        for r in range(col + 1, n):
            f = m[r][col] / m[col][col]
            for c in range(col, n + 1):
                m[r][c] -= f * m[col][c]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (m[r][n] - sum(m[r][c] * x[c] for c in range(r + 1, n))) / m[r][r]
    return x


def sigma_min(j):
    """Smallest singular value of a full-row-rank 6 x n Jacobian (sqrt of eig(J J^T))."""
    return math.sqrt(max(sym_eigenvalues(matmul(j, transpose(j)))[0], 0.0))


# --------------------------------------------------------------------------- Orocos KDL

class KdlRobot:
    """The robot as an Orocos KDL chain, with the solvers the tests compare against.

    KDL's `Segment(joint, f_tip)` has pose `joint.pose(q) * f_tip`, and `RotZ`/`TransZ` sit at
    the segment's root frame. So `Segment(Joint(RotZ), Frame.DH(a, alpha, d, theta))` is
    `Rz(q) Rz(theta) Tz(d) Tx(a) Rx(alpha)`, and with `TransZ` `Tz(q) Rz(theta) Tz(d) ...`:
    both equal interface.md's DH matrix because Rz and Tz commute. The base and end-effector
    compensations are fixed segments. test_kdl_chain_matches_hand_product checks all this.
    """

    def __init__(self, kdl, robot):
        self.kdl = kdl
        self.robot = robot
        chain = kdl.Chain()
        chain.addSegment(kdl.Segment(kdl.Joint(kdl.Joint.Fixed), self._frame(robot.base)))
        for j in robot.joints:
            kind = kdl.Joint.TransZ if j["type"] == "P" else kdl.Joint.RotZ
            chain.addSegment(kdl.Segment(kdl.Joint(kind),
                                         kdl.Frame.DH(j["a"], j["alpha"], j["d"], j["theta"])))
        chain.addSegment(kdl.Segment(kdl.Joint(kdl.Joint.Fixed), self._frame(robot.end_eff)))
        # The solvers keep a reference to the chain: keep it alive as long as they are.
        self.chain = chain
        self.fk_solver = kdl.ChainFkSolverPos_recursive(chain)
        self.jac_solver = kdl.ChainJntToJacSolver(chain)
        self.pinv_solver = kdl.ChainIkSolverVel_pinv(chain)

    def _frame(self, c):
        x, y, z, gamma, beta, alpha = c
        # RPY(roll, pitch, yaw) = Rz(yaw) Ry(pitch) Rx(roll)
        return self.kdl.Frame(self.kdl.Rotation.RPY(alpha, beta, gamma),
                              self.kdl.Vector(x, y, z))

    def _q(self, q):
        arr = self.kdl.JntArray(len(q))
        for i, v in enumerate(q):
            arr[i] = v
        return arr

    def fk(self, q):
        f = self.kdl.Frame()
        rc = self.fk_solver.JntToCart(self._q(q), f)
        assert rc >= 0, f"KDL JntToCart failed: {rc}"
        return [[f.M[r, 0], f.M[r, 1], f.M[r, 2], f.p[r]] for r in range(3)] + [[0, 0, 0, 1]]

    def rpy(self, q):
        f = self.kdl.Frame()
        self.fk_solver.JntToCart(self._q(q), f)
        roll, pitch, yaw = f.M.GetRPY()
        return yaw, pitch, roll

    def jacobian(self, q):
        jac = self.kdl.Jacobian(len(q))
        rc = self.jac_solver.JntToJac(self._q(q), jac)
        assert rc >= 0, f"KDL JntToJac failed: {rc}"
        return [[jac[r, c] for c in range(len(q))] for r in range(6)]

    def pinv(self, q, dx):
        twist = self.kdl.Twist(self.kdl.Vector(*dx[:3]), self.kdl.Vector(*dx[3:]))
        out = self.kdl.JntArray(len(q))
        rc = self.pinv_solver.CartToJnt(self._q(q), twist, out)
        assert rc >= 0, f"KDL ChainIkSolverVel_pinv failed: {rc}"
        return [out[i] for i in range(len(q))]


# --------------------------------------------------------------------------- rexy binary

def rexy_bin():
    path = Path(os.environ.get("REXY_BIN", REPO_ROOT / "target" / "debug" / "rexy"))
    if not path.is_absolute():
        path = REPO_ROOT / path
    return path


def fmt_vec(v):
    return ",".join(repr(float(x)) for x in v)


def run_rexy(*args):
    """Runs rexy, expects exit 0 and one JSON object on stdout; returns it parsed."""
    exe = rexy_bin()
    if not exe.exists():
        raise AssertionError(
            f"rexy binary not found at {exe}: build it with `cargo build -p rexy` "
            "or point REXY_BIN at one")
    cmd = [str(exe), *map(str, args)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, (
        f"`{' '.join(cmd)}` exited {res.returncode}\nstderr: {res.stderr}\nstdout: {res.stdout}")
    try:
        return json.loads(res.stdout)
    except json.JSONDecodeError as e:
        raise AssertionError(f"`{' '.join(cmd)}` printed no JSON ({e}): {res.stdout!r}")


def rexy_fk(robot, q):
    # `--q=...` so that a leading minus sign is never taken for a flag
    return run_rexy("fk", "--dh", robot.dh_path, "--comp", robot.comp_path, f"--q={fmt_vec(q)}")


def rexy_ik(robot, q, dx, ctrl_dofs=6):
    return run_rexy("ik", "--dh", robot.dh_path, "--comp", robot.comp_path,
                    f"--q={fmt_vec(q)}", f"--dx={fmt_vec(dx)}", "--ctrl-dofs", ctrl_dofs)
