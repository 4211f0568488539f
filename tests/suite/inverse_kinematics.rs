//! Inverse kinematics: forward kinematics of the solution reaches random
//! reachable targets (positions, and approach directions on the 6- and
//! 7-DOF arms) to 1e-6 m, inside the joint limits; unreachable targets are
//! an error giving the miss; the same target gives the same q, bit for bit.

use crate::common::crate_path;
use coteleop::model::ik::{IkError, IkOptions, IkTarget, solve};
use coteleop::model::{RobotModel, kinematics};
use nalgebra::Vector3;
use proptest::prelude::*;

fn robot(path: &str) -> RobotModel {
    RobotModel::from_urdf_file(crate_path(path), None).unwrap()
}

/// The end-effector pose at `q`.
fn pose(model: &RobotModel, q: &[f64]) -> nalgebra::Isometry3<f64> {
    let mut d = model.make_data();
    kinematics::forward_kinematics(model, &mut d, q).unwrap();
    d.world_from_ee
}

/// A posture well inside the limits from unit samples `u`.
fn inside(model: &RobotModel, u: &[f64]) -> Vec<f64> {
    model
        .joints
        .iter()
        .zip(u)
        .map(|(j, &u)| {
            let (l, h) = (j.limits.lower.max(-3.0), j.limits.upper.min(3.0));
            l + (0.1 + 0.8 * u) * (h - l)
        })
        .collect()
}

fn within_limits(model: &RobotModel, q: &[f64]) -> bool {
    model
        .joints
        .iter()
        .zip(q)
        .all(|(j, &q)| q >= j.limits.lower && q <= j.limits.upper)
}

const ARMS: [&str; 4] = [
    "robots/two_link.urdf",
    "robots/rrpr.urdf",
    "robots/ur_like.urdf",
    "robots/seven_dof.urdf",
];

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 48,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x1c),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_reachable_position_is_reached_inside_the_limits(
        arm in 0..ARMS.len(),
        u in proptest::collection::vec(0.0..1.0f64, 7),
    ) {
        let model = robot(ARMS[arm]);
        let q_true = inside(&model, &u[..model.dof()]);
        let target = IkTarget {
            position_m: pose(&model, &q_true).translation.vector,
            approach: None,
            up: None,
        };
        let s = solve(&model, &target, &IkOptions::default())
            .map_err(|e| TestCaseError::fail(format!("{}: {e}", ARMS[arm])))?;
        let reached = pose(&model, &s.q).translation.vector;
        prop_assert!((reached - target.position_m).norm() < 1e-6, "{}: {:?}", ARMS[arm], s);
        prop_assert!(within_limits(&model, &s.q), "{}: {:?}", ARMS[arm], s.q);
    }

    #[test]
    fn a_reachable_position_and_approach_are_reached(
        arm in 2..ARMS.len(),
        u in proptest::collection::vec(0.0..1.0f64, 7),
    ) {
        let model = robot(ARMS[arm]);
        let q_true = inside(&model, &u[..model.dof()]);
        let p = pose(&model, &q_true);
        let z = p.rotation * Vector3::z();
        let target = IkTarget {
            position_m: p.translation.vector,
            approach: Some((Vector3::z(), z)),
            up: None,
        };
        let s = solve(&model, &target, &IkOptions::default())
            .map_err(|e| TestCaseError::fail(format!("{}: {e}", ARMS[arm])))?;
        let got = pose(&model, &s.q);
        prop_assert!((got.translation.vector - target.position_m).norm() < 1e-6);
        prop_assert!((got.rotation * Vector3::z()).dot(&z) > 1.0 - 1e-9, "{:?}", s);
        prop_assert!(within_limits(&model, &s.q));
    }
}

#[test]
fn an_unreachable_target_says_by_how_much_it_is_missed() {
    let model = robot("robots/ur_like.urdf");
    let target = IkTarget {
        position_m: Vector3::new(5.0, 0.0, 0.5),
        approach: None,
        up: None,
    };
    let e = solve(&model, &target, &IkOptions::default()).unwrap_err();
    let IkError::Unreachable {
        position_residual_m,
        ..
    } = &e
    else {
        panic!("{e}")
    };
    // The arm reaches about 1 m: the miss is the rest.
    assert!(
        *position_residual_m > 3.0 && *position_residual_m < 4.5,
        "{e}"
    );
    assert!(
        e.to_string().contains("mm") && e.to_string().contains("move the base"),
        "{e}"
    );
}

/// A target above the arm's reach: the message says to raise the base (not
/// to move it closer), by how much, and prints q rounded.
#[test]
fn a_target_too_high_says_raise_the_base() {
    let model = robot("robots/ur_like.urdf");
    let target = IkTarget {
        position_m: Vector3::new(0.1, 0.0, 4.0),
        approach: None,
        up: None,
    };
    let e = solve(&model, &target, &IkOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("raise the base"), "{e}");
    assert!(e.contains("mm from the target"), "{e}");
    // q to 4 decimals: no long float in the message.
    let q = e.split("q = [").nth(1).unwrap().split(']').next().unwrap();
    for v in q.split(", ") {
        let decimals = v.split('.').nth(1).map_or(0, str::len);
        assert!(decimals <= 4, "{v} in {e}");
    }
}

#[test]
fn the_solution_is_deterministic_and_follows_the_hint() {
    let model = robot("robots/seven_dof.urdf");
    let q_true = inside(&model, &[0.3, 0.6, 0.4, 0.5, 0.7, 0.2, 0.6]);
    let p = pose(&model, &q_true);
    let target = IkTarget {
        position_m: p.translation.vector,
        approach: Some((Vector3::z(), p.rotation * Vector3::z())),
        up: None,
    };
    let a = solve(&model, &target, &IkOptions::default()).unwrap();
    let b = solve(&model, &target, &IkOptions::default()).unwrap();
    assert_eq!(a, b);
    // With the true posture as the hint, the redundant arm lands there.
    let hinted = solve(
        &model,
        &target,
        &IkOptions {
            q_hint: Some(q_true.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    let d: f64 = hinted
        .q
        .iter()
        .zip(&q_true)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(d < 0.05, "{d}: {:?} vs {q_true:?}", hinted.q);
}

/// paper_sim's slave1 end effector at its shipped q0, world frame.
fn paper_sim_slave1() -> (Vec<f64>, Vector3<f64>) {
    let loaded = coteleop::scene::load(&crate_path("scenes/paper_sim.toml"), &[]).unwrap();
    let model = coteleop::scene::compile(&loaded).unwrap();
    let r = model.robots.iter().find(|r| r.name() == "slave1").unwrap();
    (
        r.info.q0.clone(),
        pose(&r.info.model, &r.info.q0).translation.vector,
    )
}

#[test]
fn a_scene_robot_placed_by_its_end_effector_starts_where_asked() {
    let (q0, p) = paper_sim_slave1();
    let dir = crate::common::temp_dir("ik-scene");
    let summary = dir.join("s.json");
    let out = crate::common::coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", "0.05", "--no-record", "--summary"])
        .arg(&summary)
        .args(["--set", "robots.slave1.q0="])
        .args([
            "--set",
            &format!(
                "robots.slave1.ee_start={{ xyz = [{}, {}, {}] }}",
                p.x, p.y, p.z
            ),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("ee_start           robot 'slave1': q0 = ["),
        "{stdout}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let q: Vec<f64> = s["ee_start"]["slave1"]["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    // The two-link's elbow-up and elbow-down postures both reach p; the
    // solver keeps the one nearer mid-range. Either reaches p exactly.
    let loaded = coteleop::scene::load(
        &crate_path("scenes/paper_sim.toml"),
        &[
            "robots.slave1.q0=".to_string(),
            format!(
                "robots.slave1.ee_start={{ xyz = [{}, {}, {}] }}",
                p.x, p.y, p.z
            ),
        ],
    )
    .unwrap();
    let compiled = coteleop::scene::compile(&loaded).unwrap();
    let r = compiled
        .robots
        .iter()
        .find(|r| r.name() == "slave1")
        .unwrap();
    assert_eq!(
        r.info.q0, q,
        "the summary reports the q0 the run started from"
    );
    assert!((pose(&r.info.model, &q).translation.vector - p).norm() < 1e-6);
    let same_branch = q.iter().zip(&q0).all(|(a, b)| (a - b).abs() < 1e-6);
    let mirrored = (q[1] + q0[1]).abs() < 1e-6;
    assert!(same_branch || mirrored, "{q:?} vs {q0:?}");
}

#[test]
fn scene_ee_start_mistakes_name_the_robot_and_the_fix() {
    let (_, p) = paper_sim_slave1();
    let ee = |x: f64| format!("robots.slave1.ee_start={{ xyz = [{x}, {}, {}] }}", p.y, p.z);
    for (sets, says) in [
        (vec![ee(p.x)], "give q0 or ee_start, not both"),
        (
            vec!["robots.slave1.q0=".into(), ee(p.x + 5.0)],
            "move the base",
        ),
        (vec!["robots.slave1.q0=".into(), ee(p.x + 5.0)], "mm"),
        (
            vec![
                "robots.slave1.q0=".into(),
                format!(
                    "robots.slave1.ee_start={{ xyz = [{}, {}, {}], approach_axis = \"w\" }}",
                    p.x, p.y, p.z
                ),
            ],
            "give x, y, z, -x, -y or -z",
        ),
        (
            vec!["robots.slave1.q_hint=[0.1, 0.2]".into()],
            "only with ee_start",
        ),
    ] {
        let err = match coteleop::scene::load(&crate_path("scenes/paper_sim.toml"), &sets) {
            Ok(l) => coteleop::scene::compile(&l).err().map(|e| e.to_string()),
            Err(e) => Some(e.to_string()),
        }
        .unwrap_or_else(|| panic!("{sets:?} was accepted"));
        assert!(
            err.contains("robots.slave1") && err.contains(says),
            "{sets:?}: {err}"
        );
    }
}
