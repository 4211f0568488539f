//! `examples/custom_controller.rs`, a controller written against the public
//! API alone, runs paper_sim: the summary names it, the slaves close the
//! grasp to the scene's X_S^d and hold the sponge off the ground.

#[path = "../../examples/custom_controller.rs"]
mod example;

#[test]
fn the_example_controller_runs_paper_sim() {
    let scene = crate::common::crate_path("scenes/paper_sim.toml");
    let s = example::run(scene.to_str().unwrap(), &["sim.duration_s=5.0"]).unwrap();
    println!(
        "held {} steps, grasp force {:.2} N, dropped {}",
        s.held_steps, s.grasp_force_mean_n, s.sponge_dropped
    );
    assert_eq!(s.controller, "decentralized_pd");
    assert!(!s.sponge_dropped, "{s:?}");
    assert!(s.held_steps > 4000, "{s:?}");
    assert!(s.grasp_force_mean_n > 0.5, "{s:?}");
}
