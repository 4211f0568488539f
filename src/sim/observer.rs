//! Observers: what watches a simulation step by step without changing it.
//! The metrics, the recording and the profile are observers; a library
//! user adds their own with [`super::Simulation::add_observer`]. Each reads
//! the constant [`SimModel`] and the [`SimData`] after every step.

use super::{SimData, SimModel};
use crate::metrics::Summary;

/// Why an observer could not go on.
#[derive(Debug, thiserror::Error)]
#[error(transparent)]
pub struct ObserveError(pub Box<dyn std::error::Error + Send + Sync>);

/// Something that watches every step. Observers are `Any`, so a caller
/// reads its own back without taking it out:
/// [`super::Simulation::observer`].
pub trait Observer: std::any::Any + Send {
    /// After every step (`data.step` steps done), with the commands as the
    /// plant applied them.
    fn step(&mut self, model: &SimModel, data: &SimData) -> Result<(), ObserveError>;

    /// Adds the observer's measures to the run's summary (its `extra`
    /// map, or any field it owns).
    fn summarize(&self, _summary: &mut Summary) {}
}
