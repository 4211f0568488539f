//! Controllers. [`api`] is what every controller sees and returns, the
//! built-in kinds' and a researcher's alike; [`task`] the scene's
//! cooperative task they read; [`signals`] the port a teleoperation
//! controller publishes; [`joint`] the task-to-joint map they share. The
//! laws: joint PD and task PD with gravity compensation on waypoint
//! targets ([`pd`]); the paper's framework: the passive decomposition of
//! the slaves' dynamics ([`decomposition`]), the laws of the locked and
//! shape systems (HOSMC and the SMC and PD baselines, [`subsystem`],
//! [`hosmc`]), the slaves' side of the loop ([`cooperative`]), the
//! master's synchronization control ([`master`]), the differentiators they
//! need ([`differentiator`]) and the whole loop with its couplings
//! ([`teleop`]).

pub mod api;
pub mod cooperative;
pub mod decomposition;
pub mod differentiator;
pub mod hosmc;
pub mod joint;
pub mod master;
pub mod pd;
pub mod signals;
pub mod subsystem;
pub mod task;
pub mod teleop;
pub mod trajectory;

pub use api::{
    ChannelSamples, ControlContext, ControlError, ControlInput, ControlOutput, Controller,
    ControllerModel, RobotId, RobotInfo, RobotState, Role,
};
pub use joint::{NullSpaceHold, NullSpaceWork, task_to_joint};
pub use signals::LoopSignals;
pub use task::{CooperativeTask, GraspGeometry, MasterEnd, WorkspaceOffset};

use nalgebra::DVector;

/// Makes `v` an `n`-vector, reallocating only when its length differs
/// (nalgebra's `resize_vertically_mut` reallocates every time).
pub(crate) fn ensure_len(v: &mut DVector<f64>, n: usize) {
    if v.len() != n {
        *v = DVector::zeros(n);
    }
}

/// An empty vector that keeps `v`'s allocation, for elements of another
/// type with the same layout (a borrowed view with a shorter lifetime): a
/// buffer of views kept across steps without allocating each step. The
/// standard library collects a mapped `IntoIter` in place when the layouts
/// match.
pub(crate) fn recycle<T, U>(mut v: Vec<T>) -> Vec<U> {
    debug_assert_eq!(std::mem::size_of::<T>(), std::mem::size_of::<U>());
    debug_assert_eq!(std::mem::align_of::<T>(), std::mem::align_of::<U>());
    v.clear();
    v.into_iter()
        .map(|_| unreachable!("the vector is empty"))
        .collect()
}
