//! The control half of the step (observe, the controller, the channel, the
//! operator's hand) allocates nothing after the first step, for the
//! teleoperation loop and the simple controllers, at every step of a run
//! past the metrics' settling time. Rapier's own allocations in the plant
//! half are counted apart (see `in_rapier`).

use crate::allocations_on_this_thread;
use crate::common::crate_path;
use coteleop::runner::Simulation;

/// Allocations of the control half per step after the first, for `scene`
/// with `sets`.
fn control_allocations(scene: &str, sets: &[&str]) -> Vec<(u64, usize)> {
    let mut sim = Simulation::from_scene_file(crate_path(scene), sets).unwrap();
    sim.step().unwrap();
    let mut found = Vec::new();
    while !sim.is_finished() {
        let before = allocations_on_this_thread();
        sim.step_control().unwrap();
        let n = allocations_on_this_thread() - before;
        if n > 0 {
            found.push((sim.data().step, n));
        }
        sim.step_apply().unwrap();
    }
    found
}

#[test]
fn a_teleoperation_control_update_allocates_nothing() {
    // With the delays, the mass uncertainty and the operator of the
    // paper's simulation.
    let found = control_allocations("scenes/paper_sim.toml", &["sim.duration_s=3.5"]);
    assert!(
        found.is_empty(),
        "(step, allocations): {:?}",
        &found[..found.len().min(20)]
    );
}

#[test]
fn a_simple_controller_update_allocates_nothing() {
    let found = control_allocations("scenes/grasp_lift.toml", &["sim.duration_s=3.5"]);
    assert!(
        found.is_empty(),
        "(step, allocations): {:?}",
        &found[..found.len().min(20)]
    );
}
