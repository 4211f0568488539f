//! Opening the grasp in mid-air is detected: paper_experiment with the
//! shape set point widened by 6 cm at 4-4.5 s reports `sponge_dropped` with
//! the time it fell; the same scene as shipped does not.

use crate::common::run_scene;

#[test]
fn opening_mid_air_is_a_drop() {
    let open = run_scene(
        "scenes/paper_experiment.toml",
        &[
            "sim.duration_s=6.0",
            "control.cooperative.x_s_desired=",
            "control.cooperative.x_s_waypoints=[[0.0,0.1,0.05,0.0],[4.0,0.1,0.05,0.0],[4.5,0.154,0.077,0.0]]",
        ],
    );
    let held = run_scene("scenes/paper_experiment.toml", &["sim.duration_s=6.0"]);
    let msg = format!(
        "opened: dropped {} at {:?} s, released at {:?} s; shipped: dropped {}",
        open.sponge_dropped, open.sponge_dropped_at_s, open.grasp_release_s, held.sponge_dropped
    );
    assert!(open.sponge_dropped, "{msg}");
    let at = open.sponge_dropped_at_s.unwrap();
    assert!((4.0..5.0).contains(&at), "{msg}");
    assert!(!held.sponge_dropped, "{msg}");
}
