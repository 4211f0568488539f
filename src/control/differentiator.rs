//! Levant's robust exact differentiator of arbitrary order (Levant 2003,
//! "Higher-order sliding modes, differentiation and output-feedback
//! control", Int. J. Control 76(9-10)): the classic companion of
//! higher-order sliding mode control, giving f, f', ..., f^(n) of a sampled
//! signal whose n-th derivative is L-Lipschitz, exactly in finite time
//! without noise and with errors of order L^(i/(n+1)) eps^((n+1-i)/(n+1))
//! under noise of size eps.
//!
//! ```text
//! z0' = v0,  v0 = -l0 L^(1/(n+1)) |z0 - f|^(n/(n+1)) sign(z0 - f) + z1
//! zi' = vi,  vi = -li L^(1/(n+1-i)) |zi - v(i-1)|^((n-i)/(n+1-i)) sign(zi - v(i-1)) + z(i+1)
//! zn' = -ln L sign(zn - v(n-1))
//! ```
//!
//! with Levant's gains (..., 8, 5, 3, 2, 1.5, 1.1 from the top order down).
//!
//! Two discretizations ([`DifferentiatorDiscretization`]):
//!
//! - **explicit** Euler at the sample step, any order. Its top row jumps by
//!   1.1 L h every sample, so at h = 1 ms and L = 10^4 the derivative
//!   estimate chatters by about 11 units whatever the signal: numerical
//!   chattering, not noise in the signal.
//! - **implicit** (backward) Euler of the non-recursive form, any order
//!   (Mojallizadeh, Brogliato and Acary, "Time-discretizations of
//!   differentiators: design of implicit algorithms and comparative
//!   analysis", Int. J. Robust Nonlinear Control 31(16), 2021; Brogliato
//!   and Polyakov, "Digital implementation of sliding-mode control via the
//!   implicit method: a tutorial", same journal, 2021). The step solves
//!   one scalar inclusion for e = z0(k+1) - f(k+1). Inside a band of width
//!   h^(n+1) g_n around the prediction its solution is e = 0, and then z1,
//!   ..., zn are the backward differences of the samples (order 1: z1 =
//!   (f(k+1) - f(k)) / h), with no chattering at any step; outside it (a
//!   jump), the estimates move at the finite rates of the continuous
//!   differentiator. Its estimate at a sample uses that sample.

/// Newton iterations of the implicit step's root, at most.
const MAX_NEWTON: usize = 60;

/// Levant's gains, last (highest derivative) first.
const GAINS_FROM_TOP: [f64; 6] = [1.1, 1.5, 2.0, 3.0, 5.0, 8.0];

/// How the differentiator's ODE is stepped from sample to sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DifferentiatorDiscretization {
    /// Explicit (forward) Euler, any order.
    #[default]
    Explicit,
    /// Implicit (backward) Euler, any order.
    Implicit,
}

/// A differentiator of order `n` (1..=5) for one scalar signal.
#[derive(Debug, Clone, PartialEq)]
pub struct Differentiator {
    order: usize,
    discretization: DifferentiatorDiscretization,
    lipschitz: f64,
    /// l_i L^(1/(n+1-i)) and the exponent (n-i)/(n+1-i) of each row i < n,
    /// fixed by (n, L): computed once, not per sample.
    row_gain: Vec<f64>,
    row_power: Vec<f64>,
    /// The same gains in the non-recursive form, g_i of z_i' = -g_i
    /// |z0 - f|^((n-i)/(n+1)) sign(z0 - f) + z_(i+1), i = 0..=n (g_n = l_n L):
    /// g_i = l_i (g_(i-1) / L^(i/(n+1)))^((n-i)/(n+1-i)) L^((i+1)/(n+1)).
    implicit_gain: Vec<f64>,
    z: Vec<f64>,
    v: Vec<f64>,
    out: Vec<f64>,
    started: bool,
}

/// Why a differentiator cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DifferentiatorError {
    /// Orders 1 to 5 have gains.
    #[error("differentiator order must be 1..=5, got {0}")]
    Order(usize),
    /// The Lipschitz constant must be a positive number.
    #[error("differentiator Lipschitz constant must be > 0, got {0}")]
    Lipschitz(f64),
}

impl Differentiator {
    /// Order `n` (1..=5) for a signal whose n-th derivative has Lipschitz
    /// constant `lipschitz` (> 0).
    pub fn new(order: usize, lipschitz: f64) -> Result<Self, DifferentiatorError> {
        if !(1..=5).contains(&order) {
            return Err(DifferentiatorError::Order(order));
        }
        if !(lipschitz.is_finite() && lipschitz > 0.0) {
            return Err(DifferentiatorError::Lipschitz(lipschitz));
        }
        let n = order;
        Ok(Self {
            order,
            discretization: DifferentiatorDiscretization::Explicit,
            lipschitz,
            row_gain: (0..n)
                .map(|i| GAINS_FROM_TOP[n - i] * lipschitz.powf(1.0 / (n + 1 - i) as f64))
                .collect(),
            row_power: (0..n)
                .map(|i| (n - i) as f64 / (n + 1 - i) as f64)
                .collect(),
            implicit_gain: {
                // Dimensionless: lt_0 = l_0, lt_i = l_i lt_(i-1)^((n-i)/(n+1-i)).
                let mut lt = Vec::with_capacity(n + 1);
                for i in 0..=n {
                    let l = GAINS_FROM_TOP[n - i];
                    let prev: f64 = if i == 0 { 1.0 } else { lt[i - 1] };
                    let power = if i == 0 {
                        0.0
                    } else {
                        (n - i) as f64 / (n + 1 - i) as f64
                    };
                    lt.push(l * prev.powf(power));
                }
                lt.iter()
                    .enumerate()
                    .map(|(i, l)| l * lipschitz.powf((i + 1) as f64 / (n + 1) as f64))
                    .collect()
            },
            z: vec![0.0; order + 1],
            v: vec![0.0; order + 1],
            out: vec![0.0; order + 1],
            started: false,
        })
    }

    /// A differentiator of `order` with `discretization`.
    pub fn with_discretization(
        order: usize,
        lipschitz: f64,
        discretization: DifferentiatorDiscretization,
    ) -> Result<Self, DifferentiatorError> {
        let mut d = Self::new(order, lipschitz)?;
        d.discretization = discretization;
        Ok(d)
    }

    /// Feeds the sample `f` and returns the estimates [f, f', ..., f^(n)]
    /// at its time. Explicit: the estimates before `f` is taken in, after
    /// which the state advances `dt_s`; implicit: the state advanced `dt_s`
    /// from the last sample onto `f`. The first sample initialises z0
    /// (derivatives start at 0).
    pub fn update(&mut self, f: f64, dt_s: f64) -> &[f64] {
        if !self.started {
            self.started = true;
            self.z.iter_mut().for_each(|z| *z = 0.0);
            self.z[0] = f;
            if self.discretization == DifferentiatorDiscretization::Implicit {
                self.out.copy_from_slice(&self.z);
                return &self.out;
            }
        }
        if self.discretization == DifferentiatorDiscretization::Implicit {
            self.implicit_step(f, dt_s);
            return &self.out;
        }
        let n = self.order;
        let mut err = self.z[0] - f;
        for i in 0..n {
            let p = self.row_power[i];
            // sqrt for the 1/2 power of the last row: several times cheaper.
            let mag = if p == 0.5 {
                err.abs().sqrt()
            } else {
                err.abs().powf(p)
            };
            self.v[i] = -self.row_gain[i] * mag * err.signum() + self.z[i + 1];
            err = self.z[i + 1] - self.v[i];
        }
        self.v[n] = -GAINS_FROM_TOP[0] * self.lipschitz * err.signum();
        self.out.copy_from_slice(&self.z);
        for i in 0..=n {
            self.z[i] += dt_s * self.v[i];
        }
        &self.out
    }

    /// Backward Euler onto the sample `f` in the non-recursive form
    /// z_i' = -g_i |e|^((n-i)/(n+1)) sign(e) + z_(i+1), z_n' = -g_n Sgn(e),
    /// e = z0 - f: unrolled, e + sum_i h^(i+1) g_i |e|^((n-i)/(n+1)) sign(e)
    /// ∋ a, a = sum_j h^j z_j - f. Inside the band |a| <= h^(n+1) g_n,
    /// e = 0; outside, |e| = r^(n+1) with r the one positive root of an
    /// increasing polynomial (Newton from above, which converges
    /// monotonically on it).
    fn implicit_step(&mut self, f: f64, h: f64) {
        if h.is_nan() || h <= 0.0 {
            // No time passed: nothing to integrate (and the band is empty).
            return;
        }
        let n = self.order;
        let g = &self.implicit_gain;
        let mut a = -f;
        let mut hp = 1.0;
        for j in 0..=n {
            a += hp * self.z[j];
            hp *= h;
        }
        // hp = h^(n+1); c_n = h^(n+1) g_n is the band.
        let band = hp * g[n];
        let (e, sign) = if a.abs() <= band {
            (0.0, a / band)
        } else {
            // P(r) = r^(n+1) + sum_(i<n) c_i r^(n-i) + band - |a|.
            let target = a.abs() - band;
            let c: [f64; 6] = std::array::from_fn(|i| {
                if i < n {
                    h.powi(i as i32 + 1) * g[i]
                } else {
                    0.0
                }
            });
            let mut r = target.powf(1.0 / (n + 1) as f64);
            for _ in 0..MAX_NEWTON {
                let (mut p, mut dp) = (
                    r.powi(n as i32 + 1) - target,
                    (n + 1) as f64 * r.powi(n as i32),
                );
                for i in 0..n {
                    let k = (n - i) as i32;
                    p += c[i] * r.powi(k);
                    dp += c[i] * k as f64 * r.powi(k - 1);
                }
                let step = p / dp;
                if step.is_nan() || step <= 1e-15 * r {
                    break;
                }
                r -= step;
            }
            (a.signum() * r.powi(n as i32 + 1), a.signum())
        };
        let mag = e.abs();
        self.z[n] -= h * g[n] * sign;
        for i in (0..n).rev() {
            let pull = g[i] * mag.powf((n - i) as f64 / (n + 1) as f64) * e.signum();
            self.z[i] += h * (self.z[i + 1] - pull);
        }
        self.z[0] = f + e;
        self.out.copy_from_slice(&self.z);
    }

    /// The estimates returned by the last [`Differentiator::update`].
    pub fn estimates(&self) -> &[f64] {
        &self.out
    }
}
