//! `[sensors]` and `[actuators]` compiled for one robot: its profile's
//! settings, then the scene's keys, then the robot's own; every value
//! checked against physics and the step, each error naming its key. The
//! published figures behind the profiles are in `docs/sensing.md`.

use crate::actuation::ActuatorModel;
use crate::control::Role;
use crate::field::FieldErrors;
use crate::model::{RobotModel, kinematics};
use crate::sensing::force::ForceSensorModel;
use crate::sensing::{
    ActuatorsSpec, MAX_LATENCY_PERIODS, SensorModel, SensorsProfile, SensorsSpec,
    VelocityEstimator, encoders, velocity,
};

/// Encoder bits of an industrial arm's joints.
pub const INDUSTRIAL_ENCODER_BITS: u32 = 20;
/// An industrial linear encoder's step, m.
pub const INDUSTRIAL_LINEAR_STEP_M: f64 = 1e-6;
/// An industrial pad force sensor: noise (1 sigma), bias, bandwidth.
pub const INDUSTRIAL_FORCE_NOISE_N: f64 = 0.02;
/// Its bias, N.
pub const INDUSTRIAL_FORCE_BIAS_N: f64 = 0.05;
/// Its bandwidth, Hz.
pub const INDUSTRIAL_FORCE_BANDWIDTH_HZ: f64 = 200.0;
/// An industrial drive's torque bandwidth, Hz.
pub const INDUSTRIAL_TORQUE_BANDWIDTH_HZ: f64 = 300.0;
/// A Phantom Omni's nominal position resolution at the tip, m.
pub const PHANTOM_TIP_RESOLUTION_M: f64 = 0.055e-3;
/// A Phantom Omni's largest force, N.
pub const PHANTOM_MAX_FORCE_N: f64 = 3.3;

/// The settings of a profile for a robot of `role`, as a spec with every
/// key given.
fn profile_spec(profile: SensorsProfile, role: Role) -> (SensorsSpec, ActuatorsSpec) {
    let industrial = (
        SensorsSpec {
            profile: Some(profile),
            encoder_bits: Some(INDUSTRIAL_ENCODER_BITS as i64),
            encoder_resolution_m: Some(INDUSTRIAL_LINEAR_STEP_M),
            velocity: Some(VelocityEstimator::Observer),
            force_noise_n: Some(INDUSTRIAL_FORCE_NOISE_N),
            force_bias_n: Some(INDUSTRIAL_FORCE_BIAS_N),
            force_bandwidth_hz: Some(INDUSTRIAL_FORCE_BANDWIDTH_HZ),
            latency_periods: Some(1),
            ..Default::default()
        },
        ActuatorsSpec {
            bandwidth_hz: Some(INDUSTRIAL_TORQUE_BANDWIDTH_HZ),
            ..Default::default()
        },
    );
    match (profile, role) {
        (SensorsProfile::Ideal, _) => (
            SensorsSpec {
                profile: Some(profile),
                ..Default::default()
            },
            ActuatorsSpec::default(),
        ),
        (SensorsProfile::Phantom, Role::Master) => (
            SensorsSpec {
                profile: Some(profile),
                encoder_tip_resolution_m: Some(PHANTOM_TIP_RESOLUTION_M),
                velocity: Some(VelocityEstimator::Observer),
                latency_periods: Some(1),
                ..Default::default()
            },
            ActuatorsSpec {
                bandwidth_hz: Some(INDUSTRIAL_TORQUE_BANDWIDTH_HZ),
                max_task_force_n: Some(PHANTOM_MAX_FORCE_N),
                ..Default::default()
            },
        ),
        // A master has no pad: no force sensor.
        (SensorsProfile::Industrial, Role::Master) => (
            SensorsSpec {
                force_noise_n: None,
                force_bias_n: None,
                force_bandwidth_hz: None,
                ..industrial.0
            },
            industrial.1,
        ),
        (SensorsProfile::Industrial | SensorsProfile::Phantom, _) => industrial,
    }
}

/// Each of `fields` that `over` gives replaces `base`'s.
macro_rules! take {
    ($base:expr, $over:expr, $($f:ident),*) => { $( if $over.$f.is_some() { $base.$f = $over.$f; } )* };
}

/// `over`'s keys on top of `base`'s.
fn overlay_sensors(base: &mut SensorsSpec, over: &SensorsSpec) {
    take!(
        base,
        over,
        encoder_bits,
        encoder_counts_per_rev,
        encoder_resolution_m,
        encoder_tip_resolution_m,
        position_noise,
        velocity,
        velocity_noise,
        velocity_cutoff_hz,
        velocity_lipschitz,
        force_noise_n,
        force_bias_n,
        force_bandwidth_hz,
        force_resolution_n,
        force_saturation_n,
        latency_periods
    );
    // Counts replace bits and bits replace counts.
    if over.encoder_counts_per_rev.is_some() && over.encoder_bits.is_none() {
        base.encoder_bits = None;
    }
    if over.encoder_bits.is_some() && over.encoder_counts_per_rev.is_none() {
        base.encoder_counts_per_rev = None;
    }
}

fn overlay_actuators(base: &mut ActuatorsSpec, over: &ActuatorsSpec) {
    take!(base, over, bandwidth_hz, resolution, max_task_force_n);
}

/// What compiling one robot's sensors needs.
pub(crate) struct SensorInputs<'a> {
    pub(crate) name: &'a str,
    pub(crate) role: Role,
    pub(crate) scene_sensors: &'a SensorsSpec,
    pub(crate) scene_actuators: &'a ActuatorsSpec,
    pub(crate) robot_sensors: Option<&'a SensorsSpec>,
    pub(crate) robot_actuators: Option<&'a ActuatorsSpec>,
    /// The robot's model (its kinematics: the steps at the tip).
    pub(crate) model: &'a RobotModel,
    pub(crate) q0: &'a [f64],
    /// The physics step and the control period, s.
    pub(crate) dt_s: f64,
    pub(crate) control_dt_s: f64,
}

/// The robot's sensors and actuators, or the errors of its keys.
pub(crate) fn compile(
    i: &SensorInputs<'_>,
    errors: &mut FieldErrors,
) -> Option<(SensorModel, ActuatorModel)> {
    let profile = i
        .robot_sensors
        .and_then(|s| s.profile)
        .or(i.scene_sensors.profile)
        .unwrap_or_default();
    let (mut s, mut a) = profile_spec(profile, i.role);
    overlay_sensors(&mut s, i.scene_sensors);
    overlay_actuators(&mut a, i.scene_actuators);
    if let Some(r) = i.robot_sensors {
        overlay_sensors(&mut s, r);
    }
    if let Some(r) = i.robot_actuators {
        overlay_actuators(&mut a, r);
    }
    // Which table gave a key: the robot's when it has it, else the scene's.
    let key = |k: &str, in_robot: bool, table: &str| {
        if in_robot {
            format!("robots.{}.{table}.{k}", i.name)
        } else {
            format!("{table}.{k}")
        }
    };
    let rs = i.robot_sensors;
    let ra = i.robot_actuators;
    macro_rules! skey {
        ($f:ident) => {
            key(
                stringify!($f),
                rs.is_some_and(|r| r.$f.is_some()),
                "sensors",
            )
        };
    }
    macro_rules! akey {
        ($f:ident) => {
            key(
                stringify!($f),
                ra.is_some_and(|r| r.$f.is_some()),
                "actuators",
            )
        };
    }
    let before = errors.0.len();
    let robot_table = format!("robots.{}.sensors", i.name);
    for (table, prefix) in [
        (Some(i.scene_sensors), "sensors"),
        (rs, robot_table.as_str()),
    ] {
        if table.is_some_and(|t| t.encoder_bits.is_some() && t.encoder_counts_per_rev.is_some()) {
            errors.push(
                format!("{prefix}.encoder_counts_per_rev"),
                "give encoder_bits or encoder_counts_per_rev, not both",
            );
        }
    }
    let nyquist_hz = 0.5 / i.dt_s;
    let control_nyquist_hz = 0.5 / i.control_dt_s;
    let non_negative =
        |v: Option<f64>, field: String, unit: &str, errors: &mut FieldErrors| -> f64 {
            match v {
                None => 0.0,
                Some(x) if x.is_finite() && x >= 0.0 => x,
                Some(x) => {
                    errors.push(field, format!("must be a number >= 0 {unit}, got {x}"));
                    0.0
                }
            }
        };
    let bandwidth = |v: Option<f64>,
                     field: String,
                     limit: f64,
                     what: &str,
                     errors: &mut FieldErrors|
     -> f64 {
        let x = non_negative(v, field.clone(), "Hz", errors);
        if x > limit {
            errors.push(
                field,
                format!(
                    "{x} Hz is above the Nyquist rate of the {what}, {limit} Hz: lower it, or shorten the step"
                ),
            );
        }
        x
    };
    // The encoder steps.
    let revolute_step = match (s.encoder_bits, s.encoder_counts_per_rev) {
        (Some(bits), _) if (1..=52).contains(&bits) => {
            std::f64::consts::TAU / 2f64.powi(bits as i32)
        }
        (Some(bits), _) => {
            errors.push(
                skey!(encoder_bits),
                format!("must be a whole number of bits from 1 to 52 (counts per revolution 2^bits), got {bits}"),
            );
            0.0
        }
        (None, Some(c)) if c.is_finite() && c >= 1.0 => std::f64::consts::TAU / c,
        (None, Some(c)) => {
            errors.push(
                skey!(encoder_counts_per_rev),
                format!("must be at least 1 count per revolution, got {c}"),
            );
            0.0
        }
        (None, None) => 0.0,
    };
    let prismatic_step = non_negative(
        s.encoder_resolution_m,
        skey!(encoder_resolution_m),
        "m",
        errors,
    );
    let tip = match s.encoder_tip_resolution_m {
        Some(x) if x.is_finite() && x > 0.0 => Some(x),
        None => None,
        Some(x) => {
            errors.push(
                skey!(encoder_tip_resolution_m),
                format!("must be a distance > 0 m, got {x}"),
            );
            None
        }
    };
    let position_noise = non_negative(
        s.position_noise,
        skey!(position_noise),
        "(rad or m)",
        errors,
    );
    let velocity_noise = non_negative(
        s.velocity_noise,
        skey!(velocity_noise),
        "(rad/s or m/s)",
        errors,
    );
    let velocity = s.velocity.unwrap_or(VelocityEstimator::Exact);
    let cutoff = match s.velocity_cutoff_hz {
        None => velocity::DEFAULT_CUTOFF_HZ.min(control_nyquist_hz),
        Some(x) if x > 0.0 => bandwidth(
            Some(x),
            skey!(velocity_cutoff_hz),
            control_nyquist_hz,
            "control rate",
            errors,
        ),
        Some(x) => {
            errors.push(
                skey!(velocity_cutoff_hz),
                format!("must be > 0 Hz, got {x}"),
            );
            1.0
        }
    };
    let lipschitz = match s.velocity_lipschitz {
        None => velocity::DEFAULT_LIPSCHITZ,
        Some(x) if x.is_finite() && x > 0.0 => x,
        Some(x) => {
            errors.push(skey!(velocity_lipschitz), format!("must be > 0, got {x}"));
            1.0
        }
    };
    if velocity != VelocityEstimator::Exact && velocity_noise > 0.0 {
        errors.push(
            skey!(velocity_noise),
            format!(
                "is the noise of a measured velocity (velocity = \"exact\"); velocity = \"{}\" estimates it from the encoders: remove velocity_noise or set velocity = \"exact\"",
                velocity.name()
            ),
        );
    }
    let force = ForceSensorModel {
        noise_n: non_negative(s.force_noise_n, skey!(force_noise_n), "N", errors),
        bias_n: match s.force_bias_n {
            Some(x) if !x.is_finite() => {
                errors.push(
                    skey!(force_bias_n),
                    format!("must be a finite number of N, got {x}"),
                );
                0.0
            }
            v => v.unwrap_or(0.0),
        },
        bandwidth_hz: bandwidth(
            s.force_bandwidth_hz,
            skey!(force_bandwidth_hz),
            nyquist_hz,
            "physics step",
            errors,
        ),
        resolution_n: non_negative(s.force_resolution_n, skey!(force_resolution_n), "N", errors),
        saturation_n: non_negative(s.force_saturation_n, skey!(force_saturation_n), "N", errors),
    };
    let latency = match s.latency_periods {
        None => 0,
        Some(l) if (0..=MAX_LATENCY_PERIODS as i64).contains(&l) => l as usize,
        Some(l) => {
            errors.push(
                skey!(latency_periods),
                format!("must be a whole number of control periods from 0 to {MAX_LATENCY_PERIODS}, got {l}"),
            );
            0
        }
    };
    let actuators = ActuatorModel {
        bandwidth_hz: bandwidth(
            a.bandwidth_hz,
            akey!(bandwidth_hz),
            nyquist_hz,
            "physics step",
            errors,
        ),
        resolution: non_negative(a.resolution, akey!(resolution), "(N m or N)", errors),
        max_task_force_n: non_negative(a.max_task_force_n, akey!(max_task_force_n), "N", errors),
    };
    if errors.0.len() > before {
        return None;
    }
    // Each joint's lever to the tip at q0 (for a tip resolution).
    let lever: Vec<f64> = {
        let mut d = i.model.make_data();
        match kinematics::jacobian(i.model, &mut d, i.q0) {
            Ok(()) => (0..i.q0.len())
                .map(|c| {
                    (0..3)
                        .map(|r| d.jacobian[(r, c)] * d.jacobian[(r, c)])
                        .sum::<f64>()
                        .sqrt()
                })
                .collect(),
            Err(_) => vec![0.0; i.q0.len()],
        }
    };
    let sensors = SensorModel {
        profile,
        encoders: encoders(
            i.model,
            revolute_step,
            prismatic_step,
            tip,
            &lever,
            position_noise,
        ),
        velocity,
        velocity_noise,
        velocity_cutoff_hz: cutoff,
        velocity_lipschitz: lipschitz,
        force,
        latency_periods: latency,
    };
    Some((sensors, actuators))
}
