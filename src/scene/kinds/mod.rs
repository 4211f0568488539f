//! The controller kinds a scene can name in `control.kind`: each one's
//! tables under `[control]` and the constructor the compile stage calls.
//!
//! A kind is its tables (serde structs with their defaults, in this
//! folder), a compile function from a [`KindContext`] to a
//! [`ControllerModel`], and a `const` [`ControllerKind`]. Adding one is a
//! file here plus a line in [`KINDS`]; the scene schema does not change.

mod simple;
mod teleop;

pub use simple::{JointPdSpec, TargetSpace, TargetSpec, TaskPdSpec};
pub use teleop::{
    CoopPdSpec, CooperativeSpec, DifferentiatorDiscretizationSpec, DifferentiatorSpec,
    HosmcDiscretizationSpec, HosmcSpec, MasterSpec, PPlusDSpec, SmcSpec, TdpaSpec, WaveSpec,
    p_plus_d_damping_shortfall,
};

use crate::control::{ControlContext, ControllerModel};
use crate::field::{FieldError, FieldErrors};
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;

/// Every kind a scene can name.
pub const KINDS: &[ControllerKind] = &[
    simple::NONE,
    simple::JOINT_PD,
    simple::TASK_PD,
    teleop::HOSMC,
    teleop::SMC,
    teleop::PD,
    teleop::P_PLUS_D,
    teleop::WAVE,
    teleop::TDPA,
];

/// The teleoperation kinds (one master, two or more slaves), the paper's
/// first.
pub const TELEOP_KINDS: [&str; 6] = ["hosmc", "smc", "pd", "p_plus_d", "wave", "tdpa"];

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
    pub compile: fn(&KindContext<'_>) -> Result<Box<dyn ControllerModel>, FieldErrors>,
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

/// What the compile stage gives a kind's constructor: the scene's
/// `[control]` tables beside what any controller may read.
pub struct KindContext<'a> {
    /// The kind being compiled.
    pub kind: &'static ControllerKind,
    /// The `[control]` tables by name.
    pub tables: &'a BTreeMap<String, toml::Value>,
    /// The robots, the channel, the task, the rates.
    pub control: ControlContext<'a>,
}

impl KindContext<'_> {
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
