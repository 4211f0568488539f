//! Where a run's time goes: wall-clock seconds per phase of the step loop,
//! accumulated when a run asks for it (`RunOptions::profile`, `coteleop
//! bench`). One `Instant::now()` per phase boundary (~25 ns), so the
//! profile costs well under 1 % of a step.

use serde::Serialize;
use std::time::Instant;

/// Seconds spent in each phase, summed over the steps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PhaseTimes {
    /// The sensing stage: the sensors' readings and estimates.
    pub sensing_s: f64,
    /// Reading the plant and the controllers' models (FK, J, M, C, g, task space).
    pub model_s: f64,
    /// Delay lines (send and receive).
    pub channel_s: f64,
    /// Control laws: decomposition, locked/shape/master laws, torques, operator.
    pub control_s: f64,
    /// The actuation stage: the drives' bandwidth, step and limits.
    pub actuation_s: f64,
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
        self.sensing_s
            + self.model_s
            + self.channel_s
            + self.actuation_s
            + self.control_s
            + self.rapier_s
            + self.sponge_s
            + self.metrics_s
            + self.record_s
    }
}

/// A distribution of step wall times in logarithmic bins 1 % wide, from
/// 0.1 us to 10 s: percentiles to 1 %, in constant memory (nothing is
/// allocated per step).
#[derive(Debug, Clone)]
pub struct StepTimes {
    counts: Vec<u64>,
    max_us: f64,
    n: u64,
}

impl StepTimes {
    const LOWEST_US: f64 = 0.1;
    const RATIO: f64 = 1.01;
    const BINS: usize = 1852; // ln(1e8) / ln(1.01), to 10 s.

    /// No step yet.
    pub fn new() -> Self {
        Self {
            counts: vec![0; Self::BINS],
            max_us: 0.0,
            n: 0,
        }
    }

    /// One step of `us` microseconds.
    pub fn add(&mut self, us: f64) {
        let bin = ((us / Self::LOWEST_US).max(1.0).ln() / Self::RATIO.ln()) as usize;
        self.counts[bin.min(Self::BINS - 1)] += 1;
        self.max_us = self.max_us.max(us);
        self.n += 1;
    }

    /// Steps measured.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// The longest step, us.
    pub fn max_us(&self) -> f64 {
        self.max_us
    }

    /// The `q`-quantile (0 ..= 1) of the step time, us, as the upper edge
    /// of its bin (at most the longest step); none before a step.
    pub fn quantile_us(&self, q: f64) -> Option<f64> {
        if self.n == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (bin, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let edge = Self::LOWEST_US * Self::RATIO.powi(bin as i32 + 1);
                return Some(edge.min(self.max_us));
            }
        }
        Some(self.max_us)
    }
}

impl Default for StepTimes {
    fn default() -> Self {
        Self::new()
    }
}

/// Paces a loop to the wall clock: the `k`-th step is due `k` periods
/// after the start. A step that ends before its due time sleeps the rest
/// (the thread sleeps, no core is kept busy); one that ends after it is
/// late, and the next steps catch up on their absolute due times.
#[derive(Debug, Clone)]
pub struct Pacer {
    start: Instant,
    period_s: f64,
    steps: u64,
    late_steps: u64,
    max_lateness_s: f64,
    /// Compute time of each step (from the end of the previous sleep), us.
    step_us: StepTimes,
    last: Instant,
}

impl Pacer {
    /// Steps of `period_s` wall seconds each, starting now.
    pub fn new(period_s: f64) -> Self {
        let now = Instant::now();
        Self {
            start: now,
            period_s,
            steps: 0,
            late_steps: 0,
            max_lateness_s: 0.0,
            step_us: StepTimes::new(),
            last: now,
        }
    }

    /// One step is done: records its compute time and lateness, then sleeps
    /// until the next one is due.
    pub fn after_step(&mut self) {
        let now = Instant::now();
        self.step_us
            .add(now.duration_since(self.last).as_secs_f64() * 1e6);
        self.steps += 1;
        let due =
            self.start + std::time::Duration::from_secs_f64(self.steps as f64 * self.period_s);
        if now > due {
            self.late_steps += 1;
            self.max_lateness_s = self
                .max_lateness_s
                .max(now.duration_since(due).as_secs_f64());
        } else {
            std::thread::sleep(due - now);
        }
        self.last = Instant::now();
    }

    /// Steps that ended after their due time.
    pub fn late_steps(&self) -> u64 {
        self.late_steps
    }

    /// The largest lateness of a step, s.
    pub fn max_lateness_s(&self) -> f64 {
        self.max_lateness_s
    }

    /// The distribution of the steps' compute times.
    pub fn step_us(&self) -> &StepTimes {
        &self.step_us
    }

    /// How late the loop is now, s (negative: ahead).
    pub fn lateness_now_s(&self) -> f64 {
        let due = self.steps as f64 * self.period_s;
        self.start.elapsed().as_secs_f64() - due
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
