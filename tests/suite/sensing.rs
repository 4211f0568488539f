//! The sensing and actuation stages: encoder readings sit on the declared
//! steps (revolute by bits, prismatic by length, a tip resolution through
//! each joint's lever), latency delays readings by whole control periods,
//! noise is seeded (the same seed the same numbers, another seed other
//! numbers, on any thread), the force sensor's bias, step and range hold,
//! the actuators' lag is the first-order closed form, a haptic master's
//! force stays within its rating, the observer estimates velocity several
//! times better than the difference of a 20-bit encoder, bad values are refused
//! by key, and the paper's controller meets its smoothness and tracking
//! targets under industrial sensing on paper_sim.

use coteleop::actuation::{ActuatorModel, Actuators};
use coteleop::sensing::force::{ForceSensor, ForceSensorModel};
use coteleop::sim::Simulation;

fn sim(scene: &str, sets: &[&str]) -> Simulation {
    Simulation::from_scene_file(crate::common::crate_path(scene), sets).unwrap()
}

#[test]
fn encoder_readings_sit_on_the_declared_steps() {
    for (scene, sets) in [
        (
            "scenes/paper_sim.toml",
            vec!["sensors.encoder_bits=12", "sensors.velocity=\"difference\""],
        ),
        (
            "scenes/paper_experiment.toml",
            vec![
                "sensors.encoder_counts_per_rev=10000",
                "sensors.encoder_resolution_m=1e-4",
                "sensors.velocity=\"lowpass\"",
            ],
        ),
    ] {
        let mut all = sets.clone();
        all.push("sim.duration_s=1");
        let mut s = sim(scene, &all);
        let mut checked = 0;
        while !s.is_finished() {
            s.step().unwrap();
            for (r, d) in s.model().robots.iter().zip(&s.data().robots) {
                for (j, enc) in r.sensors.encoders.iter().enumerate() {
                    let (q, truth) = (d.q[j], d.true_q()[j]);
                    let counts = q / enc.step;
                    assert!(
                        (counts - counts.round()).abs() < 1e-6,
                        "{scene} {} joint {j}: {q} is not a multiple of {}",
                        r.name(),
                        enc.step
                    );
                    assert!((q - truth).abs() <= 0.5 * enc.step + 1e-12);
                    checked += 1;
                }
            }
        }
        let first = &s.model().robots[1].sensors.encoders;
        println!(
            "{scene}: {checked} readings on their steps, e.g. {:?}",
            first
        );
        assert!(checked > 1000);
    }
    // The declared steps themselves: 2 pi / 2^12 rad, 2 pi / 10000 rad,
    // 0.1 mm on the RRPR's prismatic joint.
    let s = sim("scenes/paper_sim.toml", &["sensors.encoder_bits=12"]);
    let step = s.model().robots[0].sensors.encoders[0].step;
    assert!((step - std::f64::consts::TAU / 4096.0).abs() < 1e-15);
    let s = sim(
        "scenes/paper_experiment.toml",
        &[
            "sensors.encoder_counts_per_rev=10000",
            "sensors.encoder_resolution_m=1e-4",
        ],
    );
    let slave = &s.model().robots[s.model().robot_id("slave1").unwrap().index()];
    let steps: Vec<f64> = slave.sensors.encoders.iter().map(|e| e.step).collect();
    assert!(
        (steps[0] - std::f64::consts::TAU / 1e4).abs() < 1e-15,
        "{steps:?}"
    );
    assert_eq!(steps[2], 1e-4, "the insertion joint: {steps:?}");
}

#[test]
fn a_tip_resolution_sets_each_joint_by_its_lever() {
    let s = sim("scenes/paper_sim.toml", &["sensors.profile=\"phantom\""]);
    let master = &s.model().robots[s.model().robot_id("master").unwrap().index()];
    // The lever of each joint at q0, from the model's own Jacobian.
    let mut d = master.model.make_data();
    coteleop::model::kinematics::jacobian(&master.model, &mut d, &master.info.q0).unwrap();
    for (j, enc) in master.sensors.encoders.iter().enumerate() {
        let lever = (0..3)
            .map(|r| d.jacobian[(r, j)].powi(2))
            .sum::<f64>()
            .sqrt();
        println!(
            "master joint {j}: lever {lever:.3} m, step {:.3e} rad",
            enc.step
        );
        assert!((enc.step * lever - 0.055e-3).abs() < 1e-12);
    }
    // The slaves are industrial: 20-bit encoders.
    let slave = &s.model().robots[s.model().robot_id("slave1").unwrap().index()];
    assert!((slave.sensors.encoders[0].step - std::f64::consts::TAU / 1048576.0).abs() < 1e-18);
}

#[test]
fn latency_delays_readings_by_whole_control_periods() {
    let mut s = sim(
        "scenes/paper_sim.toml",
        &[
            "sim.duration_s=0.5",
            "sensors.latency_periods=3",
            "control.rate_hz=500",
        ],
    );
    let slave = s.model().robot_id("slave1").unwrap().index();
    // True q at each control update, and what the controller read.
    let (mut truth, mut read) = (Vec::new(), Vec::new());
    while !s.is_finished() {
        let update = s.data().step.is_multiple_of(2);
        s.step().unwrap();
        if update {
            let d = &s.data().robots[slave];
            truth.push(d.true_q().to_vec());
            read.push(d.q.clone());
        }
    }
    // The first readings hold the first measurement; then three updates late.
    for k in 3..truth.len() {
        assert_eq!(read[k], truth[k - 3], "update {k}");
    }
    assert_eq!(read[1], truth[0]);
    assert_ne!(read[10], truth[10]);
}

/// Every measured joint position of a run with white position noise.
fn noisy_readings(seed: u64) -> Vec<f64> {
    let seed = format!("sim.seed={seed}");
    let mut s = sim(
        "scenes/paper_sim.toml",
        &[
            "sim.duration_s=0.2",
            "sensors.position_noise=1e-5",
            seed.as_str(),
        ],
    );
    let mut out = Vec::new();
    while !s.is_finished() {
        s.step().unwrap();
        for d in &s.data().robots {
            out.extend_from_slice(&d.q);
        }
    }
    out
}

#[test]
fn sensor_noise_is_seeded_and_the_same_on_any_thread() {
    let a = noisy_readings(5);
    let b = std::thread::spawn(|| noisy_readings(5)).join().unwrap();
    assert_eq!(
        a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    let c = noisy_readings(6);
    let differing = a.iter().zip(&c).filter(|(x, y)| x != y).count();
    assert!(differing > a.len() / 2, "{differing} of {}", a.len());
}

#[test]
fn the_force_sensor_has_its_bias_step_range_and_bandwidth() {
    let h = 1e-3;
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
    let read = |model: ForceSensorModel, input: &[f64], steps: usize| {
        let mut s = ForceSensor::new(&model, &[true, true, false], h);
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        let mut out = vec![0.0; 3];
        let mut trace = Vec::new();
        for _ in 0..steps {
            s.sample(input, &mut rng, &mut out);
            trace.push(out.clone());
        }
        trace
    };
    let exact = ForceSensorModel::ideal();
    // Bias on the force axes only, then the step and the range.
    let t = read(
        ForceSensorModel {
            bias_n: 0.05,
            ..exact
        },
        &[1.0, -2.0, 0.3],
        3,
    );
    assert_eq!(t[2], vec![1.05, -1.95, 0.3]);
    let t = read(
        ForceSensorModel {
            resolution_n: 0.1,
            saturation_n: 1.5,
            ..exact
        },
        &[1.234, -2.0, 0.0],
        1,
    );
    assert!(
        (t[0][0] - 1.2).abs() < 1e-12 && t[0][1] == -1.5,
        "{:?}",
        t[0]
    );
    // A first-order bandwidth: after a step the reading closes 63 % of it
    // in 1 / (2 pi f).
    let mut s = ForceSensor::new(
        &ForceSensorModel {
            bandwidth_hz: 20.0,
            ..exact
        },
        &[true],
        h,
    );
    let mut out = [0.0];
    s.sample(&[0.0], &mut rng, &mut out);
    let tau_steps = (1.0 / (2.0 * std::f64::consts::PI * 20.0) / h).round() as usize;
    for _ in 0..tau_steps {
        s.sample(&[1.0], &mut rng, &mut out);
    }
    assert!(
        (out[0] - (1.0 - (-1.0f64).exp())).abs() < 0.02,
        "{}",
        out[0]
    );
    // Noise of 0.02 N reaches the controller through an estimate: its
    // spread is a fraction of the declared noise.
    let t = read(
        ForceSensorModel {
            noise_n: 0.02,
            ..exact
        },
        &[1.0, 0.0, 0.0],
        20_000,
    );
    let tail: Vec<f64> = t[2000..].iter().map(|r| r[0]).collect();
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    let sd = (tail.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / tail.len() as f64).sqrt();
    println!("force estimate under 0.02 N noise: mean {mean:.5} N, sd {sd:.5} N");
    assert!((mean - 1.0).abs() < 0.003 && sd < 0.005, "{mean} {sd}");
}

#[test]
fn the_actuators_lag_is_first_order() {
    let h = 1e-3;
    let model = ActuatorModel {
        bandwidth_hz: 300.0,
        ..ActuatorModel::ideal()
    };
    let mut a = Actuators::new(&model, 1, h);
    let kernels = coteleop::model::RobotModel::from_urdf_file(
        crate::common::crate_path("robots/two_link.urdf"),
        None,
    )
    .unwrap()
    .make_data();
    let mut out = [0.0];
    a.apply(&[0.0], &kernels, &mut out);
    let decay = (-2.0 * std::f64::consts::PI * 300.0 * h).exp();
    for k in 1..=10 {
        a.apply(&[2.0], &kernels, &mut out);
        let expected = 2.0 * (1.0 - decay.powi(k));
        assert!(
            (out[0] - expected).abs() < 1e-12,
            "step {k}: {} vs {expected}",
            out[0]
        );
    }
    // A step of 0.01 N m rounds.
    let mut a = Actuators::new(
        &ActuatorModel {
            resolution: 0.01,
            ..ActuatorModel::ideal()
        },
        1,
        h,
    );
    a.apply(&[0.1234], &kernels, &mut out);
    assert!((out[0] - 0.12).abs() < 1e-12);
}

#[test]
fn a_phantom_master_pushes_with_at_most_its_rated_force() {
    // The rating as published (3.3 N) and one the hand's push exceeds.
    for (limit, set) in [
        (3.3, None),
        (0.03, Some("robots.master.actuators.max_task_force_n=0.03")),
    ] {
        let largest = largest_master_force(set);
        println!(
            "the phantom master's largest task force beyond gravity, rated {limit} N: {largest:.4} N"
        );
        assert!(largest <= limit + 1e-9, "{largest}");
        if limit < 1.0 {
            assert!(largest > 0.99 * limit, "the limit never engaged: {largest}");
        }
    }
}

/// The largest linear force beyond gravity a phantom master's applied
/// torques make at its tip over 3 s of paper_sim.
fn largest_master_force(set: Option<&str>) -> f64 {
    let mut sets = vec!["sim.duration_s=3", "sensors.profile=\"phantom\""];
    sets.extend(set);
    let mut s = sim("scenes/paper_sim.toml", &sets);
    let master = s.model().robot_id("master").unwrap().index();
    let mut largest: f64 = 0.0;
    while !s.is_finished() {
        s.step().unwrap();
        let k = &s.data().robots[master].kernels;
        let tau = &s.applied()[master];
        // The linear force of tau - g at the tip (least squares).
        let n = tau.len();
        let jv = nalgebra::DMatrix::from_fn(3, n, |r, c| k.jacobian[(r, c)]);
        let rhs = nalgebra::DVector::from_fn(n, |i, _| tau[i] - k.gravity[i]);
        let f = (&jv * jv.transpose() + nalgebra::DMatrix::identity(3, 3) * 1e-12)
            .try_inverse()
            .unwrap()
            * (&jv * rhs);
        largest = largest.max(f.norm());
    }
    largest
}

#[test]
fn the_observer_estimates_velocity_better_than_the_difference() {
    let rms = |velocity: &str| {
        let set = format!("sensors.velocity=\"{velocity}\"");
        let s = crate::common::run_scene(
            "scenes/paper_sim.toml",
            &["sim.duration_s=3", "sensors.encoder_bits=20", set.as_str()],
        );
        s.sensing_error["slave1"].qd_rms
    };
    let (difference, lowpass, observer) = (rms("difference"), rms("lowpass"), rms("observer"));
    println!(
        "slave1 velocity error rms, 20-bit encoders at 1 kHz: difference {difference:.2e}, lowpass {lowpass:.2e}, observer {observer:.2e} rad/s"
    );
    assert!(observer < difference / 4.0, "{observer} {difference}");
    assert!(observer < lowpass, "{observer} {lowpass}");
}

#[test]
fn bad_sensor_and_actuator_values_are_refused_by_key() {
    let path = crate::common::crate_path("scenes/paper_sim.toml");
    for (set, key) in [
        ("sensors.position_noise=-1", "sensors.position_noise"),
        ("sensors.encoder_bits=0", "sensors.encoder_bits"),
        ("sensors.encoder_bits=-3", "sensors.encoder_bits"),
        (
            "sensors.encoder_counts_per_rev=0.5",
            "sensors.encoder_counts_per_rev",
        ),
        (
            "sensors.force_bandwidth_hz=600",
            "sensors.force_bandwidth_hz",
        ),
        ("sensors.latency_periods=101", "sensors.latency_periods"),
        ("sensors.profile=\"fancy\"", "sensors.profile"),
        ("sensors.velocity=\"magic\"", "sensors.velocity"),
        ("actuators.bandwidth_hz=1e4", "actuators.bandwidth_hz"),
        (
            "robots.slave1.sensors.force_noise_n=-0.1",
            "robots.slave1.sensors.force_noise_n",
        ),
        (
            "robots.slave2.actuators.resolution=-1",
            "robots.slave2.actuators.resolution",
        ),
    ] {
        let e = match Simulation::from_scene_file(&path, &[set]) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{set} was accepted"),
        };
        assert!(e.contains(key), "{set}: {e}");
    }
    // Both at once name both.
    let e = match Simulation::from_scene_file(
        &path,
        &[
            "sensors.encoder_bits=20",
            "sensors.encoder_counts_per_rev=100",
        ],
    ) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("bits and counts together were accepted"),
    };
    assert!(e.contains("not both"), "{e}");
}

#[test]
fn the_paper_controller_meets_its_targets_under_industrial_sensing() {
    let s = crate::common::run_scene("scenes/paper_sim.toml", &["sensors.profile=\"industrial\""]);
    let ripple = s.slave_torque_ripple_ratio_loaded_max.unwrap();
    let grasp = s.grasp_force_ripple_p2p_max_n.unwrap();
    let (locked, shape) = (s.locked_error_rms_m.unwrap(), s.shape_error_rms_m.unwrap());
    println!(
        "paper_sim, industrial: ripple {ripple:.4} x RMS, grasp ripple {grasp:.4} N, locked {:.1} um, shape {:.1} um, held {} steps",
        locked * 1e6,
        shape * 1e6,
        s.held_steps
    );
    assert_eq!(s.sensors_profile, "industrial");
    assert!(ripple <= 0.05, "{ripple}");
    assert!(grasp <= 0.05, "{grasp}");
    assert!(locked <= 30e-6 && shape <= 30e-6, "{locked} {shape}");
    assert!(!s.sponge_dropped && s.held_steps > 19_000, "{s:?}");
    // The measured-minus-true errors are reported per robot.
    let e = &s.sensing_error["slave1"];
    assert!(
        e.q_rms > 0.0 && e.q_rms < 1e-5 && e.force_rms_n > 0.0,
        "{e:?}"
    );
    // paper_experiment holds its grasp and its tracking targets too; its
    // light yaw joints ripple (docs/sensing.md).
    let s = crate::common::run_scene(
        "scenes/paper_experiment.toml",
        &["sensors.profile=\"industrial\""],
    );
    let (locked, shape) = (s.locked_error_rms_m.unwrap(), s.shape_error_rms_m.unwrap());
    println!(
        "paper_experiment, industrial: ripple {:.4} x RMS, grasp ripple {:.4} N, locked {:.1} um, shape {:.1} um",
        s.slave_torque_ripple_ratio_loaded_max.unwrap(),
        s.grasp_force_ripple_p2p_max_n.unwrap(),
        locked * 1e6,
        shape * 1e6
    );
    assert!(locked <= 30e-6 && shape <= 30e-6, "{locked} {shape}");
    assert!(s.grasp_force_ripple_p2p_max_n.unwrap() <= 0.05);
    assert!(!s.sponge_dropped);
}
