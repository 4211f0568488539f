//! The operator model F_h = F_h* - Z_h Xdot_m: sinusoids, steps, ramps and
//! CSV traces for F_h*, a passive hand impedance, and clear errors.

use crate::common::temp_dir;
use coteleop::operator::{ForceProfile, ForceTerm, Operator, read_force_trace};

#[test]
fn profiles_and_impedance() {
    let terms = vec![
        vec![
            ForceTerm::Sine {
                amplitude_n: 2.0,
                omega_rad_s: 1.0,
                phase_rad: 0.0,
            },
            ForceTerm::Step {
                at_s: 1.0,
                value_n: 0.5,
            },
        ],
        vec![
            ForceTerm::Ramp {
                start_s: 0.0,
                end_s: 2.0,
                value_n: 1.0,
            },
            ForceTerm::Constant { value_n: -0.25 },
        ],
    ];
    let op = Operator::new(
        ForceProfile::Terms(terms),
        vec![3.0, 4.0],
        vec![0.0, 10.0],
        vec![0.1, 0.2],
        "operator",
    )
    .unwrap();
    let mut f = [0.0; 2];
    op.force(1.5, &[0.1, 0.25], &[0.2, -0.1], &mut f);
    let want0 = 2.0 * 1.5f64.sin() + 0.5 - 3.0 * 0.2;
    let want1 = 0.75 - 0.25 - 4.0 * -0.1 - 10.0 * 0.05;
    assert!(
        (f[0] - want0).abs() < 1e-12 && (f[1] - want1).abs() < 1e-12,
        "{f:?}"
    );
    op.intended(0.5, &mut f);
    assert!(
        (f[0] - 2.0 * 0.5f64.sin()).abs() < 1e-12 && (f[1] - 0.0).abs() < 1e-12,
        "step not yet, ramp at 1/4: {f:?}"
    );
}

#[test]
fn csv_trace_interpolates() {
    let dir = temp_dir("force-trace");
    let p = dir.join("f.csv");
    std::fs::write(&p, "t,fx,fy\n0,0,1\n1,2,1\n").unwrap();
    let op = Operator::new(
        read_force_trace(&p, 2).unwrap(),
        vec![0.0, 0.0],
        vec![0.0, 0.0],
        vec![0.0, 0.0],
        "operator",
    )
    .unwrap();
    let mut f = [0.0; 2];
    op.intended(0.25, &mut f);
    assert_eq!(f, [0.5, 1.0]);
    op.intended(9.0, &mut f);
    assert_eq!(f, [2.0, 1.0]);
    std::fs::write(&p, "0,0,1\n1,2\n").unwrap();
    let e = read_force_trace(&p, 2).unwrap_err().to_string();
    assert!(e.contains("f.csv") && e.contains("line 2"), "{e}");
}

#[test]
fn bad_operators_are_refused() {
    let one = || ForceProfile::Terms(vec![vec![ForceTerm::Constant { value_n: 1.0 }]]);
    assert!(
        Operator::new(one(), vec![-1.0], vec![0.0], vec![0.0], "operator")
            .unwrap_err()
            .to_string()
            .contains("passive")
    );
    assert!(Operator::new(one(), vec![1.0, 1.0], vec![0.0], vec![0.0], "operator").is_err());
    let ramp = ForceProfile::Terms(vec![vec![ForceTerm::Ramp {
        start_s: 2.0,
        end_s: 1.0,
        value_n: 1.0,
    }]]);
    assert!(
        Operator::new(ramp, vec![1.0], vec![0.0], vec![0.0], "operator")
            .unwrap_err()
            .to_string()
            .contains("ramp")
    );
}
