//! Obstacles the sponge touches (robot colliders, test plates) and the
//! wrenches it returns to them.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::SharedShape;

use super::convert::{iso_to_pose, vec_from_glam, vec_to_glam};

/// Bounding volumes of a shape in its own frame, computed once per shape:
/// the world AABB of a step is then a box transform (parry's AABB of a
/// cylinder or convex mesh goes through support maps, ~0.3 us per call).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeBounds {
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
    /// and the signed distance (negative inside).
    pub fn closest(
        &self,
        pose: &Isometry3<f64>,
        x: &Vector3<f64>,
    ) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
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
}

impl ObstacleWrench {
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
