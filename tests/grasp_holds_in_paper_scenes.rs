//! The grasp holds through the whole of paper_sim and paper_experiment: the
//! sponge is never dropped, it is held off the ground (or the pedestal) from
//! 0.5 s after the grasp closes to the end, and its centroid stays within
//! 1 cm of the midpoint of the slaves' end effectors at every step.

mod common;

use common::crate_path;
use coteleop::runner::Simulation;

fn check(scene: &str, bound_m: f64) {
    let loaded = coteleop::scene::load(&crate_path(scene), &[]).unwrap();
    let mut sim = Simulation::build(loaded).unwrap();
    let mut worst: f64 = 0.0;
    let mut first_t = None;
    for step in 0..sim.total_steps {
        sim.advance(step).unwrap();
        let (ee, shape) = sim.grasp_geometry();
        let mid = ee.iter().sum::<nalgebra::Vector3<f64>>() / ee.len() as f64;
        let off = (shape.unwrap().centroid_m - mid).norm();
        let t = (step + 1) as f64 * 1e-3;
        let start = *first_t.get_or_insert(t);
        // The slaves close the grasp in the first ~0.15 s; measure from 0.5 s.
        if t > start + 0.5 {
            worst = worst.max(off);
        }
    }
    let s = sim.summary(sim.total_steps, 1.0, None);
    let grasp = s.grasp_start_s.unwrap();
    let held_expected = ((sim.total_steps as f64 * 1e-3 - grasp - 0.5) / 1e-3) as u64;
    let msg = format!(
        "{scene}: dropped {}, grasp at {grasp:.3} s, held {} of ~{held_expected} steps, centroid offset max {:.2} mm",
        s.sponge_dropped,
        s.held_steps,
        worst * 1e3
    );
    println!("{msg}");
    assert!(!s.sponge_dropped, "{msg}");
    assert!(s.held_steps + 5 >= held_expected, "{msg}");
    assert!(worst < bound_m, "{msg}");
}

#[test]
fn paper_sim_holds_throughout() {
    check("scenes/paper_sim.toml", 0.01);
}

#[test]
fn paper_experiment_holds_throughout() {
    check("scenes/paper_experiment.toml", 0.01);
}
