//! The package's functions beside the simulation: a study run whole, and a
//! recording read back.

use crate::errors::{StudyError as PyStudyError, json_to_py};
use coteleop::app::study::{Prepared, ProgressMode, Shard, Study, StudyError, SweepOptions};
use numpy::PyArray1;
use numpy::PyArray2;
use numpy::ndarray::Array2;
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

fn study_err(e: StudyError) -> PyErr {
    match e {
        StudyError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyStudyError::new_err(e.to_string()),
    }
}

/// Runs every run of the study at `study_path` on `jobs` threads (default:
/// every core) into the folder `out` (default `out/<study name>`), merges
/// the table into `<out>.parquet` beside it and returns that path.
/// `resume=True` finishes a folder an interrupted sweep left. Ctrl-C stops
/// the runs in flight (what is done stays on disk) and raises
/// KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (study_path, jobs=None, out=None, resume=false, progress=false))]
pub fn sweep(
    py: Python<'_>,
    study_path: PathBuf,
    jobs: Option<usize>,
    out: Option<PathBuf>,
    resume: bool,
    progress: bool,
) -> PyResult<PathBuf> {
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let max = coteleop::app::study::exec::MAX_JOBS;
    if !(1..=max).contains(&jobs) {
        return Err(PyValueError::new_err(format!(
            "jobs={jobs}: give 1 to {max} runs at once"
        )));
    }
    let study = Study::load(&study_path).map_err(study_err)?;
    let out = out.unwrap_or_else(|| coteleop::app::study::default_out(&study_path));
    let interrupt = Arc::new(AtomicBool::new(false));
    let opts = SweepOptions {
        out: out.clone(),
        jobs,
        shard: Shard::ALL,
        resume,
        progress: if progress {
            ProgressMode::Bar
        } else {
            ProgressMode::Quiet
        },
        interrupt: interrupt.clone(),
        slurm_array: None,
    };
    // The study runs on its own thread; this one watches Ctrl-C.
    let worker = std::thread::spawn(move || {
        let prepared = Prepared::new(study, jobs)?;
        prepared.run_shard(&opts)
    });
    let mut stopped = None;
    while !worker.is_finished() {
        py.detach(|| std::thread::sleep(std::time::Duration::from_millis(50)));
        if stopped.is_none()
            && let Err(e) = py.check_signals()
        {
            interrupt.store(true, Ordering::Relaxed);
            stopped = Some(e);
        }
    }
    let outcome = worker
        .join()
        .map_err(|_| PyOSError::new_err("the study's thread failed"))?
        .map_err(study_err)?;
    if let Some(e) = stopped {
        return Err(e);
    }
    let left = outcome.runs_total - outcome.runs_done;
    if outcome.interrupted || left > 0 {
        return Err(PyKeyboardInterrupt::new_err(format!(
            "{left} runs were not executed; call sweep(..., resume=True) to finish them"
        )));
    }
    let table = coteleop::app::study::merged_table_beside(&out);
    py.detach(|| coteleop::app::study::merge(&out, &table, None))
        .map_err(study_err)?;
    Ok(table)
}

/// The scalar series of a recording: a dict with `series` (entity path ->
/// dict with `t` (s), `values` (a row per logged step, NaN where a line
/// has no value) and `names`), `summary` and `run_info` (dicts or None)
/// and `truncated` (why a cut `.partial` ended early, or None).
#[pyfunction]
pub fn read_recording_raw(py: Python<'_>, path: PathBuf) -> PyResult<Py<PyDict>> {
    let data = py
        .detach(|| coteleop::app::plot::recording::read(&path))
        .map_err(|e| match e {
            coteleop::app::plot::PlotError::Io { .. } => PyOSError::new_err(e.to_string()),
            _ => PyValueError::new_err(e.to_string()),
        })?;
    let out = PyDict::new(py);
    let series = PyDict::new(py);
    for (entity, s) in &data.series {
        let width = s.width();
        let mut values = Array2::from_elem((s.rows.len(), width), f64::NAN);
        for (i, row) in s.rows.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                values[(i, j)] = *v;
            }
        }
        let d = PyDict::new(py);
        d.set_item("t", PyArray1::from_slice(py, &s.times_s))?;
        d.set_item("values", PyArray2::from_owned_array(py, values))?;
        d.set_item("names", (0..width).map(|k| s.name(k)).collect::<Vec<_>>())?;
        series.set_item(entity, d)?;
    }
    out.set_item("series", series)?;
    let opt = |v: &Option<serde_json::Value>| -> PyResult<Py<PyAny>> {
        match v {
            Some(v) => json_to_py(py, v),
            None => Ok(py.None()),
        }
    };
    out.set_item("summary", opt(&data.summary)?)?;
    out.set_item("run_info", opt(&data.run_info)?)?;
    out.set_item("truncated", data.truncated.clone())?;
    Ok(out.unbind())
}
