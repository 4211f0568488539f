//! Entity paths of a coteleop recording, all in one place (documented in the
//! README).

/// 3D world root.
pub const WORLD: &str = "world";
/// Time-series root.
pub const SIGNALS: &str = "signals";
/// What the run is, logged at its start: a static text document holding
/// JSON `{scene, controller, robots: [{name, role}, ...]}` in scene order.
pub const RUN_INFO: &str = "run_info";
/// The run's summary, logged once at its end: a static text document
/// (Markdown holding the summary as a JSON code block).
pub const SUMMARY: &str = "summary";

/// A link's frame (Transform3D at the pose rate).
pub fn link(robot: &str, link: &str) -> String {
    format!("{WORLD}/robots/{robot}/{link}")
}

/// The i-th static shape of a link (child of the link frame).
pub fn link_shape(robot: &str, link: &str, i: usize) -> String {
    format!("{WORLD}/robots/{robot}/{link}/shape_{i}")
}

/// A robot's pad contact-force arrows.
pub fn contact_arrows(robot: &str) -> String {
    format!("{WORLD}/contacts/{robot}")
}

/// Sponge nodes (Points3D) and springs (LineStrips3D).
pub const SPONGE_NODES: &str = "world/sponge/nodes";
/// Sponge springs.
pub const SPONGE_SPRINGS: &str = "world/sponge/springs";
/// The ground plane.
pub const GROUND: &str = "world/ground";

/// A free object's frame and shape.
pub fn object(name: &str) -> String {
    format!("{WORLD}/objects/{name}")
}

// Scalar signals: one entity per signal, one instance per joint or axis,
// named by the entity's static SeriesLines names.

/// Groups of signals under [`SIGNALS`].
pub const ROBOTS: &str = "robots";
/// Grasp forces.
pub const GRASP: &str = "grasp";
/// The sponge's compression, energy and centroid.
pub const SPONGE: &str = "sponge";
/// The operator's force.
pub const OPERATOR: &str = "operator";
/// The master's position and what it receives.
pub const MASTER: &str = "master";
/// The locked system.
pub const LOCKED: &str = "locked";
/// The shape system.
pub const SHAPE: &str = "shape";
/// Errors.
pub const ERRORS: &str = "errors";
/// The sliding variables.
pub const CONTROL: &str = "control";
/// The channel's delays.
pub const CHANNEL: &str = "channel";
/// Group of the channel's passivity: the energy it has generated.
pub const PASSIVITY: &str = "passivity";
/// The energy the channel has generated so far, J (passive: at most 0).
pub const CHANNEL_ENERGY: &str = "signals/passivity/channel_energy_j";
/// Group of the environment's force on the locked system.
pub const CONTACT: &str = "contact";
/// Group of an external device's link.
pub const DEVICE: &str = "device";
/// The force sent to the device, N (an instance per task axis).
pub const DEVICE_FORCE: &str = "signals/device/force_n";
/// 1 while the device link is safe (silent past its timeout), else 0.
pub const DEVICE_SAFE: &str = "signals/device/safe";

/// A group of signals: `signals/<group>`.
pub fn group(name: &str) -> String {
    format!("{SIGNALS}/{name}")
}

/// Joint positions of a robot, rad or m (an instance per joint).
pub fn joint_q(robot: &str) -> String {
    format!("{SIGNALS}/{ROBOTS}/{robot}/q")
}

/// Joint positions as the robot's sensors measured them, rad or m (when
/// they are not exact).
pub fn joint_q_measured(robot: &str) -> String {
    format!("{SIGNALS}/{ROBOTS}/{robot}/q_measured")
}

/// Joint velocities, rad/s or m/s: the plant's.
pub fn joint_qd(robot: &str) -> String {
    format!("{SIGNALS}/{ROBOTS}/{robot}/qd")
}

/// Joint velocities as the robot's sensors estimated them.
pub fn joint_qd_measured(robot: &str) -> String {
    format!("{SIGNALS}/{ROBOTS}/{robot}/qd_measured")
}

/// The pad force on the task axes, N: the plant's, and as the force
/// sensor read it.
pub fn pad_force(robot: &str) -> String {
    format!("{SIGNALS}/{ROBOTS}/{robot}/force_n")
}

/// The pad force as the robot's force sensor read it, N.
pub fn pad_force_measured(robot: &str) -> String {
    format!("{SIGNALS}/{ROBOTS}/{robot}/force_n_measured")
}

/// The joint torques the controller commanded, before the actuators, N m
/// or N (when the actuators are not ideal).
pub fn joint_tau_commanded(robot: &str) -> String {
    format!("{SIGNALS}/{ROBOTS}/{robot}/tau_commanded")
}

/// Applied (clamped) joint torques, N m or N (an instance per joint).
pub fn joint_tau(robot: &str) -> String {
    format!("{SIGNALS}/{ROBOTS}/{robot}/tau")
}

/// End-effector position (`x`, `y`, `z`), m.
pub fn ee_position(robot: &str) -> String {
    format!("{SIGNALS}/{ROBOTS}/{robot}/ee")
}

/// Magnitude of the sponge's force on a robot's pad, N.
pub fn grasp_force(robot: &str) -> String {
    format!("{SIGNALS}/{GRASP}/{robot}/force_n")
}

/// Sponge compression along its grasp axis, m.
pub const SPONGE_COMPRESSION: &str = "signals/sponge/compression_m";
/// Sponge centroid (`x`, `y`, `z`), m.
pub const SPONGE_CENTROID: &str = "signals/sponge/centroid";
/// Sponge elastic energy, J.
pub const SPONGE_ELASTIC_ENERGY: &str = "signals/sponge/elastic_energy_j";

/// A teleoperation signal with an instance per task axis:
/// `signals/<group>/<name>` (operator force, master and locked positions,
/// errors, sliding variables); see the README's table.
pub fn teleop(group: &str, name: &str) -> String {
    format!("{SIGNALS}/{group}/{name}")
}

/// A signal of a slave pair (shape, its set point and error, sliding
/// variable) with an instance per task axis: `signals/<group>/<name>/<a>-<b>`.
pub fn teleop_pair(group: &str, name: &str, pair: &str) -> String {
    format!("{SIGNALS}/{group}/{name}/{pair}")
}

/// Forward delay T_f(t), s.
pub const DELAY_FORWARD: &str = "signals/channel/forward_delay_s";
/// Backward delay T_b(t), s.
pub const DELAY_BACKWARD: &str = "signals/channel/backward_delay_s";
