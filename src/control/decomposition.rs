//! Passive decomposition of N slaves (paper eq. 6-15) into the locked system
//! (the group's overall motion, m DOF) and the shape system (the relative
//! positions X_i - X_{i+1}, (N-1) m DOF).
//!
//! With each slave's task-space dynamics M_xi Xddot_i + C_xi Xdot_i + G_xi =
//! U_i + F_i (eq. 4) stacked block-diagonally (eq. 5), the velocity map
//! (eq. 7)
//!
//! ```text
//! [Xdot_L; Xdot_S] = S(X) Xdot,  S = [Psi_1 ... Psi_N; I -I 0 ...; ...; 0 ... I -I],
//! Psi_i = (sum_j M_xj)^-1 M_xi                                   (eq. 8)
//! ```
//!
//! block-diagonalises the inertia, S^-T M_x S^-1 = diag(M_L, M_S) (eq. 11),
//! and gives the Coriolis blocks of eq. 13,
//! [[C_L, C_LS], [C_SL, C_S]] = S^-T M_x d/dt(S^-1) + S^-T C_x S^-1,
//! gravity [G_L; G_S] = S^-T G_x, and the force maps of eq. 12:
//! [U_L; U_S] = S^-T U, so U = S^T [U_L; U_S]. The decomposition conserves
//! power: Xdot^T U = Xdot_L^T U_L + Xdot_S^T U_S.

use super::ensure_len;
use nalgebra::{DMatrix, DVector};

/// Why a decomposition could not be formed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DecompositionError {
    /// Fewer than two slaves, or slaves with different task dimensions.
    #[error("passive decomposition needs at least two slaves with the same task axes: {0}")]
    Shape(String),
    /// The summed inertia or S is singular.
    #[error("the slaves' summed task inertia is singular")]
    Singular,
}

/// The decomposed dynamics at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Decomposition {
    /// Task dimension m of every slave.
    pub m: usize,
    /// Number of slaves N.
    pub slaves: usize,
    /// S (n x n).
    pub s: DMatrix<f64>,
    /// S^-1.
    pub s_inv: DMatrix<f64>,
    /// dS/dt.
    pub s_dot: DMatrix<f64>,
    /// Psi_i, each m x m.
    pub psi: Vec<DMatrix<f64>>,
    /// Locked inertia M_L (m x m).
    pub m_l: DMatrix<f64>,
    /// Shape inertia M_S ((n - m) x (n - m)).
    pub m_s: DMatrix<f64>,
    /// C_L, C_LS, C_SL, C_S.
    pub c_l: DMatrix<f64>,
    /// Coupling C_LS (m x (n - m)).
    pub c_ls: DMatrix<f64>,
    /// Coupling C_SL ((n - m) x m).
    pub c_sl: DMatrix<f64>,
    /// Shape Coriolis C_S.
    pub c_s: DMatrix<f64>,
    /// Locked gravity G_L.
    pub g_l: DVector<f64>,
    /// Shape gravity G_S.
    pub g_s: DVector<f64>,
    /// Xdot_L.
    pub xd_l: DVector<f64>,
    /// Xdot_S.
    pub xd_s: DVector<f64>,
    work: Workspace,
}

/// One slave's task-space dynamics at the current state.
#[derive(Debug, Clone, Copy)]
pub struct SlaveTask<'a> {
    /// M_xi.
    pub inertia: &'a DMatrix<f64>,
    /// C_xi.
    pub coriolis: &'a DMatrix<f64>,
    /// G_xi.
    pub gravity: &'a DVector<f64>,
    /// Xdot_i (m values).
    pub velocity: &'a [f64],
}

/// Buffers of one decomposition, reused from step to step.
#[derive(Debug, Clone, PartialEq)]
struct Workspace {
    mdot: Vec<DMatrix<f64>>,
    psi_dot: Vec<DMatrix<f64>>,
    sum: DMatrix<f64>,
    sum_dot: DMatrix<f64>,
    sum_inv: DMatrix<f64>,
    /// Sum of C_i over all slaves.
    c_sum: DMatrix<f64>,
    /// Tail sums over slaves i > k, per shape index k: R_k (of Psi_i),
    /// Rdot_k, T_k (of M_i), U_k (of C_i); and P_k = S Rdot_k + C_sum R_k -
    /// U_k, the (L, k) block of C.
    r: Vec<DMatrix<f64>>,
    r_dot: Vec<DMatrix<f64>>,
    t_m: Vec<DMatrix<f64>>,
    t_c: Vec<DMatrix<f64>>,
    p: Vec<DMatrix<f64>>,
    /// m x m temporaries.
    block: DMatrix<f64>,
    block2: DMatrix<f64>,
}

impl Decomposition {
    /// Decomposes the slaves' task dynamics (eq. 7-13). `Mdot_xi` is taken
    /// as C_xi + C_xi^T (Property 2 of the task-space dynamics).
    pub fn new(slaves: &[SlaveTask<'_>]) -> Result<Self, DecompositionError> {
        let count = slaves.len();
        if count < 2 {
            return Err(DecompositionError::Shape(format!("{count} slave(s)")));
        }
        let m = slaves[0].inertia.nrows();
        let mut d = Self::zeros(m, count);
        d.update(slaves)?;
        Ok(d)
    }

    fn zeros(m: usize, count: usize) -> Self {
        let n = count * m;
        let k = n - m;
        let z = |r, c| DMatrix::zeros(r, c);
        // The shape rows of S are constant: X_Si = X_i - X_{i+1}.
        let mut s = z(n, n);
        for r in 0..count - 1 {
            for a in 0..m {
                s[(m + r * m + a, r * m + a)] = 1.0;
                s[(m + r * m + a, (r + 1) * m + a)] = -1.0;
            }
        }
        Self {
            m,
            slaves: count,
            s,
            s_inv: z(n, n),
            s_dot: z(n, n),
            psi: vec![z(m, m); count],
            m_l: z(m, m),
            m_s: z(k, k),
            c_l: z(m, m),
            c_ls: z(m, k),
            c_sl: z(k, m),
            c_s: z(k, k),
            g_l: DVector::zeros(m),
            g_s: DVector::zeros(k),
            xd_l: DVector::zeros(m),
            xd_s: DVector::zeros(k),
            work: Workspace {
                mdot: vec![z(m, m); count],
                psi_dot: vec![z(m, m); count],
                sum: z(m, m),
                sum_dot: z(m, m),
                sum_inv: z(m, m),
                c_sum: z(m, m),
                r: vec![z(m, m); count - 1],
                r_dot: vec![z(m, m); count - 1],
                t_m: vec![z(m, m); count - 1],
                t_c: vec![z(m, m); count - 1],
                p: vec![z(m, m); count - 1],
                block: z(m, m),
                block2: z(m, m),
            },
        }
    }

    /// Recomputes the decomposition for the slaves' state now, in place
    /// (no allocation when the number of slaves and axes is unchanged).
    ///
    /// S^-1 in closed form: X_i = X_L + sum_k (R_k - \[k < i\] I) X_Sk with
    /// R_k = sum_{j > k} Psi_j (from X_L = sum Psi_i X_i, sum Psi_i = I), so
    /// its row block i is V_i = [I, B_i0, ...], B_ik = R_k - \[k < i\] I, and
    /// d/dt V_i = [0, Rdot_0, ...]. S^-T A S^-1 = sum_i V_i^T A_i V_i for
    /// the block-diagonal M_x, C_x then sums in closed form with the tail
    /// sums T_k, U_k of M_i, C_i over i > k (and S R_k = T_k):
    ///
    /// ```text
    /// M_L = S,  M_S(k,l) = T_max(k,l) - T_k R_l          (off-diagonal 0)
    /// C_L = sum C_i,  C_LS(l) = P_l = S Rdot_l + C_sum R_l - U_l,
    /// C_SL(k) = R_k^T C_sum - U_k,
    /// C_S(k,l) = R_k^T P_l - T_k Rdot_l - U_k R_l + U_max(k,l)
    /// ```
    ///
    /// and [G_L; G_S] = S^-T G_x as for the forces.
    ///
    /// O(N^2) blocks of m x m work, no n x n product or inverse.
    pub fn update(&mut self, slaves: &[SlaveTask<'_>]) -> Result<(), DecompositionError> {
        let count = slaves.len();
        if count < 2 {
            return Err(DecompositionError::Shape(format!("{count} slave(s)")));
        }
        let m = slaves[0].inertia.nrows();
        if slaves
            .iter()
            .any(|s| s.inertia.nrows() != m || s.velocity.len() != m)
        {
            return Err(DecompositionError::Shape("task dimensions differ".into()));
        }
        if count != self.slaves || m != self.m {
            *self = Self::zeros(m, count);
        }
        let w = &mut self.work;
        w.sum.fill(0.0);
        w.sum_dot.fill(0.0);
        for (s, md) in slaves.iter().zip(w.mdot.iter_mut()) {
            md.tr_copy_from(s.coriolis);
            *md += s.coriolis;
            w.sum += s.inertia;
            w.sum_dot += &*md;
        }
        w.sum_inv.copy_from(&w.sum);
        if !w.sum_inv.try_inverse_mut() {
            return Err(DecompositionError::Singular);
        }
        // Psi_i = sum^-1 M_i; d/dt Psi_i = sum^-1 (Mdot_i - sumdot Psi_i).
        for i in 0..count {
            self.psi[i].gemm(1.0, &w.sum_inv, slaves[i].inertia, 0.0);
            w.block.copy_from(&w.mdot[i]);
            w.block.gemm(-1.0, &w.sum_dot, &self.psi[i], 1.0);
            w.psi_dot[i].gemm(1.0, &w.sum_inv, &w.block, 0.0);
            self.s.view_mut((0, i * m), (m, m)).copy_from(&self.psi[i]);
            self.s_dot
                .view_mut((0, i * m), (m, m))
                .copy_from(&w.psi_dot[i]);
        }
        // Tail sums over i > k, from the last shape index down.
        let shapes = count - 1;
        for kk in (0..shapes).rev() {
            let i = kk + 1;
            extend_tail_sum(&mut w.r, kk, &self.psi[i]);
            extend_tail_sum(&mut w.r_dot, kk, &w.psi_dot[i]);
            extend_tail_sum(&mut w.t_m, kk, slaves[i].inertia);
            extend_tail_sum(&mut w.t_c, kk, slaves[i].coriolis);
        }
        w.c_sum.fill(0.0);
        for sl in slaves {
            w.c_sum += sl.coriolis;
        }
        // S^-1 (for the force maps and checks): row block i = [I, B_i0, ...].
        self.s_inv.fill(0.0);
        for i in 0..count {
            for a in 0..m {
                self.s_inv[(i * m + a, a)] = 1.0;
            }
            for kk in 0..shapes {
                let mut b = self.s_inv.view_mut((i * m, m + kk * m), (m, m));
                b.copy_from(&w.r[kk]);
                if kk < i {
                    for a in 0..m {
                        b[(a, a)] -= 1.0;
                    }
                }
            }
        }
        // The blocks (eq. 11, 13).
        self.m_l.copy_from(&w.sum);
        self.c_l.copy_from(&w.c_sum);
        // [G_L; G_S] = S^-T G_x, the map of the measured forces.
        apply_s_inv_t(
            &self.s_inv,
            m,
            count,
            |i| slaves[i].gravity.as_slice(),
            &mut self.g_l,
            &mut self.g_s,
        );
        for l in 0..shapes {
            // P_l = S Rdot_l + C_sum R_l - U_l.
            let p = &mut w.p[l];
            p.copy_from(&w.t_c[l]);
            p.gemm(1.0, &w.sum, &w.r_dot[l], -1.0);
            p.gemm(1.0, &w.c_sum, &w.r[l], 1.0);
            self.c_ls.view_mut((0, l * m), (m, m)).copy_from(p);
        }
        for kk in 0..shapes {
            // C_SL(k) = R_k^T C_sum - U_k.
            w.block.copy_from(&w.t_c[kk]);
            w.block.gemm_tr(1.0, &w.r[kk], &w.c_sum, -1.0);
            self.c_sl.view_mut((kk * m, 0), (m, m)).copy_from(&w.block);
            for l in 0..shapes {
                let far = kk.max(l);
                // M_S(k,l) = T_max(k,l) - T_k R_l.
                w.block.copy_from(&w.t_m[far]);
                w.block.gemm(-1.0, &w.t_m[kk], &w.r[l], 1.0);
                self.m_s
                    .view_mut((kk * m, l * m), (m, m))
                    .copy_from(&w.block);
                // C_S(k,l) = R_k^T P_l - T_k Rdot_l - U_k R_l + U_max(k,l).
                w.block2.copy_from(&w.t_c[far]);
                w.block2.gemm_tr(1.0, &w.r[kk], &w.p[l], 1.0);
                w.block2.gemm(-1.0, &w.t_m[kk], &w.r_dot[l], 1.0);
                w.block2.gemm(-1.0, &w.t_c[kk], &w.r[l], 1.0);
                self.c_s
                    .view_mut((kk * m, l * m), (m, m))
                    .copy_from(&w.block2);
            }
        }
        // Xdot_L = sum Psi_i Xdot_i, Xdot_Sk = Xdot_k - Xdot_{k+1} (eq. 7).
        self.xd_l.fill(0.0);
        for (p, s) in self.psi.iter().zip(slaves) {
            self.xd_l.gemv(
                1.0,
                p,
                &nalgebra::DVectorView::from_slice(s.velocity, self.m),
                1.0,
            );
        }
        for kk in 0..count - 1 {
            for a in 0..m {
                self.xd_s[kk * m + a] = slaves[kk].velocity[a] - slaves[kk + 1].velocity[a];
            }
        }
        Ok(())
    }

    /// The full decomposed inertia S^-T M_x S^-1 (for checks): block
    /// diagonal by construction of S.
    pub fn inertia_blocks(&self, mx: &DMatrix<f64>) -> DMatrix<f64> {
        self.s_inv.transpose() * mx * &self.s_inv
    }

    /// Slave task forces from the locked and shape forces, U = S^T [U_L; U_S]
    /// (eq. 12): U_i = Psi_i^T U_L + U_S,i - U_S,i-1 (the shape terms that
    /// exist), into `out` (one m-vector per slave).
    pub fn slave_forces(&self, u_l: &DVector<f64>, u_s: &DVector<f64>, out: &mut [DVector<f64>]) {
        let m = self.m;
        for (i, u) in out.iter_mut().enumerate().take(self.slaves) {
            u.gemv_tr(1.0, &self.psi[i], u_l, 0.0);
            if i + 1 < self.slaves {
                *u += u_s.rows(i * m, m);
            }
            if i > 0 {
                *u -= u_s.rows((i - 1) * m, m);
            }
        }
    }

    /// Locked and shape forces from slave forces, [F_L; F_S] = S^-T F (eq. 12).
    pub fn decompose_forces(&self, f: &[&[f64]], f_l: &mut DVector<f64>, f_s: &mut DVector<f64>) {
        apply_s_inv_t(&self.s_inv, self.m, self.slaves, |i| f[i], f_l, f_s);
    }
}

/// One step of a tail sum from the last index down: sums[k] = sums[k + 1]
/// + x, or x for the last k.
fn extend_tail_sum(sums: &mut [DMatrix<f64>], k: usize, x: &DMatrix<f64>) {
    let (lo, hi) = sums.split_at_mut(k + 1);
    match hi.first() {
        Some(next) => lo[k].copy_from(next),
        None => lo[k].fill(0.0),
    }
    lo[k] += x;
}

/// [V_L; V_S] = S^-T [v_0; ...; v_N-1] for per-slave m-vectors `v(i)`:
/// sum_i V_i^T v_i with V_i the row block i of `s_inv` (see
/// [`Decomposition::update`]).
fn apply_s_inv_t<'a>(
    s_inv: &DMatrix<f64>,
    m: usize,
    count: usize,
    v: impl Fn(usize) -> &'a [f64],
    out_l: &mut DVector<f64>,
    out_s: &mut DVector<f64>,
) {
    let n = m * count;
    ensure_len(out_l, m);
    ensure_len(out_s, n - m);
    out_l.fill(0.0);
    out_s.fill(0.0);
    for i in 0..count {
        let vi = nalgebra::DVectorView::from_slice(v(i), m);
        *out_l += &vi;
        out_s.gemv_tr(1.0, &s_inv.view((i * m, m), (m, n - m)), &vi, 1.0);
    }
}
