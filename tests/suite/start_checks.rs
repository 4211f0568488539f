//! A bad start is said, not passed silently: a robot that starts inside the
//! sponge or an object is a warning naming both bodies and the depth, an arm
//! saturated at its effort limits is a warning with its numbers, and
//! `--strict` makes any warning exit 1 after the summary is written.

use crate::common::{coteleop, crate_path, temp_dir};

fn run(extra: &[&str]) -> (Option<i32>, String, serde_json::Value) {
    run_for("0.5", extra)
}

fn run_for(duration: &str, extra: &[&str]) -> (Option<i32>, String, serde_json::Value) {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = temp_dir(&format!("start-checks-{n}"));
    let summary = dir.join("s.json");
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--no-record", "--duration", duration, "--summary"])
        .arg(&summary)
        .args(extra)
        .output()
        .unwrap();
    let s = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        s,
    )
}

#[test]
fn a_start_inside_the_sponge_or_an_object_is_named_with_its_depth() {
    // The shipped start: no warning, and --strict passes.
    let (code, err, s) = run(&["--strict"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(s["warnings"], serde_json::json!([]));
    // A sponge 4 cm longer along the grasp axis than the pads' gap.
    let (code, err, s) = run(&["--set", "sponge.size_m=[0.1, 0.1, 0.15]"]);
    assert_eq!(code, Some(0), "a warning alone does not fail: {err}");
    assert!(
        err.contains("robot 'slave2' link 'tip' starts") && err.contains("inside the sponge"),
        "{err}"
    );
    assert!(
        s["warnings"].to_string().contains("inside the sponge"),
        "{s}"
    );
    // A fixed block around the grasp: each link inside it once, deepest.
    let block = [
        "--set",
        "objects.block.size_m=[0.3, 0.3, 0.3]",
        "--set",
        "objects.block.xyz=[0.0, 0.0, 0.757]",
        "--set",
        "objects.block.mass_kg=1.0",
        "--set",
        "objects.block.fixed=true",
    ];
    let (code, err, _) = run(&[&block[..], &["--strict"]].concat());
    assert_eq!(code, Some(1), "--strict fails on a warning: {err}");
    assert!(err.contains("--strict"), "{err}");
    let tip = err
        .lines()
        .filter(|l| l.starts_with("warning:") && l.contains("robot 'slave2' link 'tip' starts"))
        .count();
    assert_eq!(tip, 1, "one line per pair of bodies: {err}");
    assert!(err.contains("mm inside object 'block'"), "{err}");
}

#[test]
fn an_arm_saturated_at_its_effort_limits_is_reported() {
    // A fixed plate through the grasp, between the pads: the slaves push
    // against it at their effort limits.
    let (code, err, s) = run_for(
        "3",
        &[
            "--strict",
            "--set",
            "objects.plate.size_m=[0.3, 0.3, 0.05]",
            "--set",
            "objects.plate.xyz=[0.0, 0.0, 0.757]",
            "--set",
            "objects.plate.mass_kg=1.0",
            "--set",
            "objects.plate.fixed=true",
        ],
    );
    let warnings = s["warnings"].to_string();
    assert_eq!(code, Some(1), "{err}");
    assert!(
        warnings.contains("clamped at the effort limits") && warnings.contains("steps ("),
        "{warnings}"
    );
    assert!(
        err.contains("warning: robot '"),
        "printed at the end too: {err}"
    );
    // And it names what they push against: the posture and the scene are
    // at fault, not the model.
    assert!(
        warnings.contains("on object 'plate' (fixed)") && warnings.contains("not of its model"),
        "{warnings}"
    );
}
