//! The sensing stage between the plant and every controller: what a robot
//! measures of itself. Joint encoders quantize the position (and may add
//! noise); the velocity is estimated from the encoders ([`velocity`],
//! [`observer`]) unless a tachometer is declared; the pad's force sensor
//! has a bandwidth, noise, a bias, a step and a range ([`force`]); what
//! the controller reads at an update was measured `latency_periods`
//! control periods before. The metrics stay on the true state.
//!
//! A robot's sensors are compiled from the scene ([`spec`]) into a
//! constant [`SensorModel`]; a run's [`RobotSensors`] carry the state (the
//! filters, the delay ring, the noise streams, seeded from `sim.seed`).
//! `ideal` sensing is no stage at all: the controller reads the plant.

pub mod force;
pub mod observer;
pub mod spec;
pub mod velocity;

pub use spec::{ActuatorsSpec, SensorsProfile, SensorsSpec, VelocityEstimator};

use crate::model::task_space::{cholesky_in_place, cholesky_solve_in_place};
use crate::model::{JointKind, RobotData, RobotModel};
use force::{ForceSensor, ForceSensorModel};
use nalgebra::DMatrix;
use observer::{JointObserver, ObserverGains};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use velocity::PositionDifferentiator;

/// The most control periods of sensing latency a scene may declare.
pub const MAX_LATENCY_PERIODS: usize = 100;

/// One joint's encoder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderModel {
    /// The step, rad or m (0: continuous).
    pub step: f64,
    /// White noise, 1 sigma, rad or m.
    pub noise: f64,
}

impl EncoderModel {
    /// The reading of a true position `q` with noise `n` (N(0, 1) draw):
    /// the nearest count (mid-tread).
    pub fn read(&self, q: f64, n: f64) -> f64 {
        quantize(q + self.noise * n, self.step)
    }

    /// The variance of the reading's error: the noise's plus the uniform
    /// quantization error's, step^2 / 12.
    pub fn error_variance(&self) -> f64 {
        self.noise * self.noise + self.step * self.step / 12.0
    }
}

/// A robot's sensors, compiled: constant over a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorModel {
    /// The profile the settings started from.
    pub profile: SensorsProfile,
    /// One encoder per joint, chain order.
    pub encoders: Vec<EncoderModel>,
    /// The velocity estimate.
    pub velocity: VelocityEstimator,
    /// White noise on an exact velocity, 1 sigma.
    pub velocity_noise: f64,
    /// `lowpass`: the cutoff, Hz.
    pub velocity_cutoff_hz: f64,
    /// `levant`: the Lipschitz constant, per s^3.
    pub velocity_lipschitz: f64,
    /// The pad's force sensor.
    pub force: ForceSensorModel,
    /// Control periods between a measurement and the update that reads it.
    pub latency_periods: usize,
}

impl SensorModel {
    /// The plant's exact state, for `n` joints.
    pub fn ideal(n: usize) -> Self {
        Self {
            profile: SensorsProfile::Ideal,
            encoders: vec![
                EncoderModel {
                    step: 0.0,
                    noise: 0.0
                };
                n
            ],
            velocity: VelocityEstimator::Exact,
            velocity_noise: 0.0,
            velocity_cutoff_hz: velocity::DEFAULT_CUTOFF_HZ,
            velocity_lipschitz: velocity::DEFAULT_LIPSCHITZ,
            force: ForceSensorModel::ideal(),
            latency_periods: 0,
        }
    }

    /// Whether it measures exactly what the plant holds (no stage).
    pub fn is_ideal(&self) -> bool {
        self.encoders
            .iter()
            .all(|e| e.step == 0.0 && e.noise == 0.0)
            && self.velocity == VelocityEstimator::Exact
            && self.velocity_noise == 0.0
            && self.force.is_ideal()
            && self.latency_periods == 0
    }
}

/// A robot's true state at an update and what it measures of it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Reading {
    /// Joint positions, rad or m.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// The pad force on the task axes, N.
    pub force: Vec<f64>,
}

impl Reading {
    /// Zeros for `n` joints and `m` task axes.
    pub fn zeros(n: usize, m: usize) -> Self {
        Self {
            q: vec![0.0; n],
            qd: vec![0.0; n],
            force: vec![0.0; m],
        }
    }
}

/// The estimate of a joint's motion.
enum Estimator {
    Exact,
    Differentiate(Vec<PositionDifferentiator>),
    Observer(Vec<JointObserver>),
}

/// A robot's sensors in a run: the state of every filter and stream.
pub struct RobotSensors {
    model: SensorModel,
    rng: ChaCha8Rng,
    /// Readings of the last `latency + 1` updates, the newest at `head`
    /// (a ring: no allocation once made).
    ring: Vec<Reading>,
    head: usize,
    estimator: Estimator,
    force: ForceSensor,
    /// The torque the actuators applied over each of the last
    /// `latency + 1` periods, the newest first (the observer's prediction
    /// from the measurement's time to now).
    torques: Vec<Vec<f64>>,
    /// The model's dynamics at the last estimate.
    dynamics: ModelDynamics,
    /// The Jacobian row of each task axis (where the pad force acts).
    rows: Vec<usize>,
    /// Work: accelerations, and the estimate carried to now.
    accel: Vec<f64>,
    q_now: Vec<f64>,
    qd_now: Vec<f64>,
    /// The acceleration estimate at the last update (observer only).
    qdd_now: Vec<f64>,
    started: bool,
}

impl RobotSensors {
    /// The sensors of `model` on a robot of `n` joints and the task axes
    /// of Jacobian rows `rows` (0 to 2 are forces, 3 to 5 torques),
    /// updated every `dt_s`, their noise from `seed`.
    pub fn new(model: &SensorModel, n: usize, rows: &[usize], dt_s: f64, seed: u64) -> Self {
        let linear_axes: Vec<bool> = rows.iter().map(|&r| r < 3).collect();
        let estimator = match model.velocity {
            VelocityEstimator::Exact => Estimator::Exact,
            VelocityEstimator::Difference
            | VelocityEstimator::Lowpass
            | VelocityEstimator::Levant => Estimator::Differentiate(
                (0..n)
                    .map(|_| PositionDifferentiator::new(model, dt_s))
                    .collect(),
            ),
            VelocityEstimator::Observer => Estimator::Observer(
                model
                    .encoders
                    .iter()
                    .map(|e| JointObserver::new(ObserverGains::for_encoder(e, dt_s), dt_s))
                    .collect(),
            ),
        };
        let l = model.latency_periods;
        let m = linear_axes.len();
        Self {
            model: model.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            ring: (0..=l).map(|_| Reading::zeros(n, m)).collect(),
            head: 0,
            estimator,
            force: ForceSensor::new(&model.force, &linear_axes, dt_s),
            torques: (0..=l).map(|_| vec![0.0; n]).collect(),
            dynamics: ModelDynamics::new(n),
            rows: rows.to_vec(),
            accel: vec![0.0; n],
            q_now: vec![0.0; n],
            qd_now: vec![0.0; n],
            qdd_now: vec![0.0; n],
            started: false,
        }
    }

    /// The sensor model.
    pub fn model(&self) -> &SensorModel {
        &self.model
    }

    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    /// One update: the robot's true state `truth` and the torque the
    /// actuators applied over the period that ended (`applied`) give what
    /// the controller reads, into `out`. `kernels` are the controller
    /// model's kernels at the last update's estimate (the observer's
    /// prediction: M, C qd + g, J).
    pub fn measure(
        &mut self,
        truth: &Reading,
        applied: &[f64],
        kernels: &RobotData,
        out: &mut Reading,
    ) {
        let l = self.model.latency_periods;
        let len = self.ring.len();
        self.head = (self.head + 1) % len;
        let n = truth.q.len();
        for j in 0..n {
            let noise = if self.model.encoders[j].noise > 0.0 {
                self.normal()
            } else {
                0.0
            };
            let q = self.model.encoders[j].read(truth.q[j], noise);
            let vn = if self.model.velocity_noise > 0.0 {
                self.normal()
            } else {
                0.0
            };
            let qd = truth.qd[j] + self.model.velocity_noise * vn;
            let r = &mut self.ring[self.head];
            r.q[j] = q;
            r.qd[j] = qd;
        }
        let (force, rng) = (&mut self.force, &mut self.rng);
        force.sample(&truth.force, rng, &mut self.ring[self.head].force);
        if !self.started {
            // Before the first update the sensors held this reading.
            let first = self.ring[self.head].clone();
            for r in self.ring.iter_mut() {
                r.clone_from(&first);
            }
        }
        self.torques.rotate_right(1);
        self.torques[0].copy_from_slice(applied);
        // The reading taken `l` updates ago.
        let old = &self.ring[(self.head + len - l) % len];
        out.force.copy_from_slice(&old.force);
        match &mut self.estimator {
            Estimator::Exact => {
                out.q.copy_from_slice(&old.q);
                out.qd.copy_from_slice(&old.qd);
            }
            Estimator::Differentiate(d) => {
                for j in 0..n {
                    out.q[j] = old.q[j];
                    out.qd[j] = d[j].update(old.q[j]);
                }
            }
            Estimator::Observer(obs) => {
                // The filter runs at the measurement's time under the
                // torque applied before it, then its estimate is carried
                // to now with the torques applied since.
                let dyn_ok = self.dynamics.factor(kernels, &self.rows, &old.force);
                let h = obs.first().map_or(0.0, JointObserver::dt_s);
                self.dynamics
                    .solve(dyn_ok, &self.torques[l], &mut self.accel);
                for j in 0..n {
                    obs[j].update(old.q[j], self.accel[j], !self.started);
                    self.q_now[j] = obs[j].position();
                    self.qd_now[j] = obs[j].velocity();
                    self.qdd_now[j] = self.accel[j] + obs[j].disturbance();
                }
                for k in (0..l).rev() {
                    self.dynamics
                        .solve(dyn_ok, &self.torques[k], &mut self.accel);
                    for j in 0..n {
                        let a = self.accel[j] + obs[j].disturbance();
                        self.q_now[j] += h * self.qd_now[j] + 0.5 * h * h * a;
                        self.qd_now[j] += h * a;
                        self.qdd_now[j] = a;
                    }
                }
                out.q.copy_from_slice(&self.q_now);
                out.qd.copy_from_slice(&self.qd_now);
            }
        }
        self.started = true;
    }

    /// The joint accelerations the observer estimates now (the model's
    /// under the last applied torque, plus the disturbance), when the
    /// velocity comes from the observer.
    pub fn acceleration(&self) -> Option<&[f64]> {
        match &self.estimator {
            Estimator::Observer(_) => Some(&self.qdd_now),
            _ => None,
        }
    }
}

/// The controller model's joint dynamics at the last estimate, factored
/// once per update: a = M^-1 (tau - (C qd + g) + J_v^T F), by the model's
/// in-place Cholesky (no allocation after the first).
struct ModelDynamics {
    /// The Cholesky factor of M.
    chol: DMatrix<f64>,
    /// -(C qd + g) + J_v^T F.
    offset: Vec<f64>,
    /// The right-hand side, then the acceleration.
    rhs: DMatrix<f64>,
}

impl ModelDynamics {
    fn new(n: usize) -> Self {
        Self {
            chol: DMatrix::zeros(n, n),
            offset: vec![0.0; n],
            rhs: DMatrix::zeros(n, 1),
        }
    }

    /// Factors M of `kernels`, with the pad force `force_n` on the task
    /// axes whose Jacobian rows are `rows` (the linear ones, 0 to 2, carry
    /// it); false when M is not positive definite (then the model's
    /// acceleration is taken as zero).
    fn factor(&mut self, kernels: &RobotData, rows: &[usize], force_n: &[f64]) -> bool {
        let n = self.offset.len();
        if kernels.mass_matrix.shape() != (n, n) {
            return false;
        }
        for i in 0..n {
            self.offset[i] = -kernels.bias[i];
            for (&row, f) in rows.iter().zip(force_n) {
                if row < 3 {
                    self.offset[i] += kernels.jacobian[(row, i)] * f;
                }
            }
        }
        self.chol.copy_from(&kernels.mass_matrix);
        cholesky_in_place(&mut self.chol)
    }

    /// The acceleration under `tau`, into `out`.
    fn solve(&mut self, ok: bool, tau: &[f64], out: &mut [f64]) {
        if !ok {
            out.iter_mut().for_each(|a| *a = 0.0);
            return;
        }
        for (r, (t, o)) in self.rhs.iter_mut().zip(tau.iter().zip(&self.offset)) {
            *r = t + o;
        }
        cholesky_solve_in_place(&self.chol, &mut self.rhs);
        out.copy_from_slice(self.rhs.as_slice());
    }
}

/// The factor per sample of a first-order low-pass of cutoff `hz` sampled
/// every `h` s: y += factor (x - y); 1 (no filter) for `hz` = 0.
pub fn lowpass_factor(hz: f64, h: f64) -> f64 {
    if hz > 0.0 {
        1.0 - (-2.0 * std::f64::consts::PI * hz * h).exp()
    } else {
        1.0
    }
}

/// `x` rounded to the nearest multiple of `step` (mid-tread); `x` itself
/// for `step` = 0.
pub fn quantize(x: f64, step: f64) -> f64 {
    if step > 0.0 {
        (x / step).round() * step
    } else {
        x
    }
}

/// The encoders of a robot for a declared step of each kind: revolute
/// joints get `revolute_step` rad, prismatic `prismatic_step` m; with a
/// tip resolution, every joint's step is that distance at the end
/// effector at q0 (`lever_m[i]` = |J_v column i(q0)|, m per rad or m per
/// m).
pub fn encoders(
    model: &RobotModel,
    revolute_step: f64,
    prismatic_step: f64,
    tip_resolution_m: Option<f64>,
    lever_m: &[f64],
    noise: f64,
) -> Vec<EncoderModel> {
    model
        .joints
        .iter()
        .zip(lever_m)
        .map(|(j, &lever)| EncoderModel {
            step: match (tip_resolution_m, j.kind) {
                (Some(tip), _) if lever > 1e-9 => tip / lever,
                (Some(tip), JointKind::Prismatic) => tip,
                (Some(_), JointKind::Revolute) => revolute_step,
                (None, JointKind::Revolute) => revolute_step,
                (None, JointKind::Prismatic) => prismatic_step,
            },
            noise,
        })
        .collect()
}
