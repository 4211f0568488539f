//! Passive decomposition (paper eq. 6-15) on real arm models, N = 2, 3, 5:
//! S^-T M_x S^-1 is block diagonal, Mdot_L - 2 C_L and Mdot_S - 2 C_S are
//! skew-symmetric (Mdot by finite differences along the motion),
//! C_LS + C_SL^T = 0, Psi sums to I, power is conserved, the closed-form
//! S^-1 inverts S, every closed-form block equals the dense products of
//! eq. 11-13, and an in-place update equals a fresh decomposition.

use crate::common::{axpy, crate_path, pseudo_random};
use coteleop::control::decomposition::{Decomposition, SlaveTask};
use coteleop::model::{RobotModel, TaskAxes, TaskSpace, dynamics};
use nalgebra::{DMatrix, DVector, Isometry3, Vector3};

struct Slave {
    model: RobotModel,
    q: Vec<f64>,
    qd: Vec<f64>,
}

/// (M_x, C_x, G_x, Xdot) of a slave at q + h qd.
fn task(s: &Slave, h: f64) -> Task {
    let q = axpy(&s.q, h, &s.qd);
    let mut d = s.model.make_data();
    dynamics::compute_all(&s.model, &mut d, &q, &s.qd).unwrap();
    let mut ts = TaskSpace::new(&s.model, TaskAxes::parse("xy").unwrap()).unwrap();
    ts.compute(&d).unwrap();
    let xd = &ts.jacobian * DVector::from_column_slice(&s.qd);
    (
        ts.inertia.clone(),
        ts.coriolis.clone(),
        ts.gravity.clone(),
        xd,
    )
}

type Task = (DMatrix<f64>, DMatrix<f64>, DVector<f64>, DVector<f64>);

fn slave_tasks(parts: &[Task]) -> Vec<SlaveTask<'_>> {
    parts
        .iter()
        .map(|(m, c, g, v)| SlaveTask {
            inertia: m,
            coriolis: c,
            gravity: g,
            velocity: v.as_slice(),
        })
        .collect()
}

fn decompose(slaves: &[Slave], h: f64) -> (Decomposition, DMatrix<f64>) {
    let parts: Vec<_> = slaves.iter().map(|s| task(s, h)).collect();
    let d = Decomposition::new(&slave_tasks(&parts)).unwrap();
    let n = d.m * d.slaves;
    let mut mx = DMatrix::zeros(n, n);
    for (i, (m, ..)) in parts.iter().enumerate() {
        mx.view_mut((i * d.m, i * d.m), (d.m, d.m)).copy_from(m);
    }
    (d, mx)
}

fn slaves(n: usize) -> Vec<Slave> {
    (0..n)
        .map(|i| {
            let mut model =
                RobotModel::from_urdf_file(crate_path("robots/two_link.urdf"), None).unwrap();
            model.set_base_pose(Isometry3::translation(i as f64 * 0.8 - 0.4, 0.0, 0.0));
            model.set_gravity(Vector3::new(0.0, -9.81, 0.0));
            // Vary the masses so the slaves differ (Psi != I / N).
            let (model, _) = model
                .perturbed(&coteleop::model::MassPerturbation::Random {
                    fraction: 0.5,
                    seed: i as u64,
                    links: vec![],
                })
                .unwrap();
            let mut q = pseudo_random(2, 10 + i as u64, 1.0);
            q[1] = 0.6 + q[1].abs();
            Slave {
                model,
                q,
                qd: pseudo_random(2, 20 + i as u64, 1.5),
            }
        })
        .collect()
}

#[test]
fn decomposition_identities_hold() {
    for n in [2usize, 3, 5] {
        let sl = slaves(n);
        let (d, mx) = decompose(&sl, 0.0);
        let m = d.m;
        let k = (n - 1) * m;
        // Psi_i sum to I (eq. 9).
        let psi_sum = d.psi.iter().fold(DMatrix::zeros(m, m), |a, p| a + p);
        assert!((psi_sum - DMatrix::identity(m, m)).amax() < 1e-12);
        // The closed-form S^-1 is the inverse of S.
        let nn = n * m;
        assert!(
            (&d.s * &d.s_inv - DMatrix::<f64>::identity(nn, nn)).amax() < 1e-12,
            "N = {n}: S S^-1 != I"
        );
        // Every block against the dense products of eq. 11-13, with S^-1 a
        // numeric inverse of S and d/dt S^-1 = -S^-1 Sdot S^-1.
        let parts: Vec<Task> = sl.iter().map(|s| task(s, 0.0)).collect();
        let (mut cx, mut gx) = (DMatrix::zeros(nn, nn), DVector::zeros(nn));
        for (i, (_, c, g, _)) in parts.iter().enumerate() {
            cx.view_mut((i * m, i * m), (m, m)).copy_from(c);
            gx.rows_mut(i * m, m).copy_from(g);
        }
        let s_inv = d.s.clone().try_inverse().unwrap();
        let s_inv_dot = -(&s_inv * &d.s_dot * &s_inv);
        let m_dense = s_inv.transpose() * &mx * &s_inv;
        let c_dense = s_inv.transpose() * &mx * &s_inv_dot + s_inv.transpose() * &cx * &s_inv;
        let g_dense = s_inv.transpose() * &gx;
        let same = |dense: DMatrix<f64>, closed: &DMatrix<f64>, what: &str| {
            let e = (&dense - closed).amax();
            assert!(
                e < 1e-10 * (1.0 + dense.amax()),
                "N = {n}: {what} differs from the dense product by {e:e}"
            );
        };
        same(m_dense.view((0, 0), (m, m)).into_owned(), &d.m_l, "M_L");
        same(m_dense.view((m, m), (k, k)).into_owned(), &d.m_s, "M_S");
        same(c_dense.view((0, 0), (m, m)).into_owned(), &d.c_l, "C_L");
        same(c_dense.view((0, m), (m, k)).into_owned(), &d.c_ls, "C_LS");
        same(c_dense.view((m, 0), (k, m)).into_owned(), &d.c_sl, "C_SL");
        same(c_dense.view((m, m), (k, k)).into_owned(), &d.c_s, "C_S");
        let g_closed = DVector::from_iterator(nn, d.g_l.iter().chain(d.g_s.iter()).copied());
        assert!(
            (&g_dense - &g_closed).amax() < 1e-10 * (1.0 + g_dense.amax()),
            "N = {n}: G differs from S^-T G_x"
        );
        // Block diagonal (eq. 11).
        let blocks = d.inertia_blocks(&mx);
        let off = blocks
            .view((0, m), (m, k))
            .amax()
            .max(blocks.view((m, 0), (k, m)).amax());
        assert!(
            off < 1e-10 * blocks.amax(),
            "N = {n}: off-diagonal block {off:e}"
        );
        assert!((blocks.view((0, 0), (m, m)) - &d.m_l).amax() < 1e-12);
        // Mdot - 2C skew for the locked and shape systems, Mdot by central
        // differences along the motion; C_LS + C_SL^T = 0.
        let h = 1e-6;
        let (dp, mxp) = decompose(&sl, h);
        let (dm, mxm) = decompose(&sl, -h);
        let m_dot = (dp.inertia_blocks(&mxp) - dm.inertia_blocks(&mxm)) / (2.0 * h);
        let ml_dot = m_dot.view((0, 0), (m, m)).into_owned();
        let ms_dot = m_dot.view((m, m), (k, k)).into_owned();
        let nl = &ml_dot - &d.c_l * 2.0;
        let ns = &ms_dot - &d.c_s * 2.0;
        let scale = 1.0 + ml_dot.amax() + ms_dot.amax() + d.c_l.amax() + d.c_s.amax();
        assert!(
            (&nl + nl.transpose()).amax() < 1e-6 * scale,
            "N = {n}: Mdot_L - 2 C_L not skew"
        );
        assert!(
            (&ns + ns.transpose()).amax() < 1e-6 * scale,
            "N = {n}: Mdot_S - 2 C_S not skew"
        );
        assert!(
            (&d.c_ls + d.c_sl.transpose()).amax() < 1e-6 * scale,
            "N = {n}: C_LS + C_SL^T != 0"
        );
        assert!(
            d.c_l.amax() > 1e-3 && d.c_ls.amax() > 1e-6,
            "the test state must move"
        );
        // An in-place update to another state equals a fresh decomposition.
        let mut reused = dm.clone();
        reused.update(&slave_tasks(&parts)).unwrap();
        assert_eq!(reused, d, "N = {n}: update in place differs from new");
        // Power: Xdot^T U = Xdot_L^T U_L + Xdot_S^T U_S, for random U_L, U_S.
        let u_l = DVector::from_column_slice(&pseudo_random(m, 5, 3.0));
        let u_s = DVector::from_column_slice(&pseudo_random(k, 6, 3.0));
        let mut u = vec![DVector::zeros(m); n];
        d.slave_forces(&u_l, &u_s, &mut u);
        let xd: Vec<DVector<f64>> = sl.iter().map(|s| task(s, 0.0).3).collect();
        let p_slaves: f64 = xd.iter().zip(&u).map(|(v, f)| v.dot(f)).sum();
        let p_dec = d.xd_l.dot(&u_l) + d.xd_s.dot(&u_s);
        assert!(
            (p_slaves - p_dec).abs() < 1e-10 * (1.0 + p_slaves.abs()),
            "N = {n}: {p_slaves} vs {p_dec}"
        );
        // The two force maps are inverse of each other.
        let (mut fl, mut fs) = (DVector::zeros(0), DVector::zeros(0));
        let u_slices: Vec<&[f64]> = u.iter().map(|v| v.as_slice()).collect();
        d.decompose_forces(&u_slices, &mut fl, &mut fs);
        assert!((fl - &u_l).amax() < 1e-10 && (fs - &u_s).amax() < 1e-10);
        // The shape velocity is X_1dot - X_2dot for the first pair.
        assert!((d.xd_s.rows(0, m) - (&xd[0] - &xd[1])).amax() < 1e-12);
    }
}
