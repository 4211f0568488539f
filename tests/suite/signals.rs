//! SIGINT, SIGTERM and SIGHUP stop `check`, `bench` and `sweep` as they
//! stop `run` (see `recording.rs`): finished work kept, no half-written
//! file, exit 128 + the signal; a second signal ends the process at once.

use crate::common::{coteleop, crate_path, temp_dir};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The signals and the exit status each must give.
const SIGNALS: [(&str, i32); 3] = [("INT", 130), ("TERM", 143), ("HUP", 129)];

fn send(child: &Child, signal: &str) {
    let status = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// Waits for `child` to end, at most `limit`; kills it and fails if not.
fn wait_within(mut child: Child, limit: Duration) -> (Option<i32>, String, String) {
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("the process did not end within {limit:?} of the signal");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_stopped_check_compares_nothing_and_keeps_the_golden_file() {
    for (signal, code) in SIGNALS {
        let dir = temp_dir(&format!("sig-check-{signal}"));
        let golden = dir.join("grasp_lift.json");
        std::fs::copy(crate_path("tests/golden/grasp_lift.json"), &golden).unwrap();
        let before = std::fs::read(&golden).unwrap();
        let child = coteleop()
            .arg("check")
            .arg(crate_path("scenes/grasp_lift.toml"))
            .arg("--expect")
            .arg(&golden)
            .args(["--update", "--set", "sim.duration_s=600"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(1500));
        send(&child, signal);
        let (status, stdout, stderr) = wait_within(child, Duration::from_secs(20));
        assert_eq!(status, Some(code), "SIG{signal}: {stderr}");
        assert!(
            stderr.contains(&format!("stopped by SIG{signal}")),
            "{stderr}"
        );
        assert!(stderr.contains("nothing was compared"), "{stderr}");
        assert!(stderr.contains("golden file was not updated"), "{stderr}");
        assert!(!stdout.contains("updated"), "{stdout}");
        assert_eq!(std::fs::read(&golden).unwrap(), before, "SIG{signal}");
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert_eq!(left.len(), 1, "SIG{signal}: files left beside the golden");
    }
}

#[test]
fn a_stopped_bench_keeps_its_printed_rows_and_removes_its_recording() {
    for (signal, code) in SIGNALS {
        let mut child = coteleop()
            .arg("bench")
            .arg(crate_path("scenes/grasp_lift.toml"))
            .args(["--duration", "30", "--repeats", "1"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The unrecorded row is printed; the recorded run is writing its file.
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut printed = String::new();
        while !printed.lines().any(|l| l.starts_with("grasp_lift ")) {
            let mut line = String::new();
            assert!(stdout.read_line(&mut line).unwrap() > 0, "{printed}");
            printed.push_str(&line);
        }
        let pid = child.id();
        let partial = std::env::temp_dir().join(format!("coteleop-bench-{pid}-0.rrd.partial"));
        let t0 = Instant::now();
        while !partial.exists() {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "{}",
                partial.display()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        std::thread::sleep(Duration::from_millis(300));
        send(&child, signal);
        let (status, _, stderr) = wait_within(child, Duration::from_secs(20));
        assert_eq!(status, Some(code), "SIG{signal}: {stderr}");
        assert!(
            stderr.contains(&format!("stopped by SIG{signal}")),
            "{stderr}"
        );
        assert!(
            stderr.contains("rows printed above are complete"),
            "{stderr}"
        );
        let rrd = partial.with_extension("");
        assert!(
            !rrd.exists() && !partial.exists(),
            "SIG{signal}: {}",
            rrd.display()
        );
    }
}

#[test]
fn a_stopped_sweep_exits_with_the_signal_and_keeps_its_finished_runs() {
    let dir = temp_dir("sig-sweep");
    let study = dir.join("s.toml");
    std::fs::write(
        &study,
        format!(
            "scene = \"{}\"\nseeds = 1\nset = [\"sim.duration_s=4\"]\n\n[[axis]]\nkey = \"sponge.stiffness_n_per_m\"\nvalues = [250.0, 260.0, 270.0, 280.0, 290.0, 300.0]\n",
            crate_path("scenes/grasp_lift.toml").display()
        ),
    )
    .unwrap();
    for (signal, code) in [("INT", 130), ("HUP", 129)] {
        let out = dir.join(format!("out-{signal}"));
        let child = coteleop()
            .args(["sweep", study.to_str().unwrap(), "--jobs", "1", "--out"])
            .arg(&out)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let journal = out.join("shard=0000-of-0001/_runs.jsonl");
        let t0 = Instant::now();
        while std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count()) < 2 {
            assert!(t0.elapsed() < Duration::from_secs(120), "no run finished");
            std::thread::sleep(Duration::from_millis(20));
        }
        send(&child, signal);
        let (status, _, stderr) = wait_within(child, Duration::from_secs(20));
        assert_eq!(status, Some(code), "SIG{signal}: {stderr}");
        assert!(
            stderr.contains(&format!("stopped by SIG{signal}")),
            "{stderr}"
        );
        assert!(stderr.contains("--resume"), "{stderr}");
        let part = coteleop::app::study::table::Table::read_parquet(
            &out.join("shard=0000-of-0001/part.parquet"),
        )
        .unwrap();
        assert!(
            (1..6).contains(&part.rows.len()),
            "SIG{signal}: {} rows",
            part.rows.len()
        );
    }
}

#[test]
fn a_second_signal_ends_the_process_at_once() {
    // A stopped run still draws its --figures; a second signal during the
    // drawing ends the process there, the recording already finalized.
    let dir = temp_dir("sig-second");
    let rrd = dir.join("run.rrd");
    let figures = dir.join("figures");
    let child = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", "600", "--rrd"])
        .arg(&rrd)
        .arg("--figures")
        .arg(&figures)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(3000));
    send(&child, "TERM");
    let t0 = Instant::now();
    while !figures.exists() {
        assert!(t0.elapsed() < Duration::from_secs(20), "no figures begun");
        std::thread::sleep(Duration::from_millis(5));
    }
    send(&child, "TERM");
    let (status, _, stderr) = wait_within(child, Duration::from_secs(5));
    assert_eq!(status, Some(143), "{stderr}");
    assert!(
        !figures.join("index.html").exists(),
        "the figures were finished: the second signal did not end the process"
    );
    crate::common::read_rrd(&rrd).expect("the recording was finalized before the figures");
}
