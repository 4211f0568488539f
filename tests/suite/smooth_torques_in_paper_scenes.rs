//! The paper's smooth HOSMC torques (its Figs. 9-11: "no chattering in the
//! control signals") at the haptic rate, with the paper's gains: on
//! paper_sim and paper_experiment as shipped (1 kHz), every slave joint's
//! ripple (median over 1 s windows of the peak-to-peak above 5 Hz) is at
//! most 5 % of its torque RMS, every grasp force ripples by at most
//! 0.05 N, and the errors converge (locked RMS <= 0.15 mm, shape <= 0.02 mm
//! after settle). The torques are also checked with an independent
//! high-pass (the torque minus its centred 0.2 s moving average) on the
//! torques collected in memory. The explicit discretization at the same
//! rate is the 31 Hz limit cycle the implicit one removes.

use crate::common::{crate_path, run_scene};
use coteleop::control::Role;
use coteleop::metrics::Summary;
use coteleop::sim::Simulation;

/// Max ripple ratio over the slave joints that carry torque.
fn worst_ratio(s: &Summary) -> f64 {
    s.slave_torque_ripple_ratio_max
        .expect("slave torques measured")
}

fn check_smooth(scene: &str) {
    let s = run_scene(scene, &[]);
    let mut lines = Vec::new();
    for (robot, joints) in &s.torque_ripple {
        for j in joints {
            lines.push(format!(
                "{robot}.{}: rms {:.3}, ripple p2p {:.2e} ({:.2e} of rms) at {:.1} Hz",
                j.joint,
                j.stats.rms,
                j.stats.ripple_p2p,
                j.stats.ripple_ratio.unwrap_or(0.0),
                j.stats.dominant_hz.unwrap_or(0.0)
            ));
        }
    }
    let msg = format!(
        "{scene}: worst slave ratio {:.2e}, grasp ripple {:.2e} N, locked rms {:.4} mm, shape rms {:.4} mm\n{}",
        worst_ratio(&s),
        s.grasp_force_ripple_p2p_max_n.unwrap(),
        s.locked_error_rms_m.unwrap() * 1e3,
        s.shape_error_rms_m.unwrap() * 1e3,
        lines.join("\n")
    );
    println!("{msg}");
    assert!(worst_ratio(&s) <= 0.05, "{msg}");
    assert!(s.grasp_force_ripple_p2p_max_n.unwrap() <= 0.05, "{msg}");
    assert!(s.locked_error_rms_m.unwrap() <= 0.15e-3, "{msg}");
    assert!(s.shape_error_rms_m.unwrap() <= 0.02e-3, "{msg}");
    assert!(!s.sponge_dropped, "{msg}");
}

#[test]
fn paper_sim_torques_are_smooth() {
    check_smooth("scenes/paper_sim.toml");
}

#[test]
fn paper_experiment_torques_are_smooth() {
    check_smooth("scenes/paper_experiment.toml");
}

#[test]
fn the_explicit_discretization_chatters_at_the_same_rate() {
    let s = run_scene(
        "scenes/paper_sim.toml",
        &[
            "control.hosmc.discretization=\"explicit\"",
            "control.differentiator.discretization=\"explicit\"",
        ],
    );
    let ratio = worst_ratio(&s);
    let hz: Vec<f64> = s.torque_ripple["slave1"]
        .iter()
        .filter_map(|j| j.stats.dominant_hz)
        .collect();
    println!("explicit at 1 kHz: worst ratio {ratio:.2}, slave1 at {hz:?} Hz");
    assert!(ratio > 1.0, "{ratio}");
    assert!(hz.iter().all(|f| (20.0..45.0).contains(f)), "{hz:?}");
}

#[test]
fn an_independent_high_pass_agrees() {
    // The slave torques of paper_sim as the plant applied them, every step.
    let loaded = coteleop::scene::load(&crate_path("scenes/paper_sim.toml"), &[]).unwrap();
    let mut sim = Simulation::from_loaded(&loaded).unwrap();
    let slaves: Vec<usize> = sim
        .model()
        .robots_of(Role::Slave)
        .map(|r| r.id().index())
        .collect();
    let mut series: Vec<Vec<f64>> = Vec::new();
    while !sim.is_finished() {
        sim.step().unwrap();
        let row: Vec<f64> = slaves
            .iter()
            .flat_map(|&i| sim.applied()[i].iter().copied())
            .collect();
        series.resize(row.len(), Vec::new());
        for (s, x) in series.iter_mut().zip(row) {
            s.push(x);
        }
    }
    let dt = sim.data().plant.config.dt_s;
    let (half, settle, window) = (
        (0.1 / dt) as usize,
        (2.0 / dt) as usize,
        (1.0 / dt) as usize,
    );
    for (j, tau) in series.iter().enumerate() {
        // tau minus its centred moving average over 0.2 s: a high-pass
        // whose half-power point is near 2 Hz.
        let prefix: Vec<f64> = std::iter::once(0.0)
            .chain(tau.iter().scan(0.0, |acc, x| {
                *acc += x;
                Some(*acc)
            }))
            .collect();
        let high: Vec<f64> = (settle..tau.len() - half)
            .map(|k| tau[k] - (prefix[k + half + 1] - prefix[k - half]) / (2 * half + 1) as f64)
            .collect();
        let mut p2p: Vec<f64> = high
            .chunks_exact(window)
            .map(|w| {
                let (lo, hi) = w
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
                hi - lo
            })
            .collect();
        p2p.sort_by(f64::total_cmp);
        let median = p2p[p2p.len() / 2];
        let rms =
            (tau[settle..].iter().map(|x| x * x).sum::<f64>() / (tau.len() - settle) as f64).sqrt();
        println!("slave joint {j}: rms {rms:.3} N m, moving-average ripple {median:.2e} N m");
        assert!(median <= 0.05 * rms, "joint {j}: {median} vs rms {rms}");
    }
}
