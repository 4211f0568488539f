//! Running a study: every point checked before the first run, the shard's
//! runs on `jobs` threads (one run per thread), each finished run appended
//! to the shard's journal at once (so a killed study loses only the runs in
//! flight), and the shard's table written as Parquet when it stops.
//!
//! On disk, under the output folder `DIR`:
//! - `DIR/_manifest.json`: the study, its hash, the coteleop version, the
//!   base scene's hash, the run count and every shard's state;
//! - `DIR/shard=IIII-of-NNNN/part.parquet`: the shard's table (Hive-style,
//!   so the folder reads as one table);
//! - `DIR/shard=IIII-of-NNNN/_runs.jsonl`: the journal of finished runs;
//! - `DIR/shard=IIII-of-NNNN/_state.json`: runs done, wall time, complete;
//! - `DIR/recordings/run-NNNNNN.rrd` when the study records runs.
//!
//! Files starting with `_` are skipped by Parquet dataset readers (pyarrow
//! and so pandas, Spark): the folder reads as one table. A plain
//! `manifest.json` would make them try to read it as Parquet and fail.

use super::StudyError;
use super::plan::{Plan, RunParams, Shard};
use super::spec::{AxisValues, RecordRuns, Study};
use super::table::{Cell, ColumnKind, Table, write_atomically};
use crate::metrics::Summary;
use crate::runner::{RunError, RunOptions, Simulation};
use crate::scene::SceneError;
use serde::{Deserialize, Serialize};
use sha2::Digest;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Summary keys never made columns by default: they measure the machine,
/// not the run, and would make two executions of a study differ.
const MACHINE_KEYS: &[&str] = &["wall_time_s", "real_time_factor"];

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
    /// Runs at once.
    pub jobs: usize,
    /// Which runs.
    pub shard: Shard,
    /// Skip the runs the shard's journal has.
    pub resume: bool,
    /// How to show progress.
    pub progress: ProgressMode,
    /// Set (by a signal) to stop: runs in flight are abandoned.
    pub interrupt: Arc<AtomicBool>,
}

/// How a shard shows its progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressMode {
    /// A bar with runs done, failed and the ETA (on a terminal).
    Bar,
    /// A plain line every few seconds (in a log).
    Lines,
    /// Nothing.
    Quiet,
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

/// One finished run, as the journal keeps it.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct RunRecord {
    run: usize,
    status: String,
    message: Option<String>,
    wall_time_s: f64,
    /// Metric values in column order (numbers, booleans or null).
    metrics: Vec<serde_json::Value>,
}

/// The journal's first line: which study it belongs to.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
struct JournalHead {
    study_sha256: String,
    shard: String,
}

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

fn sha256_hex(text: &str) -> String {
    sha2::Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn io(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        file: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The numeric and boolean keys of a summary, and their column types.
pub fn summary_columns() -> Vec<(String, ColumnKind)> {
    let v = serde_json::to_value(Summary::default()).unwrap_or_default();
    let mut out = Vec::new();
    if let serde_json::Value::Object(m) = v {
        for (k, x) in m {
            let kind = match x {
                serde_json::Value::Bool(_) => ColumnKind::Bool,
                // Every optional summary value is a number.
                serde_json::Value::Number(_) | serde_json::Value::Null if k != "rrd" => {
                    ColumnKind::Float
                }
                _ => continue,
            };
            out.push((k, kind));
        }
    }
    out
}

impl Prepared {
    /// Checks `study` whole before anything runs: the base scene with the
    /// study's `set`, the metric names, then every point compiled (on
    /// `jobs` threads) with its first seed. Every failing point is named,
    /// under the axis whose key the scene's error names.
    pub fn new(study: Study, jobs: usize) -> Result<Self, StudyError> {
        let scene_text =
            std::fs::read_to_string(&study.scene).map_err(|e| StudyError::Invalid {
                file: study.file.clone(),
                what: "scene".into(),
                message: format!("cannot read the base scene {}: {e}", study.scene.display()),
            })?;
        let base = crate::scene::load_str(&scene_text, &study.scene, &study.set).map_err(|e| {
            StudyError::Invalid {
                file: study.file.clone(),
                what: "scene".into(),
                message: format!("the base scene (with the study's set) is refused:\n{e}"),
            }
        })?;
        let metrics = match &study.metrics {
            None => summary_columns()
                .into_iter()
                .filter(|(k, _)| !MACHINE_KEYS.contains(&k.as_str()))
                .collect(),
            Some(names) => {
                let all = summary_columns();
                let mut out = Vec::new();
                for n in names {
                    match all.iter().find(|(k, _)| k == n) {
                        Some(c) => out.push(c.clone()),
                        None => {
                            return Err(StudyError::Invalid {
                                file: study.file.clone(),
                                what: "metrics".into(),
                                message: format!(
                                    "'{n}' is not a numeric or boolean summary key; the keys are {}",
                                    all.iter()
                                        .map(|(k, _)| k.as_str())
                                        .collect::<Vec<_>>()
                                        .join(", ")
                                ),
                            });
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
        prepared.check_runs(&firsts, jobs)?;
        Ok(prepared)
    }

    /// The scene of a run, compiled.
    fn compile(
        &self,
        params: &RunParams,
    ) -> Result<crate::compile::SimModel, crate::scene::SceneErrors> {
        let sets = self.plan.overrides(&self.study, params);
        let loaded = crate::scene::load_str(&self.scene_text, &self.study.scene, &sets)?;
        crate::compile::compile(&loaded)
    }

    /// Compiles `runs` on `jobs` threads; every failing one named, under
    /// the axis whose key the scene's error names.
    fn check_runs(&self, runs: &[usize], jobs: usize) -> Result<(), StudyError> {
        let firsts = runs;
        let next = AtomicUsize::new(0);
        let failures = std::sync::Mutex::new(Vec::new());
        std::thread::scope(|s| {
            for _ in 0..jobs.max(1).min(firsts.len()) {
                s.spawn(|| {
                    loop {
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&run) = firsts.get(k) else { break };
                        let params = self.plan.run(&self.study, run);
                        if let Err(e) = self.compile(&params) {
                            failures
                                .lock()
                                .unwrap_or_else(|p| p.into_inner())
                                .push((params, e));
                        }
                    }
                });
            }
        });
        let mut failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
        if failures.is_empty() {
            return Ok(());
        }
        failures.sort_by_key(|(p, _)| p.run);
        // Group by the axis the scene's errors name.
        let mut by_axis: BTreeMap<Option<usize>, Vec<String>> = BTreeMap::new();
        for (params, errors) in &failures {
            for e in &errors.0 {
                let field = match e {
                    SceneError::Invalid { field, .. } => field.as_str(),
                    SceneError::Override { key, .. } => key.split('=').next().unwrap_or(""),
                    SceneError::Io { .. } => "",
                };
                let axis = self.study.axes.iter().position(|a| {
                    a.keys.iter().any(|k| {
                        field == k
                            || field.starts_with(&format!("{k}."))
                            || k.starts_with(&format!("{field}."))
                    })
                });
                let message = match e {
                    SceneError::Invalid { field, message, .. } => format!("{field}: {message}"),
                    SceneError::Override { key, message, .. } => format!("--set {key}: {message}"),
                    SceneError::Io { message, .. } => message.clone(),
                };
                let seed = if self.study.seeds > 1 {
                    format!(" (sim.seed = {})", params.seed)
                } else {
                    String::new()
                };
                by_axis.entry(axis).or_default().push(format!(
                    "  at {}{seed}: {message}",
                    self.point_label(params)
                ));
            }
        }
        let points = self.plan.points();
        let failed_points = {
            let mut p: Vec<usize> = failures.iter().map(|(p, _)| p.point).collect();
            p.dedup();
            p.len()
        };
        let mut lines = Vec::new();
        for (axis, msgs) in by_axis {
            let head = match axis {
                Some(i) => format!(
                    "{}: axis {} ({}): {failed_points} of {points} points fail the scene's checks; change the axis's values so that every point is valid:",
                    self.study.file.display(),
                    i + 1,
                    self.study.axes[i].label()
                ),
                None => format!(
                    "{}: {failed_points} of {points} points fail the scene's checks:",
                    self.study.file.display()
                ),
            };
            lines.push(head);
            let shown = msgs.len().min(20);
            lines.extend(msgs[..shown].iter().cloned());
            if msgs.len() > shown {
                lines.push(format!("  ... and {} more", msgs.len() - shown));
            }
        }
        Err(StudyError::Points(lines.join("\n")))
    }

    /// `key = value, ...` of a run's point.
    fn point_label(&self, params: &RunParams) -> String {
        self.study
            .axes
            .iter()
            .zip(&params.values)
            .map(|(a, v)| format!("{} = {v}", a.keys[0]))
            .collect::<Vec<_>>()
            .join(", ")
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
                c.push((k.clone(), kind));
            }
        }
        c.push(("status".into(), ColumnKind::Text));
        c.push(("message".into(), ColumnKind::Text));
        c.push(("wall_time_s".into(), ColumnKind::Float));
        c.extend(self.metrics.iter().cloned());
        c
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
        row.push(Cell::Text(r.status.clone()));
        row.push(r.message.clone().map_or(Cell::Null, Cell::Text));
        row.push(Cell::Float(r.wall_time_s));
        for ((_, kind), v) in self.metrics.iter().zip(&r.metrics) {
            row.push(match (kind, v) {
                (ColumnKind::Bool, serde_json::Value::Bool(b)) => Cell::Bool(*b),
                (ColumnKind::Float, serde_json::Value::Number(n)) => {
                    n.as_f64().map_or(Cell::Null, Cell::Float)
                }
                _ => Cell::Null,
            });
        }
        row
    }

    /// Runs one run; none if the interrupt stopped it.
    fn execute(&self, run: usize, out: &Path, interrupt: &Arc<AtomicBool>) -> Option<RunRecord> {
        let t0 = std::time::Instant::now();
        let params = self.plan.run(&self.study, run);
        let record = match self.study.record {
            RecordRuns::All => true,
            RecordRuns::First => run == 0,
            RecordRuns::None => false,
        };
        let rrd = record.then(|| out.join("recordings").join(format!("run-{run:06}.rrd")));
        let failed = |message: String| RunRecord {
            run,
            status: "failed".into(),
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
        let opts = RunOptions {
            rrd,
            progress: false,
            interrupt: Some(interrupt.clone()),
            profile: false,
        };
        let (status, message, summary) = match sim.run(&opts) {
            Ok(s) => ("ok", None, s),
            Err(RunError::Diverged {
                source, summary, ..
            }) => ("diverged", Some(source.to_string()), *summary),
            Err(e) => return Some(failed(e.to_string())),
        };
        if sim.interrupted {
            return None;
        }
        let value = serde_json::to_value(&summary).unwrap_or_default();
        Some(RunRecord {
            run,
            status: status.into(),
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
        sim.run(&RunOptions::default()).map_err(|e| e.to_string())?;
        Ok((setup_s, t1.elapsed().as_secs_f64()))
    }

    fn study_hash(&self) -> String {
        sha256_hex(&self.study.text)
    }

    /// Runs this shard's runs that are not on disk yet; writes its part,
    /// its state and the manifest when it stops (done or interrupted).
    pub fn run_shard(&self, opts: &SweepOptions) -> Result<ShardOutcome, StudyError> {
        let t0 = std::time::Instant::now();
        let shard = opts.shard;
        let dir = opts.out.join(shard.folder());
        let journal_path = dir.join("_runs.jsonl");
        let state_path = dir.join("_state.json");
        let head = JournalHead {
            study_sha256: self.study_hash(),
            shard: shard.folder(),
        };
        let mine: Vec<usize> = (0..self.plan.runs()).filter(|&i| shard.owns(i)).collect();
        let mut done: BTreeMap<usize, RunRecord> = BTreeMap::new();
        let mut earlier_wall_s = 0.0;
        if journal_path.exists() {
            if !opts.resume {
                return Err(StudyError::Invalid {
                    file: journal_path.clone(),
                    what: "--out".into(),
                    message: format!(
                        "shard {shard} of a study already ran in {}; pass --resume to continue it, or another --out",
                        opts.out.display()
                    ),
                });
            }
            done = self.read_journal(&journal_path, &head)?;
            done.retain(|run, _| shard.owns(*run) && *run < self.plan.runs());
            if let Ok(text) = std::fs::read_to_string(&state_path)
                && let Ok(s) = serde_json::from_str::<ShardState>(&text)
            {
                earlier_wall_s = s.wall_time_s;
            }
        }
        let todo: Vec<usize> = mine
            .iter()
            .copied()
            .filter(|r| !done.contains_key(r))
            .collect();
        // Every run of the shard compiled before the first starts (its
        // seeds' draws too; the points were checked with their first seed).
        self.check_runs(&todo, opts.jobs)?;
        std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
        self.write_manifest(&opts.out)?;
        // The journal again, with only whole lines (a kill may have cut the last).
        let mut text = serde_json::to_string(&head).unwrap_or_default();
        text.push('\n');
        for r in done.values() {
            text.push_str(&serde_json::to_string(r).unwrap_or_default());
            text.push('\n');
        }
        write_atomically(&journal_path, |f| {
            f.write_all(text.as_bytes()).map_err(|e| e.to_string())
        })?;
        let mut journal = std::fs::OpenOptions::new()
            .append(true)
            .open(&journal_path)
            .map_err(|e| io(&journal_path, e))?;
        let resumed = done.len();
        let mut progress = Progress::new(opts.progress, mine.len(), resumed, todo.len());
        progress.failed = done.values().filter(|r| r.status != "ok").count();
        let next = AtomicUsize::new(0);
        let (tx, rx) = std::sync::mpsc::channel::<RunRecord>();
        let mut write_error = None;
        std::thread::scope(|s| {
            for _ in 0..opts.jobs.max(1).min(todo.len().max(1)) {
                let tx = tx.clone();
                let next = &next;
                let todo = &todo;
                s.spawn(move || {
                    loop {
                        if opts.interrupt.load(Ordering::Relaxed) {
                            break;
                        }
                        let k = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&run) = todo.get(k) else { break };
                        match self.execute(run, &opts.out, &opts.interrupt) {
                            Some(r) => {
                                if tx.send(r).is_err() {
                                    break;
                                }
                            }
                            None => break,
                        }
                    }
                });
            }
            drop(tx);
            for r in rx {
                let mut line = serde_json::to_string(&r).unwrap_or_default();
                line.push('\n');
                if let Err(e) = journal.write_all(line.as_bytes()) {
                    // Stop the runs: what is not on disk would be lost.
                    write_error.get_or_insert(io(&journal_path, e));
                    opts.interrupt.store(true, Ordering::Relaxed);
                }
                progress.finished(r.status != "ok");
                done.insert(r.run, r);
            }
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
        let runs_failed = done.values().filter(|r| r.status != "ok").count();
        let state = ShardState {
            index: shard.index,
            count: shard.count,
            runs_total: mine.len(),
            runs_done: done.len(),
            runs_failed,
            wall_time_s: earlier_wall_s + wall_time_s,
            complete: done.len() == mine.len(),
        };
        let text = serde_json::to_string_pretty(&state).unwrap_or_default();
        write_atomically(&state_path, |f| {
            f.write_all(text.as_bytes()).map_err(|e| e.to_string())
        })?;
        self.write_manifest(&opts.out)?;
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

    fn read_journal(
        &self,
        path: &Path,
        head: &JournalHead,
    ) -> Result<BTreeMap<usize, RunRecord>, StudyError> {
        let text = std::fs::read_to_string(path).map_err(|e| io(path, e))?;
        let mut lines = text.lines();
        let found: Option<JournalHead> = lines.next().and_then(|l| serde_json::from_str(l).ok());
        if found.as_ref() != Some(head) {
            return Err(StudyError::Invalid {
                file: path.to_path_buf(),
                what: "--resume".into(),
                message: "this journal belongs to another study or shard (its study hash or shard differs); resume with the same study file and --shard, or use another --out".into(),
            });
        }
        let mut out = BTreeMap::new();
        for l in lines {
            // A line cut by a kill does not parse: that run is run again.
            if let Ok(r) = serde_json::from_str::<RunRecord>(l)
                && r.metrics.len() == self.metrics.len()
            {
                out.insert(r.run, r);
            }
        }
        Ok(out)
    }

    /// Writes `DIR/_manifest.json` with every shard state found.
    fn write_manifest(&self, out: &Path) -> Result<(), StudyError> {
        let manifest = Manifest {
            study_file: self.study.file.display().to_string(),
            study_text: self.study.text.clone(),
            study_sha256: self.study_hash(),
            coteleop_version: env!("CARGO_PKG_VERSION").to_string(),
            scene_file: self.study.scene.display().to_string(),
            scene_sha256: sha256_hex(&self.scene_text),
            total_runs: self.plan.runs(),
            shards: read_states(out),
        };
        let path = out.join("_manifest.json");
        if let Ok(text) = std::fs::read_to_string(&path)
            && let Ok(old) = serde_json::from_str::<Manifest>(&text)
            && old.study_sha256 != manifest.study_sha256
        {
            return Err(StudyError::Invalid {
                file: path,
                what: "--out".into(),
                message:
                    "this folder holds another study (its study hash differs); use another --out"
                        .into(),
            });
        }
        let text = serde_json::to_string_pretty(&manifest).unwrap_or_default();
        write_atomically(&path, |f| {
            f.write_all(text.as_bytes()).map_err(|e| e.to_string())
        })
    }
}

/// The states of every `shard=*` folder under `out`.
fn read_states(out: &Path) -> BTreeMap<String, ShardState> {
    let mut states = BTreeMap::new();
    if let Ok(entries) = std::fs::read_dir(out) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if !name.starts_with("shard=") {
                continue;
            }
            if let Ok(text) = std::fs::read_to_string(e.path().join("_state.json"))
                && let Ok(s) = serde_json::from_str::<ShardState>(&text)
            {
                states.insert(name, s);
            }
        }
    }
    states
}

/// What [`merge`] found and wrote.
#[derive(Debug, Clone)]
pub struct MergeReport {
    /// Rows of the merged table.
    pub runs: usize,
    /// Shards merged.
    pub shards: usize,
    /// Runs whose status is not `ok`.
    pub failed: usize,
}

/// Checks that every shard of the study in `dir` is complete and writes
/// one table of all runs, in run order, to `parquet` (and `csv`).
pub fn merge(dir: &Path, parquet: &Path, csv: Option<&Path>) -> Result<MergeReport, StudyError> {
    let manifest_path = dir.join("_manifest.json");
    let text = std::fs::read_to_string(&manifest_path).map_err(|e| {
        io(
            &manifest_path,
            format!("{e}; is {} a study's --out folder?", dir.display()),
        )
    })?;
    let manifest: Manifest = serde_json::from_str(&text)
        .map_err(|e| io(&manifest_path, format!("not a study manifest: {e}")))?;
    let states = read_states(dir);
    let counts: std::collections::BTreeSet<usize> = states.values().map(|s| s.count).collect();
    let count = match counts.len() {
        0 => {
            return Err(io(
                dir,
                "no shard=* folder with a _state.json: no shard has run here",
            ));
        }
        1 => *counts.first().unwrap_or(&1),
        _ => {
            return Err(io(
                dir,
                format!(
                    "shards of different counts ({counts:?}) in one folder; run every shard with the same --shard N"
                ),
            ));
        }
    };
    let mut problems = Vec::new();
    for i in 0..count {
        let name = Shard { index: i, count }.folder();
        match states.get(&name) {
            None => problems.push(format!("{name}: missing (not run yet)")),
            Some(s) if !s.complete => problems.push(format!(
                "{name}: {} of {} runs done; run it again with --resume",
                s.runs_done, s.runs_total
            )),
            Some(_) => {}
        }
    }
    if !problems.is_empty() {
        return Err(io(
            dir,
            format!("the study is not complete:\n  {}", problems.join("\n  ")),
        ));
    }
    let mut merged = Table::default();
    for i in 0..count {
        let part = dir
            .join(Shard { index: i, count }.folder())
            .join("part.parquet");
        let t = Table::read_parquet(&part)?;
        if merged.columns.is_empty() {
            merged.columns = t.columns.clone();
        } else if merged.columns != t.columns {
            return Err(io(&part, "its columns differ from the other shards'"));
        }
        merged.rows.extend(t.rows);
    }
    let run_col = merged
        .column("run")
        .ok_or_else(|| io(dir, "the parts have no run column"))?;
    let run_of = |r: &Vec<Cell>| match r[run_col] {
        Cell::UInt(v) => v,
        _ => u64::MAX,
    };
    merged.rows.sort_by_key(run_of);
    for (k, r) in merged.rows.iter().enumerate() {
        if run_of(r) != k as u64 {
            return Err(io(
                dir,
                format!(
                    "run {k} is missing or repeated in the parts; the shards do not add up to the study"
                ),
            ));
        }
    }
    if merged.rows.len() != manifest.total_runs {
        return Err(io(
            dir,
            format!(
                "the parts hold {} runs, the study has {}",
                merged.rows.len(),
                manifest.total_runs
            ),
        ));
    }
    let status = merged.column("status");
    let failed = merged
        .rows
        .iter()
        .filter(|r| status.is_some_and(|c| r[c] != Cell::Text("ok".into())))
        .count();
    merged.write_parquet(parquet)?;
    if let Some(csv) = csv {
        merged.write_csv(csv)?;
    }
    Ok(MergeReport {
        runs: merged.rows.len(),
        shards: count,
        failed,
    })
}

/// Runs done, failed and the time left: a bar on a terminal, else a line
/// every few seconds.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    lines: bool,
    total: usize,
    done: usize,
    failed: usize,
    started: std::time::Instant,
    last_line: std::time::Instant,
    to_run: usize,
    ran: usize,
}

impl Progress {
    const LINE_EVERY_S: f64 = 5.0;

    fn new(mode: ProgressMode, total: usize, done: usize, to_run: usize) -> Self {
        let bar = (mode == ProgressMode::Bar).then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} runs, {msg}, eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_position(done as u64);
            b.set_message("0 failed");
            b
        });
        let now = std::time::Instant::now();
        Self {
            bar,
            lines: mode == ProgressMode::Lines,
            total,
            done,
            failed: 0,
            started: now,
            last_line: now,
            to_run,
            ran: 0,
        }
    }

    fn finished(&mut self, failed: bool) {
        self.done += 1;
        self.ran += 1;
        self.failed += failed as usize;
        if let Some(b) = &self.bar {
            b.set_position(self.done as u64);
            b.set_message(format!("{} failed", self.failed));
        } else if self.lines && self.last_line.elapsed().as_secs_f64() >= Self::LINE_EVERY_S {
            self.last_line = std::time::Instant::now();
            eprintln!("{}", self.line());
        }
    }

    fn line(&self) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        let left = self.to_run.saturating_sub(self.ran);
        let eta = if self.ran > 0 {
            format!("{:.0} s", elapsed / self.ran as f64 * left as f64)
        } else {
            "-".into()
        };
        format!(
            "sweep: {}/{} runs done, {} failed, eta {eta}",
            self.done, self.total, self.failed
        )
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
