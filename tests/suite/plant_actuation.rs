//! The plant's joint-torque actuation is exact: at random (q, qdot, tau) the
//! rapier multibody's joint acceleration over one small step equals the
//! model's M^-1 (tau - C qdot - g), and free motion under gravity follows an
//! RK4 integration of the model.

use crate::common::{crate_path, one_robot_plant, pseudo_random};
use coteleop::model::{RobotModel, dynamics};
use coteleop::plant::{Plant, PlantConfig};
use nalgebra::{DVector, Isometry3, Vector3};

fn plant_with(model: &RobotModel, q0: &[f64], dt: f64, substeps: usize) -> Plant {
    let config = PlantConfig {
        dt_s: dt,
        substeps,
        gravity: model.gravity,
        ground: false,
    };
    one_robot_plant(model, q0, config, false)
}

fn forward_dynamics(model: &RobotModel, q: &[f64], qd: &[f64], tau: &[f64]) -> DVector<f64> {
    let mut d = model.make_data();
    dynamics::compute_all(model, &mut d, q, qd).unwrap();
    d.mass_matrix
        .clone()
        .cholesky()
        .unwrap()
        .solve(&(DVector::from_column_slice(tau) - &d.bias))
}

fn robots() -> Vec<RobotModel> {
    [
        "robots/two_link.urdf",
        "robots/rrpr.urdf",
        "robots/phantom_omni.urdf",
        "robots/ur_like.urdf",
    ]
    .iter()
    .map(|p| {
        let mut m = RobotModel::from_urdf_file(crate_path(p), None).unwrap();
        m.set_base_pose(Isometry3::new(
            Vector3::new(0.1, -0.2, 0.3),
            Vector3::new(0.2, 0.1, -0.4),
        ));
        m.set_gravity(Vector3::new(0.0, 0.0, -9.81));
        m
    })
    .collect()
}

/// Joint positions inside the limits.
fn random_q(model: &RobotModel, seed: u64) -> Vec<f64> {
    pseudo_random(model.dof(), seed, 1.0)
        .iter()
        .zip(&model.joints)
        .map(|(r, j)| {
            let (lo, hi) = (j.limits.lower.max(-2.0), j.limits.upper.min(2.0));
            lo + (hi - lo) * (0.25 + 0.5 * (r + 1.0) / 2.0)
        })
        .collect()
}

#[test]
fn one_step_acceleration_matches_the_model() {
    let dt = 1e-5;
    let mut worst: f64 = 0.0;
    for model in robots() {
        for seed in 0..10 {
            let q = random_q(&model, seed);
            let qd = pseudo_random(model.dof(), seed + 40, 0.5);
            let tau: Vec<f64> = pseudo_random(model.dof(), seed + 80, 1.0)
                .iter()
                .zip(&model.joints)
                .map(|(r, j)| r * 0.3 * j.limits.effort.unwrap_or(1.0).min(5.0))
                .collect();
            let mut plant = plant_with(&model, &q, dt, 1);
            plant.set_joint_velocities(coteleop::control::RobotId::from_index(0), &qd);
            let mut taus = vec![tau.clone()];
            plant.step(&mut taus).unwrap();
            let (mut q1, mut qd1) = (vec![0.0; model.dof()], vec![0.0; model.dof()]);
            plant.read_state(coteleop::control::RobotId::from_index(0), &mut q1, &mut qd1);
            let a_plant: DVector<f64> =
                DVector::from_iterator(model.dof(), qd1.iter().zip(&qd).map(|(a, b)| (a - b) / dt));
            let a_model = forward_dynamics(&model, &q, &qd, &tau);
            let rel = (&a_plant - &a_model).norm() / a_model.norm().max(1e-6);
            worst = worst.max(rel);
            assert!(
                rel < 1e-3,
                "{} seed {seed}: plant qdd {a_plant} vs model {a_model} (rel {rel:e})",
                model.name
            );
        }
    }
    eprintln!("worst relative acceleration error over 40 states: {worst:e}");
}

#[test]
fn free_motion_under_gravity_follows_rk4() {
    // The two-link arm in a vertical plane swinging for 1 s from rest about
    // its hanging pose (q1 = -pi/2), far from the joint limits, against an
    // RK4 integration of its model (the same measure `coteleop bench`
    // prints next to each solver setting).
    let robots = crate_path("robots");
    let mut table = String::new();
    let mut errors = Vec::new();
    for (dt, sub) in [
        (1e-3, 1),
        (1e-3, 4),
        (1e-3, 8),
        (5e-4, 4),
        (2.5e-4, 4),
        (1e-3, 2),
    ] {
        let e = coteleop::app::bench::free_motion_error(&robots, dt, sub).unwrap();
        table.push_str(&format!(
            "dt {dt:.1e} s, substeps {sub}: max |q - q_rk4| = {e:.3e} rad\n"
        ));
        errors.push(e);
    }
    eprintln!("{table}");
    // First order in dt/substeps: small, and shrinking with the substep.
    assert!(errors[1] < 1e-2, "{table}");
    assert!(errors[2] < errors[0], "more substeps must help:\n{table}");
    assert!(errors[4] < errors[1], "smaller dt must help:\n{table}");
    assert!(errors[5] < errors[0] && errors[1] < errors[5], "{table}");
    let ratio = errors[0] / errors[5];
    assert!(
        (1.5..2.5).contains(&ratio),
        "halving the substep halves the error:\n{table}"
    );
}

#[test]
fn end_effector_force_acts_as_jacobian_transpose() {
    // A force F at the end effector equals joint torques J^T F.
    let dt = 1e-5;
    for model in robots() {
        let q = random_q(&model, 3);
        let f = Vector3::new(0.7, -0.4, 0.9);
        let mut plant = plant_with(&model, &q, dt, 1);
        let ee = &model.links[model.ee_link];
        plant.set_external_force(
            coteleop::control::RobotId::from_index(0),
            ee,
            Vector3::zeros(),
            Some(f),
        );
        let mut taus = vec![vec![0.0; model.dof()]];
        plant.step(&mut taus).unwrap();
        let (mut q1, mut qd1) = (vec![0.0; model.dof()], vec![0.0; model.dof()]);
        plant.read_state(coteleop::control::RobotId::from_index(0), &mut q1, &mut qd1);
        let a_plant = DVector::from_iterator(model.dof(), qd1.iter().map(|v| v / dt));
        let mut d = model.make_data();
        coteleop::model::kinematics::jacobian(&model, &mut d, &q).unwrap();
        let jt_f: Vec<f64> = (0..model.dof())
            .map(|k| (0..3).map(|r| d.jacobian[(r, k)] * f[r]).sum())
            .collect();
        let a_model = forward_dynamics(&model, &q, &vec![0.0; model.dof()], &jt_f);
        let rel = (&a_plant - &a_model).norm() / a_model.norm().max(1e-6);
        assert!(
            rel < 1e-3,
            "{}: {a_plant} vs {a_model} ({rel:e})",
            model.name
        );
    }
}
