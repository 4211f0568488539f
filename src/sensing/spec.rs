//! What a scene declares of a robot's sensors (`[sensors]` for every
//! robot, `[robots.<name>.sensors]` for one), and the published profiles
//! those tables start from. `docs/sensing.md` cites every number.

use serde::{Deserialize, Serialize};

/// A named set of sensor settings.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorsProfile {
    /// The plant's exact state: no quantization, noise or latency.
    #[default]
    Ideal,
    /// An industrial arm: 20-bit joint encoders (1 um linear ones on
    /// prismatic joints), velocity estimated from the encoders, a 6-axis
    /// force sensor on the pad (0.02 N noise, 0.05 N bias, 200 Hz), one
    /// control period of latency; actuators with a 300 Hz torque bandwidth.
    Industrial,
    /// The master measures like a Phantom Omni (encoders of about
    /// 0.055 mm at the tip, 3.3 N of force at most); the slaves are
    /// `industrial`.
    Phantom,
}

impl SensorsProfile {
    /// The scene spelling.
    pub fn name(self) -> &'static str {
        match self {
            SensorsProfile::Ideal => "ideal",
            SensorsProfile::Industrial => "industrial",
            SensorsProfile::Phantom => "phantom",
        }
    }
}

/// How the joint velocity the controller reads is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum VelocityEstimator {
    /// The plant's velocity (a tachometer), plus `velocity_noise`.
    Exact,
    /// Backward difference of the measured position.
    Difference,
    /// The backward difference low-passed at `velocity_cutoff_hz` (first
    /// order).
    Lowpass,
    /// Levant's robust exact differentiator of order 2 on the measured
    /// position (backward Euler), its Lipschitz constant
    /// `velocity_lipschitz` (default 1e4 per s^3).
    Levant,
    /// A Kalman filter on the controller's model, driven by the torque the
    /// actuators apply: position, velocity and an acceleration disturbance
    /// per joint, its gains from the declared encoder step and noise.
    Observer,
}

impl VelocityEstimator {
    /// The scene spelling.
    pub fn name(self) -> &'static str {
        match self {
            VelocityEstimator::Exact => "exact",
            VelocityEstimator::Difference => "difference",
            VelocityEstimator::Lowpass => "lowpass",
            VelocityEstimator::Levant => "levant",
            VelocityEstimator::Observer => "observer",
        }
    }
}

/// `[sensors]` / `[robots.<name>.sensors]`: every key optional; a robot's
/// table overrides the scene's, which overrides its profile.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsSpec {
    /// The settings the keys below start from (default `ideal`).
    #[serde(default)]
    pub profile: Option<SensorsProfile>,
    /// Revolute joints: 2^bits counts per revolution.
    #[serde(default)]
    pub encoder_bits: Option<i64>,
    /// Revolute joints: counts per revolution (instead of bits).
    #[serde(default)]
    pub encoder_counts_per_rev: Option<f64>,
    /// Prismatic joints: the encoder's step, m.
    #[serde(default)]
    pub encoder_resolution_m: Option<f64>,
    /// Every joint's step is this distance at the end effector at the
    /// start posture, m (a haptic device's published "position
    /// resolution"): step_i = this / |J_v column i(q0)|.
    #[serde(default)]
    pub encoder_tip_resolution_m: Option<f64>,
    /// White noise on each measured position, 1 sigma, rad or m.
    #[serde(default)]
    pub position_noise: Option<f64>,
    /// The velocity estimate.
    #[serde(default)]
    pub velocity: Option<VelocityEstimator>,
    /// White noise on an exact velocity, 1 sigma, rad/s or m/s.
    #[serde(default)]
    pub velocity_noise: Option<f64>,
    /// `lowpass`: the cutoff, Hz.
    #[serde(default)]
    pub velocity_cutoff_hz: Option<f64>,
    /// `levant`: the bound on the position's third derivative, rad/s^3
    /// or m/s^3.
    #[serde(default)]
    pub velocity_lipschitz: Option<f64>,
    /// The pad force sensor's white noise, 1 sigma per axis, N.
    #[serde(default)]
    pub force_noise_n: Option<f64>,
    /// Its constant offset on every axis, N.
    #[serde(default)]
    pub force_bias_n: Option<f64>,
    /// Its bandwidth (first-order low-pass), Hz; 0: none.
    #[serde(default)]
    pub force_bandwidth_hz: Option<f64>,
    /// Its step, N; 0: continuous.
    #[serde(default)]
    pub force_resolution_n: Option<f64>,
    /// Its range: readings are clamped to +-this, N; 0: none.
    #[serde(default)]
    pub force_saturation_n: Option<f64>,
    /// What the controller reads at an update was measured this many
    /// control periods before (0 to 100).
    #[serde(default)]
    pub latency_periods: Option<i64>,
}

/// `[actuators]` / `[robots.<name>.actuators]`: every key optional; the
/// URDF's effort limits always hold.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorsSpec {
    /// The torque's bandwidth (a first-order lag from command to joint),
    /// Hz; 0: none (the default, or 300 under an `industrial` or
    /// `phantom` sensors profile).
    #[serde(default)]
    pub bandwidth_hz: Option<f64>,
    /// The torque's step, N m (N on prismatic joints); 0: continuous.
    #[serde(default)]
    pub resolution: Option<f64>,
    /// The largest force the end effector can push with beyond the
    /// model's gravity compensation, N (a haptic master's motors; its
    /// gravity is carried apart); 0: none. Under `phantom`, 3.3 on the
    /// master.
    #[serde(default)]
    pub max_task_force_n: Option<f64>,
}
