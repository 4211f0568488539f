//! The package's exceptions, and the conversions between Python values and
//! the scene's TOML and the summary's JSON.

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

create_exception!(
    coteleop,
    SceneError,
    PyValueError,
    "A scene (or a `set` override) that cannot be used: the message is the CLI's, every error at once, each naming the file, the line and the field."
);
create_exception!(
    coteleop,
    SimulationError,
    PyRuntimeError,
    "A run that cannot go on: the physics diverged, or the controller met a state it cannot handle."
);
create_exception!(
    coteleop,
    StudyError,
    PyValueError,
    "A study file, or a study folder, that cannot be used."
);

/// `value` as a TOML value (the text `--set KEY=VALUE` takes).
pub fn py_to_toml(value: &Bound<'_, PyAny>) -> Result<toml::Value, String> {
    // bool before int: a Python bool is an int.
    if let Ok(b) = value.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if value.is_instance_of::<PyInt>() {
        return value
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| "an integer beyond 64 bits".to_string());
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(
            value.extract::<f64>().map_err(|e| e.to_string())?,
        ));
    }
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_string()));
    }
    if let Ok(d) = value.cast::<PyDict>() {
        let mut t = toml::map::Map::new();
        for (k, v) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| "a table's keys must be str".to_string())?;
            t.insert(k, py_to_toml(&v)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = value
            .try_iter()
            .map_err(|e| e.to_string())?
            .collect::<PyResult<_>>()
            .map_err(|e| e.to_string())?;
        return items
            .iter()
            .map(py_to_toml)
            .collect::<Result<Vec<_>, _>>()
            .map(toml::Value::Array);
    }
    // numpy scalars and arrays, and other numbers.
    if let Ok(list) = value.call_method0("tolist") {
        return py_to_toml(&list);
    }
    if let Ok(x) = value.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(format!(
        "a {} has no TOML form; give a bool, int, float, str, list or dict",
        value
            .get_type()
            .name()
            .map_or("value".into(), |n| n.to_string())
    ))
}

/// A serializable value (a summary) as Python objects, through JSON.
pub fn json_to_py<T: serde::Serialize>(py: Python<'_>, value: &T) -> PyResult<Py<PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| PyRuntimeError::new_err(format!("cannot encode the summary: {e}")))?;
    let json = py.import("json")?;
    Ok(json.call_method1("loads", (text,))?.unbind())
}
