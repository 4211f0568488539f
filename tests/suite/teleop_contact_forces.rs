//! Contact forces of the held sponge in static equilibrium (paper_sim with
//! the operator's hand still): the sponge pushes the lower tray down and
//! the upper tray up, the two forces sum to its weight (1 %), and the
//! squeeze on the upper tray matches the sponge's stiffness times its
//! measured compression (15 %: contact compliance and lattice nonlinearity).

use crate::common::crate_path;
use coteleop::sim::Simulation;
use nalgebra::Vector3;

#[test]
fn held_sponge_forces_balance_its_weight_and_match_its_stiffness() {
    let sets: Vec<String> = ["sim.duration_s=5.0", "operator.force=[[],[]]"]
        .map(String::from)
        .to_vec();
    let loaded = coteleop::scene::load(&crate_path("scenes/paper_sim.toml"), &sets).unwrap();
    let stiffness = loaded.scene.sponge.as_ref().unwrap().stiffness_n_per_m;
    let mass = loaded.scene.sponge.as_ref().unwrap().mass_kg;
    let mut sim = Simulation::from_loaded(&loaded).unwrap();
    let upper = sim.model().robot_id("slave1").unwrap();
    let lower = sim.model().robot_id("slave2").unwrap();
    let (mut f_up, mut f_low, mut compression, mut n) =
        (Vector3::zeros(), Vector3::zeros(), 0.0, 0);
    for step in 0..sim.model().total_steps {
        sim.step().unwrap();
        // Average over the last second (the sponge's small oscillations).
        if step >= sim.model().total_steps - 1000 {
            f_up += sim.data().plant.pad_contact(upper).sponge_force_n;
            f_low += sim.data().plant.pad_contact(lower).sponge_force_n;
            let (_, shape) = sim.grasp_geometry();
            compression += shape.unwrap().compression_m;
            n += 1;
        }
    }
    let k = n as f64;
    let (f_up, f_low, compression) = (f_up / k, f_low / k, compression / k);
    let weight = mass * 9.81;
    let squeeze_model = stiffness * compression;
    let msg = format!(
        "upper tray {f_up:?} N, lower tray {f_low:?} N, weight {weight:.4} N, compression {:.3} mm, stiffness x compression {squeeze_model:.3} N",
        compression * 1e3
    );
    println!("{msg}");
    assert!(f_up.z > 0.0 && f_low.z < 0.0, "signs: {msg}");
    assert!(
        ((f_up.z + f_low.z) + weight).abs() < 0.01 * weight,
        "balance: {msg}"
    );
    let squeeze = 0.5 * (f_up.z - f_low.z);
    assert!(
        (squeeze - squeeze_model).abs() < 0.10 * squeeze_model,
        "squeeze {squeeze:.3} N: {msg}"
    );
}
