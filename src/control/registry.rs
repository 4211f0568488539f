//! The controller kinds a scene can name in `control.kind`: each one's
//! tables under `[control]` and the constructor the compile stage calls.
//!
//! A kind lives in its own file: its tables (serde structs with their
//! defaults), a compile function from a [`ControlContext`] to a
//! [`ControllerModel`], and a `const` [`ControllerKind`]. Adding one is that
//! file plus a line in [`KINDS`]; the scene schema does not change.

use super::Controller;
use crate::channel::ChannelModel;
use crate::compile::SimRobotModel;
use crate::field::{FieldError, FieldErrors};
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;

/// Every kind a scene can name.
pub const KINDS: &[ControllerKind] = &[
    super::pd::NONE,
    super::pd::JOINT_PD,
    super::pd::TASK_PD,
    crate::teleop::HOSMC,
    crate::teleop::SMC,
    crate::teleop::PD,
    crate::teleop::P_PLUS_D,
    crate::teleop::WAVE,
    crate::teleop::TDPA,
];

/// The kind named `name`.
pub fn find(name: &str) -> Option<&'static ControllerKind> {
    KINDS.iter().find(|k| k.name == name)
}

/// The names of every kind, for messages.
pub fn names() -> String {
    KINDS.iter().map(|k| k.name).collect::<Vec<_>>().join(", ")
}

/// One controller kind.
#[derive(Clone, Copy)]
pub struct ControllerKind {
    /// The scene spelling of `control.kind`.
    pub name: &'static str,
    /// One line on what it does (for `coteleop` help and docs).
    pub summary: &'static str,
    /// The `[control.<table>]` tables it reads.
    pub tables: &'static [Table],
    /// Builds the kind's constant model from its tables and the compiled
    /// robots, reporting every field error it finds (fields relative to
    /// `[control]` are given from the scene's root: `control.hosmc.k_l`).
    pub compile: fn(&ControlContext<'_>) -> Result<Box<dyn ControllerModel>, FieldErrors>,
}

/// A table under `[control]` and the check of its schema (so a table of a
/// kind that does not run is still checked for unknown keys and types).
#[derive(Clone, Copy)]
pub struct Table {
    /// Its key under `[control]`.
    pub name: &'static str,
    /// Deserializes it, recording why it does not fit.
    pub check: fn(&str, toml::Value, &mut FieldErrors),
}

impl Table {
    /// The table `name`, of type `T`.
    pub const fn of<T: DeserializeOwned>(name: &'static str) -> Self {
        Self {
            name,
            check: check_as::<T>,
        }
    }
}

fn check_as<T: DeserializeOwned>(field: &str, value: toml::Value, errors: &mut FieldErrors) {
    let _ = crate::scene::deserialize_at::<T>(field, value, errors);
}

/// The constant part of a controller, made once by the compile stage:
/// its gains, targets and models. Every run (and every run of a study)
/// instantiates a fresh controller from it.
pub trait ControllerModel: Send + Sync {
    /// The controller in its initial state.
    fn instantiate(&self) -> Box<dyn Controller>;
}

/// What the compile stage gives a kind's constructor.
pub struct ControlContext<'a> {
    /// The kind being compiled.
    pub kind: &'static ControllerKind,
    /// The `[control]` tables by name.
    pub tables: &'a BTreeMap<String, toml::Value>,
    /// The compiled robots, scene (name) order.
    pub robots: &'a [SimRobotModel],
    /// Control period, s (`control.rate_hz`, default the physics step).
    pub control_dt_s: f64,
    /// Errors are measured after this time, s (`metrics.settle_s`).
    pub settle_s: f64,
    /// The compiled channel (both directions).
    pub channel: &'a ChannelModel,
    /// The external device's link, if the scene has one (a device master
    /// is not among `robots`).
    pub device: Option<&'a crate::device::DeviceModel>,
}

impl ControlContext<'_> {
    /// Table `name` as a `T` (its default when the scene has none); an
    /// error names `control.<name>.<field>`.
    pub fn table<T: DeserializeOwned + Default>(&self, name: &str) -> Result<T, FieldErrors> {
        match self.tables.get(name) {
            None => Ok(T::default()),
            Some(v) => {
                let mut errors = FieldErrors::default();
                match crate::scene::deserialize_at(
                    &format!("control.{name}"),
                    v.clone(),
                    &mut errors,
                ) {
                    Some(t) => Ok(t),
                    None => Err(errors),
                }
            }
        }
    }

    /// An error at `control.<field>`.
    pub fn error(&self, field: &str, message: impl Into<String>) -> FieldError {
        FieldError::new(format!("control.{field}"), message)
    }
}
