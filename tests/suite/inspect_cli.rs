//! `coteleop inspect`: bad input gives one line naming the file and the
//! problem on stderr, nothing on stdout and exit status 2; good input gives
//! the table or exactly the documented JSON fields.

use crate::common::{coteleop, crate_path};
use std::path::PathBuf;

/// Writes `text` to a fresh file in a per-test temp folder.
fn write_urdf(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("coteleop-inspect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// `coteleop inspect PATH EXTRA...`.
fn inspect(path: &PathBuf, extra: &[&str]) -> std::process::Output {
    coteleop()
        .arg("inspect")
        .arg(path)
        .args(extra)
        .output()
        .unwrap()
}

/// Runs inspect and checks the bad-input contract; returns stderr.
fn expect_bad(path: &PathBuf, extra: &[&str], needle: &str) -> String {
    let out = inspect(path, extra);
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "exit status for {path:?}: {stderr}"
    );
    assert!(out.stdout.is_empty(), "stdout not empty for {path:?}");
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "not one line: {stderr}"
    );
    let file = path.file_name().unwrap().to_str().unwrap();
    assert!(
        stderr.contains(file),
        "error does not name the file {file}: {stderr}"
    );
    assert!(
        stderr.to_lowercase().contains(&needle.to_lowercase()),
        "error does not say '{needle}': {stderr}"
    );
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    stderr
}

fn two_link_joint(axis: &str, mass: &str, ixx: &str, ixy: &str) -> String {
    format!(
        r#"<robot name="r"><link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="{axis}"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
<link name="b"><inertial><mass value="{mass}"/><inertia ixx="{ixx}" ixy="{ixy}" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#
    )
}

/// Runs inspect, expects success; returns stdout and stderr.
fn expect_ok(path: &PathBuf, extra: &[&str]) -> (String, String) {
    let out = inspect(path, extra);
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(out.status.success(), "{path:?}: {stderr}");
    (String::from_utf8(out.stdout).unwrap(), stderr)
}

#[test]
fn malformed_xml() {
    let p = write_urdf(
        "malformed.urdf",
        r#"<robot name="r"><link name="a"></robot>"#,
    );
    expect_bad(&p, &[], "malformed");
    let p = write_urdf("garbage.urdf", "this is not xml");
    expect_bad(&p, &[], "malformed");
    let p = write_urdf("empty.urdf", "");
    expect_bad(&p, &[], "malformed");
    let p = write_urdf(
        "badnumber.urdf",
        r#"<robot name="r"><link name="a"><inertial><mass value="abc"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#,
    );
    expect_bad(&p, &[], "malformed");
}

#[test]
fn missing_file() {
    let p = PathBuf::from("/nonexistent/coteleop/nothing.urdf");
    expect_bad(&p, &[], "cannot read");
}

#[test]
fn missing_parent_or_child_link() {
    let p = write_urdf(
        "missing_child.urdf",
        r#"<robot name="r"><link name="a"/><joint name="j" type="fixed"><parent link="a"/><child link="zz"/></joint></robot>"#,
    );
    let e = expect_bad(&p, &[], "child link 'zz'");
    assert!(e.contains("'j'"), "names the joint: {e}");
    let p = write_urdf(
        "missing_parent.urdf",
        r#"<robot name="r"><link name="a"/><joint name="j" type="fixed"><parent link="qq"/><child link="a"/></joint></robot>"#,
    );
    expect_bad(&p, &[], "parent link 'qq'");
}

#[test]
fn cycles() {
    let p = write_urdf(
        "cycle.urdf",
        r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint><joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#,
    );
    expect_bad(&p, &[], "cycle");
    let p = write_urdf(
        "detached_cycle.urdf",
        r#"<robot name="r"><link name="r0"/><link name="a"/><link name="b"/><joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint><joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#,
    );
    expect_bad(&p, &[], "cycle");
    let p = write_urdf(
        "two_parents.urdf",
        r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/><joint name="j1" type="fixed"><parent link="a"/><child link="c"/></joint><joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint></robot>"#,
    );
    expect_bad(&p, &[], "child of two joints");
}

#[test]
fn two_roots() {
    let p = write_urdf(
        "two_roots.urdf",
        r#"<robot name="r"><link name="a"/><link name="b"/></robot>"#,
    );
    let e = expect_bad(&p, &[], "root");
    assert!(e.contains("a, b"), "names both roots: {e}");
}

#[test]
fn unknown_ee() {
    let p = write_urdf(
        "ok_unknown_ee.urdf",
        &two_link_joint("0 0 1", "1", "1", "0"),
    );
    expect_bad(&p, &["--ee", "nope"], "no link named 'nope'");
}

#[test]
fn wrong_number_of_q_values() {
    let p = write_urdf("ok_wrong_q.urdf", &two_link_joint("0 0 1", "1", "1", "0"));
    expect_bad(&p, &["--q", "1,2"], "--q has 2 values");
    expect_bad(&p, &["--qd", "1,2,3"], "--qd has 3 values");
    expect_bad(&p, &["--q", "abc"], "not a finite number");
    expect_bad(&p, &["--gravity", "0,1"], "--gravity needs 3 values");
}

#[test]
fn zero_axis() {
    let p = write_urdf("zero_axis.urdf", &two_link_joint("0 0 0", "1", "1", "0"));
    let e = expect_bad(&p, &[], "axis is zero");
    assert!(e.contains("'j'"), "names the joint: {e}");
}

#[test]
fn negative_mass() {
    let p = write_urdf(
        "negative_mass.urdf",
        &two_link_joint("0 0 1", "-1", "1", "0"),
    );
    let e = expect_bad(&p, &[], "negative");
    assert!(e.contains("'b'"), "names the link: {e}");
}

#[test]
fn inertia_not_positive_definite() {
    let p = write_urdf(
        "negative_moment.urdf",
        &two_link_joint("0 0 1", "1", "-1", "0"),
    );
    expect_bad(&p, &[], "not positive definite");
    let p = write_urdf(
        "large_product.urdf",
        &two_link_joint("0 0 1", "1", "1", "5"),
    );
    expect_bad(&p, &[], "not positive definite");
    let p = write_urdf("triangle.urdf", &two_link_joint("0 0 1", "1", "3", "0"));
    expect_bad(&p, &[], "triangle");
}

#[test]
fn unphysical_inertia_on_a_link_fixed_to_the_root_is_a_warning() {
    // Public URDFs carry placeholder inertias on base and sensor links (a
    // base with principal moments 3e-6, 0, 0); such a link never moves, so it
    // is loaded with a warning, and the dynamics equal those of the same arm
    // with a physical base inertia. The same tensor on the moving link is
    // refused (inertia_not_positive_definite above).
    let arm = |base: [&str; 3], sensor_iyy: &str| {
        let [ixx, iyy, izz] = base;
        format!(
            r#"<robot name="r"><link name="a"><inertial><mass value="1"/><inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>
<joint name="fix" type="fixed"><parent link="a"/><child link="sensor"/><origin xyz="0.1 0 0"/></joint>
<link name="sensor"><inertial><mass value="0.1"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="{sensor_iyy}" iyz="0" izz="1e-6"/></inertial></link>
<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
<link name="b"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link></robot>"#
        )
    };
    let json = |path: &PathBuf| expect_ok(path, &["--json", "--q", "0.4", "--qd", "0.7"]);
    let placeholder = write_urdf("placeholder_base.urdf", &arm(["3e-6", "0", "0"], "-1e-6"));
    let physical = write_urdf("physical_base.urdf", &arm(["1", "1", "1"], "1e-6"));
    let (values, warnings) = json(&placeholder);
    for link in ["'a'", "'sensor'"] {
        assert!(
            warnings
                .lines()
                .any(|l| l.contains(link) && l.contains("fixed to the root")),
            "warns about {link}: {warnings}"
        );
    }
    assert!(warnings.contains("triangle") && warnings.contains("not positive definite"));
    let (reference, quiet) = json(&physical);
    assert!(!quiet.contains("warning"), "{quiet}");
    assert_eq!(values, reference, "the root's inertia enters no dynamics");
}

#[test]
fn placeholder_inertia_on_a_link_fixed_to_a_moving_body_counts_the_body() {
    // A foot link with a placeholder inertia fixed to a physical shank: the
    // moving body (their sum) is physical, so it loads with a warning; a
    // shank too light to make up for it leaves the body unphysical: refused,
    // naming the foot and the body.
    let leg = |shank: &str| {
        format!(
            r#"<robot name="r"><link name="a"/>
<joint name="j" type="revolute"><parent link="a"/><child link="shank"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
<link name="shank"><inertial><origin xyz="0.2 0 0"/><mass value="1"/><inertia ixx="{shank}" ixy="0" ixz="0" iyy="{shank}" iyz="0" izz="{shank}"/></inertial></link>
<joint name="ankle" type="fixed"><parent link="shank"/><child link="foot"/><origin xyz="0.4 0 0"/></joint>
<link name="foot"><inertial><mass value="0.01"/><inertia ixx="3e-3" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link></robot>"#
        )
    };
    let ok = write_urdf("physical_leg.urdf", &leg("0.01"));
    let (_, stderr) = expect_ok(&ok, &[]);
    assert!(
        stderr.contains("'foot'") && stderr.contains("lumped"),
        "warns about the foot: {stderr}"
    );
    let bad = write_urdf("unphysical_leg.urdf", &leg("1e-5"));
    let e = expect_bad(&bad, &[], "triangle");
    assert!(e.contains("'foot'") && e.contains("moving body"), "{e}");
}

#[test]
fn empty_textures_and_rounding_residue_in_inertias_load() {
    // iCub's URDF: materials with an empty <texture /> (the spec wants a
    // filename; ROS ignores it) and a point-mass link whose tensor is
    // rounding residue (off-diagonals of 1e-35).
    let urdf = |texture: &str, ixy: &str| {
        format!(
            r#"<robot name="r"><link name="a"/>
<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
<link name="b"><inertial><origin xyz="0.3 0 0"/><mass value="1"/><inertia ixx="0" ixy="{ixy}" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
<visual><geometry><box size="0.1 0.1 0.1"/></geometry><material name="m"><color rgba="1 0 0 1"/>{texture}</material></visual></link></robot>"#
        )
    };
    let run = |name: &str, text: String| expect_ok(&write_urdf(name, &text), &["--json"]);
    let (with_empty, warned) = run("empty_texture.urdf", urdf("<texture />", "2.4e-35"));
    assert!(warned.contains("1 <texture>"), "{warned}");
    assert!(!warned.contains("inertia"), "{warned}");
    let (with_file, quiet) = run(
        "file_texture.urdf",
        urdf(r#"<texture filename="t.png"/>"#, "0"),
    );
    assert!(!quiet.contains("texture"), "{quiet}");
    // A point mass of 1 kg at 0.3 m about z: M = 0.09 either way.
    assert_eq!(with_empty, with_file);
    assert!(with_file.contains("0.09"), "{with_file}");
}

#[test]
fn floating_and_planar_joints_are_refused_by_name() {
    for kind in ["floating", "planar"] {
        let p = write_urdf(
            &format!("{kind}.urdf"),
            &format!(
                r#"<robot name="r"><link name="a"/><link name="b"/><joint name="free_{kind}" type="{kind}"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>"#
            ),
        );
        let e = expect_bad(&p, &[], &format!("joint 'free_{kind}'"));
        assert!(e.contains(kind), "{e}");
    }
}

#[test]
fn json_has_exactly_the_documented_fields() {
    let out = coteleop()
        .args([
            "inspect",
            "--json",
            "--q",
            "0.3,-0.7",
            "--qd",
            "1,-2",
            "--gravity",
            "0,-9.81,0",
        ])
        .arg(crate_path("robots/two_link.urdf"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "bias",
            "coriolis_matrix",
            "ee_link",
            "ee_position",
            "ee_rotation",
            "gravity",
            "gravity_vector",
            "jacobian",
            "joint_names",
            "mass_matrix"
        ]
    );
    assert_eq!(v["joint_names"], serde_json::json!(["joint1", "joint2"]));
    assert_eq!(v["ee_link"], "tip");
    assert_eq!(v["jacobian"].as_array().unwrap().len(), 6);
    assert_eq!(v["jacobian"][0].as_array().unwrap().len(), 2);
    assert_eq!(v["gravity_vector"], serde_json::json!([0.0, -9.81, 0.0]));
    // End effector at l1 (cos q1, sin q1) + l2 (cos(q1+q2), sin(q1+q2)).
    let (q1, q2) = (0.3f64, -0.7f64);
    let x = 0.75 * q1.cos() + 0.75 * (q1 + q2).cos();
    let y = 0.75 * q1.sin() + 0.75 * (q1 + q2).sin();
    assert!((v["ee_position"][0].as_f64().unwrap() - x).abs() < 1e-14);
    assert!((v["ee_position"][1].as_f64().unwrap() - y).abs() < 1e-14);
}

#[test]
fn table_names_the_picked_end_effector() {
    let out = coteleop()
        .arg("inspect")
        .arg(crate_path("robots/ur_like.urdf"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(s.contains("DOF      6"), "{s}");
    assert!(s.contains("tool0") && s.contains("picked"), "{s}");
    for j in ["shoulder_pan_joint", "elbow_joint", "wrist_3_joint"] {
        assert!(s.contains(j), "{s}");
    }
}
