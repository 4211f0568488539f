//! The pad-sponge contact is stable at a single rapier substep: the
//! sponge's reaction on an arm is integrated implicitly in the arm's own
//! motion, so a light joint (the RRPR's 1e-5 kg m^2 tool roll against the
//! friction anchors of its pad's node contacts) does not ring at about
//! 230 Hz, which HOSMC used to amplify into a torque ripple of 3 to 4
//! times the RMS on paper_experiment.

fn ripple_at_one_substep(scene: &str, kind: &str) -> (f64, f64) {
    let set = format!("control.kind=\"{kind}\"");
    let s = crate::common::run_scene(scene, &["sim.substeps=1", "sim.duration_s=6", set.as_str()]);
    (
        s.slave_torque_ripple_ratio_loaded_max.unwrap(),
        s.grasp_force_ripple_p2p_max_n.unwrap(),
    )
}

#[test]
fn one_substep_leaves_no_contact_tone_in_the_shipped_scenes() {
    for (scene, kind) in [
        ("scenes/paper_experiment.toml", "hosmc"),
        ("scenes/paper_experiment.toml", "pd"),
        ("scenes/paper_sim.toml", "hosmc"),
        ("scenes/four_slaves.toml", "hosmc"),
        ("scenes/swap_ur_like.toml", "hosmc"),
    ] {
        let (ripple, grasp) = ripple_at_one_substep(scene, kind);
        println!(
            "{scene} {kind}, 1 substep: torque ripple {ripple:.4} x RMS, grasp ripple {grasp:.2e} N"
        );
        assert!(ripple <= 0.05, "{scene} {kind}: ripple {ripple}");
        assert!(grasp <= 0.01, "{scene} {kind}: grasp ripple {grasp} N");
    }
}
