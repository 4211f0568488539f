//! Studies: a base scene run over a space of parameters (a grid, random or
//! Latin-hypercube samples of its keys) and seeds, on every core or as one
//! shard of a batch engine's array job, with one row per run in a Parquet
//! table.
//!
//! [`spec`] reads the study file, [`plan`] says which parameters and seed
//! run `i` has (a pure function of the file and `i`) and which shard owns
//! it, [`exec`] checks every point, runs a shard and merges the shards, and
//! [`table`] writes and reads the tables.

pub mod exec;
pub(crate) mod journal;
pub(crate) mod manifest;
pub mod merge;
pub mod plan;
pub(crate) mod progress;
pub mod spec;
pub mod table;

pub use exec::{Prepared, ShardOutcome, SweepOptions};
pub use manifest::Sharding;
pub use merge::{compare, merge};
pub use plan::{Plan, Shard};
pub use progress::ProgressMode;
pub use spec::Study;

use std::path::{Path, PathBuf};

/// The folder a study writes into when none is given: `out/<study name>`.
pub fn default_out(study_path: &Path) -> PathBuf {
    PathBuf::from("out").join(
        study_path
            .file_stem()
            .map_or("study".into(), |n| n.to_string_lossy().to_string()),
    )
}

/// Where `sweep merge` writes a study folder's table when not told:
/// `<dir>.parquet`, beside the folder (never inside the dataset).
pub fn merged_table_beside(dir: &Path) -> PathBuf {
    let name = dir
        .file_name()
        .unwrap_or_else(|| std::ffi::OsStr::new("study"));
    dir.with_file_name(crate::files::name_with_suffix(name, ".parquet"))
}

/// How the study folder `out` is sharded, if it exists: what its first
/// shard recorded, else the count its shard folders carry.
pub fn folder_sharding(out: &Path) -> Result<Option<Sharding>, StudyError> {
    manifest::Manifest::sharding_of(out)
}

/// Why a study cannot run (or a shard's files cannot be used).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// A file that cannot be read or written.
    #[error("{file}: {message}")]
    Io {
        /// The file.
        file: PathBuf,
        /// What failed.
        message: String,
    },
    /// A study value that cannot be used.
    #[error("{file}: {what}: {message}")]
    Invalid {
        /// The study file (or the shard file at fault).
        file: PathBuf,
        /// The study key, axis or option at fault.
        what: String,
        /// What is wrong and what to do.
        message: String,
    },
    /// Points of the study that the scene refuses, one line each, grouped
    /// by the axis at fault.
    #[error("{0}")]
    Points(String),
    /// A study folder whose shards are not all complete yet.
    #[error("{0}")]
    Incomplete(String),
    /// The threads of the runs could not be started.
    #[error("cannot start the runs' threads: {0}; lower --jobs")]
    Threads(String),
    /// A signal stopped a benchmark's study before it finished.
    #[error("stopped by a signal before the study finished")]
    Interrupted,
    /// A run that a benchmark needed could not run.
    #[error("run {run}: {message}")]
    Run {
        /// Run index.
        run: usize,
        /// Why.
        message: String,
    },
}

impl StudyError {
    /// An I/O error on `file`.
    pub fn io(file: &std::path::Path, e: impl std::fmt::Display) -> Self {
        StudyError::Io {
            file: file.to_path_buf(),
            message: e.to_string(),
        }
    }
}

impl From<crate::files::WriteError> for StudyError {
    fn from(e: crate::files::WriteError) -> Self {
        StudyError::Io {
            file: e.path,
            message: e.message,
        }
    }
}
