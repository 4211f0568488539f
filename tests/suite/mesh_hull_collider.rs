//! A collision mesh becomes its convex hull held as the one child of a
//! compound (a compound's world AABB is its local box moved, a hull's is
//! taken over every vertex each step): the compound projects points exactly
//! as the hull does, inside and out, and its world AABB contains the hull's.

use crate::common::{one_robot_plant, temp_dir};
use coteleop::model::RobotModel;
use coteleop::plant::PlantConfig;
use coteleop::plant::convert::{iso_to_pose, vec_to_glam};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn mesh_collider_is_its_hull_with_a_cheap_bounding_box() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // 300 random triangles in an ellipsoid-ish blob: a hull of many vertices.
    let tris: Vec<stl_io::Triangle> = (0..300)
        .map(|_| {
            let mut v = || {
                let d = Vector3::from_fn(|_, _| rng.random_range(-1.0f64..1.0)).normalize();
                let r = rng.random_range(0.8..1.0);
                stl_io::Vertex::new([
                    (0.06 * r * d.x) as f32,
                    (0.03 * r * d.y) as f32,
                    (0.02 * r * d.z) as f32,
                ])
            };
            stl_io::Triangle {
                normal: stl_io::Normal::new([0.0, 0.0, 1.0]),
                vertices: [v(), v(), v()],
            }
        })
        .collect();
    let dir = temp_dir("mesh-hull");
    let mut f = std::fs::File::create(dir.join("blob.stl")).unwrap();
    stl_io::write_stl(&mut f, tris.iter()).unwrap();
    let urdf = dir.join("blob_arm.urdf");
    std::fs::write(
        &urdf,
        r#"<robot name="m"><link name="base"/>
<joint name="j" type="revolute"><parent link="base"/><child link="l"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="100" velocity="5"/></joint>
<link name="l"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
<collision><origin xyz="0.3 0 0" rpy="0.2 0.4 0.1"/><geometry><mesh filename="blob.stl"/></geometry></collision></link></robot>"#,
    )
    .unwrap();
    let model = RobotModel::from_urdf_file(&urdf, None).unwrap();
    let plant = one_robot_plant(
        &model,
        &[0.0],
        PlantConfig {
            dt_s: 1e-3,
            substeps: 1,
            gravity: Vector3::zeros(),
            ground: false,
        },
        true,
    );
    let shape = plant
        .robot_collider_shape(coteleop::control::RobotId::from_index(0), 0)
        .clone();
    let compound = shape.as_compound().expect("a mesh collider is a compound");
    assert_eq!(compound.shapes().len(), 1);
    let (child_pose, hull) = &compound.shapes()[0];
    assert_eq!(*child_pose, Default::default());
    let polyhedron = hull.as_convex_polyhedron().expect("its child is the hull");
    assert!(
        polyhedron.points().len() > 50,
        "{} hull vertices",
        polyhedron.points().len()
    );

    let (mut inside, mut outside) = (0, 0);
    for _ in 0..1000 {
        let pose = Isometry3::from_parts(
            Translation3::from(Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0))),
            UnitQuaternion::from_scaled_axis(Vector3::from_fn(|_, _| rng.random_range(-3.0..3.0))),
        );
        let p = iso_to_pose(&pose);
        // The compound's box contains the hull's tight one.
        let (loose, tight) = (shape.compute_aabb(&p), hull.compute_aabb(&p));
        for a in 0..3 {
            assert!(loose.mins[a] <= tight.mins[a] + 1e-12);
            assert!(loose.maxs[a] >= tight.maxs[a] - 1e-12);
        }
        // Points from inside the blob to a few sizes away project the same.
        let local = Vector3::new(
            rng.random_range(-0.09..0.09),
            rng.random_range(-0.045..0.045),
            rng.random_range(-0.03..0.03),
        );
        let x = vec_to_glam(&(pose * nalgebra::Point3::from(local)).coords);
        let (a, b) = (
            shape.project_point(&p, x, false),
            hull.project_point(&p, x, false),
        );
        assert_eq!(a.is_inside, b.is_inside, "at {x:?}");
        assert!((a.point - b.point).length() < 1e-12, "{a:?} vs {b:?}");
        if b.is_inside {
            inside += 1;
        } else {
            outside += 1;
        }
    }
    assert!(
        inside > 50 && outside > 50,
        "{inside} inside, {outside} outside"
    );
}
