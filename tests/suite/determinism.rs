//! The same scene and seed give bit-identical summaries; a different seed
//! of the random mass perturbation gives a different run.

use crate::common::run_scene_uncached as run_scene;

fn without_timing(mut s: coteleop::metrics::Summary) -> coteleop::metrics::Summary {
    s.wall_time_s = 0.0;
    s.real_time_factor = 0.0;
    s
}

#[test]
fn same_seed_same_bits_other_seed_other_run() {
    let set = ["sim.duration_s=4.0"];
    let a = without_timing(run_scene("scenes/paper_sim.toml", &set));
    let b = without_timing(run_scene("scenes/paper_sim.toml", &set));
    assert_eq!(a, b, "two runs of the same scene and seed");
    assert_eq!(
        a.locked_error_rms_m.unwrap().to_bits(),
        b.locked_error_rms_m.unwrap().to_bits()
    );
    let c = without_timing(run_scene(
        "scenes/paper_sim.toml",
        &["sim.duration_s=4.0", "sim.seed=2"],
    ));
    assert_ne!(
        a.locked_error_rms_m, c.locked_error_rms_m,
        "another seed draws other masses"
    );
    assert_ne!(a.control_effort_rms, c.control_effort_rms);
}
