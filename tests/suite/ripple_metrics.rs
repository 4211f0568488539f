//! The ripple meter on signals with known answers: a sine's peak-to-peak,
//! RMS and frequency above the cutoff; the Butterworth filter's -3 dB at
//! the cutoff and its rejection of slow content; an isolated transient
//! that the windowed median ignores; nothing before a full window; settings
//! that cannot measure (a cutoff above Nyquist, a short window) refused.

use coteleop::metrics::{RippleMeters, RippleSpec, RippleStats};
use std::f64::consts::PI;

const DT: f64 = 1e-3;

fn measure(duration_s: f64, start_s: f64, f: impl Fn(f64) -> f64) -> Option<RippleStats> {
    let meters = RippleMeters::new(RippleSpec {
        dt_s: DT,
        cutoff_hz: 5.0,
        window_s: 1.0,
        start_s,
        end_s: duration_s,
    })
    .unwrap();
    let mut m = meters.meter();
    let steps = (duration_s / DT).round() as usize;
    for k in 0..steps {
        m.push(f(k as f64 * DT));
    }
    m.stats()
}

#[test]
fn a_fast_sine_on_a_slow_signal() {
    let (a, hz) = (0.7, 31.25);
    let s = measure(12.0, 2.0, |t| {
        5.0 + 2.0 * (2.0 * PI * 0.5 * t).sin() + a * (2.0 * PI * hz * t).sin()
    })
    .unwrap();
    println!("{s:?}");
    assert!((s.ripple_p2p - 2.0 * a).abs() < 0.01 * 2.0 * a, "{s:?}");
    assert!((s.ripple_rms - a / 2f64.sqrt()).abs() < 0.01 * a, "{s:?}");
    assert!((s.dominant_hz.unwrap() - hz).abs() < 0.3, "{s:?}");
    // RMS of the signal itself: sqrt(25 + 2^2/2 + a^2/2).
    let rms = (25.0 + 2.0 + a * a / 2.0f64).sqrt();
    assert!((s.rms - rms).abs() < 0.01 * rms, "{s:?}");
    assert!((s.ripple_ratio.unwrap() - 2.0 * a / rms).abs() < 0.02 * 2.0 * a / rms);
}

#[test]
fn minus_3_db_at_the_cutoff_and_slow_content_rejected() {
    let at_cutoff = measure(12.0, 2.0, |t| (2.0 * PI * 5.0 * t).sin()).unwrap();
    let gain = at_cutoff.ripple_rms * 2f64.sqrt();
    assert!(
        (gain - 0.5f64.sqrt()).abs() < 0.01,
        "gain at the cutoff {gain}"
    );
    // One decade below: a 4th-order Butterworth passes 1e-4.
    let slow = measure(12.0, 2.0, |t| (2.0 * PI * 0.5 * t).sin()).unwrap();
    assert!(slow.ripple_p2p < 2e-3, "{slow:?}");
    assert!(slow.ripple_p2p > 0.0, "{slow:?}");
}

#[test]
fn an_isolated_transient_does_not_count() {
    let base = |t: f64| 0.1 * (2.0 * PI * 40.0 * t).sin();
    let clean = measure(9.0, 2.0, base).unwrap();
    let kicked = measure(9.0, 2.0, |t| {
        base(t) + if (4.5..4.52).contains(&t) { 5.0 } else { 0.0 }
    })
    .unwrap();
    assert!((clean.ripple_p2p - 0.2).abs() < 0.005, "{clean:?}");
    // One window of seven is hit; the medians are not.
    assert!(
        (kicked.ripple_p2p - clean.ripple_p2p).abs() < 0.01,
        "{kicked:?}"
    );
    assert!(
        (kicked.ripple_rms - clean.ripple_rms).abs() < 0.05 * clean.ripple_rms,
        "{kicked:?}"
    );
}

#[test]
fn constant_signals_and_short_runs() {
    let flat = measure(5.0, 2.0, |_| 3.0).unwrap();
    assert_eq!(flat.ripple_p2p, 0.0);
    assert_eq!(flat.ripple_ratio, Some(0.0));
    assert_eq!(flat.dominant_hz, None);
    let zero = measure(5.0, 2.0, |_| 0.0).unwrap();
    assert_eq!(zero.ripple_ratio, None);
    // 2.9 s with measuring from 2 s: no full window yet.
    assert!(measure(2.9, 2.0, |t| t.sin()).is_none());
}

#[test]
fn settings_that_cannot_measure_are_refused() {
    let spec = |dt_s, cutoff_hz, window_s| RippleSpec {
        dt_s,
        cutoff_hz,
        window_s,
        start_s: 0.0,
        end_s: 10.0,
    };
    assert_eq!(spec(1e-3, 5.0, 1.0).check(), Ok(()));
    assert_eq!(spec(0.2, 5.0, 1.0).check().unwrap_err().0, "cutoff");
    assert_eq!(spec(1e-3, 5.0, 0.3).check().unwrap_err().0, "window");
    assert!(RippleMeters::new(spec(0.0, 5.0, 1.0)).is_err());
    assert!(RippleMeters::new(spec(1e-3, f64::NAN, 1.0)).is_err());
}
