//! grasp_lift: the slaves squeeze, lift and put down the sponge without
//! dropping it, the sponge centroid stays within 1 cm of the pads' midpoint
//! while lifted; opening the grasp mid-air is reported as a drop.

use crate::common::crate_path;
use coteleop::session::RunOptions;
use coteleop::sim::Simulation;

fn sim(overrides: &[&str]) -> Simulation {
    let set: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = coteleop::scene::load(&crate_path("scenes/grasp_lift.toml"), &set).unwrap();
    Simulation::from_loaded(&loaded).unwrap()
}

#[test]
fn grasp_lift_holds_the_sponge() {
    let mut s = sim(&[]);
    let mut lifted_steps = 0;
    let mut worst_offset: f64 = 0.0;
    while !s.is_finished() {
        s.step().unwrap();
        let (ee, shape) = s.grasp_geometry();
        let shape = shape.unwrap();
        // Lifted: the sponge centroid more than 2 cm above its resting height.
        if shape.centroid_m.z > 0.07 {
            lifted_steps += 1;
            let mid = (ee[0] + ee[1]) / 2.0;
            worst_offset = worst_offset.max((shape.centroid_m - mid).norm());
        }
    }
    let summary = s.summary(1.0, None);
    assert!(
        lifted_steps > 2000,
        "the sponge was lifted for only {lifted_steps} steps"
    );
    assert!(
        worst_offset < 0.01,
        "centroid {worst_offset} m from the pads' midpoint while lifted"
    );
    assert!(!summary.sponge_dropped, "{summary:?}");
    assert!(summary.grasp_force_min_n > 0.5, "{summary:?}");
    // Put back down: it ends near its initial resting place.
    let c = summary.sponge_centroid_final_m;
    assert!(
        c[0].abs() < 0.005 && c[1].abs() < 0.005 && (c[2] - 0.05).abs() < 0.005,
        "{c:?}"
    );
}

#[test]
fn opening_the_grasp_mid_air_is_a_drop() {
    // Same scene, but the pads open at 3.5 s while the sponge is 10 cm up.
    let mut s = sim(&[
        "sim.duration_s=4.5",
        "control.targets.slave1.waypoints=[[0.0,-0.10,0.05],[1.0,-0.06,0.05],[1.5,-0.06,0.05],[3.0,-0.06,0.15],[3.5,-0.06,0.15],[3.7,-0.14,0.15]]",
        "control.targets.slave2.waypoints=[[0.0,0.10,0.05],[1.0,0.06,0.05],[1.5,0.06,0.05],[3.0,0.06,0.15],[3.5,0.06,0.15],[3.7,0.14,0.15]]",
    ]);
    let summary = coteleop::session::run(&mut s, &RunOptions::default())
        .unwrap()
        .summary;
    assert!(summary.sponge_dropped, "{summary:?}");
    let t = summary.sponge_dropped_at_s.unwrap();
    assert!((3.5..3.9).contains(&t), "drop detected at {t} s");
    // It fell to the ground.
    assert!(summary.sponge_centroid_final_m[2] < 0.06, "{summary:?}");
}
