//! `control.rate_hz`: the controllers run every n-th physics step and the
//! plant holds their torques in between (zero-order hold); at the physics
//! rate it is the default loop, bit for bit; at 500 Hz on a 1 kHz plant the
//! applied torques change only at the control updates, and paper_sim still
//! holds its grasp with smooth torques.

use crate::common::{crate_path, run_scene};
use coteleop::sim::Simulation;

fn torques_per_step(sets: &[&str], steps: u64) -> Vec<Vec<f64>> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let loaded = coteleop::scene::load(&crate_path("scenes/paper_sim.toml"), &sets).unwrap();
    let mut sim = Simulation::from_loaded(&loaded).unwrap();
    (0..steps)
        .map(|_| {
            sim.step().unwrap();
            sim.commands().iter().flat_map(|tau| tau.clone()).collect()
        })
        .collect()
}

#[test]
fn the_physics_rate_is_the_default_loop() {
    let a = torques_per_step(&[], 1500);
    let b = torques_per_step(&["control.rate_hz=1000"], 1500);
    assert_eq!(a, b);
}

#[test]
fn torques_are_held_between_control_updates() {
    let taus = torques_per_step(&["control.rate_hz=500"], 1500);
    let mut changes_at_updates = 0;
    for step in 1..taus.len() {
        if step % 2 == 1 {
            assert_eq!(taus[step], taus[step - 1], "step {step} is held");
        } else if taus[step] != taus[step - 1] {
            changes_at_updates += 1;
        }
    }
    assert!(
        changes_at_updates > 700,
        "{changes_at_updates} updates changed the torques"
    );
}

#[test]
fn paper_sim_at_500_hz_control() {
    let s = run_scene("scenes/paper_sim.toml", &["control.rate_hz=500"]);
    let msg = format!(
        "worst slave ripple ratio {:.2e}, grasp ripple {:.2e} N, locked {:.4} mm, shape {:.4} mm",
        s.slave_torque_ripple_ratio_max.unwrap(),
        s.grasp_force_ripple_p2p_max_n.unwrap(),
        s.locked_error_rms_m.unwrap() * 1e3,
        s.shape_error_rms_m.unwrap() * 1e3
    );
    println!("{msg}");
    assert!(!s.sponge_dropped, "{msg}");
    // The 500 Hz staircase itself is ripple above 5 Hz: a few percent at most.
    assert!(s.slave_torque_ripple_ratio_max.unwrap() < 0.05, "{msg}");
    assert!(s.locked_error_rms_m.unwrap() < 0.15e-3, "{msg}");
}
