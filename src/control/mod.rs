//! Controllers: joint PD and task PD with gravity compensation driven by
//! waypoint targets, and the passive decomposition of the slaves' dynamics
//! the paper's controllers are built on.

pub mod decomposition;
pub mod differentiator;
pub mod hosmc;
pub mod master;
pub mod pd;
pub mod trajectory;
