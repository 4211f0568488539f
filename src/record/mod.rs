//! Rerun recording of a run: static geometry, poses at a configurable rate,
//! scalar time series at every step written in column batches, an embedded
//! blueprint. The file is written under a temporary name and renamed when
//! complete, so the requested path never holds a half-written recording.

pub mod layout;
pub mod world;

use rerun::{RecordingStream, TimeColumn};
use std::path::{Path, PathBuf};

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// The SDK refused (file cannot be created, ...).
    #[error("recording {path}: {message}")]
    Sdk {
        /// Output path.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// Steps of scalars buffered before one `send_columns` call per series.
pub const SCALAR_BATCH_STEPS: usize = 1000;

/// An open recording.
pub struct Recorder {
    stream: Option<RecordingStream>,
    final_path: PathBuf,
    temp_path: PathBuf,
    times_s: Vec<f64>,
    steps: Vec<i64>,
    series: Vec<(String, Vec<f64>)>,
    finished: bool,
}

/// Handle of a scalar time series registered with [`Recorder::series`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeriesId(usize);

fn sdk_err(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::Sdk {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl Recorder {
    /// Opens `<path>.partial` for writing; [`Recorder::finish`] (or drop)
    /// renames it to `path`.
    pub fn create(app_id: &'static str, path: &Path) -> Result<Self, RecordError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| sdk_err(path, e))?;
        }
        let mut temp = path.as_os_str().to_owned();
        temp.push(".partial");
        let temp_path = PathBuf::from(temp);
        let stream = rerun::RecordingStreamBuilder::new(app_id)
            .save(&temp_path)
            .map_err(|e| sdk_err(path, e))?;
        Ok(Self {
            stream: Some(stream),
            final_path: path.to_path_buf(),
            temp_path,
            times_s: Vec::with_capacity(SCALAR_BATCH_STEPS),
            steps: Vec::with_capacity(SCALAR_BATCH_STEPS),
            series: Vec::new(),
            finished: false,
        })
    }

    /// The stream, for logging archetypes directly.
    pub fn stream(&self) -> &RecordingStream {
        self.stream.as_ref().expect("recorder used after finish")
    }

    /// Sets the time of subsequent row logs.
    pub fn set_time(&self, step: u64, time_s: f64) {
        let s = self.stream();
        s.set_duration_secs("sim_time", time_s);
        s.set_time_sequence("step", step as i64);
    }

    /// Starts a row of scalars at (step, time); follow with [`Recorder::scalar`].
    pub fn begin_scalars(&mut self, step: u64, time_s: f64) -> Result<(), RecordError> {
        if self.times_s.len() >= SCALAR_BATCH_STEPS {
            self.flush_scalars()?;
        }
        self.times_s.push(time_s);
        self.steps.push(step as i64);
        Ok(())
    }

    /// Registers a scalar time series at entity `path`.
    pub fn series(&mut self, path: impl Into<String>) -> SeriesId {
        self.series
            .push((path.into(), Vec::with_capacity(SCALAR_BATCH_STEPS)));
        SeriesId(self.series.len() - 1)
    }

    /// The value of series `id` in the current row. A series without a value
    /// in a row gets NaN there (a gap in the plot).
    pub fn scalar(&mut self, id: SeriesId, value: f64) {
        let row = self.times_s.len();
        let v = &mut self.series[id.0].1;
        v.resize(row.saturating_sub(1), f64::NAN);
        v.push(value);
    }

    /// Writes the buffered scalars, one `send_columns` per series.
    pub fn flush_scalars(&mut self) -> Result<(), RecordError> {
        if self.times_s.is_empty() {
            return Ok(());
        }
        let stream = self.stream.as_ref().expect("recorder used after finish");
        let n = self.times_s.len();
        for (path, values) in self.series.iter_mut() {
            if values.is_empty() {
                continue;
            }
            values.resize(n, f64::NAN);
            let times = [
                TimeColumn::new_duration_secs("sim_time", self.times_s.iter().copied()),
                TimeColumn::new_sequence("step", self.steps.iter().copied()),
            ];
            let cols = rerun::Scalars::update_fields()
                .with_scalars(values.iter().copied())
                .columns_of_unit_batches()
                .map_err(|e| sdk_err(&self.final_path, e))?;
            stream
                .send_columns(path.as_str(), times, cols)
                .map_err(|e| sdk_err(&self.final_path, e))?;
            values.clear();
        }
        self.times_s.clear();
        self.steps.clear();
        Ok(())
    }

    /// Flushes, closes the file (footer written) and renames it into place.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<PathBuf, RecordError> {
        if self.finished {
            return Ok(self.final_path.clone());
        }
        self.finished = true;
        let flushed = self.flush_scalars();
        if let Some(stream) = self.stream.take() {
            stream
                .flush_blocking()
                .map_err(|e| sdk_err(&self.final_path, e))?;
            // Writes the footer now rather than whenever the last handle drops.
            stream.finalize_deferred_sinks();
            drop(stream);
        }
        flushed?;
        std::fs::rename(&self.temp_path, &self.final_path)
            .map_err(|e| sdk_err(&self.final_path, e))?;
        Ok(self.final_path.clone())
    }
}

impl Drop for Recorder {
    /// A run that ends early (error, panic unwinding) still leaves a complete,
    /// valid recording of what was simulated.
    fn drop(&mut self) {
        let _ = self.finish_inner();
    }
}
