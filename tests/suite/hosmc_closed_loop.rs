//! The HOSMC rate law makes the decomposed system's closed loop exactly
//! M s' + C s + k sign(s) = 0 (paper eq. 34 and 40 without uncertainty),
//! checked against the differentiated dynamics with random data.

use crate::common::{pseudo_random, random_dvector};
use coteleop::control::hosmc::{HosmcGains, HosmcInput, hosmc_rate};
use nalgebra::DMatrix;

#[test]
fn closed_loop_is_eq_34() {
    for seed in 0..20u64 {
        let n = 2 + (seed % 2) as usize;
        let a = DMatrix::from_column_slice(n, n, &pseudo_random(n * n, seed, 1.0));
        let m = &a * a.transpose() + DMatrix::identity(n, n) * 0.5;
        let c = DMatrix::from_column_slice(n, n, &pseudo_random(n * n, seed + 1, 1.0));
        let c_dot = DMatrix::from_column_slice(n, n, &pseudo_random(n * n, seed + 2, 1.0));
        let (g_dot, f_dot) = (
            random_dvector(n, seed + 3, 1.0),
            random_dvector(n, seed + 4, 1.0),
        );
        let (xd, xdd) = (
            random_dvector(n, seed + 5, 1.0),
            random_dvector(n, seed + 6, 1.0),
        );
        let (d_vel, d_acc, d_jerk) = (
            random_dvector(n, seed + 7, 1.0),
            random_dvector(n, seed + 8, 1.0),
            random_dvector(n, seed + 9, 1.0),
        );
        let e = random_dvector(n, seed + 10, 0.1);
        let e1 = &xd - &d_vel;
        let e2 = &xdd - &d_acc;
        let gains = HosmcGains {
            lambda: random_dvector(n, seed + 11, 5.0).map(|x| 1.0 + x.abs()),
            k: random_dvector(n, seed + 12, 5.0).map(|x| 1.0 + x.abs()),
        };
        let (t_dot, s) = hosmc_rate(
            &gains,
            &HosmcInput {
                inertia: &m,
                coriolis: &c,
                coriolis_dot: &c_dot,
                gravity_dot: &g_dot,
                force_dot: &f_dot,
                xd: &xd,
                xdd: &xdd,
                e: [&e, &e1, &e2],
                desired_acc: &d_acc,
                desired_jerk: &d_jerk,
            },
        );
        // Differentiated dynamics: Mdot Xdd + M X''' + Cdot Xd + C Xdd + Gdot = Tdot + Fdot, Mdot = C + C^T.
        let m_dot = &c + c.transpose();
        let x3 = m
            .clone()
            .cholesky()
            .unwrap()
            .solve(&(&t_dot + &f_dot - &m_dot * &xdd - &c_dot * &xd - &c * &xdd - &g_dot));
        let lam = &gains.lambda;
        let s_dot = &x3 - &d_jerk
            + (lam * 2.0).component_mul(&e2)
            + lam.component_mul(lam).component_mul(&e1);
        let residual = &m * &s_dot + &c * &s + gains.k.component_mul(&s.map(f64::signum));
        assert!(
            residual.amax() < 1e-10 * (1.0 + t_dot.amax()),
            "seed {seed}: residual {residual}"
        );
    }
}
