//! A run's .rrd decodes with Rerun's own decoder and holds the documented
//! entities with the expected row counts; the file is complete after a
//! normal run, a diverged run, Ctrl-C and a panic; bad input leaves no file.

use crate::common::{RrdChunk, coteleop, crate_path, read_rrd, record, temp_dir};
use coteleop::record::rerun_api as rerun;
use std::process::Command;

/// Rows of an entity on the timelines (static data and the blueprint left out).
fn rows(chunks: &[RrdChunk], entity: &str) -> usize {
    chunks
        .iter()
        .filter(|c| c.entity == entity && !c.blueprint && !c.is_static)
        .map(|c| c.rows)
        .sum()
}

/// The scalar rows of an entity, in time order (chunks are written in it).
fn scalar_rows(chunks: &[RrdChunk], entity: &str) -> Vec<Vec<f64>> {
    chunks
        .iter()
        .filter(|c| c.entity == entity && !c.blueprint && !c.is_static)
        .flat_map(|c| c.scalars.iter().cloned())
        .collect()
}

/// `coteleop run SCENE --duration D --rrd RRD` with `sets`.
fn record_with(scene: &str, duration: &str, rrd: &std::path::Path, sets: &[&str]) {
    let mut cmd = coteleop();
    cmd.arg("run")
        .arg(crate_path(scene))
        .args(["--duration", duration, "--rrd"])
        .arg(rrd);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Rows of a group logged every `every` steps over `steps` steps (the
/// rows at steps 0, every, 2 every, ... below `steps`).
fn rows_every(steps: usize, every: usize) -> usize {
    steps.div_ceil(every)
}

#[test]
fn normal_run_records_the_documented_entities() {
    let dir = temp_dir("rec-normal");
    let rrd = dir.join("run.rrd");
    record("scenes/grasp_lift.toml", "1.5", &rrd);
    assert!(!dir.join("run.rrd.partial").exists());
    let chunks = read_rrd(&rrd).unwrap();
    // The default level, "figures": the figures' signals at every step
    // (1500), the others at 100 Hz (every 10 steps), poses, sponge nodes
    // and arrows at 30 Hz (every 33 steps), springs at 10 Hz (every 99,
    // three pose rows).
    assert_eq!(rows(&chunks, "/signals/robots/slave1/tau"), 1500);
    assert_eq!(rows(&chunks, "/signals/grasp/slave2/force_n"), 1500);
    assert_eq!(rows(&chunks, "/signals/sponge/compression_m"), 1500);
    assert_eq!(rows(&chunks, "/signals/robots/master/q"), 150);
    assert_eq!(rows(&chunks, "/signals/robots/slave1/ee"), 150);
    assert_eq!(rows(&chunks, "/signals/sponge/centroid"), 150);
    // A value per joint or axis in every row.
    let q = scalar_rows(&chunks, "/signals/robots/master/q");
    let ee = scalar_rows(&chunks, "/signals/robots/slave1/ee");
    assert!(q.iter().all(|r| r.len() == 2), "two joints per row");
    assert!(ee.iter().all(|r| r.len() == 3), "x, y, z per row");
    assert!(
        scalar_rows(&chunks, "/signals/grasp/slave2/force_n")
            .iter()
            .all(|r| r.len() == 1)
    );
    let poses = rows_every(1500, 33);
    assert_eq!(rows(&chunks, "/world/robots/slave1/link2"), poses);
    assert_eq!(rows(&chunks, "/world/sponge/nodes"), poses);
    assert_eq!(rows(&chunks, "/world/contacts/slave1"), poses);
    assert_eq!(rows(&chunks, "/world/sponge/springs"), rows_every(1500, 99));
    assert!(
        chunks
            .iter()
            .any(|c| c.entity == "/world/robots/slave1/tip/shape_0" && c.is_static),
        "static pad geometry"
    );
    assert!(
        chunks.iter().any(|c| c.blueprint),
        "no blueprint in the file"
    );
}

#[test]
fn the_levels_record_what_they_say() {
    let dir = temp_dir("rec-levels");
    // "full": every signal every step, the 3D scene at 100 Hz.
    let full = dir.join("full.rrd");
    record_with(
        "scenes/grasp_lift.toml",
        "1",
        &full,
        &["record.level=\"full\""],
    );
    let chunks = read_rrd(&full).unwrap();
    for e in [
        "/signals/robots/master/q",
        "/signals/robots/slave1/tau",
        "/signals/sponge/centroid",
    ] {
        assert_eq!(rows(&chunks, e), 1000, "{e}");
    }
    for e in [
        "/world/robots/slave1/link2",
        "/world/sponge/springs",
        "/world/contacts/slave1",
    ] {
        assert_eq!(rows(&chunks, e), 100, "{e}");
    }
    // "signals": every signal every step, nothing moving in 3D (the static
    // geometry still there).
    let signals = dir.join("signals.rrd");
    record_with(
        "scenes/grasp_lift.toml",
        "1",
        &signals,
        &["record.level=\"signals\""],
    );
    let chunks = read_rrd(&signals).unwrap();
    assert_eq!(rows(&chunks, "/signals/robots/master/q"), 1000);
    assert_eq!(rows(&chunks, "/world/robots/slave1/link2"), 0);
    assert_eq!(rows(&chunks, "/world/sponge/nodes"), 0);
    assert!(
        chunks
            .iter()
            .any(|c| c.entity == "/world/robots/slave1/tip/shape_0" && c.is_static)
    );
    // Per-group rates at "figures".
    let rates = dir.join("rates.rrd");
    record_with(
        "scenes/grasp_lift.toml",
        "1",
        &rates,
        &[
            "record.figure_rate_hz=250",
            "record.signal_rate_hz=20",
            "record.pose_rate_hz=50",
            "record.spring_rate_hz=5",
        ],
    );
    let chunks = read_rrd(&rates).unwrap();
    assert_eq!(rows(&chunks, "/signals/robots/slave1/tau"), 250);
    assert_eq!(rows(&chunks, "/signals/robots/master/q"), 20);
    assert_eq!(rows(&chunks, "/world/robots/slave1/link2"), 50);
    assert_eq!(rows(&chunks, "/world/sponge/springs"), 5);
    // The same values at the rows both have: decimation, not filtering.
    let every = scalar_rows(&read_rrd(&full).unwrap(), "/signals/robots/slave1/tau");
    let some = scalar_rows(&chunks, "/signals/robots/slave1/tau");
    for (k, row) in some.iter().enumerate() {
        assert_eq!(row, &every[4 * k], "row {k}");
    }
}

#[test]
fn a_rate_the_level_does_not_record_or_the_physics_cannot_give_is_refused() {
    for (sets, field, says) in [
        (
            vec!["record.level=\"full\"", "record.signal_rate_hz=10"],
            "record.signal_rate_hz",
            "every signal every step",
        ),
        (
            vec!["record.level=\"signals\"", "record.pose_rate_hz=10"],
            "record.pose_rate_hz",
            "no motion in 3D",
        ),
        (
            vec!["record.figure_rate_hz=2000"],
            "record.figure_rate_hz",
            "at most the physics rate, 1000 Hz",
        ),
        (
            vec!["record.spring_rate_hz=0"],
            "record.spring_rate_hz",
            "above 0",
        ),
        (
            vec!["record.pose_rate_hz=nan"],
            "record.pose_rate_hz",
            "not a finite number",
        ),
        (
            vec!["record.level=\"everything\""],
            "record.level",
            "figures",
        ),
    ] {
        let mut cmd = coteleop();
        cmd.arg("run")
            .arg(crate_path("scenes/grasp_lift.toml"))
            .arg("--no-record");
        for s in &sets {
            cmd.args(["--set", s]);
        }
        let out = cmd.output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{sets:?}: {stderr}");
        assert!(
            stderr.contains(field) && stderr.contains(says),
            "{sets:?}: {stderr}"
        );
    }
}

#[test]
fn diverged_run_leaves_a_valid_recording_and_says_when() {
    let dir = temp_dir("rec-diverged");
    let rrd = dir.join("boom.rrd");
    // P+d with a damping far below its delay bound: the loop blows up in
    // under 3 s (gravities that would make the plant fly apart are refused
    // as outside physics).
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args([
            "--set",
            "control.kind=\"p_plus_d\"",
            "--set",
            "control.p_plus_d.b_m=1",
            "--set",
            "control.p_plus_d.b_l=10",
            "--set",
            "control.p_plus_d.enforce_delay_condition=false",
            "--rrd",
        ])
        .arg(&rrd)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("failed at t ="), "{stderr}");
    assert!(stderr.contains("boom.rrd"), "names the recording: {stderr}");
    let chunks = read_rrd(&rrd).expect("the diverged run's recording decodes");
    assert!(rows(&chunks, "/signals/robots/slave1/tau") > 0);
}

#[test]
fn a_stop_signal_leaves_a_valid_recording_and_the_summary() {
    // SIGINT as a terminal's Ctrl-C sends; SIGTERM as timeout, Slurm,
    // Kubernetes and systemd send; SIGHUP as a closed terminal sends.
    for (signal, code) in [("INT", 130), ("TERM", 143), ("HUP", 129)] {
        let dir = temp_dir(&format!("rec-sig{signal}"));
        let rrd = dir.join("interrupted.rrd");
        let summary = dir.join("summary.json");
        let child = coteleop()
            .arg("run")
            .arg(crate_path("scenes/grasp_lift.toml"))
            .args(["--duration", "600", "--rrd"])
            .arg(&rrd)
            .arg("--summary")
            .arg(&summary)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(1500));
        let status = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "SIG{signal}: {stderr}");
        assert!(
            stderr.contains(&format!("SIG{signal}")),
            "names the signal: {stderr}"
        );
        let chunks = read_rrd(&rrd).expect("the interrupted run's recording decodes");
        let n = rows(&chunks, "/signals/robots/slave1/tau");
        assert!(n > 100, "SIG{signal}: only {n} rows recorded");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
        let steps = s["steps"].as_u64().unwrap();
        assert!(
            steps > 100 && steps < 600_000,
            "SIG{signal}: {steps} steps in the summary"
        );
    }
}

#[test]
fn a_panic_while_recording_still_finalizes_the_file() {
    let dir = temp_dir("rec-panic");
    let rrd = dir.join("panic.rrd");
    let path = rrd.clone();
    let result = std::panic::catch_unwind(move || {
        let mut rec = coteleop::record::Recorder::create("coteleop-test", &path).unwrap();
        let id = rec.series("signals/test/value", &["value"]).unwrap();
        for step in 0..50u64 {
            rec.begin_scalars(step as f64 * 0.001).unwrap();
            rec.scalars(id, &[step as f64]);
        }
        panic!("boom while the recorder is open");
    });
    assert!(result.is_err());
    let chunks = read_rrd(&rrd).expect("the file is complete after the panic");
    assert_eq!(rows(&chunks, "/signals/test/value"), 50);
}

#[test]
fn bad_scene_input_leaves_no_file() {
    let dir = temp_dir("rec-bad");
    let rrd = dir.join("never.rrd");
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/grasp_lift.toml"))
        .args(["--set", "sponge.stiffness_n_per_m=-5", "--rrd"])
        .arg(&rrd)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("sponge.stiffness_n_per_m"));
    assert!(!rrd.exists() && !dir.join("never.rrd.partial").exists());
}

#[test]
fn teleoperation_run_records_the_papers_figures() {
    let rrd = temp_dir("rec-teleop").join("sim.rrd");
    record_with(
        "scenes/paper_sim.toml",
        "0.5",
        &rrd,
        &["record.level=\"full\""],
    );
    let chunks = read_rrd(&rrd).unwrap();
    // (entity, values per row: the task axes x, z, or one)
    for (entity, width) in [
        ("/signals/operator/force_n", 2),
        ("/signals/master/x_m", 2),
        ("/signals/locked/x_l", 2),
        ("/signals/locked/x_d", 2),
        ("/signals/master/x_l_received", 2),
        ("/signals/shape/x_s/slave1-slave2", 2),
        ("/signals/shape/x_s_desired/slave1-slave2", 2),
        ("/signals/errors/locked", 2),
        ("/signals/errors/shape/slave1-slave2", 2),
        ("/signals/errors/master", 2),
        ("/signals/control/s_locked", 2),
        ("/signals/control/s_shape/slave1-slave2", 2),
        ("/signals/channel/forward_delay_s", 1),
        ("/signals/channel/backward_delay_s", 1),
        ("/signals/robots/master/tau", 2),
        ("/signals/robots/slave2/tau", 2),
        ("/signals/grasp/slave1/force_n", 1),
    ] {
        let rows = scalar_rows(&chunks, entity);
        assert_eq!(rows.len(), 500, "{entity}: one row per step");
        assert!(
            rows.iter().all(|r| r.len() == width),
            "{entity}: {width} values per row"
        );
        // Each entity names its lines once, statically.
        assert!(
            chunks
                .iter()
                .any(|c| c.entity == entity && c.is_static && !c.blueprint),
            "{entity}: static series names"
        );
    }
    // The shape set point is X_S^d = [0, 0.3] (eq. 61) from the first step.
    let x_s_d = scalar_rows(&chunks, "/signals/shape/x_s_desired/slave1-slave2");
    assert!(
        x_s_d
            .iter()
            .all(|r| r[0].abs() < 1e-12 && (r[1] - 0.3).abs() < 1e-12),
        "{:?}",
        &x_s_d[..3]
    );
    // The default level keeps every signal a figure draws at every step,
    // value for value.
    let default = temp_dir("rec-teleop").join("default.rrd");
    record("scenes/paper_sim.toml", "0.5", &default);
    let small = read_rrd(&default).unwrap();
    for entity in [
        "/signals/operator/force_n",
        "/signals/master/x_m",
        "/signals/locked/x_l",
        "/signals/locked/x_d",
        "/signals/shape/x_s/slave1-slave2",
        "/signals/shape/x_s_desired/slave1-slave2",
        "/signals/errors/locked",
        "/signals/errors/shape/slave1-slave2",
        "/signals/channel/forward_delay_s",
        "/signals/channel/backward_delay_s",
        "/signals/robots/master/tau",
        "/signals/robots/slave1/tau",
        "/signals/robots/slave2/tau",
        "/signals/grasp/slave1/force_n",
        "/signals/grasp/slave2/force_n",
        "/signals/sponge/compression_m",
    ] {
        assert_eq!(
            scalar_rows(&small, entity),
            scalar_rows(&chunks, entity),
            "{entity}"
        );
    }
    assert_eq!(
        rows(&small, "/signals/errors/master"),
        50,
        "the others at 100 Hz"
    );
}

#[test]
fn direct_strips_column_equals_the_sdks_conversion() {
    // Three rows of 2, 0 and 1 strips with 3, 2 and 4 points.
    let points: Vec<[f32; 3]> = (0..9)
        .map(|i| [i as f32, 0.5 * i as f32, -(i as f32)])
        .collect();
    let points_per_strip = [3, 2, 4];
    let strips_per_row = vec![2, 0, 1];
    let ours = coteleop::record::strips_column(&points, &points_per_strip, strips_per_row.clone())
        .unwrap();
    let mut start = 0;
    let strips: Vec<Vec<[f32; 3]>> = points_per_strip
        .iter()
        .map(|&n| {
            start += n;
            points[start - n..start].to_vec()
        })
        .collect();
    let sdk: Vec<_> = rerun::LineStrips3D::update_fields()
        .with_strips(strips)
        .columns(strips_per_row)
        .unwrap()
        .collect();
    assert_eq!(sdk.len(), 1);
    assert_eq!(ours.descriptor, sdk[0].descriptor);
    assert_eq!(ours.list_array, sdk[0].list_array);
}

#[test]
fn a_recording_carries_its_summary() {
    let dir = temp_dir("rec-summary");
    let rrd = dir.join("run.rrd");
    let summary = dir.join("summary.json");
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", "2.5", "--rrd"])
        .arg(&rrd)
        .arg("--summary")
        .arg(&summary)
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let chunks = read_rrd(&rrd).unwrap();
    let texts: Vec<&String> = chunks
        .iter()
        .filter(|c| c.entity == "/summary" && c.is_static && !c.blueprint)
        .flat_map(|c| &c.texts)
        .collect();
    assert_eq!(texts.len(), 1, "one summary document");
    let json = texts[0]
        .split_once("```json\n")
        .and_then(|(_, rest)| rest.rsplit_once("\n```"))
        .map(|(json, _)| json)
        .expect("a JSON code block");
    let logged: serde_json::Value = serde_json::from_str(json).unwrap();
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    // The same run's results (the wall time differs: the recording's is
    // taken before the file is finished).
    for key in [
        "steps",
        "locked_error_rms_m",
        "shape_error_rms_m",
        "sponge_dropped",
        "torque_chatter_index",
        "controller",
    ] {
        assert_eq!(logged[key], written[key], "{key}");
    }
    assert!(logged["steps"].as_u64() == Some(2500));
}

/// The recording's path is shown normalized: `scenes/../out/x.rrd` is
/// `out/x.rrd`.
#[test]
fn the_recording_path_is_shown_without_dot_dot() {
    let dir = crate::common::temp_dir("record-normalized");
    std::fs::create_dir_all(dir.join("scenes")).unwrap();
    let text = std::fs::read_to_string(crate::common::crate_path("scenes/paper_sim.toml"))
        .unwrap()
        .replace(
            "../robots/",
            &format!("{}/", crate::common::crate_path("robots").display()),
        );
    assert!(text.contains("rrd = \"../out/paper_sim.rrd\""));
    std::fs::write(dir.join("scenes/p.toml"), text).unwrap();
    let out = crate::common::coteleop()
        .current_dir(&dir)
        .args(["run", "scenes/p.toml", "--duration", "0.05"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{out:?}");
    assert!(
        stdout.contains("recording          out/paper_sim.rrd"),
        "{stdout}"
    );
    assert!(dir.join("out/paper_sim.rrd").exists());
}
