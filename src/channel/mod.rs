//! The communication channel between master and slaves: delay models and
//! typed delay lines, one per direction (paper Fig. 2, eq. 16 and 29).
//!
//! A [`DelayLine`] is written every step with the sender's value and read
//! at the receiver's time t: it returns the value that was sent at
//! t - T(t), interpolated linearly between the two samples around that
//! instant, and before the first sample arrives it holds the initial value.
//! The theory (paper sec. 5) needs T(t) >= 0 and |dT/dt| < 1 (the receiver
//! never sees time run backwards); models are checked for both when built,
//! and expose the bound Tbar on |dT/dt| the controllers use.

mod delay;
mod line;

pub use delay::{DelayModel, DelaySpec};
pub use line::{DelayLine, MAX_SAMPLES};

/// Why a delay trace file could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ChannelError {
    /// A trace file that cannot be read or parsed.
    #[error("{file}: line {line}: {message}")]
    Trace {
        /// CSV path.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// Both directions' delay models, compiled from the scene's `[channel]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelModel {
    /// Master -> slaves, T_f(t).
    pub forward: DelayModel,
    /// Slaves -> master, T_b(t).
    pub backward: DelayModel,
    /// How long the channel runs, s (the run's duration): a delay line
    /// never keeps more samples than it will be sent, whatever the delay.
    pub horizon_s: f64,
}

impl Default for ChannelModel {
    fn default() -> Self {
        Self {
            forward: DelayModel::Constant(0.0),
            backward: DelayModel::Constant(0.0),
            horizon_s: f64::INFINITY,
        }
    }
}

/// The channel block of the paper's Fig. 2: a delay line each way,
/// `forward_width` values from the master, `backward_width` from the slaves.
#[derive(Debug, Clone)]
pub struct Channel {
    /// Master -> slaves.
    pub forward: DelayLine,
    /// Slaves -> master.
    pub backward: DelayLine,
}

impl Channel {
    /// Empty lines sampled every `dt_s`; each receiver holds zeros until it
    /// is told what it holds before the first arrival.
    pub fn new(
        model: &ChannelModel,
        forward_width: usize,
        backward_width: usize,
        dt_s: f64,
    ) -> Self {
        Self {
            forward: DelayLine::with_horizon(
                model.forward.clone(),
                vec![0.0; forward_width],
                dt_s,
                model.horizon_s,
            ),
            backward: DelayLine::with_horizon(
                model.backward.clone(),
                vec![0.0; backward_width],
                dt_s,
                model.horizon_s,
            ),
        }
    }
}
