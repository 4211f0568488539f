//! Model kernels (FK, Jacobian, CRBA, RNEA, Coriolis matrix, all at once,
//! task space) on the shipped arms and the 6-DOF UR-like fixture.
//! Each kernel runs its own forward kinematics, as a caller would.

use coteleop::model::{RobotModel, TaskAxes, TaskSpace, dynamics, kinematics};
use criterion::{Criterion, criterion_group, criterion_main};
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

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = kernels
}
criterion_main!(benches);
