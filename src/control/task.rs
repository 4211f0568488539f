//! The scene's cooperative task, compiled: who the master and the slaves
//! are, the grasp shape they must hold (X_S^d(t), eq. 61, its waypoints
//! resolved), the offset between the master's and the slaves' workspaces,
//! and the grasped object's geometry. Every teleoperation controller reads
//! the same task, the built-in kinds and a researcher's alike.

use super::api::RobotId;
use super::trajectory::Waypoints;
use crate::model::TaskAxes;

/// Where the master is.
#[derive(Debug, Clone, PartialEq)]
pub enum MasterEnd {
    /// A simulated arm.
    Robot(RobotId),
    /// An external device over UDP: its state arrives in
    /// [`super::ControlInput::device`].
    Device {
        /// Its apparent mass per task axis, kg.
        inertia_kg: Vec<f64>,
    },
}

/// The offset between the workspaces: the locked system follows
/// X_m(t - T_f) + offset, the master follows X_L(t - T_b) - offset.
#[derive(Debug, Clone, PartialEq)]
pub enum WorkspaceOffset {
    /// A fixed offset, m per task axis (`workspace_offset_m`, default zeros).
    Fixed(Vec<f64>),
    /// X_L(0) - X_m(0), measured by the controller at its first update
    /// (`align_workspaces = true`). The task does not hold the value: a
    /// controller computes it in its `init` from the robots' states (the
    /// built-in kinds use the locked position X_L of eq. 8; the slaves'
    /// plain mean is the same at rest when their models are alike).
    Aligned,
}

/// The object the slaves grasp: the sponge at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspGeometry {
    /// Its full size along its own axes, m.
    pub size_m: [f64; 3],
    /// The world direction along which the slaves squeeze it (unit).
    pub grasp_axis: [f64; 3],
    /// Its size along that axis, m.
    pub grasp_width_m: f64,
    /// Its centre at rest, world, m.
    pub centre_m: [f64; 3],
    /// Its mass, kg.
    pub mass_kg: f64,
    /// Its stiffness between the grasped faces, N/m.
    pub stiffness_n_per_m: f64,
}

/// One master and two or more slaves on the same task axes.
#[derive(Debug, Clone)]
pub struct CooperativeTask {
    /// The master.
    pub master: MasterEnd,
    /// The master's scene name (a robot's or the device's).
    pub master_name: String,
    /// The slaves in scene order: X_S = (X_1 - X_2, X_2 - X_3, ...).
    pub slaves: Vec<RobotId>,
    /// The task axes every end of the loop shares.
    pub axes: TaskAxes,
    /// X_S^d(t): `[control.cooperative] x_s_desired` or `x_s_waypoints`,
    /// else the start shape held.
    pub shape_target: Waypoints,
    /// X_S at t = 0, from the slaves' start positions.
    pub initial_shape: Vec<f64>,
    /// The workspace offset.
    pub workspace_offset: WorkspaceOffset,
    /// The grasped object, when the scene has a sponge.
    pub grasp: Option<GraspGeometry>,
}

impl CooperativeTask {
    /// Task axes per end, m.
    pub fn task_dim(&self) -> usize {
        self.axes.len()
    }

    /// Length of X_S: m per adjacent pair of slaves.
    pub fn shape_dim(&self) -> usize {
        self.task_dim() * (self.slaves.len() - 1)
    }

    /// Slave `k`'s share of a shape vector (X_S or X_S^d) on task axis
    /// `axis`: the p_k with p_k - p_(k+1) = pair k and sum over k of p_k = 0,
    /// so that slave k tracking (the locked target) + p_k holds the shape
    /// while the slaves' mean follows the locked target. `shape` has
    /// [`Self::shape_dim`] values, pair after pair.
    pub fn slave_share(&self, shape: &[f64], k: usize, axis: usize) -> f64 {
        let (m, n) = (self.task_dim(), self.slaves.len());
        let pair = |p: usize| shape[p * m + axis];
        // p_0 = (sum over i of the pair sums before i) / N, then down the
        // chain: p_(k+1) = p_k - pair k.
        let mut running = 0.0;
        let mut first = 0.0;
        for p in 0..n - 1 {
            running += pair(p);
            first += running / n as f64;
        }
        first - (0..k).map(pair).sum::<f64>()
    }

    /// The names of the adjacent slave pairs, `a-b`, given the robots'
    /// names in scene order.
    pub fn pair_names(&self, names: &[&str]) -> Vec<String> {
        self.slaves
            .windows(2)
            .map(|w| format!("{}-{}", names[w[0].index()], names[w[1].index()]))
            .collect()
    }
}
