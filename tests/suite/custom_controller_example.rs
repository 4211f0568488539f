//! `examples/custom_controller.rs`, a controller written against the public
//! API alone (the scene's channel, its cooperative task, the signal
//! port), runs paper_sim and paper_experiment: the summary names it, the
//! slaves hold the sponge off the ground, and because it publishes the
//! loop's signals the summary carries its locked, shape and master errors.

#[path = "../../examples/custom_controller.rs"]
mod example;

#[test]
fn the_example_controller_tracks_the_delayed_master_in_both_paper_scenes() {
    for scene in ["scenes/paper_sim.toml", "scenes/paper_experiment.toml"] {
        let path = crate::common::crate_path(scene);
        let s = example::run_scene(path.to_str().unwrap(), &["sim.duration_s=6.0"]).unwrap();
        let mm = |v: Option<f64>| v.expect("published by the example") * 1e3;
        println!(
            "{scene}: held {} steps, grasp force {:.2} N, locked {:.3} mm, shape {:.3} mm, master {:.3} mm",
            s.held_steps,
            s.grasp_force_mean_n,
            mm(s.locked_error_rms_m),
            mm(s.shape_error_rms_m),
            mm(s.master_error_rms_m)
        );
        assert_eq!(s.controller, "delayed_pd");
        assert!(!s.sponge_dropped, "{s:?}");
        assert!(s.held_steps > 4000, "{s:?}");
        assert!(s.grasp_force_mean_n > 0.3, "{s:?}");
        // A PD on the delayed master: millimetres, not the HOSMC's microns,
        // but bounded (and measured only because the port is published).
        assert!(mm(s.locked_error_rms_m) < 5.0, "{s:?}");
        assert!(mm(s.shape_error_rms_m) < 10.0, "{s:?}");
        assert!(mm(s.master_error_rms_m) < 10.0, "{s:?}");
        assert!(s.torque_chatter_index.is_some(), "{s:?}");
    }
}
