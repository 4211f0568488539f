//! The scene's cooperative task as Python sees it: who the master and the
//! slaves are, the shape set point X_S^d(t), the workspace offset and the
//! grasped object.

use coteleop::control::{CooperativeTask, MasterEnd, WorkspaceOffset};
use numpy::PyArray1;
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// X_S^d(t) and its rate of `task`, m and m/s.
pub fn shape_target_at(task: &CooperativeTask, t: f64) -> (Vec<f64>, Vec<f64>) {
    let k = task.shape_dim();
    let (mut x, mut xd) = (vec![0.0; k], vec![0.0; k]);
    task.shape_target.sample(t, &mut x, &mut xd);
    (x, xd)
}

/// One master and two or more slaves on the same task axes.
#[pyclass(frozen, module = "coteleop._coteleop", name = "Task")]
pub struct PyTask {
    task: CooperativeTask,
    /// The master's robot name, or None when the master is an external device.
    #[pyo3(get)]
    master: Option<String>,
    /// The slaves' names in scene order: X_S = (X_1 - X_2, X_2 - X_3, ...).
    #[pyo3(get)]
    pub slaves: Vec<String>,
}

impl PyTask {
    /// The task of a compiled scene; `names` are the robots' in scene order.
    pub fn new(task: &CooperativeTask, names: &[String]) -> Self {
        Self {
            master: match task.master {
                MasterEnd::Robot(id) => Some(names[id.index()].clone()),
                MasterEnd::Device { .. } => None,
            },
            slaves: task
                .slaves
                .iter()
                .map(|id| names[id.index()].clone())
                .collect(),
            task: task.clone(),
        }
    }
}

#[pymethods]
impl PyTask {
    /// Task axes per end (m).
    #[getter]
    fn task_dim(&self) -> usize {
        self.task.task_dim()
    }
    /// Length of X_S: m per adjacent pair of slaves.
    #[getter]
    fn shape_dim(&self) -> usize {
        self.task.shape_dim()
    }
    /// X_S at t = 0, from the slaves' start positions, m.
    #[getter]
    fn initial_shape<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.task.initial_shape)
    }
    /// The fixed workspace offset (m per axis), or None when the scene
    /// aligns the workspaces: the controller then takes X_L(0) - X_m(0)
    /// at its first update.
    #[getter]
    fn workspace_offset<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        match &self.task.workspace_offset {
            WorkspaceOffset::Fixed(v) => Some(PyArray1::from_slice(py, v)),
            WorkspaceOffset::Aligned => None,
        }
    }
    /// The grasped object at rest, or None: a dict with size_m, grasp_axis,
    /// grasp_width_m, centre_m, mass_kg, stiffness_n_per_m.
    #[getter]
    fn grasp<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(g) = &self.task.grasp else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("size_m", PyArray1::from_slice(py, &g.size_m))?;
        d.set_item("grasp_axis", PyArray1::from_slice(py, &g.grasp_axis))?;
        d.set_item("grasp_width_m", g.grasp_width_m)?;
        d.set_item("centre_m", PyArray1::from_slice(py, &g.centre_m))?;
        d.set_item("mass_kg", g.mass_kg)?;
        d.set_item("stiffness_n_per_m", g.stiffness_n_per_m)?;
        Ok(Some(d))
    }
    /// X_S^d and its rate at time `t` (s): (x, xd), m and m/s.
    fn shape_target<'py>(
        &self,
        py: Python<'py>,
        t: f64,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (x, xd) = shape_target_at(&self.task, t);
        (PyArray1::from_vec(py, x), PyArray1::from_vec(py, xd))
    }
    /// Slave `k`'s share of a shape vector (X_S or X_S^d), m per axis: the
    /// p_k with p_k - p_(k+1) = pair k and sum of p_k = 0, so that slave k
    /// tracking the locked target plus p_k holds the shape while the
    /// slaves' mean follows the target.
    fn slave_share<'py>(
        &self,
        py: Python<'py>,
        shape: &Bound<'py, PyAny>,
        k: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let shape = crate::controller::float_vector(shape)
            .map_err(|e| PyValueError::new_err(format!("slave_share: the shape {e}")))?;
        if shape.len() != self.task.shape_dim() {
            return Err(PyValueError::new_err(format!(
                "slave_share: the shape has {} values; it needs {} (task_dim per pair of slaves)",
                shape.len(),
                self.task.shape_dim()
            )));
        }
        if k >= self.task.slaves.len() {
            return Err(PyIndexError::new_err(format!(
                "slave_share: slave {k} of {}",
                self.task.slaves.len()
            )));
        }
        let m = self.task.task_dim();
        let share: Vec<f64> = (0..m)
            .map(|a| self.task.slave_share(&shape, k, a))
            .collect();
        Ok(PyArray1::from_vec(py, share))
    }
    fn __repr__(&self) -> String {
        let master = self
            .master
            .as_ref()
            .map_or("None".to_string(), |m| format!("{m:?}"));
        format!(
            "Task(master={master}, slaves={:?}, task_dim={})",
            self.slaves,
            self.task.task_dim()
        )
    }
}
