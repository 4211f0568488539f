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
//! with Levant's gains (..., 8, 5, 3, 2, 1.5, 1.1 from the top order down),
//! integrated by explicit Euler at the sample step.

/// Levant's gains, last (highest derivative) first.
const GAINS_FROM_TOP: [f64; 6] = [1.1, 1.5, 2.0, 3.0, 5.0, 8.0];

/// A differentiator of order `n` (1..=5) for one scalar signal.
#[derive(Debug, Clone, PartialEq)]
pub struct Differentiator {
    order: usize,
    lipschitz: f64,
    /// l_i L^(1/(n+1-i)) and the exponent (n-i)/(n+1-i) of each row i < n,
    /// fixed by (n, L): computed once, not per sample.
    row_gain: Vec<f64>,
    row_power: Vec<f64>,
    z: Vec<f64>,
    v: Vec<f64>,
    out: Vec<f64>,
    started: bool,
}

impl Differentiator {
    /// Order `n` (1..=5) for a signal whose n-th derivative has Lipschitz
    /// constant `lipschitz` (> 0).
    pub fn new(order: usize, lipschitz: f64) -> Result<Self, String> {
        if !(1..=5).contains(&order) {
            return Err(format!("differentiator order must be 1..=5, got {order}"));
        }
        if !(lipschitz.is_finite() && lipschitz > 0.0) {
            return Err(format!(
                "differentiator Lipschitz constant must be > 0, got {lipschitz}"
            ));
        }
        let n = order;
        Ok(Self {
            order,
            lipschitz,
            row_gain: (0..n)
                .map(|i| GAINS_FROM_TOP[n - i] * lipschitz.powf(1.0 / (n + 1 - i) as f64))
                .collect(),
            row_power: (0..n)
                .map(|i| (n - i) as f64 / (n + 1 - i) as f64)
                .collect(),
            z: vec![0.0; order + 1],
            v: vec![0.0; order + 1],
            out: vec![0.0; order + 1],
            started: false,
        })
    }

    /// Feeds the sample `f` and returns the estimates [f, f', ..., f^(n)]
    /// at its time; the state then advances `dt_s` to the next sample. The
    /// first sample initialises z0 (derivatives start at 0).
    pub fn update(&mut self, f: f64, dt_s: f64) -> &[f64] {
        if !self.started {
            self.started = true;
            self.z.iter_mut().for_each(|z| *z = 0.0);
            self.z[0] = f;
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

    /// The estimates returned by the last [`Differentiator::update`].
    pub fn estimates(&self) -> &[f64] {
        &self.out
    }
}
