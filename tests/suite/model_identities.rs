//! Rigid-body identities of the model kernels at random states, on the shipped
//! robots and on random generated chains (Pinocchio-style unit tests).

use crate::common::*;
use coteleop::model::{RobotModel, dynamics, kinematics};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

fn random_state(model: &RobotModel, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = model.dof();
    (
        pseudo_random(n, seed, 1.5),
        pseudo_random(n, seed + 1, 2.0),
        pseudo_random(n, seed + 2, 3.0),
    )
}

/// All identities at one state; returns a description of the first failure.
fn check_identities(model: &RobotModel, q: &[f64], qd: &[f64]) -> Result<(), String> {
    let n = model.dof();
    let mut d = model.make_data();
    dynamics::compute_all(model, &mut d, q, qd).unwrap();
    let zeros = vec![0.0; n];
    let g = rnea(model, q, &zeros, &zeros);
    let tol = 1e-10;

    // RNEA(q, 0, 0) = g
    let e = (&g - &d.gravity).amax() / (1.0 + g.amax());
    if e > tol {
        return Err(format!("RNEA(q,0,0) != g: {e:e}"));
    }
    // CRBA column i = RNEA(q, 0, e_i) - g ; M symmetric
    for i in 0..n {
        let mut ei = zeros.clone();
        ei[i] = 1.0;
        let col = rnea(model, q, &zeros, &ei) - &g;
        let e = (&col - d.mass_matrix.column(i)).amax() / (1.0 + col.amax());
        if e > tol {
            return Err(format!("CRBA column {i} != RNEA(q,0,e_i)-g: {e:e}"));
        }
    }
    if (&d.mass_matrix - d.mass_matrix.transpose()).amax() > 1e-14 * (1.0 + d.mass_matrix.amax()) {
        return Err("M not symmetric".into());
    }
    // C qdot = RNEA(q, qdot, 0) - g ; bias
    let h = rnea(model, q, qd, &zeros);
    let cqd = &d.coriolis * DVector::from_column_slice(qd);
    let e = (&cqd - (&h - &g)).amax() / (1.0 + h.amax());
    if e > tol {
        return Err(format!("C qdot != RNEA(q,qd,0)-g: {e:e}"));
    }
    let e = (&d.bias - &h).amax() / (1.0 + h.amax());
    if e > tol {
        return Err(format!("bias != RNEA(q,qd,0): {e:e}"));
    }
    // Mdot - 2C skew, Mdot by central differences along qdot.
    let step = 1e-6;
    let mdot = (mass_matrix(model, &axpy(q, step, qd)) - mass_matrix(model, &axpy(q, -step, qd)))
        / (2.0 * step);
    let n_mat = &mdot - &d.coriolis * 2.0;
    let e = (&n_mat + n_mat.transpose()).amax() / (1.0 + mdot.amax() + d.coriolis.amax());
    if e > 1e-7 {
        return Err(format!("Mdot - 2C not skew: {e:e}"));
    }
    // Christoffel form: C_ij = sum_k Gamma_ijk qd_k from dM/dq by differences.
    let dm: Vec<DMatrix<f64>> = (0..n)
        .map(|k| {
            let mut ek = zeros.clone();
            ek[k] = 1.0;
            (mass_matrix(model, &axpy(q, step, &ek)) - mass_matrix(model, &axpy(q, -step, &ek)))
                / (2.0 * step)
        })
        .collect();
    let mut c_fd = DMatrix::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                c_fd[(i, j)] += 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k];
            }
        }
    }
    let e = rel_err(&d.coriolis, &c_fd);
    if e > 1e-7 {
        return Err(format!(
            "C is not the Christoffel form: {e:e}\nC = {}\nC_fd = {}",
            d.coriolis, c_fd
        ));
    }
    // J against finite differences of forward kinematics.
    let mut dp = model.make_data();
    let mut dm_ = model.make_data();
    for k in 0..n {
        let mut ek = zeros.clone();
        ek[k] = 1.0;
        kinematics::forward_kinematics(model, &mut dp, &axpy(q, step, &ek)).unwrap();
        kinematics::forward_kinematics(model, &mut dm_, &axpy(q, -step, &ek)).unwrap();
        let dpos = (dp.world_from_ee.translation.vector - dm_.world_from_ee.translation.vector)
            / (2.0 * step);
        let drot = (dp.world_from_ee.rotation * dm_.world_from_ee.rotation.inverse()).scaled_axis()
            / (2.0 * step);
        for r in 0..3 {
            let e1 = (d.jacobian[(r, k)] - dpos[r]).abs();
            let e2 = (d.jacobian[(r + 3, k)] - drot[r]).abs();
            if e1 > 1e-7 || e2 > 1e-7 {
                return Err(format!(
                    "J column {k} row {r} differs from FK differences: {e1:e} {e2:e}"
                ));
            }
        }
    }
    // Jdot and Jdot qdot against differences of J along qdot.
    let mut jp = model.make_data();
    let mut jm = model.make_data();
    kinematics::jacobian(model, &mut jp, &axpy(q, step, qd)).unwrap();
    kinematics::jacobian(model, &mut jm, &axpy(q, -step, qd)).unwrap();
    let jdot_fd = (&jp.jacobian - &jm.jacobian) / (2.0 * step);
    let e = rel_err(&d.jacobian_dot, &jdot_fd);
    if e > 1e-7 {
        return Err(format!("Jdot differs from differences of J: {e:e}"));
    }
    let jdqd = &jdot_fd * DVector::from_column_slice(qd);
    for r in 0..6 {
        let e = (d.jdot_qdot[r] - jdqd[r]).abs() / (1.0 + jdqd.amax());
        if e > 1e-7 {
            return Err(format!("Jdot qdot row {r} differs: {e:e}"));
        }
    }
    Ok(())
}

#[test]
fn identities_hold_on_shipped_robots() {
    for model in shipped_robots() {
        for seed in 0..20 {
            let (q, qd, _) = random_state(&model, seed * 7);
            if let Err(e) = check_identities(&model, &q, &qd) {
                panic!("{} at q = {q:?}, qd = {qd:?}: {e}", model.name);
            }
        }
    }
}

/// Fixed seed so CI is reproducible (a failure names its case); set
/// PROPTEST_RNG_SEED to explore other cases.
fn config(cases: u32) -> ProptestConfig {
    let default = ProptestConfig::default();
    let rng_seed = match std::env::var("PROPTEST_RNG_SEED") {
        Ok(_) => default.rng_seed,
        Err(_) => proptest::test_runner::RngSeed::Fixed(0x5eed_c07e),
    };
    ProptestConfig {
        cases,
        rng_seed,
        failure_persistence: None,
        ..default
    }
}

proptest! {
    #![proptest_config(config(200))]

    #[test]
    fn identities_hold_on_random_chains(chain in gen_chain(), seed in 0u64..1000) {
        let model = chain_model(&chain);
        let (q, qd, _) = random_state(&model, seed);
        if let Err(e) = check_identities(&model, &q, &qd) {
            return Err(TestCaseError::fail(format!("{e}\nURDF: {}", chain_urdf(&chain))));
        }
    }

    #[test]
    fn energy_rate_equals_power_on_random_chains(chain in gen_chain(), seed in 0u64..1000) {
        let model = chain_model(&chain);
        let (q, qd, r) = random_state(&model, seed);
        // tau = M(q0) r: accelerations of order |r| whatever the chain's
        // inertia, so RK4's error stays far below the tolerance (a raw
        // 3 N m on a 3e-6 kg m^2 link is 1e6 rad/s^2, and RK4 at this step
        // then misses by 1e-4 of the work).
        let mut d = model.make_data();
        dynamics::compute_all(&model, &mut d, &q, &qd).unwrap();
        let tau: Vec<f64> = (&d.mass_matrix * DVector::from_column_slice(&r)).iter().copied().collect();
        let (dw, de) = integrate_work_and_energy(&model, &q, &qd, &tau, 0.05, 200);
        let scale = 1.0 + dw.abs() + energy(&model, &q, &qd).abs();
        prop_assert!((dw - de).abs() < 1e-8 * scale,
            "work {dw} != energy change {de}\nURDF: {}", chain_urdf(&chain));
    }
}

#[test]
fn energy_rate_equals_power_on_shipped_robots() {
    for model in shipped_robots() {
        let (q, qd, r) = random_state(&model, 3);
        // A third of each effort limit: large enough to move, small enough
        // for RK4 at this step to be exact to 1e-8.
        let tau: Vec<f64> = model
            .joints
            .iter()
            .zip(&r)
            .map(|(j, r)| r / 3.0 * j.limits.effort.unwrap_or(1.0) / 3.0)
            .collect();
        let (dw, de) = integrate_work_and_energy(&model, &q, &qd, &tau, 0.1, 400);
        let scale = 1.0 + dw.abs();
        assert!(
            (dw - de).abs() < 1e-8 * scale,
            "{}: work {dw} != energy change {de}",
            model.name
        );
        assert!(dw.abs() > 1e-6, "{}: the test moved nothing", model.name);
    }
}

fn energy(model: &RobotModel, q: &[f64], qd: &[f64]) -> f64 {
    let mut d = model.make_data();
    dynamics::compute_all(model, &mut d, q, qd).unwrap();
    dynamics::kinetic_energy(model, &d) + dynamics::potential_energy(model, &d)
}

/// Forward dynamics qddot = M^-1 (tau - C qdot - g).
fn qdd(model: &RobotModel, q: &[f64], qd: &[f64], tau: &[f64]) -> Vec<f64> {
    let mut d = model.make_data();
    dynamics::compute_all(model, &mut d, q, qd).unwrap();
    let rhs = DVector::from_column_slice(tau) - &d.bias;
    let chol = d
        .mass_matrix
        .clone()
        .cholesky()
        .expect("M positive definite");
    chol.solve(&rhs).iter().copied().collect()
}

/// RK4 on (q, qdot, work) with constant tau; returns (work, energy change).
fn integrate_work_and_energy(
    model: &RobotModel,
    q0: &[f64],
    qd0: &[f64],
    tau: &[f64],
    duration: f64,
    steps: usize,
) -> (f64, f64) {
    let n = model.dof();
    let dt = duration / steps as f64;
    let f = |x: &[f64]| -> Vec<f64> {
        let (q, qd) = (&x[..n], &x[n..2 * n]);
        let a = qdd(model, q, qd, tau);
        let power: f64 = qd.iter().zip(tau).map(|(a, b)| a * b).sum();
        let mut out = qd.to_vec();
        out.extend(a);
        out.push(power);
        out
    };
    let mut x: Vec<f64> = q0.iter().chain(qd0).copied().chain([0.0]).collect();
    for _ in 0..steps {
        let k1 = f(&x);
        let k2 = f(&axpy(&x, dt / 2.0, &k1));
        let k3 = f(&axpy(&x, dt / 2.0, &k2));
        let k4 = f(&axpy(&x, dt, &k3));
        for i in 0..x.len() {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    let e0 = energy(model, q0, qd0);
    let e1 = energy(model, &x[..n], &x[n..2 * n]);
    (x[2 * n], e1 - e0)
}
