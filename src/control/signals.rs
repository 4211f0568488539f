//! The loop's signal port: what a teleoperation controller publishes at
//! each control update (the paper's Fig. 2 signals). The simulation's
//! metrics (locked, shape and master errors, chattering, channel energy,
//! force tracking), the recording and the figures (Figs. 4-11) read it, so
//! any controller that publishes it gets them: the built-in kinds and a
//! researcher's alike. Vectors have a value per task axis (m of them);
//! the shape signals have m per adjacent slave pair, pairs one after the
//! other.

/// The loop's signals of the last control update.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoopSignals {
    /// X_m, the master's task position, m.
    pub x_m: Vec<f64>,
    /// X_L(t - T_b) as the master receives it (offset removed), m.
    pub x_l_received: Vec<f64>,
    /// Xdot_L(t - T_b) as the master receives it, m/s.
    pub xd_l_received: Vec<f64>,
    /// e_m = X_m - X_L(t - T_b), m (eq. 16).
    pub e_m: Vec<f64>,
    /// X_L, the locked system's position, m: sum_i Psi_i X_i (eq. 8), the
    /// slaves' positions weighed by their task inertias, or whatever a
    /// controller's own decomposition calls it (then say how in
    /// `locked_weights`).
    pub x_l: Vec<f64>,
    /// Xdot_L, m/s.
    pub xd_l: Vec<f64>,
    /// X_d, the locked system's desired position: X_m(t - T_f) plus the
    /// workspace offset, m.
    pub x_d: Vec<f64>,
    /// e_L = X_L - X_d, m.
    pub e_l: Vec<f64>,
    /// The locked law's sliding variable (its error for PD laws).
    pub s_l: Vec<f64>,
    /// F_L, the environment's force on the locked system (eq. 12: the sum
    /// of the slaves' measured pad forces), N.
    pub f_l: Vec<f64>,
    /// How X_L weighs each slave's position: Psi_i (eq. 8), one m x m
    /// block per slave in task order, row-major. The metrics measure the
    /// locked error on the true state through them when the sensors are
    /// not exact; empty: the slaves' plain mean (1/N each).
    pub locked_weights: Vec<f64>,
    /// X_S, the shape (X_1 - X_2, ...), m.
    pub x_s: Vec<f64>,
    /// X_S^d, its set point now, m.
    pub x_s_desired: Vec<f64>,
    /// e_S = X_S - X_S^d, m.
    pub e_s: Vec<f64>,
    /// The shape law's sliding variable (its error for PD laws).
    pub s_s: Vec<f64>,
    /// T_f(t), s.
    pub delay_forward_s: f64,
    /// T_b(t), s.
    pub delay_backward_s: f64,
    /// The energy the channel has put into the master and the locked
    /// system so far, J: the running integral of each side's control
    /// force (less its gravity compensation) times its velocity. Passive:
    /// never above zero. The controller integrates it (the built-in kinds
    /// do); one that leaves it at 0 reports no passivity measure.
    pub channel_energy_j: f64,
}

impl LoopSignals {
    /// Zeros for `m` task axes and `k` shape values.
    pub fn zeros(m: usize, k: usize) -> Self {
        let z = |n| vec![0.0; n];
        Self {
            x_m: z(m),
            x_l_received: z(m),
            xd_l_received: z(m),
            e_m: z(m),
            x_l: z(m),
            xd_l: z(m),
            x_d: z(m),
            e_l: z(m),
            s_l: z(m),
            f_l: z(m),
            locked_weights: Vec::new(),
            x_s: z(k),
            x_s_desired: z(k),
            e_s: z(k),
            s_s: z(k),
            delay_forward_s: 0.0,
            delay_backward_s: 0.0,
            channel_energy_j: 0.0,
        }
    }

    /// Task axes.
    pub fn task_dim(&self) -> usize {
        self.x_m.len()
    }
}
