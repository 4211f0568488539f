//! Control laws of one decoupled system, the locked (eq. 27) or the shape
//! system (eq. 28): M Xddot + C Xdot + G = T + F, tracking X_d.
//!
//! Three laws share the errors e = X - X_d, e' and the model terms:
//!
//! - **HOSMC** (eq. 29-40, `docs/controllers.md`). With the second-order
//!   surface s = e'' + 2 lambda e' + lambda^2 e and the reference
//!   acceleration a_r = X_d'' - 2 lambda e' - lambda^2 e (so s = Xddot -
//!   a_r), the rate law of [`super::hosmc`] is an exact time derivative
//!   plus a remainder, `Tdot = d/dt (M a_r + C Xdot + G - F) + C^T s - k
//!   sign(s)` (use Mdot = C + C^T). So T = M a_r + C Xdot + G - F + I with
//!   I' = C^T s - k sign(s): the same controller (the paper's eq. 64
//!   integrates its M term by parts the same way), without the third
//!   derivative of X_d, Cdot, Gdot or Fdot. The sign acts on I', so T is
//!   continuous. I(0) makes T(0) equal the model's gravity G (no jerk at
//!   the first step). `tests/suite/hosmc_runtime_form.rs` checks it
//!   against the integrated rate law. How I' is stepped from one control
//!   update to the next is [`HosmcDiscretization`]; the default, implicit,
//!   is the one that is smooth at a haptic rate.
//! - **SMC**: first-order sliding mode on s = e' + lambda e (eq. 24 with
//!   k = 2), T = M (X_d'' - lambda e') + C (X_d' - lambda e) + G - F - k sign(s):
//!   closed loop M s' + C s + k sign(s) = 0, the sign on the force itself
//!   (the chattering the higher order removes).
//! - **PD** (refs. 7, 10-12): T = G - kp e - kd e' - ki int e, no model of
//!   the inertia, no force feedforward.
//! - **P+d**: T = G - kp e - b Xdot, the damping on the system's own
//!   velocity: the slave side of the P+d teleoperation scheme.

use super::ensure_len;
use nalgebra::{DMatrix, DVector};

/// How HOSMC's switching rate I' = C^T s - k sign(s) is stepped over one
/// control period h.
///
/// - **Implicit** (the default): backward Euler of the set-valued sign
///   (Acary and Brogliato, "Implicit Euler numerical scheme and
///   chattering-free implementation of sliding mode systems", Systems &
///   Control Letters 59, 2010; with a disturbance estimate from the last
///   step as in Acary, Brogliato and Orlov, "Chattering-free digital
///   sliding-mode control with state observer and disturbance rejection",
///   IEEE TAC 57(5), 2012). Over the last period T held I_prev and the
///   reference acceleration a_r,prev; the measured s = Xddot - a_r,prev
///   gives the disturbance that period met, M s - I_prev. Assuming it
///   for the next period, the s it would reach solves
///   `M s+ + h k Sgn(s+) ∋ p`, `p = M s + h C^T s` (a strongly convex
///   problem, solved to rounding by coordinate descent), and
///   `I = I_prev - M (s - s+)`. While |p_j| <= h k_j, s+ = 0 and I
///   cancels the measured disturbance in one period; beyond, I moves at
///   the rate k as in continuous time. The width of that band,
///   h k / M in acceleration, follows from the period, the gain and the
///   model's inertia: nothing to tune per scene.
/// - **Explicit**: forward Euler, I += h (C^T s - k sign(s)). Fed an
///   estimated s, sign(s) flips at every period and T ripples by about
///   h k per period: a limit cycle of the discretization, not of the
///   continuous law.
/// - **BoundaryLayer**: forward Euler of I' = C^T s - k sat(s / width),
///   the classic smoothing: no exact sliding inside the layer, and the
///   width must be tuned to the noise of s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum HosmcDiscretization {
    /// Backward Euler with a one-period disturbance estimate.
    #[default]
    Implicit,
    /// Forward Euler of the sign.
    Explicit,
    /// Forward Euler of sat(s / width).
    BoundaryLayer {
        /// Width of the layer on s, m/s^2 (a width that is not positive is
        /// the sign itself).
        width_m_s2: f64,
    },
}

/// Which law, with its gains (diagonals as vectors).
#[derive(Debug, Clone, PartialEq)]
pub enum SubsystemLaw {
    /// Higher-order sliding mode: k in N/s (it acts on dT/dt).
    Hosmc {
        /// lambda, 1/s.
        lambda: DVector<f64>,
        /// k, N/s.
        k: DVector<f64>,
        /// How the switching rate is stepped.
        discretization: HosmcDiscretization,
    },
    /// First-order sliding mode: k in N.
    Smc {
        /// lambda, 1/s.
        lambda: DVector<f64>,
        /// k, N.
        k: DVector<f64>,
    },
    /// P+d: proportional on e plus damping on the system's own velocity
    /// (not on e'), plus model gravity: T = G - kp e - b Xdot (Nuño,
    /// Basañez, Ortega and Spong, IJRR 28(7), 2009).
    PPlusD {
        /// N/m.
        kp: DVector<f64>,
        /// N s/m.
        b: DVector<f64>,
    },
    /// PD (PID with `ki`) plus model gravity.
    Pd {
        /// N/m.
        kp: DVector<f64>,
        /// N s/m.
        kd: DVector<f64>,
        /// N/(m s); zeros for a PD.
        ki: DVector<f64>,
    },
}

/// The decoupled system and its errors at one instant (the controller's
/// model: M, C, G may be wrong; F is measured).
#[derive(Debug, Clone, Copy)]
pub struct SubsystemInput<'a> {
    /// M_L or M_S.
    pub inertia: &'a DMatrix<f64>,
    /// C_L or C_S.
    pub coriolis: &'a DMatrix<f64>,
    /// G_L or G_S.
    pub gravity: &'a DVector<f64>,
    /// F_L or F_S, measured.
    pub force: &'a DVector<f64>,
    /// Xdot.
    pub xd: &'a DVector<f64>,
    /// Xddot (estimated).
    pub xdd: &'a DVector<f64>,
    /// e = X - X_d.
    pub e: &'a DVector<f64>,
    /// e' = Xdot - X_d'.
    pub e_dot: &'a DVector<f64>,
    /// X_d'.
    pub desired_vel: &'a DVector<f64>,
    /// X_d''.
    pub desired_acc: &'a DVector<f64>,
}

/// A law with its state (the integral of HOSMC or of the PID).
#[derive(Debug, Clone, PartialEq)]
pub struct SubsystemController {
    /// The law.
    pub law: SubsystemLaw,
    integral: Option<DVector<f64>>,
    /// The sliding variable (or, for PD, e) of the last step.
    pub surface: DVector<f64>,
    /// T of the last step.
    output: DVector<f64>,
    /// The reference acceleration (HOSMC) or velocity (SMC).
    reference: DVector<f64>,
    /// The reference acceleration of SMC; for implicit HOSMC, a_r of the
    /// last period.
    reference_acc: DVector<f64>,
    /// Implicit HOSMC: the predicted s of the coming period, and the right
    /// side p of its inclusion.
    predicted: DVector<f64>,
    inclusion_rhs: DVector<f64>,
}

impl SubsystemController {
    /// A controller that has not run yet.
    pub fn new(law: SubsystemLaw) -> Self {
        Self {
            law,
            integral: None,
            surface: DVector::zeros(0),
            output: DVector::zeros(0),
            reference: DVector::zeros(0),
            reference_acc: DVector::zeros(0),
            predicted: DVector::zeros(0),
            inclusion_rhs: DVector::zeros(0),
        }
    }

    /// T at this instant; then advances the law's state by `dt_s`. The
    /// buffers are reused from step to step (no allocation once sized).
    pub fn force(&mut self, i: &SubsystemInput<'_>, dt_s: f64) -> &DVector<f64> {
        let n = i.e.len();
        for v in [
            &mut self.output,
            &mut self.surface,
            &mut self.reference,
            &mut self.reference_acc,
            &mut self.predicted,
            &mut self.inclusion_rhs,
        ] {
            ensure_len(v, n);
        }
        let t = &mut self.output;
        match &self.law {
            SubsystemLaw::Hosmc {
                lambda,
                k,
                discretization,
            } => {
                // a_r = X_d'' - 2 lambda e' - lambda^2 e; s = Xddot - a_r.
                let a_r = &mut self.reference;
                for r in 0..n {
                    a_r[r] = i.desired_acc[r]
                        - 2.0 * lambda[r] * i.e_dot[r]
                        - lambda[r] * lambda[r] * i.e[r];
                }
                let first = self.integral.is_none();
                let implicit = *discretization == HosmcDiscretization::Implicit;
                // The implicit law measures s over the period that ended:
                // against the reference then in effect.
                let a_r_measured = if implicit && !first {
                    &self.reference_acc
                } else {
                    &*a_r
                };
                for r in 0..n {
                    self.surface[r] = i.xdd[r] - a_r_measured[r];
                }
                // exact = M a_r + C Xdot + G - F.
                t.copy_from(i.gravity);
                *t -= i.force;
                t.gemv(1.0, i.inertia, a_r, 1.0);
                t.gemv(1.0, i.coriolis, i.xd, 1.0);
                // I(0) = G - exact, so T(0) = G.
                let integral = self.integral.get_or_insert_with(|| i.gravity - &*t);
                match *discretization {
                    HosmcDiscretization::Implicit => {
                        if !first {
                            // p = M s + h C^T s, then I = I_prev - M (s - s+).
                            let p = &mut self.inclusion_rhs;
                            p.gemv(1.0, i.inertia, &self.surface, 0.0);
                            p.gemv_tr(dt_s, i.coriolis, &self.surface, 1.0);
                            solve_sign_inclusion(i.inertia, p, dt_s, k, &mut self.predicted);
                            integral.gemv(-1.0, i.inertia, &self.surface, 1.0);
                            integral.gemv(1.0, i.inertia, &self.predicted, 1.0);
                        }
                        self.reference_acc.copy_from(a_r);
                        *t += &*integral;
                    }
                    HosmcDiscretization::Explicit | HosmcDiscretization::BoundaryLayer { .. } => {
                        *t += &*integral;
                        // I' = C^T s - k sign(s) (or sat(s / width)).
                        integral.gemv_tr(dt_s, i.coriolis, &self.surface, 1.0);
                        for r in 0..n {
                            let s = self.surface[r];
                            let switch = match *discretization {
                                HosmcDiscretization::BoundaryLayer { width_m_s2 }
                                    if width_m_s2 > 0.0 =>
                                {
                                    (s / width_m_s2).clamp(-1.0, 1.0)
                                }
                                _ => s.signum(),
                            };
                            integral[r] -= dt_s * k[r] * switch;
                        }
                    }
                }
            }
            SubsystemLaw::Smc { lambda, k } => {
                let (vel_r, acc_r) = (&mut self.reference, &mut self.reference_acc);
                for r in 0..n {
                    self.surface[r] = i.e_dot[r] + lambda[r] * i.e[r];
                    vel_r[r] = i.desired_vel[r] - lambda[r] * i.e[r];
                    acc_r[r] = i.desired_acc[r] - lambda[r] * i.e_dot[r];
                }
                t.copy_from(i.gravity);
                *t -= i.force;
                t.gemv(1.0, i.inertia, acc_r, 1.0);
                t.gemv(1.0, i.coriolis, vel_r, 1.0);
                for r in 0..n {
                    t[r] -= k[r] * self.surface[r].signum();
                }
            }
            SubsystemLaw::PPlusD { kp, b } => {
                for r in 0..n {
                    t[r] = i.gravity[r] - kp[r] * i.e[r] - b[r] * i.xd[r];
                }
                self.surface.copy_from(i.e);
            }
            SubsystemLaw::Pd { kp, kd, ki } => {
                let integral = self.integral.get_or_insert_with(|| DVector::zeros(n));
                for r in 0..n {
                    t[r] = i.gravity[r] - kp[r] * i.e[r] - kd[r] * i.e_dot[r] - ki[r] * integral[r];
                    integral[r] += i.e[r] * dt_s;
                }
                self.surface.copy_from(i.e);
            }
        }
        &self.output
    }
}

/// Solves `M s + h k Sgn(s) ∋ p` for s, with M symmetric positive
/// definite and every k_j non-negative: the minimiser of 1/2 s^T M s -
/// p^T s + h sum_j k_j |s_j|, by coordinate descent (each coordinate's
/// minimiser is a soft threshold; Gauss-Seidel converges for positive
/// definite M). Starts from `s`'s current value (the last period's
/// solution).
pub fn solve_sign_inclusion(
    m: &DMatrix<f64>,
    p: &DVector<f64>,
    h: f64,
    k: &DVector<f64>,
    s: &mut DVector<f64>,
) {
    // Gauss-Seidel contracts by about 1 - 1/cond(M) per sweep; warm
    // started from the last period it takes a few sweeps while sliding.
    const MAX_SWEEPS: usize = 1000;
    let n = p.len();
    let scale = p.amax().max(1e-300);
    for _ in 0..MAX_SWEEPS {
        let mut change = 0.0f64;
        for j in 0..n {
            let mut z = p[j];
            for l in 0..n {
                if l != j {
                    z -= m[(j, l)] * s[l];
                }
            }
            let tau = h * k[j];
            let shrunk = z.signum() * (z.abs() - tau).max(0.0);
            let new = shrunk / m[(j, j)];
            change = change.max(((new - s[j]) * m[(j, j)]).abs());
            s[j] = new;
        }
        if change <= 1e-13 * scale {
            break;
        }
    }
}
