//! Task-space dynamics (paper eq. 4): the square-J formulas, the dynamically
//! consistent Lambda for redundant arms, Lambdadot - 2 C_x skew, consistency
//! with the joint-space dynamics, and singularity reporting.

use crate::common::{axpy, crate_path, pseudo_random};
use coteleop::model::{KernelError, RobotModel, TaskAxes, TaskSpace, dynamics};
use nalgebra::{DMatrix, DVector, Vector3};

fn load(path: &str) -> RobotModel {
    let mut m = RobotModel::from_urdf_file(crate_path(path), None).unwrap();
    m.set_gravity(Vector3::new(0.0, -9.81, -3.0));
    m
}

fn task(model: &RobotModel, axes: &str, q: &[f64], qd: &[f64]) -> Result<TaskSpace, KernelError> {
    let mut data = model.make_data();
    dynamics::compute_all(model, &mut data, q, qd).unwrap();
    let mut ts = TaskSpace::new(model, TaskAxes::parse(axes).unwrap()).unwrap();
    ts.compute(&data)?;
    Ok(ts)
}

#[test]
fn square_jacobian_matches_eq4() {
    let model = load("robots/two_link.urdf");
    let mut data = model.make_data();
    for seed in 0..20 {
        let mut q = pseudo_random(2, seed, 2.0);
        q[1] = 0.3 + q[1].abs(); // away from the stretched singularity
        let qd = pseudo_random(2, seed + 50, 2.0);
        dynamics::compute_all(&model, &mut data, &q, &qd).unwrap();
        let ts = task(&model, "xy", &q, &qd).unwrap();
        let j = data.jacobian.rows(0, 2).into_owned();
        let jd = data.jacobian_dot.rows(0, 2).into_owned();
        let ji = j.clone().try_inverse().unwrap();
        let jit = ji.transpose();
        let mx = &jit * &data.mass_matrix * &ji;
        let cx = &jit * (&data.coriolis - &data.mass_matrix * &ji * &jd) * &ji;
        let gx = &jit * &data.gravity;
        let close = |a: &DMatrix<f64>, b: &DMatrix<f64>| (a - b).amax() < 1e-10 * (1.0 + b.amax());
        assert!(close(&ts.inertia, &mx), "M_x {} vs {}", ts.inertia, mx);
        assert!(close(&ts.coriolis, &cx), "C_x {} vs {}", ts.coriolis, cx);
        assert!((&ts.gravity - &gx).amax() < 1e-10 * (1.0 + gx.amax()));
        assert!(close(&ts.jacobian_inverse, &ji));
        assert!(ts.condition_number.is_finite() && ts.condition_number >= 1.0);
    }
}

/// Lambda at q (fresh computation).
fn lambda(model: &RobotModel, axes: &str, q: &[f64]) -> DMatrix<f64> {
    task(model, axes, q, &vec![0.0; q.len()]).unwrap().inertia
}

fn check_skew_and_consistency(path: &str, axes: &str, q: &[f64], xd: &[f64]) {
    let model = load(path);
    let n = model.dof();
    let ts0 = task(&model, axes, q, &vec![0.0; n]).unwrap();
    // A task motion: qdot = Jbar xdot (no null-space velocity).
    let qd: Vec<f64> = (&ts0.jacobian_inverse * DVector::from_column_slice(xd))
        .iter()
        .copied()
        .collect();
    let ts = task(&model, axes, q, &qd).unwrap();
    let h = 1e-6;
    let ldot = (lambda(&model, axes, &axpy(q, h, &qd)) - lambda(&model, axes, &axpy(q, -h, &qd)))
        / (2.0 * h);
    let n_mat = &ldot - &ts.coriolis * 2.0;
    let skew_err = (&n_mat + n_mat.transpose()).amax() / (1.0 + ldot.amax());
    assert!(
        skew_err < 1e-6,
        "{path}: Lambdadot - 2 C_x not skew: {skew_err:e}"
    );

    // tau = J^T U drives X with Lambda Xdd + C_x Xd + G_x = U.
    let mut data = model.make_data();
    dynamics::compute_all(&model, &mut data, q, &qd).unwrap();
    let k = ts.axes.len();
    let u = DVector::from_column_slice(&pseudo_random(k, 9, 5.0));
    let tau = ts.jacobian.transpose() * &u;
    let qdd = data
        .mass_matrix
        .clone()
        .cholesky()
        .unwrap()
        .solve(&(tau - &data.bias));
    let xdd = &ts.jacobian * &qdd + &ts.jacobian_dot * DVector::from_column_slice(&qd);
    let lhs = &ts.inertia * &xdd + &ts.coriolis * DVector::from_column_slice(xd) + &ts.gravity;
    let e = (&lhs - &u).amax() / (1.0 + u.amax());
    assert!(
        e < 1e-9,
        "{path}: task dynamics inconsistent with joint dynamics: {e:e}"
    );
    // Jbar^T M Jbar = Lambda.
    let l2 = ts.jacobian_inverse.transpose() * &data.mass_matrix * &ts.jacobian_inverse;
    assert!((&l2 - &ts.inertia).amax() < 1e-9 * (1.0 + l2.amax()));
}

#[test]
fn square_two_link_is_skew_and_consistent() {
    check_skew_and_consistency("robots/two_link.urdf", "xy", &[0.4, 1.2], &[0.3, -0.7]);
}

#[test]
fn redundant_rrpr_is_skew_and_consistent() {
    check_skew_and_consistency(
        "robots/rrpr.urdf",
        "xyz",
        &[0.3, -0.4, 0.05, 0.8],
        &[0.1, -0.2, 0.15],
    );
}

#[test]
fn spatial_ur_like_is_skew_and_consistent() {
    check_skew_and_consistency(
        "robots/ur_like.urdf",
        "xyz",
        &[0.2, -1.0, 1.3, -0.6, 1.1, 0.4],
        &[0.1, 0.05, -0.2],
    );
}

#[test]
fn singularity_is_reported_with_its_condition_number() {
    let model = load("robots/two_link.urdf");
    for q2 in [0.0, 1e-7] {
        match task(&model, "xy", &[0.3, q2], &[0.0, 0.0]) {
            Err(KernelError::Singular {
                condition_number,
                limit,
            }) => {
                assert!(condition_number > limit, "{condition_number} <= {limit}")
            }
            other => panic!("stretched arm (q2 = {q2}) not reported singular: {other:?}"),
        }
    }
    let ok = task(&model, "xy", &[0.3, 0.5], &[0.0, 0.0]).unwrap();
    assert!(ok.condition_number < 20.0, "{}", ok.condition_number);
}

#[test]
fn bad_axes_are_errors() {
    let model = load("robots/two_link.urdf");
    assert!(matches!(
        TaskSpace::new(&model, TaskAxes::parse("xyz").unwrap()),
        Err(KernelError::TooManyTaskAxes { axes: 3, dof: 2 })
    ));
    for bad in ["", "xq", "xx", "r"] {
        assert!(TaskAxes::parse(bad).is_err(), "'{bad}' accepted");
    }
    assert_eq!(TaskAxes::parse("x,y,rz").unwrap().rows(), &[0, 1, 5]);
}

/// The reported condition number is sigma_max / sigma_min of the task
/// Jacobian, from nalgebra's SVD, for one, two (closed form) and three or
/// six task axes (Jacobi sweeps on J J^T).
#[test]
fn condition_number_is_the_jacobians_singular_value_ratio() {
    for (path, axes) in [
        ("robots/two_link.urdf", "x"),
        ("robots/two_link.urdf", "xy"),
        ("robots/rrpr.urdf", "xyz"),
        ("robots/ur_like.urdf", "x,y,z,rx,ry,rz"),
    ] {
        let model = load(path);
        let n = model.dof();
        let mut data = model.make_data();
        for seed in 0..20 {
            let q = pseudo_random(n, seed, 2.0);
            let qd = vec![0.0; n];
            dynamics::compute_all(&model, &mut data, &q, &qd).unwrap();
            let mut ts = TaskSpace::new(&model, TaskAxes::parse(axes).unwrap()).unwrap();
            ts.max_condition_number = f64::INFINITY;
            let _ = ts.compute(&data);
            let j = ts.jacobian.clone();
            let sv = j.svd(false, false).singular_values;
            let expected = sv.max() / sv.min();
            let rel = (ts.condition_number - expected).abs() / expected;
            assert!(
                rel < 1e-6,
                "{path} {axes} seed {seed}: {} vs SVD {expected}",
                ts.condition_number
            );
        }
    }
}
