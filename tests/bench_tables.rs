//! What `coteleop bench` reports is sound: the phases of a profiled run are
//! disjoint parts of its wall time (their sum never exceeds it, each is
//! measured), and the N-slave ring scenes of the scaling table build and run
//! with the N-slave decomposition (X_S has 3 (N - 1) values).

mod common;

use common::{crate_path, temp_dir};
use coteleop::runner::{RunOptions, Simulation};

#[test]
fn profiled_phases_are_parts_of_the_wall_time() {
    let sets = vec!["sim.duration_s=0.5".to_string()];
    let loaded = coteleop::scene::load(&crate_path("scenes/paper_sim.toml"), &sets).unwrap();
    let mut sim = Simulation::build(loaded).unwrap();
    let rrd = temp_dir("bench-phases").join("p.rrd");
    let s = sim
        .run(&RunOptions {
            rrd: Some(rrd),
            profile: true,
            ..Default::default()
        })
        .unwrap();
    let t = sim.timings;
    assert_eq!(t.steps, 500);
    for (name, v) in [
        ("model", t.model_s),
        ("channel", t.channel_s),
        ("control", t.control_s),
        ("rapier", t.rapier_s),
        ("sponge", t.sponge_s),
        ("metrics", t.metrics_s),
        ("record", t.record_s),
    ] {
        assert!(v > 0.0, "{name} phase measured: {t:?}");
    }
    assert!(
        t.total_s() <= s.wall_time_s,
        "phases {t:?} within wall {} s",
        s.wall_time_s
    );
}

#[test]
fn ring_scenes_build_and_run_for_every_slave_count() {
    let dir = temp_dir("bench-rings");
    for n in [2usize, 3, 8] {
        let text = coteleop::bench::ring_scene(n, &crate_path("robots"), &dir.join("r.rrd"));
        let file = dir.join(format!("ring{n}.toml"));
        std::fs::write(&file, text).unwrap();
        let loaded = coteleop::scene::load(&file, &["sim.duration_s=0.3".to_string()]).unwrap();
        let mut sim = Simulation::build(loaded).unwrap();
        for step in 0..sim.total_steps {
            sim.advance(step).unwrap();
        }
        let tp = sim.teleop.as_ref().unwrap();
        assert_eq!(tp.slaves.len(), n);
        assert_eq!(tp.cooperative.signals.x_s.len(), 3 * (n - 1));
    }
    // The shipped four-slave scene is the n = 4 ring.
    let shipped = std::fs::read_to_string(crate_path("scenes/four_slaves.toml")).unwrap();
    let generated = coteleop::bench::ring_scene(
        4,
        std::path::Path::new("../robots"),
        std::path::Path::new("../out/four_slaves.rrd"),
    );
    assert!(
        shipped.ends_with(&generated),
        "scenes/four_slaves.toml = ring_scene(4) plus comments"
    );
}

#[test]
fn the_bench_accuracy_column_is_the_plant_vs_model_error() {
    // The same free swing as plant_actuation.rs: first order in the substep.
    let robots = crate_path("robots");
    let e: Vec<f64> = [1usize, 2, 4]
        .iter()
        .map(|&s| coteleop::bench::free_motion_error(&robots, 1e-3, s).unwrap())
        .collect();
    println!("free-motion error for 1, 2, 4 substeps: {e:?} rad");
    assert!(e[0] > e[1] && e[1] > e[2], "{e:?}");
    assert!(e[2] < 1e-3 && e[0] < 1e-2, "{e:?}");
    let ratio = e[0] / e[1];
    assert!(
        (1.5..2.5).contains(&ratio),
        "halving the substep halves the error: {e:?}"
    );
}
