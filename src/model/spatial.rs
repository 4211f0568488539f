//! Spatial (6D) algebra, `[angular; linear]`, Featherstone's conventions.
//!
//! All spatial quantities in the kernels are expressed in world axes at the
//! world origin, so no frame transforms are needed between bodies: a body's
//! spatial velocity `v = (w, nu)` gives the velocity of the material point at
//! position `p` as `nu + w x p`.

use nalgebra::{Isometry3, Matrix3, Matrix6, Vector3, Vector6};

/// A spatial motion or force vector `[angular; linear]`.
pub type SpatialVec = Vector6<f64>;

/// Angular part of a spatial vector.
#[inline]
pub fn ang(v: &SpatialVec) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// Linear part of a spatial vector.
#[inline]
pub fn lin(v: &SpatialVec) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}

/// Builds `[angular; linear]`.
#[inline]
pub fn spatial(angular: Vector3<f64>, linear: Vector3<f64>) -> SpatialVec {
    SpatialVec::new(
        angular.x, angular.y, angular.z, linear.x, linear.y, linear.z,
    )
}

/// Skew-symmetric matrix `[a]x` with `[a]x b = a x b`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Motion cross product `v xm m`.
#[inline]
pub fn cross_motion(v: &SpatialVec, m: &SpatialVec) -> SpatialVec {
    let (w, nu) = (ang(v), lin(v));
    let (mw, mnu) = (ang(m), lin(m));
    spatial(w.cross(&mw), w.cross(&mnu) + nu.cross(&mw))
}

/// Force cross product `v x* f`.
#[inline]
pub fn cross_force(v: &SpatialVec, f: &SpatialVec) -> SpatialVec {
    let (w, nu) = (ang(v), lin(v));
    let (n, fl) = (ang(f), lin(f));
    spatial(w.cross(&n) + nu.cross(&fl), w.cross(&fl))
}

/// Matrix of `v xm .` (6 x 6).
pub fn cross_motion_matrix(v: &SpatialVec) -> Matrix6<f64> {
    let mut out = Matrix6::zeros();
    let w = skew(&ang(v));
    let nu = skew(&lin(v));
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&nu);
    out
}

/// Matrix of `v x* .` (6 x 6), equal to `-(v xm .)^T`.
pub fn cross_force_matrix(v: &SpatialVec) -> Matrix6<f64> {
    let mut out = Matrix6::zeros();
    let w = skew(&ang(v));
    let nu = skew(&lin(v));
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&nu);
    out
}

/// Matrix `f x̄*` with `(f x̄*) v = v x* f` for every motion `v` (6 x 6).
pub fn cross_force_bar_matrix(f: &SpatialVec) -> Matrix6<f64> {
    let mut out = Matrix6::zeros();
    let n = skew(&ang(f));
    let fl = skew(&lin(f));
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-n));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-fl));
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-fl));
    out
}

/// Rigid-body inertia: mass, centre of mass and rotational inertia about the
/// centre of mass, all in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialInertia {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, m.
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, kg m^2.
    pub inertia_com: Matrix3<f64>,
}

impl SpatialInertia {
    /// No mass at all.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia_com: Matrix3::zeros(),
        }
    }

    /// The same body seen from another frame: `a_from_b * self` where `self`
    /// is expressed in frame b.
    pub fn transformed(&self, a_from_b: &Isometry3<f64>) -> Self {
        let r = a_from_b.rotation.to_rotation_matrix();
        let r = r.matrix();
        Self {
            mass: self.mass,
            com: a_from_b
                .transform_point(&nalgebra::Point3::from(self.com))
                .coords,
            inertia_com: r * self.inertia_com * r.transpose(),
        }
    }

    /// Sum of two bodies expressed in the same frame (parallel-axis theorem).
    pub fn add(&self, other: &Self) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Self {
                mass: 0.0,
                com: Vector3::zeros(),
                inertia_com: self.inertia_com + other.inertia_com,
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |m: f64, d: Vector3<f64>| -> Matrix3<f64> {
            (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m
        };
        let inertia_com = self.inertia_com
            + shift(self.mass, self.com - com)
            + other.inertia_com
            + shift(other.mass, other.com - com);
        Self {
            mass,
            com,
            inertia_com,
        }
    }

    /// 6 x 6 spatial inertia about the frame origin, `[angular; linear]`:
    /// `[[Ic + m [c]x [c]x^T, m [c]x], [m [c]x^T, m 1]]`.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let c = skew(&self.com);
        let mc = c * self.mass;
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(self.inertia_com + mc * c.transpose()));
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&mc);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&mc.transpose());
        out.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.mass));
        out
    }
}
