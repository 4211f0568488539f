//! The pad's force sensor: the true force through the sensor's bandwidth
//! (a first-order low-pass), plus its bias and white noise, rounded to
//! its step and clamped to its range, on each task axis. A noisy or
//! stepped reading reaches the controller through an estimate sized from
//! the declared noise ([`FORCE_RATE`]).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// A force sensor, compiled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceSensorModel {
    /// White noise, 1 sigma per axis, N.
    pub noise_n: f64,
    /// Constant offset on every axis, N.
    pub bias_n: f64,
    /// Bandwidth, Hz (0: none).
    pub bandwidth_hz: f64,
    /// Step, N (0: continuous).
    pub resolution_n: f64,
    /// Range, N (0: none).
    pub saturation_n: f64,
}

impl ForceSensorModel {
    /// The exact force.
    pub fn ideal() -> Self {
        Self {
            noise_n: 0.0,
            bias_n: 0.0,
            bandwidth_hz: 0.0,
            resolution_n: 0.0,
            saturation_n: 0.0,
        }
    }

    /// Whether it reads the exact force.
    pub fn is_ideal(&self) -> bool {
        *self == Self::ideal()
    }
}

/// The rate at which a pad force may change, as the spectral density of
/// a white force rate, N^2/s: the estimate's filter is the steady-state
/// Kalman filter of a random walk of that intensity read through the
/// sensor's declared noise (0.02 N at 1 kHz: about 2.5 Hz).
pub const FORCE_RATE: f64 = 1e-4;

/// The steady-state Kalman gain of a random walk of density `q` (per
/// second) read with variance `r` every `h` s.
pub fn random_walk_gain(q: f64, r: f64, h: f64) -> f64 {
    // P- = P + q h, K = P- / (P- + r), P = (1 - K) P-: the fixed point
    // solves P-^2 = q h (P- + r).
    let qh = q * h;
    let p = 0.5 * (qh + (qh * qh + 4.0 * qh * r).sqrt());
    p / (p + r)
}

/// A force sensor in a run: its filter's state.
#[derive(Debug, Clone)]
pub struct ForceSensor {
    model: ForceSensorModel,
    alpha: f64,
    filtered: Vec<f64>,
    /// Which task axes are forces (the others, rotations, read zero).
    linear: Vec<bool>,
    /// The estimate of a noisy reading: its gain (1: the reading itself)
    /// and state.
    gain: f64,
    estimate: Vec<f64>,
    started: bool,
}

impl ForceSensor {
    /// The sensor of `model` on task axes of which `linear` are forces,
    /// sampled every `h` s.
    pub fn new(model: &ForceSensorModel, linear: &[bool], h: f64) -> Self {
        Self {
            model: *model,
            alpha: super::lowpass_factor(model.bandwidth_hz, h),
            filtered: vec![0.0; linear.len()],
            linear: linear.to_vec(),
            gain: if model.noise_n > 0.0 || model.resolution_n > 0.0 {
                let r =
                    model.noise_n * model.noise_n + model.resolution_n * model.resolution_n / 12.0;
                random_walk_gain(FORCE_RATE, r, h)
            } else {
                1.0
            },
            estimate: vec![0.0; linear.len()],
            started: false,
        }
    }

    /// The reading of the true force `truth` into `out`.
    pub fn sample(&mut self, truth: &[f64], rng: &mut impl Rng, out: &mut [f64]) {
        let m = &self.model;
        for (a, (&f, o)) in truth.iter().zip(out.iter_mut()).enumerate() {
            if !self.linear[a] {
                *o = f;
                continue;
            }
            let y = &mut self.filtered[a];
            if self.started {
                *y += self.alpha * (f - *y);
            } else {
                *y = f;
            }
            let noise: f64 = if m.noise_n > 0.0 {
                StandardNormal.sample(rng)
            } else {
                0.0
            };
            let mut r = super::quantize(*y + m.bias_n + m.noise_n * noise, m.resolution_n);
            if m.saturation_n > 0.0 {
                r = r.clamp(-m.saturation_n, m.saturation_n);
            }
            // What the controller reads: the reading, or under noise its
            // estimate.
            let e = &mut self.estimate[a];
            *e = if self.started {
                *e + self.gain * (r - *e)
            } else {
                r
            };
            *o = *e;
        }
        self.started = true;
    }
}
