//! Joint-space dynamics `tau = M(q) qddot + C(q, qdot) qdot + g(q)`:
//! CRBA, RNEA, gravity, bias and the Christoffel-consistent Coriolis matrix.
//!
//! Everything is in world axes at the world origin (Featherstone, "Rigid Body
//! Dynamics Algorithms", ch. 2 absolute coordinates), where a serial chain
//! needs no frame changes: S_k, v_k and the body inertias I_k all live in one
//! frame and subtree sums are plain sums.

use super::kinematics::{
    body_kinematics, fill_jacobian, fill_jacobian_dot, forward_velocity, world_from_link,
};
use super::spatial::{InertiaMatrix, SpatialVec, cross_force, cross_motion, spatial};
use super::{KernelError, RobotData, RobotModel};
use nalgebra::Vector3;

/// World-frame spatial inertia of every body, after forward kinematics.
pub(crate) fn update_world_inertias(model: &RobotModel, data: &mut RobotData) {
    for (k, body) in model.bodies.iter().enumerate() {
        data.body_inertia_world[k] = InertiaMatrix::from_body(body, &data.world_from_body[k]);
    }
}

/// Kinematics, world inertias and (with `qd`) velocities: what every kernel
/// below starts from.
fn prepare(
    model: &RobotModel,
    data: &mut RobotData,
    q: &[f64],
    qd: Option<&[f64]>,
) -> Result<(), KernelError> {
    body_kinematics(model, data, q)?;
    update_world_inertias(model, data);
    if let Some(qd) = qd {
        model.check_len("qdot", qd.len())?;
        forward_velocity(model, data, qd);
    }
    Ok(())
}

/// Composite inertias Ic_k = sum over bodies b >= k of I_b.
fn update_composite_inertias(data: &mut RobotData) {
    let n = data.body_inertia_world.len();
    let mut acc = InertiaMatrix::zero();
    for k in (0..n).rev() {
        acc += data.body_inertia_world[k];
        data.composite_inertia[k] = acc;
    }
}

/// Spatial acceleration that stands for gravity: the base accelerates up.
fn base_acceleration(model: &RobotModel) -> SpatialVec {
    spatial(Vector3::zeros(), -model.gravity)
}

/// Mass matrix M(q) into `data.mass_matrix` (composite rigid body algorithm:
/// M_ij = S_i^T Ic_j S_j for i <= j).
pub fn crba(model: &RobotModel, data: &mut RobotData, q: &[f64]) -> Result<(), KernelError> {
    prepare(model, data, q, None)?;
    fill_mass_matrix(model, data);
    Ok(())
}

fn fill_mass_matrix(model: &RobotModel, data: &mut RobotData) {
    update_composite_inertias(data);
    let n = model.dof();
    for j in 0..n {
        let f = data.composite_inertia[j].mul_motion(&data.motion_subspace[j]);
        for i in 0..=j {
            let m = data.motion_subspace[i].dot(&f);
            data.mass_matrix[(i, j)] = m;
            data.mass_matrix[(j, i)] = m;
        }
    }
}

/// Inverse dynamics (recursive Newton-Euler) with gravity: the joint forces
/// `tau = M qddot + C qdot + g` into `data.tau`.
pub fn rnea(
    model: &RobotModel,
    data: &mut RobotData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> Result<(), KernelError> {
    body_kinematics(model, data, q)?;
    model.check_len("qdot", qd.len())?;
    model.check_len("qddot", qdd.len())?;
    update_world_inertias(model, data);
    rnea_passes(model, data, qd, Some(qdd));
    Ok(())
}

/// The two RNEA passes on the current kinematics and inertias; result in
/// `data.tau`; `qdd = None` means zero acceleration.
fn rnea_passes(model: &RobotModel, data: &mut RobotData, qd: &[f64], qdd: Option<&[f64]>) {
    let n = model.dof();
    let mut v = SpatialVec::zeros();
    let mut a = base_acceleration(model);
    for k in 0..n {
        let s = data.motion_subspace[k];
        v += s * qd[k];
        a += cross_motion(&v, &s) * qd[k];
        if let Some(qdd) = qdd {
            a += s * qdd[k];
        }
        let inertia = &data.body_inertia_world[k];
        data.force[k] = inertia.mul_motion(&a) + cross_force(&v, &inertia.mul_motion(&v));
    }
    let mut f = SpatialVec::zeros();
    for k in (0..n).rev() {
        f += data.force[k];
        data.tau[k] = data.motion_subspace[k].dot(&f);
    }
}

/// Gravity torques g(q) = RNEA(q, 0, 0) into `data.gravity`.
pub fn gravity(model: &RobotModel, data: &mut RobotData, q: &[f64]) -> Result<(), KernelError> {
    prepare(model, data, q, None)?;
    fill_gravity(model, data);
    Ok(())
}

fn fill_gravity(model: &RobotModel, data: &mut RobotData) {
    let a0 = base_acceleration(model);
    let mut f = SpatialVec::zeros();
    for k in (0..model.dof()).rev() {
        f += data.body_inertia_world[k].mul_motion(&a0);
        data.gravity[k] = data.motion_subspace[k].dot(&f);
    }
}

/// Bias forces C(q, qdot) qdot + g(q) = RNEA(q, qdot, 0) into `data.bias`.
pub fn bias(
    model: &RobotModel,
    data: &mut RobotData,
    q: &[f64],
    qd: &[f64],
) -> Result<(), KernelError> {
    body_kinematics(model, data, q)?;
    model.check_len("qdot", qd.len())?;
    update_world_inertias(model, data);
    rnea_passes(model, data, qd, None);
    data.bias.copy_from(&data.tau);
    Ok(())
}

/// The Coriolis matrix C(q, qdot) into `data.coriolis`, in the Christoffel
/// form: C_ij = sum_k Gamma_ijk qdot_k with
/// Gamma_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2, so that
/// Mdot - 2C is skew-symmetric (paper Property 2) and C qdot = RNEA(q,qdot,0) - g.
///
/// Computed as C = sum_b J_b^T (I_b Jdot_b + B_b J_b) with
/// B_b = ((v_b x*) I_b - I_b (v_b x) + (I_b v_b) x̄*) / 2
/// (Echeandia & Wensing 2021, "Numerical methods to compute the Coriolis
/// matrix and Christoffel symbols for rigid-body systems"), summed over
/// subtrees so each entry is two dot products.
pub fn coriolis_matrix(
    model: &RobotModel,
    data: &mut RobotData,
    q: &[f64],
    qd: &[f64],
) -> Result<(), KernelError> {
    prepare(model, data, q, Some(qd))?;
    update_composite_inertias(data);
    fill_coriolis(model, data);
    Ok(())
}

/// Needs world inertias, composite inertias, velocities and Sdot.
///
/// With B_b = (Idot_b + (I_b v_b) x̄*) / 2 (since (v x*) I - I (v xm) = Idot)
/// and x̄* linear in its argument, the subtree sums are
/// Bc_k = (Idot_c,k + p_k x̄*) / 2 with p_k = sum_{b >= k} I_b v_b, so
/// Bc_k S = (Idot_c,k S + S x* p_k) / 2 and, x̄* being antisymmetric,
/// Bc_k^T S = (Idot_c,k S - S x* p_k) / 2. No 6 x 6 products are needed.
fn fill_coriolis(model: &RobotModel, data: &mut RobotData) {
    let n = model.dof();
    if n == 0 {
        return;
    }
    let mut idot = InertiaMatrix::zero();
    let mut p = SpatialVec::zeros();
    for k in (0..n).rev() {
        let inertia = &data.body_inertia_world[k];
        let v = &data.body_velocity[k];
        idot += inertia.derivative(v);
        p += inertia.mul_motion(v);
        data.composite_inertia_dot[k] = idot;
        data.composite_momentum[k] = p;
    }
    // Per column j: F_j = Ic_j Sdot_j + Bc_j S_j, and for the rows below the
    // diagonal (Ic_j S_j, Bc_j^T S_j); then C is written column by column.
    for j in 0..n {
        let s_j = &data.motion_subspace[j];
        let ic = &data.composite_inertia[j];
        let idot_s = data.composite_inertia_dot[j].mul_motion(s_j);
        let s_x_p = cross_force(s_j, &data.composite_momentum[j]);
        data.coriolis_f[j] = ic.mul_motion(&data.motion_subspace_dot[j]) + (idot_s + s_x_p) * 0.5;
        data.coriolis_g[j] = (ic.mul_motion(s_j), (idot_s - s_x_p) * 0.5);
    }
    let s = &data.motion_subspace;
    let sd = &data.motion_subspace_dot;
    let (f, g) = (&data.coriolis_f, &data.coriolis_g);
    for (col, column) in data.coriolis.as_mut_slice().chunks_exact_mut(n).enumerate() {
        let (f_col, s_col, sd_col) = (&f[col], &s[col], &sd[col]);
        for (row, out) in column.iter_mut().enumerate() {
            // Rows i <= j: S_i . F_j. Rows j > i: (Ic_j S_j) . Sdot_i + (Bc_j^T S_j) . S_i.
            *out = if row <= col {
                s[row].dot(f_col)
            } else {
                let (ic_s, bt_s) = &g[row];
                ic_s.dot(sd_col) + bt_s.dot(s_col)
            };
        }
    }
}

/// Everything a controller needs at (q, qdot) in one pass: forward
/// kinematics, J, Jdot, M, C, g and the bias C qdot + g.
pub fn compute_all(
    model: &RobotModel,
    data: &mut RobotData,
    q: &[f64],
    qd: &[f64],
) -> Result<(), KernelError> {
    prepare(model, data, q, Some(qd))?;
    data.world_from_ee = world_from_link(model, data, model.ee_link);
    fill_jacobian(model, data);
    fill_jacobian_dot(model, data, qd);
    fill_mass_matrix(model, data);
    fill_coriolis(model, data);
    fill_gravity(model, data);
    let n = model.dof();
    for i in 0..n {
        let mut s = data.gravity[i];
        for j in 0..n {
            s += data.coriolis[(i, j)] * qd[j];
        }
        data.bias[i] = s;
    }
    Ok(())
}

/// Kinetic energy 1/2 qdot^T M qdot, J, after `compute_all` (or FK, inertias
/// and velocities).
pub fn kinetic_energy(model: &RobotModel, data: &RobotData) -> f64 {
    (0..model.dof())
        .map(|k| {
            let v = &data.body_velocity[k];
            0.5 * v.dot(&data.body_inertia_world[k].mul_motion(v))
        })
        .sum()
}

/// Gravitational potential energy -sum m_b g . c_b, J, after forward
/// kinematics (zero at the world origin).
pub fn potential_energy(model: &RobotModel, data: &RobotData) -> f64 {
    model
        .bodies
        .iter()
        .enumerate()
        .map(|(k, b)| {
            let c = data.world_from_body[k].transform_point(&nalgebra::Point3::from(b.com));
            -b.mass * model.gravity.dot(&c.coords)
        })
        .sum()
}
