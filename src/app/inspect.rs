//! `coteleop inspect`: a model's structure as a table, and its kinematics
//! and dynamics at one state as JSON.

use crate::model::{JointKind, KernelError, RobotModel, dynamics};
use serde::Serialize;
use std::fmt::Write;

/// The JSON object printed by `coteleop inspect --json`. Values are for
/// `tau = M qddot + C qdot + g` with the joint order of `joint_names`.
#[derive(Debug, Clone, Serialize)]
pub struct InspectJson {
    /// Movable joints of the chain, root to end effector.
    pub joint_names: Vec<String>,
    /// End-effector link.
    pub ee_link: String,
    /// End-effector origin in the world, m.
    pub ee_position: [f64; 3],
    /// World-from-end-effector rotation, 3 rows of 3.
    pub ee_rotation: [[f64; 3]; 3],
    /// Geometric Jacobian at the end-effector origin, world axes, 6 rows of n
    /// (linear rows first, then angular).
    pub jacobian: Vec<Vec<f64>>,
    /// M(q), n rows of n.
    pub mass_matrix: Vec<Vec<f64>>,
    /// Christoffel-consistent C(q, qdot), n rows of n.
    pub coriolis_matrix: Vec<Vec<f64>>,
    /// g(q), n.
    pub gravity: Vec<f64>,
    /// C(q, qdot) qdot + g(q), n.
    pub bias: Vec<f64>,
    /// Gravity vector used, m/s^2.
    pub gravity_vector: [f64; 3],
}

/// Evaluates the model at (q, qdot).
pub fn evaluate(model: &RobotModel, q: &[f64], qd: &[f64]) -> Result<InspectJson, KernelError> {
    let mut data = model.make_data();
    dynamics::compute_all(model, &mut data, q, qd)?;
    let rows = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|r| m.row(r).iter().copied().collect())
            .collect()
    };
    let rot = data.world_from_ee.rotation.to_rotation_matrix();
    let r = rot.matrix();
    let p = data.world_from_ee.translation.vector;
    Ok(InspectJson {
        joint_names: model.joints.iter().map(|j| j.name.clone()).collect(),
        ee_link: model.ee_link_name().to_string(),
        ee_position: [p.x, p.y, p.z],
        ee_rotation: [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ],
        jacobian: rows(&data.jacobian),
        mass_matrix: rows(&data.mass_matrix),
        coriolis_matrix: rows(&data.coriolis),
        gravity: data.gravity.iter().copied().collect(),
        bias: data.bias.iter().copied().collect(),
        gravity_vector: [model.gravity.x, model.gravity.y, model.gravity.z],
    })
}

fn limit(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "-".into()
    }
}

/// The human-readable structure table: DOF, joints, links, the chain.
/// `ee_was_picked` says the end effector was chosen by default.
pub fn render_table(model: &RobotModel, values: &InspectJson, ee_was_picked: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "robot    {}  ({})",
        model.name,
        model.urdf_path.display()
    );
    let _ = writeln!(s, "DOF      {}", model.dof());
    let _ = writeln!(
        s,
        "ee link  {}{}",
        model.ee_link_name(),
        if ee_was_picked {
            "  (picked: the last link before the gripper, or where the tree splits; choose with --ee)"
        } else {
            ""
        }
    );
    let _ = writeln!(
        s,
        "mass     {:.4} kg in {} links",
        model.total_mass(),
        model.links.len()
    );
    let _ = writeln!(s, "\njoints (chain order)");
    let _ = writeln!(
        s,
        "  {:<3} {:<24} {:<10} {:<26} {:>10} {:>10} {:>9} {:>9} {:>8} {:>8}",
        "#",
        "name",
        "type",
        "axis (joint frame)",
        "lower",
        "upper",
        "effort",
        "velocity",
        "damping",
        "friction"
    );
    for (k, j) in model.joints.iter().enumerate() {
        let kind = match (j.kind, j.continuous) {
            (JointKind::Revolute, true) => "continuous",
            (JointKind::Revolute, false) => "revolute",
            (JointKind::Prismatic, _) => "prismatic",
        };
        let axis = format!("({:+.3}, {:+.3}, {:+.3})", j.axis.x, j.axis.y, j.axis.z);
        let opt = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
        let _ = writeln!(
            s,
            "  {:<3} {:<24} {:<10} {:<26} {:>10} {:>10} {:>9} {:>9} {:>8.3} {:>8.3}",
            k,
            j.name,
            kind,
            axis,
            limit(j.limits.lower),
            limit(j.limits.upper),
            opt(j.limits.effort),
            opt(j.limits.velocity),
            j.damping,
            j.friction
        );
    }
    let _ = writeln!(s, "\nlinks");
    let _ = writeln!(
        s,
        "  {:<28} {:>10} {:<12}",
        "name", "mass (kg)", "carried by"
    );
    for l in &model.links {
        let body = match l.body {
            Some(b) => format!("joint {} ({})", b, model.joints[b].name),
            None => "base".into(),
        };
        let _ = writeln!(s, "  {:<28} {:>10.4} {}", l.name, l.inertia.mass, body);
    }
    let _ = writeln!(s, "\nchain    {}", chain_string(model));
    let p = values.ee_position;
    let _ = writeln!(
        s,
        "\nat the given q: ee position ({:.6}, {:.6}, {:.6}) m, gravity ({}, {}, {}) m/s^2",
        p[0],
        p[1],
        p[2],
        values.gravity_vector[0],
        values.gravity_vector[1],
        values.gravity_vector[2]
    );
    s
}

/// `base -[j1]-> link1 -[j2]-> ... ee`, movable joints only.
fn chain_string(model: &RobotModel) -> String {
    let root = model
        .links
        .iter()
        .find(|l| l.body.is_none())
        .map(|l| l.name.as_str())
        .unwrap_or("?");
    let mut s = root.to_string();
    for (k, j) in model.joints.iter().enumerate() {
        let child = model
            .links
            .iter()
            .find(|l| l.body == Some(k) && l.body_from_link == nalgebra::Isometry3::identity())
            .map(|l| l.name.as_str())
            .unwrap_or("?");
        let _ = write!(s, " -[{}]-> {}", j.name, child);
    }
    if model
        .links
        .get(model.ee_link)
        .is_some_and(|l| l.body_from_link != nalgebra::Isometry3::identity())
    {
        let _ = write!(s, " ... {}", model.ee_link_name());
    }
    s
}
