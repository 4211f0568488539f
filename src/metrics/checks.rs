//! What a finished run's numbers say is wrong with it, as warnings: arms
//! that spent their run at the effort limits, or slaves that never tracked.
//! `coteleop run --strict` turns them into a failure, for regression suites.

use super::Summary;

/// Above this fraction of its steps at the effort limits, a robot is
/// reported: it was not controlled, only saturated.
pub const MAX_CLAMPED_FRACTION: f64 = 0.10;

/// Above this fraction of the grasped object's width, a locked or shape
/// error after settle is reported: the slaves did not track.
pub const MAX_ERROR_OF_GRASP_WIDTH: f64 = 0.25;

/// The warnings of a run's summary; `grasp_width_m` is the grasped
/// object's width along the grasp axis, when the scene has one.
pub fn run_warnings(s: &Summary, grasp_width_m: Option<f64>) -> Vec<String> {
    let mut out = Vec::new();
    if s.steps > 0 {
        for (robot, &clamped) in &s.clamped_steps {
            let fraction = clamped as f64 / s.steps as f64;
            if fraction > MAX_CLAMPED_FRACTION {
                out.push(format!(
                    "robot '{robot}': {clamped} of {} steps ({:.0} %) clamped at the effort limits (more than {:.0} %): the arm is saturated, not controlled; check its start, its gains and its URDF's effort limits",
                    s.steps,
                    100.0 * fraction,
                    100.0 * MAX_CLAMPED_FRACTION
                ));
            }
        }
    }
    if let Some(width) = grasp_width_m {
        let bound = MAX_ERROR_OF_GRASP_WIDTH * width;
        for (what, rms) in [
            ("locked", s.locked_error_rms_m),
            ("shape", s.shape_error_rms_m),
        ] {
            if let Some(rms) = rms.filter(|&e| e > bound) {
                out.push(format!(
                    "the {what} error RMS after settle is {:.1} mm, more than {:.0} % of the grasp width ({:.1} mm): the slaves do not track",
                    rms * 1e3,
                    100.0 * MAX_ERROR_OF_GRASP_WIDTH,
                    width * 1e3
                ));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturation_and_lost_tracking_are_reported_and_a_good_run_is_not() {
        let mut s = Summary {
            steps: 1000,
            locked_error_rms_m: Some(1e-6),
            shape_error_rms_m: Some(1e-6),
            ..Default::default()
        };
        s.clamped_steps.insert("slave1".into(), 100);
        assert!(run_warnings(&s, Some(0.1)).is_empty(), "10 % is allowed");
        s.clamped_steps.insert("slave1".into(), 870);
        s.locked_error_rms_m = Some(1.2);
        let w = run_warnings(&s, Some(0.1));
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].contains("slave1") && w[0].contains("87 %"), "{w:?}");
        assert!(
            w[1].contains("locked") && w[1].contains("1200.0 mm"),
            "{w:?}"
        );
        // Without a grasped object there is no scale for the errors.
        assert_eq!(run_warnings(&s, None).len(), 1);
    }
}
