//! The scene's channel as a stage of the step: at every control update
//! the master's measured task state goes forward and each slave's comes
//! back, through the scene's delay lines; the controller reads what
//! arrives ([`crate::control::ChannelSamples`]).

use super::SimModel;
use super::data::SimRobotData;
use crate::channel::Channel;
use crate::control::{ChannelSamples, CooperativeTask, MasterEnd};
use crate::device::DeviceInput;

/// What the ends measure: every robot's state and the device's input.
pub(super) struct Ends<'a> {
    pub(super) robots: &'a [SimRobotData],
    pub(super) device: &'a Option<DeviceInput>,
}

/// The scene's delay lines and what they deliver.
pub(super) struct ChannelStage {
    channel: Channel,
    forward: Vec<f64>,
    backward: Vec<f64>,
    pub(super) samples: ChannelSamples,
}

impl ChannelStage {
    /// The stage of `model`'s task, holding the state of `data` until the
    /// first samples arrive.
    pub(super) fn new(model: &SimModel, task: &CooperativeTask, data: &Ends<'_>) -> Self {
        let (m, n) = (task.task_dim(), task.slaves.len());
        let mut stage = Self {
            channel: Channel::new(&model.channel, 2 * m, 2 * m * n, model.control_dt_s()),
            forward: vec![0.0; 2 * m],
            backward: vec![0.0; 2 * m * n],
            samples: ChannelSamples {
                forward_delay_s: 0.0,
                backward_delay_s: 0.0,
                master_x: vec![0.0; m],
                master_xd: vec![0.0; m],
                slaves_x: vec![vec![0.0; m]; n],
                slaves_xd: vec![vec![0.0; m]; n],
            },
        };
        stage.fill(task, data);
        stage
            .channel
            .forward
            .hold_until_first_arrival(&stage.forward);
        stage
            .channel
            .backward
            .hold_until_first_arrival(&stage.backward);
        stage
    }

    /// What each end sends now: [X_m, Xdot_m] forward, [X_i, Xdot_i] of
    /// every slave back.
    fn fill(&mut self, task: &CooperativeTask, data: &Ends<'_>) {
        let m = task.task_dim();
        let (x, xd): (&[f64], &[f64]) = match (&task.master, &data.device) {
            (MasterEnd::Robot(id), _) => (&data.robots[id.index()].x, &data.robots[id.index()].xd),
            (MasterEnd::Device { .. }, Some(d)) => (&d.x_m, &d.xd_m),
            (MasterEnd::Device { .. }, None) => (&self.samples.master_x, &self.samples.master_xd),
        };
        self.forward[..m].copy_from_slice(&x[..m]);
        self.forward[m..].copy_from_slice(&xd[..m]);
        for (k, &id) in task.slaves.iter().enumerate() {
            let r = &data.robots[id.index()];
            let at = 2 * m * k;
            self.backward[at..at + m].copy_from_slice(&r.x[..m]);
            self.backward[at + m..at + 2 * m].copy_from_slice(&r.xd[..m]);
        }
    }

    /// Sends what each end measures at `t_s` and takes what arrives.
    pub(super) fn update(&mut self, t_s: f64, task: &CooperativeTask, data: &Ends<'_>) {
        let m = task.task_dim();
        self.fill(task, data);
        self.channel.forward.send(t_s, &self.forward);
        self.channel.backward.send(t_s, &self.backward);
        let s = &mut self.samples;
        let fwd = self.channel.forward.receive(t_s);
        s.master_x.copy_from_slice(&fwd[..m]);
        s.master_xd.copy_from_slice(&fwd[m..2 * m]);
        let back = self.channel.backward.receive(t_s);
        for (k, (x, xd)) in s.slaves_x.iter_mut().zip(&mut s.slaves_xd).enumerate() {
            let at = 2 * m * k;
            x.copy_from_slice(&back[at..at + m]);
            xd.copy_from_slice(&back[at + m..at + 2 * m]);
        }
        s.forward_delay_s = self.channel.forward.model().delay_at(t_s);
        s.backward_delay_s = self.channel.backward.model().delay_at(t_s);
    }
}
