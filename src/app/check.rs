//! Golden metrics: a run's summary compared key by key with a golden JSON
//! file (`coteleop check`).
//!
//! ```json
//! {
//!   "metrics": {
//!     "sponge_dropped": { "expected": false },
//!     "shape_error_rms_m": { "expected": 0.00032, "abs": 0.0003, "rel": 0.5 },
//!     "control_effort_rms.slave1": { "expected": 2.77, "rel": 0.1 },
//!     "sponge_centroid_final_m.2": { "expected": 0.79, "abs": 0.01 }
//!   }
//! }
//! ```
//!
//! Keys are summary keys; a dot walks into maps (`control_effort_rms.slave1`)
//! and arrays (`sponge_centroid_final_m.2`). A number passes when
//! |actual - expected| <= max(abs, rel |expected|) (either tolerance
//! suffices; with neither it must be equal); booleans, strings and null must
//! be equal (a tolerance next to them is kept but not used: an optional
//! time such as `grasp_release_s` may be null in one run and a number in
//! another). Other top-level fields of the file (comments, ...) are kept by
//! `--update`, which rewrites only the expected values.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a golden file cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GoldenError {
    /// The file cannot be read or written.
    #[error("{file}: {message}")]
    Io {
        /// Golden file.
        file: PathBuf,
        /// What failed.
        message: String,
    },
    /// The file is not a golden file.
    #[error("{file}: {message}")]
    Format {
        /// Golden file.
        file: PathBuf,
        /// What is wrong, naming the key.
        message: String,
    },
}

/// One expectation.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Expectation {
    /// The expected value.
    pub expected: Value,
    /// Absolute tolerance (numbers only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub abs: Option<f64>,
    /// Relative tolerance, a fraction of |expected| (numbers only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rel: Option<f64>,
}

/// A golden file: expectations by summary key, plus whatever else the file
/// holds (kept as is).
#[derive(Debug, Clone, PartialEq)]
pub struct Golden {
    /// Where it was read from.
    pub path: PathBuf,
    /// Expectations, key order.
    pub metrics: BTreeMap<String, Expectation>,
    other: serde_json::Map<String, Value>,
}

/// The outcome for one key.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckRow {
    /// Summary key.
    pub key: String,
    /// Expected value.
    pub expected: Value,
    /// The run's value.
    pub actual: Value,
    /// Tolerance as written ("abs 1e-3, rel 10%", "exact").
    pub tolerance: String,
    /// Whether it holds.
    pub pass: bool,
    /// |actual - expected| for numbers.
    pub deviation: Option<f64>,
}

fn format_err(path: &Path, message: String) -> GoldenError {
    GoldenError::Format {
        file: path.to_path_buf(),
        message,
    }
}

impl Golden {
    /// Reads and validates a golden file.
    pub fn read(path: &Path) -> Result<Self, GoldenError> {
        let text = std::fs::read_to_string(path).map_err(|e| GoldenError::Io {
            file: path.to_path_buf(),
            message: format!("cannot read: {e}"),
        })?;
        let value: Value =
            serde_json::from_str(&text).map_err(|e| format_err(path, format!("not JSON: {e}")))?;
        let Value::Object(mut other) = value else {
            return Err(format_err(
                path,
                "must be a JSON object with a \"metrics\" object".into(),
            ));
        };
        let metrics = other
            .remove("metrics")
            .ok_or_else(|| format_err(path, "has no \"metrics\" object".into()))?;
        let Value::Object(map) = metrics else {
            return Err(format_err(path, "\"metrics\" must be an object".into()));
        };
        let mut out = BTreeMap::new();
        for (key, v) in map {
            let e: Expectation = serde_json::from_value(v).map_err(|e| {
                format_err(
                    path,
                    format!("metrics.{key}: {e} (write {{ \"expected\": ..., \"abs\": ..., \"rel\": ... }})"),
                )
            })?;
            for (name, tol) in [("abs", e.abs), ("rel", e.rel)] {
                if let Some(t) = tol
                    && !(t.is_finite() && t >= 0.0)
                {
                    return Err(format_err(
                        path,
                        format!("metrics.{key}.{name}: a tolerance must be >= 0, got {t}"),
                    ));
                }
            }
            out.insert(key, e);
        }
        Ok(Self {
            path: path.to_path_buf(),
            metrics: out,
            other,
        })
    }

    /// Compares a summary (as JSON) with every expectation. A key the
    /// summary does not have is an error (a typo must not pass silently).
    pub fn compare(&self, summary: &Value) -> Result<Vec<CheckRow>, GoldenError> {
        let mut rows = Vec::new();
        for (key, e) in &self.metrics {
            let actual = lookup(summary, key).ok_or_else(|| {
                format_err(
                    &self.path,
                    format!(
                        "metrics.{key}: not a summary key (keys: {})",
                        summary
                            .as_object()
                            .map(|o| o.keys().cloned().collect::<Vec<_>>().join(", "))
                            .unwrap_or_default()
                    ),
                )
            })?;
            let (pass, deviation) = match (e.expected.as_f64(), actual.as_f64()) {
                (Some(x), Some(a)) => {
                    let d = (a - x).abs();
                    let allowed = e.abs.unwrap_or(0.0).max(e.rel.unwrap_or(0.0) * x.abs());
                    (d <= allowed || a == x, Some(d))
                }
                _ => (e.expected == *actual, None),
            };
            let tolerance = match (e.abs, e.rel) {
                (None, None) => "exact".to_string(),
                (Some(a), None) => format!("abs {a:e}"),
                (None, Some(r)) => format!("rel {}%", r * 100.0),
                (Some(a), Some(r)) => format!("abs {a:e} or rel {}%", r * 100.0),
            };
            rows.push(CheckRow {
                key: key.clone(),
                expected: e.expected.clone(),
                actual: actual.clone(),
                tolerance,
                pass,
                deviation,
            });
        }
        Ok(rows)
    }

    /// The same file with every expected value replaced by the run's
    /// (tolerances and other fields kept), as pretty JSON.
    pub fn updated(&self, summary: &Value) -> Result<String, GoldenError> {
        let mut metrics = serde_json::Map::new();
        for row in self.compare(summary)? {
            let mut e = self.metrics[&row.key].clone();
            e.expected = row.actual;
            metrics.insert(
                row.key,
                serde_json::to_value(e).map_err(|err| format_err(&self.path, err.to_string()))?,
            );
        }
        let mut out = self.other.clone();
        out.insert("metrics".into(), Value::Object(metrics));
        serde_json::to_string_pretty(&Value::Object(out))
            .map(|s| s + "\n")
            .map_err(|err| format_err(&self.path, err.to_string()))
    }
}

/// A dotted key in a JSON value (maps by name, arrays by index).
fn lookup<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(v, |cur, part| match cur {
        Value::Object(m) => m.get(part),
        Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get(i)),
        _ => None,
    })
}

/// The comparison as a table, one row per key, then a verdict line.
pub fn render(rows: &[CheckRow]) -> String {
    let show = |v: &Value| match v.as_f64() {
        Some(x) if v.is_f64() => format!("{x:.6e}"),
        _ => v.to_string(),
    };
    let width = rows.iter().map(|r| r.key.len()).max().unwrap_or(3).max(3);
    let mut out = format!(
        "{:<width$}  {:>14}  {:>14}  {:>12}  {:<26}  result\n",
        "key", "expected", "actual", "deviation", "tolerance"
    );
    for r in rows {
        out += &format!(
            "{:<width$}  {:>14}  {:>14}  {:>12}  {:<26}  {}\n",
            r.key,
            show(&r.expected),
            show(&r.actual),
            r.deviation
                .map(|d| format!("{d:.3e}"))
                .unwrap_or_else(|| "-".into()),
            r.tolerance,
            if r.pass { "ok" } else { "FAIL" }
        );
    }
    let failed = rows.iter().filter(|r| !r.pass).count();
    out += &if failed == 0 {
        format!("all {} checks hold\n", rows.len())
    } else {
        format!("FAILED: {failed} of {} checks\n", rows.len())
    };
    out
}
