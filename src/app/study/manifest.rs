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
    /// The states of the shards found, by folder name.
    pub shards: BTreeMap<String, ShardState>,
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

    /// Writes it into `out` with every shard state found there. Refused if
    /// `out` holds another study or another base scene.
    pub fn write(mut self, out: &Path) -> Result<(), StudyError> {
        if let Some(old) = Self::read(out)?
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
    let mut states = BTreeMap::new();
    if let Ok(entries) = std::fs::read_dir(out) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with("shard=")
                && let Some(s) = ShardState::read(&e.path())
            {
                states.insert(name, s);
            }
        }
    }
    states
}
