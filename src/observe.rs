//! Observers: what watches a simulation step by step without changing it.
//! The metrics, the recording and the profile are observers; each reads
//! the constant [`SimModel`] and the [`SimData`] after every step.

use crate::compile::SimModel;
use crate::control::recycle;
use crate::metrics::{GraspMetrics, RippleMetrics, RippleRobot, Summary};
use crate::runner::{SimData, ee_position};
use crate::scene::Role;
use crate::timing::{PhaseTimes, StepTimes};
use std::time::Instant;

/// Why an observer could not go on.
#[derive(Debug, thiserror::Error)]
#[error(transparent)]
pub struct ObserveError(pub Box<dyn std::error::Error + Send + Sync>);

/// Something that watches every step.
pub trait Observer {
    /// After every step (`data.step` steps done), with the commands as the
    /// plant applied them.
    fn step(&mut self, model: &SimModel, data: &SimData) -> Result<(), ObserveError>;
}

/// The grasp and ripple measures of a run.
pub struct MetricsObserver {
    grasp: GraspMetrics,
    ripple: RippleMetrics,
    /// The slaves' pads and end effectors of a step (buffers kept across steps).
    pads: Vec<&'static crate::plant::PadContact>,
    ee: Vec<nalgebra::Vector3<f64>>,
    force: ForceTracking,
    posture: PostureDrift,
}

/// How far each slave's end effector turns from its first orientation
/// (a task of positions leaves the orientation to the null space).
#[derive(Debug, Clone, Default)]
struct PostureDrift {
    /// Per slave: the first orientation and the largest angle from it, rad.
    slaves: Vec<(String, Option<nalgebra::UnitQuaternion<f64>>, f64)>,
}

impl PostureDrift {
    fn write(&self, s: &mut Summary) {
        for (name, _, max) in &self.slaves {
            s.ee_rotation_drift_max_deg
                .insert(name.clone(), max.to_degrees());
        }
    }
}

/// Force tracking of a teleoperation run while the sponge touches an
/// object: F_h against the environment's force on the locked system F_L
/// (transparent: F_h = -F_L, the operator feels what the slaves meet).
#[derive(Debug, Clone, Default)]
struct ForceTracking {
    steps: u64,
    error_sq_sum: f64,
    ratio_sum: f64,
    ratio_steps: u64,
}

impl ForceTracking {
    fn update(&mut self, f_h: &[f64], f_l: &[f64]) {
        let err_sq: f64 = f_h.iter().zip(f_l).map(|(h, l)| (h + l) * (h + l)).sum();
        self.error_sq_sum += err_sq;
        self.steps += 1;
        let h = f_h.iter().map(|x| x * x).sum::<f64>().sqrt();
        let l = f_l.iter().map(|x| x * x).sum::<f64>().sqrt();
        // A ratio needs a push to compare with.
        if h > 1e-3 {
            self.ratio_sum += l / h;
            self.ratio_steps += 1;
        }
    }

    fn write(&self, s: &mut Summary) {
        s.contact_steps = self.steps;
        s.force_tracking_rms_n =
            (self.steps > 0).then(|| (self.error_sq_sum / self.steps as f64).sqrt());
        s.force_ratio_mean =
            (self.ratio_steps > 0).then(|| self.ratio_sum / self.ratio_steps as f64);
    }
}

impl MetricsObserver {
    /// Measures for `model`'s robots and sponge.
    pub fn new(model: &SimModel) -> Self {
        let names: Vec<Vec<&str>> = model.robots.iter().map(|r| r.model.joint_names()).collect();
        let views: Vec<RippleRobot<'_>> = model
            .robots
            .iter()
            .zip(&names)
            .map(|(r, joints)| RippleRobot {
                name: &r.name,
                slave: r.role == Role::Slave,
                joints,
            })
            .collect();
        let m = &model.metrics;
        Self {
            grasp: GraspMetrics::new(m.grasp_settle_s, m.sponge_weight_n),
            ripple: RippleMetrics::new(m.ripple, &views, model.sponge.is_some()),
            pads: Vec::new(),
            ee: Vec::new(),
            force: ForceTracking::default(),
            posture: PostureDrift {
                slaves: model
                    .robots_of(Role::Slave)
                    .map(|r| (r.name.clone(), None, 0.0))
                    .collect(),
            },
        }
    }

    /// Writes the measures into a summary.
    pub fn write(&self, s: &mut Summary) {
        self.grasp.write(s);
        self.ripple.write(s);
        self.force.write(s);
        self.posture.write(s);
    }
}

impl Observer for MetricsObserver {
    fn step(&mut self, model: &SimModel, data: &SimData) -> Result<(), ObserveError> {
        let plant = &data.plant;
        let slaves = || model.robots_of(Role::Slave);
        self.ripple.update(
            &data.commands,
            slaves().map(|r| plant.pad_contact(r.id.index()).sponge_force_n.norm()),
        );
        for (r, (_, start, max)) in slaves().zip(&mut self.posture.slaves) {
            let now = plant
                .link_pose(r.id.index(), &r.model.links[r.model.ee_link])
                .rotation;
            let first = *start.get_or_insert(now);
            *max = max.max(first.angle_to(&now));
        }
        let (Some(shape), Some(sponge)) = (&data.sponge_shape, &plant.sponge) else {
            return Ok(());
        };
        // The environment: the fixed objects (a free one is carried or
        // rests on the ground).
        let touching = (0..plant.objects.len())
            .any(|i| plant.objects[i].fixed && plant.object_sponge_contact(i).1 > 0);
        if let (true, Some(tp)) = (touching, data.teleop())
            && data.operator_force_n.len() == tp.cooperative.signals.f_l.len()
        {
            self.force.update(
                &data.operator_force_n,
                tp.cooperative.signals.f_l.as_slice(),
            );
        }
        // The end of the step just done (as t + dt, the step's start plus one step).
        let dt = model.dt_s();
        let t = (data.step - 1) as f64 * dt + dt;
        let mut pads = recycle(std::mem::take(&mut self.pads));
        pads.extend(slaves().map(|r| plant.pad_contact(r.id.index())));
        self.ee.clear();
        self.ee.extend(slaves().map(|r| ee_position(r, plant)));
        self.grasp
            .update(t, &pads, &self.ee, shape, &sponge.state.ground_force_n);
        self.pads = recycle(pads);
        Ok(())
    }
}

/// Where a run's time went: its phases and the distribution of its steps'
/// wall times.
#[derive(Debug, Clone)]
pub struct Profile {
    /// Seconds in each phase, summed over the steps (see
    /// [`SimData::phase_times`]); `steps` is the steps measured.
    pub phases: PhaseTimes,
    /// Wall time of each step, the observers before the profiler included
    /// (the metrics, the recording), us.
    pub step_us: StepTimes,
}

/// Times every step: the wall time from one call to the next is one step
/// and the observers that ran before this one.
pub struct ProfileObserver {
    last: Instant,
    step_us: StepTimes,
}

impl ProfileObserver {
    /// Starts the clock of the first step now.
    pub fn new() -> Self {
        Self {
            last: Instant::now(),
            step_us: StepTimes::new(),
        }
    }

    /// The profile of the `steps` steps watched, with the phase timers of `data`.
    pub fn finish(self, data: &SimData, steps: u64) -> Profile {
        Profile {
            phases: PhaseTimes {
                steps,
                ..data.phase_times()
            },
            step_us: self.step_us,
        }
    }
}

impl Default for ProfileObserver {
    fn default() -> Self {
        Self::new()
    }
}

impl Observer for ProfileObserver {
    fn step(&mut self, _: &SimModel, _: &SimData) -> Result<(), ObserveError> {
        let now = Instant::now();
        self.step_us
            .add(now.duration_since(self.last).as_secs_f64() * 1e6);
        self.last = now;
        Ok(())
    }
}
