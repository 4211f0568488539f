//! `coteleop.Simulation`: a scene's simulation driven from Python, step by
//! step or to the end, with its state, signals, summary and recording.

use crate::controller::{PyController, check_torques, float_vector, signals_dict};
use crate::errors::{SceneError, SimulationError, json_to_py};
use crate::state::{PyRobotState, StateData, arrays_by_name};
use crate::task::PyTask;
use coteleop::control::Role;
use coteleop::record::RecordTarget;
use coteleop::record::observer::RecordingObserver;
use coteleop::sim::{ObserverId, Simulation, StepError};
use numpy::PyArray1;
use pyo3::exceptions::{PyKeyError, PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

/// Steps between two looks at Python's signals (Ctrl-C) in `step(n)` and
/// `run()`: about a millisecond of physics on the shipped scenes.
const STEPS_PER_CHECK: u64 = 256;

/// What changes: the simulation and the Python side's view of it.
struct Inner {
    sim: Simulation,
    /// The recording, watching every step until it is finished.
    recording: Option<ObserverId>,
    /// Its path, as given.
    rrd: Option<PathBuf>,
    /// Its final path, once finished.
    rrd_written: Option<PathBuf>,
    /// `step_control` was called and `step_apply` not yet.
    between_halves: bool,
    /// The commands as Python holds them between the halves.
    commands: Option<Py<PyDict>>,
    /// Why the run cannot go on (it diverged, or a controller failed).
    stopped: Option<String>,
    /// Wall time spent stepping, s.
    wall_s: f64,
}

/// A scene's simulation.
#[pyclass(frozen, module = "coteleop._coteleop", name = "Simulation")]
pub struct PySimulation {
    inner: Mutex<Inner>,
    robots: Vec<String>,
    roles: Vec<Role>,
    dofs: Vec<usize>,
    dt_s: f64,
    control_dt_s: f64,
    total_steps: u64,
    scene: String,
    task: Option<Py<PyTask>>,
}

/// A `set` mapping as `--set KEY=VALUE` strings (values written as TOML).
fn overrides(set: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(set) = set.filter(|s| !s.is_none()) else {
        return Ok(Vec::new());
    };
    let items = set
        .call_method0("items")
        .map_err(|_| PyTypeError::new_err("set: give a mapping of dotted scene key -> value"))?;
    let mut out = Vec::new();
    for item in items.try_iter()? {
        let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item?.extract()?;
        let key: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err("set: every key must be a dotted scene key (str)"))?;
        if v.is_none() {
            out.push(format!("{key}="));
            continue;
        }
        let value = crate::errors::py_to_toml(&v)
            .map_err(|e| PyTypeError::new_err(format!("set['{key}']: {e}")))?;
        out.push(format!("{key}={value}"));
    }
    Ok(out)
}

impl Inner {
    /// Why a step failed, as a Python exception: the Python controller's
    /// own error when it raised one, else a `SimulationError`. The run
    /// cannot go on.
    fn step_error(&mut self, e: StepError) -> PyErr {
        let why = e.to_string();
        self.stopped = Some(why.clone());
        self.python_error()
            .unwrap_or_else(|| SimulationError::new_err(why))
    }

    /// What the Python controller raised at the update that failed.
    fn python_error(&self) -> Option<PyErr> {
        self.sim
            .controller_as::<PyController>()
            .and_then(PyController::take_error)
    }

    /// The controller is Python code: steps keep the interpreter.
    fn python_controller(&self) -> bool {
        self.sim.controller_as::<PyController>().is_some()
    }

    fn check_can_step(&self) -> PyResult<()> {
        if let Some(why) = &self.stopped {
            return Err(SimulationError::new_err(format!(
                "the run stopped ({why}); build a new Simulation to run again"
            )));
        }
        Ok(())
    }

    /// Finishes the recording (with the summary as of now), once.
    fn finish_recording(&mut self) -> Result<(), String> {
        let Some(id) = self.recording.take() else {
            return Ok(());
        };
        let summary = self.sim.summary(self.wall_s, self.rrd.as_deref());
        let observer: Box<dyn std::any::Any> = self
            .sim
            .remove_observer(id)
            .expect("the recording observer is present until it is finished");
        let rec = observer
            .downcast::<RecordingObserver>()
            .expect("the observer is the recording");
        let finished = rec
            .log_summary(&summary)
            .and_then(|()| rec.finish())
            .map_err(|e| e.to_string())?;
        self.rrd_written = finished.0;
        Ok(())
    }

    fn summary(&self) -> coteleop::metrics::Summary {
        let rrd = self.rrd_written.as_deref().or(self.rrd.as_deref());
        self.sim.summary(self.wall_s, rrd)
    }

    /// Python's commands dict, refreshed from the simulation's.
    fn commands_dict<'py>(
        &mut self,
        py: Python<'py>,
        names: &[String],
    ) -> PyResult<Bound<'py, PyDict>> {
        // Filled once per control half: later reads give the same dict and
        // arrays, with what the caller wrote into them.
        if let Some(d) = &self.commands {
            return Ok(d.bind(py).clone());
        }
        let d = arrays_by_name(py, names, self.sim.commands())?;
        self.commands = Some(d.clone().unbind());
        Ok(d)
    }

    /// Writes Python's commands dict back into the simulation's.
    fn read_back_commands(&mut self, py: Python<'_>, names: &[String]) -> PyResult<()> {
        let Some(d) = self.commands.as_ref().map(|d| d.bind(py).clone()) else {
            return Ok(());
        };
        for (i, v) in self.checked_commands(&d, names)? {
            self.sim.commands_mut()[i].copy_from_slice(&v);
        }
        Ok(())
    }

    /// The commands in `d`, each checked (a robot of the scene, a finite
    /// value per joint): (robot index, values).
    fn checked_commands(
        &self,
        d: &Bound<'_, PyDict>,
        names: &[String],
    ) -> PyResult<Vec<(usize, Vec<f64>)>> {
        let mut values = Vec::with_capacity(names.len());
        for (key, v) in d.iter() {
            let name: String = key.extract().map_err(|_| {
                PyTypeError::new_err("commands: every key must be a robot's name (str)")
            })?;
            let Some(i) = names.iter().position(|n| *n == name) else {
                return Err(PyKeyError::new_err(format!(
                    "commands['{name}']: no robot of that name; the robots are {}",
                    names.join(", ")
                )));
            };
            let v = float_vector(&v)
                .map_err(|e| PyTypeError::new_err(format!("commands['{name}'] {e}")))?;
            check_torques(&name, &v, self.sim.commands()[i].len(), "commands")
                .map_err(PyValueError::new_err)?;
            values.push((i, v));
        }
        Ok(values)
    }
}

impl PySimulation {
    /// The simulation, unless another call (its own controller, another
    /// thread) is using it right now.
    fn lock(&self) -> PyResult<MutexGuard<'_, Inner>> {
        self.inner.try_lock().map_err(|e| match e {
            std::sync::TryLockError::WouldBlock => PyRuntimeError::new_err(
                "the simulation is busy: it is stepping (read the state from the controller's `inp`, not the Simulation) or another thread is using it; use one Simulation per thread",
            ),
            std::sync::TryLockError::Poisoned(_) => {
                SimulationError::new_err("the simulation failed inside a step; build a new one")
            }
        })
    }

    fn robot_index(&self, name: &str) -> PyResult<usize> {
        self.robots.iter().position(|n| n == name).ok_or_else(|| {
            PyKeyError::new_err(format!(
                "no robot named '{name}'; the robots are {}",
                self.robots.join(", ")
            ))
        })
    }

    /// `n` whole steps, the interpreter released unless the controller is
    /// Python code, looking at Ctrl-C every few hundred steps.
    fn advance(
        &self,
        py: Python<'_>,
        inner: &mut Inner,
        n: u64,
        bar: Option<&indicatif::ProgressBar>,
    ) -> PyResult<()> {
        inner.check_can_step()?;
        if inner.between_halves {
            return Err(PyRuntimeError::new_err(
                "step_control() was called and step_apply() not yet: call step_apply() first",
            ));
        }
        let mut left = n;
        while left > 0 && !inner.sim.is_finished() {
            let chunk = left.min(STEPS_PER_CHECK);
            let t0 = Instant::now();
            let stepped = if inner.python_controller() {
                step_n(&mut inner.sim, chunk)
            } else {
                let sim = &mut inner.sim;
                py.detach(|| step_n(sim, chunk))
            };
            inner.wall_s += t0.elapsed().as_secs_f64();
            stepped.map_err(|e| inner.step_error(e))?;
            left -= chunk;
            if let Some(b) = bar {
                b.set_position(inner.sim.data().step);
            }
            py.check_signals()?;
        }
        Ok(())
    }
}

/// Up to `n` steps, fewer at the end of the run.
fn step_n(sim: &mut Simulation, n: u64) -> Result<(), StepError> {
    for _ in 0..n {
        if sim.is_finished() {
            break;
        }
        sim.step()?;
    }
    Ok(())
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (scene_path, set=None, rrd=None))]
    fn new(
        py: Python<'_>,
        scene_path: PathBuf,
        set: Option<&Bound<'_, PyAny>>,
        rrd: Option<PathBuf>,
    ) -> PyResult<Self> {
        let overrides = overrides(set)?;
        let loaded = coteleop::scene::load(&scene_path, &overrides)
            .map_err(|e| SceneError::new_err(e.to_string()))?;
        let sim = py
            .detach(|| Simulation::from_loaded(&loaded))
            .map_err(|e| SceneError::new_err(e.to_string()))?;
        let model = sim.model();
        if model.device.is_some() {
            return Err(SceneError::new_err(format!(
                "{}: [device]: a Python simulation has no device link; run this scene with `coteleop run`, or remove [device]",
                scene_path.display()
            )));
        }
        let robots: Vec<String> = model.robots.iter().map(|r| r.name().to_string()).collect();
        let task = match &model.task {
            Some(t) => Some(Py::new(py, PyTask::new(t, &robots))?),
            None => None,
        };
        let mut sim = sim;
        let recording = match &rrd {
            Some(path) => {
                let target = RecordTarget {
                    file: Some(path.clone()),
                    viewer_url: None,
                };
                let rec = RecordingObserver::create(&target, sim.model(), sim.data())
                    .map_err(|e| PyOSError::new_err(e.to_string()))?;
                Some(sim.add_observer(Box::new(rec)))
            }
            None => None,
        };
        let model = sim.model();
        Ok(Self {
            roles: model.robots.iter().map(|r| r.role()).collect(),
            dofs: model.robots.iter().map(|r| r.info.q0.len()).collect(),
            dt_s: model.dt_s(),
            control_dt_s: model.control_dt_s(),
            total_steps: model.total_steps,
            scene: scene_path.display().to_string(),
            robots,
            task,
            inner: Mutex::new(Inner {
                sim,
                recording,
                rrd,
                rrd_written: None,
                between_halves: false,
                commands: None,
                stopped: None,
                wall_s: 0.0,
            }),
        })
    }

    /// The robots' names, scene order.
    #[getter]
    fn robots(&self) -> Vec<String> {
        self.robots.clone()
    }

    /// Each robot's role by name ("master" or "slave").
    #[getter]
    fn roles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, r) in self.robots.iter().zip(&self.roles) {
            d.set_item(n, crate::state::role_name(*r))?;
        }
        Ok(d)
    }

    /// Each robot's joint count by name.
    #[getter]
    fn dofs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (n, k) in self.robots.iter().zip(&self.dofs) {
            d.set_item(n, k)?;
        }
        Ok(d)
    }

    /// The physics step, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.dt_s
    }

    /// The control period, s.
    #[getter]
    fn control_dt(&self) -> f64 {
        self.control_dt_s
    }

    /// Steps of the whole run (`sim.duration_s` / dt).
    #[getter]
    fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// Errors are measured after this time, s (`metrics.settle_s`).
    #[getter]
    fn settle_s(&self) -> PyResult<f64> {
        Ok(self.lock()?.sim.model().metrics.settle_s)
    }

    /// The scene file, as given.
    #[getter]
    fn scene(&self) -> &str {
        &self.scene
    }

    /// The scene's cooperative task (one master, two or more slaves), or None.
    #[getter]
    fn task(&self, py: Python<'_>) -> Option<Py<PyTask>> {
        self.task.as_ref().map(|t| t.clone_ref(py))
    }

    /// Simulation time of the next step's start, s.
    #[getter]
    fn time(&self) -> PyResult<f64> {
        let g = self.lock()?;
        Ok(g.sim.data().time_s(g.sim.model()))
    }

    /// Physics steps done.
    #[getter]
    fn step_count(&self) -> PyResult<u64> {
        Ok(self.lock()?.sim.data().step)
    }

    /// Whether every step of the run is done.
    #[getter]
    fn finished(&self) -> PyResult<bool> {
        Ok(self.lock()?.sim.is_finished())
    }

    /// The controller's name (`control.kind`, or a Python controller's).
    #[getter]
    fn controller(&self) -> PyResult<String> {
        Ok(self.lock()?.sim.controller().name().to_string())
    }

    /// Scene warnings found at the start (a robot starting inside the
    /// sponge...).
    #[getter]
    fn warnings(&self) -> PyResult<Vec<String>> {
        Ok(self.lock()?.sim.model().warnings.clone())
    }

    /// Advances `n` physics steps (fewer at the end of the run).
    #[pyo3(signature = (n=1))]
    fn step(&self, py: Python<'_>, n: u64) -> PyResult<()> {
        let mut g = self.lock()?;
        self.advance(py, &mut g, n, None)
    }

    /// The first half of a step: reads the plant and, at a control update,
    /// runs the channel, the controller and the operator's hand. The
    /// commands are then in `commands`, to read or change before
    /// `step_apply()`.
    fn step_control(&self) -> PyResult<()> {
        let mut g = self.lock()?;
        g.check_can_step()?;
        if g.between_halves {
            return Err(PyRuntimeError::new_err(
                "step_control() was called already: call step_apply() next",
            ));
        }
        if g.sim.is_finished() {
            return Err(SimulationError::new_err(
                "the run is finished: every step of sim.duration_s is done",
            ));
        }
        let t0 = Instant::now();
        let r = g.sim.step_control();
        g.wall_s += t0.elapsed().as_secs_f64();
        r.map_err(|e| g.step_error(e))?;
        g.between_halves = true;
        g.commands = None;
        Ok(())
    }

    /// The second half of a step: the commands (as `commands` holds them
    /// now) through the actuators, clamped to the effort limits, act on the
    /// plant for one step.
    fn step_apply(&self, py: Python<'_>) -> PyResult<()> {
        let mut g = self.lock()?;
        g.check_can_step()?;
        if !g.between_halves {
            return Err(PyRuntimeError::new_err(
                "step_apply() needs step_control() first",
            ));
        }
        g.read_back_commands(py, &self.robots)?;
        let t0 = Instant::now();
        let r = g.sim.step_apply();
        g.wall_s += t0.elapsed().as_secs_f64();
        g.between_halves = false;
        g.commands = None;
        r.map_err(|e| g.step_error(e))
    }

    /// The joint commands by robot name (N m or N per joint, URDF order).
    /// Between `step_control()` and `step_apply()` the dict and its arrays
    /// are live: what is written into them is applied.
    #[getter]
    fn commands<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut g = self.lock()?;
        if g.between_halves {
            return g.commands_dict(py, &self.robots);
        }
        arrays_by_name(py, &self.robots, g.sim.commands())
    }

    /// Replaces the commands of the robots named in `value` (held like
    /// the controller's own until its next update).
    #[setter]
    fn set_commands(&self, py: Python<'_>, value: &Bound<'_, PyDict>) -> PyResult<()> {
        let mut g = self.lock()?;
        let values = g.checked_commands(value, &self.robots)?;
        for (i, v) in values {
            g.sim.commands_mut()[i].copy_from_slice(&v);
            // Between the halves the dict handed out shows them too.
            if let Some(d) = &g.commands {
                d.bind(py)
                    .set_item(&self.robots[i], PyArray1::from_vec(py, v))?;
            }
        }
        Ok(())
    }

    /// The torques the joints received at the last step, by robot name:
    /// the commands through the actuators, clamped to the effort limits.
    #[getter]
    fn applied<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        arrays_by_name(py, &self.robots, self.lock()?.sim.applied())
    }

    /// A robot's state as its controller model sees it now: the last
    /// reading (at the start of the last step) and the model's M, C, g,
    /// J and task-space M_x, C_x, G_x there.
    fn state(&self, py: Python<'_>, name: &str) -> PyResult<PyRobotState> {
        let i = self.robot_index(name)?;
        let g = self.lock()?;
        let (model, data) = (g.sim.model(), g.sim.data());
        let r = &model.robots[i];
        let d = &data.robots[i];
        // The reading was taken at the last step's start.
        let time_s = data.step.saturating_sub(1) as f64 * model.dt_s();
        let view = d.view(r);
        let mut state = py
            .detach(|| StateData::recomputed(&view, time_s))
            .map_err(|e| SimulationError::new_err(format!("robot '{name}': {e}")))?;
        if d.is_sensed() {
            state.true_q = Some(d.true_q().to_vec());
            state.true_qd = Some(d.true_qd().to_vec());
        }
        Ok(PyRobotState { data: state })
    }

    /// The loop's signal port at the last control update (X_m, X_L, X_d,
    /// X_S, X_S^d, the errors e_L, e_S, e_m, ...), as numpy arrays; None
    /// when the controller publishes none.
    fn signals<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let g = self.lock()?;
        match g.sim.data().signals() {
            Some(s) => Ok(Some(signals_dict(py, s)?)),
            None => Ok(None),
        }
    }

    /// Runs every remaining step, finishes the recording and returns the
    /// summary: the same keys as `coteleop run --summary`.
    #[pyo3(signature = (progress=false))]
    fn run(&self, py: Python<'_>, progress: bool) -> PyResult<Py<PyAny>> {
        let mut g = self.lock()?;
        // On stderr, like the CLI's.
        let bar = progress.then(|| indicatif::ProgressBar::new(self.total_steps));
        let stepped = self.advance(py, &mut g, u64::MAX, bar.as_ref());
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        stepped?;
        g.finish_recording().map_err(PyOSError::new_err)?;
        let s = g.summary();
        json_to_py(py, &s)
    }

    /// The summary of the steps done so far, as `coteleop run --summary`
    /// writes it.
    fn summary(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let g = self.lock()?;
        let s = g.summary();
        json_to_py(py, &s)
    }

    /// Installs a Python controller: an object with `control(self, inp)`
    /// returning a dict of robot name -> joint torques (a robot left out
    /// gets none), and optionally `init(self, inp)`, `signals(self)`
    /// (the loop's signal port as a dict, for the errors in the summary),
    /// `name`, `needs_task_dynamics` and `reads_channel`. It is initialized
    /// on the state now and runs from the next control update.
    fn set_controller(&self, controller: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut g = self.lock()?;
        g.check_can_step()?;
        if g.between_halves {
            return Err(PyRuntimeError::new_err(
                "set_controller() between step_control() and step_apply(): call step_apply() first",
            ));
        }
        let task = self.task.as_ref().map(|t| t.clone_ref(controller.py()));
        let c = PyController::new(controller, task)?;
        g.sim.set_controller(Box::new(c)).map_err(|e| {
            // It is installed but never started: nothing may step it.
            g.stopped = Some(format!("the controller's init failed: {e}"));
            g.python_error().unwrap_or_else(|| {
                SimulationError::new_err(format!("the controller cannot start: {e}"))
            })
        })
    }

    /// Finishes the recording (it is renamed into place with the summary
    /// as of now); the simulation stays readable. Called by `run()` and on
    /// leaving a `with` block.
    fn close(&self) -> PyResult<()> {
        self.lock()?.finish_recording().map_err(PyOSError::new_err)
    }

    /// The recording's path once finished, else None.
    #[getter]
    fn rrd(&self) -> PyResult<Option<PathBuf>> {
        Ok(self.lock()?.rrd_written.clone())
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&self, _args: &Bound<'_, pyo3::types::PyTuple>) -> PyResult<bool> {
        self.close()?;
        Ok(false)
    }

    fn __repr__(&self) -> String {
        format!(
            "Simulation(scene={:?}, robots={:?}, dt={})",
            self.scene, self.robots, self.dt_s
        )
    }
}

impl Drop for Inner {
    fn drop(&mut self) {
        // A simulation let go without close(): its recording is finished
        // all the same (a file the viewer opens, not a .partial).
        if self.recording.is_some()
            && let Err(e) = self.finish_recording()
        {
            eprintln!("coteleop: the recording could not be finished: {e}");
        }
    }
}
