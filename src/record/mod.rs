//! Rerun recording of a run: static geometry, poses at a configurable rate,
//! scalar time series at every step written in column batches (one entity
//! per signal, one named instance per component: a row per entity and step
//! carries the row id and time columns once for all of them), an embedded
//! blueprint. The file is written under a temporary name and renamed when
//! complete, so the requested path never holds a half-written recording.
//! The same stream can go live to a running Rerun viewer over gRPC, alone
//! or beside the file (one stream, two sinks).

use rerun_api as rerun;
pub mod layout;
pub mod observer;
pub mod recover;
pub mod rerun_api;
pub mod sink;
pub(crate) mod world;

use rerun::{RecordingStream, TimeColumn};
use std::path::{Path, PathBuf};
use std::sync::Arc;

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
    /// `--connect` given something that is not a viewer's gRPC URL.
    #[error(
        "--connect {url}: {message}; give the viewer's URL, like {}",
        rerun::DEFAULT_CONNECT_URL
    )]
    ViewerUrl {
        /// What was given.
        url: String,
        /// Why it does not parse.
        message: String,
    },
    /// Another process is writing the same recording now.
    #[error(
        "recording {}: another run is writing it now ({} is locked); give this run another --rrd, or wait for that one to end",
        path.display(), partial.display()
    )]
    Busy {
        /// The recording asked for.
        path: PathBuf,
        /// Its temporary file, which the other run holds.
        partial: PathBuf,
    },
    /// Writing the file failed (a full disk, a device error): the run
    /// stops, and what was written stays in the temporary file.
    #[error(
        "recording {}: {message}; what was recorded before stays in {} (`coteleop recover` finalizes it)",
        path.display(), partial.display()
    )]
    Write {
        /// The recording asked for.
        path: PathBuf,
        /// Its temporary file, left in place.
        partial: PathBuf,
        /// The operating system's words ("No space left on device").
        message: String,
    },
    /// No viewer answered, and there is no file to write instead.
    #[error(
        "no Rerun viewer answered at {url} within {waited_s} s, and no --rrd file was asked for, so nothing ran; start a viewer (`rerun`) or add --rrd FILE"
    )]
    NoViewer {
        /// The viewer's URL.
        url: String,
        /// How long it waited, s.
        waited_s: f64,
    },
}

/// Where a recording goes: a file, a live viewer, or both.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordTarget {
    /// The .rrd file.
    pub file: Option<PathBuf>,
    /// A running viewer's gRPC URL (`rerun+http://host:port/proxy`).
    pub viewer_url: Option<String>,
}

impl RecordTarget {
    /// Whether anything is recorded at all.
    pub fn is_some(&self) -> bool {
        self.file.is_some() || self.viewer_url.is_some()
    }
}

/// How long a run waits for a viewer to answer before it goes on without
/// it (a viewer on the same machine or LAN answers in milliseconds).
pub const VIEWER_CONNECT_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(3);

/// Steps of scalars per `send_columns` when a viewer watches live: 0.1 s
/// of a 1 kHz run, so the plots lag the simulation by at most that.
pub const LIVE_BATCH_STEPS: usize = 100;

/// What became of the live stream to a viewer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ViewerLink {
    /// No viewer was asked for.
    None,
    /// Streaming to the viewer at this URL.
    Connected(String),
    /// Nobody answered at this URL; the file is written without it.
    Unreachable(String),
}

/// Steps of scalars buffered before one `send_columns` call per series.
pub const SCALAR_BATCH_STEPS: usize = 10_000;

/// An open recording.
pub struct Recorder {
    stream: Option<RecordingStream>,
    /// The file's final and temporary paths (None: viewer only).
    file: Option<(PathBuf, PathBuf)>,
    /// The file's path or the viewer's URL, for messages.
    label: PathBuf,
    /// The live viewer, if any.
    pub viewer: ViewerLink,
    /// Why the stream to the viewer failed at the end, if it did.
    pub viewer_error: Option<String>,
    batch_steps: usize,
    /// The file sink's first write error, if any.
    file_status: Option<sink::SinkStatus>,
    /// The temporary file's lock, held until it is renamed into place.
    file_lock: Option<std::fs::File>,
    /// Builds and sends the batches off the simulation's thread.
    writer: Option<Writer>,
    times_s: Vec<f64>,
    series: Vec<ScalarSeries>,
    poses: PoseBuffer,
    finished: bool,
}

/// A buffered scalar series: `width` values per row, row after row.
struct ScalarSeries {
    path: Arc<str>,
    width: usize,
    values: Vec<f64>,
    /// The batch rows the values are in (a series logged at a lower rate
    /// than the batch's rows has fewer).
    rows: Vec<u32>,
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
    path: Arc<str>,
    kind: BatchKind,
    a: Vec<[f32; 3]>,
    b: Vec<[f32; 3]>,
    /// Instances per row.
    lengths: Vec<usize>,
    /// Points per strip (Strips only).
    strip_points: Vec<usize>,
    /// The pose rows the batch has a row in (a batch logged at a lower
    /// rate than the poses has fewer).
    rows: Vec<u32>,
}

/// A pose series' entity path, translations and quaternions (xyzw) per row.
type PoseSeries = (Arc<str>, Vec<[f32; 3]>, Vec<[f32; 4]>);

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

fn write_err(path: &Path, partial: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::Write {
        path: path.to_path_buf(),
        partial: partial.to_path_buf(),
        message: e.to_string(),
    }
}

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
        Self::open(
            app_id,
            &RecordTarget {
                file: Some(path.to_path_buf()),
                viewer_url: None,
            },
        )
    }

    /// Opens the target: the file as [`Recorder::create`] does, the viewer
    /// once it answers (within [`VIEWER_CONNECT_TIMEOUT`]). A viewer that
    /// does not answer is an error without a file, and is left out (see
    /// [`Recorder::viewer`]) with one.
    pub fn open(app_id: &'static str, target: &RecordTarget) -> Result<Self, RecordError> {
        use rerun::sink::LogSink;
        let viewer_sink = match &target.viewer_url {
            Some(url) => Some((url.clone(), connect_viewer(url)?)),
            None => None,
        };
        let file = match &target.file {
            Some(path) => {
                // Refused before a step runs: the rename at the end would
                // fail on a folder, or replace a device such as /dev/null.
                let refuse = |why: &str| RecordError::Sdk {
                    path: path.clone(),
                    message: format!("{why}; give the path of an .rrd file"),
                };
                if path.file_name().is_none() || path.as_os_str().to_string_lossy().ends_with('/') {
                    return Err(refuse("names no file"));
                }
                match std::fs::metadata(path) {
                    Ok(m) if m.is_dir() => return Err(refuse("is a folder")),
                    Ok(m) if !m.is_file() => {
                        return Err(refuse("exists and is not a regular file (a device?)"));
                    }
                    _ => {}
                }
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir).map_err(|e| sdk_err(path, e))?;
                }
                let mut temp = path.as_os_str().to_owned();
                temp.push(".partial");
                Some((path.clone(), PathBuf::from(temp)))
            }
            None => None,
        };
        let label = match (&file, &target.viewer_url) {
            (Some((p, _)), _) => p.clone(),
            (None, Some(url)) => PathBuf::from(url),
            (None, None) => PathBuf::from("(nowhere)"),
        };
        let builder = rerun::RecordingStreamBuilder::new(app_id);
        let (file_sink, file_status, file_lock) = match &file {
            Some((path, temp)) => {
                let locked = sink::open_locked(temp).map_err(|e| match e {
                    None => RecordError::Busy {
                        path: path.clone(),
                        partial: temp.clone(),
                    },
                    Some(e) => sdk_err(path, e),
                })?;
                let lock = locked.try_clone().map_err(|e| sdk_err(path, e))?;
                let status = sink::SinkStatus::default();
                let file_sink = sink::RrdFileSink::new(locked, temp, status.clone())
                    .map_err(|e| write_err(path, temp, e))?;
                (Some(file_sink), Some(status), Some(lock))
            }
            None => (None, None, None),
        };
        let (stream, viewer) = match (file_sink, viewer_sink) {
            (Some(file_sink), None) => (
                builder.set_sinks(vec![Box::new(file_sink) as Box<dyn LogSink>]),
                ViewerLink::None,
            ),
            (Some(file_sink), Some((url, Some(grpc)))) => {
                let sinks: Vec<Box<dyn LogSink>> = vec![Box::new(grpc), Box::new(file_sink)];
                (builder.set_sinks(sinks), ViewerLink::Connected(url))
            }
            (Some(file_sink), Some((url, None))) => (
                builder.set_sinks(vec![Box::new(file_sink) as Box<dyn LogSink>]),
                ViewerLink::Unreachable(url),
            ),
            (None, Some((url, Some(grpc)))) => {
                let sinks: Vec<Box<dyn LogSink>> = vec![Box::new(grpc)];
                (builder.set_sinks(sinks), ViewerLink::Connected(url))
            }
            (None, Some((url, None))) => {
                return Err(RecordError::NoViewer {
                    url,
                    waited_s: VIEWER_CONNECT_TIMEOUT.as_secs_f64(),
                });
            }
            (None, None) => {
                return Err(sdk_err(&label, "neither a file nor a viewer to record to"));
            }
        };
        let stream = stream.map_err(|e| sdk_err(&label, e))?;
        let writer = Writer::spawn(stream.clone(), label.clone());
        let batch_steps = if matches!(viewer, ViewerLink::Connected(_)) {
            LIVE_BATCH_STEPS
        } else {
            SCALAR_BATCH_STEPS
        };
        Ok(Self {
            stream: Some(stream),
            file,
            label,
            viewer,
            viewer_error: None,
            batch_steps,
            file_status,
            file_lock,
            writer: Some(writer),
            times_s: Vec::with_capacity(batch_steps),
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

    /// Starts a row of scalars at `time_s`; follow with [`Recorder::scalars`].
    pub fn begin_scalars(&mut self, time_s: f64) -> Result<(), RecordError> {
        if self.times_s.len() >= self.batch_steps {
            self.flush_scalars()?;
        }
        self.times_s.push(time_s);
        Ok(())
    }

    /// Logs a static Markdown text document at entity `path`.
    pub fn log_static_text(&self, path: &str, markdown: &str) -> Result<(), RecordError> {
        self.stream()
            .log_static(path, &rerun::TextDocument::from_markdown(markdown))
            .map_err(|e| sdk_err(&self.label, e))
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
            .map_err(|e| sdk_err(&self.label, e))?;
        self.series.push(ScalarSeries {
            path: path.into(),
            width: names.len(),
            values: Vec::with_capacity(self.batch_steps * names.len()),
            rows: Vec::with_capacity(self.batch_steps),
        });
        Ok(SeriesId(self.series.len() - 1))
    }

    /// The values of series `id` in the current row, one per name it was
    /// registered with. A series need not have values in every row: it is
    /// written at the rows it has (a second call in a row replaces the first).
    pub fn scalars(&mut self, id: SeriesId, values: &[f64]) {
        let row = self.times_s.len().saturating_sub(1) as u32;
        let series = &mut self.series[id.0];
        assert_eq!(
            values.len(),
            series.width,
            "series {} takes {} values per row",
            series.path,
            series.width
        );
        if series.rows.last() == Some(&row) {
            let start = series.values.len() - series.width;
            series.values[start..].copy_from_slice(values);
            return;
        }
        series.rows.push(row);
        series.values.extend_from_slice(values);
    }

    /// Registers a pose series (a Transform3D over time) at entity `path`.
    pub fn pose_series(&mut self, path: impl Into<String>) -> PoseId {
        self.poses
            .series
            .push((path.into().into(), Vec::new(), Vec::new()));
        PoseId(self.poses.series.len() - 1)
    }

    /// Starts a row of poses at (step, time); follow with [`Recorder::pose`]
    /// for every pose series.
    pub fn begin_poses(&mut self, step: u64, time_s: f64) -> Result<(), RecordError> {
        if self.poses.times_s.len() >= self.batch_steps / 10 {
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
            path: path.into().into(),
            kind,
            a: Vec::new(),
            b: Vec::new(),
            lengths: Vec::new(),
            strip_points: Vec::new(),
            rows: Vec::new(),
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
        let row = self.poses.times_s.len().saturating_sub(1) as u32;
        let batch = &mut self.poses.batches[id.0];
        batch.rows.push(row);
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
        let row = self.poses.times_s.len().saturating_sub(1) as u32;
        let batch = &mut self.poses.batches[id.0];
        batch.rows.push(row);
        let before = batch.a.len();
        batch.a.extend(a);
        batch.b.extend(b);
        batch.lengths.push(batch.a.len() - before);
    }

    /// Hands the buffered poses and batches to the writer thread (one
    /// `send_columns` per series there).
    pub fn flush_poses(&mut self) -> Result<(), RecordError> {
        if self.poses.times_s.is_empty() {
            return Ok(());
        }
        let p = &mut self.poses;
        let job = PoseJob {
            times_s: take_keeping_capacity(&mut p.times_s),
            steps: take_keeping_capacity(&mut p.steps),
            series: p
                .series
                .iter_mut()
                .map(|(path, tr, rot)| {
                    (
                        path.clone(),
                        take_keeping_capacity(tr),
                        take_keeping_capacity(rot),
                    )
                })
                .collect(),
            batches: p
                .batches
                .iter_mut()
                .map(|b| Batch {
                    path: b.path.clone(),
                    kind: b.kind,
                    a: take_keeping_capacity(&mut b.a),
                    b: take_keeping_capacity(&mut b.b),
                    lengths: take_keeping_capacity(&mut b.lengths),
                    strip_points: take_keeping_capacity(&mut b.strip_points),
                    rows: take_keeping_capacity(&mut b.rows),
                })
                .collect(),
        };
        self.send(Job::Poses(job))
    }

    /// Hands the buffered scalars to the writer thread (one `send_columns`
    /// per series there).
    pub fn flush_scalars(&mut self) -> Result<(), RecordError> {
        if self.times_s.is_empty() {
            return Ok(());
        }
        let job = ScalarJob {
            times_s: take_keeping_capacity(&mut self.times_s),
            series: self
                .series
                .iter_mut()
                .map(|s| ScalarSeries {
                    path: s.path.clone(),
                    width: s.width,
                    values: take_keeping_capacity(&mut s.values),
                    rows: take_keeping_capacity(&mut s.rows),
                })
                .collect(),
        };
        self.send(Job::Scalars(job))
    }

    /// The file's first write error, if one happened.
    pub fn write_error(&self) -> Option<RecordError> {
        let message = self.file_status.as_ref()?.error()?;
        let (path, partial) = self.file.as_ref()?;
        Some(write_err(path, partial, message))
    }

    fn send(&mut self, job: Job) -> Result<(), RecordError> {
        if let Some(e) = self.write_error() {
            return Err(e);
        }
        let writer = self.writer.as_ref().expect("recorder used after finish");
        if writer.jobs.send(job).is_err() {
            // The writer stopped on an error: finishing reports it.
            return self.join_writer();
        }
        Ok(())
    }

    /// Waits for the writer to send everything handed to it; its error.
    fn join_writer(&mut self) -> Result<(), RecordError> {
        let Some(writer) = self.writer.take() else {
            return Ok(());
        };
        drop(writer.jobs);
        match writer.thread.join() {
            Ok(result) => result,
            Err(_) => Err(sdk_err(
                &self.label,
                "the recording's writer thread panicked",
            )),
        }
    }

    /// Flushes, closes the file (footer written) and renames it into place;
    /// the file's final path (None when only a viewer watched). A viewer
    /// that went away does not fail the file: its error is kept in
    /// [`Recorder::viewer_error`].
    pub fn finish(mut self) -> Result<Option<PathBuf>, RecordError> {
        self.finish_mut()
    }

    /// [`Recorder::finish`] in place (the recorder is spent after it).
    pub fn finish_mut(&mut self) -> Result<Option<PathBuf>, RecordError> {
        self.finish_inner()?;
        Ok(self.file.as_ref().map(|(p, _)| p.clone()))
    }

    fn finish_inner(&mut self) -> Result<(), RecordError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        let flushed = self
            .flush_scalars()
            .and(self.flush_poses())
            .and(self.join_writer());
        if let Some(stream) = self.stream.take() {
            if let Err(e) = stream.flush_blocking() {
                match (&self.viewer, self.write_error()) {
                    (_, Some(write)) => return Err(write),
                    (ViewerLink::Connected(url), None) => {
                        self.viewer_error = Some(format!("the stream to {url} failed: {e}"));
                    }
                    _ => return Err(sdk_err(&self.label, e)),
                }
            }
            // Writes the footer now rather than whenever the last handle
            // drops (the file sink is dropped there).
            stream.finalize_deferred_sinks();
            drop(stream);
        }
        // Only a file written whole, footer included, is renamed.
        if let Some(e) = self.write_error() {
            return Err(e);
        }
        flushed?;
        if let Some((final_path, temp_path)) = &self.file {
            std::fs::rename(temp_path, final_path).map_err(|e| sdk_err(final_path, e))?;
        }
        drop(self.file_lock.take());
        Ok(())
    }
}

/// A viewer's gRPC URL (`rerun+http://host:port/proxy`), checked.
///
/// Plain gRPC only: coteleop links the Rerun SDK without a TLS crypto
/// provider (the data-platform client that brings one is left out of the
/// build), so a `rerun+https://` or `rerun://` viewer is refused here:
/// the SDK's connect would otherwise fail as if no viewer listened.
pub fn parse_viewer_url(url: &str) -> Result<rerun::external::re_uri::ProxyUri, RecordError> {
    use rerun::external::re_uri::{Error, ProxyUri, Scheme};
    let uri: ProxyUri = url.parse().map_err(|e: Error| RecordError::ViewerUrl {
        url: url.to_string(),
        message: e.to_string(),
    })?;
    if uri.origin.scheme == Scheme::RerunHttps {
        return Err(RecordError::ViewerUrl {
            url: url.to_string(),
            message: "this build streams over plain gRPC only, not TLS (rerun+https, rerun); \
                      reach a remote viewer through a tunnel to its port \
                      (ssh -L 9876:127.0.0.1:9876 HOST)"
                .to_string(),
        });
    }
    Ok(uri)
}

/// A gRPC sink to the viewer at `url` once it is connected, or None when
/// nobody answered within [`VIEWER_CONNECT_TIMEOUT`]. The SDK's sink would
/// otherwise retry forever and, its queue full, stall the run.
fn connect_viewer(url: &str) -> Result<Option<rerun::sink::GrpcSink>, RecordError> {
    use rerun::sink::{GrpcSink, GrpcSinkConnectionState};
    let uri = parse_viewer_url(url)?;
    let sink = GrpcSink::new(uri);
    let start = std::time::Instant::now();
    while start.elapsed() < VIEWER_CONNECT_TIMEOUT {
        match sink.status() {
            GrpcSinkConnectionState::Connected => return Ok(Some(sink)),
            GrpcSinkConnectionState::Disconnected(_) => break,
            GrpcSinkConnectionState::Connecting { .. } => {
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
        }
    }
    // Dropping the sink waits for its own connect timeout; not on the run.
    std::thread::spawn(move || drop(sink));
    Ok(None)
}

impl Drop for Recorder {
    /// A run that ends early (error, panic unwinding) still leaves a complete,
    /// valid recording of what was simulated.
    fn drop(&mut self) {
        let _ = self.finish_inner();
    }
}

/// A batch of scalar rows for the writer.
struct ScalarJob {
    times_s: Vec<f64>,
    series: Vec<ScalarSeries>,
}

/// A batch of pose rows for the writer.
struct PoseJob {
    times_s: Vec<f64>,
    steps: Vec<i64>,
    series: Vec<PoseSeries>,
    batches: Vec<Batch>,
}

enum Job {
    Scalars(ScalarJob),
    Poses(PoseJob),
}

/// Batches handed over but not yet written, at most: a writer that falls
/// behind slows the simulation rather than growing without bound.
const WRITER_QUEUE: usize = 4;

/// The thread that turns batches into Arrow columns and sends them: the
/// simulation's thread only moves its buffers over, so a live run is not
/// held up for the milliseconds a batch of a thousand steps takes.
struct Writer {
    jobs: std::sync::mpsc::SyncSender<Job>,
    thread: std::thread::JoinHandle<Result<(), RecordError>>,
}

impl Writer {
    fn spawn(stream: RecordingStream, label: PathBuf) -> Self {
        let (jobs, rx) = std::sync::mpsc::sync_channel::<Job>(WRITER_QUEUE);
        let thread = std::thread::Builder::new()
            .name("coteleop-recorder".into())
            .spawn(move || {
                for job in rx {
                    let sent = match job {
                        Job::Scalars(j) => send_scalars(&stream, j),
                        Job::Poses(j) => send_poses(&stream, j),
                    };
                    // Stop at the first error; dropping `rx` tells the sender.
                    sent.map_err(|e| sdk_err(&label, e))?;
                }
                Ok(())
            })
            .expect("the recording's writer thread starts");
        Self { jobs, thread }
    }
}

/// The vector's contents, leaving it empty with the same capacity (the
/// next batch fills it without growing).
fn take_keeping_capacity<T>(v: &mut Vec<T>) -> Vec<T> {
    let capacity = v.capacity();
    std::mem::replace(v, Vec::with_capacity(capacity))
}

/// One `send_columns` per scalar series, at the rows it has values in.
/// Scalars carry only the `sim_time` timeline: `step` on every row of every
/// series cost an eighth of the file (poses keep both).
fn send_scalars(stream: &RecordingStream, job: ScalarJob) -> Result<(), String> {
    let n = job.times_s.len();
    let every_row = [TimeColumn::new_duration_secs(
        "sim_time",
        job.times_s.iter().copied(),
    )];
    for series in job.series {
        if series.rows.is_empty() {
            continue;
        }
        let times = if series.rows.len() == n {
            every_row.clone()
        } else {
            [TimeColumn::new_duration_secs(
                "sim_time",
                series.rows.iter().map(|&r| job.times_s[r as usize]),
            )]
        };
        let cols = rerun::Scalars::update_fields()
            .with_scalars(series.values.iter().copied())
            .columns(std::iter::repeat_n(series.width, series.rows.len()))
            .map_err(|e| e.to_string())?;
        stream
            .send_columns(&*series.path, times, cols)
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// One `send_columns` per pose series with a value in every row, and per
/// batch at the rows it has.
fn send_poses(stream: &RecordingStream, job: PoseJob) -> Result<(), String> {
    let n = job.times_s.len();
    let times = time_columns(&job.times_s, &job.steps);
    for (path, tr, rot) in job.series {
        if tr.len() != n {
            continue; // a series without a value in every row is not written
        }
        let cols = rerun::Transform3D::update_fields()
            .with_many_translation(tr)
            .with_many_quaternion(rot.into_iter().map(rerun::Quaternion::from_xyzw))
            .columns_of_unit_batches()
            .map_err(|e| e.to_string())?;
        stream
            .send_columns(&*path, times.clone(), cols)
            .map_err(|e| e.to_string())?;
    }
    for batch in job.batches {
        if batch.rows.is_empty() {
            continue;
        }
        let times = if batch.rows.len() == n {
            times.clone()
        } else {
            let rows = || batch.rows.iter().map(|&r| r as usize);
            [
                TimeColumn::new_duration_secs("sim_time", rows().map(|r| job.times_s[r])),
                TimeColumn::new_sequence("step", rows().map(|r| job.steps[r])),
            ]
        };
        let lengths = batch.lengths;
        let cols: Vec<_> = match batch.kind {
            BatchKind::Points => rerun::Points3D::update_fields()
                .with_positions(batch.a)
                .columns(lengths)
                .map(|c| c.collect()),
            BatchKind::Strips => {
                strips_column(&batch.a, &batch.strip_points, lengths).map(|c| vec![c])
            }
            BatchKind::Arrows => rerun::Arrows3D::update_fields()
                .with_origins(batch.a)
                .with_vectors(batch.b)
                .columns(lengths)
                .map(|c| c.collect()),
        }
        .map_err(|e| e.to_string())?;
        stream
            .send_columns(&*batch.path, times, cols)
            .map_err(|e| e.to_string())?;
    }
    Ok(())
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
