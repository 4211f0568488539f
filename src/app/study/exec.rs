//! Running a study: every point checked before the first run, the shard's
//! runs on `jobs` threads (one run per thread), each finished run appended
//! to the shard's journal at once, and the shard's table written as Parquet
//! when it stops, done or interrupted.
//!
//! On disk, under the output folder `DIR`:
//! - `DIR/_manifest.json`: the study, its hash, the coteleop version, the
//!   base scene's hash, the run count and every shard's state;
//! - `DIR/shard=IIII-of-NNNN/part.parquet`: the shard's table (Hive-style,
//!   so the folder reads as one table);
//! - `DIR/shard=IIII-of-NNNN/_runs.jsonl`: the journal of finished runs;
//! - `DIR/shard=IIII-of-NNNN/_state.json`: runs done, wall time, complete;
//! - `DIR/_recordings/run-NNNNNN.rrd` when the study records runs.
//!
//! Names starting with `_` or `.` are skipped by Parquet dataset readers
//! (pyarrow and so pandas, Spark): the folder reads as one table. A plain
//! `manifest.json` would make them try to read it as Parquet and fail.

use super::StudyError;
use super::journal::{Journal, JournalHead, RunRecord, RunStatus, ShardLock};
use super::manifest::{Manifest, ShardState};
use super::plan::{Plan, RunParams, Shard};
use super::progress::{Progress, ProgressMode};
use super::spec::{AxisValues, RecordRuns, Study};
use super::table::{Cell, ColumnKind, Table};
use crate::metrics::Summary;
use crate::scene::SceneError;
use crate::session::{RunError, RunOptions};
use crate::sim::Simulation;
use sha2::Digest;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Summary keys never made columns by default: they measure the machine,
/// not the run, and would make two executions of a study differ.
const MACHINE_KEYS: &[&str] = &[
    "wall_time_s",
    "real_time_factor",
    "realtime_late_steps",
    "realtime_max_lateness_ms",
    "realtime_step_p99_us",
];

/// Columns every table has besides the axes and the metrics.
const FIXED_COLUMNS: &[&str] = &["run", "seed", "status", "message", "wall_time_s"];

/// The most threads a shard runs on.
pub const MAX_JOBS: usize = 1024;

/// Failing runs listed per axis in an error (the rest are counted).
const LISTED_FAILURES: usize = 20;

/// A study ready to run: checked, planned, its columns fixed.
#[derive(Debug)]
pub struct Prepared {
    /// The study.
    pub study: Study,
    /// Its runs.
    pub plan: Plan,
    scene_text: String,
    metrics: Vec<(String, ColumnKind)>,
}

/// How to run a shard.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Runs at once (1 ..= [`MAX_JOBS`]).
    pub jobs: usize,
    /// Which runs.
    pub shard: Shard,
    /// Skip the runs the shard's journal has.
    pub resume: bool,
    /// How to show progress.
    pub progress: ProgressMode,
    /// Set (by a signal) to stop: runs in flight are abandoned.
    pub interrupt: Arc<AtomicBool>,
    /// The Slurm array this shard came from (its first task id and step),
    /// recorded in a new folder's manifest for resubmitted tasks.
    pub slurm_array: Option<(usize, usize)>,
}

/// How a shard ended.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardOutcome {
    /// The shard's runs.
    pub runs_total: usize,
    /// Runs on disk (this execution's and earlier ones').
    pub runs_done: usize,
    /// Runs skipped because the journal had them.
    pub runs_resumed: usize,
    /// Runs on disk whose status is not `ok`.
    pub runs_failed: usize,
    /// Whether the interrupt stopped it.
    pub interrupted: bool,
    /// The shard's table.
    pub part: PathBuf,
    /// Wall time of this execution, s.
    pub wall_time_s: f64,
}

/// SHA-256 of a text, hex.
pub(crate) fn sha256_hex(text: &str) -> String {
    sha2::Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The summary's optional keys that are not numbers: texts and the device
/// link's report (a test checks the others against real runs).
const OPTIONAL_NON_NUMBERS: [&str; 3] = ["rrd", "viewer", "device"];

/// The numeric and boolean keys of a summary, and their column types. An
/// optional value (null in the default summary) is a number unless it is
/// one of `rrd`, `viewer` or `device`.
pub fn summary_columns() -> Vec<(String, ColumnKind)> {
    let v = serde_json::to_value(Summary::default()).unwrap_or_default();
    let mut out = Vec::new();
    if let serde_json::Value::Object(m) = v {
        for (k, x) in m {
            let kind = match x {
                serde_json::Value::Bool(_) => ColumnKind::Bool,
                // Counts (steps, held_steps...) stay integers.
                serde_json::Value::Number(n) if n.is_u64() && !n.is_f64() => ColumnKind::UInt,
                serde_json::Value::Number(_) => ColumnKind::Float,
                serde_json::Value::Null if !OPTIONAL_NON_NUMBERS.contains(&k.as_str()) => {
                    ColumnKind::Float
                }
                _ => continue,
            };
            out.push((k, kind));
        }
    }
    out
}

/// The runs refused with one message: the first few, and how many in all.
#[derive(Default)]
struct Refused {
    listed: Vec<RunParams>,
    count: usize,
}

/// Runs that fail the scene's checks, kept bounded whatever the study's
/// size.
#[derive(Default)]
struct Failures {
    /// By axis at fault (none: no axis's key), then by message.
    by_axis: BTreeMap<Option<usize>, BTreeMap<String, Refused>>,
    /// Runs refused, in all and per axis at fault.
    runs: usize,
    runs_per_axis: BTreeMap<Option<usize>, usize>,
}

impl Prepared {
    /// Checks `study` whole before anything runs: the base scene with the
    /// study's `set`, the metric names, then every point compiled (on
    /// `jobs` threads) with its first seed. Every failing point is named,
    /// under the axis whose key the scene's error names.
    pub fn new(study: Study, jobs: usize) -> Result<Self, StudyError> {
        let bad = |what: &str, message: String| StudyError::Invalid {
            file: study.file.clone(),
            what: what.into(),
            message,
        };
        let scene_text = std::fs::read_to_string(&study.scene).map_err(|e| {
            bad(
                "scene",
                format!("cannot read the base scene {}: {e}", study.scene.display()),
            )
        })?;
        let base = crate::scene::load_str(&scene_text, &study.scene, &study.set).map_err(|e| {
            bad(
                "scene",
                format!("the base scene (with the study's set) is refused:\n{e}"),
            )
        })?;
        let all = summary_columns();
        let metrics = match &study.metrics {
            None => all
                .into_iter()
                .filter(|(k, _)| !MACHINE_KEYS.contains(&k.as_str()))
                .collect(),
            Some(names) => {
                let mut out: Vec<(String, ColumnKind)> = Vec::new();
                for n in names {
                    if FIXED_COLUMNS.contains(&n.as_str()) {
                        return Err(bad(
                            "metrics",
                            format!("'{n}' is a column of every table already; leave it out"),
                        ));
                    }
                    if out.iter().any(|(k, _)| k == n) {
                        return Err(bad(
                            "metrics",
                            format!("'{n}' is listed twice; list each key once"),
                        ));
                    }
                    match all.iter().find(|(k, _)| k == n) {
                        Some(c) => out.push(c.clone()),
                        None => {
                            return Err(bad(
                                "metrics",
                                format!(
                                    "'{n}' is not a numeric or boolean summary key; the keys are {}",
                                    all.iter()
                                        .map(|(k, _)| k.as_str())
                                        .collect::<Vec<_>>()
                                        .join(", ")
                                ),
                            ));
                        }
                    }
                }
                out
            }
        };
        let plan = Plan::new(&study, base.scene.sim.seed);
        let prepared = Self {
            study,
            plan,
            scene_text,
            metrics,
        };
        let firsts: Vec<usize> = prepared.plan.first_runs().collect();
        prepared.check_runs(&firsts, jobs, None)?;
        Ok(prepared)
    }

    /// The scene of a run, compiled.
    fn compile(
        &self,
        params: &RunParams,
    ) -> Result<crate::sim::SimModel, crate::scene::SceneErrors> {
        let sets = self.plan.overrides(&self.study, params);
        let loaded = crate::scene::load_str(&self.scene_text, &self.study.scene, &sets)?;
        crate::scene::compile(&loaded)
    }

    /// The axis whose key a scene error's field names.
    fn axis_of(&self, e: &SceneError) -> Option<usize> {
        let field = match e {
            SceneError::Invalid { field, .. } => field.as_str(),
            SceneError::Override { key, .. } => key.split('=').next().unwrap_or(""),
            SceneError::Io { .. } => "",
        };
        self.study.axes.iter().position(|a| {
            a.keys.iter().any(|k| {
                field == k
                    || field.starts_with(&format!("{k}."))
                    || k.starts_with(&format!("{field}."))
            })
        })
    }

    /// Compiles `runs` on `jobs` threads (stopping early if `interrupt` is
    /// set); the runs that fail, grouped by axis and message.
    fn check_runs(
        &self,
        runs: &[usize],
        jobs: usize,
        interrupt: Option<&AtomicBool>,
    ) -> Result<(), StudyError> {
        let next = AtomicUsize::new(0);
        let failures = std::sync::Mutex::new(Failures::default());
        let threads = jobs.clamp(1, MAX_JOBS).min(runs.len().max(1));
        std::thread::scope(|s| -> Result<(), StudyError> {
            for _ in 0..threads {
                std::thread::Builder::new()
                    .spawn_scoped(s, || {
                        loop {
                            if interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                                break;
                            }
                            let k = next.fetch_add(1, Ordering::Relaxed);
                            let Some(&run) = runs.get(k) else { break };
                            let params = self.plan.run(&self.study, run);
                            let Err(errors) = self.compile(&params) else {
                                continue;
                            };
                            let mut f = failures.lock().unwrap_or_else(|p| p.into_inner());
                            f.runs += 1;
                            let mut axes: Vec<Option<usize>> =
                                errors.0.iter().map(|e| self.axis_of(e)).collect();
                            axes.sort_unstable();
                            axes.dedup();
                            for a in axes {
                                *f.runs_per_axis.entry(a).or_default() += 1;
                            }
                            for e in &errors.0 {
                                let message = match e {
                                    SceneError::Invalid { field, message, .. } => {
                                        format!("{field}: {message}")
                                    }
                                    SceneError::Override { key, message, .. } => {
                                        format!("--set {key}: {message}")
                                    }
                                    SceneError::Io { message, .. } => message.clone(),
                                };
                                let entry = f
                                    .by_axis
                                    .entry(self.axis_of(e))
                                    .or_default()
                                    .entry(message)
                                    .or_default();
                                entry.count += 1;
                                if entry.listed.len() < LISTED_FAILURES {
                                    entry.listed.push(params.clone());
                                }
                            }
                        }
                    })
                    .map_err(|e| StudyError::Threads(e.to_string()))?;
            }
            Ok(())
        })?;
        let failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
        if failures.runs == 0 {
            return Ok(());
        }
        let file = self.study.file.display();
        let (total, what) = match runs.len() == self.plan.points() && self.plan.runs() != runs.len()
        {
            true => (runs.len(), "points"),
            false if self.study.seeds == 1 => (runs.len(), "points"),
            false => (runs.len(), "runs"),
        };
        let mut lines = Vec::new();
        for (axis, messages) in &failures.by_axis {
            let n = failures.runs_per_axis.get(axis).copied().unwrap_or(0);
            lines.push(match axis {
                Some(i) => format!(
                    "{file}: axis {} ({}): the scene refuses {n} of {total} {what}:",
                    i + 1,
                    self.study.axes[*i].label(),
                ),
                None => format!("{file}: the scene refuses {n} of {total} {what}:"),
            });
            for (message, Refused { listed, count }) in messages {
                let mut listed = listed.clone();
                listed.sort_by_key(|p| p.run);
                let at = if listed.len() == 1 {
                    self.run_label(&listed[0])
                } else if *count == total {
                    format!("every one of the {total} {what}")
                } else {
                    let shown: Vec<String> =
                        listed.iter().take(5).map(|p| self.run_label(p)).collect();
                    let more = count.saturating_sub(shown.len());
                    format!(
                        "{}{}",
                        shown.join("; "),
                        if more > 0 {
                            format!(" (and {more} more)")
                        } else {
                            String::new()
                        }
                    )
                };
                lines.push(format!("  at {at}: {message}"));
            }
        }
        Err(StudyError::Points(lines.join("\n")))
    }

    /// `key = value, ...` of a run's point, and its seed when it matters.
    fn run_label(&self, params: &RunParams) -> String {
        let mut s = self
            .study
            .axes
            .iter()
            .zip(&params.values)
            .map(|(a, v)| format!("{} = {v}", a.keys[0]))
            .collect::<Vec<_>>()
            .join(", ");
        if self.study.seeds > 1 {
            s.push_str(&format!(" (sim.seed = {})", params.seed));
        }
        s
    }

    /// The table's columns: run, seed, every axis key, status, message,
    /// wall time, the metrics.
    pub fn columns(&self) -> Vec<(String, ColumnKind)> {
        let mut c = vec![
            ("run".to_string(), ColumnKind::UInt),
            ("seed".to_string(), ColumnKind::UInt),
        ];
        for a in &self.study.axes {
            let kind = match &a.values {
                AxisValues::Linear { .. } | AxisValues::Log { .. } => ColumnKind::Float,
                AxisValues::List(v) => match &v[0] {
                    toml::Value::Boolean(_) => ColumnKind::Bool,
                    toml::Value::String(_) => ColumnKind::Text,
                    _ if v.iter().all(|x| x.is_integer()) => ColumnKind::Int,
                    _ => ColumnKind::Float,
                },
            };
            for k in &a.keys {
                // One type per key, however the values are spelled: a
                // number is Int64 only where the scene's own value is an
                // integer (encoder bits), else Float64 (`values = [0, 1]`
                // of a fraction is the same column as its linspace).
                let kind = match kind {
                    ColumnKind::Int if !self.scene_value_is_integer(k) => ColumnKind::Float,
                    other => other,
                };
                c.push((k.clone(), kind));
            }
        }
        c.push(("status".into(), ColumnKind::Text));
        c.push(("message".into(), ColumnKind::Text));
        c.push(("wall_time_s".into(), ColumnKind::Float));
        c.extend(self.metrics.iter().cloned());
        c
    }

    /// Whether the base scene (with the study's `set`) holds an integer at
    /// the dotted `key`; a key the scene leaves to its default is not.
    fn scene_value_is_integer(&self, key: &str) -> bool {
        let Ok(mut table) = toml::from_str::<toml::Table>(&self.scene_text) else {
            return false;
        };
        for set in &self.study.set {
            if let Ok((k, Some(v))) = crate::scene::parse_override(set)
                && k == key
            {
                return v.is_integer();
            }
        }
        let mut parts = key.split('.').peekable();
        while let Some(part) = parts.next() {
            let Some(v) = table.remove(part) else {
                return false;
            };
            match (v, parts.peek()) {
                (toml::Value::Table(t), Some(_)) => table = t,
                (v, None) => return v.is_integer(),
                _ => return false,
            }
        }
        false
    }

    fn row(&self, columns: &[(String, ColumnKind)], r: &RunRecord) -> Vec<Cell> {
        let params = self.plan.run(&self.study, r.run);
        let mut row = vec![Cell::UInt(r.run as u64), Cell::UInt(params.seed)];
        let mut col = 2;
        for (a, v) in self.study.axes.iter().zip(&params.values) {
            for _ in &a.keys {
                row.push(match (v, columns[col].1) {
                    (toml::Value::Integer(i), ColumnKind::Int) => Cell::Int(*i),
                    (toml::Value::Integer(i), _) => Cell::Float(*i as f64),
                    (toml::Value::Float(f), _) => Cell::Float(*f),
                    (toml::Value::Boolean(b), _) => Cell::Bool(*b),
                    (toml::Value::String(s), _) => Cell::Text(s.clone()),
                    (other, _) => Cell::Text(other.to_string()),
                });
                col += 1;
            }
        }
        row.push(Cell::Text(r.status.as_str().into()));
        row.push(r.message.clone().map_or(Cell::Null, Cell::Text));
        row.push(Cell::Float(r.wall_time_s));
        for ((_, kind), v) in self.metrics.iter().zip(&r.metrics) {
            row.push(match (kind, v) {
                (ColumnKind::Bool, serde_json::Value::Bool(b)) => Cell::Bool(*b),
                (ColumnKind::Float, serde_json::Value::Number(n)) => {
                    n.as_f64().map_or(Cell::Null, Cell::Float)
                }
                (ColumnKind::UInt, serde_json::Value::Number(n)) => {
                    n.as_u64().map_or(Cell::Null, Cell::UInt)
                }
                _ => Cell::Null,
            });
        }
        row
    }

    /// Runs one run; none if the interrupt stopped it (its recording, if
    /// any, is removed: the run is not on disk).
    fn execute(&self, run: usize, out: &Path, interrupt: &Arc<AtomicBool>) -> Option<RunRecord> {
        let t0 = std::time::Instant::now();
        let params = self.plan.run(&self.study, run);
        let record = match self.study.record {
            RecordRuns::All => true,
            RecordRuns::First => run == 0,
            RecordRuns::None => false,
        };
        let rrd = record.then(|| out.join("_recordings").join(format!("run-{run:06}.rrd")));
        let failed = |message: String| RunRecord {
            run,
            status: RunStatus::Failed,
            message: Some(message),
            wall_time_s: t0.elapsed().as_secs_f64(),
            metrics: vec![serde_json::Value::Null; self.metrics.len()],
        };
        let model = match self.compile(&params) {
            Ok(m) => m,
            Err(e) => return Some(failed(e.to_string())),
        };
        let mut sim = match Simulation::new(model) {
            Ok(s) => s,
            Err(e) => return Some(failed(e.to_string())),
        };
        if let Some(dir) = rrd.as_ref().and_then(|p| p.parent())
            && let Err(e) = std::fs::create_dir_all(dir)
        {
            return Some(failed(format!("{}: {e}", dir.display())));
        }
        let opts = RunOptions {
            rrd: rrd.clone(),
            progress: false,
            interrupt: Some(interrupt.clone()),
            profile: false,
            realtime: None,
            viewer: None,
            live_device: false,
        };
        let (status, message, summary, interrupted) = match crate::session::run(&mut sim, &opts) {
            Ok(out) => (RunStatus::Ok, None, out.summary, out.interrupted),
            Err(RunError::Diverged {
                source, summary, ..
            }) => (
                RunStatus::Diverged,
                Some(source.to_string()),
                *summary,
                false,
            ),
            Err(e) => return Some(failed(e.to_string())),
        };
        if interrupted {
            if let Some(p) = &rrd {
                let _ = std::fs::remove_file(p);
            }
            return None;
        }
        let value = serde_json::to_value(&summary).unwrap_or_default();
        Some(RunRecord {
            run,
            status,
            message,
            wall_time_s: t0.elapsed().as_secs_f64(),
            metrics: self
                .metrics
                .iter()
                .map(|(k, _)| value.get(k).cloned().unwrap_or(serde_json::Value::Null))
                .collect(),
        })
    }

    /// Times run `run` without writing anything: the setup (reading the
    /// scene, compiling it, loading the URDFs, building the plant) and the
    /// run itself, s.
    pub fn time_run(&self, run: usize) -> Result<(f64, f64), String> {
        let t0 = std::time::Instant::now();
        let params = self.plan.run(&self.study, run);
        let model = self.compile(&params).map_err(|e| e.to_string())?;
        let mut sim = Simulation::new(model).map_err(|e| e.to_string())?;
        let setup_s = t0.elapsed().as_secs_f64();
        let t1 = std::time::Instant::now();
        crate::session::run(&mut sim, &RunOptions::default()).map_err(|e| e.to_string())?;
        Ok((setup_s, t1.elapsed().as_secs_f64()))
    }

    fn manifest(&self) -> Manifest {
        Manifest {
            study_file: self.study.file.display().to_string(),
            study_text: self.study.text.clone(),
            study_sha256: sha256_hex(&self.study.text),
            coteleop_version: env!("CARGO_PKG_VERSION").to_string(),
            scene_file: self.study.scene.display().to_string(),
            scene_sha256: sha256_hex(&self.scene_text),
            total_runs: self.plan.runs(),
            sharding: None,
            shards: BTreeMap::new(),
        }
    }

    fn journal_head(&self, shard: Shard) -> JournalHead {
        JournalHead {
            study_sha256: sha256_hex(&self.study.text),
            scene_sha256: sha256_hex(&self.scene_text),
            coteleop_version: env!("CARGO_PKG_VERSION").to_string(),
            shard: shard.folder(),
            metrics: self.metrics.iter().map(|(k, _)| k.clone()).collect(),
        }
    }

    /// Runs this shard's runs that are not on disk yet, after compiling
    /// every one of them; writes its part, its state and the manifest when
    /// it stops (done or interrupted).
    pub fn run_shard(&self, opts: &SweepOptions) -> Result<ShardOutcome, StudyError> {
        let t0 = std::time::Instant::now();
        let shard = opts.shard;
        if !(1..=MAX_JOBS).contains(&opts.jobs) {
            return Err(StudyError::Invalid {
                file: self.study.file.clone(),
                what: "--jobs".into(),
                message: format!("must be between 1 and {MAX_JOBS}, got {}", opts.jobs),
            });
        }
        // Before anything is created: the folder is this study's, and
        // sharded the same way.
        self.manifest().check_compatible(&opts.out)?;
        if let Some(existing) = Manifest::sharding_of(&opts.out)?
            && existing.count != shard.count
        {
            return Err(StudyError::Invalid {
                file: opts.out.clone(),
                what: "--shard".into(),
                message: format!(
                    "this folder was made with {} shards, and this is shard {shard}; run its shards as I/{} (or the same array, resubmitted), or use another --out",
                    existing.count, existing.count
                ),
            });
        }
        let dir = opts.out.join(shard.folder());
        let journal_path = dir.join("_runs.jsonl");
        let head = self.journal_head(shard);
        if journal_path.exists() && !opts.resume {
            return Err(StudyError::Invalid {
                file: journal_path,
                what: "--out".into(),
                message: format!(
                    "shard {shard} of a study already ran in {}; pass --resume to continue it, or another --out",
                    opts.out.display()
                ),
            });
        }
        let mut done = Journal::read(&journal_path, &head)?;
        done.retain(|run, _| shard.owns(*run) && *run < self.plan.runs());
        let mine: Vec<usize> = (0..self.plan.runs()).filter(|&i| shard.owns(i)).collect();
        let todo: Vec<usize> = mine
            .iter()
            .copied()
            .filter(|r| !done.contains_key(r))
            .collect();
        // Every run of the shard compiled before the first starts: the
        // points' first seeds were checked by `new`, the other seeds' draws
        // are checked here.
        let other_seeds: Vec<usize> = todo
            .iter()
            .copied()
            .filter(|r| r % self.study.seeds != 0)
            .collect();
        self.check_runs(&other_seeds, opts.jobs, Some(&opts.interrupt))?;
        std::fs::create_dir_all(&dir).map_err(|e| StudyError::io(&dir, e))?;
        let _lock = ShardLock::take(&dir)?;
        let mut manifest = self.manifest();
        manifest.sharding = Some(super::manifest::Sharding {
            count: shard.count,
            slurm_array: opts.slurm_array,
        });
        manifest.write(&opts.out)?;
        let earlier_wall_s = ShardState::read(&dir).map_or(0.0, |s| s.wall_time_s);
        let mut journal = Journal::create(&journal_path, &head, done.values().cloned())?;
        let resumed = done.len();
        let failed_before = done.values().filter(|r| r.status != RunStatus::Ok).count();
        let mut progress = Progress::new(
            opts.progress,
            mine.len(),
            resumed,
            failed_before,
            todo.len(),
        );
        let next = AtomicUsize::new(0);
        let (tx, rx) = std::sync::mpsc::channel::<RunRecord>();
        let mut write_error = None;
        let threads = opts.jobs.min(todo.len().max(1));
        let spawned = std::thread::scope(|s| -> Result<(), StudyError> {
            let mut spawn_error = None;
            for _ in 0..threads {
                let tx = tx.clone();
                let (next, todo) = (&next, &todo);
                let worker = move || {
                    loop {
                        if opts.interrupt.load(Ordering::Relaxed) {
                            break;
                        }
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&run) = todo.get(k) else { break };
                        let Some(r) = self.execute(run, &opts.out, &opts.interrupt) else {
                            break;
                        };
                        if tx.send(r).is_err() {
                            break;
                        }
                    }
                };
                if let Err(e) = std::thread::Builder::new().spawn_scoped(s, worker) {
                    // Stop the threads already running; keep their runs.
                    opts.interrupt.store(true, Ordering::Relaxed);
                    spawn_error = Some(StudyError::Threads(e.to_string()));
                    break;
                }
            }
            drop(tx);
            for r in rx {
                if let Err(e) = journal.append(&r) {
                    // Stop the runs: what is not on disk would be lost.
                    write_error.get_or_insert(e);
                    opts.interrupt.store(true, Ordering::Relaxed);
                }
                progress.finished(r.status != RunStatus::Ok);
                done.insert(r.run, r);
            }
            spawn_error.map_or(Ok(()), Err)
        });
        progress.finish();
        let interrupted = opts.interrupt.load(Ordering::Relaxed);
        // The part: every run on disk, in run order.
        let columns = self.columns();
        let table = Table {
            rows: done.values().map(|r| self.row(&columns, r)).collect(),
            columns,
        };
        let part = dir.join("part.parquet");
        table.write_parquet(&part)?;
        let wall_time_s = t0.elapsed().as_secs_f64();
        let runs_failed = done.values().filter(|r| r.status != RunStatus::Ok).count();
        ShardState {
            index: shard.index,
            count: shard.count,
            runs_total: mine.len(),
            runs_done: done.len(),
            runs_failed,
            wall_time_s: earlier_wall_s + wall_time_s,
            complete: done.len() == mine.len(),
        }
        .write(&dir)?;
        self.manifest().write(&opts.out)?;
        spawned?;
        if let Some(e) = write_error {
            return Err(e);
        }
        Ok(ShardOutcome {
            runs_total: mine.len(),
            runs_done: done.len(),
            runs_resumed: resumed,
            runs_failed,
            interrupted,
            part,
            wall_time_s,
        })
    }
}
