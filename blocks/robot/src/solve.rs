//! Minimum-norm solutions of `J · dq = dx` for an `m x n` controlled Jacobian (`m <= 6`), on
//! fixed-size types and without allocation.
//!
//! `J` is stored as a 6 x N matrix whose rows `m..6` are zero. With `A = J J^T` (padded with the
//! identity on rows/columns `m..6`), the Moore-Penrose pseudo-inverse is `J+ = J^T A+`, so
//! - the particular solution is `dq_p = J^T A+ dx`,
//! - the null-space term of eq. (8) is `(I - J+ J) g = g - J^T A+ (J g)`.
//!
//! `A+` is applied through the square-root-free Cholesky factorisation `L D L^T` of the m x m
//! block when it is well conditioned (the fast path: a few hundred flops), else through the symmetric eigen-decomposition of `A`
//! with eigenvalues below `EIG_TOL` (singular values below `1e-5`, as KDL's default `eps`)
//! truncated. Damped least squares replaces `A` by `A + lambda^2 I`.
//!
//! A controlled row that is identically zero (no joint moves that DoF at this configuration,
//! e.g. `vz` of a planar arm) is padded like rows `m..6` and flagged in [`Factor::zero_rows`]:
//! the solution ignores it, and JOG reports a command on it as unreachable.

// Index loops read like the textbook algorithms they implement.
#![allow(clippy::needless_range_loop)]

use crate::model::MAX_JOINTS;
use nalgebra::{Matrix6, SMatrix, SVector, Vector6};

/// Pivots (squared singular-value scale) below this, relative to `max(1, max diag A)`, leave
/// the Cholesky path.
pub const CHOL_TOL: f64 = 1e-10;
/// Eigenvalues of `A` (squared singular values) below this, relative to `max(1, max eig)`, are
/// treated as zero.
pub const EIG_TOL: f64 = 1e-10;
/// A controlled row whose squared norm is below this, relative to `max(1, max diag A)`, is a
/// structural zero row (rounding of exact zeros is ~1e-32).
pub const ZERO_ROW_TOL: f64 = 1e-24;

/// A factorisation of `A = J J^T + lambda^2 I` that applies `A+`. Small (one 6x6 array) and
/// built with constant loop bounds, so the fast path unrolls and needs no bounds checks.
#[derive(Debug, Clone, Copy)]
pub struct Factor {
    /// Cholesky path: the unit lower factor `L` of `A = L D L^T` (row-major, the diagonal not
    /// stored). Eigen path: the eigenvectors (`l[r][k]` is row `r` of eigenvector `k`).
    l: [[f64; 6]; 6],
    /// Cholesky path: `1 / D_ii`. Eigen path: `1 / lambda_k`, 0 for truncated ones.
    d: [f64; 6],
    m: usize,
    pub chol: bool,
    /// `sqrt(det(J J^T + lambda^2 I))` over the m controlled rows: Yoshikawa's manipulability
    /// when undamped.
    pub manipulability: f64,
    /// Number of truncated (zero) singular values (0 on the Cholesky path).
    pub rank_deficiency: usize,
    /// Bit `i` set: controlled row `i` (< m) is a structural zero row, padded.
    pub zero_rows: u8,
}

impl Factor {
    /// A factor of nothing (a placeholder to be overwritten).
    pub fn empty() -> Factor {
        Factor {
            l: [[0.0; 6]; 6],
            d: [0.0; 6],
            m: 0,
            chol: false,
            manipulability: 0.0,
            rank_deficiency: 0,
            zero_rows: 0,
        }
    }

    /// Factors `A = J J^T + damping2 · I` over the first `m` rows of `j` (rows `m..6` of `j`
    /// must be zero; `A` is padded with the identity there).
    pub fn new<const N: usize>(j: &SMatrix<f64, 6, N>, m: usize, damping2: f64) -> Factor {
        let mut f = Factor::empty();
        f.refactor(j, m, damping2);
        f
    }

    /// [`Factor::new`] in place (no 350-byte copy on the hot path).
    pub fn refactor<const N: usize>(&mut self, j: &SMatrix<f64, 6, N>, m: usize, damping2: f64) {
        let m = m.min(6);
        // The lower triangle of `J J^T`, accumulated column by column (`col col^T`) over all six
        // rows: rows `m..6` of `j` are zero, so those rows of `A` come out zero (and are padded
        // below), and the constant bounds let the loops unroll without bounds checks.
        let mut a = [[0.0f64; 6]; 6];
        let js = j.as_slice();
        for c in 0..N {
            let col: &[f64; 6] = js[c * 6..c * 6 + 6].try_into().unwrap_or(&[0.0; 6]);
            for i in 0..6 {
                for k in 0..6 {
                    // Constant trip counts (the triangle as a mask): the loops unroll fully.
                    if k <= i {
                        a[i][k] += col[i] * col[k];
                    }
                }
            }
        }
        let mut scale = 1.0_f64;
        for i in 0..m {
            scale = scale.max(a[i][i]);
        }
        let mut zero_rows = 0u8;
        for i in 0..6 {
            if i < m && a[i][i] > ZERO_ROW_TOL * scale {
                a[i][i] += damping2;
            } else {
                if i < m {
                    zero_rows |= 1 << i;
                }
                a[i] = [0.0; 6];
                a[i][i] = 1.0;
                // The column below the diagonal too (only the lower triangle is read).
                for r in i + 1..6 {
                    a[r][i] = 0.0;
                }
            }
        }
        let scale = scale + damping2;
        let f = self;
        f.m = m;
        f.chol = false;
        f.manipulability = 0.0;
        f.rank_deficiency = 0;
        f.zero_rows = zero_rows;
        if f.cholesky(&a, CHOL_TOL * scale) {
            if zero_rows != 0 {
                f.manipulability = 0.0;
            }
            return;
        }
        f.d = [0.0; 6];
        // Ill-conditioned or rank-deficient: eigen-decomposition of the padded matrix.
        let full = Matrix6::<f64>::from_fn(|r, c| if r >= c { a[r][c] } else { a[c][r] });
        let eig = full.symmetric_eigen();
        let lmax = eig.eigenvalues.iter().fold(1.0_f64, |acc, &x| acc.max(x));
        let mut det = 1.0;
        for k in 0..6 {
            let lam = eig.eigenvalues[k];
            det *= lam.max(0.0);
            if lam > EIG_TOL * lmax {
                f.d[k] = 1.0 / lam;
            } else {
                f.rank_deficiency += 1;
            }
            for r in 0..6 {
                f.l[r][k] = eig.eigenvectors[(r, k)];
            }
        }
        f.manipulability = if zero_rows != 0 { 0.0 } else { det.sqrt() };
    }

    /// Is controlled row `i` a structural zero row?
    #[inline]
    pub fn is_zero_row(&self, i: usize) -> bool {
        i < 6 && self.zero_rows & (1 << i) != 0
    }

    /// Is row `i` padded (`i >= m`, or a structural zero row)?
    #[inline]
    fn padded(&self, i: usize) -> bool {
        i >= self.m || self.zero_rows & (1 << i) != 0
    }

    /// The square-root-free Cholesky factorisation `A = L D L^T` (`L` unit lower triangular) of
    /// the lower triangle of `a` over all six rows (constant bounds: the loops unroll). No
    /// square root and one division per pivot on the chain from one pivot to the next. The
    /// padded rows are the identity with zeros beside it, so their factor is the identity and
    /// the live rows' factor is that of the live block alone. False when a live pivot is
    /// below `tol` (or not a number).
    fn cholesky(&mut self, a: &[[f64; 6]; 6], tol: f64) -> bool {
        let mut det = 1.0;
        // `ld[i][k] = L_ik D_k` (k < i).
        let mut ld = [[0.0f64; 6]; 6];
        for jj in 0..6 {
            let mut d = a[jj][jj];
            for k in 0..6 {
                if k < jj {
                    d -= self.l[jj][k] * ld[jj][k];
                }
            }
            // Written so that a NaN pivot also fails.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(d > tol) && !self.padded(jj) {
                return false;
            }
            let inv = 1.0 / d;
            self.d[jj] = inv;
            det *= d;
            for i in 0..6 {
                if i > jj {
                    let mut s = a[i][jj];
                    for k in 0..6 {
                        if k < jj {
                            s -= ld[i][k] * self.l[jj][k];
                        }
                    }
                    ld[i][jj] = s;
                    self.l[i][jj] = s * inv;
                }
            }
        }
        self.chol = true;
        self.manipulability = det.sqrt();
        true
    }

    /// `b` with its padded rows set to zero.
    #[inline]
    fn live(&self, b: &Vector6<f64>) -> [f64; 6] {
        let mut y = [0.0f64; 6];
        for i in 0..6 {
            if !self.padded(i) {
                y[i] = b[i];
            }
        }
        y
    }

    /// `A+ b` (rows `m..6` of `b` are ignored and come back zero).
    #[inline]
    pub fn apply(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let y = self.live(b);
        if self.chol {
            let [y, _] = self.chol_solve([y, [0.0; 6]]);
            Vector6::from(y)
        } else {
            self.eig_solve(&y)
        }
    }

    /// `(A+ b1, A+ b2)`: on the Cholesky path the two solves run interleaved (one pass over
    /// the factor, two independent dependency chains).
    #[inline]
    pub fn apply2(&self, b1: &Vector6<f64>, b2: &Vector6<f64>) -> (Vector6<f64>, Vector6<f64>) {
        let (y1, y2) = (self.live(b1), self.live(b2));
        if self.chol {
            let [x1, x2] = self.chol_solve([y1, y2]);
            (Vector6::from(x1), Vector6::from(x2))
        } else {
            (self.eig_solve(&y1), self.eig_solve(&y2))
        }
    }

    /// `L y' = y`, `y'' = D^-1 y'`, then `L^T x = y''`, for each right-hand side, over all
    /// six rows (`L` unit lower triangular; its padded rows are the identity and theirs of `y`
    /// zero, so they stay zero).
    #[inline]
    fn chol_solve<const R: usize>(&self, mut y: [[f64; 6]; R]) -> [[f64; 6]; R] {
        // Constant trip counts (the triangles as masks): the loops unroll fully.
        for i in 0..6 {
            for r in 0..R {
                let mut s = y[r][i];
                for k in 0..6 {
                    if k < i {
                        s -= self.l[i][k] * y[r][k];
                    }
                }
                y[r][i] = s;
            }
        }
        for i in 0..6 {
            for r in 0..R {
                y[r][i] *= self.d[i];
            }
        }
        for i in (0..6).rev() {
            for r in 0..R {
                let mut s = y[r][i];
                for k in 0..6 {
                    if k > i {
                        s -= self.l[k][i] * y[r][k];
                    }
                }
                y[r][i] = s;
            }
        }
        y
    }

    /// `V diag(1/lambda) V^T y` (the eigen path).
    fn eig_solve(&self, y: &[f64; 6]) -> Vector6<f64> {
        let mut c = [0.0f64; 6];
        for k in 0..6 {
            let mut s = 0.0;
            for r in 0..6 {
                s += self.l[r][k] * y[r];
            }
            c[k] = s * self.d[k];
        }
        let mut x = [0.0f64; 6];
        for r in 0..6 {
            for k in 0..6 {
                x[r] += self.l[r][k] * c[k];
            }
        }
        Vector6::from(x)
    }
}

/// `dq_p = J^T A+ dx`.
#[inline]
pub fn particular<const N: usize>(j: &SMatrix<f64, 6, N>, f: &Factor, dx: &Vector6<f64>) -> SVector<f64, N> {
    j.transpose() * f.apply(dx)
}

/// `(I - J+ J) g`.
#[inline]
pub fn null_space<const N: usize>(j: &SMatrix<f64, 6, N>, f: &Factor, g: &SVector<f64, N>) -> SVector<f64, N> {
    g - j.transpose() * f.apply(&(j * g))
}

/// The smallest singular value of the first `m` rows of `j` (via the eigenvalues of `J J^T`).
pub fn sigma_min<const N: usize>(j: &SMatrix<f64, 6, N>, m: usize) -> f64 {
    // Rows m..6 of j are zero, so A has m..6 zero eigenvalues beside the block's m.
    let a_small = j * j.transpose();
    let e = a_small.symmetric_eigen();
    // The padded rows contribute m..6 zero eigenvalues; the m largest belong to the block.
    let mut ev: [f64; 6] = [0.0; 6];
    ev.copy_from_slice(e.eigenvalues.as_slice());
    ev.sort_by(|x, y| y.total_cmp(x));
    ev.get(m.saturating_sub(1)).copied().unwrap_or(0.0).max(0.0).sqrt()
}

/// The smallest singular value of `D J W` over the controlled rows whose `row_scale` is
/// non-zero (`D = diag(row_scale)`, `W = diag(col_scale)`): the exact (singular value
/// decomposition) counterpart of the singularity guard's estimate.
pub fn sigma_min_weighted<const N: usize>(
    j: &SMatrix<f64, 6, N>,
    row_scale: &[f64; 6],
    col_scale: &SVector<f64, N>,
) -> f64 {
    let mut js = *j;
    let mut live = 0;
    for r in 0..6 {
        if row_scale[r] != 0.0 {
            live += 1;
        }
        for c in 0..N {
            js[(r, c)] *= row_scale[r] * col_scale[c];
        }
    }
    if live == 0 {
        return 0.0;
    }
    if live > N {
        return 0.0;
    }
    // The singular values themselves (not the eigenvalues of `js js^T`, whose square roots lose
    // half the digits: near a singularity they would resolve `sigma` only to
    // `sqrt(eps) sigma_max`). Zero rows add zero singular values, so the `live`-th largest is
    // the smallest of the live rows; zero columns (padding to the largest chain) add none.
    // Fixed-size: on the stack.
    let mut padded = SMatrix::<f64, 6, MAX_JOINTS>::zeros();
    padded.fixed_view_mut::<6, N>(0, 0).copy_from(&js);
    let mut sv = [0.0f64; 6];
    sv.copy_from_slice(padded.singular_values().as_slice());
    sv.sort_by(|x, y| y.total_cmp(x));
    sv[live - 1].max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, SMatrix};

    fn pinv_ref(j: &DMatrix<f64>) -> DMatrix<f64> {
        j.clone().pseudo_inverse(1e-12).unwrap()
    }

    #[test]
    fn cholesky_path_matches_svd_pinv() {
        let j =
            SMatrix::<f64, 6, 7>::from_fn(|i, k| ((i * 7 + k) as f64 * 0.37).sin() + if i == k { 2.0 } else { 0.0 });
        for m in 1..=6 {
            let mut jm = j;
            for i in m..6 {
                jm.row_mut(i).fill(0.0);
            }
            let f = Factor::new(&jm, m, 0.0);
            assert!(f.chol);
            let dx = Vector6::from_fn(|i, _| if i < m { 0.3 * i as f64 - 0.5 } else { 0.0 });
            let dq = particular(&jm, &f, &dx);
            let jd = DMatrix::from_fn(m, 7, |i, k| j[(i, k)]);
            let dq_ref = pinv_ref(&jd) * DMatrix::from_fn(m, 1, |i, _| dx[i]);
            for k in 0..7 {
                assert!((dq[k] - dq_ref[k]).abs() < 1e-10, "m={m}");
            }
            let g = SVector::<f64, 7>::from_fn(|k, _| (k as f64).cos());
            let dn = null_space(&jm, &f, &g);
            assert!((jm * dn).norm() < 1e-10);
        }
    }

    #[test]
    fn apply2_is_two_applies_on_both_paths() {
        let full = SMatrix::<f64, 6, 7>::from_fn(|i, k| {
            ((i * 5 + k * 3) as f64 * 0.61).sin() + if i == k { 1.5 } else { 0.0 }
        });
        // Well conditioned (Cholesky), then with two equal rows (eigen path), for m = 1..6.
        for singular in [false, true] {
            for m in 1..=6 {
                let mut j = full;
                if singular && m >= 2 {
                    let r0 = j.row(0).into_owned();
                    j.row_mut(1).copy_from(&r0);
                }
                for i in m..6 {
                    j.row_mut(i).fill(0.0);
                }
                let f = Factor::new(&j, m, 0.0);
                assert_eq!(f.chol, !(singular && m >= 2), "m={m}");
                let b1 = Vector6::from_fn(|i, _| if i < m { 0.4 - 0.3 * i as f64 } else { 0.0 });
                let b2 = Vector6::from_fn(|i, _| if i < m { (i as f64).cos() } else { 0.0 });
                let (x1, x2) = f.apply2(&b1, &b2);
                assert_eq!((x1, x2), (f.apply(&b1), f.apply(&b2)), "m={m} singular={singular}");
                if f.chol {
                    // And it solves: A x = b on the m rows.
                    let a = j * j.transpose();
                    assert!((a * x1 - b1).norm() < 1e-10, "m={m}");
                }
            }
        }
    }

    #[test]
    fn singular_falls_back_to_truncated_pinv() {
        // Two identical rows: rank 1 of 2.
        let mut j = SMatrix::<f64, 6, 3>::zeros();
        j[(0, 0)] = 1.0;
        j[(0, 1)] = 2.0;
        j[(1, 0)] = 1.0;
        j[(1, 1)] = 2.0;
        let f = Factor::new(&j, 2, 0.0);
        assert!(!f.chol);
        assert_eq!(f.rank_deficiency, 1);
        assert!(f.manipulability < 1e-6);
        let dx = Vector6::new(1.0, 1.0, 0.0, 0.0, 0.0, 0.0);
        let dq = particular(&j, &f, &dx);
        assert!((j * dq - dx).norm() < 1e-12);
        assert!((dq - nalgebra::Vector3::new(0.2, 0.4, 0.0)).norm() < 1e-12);
        assert!(sigma_min(&j, 2) < 1e-7);
    }

    #[test]
    fn zero_rows_are_padded_and_flagged() {
        // A planar 2R arm controlled in x, y and z: the z row is structurally zero.
        let mut j = SMatrix::<f64, 6, 2>::zeros();
        j[(0, 0)] = -0.5;
        j[(0, 1)] = -0.2;
        j[(1, 0)] = 0.9;
        j[(1, 1)] = 0.4;
        let f = Factor::new(&j, 3, 0.0);
        assert!(f.chol && f.is_zero_row(2) && !f.is_zero_row(0));
        assert_eq!(f.manipulability, 0.0);
        let dx = Vector6::new(0.1, -0.2, 5.0, 0.0, 0.0, 0.0);
        let dq = particular(&j, &f, &dx);
        let v = j * dq;
        assert!((v[0] - 0.1).abs() < 1e-12 && (v[1] + 0.2).abs() < 1e-12, "the z entry is ignored");
        // With damping the zero row is still recognised.
        assert!(Factor::new(&j, 3, 0.01).is_zero_row(2));
    }

    #[test]
    fn weighted_sigma_min_matches_svd() {
        let j = SMatrix::<f64, 6, 5>::from_fn(|i, k| ((i * 5 + k * 3) as f64 * 0.53).sin());
        let rs = [0.5, 2.0, 0.0, 1.0, 3.0, 0.0];
        let cs = SVector::<f64, 5>::from([1.0, 0.3, 2.0, 1.0, 1.5]);
        let d = DMatrix::from_fn(4, 5, |i, k| {
            let r = [0, 1, 3, 4][i];
            j[(r, k)] * rs[r] * cs[k]
        });
        let smin = d.singular_values().iter().cloned().fold(f64::INFINITY, f64::min);
        assert!((sigma_min_weighted(&j, &rs, &cs) - smin).abs() < 1e-9);
    }

    #[test]
    fn sigma_min_matches_svd() {
        let j = SMatrix::<f64, 6, 7>::from_fn(|i, k| ((i * 3 + k * 5) as f64 * 0.71).cos());
        let s = DMatrix::from_fn(4, 7, |i, k| j[(i, k)]).singular_values();
        let mut jm = j;
        for i in 4..6 {
            jm.row_mut(i).fill(0.0);
        }
        let smin = s.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!((sigma_min(&jm, 4) - smin).abs() < 1e-9);
    }
}
