//! What a finished run's numbers say is wrong with it, as warnings: arms
//! that spent their run at the effort limits, or slaves that never tracked.
//! `coteleop run --strict` turns them into a failure, for regression suites.

use super::Summary;
use std::collections::BTreeMap;

/// Above this fraction of its steps at the effort limits, a robot is
/// reported: it was not controlled, only saturated.
pub const MAX_CLAMPED_FRACTION: f64 = 0.10;

/// Above this fraction of the grasped object's width, a locked or shape
/// error after settle is reported: the slaves did not track.
pub const MAX_ERROR_OF_GRASP_WIDTH: f64 = 0.25;

/// The robots whose commands were clamped on more than
/// [`MAX_CLAMPED_FRACTION`] of the steps.
pub fn saturated_robots(s: &Summary) -> impl Iterator<Item = &str> {
    s.clamped_steps
        .iter()
        .filter(move |&(_, &n)| s.steps > 0 && n as f64 / s.steps as f64 > MAX_CLAMPED_FRACTION)
        .map(|(r, _)| r.as_str())
}

/// The warnings of a run's summary; `grasp_width_m` is the grasped
/// object's width along the grasp axis, when the scene has one;
/// `touching` what each saturated robot's links touch at the end (its
/// pads pressed on a fixed object: the posture, not the model, is at fault).
pub fn run_warnings(
    s: &Summary,
    grasp_width_m: Option<f64>,
    touching: &BTreeMap<String, Vec<String>>,
) -> Vec<String> {
    let mut out = Vec::new();
    for robot in saturated_robots(s) {
        let clamped = s.clamped_steps[robot];
        let head = format!(
            "robot '{robot}': {clamped} of {} steps ({:.0} %) clamped at the effort limits (more than {:.0} %): the arm is saturated, not controlled",
            s.steps,
            100.0 * clamped as f64 / s.steps as f64,
            100.0 * MAX_CLAMPED_FRACTION
        );
        out.push(match touching.get(robot).filter(|t| !t.is_empty()) {
            Some(t) => format!(
                "{head}; at the end its {}: it pushes against what is in its way, a limit of its start posture and this scene, not of its model; raise its base or move the object, or start it on another IK branch (q_hint)",
                t.join(", ")
            ),
            None => format!("{head}; check its start, its gains and its URDF's effort limits"),
        });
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
        let none = BTreeMap::new();
        s.clamped_steps.insert("slave1".into(), 100);
        assert!(
            run_warnings(&s, Some(0.1), &none).is_empty(),
            "10 % is allowed"
        );
        s.clamped_steps.insert("slave1".into(), 870);
        s.locked_error_rms_m = Some(1.2);
        let w = run_warnings(&s, Some(0.1), &none);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].contains("slave1") && w[0].contains("87 %"), "{w:?}");
        assert!(
            w[1].contains("locked") && w[1].contains("1200.0 mm"),
            "{w:?}"
        );
        assert!(w[0].contains("effort limits"), "{w:?}");
        // Without a grasped object there is no scale for the errors.
        assert_eq!(run_warnings(&s, None, &none).len(), 1);
        // A saturated arm whose pad rests on a fixed object is told so.
        let touching = BTreeMap::from([(
            "slave1".to_string(),
            vec!["link 'pad' on object 'pedestal' (fixed)".to_string()],
        )]);
        let w = run_warnings(&s, None, &touching);
        assert!(
            w[0].contains("link 'pad' on object 'pedestal' (fixed)")
                && w[0].contains("not of its model"),
            "{w:?}"
        );
    }
}
