//! A joint's motion estimated from its encoder by a Kalman filter on the
//! controller's model. Per joint the state is the position q, the velocity
//! v and an acceleration disturbance d (what the model's acceleration
//! misses: its mass error, unmeasured contacts):
//!
//! ```text
//! q+ = q + h v + h^2/2 (a + d),  v+ = v + h (a + d),  d+ = d + w
//! y  = q + e
//! ```
//!
//! with `a` the model's acceleration under the applied torque, `w` a white
//! disturbance rate and `e` the encoder's error (variance step^2/12 plus
//! its noise's). The gains are the steady-state Kalman gains of that
//! chain, from the declared encoder and the disturbance-rate intensity
//! [`DISTURBANCE_JERK`]: a coarser encoder gets a slower filter, nothing
//! is tuned per scene.

use super::EncoderModel;

/// The disturbance d's rate, as the spectral density of a white jerk,
/// (rad/s^3)^2 / Hz (or (m/s^3)^2 / Hz): how fast what the model misses
/// may change. With it a 20-bit encoder read at 1 kHz gets a filter whose
/// poles sit at about 10, 10 and 20 Hz, a 16-bit one at 4, 4 and 8 Hz,
/// a 24-bit one at 25, 25 and 49 Hz.
pub const DISTURBANCE_JERK: f64 = 0.01;

/// The steady-state gains of one joint's filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverGains {
    /// On the position, the velocity and the disturbance, per unit of
    /// innovation (y - q_predicted).
    pub k: [f64; 3],
}

impl ObserverGains {
    /// The steady-state Kalman gains for `encoder` read every `h` s.
    pub fn for_encoder(encoder: &EncoderModel, h: f64) -> Self {
        // A continuous encoder still rounds at the last bit of a double:
        // the filter then follows the reading within a sample.
        let r = encoder.error_variance().max(1e-24);
        Self::steady_state(r, DISTURBANCE_JERK, h)
    }

    /// The gains for measurement variance `r` and disturbance-rate
    /// density `q` at step `h`: the discrete Riccati recursion iterated to
    /// its fixed point.
    pub fn steady_state(r: f64, q: f64, h: f64) -> Self {
        let a = [[1.0, h, 0.5 * h * h], [0.0, 1.0, h], [0.0, 0.0, 1.0]];
        // The disturbance's white rate integrated over a step:
        // Q = q * int_0^h g(s) g(s)^T ds with g(s) = [s^2/2, s, 1].
        let qm = {
            let (h2, h3, h4, h5) = (h * h, h * h * h, h.powi(4), h.powi(5));
            [
                [h5 / 20.0, h4 / 8.0, h3 / 6.0],
                [h4 / 8.0, h3 / 3.0, h2 / 2.0],
                [h3 / 6.0, h2 / 2.0, h],
            ]
            .map(|row| row.map(|x| x * q))
        };
        let mut p = [[0.0f64; 3]; 3];
        for (i, row) in p.iter_mut().enumerate() {
            row[i] = r.max(1e-30) * 1e6;
        }
        let mut k = [0.0; 3];
        for _ in 0..100_000 {
            // Predict: P = A P A^T + Q.
            let mut ap = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    ap[i][j] = (0..3).map(|l| a[i][l] * p[l][j]).sum();
                }
            }
            let mut pp = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    pp[i][j] = (0..3).map(|l| ap[i][l] * a[j][l]).sum::<f64>() + qm[i][j];
                }
            }
            // Correct: K = P H^T / (H P H^T + r), P = (I - K H) P.
            let s = pp[0][0] + r;
            let new_k = [pp[0][0] / s, pp[1][0] / s, pp[2][0] / s];
            for i in 0..3 {
                for j in 0..3 {
                    p[i][j] = pp[i][j] - new_k[i] * pp[0][j];
                }
            }
            let change = (0..3)
                .map(|i| ((new_k[i] - k[i]) / new_k[i].abs().max(1e-300)).abs())
                .fold(0.0, f64::max);
            k = new_k;
            if change < 1e-12 {
                break;
            }
        }
        Self { k }
    }
}

/// One joint's filter.
#[derive(Debug, Clone, PartialEq)]
pub struct JointObserver {
    gains: ObserverGains,
    h: f64,
    q: f64,
    v: f64,
    d: f64,
}

impl JointObserver {
    /// A filter of `gains` updated every `h` s.
    pub fn new(gains: ObserverGains, h: f64) -> Self {
        Self {
            gains,
            h,
            q: 0.0,
            v: 0.0,
            d: 0.0,
        }
    }

    /// The step, s.
    pub fn dt_s(&self) -> f64 {
        self.h
    }

    /// Predicts over one step under the model's acceleration `a` and
    /// corrects with the reading `y`; `first` starts it at rest on `y`.
    pub fn update(&mut self, y: f64, a: f64, first: bool) {
        if first {
            (self.q, self.v, self.d) = (y, 0.0, 0.0);
            return;
        }
        let h = self.h;
        let acc = a + self.d;
        let q = self.q + h * self.v + 0.5 * h * h * acc;
        let v = self.v + h * acc;
        let innovation = y - q;
        let k = self.gains.k;
        self.q = q + k[0] * innovation;
        self.v = v + k[1] * innovation;
        self.d += k[2] * innovation;
    }

    /// The position estimate.
    pub fn position(&self) -> f64 {
        self.q
    }

    /// The velocity estimate.
    pub fn velocity(&self) -> f64 {
        self.v
    }

    /// The acceleration disturbance estimate.
    pub fn disturbance(&self) -> f64 {
        self.d
    }
}
