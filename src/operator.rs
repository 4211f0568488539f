//! The human operator: F_h = F_h* - Z_h Xdot_m on the master's end effector
//! (paper sec. 6), with Z_h a damping (and optionally a stiffness about the
//! hand's rest position) and F_h* a profile per task axis.

use crate::field::FieldError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Why a force trace could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OperatorError {
    /// A force trace that cannot be read or parsed.
    #[error("{file}: {message}")]
    Trace {
        /// CSV path.
        file: String,
        /// What is wrong (with the line, when there is one).
        message: String,
    },
}

fn invalid(field: impl Into<String>, message: String) -> FieldError {
    FieldError::new(field, message)
}

/// One component of the operator's intended force F_h* on one axis, N.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ForceTerm {
    /// amplitude_n sin(omega_rad_s t + phase_rad).
    Sine {
        /// Amplitude, N.
        amplitude_n: f64,
        /// Angular frequency, rad/s.
        omega_rad_s: f64,
        /// Phase, rad.
        #[serde(default)]
        phase_rad: f64,
    },
    /// value_n from at_s on (0 before).
    Step {
        /// Start, s.
        at_s: f64,
        /// Force, N.
        value_n: f64,
    },
    /// From 0 at start_s to value_n at end_s, held after.
    Ramp {
        /// Start, s.
        start_s: f64,
        /// End, s.
        end_s: f64,
        /// Final force, N.
        value_n: f64,
    },
    /// A constant offset, N.
    Constant {
        /// Force, N.
        value_n: f64,
    },
}

impl ForceTerm {
    /// The term at time t, N.
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            ForceTerm::Sine {
                amplitude_n,
                omega_rad_s,
                phase_rad,
            } => amplitude_n * (omega_rad_s * t + phase_rad).sin(),
            ForceTerm::Step { at_s, value_n } => {
                if t >= at_s {
                    value_n
                } else {
                    0.0
                }
            }
            ForceTerm::Ramp {
                start_s,
                end_s,
                value_n,
            } => {
                if t <= start_s {
                    0.0
                } else if t >= end_s {
                    value_n
                } else {
                    value_n * (t - start_s) / (end_s - start_s)
                }
            }
            ForceTerm::Constant { value_n } => value_n,
        }
    }

    fn check(&self, field: &str) -> Result<(), FieldError> {
        let nums: Vec<f64> = match *self {
            ForceTerm::Sine {
                amplitude_n,
                omega_rad_s,
                phase_rad,
            } => vec![amplitude_n, omega_rad_s, phase_rad],
            ForceTerm::Step { at_s, value_n } => vec![at_s, value_n],
            ForceTerm::Ramp {
                start_s,
                end_s,
                value_n,
            } => {
                if end_s <= start_s {
                    return Err(invalid(
                        field,
                        format!("ramp end_s ({end_s}) must be after start_s ({start_s})"),
                    ));
                }
                vec![start_s, end_s, value_n]
            }
            ForceTerm::Constant { value_n } => vec![value_n],
        };
        if nums.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(invalid(field, "values must be finite".into()))
        }
    }
}

/// The operator's intended force F_h*, per task axis.
#[derive(Debug, Clone, PartialEq)]
pub enum ForceProfile {
    /// A sum of terms per axis.
    Terms(Vec<Vec<ForceTerm>>),
    /// A CSV trace `time_s, f_1, ..., f_m`, linearly interpolated, held at
    /// the ends.
    Trace {
        /// Sample times, s.
        times_s: Vec<f64>,
        /// Forces per sample (m values each), N.
        forces_n: Vec<Vec<f64>>,
    },
}

/// The operator model.
#[derive(Debug, Clone, PartialEq)]
pub struct Operator {
    /// F_h*.
    pub profile: ForceProfile,
    /// Hand damping (part of Z_h), N s/m, per axis.
    pub damping_n_s_per_m: Vec<f64>,
    /// Hand stiffness about `rest_m` (part of Z_h), N/m, per axis.
    pub stiffness_n_per_m: Vec<f64>,
    /// The hand's rest position (the master's initial task position), m.
    pub rest_m: Vec<f64>,
}

impl Operator {
    /// Checks dimensions and values; `field` names the scene table.
    pub fn new(
        profile: ForceProfile,
        damping: Vec<f64>,
        stiffness: Vec<f64>,
        rest_m: Vec<f64>,
        field: &str,
    ) -> Result<Self, FieldError> {
        let m = rest_m.len();
        if damping.len() != m || stiffness.len() != m {
            return Err(invalid(
                field,
                format!("damping and stiffness need {m} values (one per master task axis)"),
            ));
        }
        if damping
            .iter()
            .chain(&stiffness)
            .any(|v| !(v.is_finite() && *v >= 0.0))
        {
            return Err(invalid(
                field,
                "damping and stiffness must be >= 0 (a passive hand)".into(),
            ));
        }
        match &profile {
            ForceProfile::Terms(axes) => {
                if axes.len() != m {
                    return Err(invalid(
                        format!("{field}.force"),
                        format!("needs {m} axes of terms, got {}", axes.len()),
                    ));
                }
                for (a, terms) in axes.iter().enumerate() {
                    for t in terms {
                        t.check(&format!("{field}.force[{a}]"))?;
                    }
                }
            }
            ForceProfile::Trace { times_s, forces_n } => {
                if times_s.is_empty() || forces_n.iter().any(|f| f.len() != m) {
                    return Err(invalid(
                        format!("{field}.trace"),
                        format!("needs rows of time and {m} forces"),
                    ));
                }
            }
        }
        Ok(Self {
            profile,
            damping_n_s_per_m: damping,
            stiffness_n_per_m: stiffness,
            rest_m,
        })
    }

    /// F_h* at t into `out`.
    pub fn intended(&self, t: f64, out: &mut [f64]) {
        match &self.profile {
            ForceProfile::Terms(axes) => {
                for (o, terms) in out.iter_mut().zip(axes) {
                    *o = terms.iter().map(|term| term.at(t)).sum();
                }
            }
            ForceProfile::Trace { times_s, forces_n } => {
                let k = times_s.partition_point(|&x| x <= t);
                let n = times_s.len();
                if k == 0 || k == n {
                    out.copy_from_slice(&forces_n[if k == 0 { 0 } else { n - 1 }]);
                } else {
                    let u = (t - times_s[k - 1]) / (times_s[k] - times_s[k - 1]);
                    for (i, o) in out.iter_mut().enumerate() {
                        *o = forces_n[k - 1][i] + u * (forces_n[k][i] - forces_n[k - 1][i]);
                    }
                }
            }
        }
    }

    /// F_h = F_h* - Z_h (Xdot_m, X_m - rest) at t into `out`.
    pub fn force(&self, t: f64, x_m: &[f64], xd_m: &[f64], out: &mut [f64]) {
        self.intended(t, out);
        for i in 0..out.len() {
            out[i] -= self.damping_n_s_per_m[i] * xd_m[i]
                + self.stiffness_n_per_m[i] * (x_m[i] - self.rest_m[i]);
        }
    }
}

/// Reads a force trace CSV: `time_s, f_1, ..., f_m` (header and `#` lines allowed).
pub fn read_force_trace(path: &Path, m: usize) -> Result<ForceProfile, OperatorError> {
    let err = |message: String| OperatorError::Trace {
        file: path.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let (mut times_s, mut forces_n) = (Vec::new(), Vec::new());
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let vals: Option<Vec<f64>> = line.split(',').map(|f| f.trim().parse().ok()).collect();
        match vals {
            Some(v) if v.len() == m + 1 && v.iter().all(|x: &f64| x.is_finite()) => {
                if times_s.last().is_some_and(|&last| v[0] <= last) {
                    return Err(err(format!("line {}: time does not increase", i + 1)));
                }
                times_s.push(v[0]);
                forces_n.push(v[1..].to_vec());
            }
            _ if times_s.is_empty() && i == 0 => continue,
            _ => {
                return Err(err(format!(
                    "line {}: expected time and {m} forces, got '{line}'",
                    i + 1
                )));
            }
        }
    }
    if times_s.is_empty() {
        return Err(err("no samples".into()));
    }
    Ok(ForceProfile::Trace { times_s, forces_n })
}
