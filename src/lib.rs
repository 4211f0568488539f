//! coteleop: a simulator for cooperative teleoperation.
//!
//! An operator drives one master arm; several slave arms, loaded from URDF,
//! grasp and carry a compliant sponge; master and slaves talk over a delayed
//! channel; model-based controllers compute task-space forces that reach the
//! joints through Jacobian transposes.
//!
//! The modules follow the data: [`model`] (URDF -> controller-side rigid-body
//! model) and [`plant`] (the rapier3d world built from the same URDF);
//! [`scene`] (TOML scenes) and [`runner`] (the step loop) tie them together
//! with [`control`] and [`channel`] (delay lines); [`metrics`] and [`record`] (Rerun) observe the run;
//! [`inspect`] backs `coteleop inspect`.
#![warn(missing_docs)]

pub mod channel;
pub mod control;
pub mod inspect;
pub mod metrics;
pub mod model;
pub mod plant;
pub mod record;
pub mod runner;
pub mod scene;
