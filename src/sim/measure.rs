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
            let errors = TeleopErrors {
                locked_m: norm(&sig.e_l),
                shape_m: norm(&sig.e_s),
                master_m: sig.e_m.iter().map(|x| x * x).sum::<f64>().sqrt(),
                channel_energy_j: sig.channel_energy_j,
            };
            self.teleop
                .update((data.step - 1) as f64 * dt, &errors, &data.commands);
        }
        self.ripple.update(
            &data.commands,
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
