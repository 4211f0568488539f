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
    /// Xdot_i.
    pub velocity: &'a DVector<f64>,
}

fn block_diag(blocks: impl Iterator<Item = DMatrix<f64>>, n: usize, m: usize) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(n, n);
    for (i, b) in blocks.enumerate() {
        out.view_mut((i * m, i * m), (m, m)).copy_from(&b);
    }
    out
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
        if slaves
            .iter()
            .any(|s| s.inertia.nrows() != m || s.velocity.len() != m)
        {
            return Err(DecompositionError::Shape("task dimensions differ".into()));
        }
        let n = count * m;
        let mut sum = DMatrix::zeros(m, m);
        let mut sum_dot = DMatrix::zeros(m, m);
        let mdots: Vec<DMatrix<f64>> = slaves
            .iter()
            .map(|s| s.coriolis + s.coriolis.transpose())
            .collect();
        for (s, md) in slaves.iter().zip(&mdots) {
            sum += s.inertia;
            sum_dot += md;
        }
        let sum_inv = sum.try_inverse().ok_or(DecompositionError::Singular)?;
        let psi: Vec<DMatrix<f64>> = slaves.iter().map(|s| &sum_inv * s.inertia).collect();
        // d/dt Psi_i = sum^-1 (Mdot_i - sumdot Psi_i).
        let psi_dot: Vec<DMatrix<f64>> = mdots
            .iter()
            .zip(&psi)
            .map(|(md, p)| &sum_inv * (md - &sum_dot * p))
            .collect();
        let mut s = DMatrix::zeros(n, n);
        let mut s_dot = DMatrix::zeros(n, n);
        for i in 0..count {
            s.view_mut((0, i * m), (m, m)).copy_from(&psi[i]);
            s_dot.view_mut((0, i * m), (m, m)).copy_from(&psi_dot[i]);
        }
        let eye = DMatrix::<f64>::identity(m, m);
        for r in 0..count - 1 {
            s.view_mut((m + r * m, r * m), (m, m)).copy_from(&eye);
            s.view_mut((m + r * m, (r + 1) * m), (m, m))
                .copy_from(&(-&eye));
        }
        let s_inv = s
            .clone()
            .try_inverse()
            .ok_or(DecompositionError::Singular)?;
        let s_inv_t = s_inv.transpose();
        let mx = block_diag(slaves.iter().map(|s| s.inertia.clone()), n, m);
        let cx = block_diag(slaves.iter().map(|s| s.coriolis.clone()), n, m);
        let gx = DVector::from_iterator(n, slaves.iter().flat_map(|s| s.gravity.iter().copied()));
        let xd = DVector::from_iterator(n, slaves.iter().flat_map(|s| s.velocity.iter().copied()));
        let m_dec = &s_inv_t * &mx * &s_inv;
        // d/dt S^-1 = -S^-1 Sdot S^-1 (eq. 13).
        let s_inv_dot = -(&s_inv * &s_dot * &s_inv);
        let c_dec = &s_inv_t * &mx * &s_inv_dot + &s_inv_t * &cx * &s_inv;
        let g_dec = &s_inv_t * gx;
        let xd_dec = &s * xd;
        let k = n - m;
        Ok(Self {
            m,
            slaves: count,
            m_l: m_dec.view((0, 0), (m, m)).into_owned(),
            m_s: m_dec.view((m, m), (k, k)).into_owned(),
            c_l: c_dec.view((0, 0), (m, m)).into_owned(),
            c_ls: c_dec.view((0, m), (m, k)).into_owned(),
            c_sl: c_dec.view((m, 0), (k, m)).into_owned(),
            c_s: c_dec.view((m, m), (k, k)).into_owned(),
            g_l: g_dec.rows(0, m).into_owned(),
            g_s: g_dec.rows(m, k).into_owned(),
            xd_l: xd_dec.rows(0, m).into_owned(),
            xd_s: xd_dec.rows(m, k).into_owned(),
            s,
            s_inv,
            s_dot,
            psi,
        })
    }

    /// The full decomposed inertia S^-T M_x S^-1 (for checks): block
    /// diagonal by construction of S.
    pub fn inertia_blocks(&self, mx: &DMatrix<f64>) -> DMatrix<f64> {
        self.s_inv.transpose() * mx * &self.s_inv
    }

    /// Slave task forces from the locked and shape forces: U = S^T [U_L; U_S] (eq. 12).
    pub fn slave_forces(&self, u_l: &DVector<f64>, u_s: &DVector<f64>) -> Vec<DVector<f64>> {
        let u_dec =
            DVector::from_iterator(u_l.len() + u_s.len(), u_l.iter().chain(u_s.iter()).copied());
        let u = self.s.transpose() * u_dec;
        (0..self.slaves)
            .map(|i| u.rows(i * self.m, self.m).into_owned())
            .collect()
    }

    /// Locked and shape forces from slave forces: [F_L; F_S] = S^-T F (eq. 12).
    pub fn decompose_forces(&self, f: &[DVector<f64>]) -> (DVector<f64>, DVector<f64>) {
        let n = self.slaves * self.m;
        let stacked = DVector::from_iterator(n, f.iter().flat_map(|v| v.iter().copied()));
        let dec = self.s_inv.transpose() * stacked;
        (
            dec.rows(0, self.m).into_owned(),
            dec.rows(self.m, n - self.m).into_owned(),
        )
    }
}
