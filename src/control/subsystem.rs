//! Control laws of one decoupled system, the locked (eq. 27) or the shape
//! system (eq. 28): M Xddot + C Xdot + G = T + F, tracking X_d.
//!
//! Three laws share the errors e = X - X_d, e' and the model terms:
//!
//! - **HOSMC** (eq. 29-40, DESIGN.md section 4). With the second-order
//!   surface s = e'' + 2 lambda e' + lambda^2 e and the reference
//!   acceleration a_r = X_d'' - 2 lambda e' - lambda^2 e (so s = Xddot -
//!   a_r), the rate law of [`super::hosmc`] is an exact time derivative
//!   plus a remainder, `Tdot = d/dt (M a_r + C Xdot + G - F) + C^T s - k
//!   sign(s)` (use Mdot = C + C^T). So T = M a_r + C Xdot + G - F + I with
//!   I' = C^T s - k sign(s): the same controller (the paper's eq. 64
//!   integrates its M term by parts the same way), without the third
//!   derivative of X_d, Cdot, Gdot or Fdot. The sign acts on I', so T is
//!   continuous. I(0) makes T(0) equal the model's gravity G (DESIGN.md: no
//!   jerk at the first step). `tests/hosmc_runtime_form.rs` checks it
//!   against the integrated rate law.
//! - **SMC**: first-order sliding mode on s = e' + lambda e (eq. 24 with
//!   k = 2), T = M (X_d'' - lambda e') + C (X_d' - lambda e) + G - F - k sign(s):
//!   closed loop M s' + C s + k sign(s) = 0, the sign on the force itself
//!   (the chattering the higher order removes).
//! - **PD** (refs. 7, 10-12): T = G - kp e - kd e' - ki int e, no model of
//!   the inertia, no force feedforward.

use nalgebra::{DMatrix, DVector};

/// Which law, with its gains (diagonals as vectors).
#[derive(Debug, Clone, PartialEq)]
pub enum SubsystemLaw {
    /// Higher-order sliding mode: k in N/s (it acts on dT/dt).
    Hosmc {
        /// lambda, 1/s.
        lambda: DVector<f64>,
        /// k, N/s.
        k: DVector<f64>,
    },
    /// First-order sliding mode: k in N.
    Smc {
        /// lambda, 1/s.
        lambda: DVector<f64>,
        /// k, N.
        k: DVector<f64>,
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
}

impl SubsystemController {
    /// A controller that has not run yet.
    pub fn new(law: SubsystemLaw) -> Self {
        Self {
            law,
            integral: None,
            surface: DVector::zeros(0),
        }
    }

    /// T at this instant; then advances the law's state by `dt_s`.
    pub fn force(&mut self, i: &SubsystemInput<'_>, dt_s: f64) -> DVector<f64> {
        match &self.law {
            SubsystemLaw::Hosmc { lambda, k } => {
                let lam2 = lambda.component_mul(lambda);
                let a_r =
                    i.desired_acc - (lambda * 2.0).component_mul(i.e_dot) - lam2.component_mul(i.e);
                let s = i.xdd - &a_r;
                let exact = i.inertia * &a_r + i.coriolis * i.xd + i.gravity - i.force;
                // I(0) = G - exact, so T(0) = G.
                let integral = self.integral.get_or_insert_with(|| i.gravity - &exact);
                let t = &exact + &*integral;
                let rate = i.coriolis.transpose() * &s - k.component_mul(&s.map(f64::signum));
                *integral += rate * dt_s;
                self.surface = s;
                t
            }
            SubsystemLaw::Smc { lambda, k } => {
                let s = i.e_dot + lambda.component_mul(i.e);
                let vel_r = i.desired_vel - lambda.component_mul(i.e);
                let acc_r = i.desired_acc - lambda.component_mul(i.e_dot);
                let t = i.inertia * acc_r + i.coriolis * vel_r + i.gravity
                    - i.force
                    - k.component_mul(&s.map(f64::signum));
                self.surface = s;
                t
            }
            SubsystemLaw::Pd { kp, kd, ki } => {
                let integral = self
                    .integral
                    .get_or_insert_with(|| DVector::zeros(i.e.len()));
                let t = i.gravity
                    - kp.component_mul(i.e)
                    - kd.component_mul(i.e_dot)
                    - ki.component_mul(integral);
                *integral += i.e * dt_s;
                self.surface = i.e.clone();
                t
            }
        }
    }
}
