//! The sponge lattice: its static stiffness against a closed form, a
//! quasi-static squeeze between plates matching the stiffness the
//! parameters set (10 %) at 4^3 and 12^3 nodes, return to the rest shape,
//! settling on the ground, no energy growth over 60 s at dt = 1 ms nor at
//! the largest substep the model allows, that substep against the fastest
//! mode of the stiffness matrix in several shapes (dense eigenvalues) and
//! against the damped step's spectral radius with nodes held by two
//! contacts, and the recording's spring polylines drawing every spring
//! exactly once.

use coteleop::plant::contact::{Obstacle, ObstacleWrench, ShapeBounds};
use coteleop::plant::sponge::{SpongeModel, SpongeParams, SpongeState, Spring, static_stiffness};
use nalgebra::{DMatrix, Isometry3, Matrix3, Vector3};
use parry3d_f64::shape::SharedShape;
use rand::SeedableRng;

fn params(stiffness: f64, damping: f64, friction: f64) -> SpongeParams {
    SpongeParams {
        size_m: Vector3::new(0.1, 0.1, 0.1),
        resolution: [4, 4, 4],
        mass_kg: 0.05,
        stiffness_n_per_m: stiffness,
        damping_n_s_per_m: damping,
        friction,
        grasp_axis: 0,
        node_radius_m: None,
        contact_stiffness_n_per_m: None,
        world_from_sponge: Isometry3::translation(0.0, 0.0, 0.5),
    }
}

#[test]
fn static_stiffness_of_an_edge_lattice_is_the_closed_form() {
    // Axis-aligned edges only: nx * ny springs in each of (nz - 1) layers in series.
    let (nx, ny, nz) = (3usize, 4usize, 5usize);
    let idx = |i: usize, j: usize, k: usize| i + nx * (j + ny * k);
    let mut rest = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                rest.push(Vector3::new(
                    i as f64 * 0.02,
                    j as f64 * 0.03,
                    k as f64 * 0.025,
                ));
            }
        }
    }
    let mut springs = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let mut add = |b: usize| {
                    springs.push(Spring {
                        a: idx(i, j, k),
                        b,
                        rest_m: (rest[idx(i, j, k)] - rest[b]).norm(),
                    })
                };
                if i + 1 < nx {
                    add(idx(i + 1, j, k));
                }
                if j + 1 < ny {
                    add(idx(i, j + 1, k));
                }
                if k + 1 < nz {
                    add(idx(i, j, k + 1));
                }
            }
        }
    }
    let minus: Vec<usize> = (0..nx * ny).collect();
    let plus: Vec<usize> = (0..nx * ny).map(|v| v + nx * ny * (nz - 1)).collect();
    let k = 37.0;
    let got = static_stiffness(&rest, &springs, k, 2, &minus, &plus);
    let want = k * (nx * ny) as f64 / (nz - 1) as f64;
    assert!((got - want).abs() < 1e-6 * want, "{got} vs {want}");
}

/// A plate normal to x, 1 cm thick, 30 cm square.
fn plate() -> SharedShape {
    SharedShape::cuboid(0.005, 0.15, 0.15)
}

#[test]
fn quasi_static_squeeze_matches_the_stiffness() {
    squeeze_matches_the_stiffness([4, 4, 4]);
}

/// A finer lattice takes more substeps (three at 12^3) and must keep the
/// stiffness the parameters set.
#[test]
fn quasi_static_squeeze_of_a_fine_lattice_matches_the_stiffness() {
    squeeze_matches_the_stiffness([12, 12, 12]);
}

fn squeeze_matches_the_stiffness(resolution: [usize; 3]) {
    let mut p = params(200.0, 1.0, 0.0);
    p.resolution = resolution;
    let model = SpongeModel::new(p).unwrap();
    let mut state = model.rest_state();
    let dt = 1e-3;
    let sub = model.substeps_for(dt, 1);
    let shape = plate();
    let half = 0.05 + 0.005; // sponge half size + plate half thickness
    let speed = 0.005; // m/s per plate: quasi-static
    let mut samples = Vec::new();
    let mut wrenches = vec![ObstacleWrench::default(); 2];
    // 3 mm per plate: 6 % strain, the small-strain range the stiffness is
    // defined in (at 20 % the lattice's geometric softening reaches ~15 %).
    let steps = 600;
    for s in 0..steps {
        let d = speed * s as f64 * dt;
        let obstacles = [-1.0f64, 1.0].map(|side| Obstacle {
            shape: shape.clone(),
            world_from_shape: Isometry3::translation(side * (half - d), 0.0, 0.5),
            center_m: Vector3::new(side * (half - d), 0.0, 0.5),
            linear_velocity: Vector3::new(-side * speed, 0.0, 0.0),
            angular_velocity: Vector3::zeros(),
            bounds: ShapeBounds::of(&shape),
        });
        wrenches.iter_mut().for_each(ObstacleWrench::clear);
        state.step(
            &model,
            dt,
            sub,
            &Vector3::zeros(),
            &obstacles,
            None,
            &mut wrenches,
        );
        if s % 25 == 0 {
            let obs = state.observe(&model);
            samples.push((
                obs.compression_m,
                wrenches[1].force_n.x,
                -wrenches[0].force_n.x,
            ));
        }
    }
    // Slope of force against compression where both plates push (least squares).
    let pts: Vec<(f64, f64)> = samples
        .iter()
        .filter(|s| s.0 > 0.0005)
        .map(|s| (s.0, 0.5 * (s.1 + s.2)))
        .collect();
    assert!(pts.len() > 5, "too few squeezed samples: {samples:?}");
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    let rel = (slope - 200.0).abs() / 200.0;
    eprintln!(
        "squeeze of {resolution:?} in {sub} substep(s): measured stiffness {slope:.1} N/m for 200 N/m set ({:+.1} %)",
        (slope - 200.0) / 2.0
    );
    assert!(
        rel < 0.10,
        "measured stiffness {slope:.1} N/m vs 200 N/m ({:.1} %)\n{samples:?}",
        rel * 100.0
    );
    // The two plates feel equal and opposite pushes.
    let last = samples.last().unwrap();
    assert!((last.1 - last.2).abs() < 0.05 * last.1.abs(), "{last:?}");
}

/// The lattice's stiffness matrix (3 N x 3 N) with the nodes at `pos`:
/// per spring k (u u^T + (1 - rest / length) (I - u u^T)), the Hessian of
/// its energy.
fn stiffness_matrix(model: &SpongeModel, pos: &[Vector3<f64>]) -> DMatrix<f64> {
    let n = pos.len();
    let mut k = DMatrix::zeros(3 * n, 3 * n);
    for s in &model.springs {
        let d = pos[s.b] - pos[s.a];
        let l = d.norm();
        let uu = (d / l) * (d / l).transpose();
        let h = (uu + (Matrix3::identity() - uu) * (1.0 - s.rest_m / l)) * model.spring_k_n_per_m;
        for (r, c, sign) in [
            (s.a, s.a, 1.0),
            (s.b, s.b, 1.0),
            (s.a, s.b, -1.0),
            (s.b, s.a, -1.0),
        ] {
            let mut block = k.fixed_view_mut::<3, 3>(3 * r, 3 * c);
            block += h * sign;
        }
    }
    k
}

/// The sponge's spring energy plus its kinetic energy, J.
fn elastic_and_kinetic_energy_j(model: &SpongeModel, state: &SpongeState) -> f64 {
    let o = state.observe(model);
    o.elastic_energy_j + o.kinetic_energy_j
}

/// The largest eigenvalue of a symmetric matrix.
fn largest_eigenvalue(m: DMatrix<f64>) -> f64 {
    m.symmetric_eigen().eigenvalues.max()
}

#[test]
fn the_stable_substep_bounds_the_fastest_mode_in_any_shape() {
    for resolution in [[2, 2, 2], [4, 4, 4], [3, 6, 5], [6, 6, 6], [8, 3, 2]] {
        let mut p = params(200.0, 2.0, 0.8);
        p.resolution = resolution;
        let model = SpongeModel::new(p).unwrap();
        // The fastest mode in shapes at rest, stretched and sheared, squashed
        // and twisted, with a contact on every node, never gets past omega
        // dt = 0.9 sqrt(2) at the model's largest substep.
        let c = model.params.world_from_sponge.translation.vector;
        let rest = model.rest_state().pos;
        let shaped = |f: &dyn Fn(Vector3<f64>) -> Vector3<f64>| -> Vec<Vector3<f64>> {
            rest.iter().map(|p| c + f(p - c)).collect()
        };
        let shapes = [
            ("rest", rest.clone()),
            (
                "stretched",
                shaped(&|r| Vector3::new(1.4 * r.x + 0.3 * r.z, 1.2 * r.y, r.z)),
            ),
            (
                "squashed",
                shaped(&|r| Vector3::new(0.7 * r.x, r.y - 0.4 * r.x, 0.8 * r.z + 0.2 * r.y)),
            ),
        ];
        let m = model.node_mass_kg[0];
        for (label, pos) in shapes {
            let lambda = largest_eigenvalue(stiffness_matrix(&model, &pos));
            let omega_dt = ((lambda + model.contact_k_n_per_m) / m).sqrt() * model.max_stable_dt_s;
            eprintln!(
                "{resolution:?} {label}: omega dt {omega_dt:.3} at the largest substep {:.3} ms",
                model.max_stable_dt_s * 1e3
            );
            assert!(
                omega_dt <= 0.9 * 2f64.sqrt() + 1e-9,
                "{resolution:?} {label}: omega dt {omega_dt} at the largest substep"
            );
        }
    }
}

/// The linearized step (symplectic Euler, contact springs and dashpots
/// explicit, the spring dashpots left out: they are integrated exactly and
/// only damp) as a map of (velocities, positions); its spectral radius.
fn step_spectral_radius(model: &SpongeModel, h: f64, contacts_per_node: &[(usize, f64)]) -> f64 {
    let mut k_tot = stiffness_matrix(model, &model.rest_state().pos);
    let n3 = k_tot.nrows();
    let m = model.node_mass_kg[0];
    let mut damping = DMatrix::<f64>::zeros(n3, n3);
    for &(node, contacts) in contacts_per_node {
        for r in 3 * node..3 * node + 3 {
            k_tot[(r, r)] += contacts * model.contact_k_n_per_m;
            damping[(r, r)] += contacts * model.contact_c_n_s_per_m;
        }
    }
    let eye = DMatrix::<f64>::identity(n3, n3);
    let a = &eye - &damping * (h / m);
    let mut step = DMatrix::<f64>::zeros(2 * n3, 2 * n3);
    step.view_mut((0, 0), (n3, n3)).copy_from(&a);
    step.view_mut((0, n3), (n3, n3))
        .copy_from(&(&k_tot * (-h / m)));
    step.view_mut((n3, 0), (n3, n3)).copy_from(&(&a * h));
    step.view_mut((n3, n3), (n3, n3))
        .copy_from(&(&eye - &k_tot * (h * h / m)));
    step.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// A node pinched between two surfaces (a pad and the ground) carries two
/// contacts' springs and explicit dashpots: the largest substep must stay
/// stable for them, not only for the lattice's own fastest mode (a substep
/// sized on that alone is not: see docs/performance.md).
#[test]
fn the_largest_substep_is_stable_with_nodes_held_by_two_contacts() {
    let mut p = params(200.0, 2.0, 0.8);
    p.size_m = Vector3::new(0.1, 0.1, 0.11);
    let model = SpongeModel::new(p).unwrap();
    let h = model.max_stable_dt_s;
    let corner_and_edges = [(0, 2.0), (1, 2.0), (4, 2.0)];
    for (label, contacts) in [
        ("no contact", &[][..]),
        ("two contacts", &corner_and_edges[..]),
    ] {
        let rho = step_spectral_radius(&model, h, contacts);
        eprintln!(
            "4^3 at {:.3} ms, {label}: spectral radius {rho:.6}",
            h * 1e3
        );
        assert!(
            rho <= 1.0 + 1e-6,
            "{label}: the step's spectral radius is {rho}"
        );
    }
    // And the check can fail: at 1.3 times the substep it is unstable.
    let rho = step_spectral_radius(&model, 1.3 * h, &corner_and_edges);
    assert!(rho > 1.01, "1.3 x the substep still stable: {rho}");
}

#[test]
fn at_the_largest_substep_a_fine_lattice_does_not_gain_energy() {
    // Undamped, every mode excited, each step the largest substep the
    // model allows: symplectic Euler's energy swings but does not grow.
    let mut p = params(200.0, 0.0, 0.0);
    p.resolution = [8, 8, 8];
    let model = SpongeModel::new(p).unwrap();
    let run = |h: f64| {
        let mut state = model.rest_state();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let mut next = || rand::Rng::random::<f64>(&mut rng) - 0.5;
        for p in state.pos.iter_mut() {
            *p += Vector3::new(next(), next(), next()) * 2e-3;
        }
        let energy = |s: &SpongeState| elastic_and_kinetic_energy_j(&model, s);
        let e0 = energy(&state);
        let mut window_max = [0.0f64; 5];
        for step in 0..20_000 {
            state.step(&model, h, 1, &Vector3::zeros(), &[], None, &mut []);
            let e = energy(&state);
            if !e.is_finite() {
                window_max[step / 4_000] = f64::INFINITY;
                break;
            }
            window_max[step / 4_000] = window_max[step / 4_000].max(e);
        }
        (e0, window_max)
    };
    let h = model.max_stable_dt_s;
    let (e0, window_max) = run(h);
    eprintln!("8^3 undamped at {h:e} s: E0 = {e0:e} J, max per window {window_max:?}");
    assert!(e0 > 1e-6, "the test must store energy: {e0}");
    // The first window holds the start's transient: compare the last with
    // the second.
    assert!(
        window_max[4] <= 1.01 * window_max[1],
        "energy envelope grew: {window_max:?}"
    );
    // From rest, a mode's energy swings up to 1 / (1 - w h / 2) of its
    // start, 2.75 at w h = 1.27.
    assert!(
        window_max.iter().all(|e| *e < 2.75 * e0),
        "energy not bounded near E0 = {e0}: {window_max:?}"
    );
    // And the check can fail: at 4 times the substep the energy runs away.
    let (e0, window_max) = run(4.0 * h);
    assert!(
        window_max.iter().any(|e| *e > 2.75 * e0),
        "4 x the substep did not blow up: {window_max:?}"
    );
}

#[test]
fn released_sponge_returns_to_rest_shape() {
    let model = SpongeModel::new(params(200.0, 2.0, 0.0)).unwrap();
    let mut state = model.rest_state();
    // Deform: stretch the x coordinate by 10 % and shear.
    let c = model.params.world_from_sponge.translation.vector;
    for p in state.pos.iter_mut() {
        let r = *p - c;
        *p = c + Vector3::new(r.x * 1.1 + 0.2 * r.z, r.y * 0.95, r.z);
    }
    let dt = 1e-3;
    let sub = model.substeps_for(dt, 1);
    for _ in 0..3000 {
        state.step(&model, dt, sub, &Vector3::zeros(), &[], None, &mut []);
    }
    let obs = state.observe(&model);
    // Compare with the rest shape moved by the best-fit rigid motion.
    let worst = state
        .pos
        .iter()
        .zip(&model.rest_local)
        .map(|(p, r)| (p - (obs.centroid_m + obs.orientation * r)).norm())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-4,
        "max node offset from the rest shape {worst:e} m"
    );
    assert!(obs.elastic_energy_j < 1e-8, "{}", obs.elastic_energy_j);
}

#[test]
fn resting_on_the_ground_it_settles() {
    let mut p = params(200.0, 2.0, 0.8);
    p.world_from_sponge = Isometry3::translation(0.0, 0.0, 0.06); // 1 cm drop
    let model = SpongeModel::new(p).unwrap();
    let mut state = model.rest_state();
    let dt = 1e-3;
    let sub = model.substeps_for(dt, 1);
    let g = Vector3::new(0.0, 0.0, -9.81);
    for _ in 0..3000 {
        state.step(&model, dt, sub, &g, &[], Some(0.0), &mut []);
    }
    let obs = state.observe(&model);
    assert!(
        obs.kinetic_energy_j < 1e-9,
        "still moving: {} J",
        obs.kinetic_energy_j
    );
    // Supported by the ground: its reaction carries the weight.
    let weight = 0.05 * 9.81;
    assert!(
        (state.ground_force_n.z - weight).abs() < 0.01 * weight,
        "{} vs {weight}",
        state.ground_force_n.z
    );
    // Centroid a little below the rest centre height (own weight + contact).
    assert!(
        obs.centroid_m.z < 0.05 && obs.centroid_m.z > 0.045,
        "{}",
        obs.centroid_m.z
    );
    assert!(
        obs.centroid_m.xy().norm() < 1e-6,
        "drifted sideways: {}",
        obs.centroid_m
    );
}

#[test]
fn no_energy_growth_over_60_s() {
    // Undamped free vibration: symplectic Euler keeps the energy bounded.
    let model = SpongeModel::new(params(200.0, 0.0, 0.0)).unwrap();
    let mut state = model.rest_state();
    let c = model.params.world_from_sponge.translation.vector;
    for p in state.pos.iter_mut() {
        let r = *p - c;
        *p = c + r * 1.05 + Vector3::new(0.0, 0.1 * r.x, 0.0);
    }
    let dt = 1e-3;
    let sub = model.substeps_for(dt, 1);
    let energy = |s: &SpongeState| elastic_and_kinetic_energy_j(&model, s);
    let e0 = energy(&state);
    // Symplectic Euler conserves a nearby ("shadow") energy exactly; the true
    // energy oscillates around it by O(omega h). No growth means the
    // envelope stays put: the largest energy of the last 10 s is not above
    // that of the first 10 s.
    let mut window_max = [0.0f64; 6];
    for step in 0..60_000 {
        state.step(&model, dt, sub, &Vector3::zeros(), &[], None, &mut []);
        if step % 10 == 0 {
            let w = step / 10_000;
            window_max[w] = window_max[w].max(energy(&state));
        }
    }
    eprintln!(
        "undamped sponge, {sub} substep(s): E0 = {e0:.5} J, max energy per 10 s window {window_max:?}"
    );
    assert!(e0 > 1e-4, "the test must store energy: {e0}");
    assert!(
        window_max[5] <= 1.01 * window_max[0],
        "energy envelope grew: {window_max:?}"
    );
    assert!(
        window_max.iter().all(|e| *e < 1.25 * e0),
        "energy not bounded near E0 = {e0}: {window_max:?}"
    );

    // Damped, on the ground, with friction: the total energy only decreases.
    let mut p = params(200.0, 2.0, 0.8);
    p.world_from_sponge = Isometry3::translation(0.0, 0.0, 0.1);
    let model = SpongeModel::new(p).unwrap();
    let mut state = model.rest_state();
    let g = Vector3::new(0.0, 0.0, -9.81);
    let total = |s: &SpongeState| {
        let o = s.observe(&model);
        o.elastic_energy_j + o.kinetic_energy_j + 0.05 * 9.81 * o.centroid_m.z
    };
    let e0 = total(&state);
    let mut e_prev = e0;
    for step in 0..60_000 {
        state.step(&model, dt, sub, &g, &[], Some(0.0), &mut []);
        if step % 1000 == 999 {
            let e = total(&state);
            assert!(
                e <= e_prev + 1e-6,
                "energy rose from {e_prev} to {e} at step {step}"
            );
            e_prev = e;
        }
    }
    assert!(e_prev < e0);
}

#[test]
fn bad_parameters_name_the_field() {
    // Fields relative to the sponge's table; the compile stage prefixes them.
    let mut p = params(200.0, 1.0, 0.5);
    p.resolution = [1, 4, 4];
    assert_eq!(SpongeModel::new(p).unwrap_err().field, "resolution");
    let mut p = params(-1.0, 1.0, 0.5);
    p.stiffness_n_per_m = -1.0;
    assert_eq!(SpongeModel::new(p).unwrap_err().field, "stiffness_n_per_m");
    let mut p = params(200.0, 1.0, 0.5);
    p.mass_kg = 0.0;
    assert_eq!(SpongeModel::new(p).unwrap_err().field, "mass_kg");
    // Through a scene, the field is the scene's.
    let err = coteleop::scene::load(
        &crate::common::crate_path("scenes/grasp_lift.toml"),
        &["sponge.mass_kg=0".to_string()],
    )
    .and_then(|l| coteleop::scene::compile(&l).map(|_| ()))
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("--set sponge.mass_kg") && err.contains("> 0"),
        "{err}"
    );
}

#[test]
fn spring_paths_draw_every_spring_once() {
    for resolution in [[4, 4, 4], [2, 3, 5], [6, 2, 2]] {
        let mut p = params(200.0, 1.0, 0.0);
        p.resolution = resolution;
        let model = SpongeModel::new(p).unwrap();
        let paths = model.spring_paths();
        let mut segments: Vec<(usize, usize)> = paths
            .iter()
            .flat_map(|path| path.windows(2).map(|w| (w[0].min(w[1]), w[0].max(w[1]))))
            .collect();
        segments.sort_unstable();
        let mut springs: Vec<(usize, usize)> = model
            .springs
            .iter()
            .map(|s| (s.a.min(s.b), s.a.max(s.b)))
            .collect();
        springs.sort_unstable();
        assert_eq!(segments, springs, "{resolution:?}: segments != springs");
        let points: usize = paths.iter().map(Vec::len).sum();
        assert!(
            points * 3 < model.springs.len() * 2 * 2,
            "{resolution:?}: {points} points for {} springs: lattice lines not joined",
            model.springs.len()
        );
    }
}
