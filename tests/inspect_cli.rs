//! `coteleop inspect`: bad input gives one line naming the file and the
//! problem on stderr, nothing on stdout and exit status 2; good input gives
//! the table or exactly the documented JSON fields.

mod common;

use common::crate_path;
use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_coteleop"))
}

/// Writes `text` to a fresh file in a per-test temp folder.
fn write_urdf(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("coteleop-inspect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Runs inspect and checks the bad-input contract; returns stderr.
fn expect_bad(path: &PathBuf, extra: &[&str], needle: &str) -> String {
    let out = bin().arg("inspect").arg(path).args(extra).output().unwrap();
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
    let out = bin()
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
    let out = bin()
        .arg("inspect")
        .arg(crate_path("tests/fixtures/ur_like.urdf"))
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
