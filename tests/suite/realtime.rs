//! `coteleop run --realtime`: a paced run takes at least its simulated
//! time over the factor, reports its late steps, lateness and step time in
//! the summary, and sleeps through its slack instead of busy-waiting.

use crate::common::{crate_path, temp_dir};

/// Runs paper_sim for `duration` s paced at `factor`; the summary and the
/// child's CPU seconds.
fn paced(duration: &str, factor: Option<&str>, name: &str) -> (serde_json::Value, f64) {
    let dir = temp_dir(name);
    let summary = dir.join("s.json");
    let mut cmd = crate::common::coteleop();
    cmd.arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", duration, "--no-record", "--summary"])
        .arg(&summary);
    if let Some(f) = factor {
        cmd.args(["--realtime", f]);
    }
    let child = cmd
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let (code, cpu) = wait_with_cpu(child);
    assert_eq!(code, 0, "the run failed");
    let s = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    (s, cpu)
}

/// Waits for `child` alone (other tests run children at the same time);
/// its exit code and CPU seconds.
fn wait_with_cpu(child: std::process::Child) -> (i32, f64) {
    let mut status = 0;
    // SAFETY: wait4 on our own child's pid, into a zeroed rusage; the Child
    // is dropped without waiting again.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut u) };
    assert_eq!(pid, child.id() as libc::pid_t);
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    (libc::WEXITSTATUS(status), t(u.ru_utime) + t(u.ru_stime))
}

#[test]
fn a_paced_run_keeps_to_the_wall_clock_and_reports_it() {
    // Half speed: 0.2 s simulated take at least 0.4 s of wall time.
    let (s, _) = paced("0.2", Some("0.5"), "rt-half");
    let wall = s["wall_time_s"].as_f64().unwrap();
    assert!(wall >= 0.4 * 0.999, "wall {wall} s");
    assert!(s["realtime_late_steps"].as_u64().is_some(), "{s}");
    let p99 = s["realtime_step_p99_us"].as_f64().unwrap();
    let max_late = s["realtime_max_lateness_ms"].as_f64().unwrap();
    assert!(p99 > 0.0 && max_late >= 0.0, "{s}");
    // Unpaced runs have no such keys.
    let (s, _) = paced("0.05", None, "rt-none");
    assert!(s["realtime_late_steps"].is_null(), "{s}");
}

#[test]
fn a_paced_run_sleeps_through_its_slack() {
    // 0.05 s simulated at a tenth of real time: 0.5 s of wall time, of
    // which the steps need a few milliseconds. A busy-waiting loop would
    // burn a core for the whole 0.5 s.
    let (s, cpu) = paced("0.05", Some("0.1"), "rt-sleep");
    let wall = s["wall_time_s"].as_f64().unwrap();
    assert!(wall >= 0.5 * 0.999, "wall {wall} s");
    assert!(cpu < 0.5 * wall, "CPU {cpu} s over a wall time of {wall} s");
}
