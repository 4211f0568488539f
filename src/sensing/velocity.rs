//! A joint velocity from its measured positions alone: the backward
//! difference, the difference low-passed, or Levant's differentiator.
//! A 20-bit encoder differenced at 1 kHz steps the velocity by
//! 2 pi / 2^20 / 1 ms = 6e-3 rad/s at every count; the low-pass trades
//! that for lag, Levant's differentiator (order 2, stepped by backward
//! Euler) for an error of order L^(1/3) eps^(2/3) (eps the encoder's half
//! step, L the bound on the third derivative).

use super::{SensorModel, VelocityEstimator};
use crate::control::differentiator::{Differentiator, DifferentiatorDiscretization};

/// `lowpass`'s cutoff when a scene gives none, Hz.
pub const DEFAULT_CUTOFF_HZ: f64 = 50.0;
/// `levant`'s Lipschitz constant when a scene gives none, per s^3: a
/// bound on the third derivative that the grasp's closing and its
/// contacts reach on the shipped arms (100 loses the sliding regime at
/// the first contact).
pub const DEFAULT_LIPSCHITZ: f64 = 1e4;

/// One joint's velocity from its measured position.
pub struct PositionDifferentiator {
    how: How,
    h: f64,
    last: Option<f64>,
    /// The low-pass's state and its factor per step.
    filtered: f64,
    alpha: f64,
}

enum How {
    Difference,
    Lowpass,
    Levant(Box<Differentiator>),
}

impl PositionDifferentiator {
    /// As `model` declares, for samples every `h` s.
    pub fn new(model: &SensorModel, h: f64) -> Self {
        let how = match model.velocity {
            VelocityEstimator::Lowpass => How::Lowpass,
            VelocityEstimator::Levant => match Differentiator::with_discretization(
                2,
                model.velocity_lipschitz,
                DifferentiatorDiscretization::Implicit,
            ) {
                Ok(d) => How::Levant(Box::new(d)),
                // The compile stage refused a bad constant.
                Err(_) => How::Difference,
            },
            _ => How::Difference,
        };
        Self {
            how,
            h,
            last: None,
            filtered: 0.0,
            alpha: super::lowpass_factor(model.velocity_cutoff_hz, h),
        }
    }

    /// The velocity after the reading `q`.
    pub fn update(&mut self, q: f64) -> f64 {
        let difference = self.last.map_or(0.0, |p| (q - p) / self.h);
        self.last = Some(q);
        match &mut self.how {
            How::Difference => difference,
            How::Lowpass => {
                self.filtered += self.alpha * (difference - self.filtered);
                self.filtered
            }
            How::Levant(d) => d.update(q, self.h)[1],
        }
    }
}
