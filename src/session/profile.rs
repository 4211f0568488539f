//! Where a run's time went: the phase timers of a profiled run and the
//! distribution of its steps' wall times.

use crate::sim::{ObserveError, Observer, SimData, SimModel};
use crate::timing::{PhaseTimes, StepTimes};
use std::time::Instant;

/// Where a run's time went: its phases and the distribution of its steps'
/// wall times.
#[derive(Debug, Clone)]
pub struct Profile {
    /// Seconds in each phase, summed over the steps (see
    /// [`crate::sim::SimData::phase_times`]); `steps` is the steps measured.
    pub phases: PhaseTimes,
    /// Wall time of each step, the observers before the profiler included
    /// (the metrics, the recording), us.
    pub step_us: StepTimes,
}

/// Times every step: the wall time from one call to the next is one step
/// and the observers that ran before this one.
pub struct ProfileObserver {
    last: Instant,
    step_us: StepTimes,
}

impl ProfileObserver {
    /// Starts the clock of the first step now.
    pub fn new() -> Self {
        Self {
            last: Instant::now(),
            step_us: StepTimes::new(),
        }
    }

    /// The profile of the `steps` steps watched, with the phase timers of `data`.
    pub fn finish(self, data: &SimData, steps: u64) -> Profile {
        Profile {
            phases: PhaseTimes {
                steps,
                ..data.phase_times()
            },
            step_us: self.step_us,
        }
    }
}

impl Default for ProfileObserver {
    fn default() -> Self {
        Self::new()
    }
}

impl Observer for ProfileObserver {
    fn step(&mut self, _: &SimModel, _: &SimData) -> Result<(), ObserveError> {
        let now = Instant::now();
        self.step_us
            .add(now.duration_since(self.last).as_secs_f64() * 1e6);
        self.last = now;
        Ok(())
    }
}
