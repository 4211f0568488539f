//! The implicit (backward Euler) discretization of Levant's differentiator:
//! once converged its estimates are exactly the backward differences of the
//! samples (no numerical chattering: the explicit one's top estimate jumps
//! by 1.1 L h every sample); a jump in the signal is absorbed at the finite
//! rate of the continuous differentiator; it tracks a sine at orders 1-3.

use coteleop::control::differentiator::{Differentiator, DifferentiatorDiscretization};

const DT: f64 = 1e-3;

fn implicit(order: usize, l: f64) -> Differentiator {
    Differentiator::with_discretization(order, l, DifferentiatorDiscretization::Implicit).unwrap()
}

#[test]
fn converged_estimates_are_backward_differences() {
    // A smooth signal with small derivatives against a generous L: every
    // step lands inside the set-valued band.
    let f = |t: f64| 0.01 * (2.0 * t).sin() + 0.002 * t * t;
    let mut d1 = implicit(1, 1e4);
    let mut d2 = implicit(2, 1e3);
    let mut worst = [0.0f64; 3];
    for k in 0..5000 {
        let t = k as f64 * DT;
        let z1 = d1.update(f(t), DT).to_vec();
        let z2 = d2.update(f(t), DT).to_vec();
        if k >= 1000 {
            let (f0, f1, f2) = (f(t), f(t - DT), f(t - 2.0 * DT));
            let d = (f0 - f1) / DT;
            let dd = (f0 - 2.0 * f1 + f2) / (DT * DT);
            worst[0] = worst[0].max((z1[0] - f0).abs()).max((z2[0] - f0).abs());
            worst[1] = worst[1].max((z1[1] - d).abs()).max((z2[1] - d).abs());
            worst[2] = worst[2].max((z2[2] - dd).abs());
        }
    }
    println!("max deviation from the backward differences: {worst:?}");
    assert!(worst[0] < 1e-15, "{worst:?}");
    assert!(worst[1] < 1e-10, "{worst:?}");
    assert!(worst[2] < 1e-6, "{worst:?}");
}

#[test]
fn no_numerical_chattering_where_the_explicit_one_chatters() {
    // A constant-acceleration velocity signal: f' = 2 exactly.
    let f = |t: f64| 2.0 * t;
    let l = 1e4;
    let mut imp = implicit(1, l);
    let mut exp = Differentiator::new(1, l).unwrap();
    let (mut imp_spread, mut exp_lo, mut exp_hi) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..3000 {
        let t = k as f64 * DT;
        let zi = imp.update(f(t), DT)[1];
        let ze = exp.update(f(t), DT)[1];
        if t >= 1.0 {
            imp_spread = imp_spread.max((zi - 2.0).abs());
            exp_lo = exp_lo.min(ze);
            exp_hi = exp_hi.max(ze);
        }
    }
    println!("f' estimate: implicit within {imp_spread:e} of 2, explicit in [{exp_lo}, {exp_hi}]");
    assert!(imp_spread < 1e-9);
    // The explicit top row moves by 1.1 L h = 11 per sample.
    assert!(exp_hi - exp_lo > 5.0, "[{exp_lo}, {exp_hi}]");
}

#[test]
fn a_jump_is_absorbed_at_the_finite_rate() {
    // A step of 1 in the signal: the derivative estimate moves by at most
    // 1.1 L h per sample (order 1) and the estimate of f converges back.
    let l = 100.0;
    let mut d = implicit(1, l);
    let mut last = 0.0;
    let mut worst_rate = 0.0f64;
    let mut z = vec![];
    for k in 0..4000 {
        let f = if k >= 100 { 1.0 } else { 0.0 };
        z = d.update(f, DT).to_vec();
        worst_rate = worst_rate.max((z[1] - last).abs());
        last = z[1];
    }
    assert!(worst_rate <= 1.1 * l * DT * (1.0 + 1e-12), "{worst_rate}");
    assert!((z[0] - 1.0).abs() < 1e-9 && z[1].abs() < 1e-6, "{z:?}");
}

#[test]
fn tracks_a_sine_at_orders_one_to_three() {
    for (order, tol) in [(1, [1e-9, 1e-3]), (2, [1e-9, 1e-3]), (3, [1e-9, 1e-3])] {
        let mut d = implicit(order, 2.0);
        let mut worst = [0.0f64; 2];
        for k in 0..20_000 {
            let t = k as f64 * DT;
            let z = d.update(t.sin(), DT).to_vec();
            if t >= 10.0 {
                worst[0] = worst[0].max((z[0] - t.sin()).abs());
                worst[1] = worst[1].max((z[1] - t.cos()).abs());
            }
        }
        println!("order {order}: errors of f, f' {worst:?}");
        assert!(
            worst[0] < tol[0] && worst[1] < tol[1],
            "order {order}: {worst:?}"
        );
    }
}
