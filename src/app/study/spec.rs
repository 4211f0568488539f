//! The study file: a base scene, the axes that move its keys, how points
//! are drawn from them, the seeds of each point, and what the table keeps.

use super::StudyError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// How the points of a study are drawn from its axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The cross product of the axes (the first axis varies slowest).
    Grid,
    /// `samples` independent uniform draws within the axes' ranges.
    Random,
    /// `samples` Latin-hypercube draws within the axes' ranges.
    Lhs,
}

/// Which runs keep their recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordRuns {
    /// None.
    None,
    /// Run 0 only.
    First,
    /// Every run.
    All,
}

/// An `[[axis]]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFile {
    key: Option<String>,
    keys: Option<Vec<String>>,
    values: Option<Vec<toml::Value>>,
    linspace: Option<(f64, f64, i64)>,
    logspace: Option<(f64, f64, i64)>,
}

/// The study file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    scene: PathBuf,
    #[serde(default = "default_mode")]
    mode: Mode,
    samples: Option<i64>,
    #[serde(default = "one")]
    seeds: i64,
    seed_start: Option<u64>,
    #[serde(default)]
    sample_seed: u64,
    metrics: Option<Vec<String>>,
    #[serde(default = "record_none")]
    record: RecordRuns,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    axis: Vec<AxisFile>,
}

fn default_mode() -> Mode {
    Mode::Grid
}
fn one() -> i64 {
    1
}
fn record_none() -> RecordRuns {
    RecordRuns::None
}

/// What an axis's values are.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisValues {
    /// Listed values (any TOML scalar of one type).
    List(Vec<toml::Value>),
    /// `n` evenly spaced values from `a` to `b`, inclusive.
    Linear {
        /// First value.
        a: f64,
        /// Last value.
        b: f64,
        /// Count.
        n: usize,
    },
    /// `n` values from `a` to `b`, evenly spaced in logarithm.
    Log {
        /// First value (> 0).
        a: f64,
        /// Last value (> 0).
        b: f64,
        /// Count.
        n: usize,
    },
}

/// One axis: the scene keys it moves together and their values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Scene keys, the same spelling as `--set`.
    pub keys: Vec<String>,
    /// The values every key takes together.
    pub values: AxisValues,
}

impl Axis {
    /// The grid values of the axis.
    pub fn grid(&self) -> Vec<toml::Value> {
        match &self.values {
            AxisValues::List(v) => v.clone(),
            &AxisValues::Linear { a, b, n } => (0..n)
                .map(|i| toml::Value::Float(lerp(a, b, i, n)))
                .collect(),
            &AxisValues::Log { a, b, n } => (0..n)
                .map(|i| {
                    // The ends as written (exp(ln a) is not always a).
                    toml::Value::Float(match i {
                        0 => a,
                        _ if i == n - 1 => b,
                        _ => lerp(a.ln(), b.ln(), i, n).exp(),
                    })
                })
                .collect(),
        }
    }

    /// How many grid values the axis has.
    pub fn len(&self) -> usize {
        match &self.values {
            AxisValues::List(v) => v.len(),
            AxisValues::Linear { n, .. } | AxisValues::Log { n, .. } => *n,
        }
    }

    /// Whether the axis has no value (never, once checked).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The value at `u` in [0, 1) of the axis's range: uniform between
    /// the ends of a linear axis, log-uniform on a logarithmic one, one of
    /// the listed values with equal chance.
    pub fn at(&self, u: f64) -> toml::Value {
        match &self.values {
            AxisValues::List(v) => v[((u * v.len() as f64) as usize).min(v.len() - 1)].clone(),
            &AxisValues::Linear { a, b, .. } => toml::Value::Float(a + (b - a) * u),
            &AxisValues::Log { a, b, .. } => {
                toml::Value::Float((a.ln() + (b.ln() - a.ln()) * u).exp())
            }
        }
    }

    /// A label for messages: the keys, comma-separated.
    pub fn label(&self) -> String {
        self.keys.join(", ")
    }
}

/// `a + (b - a) i / (n - 1)`, exact at both ends.
fn lerp(a: f64, b: f64, i: usize, n: usize) -> f64 {
    if n == 1 {
        return a;
    }
    if i == n - 1 {
        return b;
    }
    a + (b - a) * (i as f64 / (n - 1) as f64)
}

/// A study, checked for its own shape (the scene checks its values later).
#[derive(Debug, Clone)]
pub struct Study {
    /// The study file.
    pub file: PathBuf,
    /// Its text, kept for the manifest.
    pub text: String,
    /// The base scene, resolved against the study file's folder.
    pub scene: PathBuf,
    /// How points are drawn.
    pub mode: Mode,
    /// Points drawn in `random` and `lhs` modes.
    pub samples: usize,
    /// Runs per point.
    pub seeds: usize,
    /// `sim.seed` of each point's first run (the next runs count up);
    /// none: the base scene's `sim.seed`.
    pub seed_start: Option<u64>,
    /// Seed of the `random` and `lhs` draws.
    pub sample_seed: u64,
    /// Summary keys that become columns; none: every numeric and boolean one.
    pub metrics: Option<Vec<String>>,
    /// Which runs keep their recording.
    pub record: RecordRuns,
    /// Overrides applied to every run before the axes (`KEY=VALUE`).
    pub set: Vec<String>,
    /// The axes, in file order.
    pub axes: Vec<Axis>,
}

/// The most runs one study may have: a bound on the work and the memory a
/// study file can ask for (a 40 x 40 grid with 16 seeds is 25 600 runs; a
/// million runs of paper_sim is about 125 core-hours).
pub const MAX_RUNS: usize = 1_000_000;

impl Study {
    /// Reads and checks a study file.
    pub fn load(file: &Path) -> Result<Self, StudyError> {
        let text = std::fs::read_to_string(file).map_err(|e| StudyError::Io {
            file: file.to_path_buf(),
            message: format!("cannot read the study: {e}"),
        })?;
        Self::from_str(&text, file)
    }

    /// As [`Study::load`], from text; `file` names it and anchors the scene path.
    pub fn from_str(text: &str, file: &Path) -> Result<Self, StudyError> {
        let bad = |what: &str, message: String| StudyError::Invalid {
            file: file.to_path_buf(),
            what: what.to_string(),
            message,
        };
        let raw: StudyFile = toml::from_str(text).map_err(|e| {
            let at = e
                .span()
                .map(|s| {
                    let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                    format!("line {line}")
                })
                .unwrap_or_else(|| "-".into());
            bad(&at, e.message().trim().to_string())
        })?;
        let dir = file.parent().unwrap_or(Path::new(""));
        let scene = if raw.scene.is_absolute() {
            raw.scene.clone()
        } else {
            dir.join(&raw.scene)
        };
        if raw.axis.is_empty() {
            return Err(bad(
                "axis",
                "a study needs at least one [[axis]] (key = \"...\" and values, linspace or logspace)"
                    .into(),
            ));
        }
        let mut axes = Vec::new();
        for (i, a) in raw.axis.iter().enumerate() {
            axes.push(check_axis(a).map_err(|m| bad(&format!("axis {}", i + 1), m))?);
        }
        for (i, a) in axes.iter().enumerate() {
            for k in &a.keys {
                if let Some(j) = axes[..i].iter().position(|b| b.keys.contains(k)) {
                    return Err(bad(
                        &format!("axis {}", i + 1),
                        format!(
                            "key '{k}' is moved by axis {} already; give each key one axis",
                            j + 1
                        ),
                    ));
                }
                if k == "sim.seed" {
                    return Err(bad(
                        &format!("axis {}", i + 1),
                        "sim.seed is set by `seeds` and `seed_start`, not by an axis".into(),
                    ));
                }
            }
        }
        if !(1..=MAX_RUNS as i64).contains(&raw.seeds) {
            return Err(bad(
                "seeds",
                format!(
                    "must be between 1 and {MAX_RUNS} runs per point (a study's most runs), got {}",
                    raw.seeds
                ),
            ));
        }
        let samples = match (raw.mode, raw.samples) {
            (Mode::Grid, Some(_)) => {
                return Err(bad(
                    "samples",
                    "a grid has the cross product of its axes; samples is for mode = \"random\" or \"lhs\""
                        .into(),
                ));
            }
            (Mode::Grid, None) => 0,
            (_, None) => {
                return Err(bad(
                    "samples",
                    "mode = \"random\" and \"lhs\" need samples = N (the number of points)".into(),
                ));
            }
            (_, Some(n)) if n < 1 => {
                return Err(bad(
                    "samples",
                    format!("a study with zero runs does nothing: samples must be >= 1, got {n}"),
                ));
            }
            (_, Some(n)) => n as usize,
        };
        let study = Self {
            file: file.to_path_buf(),
            text: text.to_string(),
            scene,
            mode: raw.mode,
            samples,
            seeds: raw.seeds as usize,
            seed_start: raw.seed_start,
            sample_seed: raw.sample_seed,
            metrics: raw.metrics,
            record: raw.record,
            set: raw.set,
            axes,
        };
        let points = study.point_count();
        match points.checked_mul(study.seeds) {
            Some(n) if n <= MAX_RUNS => {}
            _ => {
                return Err(bad(
                    match study.mode {
                        Mode::Grid if study.seeds == 1 => "axis",
                        Mode::Grid => "seeds",
                        _ => "samples",
                    },
                    format!(
                        "{points} points x {} seeds is more than {MAX_RUNS} runs; split the study into smaller ones",
                        study.seeds
                    ),
                ));
            }
        }
        Ok(study)
    }

    /// Points of the study (before seeds), saturating.
    pub fn point_count(&self) -> usize {
        match self.mode {
            Mode::Grid => self
                .axes
                .iter()
                .map(Axis::len)
                .try_fold(1usize, |n, k| n.checked_mul(k))
                .unwrap_or(usize::MAX),
            Mode::Random | Mode::Lhs => self.samples,
        }
    }
}

/// The most values one axis may list or space.
const MAX_AXIS_VALUES: i64 = 1_000_000;

fn check_axis(a: &AxisFile) -> Result<Axis, String> {
    let keys = match (&a.key, &a.keys) {
        (Some(k), None) => vec![k.clone()],
        (None, Some(ks)) if !ks.is_empty() => ks.clone(),
        (None, Some(_)) => return Err("keys is empty; name one scene key or more".into()),
        (None, None) => {
            return Err(
                "names no scene key: give key = \"sim.dt_s\" or keys = [\"a\", \"b\"]".into(),
            );
        }
        (Some(_), Some(_)) => return Err("give key or keys, not both".into()),
    };
    for k in &keys {
        crate::scene::parse_override(&format!("{k}=0")).map_err(|m| format!("key {m}"))?;
    }
    let count = |n: i64, what: &str| {
        if n < 1 {
            Err(format!(
                "{what} has {n} values: an empty axis gives a study with zero runs; use n >= 1"
            ))
        } else if n > MAX_AXIS_VALUES {
            Err(format!(
                "{what} asks for {n} values; at most {MAX_AXIS_VALUES}"
            ))
        } else {
            Ok(n as usize)
        }
    };
    let finite = |a: f64, b: f64, what: &str| {
        if a.is_finite() && b.is_finite() {
            Ok(())
        } else {
            Err(format!(
                "{what} ends must be finite numbers, got [{a}, {b}]"
            ))
        }
    };
    let values = match (&a.values, a.linspace, a.logspace) {
        (Some(v), None, None) => {
            if v.is_empty() {
                return Err("values is empty: an empty axis gives a study with zero runs".into());
            }
            check_list(v)?;
            AxisValues::List(v.clone())
        }
        (None, Some((a, b, n)), None) => {
            finite(a, b, "linspace")?;
            AxisValues::Linear {
                a,
                b,
                n: count(n, "linspace")?,
            }
        }
        (None, None, Some((a, b, n))) => {
            finite(a, b, "logspace")?;
            if a <= 0.0 || b <= 0.0 {
                return Err(format!(
                    "logspace ends must be > 0 (they are values, not exponents), got [{a}, {b}]"
                ));
            }
            AxisValues::Log {
                a,
                b,
                n: count(n, "logspace")?,
            }
        }
        (None, None, None) => {
            return Err(
                "has no values: give values = [...], linspace = [a, b, n] or logspace = [a, b, n]"
                    .into(),
            );
        }
        _ => return Err("give one of values, linspace and logspace".into()),
    };
    Ok(Axis { keys, values })
}

/// The values of a list: scalars of one type (integers and floats mix).
fn check_list(v: &[toml::Value]) -> Result<(), String> {
    use toml::Value as V;
    let kind = |x: &V| match x {
        V::Integer(_) | V::Float(_) => Ok("number"),
        V::Boolean(_) => Ok("boolean"),
        V::String(_) => Ok("string"),
        other => Err(format!(
            "values must be numbers, booleans or strings, got a {}",
            other.type_str()
        )),
    };
    let first = kind(&v[0])?;
    for x in v {
        if kind(x)? != first {
            return Err(format!(
                "values mix a {first} with a {}; give one type per axis",
                kind(x)?
            ));
        }
        if let V::Float(f) = x
            && !f.is_finite()
        {
            return Err(format!("values must be finite, got {f}"));
        }
    }
    Ok(())
}
