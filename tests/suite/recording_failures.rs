//! A recording that cannot be written ends the run within seconds, names
//! the cause and the file, still writes the summary and the end table, and
//! never renames an unfinished file into place; two runs on the same
//! recording cannot write one file.

use crate::common::{coteleop, crate_path, temp_dir};
use std::path::Path;
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

/// Waits for `child` at most `limit`; kills it and fails if it is still
/// running then.
fn wait_at_most(mut child: Child, limit: Duration) -> Output {
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > limit {
            child.kill().unwrap();
            panic!("still running after {limit:?}: it hangs");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn run_paper_sim(rrd: &Path, extra: &[&str]) -> Child {
    coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .arg("--rrd")
        .arg(rrd)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A run on `rrd` whose disk fills: exit 1 within a minute, the cause and
/// the file named, the end table printed, the summary written elsewhere,
/// nothing renamed into place. The summary's steps.
fn check_full_disk_run(rrd: &Path, summary: &Path) -> u64 {
    let child = run_paper_sim(
        rrd,
        &["--duration", "5", "--summary", summary.to_str().unwrap()],
    );
    let out = wait_at_most(child, Duration::from_secs(60));
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("No space left on device"), "{stderr}");
    assert!(stderr.contains(&rrd.display().to_string()), "{stderr}");
    assert!(stderr.contains("r.rrd.partial"), "{stderr}");
    // Nothing renamed into place; the end table and the summary written.
    assert!(!rrd.exists(), "an unfinished file renamed into place");
    assert!(stdout.contains("simulated"), "{stdout}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
    assert!(s["rrd"].is_null(), "no recording to point to: {s}");
    s["steps"].as_u64().unwrap()
}

#[test]
fn a_disk_full_from_the_start_stops_the_run_before_its_first_step() {
    if !Path::new("/dev/full").exists() {
        eprintln!("no /dev/full here: nothing to check");
        return;
    }
    let dir = temp_dir("record-full-disk");
    // The temporary file is a disk that is always full.
    std::os::unix::fs::symlink("/dev/full", dir.join("r.rrd.partial")).unwrap();
    let steps = check_full_disk_run(&dir.join("r.rrd"), &dir.join("summary.json"));
    assert_eq!(steps, 0);
}

#[test]
fn a_disk_that_fills_during_the_run_ends_it_and_the_partial_recovers() {
    // A 3 MB tmpfs, 2.5 MB of it taken: paper_sim's 5 s fill the rest.
    let dir = temp_dir("record-fills");
    let disk = dir.join("disk");
    std::fs::create_dir_all(&disk).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=3m", "tmpfs"])
        .arg(&disk)
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("cannot mount a tmpfs here (not root?): nothing to check");
        return;
    }
    std::fs::write(disk.join("filler"), vec![0u8; 2_500_000]).unwrap();
    let rrd = disk.join("r.rrd");
    let steps = check_full_disk_run(&rrd, &dir.join("summary.json"));
    assert!(steps > 0);
    // What was written is recoverable.
    let out = coteleop()
        .arg("recover")
        .arg(disk.join("r.rrd.partial"))
        .arg("-o")
        .arg(dir.join("recovered.rrd"))
        .output()
        .unwrap();
    let _ = std::process::Command::new("umount").arg(&disk).status();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.join("recovered.rrd").exists());
}

#[test]
fn a_second_run_on_the_same_recording_is_refused_and_the_first_finishes_whole() {
    let dir = temp_dir("record-busy");
    let rrd = dir.join("r.rrd");
    // The first runs at real speed, 3 s of wall time.
    let first = run_paper_sim(&rrd, &["--duration", "3", "--realtime", "1"]);
    let partial = dir.join("r.rrd.partial");
    let t0 = Instant::now();
    while !partial.exists() {
        assert!(t0.elapsed() < Duration::from_secs(60), "no partial");
        std::thread::sleep(Duration::from_millis(10));
    }
    let second = wait_at_most(
        run_paper_sim(&rrd, &["--duration", "1"]),
        Duration::from_secs(60),
    );
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("another run is writing it"), "{stderr}");
    let first = wait_at_most(first, Duration::from_secs(60));
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    // The first's file is whole: it reads to its last row.
    let data = coteleop::app::plot::recording::read(&rrd).unwrap();
    let t_end = *data.series["/signals/robots/slave1/tau"]
        .times_s
        .last()
        .unwrap();
    assert!(t_end > 2.9, "{t_end}");
    assert!(!partial.exists());
}
