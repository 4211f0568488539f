//! The slaves' side of the paper's framework: passive decomposition of the
//! group (eq. 6-15), a law on the locked and one on the shape system
//! (eq. 27-40 for HOSMC, or the baselines of [`super::subsystem`]), the
//! decoupling forces of eq. 26, and U = S^T [U_L; U_S] (eq. 12).
//!
//! Positions. X_S = (X_1 - X_2, ..., X_{N-1} - X_N) (eq. 6). The locked
//! velocity Xdot_L = sum_i Psi_i Xdot_i (eq. 7) is in general not the
//! derivative of any function of X (Psi depends on the configuration), so
//! X_L is its integral (trapezoidal, every step) from the Psi-weighted mean
//! sum_i Psi_i X_i at t = 0. While the shape is held, all Xdot_i are equal
//! and X_L moves exactly with the grasp; it drifts from the plain mean only
//! by the integral of (Psi_1 - 1/2) Xdot_S for two slaves.
//!
//! Derivatives. The received desired position X_d = X_m(t - T_f(t)) is
//! differentiated on the receiving side by an order-2 Levant
//! differentiator, so X_d' and X_d'' contain the delay rate exactly
//! ((1 - Tdot_f) X_m'(t - T_f) ...) and the bound Tbar_f of eq. 33 is not
//! needed; Xddot_L and Xddot_S come from order-1 differentiators of the
//! measured Xdot_L and Xdot_S.

use super::decomposition::{Decomposition, DecompositionError, SlaveTask};
use super::differentiator::{Differentiator, DifferentiatorDiscretization, DifferentiatorError};
use super::subsystem::{SubsystemController, SubsystemInput, SubsystemLaw};
use super::trajectory::Waypoints;
use super::{ensure_len, recycle};
use nalgebra::{DMatrix, DVector};

/// One slave's task-space state, from the controller's model.
#[derive(Debug, Clone, Copy)]
pub struct SlaveState<'a> {
    /// M_xi.
    pub inertia: &'a DMatrix<f64>,
    /// C_xi.
    pub coriolis: &'a DMatrix<f64>,
    /// G_xi.
    pub gravity: &'a DVector<f64>,
    /// X_i, m.
    pub x: &'a [f64],
    /// Xdot_i, m/s.
    pub xd: &'a [f64],
    /// F_i, the measured environment force on the end effector, N.
    pub force: &'a [f64],
    /// Xddot_i, when the sensing stage estimates it, m/s^2.
    pub xdd: Option<&'a [f64]>,
}

impl<'a> SlaveState<'a> {
    fn task(&self) -> SlaveTask<'a> {
        SlaveTask {
            inertia: self.inertia,
            coriolis: self.coriolis,
            gravity: self.gravity,
            velocity: self.xd,
        }
    }
}

/// Settings of the slaves' controller.
#[derive(Debug, Clone)]
pub struct CooperativeParams {
    /// Law of the locked system; None when a coupling drives it
    /// ([`Cooperative::set_network_force`]: wave variables, TDPA).
    pub locked: Option<SubsystemLaw>,
    /// Law of the shape system.
    pub shape: SubsystemLaw,
    /// X_S^d(t).
    pub shape_target: Waypoints,
    /// Lipschitz constant of the order-2 differentiator of X_d, m/s^3.
    pub desired_lipschitz: f64,
    /// Lipschitz constant of the order-1 differentiators of Xdot_L, Xdot_S.
    pub slave_lipschitz: f64,
    /// The differentiators' discretization.
    pub discretization: DifferentiatorDiscretization,
}

/// Signals of the last step (for metrics and recording).
#[derive(Debug, Clone, Default)]
pub struct CooperativeSignals {
    /// X_L, m.
    pub x_l: DVector<f64>,
    /// Xdot_L, m/s.
    pub xd_l: DVector<f64>,
    /// X_S, m.
    pub x_s: DVector<f64>,
    /// X_S^d, m.
    pub x_s_desired: DVector<f64>,
    /// X_d, the locked system's desired position, m.
    pub x_d: DVector<f64>,
    /// e_L = X_L - X_d.
    pub e_l: DVector<f64>,
    /// e_S = X_S - X_S^d.
    pub e_s: DVector<f64>,
    /// U_L (eq. 26).
    pub u_l: DVector<f64>,
    /// U_S (eq. 26).
    pub u_s: DVector<f64>,
    /// F_L and F_S (eq. 12).
    pub f_l: DVector<f64>,
    /// F_S.
    pub f_s: DVector<f64>,
    /// (T_L - G_L) . Xdot_L: the power the locked law puts into the locked
    /// system beyond its gravity compensation, W.
    pub locked_power_w: f64,
}

/// The slaves' controller with its state.
#[derive(Debug, Clone)]
pub struct Cooperative {
    params: CooperativeParams,
    locked: Option<SubsystemController>,
    /// The locked "surface" when a coupling drives it: e_L.
    locked_error: DVector<f64>,
    shape: SubsystemController,
    /// Built by [`Cooperative::init`].
    decomposition: Option<Decomposition>,
    desired: Vec<Differentiator>,
    locked_acc: Vec<Differentiator>,
    shape_acc: Vec<Differentiator>,
    /// Time since the last observation, s (0 at the first, after init).
    integrate_over_s: f64,
    /// The slaves' estimated accelerations of this update, stacked (empty
    /// when some slave has none: the differentiators estimate them).
    slave_acc: Vec<f64>,
    /// The slaves' velocities of this update, stacked, and Psi of the last
    /// update (for Psidot in Xddot_L).
    slave_vel: Vec<f64>,
    psi_last: Vec<DMatrix<f64>>,
    /// Buffers of the views handed to the decomposition (empty between calls).
    tasks: Vec<SlaveTask<'static>>,
    forces: Vec<&'static [f64]>,
    /// U_i of the last step, one per slave.
    slave_forces: Vec<DVector<f64>>,
    /// Per-step quantities that are not signals, kept to reuse their buffers.
    work: ControlWork,
    /// Signals of the last step.
    pub signals: CooperativeSignals,
    /// A scheme's own force on the locked system for the next update, in
    /// place of the locked law: T_L = G_L + this.
    network_force: Option<DVector<f64>>,
}

/// Buffers of [`Cooperative::control`].
#[derive(Debug, Clone, Default)]
struct ControlWork {
    /// X_d', X_d'' (the differentiator's estimates).
    xd_d: DVector<f64>,
    xdd_d: DVector<f64>,
    /// Xddot_L, Xddot_S (estimated).
    xdd_l: DVector<f64>,
    xdd_s: DVector<f64>,
    /// X_S^d' and X_S^d''.
    xs_v: DVector<f64>,
    xs_a: DVector<f64>,
    /// e_L', e_S'.
    e_l_dot: DVector<f64>,
    e_s_dot: DVector<f64>,
    /// T_L when a scheme gives the locked force.
    t_l_network: DVector<f64>,
}

impl Cooperative {
    /// A controller for slaves with `m` task axes each (N = `slaves`).
    pub fn new(
        params: CooperativeParams,
        m: usize,
        slaves: usize,
    ) -> Result<Self, DifferentiatorError> {
        let k = m * slaves.saturating_sub(1);
        let diff = |order, l, discretization, count| {
            (0..count)
                .map(|_| Differentiator::with_discretization(order, l, discretization))
                .collect::<Result<Vec<_>, _>>()
        };
        let how = params.discretization;
        Ok(Self {
            locked: params.locked.clone().map(SubsystemController::new),
            locked_error: DVector::zeros(0),
            shape: SubsystemController::new(params.shape.clone()),
            desired: diff(2, params.desired_lipschitz, how, m)?,
            locked_acc: diff(1, params.slave_lipschitz, how, m)?,
            shape_acc: diff(1, params.slave_lipschitz, how, k)?,
            params,
            decomposition: None,
            integrate_over_s: 0.0,
            slave_acc: Vec::new(),
            slave_vel: Vec::new(),
            psi_last: Vec::new(),
            tasks: Vec::new(),
            forces: Vec::new(),
            slave_forces: Vec::new(),
            work: ControlWork::default(),
            signals: CooperativeSignals {
                x_l: DVector::zeros(m),
                xd_l: DVector::zeros(m),
                ..Default::default()
            },
            network_force: None,
        })
    }

    /// The decomposition and X_L at the first update: X_L(0) is the
    /// Psi-weighted mean of the slaves' positions.
    pub fn init(&mut self, slaves: &[SlaveState<'_>]) -> Result<(), DecompositionError> {
        let mut tasks = recycle(std::mem::take(&mut self.tasks));
        tasks.extend(slaves.iter().map(SlaveState::task));
        let dec = Decomposition::new(&tasks);
        self.tasks = recycle(tasks);
        let dec = self.decomposition.insert(dec?);
        let sig = &mut self.signals;
        sig.x_l = DVector::zeros(dec.m);
        for (p, s) in dec.psi.iter().zip(slaves) {
            sig.x_l += p * DVector::from_column_slice(s.x);
        }
        sig.xd_l.copy_from(&dec.xd_l);
        self.integrate_over_s = 0.0;
        Ok(())
    }

    /// Decomposes the slaves' state at this update and advances X_L over
    /// the time since the last one (trapezoid); returns (X_L, Xdot_L), what
    /// the slaves send back to the master. `dt_s` is the control period.
    pub fn observe(
        &mut self,
        slaves: &[SlaveState<'_>],
        dt_s: f64,
    ) -> Result<(&DVector<f64>, &DVector<f64>), DecompositionError> {
        let dec = self
            .decomposition
            .as_mut()
            .expect("Cooperative::init runs before the first observe");
        let mut tasks = recycle(std::mem::take(&mut self.tasks));
        tasks.extend(slaves.iter().map(SlaveState::task));
        let updated = dec.update(&tasks);
        self.tasks = recycle(tasks);
        updated?;
        let m = dec.m;
        let sig = &mut self.signals;
        // Trapezoid, in place (the vector expression allocated every step).
        let h = self.integrate_over_s;
        for a in 0..m {
            sig.x_l[a] += (sig.xd_l[a] + dec.xd_l[a]) * (0.5 * h);
        }
        self.integrate_over_s = dt_s;
        sig.xd_l.copy_from(&dec.xd_l);
        ensure_len(&mut sig.x_s, dec.xd_s.len());
        for (p, w) in slaves.windows(2).enumerate() {
            for a in 0..m {
                sig.x_s[p * m + a] = w[0].x[a] - w[1].x[a];
            }
        }
        let mut forces = recycle(std::mem::take(&mut self.forces));
        forces.extend(slaves.iter().map(|s| s.force));
        dec.decompose_forces(&forces, &mut sig.f_l, &mut sig.f_s);
        self.forces = recycle(forces);
        self.slave_acc.clear();
        self.slave_vel.clear();
        if slaves.iter().all(|s| s.xdd.is_some()) {
            for s in slaves {
                self.slave_acc.extend_from_slice(&s.xdd.unwrap_or(&[])[..m]);
                self.slave_vel.extend_from_slice(&s.xd[..m]);
            }
        }
        Ok((&self.signals.x_l, &self.signals.xd_l))
    }

    /// Makes the locked system's force of the next [`Cooperative::control`]
    /// G_L + `force` instead of the locked law's (None: the law again). A
    /// teleoperation scheme whose slave side is not a tracking law (wave
    /// variables) acts on the locked system this way; the shape system
    /// keeps its law.
    pub fn set_network_force(&mut self, force: Option<&[f64]>) {
        match force {
            Some(f) => {
                let buf = self
                    .network_force
                    .get_or_insert_with(|| DVector::zeros(f.len()));
                ensure_len(buf, f.len());
                buf.copy_from_slice(f);
            }
            None => self.network_force = None,
        }
    }

    /// The slaves' task forces U_i at time `t_s`, given the locked system's
    /// desired position X_d received now; advances the laws by `dt_s`.
    /// Call after [`Cooperative::observe`] in the same step.
    pub fn control(&mut self, t_s: f64, x_d: &[f64], dt_s: f64) -> &[DVector<f64>] {
        let dec = self
            .decomposition
            .as_ref()
            .expect("Cooperative::observe runs before control");
        let m = dec.m;
        let k = dec.xd_s.len();
        let sig = &mut self.signals;
        let w = &mut self.work;
        for v in [
            &mut w.xd_d,
            &mut w.xdd_d,
            &mut w.xdd_l,
            &mut w.e_l_dot,
            &mut sig.x_d,
            &mut sig.e_l,
        ] {
            ensure_len(v, m);
        }
        for v in [
            &mut w.xdd_s,
            &mut w.xs_v,
            &mut w.xs_a,
            &mut w.e_s_dot,
            &mut sig.x_s_desired,
            &mut sig.e_s,
        ] {
            ensure_len(v, k);
        }
        // X_d and its derivatives (order-2 differentiator per axis); X_d
        // itself is the measured position, not the differentiator's estimate.
        for (a, diff) in self.desired.iter_mut().enumerate() {
            let z = diff.update(x_d[a], dt_s);
            w.xd_d[a] = z[1];
            w.xdd_d[a] = z[2];
        }
        sig.x_d.copy_from_slice(x_d);
        if self.slave_acc.is_empty() {
            for (a, f) in self.locked_acc.iter_mut().enumerate() {
                w.xdd_l[a] = f.update(dec.xd_l[a], dt_s)[1];
            }
            for (a, f) in self.shape_acc.iter_mut().enumerate() {
                w.xdd_s[a] = f.update(dec.xd_s[a], dt_s)[1];
            }
        } else {
            // The sensing stage's accelerations: Xddot_L = sum_i (Psi_i
            // Xddot_i + Psidot_i Xdot_i), Psidot over the last period;
            // Xddot_S pairwise.
            let (acc, vel) = (&self.slave_acc, &self.slave_vel);
            let first = self.psi_last.len() != dec.psi.len();
            for a in 0..m {
                w.xdd_l[a] = 0.0;
            }
            for (i, psi) in dec.psi.iter().enumerate() {
                for r in 0..m {
                    for c in 0..m {
                        let rate = if first || dt_s <= 0.0 {
                            0.0
                        } else {
                            (psi[(r, c)] - self.psi_last[i][(r, c)]) / dt_s
                        };
                        w.xdd_l[r] += psi[(r, c)] * acc[i * m + c] + rate * vel[i * m + c];
                    }
                }
            }
            for p in 0..dec.slaves - 1 {
                for a in 0..m {
                    w.xdd_s[p * m + a] = acc[p * m + a] - acc[(p + 1) * m + a];
                }
            }
            if first {
                self.psi_last = dec.psi.clone();
            } else {
                for (last, now) in self.psi_last.iter_mut().zip(&dec.psi) {
                    last.copy_from(now);
                }
            }
        }
        self.params.shape_target.sample_with_acceleration(
            t_s,
            sig.x_s_desired.as_mut_slice(),
            w.xs_v.as_mut_slice(),
            Some(w.xs_a.as_mut_slice()),
        );
        for a in 0..m {
            sig.e_l[a] = sig.x_l[a] - x_d[a];
            w.e_l_dot[a] = dec.xd_l[a] - w.xd_d[a];
        }
        for a in 0..k {
            sig.e_s[a] = sig.x_s[a] - sig.x_s_desired[a];
            w.e_s_dot[a] = dec.xd_s[a] - w.xs_v[a];
        }

        let t_l = if let (None, Some(locked)) = (&self.network_force, self.locked.as_mut()) {
            locked.force(
                &SubsystemInput {
                    inertia: &dec.m_l,
                    coriolis: &dec.c_l,
                    gravity: &dec.g_l,
                    force: &sig.f_l,
                    xd: &dec.xd_l,
                    xdd: &w.xdd_l,
                    e: &sig.e_l,
                    e_dot: &w.e_l_dot,
                    desired_vel: &w.xd_d,
                    desired_acc: &w.xdd_d,
                },
                dt_s,
            )
        } else {
            // Driven by the coupling (T_L = G_L until it gives a force): no
            // sliding variable, the surface shows e_L.
            ensure_len(&mut self.locked_error, m);
            self.locked_error.copy_from(&sig.e_l);
            ensure_len(&mut w.t_l_network, m);
            w.t_l_network.copy_from(&dec.g_l);
            if let Some(f) = &self.network_force {
                w.t_l_network += f;
            }
            &w.t_l_network
        };
        let t_s_force = self.shape.force(
            &SubsystemInput {
                inertia: &dec.m_s,
                coriolis: &dec.c_s,
                gravity: &dec.g_s,
                force: &sig.f_s,
                xd: &dec.xd_s,
                xdd: &w.xdd_s,
                e: &sig.e_s,
                e_dot: &w.e_s_dot,
                desired_vel: &w.xs_v,
                desired_acc: &w.xs_a,
            },
            dt_s,
        );
        sig.locked_power_w = (0..m).map(|a| (t_l[a] - dec.g_l[a]) * dec.xd_l[a]).sum();
        // Eq. 26: cancel the coupling of eq. 14-15 (it neither creates nor
        // dissipates power, C_LS + C_SL^T = 0).
        ensure_len(&mut sig.u_l, m);
        sig.u_l.copy_from(t_l);
        sig.u_l.gemv(1.0, &dec.c_ls, &dec.xd_s, 1.0);
        ensure_len(&mut sig.u_s, k);
        sig.u_s.copy_from(t_s_force);
        sig.u_s.gemv(1.0, &dec.c_sl, &dec.xd_l, 1.0);
        self.slave_forces
            .resize_with(dec.slaves, || DVector::zeros(m));
        dec.slave_forces(&sig.u_l, &sig.u_s, &mut self.slave_forces);
        &self.slave_forces
    }

    /// Psi_i of the last decomposition (eq. 8), one per slave.
    pub fn locked_weights(&self) -> &[DMatrix<f64>] {
        self.decomposition
            .as_ref()
            .map_or(&[], |d| d.psi.as_slice())
    }

    /// The sliding variables (or PD errors) of the locked and shape laws
    /// at the last step.
    pub fn surfaces(&self) -> (&DVector<f64>, &DVector<f64>) {
        let locked = match (&self.network_force, &self.locked) {
            (None, Some(l)) => &l.surface,
            _ => &self.locked_error,
        };
        (locked, &self.shape.surface)
    }
}
