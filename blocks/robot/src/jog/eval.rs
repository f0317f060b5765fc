//! The kinematics of one configuration as JOG needs them: the controlled Jacobian for the jog
//! mode and controlled rows, its factorisation, the singularity guard's measure and the
//! probes that predict it along a joint direction.

// Index loops over the six rows read like the algorithms they implement.
#![allow(clippy::needless_range_loop)]

use super::guard::{Estimate, Estimator, GuardKind, Probe};
use super::{Eval, JogCore, JogMode, factor_of};
use crate::kin::Frame;
use crate::solve::{self, Factor};
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector6};

impl<const N: usize> JogCore<N> {
    pub(super) fn m(&self) -> usize {
        self.params.ctrl_dofs.min(6)
    }

    /// Turns `J_e^b` (in `j`) into the jog-frame Jacobian's controlled rows, compacted to rows
    /// `0..m` (the rest zero), in place.
    pub(super) fn to_controlled(&self, j: &mut SMatrix<f64, 6, N>, r: &Matrix3<f64>, p: &Matrix6<f64>) {
        match self.params.mode {
            JogMode::World => {}
            JogMode::Tool | JogMode::WorldTool => {
                let rt = r.transpose();
                if self.params.mode == JogMode::Tool {
                    let v = rt * j.fixed_rows::<3>(0);
                    j.fixed_rows_mut::<3>(0).copy_from(&v);
                }
                let w = rt * j.fixed_rows::<3>(3);
                j.fixed_rows_mut::<3>(3).copy_from(&w);
            }
            JogMode::User => *j = p * *j,
        }
        let m = self.m();
        let rows = &self.params.ctrl_rows;
        if m < 6 && (0..m).any(|k| rows[k] != k) {
            // Ascending rows: row k comes from row rows[k] >= k, never overwritten before.
            for k in 0..m {
                let src = j.row(rows[k]).into_owned();
                j.row_mut(k).copy_from(&src);
            }
        }
        for i in m..6 {
            j.row_mut(i).fill(0.0);
        }
    }

    /// `T_e^b`, the controlled Jacobian at `q` and the guard's row scaling `D^-1` of its rows
    /// (before [`Self::factor_into`] drops the zero rows), written into `e`.
    pub(super) fn kin_into(&self, q: &SVector<f64, N>, p: &Matrix6<f64>, e: &mut Eval<N>) {
        let t_eb = self.kin.fk_jac(q, &mut e.jc);
        if self.params.mode == JogMode::User {
            let pm = self.params.user_frame.p(&t_eb, p);
            self.to_controlled(&mut e.jc, &t_eb.r, &pm);
            e.rinv = self.row_scales(Some(&pm));
        } else {
            self.to_controlled(&mut e.jc, &t_eb.r, p);
            e.rinv = self.row_scales(None);
        }
        e.t_eb = t_eb;
    }

    /// The norm of each controlled row of `P` per unit of scaled twist `[v / L; w]` (`pm`: the
    /// user mode's `P`; the other modes' is block-orthonormal): `L` on linear rows, 1 on
    /// angular ones.
    fn row_scales(&self, pm: Option<&Matrix6<f64>>) -> [f64; 6] {
        let l = self.char_length;
        let mut rinv = [0.0; 6];
        for k in 0..self.m() {
            let r = self.params.ctrl_rows[k];
            rinv[k] = if let Some(pm) = pm {
                let mut s = 0.0;
                for c in 0..6 {
                    let v = pm[(r, c)] * if c < 3 { l } else { 1.0 };
                    s += v * v;
                }
                s.sqrt()
            } else if r < 3 {
                l
            } else {
                1.0
            };
        }
        rinv
    }

    /// The factorisation of `e.jc`; the structural zero rows leave the guard's row scaling.
    pub(super) fn factor_into(&self, e: &mut Eval<N>) {
        e.f.refactor(&e.jc, self.m(), 0.0);
        for k in 0..6 {
            if e.f.is_zero_row(k) {
                e.rinv[k] = 0.0;
            }
        }
    }

    /// The kinematics and factorisation at `q`, into a new `Eval` (probes, `min_norm`).
    pub(super) fn eval(&self, q: &SVector<f64, N>, p: &Matrix6<f64>) -> Eval<N> {
        let mut e = Eval::zeroed();
        self.kin_into(q, p, &mut e);
        self.factor_into(&mut e);
        e
    }

    /// The guard's measure at `e` from the estimator `est`: one inverse-iteration step when it
    /// shows the configuration well outside the band (`quick`), else converged or exact.
    pub(super) fn sigma(&self, e: &Eval<N>, est: &mut Estimator, quick_above: f64) -> f64 {
        let wf;
        let f = if self.prismatic {
            let mut jw = e.jc;
            for c in 0..N {
                for r in 0..6 {
                    jw[(r, c)] *= self.col_scale[c];
                }
            }
            wf = Factor::new(&jw, self.m(), 0.0);
            &wf
        } else {
            &e.f
        };
        let first = est.step(f, &e.rinv);
        self.sigma_from(first, f, e, est, quick_above)
    }

    /// [`Self::sigma`] and `A+ dxc` on `e.f` (the particular solution's solve): where the
    /// guard's estimate uses the same factor (no prismatic joint), its first step and the
    /// command's solve run in one pass over the factor.
    pub(super) fn sigma_solve(
        &self,
        e: &Eval<N>,
        est: &mut Estimator,
        quick_above: f64,
        dxc: &Vector6<f64>,
    ) -> (f64, Vector6<f64>) {
        if self.prismatic || !e.f.chol {
            return (self.sigma(e, est, quick_above), e.f.apply(dxc));
        }
        let (a_inv_b, y) = e.f.apply2(&est.rhs(&e.rinv), dxc);
        let first = est.update(&a_inv_b, &e.rinv);
        (self.sigma_from(first, &e.f, e, est, quick_above), y)
    }

    /// The measure from the estimator's first step on `f` (the factor of `A_s`): that step
    /// when it suffices, else converged, else the exact singular values.
    fn sigma_from(
        &self,
        first: Option<Estimate>,
        f: &Factor,
        e: &Eval<N>,
        est: &mut Estimator,
        quick_above: f64,
    ) -> f64 {
        if let Some(first) = first {
            if first.converged() || (est.warm && first.sigma() >= quick_above) {
                return first.sigma();
            }
            if let Some(c) = est.converge(f, &e.rinv) {
                return c.sigma();
            }
        }
        let mut rs = [0.0; 6];
        for k in 0..6 {
            if e.rinv[k] > 0.0 {
                rs[k] = 1.0 / e.rinv[k];
            }
        }
        solve::sigma_min_weighted(&e.jc, &rs, &self.col_scale)
    }

    /// The paper's `k_s` for `dxc` at `e` (undamped pseudo-inverse).
    pub(super) fn k_s(&self, e: &Eval<N>, dxc: &Vector6<f64>) -> f64 {
        let d = solve::particular(&e.jc, &e.f, dxc);
        if d.iter().all(|v| v.is_finite()) { factor_of(&d, &self.dqmax).0 } else { 0.0 }
    }

    /// The guard's measure at `q` and `q +- dir tau` (clamped into the limits), all exact
    /// (no extrapolation): how the measure changes along `dir` from the present configuration.
    /// `step` is this sample's largest step along `dir` (same units as `tau`).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn probe(
        &self,
        q: &SVector<f64, N>,
        p: &Matrix6<f64>,
        dxc: &Vector6<f64>,
        dir: &SVector<f64, N>,
        tau: f64,
        step: f64,
    ) -> Probe {
        let at = |t: f64| self.measure(&if t == 0.0 { *q } else { self.integrate(q, dir, t) }, p, dxc);
        Probe { behind: at(-tau), at: at(0.0), ahead: at(tau), tau, step }
    }

    /// The guard's measure at `q`, exact (converged inverse iteration or the singular values;
    /// `k_s` for the paper's guard).
    pub(super) fn measure(&self, q: &SVector<f64, N>, p: &Matrix6<f64>, dxc: &Vector6<f64>) -> f64 {
        let e = self.eval(q, p);
        match self.cfg.kind {
            GuardKind::Sigma => {
                let mut est = self.est;
                self.sigma(&e, &mut est, f64::INFINITY)
            }
            GuardKind::Factor => self.k_s(&e, dxc),
        }
    }

    /// The minimum-norm joint velocity `J+ dX` at `q` for the configured mode and controlled
    /// DoFs (no optimisation, no scaling, no limits), with `T_e^b`. `dx` holds the `m`
    /// controlled entries; `p` is the 6x6 `P` (column-major) for the user mode.
    pub fn min_norm(&self, q: &SVector<f64, N>, dx: &[f64], p: &[f64]) -> (SVector<f64, N>, Frame) {
        let mut d = Vector6::zeros();
        for i in 0..self.m() {
            d[i] = dx.get(i).copied().unwrap_or(0.0);
        }
        let pm = if p.len() == 36 { Matrix6::from_column_slice(p) } else { Matrix6::identity() };
        let e = self.eval(q, &pm);
        (solve::particular(&e.jc, &e.f, &d), e.t_eb)
    }
}
