//! A rigid box resting on a slave's pad makes the pad report a contact force
//! equal to the box's weight (1 %), pointing down; the sponge squeezed in
//! grasp_lift pushes each pad outwards along the grasp axis with equal and
//! opposite forces, matching the sponge stiffness times its compression.

use crate::common::crate_path;
use coteleop::sim::Simulation;

#[test]
fn box_on_pad_weighs_m_g() {
    let loaded = coteleop::scene::load(&crate_path("tests/fixtures/box_on_pad.toml"), &[]).unwrap();
    let mut s = Simulation::from_loaded(&loaded).unwrap();
    let mut samples = Vec::new();
    for step in 0..s.model().total_steps {
        s.step().unwrap();
        if step >= s.model().total_steps - 500 {
            samples.push(
                s.data()
                    .plant
                    .pad_contact(coteleop::control::RobotId::from_index(0))
                    .force_n,
            );
        }
    }
    let b = s
        .data()
        .plant
        .body_pose(s.data().plant.objects[0].body)
        .translation
        .vector;
    eprintln!("box at {b}, last pad force {:?}", samples.last());
    let mean = samples.iter().sum::<nalgebra::Vector3<f64>>() / samples.len() as f64;
    let weight = 0.2 * 9.81;
    assert!(
        (mean.z + weight).abs() < 0.01 * weight,
        "pad force {mean} vs weight {weight} N"
    );
    assert!(mean.xy().norm() < 0.01 * weight, "sideways force {mean}");
    // The box is still on the pad.
    let b = s
        .data()
        .plant
        .body_pose(s.data().plant.objects[0].body)
        .translation
        .vector;
    assert!((b.z - 0.34).abs() < 0.005, "box at {b}");
}

#[test]
fn squeeze_force_matches_stiffness_times_compression() {
    let loaded = coteleop::scene::load(
        &crate_path("scenes/grasp_lift.toml"),
        &["sim.duration_s=1.5".to_string()],
    )
    .unwrap();
    let mut s = Simulation::from_loaded(&loaded).unwrap();
    while !s.is_finished() {
        s.step().unwrap();
    }
    let (_, shape) = s.grasp_geometry();
    let shape = shape.unwrap();
    let f1 = s
        .data()
        .plant
        .pad_contact(coteleop::control::RobotId::from_index(1))
        .sponge_force_n;
    let f2 = s
        .data()
        .plant
        .pad_contact(coteleop::control::RobotId::from_index(2))
        .sponge_force_n;
    // Sign: the sponge pushes slave1 (at -x) towards -x and slave2 towards +x.
    assert!(f1.x < -0.5 && f2.x > 0.5, "{f1} {f2}");
    assert!(
        (f1.x + f2.x).abs() < 0.02 * f2.x,
        "not equal and opposite: {f1} {f2}"
    );
    let expected = 200.0 * shape.compression_m;
    let rel = (f2.x - expected).abs() / expected;
    assert!(
        rel < 0.15,
        "squeeze {} N vs k * compression = {expected} N ({:.1} %)",
        f2.x,
        rel * 100.0
    );
}
