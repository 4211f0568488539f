//! Random mutations of the shipped scenes and robots (a number swapped for
//! an extreme, a line deleted or doubled, the text cut short) never panic,
//! hang or end other than 0 (ran), 1 (the run failed) or 2 (bad input).

use crate::common::{coteleop, crate_path};
use proptest::prelude::*;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Scenes run as they ship (the device scenes would wait for a device).
const SCENES: [&str; 5] = [
    "paper_sim",
    "paper_experiment",
    "grasp_lift",
    "four_slaves",
    "contact_wall",
];

/// Robots mutated, and the scene whose first slave they replace.
const ROBOTS: [(&str, &str); 2] = [("two_link", "grasp_lift"), ("rrpr", "four_slaves")];

/// Values a number is replaced with.
const EXTREMES: [&str; 16] = [
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "1e9",
    "-1e9",
    "3",
    "0.5",
    "99999999999999999999",
    "-0.0",
    "1e-9",
    "\"x\"",
];

/// A hung run: far beyond what 0.05 s of any shipped scene takes.
const HANG: Duration = Duration::from_secs(90);

#[derive(Debug, Clone)]
enum Mutation {
    /// The k-th number (mod their count) replaced by an extreme.
    Number(usize, usize),
    /// The k-th line deleted.
    DeleteLine(usize),
    /// The k-th line written twice.
    DoubleLine(usize),
    /// The text cut at this fraction of its length.
    Cut(f64),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        6 => (any::<usize>(), 0..EXTREMES.len()).prop_map(|(k, v)| Mutation::Number(k, v)),
        2 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => any::<usize>().prop_map(Mutation::DoubleLine),
        1 => (0.0..1.0f64).prop_map(Mutation::Cut),
    ]
}

/// Byte ranges of the numbers in `text` (not the digits of a name such as
/// `slave1` or `link2`).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = (b[i].is_ascii_digit()
            || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)))
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b"_.-".contains(&b[i - 1])));
        if !starts {
            i += 1;
            continue;
        }
        let mut j = i + 1;
        while j < b.len()
            && (b[j].is_ascii_digit()
                || b[j] == b'.'
                || b[j] == b'e'
                || b[j] == b'E'
                || ((b[j] == b'-' || b[j] == b'+') && (b[j - 1] == b'e' || b[j - 1] == b'E')))
        {
            j += 1;
        }
        out.push((i, j));
        i = j;
    }
    out
}

fn apply(text: &str, m: &Mutation, in_urdf: bool) -> String {
    match *m {
        Mutation::Number(k, v) => {
            let spans = numbers(text);
            if spans.is_empty() {
                return text.to_string();
            }
            let (a, b) = spans[k % spans.len()];
            // In XML an attribute holds the number: no TOML string quotes.
            let value = if in_urdf {
                EXTREMES[v].trim_matches('"')
            } else {
                EXTREMES[v]
            };
            format!("{}{value}{}", &text[..a], &text[b..])
        }
        Mutation::DeleteLine(k) | Mutation::DoubleLine(k) => {
            let lines: Vec<&str> = text.lines().collect();
            let k = k % lines.len().max(1);
            let mut out = Vec::with_capacity(lines.len() + 1);
            for (i, l) in lines.iter().enumerate() {
                if i != k || matches!(m, Mutation::DoubleLine(_)) {
                    out.push(*l);
                }
                if i == k && matches!(m, Mutation::DoubleLine(_)) {
                    out.push(*l);
                }
            }
            out.join("\n")
        }
        Mutation::Cut(f) => {
            let mut at = (text.len() as f64 * f) as usize;
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            text[..at].to_string()
        }
    }
}

/// Runs `coteleop run` on `scene` with `extra` for 0.05 s: its exit code,
/// or a test failure on a hang or a death by signal.
fn run_briefly(scene: &Path, extra: &[String], what: &str) -> i32 {
    let mut child = coteleop()
        .arg("run")
        .arg(scene)
        .args(["--duration", "0.05", "--no-record"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > HANG {
            let _ = child.kill();
            panic!("{what}: still running after {HANG:?}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let code = out
        .status
        .code()
        .unwrap_or_else(|| panic!("{what}: killed by a signal: {:?}\n{stderr}", out.status));
    assert!(matches!(code, 0..=2), "{what}: exit {code}\n{stderr}");
    if code == 2 {
        assert!(
            stderr.contains("error:"),
            "{what}: exit 2 without an error\n{stderr}"
        );
    }
    code
}

fn config() -> ProptestConfig {
    let default = ProptestConfig::default();
    let rng_seed = match std::env::var("PROPTEST_RNG_SEED") {
        Ok(_) => default.rng_seed,
        Err(_) => proptest::test_runner::RngSeed::Fixed(0x6d75_7461),
    };
    ProptestConfig {
        cases: std::env::var("MUTATION_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(40),
        rng_seed,
        failure_persistence: None,
        ..default
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_mutated_scene_runs_or_is_refused(
        scene in 0..SCENES.len(),
        mutations in proptest::collection::vec(mutation(), 1..4),
    ) {
        let text = std::fs::read_to_string(crate_path(&format!("scenes/{}.toml", SCENES[scene]))).unwrap();
        let mutated = mutations.iter().fold(text, |t, m| apply(&t, m, false));
        // In the scenes folder, where its relative paths resolve.
        let file = crate_path("scenes").join(format!(".mutated-{}-{}.toml", std::process::id(), SCENES[scene]));
        std::fs::write(&file, &mutated).unwrap();
        let what = format!("{} with {mutations:?}", SCENES[scene]);
        run_briefly(&file, &[], &what);
        let _ = std::fs::remove_file(&file);
    }

    #[test]
    fn a_mutated_robot_runs_or_is_refused(
        robot in 0..ROBOTS.len(),
        mutations in proptest::collection::vec(mutation(), 1..4),
    ) {
        let (robot, scene) = ROBOTS[robot];
        let text = std::fs::read_to_string(crate_path(&format!("robots/{robot}.urdf"))).unwrap();
        let mutated = mutations.iter().fold(text, |t, m| apply(&t, m, true));
        let file = crate_path("robots").join(format!(".mutated-{}-{robot}.urdf", std::process::id()));
        std::fs::write(&file, &mutated).unwrap();
        let what = format!("{robot} in {scene} with {mutations:?}");
        let set = format!("robots.slave1.urdf=\"{}\"", file.display());
        let extra = ["--set".to_string(), set];
        run_briefly(&crate_path(&format!("scenes/{scene}.toml")), &extra, &what);
        let _ = std::fs::remove_file(&file);
    }
}

#[test]
fn numbers_are_found_and_names_left_alone() {
    let t = "a = 1.5e-3\nb = [-2, 3]\nname = \"slave1\"\nxyz=\"0 0.5 -1\"";
    let found: Vec<&str> = numbers(t).iter().map(|&(a, b)| &t[a..b]).collect();
    assert_eq!(found, ["1.5e-3", "-2", "3", "0", "0.5", "-1"]);
}
