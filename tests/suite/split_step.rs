//! The step's two halves: `step_control` then `step_apply` is `advance`,
//! bit for bit; commands replaced in between are what the plant applies
//! (clamped to the effort limits) and change the run.

use crate::common::crate_path;
use coteleop::runner::Simulation;

fn build() -> Simulation {
    let loaded = coteleop::scene::load(
        &crate_path("scenes/paper_sim.toml"),
        &["sim.duration_s=0.6".to_string()],
    )
    .unwrap();
    Simulation::build(loaded).unwrap()
}

fn state(sim: &Simulation) -> Vec<f64> {
    sim.robots
        .iter()
        .flat_map(|r| r.q.iter().chain(&r.qd).chain(&r.tau).copied())
        .collect()
}

#[test]
fn the_halves_are_the_step_and_commands_can_be_replaced() {
    let (mut a, mut b, mut c) = (build(), build(), build());
    let slave = c.robots.iter().position(|r| r.name == "slave1").unwrap();
    for step in 0..a.total_steps {
        a.advance(step).unwrap();
        b.step_control(step).unwrap();
        b.step_apply(step).unwrap();
        c.step_control(step).unwrap();
        let commanded = c.commands()[slave][0];
        let replaced = match step {
            // Beyond the effort limit for one step: the plant clamps it.
            300 => 1e6,
            // Then a hand adds 2 N m on slave1's first joint.
            301.. => commanded + 2.0,
            _ => commanded,
        };
        c.commands_mut()[slave][0] = replaced;
        c.step_apply(step).unwrap();
        let limit = c.robots[slave].model.joints[0].limits.effort.unwrap();
        assert_eq!(c.robots[slave].tau[0], replaced.min(limit), "step {step}");
    }
    assert_eq!(state(&a), state(&b));
    assert_ne!(state(&a), state(&c));
}
