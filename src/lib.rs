//! coteleop: a simulator for cooperative teleoperation.
//!
//! An operator drives one master arm; several slave arms, loaded from URDF,
//! grasp and carry a compliant object; master and slaves talk over a delayed
//! channel; model-based controllers compute task-space forces that reach the
//! joints through Jacobian transposes.
//!
//! Module map (this release): [`model`] is the controller-side robot model
//! (URDF loading and rigid-body dynamics); [`inspect`] builds the report of
//! `coteleop inspect`.
#![warn(missing_docs)]

pub mod inspect;
pub mod model;
