//! What the URDF loader honours: inertial rpy, fixed-joint merging, off-chain
//! branches held rigid, limits and dynamics, the default end effector, mesh
//! paths (relative, package://, search path) with missing meshes as warnings.

use crate::common::{crate_path, mass_matrix};
use coteleop::model::{JointKind, RobotModel, ShapeKind, dynamics};
use nalgebra::{Rotation3, Vector3};
use std::process::Command;

fn arm(link_b_inertial: &str, extra: &str) -> String {
    format!(
        r#"<robot name="r"><link name="a"/>
<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.1" rpy="0.2 0 0"/><axis xyz="0 1 1"/><limit lower="-1" upper="2" effort="7" velocity="3"/><dynamics damping="0.5" friction="0.25"/></joint>
<link name="b">{link_b_inertial}</link>
<joint name="j2" type="continuous"><parent link="b"/><child link="c"/><origin xyz="0.3 0 0"/><axis xyz="1 0 0"/></joint>
<link name="c"><inertial><origin xyz="0.1 0.05 0"/><mass value="0.7"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.025"/></inertial></link>
{extra}</robot>"#
    )
}

#[test]
fn inertial_rpy_rotates_the_tensor() {
    let (r, p, y) = (0.3, -0.8, 1.4);
    let diag = nalgebra::Matrix3::from_diagonal(&Vector3::new(0.01, 0.03, 0.035));
    let rot = Rotation3::from_euler_angles(r, p, y);
    let i = rot.matrix() * diag * rot.matrix().transpose();
    let with_rpy = arm(
        &format!(
            r#"<inertial><origin xyz="0.1 0.2 0.3" rpy="{r} {p} {y}"/><mass value="1.3"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.035"/></inertial>"#
        ),
        "",
    );
    let explicit = arm(
        &format!(
            r#"<inertial><origin xyz="0.1 0.2 0.3"/><mass value="1.3"/><inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/></inertial>"#,
            i[(0, 0)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 1)],
            i[(1, 2)],
            i[(2, 2)]
        ),
        "",
    );
    let a = RobotModel::from_urdf_str(&with_rpy, "a.urdf", None).unwrap();
    let b = RobotModel::from_urdf_str(&explicit, "b.urdf", None).unwrap();
    let q = [0.4, -1.1];
    let diff = (mass_matrix(&a, &q) - mass_matrix(&b, &q)).amax();
    assert!(diff < 1e-12, "{diff}");
    // And without the rpy the answer differs, so the test can fail.
    let no_rpy = arm(
        r#"<inertial><origin xyz="0.1 0.2 0.3"/><mass value="1.3"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.035"/></inertial>"#,
        "",
    );
    let c = RobotModel::from_urdf_str(&no_rpy, "c.urdf", None).unwrap();
    assert!((mass_matrix(&c, &q) - mass_matrix(&a, &q)).amax() > 1e-4);
}

#[test]
fn limits_dynamics_and_kinds_are_read() {
    let m = RobotModel::from_urdf_str(&arm("", ""), "a.urdf", None).unwrap();
    assert_eq!(m.dof(), 2);
    let j1 = &m.joints[0];
    assert_eq!(j1.kind, JointKind::Revolute);
    assert!(!j1.continuous);
    assert_eq!((j1.limits.lower, j1.limits.upper), (-1.0, 2.0));
    assert_eq!(
        (j1.limits.effort, j1.limits.velocity),
        (Some(7.0), Some(3.0))
    );
    assert_eq!((j1.damping, j1.friction), (0.5, 0.25));
    assert!(
        (j1.axis - Vector3::new(0.0, 1.0, 1.0).normalize()).norm() < 1e-15,
        "axis normalised"
    );
    let j2 = &m.joints[1];
    assert!(
        j2.continuous && j2.limits.lower == f64::NEG_INFINITY && j2.limits.upper == f64::INFINITY
    );
    // Link b has no <inertial>: massless.
    assert_eq!(m.links[m.link_index("b").unwrap()].inertia.mass, 0.0);
}

#[test]
fn off_chain_branch_and_fixed_links_count_as_rigid_mass() {
    // A branch on link c through a revolute joint (held at 0) and a fixed
    // child: both must weigh on the chain as if merged into c.
    let branch = r#"<joint name="side" type="revolute"><parent link="c"/><child link="d"/><origin xyz="0 0.2 0" rpy="0 0 0.5"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
<link name="d"><inertial><origin xyz="0.1 0 0"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
<joint name="fix" type="fixed"><parent link="c"/><child link="e"/><origin xyz="0 0 0.4"/></joint>
<link name="e"><inertial><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>"#;
    let with_branch = RobotModel::from_urdf_str(&arm("", branch), "a.urdf", Some("c")).unwrap();
    assert_eq!(with_branch.dof(), 2);
    assert!(
        with_branch.warnings.iter().any(|w| w.contains("'side'")),
        "{:?}",
        with_branch.warnings
    );
    let without = RobotModel::from_urdf_str(&arm("", ""), "b.urdf", Some("c")).unwrap();
    let q = [0.3, 0.9];
    let mut d1 = with_branch.make_data();
    let mut d2 = without.make_data();
    dynamics::gravity(&with_branch, &mut d1, &q).unwrap();
    dynamics::gravity(&without, &mut d2, &q).unwrap();
    // Closed-form check of the extra gravity torque on joint 2 (axis x of c):
    // torque = sum over extra masses of (r x m g) . axis, r from joint 2.
    let mut fk = with_branch.make_data();
    coteleop::model::kinematics::forward_kinematics(&with_branch, &mut fk, &q).unwrap();
    let wc = fk.world_from_body[1];
    let axis = wc.rotation * Vector3::x();
    let joint_origin = wc.translation.vector;
    let d_com = wc.transform_point(
        &(nalgebra::Isometry3::new(Vector3::new(0.0, 0.2, 0.0), Vector3::z() * 0.5)
            * nalgebra::Point3::new(0.1, 0.0, 0.0)),
    );
    let e_com = wc.transform_point(&nalgebra::Point3::new(0.0, 0.0, 0.4));
    let g = with_branch.gravity;
    let tq =
        |p: nalgebra::Point3<f64>, m: f64| -((p.coords - joint_origin).cross(&(g * m))).dot(&axis);
    let extra = tq(d_com, 2.0) + tq(e_com, 1.0);
    assert!(
        ((d1.gravity[1] - d2.gravity[1]) - extra).abs() < 1e-12,
        "{} vs {}",
        d1.gravity[1] - d2.gravity[1],
        extra
    );
    assert!(
        extra.abs() > 0.1,
        "the branch must matter in this configuration"
    );
}

#[test]
fn default_end_effector_is_the_deepest_leaf() {
    let m = RobotModel::from_urdf_file(crate_path("robots/ur_like.urdf"), None).unwrap();
    assert_eq!(m.ee_link_name(), "tool0");
    assert_eq!(m.dof(), 6);
    let m = RobotModel::from_urdf_file(crate_path("robots/ur_like.urdf"), Some("wrist_1_link"))
        .unwrap();
    assert_eq!(m.dof(), 4);
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("coteleop-urdf-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn mesh_urdf(filename: &str) -> String {
    format!(
        r#"<robot name="m"><link name="a"><collision><geometry><mesh filename="{filename}" scale="2 2 2"/></geometry></collision></link></robot>"#
    )
}

#[test]
fn mesh_paths_resolve_relative_and_package_paths() {
    let root = temp_dir("pkg");
    let pkg = root.join("my_robot_description");
    std::fs::create_dir_all(pkg.join("urdf")).unwrap();
    std::fs::create_dir_all(pkg.join("meshes")).unwrap();
    std::fs::write(pkg.join("meshes/link.stl"), "solid x\nendsolid x\n").unwrap();
    for (name, filename) in [
        ("pkg", "package://my_robot_description/meshes/link.stl"),
        ("rel", "../meshes/link.stl"),
    ] {
        let urdf = pkg.join(format!("urdf/{name}.urdf"));
        std::fs::write(&urdf, mesh_urdf(filename)).unwrap();
        let m = RobotModel::from_urdf_file(&urdf, None).unwrap();
        assert!(m.warnings.is_empty(), "{name}: {:?}", m.warnings);
        match &m.links[0].collisions[0].kind {
            ShapeKind::Mesh { path, scale } => {
                assert_eq!(
                    path.resolved.as_deref().map(|p| p.canonicalize().unwrap()),
                    Some(pkg.join("meshes/link.stl").canonicalize().unwrap())
                );
                assert_eq!(*scale, Vector3::new(2.0, 2.0, 2.0));
            }
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn missing_mesh_is_a_warning_and_search_path_env_is_used() {
    let dir = temp_dir("env");
    let urdf = dir.join("robot.urdf");
    std::fs::write(&urdf, mesh_urdf("package://elsewhere_pkg/m.stl")).unwrap();
    let m = RobotModel::from_urdf_file(&urdf, None).unwrap();
    assert!(
        m.warnings.iter().any(|w| w.contains("not found")),
        "{:?}",
        m.warnings
    );
    // The CLI still works (exit 0) and prints the warning on stderr.
    let bin = env!("CARGO_BIN_EXE_coteleop");
    let out = Command::new(bin)
        .arg("inspect")
        .arg(&urdf)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not found"));
    // With COTELEOP_PACKAGE_PATH pointing at a folder holding the package.
    let search = temp_dir("search");
    std::fs::create_dir_all(search.join("elsewhere_pkg")).unwrap();
    std::fs::write(search.join("elsewhere_pkg/m.stl"), "solid x\nendsolid x\n").unwrap();
    let out = Command::new(bin)
        .arg("inspect")
        .arg(&urdf)
        .env("COTELEOP_PACKAGE_PATH", &search)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("not found"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_robot_without_joints_has_empty_dynamics() {
    let m = RobotModel::from_urdf_str(
        r#"<robot name="rock"><link name="a"/></robot>"#,
        "rock.urdf",
        None,
    )
    .unwrap();
    assert_eq!(m.dof(), 0);
    let mut d = m.make_data();
    dynamics::compute_all(&m, &mut d, &[], &[]).unwrap();
    assert_eq!(d.mass_matrix.shape(), (0, 0));
    assert_eq!(d.jacobian.shape(), (6, 0));
}

/// A URDF of revolute links `chain`, then `tail` (raw XML) under the last.
fn tree_urdf(tail: &str) -> String {
    let link = |n: &str| {
        format!(
            r#"<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>"#
        )
    };
    let joint = |n: &str, kind: &str, parent: &str, child: &str| {
        format!(
            r#"<joint name="{n}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>"#
        )
    };
    let mut s = String::from(r#"<robot name="t">"#);
    for n in ["base", "l1", "l2", "hand"] {
        s += &link(n);
    }
    s += &joint("j1", "revolute", "base", "l1");
    s += &joint("j2", "revolute", "l1", "l2");
    s += &joint("j_hand", "fixed", "l2", "hand");
    // A camera fixed on l1: a side branch that does not move.
    s += &link("camera");
    s += &joint("j_cam", "fixed", "l1", "camera");
    for (kind, name, parent) in tail.split(';').filter(|t| !t.is_empty()).map(|t| {
        let v: Vec<&str> = t.split(',').collect();
        (v[0], v[1], v[2])
    }) {
        s += &link(name);
        s += &joint(&format!("j_{name}"), kind, parent, name);
    }
    s + "</robot>"
}

/// The default end effector of a branched tree is the last link before
/// the gripper: not a finger, not a side branch.
#[test]
fn the_default_end_effector_is_the_link_before_the_fingers() {
    let ee = |tail: &str| {
        coteleop::model::RobotModel::from_urdf_str(&tree_urdf(tail), "t.urdf", None)
            .unwrap()
            .ee_link_name()
            .to_string()
    };
    // Two prismatic fingers (a Panda): the hand.
    assert_eq!(
        ee("prismatic,leftfinger,hand;prismatic,rightfinger,hand"),
        "hand"
    );
    // With a fixed tool-centre frame beside them: the frame.
    assert_eq!(
        ee("prismatic,leftfinger,hand;prismatic,rightfinger,hand;fixed,hand_tcp,hand"),
        "hand_tcp"
    );
    // One moving jaw on a fixed stator (a Z1): the wrist link that
    // carries the gripper.
    assert_eq!(
        ee("fixed,gripperStator,hand;revolute,gripperMover,gripperStator"),
        "hand"
    );
    // Unnamed moving branches (two tools): the link where they split.
    assert_eq!(ee("revolute,a,hand;revolute,b,hand"), "hand");
    // A plain chain with a flange: its end, past the camera's branch.
    assert_eq!(ee("fixed,tool0,hand"), "tool0");
}
