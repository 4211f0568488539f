//! coteleop: a simulator for cooperative teleoperation.
//!
//! An operator drives one master arm; several slave arms, loaded from URDF,
//! grasp and carry a compliant sponge; master and slaves talk over a delayed
//! channel; model-based controllers compute task-space forces that reach the
//! joints through Jacobian transposes.
//!
//! The modules are layers; each imports only those below it
//! (`docs/architecture.md` draws them, and a test holds the code to it):
//!
//! - **blocks**: [`model`] (URDF -> the controller-side rigid-body model),
//!   [`plant`] (the rapier3d world built from the same URDF), [`channel`]
//!   (delay models and lines), [`operator`] (the hand on the master),
//!   [`device`] (an external device's wire format and link), [`metrics`]
//!   (what a run is judged by);
//! - **control**: [`control`], the controller API (what a controller
//!   reads, writes and publishes) and the laws: the paper's loop, its
//!   couplings and baselines;
//! - **simulation**: [`sim`], the compiled model, the data that changes,
//!   the step in named stages, observers;
//! - **front ends**: [`scene`] (a TOML scene, checked whole and compiled;
//!   errors of every stage are [`field::FieldError`]s, located in the
//!   file), [`record`] (Rerun recordings), [`session`] (a whole run with
//!   recording, device, pacing and profile);
//! - **commands**: [`app`], what the CLI's subcommands run.
//!
//! [`timing`] and [`files`] serve every layer.
//!
//! ```
//! use coteleop::model::{RobotModel, dynamics};
//!
//! // A one-link pendulum: 1 kg at 0.5 m from a joint about y.
//! let urdf = r#"<robot name="p"><link name="base"/>
//!   <joint name="j" type="continuous"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/></joint>
//!   <link name="arm"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
//!     <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link></robot>"#;
//! let model = RobotModel::from_urdf_str(urdf, "pendulum.urdf", None).unwrap();
//! let mut data = model.make_data();
//! dynamics::compute_all(&model, &mut data, &[0.0], &[0.0]).unwrap();
//! // M = m l^2; a positive turn about y lowers the horizontal arm, so the
//! // potential is -m g0 l sin q and g = dV/dq = -m g0 l at q = 0.
//! assert!((data.mass_matrix[(0, 0)] - 0.25).abs() < 1e-12);
//! assert!((data.gravity[0] + 0.5 * 9.81).abs() < 1e-12);
//! ```
#![warn(missing_docs)]
// Index loops over parallel arrays (q, qdot, tau; rows of a matrix) read
// like the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod actuation;
pub mod app;
pub mod channel;
pub mod control;
pub mod device;
pub mod field;
pub mod files;
pub mod metrics;
pub mod model;
pub mod operator;
pub mod plant;
pub mod record;
pub mod scene;
pub(crate) mod seed;
pub mod sensing;
pub mod session;
pub mod sim;
pub mod timing;
