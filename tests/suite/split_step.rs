//! The step's two halves: `step_control` then `step_apply` is `step`,
//! bit for bit; commands replaced in between are what the plant applies
//! (clamped to the effort limits) and change the run.

use crate::common::crate_path;
use coteleop::sim::Simulation;

fn build() -> Simulation {
    let loaded = coteleop::scene::load(
        &crate_path("scenes/paper_sim.toml"),
        &["sim.duration_s=0.6".to_string()],
    )
    .unwrap();
    Simulation::from_loaded(&loaded).unwrap()
}

fn state(sim: &Simulation) -> Vec<f64> {
    let d = sim.data();
    d.robots
        .iter()
        .zip(&d.commands)
        .flat_map(|(r, tau)| r.q.iter().chain(&r.qd).chain(tau).copied())
        .collect()
}

#[test]
fn the_halves_are_the_step_and_commands_can_be_replaced() {
    let (mut a, mut b, mut c) = (build(), build(), build());
    let slave = c.model().robot_id("slave1").unwrap().index();
    for step in 0..a.model().total_steps {
        a.step().unwrap();
        b.step_control().unwrap();
        b.step_apply().unwrap();
        c.step_control().unwrap();
        let commanded = c.commands()[slave][0];
        let replaced = match step {
            // Beyond the effort limit for one step: the plant clamps it.
            300 => 1e6,
            // Then a hand adds 2 N m on slave1's first joint.
            301.. => commanded + 2.0,
            _ => commanded,
        };
        c.commands_mut()[slave][0] = replaced;
        c.step_apply().unwrap();
        let limit = c.model().robots[slave].model.joints[0]
            .limits
            .effort
            .unwrap();
        assert_eq!(c.applied()[slave][0], replaced.min(limit), "step {step}");
    }
    assert_eq!(state(&a), state(&b));
    assert_ne!(state(&a), state(&c));
}
