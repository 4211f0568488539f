//! Waypoint trajectories: `[t, v1, v2, ...]` rows joined by smoothstep
//! segments (position and velocity continuous, zero velocity at waypoints).

/// A time-indexed vector path.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoints {
    times_s: Vec<f64>,
    values: Vec<Vec<f64>>,
}

/// Why rows are not a waypoint path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WaypointError {
    /// No row.
    #[error("needs at least one waypoint")]
    Empty,
    /// A row of the wrong length.
    #[error("waypoint {row} has {got} numbers; expected the time and {dim} values")]
    Length {
        /// Row index.
        row: usize,
        /// Numbers in it.
        got: usize,
        /// Values expected after the time.
        dim: usize,
    },
    /// A NaN or an infinity.
    #[error("waypoint {0} has a non-finite number")]
    NonFinite(usize),
    /// A time not after the one before.
    #[error("waypoint {row}: times must increase ({t} after {before})")]
    Time {
        /// Row index.
        row: usize,
        /// Its time, s.
        t: f64,
        /// The time before, s.
        before: f64,
    },
}

impl Waypoints {
    /// From rows `[t, v...]` with `dim` values each; times strictly increasing.
    pub fn new(rows: &[Vec<f64>], dim: usize) -> Result<Self, WaypointError> {
        if rows.is_empty() {
            return Err(WaypointError::Empty);
        }
        let mut times_s = Vec::with_capacity(rows.len());
        let mut values = Vec::with_capacity(rows.len());
        for (i, r) in rows.iter().enumerate() {
            if r.len() != dim + 1 {
                return Err(WaypointError::Length {
                    row: i,
                    got: r.len(),
                    dim,
                });
            }
            if !r.iter().all(|v| v.is_finite()) {
                return Err(WaypointError::NonFinite(i));
            }
            if i > 0 && r[0] <= times_s[i - 1] {
                return Err(WaypointError::Time {
                    row: i,
                    t: r[0],
                    before: times_s[i - 1],
                });
            }
            times_s.push(r[0]);
            values.push(r[1..].to_vec());
        }
        Ok(Self { times_s, values })
    }

    /// Values per waypoint.
    pub fn dim(&self) -> usize {
        self.values[0].len()
    }

    /// A constant path.
    pub fn hold(value: &[f64]) -> Self {
        Self {
            times_s: vec![0.0],
            values: vec![value.to_vec()],
        }
    }

    /// Position and velocity at `t` into `pos`, `vel`.
    pub fn sample(&self, t: f64, pos: &mut [f64], vel: &mut [f64]) {
        self.sample_with_acceleration(t, pos, vel, None);
    }

    /// Position, velocity and (if asked) acceleration at `t`; the
    /// acceleration of a smoothstep segment jumps at the waypoints.
    pub fn sample_with_acceleration(
        &self,
        t: f64,
        pos: &mut [f64],
        vel: &mut [f64],
        mut acc: Option<&mut [f64]>,
    ) {
        if let Some(a) = acc.as_deref_mut() {
            a.iter_mut().for_each(|x| *x = 0.0);
        }
        let n = self.times_s.len();
        let k = self.times_s.partition_point(|&ti| ti <= t);
        if k == 0 || k == n {
            let v = if k == 0 {
                &self.values[0]
            } else {
                &self.values[n - 1]
            };
            pos.copy_from_slice(v);
            vel.iter_mut().for_each(|x| *x = 0.0);
            return;
        }
        let (t0, t1) = (self.times_s[k - 1], self.times_s[k]);
        let u = (t - t0) / (t1 - t0);
        let s = u * u * (3.0 - 2.0 * u);
        let ds = 6.0 * u * (1.0 - u) / (t1 - t0);
        let dds = 6.0 * (1.0 - 2.0 * u) / ((t1 - t0) * (t1 - t0));
        for i in 0..pos.len() {
            let (a, b) = (self.values[k - 1][i], self.values[k][i]);
            pos[i] = a + (b - a) * s;
            vel[i] = (b - a) * ds;
            if let Some(acc) = acc.as_deref_mut() {
                acc[i] = (b - a) * dds;
            }
        }
    }
}
