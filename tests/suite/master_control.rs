//! The master synchronization law (paper eq. 21-22) produces exactly the
//! closed loop of eq. 23 (with the lambda the printed equation drops) on
//! the master's task dynamics, for any delay rate within its bound.

use crate::common::{pseudo_random, random_dvector};
use coteleop::control::master::{MasterGains, MasterInput, master_force};
use nalgebra::DMatrix;

#[test]
fn closed_loop_is_eq_23() {
    for seed in 0..20u64 {
        let n = 2 + (seed % 2) as usize;
        let a = DMatrix::from_column_slice(n, n, &pseudo_random(n * n, seed, 1.0));
        let m = &a * a.transpose() + DMatrix::identity(n, n) * 0.5; // SPD
        let c = DMatrix::from_column_slice(n, n, &pseudo_random(n * n, seed + 1, 1.0));
        let g = random_dvector(n, seed + 2, 3.0);
        let (x_m, xd_m, x_l, xd_l) = (
            random_dvector(n, seed + 3, 0.5),
            random_dvector(n, seed + 4, 0.5),
            random_dvector(n, seed + 5, 0.5),
            random_dvector(n, seed + 6, 0.5),
        );
        let f_h = random_dvector(n, seed + 7, 2.0);
        let gains = MasterGains {
            lambda: random_dvector(n, seed + 8, 1.0).map(|x| 1.0 + x.abs()),
            k_m: random_dvector(n, seed + 9, 1.0).map(|x| 2.0 + x.abs()),
        };
        let tbar = 0.1;
        let tdot = 0.07 * pseudo_random(1, seed + 10, 1.0)[0]; // |Tdot| <= Tbar
        let out = master_force(
            &gains,
            &MasterInput {
                inertia: &m,
                coriolis: &c,
                gravity: &g,
                x_m: x_m.as_slice(),
                xd_m: xd_m.as_slice(),
                x_l_delayed: x_l.as_slice(),
                xd_l_delayed: xd_l.as_slice(),
                rate_bound: tbar,
            },
        );
        // Master task dynamics: M Xdd + C Xd + G = U + F_h.
        let xdd_m = m
            .clone()
            .cholesky()
            .unwrap()
            .solve(&(&out.force + &f_h - &c * &xd_m - &g));
        // Xddot_mr = Xddot_m + lambda (Xdot_m - (1 - Tdot) Xdot_L(t - T_b))   (eq. 18)
        let xdd_mr = &xdd_m + gains.lambda.component_mul(&(&xd_m - &xd_l * (1.0 - tdot)));
        let psi = gains
            .lambda
            .component_mul(&xd_l.map(|x| (1.0 + x.signum()) * x));
        let lhs = &m * &xdd_mr + &c * &out.sync_velocity;
        let rhs = -gains.k_m.component_mul(&out.sync_velocity) + &f_h + &m * &psi * tbar
            - &m * gains.lambda.component_mul(&xd_l) * (tbar - tdot);
        assert!(
            (&lhs - &rhs).amax() < 1e-10 * (1.0 + lhs.amax()),
            "seed {seed}: {lhs} vs {rhs}"
        );
        assert!((&out.error - (&x_m - &x_l)).amax() < 1e-15);
    }
}
