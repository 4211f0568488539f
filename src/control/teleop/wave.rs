//! Wave variables (Niemeyer and Slotine 1991) with the sqrt(1 - dT/dt)
//! gain of Lozano, Chopra and Spong (2002) for a time-varying delay: the
//! master sends u_m = sqrt(2b) Xdot_m + v_m and feels F_m = b Xdot_m +
//! sqrt(2b) v_m; the slave side turns the received u_s into the command
//! Xdot_sd against its local PD force F_s and returns v_s = sqrt(2/b) F_s -
//! u_s. Each received wave is scaled by sqrt(1 - dT/dt), so the channel
//! stores what it does not deliver. The locked system is driven by F_s.

use super::coupling::{Coupling, Ends, Exchange};
use crate::channel::Channel;
use crate::control::ensure_len;
use nalgebra::DVector;

/// The wave scheme's settings.
#[derive(Debug, Clone)]
pub struct WaveParams {
    /// b, the wave impedance, N s/m.
    pub b: DVector<f64>,
    /// The slave side's PD on the wave command, N/m.
    pub k_s: DVector<f64>,
    /// Its damping, N s/m.
    pub b_s: DVector<f64>,
    /// Scale received waves by sqrt(1 - dT/dt).
    pub rate_gain: bool,
}

/// The wave scheme's state and buffers.
pub(super) struct Wave {
    p: WaveParams,
    /// X_sd, the slave side's integrated command, m (starts at X_L(0)).
    x_sd: Vec<f64>,
    xd_sd: Vec<f64>,
    u_m: Vec<f64>,
    /// v_s, then X_L - offset (for the master's error and display).
    sent_back: Vec<f64>,
    zeros: Vec<f64>,
}

impl Wave {
    pub(super) fn new(p: WaveParams, m: usize) -> Self {
        Self {
            p,
            x_sd: vec![0.0; m],
            xd_sd: vec![0.0; m],
            u_m: vec![0.0; m],
            sent_back: vec![0.0; 2 * m],
            zeros: vec![0.0; m],
        }
    }

    fn gain(&self, rate: f64) -> f64 {
        if self.p.rate_gain {
            (1.0 - rate).max(0.0).sqrt()
        } else {
            1.0
        }
    }
}

impl Coupling for Wave {
    fn widths(&self, m: usize) -> (usize, usize) {
        (m, 2 * m)
    }

    fn init(&mut self, ends: &Ends<'_>, channel: &mut Channel) {
        // At rest no wave travels; X_sd starts at the grasp.
        let m = self.x_sd.len();
        for a in 0..m {
            self.x_sd[a] = ends.x_l[a];
            self.sent_back[a] = 0.0;
            self.sent_back[m + a] = ends.x_l[a] - ends.offset[a];
        }
        channel.backward.hold_until_first_arrival(&self.sent_back);
        channel.forward.hold_until_first_arrival(&self.zeros);
    }

    fn exchange(&mut self, ends: &Ends<'_>, channel: &mut Channel, out: &mut Exchange) {
        let (t_s, m) = (ends.t_s, self.x_sd.len());
        let master = &ends.master;
        let g_b = self.gain(channel.backward.model().rate_at(t_s));
        let received = channel.backward.receive(t_s);
        out.x_l_received.copy_from_slice(&received[m..2 * m]);
        let o = &mut out.master;
        for v in [&mut o.force, &mut o.error, &mut o.sync_velocity] {
            ensure_len(v, m);
        }
        let p = &self.p;
        for a in 0..m {
            let (b, r) = (p.b[a], (2.0 * p.b[a]).sqrt());
            let v_m = g_b * received[a];
            self.u_m[a] = r * master.xd[a] + v_m;
            // The network pushes the master with -F_m.
            o.force[a] = master.gravity[a] - (b * master.xd[a] + r * v_m);
            o.error[a] = master.x[a] - out.x_l_received[a];
            o.sync_velocity[a] = master.xd[a];
        }
        channel.forward.send(t_s, &self.u_m);
        let g_f = self.gain(channel.forward.model().rate_at(t_s));
        let u_s = channel.forward.receive(t_s);
        for a in 0..m {
            let (b, r) = (p.b[a], (2.0 * p.b[a]).sqrt());
            let u = g_f * u_s[a];
            // F_s = B_s (Xdot_sd - Xdot_L) + K_s (X_sd - X_L) with
            // Xdot_sd = (sqrt(2b) u - F_s) / b, solved for F_s.
            let f = (p.b_s[a] * (r * u / b - ends.xd_l[a])
                + p.k_s[a] * (self.x_sd[a] - ends.x_l[a]))
                * b
                / (b + p.b_s[a]);
            out.locked_force[a] = f;
            self.xd_sd[a] = (r * u - f) / b;
            self.sent_back[a] = (2.0 / b).sqrt() * f - u;
            self.sent_back[m + a] = ends.x_l[a] - ends.offset[a];
        }
        channel.backward.send(t_s, &self.sent_back);
        // The slaves track X_sd; it moves with the command after.
        out.x_d.copy_from_slice(&self.x_sd);
        for a in 0..m {
            self.x_sd[a] += self.xd_sd[a] * ends.dt_s;
        }
        out.xd_l_received.copy_from_slice(&self.zeros);
    }

    fn master_force(&mut self, _: &Ends<'_>, _: &mut Exchange) {
        // Computed with the waves.
    }

    fn drives_locked(&self) -> bool {
        true
    }
}
