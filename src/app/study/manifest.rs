//! `DIR/_manifest.json`, what the study folder holds, and each shard's
//! `shard=…/_state.json`. Each shard writes its own state; the manifest
//! gathers every state found, so shards running at once on other machines
//! may each rewrite it (`sweep merge` writes it last, from every state).

use super::StudyError;
use crate::files::write_text_atomically;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A shard's state, beside its part.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ShardState {
    /// Index, from 0.
    pub index: usize,
    /// Shards in all.
    pub count: usize,
    /// The shard's runs.
    pub runs_total: usize,
    /// Runs on disk.
    pub runs_done: usize,
    /// Runs on disk whose status is not `ok`.
    pub runs_failed: usize,
    /// Wall time of every execution of the shard so far, s.
    pub wall_time_s: f64,
    /// Every run is on disk.
    pub complete: bool,
}

/// `DIR/_manifest.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    /// The study file as given.
    pub study_file: String,
    /// Its content.
    pub study_text: String,
    /// SHA-256 of its content, hex.
    pub study_sha256: String,
    /// The coteleop that ran it.
    pub coteleop_version: String,
    /// The base scene.
    pub scene_file: String,
    /// SHA-256 of the base scene's content, hex.
    pub scene_sha256: String,
    /// Runs in the study.
    pub total_runs: usize,
    /// How the folder is sharded: fixed by the first shard that wrote it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sharding: Option<Sharding>,
    /// The states of the shards found, by folder name.
    pub shards: BTreeMap<String, ShardState>,
}

/// How a study folder is sharded, as its first shard wrote it: every later
/// shard (a resubmitted array task too) takes its count and array from here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sharding {
    /// Shards.
    pub count: usize,
    /// A Slurm array's first task id and step, when Slurm made the folder:
    /// a task's shard is (id - first) / step whatever array it is
    /// resubmitted in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_array: Option<(usize, usize)>,
}

/// The `shard=*` folders under `out`: their names and paths.
pub fn shard_folders(out: &Path) -> Vec<(String, std::path::PathBuf)> {
    let Ok(entries) = std::fs::read_dir(out) else {
        return Vec::new();
    };
    entries
        .flatten()
        .map(|e| (e.file_name().to_string_lossy().to_string(), e.path()))
        .filter(|(name, _)| name.starts_with("shard="))
        .collect()
}

/// The shard counts of the `shard=IIII-of-NNNN` folders under `out`.
pub fn shard_counts(out: &Path) -> std::collections::BTreeSet<usize> {
    shard_folders(out)
        .iter()
        .filter_map(|(name, _)| name.split_once("-of-")?.1.parse::<usize>().ok())
        .collect()
}

/// The manifest's name in a study folder.
pub const MANIFEST: &str = "_manifest.json";
/// A shard's state file in its folder.
pub const STATE: &str = "_state.json";

impl Manifest {
    /// The manifest of the study folder `out`, if it has one.
    pub fn read(out: &Path) -> Result<Option<Self>, StudyError> {
        let path = out.join(MANIFEST);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text)
                .map(Some)
                .map_err(|e| StudyError::Invalid {
                    file: path,
                    what: "--out".into(),
                    message: format!("not a study manifest ({e}); use another --out"),
                }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(StudyError::io(&path, e)),
        }
    }

    /// The sharding `out` already has: its manifest's record, else the
    /// count its shard folders carry (None: a new folder).
    pub fn sharding_of(out: &Path) -> Result<Option<Sharding>, StudyError> {
        if let Some(s) = Self::read(out)?.and_then(|m| m.sharding) {
            return Ok(Some(s));
        }
        let counts = shard_counts(out);
        Ok(counts.first().map(|&count| Sharding {
            count,
            slurm_array: None,
        }))
    }

    /// Refuses `out` if it holds another study or another base scene (read
    /// only: checked before anything is created in it); the manifest it
    /// holds, if any.
    pub fn check_compatible(&self, out: &Path) -> Result<Option<Self>, StudyError> {
        let old = Self::read(out)?;
        if let Some(old) = &old
            && (old.study_sha256 != self.study_sha256 || old.scene_sha256 != self.scene_sha256)
        {
            return Err(StudyError::Invalid {
                file: out.join(MANIFEST),
                what: "--out".into(),
                message: format!(
                    "this folder holds another study ({} with another {}); use another --out",
                    old.study_file,
                    if old.study_sha256 != self.study_sha256 {
                        "study file"
                    } else {
                        "base scene"
                    }
                ),
            });
        }
        Ok(old)
    }

    /// Writes it into `out` with every shard state found there, keeping
    /// the sharding an earlier shard recorded. Refused if `out` holds
    /// another study or another base scene.
    pub fn write(mut self, out: &Path) -> Result<(), StudyError> {
        if let Some(sharding) = self.check_compatible(out)?.and_then(|old| old.sharding) {
            self.sharding = Some(sharding);
        }
        self.shards = read_states(out);
        let text = serde_json::to_string_pretty(&self).unwrap_or_default();
        Ok(write_text_atomically(&out.join(MANIFEST), &text)?)
    }
}

impl ShardState {
    /// Writes it into the shard's folder.
    pub fn write(&self, dir: &Path) -> Result<(), StudyError> {
        let text = serde_json::to_string_pretty(self).unwrap_or_default();
        Ok(write_text_atomically(&dir.join(STATE), &text)?)
    }

    /// The state in a shard's folder, if readable.
    pub fn read(dir: &Path) -> Option<Self> {
        let text = std::fs::read_to_string(dir.join(STATE)).ok()?;
        serde_json::from_str(&text).ok()
    }
}

/// The states of every `shard=*` folder under `out`.
pub fn read_states(out: &Path) -> BTreeMap<String, ShardState> {
    shard_folders(out)
        .into_iter()
        .filter_map(|(name, path)| Some((name, ShardState::read(&path)?)))
        .collect()
}
