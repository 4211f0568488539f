//! Delay models T(t): constant, sinusoid, a CSV trace, seeded random jitter.

use super::ChannelError;
use crate::field::FieldError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A delay model as a scene describes it.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum DelaySpec {
    /// T(t) = delay_s.
    Constant {
        /// Delay, s.
        delay_s: f64,
    },
    /// T(t) = amplitude_s sin(omega_rad_s t + phase_rad) + offset_s
    /// (the paper's eq. 63: amplitude 0.1, omega 1, offset 0.2 or 0.15).
    Sinusoid {
        /// a, s.
        amplitude_s: f64,
        /// w, rad/s.
        omega_rad_s: f64,
        /// phi, rad.
        #[serde(default)]
        phase_rad: f64,
        /// b, s.
        offset_s: f64,
    },
    /// A measured trace: CSV rows `time_s,delay_s`, linearly interpolated
    /// and held beyond its ends; `rate_bound` is the Tbar the controllers
    /// are told (at least the trace's own largest slope).
    Trace {
        /// CSV file.
        file: std::path::PathBuf,
        /// Bound on |dT/dt| given to the controllers (default: the trace's
        /// largest slope).
        #[serde(default)]
        rate_bound: Option<f64>,
    },
    /// Random jitter around `base_s`: uniform in [0, jitter_s] at knots
    /// `correlation_s` apart, joined linearly (so |dT/dt| <= jitter_s /
    /// correlation_s), and each packet lost with probability `loss`.
    Jitter {
        /// Smallest delay, s.
        base_s: f64,
        /// Width of the jitter, s.
        jitter_s: f64,
        /// Spacing of the random knots, s.
        correlation_s: f64,
        /// Probability that a packet is lost, in [0, 1).
        #[serde(default)]
        loss: f64,
        /// Seed (added to the scene seed).
        #[serde(default)]
        seed: u64,
    },
}

/// A delay model ready to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub enum DelayModel {
    /// Constant delay, s.
    Constant(f64),
    /// a sin(w t + phi) + b.
    Sinusoid {
        /// a, s.
        amplitude_s: f64,
        /// w, rad/s.
        omega_rad_s: f64,
        /// phi, rad.
        phase_rad: f64,
        /// b, s.
        offset_s: f64,
    },
    /// Piecewise-linear samples (time, delay), held beyond the ends.
    Piecewise {
        /// Knot times, increasing, s.
        times_s: Vec<f64>,
        /// Delays at the knots, s.
        delays_s: Vec<f64>,
        /// Tbar given to the controllers.
        rate_bound: f64,
        /// Probability a packet is lost.
        loss: f64,
        /// Seed of the loss draws.
        seed: u64,
    },
}

fn invalid(field: &str, message: String) -> FieldError {
    FieldError::new(field, message)
}

impl DelayModel {
    /// Builds and validates a model; `field` names it in errors, `base_dir`
    /// anchors trace paths, `duration_s` is how long jitter knots are drawn
    /// for, `seed` is the direction's seed (derived from `sim.seed`).
    pub fn from_spec(
        spec: &DelaySpec,
        field: &str,
        base_dir: &Path,
        duration_s: f64,
        seed: u64,
    ) -> Result<Self, FieldError> {
        let model = match spec {
            DelaySpec::Constant { delay_s } => DelayModel::Constant(*delay_s),
            DelaySpec::Sinusoid {
                amplitude_s,
                omega_rad_s,
                phase_rad,
                offset_s,
            } => DelayModel::Sinusoid {
                amplitude_s: *amplitude_s,
                omega_rad_s: *omega_rad_s,
                phase_rad: *phase_rad,
                offset_s: *offset_s,
            },
            DelaySpec::Trace { file, rate_bound } => {
                let path = if file.is_absolute() {
                    file.clone()
                } else {
                    base_dir.join(file)
                };
                let (times_s, delays_s) = read_trace(&path)
                    .map_err(|e| invalid(&format!("{field}.file"), e.to_string()))?;
                let slope = max_slope(&times_s, &delays_s);
                let rate_bound = rate_bound.unwrap_or(slope);
                if rate_bound < slope {
                    return Err(invalid(
                        &format!("{field}.rate_bound"),
                        format!("{rate_bound} is below the trace's own largest |dT/dt| = {slope}"),
                    ));
                }
                DelayModel::Piecewise {
                    times_s,
                    delays_s,
                    rate_bound,
                    loss: 0.0,
                    seed: 0,
                }
            }
            DelaySpec::Jitter {
                base_s,
                jitter_s,
                correlation_s,
                loss,
                seed: s,
            } => {
                if !(correlation_s.is_finite() && *correlation_s > 0.0) {
                    return Err(invalid(
                        &format!("{field}.correlation_s"),
                        format!("must be > 0 s, got {correlation_s}"),
                    ));
                }
                if !(jitter_s.is_finite() && *jitter_s >= 0.0) {
                    return Err(invalid(
                        &format!("{field}.jitter_s"),
                        format!("must be >= 0 s, got {jitter_s}"),
                    ));
                }
                if !(0.0..1.0).contains(loss) {
                    return Err(invalid(
                        &format!("{field}.loss"),
                        format!("must be in [0, 1), got {loss}"),
                    ));
                }
                let mut rng = ChaCha8Rng::seed_from_u64(crate::seed::jitter_knots(seed, *s));
                let knots = (duration_s / correlation_s).ceil() as usize + 2;
                let times_s: Vec<f64> = (0..knots).map(|k| k as f64 * correlation_s).collect();
                let delays_s: Vec<f64> = (0..knots)
                    .map(|_| base_s + jitter_s * rng.random::<f64>())
                    .collect();
                DelayModel::Piecewise {
                    times_s,
                    delays_s,
                    rate_bound: jitter_s / correlation_s,
                    loss: *loss,
                    seed: crate::seed::packet_loss(seed, *s),
                }
            }
        };
        model.validate(field)?;
        Ok(model)
    }

    /// T(t), s.
    pub fn delay_at(&self, t: f64) -> f64 {
        match self {
            DelayModel::Constant(d) => *d,
            DelayModel::Sinusoid {
                amplitude_s,
                omega_rad_s,
                phase_rad,
                offset_s,
            } => amplitude_s * (omega_rad_s * t + phase_rad).sin() + offset_s,
            DelayModel::Piecewise {
                times_s, delays_s, ..
            } => interpolate(times_s, delays_s, t),
        }
    }

    /// dT/dt at t, 1/s (one-sided on trace knots).
    pub fn rate_at(&self, t: f64) -> f64 {
        match self {
            DelayModel::Constant(_) => 0.0,
            DelayModel::Sinusoid {
                amplitude_s,
                omega_rad_s,
                phase_rad,
                ..
            } => amplitude_s * omega_rad_s * (omega_rad_s * t + phase_rad).cos(),
            DelayModel::Piecewise {
                times_s, delays_s, ..
            } => {
                let k = times_s.partition_point(|&x| x <= t);
                if k == 0 || k == times_s.len() {
                    0.0
                } else {
                    (delays_s[k] - delays_s[k - 1]) / (times_s[k] - times_s[k - 1])
                }
            }
        }
    }

    /// Tbar: the bound on |dT/dt| the controllers are given.
    pub fn rate_bound(&self) -> f64 {
        match self {
            DelayModel::Constant(_) => 0.0,
            DelayModel::Sinusoid {
                amplitude_s,
                omega_rad_s,
                ..
            } => (amplitude_s * omega_rad_s).abs(),
            DelayModel::Piecewise { rate_bound, .. } => *rate_bound,
        }
    }

    /// The largest delay the model can produce, s.
    pub fn max_delay(&self) -> f64 {
        match self {
            DelayModel::Constant(d) => *d,
            DelayModel::Sinusoid {
                amplitude_s,
                offset_s,
                ..
            } => amplitude_s.abs() + offset_s,
            DelayModel::Piecewise { delays_s, .. } => delays_s.iter().cloned().fold(0.0, f64::max),
        }
    }

    /// The smallest delay the model can produce, s.
    pub fn min_delay(&self) -> f64 {
        match self {
            DelayModel::Constant(d) => *d,
            DelayModel::Sinusoid {
                amplitude_s,
                offset_s,
                ..
            } => offset_s - amplitude_s.abs(),
            DelayModel::Piecewise { delays_s, .. } => {
                delays_s.iter().cloned().fold(f64::INFINITY, f64::min)
            }
        }
    }

    /// Probability that a packet is lost.
    pub fn loss(&self) -> f64 {
        match self {
            DelayModel::Piecewise { loss, .. } => *loss,
            _ => 0.0,
        }
    }

    pub(crate) fn loss_seed(&self) -> u64 {
        match self {
            DelayModel::Piecewise { seed, .. } => *seed,
            _ => 0,
        }
    }

    /// T >= 0 everywhere, |dT/dt| < 1, finite numbers.
    pub fn validate(&self, field: &str) -> Result<(), FieldError> {
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(invalid(
                    &format!("{field}.{name}"),
                    format!("must be a finite number, got {v}"),
                ))
            }
        };
        match self {
            DelayModel::Constant(d) => finite("delay_s", *d)?,
            DelayModel::Sinusoid {
                amplitude_s,
                omega_rad_s,
                phase_rad,
                offset_s,
            } => {
                finite("amplitude_s", *amplitude_s)?;
                finite("omega_rad_s", *omega_rad_s)?;
                finite("phase_rad", *phase_rad)?;
                finite("offset_s", *offset_s)?;
            }
            DelayModel::Piecewise {
                times_s, delays_s, ..
            } => {
                if times_s.iter().chain(delays_s).any(|v| !v.is_finite()) {
                    return Err(invalid(field, "the delay samples must be finite".into()));
                }
            }
        }
        if self.min_delay() < 0.0 {
            return Err(invalid(
                field,
                format!(
                    "the delay goes down to {:.4} s; a delay must never be negative (raise the offset/base)",
                    self.min_delay()
                ),
            ));
        }
        let rate = self.rate_bound();
        if rate >= 1.0 {
            return Err(invalid(
                field,
                format!(
                    "|dT/dt| reaches {rate:.3}; the theory needs it below 1 (the receiver would see time run backwards): lower the amplitude or frequency"
                ),
            ));
        }
        Ok(())
    }
}

fn interpolate(times: &[f64], values: &[f64], t: f64) -> f64 {
    let k = times.partition_point(|&x| x <= t);
    if k == 0 {
        values[0]
    } else if k == times.len() {
        values[times.len() - 1]
    } else {
        let u = (t - times[k - 1]) / (times[k] - times[k - 1]);
        values[k - 1] + u * (values[k] - values[k - 1])
    }
}

fn max_slope(times: &[f64], values: &[f64]) -> f64 {
    times
        .windows(2)
        .zip(values.windows(2))
        .map(|(t, v)| ((v[1] - v[0]) / (t[1] - t[0])).abs())
        .fold(0.0, f64::max)
}

/// Reads `time_s,delay_s` rows (a header line and `#` comments allowed).
pub(crate) fn read_trace(path: &Path) -> Result<(Vec<f64>, Vec<f64>), ChannelError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ChannelError::Trace {
        file: file.clone(),
        line: 0,
        message: e.to_string(),
    })?;
    let (mut times, mut delays) = (Vec::new(), Vec::new());
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Option<Vec<f64>> = fields.iter().map(|f| f.parse::<f64>().ok()).collect();
        let bad = |message: String| ChannelError::Trace {
            file: file.clone(),
            line: i + 1,
            message,
        };
        match parsed {
            Some(v) if v.len() == 2 && v.iter().all(|x| x.is_finite()) => {
                if let Some(&last) = times.last()
                    && v[0] <= last
                {
                    return Err(bad(format!(
                        "time {} does not increase (after {last})",
                        v[0]
                    )));
                }
                times.push(v[0]);
                delays.push(v[1]);
            }
            _ if times.is_empty() && i == 0 => continue, // header
            _ => return Err(bad(format!("expected 'time_s,delay_s', got '{line}'"))),
        }
    }
    if times.is_empty() {
        return Err(ChannelError::Trace {
            file,
            line: 0,
            message: "no samples".into(),
        });
    }
    Ok((times, delays))
}
