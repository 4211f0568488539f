//! Rerun recording of a run: static geometry, poses at a configurable rate,
//! scalar time series at every step written in column batches (one entity
//! per signal, one named instance per component: a row per entity and step
//! carries the row id and time columns once for all of them), an embedded
//! blueprint. The file is written under a temporary name and renamed when
//! complete, so the requested path never holds a half-written recording.

pub mod layout;
pub mod observer;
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
    /// A run's summary or description that cannot be written as JSON.
    #[error("recording: the run's summary does not serialize: {0}")]
    Summary(String),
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
    series: Vec<ScalarSeries>,
    poses: PoseBuffer,
    finished: bool,
}

/// A buffered scalar series: `width` values per row, row after row.
struct ScalarSeries {
    path: String,
    width: usize,
    values: Vec<f64>,
}

/// Handle of a pose (Transform3D) series registered with [`Recorder::pose_series`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoseId(usize);

/// What a batched pose-rate series holds per row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchKind {
    /// Points3D positions.
    Points,
    /// LineStrips3D: polylines, their point counts given per row.
    Strips,
    /// Arrows3D (origins, vectors).
    Arrows,
}

/// Handle of a batched series registered with [`Recorder::batch_series`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchId(usize);

struct Batch {
    path: String,
    kind: BatchKind,
    a: Vec<[f32; 3]>,
    b: Vec<[f32; 3]>,
    /// Instances per row.
    lengths: Vec<usize>,
    /// Points per strip (Strips only).
    strip_points: Vec<usize>,
}

/// A pose series' entity path, translations and quaternions (xyzw) per row.
type PoseSeries = (String, Vec<[f32; 3]>, Vec<[f32; 4]>);

/// Rows buffered at the pose rate: poses (translation, quaternion xyzw) and
/// variable-length batches, written with one `send_columns` per series.
struct PoseBuffer {
    times_s: Vec<f64>,
    steps: Vec<i64>,
    series: Vec<PoseSeries>,
    batches: Vec<Batch>,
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
            poses: PoseBuffer {
                times_s: Vec::new(),
                steps: Vec::new(),
                series: Vec::new(),
                batches: Vec::new(),
            },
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

    /// Logs a static Markdown text document at entity `path`.
    pub fn log_static_text(&self, path: &str, markdown: &str) -> Result<(), RecordError> {
        self.stream()
            .log_static(path, &rerun::TextDocument::from_markdown(markdown))
            .map_err(|e| sdk_err(&self.final_path, e))
    }

    /// Registers a scalar time series at entity `path` with one value per
    /// name in each row (the names label the plot's lines, stored once as
    /// the entity's static `SeriesLines` names).
    pub fn series(
        &mut self,
        path: impl Into<String>,
        names: &[&str],
    ) -> Result<SeriesId, RecordError> {
        let path = path.into();
        assert!(
            !names.is_empty(),
            "series {path} needs at least one value per row"
        );
        self.stream()
            .log_static(
                path.as_str(),
                &rerun::SeriesLines::new().with_names(names.iter().copied()),
            )
            .map_err(|e| sdk_err(&self.final_path, e))?;
        self.series.push(ScalarSeries {
            path,
            width: names.len(),
            values: Vec::with_capacity(SCALAR_BATCH_STEPS * names.len()),
        });
        Ok(SeriesId(self.series.len() - 1))
    }

    /// The values of series `id` in the current row, one per name it was
    /// registered with. A series without values in a row gets NaN there (a
    /// gap in the plot).
    pub fn scalars(&mut self, id: SeriesId, values: &[f64]) {
        let row = self.times_s.len();
        let series = &mut self.series[id.0];
        assert_eq!(
            values.len(),
            series.width,
            "series {} takes {} values per row",
            series.path,
            series.width
        );
        series
            .values
            .resize(row.saturating_sub(1) * series.width, f64::NAN);
        series.values.extend_from_slice(values);
    }

    /// Registers a pose series (a Transform3D over time) at entity `path`.
    pub fn pose_series(&mut self, path: impl Into<String>) -> PoseId {
        self.poses
            .series
            .push((path.into(), Vec::new(), Vec::new()));
        PoseId(self.poses.series.len() - 1)
    }

    /// Starts a row of poses at (step, time); follow with [`Recorder::pose`]
    /// for every pose series.
    pub fn begin_poses(&mut self, step: u64, time_s: f64) -> Result<(), RecordError> {
        if self.poses.times_s.len() >= SCALAR_BATCH_STEPS / 10 {
            self.flush_poses()?;
        }
        self.poses.times_s.push(time_s);
        self.poses.steps.push(step as i64);
        Ok(())
    }

    /// The pose of series `id` in the current pose row.
    pub fn pose(&mut self, id: PoseId, world_from_frame: &nalgebra::Isometry3<f64>) {
        let t = world_from_frame.translation.vector;
        let q = world_from_frame.rotation;
        let (_, tr, rot) = &mut self.poses.series[id.0];
        tr.push([t.x as f32, t.y as f32, t.z as f32]);
        rot.push([q.i as f32, q.j as f32, q.k as f32, q.w as f32]);
    }

    /// Registers a batched series (points, segments or arrows per pose row).
    pub fn batch_series(&mut self, path: impl Into<String>, kind: BatchKind) -> BatchId {
        self.poses.batches.push(Batch {
            path: path.into(),
            kind,
            a: Vec::new(),
            b: Vec::new(),
            lengths: Vec::new(),
            strip_points: Vec::new(),
        });
        BatchId(self.poses.batches.len() - 1)
    }

    /// The row of a Strips batch: the strips' points one after the other,
    /// and the number of points of each strip.
    pub fn strips(
        &mut self,
        id: BatchId,
        points: impl IntoIterator<Item = [f32; 3]>,
        points_per_strip: impl IntoIterator<Item = usize>,
    ) {
        let batch = &mut self.poses.batches[id.0];
        let before = batch.strip_points.len();
        batch.a.extend(points);
        batch.strip_points.extend(points_per_strip);
        batch.lengths.push(batch.strip_points.len() - before);
    }

    /// The row of batch `id`: points (`b` empty) or arrows (`a` origin, `b`
    /// vector).
    pub fn batch(
        &mut self,
        id: BatchId,
        a: impl IntoIterator<Item = [f32; 3]>,
        b: impl IntoIterator<Item = [f32; 3]>,
    ) {
        let batch = &mut self.poses.batches[id.0];
        let before = batch.a.len();
        batch.a.extend(a);
        batch.b.extend(b);
        batch.lengths.push(batch.a.len() - before);
    }

    /// Writes the buffered poses and batches, one `send_columns` per series.
    pub fn flush_poses(&mut self) -> Result<(), RecordError> {
        if self.poses.times_s.is_empty() {
            return Ok(());
        }
        let stream = self.stream.as_ref().expect("recorder used after finish");
        let n = self.poses.times_s.len();
        let times = time_columns(&self.poses.times_s, &self.poses.steps);
        for (path, tr, rot) in self.poses.series.iter_mut() {
            if tr.len() != n {
                continue; // a series without a value in every row is not written
            }
            let times = times.clone();
            let cols = rerun::Transform3D::update_fields()
                .with_many_translation(tr.iter().copied())
                .with_many_quaternion(rot.iter().map(|q| rerun::Quaternion::from_xyzw(*q)))
                .columns_of_unit_batches()
                .map_err(|e| sdk_err(&self.final_path, e))?;
            stream
                .send_columns(path.as_str(), times, cols)
                .map_err(|e| sdk_err(&self.final_path, e))?;
            tr.clear();
            rot.clear();
        }
        for batch in self.poses.batches.iter_mut() {
            if batch.lengths.len() != n {
                continue;
            }
            let times = times.clone();
            let lengths = batch.lengths.clone();
            let cols: Vec<_> = match batch.kind {
                BatchKind::Points => rerun::Points3D::update_fields()
                    .with_positions(batch.a.iter().copied())
                    .columns(lengths)
                    .map(|c| c.collect()),
                BatchKind::Strips => {
                    strips_column(&batch.a, &batch.strip_points, lengths).map(|c| vec![c])
                }
                BatchKind::Arrows => rerun::Arrows3D::update_fields()
                    .with_origins(batch.a.iter().copied())
                    .with_vectors(batch.b.iter().copied())
                    .columns(lengths)
                    .map(|c| c.collect()),
            }
            .map_err(|e| sdk_err(&self.final_path, e))?;
            stream
                .send_columns(batch.path.as_str(), times, cols)
                .map_err(|e| sdk_err(&self.final_path, e))?;
            batch.a.clear();
            batch.b.clear();
            batch.lengths.clear();
            batch.strip_points.clear();
        }
        self.poses.times_s.clear();
        self.poses.steps.clear();
        Ok(())
    }

    /// Writes the buffered scalars, one `send_columns` per series.
    pub fn flush_scalars(&mut self) -> Result<(), RecordError> {
        if self.times_s.is_empty() {
            return Ok(());
        }
        let stream = self.stream.as_ref().expect("recorder used after finish");
        let n = self.times_s.len();
        let times = time_columns(&self.times_s, &self.steps);
        for series in self.series.iter_mut() {
            if series.values.is_empty() {
                continue;
            }
            series.values.resize(n * series.width, f64::NAN);
            let times = times.clone();
            let cols = rerun::Scalars::update_fields()
                .with_scalars(series.values.iter().copied())
                .columns(std::iter::repeat_n(series.width, n))
                .map_err(|e| sdk_err(&self.final_path, e))?;
            stream
                .send_columns(series.path.as_str(), times, cols)
                .map_err(|e| sdk_err(&self.final_path, e))?;
            series.values.clear();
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
        let flushed = self.flush_scalars().and(self.flush_poses());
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

/// LineStrips3D strips of many rows as one column: `points` of all strips
/// one after the other, `points_per_strip`, `strips_per_row`. Built as the
/// arrow list the SDK would make, directly from the flat points: the SDK's
/// per-strip conversion took ~0.7 us per step for paper_sim's 25 spring
/// polylines at 100 Hz.
pub fn strips_column(
    points: &[[f32; 3]],
    points_per_strip: &[usize],
    strips_per_row: Vec<usize>,
) -> rerun::SerializationResult<rerun::SerializedComponentColumn> {
    use rerun::Loggable;
    use rerun::external::arrow::array::{FixedSizeListArray, Float32Array, ListArray};
    use rerun::external::arrow::buffer::OffsetBuffer;
    use rerun::external::arrow::datatypes::DataType;
    use std::sync::Arc;
    let DataType::List(strip_field) = rerun::components::LineStrip3D::arrow_datatype() else {
        unreachable!("a LineStrip3D is a list of points")
    };
    let DataType::FixedSizeList(point_field, 3) = strip_field.data_type().clone() else {
        unreachable!("a LineStrip3D point is three floats")
    };
    let values = Float32Array::from_iter_values(points.iter().flatten().copied());
    let points = FixedSizeListArray::new(point_field, 3, Arc::new(values), None);
    let strips = ListArray::new(
        strip_field,
        OffsetBuffer::from_lengths(points_per_strip.iter().copied()),
        Arc::new(points),
        None,
    );
    rerun::SerializedComponentBatch::new(Arc::new(strips), rerun::LineStrips3D::descriptor_strips())
        .partitioned(strips_per_row)
}

/// The `sim_time` and `step` columns of a batch of rows: the same for every
/// series of a flush, so built once (their buffers are shared on clone).
fn time_columns(times_s: &[f64], steps: &[i64]) -> [TimeColumn; 2] {
    [
        TimeColumn::new_duration_secs("sim_time", times_s.iter().copied()),
        TimeColumn::new_sequence("step", steps.iter().copied()),
    ]
}
