//! Inverse kinematics: joint positions that put the end effector at a world
//! position, optionally with one of its axes along a world direction (the
//! approach) and a second one turned towards another (the roll).
//!
//! Damped least squares (Levenberg–Marquardt) on the task rows, joint
//! limits kept with a margin by clamping every iterate, and, for redundant
//! arms, a null-space pull towards a preferred posture (the hint, else
//! mid-range). Several deterministic starts are tried; of those that reach
//! the target away from a singularity, the one closest to the preferred
//! posture wins, so the same inputs give the same `q`, bit for bit.

use super::{RobotModel, kinematics};
use nalgebra::{DMatrix, DVector, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What the end effector must reach, world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct IkTarget {
    /// End-effector origin, m.
    pub position_m: Vector3<f64>,
    /// The end-effector axis (its own frame) that must point along a
    /// world direction: (axis, direction), both non-zero.
    pub approach: Option<(Vector3<f64>, Vector3<f64>)>,
    /// A second end-effector axis (its own frame, perpendicular to the
    /// approach axis) turned towards a world direction: fixes the roll
    /// about the approach. Needs `approach`.
    pub up: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl IkTarget {
    /// A target at `position_m` whose end-effector axis `approach_axis`
    /// (`x`, `y`, `z`, or negated) points along `approach`, and whose next
    /// axis ([`roll_axis`]) turns towards `up`.
    pub fn toward(
        position_m: Vector3<f64>,
        approach: Option<Vector3<f64>>,
        approach_axis: &str,
        up: Option<Vector3<f64>>,
    ) -> Result<Self, IkError> {
        let axis = axis_by_name(approach_axis).ok_or_else(|| {
            IkError::Invalid(format!(
                "approach_axis '{approach_axis}' is not an axis; give x, y, z, -x, -y or -z"
            ))
        })?;
        Ok(Self {
            position_m,
            approach: approach.map(|d| (axis, d)),
            up: up.map(|u| (roll_axis(&axis), u)),
        })
    }
}

/// How the solver searches.
#[derive(Debug, Clone, PartialEq)]
pub struct IkOptions {
    /// The posture a redundant arm stays close to (default mid-range).
    pub q_hint: Option<Vec<f64>>,
    /// Distance kept from each joint limit, as a fraction of its range
    /// (at most 0.01 rad or m).
    pub limit_margin: f64,
    /// Position residual accepted, m.
    pub position_tol_m: f64,
    /// Orientation residual accepted, rad.
    pub angle_tol_rad: f64,
    /// The largest condition number of the task Jacobian at the solution.
    pub max_condition: f64,
    /// Iterations per start.
    pub max_iterations: usize,
    /// Starts tried (the hint, mid-range, then seeded random postures).
    pub starts: usize,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            q_hint: None,
            limit_margin: 0.02,
            position_tol_m: 1e-8,
            angle_tol_rad: 1e-7,
            max_condition: 1e4,
            max_iterations: 400,
            starts: 24,
        }
    }
}

/// A solution.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IkSolution {
    /// Joint positions, chain order, rad or m.
    pub q: Vec<f64>,
    /// Distance from the target position, m.
    pub position_residual_m: f64,
    /// Angle left between the approach axis and its direction (and the
    /// roll axis and its own), rad; 0 without an orientation target.
    pub angle_residual_rad: f64,
    /// Condition number of the task Jacobian at `q` (over its
    /// controllable directions).
    pub condition_number: f64,
    /// Which start found it (0: the hint or mid-range).
    pub start: usize,
    /// Iterations it took.
    pub iterations: usize,
}

/// Why no joint positions reach the target.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IkError {
    /// The best start still misses the target.
    #[error(
        "the target is out of reach: the closest posture misses it by {:.3} mm and {:.2} deg (q = [{}]); {fix}",
        position_residual_m * 1e3, angle_residual_rad.to_degrees(), rounded(q)
    )]
    Unreachable {
        /// The best miss, m.
        position_residual_m: f64,
        /// Its angle residual, rad.
        angle_residual_rad: f64,
        /// Its posture.
        q: Vec<f64>,
        /// What to change, from trying the target without its orientation
        /// parts and with other approach axes.
        fix: String,
    },
    /// The target is reached only at a singular posture.
    #[error(
        "the target is reached only at a singularity (condition number {condition_number:.3e} above {limit:.0e}, q = [{}]): the arm would be stretched or folded there; move the base so the target is well inside the workspace",
        rounded(q)
    )]
    Singular {
        /// The condition number there.
        condition_number: f64,
        /// The bound.
        limit: f64,
        /// The posture.
        q: Vec<f64>,
    },
    /// Inputs that cannot be used.
    #[error("{0}")]
    Invalid(String),
}

/// Seed of the random starts (fixed: the solution is deterministic).
const START_SEED: u64 = 0x1c0_7e1e;

/// Solves the target on `model` (its base pose included); a target out of
/// reach says what to change.
pub fn solve(
    model: &RobotModel,
    target: &IkTarget,
    opts: &IkOptions,
) -> Result<IkSolution, IkError> {
    match search(model, target, opts) {
        Err(IkError::Unreachable {
            position_residual_m,
            angle_residual_rad,
            q,
            ..
        }) => {
            let fix = diagnose(model, target, opts, &q);
            Err(IkError::Unreachable {
                position_residual_m,
                angle_residual_rad,
                q,
                fix,
            })
        }
        other => other,
    }
}

/// The search itself: every start, the best solution or the best miss.
fn search(model: &RobotModel, target: &IkTarget, opts: &IkOptions) -> Result<IkSolution, IkError> {
    let n = model.dof();
    check(model, target, opts)?;
    let (lo, hi) = bounds(model, opts.limit_margin);
    let preferred: Vec<f64> = match &opts.q_hint {
        Some(h) => h
            .iter()
            .zip(lo.iter().zip(&hi))
            .map(|(&q, (&l, &h))| q.clamp(l, h))
            .collect(),
        None => lo.iter().zip(&hi).map(|(&l, &h)| 0.5 * (l + h)).collect(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(START_SEED);
    // The directions the arm controls at all: the rank of the task rows at
    // a few generic postures (a planar arm never moves out of its plane).
    let rank = (0..4)
        .map(|k| {
            let q: Vec<f64> = if k == 0 {
                preferred.clone()
            } else {
                (0..n).map(|j| rng.random_range(lo[j]..=hi[j])).collect()
            };
            let sv = task(model, target, &q).1.svd(false, false).singular_values;
            let max = sv.max();
            sv.iter().filter(|&&s| s > 1e-6 * max).count()
        })
        .max()
        .unwrap_or(0);
    let mut best_miss: Option<(f64, f64, Vec<f64>)> = None;
    let mut singular: Option<(f64, Vec<f64>)> = None;
    let mut found: Option<(f64, IkSolution)> = None;
    for start in 0..opts.starts.max(1) {
        let q0: Vec<f64> = if start == 0 {
            preferred.clone()
        } else {
            (0..n).map(|k| rng.random_range(lo[k]..=hi[k])).collect()
        };
        let (q, iterations) = descend(model, target, opts, &lo, &hi, &preferred, q0);
        let (pos, ang, cond) = residuals(model, target, &q, rank);
        if !(pos <= opts.position_tol_m && ang <= opts.angle_tol_rad) {
            let miss = pos + ang * 0.1; // 1 deg weighs as 1.7 mm
            if best_miss.as_ref().is_none_or(|b| miss < b.0 + b.1 * 0.1) {
                best_miss = Some((pos, ang, q));
            }
            continue;
        }
        if cond.is_nan() || cond > opts.max_condition {
            if singular.as_ref().is_none_or(|s| cond < s.0) {
                singular = Some((cond, q));
            }
            continue;
        }
        let distance: f64 = q.iter().zip(&preferred).map(|(a, b)| (a - b).powi(2)).sum();
        if found.as_ref().is_none_or(|f| distance < f.0) {
            found = Some((
                distance,
                IkSolution {
                    q,
                    position_residual_m: pos,
                    angle_residual_rad: ang,
                    condition_number: cond,
                    start,
                    iterations,
                },
            ));
        }
        // A non-redundant arm has finitely many solutions: the first found
        // near the preferred posture is enough once two starts agreed.
        if start >= 8 && found.is_some() {
            break;
        }
    }
    if let Some((_, s)) = found {
        return Ok(s);
    }
    if let Some((condition_number, q)) = singular {
        return Err(IkError::Singular {
            condition_number,
            limit: opts.max_condition,
            q,
        });
    }
    let (position_residual_m, angle_residual_rad, q) =
        best_miss.unwrap_or((f64::INFINITY, f64::INFINITY, preferred));
    Err(IkError::Unreachable {
        position_residual_m,
        angle_residual_rad,
        q,
        fix: "move the base, or the target into the arm's workspace".into(),
    })
}

/// Joint positions to 4 decimals, for messages.
fn rounded(q: &[f64]) -> String {
    q.iter()
        .map(|v| format!("{v:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// What would make a missed target reachable: solved again without the
/// roll (`up`), then with each other approach axis, then by position
/// alone; else where the base must move, from the best posture's miss.
fn diagnose(model: &RobotModel, target: &IkTarget, opts: &IkOptions, q_best: &[f64]) -> String {
    let reaches = |t: &IkTarget| search(model, t, opts).is_ok();
    let n = model.dof();
    if target.up.is_some() {
        let no_up = IkTarget {
            up: None,
            ..target.clone()
        };
        if reaches(&no_up) {
            return format!(
                "it is reached without the roll: a {n}-joint arm cannot also turn its roll axis toward `up`; leave ee_start.up out"
            );
        }
    }
    if let Some((axis, direction)) = target.approach {
        for name in ["z", "-z", "x", "-x", "y", "-y"] {
            let Some(other) = axis_by_name(name) else {
                continue;
            };
            if (other - axis).norm() < 1e-9 {
                continue;
            }
            let t = IkTarget {
                approach: Some((other, direction)),
                up: target.up.map(|(_, u)| (roll_axis(&other), u)),
                ..target.clone()
            };
            if reaches(&t) {
                return format!(
                    "it is reached with approach_axis = \"{name}\": the end effector's tool axis is likely {name} in its own frame (see `coteleop inspect --json`, its frames)"
                );
            }
        }
        let position_only = IkTarget {
            approach: None,
            up: None,
            ..target.clone()
        };
        if reaches(&position_only) {
            return "the position alone is reached, not with this approach direction: change ee_start.approach, or move the base so the arm can point that way there".into();
        }
    }
    // The position is out of reach: say where the best posture stops.
    let mut data = model.make_data();
    if kinematics::forward_kinematics(model, &mut data, q_best).is_err() {
        return "move the base, or the target into the arm's workspace".into();
    }
    let short = target.position_m - data.world_from_ee.translation.vector;
    let vertical = short.z.abs() > 0.7 * short.norm();
    let way = match (vertical, short.z > 0.0) {
        (true, true) => "raise the base".to_string(),
        (true, false) => "lower the base".to_string(),
        _ => "move the base toward the target".to_string(),
    };
    format!(
        "the closest posture stops ({:.0}, {:.0}, {:.0}) mm from the target, world: {way} by about that much, or move the target into the arm's workspace",
        short.x * 1e3,
        short.y * 1e3,
        short.z * 1e3
    )
}

fn check(model: &RobotModel, target: &IkTarget, opts: &IkOptions) -> Result<(), IkError> {
    let bad = |m: String| Err(IkError::Invalid(m));
    if model.dof() == 0 {
        return bad("the chain has no movable joint".into());
    }
    if !target.position_m.iter().all(|v| v.is_finite()) {
        return bad(format!(
            "target position {:?} is not finite",
            target.position_m.as_slice()
        ));
    }
    for (what, pair) in [("approach", &target.approach), ("up", &target.up)] {
        if let Some((axis, dir)) = pair
            && !(axis.norm() > 1e-9
                && dir.norm() > 1e-9
                && axis.iter().chain(dir.iter()).all(|v| v.is_finite()))
        {
            return bad(format!(
                "{what}: the axis and the direction must be finite and non-zero"
            ));
        }
    }
    if let (Some((a, _)), Some((u, _))) = (&target.approach, &target.up)
        && a.normalize().cross(&u.normalize()).norm() < 1e-6
    {
        return bad("up: its axis must not be the approach axis".into());
    }
    if target.up.is_some() && target.approach.is_none() {
        return bad("up needs an approach".into());
    }
    if let Some(h) = &opts.q_hint {
        if h.len() != model.dof() {
            return bad(format!(
                "q_hint has {} values but the chain has {} joints ({})",
                h.len(),
                model.dof(),
                model.joint_names().join(", ")
            ));
        }
        if !h.iter().all(|v| v.is_finite()) {
            return bad("q_hint must be finite".into());
        }
    }
    Ok(())
}

/// The joint bounds with the margin (unlimited joints: one turn each way).
fn bounds(model: &RobotModel, margin: f64) -> (Vec<f64>, Vec<f64>) {
    model
        .joints
        .iter()
        .map(|j| {
            let (l, h) = (j.limits.lower, j.limits.upper);
            if l.is_finite() && h.is_finite() && h > l {
                let m = (margin * (h - l)).min(0.01);
                (l + m, h - m)
            } else if l.is_finite() && h.is_finite() {
                (l, h)
            } else {
                (-std::f64::consts::PI, std::f64::consts::PI)
            }
        })
        .unzip()
}

/// The task error (position, then the approach's two and the roll's one
/// angular rows) and its Jacobian rows at `q`.
fn task(model: &RobotModel, target: &IkTarget, q: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
    let mut data = model.make_data();
    let _ = kinematics::jacobian(model, &mut data, q);
    let pose = data.world_from_ee;
    let j = &data.jacobian;
    let mut rows: Vec<(f64, Vec<f64>)> = Vec::with_capacity(6);
    let e_p = target.position_m - pose.translation.vector;
    for r in 0..3 {
        rows.push((e_p[r], (0..model.dof()).map(|k| j[(r, k)]).collect()));
    }
    let ang_row = |v: &Vector3<f64>| -> Vec<f64> {
        (0..model.dof())
            .map(|k| v.x * j[(3, k)] + v.y * j[(4, k)] + v.z * j[(5, k)])
            .collect()
    };
    if let Some((axis, dir)) = &target.approach {
        let a = pose.rotation * axis.normalize();
        let d = dir.normalize();
        // Rotating by w turns a at w x a: drive it along a x d, in the two
        // directions perpendicular to a (the roll about a is free here).
        let e = a.cross(&d)
            * if a.dot(&d) < 0.0 {
                1.0 / a.cross(&d).norm().max(1e-3)
            } else {
                1.0
            };
        let b1 = a
            .cross(&if a.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            })
            .normalize();
        let b2 = a.cross(&b1);
        rows.push((b1.dot(&e), ang_row(&b1)));
        rows.push((b2.dot(&e), ang_row(&b2)));
        if let Some((u_axis, up)) = &target.up {
            let u = pose.rotation * u_axis.normalize();
            // The wanted direction of u: `up` without its part along d.
            let want = up - d * d.dot(up);
            if want.norm() > 1e-9 {
                rows.push((u.cross(&want.normalize()).dot(&a), ang_row(&a)));
            }
        }
    }
    let m = rows.len();
    let e = DVector::from_iterator(m, rows.iter().map(|r| r.0));
    let jt = DMatrix::from_fn(m, model.dof(), |r, k| rows[r].1[k]);
    (e, jt)
}

/// Position and angle residuals and the condition number at `q` over the
/// `rank` directions the arm controls.
fn residuals(model: &RobotModel, target: &IkTarget, q: &[f64], rank: usize) -> (f64, f64, f64) {
    let mut data = model.make_data();
    let _ = kinematics::forward_kinematics(model, &mut data, q);
    let pose = data.world_from_ee;
    let pos = (target.position_m - pose.translation.vector).norm();
    let mut ang: f64 = 0.0;
    if let Some((axis, dir)) = &target.approach {
        let a = pose.rotation * axis.normalize();
        let d = dir.normalize();
        ang = ang.max(a.dot(&d).clamp(-1.0, 1.0).acos());
        if let Some((u_axis, up)) = &target.up {
            let u = pose.rotation * u_axis.normalize();
            let want = up - d * d.dot(up);
            if want.norm() > 1e-9 {
                let want = want.normalize();
                let u_perp = (u - d * d.dot(&u)).normalize();
                ang = ang.max(u_perp.dot(&want).clamp(-1.0, 1.0).acos());
            }
        }
    }
    let (_, j) = task(model, target, q);
    (pos, ang, condition(&j, rank))
}

/// sigma_1 / sigma_rank: the conditioning of the directions the arm
/// controls at all (a planar arm's out-of-plane row is structurally zero,
/// not a singularity; a stretched arm's lost direction is one).
fn condition(j: &DMatrix<f64>, rank: usize) -> f64 {
    let mut sv: Vec<f64> = j
        .clone()
        .svd(false, false)
        .singular_values
        .iter()
        .copied()
        .collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    match (sv.first(), rank.checked_sub(1).and_then(|r| sv.get(r))) {
        (Some(&max), Some(&min)) if max > 0.0 && min > 0.0 => max / min,
        _ => f64::INFINITY,
    }
}

/// Levenberg–Marquardt from `q`, clamped to [lo, hi], with a null-space
/// pull towards `preferred`.
fn descend(
    model: &RobotModel,
    target: &IkTarget,
    opts: &IkOptions,
    lo: &[f64],
    hi: &[f64],
    preferred: &[f64],
    mut q: Vec<f64>,
) -> (Vec<f64>, usize) {
    let n = model.dof();
    let clamp = |q: &mut Vec<f64>| {
        for k in 0..n {
            q[k] = q[k].clamp(lo[k], hi[k]);
        }
    };
    clamp(&mut q);
    let cost = |e: &DVector<f64>| e.norm_squared();
    let (mut e, mut j) = task(model, target, &q);
    let mut lambda = 1e-2;
    for it in 0..opts.max_iterations {
        if e.rows(0, 3).norm() < 0.1 * opts.position_tol_m
            && (e.len() == 3 || e.rows(3, e.len() - 3).norm() < 0.1 * opts.angle_tol_rad)
        {
            return (q, it);
        }
        let jjt = &j * j.transpose() + DMatrix::identity(e.len(), e.len()) * lambda * lambda;
        let Some(inv) = jjt.try_inverse() else {
            lambda *= 10.0;
            continue;
        };
        let pinv = j.transpose() * inv;
        let task_step = &pinv * &e;
        // Towards the preferred posture in what the task leaves free; a
        // step the pull spoils is tried again without it.
        let null = DMatrix::identity(n, n) - &pinv * &j;
        let pull = DVector::from_iterator(n, (0..n).map(|k| 0.1 * (preferred[k] - q[k])));
        let mut accepted = false;
        for dq in [&task_step + null * pull, task_step] {
            // At most half a radian (or 50 cm) a step.
            let step = dq.amax();
            let dq = if step > 0.5 { dq * (0.5 / step) } else { dq };
            let mut trial: Vec<f64> = (0..n).map(|k| q[k] + dq[k]).collect();
            clamp(&mut trial);
            let (e_t, j_t) = task(model, target, &trial);
            if cost(&e_t) < cost(&e) {
                q = trial;
                e = e_t;
                j = j_t;
                accepted = true;
                break;
            }
        }
        if accepted {
            lambda = (lambda * 0.3).max(1e-9);
        } else {
            lambda *= 4.0;
            if lambda > 1e6 {
                return (q, it);
            }
        }
    }
    (q, opts.max_iterations)
}

/// An end-effector axis by name: `x`, `y`, `z`, or one of them negated.
pub fn axis_by_name(name: &str) -> Option<Vector3<f64>> {
    let (sign, axis) = match name.strip_prefix('-') {
        Some(a) => (-1.0, a),
        None => (1.0, name.strip_prefix('+').unwrap_or(name)),
    };
    let v = match axis {
        "x" => Vector3::x(),
        "y" => Vector3::y(),
        "z" => Vector3::z(),
        _ => return None,
    };
    Some(v * sign)
}

/// The axis whose roll `up` fixes: the next after the approach axis
/// (z -> x, x -> y, y -> z).
pub fn roll_axis(approach_axis: &Vector3<f64>) -> Vector3<f64> {
    let a = approach_axis;
    Vector3::new(a.z.abs(), a.x.abs(), a.y.abs())
}
