//! The HOSMC force the runner uses, T = M a_r + C Xdot + G - F + I with
//! I' = C^T s - k sign(s), equals the integral of the paper's rate law
//! Tdot (eq. 33 and 39 as `docs/controllers.md` reads them) along a trajectory: two
//! algorithms, one controller. Also: SMC closes M s' + C s + k sign(s) = 0
//! and PD is G - kp e - kd e' - ki int e.

use crate::common::pseudo_random;
use coteleop::control::hosmc::{HosmcGains, HosmcInput, hosmc_rate};
use coteleop::control::subsystem::{
    HosmcDiscretization, SubsystemController, SubsystemInput, SubsystemLaw,
};
use nalgebra::{DMatrix, DVector};

const N: usize = 2;

/// A smooth made-up decoupled system along time: M(t) = A A^T + I with
/// A = A0 + t A1, C = Mdot / 2 + W (W skew, so C + C^T = Mdot), G, F and
/// the states and the desired path all smooth.
struct Path {
    a0: DMatrix<f64>,
    a1: DMatrix<f64>,
    w0: DMatrix<f64>,
    coef: Vec<f64>,
}

struct Sample {
    m: DMatrix<f64>,
    c: DMatrix<f64>,
    c_dot: DMatrix<f64>,
    g: DVector<f64>,
    g_dot: DVector<f64>,
    f: DVector<f64>,
    f_dot: DVector<f64>,
    x: [DVector<f64>; 3],
    d: [DVector<f64>; 4],
}

impl Path {
    fn new(seed: u64) -> Self {
        let mat = |s| DMatrix::from_column_slice(N, N, &pseudo_random(N * N, s, 1.0));
        let w = mat(seed + 2);
        Self {
            a0: mat(seed),
            a1: mat(seed + 1) * 0.5,
            w0: &w - w.transpose(),
            coef: pseudo_random(8, seed + 3, 1.0),
        }
    }

    fn mc(&self, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let a = &self.a0 + &self.a1 * t;
        let m = &a * a.transpose() + DMatrix::identity(N, N);
        let m_dot = &self.a1 * a.transpose() + &a * self.a1.transpose();
        let c = m_dot * 0.5 + &self.w0 * t.cos();
        (m, c)
    }

    fn at(&self, t: f64) -> Sample {
        let (m, c) = self.mc(t);
        let h = 1e-6;
        let c_dot = (self.mc(t + h).1 - self.mc(t - h).1) / (2.0 * h);
        let k = &self.coef;
        // Smooth scalar functions per axis: value and three derivatives.
        let sines = |amp: f64, w: f64, ph: f64| -> [DVector<f64>; 4] {
            let v = |p: f64, d: usize| {
                let arg = w * t + ph + p;
                let s = [arg.sin(), arg.cos(), -arg.sin(), -arg.cos()][d];
                amp * w.powi(d as i32) * s
            };
            [0, 1, 2, 3].map(|d| DVector::from_vec(vec![v(0.0, d), v(1.0, d)]))
        };
        let gx = sines(2.0 + k[0], 0.7, k[1]);
        let fx = sines(0.5 + k[2].abs(), 1.3, k[3]);
        let xs = sines(0.2, 2.0 + k[4].abs(), k[5]);
        let ds = sines(0.15, 1.5 + k[6].abs(), k[7]);
        Sample {
            m,
            c,
            c_dot,
            g: gx[0].clone(),
            g_dot: gx[1].clone(),
            f: fx[0].clone(),
            f_dot: fx[1].clone(),
            x: [xs[0].clone(), xs[1].clone(), xs[2].clone()],
            d: ds,
        }
    }
}

#[test]
fn runtime_form_equals_the_integrated_rate_law() {
    for seed in [1u64, 7, 19] {
        let path = Path::new(seed * 11);
        let lambda = DVector::from_vec(vec![15.0, 10.0]);
        let k = DVector::from_vec(vec![60.0, 30.0]);
        let mut ctrl = SubsystemController::new(SubsystemLaw::Hosmc {
            lambda: lambda.clone(),
            k: k.clone(),
            discretization: HosmcDiscretization::Explicit,
        });
        let gains = HosmcGains { lambda, k };
        let dt = 1e-5;
        let steps = 100_000; // 1 s
        let mut t_rate: Option<DVector<f64>> = None;
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for i in 0..=steps {
            let t = i as f64 * dt;
            let s = path.at(t);
            let e = &s.x[0] - &s.d[0];
            let e1 = &s.x[1] - &s.d[1];
            let e2 = &s.x[2] - &s.d[2];
            let t_runtime = ctrl
                .force(
                    &SubsystemInput {
                        inertia: &s.m,
                        coriolis: &s.c,
                        gravity: &s.g,
                        force: &s.f,
                        xd: &s.x[1],
                        xdd: &s.x[2],
                        e: &e,
                        e_dot: &e1,
                        desired_vel: &s.d[1],
                        desired_acc: &s.d[2],
                    },
                    dt,
                )
                .clone();
            // T(0) = G(0) for both; then explicit Euler of the rate law.
            let tr = t_rate.get_or_insert_with(|| s.g.clone());
            worst = worst.max((&t_runtime - &*tr).amax());
            scale = scale.max(tr.amax());
            let (t_dot, _) = hosmc_rate(
                &gains,
                &HosmcInput {
                    inertia: &s.m,
                    coriolis: &s.c,
                    coriolis_dot: &s.c_dot,
                    gravity_dot: &s.g_dot,
                    force_dot: &s.f_dot,
                    xd: &s.x[1],
                    xdd: &s.x[2],
                    e: [&e, &e1, &e2],
                    desired_acc: &s.d[2],
                    desired_jerk: &s.d[3],
                },
            );
            *tr += t_dot * dt;
        }
        assert!(
            worst < 2e-3 * scale,
            "seed {seed}: runtime T and integrated Tdot differ by {worst:.3e} (T up to {scale:.3})"
        );
    }
}

#[test]
fn smc_closes_the_first_order_loop_and_pd_is_a_pd() {
    let n = 2;
    let a = DMatrix::from_column_slice(n, n, &pseudo_random(n * n, 3, 1.0));
    let m = &a * a.transpose() + DMatrix::identity(n, n);
    let c = DMatrix::from_column_slice(n, n, &pseudo_random(n * n, 4, 1.0));
    let v = |s| DVector::from_column_slice(&pseudo_random(n, s, 1.0));
    let (g, f, xd, xdd, e, dv, da) = (v(5), v(6), v(7), v(8), v(9), v(11), v(12));
    let e1 = &xd - &dv;
    let lambda = DVector::from_vec(vec![3.0, 4.0]);
    let k = DVector::from_vec(vec![2.0, 5.0]);
    let input = SubsystemInput {
        inertia: &m,
        coriolis: &c,
        gravity: &g,
        force: &f,
        xd: &xd,
        xdd: &xdd,
        e: &e,
        e_dot: &e1,
        desired_vel: &dv,
        desired_acc: &da,
    };
    let mut smc = SubsystemController::new(SubsystemLaw::Smc {
        lambda: lambda.clone(),
        k: k.clone(),
    });
    let t = smc.force(&input, 1e-3).clone();
    // M Xdd + C Xd + G = T + F gives Xdd; then s = e' + lambda e, and
    // s' = Xdd - X_d'' + lambda e' must satisfy M s' + C s + k sign(s) = 0.
    let xdd_closed = m.clone().lu().solve(&(&t + &f - &c * &xd - &g)).unwrap();
    let s = &e1 + lambda.component_mul(&e);
    let s_dot = &xdd_closed - &da + lambda.component_mul(&e1);
    let residual = &m * s_dot + &c * &s + k.component_mul(&s.map(f64::signum));
    assert!(residual.amax() < 1e-10, "SMC residual {residual}");

    let kp = DVector::from_vec(vec![100.0, 50.0]);
    let kd = DVector::from_vec(vec![10.0, 5.0]);
    let ki = DVector::from_vec(vec![1.0, 2.0]);
    let mut pd = SubsystemController::new(SubsystemLaw::Pd {
        kp: kp.clone(),
        kd: kd.clone(),
        ki: ki.clone(),
    });
    let t0 = pd.force(&input, 0.5).clone();
    let expected0 = &g - kp.component_mul(&e) - kd.component_mul(&e1);
    assert!((t0 - expected0).amax() < 1e-12);
    let t1 = pd.force(&input, 0.5).clone();
    let expected1 =
        &g - kp.component_mul(&e) - kd.component_mul(&e1) - ki.component_mul(&(&e * 0.5));
    assert!((t1 - expected1).amax() < 1e-12, "the PID integrates e");
}
