//! The sponge's closed-form closest point on a box (pads, trays, boxes)
//! against parry's point projection on the same cuboid, the path every
//! other shape still takes: random box sizes, poses and points inside,
//! outside and near the surface.

use coteleop::plant::contact::{Frame, Obstacle, ShapeBounds};
use coteleop::plant::convert::{iso_to_pose, vec_to_glam};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn obstacle(shape: SharedShape, pose: Isometry3<f64>) -> Obstacle {
    Obstacle {
        bounds: ShapeBounds::of(&shape),
        shape,
        world_from_shape: pose,
        center_m: pose.translation.vector,
        linear_velocity: Vector3::zeros(),
        angular_velocity: Vector3::zeros(),
    }
}

#[test]
fn cuboid_closest_point_matches_parry_projection() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..2000 {
        let half = Vector3::from_fn(|_, _| rng.random_range(0.005..0.2));
        let shape = SharedShape::cuboid(half.x, half.y, half.z);
        let pose = Isometry3::from_parts(
            Translation3::from(Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0))),
            UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| rng.random_range(-3.0..3.0))),
        );
        let o = obstacle(shape.clone(), pose);
        assert_eq!(o.bounds.cuboid_half_extents_m, Some(half));
        // Points from deep inside to 2x the box size away.
        let local = Vector3::from_fn(|a, _| rng.random_range(-2.0..2.0) * half[a]);
        let x = pose * nalgebra::Point3::from(local);
        let x = x.coords;
        let (surface, normal, signed) = o
            .closest(&pose, &Frame::of(&pose), &x)
            .expect("not on the surface");
        let proj = shape.project_point(&iso_to_pose(&pose), vec_to_glam(&x), false);
        let p = Vector3::new(proj.point.x, proj.point.y, proj.point.z);
        let dist = (x - p).norm();
        let expected_signed = if proj.is_inside { -dist } else { dist };
        let expected_normal = if proj.is_inside {
            (p - x) / dist
        } else {
            (x - p) / dist
        };
        if proj.is_inside {
            inside += 1;
        } else {
            outside += 1;
        }
        assert!(
            (surface - p).norm() < 1e-12,
            "surface {surface:?} vs parry {p:?} (x {x:?}, half {half:?})"
        );
        assert!(
            (signed - expected_signed).abs() < 1e-12,
            "{signed} vs {expected_signed}"
        );
        assert!(
            (normal - expected_normal).norm() < 1e-9,
            "{normal:?} vs {expected_normal:?}"
        );
        assert!((normal.norm() - 1.0).abs() < 1e-12);
    }
    // Both branches were exercised.
    assert!(
        inside > 200 && outside > 200,
        "{inside} inside, {outside} outside"
    );
}

#[test]
fn frame_transforms_match_the_isometry() {
    let pose = Isometry3::from_parts(
        Translation3::new(0.3, -1.2, 0.7),
        UnitQuaternion::from_euler_angles(0.4, -1.1, 2.5),
    );
    let frame = Frame::of(&pose);
    let p = Vector3::new(0.11, -0.42, 0.93);
    let world = (pose * nalgebra::Point3::from(p)).coords;
    assert!((frame.to_world(&p) - world).norm() < 1e-15);
    assert!((frame.to_local(&world) - p).norm() < 1e-15);
}
