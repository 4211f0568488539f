//! The simulation core: the compiled model ([`SimModel`], constant), the
//! data that changes ([`SimData`]), the step in named stages
//! ([`Simulation`]: read the plant into the controller models, the
//! scene's channel, the controller, the operator's hand, then apply,
//! integrate and observe) and the [`Observer`]s that watch it. Running a
//! whole session (recording, device, pacing, progress, profile) is
//! [`crate::session`]'s; reading a scene is [`crate::scene`]'s.

mod channel_stage;
mod data;
mod measure;
mod model;
mod observer;
mod simulation;

pub use data::{SimData, SimRobotData};
pub use model::{
    MAX_STEPS, MetricsModel, ObjectModel, OperatorModel, RecordLevel, RecordModel, SimModel,
    SimRobotModel,
};
pub use observer::{ObserveError, Observer};
pub(crate) use simulation::ee_position;
pub use simulation::{ObserverId, SimError, Simulation, StepError};
