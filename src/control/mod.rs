//! Controllers: joint PD and task PD with gravity compensation driven by
//! waypoint targets; the paper's framework: the passive decomposition of the
//! slaves' dynamics, the laws of the locked and shape systems (HOSMC and the
//! SMC and PD baselines), the master's synchronization control, and the
//! differentiators they need.

pub mod api;
pub mod cooperative;
pub mod decomposition;
pub mod differentiator;
pub mod hosmc;
pub mod master;
pub mod pd;
pub mod registry;
pub mod subsystem;
pub mod trajectory;

pub use api::{ControlError, ControlInput, ControlOutput, Controller, RobotState};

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
