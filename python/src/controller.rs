//! A controller written in Python, run by the simulation like a built-in
//! one: at every control update its `control(inp)` gets the robots'
//! states, the task and the channel's delayed samples, and returns the
//! joint torques of each robot by name. A Python exception, or a return
//! value that cannot be used, stops the run; the step raises it.

use crate::state::{PyRobotState, StateData, arrays_by_name};
use crate::task::{PyTask, shape_target_at};
use coteleop::control::{
    ChannelSamples, ControlError, ControlInput, ControlOutput, Controller, LoopSignals,
};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::sync::{Arc, Mutex};

/// The channel's delayed samples at one update.
#[pyclass(frozen, module = "coteleop._coteleop", name = "ChannelSamples")]
pub struct PyChannelSamples {
    samples: ChannelSamples,
    slave_names: Arc<[String]>,
}

#[pymethods]
impl PyChannelSamples {
    /// T_f(t), the forward (master to slaves) delay now, s.
    #[getter]
    fn forward_delay(&self) -> f64 {
        self.samples.forward_delay_s
    }
    /// T_b(t), the backward (slaves to master) delay now, s.
    #[getter]
    fn backward_delay(&self) -> f64 {
        self.samples.backward_delay_s
    }
    /// X_m(t - T_f(t)), m: the master's task position as the slaves receive it.
    #[getter]
    fn master_x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.samples.master_x)
    }
    /// Xdot_m(t - T_f(t)), m/s.
    #[getter]
    fn master_xd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.samples.master_xd)
    }
    /// X_i(t - T_b(t)) of each slave as the master receives it, by name, m.
    #[getter]
    fn slaves_x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        arrays_by_name(py, &self.slave_names, &self.samples.slaves_x)
    }
    /// Xdot_i(t - T_b(t)) of each slave, by name, m/s.
    #[getter]
    fn slaves_xd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        arrays_by_name(py, &self.slave_names, &self.samples.slaves_xd)
    }
    fn __repr__(&self) -> String {
        format!(
            "ChannelSamples(forward_delay={}, backward_delay={}, master_x={:?})",
            self.samples.forward_delay_s, self.samples.backward_delay_s, self.samples.master_x
        )
    }
}

/// What a Python controller reads at one control update.
#[pyclass(frozen, module = "coteleop._coteleop", name = "ControlInput")]
pub struct PyControlInput {
    /// Simulation time, s.
    #[pyo3(get)]
    t: f64,
    /// Control period, s (the time to the next update).
    #[pyo3(get)]
    dt: f64,
    /// Every robot's state by name, in scene order.
    #[pyo3(get)]
    robots: Py<PyDict>,
    /// The scene's cooperative task, or None.
    #[pyo3(get)]
    task: Option<Py<PyTask>>,
    /// The channel's delayed samples, or None (no task, or the controller
    /// says `reads_channel = False`).
    #[pyo3(get)]
    channel: Option<Py<PyChannelSamples>>,
    x_s_desired: Vec<f64>,
    xd_s_desired: Vec<f64>,
}

#[pymethods]
impl PyControlInput {
    /// X_S^d(t), the shape set point now (empty without a task), m.
    #[getter]
    fn x_s_desired<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.x_s_desired)
    }
    /// Its rate, m/s.
    #[getter]
    fn xd_s_desired<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.xd_s_desired)
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        let names: Vec<String> = self
            .robots
            .bind(py)
            .keys()
            .iter()
            .map(|k| k.to_string())
            .collect();
        format!(
            "ControlInput(t={}, dt={}, robots={names:?})",
            self.t, self.dt
        )
    }
}

/// The signal port's vectors, each with its key (the `LoopSignals` field
/// a controller's `signals()` names).
pub fn signal_vectors_mut(s: &mut LoopSignals) -> [(&'static str, &mut Vec<f64>); 15] {
    [
        ("x_m", &mut s.x_m),
        ("x_l_received", &mut s.x_l_received),
        ("xd_l_received", &mut s.xd_l_received),
        ("e_m", &mut s.e_m),
        ("x_l", &mut s.x_l),
        ("xd_l", &mut s.xd_l),
        ("x_d", &mut s.x_d),
        ("e_l", &mut s.e_l),
        ("s_l", &mut s.s_l),
        ("f_l", &mut s.f_l),
        ("locked_weights", &mut s.locked_weights),
        ("x_s", &mut s.x_s),
        ("x_s_desired", &mut s.x_s_desired),
        ("e_s", &mut s.e_s),
        ("s_s", &mut s.s_s),
    ]
}

/// The signal port's scalars, each with its key.
fn signal_scalars_mut(s: &mut LoopSignals) -> [(&'static str, &mut f64); 3] {
    [
        ("delay_forward_s", &mut s.delay_forward_s),
        ("delay_backward_s", &mut s.delay_backward_s),
        ("channel_energy_j", &mut s.channel_energy_j),
    ]
}

/// The signal port as a dict of numpy arrays and floats.
pub fn signals_dict<'py>(py: Python<'py>, s: &LoopSignals) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let mut s = s.clone();
    for (key, v) in signal_vectors_mut(&mut s) {
        d.set_item(key, PyArray1::from_slice(py, v))?;
    }
    for (key, x) in signal_scalars_mut(&mut s) {
        d.set_item(key, *x)?;
    }
    Ok(d)
}

/// A 1-D float array from any sequence of numbers, or why not.
pub fn float_vector(value: &Bound<'_, PyAny>) -> Result<Vec<f64>, String> {
    let a: PyArrayLike1<'_, f64, AllowTypeChange> = value.extract().map_err(|_| {
        format!(
            "is of type {}, not a 1-D sequence of numbers",
            type_name(value)
        )
    })?;
    Ok(a.as_array().iter().copied().collect())
}

/// The Python type's name of `value`.
pub fn type_name(value: &Bound<'_, PyAny>) -> String {
    value
        .get_type()
        .name()
        .map_or("?".into(), |n| n.to_string())
}

/// Checks a robot's torques: `n` finite values.
pub fn check_torques(robot: &str, values: &[f64], n: usize, what: &str) -> Result<(), String> {
    if values.len() != n {
        return Err(format!(
            "{what} for robot '{robot}' has {} values; it has {n} joints (URDF order)",
            values.len()
        ));
    }
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "{what} for robot '{robot}' is {} at joint {k}; torques must be finite",
            values[k]
        ));
    }
    Ok(())
}

/// A controller object written in Python.
pub struct PyController {
    obj: Py<PyAny>,
    name: String,
    needs_task_dynamics: bool,
    reads_channel: bool,
    has_signals: bool,
    task: Option<Py<PyTask>>,
    /// The task's slaves, shared with every update's channel samples.
    slave_names: Arc<[String]>,
    /// What the Python side raised (or what was wrong with its return
    /// value) at the update that stopped the run.
    error: Mutex<Option<PyErr>>,
    signals: Option<LoopSignals>,
}

/// An optional boolean attribute of the controller object.
fn flag(obj: &Bound<'_, PyAny>, name: &str, default: bool) -> PyResult<bool> {
    match obj.getattr_opt(name)? {
        Some(v) => v.is_truthy(),
        None => Ok(default),
    }
}

impl PyController {
    /// Wraps `obj`, which must have a callable `control`.
    pub fn new(obj: &Bound<'_, PyAny>, task: Option<Py<PyTask>>) -> PyResult<Self> {
        let callable = |name: &str| -> PyResult<bool> {
            Ok(obj.getattr_opt(name)?.is_some_and(|f| f.is_callable()))
        };
        if !callable("control")? {
            return Err(PyTypeError::new_err(
                "the controller has no method control(self, inp); give an object whose control(inp) returns a dict of robot name -> joint torques",
            ));
        }
        let name = match obj.getattr_opt("name")? {
            Some(n) if n.is_instance_of::<PyString>() => n.extract::<String>()?,
            _ => obj.get_type().name()?.to_string(),
        };
        Ok(Self {
            obj: obj.clone().unbind(),
            name,
            needs_task_dynamics: flag(obj, "needs_task_dynamics", true)?,
            reads_channel: flag(obj, "reads_channel", true)?,
            has_signals: callable("signals")?,
            slave_names: task
                .as_ref()
                .map_or_else(|| Arc::from([]), |t| Arc::from(t.get().slaves.as_slice())),
            task,
            error: Mutex::new(None),
            signals: None,
        })
    }

    /// The Python error that stopped the run, taken out.
    pub fn take_error(&self) -> Option<PyErr> {
        self.error.lock().ok().and_then(|mut e| e.take())
    }

    /// Stores `err` and gives the control error that stops the step.
    fn fail(&self, err: PyErr) -> ControlError {
        let text = err.to_string();
        if let Ok(mut e) = self.error.lock() {
            *e = Some(err);
        }
        ControlError::Custom(format!("the Python controller: {text}"))
    }

    /// The Python input object of this update.
    fn input<'py>(
        &mut self,
        py: Python<'py>,
        input: &ControlInput<'_>,
    ) -> PyResult<Bound<'py, PyControlInput>> {
        let robots = PyDict::new(py);
        for r in input.robots {
            let data = StateData::from_view(r, input.t_s, self.needs_task_dynamics);
            robots.set_item(r.name, Py::new(py, PyRobotState { data })?)?;
        }
        let (x_s_desired, xd_s_desired) = input
            .task
            .map(|t| shape_target_at(t, input.t_s))
            .unwrap_or_default();
        let channel = match input.channel {
            Some(c) => Some(Py::new(
                py,
                PyChannelSamples {
                    samples: c.clone(),
                    slave_names: Arc::clone(&self.slave_names),
                },
            )?),
            None => None,
        };
        Bound::new(
            py,
            PyControlInput {
                t: input.t_s,
                dt: input.dt_s,
                robots: robots.unbind(),
                task: self.task.as_ref().map(|t| t.clone_ref(py)),
                channel,
                x_s_desired,
                xd_s_desired,
            },
        )
    }

    /// Reads the controller's `signals()` into the port.
    fn read_signals(&mut self, py: Python<'_>, input: &ControlInput<'_>) -> PyResult<()> {
        let value = self.obj.bind(py).call_method0("signals")?;
        if value.is_none() {
            self.signals = None;
            return Ok(());
        }
        let d = value.cast_into::<PyDict>().map_err(|_| {
            PyTypeError::new_err("signals() must return a dict of signal name -> array, or None")
        })?;
        let (m, k) = input.task.map_or((0, 0), |t| (t.task_dim(), t.shape_dim()));
        let s = self.signals.get_or_insert_with(|| LoopSignals::zeros(m, k));
        for (key, v) in d.iter() {
            let key: String = key.extract().map_err(|_| {
                PyTypeError::new_err("signals(): every key must be a signal name (str)")
            })?;
            if let Some((_, field)) = signal_vectors_mut(s).into_iter().find(|(k, _)| *k == key) {
                let values = float_vector(&v)
                    .map_err(|e| PyTypeError::new_err(format!("signals()['{key}'] {e}")))?;
                let want = match key.as_str() {
                    "locked_weights" => values.len(),
                    "x_s" | "x_s_desired" | "e_s" | "s_s" => k,
                    _ => m,
                };
                if values.len() != want {
                    return Err(PyValueError::new_err(format!(
                        "signals()['{key}'] has {} values; it needs {want}",
                        values.len()
                    )));
                }
                if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                    return Err(PyValueError::new_err(format!(
                        "signals()['{key}'] is {} at {i}; signals must be finite",
                        values[i]
                    )));
                }
                *field = values;
            } else if let Some((_, field)) =
                signal_scalars_mut(s).into_iter().find(|(k, _)| *k == key)
            {
                let x: f64 = v.extract().map_err(|_| {
                    PyTypeError::new_err(format!("signals()['{key}'] must be a number"))
                })?;
                if !x.is_finite() {
                    return Err(PyValueError::new_err(format!(
                        "signals()['{key}'] is {x}; signals must be finite"
                    )));
                }
                *field = x;
            } else {
                let mut all = LoopSignals::default();
                let mut keys: Vec<&str> = signal_vectors_mut(&mut all).map(|(k, _)| k).to_vec();
                keys.extend(signal_scalars_mut(&mut all).map(|(k, _)| k));
                return Err(PyValueError::new_err(format!(
                    "signals() has the key '{key}', which is not a signal; the keys are {}",
                    keys.join(", ")
                )));
            }
        }
        Ok(())
    }

    fn control_py(
        &mut self,
        py: Python<'_>,
        input: &ControlInput<'_>,
        output: &mut ControlOutput<'_>,
    ) -> PyResult<()> {
        let inp = self.input(py, input)?;
        let value = self.obj.bind(py).call_method1("control", (inp,))?;
        let t = input.t_s;
        let d = value.cast_into::<PyDict>().map_err(|v| {
            PyTypeError::new_err(format!(
                "control() at t = {t:.4} s returned a value of type {}; return a dict of robot name -> joint torques",
                type_name(&v.into_inner())
            ))
        })?;
        // A robot left out gets no torque.
        for tau in output.torques.iter_mut() {
            tau.fill(0.0);
        }
        for (key, v) in d.iter() {
            let name: String = key.extract().map_err(|_| {
                PyTypeError::new_err(format!(
                    "control() at t = {t:.4} s: every key must be a robot's name (str)"
                ))
            })?;
            let Some(r) = input.robots.iter().find(|r| r.name == name) else {
                let names: Vec<&str> = input.robots.iter().map(|r| r.name).collect();
                return Err(PyValueError::new_err(format!(
                    "control() at t = {t:.4} s returned torques for '{name}', which is not a robot of the scene; its robots are {}",
                    names.join(", ")
                )));
            };
            let values = float_vector(&v).map_err(|e| {
                PyTypeError::new_err(format!(
                    "control() at t = {t:.4} s: the torques for robot '{name}' {e}"
                ))
            })?;
            let tau = &mut output.torques[r.id.index()];
            check_torques(
                &name,
                &values,
                tau.len(),
                &format!("control() at t = {t:.4} s: the torque"),
            )
            .map_err(PyValueError::new_err)?;
            tau.copy_from_slice(&values);
        }
        if self.has_signals {
            self.read_signals(py, input)?;
        }
        Ok(())
    }
}

impl Controller for PyController {
    fn name(&self) -> &str {
        &self.name
    }

    fn needs_task_dynamics(&self) -> bool {
        self.needs_task_dynamics
    }

    fn reads_channel(&self) -> bool {
        self.reads_channel
    }

    fn init(&mut self, input: &ControlInput<'_>) -> Result<(), ControlError> {
        Python::attach(|py| {
            let obj = self.obj.bind(py);
            let has_init = obj
                .getattr_opt("init")
                .map_err(|e| self.fail(e))?
                .is_some_and(|f| f.is_callable());
            if !has_init {
                return Ok(());
            }
            let inp = self.input(py, input).map_err(|e| self.fail(e))?;
            self.obj
                .bind(py)
                .call_method1("init", (inp,))
                .map(|_| ())
                .map_err(|e| self.fail(e))
        })
    }

    fn control(
        &mut self,
        input: &ControlInput<'_>,
        output: &mut ControlOutput<'_>,
    ) -> Result<(), ControlError> {
        Python::attach(|py| self.control_py(py, input, output).map_err(|e| self.fail(e)))
    }

    fn signals(&self) -> Option<&LoopSignals> {
        self.signals.as_ref()
    }
}
