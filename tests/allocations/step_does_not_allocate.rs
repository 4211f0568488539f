//! The whole step (observe, the controller, the channel, the operator's
//! hand, then the plant, the sponge, the contacts and the metrics)
//! allocates nothing after the first step, for the teleoperation loop and
//! the simple controllers, at every step of a run, the ripple windows'
//! closing included. Rapier's own allocations inside its step are counted
//! apart (see `in_rapier`): its solver makes its work buffers each step.

use crate::allocations_on_this_thread;
use crate::common::crate_path;
use coteleop::sim::Simulation;

/// Steps after the first that allocated, with how many allocations their
/// control half and their apply half made, for `scene` with `sets`.
fn step_allocations(scene: &str, sets: &[&str]) -> Vec<(u64, usize, usize)> {
    let mut sim = Simulation::from_scene_file(crate_path(scene), sets).unwrap();
    sim.step().unwrap();
    let mut found = Vec::new();
    while !sim.is_finished() {
        let before = allocations_on_this_thread();
        sim.step_control().unwrap();
        let between = allocations_on_this_thread();
        sim.step_apply().unwrap();
        let after = allocations_on_this_thread();
        if after > before {
            found.push((sim.data().step, between - before, after - between));
        }
    }
    found
}

fn assert_no_allocation(scene: &str) {
    // 3.5 s: past every scene's metrics settling time and the first ripple
    // window, through the first grasp contacts.
    let found = step_allocations(scene, &["sim.duration_s=3.5"]);
    assert!(
        found.is_empty(),
        "{scene}: (step, control allocations, apply allocations): {:?}",
        &found[..found.len().min(20)]
    );
}

#[test]
fn a_teleoperation_step_allocates_nothing() {
    // With the delays, the mass uncertainty and the operator of the
    // paper's simulation.
    assert_no_allocation("scenes/paper_sim.toml");
}

#[test]
fn a_teleoperation_step_with_four_slaves_allocates_nothing() {
    assert_no_allocation("scenes/four_slaves.toml");
}

#[test]
fn a_teleoperation_step_of_the_experiment_allocates_nothing() {
    assert_no_allocation("scenes/paper_experiment.toml");
}

#[test]
fn a_simple_controller_step_allocates_nothing() {
    assert_no_allocation("scenes/grasp_lift.toml");
}

#[test]
fn the_classic_schemes_steps_allocate_nothing() {
    for kind in ["p_plus_d", "wave", "tdpa"] {
        let set = format!("control.kind=\"{kind}\"");
        let found = step_allocations(
            "scenes/paper_experiment.toml",
            &["sim.duration_s=3.5", set.as_str()],
        );
        assert!(
            found.is_empty(),
            "{kind}: (step, control allocations, apply allocations): {:?}",
            &found[..found.len().min(20)]
        );
    }
}
