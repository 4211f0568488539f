//! Forward kinematics, the end-effector Jacobian and its time derivative.

use super::spatial::{SpatialVec, ang, cross_motion, lin, spatial};
use super::{JointKind, KernelError, RobotData, RobotModel};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// Forward kinematics: fills `world_from_body`, `world_from_ee` and
/// `motion_subspace`.
pub fn forward_kinematics(
    model: &RobotModel,
    data: &mut RobotData,
    q: &[f64],
) -> Result<(), KernelError> {
    body_kinematics(model, data, q)?;
    data.world_from_ee = world_from_link(model, data, model.ee_link);
    Ok(())
}

/// Body poses and motion subspaces only (the dynamics kernels do not need
/// the end-effector pose).
pub(crate) fn body_kinematics(
    model: &RobotModel,
    data: &mut RobotData,
    q: &[f64],
) -> Result<(), KernelError> {
    model.check_len("q", q.len())?;
    let mut world_from_parent = model.world_from_base;
    for (k, joint) in model.joints.iter().enumerate() {
        // parent_from_body = parent_from_joint * motion(q), composed by hand
        // so each joint costs one isometry product.
        let pj = &joint.parent_from_joint;
        let (world_from_body, s) = match joint.kind {
            JointKind::Revolute => {
                // R_pj (cos(q/2) + sin(q/2) (0, axis)), by linearity of the
                // quaternion product in its second factor.
                let (s, c) = (0.5 * q[k]).sin_cos();
                let rot = UnitQuaternion::new_unchecked(Quaternion::from(
                    pj.rotation.coords * c + joint.parent_rot_axis.coords * s,
                ));
                let world_from_body =
                    world_from_parent * Isometry3::from_parts(pj.translation, rot);
                // A rotation about the axis leaves the axis and the origin fixed.
                let z = world_from_parent.rotation * joint.axis_in_parent;
                let p = world_from_body.translation.vector;
                (world_from_body, spatial(z, p.cross(&z)))
            }
            JointKind::Prismatic => {
                let t = Translation3::from(pj.translation.vector + joint.axis_in_parent * q[k]);
                let world_from_body = world_from_parent * Isometry3::from_parts(t, pj.rotation);
                let z = world_from_parent.rotation * joint.axis_in_parent;
                (world_from_body, spatial(Vector3::zeros(), z))
            }
        };
        data.motion_subspace[k] = s;
        data.world_from_body[k] = world_from_body;
        world_from_parent = world_from_body;
    }
    Ok(())
}

/// Pose of any URDF link in the world, after [`forward_kinematics`].
pub fn world_from_link(model: &RobotModel, data: &RobotData, link: usize) -> Isometry3<f64> {
    let l = &model.links[link];
    match l.body {
        Some(b) => data.world_from_body[b] * l.body_from_link,
        None => model.world_from_base * l.body_from_link,
    }
}

/// Body velocities `v_k = v_{k-1} + S_k qdot_k` and `Sdot_k = v_k xm S_k`,
/// after [`forward_kinematics`].
pub(crate) fn forward_velocity(model: &RobotModel, data: &mut RobotData, qd: &[f64]) {
    let mut v = SpatialVec::zeros();
    for k in 0..model.dof() {
        let s = data.motion_subspace[k];
        v += s * qd[k];
        data.body_velocity[k] = v;
        data.motion_subspace_dot[k] = cross_motion(&v, &s);
    }
}

/// The end-effector geometric Jacobian (6 x n, linear rows first, world axes,
/// at the end-effector origin) into `data.jacobian`. Runs forward kinematics.
pub fn jacobian(model: &RobotModel, data: &mut RobotData, q: &[f64]) -> Result<(), KernelError> {
    forward_kinematics(model, data, q)?;
    fill_jacobian(model, data);
    Ok(())
}

/// Fills `data.jacobian` from the current forward kinematics.
pub(crate) fn fill_jacobian(model: &RobotModel, data: &mut RobotData) {
    let pe = data.world_from_ee.translation.vector;
    for k in 0..model.dof() {
        let s = &data.motion_subspace[k];
        let w = ang(s);
        let v = lin(s) + w.cross(&pe);
        set_twist_column(&mut data.jacobian, k, &v, &w);
    }
}

/// Jdot (6 x n) into `data.jacobian_dot` and Jdot * qdot into
/// `data.jdot_qdot`. Runs forward kinematics and velocities.
pub fn jacobian_dot(
    model: &RobotModel,
    data: &mut RobotData,
    q: &[f64],
    qd: &[f64],
) -> Result<(), KernelError> {
    forward_kinematics(model, data, q)?;
    model.check_len("qdot", qd.len())?;
    forward_velocity(model, data, qd);
    fill_jacobian_dot(model, data, qd);
    Ok(())
}

/// Fills `jacobian_dot` and `jdot_qdot` from the current kinematics and
/// velocities. Column k of J is `[nu_k + w_k x p_e; w_k]` for S_k = (w_k, nu_k),
/// so its derivative is `[nud_k + wd_k x p_e + w_k x pd_e; wd_k]` with
/// (wd_k, nud_k) = Sdot_k and pd_e the end-effector point velocity.
pub(crate) fn fill_jacobian_dot(model: &RobotModel, data: &mut RobotData, qd: &[f64]) {
    let n = model.dof();
    if n == 0 {
        data.jdot_qdot = nalgebra::Vector6::zeros();
        return;
    }
    let pe = data.world_from_ee.translation.vector;
    let v_last = data.body_velocity[n - 1];
    let v_ee = lin(&v_last) + ang(&v_last).cross(&pe);
    // Spatial acceleration of the last body at qddot = 0: sum of Sdot_k qdot_k.
    let mut acc = SpatialVec::zeros();
    for k in 0..n {
        let s = &data.motion_subspace[k];
        let sd = data.motion_subspace_dot[k];
        let wd = ang(&sd);
        let lin_dot = lin(&sd) + wd.cross(&pe) + ang(s).cross(&v_ee);
        set_twist_column(&mut data.jacobian_dot, k, &lin_dot, &wd);
        acc += sd * qd[k];
    }
    // Classical acceleration of the end-effector point: nud + wd x p + w x pd.
    let lin_acc = lin(&acc) + ang(&acc).cross(&pe) + ang(&v_last).cross(&v_ee);
    data.jdot_qdot =
        nalgebra::Vector6::new(lin_acc.x, lin_acc.y, lin_acc.z, acc[0], acc[1], acc[2]);
}

/// Writes `[linear; angular]` into column k of a 6 x n matrix.
fn set_twist_column(
    m: &mut nalgebra::DMatrix<f64>,
    k: usize,
    linear: &Vector3<f64>,
    angular: &Vector3<f64>,
) {
    let mut col = m.column_mut(k);
    col.fixed_rows_mut::<3>(0).copy_from(linear);
    col.fixed_rows_mut::<3>(3).copy_from(angular);
}
