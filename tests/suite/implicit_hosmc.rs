//! The implicit discretization of HOSMC: the sign inclusion M s + h k
//! Sgn(s) ∋ p is solved exactly (its optimality conditions hold on random
//! positive definite M); on a mass with a model 40 % wrong and a
//! disturbance, the implicit law reaches s = 0 and then holds T still to
//! rounding while the explicit one chatters by about h k per period; in the
//! reaching phase T moves no faster than the rate bound k; a model heavier
//! than twice the truth is outside its margin (the one-period disturbance
//! estimate overshoots), which the test documents.

use coteleop::control::subsystem::{
    HosmcDiscretization, SubsystemController, SubsystemInput, SubsystemLaw, solve_sign_inclusion,
};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

/// Fixed seed so CI is reproducible (a failure names its case); set
/// PROPTEST_RNG_SEED to explore other cases.
fn config() -> ProptestConfig {
    let default = ProptestConfig::default();
    let rng_seed = match std::env::var("PROPTEST_RNG_SEED") {
        Ok(_) => default.rng_seed,
        Err(_) => proptest::test_runner::RngSeed::Fixed(0x51d1_c0de),
    };
    ProptestConfig {
        cases: 512,
        rng_seed,
        failure_persistence: None,
        ..default
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn the_inclusion_is_solved(
        a in proptest::collection::vec(-1.0f64..1.0, 9),
        p in proptest::collection::vec(-2.0f64..2.0, 3),
        k in proptest::collection::vec(0.0f64..2000.0, 3),
        h in 1e-4f64..1e-2,
    ) {
        let a = DMatrix::from_column_slice(3, 3, &a);
        let m = &a * a.transpose() + DMatrix::identity(3, 3) * 0.1;
        let p = DVector::from_vec(p);
        let k = DVector::from_vec(k);
        let mut s = DVector::zeros(3);
        solve_sign_inclusion(&m, &p, h, &k, &mut s);
        // w = p - M s must be h k_j sign(s_j) where s_j != 0, in
        // [-h k_j, h k_j] where s_j = 0.
        let w = &p - &m * &s;
        let tol = 1e-9 * (1.0 + p.amax());
        for j in 0..3 {
            let tau = h * k[j];
            if s[j] != 0.0 {
                prop_assert!((w[j] - tau * s[j].signum()).abs() < tol, "j {j}: w {w} s {s}");
            } else {
                prop_assert!(w[j].abs() <= tau + tol, "j {j}: w {w} s {s}");
            }
        }
    }
}

/// A 1-D mass m_true x'' = T + w(t) under the law with model mass m_model,
/// tracking x_d = 0.1 sin t: (max |T_k - T_(k-1)| after 2 s, max over the
/// first 0.5 s, final |e|).
fn run(discretization: HosmcDiscretization, m_model: f64) -> (f64, f64, f64) {
    let (m_true, h, k) = (1.0, 1e-3, 200.0);
    let mut ctrl = SubsystemController::new(SubsystemLaw::Hosmc {
        lambda: DVector::from_element(1, 10.0),
        k: DVector::from_element(1, k),
        discretization,
    });
    let inertia = DMatrix::from_element(1, 1, m_model);
    let zero_m = DMatrix::zeros(1, 1);
    let zero = DVector::zeros(1);
    let (mut x, mut v, mut v_prev) = (0.05, 0.0, 0.0);
    let (mut t_prev, mut late_jump, mut early_jump): (Option<f64>, f64, f64) = (None, 0.0, 0.0);
    let mut e_final = 0.0;
    for step in 0..6000 {
        let t = step as f64 * h;
        let (xd, xd1, xd2) = (0.1 * t.sin(), 0.1 * t.cos(), -0.1 * t.sin());
        // Backward difference of the measured velocity (what the implicit
        // differentiator returns once converged).
        let acc = if step == 0 { 0.0 } else { (v - v_prev) / h };
        let e = DVector::from_element(1, x - xd);
        let e_dot = DVector::from_element(1, v - xd1);
        let force = ctrl
            .force(
                &SubsystemInput {
                    inertia: &inertia,
                    coriolis: &zero_m,
                    gravity: &zero,
                    force: &zero,
                    xd: &DVector::from_element(1, v),
                    xdd: &DVector::from_element(1, acc),
                    e: &e,
                    e_dot: &e_dot,
                    desired_vel: &DVector::from_element(1, xd1),
                    desired_acc: &DVector::from_element(1, xd2),
                },
                h,
            )
            .clone();
        let tau = force[0];
        if let Some(p) = t_prev {
            if t >= 2.0 {
                late_jump = late_jump.max((tau - p).abs());
            } else if t < 0.5 {
                early_jump = early_jump.max((tau - p).abs());
            }
        }
        t_prev = Some(tau);
        // Disturbance: a slow push and a constant load.
        let w = 0.5 + 0.3 * (3.0 * t).sin();
        v_prev = v;
        v += h * (tau + w) / m_true;
        x += h * v;
        e_final = e[0].abs();
    }
    (late_jump, early_jump, e_final)
}

#[test]
fn smooth_sliding_where_the_explicit_law_chatters() {
    let (h, k) = (1e-3, 200.0);
    for m_model in [0.6, 1.0, 1.4] {
        let (late, early, e) = run(HosmcDiscretization::Implicit, m_model);
        let (late_x, _, e_x) = run(HosmcDiscretization::Explicit, m_model);
        println!(
            "model mass {m_model}: implicit max |dT| per period {late:e} N (reaching {early:e}), |e| {e:e} m; explicit {late_x:e} N, |e| {e_x:e} m"
        );
        // Sliding: T changes only as the smooth reference and disturbance
        // do (0.1 sin t, 0.3 sin 3t: about 1e-3 N per period).
        assert!(late < 3e-3, "implicit chatters: {late}");
        // The explicit law's sign flips give jumps of the order h k.
        assert!(late_x > 0.3 * h * k, "explicit {late_x}");
        // The reaching phase moves T at most h k per period (C = 0).
        assert!(early <= h * k * (1.0 + 1e-9) + 1e-3, "reaching {early}");
        assert!(e < 1e-4, "tracking error {e}");
    }
}

#[test]
fn a_model_over_twice_the_truth_is_outside_the_margin() {
    // The one-period disturbance estimate M s - I_prev has the loop gain
    // 1 - M_model / M_true: stable inside (0, 2).
    let (inside, _, _) = run(HosmcDiscretization::Implicit, 1.8);
    let (outside, _, _) = run(HosmcDiscretization::Implicit, 2.5);
    println!("max |dT| per period: model 1.8x {inside:e} N, 2.5x {outside:e} N");
    assert!(inside < 3e-3, "{inside}");
    assert!(outside > 0.1, "{outside}");
}
