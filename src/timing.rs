//! Where a run's time goes: wall-clock seconds per phase of the step loop,
//! accumulated when a run asks for it (`RunOptions::profile`, `coteleop
//! bench`). One `Instant::now()` per phase boundary (~25 ns), so the
//! profile costs well under 1 % of a step.

use serde::Serialize;
use std::time::Instant;

/// Seconds spent in each phase, summed over the steps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PhaseTimes {
    /// Reading the plant and the controllers' models (FK, J, M, C, g, task space).
    pub model_s: f64,
    /// Delay lines (send and receive).
    pub channel_s: f64,
    /// Control laws: decomposition, locked/shape/master laws, torques, operator.
    pub control_s: f64,
    /// The rapier step (arms, objects, contacts).
    pub rapier_s: f64,
    /// The sponge lattice and its contacts.
    pub sponge_s: f64,
    /// Metrics after the step.
    pub metrics_s: f64,
    /// Recording (buffering and writing).
    pub record_s: f64,
    /// Steps measured.
    pub steps: u64,
}

impl PhaseTimes {
    /// Total of the phases, s.
    pub fn total_s(&self) -> f64 {
        self.model_s
            + self.channel_s
            + self.control_s
            + self.rapier_s
            + self.sponge_s
            + self.metrics_s
            + self.record_s
    }
}

/// A lap timer: `lap()` returns the seconds since the previous lap.
#[derive(Debug, Clone, Copy)]
pub struct Lap(Instant);

impl Lap {
    /// Starts timing now.
    pub fn start() -> Self {
        Self(Instant::now())
    }

    /// Seconds since the last lap (or the start); restarts.
    pub fn lap(&mut self) -> f64 {
        let now = Instant::now();
        let d = now.duration_since(self.0).as_secs_f64();
        self.0 = now;
        d
    }
}
