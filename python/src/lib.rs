//! `coteleop._coteleop`, the compiled part of the Python package: the
//! simulation, a robot's state, the task, the bridge that runs a Python
//! controller, and the study and recording functions. `python/coteleop/`
//! wraps it; its stubs document every name.

mod controller;
mod errors;
mod simulation;
mod state;
mod task;
mod tools;

use pyo3::prelude::*;

#[pymodule]
fn _coteleop(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<simulation::PySimulation>()?;
    m.add_class::<state::PyRobotState>()?;
    m.add_class::<task::PyTask>()?;
    m.add_class::<controller::PyControlInput>()?;
    m.add_class::<controller::PyChannelSamples>()?;
    m.add("SceneError", py.get_type::<errors::SceneError>())?;
    m.add("SimulationError", py.get_type::<errors::SimulationError>())?;
    m.add("StudyError", py.get_type::<errors::StudyError>())?;
    m.add_function(wrap_pyfunction!(tools::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(tools::read_recording_raw, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
