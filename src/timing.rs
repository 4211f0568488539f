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

/// CPU seconds this process has used so far, all threads together
/// (exited ones included): what a run costs on one core, the recording
/// SDK's encoder threads counted. None where the clock is unavailable.
pub fn process_cpu_time_s() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `t` is a valid, writable timespec for the call.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
        (rc == 0).then_some(t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// The CPU this runs on and how many CPUs the process may use, for the
/// head of a benchmark table (numbers from different machines differ).
pub fn machine_description() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| format!("{} CPU", std::env::consts::ARCH));
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{model}, {cpus} CPU(s) available to this process")
}
