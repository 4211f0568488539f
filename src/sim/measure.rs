//! The run's measures, fed from the simulation after every step: grasp,
//! ripple, the tool's drift, and, from the signal port of a controller
//! that publishes it, the loop's errors, chattering, effort, channel
//! energy and force tracking. The measures themselves are in
//! [`crate::metrics`]; this observer reads them off the model and data.

use super::observer::{ObserveError, Observer};
use super::{SimData, SimModel, ee_position};
use crate::control::{Role, recycle};
use crate::metrics::{
    ForceTracking, GraspMetrics, PostureDrift, RippleMetrics, RippleRobot, Summary, TeleopErrors,
    TeleopMetrics,
};
use crate::plant::PadContact;
use nalgebra::{DVectorView, Vector3};

/// The measures of a run.
pub struct MetricsObserver {
    grasp: GraspMetrics,
    ripple: RippleMetrics,
    /// The loop's measures (from the signal port).
    teleop: TeleopMetrics,
    force: ForceTracking,
    posture: PostureDrift,
    /// The slaves' pads and end effectors of a step (buffers kept across steps).
    pads: Vec<&'static PadContact>,
    ee: Vec<Vector3<f64>>,
    /// The loop's errors on the true state, when sensors are not exact.
    truth: Option<TrueErrors>,
}

/// The loop's errors on the true state: the controller's errors plus the
/// difference between each end's true and measured task positions.
struct TrueErrors {
    /// Per robot: true minus measured task position, m.
    delta: Vec<Vec<f64>>,
    /// Per robot: the kinematics at the true joint positions.
    kinematics: Vec<crate::model::RobotData>,
    e_l: Vec<f64>,
    e_s: Vec<f64>,
    e_m: Vec<f64>,
}

/// |v|, as nalgebra computes it.
fn norm(v: &[f64]) -> f64 {
    DVectorView::from_slice(v, v.len()).norm()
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
                name: r.name(),
                slave: r.role() == Role::Slave,
                joints,
            })
            .collect();
        let m = &model.metrics;
        let dofs: Vec<usize> = model.robots.iter().map(|r| r.info.q0.len()).collect();
        Self {
            grasp: GraspMetrics::new(m.grasp_settle_s, m.sponge_weight_n),
            ripple: RippleMetrics::new(m.ripple, &views, model.sponge.is_some()),
            teleop: TeleopMetrics::new(m.settle_s, &dofs),
            force: ForceTracking::default(),
            posture: PostureDrift::new(model.robots_of(Role::Slave).map(|r| r.name().to_string())),
            pads: Vec::new(),
            ee: Vec::new(),
            truth: model
                .robots
                .iter()
                .any(|r| !r.sensors.is_ideal())
                .then(|| TrueErrors {
                    delta: model
                        .robots
                        .iter()
                        .map(|r| vec![0.0; r.axes().len()])
                        .collect(),
                    kinematics: model
                        .robots
                        .iter()
                        .map(|r| r.info.model.make_data())
                        .collect(),
                    e_l: Vec::new(),
                    e_s: Vec::new(),
                    e_m: Vec::new(),
                }),
        }
    }

    /// Writes the measures into a summary.
    pub fn write(&self, s: &mut Summary, robots: &[String], dt_s: f64) {
        self.grasp.write(s);
        self.ripple.write(s);
        self.force.write(s);
        self.posture.write(s);
        if !self.teleop.is_empty() {
            self.teleop.write(s, robots, dt_s);
        }
    }
}

impl Observer for MetricsObserver {
    fn step(&mut self, model: &SimModel, data: &SimData) -> Result<(), ObserveError> {
        let plant = &data.plant;
        let slaves = || model.robots_of(Role::Slave);
        let dt = model.dt_s();
        // The loop's errors at the step's start, with the torques as the
        // plant applied them.
        if let Some(sig) = data.signals() {
            let errors = match (&mut self.truth, &model.task) {
                (Some(t), Some(task)) => t.errors(model, data, task, sig),
                _ => TeleopErrors {
                    locked_m: norm(&sig.e_l),
                    shape_m: norm(&sig.e_s),
                    master_m: sig.e_m.iter().map(|x| x * x).sum::<f64>().sqrt(),
                    channel_energy_j: sig.channel_energy_j,
                },
            };
            self.teleop
                .update((data.step - 1) as f64 * dt, &errors, &data.applied);
        }
        self.ripple.update(
            &data.applied,
            slaves().map(|r| plant.pad_contact(r.id()).sponge_force_n.norm()),
        );
        self.posture.update(slaves().map(|r| {
            plant
                .link_pose(r.id(), &r.model.links[r.model.ee_link])
                .rotation
        }));
        let (Some(shape), Some(sponge)) = (&data.sponge_shape, &plant.sponge) else {
            return Ok(());
        };
        // The environment: the fixed objects (a free one is carried or
        // rests on the ground).
        let touching = (0..plant.objects.len())
            .any(|i| plant.objects[i].fixed && plant.object_sponge_contact(i).1 > 0);
        if let (true, Some(sig)) = (touching, data.signals())
            && data.operator_force_n.len() == sig.f_l.len()
        {
            self.force.update(&data.operator_force_n, &sig.f_l);
        }
        // The end of the step just done (as t + dt, the step's start plus one step).
        let t = (data.step - 1) as f64 * dt + dt;
        let mut pads = recycle(std::mem::take(&mut self.pads));
        pads.extend(slaves().map(|r| plant.pad_contact(r.id())));
        self.ee.clear();
        self.ee.extend(slaves().map(|r| ee_position(r, plant)));
        self.grasp
            .update(t, &pads, &self.ee, shape, &sponge.state.ground_force_n);
        self.pads = recycle(pads);
        Ok(())
    }
}

impl TrueErrors {
    /// The loop's errors at this step on the true state.
    fn errors(
        &mut self,
        model: &SimModel,
        data: &SimData,
        task: &crate::control::CooperativeTask,
        sig: &crate::control::LoopSignals,
    ) -> TeleopErrors {
        // The true task positions at the joint positions the plant had
        // when the controller measured (the same instant as its errors).
        for (((r, d), delta), kin) in model
            .robots
            .iter()
            .zip(&data.robots)
            .zip(&mut self.delta)
            .zip(&mut self.kinematics)
        {
            if crate::model::kinematics::forward_kinematics(&r.info.model, kin, d.true_q()).is_err()
            {
                continue;
            }
            r.axes().position(&kin.world_from_ee, delta);
            for (t, m) in delta.iter_mut().zip(&d.x) {
                *t -= m;
            }
        }
        let m = sig.e_l.len();
        let n = task.slaves.len();
        self.e_l.clone_from(&sig.e_l);
        self.e_s.clone_from(&sig.e_s);
        self.e_m.clone_from(&sig.e_m);
        for (k, id) in task.slaves.iter().enumerate() {
            let delta = &self.delta[id.index()];
            for a in 0..m {
                self.e_l[a] += if sig.locked_weights.len() == n * m * m {
                    (0..m)
                        .map(|c| sig.locked_weights[(k * m + a) * m + c] * delta[c])
                        .sum::<f64>()
                } else {
                    delta[a] / n as f64
                };
            }
        }
        for (p, w) in task.slaves.windows(2).enumerate() {
            for a in 0..m.min(self.e_s.len().saturating_sub(p * m)) {
                self.e_s[p * m + a] += self.delta[w[0].index()][a] - self.delta[w[1].index()][a];
            }
        }
        if let crate::control::MasterEnd::Robot(id) = task.master {
            for (e, d) in self.e_m.iter_mut().zip(&self.delta[id.index()]) {
                *e += d;
            }
        }
        TeleopErrors {
            locked_m: norm(&self.e_l),
            shape_m: norm(&self.e_s),
            master_m: self.e_m.iter().map(|x| x * x).sum::<f64>().sqrt(),
            channel_energy_j: sig.channel_energy_j,
        }
    }
}
