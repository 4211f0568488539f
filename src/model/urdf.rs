//! urdf-rs `Robot` -> [`RobotModel`]: tree checks, the chain to the end
//! effector, lumping of rigidly attached links, geometry and mesh paths.

use super::spatial::SpatialInertia;
use super::{Joint, JointKind, JointLimits, Link, ModelError, RobotModel};
use nalgebra::{
    Isometry3, Matrix3, Rotation3, SymmetricEigen, Translation3, UnitQuaternion, Vector3,
};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Where a mesh file named in the URDF was found.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshPath {
    /// The `filename` attribute as written in the URDF.
    pub original: String,
    /// The file on disk, if it was found.
    pub resolved: Option<PathBuf>,
}

/// A collision or visual primitive.
#[derive(Debug, Clone, PartialEq)]
pub enum ShapeKind {
    /// Full side lengths, m.
    Box {
        /// (x, y, z) side lengths.
        size: Vector3<f64>,
    },
    /// Cylinder along the local z axis.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Length, m.
        length: f64,
    },
    /// Capsule along the local z axis.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Length of the cylindrical part, m.
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// Triangle mesh file (STL, OBJ, DAE...).
    Mesh {
        /// File name and where it was found.
        path: MeshPath,
        /// Per-axis scale.
        scale: Vector3<f64>,
    },
}

/// A shape placed in its link's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// Geometry.
    pub kind: ShapeKind,
    /// Pose of the shape in the link frame.
    pub link_from_shape: Isometry3<f64>,
}

/// URDF `<origin xyz rpy>` as an isometry (R = Rz(yaw) Ry(pitch) Rx(roll)).
pub(crate) fn pose_to_isometry(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, w] = pose.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(r, p, w)),
    )
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Parses URDF text and builds the model of the chain to `ee_link`.
pub(crate) fn build(
    text: &str,
    file: &Path,
    ee_link: Option<&str>,
) -> Result<RobotModel, ModelError> {
    let (text, dropped_textures) = drop_textures_without_file(text);
    let robot = parse(&text, file)?;
    let tree_err = |message: String| ModelError::Tree {
        file: file.to_path_buf(),
        message,
    };

    // --- names and the parent relation -----------------------------------
    if robot.links.is_empty() {
        return Err(tree_err("the URDF has no <link>".into()));
    }
    let mut link_index: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(tree_err(format!("two links are named '{}'", l.name)));
        }
    }
    let mut joint_names: HashMap<&str, usize> = HashMap::new();
    // parent_joint[link] = index of the joint whose child it is
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    for (j, joint) in robot.joints.iter().enumerate() {
        if joint_names.insert(joint.name.as_str(), j).is_some() {
            return Err(tree_err(format!("two joints are named '{}'", joint.name)));
        }
        let find = |name: &str, role: &str| {
            link_index.get(name).copied().ok_or_else(|| {
                tree_err(format!(
                    "joint '{}' names {role} link '{name}', which does not exist",
                    joint.name
                ))
            })
        };
        let parent = find(&joint.parent.link, "parent")?;
        let child = find(&joint.child.link, "child")?;
        if parent == child {
            return Err(tree_err(format!(
                "joint '{}' connects link '{}' to itself",
                joint.name, joint.parent.link
            )));
        }
        if let Some(other) = parent_joint[child] {
            return Err(tree_err(format!(
                "link '{}' is the child of two joints ('{}' and '{}'): a URDF must be a tree",
                joint.child.link, robot.joints[other].name, joint.name
            )));
        }
        parent_joint[child] = Some(j);
        match joint.joint_type {
            urdf_rs::JointType::Floating
            | urdf_rs::JointType::Planar
            | urdf_rs::JointType::Spherical => {
                return Err(ModelError::UnsupportedJoint {
                    file: file.to_path_buf(),
                    joint: joint.name.clone(),
                    kind: format!("{:?}", joint.joint_type).to_lowercase(),
                });
            }
            _ => {}
        }
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(tree_err(
                "every link is the child of a joint, so there is no root: the joints form a cycle"
                    .into(),
            ));
        }
        many => {
            let names: Vec<&str> = many.iter().map(|&l| robot.links[l].name.as_str()).collect();
            return Err(tree_err(format!(
                "the URDF has {} root links ({}); connect them with joints so exactly one link has no parent",
                many.len(),
                names.join(", ")
            )));
        }
    };
    // Children lists, in URDF joint order, and reachability (catches cycles
    // detached from the root).
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (j, joint) in robot.joints.iter().enumerate() {
        children[link_index[joint.parent.link.as_str()]].push(j);
    }
    let mut order = Vec::with_capacity(robot.links.len()); // DFS preorder of links
    let mut depth_movable = vec![0usize; robot.links.len()];
    let mut depth_all = vec![0usize; robot.links.len()];
    let mut stack = vec![root];
    while let Some(l) = stack.pop() {
        order.push(l);
        for &j in children[l].iter().rev() {
            let c = link_index[robot.joints[j].child.link.as_str()];
            let movable = robot.joints[j].joint_type != urdf_rs::JointType::Fixed;
            depth_movable[c] = depth_movable[l] + movable as usize;
            depth_all[c] = depth_all[l] + 1;
            stack.push(c);
        }
    }
    if order.len() != robot.links.len() {
        let unreached: Vec<&str> = (0..robot.links.len())
            .filter(|l| !order.contains(l))
            .map(|l| robot.links[l].name.as_str())
            .collect();
        return Err(tree_err(format!(
            "links {} are not reachable from the root '{}': their joints form a cycle",
            unreached.join(", "),
            robot.links[root].name
        )));
    }

    // --- the end effector and the chain ----------------------------------
    let ee = match ee_link {
        Some(name) => *link_index
            .get(name)
            .ok_or_else(|| ModelError::UnknownLink {
                file: file.to_path_buf(),
                link: name.to_string(),
                known: robot
                    .links
                    .iter()
                    .map(|l| l.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?,
        None => default_ee(&robot, &link_index, root, &children),
    };
    let mut chain_joints_rev = Vec::new(); // URDF joint indices, ee -> root
    let mut on_chain = vec![false; robot.joints.len()];
    let mut l = ee;
    while let Some(j) = parent_joint[l] {
        on_chain[j] = true;
        if robot.joints[j].joint_type != urdf_rs::JointType::Fixed {
            chain_joints_rev.push(j);
        }
        l = link_index[robot.joints[j].parent.link.as_str()];
    }

    // --- joints, bodies, link placements (walk the tree from the root) ----
    let mut warnings = Vec::new();
    if dropped_textures > 0 {
        warnings.push(format!(
            "{dropped_textures} <texture> element(s) without a filename ignored (the URDF spec requires one; textures play no part here)"
        ));
    }
    let mut joints: Vec<Joint> = Vec::with_capacity(chain_joints_rev.len());
    // For every link: (body, body_from_link)
    let mut place: Vec<(Option<usize>, Isometry3<f64>)> =
        vec![(None, Isometry3::identity()); robot.links.len()];
    for &l in &order {
        for &j in &children[l] {
            let joint = &robot.joints[j];
            let child = link_index[joint.child.link.as_str()];
            if !finite3(&joint.origin.xyz.0) || !finite3(&joint.origin.rpy.0) {
                return Err(bad_joint(
                    file,
                    joint,
                    "origin xyz/rpy must be finite numbers",
                ));
            }
            let parent_from_joint = place[l].1 * pose_to_isometry(&joint.origin);
            let movable = joint.joint_type != urdf_rs::JointType::Fixed;
            if movable && on_chain[j] {
                joints.push(make_joint(file, joint, parent_from_joint, &mut warnings)?);
                place[child] = (Some(joints.len() - 1), Isometry3::identity());
            } else {
                if movable {
                    // Validate it anyway so a malformed off-chain joint is reported.
                    make_joint(file, joint, parent_from_joint, &mut Vec::new())?;
                    warnings.push(format!(
                        "joint '{}' is not on the chain to '{}': held fixed at 0",
                        joint.name, robot.links[ee].name
                    ));
                }
                place[child] = (place[l].0, parent_from_joint);
            }
        }
    }

    // --- links --------------------------------------------------------------
    let base_dir = file.parent().unwrap_or(Path::new("")).to_path_buf();
    let mut links = Vec::with_capacity(robot.links.len());
    for (i, link) in robot.links.iter().enumerate() {
        let inertia = link_inertia(file, link)?;
        let mut shapes = |geoms: Vec<(&urdf_rs::Geometry, &urdf_rs::Pose)>, what: &str| {
            geoms
                .into_iter()
                .map(|(g, o)| make_shape(file, &base_dir, &link.name, what, g, o, &mut warnings))
                .collect::<Result<Vec<_>, _>>()
        };
        let collisions = shapes(
            link.collision
                .iter()
                .map(|c| (&c.geometry, &c.origin))
                .collect(),
            "collision",
        )?;
        let visuals = shapes(
            link.visual
                .iter()
                .map(|v| (&v.geometry, &v.origin))
                .collect(),
            "visual",
        )?;
        links.push(Link {
            name: link.name.clone(),
            inertia,
            body: place[i].0,
            body_from_link: place[i].1,
            collisions,
            visuals,
        });
    }
    let bodies = lump_bodies(&links, joints.len());
    // What the dynamics use is each moving body's inertia, its links lumped:
    // public URDFs carry placeholder inertias on base, sensor and foot links
    // that no rigid body has alone. Refused only where the body's sum is not
    // physical; a link fixed to the root never moves and enters no dynamics.
    for link in &links {
        let Some(why) = unphysical_inertia(&link.inertia.inertia_com) else {
            continue;
        };
        let lumped = link
            .body
            .map(|b| unphysical_inertia(&bodies[b].inertia_com));
        match lumped {
            Some(Some(body_why)) => {
                let shared = links.iter().filter(|l| l.body == link.body).count() > 1;
                return Err(ModelError::BadInertial {
                    file: file.to_path_buf(),
                    link: link.name.clone(),
                    message: if shared {
                        format!("{why}; lumped with the links fixed to it, the moving body's {body_why}")
                    } else {
                        why
                    },
                });
            }
            Some(None) => warnings.push(format!(
                "link '{}': {why}; lumped with the links fixed to it the moving body is physical, so it is used as is",
                link.name
            )),
            None => warnings.push(format!(
                "link '{}' is fixed to the root, so its inertia is not used: {why}",
                link.name
            )),
        }
    }
    Ok(RobotModel {
        name: robot.name.clone(),
        urdf_path: file.to_path_buf(),
        joints,
        bodies,
        links,
        ee_link: ee,
        world_from_base: Isometry3::identity(),
        gravity: Vector3::from(super::DEFAULT_GRAVITY),
        warnings,
    })
}

/// `text` without its `<texture>` elements that name no file, and how many
/// there were: some public URDFs (iCub, Romeo) carry an empty `<texture />`
/// in their materials, which ROS's parser ignores and urdf-rs refuses.
/// Malformed XML is left as it is, for the parser to report.
fn drop_textures_without_file(text: &str) -> (std::borrow::Cow<'_, str>, usize) {
    use quick_xml::events::{BytesStart, Event};
    let is_bare_texture = |e: &BytesStart<'_>| {
        e.local_name().as_ref() == b"texture"
            && !matches!(e.try_get_attribute("filename"), Ok(Some(_)))
    };
    let mut reader = quick_xml::Reader::from_str(text);
    let mut cuts: Vec<std::ops::Range<usize>> = Vec::new();
    let mut open: Option<usize> = None;
    loop {
        let start = reader.buffer_position() as usize;
        match reader.read_event() {
            Ok(Event::Empty(e)) if open.is_none() && is_bare_texture(&e) => {
                cuts.push(start..reader.buffer_position() as usize);
            }
            Ok(Event::Start(e)) if open.is_none() && is_bare_texture(&e) => open = Some(start),
            Ok(Event::End(e)) if e.local_name().as_ref() == b"texture" => {
                if let Some(from) = open.take() {
                    cuts.push(from..reader.buffer_position() as usize);
                }
            }
            Ok(Event::Eof) => break,
            Err(_) => return (text.into(), 0),
            Ok(_) => {}
        }
    }
    if cuts.is_empty() {
        return (text.into(), 0);
    }
    let mut out = String::with_capacity(text.len());
    let mut at = 0;
    for cut in &cuts {
        out.push_str(&text[at..cut.start]);
        at = cut.end;
    }
    out.push_str(&text[at..]);
    (out.into(), cuts.len())
}

/// urdf-rs parse, with its (multi-line, sometimes panicking) errors made into
/// one line naming the file.
fn parse(text: &str, file: &Path) -> Result<urdf_rs::Robot, ModelError> {
    let result = std::panic::catch_unwind(|| urdf_rs::read_from_string(text));
    match result {
        Ok(Ok(robot)) => Ok(robot),
        Ok(Err(e)) => Err(ModelError::Parse {
            file: file.to_path_buf(),
            message: one_line(&e.to_string()),
        }),
        Err(_) => Err(ModelError::Parse {
            file: file.to_path_buf(),
            message: "the URDF parser rejected the document".into(),
        }),
    }
}

fn one_line(s: &str) -> String {
    let s = s
        .split('\n')
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    if s.is_empty() {
        "unknown XML error".into()
    } else {
        s
    }
}

/// The default end effector. Down from the root along the one branch that
/// moves; it stops where the tree splits into several moving branches (a
/// hand's fingers) and before a gripper (a joint or link named like a
/// finger, gripper, jaw or knuckle), then follows a single fixed child (a
/// flange, a `tool0` or a tool-centre frame) to its end.
fn default_ee(
    robot: &urdf_rs::Robot,
    link_index: &HashMap<&str, usize>,
    root: usize,
    children: &[Vec<usize>],
) -> usize {
    let child = |j: usize| link_index[robot.joints[j].child.link.as_str()];
    let movable = |j: usize| robot.joints[j].joint_type != urdf_rs::JointType::Fixed;
    let gripper = |j: usize| {
        let names = [
            robot.joints[j].name.to_ascii_lowercase(),
            robot.joints[j].child.link.to_ascii_lowercase(),
        ];
        ["finger", "gripper", "jaw", "knuckle"]
            .iter()
            .any(|w| names.iter().any(|n| n.contains(w)))
    };
    // Whether a link's subtree holds a movable joint.
    fn moves(
        l: usize,
        children: &[Vec<usize>],
        child: &dyn Fn(usize) -> usize,
        movable: &dyn Fn(usize) -> bool,
    ) -> bool {
        children[l]
            .iter()
            .any(|&j| movable(j) || moves(child(j), children, child, movable))
    }
    let mut l = root;
    loop {
        let kids: Vec<usize> = children[l]
            .iter()
            .copied()
            .filter(|&j| !gripper(j))
            .collect();
        let moving: Vec<usize> = kids
            .iter()
            .copied()
            .filter(|&j| movable(j) || moves(child(j), children, &child, &movable))
            .collect();
        match (moving.as_slice(), kids.as_slice()) {
            ([j], _) => l = child(*j),
            ([], [j]) => l = child(*j),
            _ => return l,
        }
    }
}

fn bad_joint(file: &Path, joint: &urdf_rs::Joint, message: &str) -> ModelError {
    ModelError::BadJoint {
        file: file.to_path_buf(),
        joint: joint.name.clone(),
        message: message.to_string(),
    }
}

fn make_joint(
    file: &Path,
    joint: &urdf_rs::Joint,
    parent_from_joint: Isometry3<f64>,
    warnings: &mut Vec<String>,
) -> Result<Joint, ModelError> {
    let axis = Vector3::from(joint.axis.xyz.0);
    if !axis.iter().all(|a| a.is_finite()) {
        return Err(bad_joint(file, joint, "axis must be three finite numbers"));
    }
    let norm = axis.norm();
    if norm < 1e-12 {
        return Err(bad_joint(
            file,
            joint,
            "axis is zero; give a nonzero <axis xyz=\"...\"/>",
        ));
    }
    let axis = axis / norm;
    let (kind, continuous) = match joint.joint_type {
        urdf_rs::JointType::Revolute => (JointKind::Revolute, false),
        urdf_rs::JointType::Continuous => (JointKind::Revolute, true),
        urdf_rs::JointType::Prismatic => (JointKind::Prismatic, false),
        _ => unreachable!("only movable joint types reach make_joint"),
    };
    let lim = &joint.limit;
    let positive = |v: f64| (v.is_finite() && v > 0.0).then_some(v);
    let (mut lower, mut upper) = (lim.lower, lim.upper);
    if continuous {
        (lower, upper) = (f64::NEG_INFINITY, f64::INFINITY);
    } else if lower.is_nan() || upper.is_nan() {
        return Err(bad_joint(file, joint, "limit lower/upper must be numbers"));
    } else if lower > upper {
        return Err(bad_joint(
            file,
            joint,
            &format!("limit lower ({lower}) is greater than upper ({upper})"),
        ));
    } else if lower == upper {
        warnings.push(format!(
            "joint '{}' has lower == upper limit ({lower}): treated as unlimited",
            joint.name
        ));
        (lower, upper) = (f64::NEG_INFINITY, f64::INFINITY);
    }
    if lim.effort < 0.0 || lim.velocity < 0.0 {
        return Err(bad_joint(
            file,
            joint,
            "limit effort and velocity must not be negative",
        ));
    }
    let (damping, friction) = joint
        .dynamics
        .as_ref()
        .map(|d| (d.damping, d.friction))
        .unwrap_or((0.0, 0.0));
    if !(damping.is_finite() && damping >= 0.0 && friction.is_finite() && friction >= 0.0) {
        return Err(bad_joint(
            file,
            joint,
            "dynamics damping and friction must be finite and >= 0",
        ));
    }
    if joint.mimic.is_some() {
        warnings.push(format!(
            "joint '{}' has <mimic>: simulated as an independent joint",
            joint.name
        ));
    }
    Ok(Joint {
        name: joint.name.clone(),
        kind,
        continuous,
        axis,
        parent_from_joint,
        limits: JointLimits {
            lower,
            upper,
            effort: positive(lim.effort),
            velocity: positive(lim.velocity),
        },
        damping,
        friction,
        axis_in_parent: parent_from_joint.rotation * axis,
        parent_rot_axis: parent_from_joint.rotation.quaternion()
            * nalgebra::Quaternion::new(0.0, axis.x, axis.y, axis.z),
    })
}

/// Link inertia in the link frame. Malformed values (non-finite, negative
/// mass) are errors; whether a rigid body can have it is
/// [`unphysical_inertia`]'s to say. A zero tensor with positive mass is a
/// point mass.
fn link_inertia(file: &Path, link: &urdf_rs::Link) -> Result<SpatialInertia, ModelError> {
    let bad = |message: String| ModelError::BadInertial {
        file: file.to_path_buf(),
        link: link.name.clone(),
        message,
    };
    let inertial = &link.inertial;
    let m = inertial.mass.value;
    if !m.is_finite() {
        return Err(bad(format!("mass must be a finite number, got {m}")));
    }
    if m < 0.0 {
        return Err(bad(format!(
            "mass is negative ({m} kg); masses must be >= 0"
        )));
    }
    let i = &inertial.inertia;
    let tensor = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    if !tensor.iter().all(|v| v.is_finite()) {
        return Err(bad("inertia entries must be finite numbers".into()));
    }
    if !finite3(&inertial.origin.xyz.0) || !finite3(&inertial.origin.rpy.0) {
        return Err(bad("inertial origin xyz/rpy must be finite numbers".into()));
    }
    let origin = pose_to_isometry(&inertial.origin);
    Ok(SpatialInertia {
        mass: m,
        com: Vector3::zeros(),
        inertia_com: tensor,
    }
    .transformed(&origin))
}

/// Why no rigid body has the rotational inertia `tensor` (about its centre
/// of mass), or None: a negative principal moment, or one larger than the
/// sum of the other two, beyond 1e-9 of the largest entry or 1e-15 kg m^2
/// (rounding residue such as the 1e-35 off-diagonals of a point mass that
/// some exporters write is no evidence against a body).
fn unphysical_inertia(tensor: &Matrix3<f64>) -> Option<String> {
    let scale = tensor.abs().max();
    let tol = (1e-9 * scale).max(1e-15);
    if scale <= tol {
        return None;
    }
    let eig = SymmetricEigen::new(*tensor).eigenvalues;
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    if a.min(b).min(c) < -tol {
        Some(format!(
            "inertia is not positive definite (principal moments {a:.4e}, {b:.4e}, {c:.4e}); check ixx..izz and the signs of ixy, ixz, iyz"
        ))
    } else if a + b < c - tol || a + c < b - tol || b + c < a - tol {
        Some(format!(
            "inertia violates the triangle inequality (principal moments {a:.4e}, {b:.4e}, {c:.4e}): no rigid body has it; each must be at most the sum of the other two"
        ))
    } else {
        None
    }
}

/// Sums the inertias of the links of every body, in the body frame.
pub(crate) fn lump_bodies(links: &[Link], n: usize) -> Vec<SpatialInertia> {
    let mut bodies = vec![SpatialInertia::zero(); n];
    for link in links {
        if let Some(b) = link.body {
            bodies[b] = bodies[b].add(&link.inertia.transformed(&link.body_from_link));
        }
    }
    bodies
}

fn make_shape(
    file: &Path,
    base_dir: &Path,
    link: &str,
    what: &str,
    geometry: &urdf_rs::Geometry,
    origin: &urdf_rs::Pose,
    warnings: &mut Vec<String>,
) -> Result<Shape, ModelError> {
    let bad = |message: String| ModelError::BadGeometry {
        file: file.to_path_buf(),
        link: link.to_string(),
        message,
    };
    let positive = |v: f64, name: &str| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(format!(
                "{what} {name} must be a positive number, got {v}"
            )))
        }
    };
    let kind = match geometry {
        urdf_rs::Geometry::Box { size } => {
            for &s in size.0.iter() {
                positive(s, "box size")?;
            }
            ShapeKind::Box {
                size: Vector3::from(size.0),
            }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => ShapeKind::Cylinder {
            radius: positive(*radius, "cylinder radius")?,
            length: positive(*length, "cylinder length")?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => ShapeKind::Capsule {
            radius: positive(*radius, "capsule radius")?,
            length: positive(*length, "capsule length")?,
        },
        urdf_rs::Geometry::Sphere { radius } => ShapeKind::Sphere {
            radius: positive(*radius, "sphere radius")?,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let resolved = resolve_mesh_path(filename, base_dir);
            if resolved.is_none() {
                warnings.push(format!(
                    "link '{link}': {what} mesh '{filename}' not found (searched next to the URDF, COTELEOP_PACKAGE_PATH and ROS_PACKAGE_PATH)"
                ));
            }
            ShapeKind::Mesh {
                path: MeshPath {
                    original: filename.clone(),
                    resolved,
                },
                scale: scale
                    .map(|s| Vector3::from(s.0))
                    .unwrap_or(Vector3::repeat(1.0)),
            }
        }
    };
    Ok(Shape {
        kind,
        link_from_shape: pose_to_isometry(origin),
    })
}

/// Finds a mesh named in a URDF: `package://pkg/rest`, `file://abs`,
/// absolute, or relative to the URDF's folder. `package://` is searched in
/// the folders of `COTELEOP_PACKAGE_PATH` then `ROS_PACKAGE_PATH` (both
/// `:`-separated), as `DIR/pkg/rest` or `DIR/rest` when `DIR` is named `pkg`,
/// and in the URDF's folder and its ancestors the same way.
pub fn resolve_mesh_path(filename: &str, urdf_dir: &Path) -> Option<PathBuf> {
    let exists = |p: PathBuf| p.is_file().then_some(p);
    if let Some(rest) = filename.strip_prefix("package://") {
        let (pkg, rel) = rest.split_once('/').unwrap_or((rest, ""));
        let mut dirs: Vec<PathBuf> = Vec::new();
        for var in ["COTELEOP_PACKAGE_PATH", "ROS_PACKAGE_PATH"] {
            if let Some(v) = std::env::var_os(var) {
                dirs.extend(std::env::split_paths(&v).filter(|p| !p.as_os_str().is_empty()));
            }
        }
        dirs.extend(urdf_dir.ancestors().map(Path::to_path_buf));
        for d in dirs {
            if d.file_name().is_some_and(|n| n == pkg)
                && let Some(p) = exists(d.join(rel))
            {
                return Some(p);
            }
            if let Some(p) = exists(d.join(pkg).join(rel)) {
                return Some(p);
            }
        }
        None
    } else if let Some(abs) = filename.strip_prefix("file://") {
        exists(PathBuf::from(abs))
    } else {
        let p = Path::new(filename);
        if p.is_absolute() {
            exists(p.to_path_buf())
        } else {
            exists(urdf_dir.join(p))
        }
    }
}
