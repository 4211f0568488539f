//! The pads never sink more than 2 mm into anything (the sponge's nodes, the
//! pedestal) in the paper's scenes, under HOSMC and under the harsher
//! first-order SMC.

use crate::common::run_scene;

#[test]
fn penetration_stays_below_2_mm() {
    for (scene, kind) in [
        ("scenes/paper_sim.toml", "hosmc"),
        ("scenes/paper_sim.toml", "smc"),
        ("scenes/paper_experiment.toml", "hosmc"),
        ("scenes/paper_experiment.toml", "smc"),
    ] {
        let kind_set = format!("control.kind=\"{kind}\"");
        let s = run_scene(scene, &["sim.duration_s=8.0", &kind_set]);
        let p = s.max_penetration_m;
        println!("{scene} {kind}: max penetration {:.3} mm", p * 1e3);
        assert!(
            p < 2e-3,
            "{scene} {kind}: max penetration {:.3} mm",
            p * 1e3
        );
        assert!(p > 0.0, "{scene} {kind}: the pads touch the sponge");
    }
}
