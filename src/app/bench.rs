//! The closed-loop benchmark behind `coteleop bench` and
//! `benches/closed_loop.rs`: a scene run headless several times, with and
//! without recording; medians of microseconds per step, the real-time
//! factor and the time per phase; and the tracking errors of the same run,
//! so a setting changed for speed shows what it costs in accuracy.

use crate::session::{RunError, RunOptions, RunOutcome};
use crate::sim::Simulation;
use crate::timing::PhaseTimes;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};

/// The flag that stops the benchmark tables (a signal's, set once by the
/// command line): every run watches it, and a stopped run ends its table
/// with [`RunError::Interrupted`], the rows printed so far kept.
static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Makes every benchmark run from now on stop when `flag` is set.
pub fn stop_on(flag: Arc<AtomicBool>) {
    let _ = STOP.set(flag);
}

fn stop_flag() -> Option<Arc<AtomicBool>> {
    STOP.get().cloned()
}

/// Runs `sim` watching the stop flag: a stopped run is an error, a
/// benchmark's row being the whole run or nothing.
fn run_whole(sim: &mut Simulation, opts: RunOptions) -> Result<RunOutcome, RunError> {
    let opts = RunOptions {
        interrupt: stop_flag(),
        ..opts
    };
    let out = crate::session::run(sim, &opts)?;
    if out.interrupted {
        if let Some(rrd) = &opts.rrd {
            let _ = std::fs::remove_file(rrd);
        }
        return Err(RunError::Interrupted);
    }
    Ok(out)
}

/// Simulated seconds per run of the scaling tables (they run many
/// configurations; the main rows run each scene for its own duration).
pub const SCALING_DURATION_S: f64 = 5.0;

/// One benchmarked configuration.
#[derive(Debug, Clone)]
pub struct BenchRow {
    /// What ran.
    pub label: String,
    /// Median wall time per step, us.
    pub us_per_step: f64,
    /// Simulated / wall time at the median.
    pub real_time_factor: f64,
    /// Median CPU time of the whole process per step, us: all threads
    /// (the recording SDK's encoders too), i.e. the cost on one core.
    pub cpu_us_per_step: Option<f64>,
    /// The 99th percentile of the wall time of one step (the recording
    /// included when recorded), us: the median over the repeats.
    pub step_p99_us: f64,
    /// Per-phase medians, us per step.
    pub phases_us: PhaseTimes,
    /// Locked and shape error RMS of the run, m (teleoperation scenes).
    pub errors_m: Option<(f64, f64)>,
    /// The run's worst slave-torque ripple over RMS and worst grasp-force
    /// ripple, N (see [`crate::metrics::ripple`]).
    pub ripple: (Option<f64>, Option<f64>),
    /// Sponge nodes, springs and lattice substeps per step.
    pub sponge: Option<(usize, usize, usize)>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Runs `scene` with `sets` `repeats` times (recorded to a temporary file
/// when `record`) and returns the medians.
pub(crate) fn bench_scene(
    scene: &Path,
    sets: &[String],
    record: bool,
    repeats: usize,
    label: &str,
) -> Result<BenchRow, RunError> {
    bench_loaded(|| crate::scene::load(scene, sets), record, repeats, label)
}

/// [`bench_scene`] for a scene given by `load`, called once per repeat.
fn bench_loaded(
    load: impl Fn() -> Result<crate::scene::LoadedScene, crate::scene::SceneErrors>,
    record: bool,
    repeats: usize,
    label: &str,
) -> Result<BenchRow, RunError> {
    let mut walls = Vec::new();
    let mut cpus = Vec::new();
    let mut phases: Vec<PhaseTimes> = Vec::new();
    let mut p99s = Vec::new();
    let mut errors = None;
    let mut ripple = (None, None);
    let mut sponge = None;
    let mut dt_us = 1e3;
    for _ in 0..repeats.max(1) {
        let loaded = load()?;
        let mut sim = Simulation::from_loaded(&loaded)?;
        dt_us = sim.model().dt_s() * 1e6;
        sponge = sim
            .data()
            .plant
            .sponge
            .as_ref()
            .map(|s| (s.model.rest_local.len(), s.model.springs.len(), s.substeps));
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
        let cpu0 = crate::timing::process_cpu_time_s();
        let t0 = std::time::Instant::now();
        let out = run_whole(&mut sim, opts)?;
        let s = out.summary;
        let wall = t0.elapsed().as_secs_f64();
        let cpu = crate::timing::process_cpu_time_s()
            .zip(cpu0)
            .map(|(b, a)| b - a);
        let _ = std::fs::remove_file(&rrd);
        let steps = s.steps.max(1) as f64;
        walls.push(wall / steps * 1e6);
        cpus.extend(cpu.map(|c| c / steps * 1e6));
        let profile = out.profile.expect("a profiled run has a profile");
        p99s.extend(profile.step_us.quantile_us(0.99));
        let t = profile.phases;
        let per = |x: f64| x / steps * 1e6;
        phases.push(PhaseTimes {
            sensing_s: per(t.sensing_s),
            model_s: per(t.model_s),
            channel_s: per(t.channel_s),
            control_s: per(t.control_s),
            actuation_s: per(t.actuation_s),
            rapier_s: per(t.rapier_s),
            sponge_s: per(t.sponge_s),
            metrics_s: per(t.metrics_s),
            record_s: per(t.record_s),
            steps: t.steps,
        });
        errors = s.locked_error_rms_m.zip(s.shape_error_rms_m);
        ripple = (
            s.slave_torque_ripple_ratio_max,
            s.grasp_force_ripple_p2p_max_n,
        );
    }
    let us = median(walls);
    let cpu_us = (cpus.len() == phases.len()).then(|| median(cpus));
    let m = |f: fn(&PhaseTimes) -> f64| median(phases.iter().map(f).collect());
    Ok(BenchRow {
        label: label.to_string(),
        us_per_step: us,
        real_time_factor: dt_us / us,
        cpu_us_per_step: cpu_us,
        step_p99_us: if p99s.is_empty() { 0.0 } else { median(p99s) },
        phases_us: PhaseTimes {
            sensing_s: m(|p| p.sensing_s),
            model_s: m(|p| p.model_s),
            channel_s: m(|p| p.channel_s),
            control_s: m(|p| p.control_s),
            actuation_s: m(|p| p.actuation_s),
            rapier_s: m(|p| p.rapier_s),
            sponge_s: m(|p| p.sponge_s),
            metrics_s: m(|p| p.metrics_s),
            record_s: m(|p| p.record_s),
            steps: phases[0].steps,
        },
        errors_m: errors,
        ripple,
        sponge,
    })
}

/// The table header of the closed-loop rows.
pub fn header() -> String {
    format!(
        "{:<44} {:>8} {:>7} {:>7} {:>7} | {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} | {:>8} {:>8} | {:>8} {:>8}",
        "scenario",
        "us/step",
        "x real",
        "cpu us",
        "p99 us",
        "sense",
        "model",
        "chan",
        "ctrl",
        "act",
        "rapier",
        "sponge",
        "metric",
        "record",
        "locked",
        "shape",
        "ripple",
        "grasp"
    )
}

/// One row: totals, the phases (us per step), the errors (mm), the worst
/// slave-torque ripple (% of the joint's RMS) and grasp-force ripple (mN).
pub(crate) fn render_row(r: &BenchRow) -> String {
    let p = &r.phases_us;
    let (l, s) = r
        .errors_m
        .map(|(l, s)| (format!("{:.4}", l * 1e3), format!("{:.4}", s * 1e3)))
        .unwrap_or(("-".into(), "-".into()));
    let cpu = r.cpu_us_per_step.map_or("-".into(), |c| format!("{c:.1}"));
    let sig = |x: Option<f64>, scale: f64| x.map_or("-".into(), |v| format!("{:.3}", v * scale));
    format!(
        "{:<44} {:>8.1} {:>7.1} {:>7} {:>7.1} | {:>6.2} {:>6.1} {:>6.2} {:>6.1} {:>6.2} {:>6.1} {:>6.1} {:>6.1} {:>6.1} | {:>8} {:>8} | {:>8} {:>8}",
        r.label,
        r.us_per_step,
        r.real_time_factor,
        cpu,
        r.step_p99_us,
        p.sensing_s,
        p.model_s,
        p.channel_s,
        p.control_s,
        p.actuation_s,
        p.rapier_s,
        p.sponge_s,
        p.metrics_s,
        p.record_s,
        l,
        s,
        sig(r.ripple.0, 100.0),
        sig(r.ripple.1, 1e3)
    )
}

/// Prints the closed-loop table: every scene (label: its file stem) run
/// without and with recording, with the overrides `sets`.
pub fn closed_loop_table(
    scenes: &[std::path::PathBuf],
    sets: &[String],
    repeats: usize,
) -> Result<(), RunError> {
    println!("{}", header());
    for scene in scenes {
        let name = scene
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for record in [false, true] {
            let label = format!("{name}{}", if record { ", recorded" } else { "" });
            println!(
                "{}",
                render_row(&bench_scene(scene, sets, record, repeats, &label)?)
            );
        }
    }
    Ok(())
}

/// The recording levels, as `record.level` spells them.
pub(crate) const RECORD_LEVELS: [&str; 3] = ["signals", "figures", "full"];

/// Bytes of recording per simulated second of `scene` at `level` (one
/// recorded run with the overrides `sets`, its file then removed).
pub fn recording_bytes_per_s(scene: &Path, sets: &[String], level: &str) -> Result<f64, RunError> {
    let mut sets = sets.to_vec();
    sets.push(format!("record.level=\"{level}\""));
    let mut sim = Simulation::from_loaded(&crate::scene::load(scene, &sets)?)?;
    let rrd = std::env::temp_dir().join(format!(
        "coteleop-bench-size-{}-{level}.rrd",
        std::process::id()
    ));
    let opts = RunOptions {
        rrd: Some(rrd.clone()),
        ..Default::default()
    };
    let summary = run_whole(&mut sim, opts)?.summary;
    let bytes = std::fs::metadata(&rrd).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_file(&rrd);
    Ok(bytes as f64 / summary.sim_time_s.max(f64::MIN_POSITIVE))
}

/// Prints the recording's size per simulated second at every level, and
/// what an hour of simulation would take.
pub fn recording_size_table(scenes: &[PathBuf], sets: &[String]) -> Result<(), RunError> {
    println!(
        "{:<24} {:>8} {:>12} {:>10}",
        "recording size", "level", "MB per sim s", "GB per h"
    );
    for scene in scenes {
        let name = scene.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
        for level in RECORD_LEVELS {
            let b = recording_bytes_per_s(scene, sets, level)?;
            println!(
                "{name:<24} {level:>8} {:>12.3} {:>10.2}",
                b / 1e6,
                b * 3600.0 / 1e9
            );
        }
    }
    Ok(())
}

/// Prints the scaling tables: sponge resolution on paper_sim (nodes and
/// springs; cost per node per step) and slave count on an RRPR ring
/// ([`ring_scene`]).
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
    substeps_table(scenes_dir, &base, repeats)?;
    println!();
    println!("sponge resolution (paper_sim, no recording)");
    println!(
        "{}  {:>6} {:>7} {:>4} {:>12}",
        header(),
        "nodes",
        "springs",
        "sub",
        "sponge/node"
    );
    for n in [3usize, 4, 6, 8, 12] {
        let r = paper_sim_variant(
            scenes_dir,
            &base,
            [format!("sponge.resolution=[{n},{n},{n}]")],
            repeats,
            &format!("{n}^3 nodes"),
        )?;
        let (nodes, springs, sub) = r.sponge.unwrap_or((0, 0, 0));
        println!(
            "{}  {:>6} {:>7} {:>4} {:>12.3}",
            render_row(&r),
            nodes,
            springs,
            sub,
            r.phases_us.sponge_s / nodes.max(1) as f64
        );
    }
    println!();
    println!("slave count (RRPR ring around one 5^3 sponge, no recording)");
    println!("{}  {:>6}", header(), "slaves");
    for n in [2usize, 3, 4, 8] {
        // Relative paths resolve against the scenes folder, as in a file
        // there (the recording path is unused: the table runs unrecorded).
        let text = ring_scene(n, Path::new("../robots"), Path::new("ring.rrd"));
        let file = scenes_dir.join(format!("ring_{n}_slaves.toml"));
        let load = || crate::scene::load_str(&text, &file, &base);
        let r = bench_loaded(load, false, repeats, &format!("{n} slaves"))?;
        println!("{}  {:>6}", render_row(&r), n);
    }
    Ok(())
}

/// The smoothness price and gain of HOSMC's discretizations: paper_sim
/// (with the overrides `base`) with the physics at 10 kHz and the
/// controllers at 1, 2, 5 and 10 kHz, for the implicit, explicit and
/// boundary-layer (20 m/s^2 on s, slave differentiator L = 2000)
/// discretizations, at the paper's gains and at a tenth of them; then the
/// shipped 1 kHz loop with each discretization.
pub fn ripple_table(scenes_dir: &Path, base: &[String], repeats: usize) -> Result<(), RunError> {
    let discretizations: [(&str, &[&str]); 3] = [
        (
            "implicit",
            &[
                "control.hosmc.discretization=\"implicit\"",
                "control.differentiator.discretization=\"implicit\"",
            ],
        ),
        (
            "explicit",
            &[
                "control.hosmc.discretization=\"explicit\"",
                "control.differentiator.discretization=\"explicit\"",
            ],
        ),
        (
            "boundary 20",
            &[
                "control.hosmc.discretization=\"boundary_layer\"",
                "control.hosmc.boundary_layer_m_s2=20",
                "control.differentiator.slave_lipschitz=2000",
                "control.differentiator.discretization=\"explicit\"",
            ],
        ),
    ];
    let gains: [(&str, &[&str]); 2] = [
        ("k paper", &[]),
        (
            "k / 10",
            &[
                "control.hosmc.k_l=[60.0, 60.0]",
                "control.hosmc.k_s=[30.0, 30.0]",
            ],
        ),
    ];
    println!(
        "HOSMC discretization (paper_sim, no recording; ripple: worst slave joint, % of its RMS; grasp: worst grasp-force ripple, mN)"
    );
    println!("{}", header());
    let row = |label: String, extra: Vec<String>| -> Result<(), RunError> {
        let r = paper_sim_variant(scenes_dir, base, extra, repeats, &label)?;
        println!("{}", render_row(&r));
        Ok(())
    };
    for (k_label, k_sets) in gains {
        for (d_label, d_sets) in discretizations {
            for rate_hz in [1000, 2000, 5000, 10000] {
                let mut extra = vec![
                    "sim.dt_s=0.0001".to_string(),
                    format!("control.rate_hz={rate_hz}"),
                ];
                extra.extend(k_sets.iter().chain(d_sets).map(|s| s.to_string()));
                row(
                    format!(
                        "{d_label}, {k_label}, {} kHz ctrl, 10 kHz phys",
                        rate_hz / 1000
                    ),
                    extra,
                )?;
            }
        }
    }
    for (d_label, d_sets) in discretizations {
        row(
            format!("{d_label}, k paper, 1 kHz ctrl and phys"),
            d_sets.iter().map(|s| s.to_string()).collect(),
        )?;
    }
    Ok(())
}

/// A scene of `n` RRPR slaves in a ring around one sponge (the N-slave
/// decomposition of eq. 7), a Phantom master lifting it: slave k sits at
/// angle 2 pi k / n, its shaft horizontal and pointing at the sponge's
/// centre, its tip `RING_TIP_M` from the centre at the set point (the
/// 16 cm sponge squeezed 5 mm per pad). `scenes/four_slaves.toml` is the
/// n = 4 case written out with comments. `robots_dir` is where the URDFs
/// are, `rrd` the recording path.
pub fn ring_scene(n: usize, robots_dir: &Path, rrd: &Path) -> String {
    use std::f64::consts::PI;
    let a0 = 0.10; // initial tip distance from the centre, m
    let c = [0.0, 0.0, 0.35];
    let dirs: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let t = 2.0 * PI * k as f64 / n as f64;
            [t.cos(), t.sin()]
        })
        .collect();
    let rrpr = robots_dir.join("rrpr.urdf");
    let phantom = robots_dir.join("phantom_omni.urdf");
    let mut s = format!(
        r#"[sim]
dt_s = 0.001
duration_s = 10.0
substeps = 2
seed = 1

[robots.master]
role = "master"
urdf = "{}"
ee_link = "stylus"
base_xyz = [0.0, -0.9, 0.4]
q0 = [0.0, 0.3, 0.5]
task_axes = "xyz"
"#,
        phantom.display()
    );
    for (k, d) in dirs.iter().enumerate() {
        // Tip at c + a0 d; shoulder 0.55 m further out; base 0.2 m below.
        let base = [
            c[0] + (a0 + 0.55) * d[0],
            c[1] + (a0 + 0.55) * d[1],
            c[2] - 0.2,
        ];
        let yaw = d[1].atan2(d[0]) + PI;
        s += &format!(
            r#"
[robots.slave{}]
role = "slave"
urdf = "{}"
ee_link = "tool_tip"
base_xyz = [{:.6}, {:.6}, {:.6}]
base_rpy = [0.0, 0.0, {:.12}]
q0 = [0.0, 0.0, 0.07, 0.0]
task_axes = "xyz"
pad = {{ size_m = [0.02, 0.08, 0.08] }}
"#,
            k + 1,
            rrpr.display(),
            base[0],
            base[1],
            base[2],
            yaw
        );
    }
    let shape: Vec<String> = (0..n - 1)
        .flat_map(|k| {
            let (p, q) = (dirs[k], dirs[k + 1]);
            [RING_TIP_M * (p[0] - q[0]), RING_TIP_M * (p[1] - q[1]), 0.0]
        })
        .map(|v| format!("{v:.6}"))
        .collect();
    s += &format!(
        r#"
[sponge]
size_m = [0.16, 0.16, 0.16]
resolution = [5, 5, 5]
mass_kg = 0.1
stiffness_n_per_m = 300.0
damping_n_s_per_m = 3.0
friction = 0.8
grasp_axis = "x"
xyz = [0.0, 0.0, 0.3505]

[objects.pedestal]
size_m = [0.2, 0.2, 0.27]
mass_kg = 5.0
xyz = [0.0, 0.0, 0.135]

[channel.forward]
model = "sinusoid"
amplitude_s = 0.1
omega_rad_s = 1.0
offset_s = 0.2

[channel.backward]
model = "sinusoid"
amplitude_s = 0.1
omega_rad_s = 1.0
offset_s = 0.15

[uncertainty]
kind = "random"
fraction = 0.5

[control]
kind = "hosmc"

[control.cooperative]
lambda_l = [15.0, 15.0, 10.0]
lambda_s = [20.0]
x_s_desired = [{}]
align_workspaces = true

[control.master]
lambda = [1.0]
k_m = [2.0]

[control.hosmc]
k_l = [600.0]
k_s = [300.0]

[operator]
force = [
  [{{ kind = "sine", amplitude_n = 0.05, omega_rad_s = 0.4 }}],
  [],
  [{{ kind = "ramp", start_s = 1.0, end_s = 3.0, value_n = 0.08 }}, {{ kind = "ramp", start_s = 3.0, end_s = 5.0, value_n = -0.08 }}],
]
damping_n_s_per_m = [2.0, 2.0, 2.0]

[record]
rrd = "{}"
"#,
        shape.join(", "),
        rrd.display()
    );
    s
}

/// Tip distance from the sponge's centre at the ring's set point, m: the
/// pad (2 cm thick, centred on the tip) has its face 7.5 cm from the
/// centre, 5 mm inside the 16 cm sponge's 8 cm half-width.
pub(crate) const RING_TIP_M: f64 = 0.085;

/// The plant-vs-model error at a solver setting: the two-link
/// arm (robots/two_link.urdf under `robots_dir`) swinging freely for 1 s in
/// a vertical plane from q = (-1, 0.6) in the plant, against an RK4
/// integration of its model at 0.1 ms; max |q_plant - q_rk4|, rad.
pub fn free_motion_error(robots_dir: &Path, dt_s: f64, substeps: usize) -> Result<f64, RunError> {
    use crate::model::{RobotModel, dynamics};
    use crate::plant::{Plant, PlantConfig, robot::RobotBuild};
    use nalgebra::{DVector, Vector3};
    let file = robots_dir.join("two_link.urdf");
    let robot_err = |message: String| RunError::Robot {
        robot: "two_link".into(),
        file: file.clone(),
        message,
    };
    let mut model =
        RobotModel::from_urdf_file(&file, None).map_err(|e| robot_err(e.to_string()))?;
    let gravity = Vector3::new(0.0, -9.81, 0.0);
    model.set_gravity(gravity);
    let q0 = [-1.0, 0.6];
    let plant_err = |source| {
        RunError::Sim(crate::sim::SimError::Plant {
            file: file.clone(),
            source,
        })
    };
    let mut plant = Plant::new(PlantConfig {
        dt_s,
        substeps,
        gravity,
        ground: false,
    })
    .map_err(plant_err)?;
    plant
        .add_robot(RobotBuild {
            name: "arm",
            model: &model,
            q0: &q0,
            shapes: &Default::default(),
            friction: crate::plant::DEFAULT_FRICTION,
        })
        .map_err(plant_err)?;
    let mut taus = vec![vec![0.0; 2]];
    for _ in 0..(1.0 / dt_s).round() as usize {
        plant.step(&mut taus).map_err(plant_err)?;
    }
    let (mut q, mut qd) = ([0.0; 2], [0.0; 2]);
    plant.read_state(crate::control::RobotId::from_index(0), &mut q, &mut qd);
    // RK4 of qdd = M^-1 (-bias) at 0.1 ms.
    let mut data = model.make_data();
    let mut accel = |x: &[f64; 4]| -> Result<[f64; 4], RunError> {
        dynamics::compute_all(&model, &mut data, &x[..2], &x[2..])
            .map_err(|e| robot_err(e.to_string()))?;
        let a = data
            .mass_matrix
            .clone()
            .lu()
            .solve(&(-&data.bias))
            .unwrap_or_else(|| DVector::zeros(2));
        Ok([x[2], x[3], a[0], a[1]])
    };
    let h = 1e-4;
    let mut x = [q0[0], q0[1], 0.0, 0.0];
    let step = |x: &[f64; 4], k: &[f64; 4], s: f64| std::array::from_fn(|i| x[i] + s * k[i]);
    for _ in 0..10_000 {
        let k1 = accel(&x)?;
        let k2 = accel(&step(&x, &k1, h / 2.0))?;
        let k3 = accel(&step(&x, &k2, h / 2.0))?;
        let k4 = accel(&step(&x, &k3, h))?;
        x = std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    Ok((q[0] - x[0]).abs().max((q[1] - x[1]).abs()))
}

/// The teleoperation kinds the comparison runs, the paper's first.
pub use crate::scene::kinds::TELEOP_KINDS;

/// The comparison's channels: the scene's own delays (eq. 63 on
/// paper_sim), a constant 0.5 s, and jitter in [0.2, 0.3] s with 10 % of
/// the packets lost, both ways.
pub const COMPARISON_CHANNELS: [(&str, &[&str]); 3] = [
    ("scene's delays", &[]),
    (
        "constant 0.5 s",
        &[
            "channel.forward={model=\"constant\", delay_s=0.5}",
            "channel.backward={model=\"constant\", delay_s=0.5}",
        ],
    ),
    (
        "jitter, 10 % loss",
        &[
            "channel.forward={model=\"jitter\", base_s=0.2, jitter_s=0.1, correlation_s=0.5, loss=0.1}",
            "channel.backward={model=\"jitter\", base_s=0.2, jitter_s=0.1, correlation_s=0.5, loss=0.1, seed=7}",
        ],
    ),
];

/// One line of the comparison: every teleoperation kind on each scene
/// under each channel, one run each (the numbers are the physics', not the
/// machine's): tracking, channel energy, chatter, and how the run ended.
pub fn comparison_table(scenes: &[PathBuf], base: &[String]) -> Result<(), RunError> {
    println!(
        "{:<18} {:<18} {:<9} {:>10} {:>10} {:>10} {:>12} {:>8} {:>8} {:>8}  outcome",
        "scene",
        "channel",
        "kind",
        "locked mm",
        "shape mm",
        "master mm",
        "E_max mJ",
        "chatter",
        "F rms N",
        "F ratio"
    );
    for scene in scenes {
        let name = scene.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
        for (channel, sets) in COMPARISON_CHANNELS {
            for kind in TELEOP_KINDS {
                let mut extra = vec![format!("control.kind=\"{kind}\"")];
                extra.extend(sets.iter().map(|s| s.to_string()));
                let (s, diverged) = match run_row(scene, base, &extra)? {
                    Row::Refused(why) => {
                        let short = if why.contains("P+d needs") {
                            "refused: breaks the P+d delay condition".to_string()
                        } else {
                            format!("refused: {why}")
                        };
                        println!(
                            "{name:<18} {channel:<18} {kind:<9} {:>10} {:>10} {:>10} {:>12} {:>8} {:>8} {:>8}  {short}",
                            "", "", "", "", "", "", ""
                        );
                        continue;
                    }
                    Row::Ran(s, diverged) => (s, diverged),
                };
                let mm = |v: Option<f64>| v.map_or("-".into(), |x| format!("{:.3}", x * 1e3));
                let num = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:.2}"));
                let outcome = outcome(&s, diverged);
                println!(
                    "{name:<18} {channel:<18} {kind:<9} {:>10} {:>10} {:>10} {:>12} {:>8} {:>8} {:>8}  {outcome}",
                    mm(s.locked_error_rms_m),
                    mm(s.shape_error_rms_m),
                    mm(s.master_error_rms_m),
                    s.channel_energy_max_j
                        .map_or("-".into(), |e| format!("{:.3}", e * 1e3)),
                    num(s.torque_chatter_index),
                    num(s.force_tracking_rms_n),
                    num(s.force_ratio_mean),
                );
            }
        }
    }
    Ok(())
}

/// One row of a comparison table: the scene refused (its first error
/// line), or the run's summary and whether it diverged.
enum Row {
    Refused(String),
    Ran(Box<crate::metrics::Summary>, bool),
}

/// Runs `scene` whole and unrecorded with the overrides `base` plus
/// `extra`; a divergence is a row, not an error.
fn run_row(scene: &Path, base: &[String], extra: &[String]) -> Result<Row, RunError> {
    let all: Vec<&str> = base.iter().chain(extra).map(String::as_str).collect();
    let mut sim = match Simulation::from_scene_file(scene, &all) {
        Err(crate::scene::BuildError::Scene(e)) => {
            let first = e.to_string();
            return Ok(Row::Refused(first.lines().next().unwrap_or("").to_string()));
        }
        Err(e) => return Err(e.into()),
        Ok(sim) => sim,
    };
    match run_whole(&mut sim, RunOptions::default()) {
        Ok(out) => Ok(Row::Ran(Box::new(out.summary), false)),
        Err(RunError::Diverged { summary, .. }) => Ok(Row::Ran(summary, true)),
        Err(e) => Err(e),
    }
}

/// How a comparison's run ended: diverged, dropped or held.
fn outcome(s: &crate::metrics::Summary, diverged: bool) -> String {
    match (diverged, s.sponge_dropped) {
        (true, _) => format!("diverged at {:.2} s", s.sim_time_s),
        (false, true) => format!(
            "dropped at {:.2} s",
            s.sponge_dropped_at_s.unwrap_or(s.sim_time_s)
        ),
        (false, false) => "held".into(),
    }
}

/// paper_sim unrecorded with the overrides `base` plus `extra`.
fn paper_sim_variant(
    scenes_dir: &Path,
    base: &[String],
    extra: impl IntoIterator<Item = String>,
    repeats: usize,
    label: &str,
) -> Result<BenchRow, RunError> {
    let sets: Vec<String> = base.iter().cloned().chain(extra).collect();
    bench_scene(
        &scenes_dir.join("paper_sim.toml"),
        &sets,
        false,
        repeats,
        label,
    )
}

/// The accuracy price of the solver substeps: paper_sim's time and tracking
/// errors (with the overrides `base`) next to the plant-vs-model
/// free-motion error, for 1, 2 and 4 rapier substeps.
pub fn substeps_table(scenes_dir: &Path, base: &[String], repeats: usize) -> Result<(), RunError> {
    println!();
    println!(
        "rapier substeps (paper_sim, no recording; free-motion error of the two-link vs RK4 over 1 s)"
    );
    println!("{}  {:>12}", header(), "q err (rad)");
    for sub in [1usize, 2, 4] {
        let r = paper_sim_variant(
            scenes_dir,
            base,
            [format!("sim.substeps={sub}")],
            repeats,
            &format!("{sub} substep(s)"),
        )?;
        let e = free_motion_error(&scenes_dir.join("../robots"), 1e-3, sub)?;
        println!("{}  {:>12.3e}", render_row(&r), e);
    }
    Ok(())
}

/// A study's throughput at each of `jobs` (the whole study run into a
/// temporary folder each time), beside the machine's ceiling for it (the
/// study as that many shard processes at once), and its per-run overhead:
/// the median over `probes` runs of the setup (scene, compile, URDFs,
/// plant) against the median run.
pub fn study_table(
    study: &Path,
    jobs: &[usize],
    probes: usize,
) -> Result<(), crate::app::study::StudyError> {
    use crate::app::study::{Prepared, ProgressMode, Shard, Study, SweepOptions};
    let prepared = Prepared::new(Study::load(study)?, jobs.iter().copied().max().unwrap_or(1))?;
    let runs = prepared.plan.runs();
    println!("machine: {}", crate::timing::machine_description());
    println!("study {}: {runs} runs", study.display());
    let (mut setups, mut walls) = (Vec::new(), Vec::new());
    let probes = probes.clamp(1, runs);
    for k in 0..probes {
        let run = k * runs / probes;
        let (setup, wall) = prepared
            .time_run(run)
            .map_err(|message| crate::app::study::StudyError::Run { run, message })?;
        setups.push(setup);
        walls.push(wall);
    }
    let (setup, wall) = (median(setups), median(walls));
    println!(
        "per-run overhead (scene, compile, URDFs, plant): median {:.2} ms = {:.2} % of the median run ({:.3} s), {probes} runs",
        setup * 1e3,
        100.0 * setup / (setup + wall),
        wall
    );
    println!(
        "{:>5} {:>9} {:>8} {:>8}",
        "jobs", "wall s", "runs/s", "speedup"
    );
    let mut base = None;
    let mut rates = Vec::new();
    for &j in jobs {
        let out = study_scratch(&j.to_string());
        let _ = std::fs::remove_dir_all(&out);
        let t0 = std::time::Instant::now();
        let outcome = prepared.run_shard(&SweepOptions {
            out: out.clone(),
            jobs: j,
            shard: Shard::ALL,
            resume: false,
            progress: ProgressMode::Quiet,
            interrupt: stop_flag().unwrap_or_default(),
            slurm_array: None,
        });
        let wall = t0.elapsed().as_secs_f64();
        let _ = std::fs::remove_dir_all(&out);
        if outcome?.interrupted {
            return Err(crate::app::study::StudyError::Interrupted);
        }
        let rate = runs as f64 / wall;
        let speedup = rate / *base.get_or_insert(rate);
        println!("{j:>5} {wall:>9.2} {rate:>8.2} {speedup:>7.2}x");
        rates.push((j, rate));
    }
    // The machine's ceiling for the same work: the study as separate
    // processes, one shard each, one run at a time, all at once.
    let processes = jobs.iter().copied().max().unwrap_or(1);
    if processes > 1 {
        let wall = shards_as_processes(study, processes)?;
        let rate = runs as f64 / wall;
        let speedup = rate / base.unwrap_or(rate);
        println!(
            "{:>5} {wall:>9.2} {rate:>8.2} {speedup:>7.2}x  ({processes} processes, one shard each, --jobs 1)",
            "-"
        );
        if let Some(&(_, threads)) = rates.iter().find(|(j, _)| *j == processes) {
            println!(
                "--jobs {processes} reaches {:.1} % of {processes} processes",
                100.0 * threads / rate
            );
        }
    }
    Ok(())
}

/// The temporary folder a timed study writes into, named by `label`.
fn study_scratch(label: &str) -> PathBuf {
    std::env::temp_dir().join(format!(
        "coteleop-bench-study-{}-{label}",
        std::process::id()
    ))
}

/// Wall time of `study` run as `count` `coteleop sweep --shard k/count
/// --jobs 1` processes started together (into a temporary folder), s.
fn shards_as_processes(study: &Path, count: usize) -> Result<f64, crate::app::study::StudyError> {
    use crate::app::study::StudyError;
    let exe = std::env::current_exe().map_err(|e| StudyError::io(Path::new("coteleop"), e))?;
    let out = study_scratch("processes");
    let _ = std::fs::remove_dir_all(&out);
    let t0 = std::time::Instant::now();
    let mut children = Vec::with_capacity(count);
    let mut failed = None;
    for k in 0..count {
        let spawned = std::process::Command::new(&exe)
            .arg("sweep")
            .arg(study)
            .args(["--jobs", "1", "--shard", &format!("{k}/{count}"), "--out"])
            .arg(&out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn();
        match spawned {
            Ok(c) => children.push(c),
            Err(e) => {
                failed = Some(e.to_string());
                break;
            }
        }
    }
    // Every started shard is waited for, also after a failed start, so
    // that none still writes into the folder removed below.
    for mut c in children {
        match c.wait() {
            Ok(status) if status.success() => {}
            Ok(status) => failed = Some(format!("a shard process ended with {status}")),
            Err(e) => failed = Some(e.to_string()),
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&out);
    if stop_flag().is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed)) {
        return Err(StudyError::Interrupted);
    }
    match failed {
        Some(why) => Err(StudyError::io(
            study,
            format!("the study's shards as processes ({}): {why}", exe.display()),
        )),
        None => Ok(wall),
    }
}

/// The sensors profiles of the sensing comparison.
pub const SENSOR_PROFILES: [&str; 3] = ["ideal", "industrial", "phantom"];

/// The sensing comparison (`bench --sensors`): every teleoperation kind
/// under each sensors profile on each scene, one run each (the numbers
/// are the physics', seeded by the scene): the worst loaded slave joint's
/// torque ripple (% of its RMS, joints carrying at least 1 % of their
/// arm's largest RMS), the worst grasp-force ripple (mN peak to peak), the
/// locked and shape errors on the true state (um), the master's error
/// (mm), the channel's largest energy (mJ) and how the run ended.
pub fn sensors_table(scenes: &[PathBuf], base: &[String]) -> Result<(), RunError> {
    println!(
        "{:<18} {:<11} {:<9} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10}  outcome",
        "scene",
        "sensors",
        "kind",
        "ripple %",
        "grasp mN",
        "locked um",
        "shape um",
        "master mm",
        "E_max mJ"
    );
    for scene in scenes {
        let name = scene.file_stem().and_then(|s| s.to_str()).unwrap_or("?");
        for profile in SENSOR_PROFILES {
            for kind in TELEOP_KINDS {
                let extra = [
                    format!("control.kind=\"{kind}\""),
                    format!("sensors.profile=\"{profile}\""),
                ];
                let (s, diverged) = match run_row(scene, base, &extra)? {
                    Row::Refused(why) => {
                        println!("{name:<18} {profile:<11} {kind:<9} refused: {why}");
                        continue;
                    }
                    Row::Ran(s, diverged) => (s, diverged),
                };
                let fmt = |v: Option<f64>, scale: f64, digits: usize| {
                    v.map_or("-".into(), |x| format!("{:.*}", digits, x * scale))
                };
                let outcome = outcome(&s, diverged);
                println!(
                    "{name:<18} {profile:<11} {kind:<9} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10}  {outcome}",
                    fmt(s.slave_torque_ripple_ratio_loaded_max, 100.0, 1),
                    fmt(s.grasp_force_ripple_p2p_max_n, 1e3, 1),
                    fmt(s.locked_error_rms_m, 1e6, 1),
                    fmt(s.shape_error_rms_m, 1e6, 1),
                    fmt(s.master_error_rms_m, 1e3, 2),
                    fmt(s.channel_energy_max_j, 1e3, 2),
                );
            }
        }
    }
    Ok(())
}
