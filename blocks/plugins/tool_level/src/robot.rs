//! The robot for the objective: a DH chain read from JOG's CSV files (header row, `#` comment
//! lines, columns by name), its tool axis and joint axes at `q`, with 4x4 row-major arrays.

use rexy_api::{InitError, LoadedFile};

pub type V3 = [f64; 3];
type M4 = [[f64; 4]; 4];

pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn mul(a: &M4, b: &M4) -> M4 {
    let mut c = [[0.0; 4]; 4];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// `Rz(theta) Tz(d) Tx(a) Rx(alpha)`.
fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> M4 {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]]
}

/// `x, y, z` and `R = Rz(gamma) Ry(beta) Rx(alpha)`.
fn pose(x: f64, y: f64, z: f64, gamma: f64, beta: f64, alpha: f64) -> M4 {
    let (sg, cg) = gamma.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    [
        [cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa, x],
        [sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa, y],
        [-sb, cb * sa, cb * ca, z],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

const IDENTITY: M4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

/// One DH row: `d, a, alpha, theta` and whether the joint is prismatic.
struct Link {
    d: f64,
    a: f64,
    alpha: f64,
    theta: f64,
    prismatic: bool,
}

/// A serial chain with its base and end-effector compensation.
pub struct Chain {
    links: Vec<Link>,
    base: M4,
    end: M4,
}

/// A CSV table: header names and rows of cells, each with its line (1-based).
struct Table<'f> {
    file: &'f LoadedFile,
    header: Vec<String>,
    rows: Vec<(usize, Vec<String>)>,
}

impl<'f> Table<'f> {
    fn read(file: &'f LoadedFile) -> Result<Self, InitError> {
        let text = String::from_utf8_lossy(&file.contents);
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let split = |l: &str| l.split(',').map(|c| c.trim().to_string()).collect::<Vec<_>>();
        let (_, header) = lines.next().ok_or_else(|| err(file, 0, 0, "empty: no header row"))?;
        Ok(Table { file, header: split(header), rows: lines.map(|(n, l)| (n, split(l))).collect() })
    }

    fn col(&self, name: &str) -> Result<usize, InitError> {
        let line = self.rows.first().map_or(1, |(n, _)| n.saturating_sub(1).max(1));
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| err(self.file, line, 0, &format!("no column `{name}`")))
    }

    fn real(&self, row: &(usize, Vec<String>), col: usize) -> Result<f64, InitError> {
        let cell = row.1.get(col).map(String::as_str).unwrap_or("");
        cell.parse::<f64>().map_err(|_| err(self.file, row.0, col + 1, &format!("`{cell}` is not a number")))
    }
}

fn err(file: &LoadedFile, line: usize, col: usize, msg: &str) -> InitError {
    InitError::File { path: file.path.clone(), line, col, msg: msg.to_string() }
}

impl Chain {
    /// The chain of DH table `dh` with the compensation `comp` (identity without it).
    pub fn from_files(dh: &LoadedFile, comp: Option<&LoadedFile>) -> Result<Chain, InitError> {
        let t = Table::read(dh)?;
        let (d, a, alpha) = (t.col("d")?, t.col("a")?, t.col("alpha")?);
        let theta = t.col("theta").ok();
        let kind = t.col("type").ok();
        let mut links = Vec::new();
        for row in &t.rows {
            let prismatic = match kind.and_then(|k| row.1.get(k)).map(String::as_str) {
                None | Some("") | Some("R") | Some("r") => false,
                Some("P") | Some("p") => true,
                Some(other) => {
                    return Err(err(dh, row.0, kind.unwrap_or(0) + 1, &format!("type `{other}`: use R or P")));
                }
            };
            let theta = match theta {
                Some(c) => t.real(row, c)?,
                None => 0.0,
            };
            links.push(Link { d: t.real(row, d)?, a: t.real(row, a)?, alpha: t.real(row, alpha)?, theta, prismatic });
        }
        let (mut base, mut end) = (IDENTITY, IDENTITY);
        if let Some(comp) = comp {
            let c = Table::read(comp)?;
            let cols = ["x", "y", "z", "gamma", "beta", "alpha"].map(|n| c.col(n));
            let frame = c.col("frame")?;
            for row in &c.rows {
                let mut v = [0.0; 6];
                for (k, col) in cols.iter().enumerate() {
                    v[k] = c.real(row, *col.as_ref().map_err(Clone::clone)?)?;
                }
                let m = pose(v[0], v[1], v[2], v[3], v[4], v[5]);
                match row.1.get(frame).map(String::as_str) {
                    Some("base") => base = m,
                    Some("endEff") => end = m,
                    other => {
                        return Err(err(
                            comp,
                            row.0,
                            frame + 1,
                            &format!("frame `{}`: use base or endEff", other.unwrap_or("")),
                        ));
                    }
                }
            }
        }
        Ok(Chain { links, base, end })
    }

    pub fn joints(&self) -> usize {
        self.links.len()
    }

    pub fn revolute(&self, i: usize) -> bool {
        self.links.get(i).is_some_and(|l| !l.prismatic)
    }

    /// The tool's z axis at `q` (base frame), and in `axes[i]` the axis joint `i` turns about.
    pub fn tool_axis(&self, q: &[f64], axes: &mut [V3]) -> V3 {
        let mut t = self.base;
        for (i, l) in self.links.iter().enumerate() {
            if let Some(a) = axes.get_mut(i) {
                *a = [t[0][2], t[1][2], t[2][2]];
            }
            let qi = q.get(i).copied().unwrap_or(0.0);
            let m = if l.prismatic { dh(l.theta, l.d + qi, l.a, l.alpha) } else { dh(l.theta + qi, l.d, l.a, l.alpha) };
            t = mul(&t, &m);
        }
        let t = mul(&t, &self.end);
        [t[0][2], t[1][2], t[2][2]]
    }
}
