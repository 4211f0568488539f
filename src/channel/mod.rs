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
pub use line::DelayLine;

/// Why a delay model or channel was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ChannelError {
    /// A parameter out of range, naming the field and the fix.
    #[error("{field}: {message}")]
    Invalid {
        /// Dotted field (e.g. `channel.forward.amplitude_s`).
        field: String,
        /// What is wrong and how to fix it.
        message: String,
    },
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
