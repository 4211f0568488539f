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
        // The example integrates the channel's energy: reported, not 0.
        let energy = s.channel_energy_final_j.expect("published by the example");
        println!(
            "{scene}: channel energy {energy:.3e} J, max {:?}",
            s.channel_energy_max_j
        );
        assert!(energy.abs() > 1e-9, "{s:?}");
    }
}

/// The shares the example tracks: they sum to zero on every axis and
/// their adjacent differences give back every pair of the shape.
#[test]
fn the_slaves_shape_shares_sum_to_zero_and_rebuild_the_shape() {
    use coteleop::control::trajectory::Waypoints;
    use coteleop::control::{CooperativeTask, MasterEnd, RobotId, WorkspaceOffset};
    for slaves in 2..=5 {
        let m = 3;
        let task = CooperativeTask {
            master: MasterEnd::Robot(RobotId::from_index(0)),
            master_name: "master".into(),
            slaves: (1..=slaves).map(RobotId::from_index).collect(),
            axes: coteleop::model::TaskAxes::parse("xyz").unwrap(),
            shape_target: Waypoints::hold(&vec![0.0; m * (slaves - 1)]),
            initial_shape: vec![0.0; m * (slaves - 1)],
            workspace_offset: WorkspaceOffset::Fixed(vec![0.0; m]),
            grasp: None,
        };
        let shape: Vec<f64> = (0..task.shape_dim())
            .map(|i| 0.1 * i as f64 - 0.37)
            .collect();
        for a in 0..m {
            let p: Vec<f64> = (0..slaves)
                .map(|k| task.slave_share(&shape, k, a))
                .collect();
            assert!(
                p.iter().sum::<f64>().abs() < 1e-12,
                "{slaves} slaves: {p:?}"
            );
            for k in 0..slaves - 1 {
                assert!((p[k] - p[k + 1] - shape[k * m + a]).abs() < 1e-12, "{p:?}");
            }
        }
    }
}
