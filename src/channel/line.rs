//! A delay line: written every step, read at t - T(t), interpolated.

use super::DelayModel;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

/// The most samples a line keeps: over a day at 1 kHz; a longer run is
/// refused when it is compiled.
pub const MAX_SAMPLES: usize = 100_000_000;

/// One direction of the channel for vectors of a fixed dimension.
#[derive(Debug, Clone)]
pub struct DelayLine {
    model: DelayModel,
    dim: usize,
    initial: Vec<f64>,
    /// Received samples (send time, value), oldest first; lost packets are
    /// never stored.
    samples: VecDeque<(f64, Vec<f64>)>,
    /// Samples kept: enough to cover the largest delay at the step size.
    capacity: usize,
    /// Storage for samples not in use, made with the line (a send does not
    /// allocate).
    spare: Vec<Vec<f64>>,
    rng: ChaCha8Rng,
    out: Vec<f64>,
}

impl DelayLine {
    /// A line for `dim`-vectors sent every `dt_s`, holding `initial` until
    /// the first sample arrives.
    pub fn new(model: DelayModel, initial: Vec<f64>, dt_s: f64) -> Self {
        Self::with_horizon(model, initial, dt_s, f64::INFINITY)
    }

    /// [`DelayLine::new`] for a line sent to for at most `horizon_s`: it
    /// keeps no more samples than that, so its memory is bounded by the run
    /// and not by the delay (a delay longer than the run holds the initial
    /// value throughout).
    pub fn with_horizon(model: DelayModel, initial: Vec<f64>, dt_s: f64, horizon_s: f64) -> Self {
        let dim = initial.len();
        // Every sample younger than the largest delay (or sent within the
        // horizon), plus two to bracket.
        let span_steps = (model.max_delay().min(horizon_s) / dt_s).ceil();
        assert!(
            span_steps.is_finite() && span_steps < MAX_SAMPLES as f64,
            "a delay line of {span_steps} samples: give it a horizon (the run's duration)"
        );
        let capacity = span_steps as usize + 3;
        let rng = ChaCha8Rng::seed_from_u64(model.loss_seed());
        Self {
            model,
            dim,
            initial: initial.clone(),
            samples: VecDeque::with_capacity(capacity),
            capacity,
            spare: (0..capacity).map(|_| Vec::with_capacity(dim)).collect(),
            rng,
            out: initial,
        }
    }

    /// Replaces the value held before the first sample arrives (for a
    /// sender whose initial value is known only when the run starts).
    pub fn hold_until_first_arrival(&mut self, value: &[f64]) {
        assert_eq!(value.len(), self.dim, "delay line dimension");
        self.initial.copy_from_slice(value);
        self.out.copy_from_slice(value);
    }

    /// The delay model.
    pub fn model(&self) -> &DelayModel {
        &self.model
    }

    /// Sends `value` at time `t_s` (call once per step, times increasing).
    pub fn send(&mut self, t_s: f64, value: &[f64]) {
        assert_eq!(value.len(), self.dim, "delay line dimension");
        let loss = self.model.loss();
        if loss > 0.0 && self.rng.random::<f64>() < loss {
            return;
        }
        // Keep the buffer bounded, reusing the oldest sample's storage.
        let mut slot = if self.samples.len() >= self.capacity {
            self.samples.pop_front().map(|s| s.1)
        } else {
            self.spare.pop()
        }
        .unwrap_or_else(|| Vec::with_capacity(self.dim));
        slot.clear();
        slot.extend_from_slice(value);
        self.samples.push_back((t_s, slot));
    }

    /// The value sent at `t_s - T(t_s)`: interpolated between the received
    /// samples around that time, the initial value before the first, the
    /// newest one if later samples were lost.
    pub fn receive(&mut self, t_s: f64) -> &[f64] {
        let tau = t_s - self.model.delay_at(t_s);
        let n = self.samples.len();
        let k = self.samples.partition_point(|s| s.0 <= tau);
        if k == 0 {
            // Nothing sent at or before tau has arrived yet.
            self.out.copy_from_slice(&self.initial);
        } else if k == n {
            self.out.copy_from_slice(&self.samples[n - 1].1);
        } else {
            let (t0, v0) = &self.samples[k - 1];
            let (t1, v1) = &self.samples[k];
            let u = (tau - t0) / (t1 - t0);
            for i in 0..self.dim {
                self.out[i] = v0[i] + u * (v1[i] - v0[i]);
            }
        }
        &self.out
    }
}
