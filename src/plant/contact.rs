//! Obstacles the sponge touches (robot colliders, test plates) and the
//! wrenches it returns to them.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::SharedShape;

use super::convert::{iso_to_pose, vec_from_glam, vec_to_glam};

/// Bounding volumes of a shape in its own frame, computed once per shape:
/// the world AABB of a step is then a box transform (parry's AABB of a
/// cylinder or convex mesh goes through support maps, ~0.3 us per call).
/// For a box also its half extents, so closest points are found in closed
/// form rather than through parry's shape dispatch and quaternion poses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeBounds {
    /// Half extents of the shape if it is a cuboid, m.
    pub cuboid_half_extents_m: Option<Vector3<f64>>,
    /// Radius of a sphere about the shape origin that contains it, m.
    pub radius_m: f64,
    /// Centre of the local AABB, m.
    pub center_m: Vector3<f64>,
    /// Half extents of the local AABB, m.
    pub half_extents_m: Vector3<f64>,
}

impl ShapeBounds {
    /// The bounds of `shape`.
    pub fn of(shape: &SharedShape) -> Self {
        let aabb = shape.compute_local_aabb();
        let (lo, hi) = (vec_from_glam(aabb.mins), vec_from_glam(aabb.maxs));
        Self {
            cuboid_half_extents_m: shape.as_cuboid().map(|c| vec_from_glam(c.half_extents)),
            radius_m: shape.compute_local_bounding_sphere().radius,
            center_m: (lo + hi) / 2.0,
            half_extents_m: (hi - lo) / 2.0,
        }
    }

    /// World AABB (mins, maxs) of the local AABB at `pose`: contains the
    /// shape, at most sqrt(3) times wider than its tight world AABB.
    pub fn world_aabb(&self, pose: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let c = pose * nalgebra::Point3::from(self.center_m);
        let half = pose.rotation.to_rotation_matrix().matrix().abs() * self.half_extents_m;
        (c.coords - half, c.coords + half)
    }
}

/// A pose as a rotation matrix and a translation: transforms a point in 15
/// operations where a unit quaternion takes about 30 (the sponge transforms
/// several points per node contact).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Rotation, world from local.
    pub rotation: Matrix3<f64>,
    /// Origin of the local frame in the world, m.
    pub translation: Vector3<f64>,
}

impl Frame {
    /// The frame of `pose`.
    pub fn of(pose: &Isometry3<f64>) -> Self {
        Self {
            rotation: *pose.rotation.to_rotation_matrix().matrix(),
            translation: pose.translation.vector,
        }
    }

    /// The world frame.
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// A local point in the world.
    pub fn to_world(&self, local: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * local + self.translation
    }

    /// A world point in the local frame.
    pub fn to_local(&self, world: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.tr_mul(&(world - self.translation))
    }
}

/// Closest point of the surface of a box centred on its frame's origin with
/// `half` extents to the world point `x`: (surface point, outward normal
/// towards `x`, signed distance, negative inside; inside, the nearest face),
/// or None for a point on the surface (within 1e-12 m), as from parry's
/// projection, which gives no direction there.
fn cuboid_closest(
    frame: &Frame,
    half: &Vector3<f64>,
    x: &Vector3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    let local = frame.to_local(x);
    let clamped = local.zip_map(half, |p, h| p.clamp(-h, h));
    if clamped != local {
        let d = local - clamped;
        let dist = d.norm();
        if dist < 1e-12 {
            return None;
        }
        let normal = frame.rotation * (d / dist);
        return Some((frame.to_world(&clamped), normal, dist));
    }
    // Inside: leave through the face with the least depth.
    let depth = half - local.abs();
    let axis = depth.imin();
    if depth[axis] < 1e-12 {
        return None;
    }
    let sign = if local[axis] >= 0.0 { 1.0 } else { -1.0 };
    let mut surface = local;
    surface[axis] = sign * half[axis];
    let normal = frame.rotation.column(axis) * sign;
    Some((frame.to_world(&surface), normal, -depth[axis]))
}

/// A rigid shape moving with a constant twist over one step.
#[derive(Clone)]
pub struct Obstacle {
    /// Parry shape in its local frame (shared, cheap to clone).
    pub shape: SharedShape,
    /// World pose of the shape at the start of the step.
    pub world_from_shape: Isometry3<f64>,
    /// Point the angular velocity is about (the body's centre of mass), world.
    pub center_m: Vector3<f64>,
    /// Linear velocity of `center_m`, m/s.
    pub linear_velocity: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// The shape's bounding volumes ([`ShapeBounds::of`] the shape).
    pub bounds: ShapeBounds,
}

impl Obstacle {
    /// The shape pose `t` seconds into the step.
    pub fn pose_at(&self, t: f64) -> Isometry3<f64> {
        if t == 0.0 {
            return self.world_from_shape;
        }
        let c = self.center_m;
        let rot = UnitQuaternion::from_scaled_axis(self.angular_velocity * t);
        Isometry3::from_parts(Translation3::from(c + self.linear_velocity * t), rot)
            * Isometry3::from_parts(Translation3::from(-c), UnitQuaternion::identity())
            * self.world_from_shape
    }

    /// Velocity of the material point at world position `p` when the shape is
    /// at `pose`.
    pub fn point_velocity(&self, pose: &Isometry3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
        let c_now =
            self.center_m + (pose.translation.vector - self.world_from_shape.translation.vector);
        self.linear_velocity + self.angular_velocity.cross(&(p - c_now))
    }

    /// Closest surface point to `x`, the outward normal there (towards `x`)
    /// and the signed distance (negative inside), the shape at `pose`
    /// (`frame` is the same pose).
    pub fn closest(
        &self,
        pose: &Isometry3<f64>,
        frame: &Frame,
        x: &Vector3<f64>,
    ) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
        if let Some(half) = &self.bounds.cuboid_half_extents_m {
            return cuboid_closest(frame, half, x);
        }
        let proj = self
            .shape
            .project_point(&iso_to_pose(pose), vec_to_glam(x), false);
        let surface = vec_from_glam(proj.point);
        let d = x - surface;
        let dist = d.norm();
        if dist < 1e-12 {
            return None;
        }
        if proj.is_inside {
            Some((surface, -d / dist, -dist))
        } else {
            Some((surface, d / dist, dist))
        }
    }

    /// World AABB of the shape over the step (swept by its motion), grown by
    /// `margin`.
    pub fn swept_aabb(&self, dt_s: f64, margin: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (lo, hi) = self.bounds.world_aabb(&self.world_from_shape);
        let c = self.world_from_shape.translation.vector;
        let sweep = (self.linear_velocity.norm()
            + self.angular_velocity.norm() * ((c - self.center_m).norm() + self.bounds.radius_m))
            * dt_s;
        let grow = Vector3::repeat(margin + sweep);
        (lo - grow, hi + grow)
    }
}

/// Force and torque (about the world origin) accumulated on one obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObstacleWrench {
    /// Total force, N, world.
    pub force_n: Vector3<f64>,
    /// Total torque about the world origin, N m.
    pub torque_origin_nm: Vector3<f64>,
    /// Sum of |f| p over contacts, to locate a mean contact point.
    weighted_point: Vector3<f64>,
    weight: f64,
    /// Number of node contacts summed (over substeps).
    pub contacts: usize,
    /// The contacts' impedance seen from the obstacle, 6 x 6, symmetric
    /// positive semi-definite: the wrench (force; torque about the
    /// obstacle's centre of mass at the start of the step) the contacts
    /// lose per unit twist (linear velocity of that centre; angular
    /// velocity) the obstacle gains during the step, beyond the
    /// start-of-step motion they were computed against; N s/m, N s, N m s.
    pub impedance: Matrix6<f64>,
}

impl ObstacleWrench {
    /// Adds a contact at `rho` from the obstacle's centre of mass whose
    /// force falls by `normal` N s/m per m/s of the obstacle point's
    /// velocity along the unit `n` and by `tangent` across it.
    pub fn add_impedance(
        &mut self,
        normal: f64,
        tangent: f64,
        n: &Vector3<f64>,
        rho: &Vector3<f64>,
    ) {
        if normal <= 0.0 && tangent <= 0.0 {
            return;
        }
        // G = tangent I + (normal - tangent) n n^T, and the point's
        // velocity is L (v, w) with L = [I, -[rho]x]: Z += L^T G L.
        let g = Matrix3::identity() * tangent + n * n.transpose() * (normal - tangent);
        let s = rho.cross_matrix();
        let gs = g * s;
        let z = &mut self.impedance;
        let mut tl = z.fixed_view_mut::<3, 3>(0, 0);
        tl += g;
        let mut tr = z.fixed_view_mut::<3, 3>(0, 3);
        tr -= gs;
        let mut bl = z.fixed_view_mut::<3, 3>(3, 0);
        bl -= gs.transpose();
        let mut br = z.fixed_view_mut::<3, 3>(3, 3);
        br -= s * gs;
    }

    /// Adds a force `f` acting at world point `p`.
    pub fn add(&mut self, f: Vector3<f64>, p: &Vector3<f64>) {
        self.force_n += f;
        self.torque_origin_nm += p.cross(&f);
        let w = f.norm();
        self.weighted_point += p * w;
        self.weight += w;
        self.contacts += 1;
    }

    /// Force-weighted mean contact point, if any contact.
    pub fn mean_point(&self) -> Option<Vector3<f64>> {
        (self.weight > 0.0).then(|| self.weighted_point / self.weight)
    }

    /// Torque about `point`.
    pub fn torque_about(&self, point: &Vector3<f64>) -> Vector3<f64> {
        self.torque_origin_nm - point.cross(&self.force_n)
    }

    /// Back to zero.
    pub fn clear(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The accumulated impedance is L^T G L summed over contacts, L the
    /// map from the obstacle's twist to the contact point's velocity.
    #[test]
    fn impedance_is_the_contacts_quadratic_form() {
        let contacts = [
            (
                3.0,
                1.5,
                Vector3::new(0.0, 0.6, 0.8),
                Vector3::new(0.02, -0.05, 0.03),
            ),
            (
                2.0,
                0.0,
                Vector3::new(1.0, 0.0, 0.0),
                Vector3::new(-0.04, 0.01, 0.0),
            ),
            (
                0.5,
                0.5,
                Vector3::new(0.0, 0.0, -1.0),
                Vector3::new(0.1, 0.2, -0.3),
            ),
        ];
        let mut w = ObstacleWrench::default();
        let mut want = Matrix6::zeros();
        for (normal, tangent, n, rho) in contacts {
            w.add_impedance(normal, tangent, &n, &rho);
            let g = Matrix3::identity() * tangent + n * n.transpose() * (normal - tangent);
            let mut l = nalgebra::Matrix3x6::zeros();
            l.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&Matrix3::identity());
            l.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&(-rho.cross_matrix()));
            want += l.transpose() * g * l;
        }
        let err = (w.impedance - want).abs().max();
        assert!(err < 1e-14, "{err}\n{}\n{want}", w.impedance);
        assert!((w.impedance - w.impedance.transpose()).abs().max() < 1e-15);
    }
}
