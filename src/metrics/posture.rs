//! How far each slave's tool turns over a run: a task of positions leaves
//! the orientation to the null space, so a swapped arm's tool may drift.

use super::Summary;
use nalgebra::UnitQuaternion;

/// How far each slave's end effector turns from its first orientation
/// (a task of positions leaves the orientation to the null space).
#[derive(Debug, Clone, Default)]
pub struct PostureDrift {
    /// Per slave: the first orientation and the largest angle from it, rad.
    slaves: Vec<(String, Option<UnitQuaternion<f64>>, f64)>,
}

impl PostureDrift {
    /// For the slaves named `slaves`, in order.
    pub fn new(slaves: impl IntoIterator<Item = String>) -> Self {
        Self {
            slaves: slaves.into_iter().map(|n| (n, None, 0.0)).collect(),
        }
    }

    /// Each slave's end-effector orientation now, in the same order.
    pub fn update(&mut self, orientations: impl Iterator<Item = UnitQuaternion<f64>>) {
        for ((_, start, max), now) in self.slaves.iter_mut().zip(orientations) {
            let first = *start.get_or_insert(now);
            *max = max.max(first.angle_to(&now));
        }
    }

    /// Writes `ee_rotation_drift_max_deg`.
    pub fn write(&self, s: &mut Summary) {
        for (name, _, max) in &self.slaves {
            s.ee_rotation_drift_max_deg
                .insert(name.clone(), max.to_degrees());
        }
    }
}
