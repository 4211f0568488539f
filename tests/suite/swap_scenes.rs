//! The shipped swap scenes: a 6-DOF (UR-like) and a redundant 7-DOF
//! (Panda-like) pair of slaves, placed by `ee_start` alone, grasp and hold
//! the sponge under the paper's delays and uncertainty, track the master,
//! keep their tools' orientation, stay within their effort limits. Pads
//! face the approach axis; contact links count as pads.

use crate::common::{crate_path, run_scene};
use nalgebra::Vector3;

/// (scene, the largest tool turn allowed over the run, deg)
const SCENES: [(&str, f64); 2] = [
    ("scenes/swap_ur_like.toml", 8.0),
    ("scenes/swap_7dof.toml", 3.0),
];

#[test]
fn each_swap_scene_grasps_holds_and_keeps_its_tools_orientation() {
    for (scene, max_turn_deg) in SCENES {
        let s = run_scene(scene, &[]);
        let msg = format!(
            "{scene}: dropped {}, held {} steps, locked rms {:.4} mm, shape rms {:.4} mm, master rms {:.3} mm, turn {:?} deg, clamped {:?}",
            s.sponge_dropped,
            s.held_steps,
            s.locked_error_rms_m.unwrap() * 1e3,
            s.shape_error_rms_m.unwrap() * 1e3,
            s.master_error_rms_m.unwrap() * 1e3,
            s.ee_rotation_drift_max_deg,
            s.clamped_steps
        );
        println!("{msg}");
        assert!(!s.sponge_dropped && s.held_steps > 19_000, "{msg}");
        assert!(s.grasp_force_min_n > 0.5, "{msg}");
        assert!(s.locked_error_rms_m.unwrap() < 5e-5, "{msg}");
        assert!(s.shape_error_rms_m.unwrap() < 5e-5, "{msg}");
        assert!(s.master_error_rms_m.unwrap() < 1e-2, "{msg}");
        for slave in ["slave1", "slave2"] {
            let turn = s.ee_rotation_drift_max_deg[slave];
            assert!(turn < max_turn_deg, "{slave} turned {turn} deg: {msg}");
            assert_eq!(s.clamped_steps[slave], 0, "{msg}");
            let ik = &s.ee_start[slave];
            assert!(
                ik.position_residual_m < 1e-6 && ik.condition_number < 100.0,
                "{ik:?}"
            );
        }
    }
}

#[test]
fn a_pad_faces_the_approach_axis_and_contact_links_count_as_pads() {
    let loaded = coteleop::scene::load(&crate_path("scenes/swap_ur_like.toml"), &[]).unwrap();
    let model = coteleop::scene::compile(&loaded).unwrap();
    let slave = model.robots.iter().find(|r| r.name() == "slave1").unwrap();
    // The pad's thickness (its box x) along tool0's z, the approach axis.
    let (size, pose) = slave.extra_pad.unwrap();
    assert_eq!(size, Vector3::new(0.02, 0.08, 0.08));
    assert!((pose.rotation * Vector3::x() - Vector3::z()).norm() < 1e-12);
    // At the start the pad's face is square to the sponge's: its normal in
    // the world is the approach direction -u.
    let mut d = slave.info.model.make_data();
    coteleop::model::kinematics::forward_kinematics(&slave.info.model, &mut d, &slave.info.q0)
        .unwrap();
    let normal = d.world_from_ee.rotation * (pose.rotation * Vector3::x());
    let u = Vector3::new(0.894427, 0.447214, 0.0);
    assert!((normal + u).norm() < 1e-5, "{normal:?}");
    // An explicit facing, and a contact link.
    let loaded = coteleop::scene::load(
        &crate_path("scenes/swap_ur_like.toml"),
        &[
            "robots.slave1.pad.facing=\"-y\"".to_string(),
            "robots.slave1.contact_links=[\"wrist_3_link\"]".to_string(),
        ],
    )
    .unwrap();
    let model = coteleop::scene::compile(&loaded).unwrap();
    let slave = model.robots.iter().find(|r| r.name() == "slave1").unwrap();
    let (_, pose) = slave.extra_pad.unwrap();
    assert!((pose.rotation * Vector3::x() + Vector3::y()).norm() < 1e-12);
    let wrist = slave.model.link_index("wrist_3_link").unwrap();
    assert!(slave.shapes.is_pad(wrist) && slave.shapes.is_pad(slave.model.ee_link));
    assert!(
        !slave
            .shapes
            .is_pad(slave.model.link_index("forearm_link").unwrap())
    );
    // Mistakes name the key and the fix.
    for (set, says) in [
        (
            "robots.slave1.contact_links=[\"finger\"]",
            "'finger' is not a link",
        ),
        (
            "robots.slave1.pad.facing=\"w\"",
            "give x, y, z, -x, -y or -z",
        ),
    ] {
        let err =
            coteleop::scene::load(&crate_path("scenes/swap_ur_like.toml"), &[set.to_string()])
                .map_err(|e| e.to_string())
                .and_then(|l| {
                    coteleop::scene::compile(&l)
                        .map(|_| ())
                        .map_err(|e| e.to_string())
                })
                .unwrap_err();
        assert!(
            err.contains("robots.slave1") && err.contains(says),
            "{set}: {err}"
        );
    }
}
