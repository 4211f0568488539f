//! Delay lines at their boundaries (as Drake tests its delay blocks): exact
//! values for a constant delay, the first sample appearing exactly when it
//! should, a sinusoidal delay against the closed form, validation of the
//! theory's assumptions, traces (a trace path set on the command line is
//! relative to the working directory), and seeded jitter with packet loss.

use crate::common::temp_dir;
use coteleop::channel::{DelayLine, DelayModel, DelaySpec};
use std::path::Path;

const DT: f64 = 1e-3;

fn model(spec: DelaySpec) -> Result<DelayModel, coteleop::field::FieldError> {
    DelayModel::from_spec(&spec, "channel.forward", Path::new("."), 30.0, 7)
}

#[test]
fn constant_delay_gives_exact_values() {
    let mut line = DelayLine::new(
        model(DelaySpec::Constant { delay_s: 0.05 }).unwrap(),
        vec![-1.0, -2.0],
        DT,
    );
    for step in 0..1000u64 {
        let t = step as f64 * DT;
        line.send(t, &[t, 2.0 * t]);
        let got = line.receive(t).to_vec();
        if t < 0.05 - 1e-12 {
            assert_eq!(
                got,
                vec![-1.0, -2.0],
                "t = {t}: before the first sample arrives"
            );
        } else {
            assert!(
                (got[0] - (t - 0.05)).abs() < 1e-12 && (got[1] - 2.0 * (t - 0.05)).abs() < 1e-12,
                "t = {t}: {got:?}"
            );
        }
    }
}

#[test]
fn first_sample_appears_exactly_when_it_should() {
    // Built holding 0, then told at the start of the run what to hold.
    let mut line = DelayLine::new(
        model(DelaySpec::Constant { delay_s: 0.05 }).unwrap(),
        vec![0.0],
        DT,
    );
    line.hold_until_first_arrival(&[-1.0]);
    let mut first_seen = None;
    for step in 0..100u64 {
        let t = step as f64 * DT;
        line.send(t, &[7.0 + t]);
        let v = line.receive(t)[0];
        if v != -1.0 && first_seen.is_none() {
            first_seen = Some((step, v));
        }
    }
    let (step, v) = first_seen.unwrap();
    assert_eq!(
        step, 50,
        "the sample sent at 0 must arrive at step 50 (t = 0.05 s)"
    );
    assert!((v - 7.0).abs() < 1e-12, "{v}");
}

#[test]
fn zero_delay_passes_the_current_value() {
    let mut line = DelayLine::new(
        model(DelaySpec::Constant { delay_s: 0.0 }).unwrap(),
        vec![0.0],
        DT,
    );
    for step in 0..10u64 {
        let t = step as f64 * DT;
        line.send(t, &[t * t]);
        assert_eq!(line.receive(t)[0], t * t);
    }
}

#[test]
fn sinusoidal_delay_matches_the_closed_form() {
    // The paper's forward delay, eq. 63.
    let m = model(DelaySpec::Sinusoid {
        amplitude_s: 0.1,
        omega_rad_s: 1.0,
        phase_rad: 0.0,
        offset_s: 0.2,
    })
    .unwrap();
    assert_eq!(m.rate_bound(), 0.1);
    assert!((m.max_delay() - 0.3).abs() < 1e-15 && (m.min_delay() - 0.1).abs() < 1e-15);
    let mut line = DelayLine::new(m.clone(), vec![0.0], DT);
    let mut worst: f64 = 0.0;
    for step in 0..20_000u64 {
        let t = step as f64 * DT;
        line.send(t, &[t.sin()]);
        let got = line.receive(t)[0];
        let tau = t - (0.1 * t.sin() + 0.2);
        let want = if tau < 0.0 { 0.0 } else { tau.sin() };
        worst = worst.max((got - want).abs());
    }
    // Linear interpolation of sin between 1 ms samples: error <= dt^2 / 8.
    assert!(worst < DT * DT / 8.0 + 1e-12, "worst error {worst:e}");
}

#[test]
fn models_that_break_the_theory_are_refused() {
    let e = model(DelaySpec::Sinusoid {
        amplitude_s: 0.3,
        omega_rad_s: 1.0,
        phase_rad: 0.0,
        offset_s: 0.2,
    })
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("channel.forward") && e.contains("negative"),
        "{e}"
    );
    let e = model(DelaySpec::Sinusoid {
        amplitude_s: 0.2,
        omega_rad_s: 6.0,
        phase_rad: 0.0,
        offset_s: 0.3,
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("dT/dt") && e.contains("below 1"), "{e}");
    assert!(model(DelaySpec::Constant { delay_s: -0.1 }).is_err());
    assert!(model(DelaySpec::Constant { delay_s: f64::NAN }).is_err());
    let e = model(DelaySpec::Jitter {
        base_s: 0.1,
        jitter_s: 0.05,
        correlation_s: 0.01,
        loss: 0.0,
        seed: 0,
    })
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("dT/dt"),
        "jitter of 0.05 s over 0.01 s has slope 5: {e}"
    );
    let e = model(DelaySpec::Jitter {
        base_s: 0.1,
        jitter_s: 0.01,
        correlation_s: 0.1,
        loss: 1.0,
        seed: 0,
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("channel.forward.loss"), "{e}");
}

#[test]
fn traces_interpolate_and_report_their_slope() {
    let dir = temp_dir("trace");
    let p = dir.join("delay.csv");
    std::fs::write(&p, "time_s,delay_s\n0,0.1\n1,0.3\n2,0.2\n").unwrap();
    let m = model(DelaySpec::Trace {
        file: p.clone(),
        rate_bound: None,
    })
    .unwrap();
    assert!((m.delay_at(0.5) - 0.2).abs() < 1e-12 && (m.delay_at(5.0) - 0.2).abs() < 1e-12);
    assert!((m.rate_bound() - 0.2).abs() < 1e-12);
    let e = model(DelaySpec::Trace {
        file: p.clone(),
        rate_bound: Some(0.1),
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("rate_bound"), "{e}");
    std::fs::write(&p, "0,0.1\n1,abc\n").unwrap();
    let e = model(DelaySpec::Trace {
        file: p,
        rate_bound: None,
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("delay.csv") && e.contains("line 2"), "{e}");
}

#[test]
fn jitter_is_seeded_bounded_and_loss_holds_the_last_value() {
    let spec = |seed| DelaySpec::Jitter {
        base_s: 0.05,
        jitter_s: 0.02,
        correlation_s: 0.05,
        loss: 0.3,
        seed,
    };
    let a = model(spec(1)).unwrap();
    let b = model(spec(1)).unwrap();
    let c = model(spec(2)).unwrap();
    assert_eq!(a, b, "same seed, same delays");
    assert_ne!(a, c, "different seeds differ");
    assert!((a.rate_bound() - 0.4).abs() < 1e-12);
    for k in 0..1000 {
        let t = k as f64 * 0.01;
        let d = a.delay_at(t);
        assert!((0.05..=0.07).contains(&d), "{d}");
    }
    // A ramp sent through the lossy line: what arrives never runs ahead of
    // t - T(t), and a lost stretch holds the newest value that arrived.
    let mut line = DelayLine::new(a.clone(), vec![0.0], DT);
    let mut prev = 0.0;
    for step in 0..20_000u64 {
        let t = step as f64 * DT;
        line.send(t, &[t]);
        let v = line.receive(t)[0];
        let tau = t - a.delay_at(t);
        assert!(
            v <= tau.max(0.0) + 1e-9,
            "t = {t}: received {v} is ahead of {tau}"
        );
        assert!(v >= prev - 1e-9, "time ran backwards: {v} after {prev}");
        assert!(
            v >= tau - 0.05,
            "t = {t}: {v} lags more than the loss could explain ({tau})"
        );
        prev = v;
    }
}

#[test]
fn a_trace_set_on_the_command_line_is_relative_to_the_working_directory() {
    let dir = temp_dir("trace-cwd");
    std::fs::write(
        dir.join("my_trace.csv"),
        "time_s,delay_s\n0,0.1\n10,0.15\n30,0.1\n",
    )
    .unwrap();
    let scene = crate::common::crate_path("scenes/paper_sim.toml");
    let set = "channel.forward={ model = \"trace\", file = \"my_trace.csv\" }";
    let out = crate::common::coteleop()
        .current_dir(&dir)
        .arg("run")
        .arg(&scene)
        .args(["--duration", "0.05", "--no-record", "--set", set])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "--set {set}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}
