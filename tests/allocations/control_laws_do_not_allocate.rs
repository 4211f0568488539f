//! The per-step control laws (the passive decomposition's update, HOSMC,
//! SMC and PD, the master law, tau = J^T U with the null-space torque)
//! allocate nothing after their first call:
//! their buffers are sized once and reused.

use crate::allocations_in;
use coteleop::control::decomposition::{Decomposition, SlaveTask};
use coteleop::control::master::{MasterGains, MasterInput, MasterOutput, master_force_into};
use coteleop::control::subsystem::{
    HosmcDiscretization, SubsystemController, SubsystemInput, SubsystemLaw,
};
use nalgebra::{DMatrix, DVector};

/// An SPD inertia, a Coriolis matrix, a gravity and a vector for slave `i`.
fn slave(i: usize, m: usize) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>, DVector<f64>) {
    let s = i as f64;
    let a = DMatrix::from_fn(m, m, |r, c| ((r * 3 + c) as f64 + s).sin());
    let inertia = &a * a.transpose() + DMatrix::identity(m, m) * (1.0 + s);
    let coriolis = DMatrix::from_fn(m, m, |r, c| 0.1 * ((r + 2 * c) as f64 - s).cos());
    let gravity = DVector::from_fn(m, |r, _| r as f64 - s);
    let v = DVector::from_fn(m, |r, _| 0.3 * (r as f64 + s).sin());
    (inertia, coriolis, gravity, v)
}

#[test]
fn decomposition_update_allocates_nothing() {
    for (count, m) in [(2, 2), (3, 3), (5, 3)] {
        let parts: Vec<_> = (0..count).map(|i| slave(i, m)).collect();
        let tasks: Vec<SlaveTask<'_>> = parts
            .iter()
            .map(|(inertia, coriolis, gravity, v)| SlaveTask {
                inertia,
                coriolis,
                gravity,
                velocity: v.as_slice(),
            })
            .collect();
        let mut d = Decomposition::new(&tasks).unwrap();
        let forces: Vec<&[f64]> = parts.iter().map(|p| p.3.as_slice()).collect();
        let (mut f_l, mut f_s) = (DVector::zeros(0), DVector::zeros(0));
        let mut u = vec![DVector::zeros(m); count];
        let (u_l, u_s) = (DVector::zeros(m), DVector::zeros((count - 1) * m));
        let n = allocations_in(|| {
            d.update(&tasks).unwrap();
            d.decompose_forces(&forces, &mut f_l, &mut f_s);
            d.slave_forces(&u_l, &u_s, &mut u);
        });
        assert_eq!(n, 0, "N = {count}, m = {m}: {n} allocations");
    }
}

#[test]
fn subsystem_laws_allocate_nothing() {
    let m = 3;
    let (inertia, coriolis, gravity, v) = slave(1, m);
    let gains = DVector::from_element(m, 2.0);
    let laws = [
        SubsystemLaw::Hosmc {
            lambda: gains.clone(),
            k: gains.clone(),
            discretization: HosmcDiscretization::Implicit,
        },
        SubsystemLaw::Hosmc {
            lambda: gains.clone(),
            k: gains.clone(),
            discretization: HosmcDiscretization::Explicit,
        },
        SubsystemLaw::Hosmc {
            lambda: gains.clone(),
            k: gains.clone(),
            discretization: HosmcDiscretization::BoundaryLayer { width_m_s2: 20.0 },
        },
        SubsystemLaw::Smc {
            lambda: gains.clone(),
            k: gains.clone(),
        },
        SubsystemLaw::Pd {
            kp: gains.clone(),
            kd: gains.clone(),
            ki: gains.clone(),
        },
    ];
    for (law, name) in laws.into_iter().zip([
        "hosmc implicit",
        "hosmc explicit",
        "hosmc boundary layer",
        "smc",
        "pd",
    ]) {
        let mut ctrl = SubsystemController::new(law);
        let input = SubsystemInput {
            inertia: &inertia,
            coriolis: &coriolis,
            gravity: &gravity,
            force: &v,
            xd: &v,
            xdd: &v,
            e: &v,
            e_dot: &v,
            desired_vel: &v,
            desired_acc: &v,
        };
        let n = allocations_in(|| {
            ctrl.force(&input, 1e-3);
        });
        assert_eq!(n, 0, "{name}: {n} allocations");
    }
}

#[test]
fn master_law_allocates_nothing() {
    let m = 3;
    let (inertia, coriolis, gravity, v) = slave(2, m);
    let gains = MasterGains {
        lambda: DVector::from_element(m, 1.0),
        k_m: DVector::from_element(m, 2.0),
    };
    let input = MasterInput {
        inertia: &inertia,
        coriolis: &coriolis,
        gravity: &gravity,
        x_m: v.as_slice(),
        xd_m: v.as_slice(),
        x_l_delayed: gravity.as_slice(),
        xd_l_delayed: v.as_slice(),
        rate_bound: 0.1,
    };
    let (mut out, mut scratch) = (MasterOutput::default(), DVector::zeros(0));
    let n = allocations_in(|| master_force_into(&gains, &input, &mut out, &mut scratch));
    assert_eq!(n, 0, "{n} allocations");
}

#[test]
fn task_to_joint_allocates_nothing_on_a_redundant_arm() {
    use coteleop::control::RobotState;
    use coteleop::control::{NullSpaceHold, NullSpaceWork, task_to_joint};
    use coteleop::model::{RobotModel, TaskAxes, TaskSpace, dynamics};
    // The RRPR under an xyz task: one redundant joint, the null-space path.
    let model = RobotModel::from_urdf_file(
        crate::common::crate_path("robots/rrpr.urdf"),
        Some("tool_tip"),
    )
    .unwrap();
    let n = model.dof();
    let mut data = model.make_data();
    let mut task = TaskSpace::new(&model, TaskAxes::parse("xyz").unwrap()).unwrap();
    let (q, qd, q0) = (vec![0.2, 0.3, 0.08, 0.1], vec![0.1; 4], vec![0.0; 4]);
    dynamics::compute_all(&model, &mut data, &q, &qd).unwrap();
    task.compute(&data).unwrap();
    let u = DVector::from_element(3, 1.0);
    let view = RobotState {
        id: coteleop::control::RobotId::from_index(0),
        name: "rrpr",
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
    for hold in [NullSpaceHold::Posture, NullSpaceHold::Orientation] {
        let mut work = NullSpaceWork::default();
        // Sized at the first call, then none.
        task_to_joint(&view, &u, 20.0, hold, &mut tau, &mut work);
        let count = allocations_in(|| task_to_joint(&view, &u, 20.0, hold, &mut tau, &mut work));
        assert_eq!(count, 0, "{hold:?}: {count} allocations");
    }
}
