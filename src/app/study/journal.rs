//! A shard's journal, `shard=…/_runs.jsonl`: a head line naming the study,
//! then one line per finished run, appended as each run ends (so a killed
//! shard loses only the runs in flight). A line a kill cut short does not
//! parse and its run is run again.

use super::StudyError;
use crate::files::write_atomically;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// It ran to its end.
    Ok,
    /// The simulation diverged; its metrics cover the steps before.
    Diverged,
    /// It could not be built or run (its metrics are null).
    Failed,
}

impl RunStatus {
    /// The table's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Ok => "ok",
            RunStatus::Diverged => "diverged",
            RunStatus::Failed => "failed",
        }
    }
}

/// One finished run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecord {
    /// Run index.
    pub run: usize,
    /// How it ended.
    pub status: RunStatus,
    /// Why it did not end `ok`.
    pub message: Option<String>,
    /// Wall time of the run (compile, build and run), s.
    pub wall_time_s: f64,
    /// Metric values in column order (numbers, booleans or null).
    pub metrics: Vec<serde_json::Value>,
}

/// The journal's first line: what the runs belong to. Resuming with any of
/// it changed would mix runs of two studies in one table.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct JournalHead {
    /// SHA-256 of the study file.
    pub study_sha256: String,
    /// SHA-256 of the base scene.
    pub scene_sha256: String,
    /// The coteleop that wrote it.
    pub coteleop_version: String,
    /// The shard's folder name.
    pub shard: String,
    /// The metric columns, in order.
    pub metrics: Vec<String>,
}

/// An open journal.
pub struct Journal {
    path: PathBuf,
    file: std::fs::File,
}

impl Journal {
    /// The runs of the journal at `path` that belong to `head` (none if
    /// there is no journal); an error if the journal belongs to another
    /// study, scene, version or shard.
    pub fn read(path: &Path, head: &JournalHead) -> Result<BTreeMap<usize, RunRecord>, StudyError> {
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
            Err(e) => return Err(StudyError::io(path, e)),
        };
        // Split on bytes: a kill may cut a multi-byte character too.
        let mut lines = bytes.split(|&b| b == b'\n');
        let found: Option<JournalHead> = lines.next().and_then(|l| serde_json::from_slice(l).ok());
        if found.as_ref() != Some(head) {
            let what = match &found {
                None => "it has no readable head line".to_string(),
                Some(f) if f.study_sha256 != head.study_sha256 => "the study file changed".into(),
                Some(f) if f.scene_sha256 != head.scene_sha256 => "the base scene changed".into(),
                Some(f) if f.coteleop_version != head.coteleop_version => format!(
                    "it was written by coteleop {}, this is {}",
                    f.coteleop_version, head.coteleop_version
                ),
                Some(f) if f.shard != head.shard => format!("it is {}'s", f.shard),
                Some(_) => "its metric columns differ".into(),
            };
            return Err(StudyError::Invalid {
                file: path.to_path_buf(),
                what: "--resume".into(),
                message: format!(
                    "this journal belongs to another run of the study ({what}); resume with the same study, scene, coteleop and --shard, or use another --out"
                ),
            });
        }
        let mut out = BTreeMap::new();
        for l in lines {
            if let Ok(r) = serde_json::from_slice::<RunRecord>(l)
                && r.metrics.len() == head.metrics.len()
            {
                out.insert(r.run, r);
            }
        }
        Ok(out)
    }

    /// Writes the journal anew with `head` and `runs` (only whole lines),
    /// then opens it for appending.
    pub fn create(
        path: &Path,
        head: &JournalHead,
        runs: impl Iterator<Item = RunRecord>,
    ) -> Result<Self, StudyError> {
        let mut text = line(head);
        for r in runs {
            text.push_str(&line(&r));
        }
        write_atomically(path, |f| f.write_all(text.as_bytes()))?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| StudyError::io(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Appends one finished run.
    pub fn append(&mut self, r: &RunRecord) -> Result<(), StudyError> {
        self.file
            .write_all(line(r).as_bytes())
            .map_err(|e| StudyError::io(&self.path, e))
    }
}

fn line(v: &impl Serialize) -> String {
    // Serializing these plain structs cannot fail.
    let mut s = serde_json::to_string(v).unwrap_or_default();
    s.push('\n');
    s
}

/// An exclusive lock on a shard's folder, so that two processes never run
/// the same shard into one journal (a requeued task overlapping the old
/// one); released when dropped.
pub struct ShardLock {
    _file: std::fs::File,
}

impl ShardLock {
    /// Takes the lock of `dir`, or says who holds it.
    pub fn take(dir: &Path) -> Result<Self, StudyError> {
        let path = dir.join("_lock");
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| StudyError::io(&path, e))?;
        #[cfg(unix)]
        {
            use std::os::unix::io::AsRawFd;
            // SAFETY: flock on a file descriptor this function owns.
            let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
            if rc != 0 {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                return Err(StudyError::Invalid {
                    file: path,
                    what: "--shard".into(),
                    message: format!(
                        "this shard is running in another process ({}); wait for it to end, or stop it",
                        holder.trim()
                    ),
                });
            }
        }
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
        let _ = file.set_len(0);
        let _ = write!(file, "pid {} on {}", std::process::id(), host.trim());
        Ok(Self { _file: file })
    }
}
