//! The compliant sponge: a box lattice of point masses joined by springs and
//! dampers along the lattice edges and both diagonals of every cell face
//! (a fully triangulated lattice resists shear, not only stretch).
//!
//! The lattice is integrated here, not by the rigid-body solver: explicit
//! spring forces on rapier bodies cost about 1 us per node and step
//! (measured on rapier 0.36), impulse `SpringJoint`s six times that and add numerical
//! damping; a dedicated symplectic-Euler loop at a substep chosen for
//! stability costs a few ns per spring. Nodes are spheres that touch the
//! robots' colliders (any parry shape, by point projection) and the ground
//! plane, never each other, through a penalty normal force and a stick-slip
//! (elastic-plastic) Coulomb friction that really holds against gravity. The
//! reaction of every contact is returned as a wrench on the touched body, so
//! the robots feel the sponge through the physics engine.
//!
//! ## Parameters and stiffness
//! `stiffness_n_per_m` is the sponge's compression stiffness along its grasp
//! axis: force over change of thickness, at small strain, between two
//! frictionless plates. All springs share one constant k, and by linearity
//! `k = stiffness / K1`, where K1 is the stiffness of the same lattice with
//! k = 1 computed once by a static solve ([`static_stiffness`]): plates fix
//! the axial displacement of the two end faces, every other degree of freedom
//! is free. For a lattice of axis-aligned edges alone this reduces to the
//! closed form K1 = nx ny / (nz - 1) (nz nodes along the axis); the face
//! diagonals make it stiffer and couple the axes (Poisson effect), which is
//! why the solve is needed. `damping_n_s_per_m` maps to the per-spring
//! dashpot the same way (c = damping / K1).

use super::contact::{Frame, Obstacle, ObstacleWrench};
use crate::field::FieldError;
use nalgebra::{Isometry3, Matrix3, Point3, UnitQuaternion, Vector3};

/// The smallest side a sponge may have, m (at or below: no sponge).
pub const MIN_SIZE_M: f64 = 1e-9;
/// The largest side, m.
pub const MAX_SIZE_M: f64 = 1e3;
/// The smallest mass, kg.
pub const MIN_MASS_KG: f64 = 1e-9;

/// What a scene says about the sponge.
#[derive(Debug, Clone, PartialEq)]
pub struct SpongeParams {
    /// Outer size (x, y, z) in the sponge frame, m, node spheres included.
    pub size_m: Vector3<f64>,
    /// Nodes along x, y, z (each >= 2).
    pub resolution: [usize; 3],
    /// Total mass, kg.
    pub mass_kg: f64,
    /// Compression stiffness along the grasp axis, N/m (see module docs).
    pub stiffness_n_per_m: f64,
    /// Compression damping along the grasp axis, N s/m.
    pub damping_n_s_per_m: f64,
    /// Coulomb friction coefficient against pads and ground.
    pub friction: f64,
    /// Grasp axis in the sponge frame: 0 = x, 1 = y, 2 = z.
    pub grasp_axis: usize,
    /// Node sphere radius, m (default: a quarter of the smallest spacing).
    pub node_radius_m: Option<f64>,
    /// Penalty stiffness of one node's contact, N/m (default: 20 times the
    /// sponge stiffness shared over the nodes of one grasp face).
    pub contact_stiffness_n_per_m: Option<f64>,
    /// Pose of the sponge frame (its centre) in the world at rest.
    pub world_from_sponge: Isometry3<f64>,
}

/// One spring-damper between two nodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    /// First node.
    pub a: usize,
    /// Second node.
    pub b: usize,
    /// Rest length, m.
    pub rest_m: f64,
}

impl Spring {
    /// True if the two springs have a node in common.
    pub fn shares_a_node(&self, other: &Spring) -> bool {
        self.a == other.a || self.a == other.b || self.b == other.a || self.b == other.b
    }
}

/// The constant part of a sponge: lattice, masses, spring constants, contact
/// parameters.
#[derive(Debug, Clone)]
pub struct SpongeModel {
    /// The parameters it was built from.
    pub params: SpongeParams,
    /// Rest positions in the sponge frame, m.
    pub rest_local: Vec<Vector3<f64>>,
    /// Node masses (equal), kg.
    pub node_mass_kg: Vec<f64>,
    /// Springs (edges and face diagonals).
    pub springs: Vec<Spring>,
    /// Stiffness of every spring, N/m.
    pub spring_k_n_per_m: f64,
    /// Dashpot of every spring, N s/m.
    pub spring_c_n_s_per_m: f64,
    /// Node sphere radius, m.
    pub node_radius_m: f64,
    /// Contact penalty stiffness per node, N/m.
    pub contact_k_n_per_m: f64,
    /// Contact damping per node, N s/m.
    pub contact_c_n_s_per_m: f64,
    /// Nodes of the face at the negative end of the grasp axis.
    pub face_minus: Vec<usize>,
    /// Nodes of the face at the positive end of the grasp axis.
    pub face_plus: Vec<usize>,
    /// Rest distance between the two grasp faces' node planes, m.
    pub rest_thickness_m: f64,
    /// Largest stable substep of the explicit integration, s.
    pub max_stable_dt_s: f64,
    /// `springs` in the order the step sweeps them (see [`sweep_order`]),
    /// built by [`Self::new`]: a model with other springs is built anew.
    springs_in_sweep_order: Vec<Spring>,
}

/// Up to this many simultaneous contacts per node keep a friction anchor.
const MAX_CONTACTS_PER_NODE: usize = 4;

/// What a node touches: an obstacle (by index) or the ground plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Touched {
    Obstacle(usize),
    Ground,
}

/// Friction anchor of one node against one obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Anchor {
    obstacle: Touched,
    /// Anchor point in the obstacle's frame (or the world for the ground).
    local: Vector3<f64>,
    /// Touched in the current substep (false between substeps).
    seen: bool,
}

/// The changing part of a sponge.
#[derive(Debug, Clone)]
pub struct SpongeState {
    /// Node positions, world, m.
    pub pos: Vec<Vector3<f64>>,
    /// Node velocities, world, m/s.
    pub vel: Vec<Vector3<f64>>,
    force: Vec<Vector3<f64>>,
    anchors: Vec<[Option<Anchor>; MAX_CONTACTS_PER_NODE]>,
    /// Deepest node penetration into any obstacle or the ground during the
    /// last step, m.
    pub max_penetration_m: f64,
    /// Ground reaction on the sponge during the last step (mean over substeps), N.
    pub ground_force_n: Vector3<f64>,
    /// Spring potential energy at the start of the last substep, J.
    pub elastic_energy_j: f64,
    /// Scratch: per obstacle, its grown swept AABB if it can reach the sponge.
    near: Vec<Option<(Vector3<f64>, Vector3<f64>)>>,
    /// Scratch: the springs' directions and lengths in the current substep.
    spring_geometry: SpringGeometry,
}

impl SpongeModel {
    /// Builds the lattice and derives the spring constants (see module docs).
    pub fn new(params: SpongeParams) -> Result<Self, FieldError> {
        let bad = |field: &str, message: String| FieldError::new(field, message);
        for (a, &n) in params.resolution.iter().enumerate() {
            if n < 2 {
                return Err(bad(
                    "resolution",
                    format!("axis {a} has {n} nodes; every axis needs at least 2"),
                ));
            }
            if n > 64 {
                return Err(bad(
                    "resolution",
                    format!("axis {a} has {n} nodes; at most 64 are supported"),
                ));
            }
        }
        // Sizes and masses at or below a nanometre or a microgram are no
        // sponge: the lattice's stable step would shrink without bound.
        if !params
            .size_m
            .iter()
            .all(|s| s.is_finite() && *s > MIN_SIZE_M && *s <= MAX_SIZE_M)
        {
            return Err(bad(
                "size_m",
                format!(
                    "every side must be a length above {MIN_SIZE_M:e} m and at most {MAX_SIZE_M} m, got {:?}",
                    params.size_m.as_slice()
                ),
            ));
        }
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(field, format!("must be > 0, got {v}")))
            }
        };
        positive("mass_kg", params.mass_kg)?;
        if params.mass_kg <= MIN_MASS_KG {
            return Err(bad(
                "mass_kg",
                format!("must be above {MIN_MASS_KG:e} kg, got {}", params.mass_kg),
            ));
        }
        positive("stiffness_n_per_m", params.stiffness_n_per_m)?;
        if !(params.damping_n_s_per_m.is_finite() && params.damping_n_s_per_m >= 0.0) {
            return Err(bad(
                "damping_n_s_per_m",
                format!("must be >= 0, got {}", params.damping_n_s_per_m),
            ));
        }
        if !(params.friction.is_finite() && params.friction >= 0.0) {
            return Err(bad(
                "friction",
                format!("must be >= 0, got {}", params.friction),
            ));
        }
        if params.grasp_axis > 2 {
            return Err(bad("grasp_axis", "must be x, y or z".into()));
        }
        let [nx, ny, nz] = params.resolution;
        let n = [nx, ny, nz];
        let spacing0: Vec<f64> = (0..3)
            .map(|a| params.size_m[a] / (n[a] - 1) as f64)
            .collect();
        let radius = match params.node_radius_m {
            Some(r) => {
                positive("node_radius_m", r)?;
                r
            }
            None => 0.25 * spacing0.iter().cloned().fold(f64::INFINITY, f64::min),
        };
        let span: Vec<f64> = (0..3).map(|a| params.size_m[a] - 2.0 * radius).collect();
        if span.iter().any(|s| *s <= 0.0) {
            return Err(bad(
                "node_radius_m",
                format!(
                    "{radius} m is too large for a sponge of size {:?}",
                    params.size_m.as_slice()
                ),
            ));
        }
        let idx = |i: usize, j: usize, k: usize| i + nx * (j + ny * k);
        let mut rest_local = Vec::with_capacity(nx * ny * nz);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let c = [i, j, k];
                    let p = Vector3::from_fn(|a, _| {
                        -0.5 * span[a] + span[a] * c[a] as f64 / (n[a] - 1) as f64
                    });
                    rest_local.push(p);
                }
            }
        }
        // Equal node masses: the stable substep is set by the lightest node,
        // and volume-weighted lumping would make corner nodes 8x lighter than
        // interior ones for no gain in the grasp's physics.
        let node_mass_kg = vec![params.mass_kg / rest_local.len() as f64; rest_local.len()];

        let mut springs = Vec::new();
        let mut add = |a: usize, b: usize| {
            springs.push(Spring {
                a,
                b,
                rest_m: (rest_local[a] - rest_local[b]).norm(),
            });
        };
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let (xi, yj, zk) = (i + 1 < nx, j + 1 < ny, k + 1 < nz);
                    if xi {
                        add(idx(i, j, k), idx(i + 1, j, k));
                    }
                    if yj {
                        add(idx(i, j, k), idx(i, j + 1, k));
                    }
                    if zk {
                        add(idx(i, j, k), idx(i, j, k + 1));
                    }
                    if xi && yj {
                        add(idx(i, j, k), idx(i + 1, j + 1, k));
                        add(idx(i + 1, j, k), idx(i, j + 1, k));
                    }
                    if xi && zk {
                        add(idx(i, j, k), idx(i + 1, j, k + 1));
                        add(idx(i + 1, j, k), idx(i, j, k + 1));
                    }
                    if yj && zk {
                        add(idx(i, j, k), idx(i, j + 1, k + 1));
                        add(idx(i, j + 1, k), idx(i, j, k + 1));
                    }
                }
            }
        }
        let axis = params.grasp_axis;
        let coord = |node: usize| -> usize {
            let (i, j, k) = (node % nx, (node / nx) % ny, node / (nx * ny));
            [i, j, k][axis]
        };
        let face_minus: Vec<usize> = (0..rest_local.len()).filter(|&v| coord(v) == 0).collect();
        let face_plus: Vec<usize> = (0..rest_local.len())
            .filter(|&v| coord(v) == n[axis] - 1)
            .collect();
        let unit = static_stiffness(&rest_local, &springs, 1.0, axis, &face_minus, &face_plus);
        let spring_k = params.stiffness_n_per_m / unit;
        let spring_c = params.damping_n_s_per_m / unit;
        let contact_k = match params.contact_stiffness_n_per_m {
            Some(k) => {
                positive("contact_stiffness_n_per_m", k)?;
                k
            }
            None => 20.0 * params.stiffness_n_per_m / face_plus.len() as f64,
        };
        let m_min = node_mass_kg.iter().cloned().fold(f64::INFINITY, f64::min);
        // Critical damping ratio 0.5 for a node on a contact.
        let contact_c = 2.0 * 0.5 * (contact_k * m_min).sqrt();
        // Stability of symplectic Euler needs omega dt < 2 and (c/m) dt < 2.
        // Gershgorin bounds omega^2 by 2 k_tot / m, k_tot a node's summed
        // spring stiffness plus its contact stiffness (normal and tangential
        // contact springs act along orthogonal directions, so one k_c), so
        // dt = 0.9 sqrt(m / k_tot) keeps omega dt <= 1.27 (and the energy
        // error of the explicit scheme, of order (omega dt)^2, small). The contact dashpot
        // (to a rigid surface, c/m per node) is bounded the same way; spring
        // dashpots are integrated exactly (see `step`) and set no limit.
        // The bound's slack matters: the lattice's own largest eigenvalue is
        // about 2/3 of Gershgorin's, but a node held by two contacts adds
        // their explicit dashpots, and a damped step needs
        // (omega dt)^2 + 2 (c/m) dt < 4; a substep sized on the tight
        // eigenvalue alone breaks that (three contacts on a node are not
        // covered either way: see docs/performance.md).
        let mut k_node = vec![0.0; rest_local.len()];
        for s in &springs {
            k_node[s.a] += spring_k;
            k_node[s.b] += spring_k;
        }
        let mut max_dt = f64::INFINITY;
        for (v, &m) in node_mass_kg.iter().enumerate() {
            let k_tot = k_node[v] + contact_k;
            max_dt = max_dt.min(0.9 * (m / k_tot).sqrt());
            if contact_c > 0.0 {
                max_dt = max_dt.min(m / contact_c);
            }
        }
        let rest_thickness_m = span[axis];
        let springs_in_sweep_order = sweep_order(&springs, rest_local.len())
            .into_iter()
            .map(|i| springs[i])
            .collect();
        Ok(Self {
            params,
            rest_local,
            node_mass_kg,
            springs,
            spring_k_n_per_m: spring_k,
            spring_c_n_s_per_m: spring_c,
            node_radius_m: radius,
            contact_k_n_per_m: contact_k,
            contact_c_n_s_per_m: contact_c,
            face_minus,
            face_plus,
            rest_thickness_m,
            max_stable_dt_s: max_dt,
            springs_in_sweep_order,
        })
    }

    /// The springs as polylines through the nodes (node indices), each
    /// spring exactly one segment of one polyline: a greedy path cover that
    /// goes straight on where it can, so lattice lines become one polyline
    /// each. Drawing these instead of one two-point strip per spring halves
    /// the points a recording stores for the same picture.
    pub fn spring_paths(&self) -> Vec<Vec<usize>> {
        let n = self.num_nodes();
        let mut adjacent: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        for (i, s) in self.springs.iter().enumerate() {
            adjacent[s.a].push((i, s.b));
            adjacent[s.b].push((i, s.a));
        }
        let mut used = vec![false; self.springs.len()];
        let dir =
            |from: usize, to: usize| (self.rest_local[to] - self.rest_local[from]).normalize();
        // From the path's last two nodes, the unused spring that turns least.
        let extend = |path: &mut Vec<usize>, used: &mut Vec<bool>| {
            while let [.., prev, last] = path[..] {
                let heading = dir(prev, last);
                let next = adjacent[last]
                    .iter()
                    .filter(|(i, _)| !used[*i])
                    .max_by(|x, y| {
                        heading
                            .dot(&dir(last, x.1))
                            .total_cmp(&heading.dot(&dir(last, y.1)))
                    });
                let Some(&(i, to)) = next else { break };
                used[i] = true;
                path.push(to);
            }
        };
        let mut paths = Vec::new();
        for (i, s) in self.springs.iter().enumerate() {
            if used[i] {
                continue;
            }
            used[i] = true;
            let mut forward = vec![s.a, s.b];
            extend(&mut forward, &mut used);
            let mut backward = vec![s.b, s.a];
            extend(&mut backward, &mut used);
            backward.reverse();
            backward.extend_from_slice(&forward[2..]);
            paths.push(backward);
        }
        paths
    }

    /// Number of nodes.
    pub fn num_nodes(&self) -> usize {
        self.rest_local.len()
    }

    /// Substeps of the sponge integration for a simulation step `dt_s`
    /// (at least `min_substeps`).
    pub fn substeps_for(&self, dt_s: f64, min_substeps: usize) -> usize {
        ((dt_s / self.max_stable_dt_s).ceil() as usize)
            .max(min_substeps)
            .max(1)
    }

    /// The sponge at rest at its scene pose.
    pub fn rest_state(&self) -> SpongeState {
        let pose = &self.params.world_from_sponge;
        let n = self.num_nodes();
        SpongeState {
            pos: self
                .rest_local
                .iter()
                .map(|p| pose.transform_point(&Point3::from(*p)).coords)
                .collect(),
            vel: vec![Vector3::zeros(); n],
            force: vec![Vector3::zeros(); n],
            anchors: vec![[None; MAX_CONTACTS_PER_NODE]; n],
            max_penetration_m: 0.0,
            ground_force_n: Vector3::zeros(),
            elastic_energy_j: 0.0,
            near: Vec::new(),
            spring_geometry: SpringGeometry::with_springs(self.springs.len()),
        }
    }

    /// Total mass, kg.
    pub fn mass_kg(&self) -> f64 {
        self.params.mass_kg
    }
}

/// Sponge stiffness between two plates along `axis` for springs of constant
/// `k`: the plates fix the axial displacement of `face_minus` (0) and
/// `face_plus` (-1 m); all other degrees of freedom are free (frictionless
/// plates). Solves the linear statics K u = 0 on the free DOFs by conjugate
/// gradients and returns the plate force per metre, N/m.
pub fn static_stiffness(
    rest: &[Vector3<f64>],
    springs: &[Spring],
    k: f64,
    axis: usize,
    face_minus: &[usize],
    face_plus: &[usize],
) -> f64 {
    let n = rest.len();
    let dof = 3 * n;
    // Per-spring 3x3 blocks k u u^T.
    let blocks: Vec<Matrix3<f64>> = springs
        .iter()
        .map(|s| {
            let u = (rest[s.b] - rest[s.a]).normalize();
            u * u.transpose() * k
        })
        .collect();
    let mut fixed = vec![false; dof];
    let mut u = vec![0.0; dof];
    for &v in face_minus {
        fixed[3 * v + axis] = true;
    }
    for &v in face_plus {
        fixed[3 * v + axis] = true;
        u[3 * v + axis] = -1.0;
    }
    let apply = |x: &[f64], out: &mut [f64]| {
        out.iter_mut().for_each(|o| *o = 0.0);
        for (s, b) in springs.iter().zip(&blocks) {
            let d = Vector3::new(
                x[3 * s.b] - x[3 * s.a],
                x[3 * s.b + 1] - x[3 * s.a + 1],
                x[3 * s.b + 2] - x[3 * s.a + 2],
            );
            let f = b * d;
            for r in 0..3 {
                out[3 * s.a + r] -= f[r];
                out[3 * s.b + r] += f[r];
            }
        }
    };
    // Solve K_ff x_f = -K_fc u_c with CG; a tiny diagonal shift removes the
    // lateral rigid-body modes the free plates leave.
    let eps = 1e-9 * k;
    let mut ku = vec![0.0; dof];
    apply(&u, &mut ku);
    let mut x = vec![0.0; dof];
    let mut r: Vec<f64> = (0..dof)
        .map(|i| if fixed[i] { 0.0 } else { -ku[i] })
        .collect();
    let mut p = r.clone();
    let mut ap = vec![0.0; dof];
    let mut rr: f64 = r.iter().map(|v| v * v).sum();
    let rr0 = rr.max(f64::MIN_POSITIVE);
    for _ in 0..(20 * dof + 100) {
        if rr <= 1e-26 * rr0 {
            break;
        }
        apply(&p, &mut ap);
        for i in 0..dof {
            ap[i] = if fixed[i] { 0.0 } else { ap[i] + eps * p[i] };
        }
        let pap: f64 = p.iter().zip(&ap).map(|(a, b)| a * b).sum();
        let alpha = rr / pap;
        for i in 0..dof {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        let rr_new: f64 = r.iter().map(|v| v * v).sum();
        let beta = rr_new / rr;
        rr = rr_new;
        for i in 0..dof {
            p[i] = r[i] + beta * p[i];
        }
    }
    for i in 0..dof {
        if fixed[i] {
            x[i] = u[i];
        }
    }
    let mut f = vec![0.0; dof];
    apply(&x, &mut f);
    // Internal force on the moved face; the plate pushes with the opposite.
    let plate: f64 = face_plus.iter().map(|&v| f[3 * v + axis]).sum();
    plate.abs()
}

/// What the sponge observes of itself after a step.
#[derive(Debug, Clone, PartialEq)]
pub struct SpongeObservation {
    /// Mass-weighted centroid, world, m.
    pub centroid_m: Vector3<f64>,
    /// Best-fit rotation of the rest shape onto the current one (Kabsch).
    pub orientation: UnitQuaternion<f64>,
    /// As [`SpongeShape::compression_m`].
    pub compression_m: f64,
    /// Spring potential energy of the current positions, J.
    pub elastic_energy_j: f64,
    /// Kinetic energy, J.
    pub kinetic_energy_j: f64,
    /// As [`SpongeShape::grasp_axis_world`].
    pub grasp_axis_world: Vector3<f64>,
}

/// The cheap per-step part of [`SpongeObservation`] (no rotation fit).
#[derive(Debug, Clone, PartialEq)]
pub struct SpongeShape {
    /// Mass-weighted centroid, world, m.
    pub centroid_m: Vector3<f64>,
    /// Rest thickness minus current thickness along the grasp axis, m.
    pub compression_m: f64,
    /// Grasp axis in the world: from the minus face's centroid to the plus
    /// face's, unit.
    pub grasp_axis_world: Vector3<f64>,
    /// Spring potential energy at the end of the last step, J.
    pub elastic_energy_j: f64,
}

impl SpongeState {
    /// Centroid, compression, grasp axis and elastic energy, in O(nodes).
    pub fn observe_shape(&self, model: &SpongeModel) -> SpongeShape {
        let mut c = Vector3::zeros();
        for (p, m) in self.pos.iter().zip(&model.node_mass_kg) {
            c += p * *m;
        }
        let mean = |face: &[usize]| {
            face.iter().map(|&v| self.pos[v]).sum::<Vector3<f64>>() / face.len() as f64
        };
        let span = mean(&model.face_plus) - mean(&model.face_minus);
        let thickness = span.norm();
        SpongeShape {
            centroid_m: c / model.params.mass_kg,
            compression_m: model.rest_thickness_m - thickness,
            grasp_axis_world: if thickness > 0.0 {
                span / thickness
            } else {
                Vector3::zeros()
            },
            elastic_energy_j: self.elastic_energy_j,
        }
    }

    /// Centroid, orientation, compression and energies.
    pub fn observe(&self, model: &SpongeModel) -> SpongeObservation {
        let shape = self.observe_shape(model);
        let c = shape.centroid_m;
        let m_tot = model.params.mass_kg;
        let ke: f64 = self
            .vel
            .iter()
            .zip(&model.node_mass_kg)
            .map(|(v, m)| 0.5 * m * v.norm_squared())
            .sum();
        // Kabsch: H = sum m (r_i - r_c)(x_i - c)^T, R = V U^T from H = U S V^T.
        let rc = model
            .rest_local
            .iter()
            .zip(&model.node_mass_kg)
            .map(|(r, m)| r * *m)
            .sum::<Vector3<f64>>()
            / m_tot;
        let mut h = Matrix3::zeros();
        for ((p, r), m) in self
            .pos
            .iter()
            .zip(&model.rest_local)
            .zip(&model.node_mass_kg)
        {
            h += (r - rc) * (p - c).transpose() * *m;
        }
        let svd = h.svd(true, true);
        let (u, vt) = (
            svd.u.unwrap_or_else(Matrix3::identity),
            svd.v_t.unwrap_or_else(Matrix3::identity),
        );
        let mut d = Matrix3::identity();
        if (vt.transpose() * u.transpose()).determinant() < 0.0 {
            d[(2, 2)] = -1.0;
        }
        let orientation = UnitQuaternion::from_matrix(&(vt.transpose() * d * u.transpose()));
        // Elastic energy of the current positions (the shape's value is the
        // one stored at the start of the last substep).
        let elastic_energy_j = model
            .springs
            .iter()
            .map(|s| {
                0.5 * model.spring_k_n_per_m
                    * ((self.pos[s.b] - self.pos[s.a]).norm() - s.rest_m).powi(2)
            })
            .sum();
        SpongeObservation {
            centroid_m: c,
            orientation,
            compression_m: shape.compression_m,
            elastic_energy_j,
            kinetic_energy_j: ke,
            grasp_axis_world: shape.grasp_axis_world,
        }
    }

    /// Advances the sponge by `dt_s` in `substeps` symplectic-Euler substeps
    /// under `gravity`, touching `obstacles` (moving rigidly with their
    /// start-of-step velocities) and, if `ground_z` is set, the plane
    /// z = ground_z. Adds the time-averaged reaction wrench on every obstacle
    /// to `wrenches` (same order as `obstacles`), and its time-averaged
    /// impedance ([`ObstacleWrench::impedance`]): how that wrench falls as
    /// the obstacle's twist grows during the step.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        model: &SpongeModel,
        dt_s: f64,
        substeps: usize,
        gravity: &Vector3<f64>,
        obstacles: &[Obstacle],
        ground_z: Option<f64>,
        wrenches: &mut [ObstacleWrench],
    ) {
        let h = dt_s / substeps as f64;
        let w_avg = 1.0 / substeps as f64;
        let (k, c) = (model.spring_k_n_per_m, model.spring_c_n_s_per_m);
        // Node masses are equal (see SpongeModel::new): one decay factor.
        let m_node = model.node_mass_kg[0];
        let inv_m = 1.0 / m_node;
        let m_half = 0.5 * m_node; // reduced mass of two equal nodes
        let damp_fraction = 1.0 - (-c * 2.0 * inv_m * h).exp();
        let damp_gain = damp_fraction * m_half * inv_m;
        let r = model.node_radius_m;
        let contact = ContactLaw {
            k: model.contact_k_n_per_m,
            c: model.contact_c_n_s_per_m,
            mu: model.params.friction,
            implicit_dt_s: IMPLICIT_STIFFNESS_FRACTION * dt_s,
        };
        self.max_penetration_m = 0.0;
        self.ground_force_n = Vector3::zeros();
        // Sponge bounding box for a cheap obstacle pre-filter.
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for p in &self.pos {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        // Per obstacle: its swept AABB grown by the node radius (a per-node
        // pre-filter), or None if it cannot reach any node this step (nodes
        // move at most max |v| dt from where they are).
        let node_travel = self
            .vel
            .iter()
            .map(|v| v.norm_squared())
            .fold(0.0, f64::max)
            .sqrt()
            * dt_s;
        let (lo, hi) = (
            lo - Vector3::repeat(node_travel),
            hi + Vector3::repeat(node_travel),
        );
        let mut near = std::mem::take(&mut self.near);
        near.clear();
        near.extend(obstacles.iter().map(|o| {
            let (box_lo, box_hi) = o.swept_aabb(dt_s, r);
            let overlaps = (0..3).all(|a| box_lo[a] <= hi[a] && box_hi[a] >= lo[a]);
            overlaps.then_some((box_lo, box_hi))
        }));
        for sub in 0..substeps {
            let t = sub as f64 * h;
            for (f, m) in self.force.iter_mut().zip(&model.node_mass_kg) {
                *f = gravity * *m;
            }
            // Springs: elastic forces, and the dashpots integrated exactly
            // spring by spring (the relative speed along a spring decays by
            // exp(-c (1/ma + 1/mb) h); momentum is kept and no substep is too
            // long for it), applied to the velocities before the kick.
            let elastic = spring_pass(
                &model.springs_in_sweep_order,
                &mut self.spring_geometry,
                &self.pos,
                &mut self.vel,
                &mut self.force,
                k,
                if c > 0.0 { damp_gain } else { 0.0 },
            );
            if sub + 1 == substeps {
                self.elastic_energy_j = elastic;
            }
            for (oi, o) in obstacles.iter().enumerate() {
                let Some((box_lo, box_hi)) = near[oi] else {
                    continue;
                };
                let pose = o.pose_at(t);
                let frame = Frame::of(&pose);
                for v in 0..self.pos.len() {
                    let x = self.pos[v];
                    if (0..3).any(|a| x[a] < box_lo[a] || x[a] > box_hi[a]) {
                        continue;
                    }
                    let Some((surface, normal, signed)) = o.closest(&pose, &frame, &x) else {
                        continue;
                    };
                    let depth = r - signed;
                    if depth <= 0.0 {
                        continue;
                    }
                    let v_rel = self.vel[v] - o.point_velocity(&pose, &surface);
                    let (f, gain) = contact.force(
                        &mut self.anchors[v],
                        Touched::Obstacle(oi),
                        &frame,
                        &surface,
                        &normal,
                        &v_rel,
                        depth,
                    );
                    self.force[v] += f;
                    wrenches[oi].add(-f * w_avg, &surface);
                    wrenches[oi].add_impedance(
                        gain.normal * w_avg,
                        gain.tangent * w_avg,
                        &normal,
                        &(surface - o.center_m),
                    );
                    self.max_penetration_m = self.max_penetration_m.max(depth);
                }
            }
            if let Some(z0) = ground_z {
                let identity = Frame::identity();
                for v in 0..self.pos.len() {
                    let x = self.pos[v];
                    let depth = r - (x.z - z0);
                    if depth <= 0.0 {
                        continue;
                    }
                    let surface = Vector3::new(x.x, x.y, z0);
                    let (f, _) = contact.force(
                        &mut self.anchors[v],
                        Touched::Ground,
                        &identity,
                        &surface,
                        &Vector3::z(),
                        &self.vel[v],
                        depth,
                    );
                    self.force[v] += f;
                    self.ground_force_n += f * w_avg;
                    self.max_penetration_m = self.max_penetration_m.max(depth);
                }
            }
            // Contacts not touched this substep release their anchors; the
            // others are marked unseen for the next one.
            for anchors in self.anchors.iter_mut() {
                for slot in anchors.iter_mut() {
                    match slot {
                        Some(a) if a.seen => a.seen = false,
                        Some(_) => *slot = None,
                        None => {}
                    }
                }
            }
            for (vel, (f, m)) in self
                .vel
                .iter_mut()
                .zip(self.force.iter().zip(&model.node_mass_kg))
            {
                *vel += f * (h / m);
            }
            for (p, vel) in self.pos.iter_mut().zip(&self.vel) {
                *p += vel * h;
            }
        }
        self.near = near;
    }

    /// True if any node position or velocity is not finite.
    pub fn has_non_finite(&self) -> bool {
        self.pos
            .iter()
            .chain(&self.vel)
            .any(|v| !v.iter().all(|x| x.is_finite()))
    }
}

/// How many springs back the sweep looks for a shared node (see
/// [`sweep_order`]).
const SWEEP_WINDOW: usize = 4;

/// An order of `springs` for the substep's sweep that gives the same numbers,
/// bit for bit, as sweeping them in their own order, and that the processor
/// runs faster.
///
/// The dashpot impulses are applied spring after spring (a Gauss-Seidel
/// sweep) and the forces are summed node by node, so two springs that share
/// a node must keep their relative order; two that share none touch
/// disjoint numbers and commute exactly. In the lattice's own order,
/// neighbouring springs share a node, and each one waits for the velocity
/// the one before it wrote. This order keeps every
/// sharing pair's order and, among the springs free to go next, takes the
/// first that shares no node with the last [`SWEEP_WINDOW`] taken (else the
/// one whose last shared node lies furthest back), so the processor overlaps
/// their chains.
fn sweep_order(springs: &[Spring], num_nodes: usize) -> Vec<usize> {
    use std::collections::{BTreeSet, VecDeque};
    // Per node, the springs touching it, in order; a spring may go when it
    // heads both of its nodes' queues.
    let mut queue: Vec<VecDeque<usize>> = vec![VecDeque::new(); num_nodes];
    for (i, s) in springs.iter().enumerate() {
        queue[s.a].push_back(i);
        queue[s.b].push_back(i);
    }
    let heads = |queue: &[VecDeque<usize>], i: usize| {
        let s = springs[i];
        queue[s.a].front() == Some(&i) && queue[s.b].front() == Some(&i)
    };
    let mut ready: BTreeSet<usize> = (0..springs.len()).filter(|&i| heads(&queue, i)).collect();
    let mut order = Vec::with_capacity(springs.len());
    while !ready.is_empty() {
        // How many springs back the last one sharing a node with spring i
        // is (SWEEP_WINDOW + 1 if none in the window): the larger, the
        // longer the processor has to finish that one first.
        let distance = |i: usize| {
            order
                .iter()
                .rev()
                .take(SWEEP_WINDOW)
                .position(|&j: &usize| springs[i].shares_a_node(&springs[j]))
                .map_or(SWEEP_WINDOW + 1, |back| back + 1)
        };
        let mut pick = *ready.first().expect("ready is not empty");
        let mut best = 0;
        for &i in &ready {
            let d = distance(i);
            if d > best {
                (pick, best) = (i, d);
                if d > SWEEP_WINDOW {
                    break;
                }
            }
        }
        ready.remove(&pick);
        order.push(pick);
        let s = springs[pick];
        for node in [s.a, s.b] {
            queue[node].pop_front();
            if let Some(&next) = queue[node].front()
                && heads(&queue, next)
            {
                ready.insert(next);
            }
        }
    }
    order
}

/// Per spring (in sweep order), its direction and length at the start of a
/// substep: structure of arrays, so that the square roots and divisions run
/// as packed vector instructions, apart from the sweep that needs them.
#[derive(Debug, Clone, Default)]
struct SpringGeometry {
    /// Unit direction from node a to node b, world.
    ux: Vec<f64>,
    uy: Vec<f64>,
    uz: Vec<f64>,
    /// Length, m.
    len_m: Vec<f64>,
}

impl SpringGeometry {
    fn with_springs(n: usize) -> Self {
        Self {
            ux: vec![0.0; n],
            uy: vec![0.0; n],
            uz: vec![0.0; n],
            len_m: vec![0.0; n],
        }
    }

    /// Fills in every spring's direction and length from `pos`, with the
    /// same operations as `Vector3::norm` and `d * (1 / l)` (the sweep then
    /// gives the numbers of a spring-by-spring computation, bit for bit).
    fn update(&mut self, springs: &[Spring], pos: &[Vector3<f64>]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: this processor has AVX2 (checked just above).
            return unsafe { self.update_avx2(springs, pos) };
        }
        self.update_any_cpu(springs, pos);
    }

    /// [`Self::update`] with 4-wide square roots and divisions. The numbers
    /// are the same: both are correctly rounded IEEE operations, and Rust
    /// never fuses a multiply and an add on its own.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn update_avx2(&mut self, springs: &[Spring], pos: &[Vector3<f64>]) {
        self.update_any_cpu(springs, pos);
    }

    #[inline(always)]
    fn update_any_cpu(&mut self, springs: &[Spring], pos: &[Vector3<f64>]) {
        let n = springs.len();
        if self.len_m.len() != n {
            *self = Self::with_springs(n);
        }
        let (ux, uy, uz, len) = (
            &mut self.ux[..n],
            &mut self.uy[..n],
            &mut self.uz[..n],
            &mut self.len_m[..n],
        );
        for (i, s) in springs.iter().enumerate() {
            let d = pos[s.b] - pos[s.a];
            ux[i] = d.x;
            uy[i] = d.y;
            uz[i] = d.z;
        }
        for i in 0..n {
            let (x, y, z) = (ux[i], uy[i], uz[i]);
            let l = (x * x + y * y + z * z).sqrt();
            let inv = 1.0 / l;
            len[i] = l;
            ux[i] = x * inv;
            uy[i] = y * inv;
            uz[i] = z * inv;
        }
    }
}

/// One substep of the springs: adds their elastic forces to `force`, applies
/// their dashpot impulses to `vel` spring after spring (both ends move
/// towards each other by `damp_gain` times their relative speed along the
/// spring, so it falls by twice that), returns the elastic energy.
fn spring_pass(
    springs: &[Spring],
    geometry: &mut SpringGeometry,
    pos: &[Vector3<f64>],
    vel: &mut [Vector3<f64>],
    force: &mut [Vector3<f64>],
    k: f64,
    damp_gain: f64,
) -> f64 {
    geometry.update(springs, pos);
    let g = &*geometry;
    let mut elastic = 0.0;
    for (i, s) in springs.iter().enumerate() {
        let l = g.len_m[i];
        if l <= 1e-12 {
            continue;
        }
        let u = Vector3::new(g.ux[i], g.uy[i], g.uz[i]);
        let stretch = l - s.rest_m;
        let f = u * (k * stretch);
        force[s.a] += f;
        force[s.b] -= f;
        let rate = (vel[s.b] - vel[s.a]).dot(&u);
        let dv = u * (rate * damp_gain);
        vel[s.a] += dv;
        vel[s.b] -= dv;
        elastic += 0.5 * k * stretch * stretch;
    }
    elastic
}

/// The fraction of a step over which the obstacle-side linearization of a
/// contact counts its springs as dampers (see `ContactGain`): 1 is the
/// backward Euler of the springs at the end of the step.
pub const IMPLICIT_STIFFNESS_FRACTION: f64 = 1.0;

/// The contact law of a node: penalty normal force plus stick-slip friction.
struct ContactLaw {
    k: f64,
    c: f64,
    mu: f64,
    /// `IMPLICIT_STIFFNESS_FRACTION` times the plant step, s.
    implicit_dt_s: f64,
}

/// How fast a contact's force on the obstacle falls as the obstacle's
/// point speeds up by 1 m/s during the step, N s/m: its dashpot plus its
/// spring over the step (c + k dt), along the normal while the normal force
/// acts, and across it scaled by the friction's grip (a sliding contact's
/// force is mu F_n whatever the speed; the grip fades it in continuously,
/// so a contact at the edge of sliding, sticking one step and slipping the
/// next, does not switch it on and off). The plant treats that part of the
/// reaction implicitly on the touched body (`Plant::apply_contact_damping`).
#[derive(Debug, Clone, Copy, Default)]
struct ContactGain {
    normal: f64,
    tangent: f64,
}

impl ContactLaw {
    /// Force on a node at `depth` inside a surface with outward `normal`,
    /// moving at `v_rel` relative to it, and its [`ContactGain`].
    #[allow(clippy::too_many_arguments)]
    fn force(
        &self,
        anchors: &mut [Option<Anchor>; MAX_CONTACTS_PER_NODE],
        obstacle: Touched,
        frame: &Frame,
        surface: &Vector3<f64>,
        normal: &Vector3<f64>,
        v_rel: &Vector3<f64>,
        depth: f64,
    ) -> (Vector3<f64>, ContactGain) {
        let fnrm = (self.k * depth - self.c * v_rel.dot(normal)).max(0.0);
        let (ft, grip) = friction(
            anchors, obstacle, frame, surface, normal, v_rel, fnrm, self.k, self.c, self.mu,
        );
        let g = self.c + self.k * self.implicit_dt_s;
        let gain = if fnrm > 0.0 {
            ContactGain {
                normal: g,
                tangent: g * grip,
            }
        } else {
            ContactGain::default()
        };
        (normal * fnrm + ft, gain)
    }
}

/// Stick-slip friction with an anchor fixed on the obstacle: a tangential
/// spring-damper to the anchor, capped at mu F_n, the anchor dragged along
/// when the cap is reached. Also its grip, 1 - |f_t| / (mu F_n) before
/// the cap (0 while it slides): how much of the anchor spring's response
/// to a change of speed is left before the cap takes over.
#[allow(clippy::too_many_arguments)]
fn friction(
    anchors: &mut [Option<Anchor>; MAX_CONTACTS_PER_NODE],
    obstacle: Touched,
    frame: &Frame,
    surface: &Vector3<f64>,
    normal: &Vector3<f64>,
    v_rel: &Vector3<f64>,
    fnrm: f64,
    kt: f64,
    ct: f64,
    mu: f64,
) -> (Vector3<f64>, f64) {
    if mu <= 0.0 || fnrm <= 0.0 {
        return (Vector3::zeros(), 0.0);
    }
    let local_of = |w: &Vector3<f64>| frame.to_local(w);
    let slot = match anchors
        .iter()
        .position(|a| a.is_some_and(|a| a.obstacle == obstacle))
    {
        Some(i) => i,
        None => match anchors.iter().position(Option::is_none) {
            Some(i) => {
                anchors[i] = Some(Anchor {
                    obstacle,
                    local: local_of(surface),
                    seen: true,
                });
                i
            }
            None => {
                // No room for an anchor: kinetic friction only.
                let vt = v_rel - normal * v_rel.dot(normal);
                let s = vt.norm();
                let f = if s > 1e-9 {
                    -vt / s * (mu * fnrm).min(ct * s)
                } else {
                    Vector3::zeros()
                };
                return (f, 0.0);
            }
        },
    };
    let a = anchors[slot].as_mut().expect("slot filled above");
    a.seen = true;
    let anchor_world = frame.to_world(&a.local);
    let d = surface - anchor_world;
    let dt = d - normal * d.dot(normal);
    let vt = v_rel - normal * v_rel.dot(normal);
    let mut ft = -dt * kt - vt * ct;
    let cap = mu * fnrm;
    let norm = ft.norm();
    let grip = (1.0 - norm / cap).max(0.0);
    if norm > cap {
        ft *= cap / norm;
        // Slide: put the anchor where the spring alone gives the cap.
        let dir = if dt.norm() > 1e-15 {
            dt / dt.norm()
        } else {
            -ft / cap
        };
        let new_anchor = surface - dir * (cap / kt);
        a.local = local_of(&new_anchor);
    }
    (ft, grip)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn lattice(resolution: [usize; 3]) -> SpongeModel {
        SpongeModel::new(SpongeParams {
            size_m: Vector3::new(0.1, 0.12, 0.11),
            resolution,
            mass_kg: 0.05,
            stiffness_n_per_m: 200.0,
            damping_n_s_per_m: 2.0,
            friction: 0.8,
            grasp_axis: 2,
            node_radius_m: None,
            contact_stiffness_n_per_m: None,
            world_from_sponge: Isometry3::translation(0.0, 0.0, 0.5),
        })
        .expect("a valid sponge")
    }

    #[test]
    fn the_sweep_order_keeps_the_order_of_every_pair_that_shares_a_node() {
        for resolution in [
            [2, 2, 2],
            [4, 4, 4],
            [3, 5, 2],
            [6, 2, 4],
            [8, 8, 8],
            [12, 12, 12],
        ] {
            let model = lattice(resolution);
            let order = sweep_order(&model.springs, model.num_nodes());
            let mut seen = vec![false; model.springs.len()];
            for &i in &order {
                assert!(!seen[i], "{resolution:?}: spring {i} twice");
                seen[i] = true;
            }
            assert!(
                seen.iter().all(|&s| s),
                "{resolution:?}: a spring is missing"
            );
            let mut position = vec![0; order.len()];
            for (p, &i) in order.iter().enumerate() {
                position[i] = p;
            }
            for i in 0..model.springs.len() {
                for j in i + 1..model.springs.len() {
                    if model.springs[i].shares_a_node(&model.springs[j]) {
                        assert!(
                            position[i] < position[j],
                            "{resolution:?}: springs {i} and {j} share a node and swapped"
                        );
                    }
                }
            }
            // What the order is for: neighbours in it rarely share a node
            // (a 2 x 2 x 2 lattice is too small to leave a choice).
            if model.num_nodes() < 27 {
                continue;
            }
            let adjacent_sharing = |springs: &[Spring]| {
                springs
                    .windows(2)
                    .filter(|w| w[0].shares_a_node(&w[1]))
                    .count()
            };
            let before = adjacent_sharing(&model.springs);
            let after = adjacent_sharing(&model.springs_in_sweep_order);
            assert!(
                after * 8 < before,
                "{resolution:?}: {after} neighbours share a node in the sweep, {before} in the lattice's order"
            );
        }
    }

    #[test]
    fn a_substep_in_the_sweep_order_gives_the_bits_of_the_lattice_order() {
        let model = lattice([5, 4, 3]);
        let mut state = model.rest_state();
        // A deterministic jumble of positions and velocities.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut next = || rand::Rng::random::<f64>(&mut rng) - 0.5;
        for (p, v) in state.pos.iter_mut().zip(state.vel.iter_mut()) {
            *p += Vector3::new(next(), next(), next()) * 0.01;
            *v = Vector3::new(next(), next(), next());
        }
        let run = |springs: &[Spring]| {
            let mut vel = state.vel.clone();
            let mut force = vec![Vector3::repeat(0.25); state.pos.len()];
            let mut geometry = SpringGeometry::default();
            let energy = spring_pass(
                springs,
                &mut geometry,
                &state.pos,
                &mut vel,
                &mut force,
                model.spring_k_n_per_m,
                0.3,
            );
            (vel, force, energy)
        };
        // The arrays hold what the spring-by-spring formulas give.
        let mut geometry = SpringGeometry::default();
        geometry.update(&model.springs_in_sweep_order, &state.pos);
        for (i, s) in model.springs_in_sweep_order.iter().enumerate() {
            let d = state.pos[s.b] - state.pos[s.a];
            let l = d.norm();
            let u = d * (1.0 / l);
            assert_eq!(geometry.len_m[i].to_bits(), l.to_bits(), "spring {i}");
            let arrays = [geometry.ux[i], geometry.uy[i], geometry.uz[i]];
            for (a, b) in arrays.iter().zip(u.iter()) {
                assert_eq!(a.to_bits(), b.to_bits(), "spring {i}");
            }
        }
        let (vel_a, force_a, energy_a) = run(&model.springs);
        let (vel_b, force_b, energy_b) = run(&model.springs_in_sweep_order);
        let bits = |v: &[Vector3<f64>]| {
            v.iter()
                .flat_map(|x| x.iter().map(|c| c.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&vel_a), bits(&vel_b));
        assert_eq!(bits(&force_a), bits(&force_b));
        // The energy is summed in another order: equal to rounding.
        assert!(
            (energy_a - energy_b).abs() <= 1e-12 * energy_a,
            "{energy_a} {energy_b}"
        );
        assert!(energy_a > 0.0);
    }
}
