//! A robot's state as Python sees it: a copy taken at one instant (the
//! controller model's reading and what the model computes from it), whose
//! fields become numpy arrays when read.

use coteleop::control::{RobotState as RustRobotState, Role};
use coteleop::model::{KernelError, RobotData, RobotModel, TaskSpace, dynamics};
use nalgebra::DMatrix;
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The task axes' names by row of the geometric Jacobian.
const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// A matrix, row-major, with its shape.
#[derive(Clone, Debug, Default)]
pub struct Matrix {
    rows: usize,
    cols: usize,
    values: Vec<f64>,
}

impl Matrix {
    /// A copy of `m`, row-major.
    pub fn of(m: &DMatrix<f64>) -> Self {
        Self::rows_of(m, 0..m.nrows())
    }

    /// Rows `rows` of `m` (a task Jacobian from the geometric one).
    fn rows_of(m: &DMatrix<f64>, rows: impl ExactSizeIterator<Item = usize>) -> Self {
        let (n, cols) = (rows.len(), m.ncols());
        let mut values = Vec::with_capacity(n * cols);
        for i in rows {
            values.extend((0..cols).map(|j| m[(i, j)]));
        }
        Self {
            rows: n,
            cols,
            values,
        }
    }

    /// As a new numpy array.
    pub fn to_numpy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let a = Array2::from_shape_vec((self.rows, self.cols), self.values.clone())
            .expect("the values fill the shape");
        PyArray2::from_owned_array(py, a)
    }
}

/// Task-space dynamics of a state, when the task Jacobian is regular.
#[derive(Clone, Debug, Default)]
struct TaskDynamics {
    m_x: Matrix,
    c_x: Matrix,
    g_x: Vec<f64>,
    jbar: Matrix,
    condition_number: f64,
}

/// One robot's state at one instant, copied out of the simulation.
#[derive(Clone, Debug)]
pub struct StateData {
    pub name: String,
    pub role: &'static str,
    pub time_s: f64,
    pub observed: bool,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub q0: Vec<f64>,
    pub x0: Vec<f64>,
    pub x: Vec<f64>,
    pub xd: Vec<f64>,
    pub xdd: Option<Vec<f64>>,
    pub force: Vec<f64>,
    pub true_q: Option<Vec<f64>>,
    pub true_qd: Option<Vec<f64>>,
    axes: Vec<String>,
    mass: Matrix,
    coriolis: Matrix,
    gravity: Vec<f64>,
    jacobian_task: Matrix,
    jacobian_dot_task: Matrix,
    jacobian_6d: Matrix,
    ee_pose: Matrix,
    /// The task-space dynamics, or why they are not defined here.
    task: Result<TaskDynamics, String>,
}

/// The role's name as a scene spells it.
pub fn role_name(role: Role) -> &'static str {
    match role {
        Role::Master => "master",
        Role::Slave => "slave",
        Role::Device => "device",
    }
}

impl StateData {
    /// From the controller's view of a robot at a control update, whose
    /// kernels are those of its q, qd; with the task dynamics the
    /// simulation computed when `with_task_dynamics` (else none: the
    /// controller said it needs none).
    pub fn from_view(r: &RustRobotState<'_>, time_s: f64, with_task_dynamics: bool) -> Self {
        let task = if with_task_dynamics {
            Ok(task_dynamics(r.task))
        } else {
            Err("not computed: the controller says needs_task_dynamics = False".to_string())
        };
        Self::with(r, r.data, time_s, task)
    }

    /// From a robot's reading between updates: its kernels are computed
    /// anew from q, qd (on a scratch copy; the simulation is not touched).
    pub fn recomputed(r: &RustRobotState<'_>, time_s: f64) -> Result<Self, KernelError> {
        let mut data = r.model.make_data();
        dynamics::compute_all(r.model, &mut data, r.q, r.qd)?;
        let task = fresh_task(r.model, &data, r.task);
        Ok(Self::with(r, &data, time_s, task))
    }

    fn with(
        r: &RustRobotState<'_>,
        data: &RobotData,
        time_s: f64,
        task: Result<TaskDynamics, String>,
    ) -> Self {
        let rows = r.task.axes.rows();
        let pose = data.world_from_ee.to_homogeneous();
        Self {
            name: r.name.to_string(),
            role: role_name(r.role),
            time_s,
            observed: r.observed,
            q: r.q.to_vec(),
            qd: r.qd.to_vec(),
            q0: r.q0.to_vec(),
            x0: r.x0.to_vec(),
            x: r.x.to_vec(),
            xd: r.xd.to_vec(),
            xdd: r.xdd.map(<[f64]>::to_vec),
            force: r.force.to_vec(),
            true_q: None,
            true_qd: None,
            axes: rows.iter().map(|&i| AXIS_NAMES[i].to_string()).collect(),
            mass: Matrix::of(&data.mass_matrix),
            coriolis: Matrix::of(&data.coriolis),
            gravity: data.gravity.iter().copied().collect(),
            jacobian_task: Matrix::rows_of(&data.jacobian, rows.iter().copied()),
            jacobian_dot_task: Matrix::rows_of(&data.jacobian_dot, rows.iter().copied()),
            jacobian_6d: Matrix::of(&data.jacobian),
            ee_pose: Matrix::of(&DMatrix::from_iterator(4, 4, pose.iter().copied())),
            task,
        }
    }
}

fn task_dynamics(t: &TaskSpace) -> TaskDynamics {
    TaskDynamics {
        m_x: Matrix::of(&t.inertia),
        c_x: Matrix::of(&t.coriolis),
        g_x: t.gravity.iter().copied().collect(),
        jbar: Matrix::of(&t.jacobian_inverse),
        condition_number: t.condition_number,
    }
}

/// The task-space dynamics of `data` on a scratch copy of `task`.
fn fresh_task(
    model: &RobotModel,
    data: &RobotData,
    task: &TaskSpace,
) -> Result<TaskDynamics, String> {
    let mut t = TaskSpace::new(model, task.axes.clone()).map_err(|e| e.to_string())?;
    t.max_condition_number = task.max_condition_number;
    t.compute(data).map_err(|e| e.to_string())?;
    Ok(task_dynamics(&t))
}

fn array<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// A dict of `names[i]` -> a numpy copy of `values[i]`.
pub fn arrays_by_name<'py>(
    py: Python<'py>,
    names: &[String],
    values: &[Vec<f64>],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, v) in names.iter().zip(values) {
        d.set_item(name, array(py, v))?;
    }
    Ok(d)
}

/// A robot's state at one instant: the measured joint state, the task
/// state, and the controller model's dynamics there. Every array is a
/// new copy, safe to keep and to change.
#[pyclass(frozen, module = "coteleop._coteleop", name = "RobotState")]
pub struct PyRobotState {
    pub data: StateData,
}

#[pymethods]
impl PyRobotState {
    /// Scene name.
    #[getter]
    fn name(&self) -> &str {
        &self.data.name
    }
    /// "master" or "slave".
    #[getter]
    fn role(&self) -> &str {
        self.data.role
    }
    /// Simulation time of the reading, s.
    #[getter]
    fn time(&self) -> f64 {
        self.data.time_s
    }
    /// Whether the model's kernels succeeded on this state.
    #[getter]
    fn observed(&self) -> bool {
        self.data.observed
    }
    /// The task axes, e.g. ["x", "z"].
    #[getter]
    fn axes(&self) -> Vec<String> {
        self.data.axes.clone()
    }
    /// Joint positions (measured), rad or m, URDF joint order.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, &self.data.q)
    }
    /// Joint velocities (measured or estimated), rad/s or m/s.
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, &self.data.qd)
    }
    /// Initial joint positions.
    #[getter]
    fn q0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, &self.data.q0)
    }
    /// Initial task position, m.
    #[getter]
    fn x0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, &self.data.x0)
    }
    /// End-effector task position, m (rad on rotation axes).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, &self.data.x)
    }
    /// End-effector task velocity, J qd.
    #[getter]
    fn xd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, &self.data.xd)
    }
    /// Task acceleration estimated by the sensing stage, or None.
    #[getter]
    fn xdd<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.data.xdd.as_deref().map(|v| array(py, v))
    }
    /// The environment's force on the end effector's pad along the task
    /// axes, N (measured).
    #[getter]
    fn force<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, &self.data.force)
    }
    /// The plant's true joint positions when the sensors are not exact
    /// (else None: q is the truth).
    #[getter]
    fn true_q<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.data.true_q.as_deref().map(|v| array(py, v))
    }
    /// The plant's true joint velocities, or None.
    #[getter]
    fn true_qd<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.data.true_qd.as_deref().map(|v| array(py, v))
    }
    /// M(q), n x n.
    #[getter(M)]
    fn mass<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.data.mass.to_numpy(py)
    }
    /// C(q, qd), n x n (Christoffel-consistent: Mdot - 2C is skew).
    #[getter(C)]
    fn coriolis<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.data.coriolis.to_numpy(py)
    }
    /// g(q), n.
    #[getter]
    fn g<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, &self.data.gravity)
    }
    /// The task Jacobian J (k x n): xd = J qd.
    #[getter(J)]
    fn jacobian<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.data.jacobian_task.to_numpy(py)
    }
    /// Its time derivative Jdot (k x n).
    #[getter(Jdot)]
    fn jacobian_dot<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.data.jacobian_dot_task.to_numpy(py)
    }
    /// The geometric Jacobian at the end effector, 6 x n, world axes
    /// (linear rows, then angular).
    #[getter]
    fn jacobian_6d<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.data.jacobian_6d.to_numpy(py)
    }
    /// The end effector's pose in the world, 4 x 4 homogeneous.
    #[getter]
    fn ee_pose<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.data.ee_pose.to_numpy(py)
    }
    /// Task inertia M_x = (J M^-1 J^T)^-1, k x k; None where J is singular.
    #[getter(M_x)]
    fn task_inertia<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.data.task.as_ref().ok().map(|t| t.m_x.to_numpy(py))
    }
    /// Task Coriolis matrix C_x, k x k; None where J is singular.
    #[getter(C_x)]
    fn task_coriolis<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.data.task.as_ref().ok().map(|t| t.c_x.to_numpy(py))
    }
    /// Task gravity G_x = Jbar^T g, k; None where J is singular.
    #[getter(G_x)]
    fn task_gravity<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.data.task.as_ref().ok().map(|t| array(py, &t.g_x))
    }
    /// The dynamically consistent inverse Jbar = M^-1 J^T M_x, n x k
    /// (J^-1 when square); None where J is singular.
    #[getter(Jbar)]
    fn jacobian_inverse<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.data.task.as_ref().ok().map(|t| t.jbar.to_numpy(py))
    }
    /// sigma_max / sigma_min of J; None where the task dynamics failed.
    #[getter]
    fn condition_number(&self) -> Option<f64> {
        self.data.task.as_ref().ok().map(|t| t.condition_number)
    }
    /// Why M_x, C_x, G_x and Jbar are None here (a singular J), or None.
    #[getter]
    fn task_error(&self) -> Option<String> {
        self.data.task.as_ref().err().cloned()
    }

    fn __repr__(&self) -> String {
        let d = &self.data;
        format!(
            "RobotState(name={:?}, role={:?}, time={}, q={:?}, x={:?})",
            d.name, d.role, d.time_s, d.q, d.x
        )
    }
}
