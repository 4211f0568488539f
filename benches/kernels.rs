//! Model kernels (FK, Jacobian, CRBA, RNEA, Coriolis matrix, all at once,
//! task space) on the shipped arms and the 6-DOF UR-like fixture; each
//! kernel runs its own forward kinematics, as a caller would. And the
//! sponge lattice's step (1 ms) at 4^3, 8^3 and 12^3 nodes, free and
//! squeezed between two plates: its cost per node.

use coteleop::model::{RobotModel, TaskAxes, TaskSpace, dynamics, kinematics};
use coteleop::plant::contact::{Obstacle, ObstacleWrench, ShapeBounds};
use coteleop::plant::sponge::SpongeModel;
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

/// paper_sim's sponge (its scene, the resolution set to `n`^3 nodes) at
/// its scene pose, and two plates squeezing it 5 mm on each grasp face.
fn sponge_and_plates(n: usize) -> (SpongeModel, Vec<Obstacle>) {
    let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper_sim.toml");
    let loaded = coteleop::scene::load(&scene, &[format!("sponge.resolution=[{n},{n},{n}]")])
        .expect("paper_sim loads");
    let model = coteleop::scene::compile(&loaded)
        .expect("paper_sim compiles")
        .sponge
        .expect("paper_sim has a sponge");
    let p = &model.params;
    let axis = p.grasp_axis;
    let squeeze_m = 0.005;
    let plate_half_m = 0.005;
    // Plates overhanging the sponge by half its size on every side.
    let mut plate_half = p.size_m;
    plate_half[axis] = plate_half_m;
    let plate = |side: f64| {
        let mut offset = Vector3::zeros();
        offset[axis] = side * (0.5 * p.size_m[axis] - squeeze_m + plate_half_m);
        let world_from_shape =
            p.world_from_sponge * Isometry3::translation(offset.x, offset.y, offset.z);
        let shape = SharedShape::cuboid(plate_half.x, plate_half.y, plate_half.z);
        Obstacle {
            bounds: ShapeBounds::of(&shape),
            shape,
            center_m: world_from_shape.translation.vector,
            world_from_shape,
            linear_velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
        }
    };
    let plates = vec![plate(-1.0), plate(1.0)];
    (model, plates)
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
            wrenches.iter_mut().for_each(ObstacleWrench::clear);
            held.step(&model, dt, substeps, &gravity, &plates, None, &mut wrenches);
        }
        assert!(
            wrenches.iter().all(|w| w.contacts > 0),
            "the plates do not touch the {n}^3 sponge"
        );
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
