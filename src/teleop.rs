//! One step of the paper's teleoperation loop (Fig. 2) on top of the
//! robots' controller models: the master sends X_m forward with delay
//! T_f(t); the slaves decompose their dynamics and send (X_L, Xdot_L) back
//! with delay T_b(t); the master runs eq. 16-22 on what it receives, the
//! slaves run their locked and shape laws on X_m(t - T_f); every task force
//! reaches the joints as tau = J^T U (plus null-space damping on redundant
//! arms); the operator's hand pushes on the master's end effector.

use crate::channel::{DelayLine, DelayModel};
use crate::control::cooperative::{Cooperative, CooperativeParams, SlaveState};
use crate::control::differentiator::DifferentiatorDiscretization;
use crate::control::ensure_len;
use crate::control::master::{MasterGains, MasterInput, MasterOutput, master_force_into};
use crate::control::subsystem::{HosmcDiscretization, SubsystemLaw};
use crate::control::trajectory::Waypoints;
use crate::control::{ControlError, ControlInput, ControlOutput, Controller, RobotState};
use crate::metrics::{Summary, TeleopErrors, TeleopMetrics};
use crate::operator::{ForceProfile, Operator, OperatorError, read_force_trace};
use crate::scene::{
    ControlKind, DifferentiatorDiscretizationSpec, HosmcDiscretizationSpec, LoadedScene, Role,
    SceneError,
};
use crate::seed::Direction;
use nalgebra::{DMatrix, DVector};

/// Signals of the last step, for the recording.
#[derive(Debug, Clone, Default)]
pub struct TeleopSignals {
    /// F_h on the master's task axes, N.
    pub f_h: Vec<f64>,
    /// X_m, m.
    pub x_m: Vec<f64>,
    /// X_L(t - T_b) as the master receives it, offset removed, m.
    pub x_l_received: Vec<f64>,
    /// e_m = X_m - X_L(t - T_b).
    pub e_m: Vec<f64>,
    /// T_f(t), s.
    pub delay_forward_s: f64,
    /// T_b(t), s.
    pub delay_backward_s: f64,
}

/// The teleoperation controllers of a scene.
pub struct Teleop {
    /// `control.kind`.
    kind_name: &'static str,
    /// Index of the master among the robots.
    pub master: usize,
    /// Indices of the slaves, in scene order (X_S = X_1 - X_2, ...).
    pub slaves: Vec<usize>,
    forward: DelayLine,
    backward: DelayLine,
    /// The slaves' controller.
    pub cooperative: Cooperative,
    master_gains: MasterGains,
    master_rate_bound: f64,
    operator: Option<Operator>,
    offset: DVector<f64>,
    null_space_rate: f64,
    /// Signals of the last step.
    pub signals: TeleopSignals,
    /// Tracking, chattering and effort.
    pub metrics: TeleopMetrics,
    backward_buf: Vec<f64>,
    /// Buffers of one step, reused.
    work: StepWork,
    align_workspaces: bool,
    started: bool,
    /// Measure the delay lines' time into `channel_s`.
    pub profile: bool,
    /// Seconds in the delay lines (when profiling).
    pub channel_s: f64,
}

/// Per-step vectors of [`Teleop::control`], kept to reuse their buffers.
#[derive(Debug, Clone, Default)]
struct StepWork {
    /// X_m + offset, sent forward.
    x_m_sent: Vec<f64>,
    master: MasterOutput,
    scratch: DVector<f64>,
    /// One per robot.
    null_space: Vec<NullSpaceWork>,
}

/// A vector of `m` gains from a scene list: one value for every axis, or
/// exactly `m`.
fn gains(
    loaded: &LoadedScene,
    field: &str,
    v: &[f64],
    m: usize,
    positive: bool,
) -> Result<DVector<f64>, SceneError> {
    let out = match v.len() {
        1 => DVector::from_element(m, v[0]),
        n if n == m => DVector::from_column_slice(v),
        n => {
            return Err(loaded.value_error(
                field,
                format!("has {n} values; give one (for every axis) or {m} (one per axis)"),
            ));
        }
    };
    if out
        .iter()
        .any(|x| !x.is_finite() || *x < 0.0 || (positive && *x == 0.0))
    {
        return Err(loaded.value_error(
            field,
            format!(
                "must be {} numbers, got {v:?}",
                if positive { "positive" } else { "non-negative" }
            ),
        ));
    }
    Ok(out)
}

/// tau = J^T U + (I - J^T Jbar^T) tau_0 with
/// tau_0 = g + M (-(r/2)^2 (q - q0) - r qd): the task force through the
/// Jacobian transpose and, on redundant arms, a self-motion controller that
/// does not disturb the task (Jbar is the dynamically consistent inverse,
/// so the null-space torque produces no task acceleration). tau_0 carries
/// the part of gravity the task force G_x = Jbar^T g leaves out and holds
/// the posture q0 critically damped at rate r (1/s); scaling by M keeps it
/// stable at the step on light and heavy joints alike.
pub fn task_to_joint(
    robot: &RobotState<'_>,
    u: &DVector<f64>,
    rate_per_s: f64,
    tau: &mut [f64],
    work: &mut NullSpaceWork,
) {
    let j = &robot.task.jacobian;
    let n = tau.len();
    // tau = J^T U, written in place.
    nalgebra::DVectorViewMut::from_slice(tau, n).gemv_tr(1.0, j, u, 0.0);
    if n > j.nrows() {
        let m = j.nrows();
        let w = work;
        ensure_len(&mut w.acc, n);
        ensure_len(&mut w.t0, n);
        ensure_len(&mut w.task, m);
        ensure_len(&mut w.correction, n);
        if w.jacobian_t.shape() != (n, m) {
            w.jacobian_t = DMatrix::zeros(n, m);
            w.inverse_t = DMatrix::zeros(m, n);
        }
        let k = 0.25 * rate_per_s * rate_per_s;
        for i in 0..n {
            w.acc[i] = -k * (robot.q[i] - robot.q0[i]) - rate_per_s * robot.qd[i];
        }
        // t0 = M acc + g.
        w.t0.gemv(1.0, &robot.data.mass_matrix, &w.acc, 0.0);
        w.t0 += &robot.data.gravity;
        // (I - J^T Jbar^T) tau_0, through the same products as the
        // transposes written out.
        robot.task.jacobian_inverse.transpose_to(&mut w.inverse_t);
        w.task.gemv(1.0, &w.inverse_t, &w.t0, 0.0);
        j.transpose_to(&mut w.jacobian_t);
        w.correction.gemv(1.0, &w.jacobian_t, &w.task, 0.0);
        for i in 0..n {
            tau[i] += w.t0[i] - w.correction[i];
        }
    }
}

/// Buffers of [`task_to_joint`], sized at the first call on a redundant arm.
#[derive(Debug, Clone, Default)]
pub struct NullSpaceWork {
    acc: DVector<f64>,
    t0: DVector<f64>,
    task: DVector<f64>,
    correction: DVector<f64>,
    jacobian_t: DMatrix<f64>,
    inverse_t: DMatrix<f64>,
}

impl Teleop {
    /// Builds the channel, the controllers and the operator of a scene whose
    /// `control.kind` is a teleoperation kind. `roles` and `dims` are the
    /// robots' roles and task dimensions, `x0` their initial task positions,
    /// `dofs` their joint counts.
    pub fn build(
        loaded: &LoadedScene,
        names: &[String],
        roles: &[Role],
        dims: &[usize],
        x0: &[Vec<f64>],
        dofs: &[usize],
        control_dt_s: f64,
    ) -> Result<Self, SceneError> {
        let sc = &loaded.scene;
        let control = &sc.control;
        let kind = control.kind;
        let masters: Vec<usize> = (0..roles.len())
            .filter(|&i| roles[i] == Role::Master)
            .collect();
        let slaves: Vec<usize> = (0..roles.len())
            .filter(|&i| roles[i] == Role::Slave)
            .collect();
        if masters.len() != 1 || slaves.len() < 2 {
            return Err(loaded.value_error(
                "control.kind",
                format!(
                    "\"{}\" needs exactly one master and at least two slaves; the scene has {} master(s) and {} slave(s)",
                    kind.name(),
                    masters.len(),
                    slaves.len()
                ),
            ));
        }
        let master = masters[0];
        let m = dims[master];
        for &i in &slaves {
            if dims[i] != m {
                return Err(loaded.value_error(
                    format!("robots.{}.task_axes", names[i]),
                    format!(
                        "has {} axes but the master '{}' has {m}; master and slaves must share the task axes",
                        dims[i], names[master]
                    ),
                ));
            }
        }
        let k = m * (slaves.len() - 1);
        let coop = &control.cooperative;
        let lambda_l = gains(
            loaded,
            "control.cooperative.lambda_l",
            &coop.lambda_l,
            m,
            true,
        )?;
        let lambda_s = gains(
            loaded,
            "control.cooperative.lambda_s",
            &coop.lambda_s,
            k,
            true,
        )?;
        let law = |field: &str, spec_l: &[f64], spec_s: &[f64]| -> Result<_, SceneError> {
            let kl = gains(loaded, &format!("{field}.k_l"), spec_l, m, false)?;
            let ks = gains(loaded, &format!("{field}.k_s"), spec_s, k, false)?;
            Ok((kl, ks))
        };
        let (locked, shape) = match kind {
            ControlKind::Hosmc => {
                let h = &control.hosmc;
                let (kl, ks) = law("control.hosmc", &h.k_l, &h.k_s)?;
                let discretization = match (h.discretization, h.boundary_layer_m_s2) {
                    (HosmcDiscretizationSpec::Implicit, None) => HosmcDiscretization::Implicit,
                    (HosmcDiscretizationSpec::Explicit, None) => HosmcDiscretization::Explicit,
                    (HosmcDiscretizationSpec::BoundaryLayer, Some(w))
                        if w.is_finite() && w > 0.0 =>
                    {
                        HosmcDiscretization::BoundaryLayer { width_m_s2: w }
                    }
                    (HosmcDiscretizationSpec::BoundaryLayer, Some(w)) => {
                        return Err(loaded.value_error(
                            "control.hosmc.boundary_layer_m_s2",
                            format!("must be a width > 0 on s, m/s^2 (e.g. 20), got {w}"),
                        ));
                    }
                    (HosmcDiscretizationSpec::BoundaryLayer, None) => {
                        return Err(loaded.value_error(
                            "control.hosmc.boundary_layer_m_s2",
                            "discretization = \"boundary_layer\" needs the layer's width on s, m/s^2 (e.g. 20)",
                        ));
                    }
                    (_, Some(_)) => {
                        return Err(loaded.value_error(
                            "control.hosmc.boundary_layer_m_s2",
                            "is used by discretization = \"boundary_layer\" only; remove it or set that discretization",
                        ));
                    }
                };
                (
                    SubsystemLaw::Hosmc {
                        lambda: lambda_l,
                        k: kl,
                        discretization,
                    },
                    SubsystemLaw::Hosmc {
                        lambda: lambda_s,
                        k: ks,
                        discretization,
                    },
                )
            }
            ControlKind::Smc => {
                let (kl, ks) = law("control.smc", &control.smc.k_l, &control.smc.k_s)?;
                (
                    SubsystemLaw::Smc {
                        lambda: lambda_l,
                        k: kl,
                    },
                    SubsystemLaw::Smc {
                        lambda: lambda_s,
                        k: ks,
                    },
                )
            }
            ControlKind::Pd => {
                let pd = &control.pd;
                let ki = if pd.ki_l.is_empty() {
                    vec![0.0]
                } else {
                    pd.ki_l.clone()
                };
                (
                    SubsystemLaw::Pd {
                        kp: gains(loaded, "control.pd.kp_l", &pd.kp_l, m, false)?,
                        kd: gains(loaded, "control.pd.kd_l", &pd.kd_l, m, false)?,
                        ki: gains(loaded, "control.pd.ki_l", &ki, m, false)?,
                    },
                    SubsystemLaw::Pd {
                        kp: gains(loaded, "control.pd.kp_s", &pd.kp_s, k, false)?,
                        kd: gains(loaded, "control.pd.kd_s", &pd.kd_s, k, false)?,
                        ki: DVector::zeros(k),
                    },
                )
            }
            _ => unreachable!("Teleop::build is called for teleoperation kinds only"),
        };
        let initial_shape: Vec<f64> = slaves
            .windows(2)
            .flat_map(|w| (0..m).map(move |a| x0[w[0]][a] - x0[w[1]][a]))
            .collect();
        let shape_target = match (&coop.x_s_desired, &coop.x_s_waypoints) {
            (Some(_), Some(_)) => {
                return Err(loaded.value_error(
                    "control.cooperative.x_s_waypoints",
                    "give x_s_desired or x_s_waypoints, not both",
                ));
            }
            (Some(v), None) => {
                if v.len() != k || v.iter().any(|x| !x.is_finite()) {
                    return Err(loaded.value_error(
                        "control.cooperative.x_s_desired",
                        format!(
                            "needs {k} finite values (X_1 - X_2, ... stacked, {m} per pair of slaves), got {}",
                            v.len()
                        ),
                    ));
                }
                Waypoints::hold(v)
            }
            (None, Some(rows)) => Waypoints::new(rows, k)
                .map_err(|e| loaded.value_error("control.cooperative.x_s_waypoints", e))?,
            (None, None) => Waypoints::hold(&initial_shape),
        };
        if coop.align_workspaces && coop.workspace_offset_m.is_some() {
            return Err(loaded.value_error(
                "control.cooperative.align_workspaces",
                "give workspace_offset_m or align_workspaces = true, not both",
            ));
        }
        let offset = match &coop.workspace_offset_m {
            None => DVector::zeros(m),
            Some(v) if v.len() == m && v.iter().all(|x| x.is_finite()) => {
                DVector::from_column_slice(v)
            }
            Some(v) => {
                return Err(loaded.value_error(
                    "control.cooperative.workspace_offset_m",
                    format!(
                        "needs {m} finite values (one per task axis), got {}",
                        v.len()
                    ),
                ));
            }
        };
        if !(coop.null_space_rate_per_s.is_finite() && coop.null_space_rate_per_s >= 0.0) {
            return Err(
                loaded.value_error("control.cooperative.null_space_rate_per_s", "must be >= 0")
            );
        }
        let diff = &control.differentiator;
        for (field, v) in [
            (
                "control.differentiator.desired_lipschitz",
                diff.desired_lipschitz,
            ),
            (
                "control.differentiator.slave_lipschitz",
                diff.slave_lipschitz,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(loaded.value_error(field, format!("must be > 0, got {v}")));
            }
        }
        let cooperative = Cooperative::new(
            CooperativeParams {
                locked,
                shape,
                shape_target,
                desired_lipschitz: diff.desired_lipschitz,
                slave_lipschitz: diff.slave_lipschitz,
                discretization: match diff.discretization {
                    DifferentiatorDiscretizationSpec::Implicit => {
                        DifferentiatorDiscretization::Implicit
                    }
                    DifferentiatorDiscretizationSpec::Explicit => {
                        DifferentiatorDiscretization::Explicit
                    }
                },
            },
            m,
            slaves.len(),
        )
        .map_err(|e| loaded.value_error("control.differentiator", e))?;

        let dt = control_dt_s;
        let model = |spec, field: &str, direction| {
            DelayModel::from_spec(
                spec,
                field,
                loaded.base_dir(&format!("{field}.file")),
                sc.sim.duration_s,
                crate::seed::channel(sc.sim.seed, direction),
            )
            .map_err(|e| match e {
                crate::channel::ChannelError::Invalid { field, message } => {
                    loaded.value_error(field, message)
                }
                other => loaded.value_error(field, other.to_string()),
            })
        };
        let fwd = model(&sc.channel.forward, "channel.forward", Direction::Forward)?;
        let bwd = model(
            &sc.channel.backward,
            "channel.backward",
            Direction::Backward,
        )?;
        let master_rate_bound = match control.master.delay_rate_bound {
            None => bwd.rate_bound(),
            Some(b) if b.is_finite() && (0.0..1.0).contains(&b) => b,
            Some(b) => {
                return Err(loaded.value_error(
                    "control.master.delay_rate_bound",
                    format!("must be in [0, 1) (the theory needs |dT_b/dt| < 1), got {b}"),
                ));
            }
        };
        // What each receiver holds before the first sample arrives is set
        // at the first step (see `control`), when X_L(0) is known.
        let forward = DelayLine::new(fwd, vec![0.0; m], dt);
        let backward = DelayLine::new(bwd, vec![0.0; 2 * m], dt);
        let master_gains = MasterGains {
            lambda: gains(
                loaded,
                "control.master.lambda",
                &control.master.lambda,
                m,
                true,
            )?,
            k_m: gains(loaded, "control.master.k_m", &control.master.k_m, m, false)?,
        };
        let operator = match &sc.operator {
            None => None,
            Some(op) => {
                let profile = match (&op.force, &op.trace) {
                    (Some(_), Some(_)) => {
                        return Err(loaded.value_error(
                            "operator.trace",
                            "give operator.force or operator.trace, not both",
                        ));
                    }
                    (Some(terms), None) => ForceProfile::Terms(terms.clone()),
                    (None, Some(p)) => {
                        let path = loaded.resolve("operator.trace", p);
                        read_force_trace(&path, m)
                            .map_err(|e| loaded.value_error("operator.trace", e.to_string()))?
                    }
                    (None, None) => ForceProfile::Terms(vec![Vec::new(); m]),
                };
                let zeros = || vec![0.0; m];
                Some(
                    Operator::new(
                        profile,
                        op.damping_n_s_per_m.clone().unwrap_or_else(zeros),
                        op.stiffness_n_per_m.clone().unwrap_or_else(zeros),
                        x0[master].clone(),
                        "operator",
                    )
                    .map_err(|e| match e {
                        OperatorError::Invalid { field, message } => {
                            loaded.value_error(field, message)
                        }
                        other => loaded.value_error("operator", other.to_string()),
                    })?,
                )
            }
        };
        Ok(Self {
            kind_name: kind.name(),
            master,
            slaves,
            forward,
            backward,
            cooperative,
            master_gains,
            master_rate_bound,
            operator,
            offset,
            null_space_rate: coop.null_space_rate_per_s,
            signals: TeleopSignals {
                f_h: vec![0.0; m],
                x_m: vec![0.0; m],
                x_l_received: vec![0.0; m],
                e_m: vec![0.0; m],
                ..Default::default()
            },
            metrics: TeleopMetrics::new(sc.metrics.settle_s, dofs),
            backward_buf: vec![0.0; 2 * m],
            work: StepWork::default(),
            align_workspaces: coop.align_workspaces,
            started: false,
            profile: false,
            channel_s: 0.0,
        })
    }

    /// Task dimension.
    pub fn task_dim(&self) -> usize {
        self.offset.len()
    }

    /// Runs the loop at time `t_s`: fills `taus` (one per robot, robots not
    /// in the loop untouched) and returns F_h on the master's task axes.
    pub fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        robots: &[RobotState<'_>],
        taus: &mut [Vec<f64>],
    ) -> Result<&[f64], String> {
        let m = self.task_dim();
        let views: Vec<SlaveState<'_>> = self
            .slaves
            .iter()
            .map(|&i| SlaveState {
                inertia: &robots[i].task.inertia,
                coriolis: &robots[i].task.coriolis,
                gravity: &robots[i].task.gravity,
                x: robots[i].x,
                xd: robots[i].xd,
                force: robots[i].force,
            })
            .collect();
        let (x_l, xd_l) = self
            .cooperative
            .observe(&views, dt_s)
            .map_err(|e| e.to_string())?;
        let mv = &robots[self.master];
        if !self.started && self.align_workspaces {
            for a in 0..m {
                self.offset[a] = x_l[a] - mv.x[a];
            }
        }
        for a in 0..m {
            self.backward_buf[a] = x_l[a] - self.offset[a];
            self.backward_buf[m + a] = xd_l[a];
        }
        let w = &mut self.work;
        w.x_m_sent.clear();
        w.x_m_sent.extend((0..m).map(|a| mv.x[a] + self.offset[a]));
        if !self.started {
            // Before the first sample arrives each receiver holds the other
            // side's initial value (a real receiver's last known value).
            self.backward.hold_until_first_arrival(&self.backward_buf);
            self.forward.hold_until_first_arrival(&w.x_m_sent);
            self.started = true;
        }
        let t0 = self.profile.then(std::time::Instant::now);
        self.backward.send(t_s, &self.backward_buf);
        self.forward.send(t_s, &w.x_m_sent);
        // Slaves get X_d = X_m(t - T_f) + offset, the master X_L(t - T_b)
        // and Xdot_L(t - T_b).
        let x_d = self.forward.receive(t_s);
        let received = self.backward.receive(t_s);
        let (x_l_delayed, xd_l_delayed) = received.split_at(m);
        if let Some(t0) = t0 {
            self.channel_s += t0.elapsed().as_secs_f64();
        }

        let u = self.cooperative.control(t_s, x_d, dt_s);
        w.null_space.resize_with(robots.len(), Default::default);
        for (&i, ui) in self.slaves.iter().zip(u) {
            task_to_joint(
                &robots[i],
                ui,
                self.null_space_rate,
                &mut taus[i],
                &mut w.null_space[i],
            );
        }

        // Master: eq. 21-22.
        let out = &mut w.master;
        master_force_into(
            &self.master_gains,
            &MasterInput {
                inertia: &mv.task.inertia,
                coriolis: &mv.task.coriolis,
                gravity: &mv.task.gravity,
                x_m: mv.x,
                xd_m: mv.xd,
                x_l_delayed,
                xd_l_delayed,
                rate_bound: self.master_rate_bound,
            },
            out,
            &mut w.scratch,
        );
        task_to_joint(
            mv,
            &out.force,
            self.null_space_rate,
            &mut taus[self.master],
            &mut w.null_space[self.master],
        );

        let sig = &mut self.signals;
        match &self.operator {
            Some(op) => op.force(t_s, mv.x, mv.xd, &mut sig.f_h),
            None => sig.f_h.iter_mut().for_each(|f| *f = 0.0),
        }
        sig.x_m.copy_from_slice(mv.x);
        sig.x_l_received.copy_from_slice(x_l_delayed);
        sig.e_m.copy_from_slice(out.error.as_slice());
        sig.delay_forward_s = self.forward.model().delay_at(t_s);
        sig.delay_backward_s = self.backward.model().delay_at(t_s);
        Ok(&self.signals.f_h)
    }

    /// After the plant step: metrics of the step at `t_s` with the torques
    /// as the plant applied them.
    pub fn update_metrics(&mut self, t_s: f64, taus: &[Vec<f64>]) {
        let c = &self.cooperative.signals;
        let errors = TeleopErrors {
            locked_m: c.e_l.norm(),
            shape_m: c.e_s.norm(),
            master_m: self.signals.e_m.iter().map(|x| x * x).sum::<f64>().sqrt(),
        };
        self.metrics.update(t_s, &errors, taus);
    }
}

impl Controller for Teleop {
    fn name(&self) -> &str {
        self.kind_name
    }

    fn control(
        &mut self,
        input: &ControlInput<'_>,
        output: &mut ControlOutput<'_>,
    ) -> Result<(), ControlError> {
        let master = self.master;
        let f_h = self
            .step(input.t_s, input.dt_s, input.robots, output.torques)
            .map_err(ControlError::Failed)?;
        // The operator's hand pushes on the master's end effector.
        output.end_effector_forces_n[master] =
            Some(input.robots[master].task.axes.world_force(f_h));
        Ok(())
    }

    fn after_step(&mut self, t_s: f64, applied: &[Vec<f64>]) {
        self.update_metrics(t_s, applied);
    }

    fn summarize(&self, summary: &mut Summary, robots: &[String], dt_s: f64) {
        self.metrics.write(summary, robots, dt_s);
    }
}
