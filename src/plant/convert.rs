//! nalgebra (the model's maths) <-> glam (rapier 0.36 and parry's public maths).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Pose, Rotation, Vector};

/// nalgebra vector -> glam.
#[inline]
pub fn vec_to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// glam vector -> nalgebra.
#[inline]
pub fn vec_from_glam(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// nalgebra rotation -> glam quaternion.
#[inline]
pub fn rot_to_glam(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i, q.j, q.k, q.w)
}

/// glam quaternion -> nalgebra rotation.
#[inline]
pub fn rot_from_glam(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(q.w, q.x, q.y, q.z))
}

/// nalgebra isometry -> rapier pose.
#[inline]
pub fn iso_to_pose(iso: &Isometry3<f64>) -> Pose {
    Pose::from_parts(
        vec_to_glam(&iso.translation.vector),
        rot_to_glam(&iso.rotation),
    )
}

/// rapier pose -> nalgebra isometry.
#[inline]
pub fn iso_from_pose(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(vec_from_glam(p.translation)),
        rot_from_glam(p.rotation),
    )
}
