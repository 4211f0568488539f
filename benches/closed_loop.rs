//! The whole step loop of a scene: microseconds per 1 ms step and the
//! real-time factor, for three two-link arms alone and with the 4x4x4
//! sponge of grasp_lift, with and without recording. Prints a table of
//! medians over repeated runs (the machine is shared and noisy).

use coteleop::runner::{RunOptions, Simulation};
use std::path::Path;

const SIM_S: f64 = 3.0;
const REPEATS: usize = 5;

fn run_once(with_sponge: bool, record: bool) -> f64 {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/grasp_lift.toml");
    let mut loaded =
        coteleop::scene::load(&scene, &[format!("sim.duration_s={SIM_S}")]).expect("scene loads");
    if !with_sponge {
        loaded.scene.sponge = None;
    }
    let mut sim = Simulation::build(loaded).expect("scene builds");
    let rrd = std::env::temp_dir().join(format!("coteleop-bench-{}.rrd", std::process::id()));
    let opts = RunOptions {
        rrd: record.then(|| rrd.clone()),
        ..Default::default()
    };
    let t0 = std::time::Instant::now();
    let summary = sim.run(&opts).expect("run");
    let wall = t0.elapsed().as_secs_f64(); // includes closing the recording
    let _ = std::fs::remove_file(&rrd);
    wall / summary.steps as f64 * 1e6
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes flags such as --bench; nothing to parse.
    println!("closed loop, dt = 1 ms, {SIM_S} s simulated, median of {REPEATS} runs");
    println!("{:<38} {:>12} {:>10}", "scenario", "us/step", "x realtime");
    for (name, sponge, record) in [
        ("3 two-link arms", false, false),
        ("3 two-link arms, recorded", false, true),
        ("3 arms + 4x4x4 sponge (grasp_lift)", true, false),
        ("3 arms + 4x4x4 sponge, recorded", true, true),
    ] {
        let us = median((0..REPEATS).map(|_| run_once(sponge, record)).collect());
        println!("{:<38} {:>12.1} {:>10.1}", name, us, 1e3 / us);
    }
}
