//! What `coteleop bench` reports is sound: the phases of a profiled run are
//! disjoint parts of its wall time (their sum never exceeds it, each is
//! measured), and the N-slave ring scenes of the scaling table build and run
//! with the N-slave decomposition (X_S has 3 (N - 1) values). The bench's
//! accuracy column (the plant-vs-model free-motion error) is checked in
//! plant_actuation.rs.

use crate::common::{crate_path, temp_dir};
use coteleop::session::RunOptions;
use coteleop::sim::Simulation;

#[test]
fn profiled_phases_are_parts_of_the_wall_time() {
    let sets = vec!["sim.duration_s=0.5".to_string()];
    let loaded = coteleop::scene::load(&crate_path("scenes/paper_sim.toml"), &sets).unwrap();
    let mut sim = Simulation::from_loaded(&loaded).unwrap();
    let rrd = temp_dir("bench-phases").join("p.rrd");
    let out = coteleop::session::run(
        &mut sim,
        &RunOptions {
            rrd: Some(rrd),
            profile: true,
            ..Default::default()
        },
    )
    .unwrap();
    let (s, profile) = (out.summary, out.profile.unwrap());
    let t = profile.phases;
    assert_eq!(t.steps, 500);
    // Every step was timed, and its percentiles are ordered within the run.
    let steps = &profile.step_us;
    assert_eq!(steps.count(), 500);
    let (p50, p99) = (
        steps.quantile_us(0.5).unwrap(),
        steps.quantile_us(0.99).unwrap(),
    );
    assert!(
        0.0 < p50 && p50 <= p99 && p99 <= steps.max_us(),
        "{steps:?}"
    );
    assert!(steps.max_us() * 1e-6 <= s.wall_time_s);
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
        let text = coteleop::app::bench::ring_scene(n, &crate_path("robots"), &dir.join("r.rrd"));
        let file = dir.join(format!("ring{n}.toml"));
        std::fs::write(&file, text).unwrap();
        let loaded = coteleop::scene::load(&file, &["sim.duration_s=0.3".to_string()]).unwrap();
        let mut sim = Simulation::from_loaded(&loaded).unwrap();
        while !sim.is_finished() {
            sim.step().unwrap();
        }
        assert_eq!(sim.model().task.as_ref().unwrap().slaves.len(), n);
        assert_eq!(sim.data().signals().unwrap().x_s.len(), 3 * (n - 1));
    }
    // The shipped four-slave scene is the n = 4 ring.
    let shipped = std::fs::read_to_string(crate_path("scenes/four_slaves.toml")).unwrap();
    let generated = coteleop::app::bench::ring_scene(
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
fn process_cpu_clock_advances_with_work_and_counts_the_run() {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let (c0, w0) = (
        coteleop::timing::process_cpu_time_s().expect("process CPU clock on this OS"),
        std::time::Instant::now(),
    );
    // Spin until 20 ms of CPU time have passed (bounded by 10 s of wall time).
    let mut x = 1.0f64;
    while coteleop::timing::process_cpu_time_s().unwrap() - c0 < 0.02 {
        for _ in 0..1000 {
            x = std::hint::black_box(x * 1.000001 + 1e-9);
        }
        assert!(w0.elapsed().as_secs_f64() < 10.0, "CPU clock stuck");
    }
    let (dc, dw) = (
        coteleop::timing::process_cpu_time_s().unwrap() - c0,
        w0.elapsed().as_secs_f64(),
    );
    assert!(
        dc >= 0.02 && dc <= dw * cpus + 1e-3,
        "cpu {dc} s, wall {dw} s"
    );

    // A benchmark row's CPU time per step is measured and bounded by the
    // wall time on every CPU the process may use. In a process of its own:
    // this test binary runs other tests on other threads, whose CPU time the
    // process clock would count.
    let out = crate::common::coteleop()
        .args(["bench", "--duration", "0.3", "--repeats", "1"])
        .arg(crate_path("scenes/paper_sim.toml"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    let row = text
        .lines()
        .find(|l| l.starts_with("paper_sim, recorded"))
        .unwrap_or_else(|| panic!("no recorded row: {text}"));
    let numbers: Vec<f64> = row["paper_sim, recorded".len()..]
        .split_whitespace()
        .take(3)
        .map(|x| x.parse().unwrap())
        .collect();
    let (us, cpu) = (numbers[0], numbers[2]);
    assert!(
        cpu > 0.0 && cpu <= us * cpus * 1.01 + 1.0,
        "cpu {cpu} us, wall {us} us per step: {row}"
    );

    // The recording sizes: a row per level; "figures" keeps the fewest
    // rows, "full" the most.
    let size = |level: &str| -> f64 {
        let row = text
            .lines()
            .find(|l| l.starts_with("paper_sim") && l.split_whitespace().nth(1) == Some(level))
            .unwrap_or_else(|| panic!("no {level} size row: {text}"));
        row.split_whitespace().nth(2).unwrap().parse().unwrap()
    };
    let (signals, figures, full) = (size("signals"), size("figures"), size("full"));
    assert!(
        figures > 0.0 && figures < signals && signals < full,
        "{signals} {figures} {full}"
    );
}

#[test]
fn the_bench_recording_size_is_the_files_size_per_simulated_second() {
    let scene = crate_path("scenes/grasp_lift.toml");
    let sets = ["sim.duration_s=2".to_string()];
    let bench = coteleop::app::bench::recording_bytes_per_s(&scene, &sets, "figures").unwrap();
    let rrd = temp_dir("bench-size").join("g.rrd");
    crate::common::record("scenes/grasp_lift.toml", "2", &rrd);
    let file = std::fs::metadata(&rrd).unwrap().len() as f64 / 2.0;
    // The same rows; row ids and the file's header differ by a few bytes.
    assert!(
        (bench / file - 1.0).abs() < 0.02,
        "bench {bench} B/s, file {file} B/s"
    );
}

#[test]
fn the_classics_comparison_covers_every_kind_channel_and_scene() {
    let out = crate::common::coteleop()
        .current_dir(crate::common::crate_path(""))
        .args(["bench", "--classics", "--duration", "0.3"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for scene in ["paper_sim", "paper_experiment", "contact_wall"] {
        for (channel, _) in coteleop::app::bench::COMPARISON_CHANNELS {
            for kind in coteleop::app::bench::TELEOP_KINDS {
                let rows = text
                    .lines()
                    .filter(|l| {
                        l.starts_with(scene)
                            && l.contains(channel)
                            && l.split_whitespace().any(|w| w == kind)
                    })
                    .count();
                assert_eq!(rows, 1, "{scene}, {channel}, {kind}:\n{text}");
            }
        }
    }
    // P+d's condition refuses the constant 0.5 s with its default gains.
    assert_eq!(
        text.matches("refused: breaks the P+d delay condition")
            .count(),
        3,
        "{text}"
    );
}

#[test]
fn the_study_table_sets_the_threads_beside_as_many_shard_processes() {
    let dir = temp_dir("bench-study");
    // The bench's temporary study folders go under its own folder here.
    let scratch = dir.join("tmp");
    std::fs::create_dir_all(&scratch).unwrap();
    let study = dir.join("s.toml");
    std::fs::write(
        &study,
        format!(
            "scene = \"{}\"\nseeds = 2\nmetrics = [\"locked_error_rms_m\"]\nset = [\"sim.duration_s=0.1\"]\n[[axis]]\nkey = \"uncertainty.fraction\"\nvalues = [0.0, 0.5]\n",
            crate_path("scenes/paper_sim.toml").display()
        ),
    )
    .unwrap();
    let out = crate::common::coteleop()
        .args(["bench", "--study"])
        .arg(&study)
        .env("TMPDIR", &scratch)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Rows: jobs 1, jobs 2, then the two shard processes; each with a
    // positive wall time and rate.
    let rows: Vec<Vec<&str>> = text
        .lines()
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .filter(|w| w.len() >= 4 && matches!(w[0], "1" | "2" | "-"))
        .collect();
    assert_eq!(
        rows.iter().map(|w| w[0]).collect::<Vec<_>>(),
        ["1", "2", "-"],
        "{text}"
    );
    for w in &rows {
        let (wall, rate): (f64, f64) = (w[1].parse().unwrap(), w[2].parse().unwrap());
        // 4 runs: the rate is the runs over the wall time (both printed to
        // 0.005).
        let rounding = 0.005 * (rate + wall) + 1e-4;
        assert!(wall > 0.0 && (rate * wall - 4.0).abs() <= rounding, "{w:?}");
    }
    assert!(
        text.contains("(2 processes, one shard each, --jobs 1)"),
        "{text}"
    );
    let share: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("--jobs 2 reaches "))
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no share line: {text}"))
        .parse()
        .unwrap();
    assert!(share > 0.0, "{text}");
    // Every timed study's folder, the processes' one too, is gone.
    let leftover: Vec<_> = std::fs::read_dir(&scratch)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.file_name())
        .collect();
    assert!(leftover.is_empty(), "left behind: {leftover:?}");
    // And the bench does write there: with TMPDIR a file, it cannot run.
    let not_a_folder = dir.join("not-a-folder");
    std::fs::write(&not_a_folder, "").unwrap();
    let refused = crate::common::coteleop()
        .args(["bench", "--study"])
        .arg(&study)
        .env("TMPDIR", &not_a_folder)
        .output()
        .unwrap();
    assert!(!refused.status.success(), "{refused:?}");
}
