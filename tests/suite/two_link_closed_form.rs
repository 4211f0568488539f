//! The shipped two-link arm's M, C and g equal the textbook closed form for
//! two uniform rods (Spong, Hutchinson & Vidyasagar, sec. 7.4).

use crate::common::{crate_path, pseudo_random};
use coteleop::model::{RobotModel, dynamics};
use nalgebra::{Matrix2, Vector2, Vector3};

#[test]
fn mass_coriolis_gravity_match_closed_form() {
    let mut model = RobotModel::from_urdf_file(crate_path("robots/two_link.urdf"), None).unwrap();
    // The arm moves in the x-y plane; put gravity in that plane (-y).
    let g0 = 9.81;
    model.set_gravity(Vector3::new(0.0, -g0, 0.0));
    let (m1, m2, l1, l2) = (0.5, 0.5, 0.75, 0.75);
    let (lc1, lc2) = (l1 / 2.0, l2 / 2.0);
    let (i1, i2) = (m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0);
    let mut data = model.make_data();
    for seed in 0..50 {
        let q = pseudo_random(2, seed, 3.0);
        let qd = pseudo_random(2, seed + 100, 3.0);
        dynamics::compute_all(&model, &mut data, &q, &qd).unwrap();
        let (c1, c2, s2, c12) = (q[0].cos(), q[1].cos(), q[1].sin(), (q[0] + q[1]).cos());
        let m = Matrix2::new(
            m1 * lc1 * lc1 + i1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i2,
            m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2,
            m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2,
            m2 * lc2 * lc2 + i2,
        );
        let h = -m2 * l1 * lc2 * s2;
        let c = Matrix2::new(h * qd[1], h * (qd[0] + qd[1]), -h * qd[0], 0.0);
        let g = Vector2::new(
            (m1 * lc1 + m2 * l1) * g0 * c1 + m2 * lc2 * g0 * c12,
            m2 * lc2 * g0 * c12,
        );
        for i in 0..2 {
            assert!(
                (data.gravity[i] - g[i]).abs() < 1e-12,
                "g at {q:?}: {} vs {g}",
                data.gravity
            );
            for j in 0..2 {
                assert!(
                    (data.mass_matrix[(i, j)] - m[(i, j)]).abs() < 1e-12,
                    "M at {q:?}"
                );
                assert!(
                    (data.coriolis[(i, j)] - c[(i, j)]).abs() < 1e-12,
                    "C at {q:?}, {qd:?}"
                );
            }
        }
    }
}

#[test]
fn horizontal_plane_has_no_gravity_torque() {
    // Default gravity is -z, normal to the arm's plane: g(q) = 0.
    let model = RobotModel::from_urdf_file(crate_path("robots/two_link.urdf"), None).unwrap();
    let mut data = model.make_data();
    dynamics::gravity(&model, &mut data, &[0.4, 1.1]).unwrap();
    assert!(data.gravity.amax() < 1e-15, "{}", data.gravity);
}
