//! Scene files: unknown keys and bad values are errors naming the file,
//! line, column and field; `--set` overrides any value (and swaps URDFs);
//! a missing or malformed URDF names the robot and the file.

use crate::common::{coteleop, crate_path, temp_dir};

fn run(scene: &std::path::Path, extra: &[&str]) -> (Option<i32>, String, String) {
    let out = coteleop()
        .arg("run")
        .arg(scene)
        .arg("--no-record")
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn scene_with(name: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let text = std::fs::read_to_string(crate_path("scenes/grasp_lift.toml")).unwrap();
    let dir = temp_dir(&format!("scene-{name}"));
    let text = edit(text).replace(
        "../robots/",
        &format!("{}/", crate_path("robots").display()),
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn unknown_key_names_file_line_column_and_field() {
    let p = scene_with("unknown", |t| {
        t.replace("substeps = 2", "substeps = 2\nsubstepz = 3")
    });
    let (code, _, err) = run(&p, &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("unknown.toml:"), "{err}");
    // substepz is on line 27 of the edited file
    let line = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("substepz"))
        .unwrap()
        + 1;
    assert!(err.contains(&format!(":{line}:1:")), "line {line}: {err}");
    assert!(err.contains("substepz") && err.contains("sim"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

#[test]
fn unknown_key_in_a_nested_table_names_its_path() {
    let p = scene_with("nested", |t| {
        t.replace("task_axes = \"xz\"", "task_axes = \"xz\"\nmass = 3")
    });
    let (code, _, err) = run(&p, &[]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("robots.slave1") && err.contains("mass"),
        "{err}"
    );
}

#[test]
fn wrong_type_and_syntax_errors() {
    let p = scene_with("type", |t| {
        t.replace("duration_s = 7.0", "duration_s = \"long\"")
    });
    let (code, _, err) = run(&p, &[]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("sim.duration_s") && err.contains("type.toml:"),
        "{err}"
    );
    let p = scene_with("syntax", |t| t.replace("[sim]", "[sim"));
    let (code, _, err) = run(&p, &[]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("syntax.toml:") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn out_of_range_values_name_the_field() {
    for (set, field) in [
        ("sim.dt_s=-0.001", "sim.dt_s"),
        ("sim.duration_s=0", "sim.duration_s"),
        ("sponge.resolution=[1,4,4]", "sponge.resolution"),
        ("sponge.grasp_axis=\"w\"", "sponge.grasp_axis"),
        ("robots.slave1.q0=[0.1]", "robots.slave1.q0"),
        ("robots.slave1.task_axes=\"xyz\"", "robots.slave1.task_axes"),
        ("record.pose_rate_hz=0", "record.pose_rate_hz"),
        ("control.kind=\"joint_pd\"", "control.targets.slave1.space"),
    ] {
        let (code, _, err) = run(&crate_path("scenes/grasp_lift.toml"), &["--set", set]);
        assert_eq!(code, Some(2), "--set {set}: {err}");
        assert!(err.contains(field), "--set {set}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn a_start_outside_the_joint_limits_is_refused_naming_the_joint() {
    // two_link's joints are limited to +-3.14159 rad.
    let (code, _, err) = run(
        &crate_path("scenes/grasp_lift.toml"),
        &["--set", "robots.slave2.q0=[-0.6, 3.5]"],
    );
    assert_eq!(code, Some(2), "{err}");
    for needle in [
        "robots.slave2.q0",
        "q0[1] = 3.5",
        "'joint2'",
        "3.14159",
        "two_link.urdf",
    ] {
        assert!(err.contains(needle), "says {needle}: {err}");
    }
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    // At the limit is inside.
    let (code, _, err) = run(
        &crate_path("scenes/grasp_lift.toml"),
        &[
            "--set",
            "robots.slave2.q0=[-0.6, 3.14159]",
            "--duration",
            "0.01",
        ],
    );
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn set_overrides_values_and_swaps_urdfs() {
    let (code, out, err) = run(
        &crate_path("scenes/grasp_lift.toml"),
        &["--set", "sim.duration_s=0.2"],
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("0.200 s in 200 steps"), "{out}");
    // The same arm through an absolute path given on the command line.
    let urdf = format!(
        "robots.slave1.urdf={}",
        crate_path("robots/two_link.urdf").display()
    );
    let (code, _, err) = run(
        &crate_path("scenes/grasp_lift.toml"),
        &["--set", &urdf, "--duration", "0.1"],
    );
    assert_eq!(code, Some(0), "{err}");
    // Paths set on the command line are relative to the working directory.
    let out = coteleop()
        .current_dir(crate_path(""))
        .args([
            "run",
            "scenes/grasp_lift.toml",
            "--no-record",
            "--duration",
            "0.1",
            "--set",
            "robots.slave2.urdf=robots/two_link.urdf",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn missing_or_malformed_urdf_names_robot_and_file() {
    let (code, _, err) = run(
        &crate_path("scenes/grasp_lift.toml"),
        &["--set", "robots.slave2.urdf=/nonexistent/arm.urdf"],
    );
    assert_eq!(code, Some(2));
    assert!(
        err.contains("robot 'slave2'") && err.contains("/nonexistent/arm.urdf"),
        "{err}"
    );
    let dir = temp_dir("bad-urdf");
    let bad = dir.join("broken.urdf");
    std::fs::write(&bad, "<robot name=\"x\"><link name=\"a\"></robot>").unwrap();
    let set = format!("robots.slave1.urdf={}", bad.display());
    let (code, _, err) = run(&crate_path("scenes/grasp_lift.toml"), &["--set", &set]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("robot 'slave1'") && err.contains("broken.urdf") && err.contains("malformed"),
        "{err}"
    );
}

#[test]
fn bad_override_syntax() {
    let (code, _, err) = run(
        &crate_path("scenes/grasp_lift.toml"),
        &["--set", "noequals"],
    );
    assert_eq!(code, Some(2));
    assert!(err.contains("--set") && err.contains("KEY=VALUE"), "{err}");
    let (code, _, err) = run(
        &crate_path("scenes/grasp_lift.toml"),
        &["--set", "sim.dt_s.x=1"],
    );
    assert_eq!(code, Some(2));
    assert!(err.contains("sim.dt_s"), "{err}");
}

#[test]
fn an_empty_set_value_removes_the_key() {
    // grasp_lift sets sim.seed = 0 explicitly.
    let scene = crate_path("scenes/grasp_lift.toml");
    let set = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let loaded = coteleop::scene::load(&scene, &set(&["sim.seed=7", "sim.seed="])).unwrap();
    assert_eq!(loaded.scene.sim.seed, 0, "removed: the default applies");
    // Removing a required key is an error naming it.
    let err = coteleop::scene::load(&scene, &set(&["sim.duration_s="]))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("duration_s"), "{err}");
}

/// `scenes/paper_sim.toml` with `edits` applied to its text, written where
/// its relative paths still resolve.
fn paper_sim_with(name: &str, edits: &[(&str, &str)]) -> std::path::PathBuf {
    let mut text = std::fs::read_to_string(crate_path("scenes/paper_sim.toml")).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "paper_sim has {from}");
        text = text.replacen(from, to, 1);
    }
    let p = crate_path("scenes").join(format!(".{name}-{}.toml", std::process::id()));
    std::fs::write(&p, text).unwrap();
    p
}

fn line_of(path: &std::path::Path, needle: &str) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .position(|l| l.contains(needle))
        .unwrap()
        + 1
}

#[test]
fn three_independent_mistakes_are_all_named_with_their_lines() {
    // A plant value, a channel that breaks |dT/dt| < 1, a controller gain.
    let p = paper_sim_with(
        "three-mistakes",
        &[
            ("stiffness_n_per_m = 200.0", "stiffness_n_per_m = -200.0"),
            (
                "omega_rad_s = 1.0\noffset_s = 0.2",
                "omega_rad_s = 20.0\noffset_s = 0.2",
            ),
            ("k_l = [600.0, 600.0]", "k_l = [600.0, 600.0, 600.0]"),
        ],
    );
    let (code, _, err) = run(&p, &[]);
    let lines = [
        (
            line_of(&p, "stiffness_n_per_m = -200.0"),
            "sponge.stiffness_n_per_m",
        ),
        (line_of(&p, "[channel.forward]"), "channel.forward"),
        (
            line_of(&p, "k_l = [600.0, 600.0, 600.0]"),
            "control.hosmc.k_l",
        ),
    ];
    std::fs::remove_file(&p).unwrap();
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(
        err.trim_end().lines().count(),
        3,
        "one line per mistake: {err}"
    );
    for ((line, field), got) in lines.iter().zip(err.lines()) {
        let file = p.file_name().unwrap().to_str().unwrap();
        assert!(
            got.contains(&format!("{file}:{line}:")),
            "{field} at line {line}: {got}"
        );
        assert!(got.contains(field), "{field}: {got}");
    }
    assert!(err.contains("|dT/dt|") || err.contains("dT/dt"), "{err}");
    assert!(err.contains("has 3 values"), "{err}");
}

#[test]
fn every_table_that_does_not_fit_the_schema_is_named() {
    // Unknown keys and a wrong type in three tables: the schema pass
    // reports each (value checks follow once the schema holds).
    let p = paper_sim_with(
        "three-schema",
        &[
            ("substeps = 1", "substepz = 1"),
            ("grasp_axis", "grasp_axes"),
            ("kind = \"hosmc\"", "kind = 3"),
        ],
    );
    let (code, _, err) = run(&p, &[]);
    std::fs::remove_file(&p).unwrap();
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 3, "{err}");
    for needle in ["sim.substepz", "sponge.grasp_axes", "control.kind"] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
}

#[test]
fn an_unknown_controller_or_table_lists_the_known_ones() {
    let (code, _, err) = run(
        &crate_path("scenes/paper_sim.toml"),
        &[
            "--set",
            "control.kind=hosmcc",
            "--set",
            "control.hosmcc.k_l=1",
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("unknown controller \"hosmcc\""), "{err}");
    for kind in ["none", "joint_pd", "task_pd", "hosmc", "smc", "pd"] {
        assert!(err.contains(kind), "{kind}: {err}");
    }
    assert!(
        err.contains("control.hosmcc") && err.contains("unknown key"),
        "{err}"
    );
    // A table of a kind that is not running is still checked.
    let (code, _, err) = run(
        &crate_path("scenes/paper_sim.toml"),
        &["--set", "control.smc.k_x=1"],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("control.smc.k_x"), "{err}");
}

#[test]
fn a_bad_rate_or_channel_does_not_hide_the_controllers_errors() {
    let (code, _, err) = run(
        &crate_path("scenes/paper_sim.toml"),
        &[
            "--set",
            "control.rate_hz=333",
            "--set",
            "channel.backward.omega_rad_s=20",
            "--set",
            "control.hosmc.k_l=[1.0, 2.0, 3.0]",
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 3, "{err}");
    for key in ["control.rate_hz", "control.hosmc.k_l"] {
        assert!(err.contains(&format!("--set {key}")), "{key}: {err}");
    }
    // The delay model is refused as a whole, at its table in the file.
    assert!(err.contains("channel.backward: |dT/dt|"), "{err}");
}

#[test]
fn values_outside_physics_are_refused_at_once_and_their_neighbours_run() {
    // Each used to hang for minutes, panic or abort; each is now a clear
    // error before the run, and its sensible neighbour still runs.
    let scene = crate_path("scenes/paper_sim.toml");
    let refused = [
        ("sim.gravity=[0.0, 0.0, -1e308]", "sim.gravity"),
        ("sim.dt_s=1e-300", "sim.dt_s"),
        ("sim.duration_s=1e300", "sim.duration_s"),
        ("sponge.stiffness_n_per_m=nan", "sponge.stiffness_n_per_m"),
        ("robots.slave1.q0=[0.5, inf]", "robots.slave1.q0"),
        ("control.hosmc.k_l=[600.0, -inf]", "control.hosmc.k_l"),
        (
            "channel.forward.amplitude_s=nan",
            "channel.forward.amplitude_s",
        ),
        // A body at 1e308 m hung the broad phase; a 1e308 m box panicked.
        ("sponge.xyz=[0.0, 0.0, 1e308]", "sponge.xyz[2]"),
        (
            "objects.box={ size_m = [0.1, 0.1, 1e308], mass_kg = 1.0, xyz = [0.0, 0.0, 2.0] }",
            "objects.box.size_m",
        ),
        (
            "robots.slave1.base_xyz=[-1e5, 0.0, 0.0]",
            "robots.slave1.base_xyz[0]",
        ),
        ("sim.gravity=[0.0, 0.0, -1001.0]", "sim.gravity"),
        ("sponge.size_m=[1e-300, 0.1, 0.11]", "sponge.size_m"),
        ("sponge.mass_kg=1e-12", "sponge.mass_kg"),
        ("channel.forward.offset_s=1e12", "channel.forward"),
        ("channel.forward.offset_s=1e15", "channel.forward"),
    ];
    for (set, field) in refused {
        // A run of 1e10 steps (the most a run may have) with a longer
        // delay: its line would keep 1e10 samples, refused by the cap
        // rather than allocated.
        let duration = if field == "channel.forward" {
            "1e7"
        } else {
            "0.05"
        };
        let duration: Vec<&str> = if set.starts_with("sim.duration_s") {
            vec![]
        } else {
            vec!["--duration", duration]
        };
        let (code, _, stderr) = run(&scene, &[&duration[..], &["--set", set]].concat());
        assert_eq!(code, Some(2), "{set}: {stderr}");
        assert!(stderr.contains(field), "{set}: {stderr}");
    }
    // Neighbours: a strong but physical gravity, a delay longer than a
    // short run (its line holds the run's samples, not the delay's).
    for set in [
        "sim.gravity=[0.0, 0.0, -100.0]",
        "channel.forward.offset_s=1e15",
        "sim.dt_s=2e-5",
    ] {
        let (code, _, stderr) = run(&scene, &["--duration", "0.05", "--set", set]);
        assert_eq!(code, Some(0), "{set}: {stderr}");
    }
}

/// A value nested deeper than the parser goes, on one line or over
/// several: refused with its line and its key, not "-".
#[test]
fn a_value_nested_too_deep_is_named_by_its_key_and_line() {
    let deep = format!("{}{}", "[".repeat(300), "]".repeat(300));
    let p = scene_with("deep", |t| {
        t.replacen("[sim]\n", &format!("[sim]\nnested = {deep}\n"), 1)
    });
    let (code, _, err) = run(&p, &[]);
    assert_eq!(code, Some(2), "{err}");
    let line = line_of(&p, "nested =");
    assert!(err.contains(&format!("deep.toml:{line}:")), "{err}");
    assert!(err.contains("sim.nested"), "{err}");
    // Over several lines: the key is the one the value started under.
    let deep = format!("[\n  {}{}\n]", "[".repeat(300), "]".repeat(300));
    let p = scene_with("deep2", |t| {
        t.replacen("[sim]\n", &format!("[sim]\nnested = {deep}\n"), 1)
    });
    let (code, _, err) = run(&p, &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("sim.nested"), "{err}");
}
