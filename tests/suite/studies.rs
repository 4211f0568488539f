//! Studies: a bad study is refused before any run with the study file and
//! the axis named; run i's parameters are a pure function of the file and
//! i; the table is the same bit for bit (wall time aside) whatever the
//! jobs and the sharding; a study killed (SIGKILL) or stopped (SIGTERM)
//! midway and resumed gives the same table as an uninterrupted one; the
//! batch engines' variables map to shards.

use crate::common::{crate_path, temp_dir};
use coteleop::app::study::plan::{Plan, Shard};
use coteleop::app::study::table::{Cell, Table};
use coteleop::app::study::{Prepared, ProgressMode, Study, SweepOptions};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// A small study of paper_sim: 3 delay amplitudes (both directions) x 2
/// uncertainty fractions x 2 seeds, 1.5 s each, `extra` appended.
fn small_study(dir: &Path, name: &str, duration_s: f64, extra: &str) -> PathBuf {
    let text = format!(
        r#"scene = "{scene}"
seeds = 2
set = ["sim.duration_s={duration_s}", "metrics.settle_s=0.5", "channel.forward.offset_s=0.5", "channel.backward.offset_s=0.5"]
{extra}

[[axis]]
keys = ["channel.forward.amplitude_s", "channel.backward.amplitude_s"]
linspace = [0.0, 0.4, 3]

[[axis]]
key = "uncertainty.fraction"
values = [0.0, 0.5]
"#,
        scene = crate_path("scenes/paper_sim.toml").display()
    );
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Quiet options for `out`.
fn options(out: &Path, jobs: usize, shard: Shard, resume: bool) -> SweepOptions {
    SweepOptions {
        out: out.to_path_buf(),
        jobs,
        shard,
        resume,
        progress: ProgressMode::Quiet,
        interrupt: Arc::new(AtomicBool::new(false)),
        slurm_array: None,
    }
}

fn run_study(
    study: &Path,
    out: &Path,
    jobs: usize,
    shard: Shard,
    resume: bool,
) -> coteleop::app::study::ShardOutcome {
    let prepared = Prepared::new(Study::load(study).unwrap(), jobs).unwrap();
    prepared
        .run_shard(&options(out, jobs, shard, resume))
        .unwrap()
}

/// The merged table of a study folder, read back with the parquet crate.
fn merged(dir: &Path) -> Table {
    let file = dir.with_extension("parquet");
    coteleop::app::study::merge(dir, &file, None).unwrap();
    Table::read_parquet(&file).unwrap()
}

/// Equal bit for bit in every column but the wall time.
fn assert_same_runs(a: &Table, b: &Table) {
    assert!(!a.rows.is_empty(), "an empty table proves nothing");
    let differences = coteleop::app::study::compare(a, b, 10);
    assert!(differences.is_empty(), "{differences:#?}");
}

fn sweep_error(dir: &Path, text: &str) -> String {
    let path = dir.join("bad.toml");
    std::fs::write(&path, text).unwrap();
    let out = crate::common::coteleop()
        .args(["sweep", path.to_str().unwrap(), "--out"])
        .arg(dir.join("bad-out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "bad input exits 2: {out:?}");
    assert!(
        !dir.join("bad-out").exists(),
        "nothing written for a bad study"
    );
    String::from_utf8_lossy(&out.stderr).to_string()
}

#[test]
fn the_table_is_the_same_whatever_the_jobs_and_sharding() {
    let dir = temp_dir("study-determinism");
    let study = small_study(&dir, "s.toml", 1.5, "");
    let one = dir.join("jobs1");
    let outcome = run_study(&study, &one, 1, Shard::ALL, false);
    assert_eq!((outcome.runs_total, outcome.runs_done), (12, 12));
    let two = dir.join("jobs2");
    run_study(&study, &two, 2, Shard::ALL, false);
    let sharded = dir.join("sharded");
    for index in 0..3 {
        run_study(&study, &sharded, 2, Shard { index, count: 3 }, false);
    }
    let (a, b, c) = (merged(&one), merged(&two), merged(&sharded));
    assert_same_runs(&a, &b);
    assert_same_runs(&a, &c);
    // The columns: run, seed, both delay keys, the fraction, status,
    // message, wall time, then every numeric and boolean summary key.
    let names: Vec<&str> = a.columns.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        &names[..8],
        [
            "run",
            "seed",
            "channel.forward.amplitude_s",
            "channel.backward.amplitude_s",
            "uncertainty.fraction",
            "status",
            "message",
            "wall_time_s"
        ]
    );
    for key in [
        "locked_error_rms_m",
        "shape_error_rms_m",
        "sponge_dropped",
        "torque_chatter_index",
    ] {
        assert!(names.contains(&key), "{key} in {names:?}");
    }
    assert!(
        !names.contains(&"real_time_factor"),
        "machine-dependent keys are not columns"
    );
    // Run 5 is point 2 (amplitude 0.2, fraction 0) with the second seed.
    let row = &a.rows[5];
    assert_eq!(row[0], Cell::UInt(5));
    assert_eq!(row[1], Cell::UInt(2));
    assert_eq!(row[2], Cell::Float(0.2));
    assert_eq!(row[3], Cell::Float(0.2));
    assert_eq!(row[4], Cell::Float(0.0));
    assert_eq!(row[5], Cell::Text("ok".into()));
    // A run of the table is the scene run with its overrides.
    let summary = crate::common::run_scene_uncached(
        "scenes/paper_sim.toml",
        &[
            "sim.duration_s=1.5",
            "metrics.settle_s=0.5",
            "channel.forward.offset_s=0.5",
            "channel.backward.offset_s=0.5",
            "channel.forward.amplitude_s=0.2",
            "channel.backward.amplitude_s=0.2",
            "uncertainty.fraction=0.0",
            "sim.seed=2",
        ],
    );
    let locked = a.column("locked_error_rms_m").unwrap();
    assert_eq!(
        row[locked],
        Cell::Float(summary.locked_error_rms_m.unwrap())
    );
}

#[test]
fn a_killed_study_resumes_to_the_same_table() {
    let dir = temp_dir("study-resume");
    // Longer runs, one job, so that the kill lands midway.
    let study = small_study(&dir, "s.toml", 10.0, "");
    let reference = dir.join("whole");
    run_study(&study, &reference, 2, Shard::ALL, false);
    let expected = merged(&reference);
    for signal in ["KILL", "TERM"] {
        let out = dir.join(format!("killed-{signal}"));
        let mut child = crate::common::coteleop()
            .args(["sweep", study.to_str().unwrap(), "--jobs", "1", "--out"])
            .arg(&out)
            .stderr(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let journal = out.join("shard=0000-of-0001/_runs.jsonl");
        let t0 = std::time::Instant::now();
        // Wait for three finished runs (a head line and three records).
        while std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count()) < 4 {
            assert!(t0.elapsed().as_secs() < 120, "the study made no progress");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let status = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        let exit = child.wait().unwrap();
        if signal == "TERM" {
            // Stopped gracefully: exit 128 + 15, and the finished runs
            // are in the shard's table already.
            assert_eq!(exit.code(), Some(143), "{exit:?}");
            let part = Table::read_parquet(&out.join("shard=0000-of-0001/part.parquet")).unwrap();
            assert!(
                part.rows.len() >= 3 && part.rows.len() < 12,
                "{} rows",
                part.rows.len()
            );
            let state =
                std::fs::read_to_string(out.join("shard=0000-of-0001/_state.json")).unwrap();
            assert!(state.contains("\"complete\": false"), "{state}");
            assert!(
                coteleop::app::study::merge(&out, &dir.join("incomplete.parquet"), None).is_err()
            );
        }
        let resumed = run_study(&study, &out, 2, Shard::ALL, true);
        assert!(resumed.runs_resumed >= 3, "{resumed:?}");
        assert_eq!(resumed.runs_done, 12);
        assert_same_runs(&expected, &merged(&out));
    }
}

#[test]
fn a_study_folder_is_not_overwritten_without_resume() {
    let dir = temp_dir("study-no-overwrite");
    let study = small_study(&dir, "s.toml", 0.2, "");
    let out = dir.join("out");
    run_study(&study, &out, 2, Shard::ALL, false);
    let prepared = Prepared::new(Study::load(&study).unwrap(), 1).unwrap();
    let err = prepared
        .run_shard(&options(&out, 1, Shard::ALL, false))
        .unwrap_err()
        .to_string();
    assert!(err.contains("--resume"), "{err}");
    // Another study in the same folder is refused, even with --resume.
    let other = small_study(&dir, "other.toml", 0.3, "");
    let prepared = Prepared::new(Study::load(&other).unwrap(), 1).unwrap();
    let err = prepared
        .run_shard(&options(&out, 1, Shard::ALL, true))
        .unwrap_err()
        .to_string();
    assert!(err.contains("holds another study"), "{err}");
}

#[test]
fn bad_studies_are_refused_before_any_run() {
    let dir = temp_dir("study-errors");
    let scene = crate_path("scenes/paper_sim.toml").display().to_string();
    let case = |body: &str| sweep_error(&dir, &format!("scene = \"{scene}\"\n{body}"));
    // An unknown scene key, named with its axis.
    let e = case("[[axis]]\nkey = \"sponge.stiffnes_n_per_m\"\nvalues = [100.0]\n");
    assert!(
        e.contains("bad.toml: axis 1 (sponge.stiffnes_n_per_m)") && e.contains("unknown field"),
        "{e}"
    );
    // A value the scene refuses.
    let e = case("[[axis]]\nkey = \"sponge.stiffness_n_per_m\"\nvalues = [100.0, -5.0]\n");
    assert!(
        e.contains("axis 1 (sponge.stiffness_n_per_m): the scene refuses 1 of 2 points"),
        "{e}"
    );
    assert!(e.contains("sponge.stiffness_n_per_m = -5.0"), "{e}");
    // Empty axes and zero runs.
    let e = case("[[axis]]\nkey = \"sim.dt_s\"\nvalues = []\n");
    assert!(e.contains("axis 1") && e.contains("empty"), "{e}");
    let e = case("[[axis]]\nkey = \"sim.dt_s\"\nlinspace = [0.001, 0.002, 0]\n");
    assert!(e.contains("axis 1") && e.contains("zero runs"), "{e}");
    let e = case(
        "mode = \"lhs\"\nsamples = 0\n[[axis]]\nkey = \"sim.dt_s\"\nlinspace = [0.001, 0.002, 2]\n",
    );
    assert!(e.contains("samples") && e.contains("zero runs"), "{e}");
    let e = case("seeds = 2\n");
    assert!(e.contains("at least one [[axis]]"), "{e}");
    // An unknown study key, with its line.
    let e = case("sedes = 3\n[[axis]]\nkey = \"sim.dt_s\"\nvalues = [0.001]\n");
    assert!(e.contains("bad.toml: line 2") && e.contains("sedes"), "{e}");
    // A delay axis that breaks |dT/dt| < 1 at some points: those points named.
    let e = case(
        "set = [\"channel.forward.offset_s=2.0\", \"channel.backward.offset_s=2.0\"]\n[[axis]]\nkeys = [\"channel.forward.omega_rad_s\", \"channel.backward.omega_rad_s\"]\nvalues = [1.0, 15.0, 20.0]\n",
    );
    assert!(
        e.contains(
            "axis 1 (channel.forward.omega_rad_s, channel.backward.omega_rad_s): the scene refuses 2 of 3 points"
        ),
        "{e}"
    );
    assert!(
        e.contains("channel.forward.omega_rad_s = 15.0")
            && e.contains("channel.forward.omega_rad_s = 20.0"),
        "{e}"
    );
    assert!(
        !e.contains("omega_rad_s = 1.0:"),
        "the valid point is not named: {e}"
    );
    assert!(e.contains("dT/dt"), "{e}");
}

#[test]
fn run_parameters_are_a_function_of_the_study_and_the_index() {
    let dir = temp_dir("study-plan");
    let scene = crate_path("scenes/paper_sim.toml").display().to_string();
    let text = format!(
        "scene = \"{scene}\"\nmode = \"lhs\"\nsamples = 50\nseeds = 3\nsample_seed = 7\n[[axis]]\nkey = \"uncertainty.fraction\"\nlinspace = [0.0, 0.9, 2]\n[[axis]]\nkey = \"sponge.stiffness_n_per_m\"\nlogspace = [100.0, 10000.0, 2]\n"
    );
    let path = dir.join("lhs.toml");
    std::fs::write(&path, &text).unwrap();
    let study = Study::load(&path).unwrap();
    let plan = Plan::new(&study, 1);
    assert_eq!(plan.runs(), 150);
    let again = Plan::new(&Study::load(&path).unwrap(), 1);
    for i in 0..plan.runs() {
        assert_eq!(plan.run(&study, i), again.run(&study, i));
    }
    // Latin hypercube: each axis has exactly one point in each of the 50
    // strata of its range (log strata for the logarithmic axis).
    for (k, to_unit) in [
        (
            0usize,
            Box::new(|x: f64| x / 0.9) as Box<dyn Fn(f64) -> f64>,
        ),
        (1, Box::new(|x: f64| (x / 100.0).log10() / 2.0)),
    ] {
        let mut seen = vec![0; 50];
        for p in 0..50 {
            let v = plan.point(&study, p)[k].as_float().unwrap();
            let u = to_unit(v);
            assert!((0.0..1.0).contains(&u), "axis {k}: {v}");
            seen[(u * 50.0) as usize] += 1;
        }
        assert!(seen.iter().all(|&n| n == 1), "axis {k}: {seen:?}");
    }
    // Seeds count up from the scene's sim.seed within a point.
    assert_eq!(
        (0..3).map(|i| plan.run(&study, i).seed).collect::<Vec<_>>(),
        [1, 2, 3]
    );
    assert_eq!(plan.run(&study, 3).point, 1);
    // Random mode draws within the ranges too.
    let random = text.replace("mode = \"lhs\"", "mode = \"random\"");
    std::fs::write(&path, random).unwrap();
    let study = Study::load(&path).unwrap();
    let plan = Plan::new(&study, 1);
    for p in 0..50 {
        let v = plan.point(&study, p);
        let (f, k) = (v[0].as_float().unwrap(), v[1].as_float().unwrap());
        assert!(
            (0.0..=0.9).contains(&f) && (100.0..=10000.0).contains(&k),
            "{v:?}"
        );
    }
}

#[test]
fn batch_engines_variables_give_the_shard() {
    let env = |vars: &'static [(&'static str, &'static str)]| {
        move |k: &str| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    };
    let shard = |index, count| Shard { index, count };
    assert_eq!(
        Shard::from_env(
            env(&[
                ("SLURM_ARRAY_TASK_ID", "5"),
                ("SLURM_ARRAY_TASK_MIN", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "8")
            ]),
            None
        ),
        Ok((shard(3, 8), "Slurm"))
    );
    assert_eq!(
        Shard::from_env(
            env(&[("JOB_COMPLETION_INDEX", "1"), ("COTELEOP_SHARD_COUNT", "4")]),
            None
        ),
        Ok((shard(1, 4), "Kubernetes"))
    );
    assert_eq!(
        Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "1")]), Some(2)),
        Ok((shard(1, 2), "Kubernetes"))
    );
    assert_eq!(
        Shard::from_env(
            env(&[
                ("AWS_BATCH_JOB_ARRAY_INDEX", "0"),
                ("AWS_BATCH_JOB_ARRAY_SIZE", "3")
            ]),
            None
        ),
        Ok((shard(0, 3), "AWS Batch"))
    );
    assert_eq!(
        Shard::from_env(
            env(&[("BATCH_TASK_INDEX", "2"), ("BATCH_TASK_COUNT", "3")]),
            None
        ),
        Ok((shard(2, 3), "Google Batch"))
    );
    for (vars, says) in [
        (&[][..], "no batch engine"),
        (&[("JOB_COMPLETION_INDEX", "1")][..], "--shard-count"),
        (
            &[
                ("SLURM_ARRAY_TASK_ID", "9"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ][..],
            "not below",
        ),
        (&[("SLURM_ARRAY_TASK_ID", "x")][..], "not a whole number"),
        (&[("BATCH_TASK_INDEX", "0")][..], "BATCH_TASK_COUNT"),
    ] {
        let vars: &'static [(&str, &str)] = Box::leak(vars.to_vec().into_boxed_slice());
        let e = Shard::from_env(env(vars), None).unwrap_err();
        assert!(e.contains(says), "{vars:?}: {e}");
    }
    assert_eq!(Shard::parse("3/8"), Ok(shard(3, 8)));
    assert!(Shard::parse("8/8").unwrap_err().contains("not below"));
    assert!(
        Shard::parse("1").is_err() && Shard::parse("a/2").is_err() && Shard::parse("0/0").is_err()
    );
}

#[test]
fn shards_without_runs_merge_and_a_cut_journal_resumes() {
    let dir = temp_dir("study-empty-shards");
    let study = small_study(&dir, "s.toml", 0.2, "");
    // 16 shards for 12 runs: four shards have no run.
    let out = dir.join("sixteen");
    for index in 0..16 {
        let o = run_study(&study, &out, 1, Shard { index, count: 16 }, false);
        assert_eq!(o.runs_total, usize::from(index < 12));
    }
    let whole = dir.join("whole");
    run_study(&study, &whole, 2, Shard::ALL, false);
    let expected = merged(&whole);
    assert_same_runs(&expected, &merged(&out));
    // A journal cut inside a multi-byte character and a line of garbage:
    // the whole lines count, the rest is run again.
    let journal = whole.join("shard=0000-of-0001/_runs.jsonl");
    let text = std::fs::read(&journal).unwrap();
    let lines: Vec<&[u8]> = text.split(|&b| b == b'\n').collect();
    let mut cut = lines[..6].join(&b'\n');
    cut.extend_from_slice(b"\n{\"run\": 7, \"status\": \"ok\", \"message\": \"\xc3");
    std::fs::write(&journal, cut).unwrap();
    let resumed = run_study(&study, &whole, 2, Shard::ALL, true);
    assert_eq!((resumed.runs_resumed, resumed.runs_done), (5, 12));
    assert_same_runs(&expected, &merged(&whole));
    // A journal whose head names another scene is refused.
    let text = std::fs::read_to_string(&journal).unwrap();
    let (head, rest) = text.split_once('\n').unwrap();
    let mut h: serde_json::Value = serde_json::from_str(head).unwrap();
    h["scene_sha256"] = "0".into();
    std::fs::write(&journal, format!("{h}\n{rest}")).unwrap();
    let prepared = Prepared::new(Study::load(&study).unwrap(), 1).unwrap();
    let err = prepared
        .run_shard(&options(&whole, 1, Shard::ALL, true))
        .unwrap_err()
        .to_string();
    assert!(err.contains("the base scene changed"), "{err}");
}

#[test]
fn a_recorded_study_keeps_the_first_run_and_its_metrics_are_chosen() {
    let dir = temp_dir("study-record");
    let study = small_study(
        &dir,
        "s.toml",
        0.3,
        "record = \"first\"\nmetrics = [\"sponge_dropped\", \"steps\"]",
    );
    let out = dir.join("out");
    run_study(&study, &out, 2, Shard::ALL, false);
    let recordings: Vec<_> = std::fs::read_dir(out.join("_recordings"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert_eq!(recordings, ["run-000000.rrd"]);
    let chunks = crate::common::read_rrd(&out.join("_recordings/run-000000.rrd")).unwrap();
    assert!(!chunks.is_empty());
    let t = merged(&out);
    let names: Vec<&str> = t.columns.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(&names[8..], ["sponge_dropped", "steps"]);
    // A count is an integer column.
    assert_eq!(t.rows[0][9], Cell::UInt(300));
    // Unknown, repeated and fixed metric names are refused, naming the field.
    for (metrics, says) in [
        ("[\"lockd_error\"]", "not a numeric or boolean summary key"),
        ("[\"steps\", \"steps\"]", "listed twice"),
        ("[\"wall_time_s\"]", "column of every table"),
    ] {
        let bad = small_study(&dir, "bad.toml", 0.3, &format!("metrics = {metrics}"));
        let e = Prepared::new(Study::load(&bad).unwrap(), 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.toml: metrics:") && e.contains(says), "{e}");
    }
}

#[test]
fn summary_columns_have_the_types_of_a_real_summary() {
    // Every column the summary offers is a number or null (Float), a
    // count (UInt) or a boolean (Bool) in a run's summary: a new text key
    // would be caught.
    let s = serde_json::to_value(crate::common::run_scene("scenes/paper_sim.toml", &[])).unwrap();
    for (key, kind) in coteleop::app::study::exec::summary_columns() {
        let v = &s[&key];
        let fits = match kind {
            coteleop::app::study::table::ColumnKind::Float => v.is_number() || v.is_null(),
            coteleop::app::study::table::ColumnKind::UInt => v.is_u64(),
            coteleop::app::study::table::ColumnKind::Bool => v.is_boolean(),
            _ => false,
        };
        assert!(fits, "{key}: {v} is not a {kind:?}");
    }
    let kind_of = |k: &str| {
        coteleop::app::study::exec::summary_columns()
            .into_iter()
            .find(|(n, _)| n == k)
            .unwrap()
            .1
    };
    for count in ["steps", "contact_steps", "held_steps", "sponge_substeps"] {
        assert_eq!(
            kind_of(count),
            coteleop::app::study::table::ColumnKind::UInt,
            "{count}"
        );
    }
}

/// One type per axis key: a duration given as `values = [1, 2]` is Float64
/// as its linspace is; encoder bits, integers in the scene, stay Int64.
#[test]
fn an_axis_key_has_one_column_type_however_its_values_are_written() {
    use coteleop::app::study::table::ColumnKind;
    let dir = temp_dir("study-axis-types");
    let kinds = |extra: &str| {
        let p = dir.join("t.toml");
        std::fs::write(
            &p,
            format!(
                "scene = \"{}\"\nset = [\"sensors.encoder_bits=20\"]\n{extra}",
                crate_path("scenes/paper_sim.toml").display()
            ),
        )
        .unwrap();
        let prepared = Prepared::new(Study::load(&p).unwrap(), 1).unwrap();
        prepared.columns()
    };
    let kind =
        |cols: &[(String, ColumnKind)], k: &str| cols.iter().find(|(n, _)| n == k).unwrap().1;
    let ints = kinds("[[axis]]\nkey = \"sim.duration_s\"\nvalues = [1, 2]\n");
    let lin = kinds("[[axis]]\nkey = \"sim.duration_s\"\nlinspace = [1.0, 2.0, 2]\n");
    assert_eq!(kind(&ints, "sim.duration_s"), ColumnKind::Float);
    assert_eq!(kind(&lin, "sim.duration_s"), ColumnKind::Float);
    let bits = kinds("[[axis]]\nkey = \"sensors.encoder_bits\"\nvalues = [16, 20]\n");
    assert_eq!(kind(&bits, "sensors.encoder_bits"), ColumnKind::Int);
}

#[test]
fn logspace_and_linspace_keep_their_ends_as_written() {
    let dir = temp_dir("study-ends");
    let scene = crate_path("scenes/paper_sim.toml").display().to_string();
    let path = dir.join("ends.toml");
    std::fs::write(
        &path,
        format!("scene = \"{scene}\"\n[[axis]]\nkey = \"sponge.stiffness_n_per_m\"\nlogspace = [100.0, 10000.0, 3]\n[[axis]]\nkey = \"sim.dt_s\"\nlinspace = [0.0001, 0.0003, 3]\n"),
    )
    .unwrap();
    let study = Study::load(&path).unwrap();
    let values = |k: usize| -> Vec<f64> {
        study.axes[k]
            .grid()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect()
    };
    let log = values(0);
    assert_eq!((log[0], log[2]), (100.0, 10000.0));
    assert!((log[1] - 1000.0).abs() < 1e-9, "{log:?}");
    let lin = values(1);
    assert_eq!((lin[0], lin[2]), (0.0001, 0.0003));
}

#[test]
fn the_cli_shards_by_the_engines_variables_and_compares_tables() {
    let dir = temp_dir("study-cli");
    let study = small_study(&dir, "s.toml", 0.2, "");
    let bin = env!("CARGO_BIN_EXE_coteleop");
    let out = dir.join("slurm");
    for task in 0..2 {
        let o = Command::new(bin)
            .args([
                "sweep",
                study.to_str().unwrap(),
                "--shard",
                "auto",
                "--jobs",
                "1",
                "--out",
            ])
            .arg(&out)
            .env("SLURM_ARRAY_TASK_ID", (10 + task).to_string())
            .env("SLURM_ARRAY_TASK_MIN", "10")
            .env("SLURM_ARRAY_TASK_COUNT", "2")
            .output()
            .unwrap();
        assert!(o.status.success(), "{o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!("Slurm array task, shard {task}/2")),
            "{err}"
        );
        if task == 0 {
            // Half the study: merge refuses, naming the missing shard (exit 1).
            let m = Command::new(bin)
                .args(["sweep", "merge"])
                .arg(&out)
                .output()
                .unwrap();
            assert_eq!(m.status.code(), Some(1), "{m:?}");
            assert!(String::from_utf8_lossy(&m.stderr).contains("shard=0001-of-0002: not run yet"));
        }
    }
    let m = Command::new(bin)
        .args(["sweep", "merge"])
        .arg(&out)
        .arg("--csv")
        .arg(dir.join("slurm.csv"))
        .output()
        .unwrap();
    assert!(m.status.success(), "{m:?}");
    let csv = std::fs::read_to_string(dir.join("slurm.csv")).unwrap();
    assert_eq!(csv.lines().count(), 13);
    assert!(csv.starts_with("run,seed,channel.forward.amplitude_s,"));
    let local = dir.join("local");
    run_study(&study, &local, 2, Shard::ALL, false);
    merged(&local);
    let compare = |a: &Path, b: &Path| {
        Command::new(bin)
            .args(["sweep", "compare"])
            .arg(a)
            .arg(b)
            .output()
            .unwrap()
    };
    let same = compare(&dir.join("slurm.parquet"), &dir.join("local.parquet"));
    assert!(same.status.success(), "{same:?}");
    // Another study's table differs, and compare says where.
    let other = small_study(&dir, "other.toml", 0.3, "");
    run_study(&other, &dir.join("other"), 2, Shard::ALL, false);
    merged(&dir.join("other"));
    let differ = compare(&dir.join("slurm.parquet"), &dir.join("other.parquet"));
    assert_eq!(differ.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&differ.stdout).contains("row 0"),
        "{differ:?}"
    );
    // A study folder of another study is bad input (exit 2).
    let reuse = Command::new(bin)
        .args(["sweep", other.to_str().unwrap(), "--resume", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(reuse.status.code(), Some(2), "{reuse:?}");
    // ... and leaves nothing in it: no shard folder (with its lock) of
    // its own.
    let mut shards: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("shard="))
        .collect();
    shards.sort();
    assert_eq!(shards, ["shard=0000-of-0002", "shard=0001-of-0002"]);
}

/// A Slurm array resubmitted in part runs the shards it ran the first time
/// (the folder's record decides, not the new array's numbering); a shard of
/// another count, or a task outside the array, is refused before any run.
#[test]
fn a_resubmitted_array_task_runs_its_own_shard_and_mixed_counts_are_refused() {
    let dir = temp_dir("study-resubmit");
    let study = small_study(&dir, "s.toml", 0.2, "");
    let bin = env!("CARGO_BIN_EXE_coteleop");
    let out = dir.join("out");
    let sweep = |env: &[(&str, &str)], extra: &[&str]| {
        let mut c = Command::new(bin);
        c.args([
            "sweep",
            study.to_str().unwrap(),
            "--jobs",
            "1",
            "--resume",
            "--out",
        ])
        .arg(&out)
        .args(extra);
        for (k, v) in env {
            c.env(k, v);
        }
        c.output().unwrap()
    };
    // The first submission, --array=0-3: task 0.
    let first = sweep(
        &[
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ],
        &["--shard", "auto"],
    );
    assert!(first.status.success(), "{first:?}");
    // Resubmitted as --array=3,5: task 3 is shard 3 of 4, not 0 of 2.
    let again = sweep(
        &[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ],
        &["--shard", "auto"],
    );
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{err}");
    assert!(err.contains("shard 3/4"), "{err}");
    assert!(out.join("shard=0003-of-0004").exists());
    let folders = |d: &Path| {
        std::fs::read_dir(d)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .starts_with("shard=")
            })
            .count()
    };
    assert_eq!(folders(&out), 2);
    // Task 5 is outside the array of 4: refused, nothing run.
    let outside = sweep(
        &[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ],
        &["--shard", "auto"],
    );
    assert_eq!(outside.status.code(), Some(2), "{outside:?}");
    // By hand: a shard of another count is refused before any run.
    let other_count = sweep(&[], &["--shard", "0/2"]);
    let err = String::from_utf8_lossy(&other_count.stderr);
    assert_eq!(other_count.status.code(), Some(2), "{err}");
    assert!(err.contains("made with 4 shards"), "{err}");
    assert_eq!(folders(&out), 2);
    // --shard-count beside a manual shard must agree.
    let mixed = sweep(&[], &["--shard", "1/4", "--shard-count", "2"]);
    assert_eq!(mixed.status.code(), Some(2), "{mixed:?}");
    assert!(String::from_utf8_lossy(&mixed.stderr).contains("disagree"));
}

/// merge refuses a table inside the dataset; a folder whose shards never
/// wrote a state says what its journals hold; compare on a file that is not
/// Parquet is bad input (2, not "differ"); the seeds bound is the one the
/// message gives.
#[test]
fn merge_and_compare_refuse_what_would_mislead() {
    let dir = temp_dir("study-merge-refusals");
    let study = small_study(&dir, "s.toml", 0.2, "");
    let bin = env!("CARGO_BIN_EXE_coteleop");
    let out = dir.join("out");
    run_study(&study, &out, 1, Shard::ALL, false);
    let inside = Command::new(bin)
        .args(["sweep", "merge"])
        .arg(&out)
        .arg("--out")
        .arg(out.join("all.parquet"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&inside.stderr);
    assert_eq!(inside.status.code(), Some(2), "{err}");
    assert!(err.contains("inside the study folder"), "{err}");
    assert!(!out.join("all.parquet").exists());
    // As a SIGKILL leaves it: journals, but no shard state.
    std::fs::remove_file(out.join("shard=0000-of-0001/_state.json")).unwrap();
    let killed = Command::new(bin)
        .args(["sweep", "merge"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&killed.stderr);
    assert_eq!(killed.status.code(), Some(1), "{err}");
    assert!(
        err.contains("journals hold 12 of 12 runs") && err.contains("--resume"),
        "{err}"
    );
    let not_parquet = dir.join("t.parquet");
    std::fs::write(&not_parquet, b"a,b\n1,2\n").unwrap();
    let cmp = Command::new(bin)
        .args(["sweep", "compare"])
        .arg(&not_parquet)
        .arg(&not_parquet)
        .output()
        .unwrap();
    assert_eq!(cmp.status.code(), Some(2), "{cmp:?}");
    // The seeds bound: the study's most runs, as the message says.
    let max = coteleop::app::study::spec::MAX_RUNS;
    let err = sweep_error(
        &dir,
        &format!(
            "scene = \"{}\"\nseeds = {}\n[[axis]]\nkey = \"uncertainty.fraction\"\nvalues = [0.0]\n",
            crate_path("scenes/paper_sim.toml").display(),
            max + 1
        ),
    );
    assert!(
        err.contains(&format!("between 1 and {max} runs per point")),
        "{err}"
    );
}

/// The README's forms for reading a study folder with pandas and Polars
/// give every run once, where those libraries are installed.
#[test]
fn pandas_and_polars_read_a_study_folder_as_the_readme_says() {
    let dir = temp_dir("study-readers");
    let study = small_study(&dir, "s.toml", 0.2, "");
    let out = dir.join("out");
    run_study(&study, &out, 2, Shard { index: 0, count: 2 }, false);
    run_study(&study, &out, 2, Shard { index: 1, count: 2 }, false);
    for (lib, read) in [
        (
            "pandas",
            format!(
                "import pandas as pd; print(len(pd.read_parquet('{}')))",
                out.display()
            ),
        ),
        (
            "polars",
            format!(
                "import polars as pl; print(len(pl.read_parquet('{}/*/*.parquet')))",
                out.display()
            ),
        ),
    ] {
        let o = Command::new("python3").args(["-c", &read]).output();
        match o {
            Ok(o) if o.status.success() => {
                assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "12", "{lib}");
            }
            Ok(o) if String::from_utf8_lossy(&o.stderr).contains("No module named") => {
                eprintln!("{lib} not installed: not checked");
            }
            Ok(o) => panic!("{lib}: {}", String::from_utf8_lossy(&o.stderr)),
            Err(_) => eprintln!("no python3: {lib} not checked"),
        }
    }
}
