//! Position-position coupling under the time-domain passivity approach
//! (Hannaford and Ryu 2002; Ryu, Artigas and Preusche 2010): each side
//! observes the energy its coupling force takes from its robot (input) and
//! gives to it (output), sends its input energy along with its position,
//! and lets its output exceed the other side's received input by at most a
//! threshold: beyond, a passivity controller (a variable damper)
//! dissipates the excess. The locked system is driven by the slave side's
//! coupling force.

use super::coupling::{Coupling, Ends, Exchange};
use crate::channel::Channel;
use crate::control::ensure_len;
use nalgebra::DVector;

/// The TDPA scheme's settings.
#[derive(Debug, Clone)]
pub struct TdpaParams {
    /// K, the coupling stiffness on both sides, N/m.
    pub k: DVector<f64>,
    /// Local damping of the master, N s/m.
    pub b_m: DVector<f64>,
    /// Local damping of the locked system, N s/m.
    pub b_l: DVector<f64>,
    /// Output energy allowed beyond the other side's input, J.
    pub threshold_j: f64,
}

/// One port's passivity observer and controller.
#[derive(Debug, Clone, Default)]
pub struct PassivityPort {
    /// Energy the coupling force has taken from the robot, J.
    pub input_j: f64,
    /// Energy it has given the robot, J.
    pub output_j: f64,
    /// Energy the passivity controller has dissipated, J.
    pub dissipated_j: f64,
    /// Updates at which it acted.
    pub active_updates: u64,
}

impl PassivityPort {
    /// Observes the power of the coupling force `force` on a robot moving
    /// at `velocity` over `dt_s` and, if the output would exceed
    /// `allowed_output_j`, damps the force so that it ends exactly there.
    pub fn observe_and_limit(
        &mut self,
        force: &mut [f64],
        velocity: &[f64],
        allowed_output_j: f64,
        dt_s: f64,
    ) {
        let power: f64 = force.iter().zip(velocity).map(|(f, v)| f * v).sum();
        if power > 0.0 {
            let room_j = (allowed_output_j - self.output_j).max(0.0);
            let v2: f64 = velocity.iter().map(|v| v * v).sum();
            if power * dt_s > room_j && v2 > 0.0 {
                // F' = F - alpha v with F' . v dt = room.
                let alpha = (power - room_j / dt_s) / v2;
                for (f, v) in force.iter_mut().zip(velocity) {
                    *f -= alpha * v;
                }
                self.dissipated_j += power * dt_s - room_j;
                self.active_updates += 1;
                self.output_j += room_j;
                return;
            }
            self.output_j += power * dt_s;
        } else {
            self.input_j -= power * dt_s;
        }
    }
}

/// The TDPA scheme's state and buffers.
pub(super) struct Tdpa {
    p: TdpaParams,
    master: PassivityPort,
    slave: PassivityPort,
    coupling_m: Vec<f64>,
    coupling_s: Vec<f64>,
    /// X_m + offset, then the master's input energy.
    sent_forward: Vec<f64>,
    /// X_L - offset, Xdot_L, then the slave's input energy.
    sent_back: Vec<f64>,
}

impl Tdpa {
    pub(super) fn new(p: TdpaParams, m: usize) -> Self {
        Self {
            p,
            master: PassivityPort::default(),
            slave: PassivityPort::default(),
            coupling_m: vec![0.0; m],
            coupling_s: vec![0.0; m],
            sent_forward: vec![0.0; m + 1],
            sent_back: vec![0.0; 2 * m + 1],
        }
    }
}

impl Coupling for Tdpa {
    fn widths(&self, m: usize) -> (usize, usize) {
        // Each side sends its input energy with its position.
        (m + 1, 2 * m + 1)
    }

    fn init(&mut self, ends: &Ends<'_>, channel: &mut Channel) {
        // Each side holds the other's initial position, and no energy.
        let m = self.coupling_m.len();
        for a in 0..m {
            self.sent_forward[a] = ends.master.x[a] + ends.offset[a];
            self.sent_back[a] = ends.x_l[a] - ends.offset[a];
            self.sent_back[m + a] = 0.0;
        }
        channel.forward.hold_until_first_arrival(&self.sent_forward);
        channel.backward.hold_until_first_arrival(&self.sent_back);
    }

    fn exchange(&mut self, ends: &Ends<'_>, channel: &mut Channel, out: &mut Exchange) {
        let (t_s, dt_s, m) = (ends.t_s, ends.dt_s, self.coupling_m.len());
        let (master, p) = (&ends.master, &self.p);
        let from_slave = channel.backward.receive(t_s);
        out.x_l_received.copy_from_slice(&from_slave[..m]);
        out.xd_l_received.copy_from_slice(&from_slave[m..2 * m]);
        let slave_input_j = from_slave[2 * m];
        let from_master = channel.forward.receive(t_s);
        out.x_d.copy_from_slice(&from_master[..m]);
        let master_input_j = from_master[m];
        let o = &mut out.master;
        for v in [&mut o.force, &mut o.error, &mut o.sync_velocity] {
            ensure_len(v, m);
        }
        for a in 0..m {
            o.error[a] = master.x[a] - out.x_l_received[a];
            o.sync_velocity[a] = master.xd[a];
            self.coupling_m[a] = -p.k[a] * o.error[a];
        }
        self.master.observe_and_limit(
            &mut self.coupling_m,
            master.xd,
            slave_input_j + p.threshold_j,
            dt_s,
        );
        for a in 0..m {
            o.force[a] = master.gravity[a] + self.coupling_m[a] - p.b_m[a] * master.xd[a];
        }
        for a in 0..m {
            self.coupling_s[a] = -p.k[a] * (ends.x_l[a] - out.x_d[a]);
        }
        self.slave.observe_and_limit(
            &mut self.coupling_s,
            ends.xd_l,
            master_input_j + p.threshold_j,
            dt_s,
        );
        for a in 0..m {
            out.locked_force[a] = self.coupling_s[a] - p.b_l[a] * ends.xd_l[a];
            self.sent_forward[a] = master.x[a] + ends.offset[a];
            self.sent_back[a] = ends.x_l[a] - ends.offset[a];
            self.sent_back[m + a] = ends.xd_l[a];
        }
        self.sent_forward[m] = self.master.input_j;
        self.sent_back[2 * m] = self.slave.input_j;
        channel.forward.send(t_s, &self.sent_forward);
        channel.backward.send(t_s, &self.sent_back);
    }

    fn master_force(&mut self, _: &Ends<'_>, _: &mut Exchange) {
        // Computed with the passivity controller.
    }

    fn drives_locked(&self) -> bool {
        true
    }
}
