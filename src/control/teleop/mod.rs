//! The paper's teleoperation loop (Fig. 2) as one controller, wired from
//! blocks: the slaves' cooperative law (passive decomposition, the locked
//! and shape laws) on one end, the master on the other, and a
//! [`Coupling`] between them over the loop's own delay lines (the paper's
//! synchronization control, or P+d, wave variables, TDPA). Every task
//! force reaches the joints as tau = J^T U (plus null-space control on
//! redundant arms, [`crate::control::task_to_joint`]); the operator's hand
//! is a plant input of the simulation, not part of the loop. The loop
//! publishes its signals on the signal port ([`LoopSignals`]).
//!
//! Order of one update: the slaves decompose their dynamics (X_L,
//! Xdot_L); the coupling exchanges what each end sends (X_m(t - T_f) to
//! the slaves, X_L(t - T_b) to the master); the cooperative law gives the
//! slaves' task forces; the coupling gives the master's.

mod coupling;
mod tdpa;
mod wave;

pub use coupling::{Coupling, CouplingModel, Ends, Exchange, MasterEndState};
pub use tdpa::{PassivityPort, TdpaParams};
pub use wave::WaveParams;

use super::cooperative::{Cooperative, CooperativeParams, CooperativeSignals, SlaveState};
use super::differentiator::DifferentiatorError;
use super::joint::{NullSpaceHold, NullSpaceWork, task_to_joint};
use super::signals::LoopSignals;
use super::task::{CooperativeTask, MasterEnd, WorkspaceOffset};
use super::{
    ControlError, ControlInput, ControlOutput, Controller, ControllerModel, RobotState, recycle,
};
use crate::channel::{Channel, ChannelModel};
use crate::device::DeviceInput;
use nalgebra::{DMatrix, DVector};
use std::sync::Arc;

/// The loop's settings: what a teleoperation kind compiles from its tables.
#[derive(Debug, Clone)]
pub struct TeleopConfig {
    /// The name a summary reports (`control.kind`).
    pub name: String,
    /// The slaves' cooperative law: the locked and shape laws, the
    /// differentiators.
    pub cooperative: CooperativeParams,
    /// The coupling of the two ends.
    pub coupling: CouplingModel,
    /// Rate of the self-motion control of redundant arms, 1/s.
    pub null_space_rate_per_s: f64,
    /// What that self-motion holds.
    pub null_space_hold: NullSpaceHold,
}

/// The constant part of the loop: its settings, the scene's task and
/// channel, the control period.
pub struct TeleopModel {
    config: TeleopConfig,
    task: CooperativeTask,
    channel: ChannelModel,
    control_dt_s: f64,
    /// The master's model when it is a device: its apparent inertia, no
    /// Coriolis or gravity (its driver compensates its own).
    device_master: Option<DeviceMasterModel>,
    /// The slaves' controller in its initial state (its settings checked).
    cooperative: Cooperative,
}

#[derive(Debug, Clone)]
struct DeviceMasterModel {
    inertia: DMatrix<f64>,
    coriolis: DMatrix<f64>,
    gravity: DVector<f64>,
}

/// Why a loop cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TeleopError {
    /// A differentiator setting the cooperative law cannot use.
    #[error(transparent)]
    Differentiator(#[from] DifferentiatorError),
}

impl TeleopModel {
    /// The loop of `config` on the scene's `task` and `channel`, updated
    /// every `control_dt_s`.
    pub fn new(
        config: TeleopConfig,
        task: &CooperativeTask,
        channel: &ChannelModel,
        control_dt_s: f64,
    ) -> Result<Self, TeleopError> {
        let m = task.task_dim();
        let cooperative = Cooperative::new(config.cooperative.clone(), m, task.slaves.len())?;
        let device_master = match &task.master {
            MasterEnd::Robot(_) => None,
            MasterEnd::Device { inertia_kg } => Some(DeviceMasterModel {
                inertia: DMatrix::from_diagonal(&DVector::from_column_slice(inertia_kg)),
                coriolis: DMatrix::zeros(m, m),
                gravity: DVector::zeros(m),
            }),
        };
        Ok(Self {
            config,
            task: task.clone(),
            channel: channel.clone(),
            control_dt_s,
            device_master,
            cooperative,
        })
    }

    /// The settings.
    pub fn config(&self) -> &TeleopConfig {
        &self.config
    }
}

impl ControllerModel for Arc<TeleopModel> {
    fn instantiate(&self) -> Box<dyn Controller> {
        Box::new(Teleop::new(self.clone()))
    }
}

/// The teleoperation loop of a scene, with its state.
pub struct Teleop {
    model: Arc<TeleopModel>,
    channel: Channel,
    coupling: Box<dyn Coupling>,
    cooperative: Cooperative,
    offset: DVector<f64>,
    exchange: Exchange,
    signals: LoopSignals,
    /// Per robot: the null-space controller's buffers.
    null_space: Vec<NullSpaceWork>,
    /// The slaves' views (empty between updates).
    views: Vec<SlaveState<'static>>,
    profile: bool,
    channel_s: f64,
    channel_energy_j: f64,
}

impl Teleop {
    /// The loop in its initial state.
    pub fn new(model: Arc<TeleopModel>) -> Self {
        let m = model.task.task_dim();
        let k = model.task.shape_dim();
        let coupling = model.config.coupling.instantiate(m);
        let (forward, backward) = coupling.widths(m);
        Self {
            channel: Channel::new(&model.channel, forward, backward, model.control_dt_s),
            coupling,
            cooperative: model.cooperative.clone(),
            offset: match &model.task.workspace_offset {
                WorkspaceOffset::Fixed(v) => DVector::from_column_slice(v),
                WorkspaceOffset::Aligned => DVector::zeros(m),
            },
            exchange: Exchange::zeros(m),
            signals: LoopSignals::zeros(m, k),
            null_space: Vec::new(),
            views: Vec::new(),
            profile: false,
            channel_s: 0.0,
            channel_energy_j: 0.0,
            model,
        }
    }

    /// The slaves' cooperative law (its decomposition, laws and signals).
    pub fn cooperative(&self) -> &Cooperative {
        &self.cooperative
    }

    /// The scene's task the loop runs.
    pub fn task(&self) -> &CooperativeTask {
        &self.model.task
    }

    /// The slaves' task-space states, into a buffer kept across updates.
    fn slave_views<'a>(
        slaves: &[super::RobotId],
        robots: &[RobotState<'a>],
        buffer: Vec<SlaveState<'static>>,
    ) -> Vec<SlaveState<'a>> {
        let mut views = recycle(buffer);
        views.extend(slaves.iter().map(|&id| {
            let r = &robots[id.index()];
            SlaveState {
                inertia: &r.task.inertia,
                coriolis: &r.task.coriolis,
                gravity: &r.task.gravity,
                x: r.x,
                xd: r.xd,
                force: r.force,
                xdd: r.xdd,
            }
        }));
        views
    }

    /// Decomposes the slaves' state now (`first`: builds the decomposition).
    fn decompose(
        &mut self,
        robots: &[RobotState<'_>],
        dt_s: f64,
        first: bool,
    ) -> Result<(), ControlError> {
        let views = Self::slave_views(
            &self.model.task.slaves,
            robots,
            std::mem::take(&mut self.views),
        );
        let done = if first {
            self.cooperative.init(&views)
        } else {
            self.cooperative.observe(&views, dt_s).map(|_| ())
        };
        self.views = recycle(views);
        Ok(done?)
    }
}

/// Both ends at an update, from the slaves' signals now.
fn ends_of<'a>(
    t_s: f64,
    dt_s: f64,
    master: MasterEndState<'a>,
    sig: &'a CooperativeSignals,
    offset: &'a DVector<f64>,
) -> Ends<'a> {
    Ends {
        t_s,
        dt_s,
        master,
        x_l: sig.x_l.as_slice(),
        xd_l: sig.xd_l.as_slice(),
        offset: offset.as_slice(),
    }
}

/// The master's end at an update: the simulated arm's task-space model and
/// state, or the device's.
fn master_end<'a>(
    model: &'a TeleopModel,
    robots: &'a [RobotState<'a>],
    device: Option<&'a DeviceInput>,
) -> Result<(MasterEndState<'a>, Option<&'a RobotState<'a>>), ControlError> {
    match (&model.task.master, &model.device_master, device) {
        (MasterEnd::Robot(id), _, _) => {
            let r = &robots[id.index()];
            Ok((
                MasterEndState {
                    inertia: &r.task.inertia,
                    coriolis: &r.task.coriolis,
                    gravity: &r.task.gravity,
                    x: r.x,
                    xd: r.xd,
                },
                Some(r),
            ))
        }
        (MasterEnd::Device { .. }, Some(d), Some(input)) => Ok((
            MasterEndState {
                inertia: &d.inertia,
                coriolis: &d.coriolis,
                gravity: &d.gravity,
                x: &input.x_m,
                xd: &input.xd_m,
            },
            None,
        )),
        (MasterEnd::Device { .. }, _, _) => Err(ControlError::DeviceInputMissing),
    }
}

impl Controller for Teleop {
    fn name(&self) -> &str {
        &self.model.config.name
    }

    fn reads_channel(&self) -> bool {
        // The loop sends X_L (and the schemes' waves and energies) over
        // delay lines of its own.
        false
    }

    /// X_L(0), the workspace offset when it is measured, and what each
    /// receiver holds before the first sample arrives.
    fn init(&mut self, input: &ControlInput<'_>) -> Result<(), ControlError> {
        let m = self.model.task.task_dim();
        self.decompose(input.robots, input.dt_s, true)?;
        let shared = Arc::clone(&self.model);
        let (master, _) = master_end(&shared, input.robots, input.device)?;
        let x_l = &self.cooperative.signals.x_l;
        if matches!(shared.task.workspace_offset, WorkspaceOffset::Aligned) {
            for a in 0..m {
                self.offset[a] = x_l[a] - master.x[a];
            }
        }
        let ends = Ends {
            t_s: input.t_s,
            dt_s: input.dt_s,
            master,
            x_l: x_l.as_slice(),
            xd_l: self.cooperative.signals.xd_l.as_slice(),
            offset: self.offset.as_slice(),
        };
        self.coupling.init(&ends, &mut self.channel);
        Ok(())
    }

    fn control(
        &mut self,
        input: &ControlInput<'_>,
        output: &mut ControlOutput<'_>,
    ) -> Result<(), ControlError> {
        let (t_s, dt_s, robots) = (input.t_s, input.dt_s, input.robots);
        let m = self.model.task.task_dim();
        self.decompose(robots, dt_s, false)?;
        // A handle of the model (an atomic increment), so the master's view
        // may borrow it while the loop's state changes.
        let shared = Arc::clone(&self.model);
        let (master, master_robot) = master_end(&shared, robots, input.device)?;
        let t0 = self.profile.then(std::time::Instant::now);
        self.coupling.exchange(
            &ends_of(t_s, dt_s, master, &self.cooperative.signals, &self.offset),
            &mut self.channel,
            &mut self.exchange,
        );
        if let Some(t0) = t0 {
            self.channel_s += t0.elapsed().as_secs_f64();
        }
        let drives_locked = self.coupling.drives_locked();
        self.cooperative
            .set_network_force(drives_locked.then_some(self.exchange.locked_force.as_slice()));

        let (rate, hold) = (
            shared.config.null_space_rate_per_s,
            shared.config.null_space_hold,
        );
        let u = self.cooperative.control(t_s, &self.exchange.x_d, dt_s);
        self.null_space.resize_with(robots.len(), Default::default);
        for (&id, ui) in shared.task.slaves.iter().zip(u) {
            let i = id.index();
            task_to_joint(
                &robots[i],
                ui,
                rate,
                hold,
                &mut output.torques[i],
                &mut self.null_space[i],
            );
        }

        let sig = &self.cooperative.signals;
        self.coupling.master_force(
            &ends_of(t_s, dt_s, master, sig, &self.offset),
            &mut self.exchange,
        );
        let out = &self.exchange.master;
        // The channel's power into the two ports it drives (the master and
        // the locked system), each side's control force less its gravity
        // compensation: the passivity observer's flow.
        let master_power_w: f64 = (0..m)
            .map(|a| (out.force[a] - master.gravity[a]) * master.xd[a])
            .sum();
        self.channel_energy_j += (master_power_w + sig.locked_power_w) * dt_s;
        if let Some(r) = master_robot {
            let i = r.id.index();
            task_to_joint(
                r,
                &out.force,
                rate,
                hold,
                &mut output.torques[i],
                &mut self.null_space[i],
            );
        }
        // A device master renders U_m itself; a force device shows the
        // simulated master's.
        if output.device_force_n.len() == m {
            output.device_force_n.copy_from_slice(out.force.as_slice());
        }
        self.publish(t_s, master.x);
        Ok(())
    }

    fn signals(&self) -> Option<&LoopSignals> {
        Some(&self.signals)
    }

    fn set_profiling(&mut self, on: bool) {
        self.profile = on;
        self.channel_s = 0.0;
    }

    fn channel_time_s(&self) -> f64 {
        self.channel_s
    }
}

impl Teleop {
    /// The signal port after an update at `t_s`.
    fn publish(&mut self, t_s: f64, x_m: &[f64]) {
        let c = &self.cooperative.signals;
        let x = &self.exchange;
        let (s_l, s_s) = self.cooperative.surfaces();
        let p = &mut self.signals;
        p.x_m.copy_from_slice(x_m);
        p.x_l_received.copy_from_slice(&x.x_l_received);
        p.xd_l_received.copy_from_slice(&x.xd_l_received);
        p.e_m.copy_from_slice(x.master.error.as_slice());
        p.x_l.copy_from_slice(c.x_l.as_slice());
        p.xd_l.copy_from_slice(c.xd_l.as_slice());
        p.x_d.copy_from_slice(c.x_d.as_slice());
        p.e_l.copy_from_slice(c.e_l.as_slice());
        p.s_l.copy_from_slice(s_l.as_slice());
        p.f_l.copy_from_slice(c.f_l.as_slice());
        p.x_s.copy_from_slice(c.x_s.as_slice());
        p.x_s_desired.copy_from_slice(c.x_s_desired.as_slice());
        p.e_s.copy_from_slice(c.e_s.as_slice());
        p.s_s.copy_from_slice(s_s.as_slice());
        p.delay_forward_s = self.channel.forward.model().delay_at(t_s);
        p.delay_backward_s = self.channel.backward.model().delay_at(t_s);
        p.channel_energy_j = self.channel_energy_j;
        let psi = self.cooperative.locked_weights();
        let m = p.x_m.len();
        p.locked_weights.resize(psi.len() * m * m, 0.0);
        for (k, w) in psi.iter().enumerate() {
            for r in 0..m {
                for c in 0..m {
                    p.locked_weights[(k * m + r) * m + c] = w[(r, c)];
                }
            }
        }
    }
}
