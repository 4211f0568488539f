//! The coupling of the loop's two ends over the channel: what the master
//! and the slaves send each other, what each receives, the master's task
//! force and what the locked system tracks (or the force that drives it).
//! The paper's synchronization control and the classic network schemes
//! (P+d, wave variables, TDPA) are each a [`Coupling`]; the loop wires one
//! between the channel, the master and the slaves' cooperative law.

use super::tdpa::{Tdpa, TdpaParams};
use super::wave::{Wave, WaveParams};
use crate::channel::Channel;
use crate::control::ensure_len;
use crate::control::master::{MasterGains, MasterInput, MasterOutput, master_force_into};
use nalgebra::{DMatrix, DVector};

/// The master's end at one update: a simulated arm's task-space model and
/// state, or a device's.
#[derive(Debug, Clone, Copy)]
pub struct MasterEndState<'a> {
    /// M_m.
    pub inertia: &'a DMatrix<f64>,
    /// C_m.
    pub coriolis: &'a DMatrix<f64>,
    /// G_m.
    pub gravity: &'a DVector<f64>,
    /// X_m, m.
    pub x: &'a [f64],
    /// Xdot_m, m/s.
    pub xd: &'a [f64],
}

/// Both ends of the loop at one update.
#[derive(Debug, Clone, Copy)]
pub struct Ends<'a> {
    /// Simulation time, s.
    pub t_s: f64,
    /// Control period, s.
    pub dt_s: f64,
    /// The master.
    pub master: MasterEndState<'a>,
    /// X_L, m.
    pub x_l: &'a [f64],
    /// Xdot_L, m/s.
    pub xd_l: &'a [f64],
    /// The workspace offset, m.
    pub offset: &'a [f64],
}

/// What a coupling gives the loop at one update.
#[derive(Debug, Clone, Default)]
pub struct Exchange {
    /// X_d: what the locked system tracks (X_m(t - T_f) + offset for the
    /// position schemes), m.
    pub x_d: Vec<f64>,
    /// X_L(t - T_b) as the master receives it, offset removed, m.
    pub x_l_received: Vec<f64>,
    /// Xdot_L(t - T_b) as the master receives it, m/s.
    pub xd_l_received: Vec<f64>,
    /// The master's law: U_m, e_m, Xdot_mr.
    pub master: MasterOutput,
    /// The coupling's force on the locked system, in place of the locked
    /// law (T_L = G_L + this), when [`Coupling::drives_locked`].
    pub locked_force: Vec<f64>,
}

impl Exchange {
    /// Buffers for `m` task axes.
    pub fn zeros(m: usize) -> Self {
        Self {
            x_d: vec![0.0; m],
            x_l_received: vec![0.0; m],
            xd_l_received: vec![0.0; m],
            master: MasterOutput {
                force: DVector::zeros(m),
                error: DVector::zeros(m),
                sync_velocity: DVector::zeros(m),
            },
            locked_force: vec![0.0; m],
        }
    }
}

/// One coupling of the loop's ends.
pub trait Coupling: Send {
    /// Values per sample, (forward, backward), for `m` task axes.
    fn widths(&self, m: usize) -> (usize, usize);

    /// Before the first update: what each receiver holds until the first
    /// sample arrives (the other side's initial value, as a real receiver
    /// holds its last known one).
    fn init(&mut self, ends: &Ends<'_>, channel: &mut Channel);

    /// Sends and receives over the channel at this update; fills what the
    /// slaves track and what the master receives (and, for the schemes
    /// whose forces are computed with their waves or energies, the
    /// master's force and the locked system's).
    fn exchange(&mut self, ends: &Ends<'_>, channel: &mut Channel, out: &mut Exchange);

    /// The master's task force from what it received (after
    /// [`Coupling::exchange`] of the same update).
    fn master_force(&mut self, ends: &Ends<'_>, out: &mut Exchange);

    /// Whether the coupling's force drives the locked system
    /// ([`Exchange::locked_force`]) in place of a tracking law.
    fn drives_locked(&self) -> bool {
        false
    }
}

/// A coupling's settings, compiled.
#[derive(Debug, Clone)]
pub enum CouplingModel {
    /// The paper's master synchronization control (eq. 16-22), positions
    /// both ways.
    Synchronization {
        /// lambda and K_m.
        gains: MasterGains,
        /// Tbar_b, the bound on |dT_b/dt| the law assumes.
        rate_bound: f64,
    },
    /// P+d (Nuño, Basañez, Ortega and Spong 2009), positions both ways:
    /// U_m = G_m - K (X_m - X_L(t - T_b)) - B_m Xdot_m.
    PPlusD {
        /// K, N/m.
        k: DVector<f64>,
        /// B_m, N s/m.
        b_m: DVector<f64>,
    },
    /// Wave variables at both ends.
    Wave(WaveParams),
    /// Position-position coupling under the time-domain passivity approach.
    Tdpa(TdpaParams),
}

impl CouplingModel {
    /// The coupling in its initial state, for `m` task axes.
    pub fn instantiate(&self, m: usize) -> Box<dyn Coupling> {
        match self {
            CouplingModel::Synchronization { gains, rate_bound } => Box::new(Synchronization {
                positions: PositionExchange::new(m),
                gains: gains.clone(),
                rate_bound: *rate_bound,
                scratch: DVector::zeros(0),
            }),
            CouplingModel::PPlusD { k, b_m } => Box::new(PPlusD {
                positions: PositionExchange::new(m),
                k: k.clone(),
                b_m: b_m.clone(),
            }),
            CouplingModel::Wave(p) => Box::new(Wave::new(p.clone(), m)),
            CouplingModel::Tdpa(p) => Box::new(Tdpa::new(p.clone(), m)),
        }
    }
}

/// The position schemes' traffic: X_m + offset forward, (X_L - offset,
/// Xdot_L) back.
#[derive(Debug, Clone)]
struct PositionExchange {
    forward: Vec<f64>,
    backward: Vec<f64>,
}

impl PositionExchange {
    fn new(m: usize) -> Self {
        Self {
            forward: vec![0.0; m],
            backward: vec![0.0; 2 * m],
        }
    }

    /// What each side sends now.
    fn fill(&mut self, ends: &Ends<'_>) {
        let m = ends.offset.len();
        for a in 0..m {
            self.backward[a] = ends.x_l[a] - ends.offset[a];
            self.backward[m + a] = ends.xd_l[a];
            self.forward[a] = ends.master.x[a] + ends.offset[a];
        }
    }

    fn init(&mut self, ends: &Ends<'_>, channel: &mut Channel) {
        self.fill(ends);
        channel.backward.hold_until_first_arrival(&self.backward);
        channel.forward.hold_until_first_arrival(&self.forward);
    }

    /// Slaves get X_d = X_m(t - T_f) + offset, the master X_L(t - T_b) and
    /// Xdot_L(t - T_b).
    fn exchange(&mut self, ends: &Ends<'_>, channel: &mut Channel, out: &mut Exchange) {
        self.fill(ends);
        let t = ends.t_s;
        channel.backward.send(t, &self.backward);
        channel.forward.send(t, &self.forward);
        out.x_d.copy_from_slice(channel.forward.receive(t));
        let received = channel.backward.receive(t);
        let m = out.x_l_received.len();
        out.x_l_received.copy_from_slice(&received[..m]);
        out.xd_l_received.copy_from_slice(&received[m..2 * m]);
    }
}

/// The paper's coupling: positions both ways, the master under
/// synchronization control (eq. 21-22).
struct Synchronization {
    positions: PositionExchange,
    gains: MasterGains,
    rate_bound: f64,
    scratch: DVector<f64>,
}

impl Coupling for Synchronization {
    fn widths(&self, m: usize) -> (usize, usize) {
        (m, 2 * m)
    }

    fn init(&mut self, ends: &Ends<'_>, channel: &mut Channel) {
        self.positions.init(ends, channel);
    }

    fn exchange(&mut self, ends: &Ends<'_>, channel: &mut Channel, out: &mut Exchange) {
        self.positions.exchange(ends, channel, out);
    }

    fn master_force(&mut self, ends: &Ends<'_>, out: &mut Exchange) {
        let master = &ends.master;
        master_force_into(
            &self.gains,
            &MasterInput {
                inertia: master.inertia,
                coriolis: master.coriolis,
                gravity: master.gravity,
                x_m: master.x,
                xd_m: master.xd,
                x_l_delayed: &out.x_l_received,
                xd_l_delayed: &out.xd_l_received,
                rate_bound: self.rate_bound,
            },
            &mut out.master,
            &mut self.scratch,
        );
    }
}

/// P+d: positions both ways, P on the delayed error plus local damping.
struct PPlusD {
    positions: PositionExchange,
    k: DVector<f64>,
    b_m: DVector<f64>,
}

impl Coupling for PPlusD {
    fn widths(&self, m: usize) -> (usize, usize) {
        (m, 2 * m)
    }

    fn init(&mut self, ends: &Ends<'_>, channel: &mut Channel) {
        self.positions.init(ends, channel);
    }

    fn exchange(&mut self, ends: &Ends<'_>, channel: &mut Channel, out: &mut Exchange) {
        self.positions.exchange(ends, channel, out);
    }

    fn master_force(&mut self, ends: &Ends<'_>, out: &mut Exchange) {
        let master = &ends.master;
        let m = out.x_l_received.len();
        let o = &mut out.master;
        for v in [&mut o.force, &mut o.error, &mut o.sync_velocity] {
            ensure_len(v, m);
        }
        for a in 0..m {
            o.error[a] = master.x[a] - out.x_l_received[a];
            o.sync_velocity[a] = master.xd[a];
            o.force[a] = master.gravity[a] - self.k[a] * o.error[a] - self.b_m[a] * master.xd[a];
        }
    }
}
