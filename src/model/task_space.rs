//! Task-space dynamics (paper eq. 4): for task coordinates X = selected rows
//! of the end-effector pose, `M_x Xddot + C_x Xdot + G_x = U` with `tau = J^T U`.
//!
//! One construction serves square and redundant Jacobians: the dynamically
//! consistent inverse `Jbar = M^-1 J^T Lambda`, `Lambda = (J M^-1 J^T)^-1`,
//! `C_x = Jbar^T C Jbar - Lambda Jdot Jbar`, `G_x = Jbar^T g` (Khatib 1987).
//! For a square nonsingular J, Jbar = J^-1 and these are exactly eq. 4's
//! `J^-T M J^-1`, `J^-T (C - M J^-1 Jdot) J^-1`, `J^-T g`. In both cases
//! `d/dt Lambda - 2 C_x` is skew-symmetric (for task motions, i.e. qdot in
//! the range of Jbar).

use super::{KernelError, RobotData, RobotModel};
use nalgebra::{DMatrix, DVector, Isometry3, Vector3};

/// Which rows of the 6 x n end-effector Jacobian are task coordinates:
/// `x y z` (position) and `rx ry rz` (angular velocity), world axes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskAxes {
    rows: Vec<usize>,
    spec: String,
}

impl TaskAxes {
    /// Parses `"xy"`, `"xyz"`, `"x,y,rz"`...: letters `x y z` are
    /// positions, `rx ry rz` rotations about world axes.
    pub fn parse(spec: &str) -> Result<Self, KernelError> {
        let bad = |message: &str| KernelError::BadTaskAxes {
            spec: spec.to_string(),
            message: message.to_string(),
        };
        let mut rows = Vec::new();
        let mut chars = spec.chars().filter(|c| !matches!(c, ',' | ' ')).peekable();
        while let Some(c) = chars.next() {
            let row = match c {
                'x' => 0,
                'y' => 1,
                'z' => 2,
                'r' => match chars.next() {
                    Some('x') => 3,
                    Some('y') => 4,
                    Some('z') => 5,
                    _ => return Err(bad("'r' must be followed by x, y or z")),
                },
                _ => return Err(bad("use the letters x, y, z and rx, ry, rz")),
            };
            if rows.contains(&row) {
                return Err(bad("an axis is listed twice"));
            }
            rows.push(row);
        }
        if rows.is_empty() {
            return Err(bad("no axis given"));
        }
        Ok(Self {
            rows,
            spec: spec.to_string(),
        })
    }

    /// Rows of the 6 x n Jacobian (0-2 linear, 3-5 angular).
    pub fn rows(&self) -> &[usize] {
        &self.rows
    }

    /// Number of task coordinates.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Never true: parsing rejects an empty spec.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The spec as written.
    pub fn spec(&self) -> &str {
        &self.spec
    }

    /// A world force on the end effector along these axes (its components
    /// on x, y, z; zero on the rotation axes): into `out`, one per axis.
    pub fn force_on_axes(&self, force_world: &Vector3<f64>, out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.rows
                .iter()
                .map(|&row| if row < 3 { force_world[row] } else { 0.0 }),
        );
    }

    /// The world force whose components on the position axes are `task`
    /// (rotation axes ignored).
    pub fn world_force(&self, task: &[f64]) -> Vector3<f64> {
        let mut world = Vector3::zeros();
        for (&row, &f) in self.rows.iter().zip(task) {
            if row < 3 {
                world[row] = f;
            }
        }
        world
    }

    /// The task position of a pose: position components for x, y, z,
    /// rotation-vector components for rx, ry, rz; into `out`.
    pub fn position(&self, pose: &Isometry3<f64>, out: &mut [f64]) {
        let p = pose.translation.vector;
        let r = pose.rotation.scaled_axis();
        for (o, &row) in out.iter_mut().zip(&self.rows) {
            *o = if row < 3 { p[row] } else { r[row - 3] };
        }
    }
}

/// Default bound on the task Jacobian's condition number: beyond it the
/// task-space inertia grows like cond^2 and is reported as singular.
pub const DEFAULT_MAX_CONDITION_NUMBER: f64 = 1e4;

/// Task-space quantities for one robot and one choice of axes, with the
/// work space to compute them without allocating.
#[derive(Debug, Clone)]
pub struct TaskSpace {
    /// The task axes.
    pub axes: TaskAxes,
    /// Task Jacobian J (k x n).
    pub jacobian: DMatrix<f64>,
    /// Its time derivative (k x n).
    pub jacobian_dot: DMatrix<f64>,
    /// Task inertia M_x = Lambda (k x k).
    pub inertia: DMatrix<f64>,
    /// Task Coriolis matrix C_x (k x k).
    pub coriolis: DMatrix<f64>,
    /// Task gravity G_x (k).
    pub gravity: DVector<f64>,
    /// Dynamically consistent inverse Jbar (n x k); J^-1 when square.
    pub jacobian_inverse: DMatrix<f64>,
    /// sigma_max / sigma_min of J (infinite when rank-deficient).
    pub condition_number: f64,
    /// Bound above which [`TaskSpace::compute`] reports a singularity.
    pub max_condition_number: f64,
    chol_m: DMatrix<f64>,
    chol_k: DMatrix<f64>,
    minv_jt: DMatrix<f64>,
    tmp_nk: DMatrix<f64>,
    tmp_kk: DMatrix<f64>,
}

impl TaskSpace {
    /// Allocates for `model` and `axes`.
    pub fn new(model: &RobotModel, axes: TaskAxes) -> Result<Self, KernelError> {
        let (n, k) = (model.dof(), axes.len());
        if k > n {
            return Err(KernelError::TooManyTaskAxes { axes: k, dof: n });
        }
        Ok(Self {
            axes,
            jacobian: DMatrix::zeros(k, n),
            jacobian_dot: DMatrix::zeros(k, n),
            inertia: DMatrix::zeros(k, k),
            coriolis: DMatrix::zeros(k, k),
            gravity: DVector::zeros(k),
            jacobian_inverse: DMatrix::zeros(n, k),
            condition_number: f64::NAN,
            max_condition_number: DEFAULT_MAX_CONDITION_NUMBER,
            chol_m: DMatrix::zeros(n, n),
            chol_k: DMatrix::zeros(k, k),
            minv_jt: DMatrix::zeros(n, k),
            tmp_nk: DMatrix::zeros(n, k),
            tmp_kk: DMatrix::zeros(k, k),
        })
    }

    /// Task-space M_x, C_x, G_x from `data` filled by
    /// [`crate::model::dynamics::compute_all`]. On a singularity the fields
    /// are left as they were and the condition number is still updated.
    pub fn compute(&mut self, data: &RobotData) -> Result<(), KernelError> {
        let (k, n) = self.jacobian.shape();
        for (r, &row) in self.axes.rows.iter().enumerate() {
            for c in 0..n {
                self.jacobian[(r, c)] = data.jacobian[(row, c)];
                self.jacobian_dot[(r, c)] = data.jacobian_dot[(row, c)];
            }
        }
        // Condition number from the eigenvalues of J J^T (k <= 6).
        for a in 0..k {
            for b in 0..=a {
                let g = self.jacobian.row(a).dot(&self.jacobian.row(b));
                self.tmp_kk[(a, b)] = g;
                self.tmp_kk[(b, a)] = g;
            }
        }
        self.condition_number = condition_from_gram(&self.tmp_kk);
        // NaN (a non-finite Jacobian) fails too.
        if self.condition_number.is_nan() || self.condition_number > self.max_condition_number {
            return Err(KernelError::Singular {
                condition_number: self.condition_number,
                limit: self.max_condition_number,
            });
        }
        // M^-1 J^T via Cholesky.
        self.chol_m.copy_from(&data.mass_matrix);
        if !cholesky_in_place(&mut self.chol_m) {
            return Err(KernelError::MassMatrixNotPositiveDefinite);
        }
        self.minv_jt.tr_copy_from(&self.jacobian);
        cholesky_solve_in_place(&self.chol_m, &mut self.minv_jt);
        // Lambda = (J M^-1 J^T)^-1.
        self.jacobian.mul_to(&self.minv_jt, &mut self.chol_k);
        if !cholesky_in_place(&mut self.chol_k) {
            return Err(KernelError::Singular {
                condition_number: f64::INFINITY,
                limit: self.max_condition_number,
            });
        }
        self.inertia.fill_with_identity();
        cholesky_solve_in_place(&self.chol_k, &mut self.inertia);
        symmetrize(&mut self.inertia);
        // Jbar = M^-1 J^T Lambda.
        self.minv_jt
            .mul_to(&self.inertia, &mut self.jacobian_inverse);
        // C_x = Jbar^T C Jbar - Lambda Jdot Jbar.
        data.coriolis
            .mul_to(&self.jacobian_inverse, &mut self.tmp_nk);
        self.jacobian_inverse
            .tr_mul_to(&self.tmp_nk, &mut self.coriolis);
        self.jacobian_dot
            .mul_to(&self.jacobian_inverse, &mut self.tmp_kk);
        self.coriolis.gemm(-1.0, &self.inertia, &self.tmp_kk, 1.0);
        // G_x = Jbar^T g.
        self.jacobian_inverse
            .tr_mul_to(&data.gravity, &mut self.gravity);
        Ok(())
    }
}

fn symmetrize(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    for i in 0..n {
        for j in 0..i {
            let s = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = s;
            m[(j, i)] = s;
        }
    }
}

/// In-place Cholesky A = L L^T (lower triangle holds L, upper is zeroed).
/// Returns false if A is not positive definite. On the column-major slice
/// (element (i, j) at i + j n): with nalgebra's (i, j) indexing the factor
/// and solves made a two-link task-space update 10 % slower.
pub(crate) fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    let a = a.as_mut_slice();
    let scale = (0..n).map(|i| a[i + i * n].abs()).fold(0.0, f64::max);
    for j in 0..n {
        let mut d = a[j + j * n];
        for p in 0..j {
            d -= a[j + p * n] * a[j + p * n];
        }
        if d.is_nan() || d <= 1e-14 * scale {
            return false;
        }
        let d = d.sqrt();
        a[j + j * n] = d;
        for i in (j + 1)..n {
            let mut s = a[i + j * n];
            for p in 0..j {
                s -= a[i + p * n] * a[j + p * n];
            }
            a[i + j * n] = s / d;
        }
        for i in 0..j {
            a[i + j * n] = 0.0;
        }
    }
    true
}

/// Solves L L^T X = B in place (B overwritten by X), L from [`cholesky_in_place`].
pub(crate) fn cholesky_solve_in_place(l: &DMatrix<f64>, b: &mut DMatrix<f64>) {
    let n = l.nrows();
    let l = l.as_slice();
    for col in b.as_mut_slice().chunks_exact_mut(n) {
        for i in 0..n {
            let mut s = col[i];
            for p in 0..i {
                s -= l[i + p * n] * col[p];
            }
            col[i] = s / l[i + i * n];
        }
        for i in (0..n).rev() {
            let mut s = col[i];
            for p in (i + 1)..n {
                s -= l[p + i * n] * col[p];
            }
            col[i] = s / l[i + i * n];
        }
    }
}

/// sqrt(lambda_max / lambda_min) of a symmetric PSD Gram matrix (k <= 6),
/// by cyclic Jacobi rotations on a stack copy.
fn condition_from_gram(g: &DMatrix<f64>) -> f64 {
    let k = g.nrows();
    assert!(k <= 6, "task space has at most 6 axes");
    // One and two axes (planar arms) in closed form; the Jacobi sweeps
    // below were a fifth of a two-link task-space update.
    if k == 1 {
        return if g[(0, 0)] > 0.0 { 1.0 } else { f64::INFINITY };
    }
    if k == 2 {
        let (a, b, d) = (g[(0, 0)], g[(0, 1)], g[(1, 1)]);
        let hi = 0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt();
        // lambda_min = det / lambda_max, without the cancellation of m - r.
        let lo = (a * d - b * b) / hi;
        return if hi > 0.0 && lo > 0.0 {
            (hi / lo).sqrt()
        } else {
            f64::INFINITY
        };
    }
    let mut a = [[0.0f64; 6]; 6];
    for i in 0..k {
        for j in 0..k {
            a[i][j] = g[(i, j)];
        }
    }
    for _sweep in 0..50 {
        let mut off = 0.0;
        for i in 0..k {
            for j in (i + 1)..k {
                off += a[i][j] * a[i][j];
            }
        }
        if off < 1e-30 {
            break;
        }
        for p in 0..k {
            for q in (p + 1)..k {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for r in 0..k {
                    let (arp, arq) = (a[r][p], a[r][q]);
                    a[r][p] = c * arp - s * arq;
                    a[r][q] = s * arp + c * arq;
                }
                for r in 0..k {
                    let (apr, aqr) = (a[p][r], a[q][r]);
                    a[p][r] = c * apr - s * aqr;
                    a[q][r] = s * apr + c * aqr;
                }
            }
        }
    }
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (i, row) in a.iter().enumerate().take(k) {
        lo = lo.min(row[i]);
        hi = hi.max(row[i]);
    }
    if lo.is_nan() || lo <= 0.0 || hi == 0.0 {
        return f64::INFINITY;
    }
    (hi / lo).sqrt()
}
