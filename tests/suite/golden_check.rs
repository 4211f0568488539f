//! `coteleop check`: every shipped scene passes against its golden file in
//! tests/golden/; a perturbed golden value fails with exit 1 and a FAIL row;
//! an unknown key or a malformed file is bad input (exit 2); `--update`
//! rewrites the expected values and keeps the tolerances.

use crate::common::{coteleop, crate_path, temp_dir};
use serde_json::Value;
use std::process::Output;

fn check(scene: &str, golden: &std::path::Path, extra: &[&str]) -> Output {
    coteleop()
        .arg("check")
        .arg(crate_path(scene))
        .arg("--expect")
        .arg(golden)
        .args(extra)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn every_shipped_scene_passes_its_golden_file() {
    for name in [
        "paper_sim",
        "paper_experiment",
        "four_slaves",
        "grasp_lift",
        "swap_ur_like",
        "swap_7dof",
    ] {
        let golden = crate_path(&format!("tests/golden/{name}.json"));
        let out = check(&format!("scenes/{name}.toml"), &golden, &[]);
        assert_eq!(out.status.code(), Some(0), "{name}:\n{}", text(&out));
        assert!(String::from_utf8_lossy(&out.stdout).contains("checks hold"));
    }
}

fn edited_golden(name: &str, edit: impl Fn(&mut Value)) -> std::path::PathBuf {
    let mut v: Value = serde_json::from_str(
        &std::fs::read_to_string(crate_path("tests/golden/grasp_lift.json")).unwrap(),
    )
    .unwrap();
    edit(&mut v);
    let dir = temp_dir(&format!("golden-{name}"));
    let p = dir.join("golden.json");
    std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    p
}

#[test]
fn a_perturbed_golden_value_fails() {
    // The mean grasp force moved by 30 % (its tolerance is 10 %).
    let p = edited_golden("perturbed", |v| {
        let e = &mut v["metrics"]["grasp_force_mean_n"]["expected"];
        *e = Value::from(e.as_f64().unwrap() * 1.3);
    });
    let out = check("scenes/grasp_lift.toml", &p, &[]);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    let row = t
        .lines()
        .find(|l| l.starts_with("grasp_force_mean_n"))
        .unwrap();
    assert!(row.ends_with("FAIL"), "{row}");
    assert!(t.contains("FAILED: 1 of"), "{t}");
    // A boolean flipped fails too.
    let p = edited_golden("flipped", |v| {
        v["metrics"]["sponge_dropped"]["expected"] = Value::Bool(true);
    });
    let out = check("scenes/grasp_lift.toml", &p, &[]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
}

#[test]
fn unknown_keys_and_malformed_files_are_bad_input() {
    let p = edited_golden("unknown", |v| {
        v["metrics"]["grasp_forse_mean_n"] = serde_json::json!({"expected": 1.0, "rel": 0.1});
    });
    let out = check("scenes/grasp_lift.toml", &p, &[]);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(2), "{t}");
    assert!(
        t.contains("grasp_forse_mean_n") && t.contains("not a summary key"),
        "{t}"
    );

    let p = edited_golden("negative-tol", |v| {
        v["metrics"]["grasp_force_mean_n"]["rel"] = Value::from(-0.1);
    });
    let out = check("scenes/grasp_lift.toml", &p, &[]);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(2), "{t}");
    assert!(
        t.contains("metrics.grasp_force_mean_n.rel") && t.contains(">= 0"),
        "{t}"
    );

    let dir = temp_dir("golden-garbage");
    let p = dir.join("golden.json");
    std::fs::write(&p, "{ not json").unwrap();
    let out = check("scenes/grasp_lift.toml", &p, &[]);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(2), "{t}");
    assert!(t.contains("golden.json") && t.contains("not JSON"), "{t}");
}

#[test]
fn update_rewrites_values_and_keeps_tolerances() {
    let p = edited_golden("update", |v| {
        v["metrics"]["grasp_force_mean_n"]["expected"] = Value::from(123.0);
    });
    let set = ["--set", "sim.duration_s=3.0"];
    let out = check(
        "scenes/grasp_lift.toml",
        &p,
        &[&set[..], &["--update"]].concat(),
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    let e = &v["metrics"]["grasp_force_mean_n"];
    assert_eq!(e["rel"], Value::from(0.1), "tolerance kept");
    assert!(
        (e["expected"].as_f64().unwrap() - 123.0).abs() > 1.0,
        "value rewritten"
    );
    assert_eq!(v["metrics"]["steps"]["expected"], Value::from(3000));
    assert!(v["comment"].is_string(), "other fields kept");
    // The updated file passes for the same run.
    let out = check("scenes/grasp_lift.toml", &p, &set);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
}
