//! The closed-loop benchmark behind `coteleop bench` and
//! `benches/closed_loop.rs`: a scene run headless several times, with and
//! without recording; medians of microseconds per step, the real-time
//! factor and the time per phase; and the tracking errors of the same run,
//! so a setting changed for speed shows what it costs in accuracy.

use crate::runner::{RunError, RunOptions, Simulation};
use crate::timing::PhaseTimes;
use std::path::Path;

/// One benchmarked configuration.
#[derive(Debug, Clone)]
pub struct BenchRow {
    /// What ran.
    pub label: String,
    /// Median wall time per step, us.
    pub us_per_step: f64,
    /// Simulated / wall time at the median.
    pub real_time_factor: f64,
    /// Per-phase medians, us per step.
    pub phases_us: PhaseTimes,
    /// Locked and shape error RMS of the run, m (teleoperation scenes).
    pub errors_m: Option<(f64, f64)>,
    /// Sponge nodes and springs.
    pub sponge: Option<(usize, usize)>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Runs `scene` with `sets` `repeats` times (recorded to a temporary file
/// when `record`) and returns the medians.
pub fn bench_scene(
    scene: &Path,
    sets: &[String],
    record: bool,
    repeats: usize,
    label: &str,
) -> Result<BenchRow, RunError> {
    let mut walls = Vec::new();
    let mut phases: Vec<PhaseTimes> = Vec::new();
    let mut errors = None;
    let mut sponge = None;
    for _ in 0..repeats.max(1) {
        let loaded = crate::scene::load(scene, sets).map_err(RunError::Scene)?;
        let mut sim = Simulation::build(loaded)?;
        sponge = sim
            .plant
            .sponge
            .as_ref()
            .map(|s| (s.model.rest_local.len(), s.model.springs.len()));
        let rrd = std::env::temp_dir().join(format!(
            "coteleop-bench-{}-{}.rrd",
            std::process::id(),
            walls.len()
        ));
        let opts = RunOptions {
            rrd: record.then(|| rrd.clone()),
            profile: true,
            ..Default::default()
        };
        let t0 = std::time::Instant::now();
        let s = sim.run(&opts)?;
        let wall = t0.elapsed().as_secs_f64();
        let _ = std::fs::remove_file(&rrd);
        let steps = s.steps.max(1) as f64;
        walls.push(wall / steps * 1e6);
        let t = sim.timings;
        let per = |x: f64| x / steps * 1e6;
        phases.push(PhaseTimes {
            model_s: per(t.model_s),
            channel_s: per(t.channel_s),
            control_s: per(t.control_s),
            rapier_s: per(t.rapier_s),
            sponge_s: per(t.sponge_s),
            metrics_s: per(t.metrics_s),
            record_s: per(t.record_s),
            steps: t.steps,
        });
        errors = s.locked_error_rms_m.zip(s.shape_error_rms_m);
    }
    let us = median(walls);
    let m = |f: fn(&PhaseTimes) -> f64| median(phases.iter().map(f).collect());
    Ok(BenchRow {
        label: label.to_string(),
        us_per_step: us,
        real_time_factor: 1e3 / us,
        phases_us: PhaseTimes {
            model_s: m(|p| p.model_s),
            channel_s: m(|p| p.channel_s),
            control_s: m(|p| p.control_s),
            rapier_s: m(|p| p.rapier_s),
            sponge_s: m(|p| p.sponge_s),
            metrics_s: m(|p| p.metrics_s),
            record_s: m(|p| p.record_s),
            steps: phases[0].steps,
        },
        errors_m: errors,
        sponge,
    })
}

/// The table header of [`render_row`].
pub fn header() -> String {
    format!(
        "{:<44} {:>8} {:>7} | {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} | {:>8} {:>8}",
        "scenario",
        "us/step",
        "x real",
        "model",
        "chan",
        "ctrl",
        "rapier",
        "sponge",
        "metric",
        "record",
        "locked",
        "shape"
    )
}

/// One row: totals, the phases (us per step) and the errors (mm).
pub fn render_row(r: &BenchRow) -> String {
    let p = &r.phases_us;
    let (l, s) = r
        .errors_m
        .map(|(l, s)| (format!("{:.3}", l * 1e3), format!("{:.3}", s * 1e3)))
        .unwrap_or(("-".into(), "-".into()));
    format!(
        "{:<44} {:>8.1} {:>7.1} | {:>6.1} {:>6.2} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1} | {:>8} {:>8}",
        r.label,
        r.us_per_step,
        r.real_time_factor,
        p.model_s,
        p.channel_s,
        p.control_s,
        p.rapier_s,
        p.sponge_s,
        p.metrics_s,
        p.record_s,
        l,
        s
    )
}

/// Prints the scaling tables: sponge resolution on paper_sim (nodes and
/// springs; cost per node per step) and slave count on four_slaves.
pub fn scaling_tables(
    scenes_dir: &Path,
    duration_s: f64,
    repeats: usize,
    sets: &[String],
) -> Result<(), RunError> {
    let base: Vec<String> = sets
        .iter()
        .cloned()
        .chain([format!("sim.duration_s={duration_s}")])
        .collect();
    println!();
    println!("sponge resolution (paper_sim, no recording)");
    println!(
        "{}  {:>6} {:>7} {:>12}",
        header(),
        "nodes",
        "springs",
        "sponge/node"
    );
    for n in [3usize, 4, 6, 8, 12] {
        let mut s = base.clone();
        s.push(format!("sponge.resolution=[{n},{n},{n}]"));
        let r = bench_scene(
            &scenes_dir.join("paper_sim.toml"),
            &s,
            false,
            repeats,
            &format!("{n}^3 nodes"),
        )?;
        let (nodes, springs) = r.sponge.unwrap_or((0, 0));
        println!(
            "{}  {:>6} {:>7} {:>12.3}",
            render_row(&r),
            nodes,
            springs,
            r.phases_us.sponge_s / nodes.max(1) as f64
        );
    }
    Ok(())
}
