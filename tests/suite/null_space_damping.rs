//! The null-space torque of a redundant arm (the RRPR's roll for an xyz
//! task: posture holding, damping and the gravity the task force leaves
//! out) produces no task-space acceleration, J M^-1 (I - J^T Jbar^T) t0 = 0
//! with the dynamically consistent inverse; together with G_x = Jbar^T g
//! in U it compensates gravity exactly; tau = J^T U on square arms.

use crate::common::{crate_path, pseudo_random, random_dvector};
use coteleop::control::RobotState;
use coteleop::control::{NullSpaceHold, NullSpaceWork, task_to_joint};
use coteleop::model::{RobotModel, TaskAxes, TaskSpace, dynamics};

#[test]
fn null_space_torque_does_not_accelerate_the_task() {
    for (file, ee, axes) in [
        ("robots/rrpr.urdf", "tool_tip", "xyz"),
        ("robots/ur_like.urdf", "", "xyz"),
        ("robots/two_link.urdf", "tip", "xy"),
    ] {
        let model =
            RobotModel::from_urdf_file(crate_path(file), (!ee.is_empty()).then_some(ee)).unwrap();
        let n = model.dof();
        let mut data = model.make_data();
        let mut task = TaskSpace::new(&model, TaskAxes::parse(axes).unwrap()).unwrap();
        let k = task.axes.len();
        for seed in 0..10u64 {
            let mut q = pseudo_random(n, seed, 0.8);
            if file.contains("rrpr") {
                q[2] = 0.05 + 0.05 * q[2].abs(); // insertion inside its range
            }
            let qd = pseudo_random(n, seed + 100, 1.0);
            dynamics::compute_all(&model, &mut data, &q, &qd).unwrap();
            if task.compute(&data).is_err() {
                continue;
            }
            let u = random_dvector(k, seed + 200, 1.0);
            let q0 = pseudo_random(n, seed + 300, 0.5);
            let view = RobotState {
                id: coteleop::control::RobotId::from_index(0),
                name: "arm",
                observed: true,
                role: coteleop::control::Role::Slave,
                model: &model,
                data: &data,
                task: &task,
                x: &[],
                xd: &[],
                qd: &qd,
                q: &q,
                q0: &q0,
                x0: &[],
                xdd: None,
                force: &[],
            };
            let mut tau = vec![0.0; n];
            task_to_joint(
                &view,
                &u,
                20.0,
                NullSpaceHold::Posture,
                &mut tau,
                &mut NullSpaceWork::default(),
            );
            // With U = G_x and the arm at rest in its posture, tau = g.
            let mut at_rest = vec![0.0; n];
            let zeros = vec![0.0; n];
            task_to_joint(
                &RobotState {
                    qd: &zeros,
                    q0: &q,
                    x0: &[],
                    xdd: None,
                    ..view
                },
                &task.gravity,
                20.0,
                NullSpaceHold::Posture,
                &mut at_rest,
                &mut NullSpaceWork::default(),
            );
            let g_err = (nalgebra::DVector::from_column_slice(&at_rest) - &data.gravity).amax();
            assert!(
                g_err < 1e-9 * (1.0 + data.gravity.amax()),
                "{file} seed {seed}: gravity off by {g_err}"
            );
            let jt_u = task.jacobian.transpose() * &u;
            let null = nalgebra::DVector::from_column_slice(&tau) - &jt_u;
            let minv = data.mass_matrix.clone().try_inverse().unwrap();
            let task_acc = &task.jacobian * &minv * &null;
            assert!(
                task_acc.amax() < 1e-9 * (1.0 + null.amax()),
                "{file} seed {seed}: null-space torque {null} accelerates the task by {task_acc}"
            );
            if n == k {
                assert!(null.amax() < 1e-12, "{file}: no null space, tau = J^T U");
            } else {
                assert!(null.amax() > 1e-6, "{file}: the damping acts");
            }
        }
    }
}

#[test]
fn holding_the_orientation_turns_the_tool_back_without_moving_the_task() {
    // At rest in its posture with U = G_x, a tool turned from the held
    // orientation gets a null-space torque that turns it back (positive
    // work against the error) and leaves the task unaccelerated.
    for (file, axes) in [
        ("robots/ur_like.urdf", "xyz"),
        ("robots/seven_dof.urdf", "xyz"),
    ] {
        let model = RobotModel::from_urdf_file(crate_path(file), None).unwrap();
        let n = model.dof();
        let mut data = model.make_data();
        let mut task = TaskSpace::new(&model, TaskAxes::parse(axes).unwrap()).unwrap();
        let mut checked = 0;
        for seed in 0..10u64 {
            let q = pseudo_random(n, seed, 0.8);
            let zeros = vec![0.0; n];
            dynamics::compute_all(&model, &mut data, &q, &zeros).unwrap();
            if task.compute(&data).is_err() {
                continue;
            }
            let view = RobotState {
                id: coteleop::control::RobotId::from_index(0),
                name: "arm",
                observed: true,
                role: coteleop::control::Role::Slave,
                model: &model,
                data: &data,
                task: &task,
                x: &[],
                xd: &[],
                qd: &zeros,
                q: &q,
                q0: &q,
                x0: &[],
                xdd: None,
                force: &[],
            };
            let axis = nalgebra::Unit::new_normalize(nalgebra::Vector3::from_column_slice(
                pseudo_random(3, seed + 7, 1.0).as_slice(),
            ));
            let turn = nalgebra::UnitQuaternion::from_axis_angle(&axis, 0.05);
            let first = turn * data.world_from_ee.rotation;
            let mut tau = vec![0.0; n];
            task_to_joint(
                &view,
                &task.gravity,
                20.0,
                NullSpaceHold::Orientation,
                &mut tau,
                &mut NullSpaceWork::holding(first),
            );
            let minv = data.mass_matrix.clone().try_inverse().unwrap();
            let acc = &minv * (nalgebra::DVector::from_column_slice(&tau) - &data.gravity);
            let task_acc = &task.jacobian * &acc;
            assert!(
                task_acc.amax() < 1e-9 * (1.0 + acc.amax()),
                "{file} seed {seed}: {task_acc}"
            );
            // The restoring torque at the tool, f = Lambda_w e (Lambda_w
            // from the diagonal of M, as the controller scales it), does
            // positive work: f . omega-dot = f^T J_w N M^-1 J_w^T f > 0.
            let jw = data.jacobian.rows(3, 3);
            let omega_dot = jw * &acc;
            let mut mobility = nalgebra::Matrix3::zeros();
            for i in 0..n {
                let c = nalgebra::Vector3::new(jw[(0, i)], jw[(1, i)], jw[(2, i)]);
                mobility += c * c.transpose() / data.mass_matrix[(i, i)];
            }
            let f = mobility.try_inverse().unwrap() * (axis.into_inner() * 0.05);
            let omega_dot = nalgebra::Vector3::new(omega_dot[0], omega_dot[1], omega_dot[2]);
            assert!(
                omega_dot.dot(&f) > 0.0,
                "{file} seed {seed}: the tool turns away ({omega_dot} against {f})"
            );
            checked += 1;
        }
        assert!(
            checked >= 5,
            "{file}: only {checked} postures away from singularities"
        );
    }
}
