//! The grasp holds through the whole of paper_sim and paper_experiment: the
//! sponge is never dropped, it is held off the ground (or the pedestal) from
//! 0.5 s after the grasp closes to the end, and its centroid stays within
//! 1 cm of the midpoint of the slaves' end effectors at every held step.

use crate::common::run_scene;

fn check(scene: &str, bound_m: f64) {
    let s = run_scene(scene, &[]);
    let grasp = s.grasp_start_s.unwrap();
    let held_expected = ((s.sim_time_s - grasp - 0.5) / 1e-3) as u64;
    // The summary's pad offset is the largest over the held steps, i.e.
    // every step from grasp_settle_s (0.5 s) after the grasp closes.
    let msg = format!(
        "{scene}: dropped {}, grasp at {grasp:.3} s, held {} of ~{held_expected} steps, centroid offset max {:.2} mm",
        s.sponge_dropped,
        s.held_steps,
        s.sponge_pad_offset_max_m * 1e3
    );
    println!("{msg}");
    assert!(!s.sponge_dropped, "{msg}");
    assert!(s.held_steps + 5 >= held_expected, "{msg}");
    assert!(s.sponge_pad_offset_max_m < bound_m, "{msg}");
}

#[test]
fn paper_sim_holds_throughout() {
    check("scenes/paper_sim.toml", 0.01);
}

#[test]
fn paper_experiment_holds_throughout() {
    check("scenes/paper_experiment.toml", 0.01);
}
