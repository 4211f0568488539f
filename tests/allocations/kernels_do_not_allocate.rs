//! The hot-path kernels (FK, J, Jdot, CRBA, RNEA, Coriolis, compute_all,
//! task space) allocate nothing once RobotData and TaskSpace exist.

use crate::allocations_on_this_thread;
use crate::common::shipped_robots;
use coteleop::model::{TaskAxes, TaskSpace, dynamics, kinematics};

#[test]
fn kernels_allocate_nothing() {
    for model in shipped_robots() {
        let n = model.dof();
        let q: Vec<f64> = (0..n).map(|i| 0.2 + 0.3 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.5 - 0.2 * i as f64).collect();
        let mut data = model.make_data();
        let axes = if n == 2 { "xy" } else { "xyz" };
        let mut ts = TaskSpace::new(&model, TaskAxes::parse(axes).unwrap()).unwrap();
        let before = allocations_on_this_thread();
        for _ in 0..10 {
            kinematics::forward_kinematics(&model, &mut data, &q).unwrap();
            kinematics::jacobian(&model, &mut data, &q).unwrap();
            kinematics::jacobian_dot(&model, &mut data, &q, &qd).unwrap();
            dynamics::crba(&model, &mut data, &q).unwrap();
            dynamics::rnea(&model, &mut data, &q, &qd, &qd).unwrap();
            dynamics::gravity(&model, &mut data, &q).unwrap();
            dynamics::bias(&model, &mut data, &q, &qd).unwrap();
            dynamics::coriolis_matrix(&model, &mut data, &q, &qd).unwrap();
            dynamics::compute_all(&model, &mut data, &q, &qd).unwrap();
            ts.compute(&data).unwrap();
        }
        let after = allocations_on_this_thread();
        assert_eq!(
            after - before,
            0,
            "{}: {} allocations in the hot path",
            model.name,
            after - before
        );
    }
}
