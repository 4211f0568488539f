//! A whole run of a simulation, as the CLI does it: the recording (a file,
//! a live viewer), an external device in the loop, pacing to the wall
//! clock, a progress bar, the profile, and stopping cleanly on an
//! interrupt. The simulation itself ([`crate::sim`]) knows none of these.

mod profile;

pub use profile::Profile;
pub(crate) use profile::ProfileObserver;

use crate::device::{DeviceError, DeviceLink};
use crate::metrics::Summary;
use crate::record::observer::RecordingObserver;
use crate::record::{RecordError, RecordTarget, VIEWER_CONNECT_TIMEOUT, ViewerLink};
use crate::scene::BuildError;
use crate::sim::{ObserveError, Observer, SimError, Simulation, StepError};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Why a run could not start or finish.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scene could not be read or compiled, or its simulation built.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// The simulation could not be built from its model.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A robot's URDF could not be used (outside a scene: a scene's URDF
    /// errors are scene errors).
    #[error("robot '{robot}' ({file}): {message}")]
    Robot {
        /// Name of the robot.
        robot: String,
        /// URDF path.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The external device's link failed.
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// An observer failed.
    #[error(transparent)]
    Observe(#[from] ObserveError),
    /// A signal stopped a run whose caller needs it whole (a benchmark's
    /// row): nothing of it is reported.
    #[error("stopped by a signal before the run finished")]
    Interrupted,
    /// Writing the recording failed (a full disk): the run stopped there.
    /// The summary covers the run up to that step; what was recorded
    /// stays in the temporary file the error names.
    #[error("{source}; the run stopped at t = {:.3} s", summary.sim_time_s)]
    RecordFailed {
        /// The write error, naming the file and its cause.
        source: RecordError,
        /// Summary of the run up to the failure.
        summary: Box<Summary>,
    },
    /// The simulation diverged (or a controller met a state it cannot
    /// handle); the summary and recording cover the run up to the last good
    /// step.
    #[error("{source}; the recording up to that point is {}", rrd.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "not written (--no-record)".into()))]
    Diverged {
        /// What diverged, when.
        source: StepError,
        /// Summary of the run up to the divergence.
        summary: Box<Summary>,
        /// The recording, if any.
        rrd: Option<PathBuf>,
    },
}

impl RunError {
    /// The summary of a run that stopped partway (it diverged, or its
    /// recording failed): what it measured up to there.
    pub fn partial_summary(&self) -> Option<&Summary> {
        match self {
            RunError::Diverged { summary, .. } | RunError::RecordFailed { summary, .. } => {
                Some(summary)
            }
            _ => None,
        }
    }
}

impl From<crate::scene::SceneErrors> for RunError {
    fn from(e: crate::scene::SceneErrors) -> Self {
        RunError::Build(BuildError::Scene(e))
    }
}

/// Options of a run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Where to write the recording (`None`: no recording).
    pub rrd: Option<PathBuf>,
    /// Show a progress bar.
    pub progress: bool,
    /// Set asynchronously (Ctrl-C) to stop the run early, cleanly.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Time each phase of the step and each step, into
    /// [`RunOutcome::profile`].
    pub profile: bool,
    /// Pace the run to the wall clock: 1.0 is real time, 0.5 half speed.
    pub realtime: Option<f64>,
    /// Stream the recording live to the Rerun viewer at this gRPC URL
    /// (beside the file when `rrd` is set too).
    pub viewer: Option<String>,
    /// Run a scene with an external device (`[device]`): open its link,
    /// wait for it, keep to the wall clock. Off, such a scene is refused
    /// (a check, a benchmark or a study has no device to wait for).
    pub live_device: bool,
}

/// How a run ended.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// Its summary.
    pub summary: Summary,
    /// Whether the interrupt flag stopped it before the end.
    pub interrupted: bool,
    /// Its profile, when [`RunOptions::profile`] asked for one.
    pub profile: Option<Profile>,
}

/// Runs every remaining step of `sim` as `opts` says; writes the
/// recording if asked.
///
/// ```
/// use coteleop::session::{RunOptions, run};
/// use coteleop::sim::Simulation;
///
/// let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper_sim.toml");
/// let mut sim = Simulation::from_scene_file(scene, &["sim.duration_s=0.2"]).unwrap();
/// let out = run(&mut sim, &RunOptions::default()).unwrap();
/// assert_eq!(out.summary.steps, 200);
/// assert_eq!(out.summary.controller, "hosmc");
/// ```
pub fn run(sim: &mut Simulation, opts: &RunOptions) -> Result<RunOutcome, RunError> {
    // The device first: the run's clock starts at its first record.
    let mut link = match &sim.model().device {
        Some(d) if !opts.live_device => {
            return Err(RunError::Device(DeviceError::NotLive { bind: d.bind }));
        }
        Some(_) => Some(connect_device(sim, opts.interrupt.as_ref())?),
        None => None,
    };
    let target = RecordTarget {
        file: opts.rrd.clone(),
        viewer_url: opts.viewer.clone(),
    };
    let mut run_warnings = Vec::new();
    let mut recorder = if target.is_some() {
        let rec = match RecordingObserver::create(&target, sim.model(), sim.data()) {
            Ok(rec) => rec,
            // The disk is full from the start: nothing ran, and the summary
            // says so where it can be written.
            Err(source @ RecordError::Write { .. }) => {
                return Err(RunError::RecordFailed {
                    source,
                    summary: Box::new(sim.summary(0.0, None)),
                });
            }
            Err(e) => return Err(e.into()),
        };
        if let (ViewerLink::Unreachable(url), Some(file)) = (rec.viewer(), &opts.rrd) {
            let w = format!(
                "no Rerun viewer answered at {url} within {} s; the run goes on writing {}",
                VIEWER_CONNECT_TIMEOUT.as_secs_f64(),
                file.display()
            );
            eprintln!("warning: {w}");
            run_warnings.push(w);
        }
        Some(rec)
    } else {
        None
    };
    let streamed_to = recorder.as_ref().and_then(|r| match r.viewer() {
        ViewerLink::Connected(url) => Some(url.clone()),
        _ => None,
    });
    sim.set_profiling(opts.profile);
    let mut profiler = opts.profile.then(ProfileObserver::new);
    let dt = sim.model().dt_s();
    let total = sim.model().total_steps;
    let bar = opts.progress.then(|| {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% sim {msg} eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let wall = std::time::Instant::now();
    let first = sim.data().step;
    let mut failure = None;
    let mut record_failure = None;
    let mut interrupted = false;
    // A device runs on the wall clock, whatever was asked.
    let realtime = if link.is_some() {
        Some(1.0)
    } else {
        opts.realtime
    };
    let mut pacer = realtime.map(|f| crate::timing::Pacer::new(dt / f));
    let mut slaves_x = Vec::new();
    while !sim.is_finished() {
        if opts
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            interrupted = true;
            break;
        }
        let stepped = match link.as_mut() {
            Some(l) => step_with_device(sim, l, &mut slaves_x),
            None => sim.step(),
        };
        if let Err(e) = stepped {
            failure = Some(e);
            break;
        }
        if let Some(rec) = recorder.as_mut() {
            let t0 = sim.is_profiling().then(std::time::Instant::now);
            if let Err(e) = rec.record_step(sim.model(), sim.data()) {
                record_failure = Some(e);
                break;
            }
            if let Some(t0) = t0 {
                sim.add_record_time(t0.elapsed().as_secs_f64());
            }
        }
        if let Some(p) = profiler.as_mut() {
            p.step(sim.model(), sim.data())?;
        }
        if let Some(p) = pacer.as_mut() {
            p.after_step();
        }
        let step = sim.data().step;
        if let Some(b) = &bar
            && step.is_multiple_of(100)
        {
            b.set_position(step);
            let late = pacer.as_ref().map_or(String::new(), |p| {
                format!(
                    ", {:+.1} ms vs the clock, {} late steps",
                    p.lateness_now_s() * 1e3,
                    p.late_steps()
                )
            });
            b.set_message(format!(
                "{:.1}/{:.1} s{late}",
                (step - 1) as f64 * dt,
                total as f64 * dt
            ));
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let t_finish = std::time::Instant::now();
    let rrd = match recorder {
        // The summary as of the last step (its wall time leaves out
        // finishing the file), then the file finished and renamed.
        Some(r) if record_failure.is_none() => {
            let finished = r
                .log_summary(&sim.summary(wall.elapsed().as_secs_f64(), opts.rrd.as_deref()))
                .and_then(|()| r.finish());
            match finished {
                Ok((rrd, viewer_error)) => {
                    run_warnings.extend(viewer_error);
                    rrd
                }
                Err(e) => {
                    record_failure = Some(e);
                    None
                }
            }
        }
        // Dropped unfinished: the temporary file stays, never renamed.
        _ => None,
    };
    let wall_s = wall.elapsed().as_secs_f64();
    let steps = sim.data().step - first;
    let profile = profiler.map(|p| {
        // Finishing the file (the last batches, compression) is recording.
        sim.add_record_time(t_finish.elapsed().as_secs_f64());
        p.finish(sim.data(), steps)
    });
    sim.set_profiling(false);
    let mut summary = sim.summary(wall_s, rrd.as_deref());
    summary.viewer = streamed_to;
    summary.device = link.map(|l| l.report().clone());
    summary.warnings.extend(run_warnings);
    if let Some(p) = &pacer {
        summary.realtime_late_steps = Some(p.late_steps());
        summary.realtime_max_lateness_ms = Some(p.max_lateness_s() * 1e3);
        summary.realtime_step_p99_us = p.step_us().quantile_us(0.99);
    }
    if let Some(source) = record_failure {
        return Err(RunError::RecordFailed {
            source,
            summary: Box::new(summary),
        });
    }
    match failure {
        Some(source) => Err(RunError::Diverged {
            source,
            summary: Box::new(summary),
            rrd,
        }),
        None => Ok(RunOutcome {
            summary,
            interrupted,
            profile,
        }),
    }
}

/// Opens the scene's device link and waits for the device's first
/// record; the controller starts again on it (a device master's first
/// X_m sets the workspace offset).
fn connect_device(
    sim: &mut Simulation,
    interrupt: Option<&Arc<AtomicBool>>,
) -> Result<DeviceLink, RunError> {
    let Some(dm) = &sim.model().device else {
        unreachable!("called with a device")
    };
    let mut link = DeviceLink::open(dm)?;
    eprintln!(
        "device: waiting up to {} s for the first datagram on {}",
        dm.wait_s, dm.bind
    );
    let input = sim
        .device_input_mut()
        .expect("a device scene has a device input");
    link.wait_first(input, interrupt)?;
    if sim.data().step == 0 {
        sim.init_controller().map_err(|source| {
            RunError::Sim(SimError::Init {
                file: sim.model().scene.clone(),
                source,
            })
        })?;
    }
    Ok(link)
}

/// One step with the device in the loop: at a control update, take its
/// newest record before the controller runs and send the reply after.
/// `slaves_x` is the reply's buffer, kept across steps.
pub(crate) fn step_with_device(
    sim: &mut Simulation,
    link: &mut DeviceLink,
    slaves_x: &mut Vec<f64>,
) -> Result<(), StepError> {
    let update = sim.data().step.is_multiple_of(sim.model().control_every);
    if update && let Some(input) = sim.device_input_mut() {
        link.poll(std::time::Instant::now(), input);
    }
    sim.step_control()?;
    if update {
        let t = sim.data().time_s(sim.model());
        slaves_x.clear();
        for r in sim.model().robots_of(crate::control::Role::Slave) {
            slaves_x.extend_from_slice(&sim.data().robot(r.id()).x);
        }
        let (force, x_l, xd_l) = sim.device_reply();
        link.reply(t, force, x_l, xd_l, slaves_x);
    }
    sim.step_apply()
}
