//! Controllers. This release: joint PD and task PD with gravity
//! compensation, driven by waypoint targets.

pub mod pd;
pub mod trajectory;
