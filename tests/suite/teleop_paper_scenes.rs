//! The paper's simulation (section 6) and experiment (section 7) as shipped
//! meet their tracking targets: shape error below 1 mm and locked error
//! below 1 cm RMS after 2 s, the master follows the delayed locked system,
//! the sponge is held throughout, and the experiment's grasp tracks the
//! master in X, Y and Z (the comparison with SMC and PD is in
//! controller_comparison.rs).

use crate::common::{crate_path, run_scene};
use coteleop::sim::Simulation;

#[test]
fn paper_sim_meets_the_targets() {
    let s = run_scene("scenes/paper_sim.toml", &[]);
    let locked = s.locked_error_rms_m.unwrap();
    let shape = s.shape_error_rms_m.unwrap();
    let master = s.master_error_rms_m.unwrap();
    let report = format!(
        "locked rms {:.3} mm (max {:.3}), shape rms {:.3} mm, master rms {:.3} mm, dropped {}, held {} of {} steps, chatter {:.1}",
        locked * 1e3,
        s.locked_error_max_m.unwrap() * 1e3,
        shape * 1e3,
        master * 1e3,
        s.sponge_dropped,
        s.held_steps,
        s.steps,
        s.torque_chatter_index.unwrap()
    );
    assert!(shape < 1e-3, "shape error: {report}");
    assert!(locked < 1e-2, "locked error: {report}");
    // The master tracks X_L(t - T_b): what is left is the motion during the
    // round trip (about 0.35 s of a few cm/s).
    assert!(master < 2e-2, "master error: {report}");
    assert!(!s.sponge_dropped, "{report}");
    let grasp = s.grasp_start_s.unwrap();
    assert!(grasp < 0.5, "the grasp closes early: at {grasp} s");
    // Held from grasp_settle_s after the grasp closes to the end.
    let expected = ((20.0 - grasp - 0.5) / 1e-3) as u64;
    assert!(s.held_steps + 5 >= expected, "held throughout: {report}");
    assert!(s.grasp_force_min_n > 0.5, "squeezed throughout: {report}");
    assert_eq!(
        s.clamped_steps.values().sum::<u64>(),
        0,
        "no torque clamped"
    );
}

#[test]
fn paper_experiment_holds_and_tracks_in_x_y_z() {
    let loaded = coteleop::scene::load(&crate_path("scenes/paper_experiment.toml"), &[]).unwrap();
    let mut sim = Simulation::from_loaded(&loaded).unwrap();
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    while !sim.is_finished() {
        sim.step().unwrap();
        let x_l = &sim.data().signals().unwrap().x_l;
        for a in 0..3 {
            lo[a] = lo[a].min(x_l[a]);
            hi[a] = hi[a].max(x_l[a]);
        }
    }
    let s = sim.summary(1.0, None);
    let range: Vec<f64> = (0..3).map(|a| hi[a] - lo[a]).collect();
    let report = format!(
        "locked rms {:.3} mm, shape rms {:.3} mm, master rms {:.3} mm, locked range {:?} m, dropped {}, grasp force min {:.3} N",
        s.locked_error_rms_m.unwrap() * 1e3,
        s.shape_error_rms_m.unwrap() * 1e3,
        s.master_error_rms_m.unwrap() * 1e3,
        range,
        s.sponge_dropped,
        s.grasp_force_min_n
    );
    assert!(!s.sponge_dropped && s.held_steps > 10_000, "{report}");
    for (a, r) in range.iter().enumerate() {
        assert!(
            *r > 0.01,
            "the grasp moves at least 1 cm along axis {a}: {report}"
        );
    }
    assert!(s.locked_error_rms_m.unwrap() < 5e-3, "{report}");
    assert!(s.shape_error_rms_m.unwrap() < 2e-3, "{report}");
    assert!(s.master_error_rms_m.unwrap() < 2e-2, "{report}");
}
