//! Swapping the slaves' arms through `--set`: the RRPR (mounted vertically)
//! and a 3-DOF planar fixture (redundant on the xz task) replace paper_sim's
//! two-link slaves, run, hold the grasp and track the delayed master. (A
//! missing or malformed URDF in a swap naming the robot and the file is
//! pinned in scene_errors.rs.)

use crate::common::{crate_path, run_scene};

fn path(rel: &str) -> String {
    format!("\"{}\"", crate_path(rel).display())
}

fn assert_holds_and_tracks(what: &str, s: &coteleop::metrics::Summary) {
    let msg = format!(
        "{what}: dropped {}, held {} steps, locked rms {:.3} mm, shape rms {:.3} mm, master rms {:.3} mm, clamped {:?}",
        s.sponge_dropped,
        s.held_steps,
        s.locked_error_rms_m.unwrap() * 1e3,
        s.shape_error_rms_m.unwrap() * 1e3,
        s.master_error_rms_m.unwrap() * 1e3,
        s.clamped_steps
    );
    println!("{msg}");
    assert!(!s.sponge_dropped && s.held_steps > 9000, "{msg}");
    assert!(s.locked_error_rms_m.unwrap() < 5e-3, "{msg}");
    assert!(s.shape_error_rms_m.unwrap() < 2e-3, "{msg}");
    assert!(s.master_error_rms_m.unwrap() < 2e-2, "{msg}");
}

#[test]
fn planar_3dof_slaves() {
    // Same tips as the two-link's q0 with the last link horizontal:
    // q = IK of (1.0218, -0.699) for links 0.6, 0.6, 0.3.
    let q0 = "[-1.3477818707857194,1.1568592548421865,0.19092261594353288]";
    let urdf = path("tests/fixtures/planar_3dof.urdf");
    let sets: Vec<String> = ["slave1", "slave2"]
        .iter()
        .flat_map(|r| {
            [
                format!("robots.{r}.urdf={urdf}"),
                format!("robots.{r}.q0={q0}"),
            ]
        })
        .chain(["sim.duration_s=10.0".to_string()])
        .collect();
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    assert_holds_and_tracks("planar 3-DOF", &run_scene("scenes/paper_sim.toml", &sets));
}

#[test]
fn rrpr_slaves() {
    // The RRPR's shaft vertical: base x along -z (slave1, above) or +z
    // (slave2, below), yaw axis along -y so yaw and insertion move the tip
    // in the x-z plane; the 12 x 12 cm pads sit 9 cm along the shaft so the
    // faces are 10 cm from the tips, as the trays of the two-link are.
    let urdf = path("robots/rrpr.urdf");
    let mut sets = vec!["sim.duration_s=10.0".to_string()];
    for (r, xyz, rpy) in [
        (
            "slave1",
            "[0.0,0.2,1.48]",
            "[0.0,1.5707963267948966,-1.5707963267948966]",
        ),
        (
            "slave2",
            "[0.0,0.2,0.05]",
            "[0.0,-1.5707963267948966,1.5707963267948966]",
        ),
    ] {
        sets.extend([
            format!("robots.{r}.urdf={urdf}"),
            format!("robots.{r}.ee_link=\"tool_tip\""),
            format!("robots.{r}.base_xyz={xyz}"),
            format!("robots.{r}.base_rpy={rpy}"),
            format!("robots.{r}.q0=[0.0,0.0,0.07,0.0]"),
            format!("robots.{r}.pad={{size=[0.02,0.12,0.12],xyz=[0.09,0.0,0.0]}}"),
        ]);
    }
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    assert_holds_and_tracks("RRPR", &run_scene("scenes/paper_sim.toml", &sets));
}
