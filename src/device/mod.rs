//! An external device in the loop, over UDP: a haptic device as the master
//! (it sends X_m and Xdot_m; the simulation runs the master law on them and
//! sends back F_m to render) or a force input for the simulated master (it
//! sends F_h). [`protocol`] is the wire format, [`DeviceLink`] the socket
//! and what it does with late, lost and malformed datagrams; the runner
//! polls the link before each control update and replies after it.

mod link;
pub mod protocol;

pub use link::{DeviceLink, MAX_DATAGRAMS_PER_POLL};

use crate::field::FieldErrors;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::net::SocketAddr;

/// `[device]`: the UDP link to an external device.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceSpec {
    /// Address to listen on, `host:port`.
    pub bind: String,
    /// Where replies go, `host:port` (default: the sender of the newest
    /// valid datagram).
    #[serde(default)]
    pub peer: Option<String>,
    /// Silence after which the loop goes safe, ms.
    #[serde(default = "default_timeout_ms")]
    pub timeout_ms: f64,
    /// How long the run waits for the first datagram before it starts, s.
    #[serde(default = "default_wait_s")]
    pub wait_s: f64,
    /// The largest force sent back, N (its magnitude over the task axes).
    #[serde(default = "default_max_force_n")]
    pub max_force_n: f64,
    /// Between records: "hold" the newest, or extrapolate it with its
    /// velocity ("velocity", at most one device period ahead).
    #[serde(default)]
    pub interpolation: Interpolation,
    /// A device master's apparent mass per task axis, kg (M_m of the master
    /// law; its driver compensates its gravity, so G_m = C_m = 0).
    #[serde(default)]
    pub inertia_kg: Option<Vec<f64>>,
}

fn default_timeout_ms() -> f64 {
    100.0
}

fn default_wait_s() -> f64 {
    30.0
}

/// A Touch-class device renders about 3.3 N.
fn default_max_force_n() -> f64 {
    3.3
}

/// The apparent endpoint mass of a Phantom Omni / Touch class device, kg.
pub const DEFAULT_INERTIA_KG: f64 = 0.045;

/// How the device's newest record is used between records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Zero-order hold.
    #[default]
    Hold,
    /// First-order hold with the device's own velocity, at most one mean
    /// device period ahead.
    Velocity,
}

/// What the device drives.
#[derive(Debug, Clone, PartialEq)]
pub enum DeviceRole {
    /// The master itself: the robot of this name has `role = "device"`.
    Master {
        /// Scene name.
        name: String,
        /// Apparent mass per axis, kg.
        inertia_kg: Vec<f64>,
    },
    /// The operator's force on the simulated master.
    Force,
}

/// The link's settings, compiled.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceModel {
    /// What the device drives.
    pub role: DeviceRole,
    /// Task axes of a record.
    pub axes: usize,
    /// Listen address.
    pub bind: SocketAddr,
    /// Reply address (None: the last sender).
    pub peer: Option<SocketAddr>,
    /// Silence before going safe, s.
    pub timeout_s: f64,
    /// Wait for the first datagram, s.
    pub wait_s: f64,
    /// Largest force sent back, N.
    pub max_force_n: f64,
    /// Between records.
    pub interpolation: Interpolation,
}

impl DeviceModel {
    /// The record kind the device sends.
    pub fn kind(&self) -> protocol::Kind {
        match self.role {
            DeviceRole::Master { .. } => protocol::Kind::DeviceState,
            DeviceRole::Force => protocol::Kind::DeviceForce,
        }
    }

    /// Checks `[device]` for a device with `axes` task axes; errors under
    /// `device.<field>`.
    pub fn compile(
        spec: &DeviceSpec,
        role: DeviceRole,
        axes: usize,
        errors: &mut FieldErrors,
    ) -> Option<Self> {
        let addr = |field: &str, text: &str, errors: &mut FieldErrors| -> Option<SocketAddr> {
            match text.parse::<SocketAddr>() {
                Ok(a) => Some(a),
                Err(_) => {
                    errors.push(
                        format!("device.{field}"),
                        format!(
                            "\"{text}\" is not an IP address and port; write it like \"127.0.0.1:47001\""
                        ),
                    );
                    None
                }
            }
        };
        let bind = addr("bind", &spec.bind, errors);
        let peer = spec.peer.as_ref().map(|p| addr("peer", p, errors));
        let mut ok = true;
        let mut positive = |field: &str, v: f64, unit: &str, max: f64| {
            if !(v.is_finite() && v > 0.0 && v <= max) {
                errors.push(
                    format!("device.{field}"),
                    format!("must be above 0 and at most {max} {unit}, got {v}"),
                );
                ok = false;
            }
        };
        positive("timeout_ms", spec.timeout_ms, "ms", 60_000.0);
        positive("wait_s", spec.wait_s, "s", 86_400.0);
        positive("max_force_n", spec.max_force_n, "N", 10_000.0);
        let role = match role {
            DeviceRole::Master { name, .. } => {
                let inertia = match &spec.inertia_kg {
                    None => vec![DEFAULT_INERTIA_KG; axes],
                    Some(v) if v.len() == 1 => vec![v[0]; axes],
                    Some(v) if v.len() == axes => v.clone(),
                    Some(v) => {
                        errors.push(
                            "device.inertia_kg",
                            format!(
                                "has {} values; give one (for every axis) or {axes} (one per task axis)",
                                v.len()
                            ),
                        );
                        ok = false;
                        v.clone()
                    }
                };
                if inertia.iter().any(|m| !(m.is_finite() && *m > 1e-6)) {
                    errors.push(
                        "device.inertia_kg",
                        format!(
                            "must be masses above 1e-6 kg, got {inertia:?} (a Touch-class device is about {DEFAULT_INERTIA_KG} kg)"
                        ),
                    );
                    ok = false;
                }
                DeviceRole::Master {
                    name,
                    inertia_kg: inertia,
                }
            }
            DeviceRole::Force => {
                if spec.inertia_kg.is_some() {
                    errors.push(
                        "device.inertia_kg",
                        "is the mass of a device master; a force device drives the simulated master, whose mass is its URDF's: remove it",
                    );
                    ok = false;
                }
                DeviceRole::Force
            }
        };
        if axes == 0 || axes > protocol::MAX_AXES {
            errors.push(
                "device",
                format!(
                    "a device record carries 1 to {} task axes, the scene's master has {axes}",
                    protocol::MAX_AXES
                ),
            );
            ok = false;
        }
        let (Some(bind), true) = (bind, ok) else {
            return None;
        };
        let peer = match peer {
            Some(Some(p)) => Some(p),
            Some(None) => return None,
            None => None,
        };
        Some(Self {
            role,
            axes,
            bind,
            peer,
            timeout_s: spec.timeout_ms * 1e-3,
            wait_s: spec.wait_s,
            max_force_n: spec.max_force_n,
            interpolation: spec.interpolation,
        })
    }
}

/// The device's values for the coming control update (the runner writes
/// them, the controller and the operator read them).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DeviceInput {
    /// A device master's X_m, m (zeros for a force device).
    pub x_m: Vec<f64>,
    /// A device master's Xdot_m, m/s.
    pub xd_m: Vec<f64>,
    /// A force device's F_h, N.
    pub force_n: Vec<f64>,
    /// Nothing valid for `timeout_ms`: the master is held still and its
    /// force is zero.
    pub safe: bool,
}

impl DeviceInput {
    /// Zeros on `axes` axes.
    pub fn zeros(axes: usize) -> Self {
        Self {
            x_m: vec![0.0; axes],
            xd_m: vec![0.0; axes],
            force_n: vec![0.0; axes],
            safe: false,
        }
    }
}

/// What the link saw over a run (the summary's `device`).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct DeviceReport {
    /// The address it listened on.
    pub bind: String,
    /// Datagrams read.
    pub datagrams: u64,
    /// Records taken (valid and newer than the last).
    pub taken: u64,
    /// Datagrams dropped, by reason: bad_magic, bad_version, bad_kind,
    /// bad_length, bad_axes, non_finite, out_of_range, reordered.
    pub dropped: BTreeMap<&'static str, u64>,
    /// Socket errors while reading.
    pub receive_errors: u64,
    /// Times the loop went safe (silence longer than timeout_ms).
    pub timeouts: u64,
    /// Control updates spent safe.
    pub safe_updates: u64,
    /// Replies whose force was clamped to max_force_n.
    pub clamped_updates: u64,
    /// Replies sent.
    pub replies: u64,
    /// Replies the socket refused.
    pub send_errors: u64,
    /// The longest wall time between two records taken, ms.
    pub max_gap_ms: f64,
    /// How long the run waited for the first record, s.
    pub wait_s: f64,
}

impl DeviceReport {
    fn new(model: &DeviceModel) -> Self {
        Self {
            bind: model.bind.to_string(),
            dropped: protocol::DropReason::ALL
                .iter()
                .map(|r| (r.key(), 0))
                .collect(),
            ..Default::default()
        }
    }

    fn drop(&mut self, reason: protocol::DropReason) {
        *self.dropped.entry(reason.key()).or_insert(0) += 1;
    }

    /// Every datagram dropped, whatever the reason.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.values().sum()
    }
}

/// Why the device link cannot run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DeviceError {
    /// The listen address cannot be bound.
    #[error(
        "device: cannot listen on {addr}: {message}; change device.bind (another run may hold the port)"
    )]
    Bind {
        /// The scene's address.
        addr: SocketAddr,
        /// The system's reason.
        message: String,
    },
    /// No valid datagram within `wait_s`.
    #[error(
        "device: no valid datagram on {bind} within {wait_s} s ({dropped} malformed ones dropped); start the device driver, point it at this address, or raise device.wait_s"
    )]
    NoDevice {
        /// The listen address.
        bind: SocketAddr,
        /// How long it waited, s.
        wait_s: f64,
        /// Datagrams that came but were dropped.
        dropped: u64,
    },
    /// A command that runs scenes unattended met a device scene.
    #[error(
        "the scene has an external device (listening on {bind}); only `coteleop run` puts a device in the loop, with the device driver running"
    )]
    NotLive {
        /// The listen address.
        bind: SocketAddr,
    },
    /// A signal ended the wait.
    #[error("device: interrupted while waiting for the first datagram")]
    Interrupted,
}
