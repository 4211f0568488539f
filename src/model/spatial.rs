//! Spatial (6D) algebra, `[angular; linear]`, Featherstone's conventions.
//!
//! All spatial quantities in the kernels are expressed in world axes at the
//! world origin, so no frame transforms are needed between bodies: a body's
//! spatial velocity `v = (w, nu)` gives the velocity of the material point at
//! position `p` as `nu + w x p`.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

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

/// A symmetric spatial inertia (or its time derivative) in compact form:
/// the 6 x 6 matrix `[[rot, [h]x], [[h]x^T, mass 1]]` about the frame origin,
/// with `h` the first moment of mass (m c) and `rot` the rotational inertia
/// about the origin. Sums and products with motions cost a few dozen flops,
/// against 36 multiply-adds per product (and 216 per 6 x 6 product) for the
/// dense matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertiaMatrix {
    /// Mass, kg (0 for a derivative).
    pub mass: f64,
    /// First moment of mass m c, kg m.
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the frame origin, kg m^2 (symmetric).
    pub rot: Matrix3<f64>,
}

impl InertiaMatrix {
    /// The zero matrix.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            rot: Matrix3::zeros(),
        }
    }

    /// The inertia of `body` (given in frame b) seen in frame a, about a's
    /// origin.
    pub fn from_body(body: &SpatialInertia, a_from_b: &Isometry3<f64>) -> Self {
        let r = a_from_b.rotation.to_rotation_matrix();
        let r = r.matrix();
        // The rotation matrix is needed below anyway: use it for the centre
        // of mass too rather than rotating by the quaternion again.
        let c = r * body.com + a_from_b.translation.vector;
        let m = body.mass;
        // R Ic R^T + m (|c|^2 1 - c c^T), filling the upper triangle only.
        let ri = r * body.inertia_com;
        let mc = c * m;
        let c2 = c.norm_squared() * m;
        let mut rot = Matrix3::zeros();
        for i in 0..3 {
            for j in i..3 {
                let v = ri.row(i).dot(&r.row(j)) - mc[i] * c[j] + if i == j { c2 } else { 0.0 };
                rot[(i, j)] = v;
                rot[(j, i)] = v;
            }
        }
        Self {
            mass: m,
            first_moment: mc,
            rot,
        }
    }

    /// `I v` for a motion `v = (w, nu)`: `(rot w + h x nu, m nu - h x w)`.
    #[inline]
    pub fn mul_motion(&self, v: &SpatialVec) -> SpatialVec {
        let (w, nu) = (ang(v), lin(v));
        let h = &self.first_moment;
        spatial(self.rot * w + h.cross(&nu), nu * self.mass - h.cross(&w))
    }

    /// `d/dt I = (v x*) I - I (v xm)` for a rigid body moving with spatial
    /// velocity `v`: mass 0, first moment `w x h + m nu`, rotational part
    /// `[w]x rot - rot [w]x - [nu]x [h]x - [h]x [nu]x`.
    #[inline]
    pub fn derivative(&self, v: &SpatialVec) -> Self {
        let (w, nu) = (ang(v), lin(v));
        let h = self.first_moment;
        // [w]x rot, column by column (cheaper than a product with skew(w)).
        let a = Matrix3::from_columns(&[
            w.cross(&self.rot.column(0).into_owned()),
            w.cross(&self.rot.column(1).into_owned()),
            w.cross(&self.rot.column(2).into_owned()),
        ]);
        // [nu]x [h]x + [h]x [nu]x = h nu^T + nu h^T - 2 (nu . h) 1
        let nh = h * nu.transpose();
        let rot =
            a + a.transpose() - nh - nh.transpose() + Matrix3::identity() * (2.0 * nu.dot(&h));
        Self {
            mass: 0.0,
            first_moment: w.cross(&h) + nu * self.mass,
            rot,
        }
    }

    /// Dense 6 x 6 form.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let hx = skew(&self.first_moment);
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&hx);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx.transpose());
        out.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.mass));
        out
    }
}

impl std::ops::AddAssign for InertiaMatrix {
    fn add_assign(&mut self, o: Self) {
        self.mass += o.mass;
        self.first_moment += o.first_moment;
        self.rot += o.rot;
    }
}

/// A pose from a position (m) and roll, pitch, yaw (rad), as the scene
/// gives bases, pads, objects and the sponge.
pub fn pose_from_xyz_rpy(xyz: &[f64; 3], rpy: &[f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

#[cfg(test)]
mod tests {
    //! The compact forms against the dense 6 x 6 definitions.
    use super::*;

    /// Matrix of `v xm .` (6 x 6).
    fn cross_motion_matrix(v: &SpatialVec) -> Matrix6<f64> {
        let mut out = Matrix6::zeros();
        let w = skew(&ang(v));
        let nu = skew(&lin(v));
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&nu);
        out
    }

    /// Matrix of `v x* .` (6 x 6), equal to `-(v xm .)^T`.
    fn cross_force_matrix(v: &SpatialVec) -> Matrix6<f64> {
        let mut out = Matrix6::zeros();
        let w = skew(&ang(v));
        let nu = skew(&lin(v));
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&nu);
        out
    }

    /// Matrix `f x̄*` with `(f x̄*) v = v x* f` for every motion `v` (6 x 6).
    fn cross_force_bar_matrix(f: &SpatialVec) -> Matrix6<f64> {
        let mut out = Matrix6::zeros();
        let n = skew(&ang(f));
        let fl = skew(&lin(f));
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-n));
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-fl));
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-fl));
        out
    }

    fn sample() -> (InertiaMatrix, SpatialVec, SpatialVec) {
        let body = SpatialInertia {
            mass: 1.7,
            com: Vector3::new(0.1, -0.2, 0.3),
            inertia_com: Matrix3::new(0.05, 0.01, -0.002, 0.01, 0.04, 0.003, -0.002, 0.003, 0.03),
        };
        let pose = Isometry3::new(Vector3::new(0.4, 0.5, -0.6), Vector3::new(0.3, -1.1, 0.7));
        let v = SpatialVec::new(0.3, -0.8, 1.2, 0.5, 0.1, -0.9);
        let x = SpatialVec::new(-0.2, 0.4, 0.9, 1.1, -0.3, 0.6);
        (InertiaMatrix::from_body(&body, &pose), v, x)
    }

    #[test]
    fn compact_inertia_matches_dense_forms() {
        let (i, v, x) = sample();
        let dense = i.to_matrix();
        assert!((i.mul_motion(&x) - dense * x).amax() < 1e-14);
        // Idot = (v x*) I - I (v xm)
        let idot = cross_force_matrix(&v) * dense - dense * cross_motion_matrix(&v);
        assert!((i.derivative(&v).to_matrix() - idot).amax() < 1e-14);
        assert!((cross_motion_matrix(&v) * x - cross_motion(&v, &x)).amax() < 1e-15);
        assert!((cross_force_matrix(&v) * x - cross_force(&v, &x)).amax() < 1e-15);
        // x̄*: (f x̄*) v = v x* f, and it is antisymmetric.
        let f = dense * x;
        let bar = cross_force_bar_matrix(&f);
        assert!((bar * v - cross_force(&v, &f)).amax() < 1e-15);
        assert!((bar + bar.transpose()).amax() < 1e-15);
        // The 6 x 6 from SpatialInertia::to_matrix agrees with the compact one.
        let body = SpatialInertia {
            mass: 2.0,
            com: Vector3::new(0.1, 0.2, 0.3),
            inertia_com: Matrix3::identity() * 0.01,
        };
        assert!(
            (body.to_matrix()
                - InertiaMatrix::from_body(&body, &Isometry3::identity()).to_matrix())
            .amax()
                < 1e-15
        );
    }
}
