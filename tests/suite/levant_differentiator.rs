//! Levant's robust exact differentiator on known signals: sin(t) and a
//! polynomial, clean and with bounded noise, orders 1-3.

use coteleop::control::differentiator::Differentiator;

/// Max |estimate_i - truth_i| for t in [t0, t1], sampling at dt with noise.
fn errors(
    order: usize,
    l: f64,
    dt: f64,
    noise: f64,
    f: impl Fn(f64) -> [f64; 4],
    t0: f64,
    t1: f64,
) -> Vec<f64> {
    let mut d = Differentiator::new(order, l).unwrap();
    let mut worst = vec![0.0f64; order + 1];
    let mut x: u64 = 12345;
    let steps = (t1 / dt) as usize;
    for k in 0..=steps {
        let t = k as f64 * dt;
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let u = ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
        let truth = f(t);
        let z = d.update(truth[0] + noise * u, dt).to_vec();
        if t >= t0 {
            for i in 0..=order {
                worst[i] = worst[i].max((z[i] - truth[i]).abs());
            }
        }
    }
    worst
}

fn sine(t: f64) -> [f64; 4] {
    [t.sin(), t.cos(), -t.sin(), -t.cos()]
}

#[test]
fn first_and_second_order_track_a_sine() {
    let e1 = errors(1, 2.0, 1e-3, 0.0, sine, 3.0, 20.0);
    // Super-twisting (order 1): f' accurate to O(L dt).
    assert!(e1[1] < 1e-2, "order 1, f' error {:e}", e1[1]);
    let e2 = errors(2, 2.0, 1e-3, 0.0, sine, 3.0, 20.0);
    assert!(e2[1] < 1e-3 && e2[2] < 2e-2, "order 2 errors {e2:?}");
    // Order 3 starts with all derivative estimates at 0 and needs longer to
    // converge (about 10 s at L = 2); then every estimate is accurate.
    let e3 = errors(3, 2.0, 1e-3, 0.0, sine, 10.0, 20.0);
    assert!(
        e3[1] < 1e-3 && e3[2] < 2e-3 && e3[3] < 2e-2,
        "order 3 errors {e3:?}"
    );
}

#[test]
fn noise_degrades_gracefully() {
    // Noise 1e-4: first-derivative error of order L^(1/3) eps^(2/3) ~ 3e-3.
    let e = errors(2, 2.0, 1e-3, 1e-4, sine, 3.0, 20.0);
    assert!(e[1] < 2e-2 && e[2] < 0.3, "order 2 with noise: {e:?}");
    // And more noise gives larger, still bounded errors.
    let e_more = errors(2, 2.0, 1e-3, 1e-3, sine, 3.0, 20.0);
    assert!(e_more[1] > e[1] && e_more[1] < 0.1, "{e_more:?} vs {e:?}");
}

#[test]
fn converges_in_finite_time_on_a_polynomial() {
    // f = t^2 / 2 + t: f'' = 1, f''' = 0, so the 2nd-order estimate is exact
    // up to the discretisation once converged.
    let poly = |t: f64| [0.5 * t * t + t, t + 1.0, 1.0, 0.0];
    let e = errors(2, 1.0, 1e-3, 0.0, poly, 5.0, 10.0);
    assert!(e[1] < 1e-3 && e[2] < 1e-2, "{e:?}");
}

#[test]
fn bad_parameters_are_refused() {
    assert!(Differentiator::new(0, 1.0).is_err());
    assert!(Differentiator::new(6, 1.0).is_err());
    assert!(Differentiator::new(2, 0.0).is_err());
}
