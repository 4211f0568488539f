//! Bad teleoperation settings (delays that break |dT/dt| < 1 or T >= 0,
//! wrong gain or set-point lengths, impossible uncertainty, mismatched task
//! axes, a wrong number of masters) are refused before the run with exit
//! code 2, naming the scene file and the field, and leave no recording.

use crate::common::{coteleop, crate_path, temp_dir};

fn refused(set: &str, field: &str, hint: &str) {
    let dir = temp_dir(&format!("teleop-err-{}", field.replace('.', "_")));
    let rrd = dir.join("out.rrd");
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", "0.1", "--rrd"])
        .arg(&rrd)
        .args(["--set", set])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "--set {set}: {err}");
    assert!(
        err.contains("paper_sim.toml"),
        "--set {set}: names the file: {err}"
    );
    assert!(err.contains(field), "--set {set}: names {field}: {err}");
    assert!(err.contains(hint), "--set {set}: says '{hint}': {err}");
    assert!(
        !rrd.exists() && !dir.join("out.rrd.partial").exists(),
        "no recording"
    );
}

#[test]
fn delays_that_break_the_theory_are_refused() {
    refused(
        "channel.forward={model=\"sinusoid\",amplitude_s=0.5,omega_rad_s=3.0,offset_s=0.6}",
        "channel.forward",
        "below 1",
    );
    refused(
        "channel.backward={model=\"sinusoid\",amplitude_s=0.2,omega_rad_s=1.0,offset_s=0.1}",
        "channel.backward",
        "never be negative",
    );
    refused(
        "channel.forward={model=\"constant\",delay_s=-0.1}",
        "channel.forward",
        "negative",
    );
    refused(
        "control.master.delay_rate_bound=1.5",
        "control.master.delay_rate_bound",
        "[0, 1)",
    );
}

#[test]
fn wrong_lengths_and_values_are_refused() {
    refused(
        "control.cooperative.x_s_desired=[0.0]",
        "control.cooperative.x_s_desired",
        "needs 2",
    );
    refused(
        "control.hosmc.k_l=[1.0,2.0,3.0]",
        "control.hosmc.k_l",
        "one per axis",
    );
    refused(
        "control.cooperative.lambda_s=[0.0]",
        "control.cooperative.lambda_s",
        "positive",
    );
    refused("operator.damping_n_s_per_m=[1.0]", "operator", "2 values");
    refused("uncertainty.fraction=1.5", "uncertainty.fraction", "[0, 1)");
    refused(
        "uncertainty.robots=[\"nobody\"]",
        "uncertainty.robots",
        "nobody",
    );
}

#[test]
fn wrong_robots_for_the_loop_are_refused() {
    refused(
        "robots.slave2.role=\"master\"",
        "control.kind",
        "exactly one master",
    );
    refused(
        "robots.slave2.task_axes=\"x\"",
        "robots.slave2.task_axes",
        "share the task axes",
    );
    refused(
        "control.targets.slave1={space=\"task\",waypoints=[[0.0,0.0,0.6]]}",
        "control.targets.slave1",
        "after the master",
    );
}

#[test]
fn bad_rates_discretizations_and_ripple_settings_are_refused() {
    refused("control.rate_hz=300", "control.rate_hz", "whole number");
    refused("control.rate_hz=2000", "control.rate_hz", "whole number");
    refused("control.rate_hz=0", "control.rate_hz", "> 0");
    refused("control.rate_hz=0.01", "control.rate_hz", "less than once");
    refused(
        "control.hosmc.discretization=\"boundary_layer\"",
        "control.hosmc.boundary_layer_m_s2",
        "needs the layer's width",
    );
    refused(
        "control.hosmc.boundary_layer_m_s2=20",
        "control.hosmc.boundary_layer_m_s2",
        "boundary_layer",
    );
    refused(
        "control.hosmc.discretization=\"midpoint\"",
        "control.hosmc.discretization",
        "implicit",
    );
    refused(
        "metrics.ripple_cutoff_hz=600",
        "metrics.ripple_cutoff_hz",
        "Nyquist",
    );
    refused(
        "metrics.ripple_window_s=0.1",
        "metrics.ripple_window_s",
        "two periods",
    );
}
