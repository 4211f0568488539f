//! Model kernels (FK, Jacobian, CRBA, RNEA, Coriolis matrix, all at once,
//! task space) on the shipped arms and the 6-DOF UR-like fixture; each
//! kernel runs its own forward kinematics, as a caller would. And the
//! sponge lattice's step (1 ms) at 4^3, 8^3 and 12^3 nodes, free and
//! squeezed between two plates: its cost per node.

use coteleop::model::{RobotModel, TaskAxes, TaskSpace, dynamics, kinematics};
use coteleop::plant::contact::{Obstacle, ObstacleWrench, ShapeBounds};
use coteleop::plant::sponge::{SpongeModel, SpongeParams};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Vector3};
use parry3d_f64::shape::SharedShape;
use std::hint::black_box;

fn robots() -> Vec<(&'static str, RobotModel, &'static str)> {
    [
        ("two_link", "robots/two_link.urdf", "xy"),
        ("rrpr", "robots/rrpr.urdf", "xyz"),
        ("ur_like_6dof", "robots/ur_like.urdf", "xyz"),
        ("seven_dof", "robots/seven_dof.urdf", "xyz"),
    ]
    .into_iter()
    .map(|(name, path, axes)| {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
        (
            name,
            RobotModel::from_urdf_file(p, None).expect("robot loads"),
            axes,
        )
    })
    .collect()
}

fn kernels(c: &mut Criterion) {
    for (name, model, axes) in robots() {
        let n = model.dof();
        let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| -0.5 + 0.2 * i as f64).collect();
        let qdd: Vec<f64> = (0..n).map(|i| 0.7 - 0.1 * i as f64).collect();
        let mut data = model.make_data();
        let mut g = c.benchmark_group(name);
        g.bench_function("fk", |b| {
            b.iter(|| kinematics::forward_kinematics(&model, &mut data, black_box(&q)).unwrap())
        });
        g.bench_function("jacobian", |b| {
            b.iter(|| kinematics::jacobian(&model, &mut data, black_box(&q)).unwrap())
        });
        g.bench_function("crba", |b| {
            b.iter(|| dynamics::crba(&model, &mut data, black_box(&q)).unwrap())
        });
        g.bench_function("rnea", |b| {
            b.iter(|| dynamics::rnea(&model, &mut data, black_box(&q), &qd, &qdd).unwrap())
        });
        g.bench_function("coriolis", |b| {
            b.iter(|| dynamics::coriolis_matrix(&model, &mut data, black_box(&q), &qd).unwrap())
        });
        g.bench_function("compute_all", |b| {
            b.iter(|| dynamics::compute_all(&model, &mut data, black_box(&q), &qd).unwrap())
        });
        dynamics::compute_all(&model, &mut data, &q, &qd).unwrap();
        let mut ts = TaskSpace::new(&model, TaskAxes::parse(axes).unwrap()).unwrap();
        g.bench_function("task_space", |b| {
            b.iter(|| ts.compute(black_box(&data)).unwrap())
        });
        g.finish();
    }
}

/// The paper scene's sponge (10 x 10 x 11 cm, 50 g, 200 N/m, 2 N s/m) at
/// `n`^3 nodes, and two plates squeezing it 1 cm along z.
fn sponge_and_plates(n: usize) -> (SpongeModel, Vec<Obstacle>) {
    let model = SpongeModel::new(SpongeParams {
        size_m: Vector3::new(0.1, 0.1, 0.11),
        resolution: [n, n, n],
        mass_kg: 0.05,
        stiffness_n_per_m: 200.0,
        damping_n_s_per_m: 2.0,
        friction: 0.8,
        grasp_axis: 2,
        node_radius_m: None,
        contact_stiffness_n_per_m: None,
        world_from_sponge: Isometry3::translation(0.0, 0.0, 0.5),
    })
    .expect("sponge");
    let plate_half_m = 0.005;
    let plate = |z: f64| {
        let shape = SharedShape::cuboid(0.08, 0.08, plate_half_m);
        Obstacle {
            bounds: ShapeBounds::of(&shape),
            shape,
            world_from_shape: Isometry3::translation(0.0, 0.0, z),
            center_m: Vector3::new(0.0, 0.0, z),
            linear_velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
        }
    };
    // Each face pushed 5 mm in from the sponge's 55 mm half height.
    let face_m = 0.055 - 0.005;
    let centre = |side: f64| 0.5 + side * (face_m + plate_half_m);
    (model, vec![plate(centre(-1.0)), plate(centre(1.0))])
}

fn sponge(c: &mut Criterion) {
    let mut g = c.benchmark_group("sponge");
    let dt = 1e-3;
    let gravity = Vector3::new(0.0, 0.0, -9.81);
    for n in [4usize, 8, 12] {
        let (model, plates) = sponge_and_plates(n);
        let substeps = model.substeps_for(dt, 1);
        let mut wrenches = vec![ObstacleWrench::default(); plates.len()];
        let mut free = model.rest_state();
        g.bench_function(format!("free_{n}^3_{substeps}sub"), |b| {
            b.iter(|| {
                free.step(&model, dt, substeps, &gravity, &[], None, &mut []);
            })
        });
        // Squeezed: settle 0.2 s first so the plates' contacts are on.
        let mut held = model.rest_state();
        for _ in 0..200 {
            held.step(&model, dt, substeps, &gravity, &plates, None, &mut wrenches);
        }
        g.bench_function(format!("squeezed_{n}^3_{substeps}sub"), |b| {
            b.iter(|| {
                wrenches.iter_mut().for_each(ObstacleWrench::clear);
                held.step(
                    &model,
                    dt,
                    substeps,
                    &gravity,
                    black_box(&plates),
                    None,
                    &mut wrenches,
                );
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = kernels, sponge
}
criterion_main!(benches);
