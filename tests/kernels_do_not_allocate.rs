//! The hot-path kernels (FK, J, Jdot, CRBA, RNEA, Coriolis, compute_all,
//! task space) allocate nothing once RobotData and TaskSpace exist.

mod common;

use common::shipped_robots;
use coteleop::model::{TaskAxes, TaskSpace, dynamics, kinematics};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn kernels_allocate_nothing() {
    for model in shipped_robots() {
        let n = model.dof();
        let q: Vec<f64> = (0..n).map(|i| 0.2 + 0.3 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.5 - 0.2 * i as f64).collect();
        let mut data = model.make_data();
        let axes = if n == 2 { "xy" } else { "xyz" };
        let mut ts = TaskSpace::new(&model, TaskAxes::parse(axes).unwrap()).unwrap();
        let before = ALLOCATIONS.load(Ordering::SeqCst);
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
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "{}: {} allocations in the hot path",
            model.name,
            after - before
        );
    }
}
