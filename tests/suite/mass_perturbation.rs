//! Model uncertainty (paper eq. 60): scaling link masses scales M and g; the
//! seeded random perturbation stays within +-p, repeats for a seed and
//! changes with it.

use crate::common::{crate_path, mass_matrix};
use coteleop::model::{MassPerturbation, ModelError, RobotModel, dynamics};

fn two_link() -> RobotModel {
    let mut m = RobotModel::from_urdf_file(crate_path("robots/two_link.urdf"), None).unwrap();
    m.set_gravity(nalgebra::Vector3::new(0.0, -9.81, 0.0));
    m
}

fn gravity(m: &RobotModel, q: &[f64]) -> nalgebra::DVector<f64> {
    let mut d = m.make_data();
    dynamics::gravity(m, &mut d, q).unwrap();
    d.gravity.clone()
}

#[test]
fn uniform_scale_scales_m_and_g() {
    let m = two_link();
    let (p, f) = m
        .perturbed(&MassPerturbation::Scale {
            factor: 1.5,
            links: vec![],
        })
        .unwrap();
    assert!(f.iter().all(|&x| x == 1.5));
    let q = [0.3, 0.8];
    assert!((mass_matrix(&p, &q) - mass_matrix(&m, &q) * 1.5).amax() < 1e-14);
    assert!((gravity(&p, &q) - gravity(&m, &q) * 1.5).amax() < 1e-14);
}

#[test]
fn scaling_one_link_changes_only_that_link() {
    let m = two_link();
    let (p, _) = m
        .perturbed(&MassPerturbation::Scale {
            factor: 0.5,
            links: vec!["link2".into()],
        })
        .unwrap();
    let l1 = m.link_index("link1").unwrap();
    let l2 = m.link_index("link2").unwrap();
    assert_eq!(p.links[l1].inertia.mass, 0.5);
    assert_eq!(p.links[l2].inertia.mass, 0.25);
    // M22 only depends on link 2: it halves.
    let q = [0.1, 0.2];
    assert!((mass_matrix(&p, &q)[(1, 1)] - 0.5 * mass_matrix(&m, &q)[(1, 1)]).abs() < 1e-15);
}

#[test]
fn random_perturbation_is_bounded_seeded_and_varies() {
    let m = two_link();
    let pert = |seed| MassPerturbation::Random {
        fraction: 0.5,
        seed,
        links: vec![],
    };
    let (a, fa) = m.perturbed(&pert(7)).unwrap();
    let (_, fa2) = m.perturbed(&pert(7)).unwrap();
    let (b, fb) = m.perturbed(&pert(8)).unwrap();
    assert_eq!(fa, fa2, "same seed, same factors");
    assert_ne!(fa, fb, "different seeds, different factors");
    for f in fa.iter().chain(&fb) {
        assert!((0.5..=1.5).contains(f), "{f}");
    }
    let q = [0.3, -0.4];
    assert!((mass_matrix(&a, &q) - mass_matrix(&b, &q)).amax() > 1e-6);
    // Over many seeds the factors fill the +-50 % band (paper eq. 60).
    let all: Vec<f64> = (0..200)
        .flat_map(|s| m.perturbed(&pert(s)).unwrap().1)
        .collect();
    let (lo, hi) = all
        .iter()
        .fold((2.0f64, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
    assert!(lo < 0.55 && hi > 1.45, "band [{lo}, {hi}]");
}

#[test]
fn bad_perturbations_are_errors() {
    let m = two_link();
    for p in [
        MassPerturbation::Scale {
            factor: 0.0,
            links: vec![],
        },
        MassPerturbation::Scale {
            factor: f64::NAN,
            links: vec![],
        },
        MassPerturbation::Random {
            fraction: 1.0,
            seed: 0,
            links: vec![],
        },
        MassPerturbation::Random {
            fraction: -0.1,
            seed: 0,
            links: vec![],
        },
        MassPerturbation::Scale {
            factor: 2.0,
            links: vec!["nope".into()],
        },
    ] {
        assert!(
            matches!(m.perturbed(&p), Err(ModelError::BadPerturbation { .. })),
            "{p:?} accepted"
        );
    }
}
