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

/// A library user's controller: gravity compensation, reading the scene's
/// channel and publishing the signal port every update.
struct ChannelReader {
    signals: coteleop::control::LoopSignals,
}

impl coteleop::control::Controller for ChannelReader {
    fn name(&self) -> &str {
        "channel_reader"
    }

    fn needs_task_dynamics(&self) -> bool {
        // The arms sag under the rounding of their gravity compensation:
        // no task-space singularity check.
        false
    }

    fn control(
        &mut self,
        input: &coteleop::control::ControlInput<'_>,
        output: &mut coteleop::control::ControlOutput<'_>,
    ) -> Result<(), coteleop::control::ControlError> {
        let channel = input.channel.expect("the scene's channel runs");
        for (r, tau) in input.robots.iter().zip(output.torques.iter_mut()) {
            tau.copy_from_slice(r.data.gravity.as_slice());
        }
        let s = &mut self.signals;
        s.x_d.copy_from_slice(&channel.master_x);
        s.x_l_received.copy_from_slice(&channel.slaves_x[0]);
        s.delay_forward_s = channel.forward_delay_s;
        Ok(())
    }

    fn signals(&self) -> Option<&coteleop::control::LoopSignals> {
        Some(&self.signals)
    }
}

#[test]
fn a_library_controller_reading_the_channel_allocates_nothing() {
    let mut sim =
        Simulation::from_scene_file(crate_path("scenes/paper_sim.toml"), &["sim.duration_s=3.5"])
            .unwrap();
    let task = sim.model().task.clone().unwrap();
    sim.set_controller(Box::new(ChannelReader {
        signals: coteleop::control::LoopSignals::zeros(task.task_dim(), task.shape_dim()),
    }))
    .unwrap();
    sim.step().unwrap();
    let mut found = Vec::new();
    while !sim.is_finished() {
        let before = allocations_on_this_thread();
        sim.step().unwrap();
        let after = allocations_on_this_thread();
        if after > before {
            found.push((sim.data().step, after - before));
        }
    }
    assert!(
        found.is_empty(),
        "(step, allocations): {:?}",
        &found[..found.len().min(20)]
    );
    // It ran the scene's delay line: the slaves got X_m(t - T_f), not X_m(t).
    let s = sim.data().signals().unwrap();
    assert!(s.delay_forward_s > 0.1, "{s:?}");
}

#[test]
fn a_step_with_industrial_sensing_and_actuation_allocates_nothing() {
    for scene in ["scenes/paper_sim.toml", "scenes/paper_experiment.toml"] {
        let found = step_allocations(
            scene,
            &["sim.duration_s=3.5", "sensors.profile=\"industrial\""],
        );
        assert!(
            found.is_empty(),
            "{scene}: (step, control allocations, apply allocations): {:?}",
            &found[..found.len().min(20)]
        );
    }
}
