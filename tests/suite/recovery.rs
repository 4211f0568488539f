//! `coteleop recover` turns a killed run's `.rrd.partial` (no footer) into
//! a finalized recording: every message before the cut, a footer with its
//! manifests, the simulated time it holds said; bad input leaves no file.

use crate::common::{RrdChunk, coteleop, crate_path, read_rrd, rrd_chunk, temp_dir};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

/// Whether the file decodes whole and ends with a footer holding manifests.
fn has_footer(path: &Path) -> bool {
    use re_log_encoding::DecoderApp;
    let file = std::fs::File::open(path).unwrap();
    let mut decoder = DecoderApp::decode_lazy(std::io::BufReader::new(file));
    for msg in decoder.by_ref() {
        let _ = msg.unwrap();
    }
    decoder.rrd_manifests().is_ok_and(|m| !m.is_empty())
}

/// The chunks of every message that decodes, up to the first that does not.
fn chunks_until_cut(path: &Path) -> Vec<RrdChunk> {
    use re_log_encoding::DecoderApp;
    let file = std::fs::File::open(path).unwrap();
    DecoderApp::decode_lazy(std::io::BufReader::new(file))
        .map_while(Result::ok)
        .flat_map(|m| rrd_chunk(&m).unwrap())
        .collect()
}

/// The latest `sim_time` of `entity`'s rows.
fn last_time_s(path: &Path, entity: &str) -> f64 {
    let data = coteleop::app::plot::recording::read(path).unwrap();
    *data.series[entity]
        .times_s
        .last()
        .expect("the entity has rows")
}

/// The latest `sim_time` of any row (poses included, which are written in
/// their own batches).
fn latest_time_s(chunks: &[RrdChunk]) -> f64 {
    chunks
        .iter()
        .filter_map(|c| c.last_time_s)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// A paper_sim run killed with SIGKILL once its `.partial` holds `bytes`
/// (10 s of paper_sim's signals are about 5 MB): the partial.
fn killed_run(dir: &Path, bytes: u64) -> std::path::PathBuf {
    let rrd = dir.join("run.rrd");
    let mut child = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", "600", "--rrd"])
        .arg(&rrd)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let partial = dir.join("run.rrd.partial");
    let t0 = std::time::Instant::now();
    while std::fs::metadata(&partial).map_or(0, |m| m.len()) < bytes {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run wrote nothing"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(partial.exists() && !rrd.exists());
    partial
}

fn recover(args: &[&Path]) -> (Option<i32>, String, String) {
    let out = coteleop().arg("recover").args(args).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_killed_run_is_recovered_into_a_finalized_recording() {
    let dir = temp_dir("recover-killed");
    let partial = killed_run(&dir, 15_000_000);
    assert!(!has_footer(&partial), "a killed run's file has no footer");
    let (code, stdout, stderr) = recover(&[&partial]);
    assert_eq!(code, Some(0), "{stderr}");
    let out = dir.join("run.rrd");
    assert!(has_footer(&out), "the recovered file has its footer");
    // Every message the partial held, none changed.
    let (before, after) = (chunks_until_cut(&partial), read_rrd(&out).unwrap());
    assert_eq!(before.len(), after.len());
    for (a, b) in before.iter().zip(&after) {
        assert_eq!(
            (&a.entity, a.rows, &a.scalars),
            (&b.entity, b.rows, &b.scalars)
        );
    }
    // It says how much simulated time it holds: the latest row's.
    let t = latest_time_s(&after);
    assert!(last_time_s(&out, "/signals/robots/slave1/tau") > 1.0);
    assert!(stdout.contains(&format!("up to {t:.3} s")), "{stdout}");
    // Rerun's own check, where its command line is installed.
    match Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(&out)
        .output()
    {
        Ok(v) => {
            assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
            let on_partial = Command::new("rerun")
                .args(["rrd", "verify"])
                .arg(&partial)
                .output()
                .unwrap();
            assert!(!on_partial.status.success(), "rerun rejects the partial");
        }
        Err(_) => eprintln!("rerun CLI not installed: checked with the decoder only"),
    }
    // A second recovery does not overwrite the first.
    let (code, _, stderr) = recover(&[&partial]);
    assert_eq!(code, Some(2));
    assert!(
        stderr.contains("exists") && stderr.contains("-o"),
        "{stderr}"
    );
}

#[test]
fn a_file_cut_inside_a_message_keeps_every_whole_message_before_the_cut() {
    let dir = temp_dir("recover-cut");
    let partial = killed_run(&dir, 8_000_000);
    let bytes = std::fs::read(&partial).unwrap();
    let whole = chunks_until_cut(&partial);
    // Cut at two thirds, almost surely inside a message.
    let cut = dir.join("cut.rrd.partial");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = dir.join("cut-recovered.rrd");
    let (code, stdout, stderr) = recover(&[&cut, Path::new("-o"), &out]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(has_footer(&out));
    let kept = read_rrd(&out).unwrap();
    assert!(
        kept.len() > 10 && kept.len() < whole.len(),
        "{} of {}",
        kept.len(),
        whole.len()
    );
    for (a, b) in kept.iter().zip(&whole) {
        assert_eq!(
            (&a.entity, a.rows, &a.scalars),
            (&b.entity, b.rows, &b.scalars)
        );
    }
    assert!(stdout.contains("cut"), "{stdout}");
}

#[test]
fn what_is_not_a_recording_is_refused_and_leaves_no_file() {
    let dir = temp_dir("recover-bad");
    let junk = dir.join("junk.rrd.partial");
    std::fs::write(&junk, b"this is not a recording at all").unwrap();
    let out = dir.join("junk.rrd");
    let (code, _, stderr) = recover(&[&junk]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("junk.rrd.partial") && stderr.contains("not a Rerun recording"),
        "{stderr}"
    );
    assert!(!out.exists());
    let empty = dir.join("empty.rrd.partial");
    std::fs::write(&empty, b"").unwrap();
    let (code, _, stderr) = recover(&[&empty]);
    assert_eq!(code, Some(2), "{stderr}");
    let (code, _, stderr) = recover(&[&dir.join("missing.rrd.partial")]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("missing.rrd.partial"), "{stderr}");
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 2, "{left:?}");
}

#[test]
fn the_default_output_drops_partial() {
    use coteleop::record::recover::default_output;
    use std::os::unix::ffi::OsStrExt;
    // A name that is not UTF-8 keeps its bytes.
    let odd = |b: &[u8]| Path::new(std::ffi::OsStr::from_bytes(b)).to_path_buf();
    assert_eq!(
        default_output(&odd(b"k_\xff.rrd.partial")),
        odd(b"k_\xff.rrd")
    );
    assert_eq!(
        default_output(&odd(b"k_\xff.rrd")),
        odd(b"k_\xff.recovered.rrd")
    );
    assert_eq!(
        default_output(Path::new("a/run.rrd.partial")),
        Path::new("a/run.rrd")
    );
    assert_eq!(
        default_output(Path::new("run.rrd")),
        Path::new("run.recovered.rrd")
    );
    assert_eq!(
        default_output(Path::new("x.bin")),
        Path::new("x.bin.recovered.rrd")
    );
}

#[test]
fn a_file_cut_before_its_first_data_chunk_is_refused() {
    use re_log_encoding::DecoderApp;
    let dir = temp_dir("recover-no-data");
    let whole = dir.join("whole.rrd");
    crate::common::record("scenes/paper_sim.toml", "0.1", &whole);
    // The bytes up to the end of the first message (the store's info).
    let bytes = std::fs::read(&whole).unwrap();
    let mut decoder = DecoderApp::decode_lazy(std::io::Cursor::new(bytes.clone()));
    let first = decoder.next().unwrap().unwrap();
    assert!(
        !matches!(first, re_log_types::LogMsg::ArrowMsg(..)),
        "the first message is not data"
    );
    let cut_at = decoder.num_bytes_processed() as usize;
    let partial = dir.join("cut.rrd.partial");
    std::fs::write(&partial, &bytes[..cut_at]).unwrap();
    let (code, stdout, stderr) = recover(&[&partial]);
    assert_eq!(code, Some(2), "{stdout}{stderr}");
    assert!(stderr.contains("no data before the cut"), "{stderr}");
    assert!(!dir.join("cut.rrd").exists());
}

/// SIGTERM while `recover` writes its output: the hidden temporary is
/// removed, nothing is at the output path, and the exit status is 143.
#[test]
fn a_signal_during_recover_leaves_no_hidden_file() {
    let dir = temp_dir("recover-signal");
    let partial = killed_run(&dir, 15_000_000);
    let hidden = |d: &Path| {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .filter(|n| n.starts_with('.') && n.ends_with(".partial"))
            .count()
    };
    let out = dir.join("out.rrd");
    let mut stopped = false;
    for _ in 0..5 {
        let mut child = coteleop()
            .arg("recover")
            .arg(&partial)
            .arg("-o")
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Once the output's temporary exists, stop it.
        while hidden(&dir) == 0 && child.try_wait().unwrap().is_none() {
            std::thread::sleep(Duration::from_micros(200));
        }
        if child.try_wait().unwrap().is_none() {
            unsafe {
                libc::kill(child.id() as i32, libc::SIGTERM);
            }
        }
        let status = child.wait_with_output().unwrap();
        if status.status.code() == Some(143) {
            stopped = true;
            assert!(
                String::from_utf8_lossy(&status.stderr).contains("SIGTERM"),
                "{status:?}"
            );
            break;
        }
        // It finished first: try again from scratch.
        let _ = std::fs::remove_file(&out);
    }
    assert!(stopped, "recover always finished before the signal");
    assert_eq!(hidden(&dir), 0, "a hidden half-written file is left");
    assert!(!out.exists());
}
