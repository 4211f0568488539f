//! A controller of your own, written against coteleop's public API only:
//! the decentralized PD of the passive-decomposition literature, on the
//! delayed master.
//!
//! Each slave tracks X_m(t - T_f), the master's position as the scene's
//! channel delivers it, plus the workspace offset and its share of the
//! grasp shape X_S^d(t) (the shares sum to zero, so the slaves' mean
//! follows the master), with the model's gravity compensation:
//! tau = J^T (kp (x_d - x) - kd xdot) + g(q). The master feels the slaves'
//! mean as it arrives over the backward channel, U_m = -k_m (X_m - X_L(t -
//! T_b)) - b_m Xdot_m, with its gravity compensated. The controller
//! publishes the loop's signals, so the run's summary carries the locked,
//! shape and master errors and the recording the paper's figures.
//!
//! `cargo run --release --example custom_controller [SCENE]`

use coteleop::control::task_to_joint;
use coteleop::control::{
    ControlError, ControlInput, ControlOutput, Controller, CooperativeTask, LoopSignals,
    NullSpaceHold, NullSpaceWork, RobotState, WorkspaceOffset,
};
use coteleop::metrics::Summary;
use coteleop::session::{RunOptions, run};
use coteleop::sim::Simulation;
use nalgebra::DVector;

/// The controller and its state.
pub struct DelayedPd {
    /// Slave task stiffness, N/m.
    pub kp: f64,
    /// Slave task damping, N s/m.
    pub kd: f64,
    /// Master coupling stiffness, N/m.
    pub k_m: f64,
    /// Master damping, N s/m.
    pub b_m: f64,
    /// The workspace offset, fixed at init.
    offset: Vec<f64>,
    /// The loop's signals of the last update.
    signals: LoopSignals,
    // Buffers, sized at init: no allocation in the loop.
    shape_velocity: Vec<f64>,
    mean_x: Vec<f64>,
    mean_xd: Vec<f64>,
    force: DVector<f64>,
    null_space: Vec<NullSpaceWork>,
}

impl DelayedPd {
    /// With slave gains `kp`, `kd` and master gains `k_m`, `b_m`.
    pub fn new(kp: f64, kd: f64, k_m: f64, b_m: f64) -> Self {
        Self {
            kp,
            kd,
            k_m,
            b_m,
            offset: Vec::new(),
            signals: LoopSignals::default(),
            shape_velocity: Vec::new(),
            mean_x: Vec::new(),
            mean_xd: Vec::new(),
            force: DVector::zeros(0),
            null_space: Vec::new(),
        }
    }
}

/// The scene's task, or why this controller cannot run.
fn task<'a>(input: &ControlInput<'a>) -> Result<&'a CooperativeTask, ControlError> {
    input.task.ok_or_else(|| ControlError::MissingRobot {
        what: "a master and two slaves".into(),
    })
}

impl Controller for DelayedPd {
    fn name(&self) -> &str {
        "delayed_pd"
    }

    fn init(&mut self, input: &ControlInput<'_>) -> Result<(), ControlError> {
        let task = task(input)?;
        let (m, k) = (task.task_dim(), task.shape_dim());
        let mut mean = vec![0.0; m];
        slaves_mean(task, input.robots, |r| r.x, &mut mean);
        let master = master_x(task, input)?;
        self.offset = match &task.workspace_offset {
            WorkspaceOffset::Fixed(v) => v.clone(),
            // The slaves' mean where the master is at the start.
            WorkspaceOffset::Aligned => (0..m).map(|a| mean[a] - master[a]).collect(),
        };
        self.signals = LoopSignals::zeros(m, k);
        self.shape_velocity = vec![0.0; k];
        self.mean_x = vec![0.0; m];
        self.mean_xd = vec![0.0; m];
        self.force = DVector::zeros(m);
        self.null_space = (0..input.robots.len())
            .map(|_| NullSpaceWork::default())
            .collect();
        Ok(())
    }

    fn control(
        &mut self,
        input: &ControlInput<'_>,
        output: &mut ControlOutput<'_>,
    ) -> Result<(), ControlError> {
        let task = task(input)?;
        let channel = input
            .channel
            .ok_or_else(|| ControlError::Custom("the scene's channel is not running".into()))?;
        let (m, n) = (task.task_dim(), task.slaves.len());
        let sig = &mut self.signals;
        // X_S^d(t) and what each slave tracks: X_m(t - T_f) + offset + share.
        task.shape_target
            .sample(input.t_s, &mut sig.x_s_desired, &mut self.shape_velocity);
        slaves_mean(task, input.robots, |r| r.xd, &mut self.mean_xd);
        let mut locked_power_w = 0.0;
        for (k, id) in task.slaves.iter().enumerate() {
            let r = &input.robots[id.index()];
            for a in 0..m {
                let target =
                    channel.master_x[a] + self.offset[a] + task.slave_share(&sig.x_s_desired, k, a);
                self.force[a] = self.kp * (target - r.x[a]) - self.kd * r.xd[a];
                // The locked system's port: the slaves' summed force (the
                // shape shares sum to zero) at the slaves' mean velocity.
                locked_power_w += self.force[a] * self.mean_xd[a];
            }
            gravity_and_task(
                r,
                &mut self.force,
                &mut output.torques[id.index()],
                &mut self.null_space[id.index()],
            );
        }
        // The master: the slaves' mean as it arrives, offset removed.
        let x_m = master_x(task, input)?;
        for a in 0..m {
            sig.x_l_received[a] =
                channel.slaves_x.iter().map(|x| x[a]).sum::<f64>() / n as f64 - self.offset[a];
            sig.xd_l_received[a] = channel.slaves_xd.iter().map(|x| x[a]).sum::<f64>() / n as f64;
            sig.e_m[a] = x_m[a] - sig.x_l_received[a];
        }
        if let coteleop::control::MasterEnd::Robot(id) = task.master {
            let r = &input.robots[id.index()];
            let mut master_power_w = 0.0;
            for a in 0..m {
                self.force[a] = -self.k_m * sig.e_m[a] - self.b_m * r.xd[a];
                master_power_w += self.force[a] * r.xd[a];
            }
            // The energy the channel's coupling put into its two ports
            // (less the gravity compensation): the passivity measure.
            sig.channel_energy_j += (master_power_w + locked_power_w) * input.dt_s;
            gravity_and_task(
                r,
                &mut self.force,
                &mut output.torques[id.index()],
                &mut self.null_space[id.index()],
            );
        }
        // The signal port: X_L is the slaves' plain mean here.
        slaves_mean(task, input.robots, |r| r.x, &mut self.mean_x);
        sig.x_m.copy_from_slice(x_m);
        for a in 0..m {
            sig.x_l[a] = self.mean_x[a];
            sig.xd_l[a] = self.mean_xd[a];
            sig.x_d[a] = channel.master_x[a] + self.offset[a];
            sig.e_l[a] = sig.x_l[a] - sig.x_d[a];
            sig.s_l[a] = sig.e_l[a];
        }
        for (p, w) in task.slaves.windows(2).enumerate() {
            let (a_x, b_x) = (input.robots[w[0].index()].x, input.robots[w[1].index()].x);
            for a in 0..m {
                let i = p * m + a;
                sig.x_s[i] = a_x[a] - b_x[a];
                sig.e_s[i] = sig.x_s[i] - sig.x_s_desired[i];
                sig.s_s[i] = sig.e_s[i];
            }
        }
        sig.delay_forward_s = channel.forward_delay_s;
        sig.delay_backward_s = channel.backward_delay_s;
        Ok(())
    }

    fn signals(&self) -> Option<&LoopSignals> {
        Some(&self.signals)
    }
}

/// tau = J^T (F + G_x) (plus the null-space hold on a redundant arm,
/// which carries the gravity G_x = Jbar^T g leaves out): the model's
/// gravity compensated, whatever the arm.
fn gravity_and_task(
    r: &RobotState<'_>,
    force: &mut DVector<f64>,
    tau: &mut [f64],
    work: &mut NullSpaceWork,
) {
    *force += &r.task.gravity;
    task_to_joint(r, force, 20.0, NullSpaceHold::Posture, tau, work);
}

/// The slaves' mean of a task-space quantity, into `out` (m values).
fn slaves_mean<'a>(
    task: &CooperativeTask,
    robots: &'a [RobotState<'a>],
    of: impl Fn(&'a RobotState<'a>) -> &'a [f64],
    out: &mut [f64],
) {
    let n = task.slaves.len() as f64;
    out.fill(0.0);
    for id in &task.slaves {
        for (o, v) in out.iter_mut().zip(of(&robots[id.index()])) {
            *o += v / n;
        }
    }
}

/// The master's task position now (a simulated arm's or the device's).
fn master_x<'a>(
    task: &CooperativeTask,
    input: &ControlInput<'a>,
) -> Result<&'a [f64], ControlError> {
    match (&task.master, input.device) {
        (coteleop::control::MasterEnd::Robot(id), _) => Ok(input.robots[id.index()].x),
        (_, Some(d)) => Ok(&d.x_m),
        _ => Err(ControlError::DeviceInputMissing),
    }
}

/// Runs `scene` (with `overrides`) under the delayed PD, headless.
pub fn run_scene(scene: &str, overrides: &[&str]) -> Result<Summary, Box<dyn std::error::Error>> {
    let mut sim = Simulation::from_scene_file(scene, overrides)?;
    sim.set_controller(Box::new(DelayedPd::new(400.0, 40.0, 20.0, 2.0)))?;
    Ok(run(&mut sim, &RunOptions::default())?.summary)
}

#[allow(dead_code)] // a test includes this file as a module and calls `run_scene`
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "scenes/paper_sim.toml".to_string());
    let s = run_scene(&scene, &[])?;
    println!("{}", serde_json::to_string_pretty(&s)?);
    Ok(())
}
