//! The classic schemes beside the paper's controller, checked against
//! their theory through the channel energy (the passivity observer's
//! number): P+d (Nuño, Basañez, Ortega and Spong 2009) is passive under
//! 4 B_m B_L > (Tbar_f^2 + Tbar_b^2) K^2, holds the grasp, and breaks where
//! the condition fails; wave variables are passive under time-varying
//! delay with the sqrt(1 - dT/dt) gain (Lozano, Chopra and Spong 2002) and
//! generate energy without it; TDPA (Ryu, Artigas and Preusche 2010) keeps
//! a coupling passive that diverges without its passivity controller.

use crate::common::crate_path;
use coteleop::session::{RunError, RunOptions};
use coteleop::sim::Simulation;

/// paper_sim under control kind `kind` with `sets`; the summary, whether
/// the run ended or diverged.
fn run_kind(kind: &str, sets: &[&str]) -> coteleop::metrics::Summary {
    let chosen = format!("control.kind=\"{kind}\"");
    let mut all = vec![chosen.as_str()];
    all.extend_from_slice(sets);
    let mut sim = Simulation::from_scene_file(crate_path("scenes/paper_sim.toml"), &all).unwrap();
    match coteleop::session::run(&mut sim, &RunOptions::default()) {
        Ok(out) => out.summary,
        Err(RunError::Diverged { summary, .. }) => *summary,
        Err(e) => panic!("{e}"),
    }
}

fn p_plus_d(sets: &[&str]) -> coteleop::metrics::Summary {
    run_kind("p_plus_d", sets)
}

/// The jitter-and-loss channel: delays in [0.2, 0.3] s, 10 % of the
/// packets lost, both ways.
const JITTER_AND_LOSS: [&str; 2] = [
    "channel.forward={model=\"jitter\", base_s=0.2, jitter_s=0.1, correlation_s=0.5, loss=0.1}",
    "channel.backward={model=\"jitter\", base_s=0.2, jitter_s=0.1, correlation_s=0.5, loss=0.1, seed=7}",
];

#[test]
fn p_plus_d_is_passive_and_holds_the_grasp_under_its_condition() {
    // The defaults (K = 400 N/m, B_m = 40, B_L = 400 N s/m) meet the
    // condition for eq. 63's delays (Tbar 0.3 and 0.25 s): 16000 > 6100.
    for (name, sets) in [
        ("eq. 63 delays", &[][..]),
        ("jitter, 10 % loss", &JITTER_AND_LOSS[..]),
    ] {
        let s = p_plus_d(sets);
        let e_max = s.channel_energy_max_j.unwrap();
        assert!(
            e_max < 5e-3,
            "{name}: the channel generated {e_max} J at its worst"
        );
        assert!(!s.sponge_dropped, "{name}");
        assert!(s.held_steps > 15_000, "{name}: held {} steps", s.held_steps);
        assert!(
            s.locked_error_rms_m.unwrap() < 2e-3,
            "{name}: {:?}",
            s.locked_error_rms_m
        );
    }
}

#[test]
fn p_plus_d_breaks_below_its_damping_bound() {
    // B_m B_L = 160, far below the 6100 the condition asks for: the
    // channel generates energy and the loop diverges: the condition is
    // sufficient, and here it is also needed.
    let s = p_plus_d(&[
        "control.p_plus_d.b_m=4",
        "control.p_plus_d.b_l=40",
        "control.p_plus_d.enforce_delay_condition=false",
    ]);
    let e_max = s.channel_energy_max_j.unwrap();
    assert!(e_max > 1.0, "the channel generated only {e_max} J");
    assert!(s.sponge_dropped);
}

#[test]
fn p_plus_d_refuses_gains_the_delays_break() {
    // A constant 0.5 s both ways needs B_m B_L > 0.125 K^2 = 20000 with
    // K = 400: the defaults' 16000 are refused, naming the bound.
    let err = Simulation::from_scene_file(
        crate_path("scenes/paper_sim.toml"),
        &[
            "control.kind=\"p_plus_d\"",
            "channel.forward={model=\"constant\", delay_s=0.5}",
            "channel.backward={model=\"constant\", delay_s=0.5}",
        ],
    )
    .err()
    .expect("refused")
    .to_string();
    assert!(
        err.contains("control.p_plus_d.b_l")
            && err.contains("4 B_m B_L > (Tbar_f^2 + Tbar_b^2) K^2")
            && err.contains("B_m B_L = 16000 is below 20000"),
        "{err}"
    );
    assert_eq!(
        coteleop::scene::kinds::p_plus_d_damping_shortfall(400.0, 40.0, 400.0, 0.5, 0.5),
        Some(20000.0)
    );
    assert_eq!(
        coteleop::scene::kinds::p_plus_d_damping_shortfall(400.0, 40.0, 400.0, 0.3, 0.25),
        None
    );
}

/// paper_sim under wave variables without gravity (the scheme reflects
/// every unmodelled weight to the operator, whom paper_sim's hand does not
/// resist), delays 0.2 + 0.15 sin t each way (|dT/dt| up to 0.15).
fn wave(rate_gain: bool) -> coteleop::metrics::Summary {
    let gain = format!("control.wave.rate_gain={rate_gain}");
    run_kind(
        "wave",
        &[
            gain.as_str(),
            "sim.gravity=[0.0, 0.0, 0.0]",
            "channel.forward={model=\"sinusoid\", amplitude_s=0.15, omega_rad_s=1.0, offset_s=0.2}",
            "channel.backward={model=\"sinusoid\", amplitude_s=0.15, omega_rad_s=1.0, offset_s=0.2, phase_rad=1.0}",
        ],
    )
}

#[test]
fn waves_with_the_rate_gain_never_generate_energy_and_without_it_do() {
    // With sqrt(1 - dT/dt) on every received wave the channel only stores
    // and dissipates: its energy never rises above zero.
    let passive = wave(true);
    assert!(
        passive.channel_energy_max_j.unwrap() <= 1e-9,
        "{:?}",
        passive.channel_energy_max_j
    );
    assert!(!passive.sponge_dropped);
    assert!(passive.locked_error_rms_m.unwrap() < 1e-3);
    // Jitter with 10 % loss (a lost wave sample is held): none generated.
    let mut lossy = vec!["control.wave.rate_gain=true", "sim.gravity=[0.0, 0.0, 0.0]"];
    lossy.extend_from_slice(&JITTER_AND_LOSS);
    let s = run_kind("wave", &lossy);
    assert!(
        s.channel_energy_max_j.unwrap() <= 1e-9,
        "{:?}",
        s.channel_energy_max_j
    );
    assert!(!s.sponge_dropped);
    // Without the gain a shrinking delay compresses the waves in time and
    // the channel hands out more energy than it was given.
    let plain = wave(false);
    let e = plain.channel_energy_max_j.unwrap();
    assert!(e > 5e-3, "the plain scheme generated only {e} J");
}

fn tdpa(sets: &[&str]) -> coteleop::metrics::Summary {
    run_kind("tdpa", sets)
}

/// Damping far too low for plain position-position coupling under the
/// paper's delays.
const LOW_DAMPING: [&str; 2] = ["control.tdpa.b_m=0.5", "control.tdpa.b_l=4"];

#[test]
fn tdpa_keeps_the_channel_passive_where_the_plain_coupling_diverges() {
    let mut jitter: Vec<&str> = LOW_DAMPING.to_vec();
    jitter.extend_from_slice(&JITTER_AND_LOSS);
    for (name, sets) in [
        ("default gains, eq. 63 delays", Vec::new()),
        ("low damping, eq. 63 delays", LOW_DAMPING.to_vec()),
        ("low damping, jitter, 10 % loss", jitter),
    ] {
        let s = tdpa(&sets);
        let e = s.channel_energy_max_j.unwrap();
        assert!(e <= 1e-9, "{name}: the channel generated {e} J");
        assert!(!s.sponge_dropped, "{name}");
        assert!(s.held_steps > 15_000, "{name}: held {}", s.held_steps);
    }
    // The same coupling with the passivity controller out of the way (an
    // energy allowance no run reaches) generates tens of joules and drops
    // the sponge.
    let mut plain = LOW_DAMPING.to_vec();
    plain.push("control.tdpa.energy_threshold_j=1e9");
    let s = tdpa(&plain);
    assert!(
        s.channel_energy_max_j.unwrap() > 1.0,
        "{:?}",
        s.channel_energy_max_j
    );
    assert!(s.sponge_dropped);
}

#[test]
fn tdpa_without_its_passivity_controller_is_p_plus_d() {
    // Two implementations of one law: TDPA's coupling with the controller
    // never acting, and the P+d kind with the same gains.
    let t = tdpa(&[
        "control.tdpa.b_m=4",
        "control.tdpa.b_l=40",
        "control.tdpa.energy_threshold_j=1e9",
        "sim.duration_s=5",
    ]);
    let p = p_plus_d(&[
        "control.p_plus_d.b_m=4",
        "control.p_plus_d.b_l=40",
        "control.p_plus_d.enforce_delay_condition=false",
        "sim.duration_s=5",
    ]);
    // Equal to rounding: the forces are summed in another order.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (a.abs() + b.abs()).max(1e-12);
    for (name, a, b) in [
        (
            "channel energy",
            t.channel_energy_final_j,
            p.channel_energy_final_j,
        ),
        ("locked error", t.locked_error_rms_m, p.locked_error_rms_m),
        ("master error", t.master_error_rms_m, p.master_error_rms_m),
        ("shape error", t.shape_error_rms_m, p.shape_error_rms_m),
    ] {
        let (a, b) = (a.unwrap(), b.unwrap());
        assert!(close(a, b), "{name}: tdpa {a} vs p_plus_d {b}");
    }
    for (a, b) in t
        .sponge_centroid_final_m
        .iter()
        .zip(&p.sponge_centroid_final_m)
    {
        assert!(close(*a, *b), "sponge centroid: {a} vs {b}");
    }
}

#[test]
fn the_wall_is_felt_through_the_passive_schemes_and_only_counted_where_it_is() {
    let run = |scene: &str, kind: &str| {
        let set = format!("control.kind=\"{kind}\"");
        let mut sim = Simulation::from_scene_file(crate_path(scene), &[set.as_str()]).unwrap();
        coteleop::session::run(&mut sim, &RunOptions::default())
            .unwrap()
            .summary
    };
    // contact_wall: the sponge pressed on the fixed wall for seconds; under
    // TDPA the environment's force on the locked system balances the hand's
    // push to within 10 % on average (F_L = -F_h is transparency).
    let s = run("scenes/contact_wall.toml", "tdpa");
    assert!(!s.sponge_dropped);
    assert!(
        s.contact_steps > 4000,
        "{} steps in contact",
        s.contact_steps
    );
    let ratio = s.force_ratio_mean.unwrap();
    assert!((0.9..1.1).contains(&ratio), "|F_L| / |F_h| = {ratio}");
    assert!(s.force_tracking_rms_n.unwrap() < 1.0);
    // paper_experiment's sponge rests on a free pedestal and touches no
    // fixed object: no contact, no force tracking.
    let s = run("scenes/paper_experiment.toml", "hosmc");
    assert_eq!(s.contact_steps, 0);
    assert_eq!(s.force_tracking_rms_n, None);
}

#[test]
fn waves_hold_the_grasp_on_paper_sim_when_the_hand_holds_what_they_reflect() {
    // Under eq. 63 delays, with gravity, the slaves' weight error reaches
    // the operator: a hand with 20 N/m of stiffness (paper_sim's own is a
    // damper only) carries it, and the grasp holds, the channel passive.
    let s = run_kind("wave", &["operator.stiffness_n_per_m=[20.0, 20.0]"]);
    assert!(!s.sponge_dropped);
    assert!(s.held_steps > 15_000, "held {}", s.held_steps);
    assert!(s.channel_energy_max_j.unwrap() <= 1e-9);
    assert!(s.locked_error_rms_m.unwrap() < 3e-3);
}
