//! No delay, the paper's delays (eq. 63) and a larger constant delay of
//! 0.5 s each way: the grasp holds and the locked and shape systems keep
//! tracking what they receive, while the master's error to the delayed
//! locked system grows with the round trip (numbers in the messages).

use crate::common::run_scene;

#[test]
fn errors_grow_with_the_delay_and_the_grasp_holds() {
    let base = ["sim.duration_s=10.0"];
    let zero = run_scene(
        "scenes/paper_sim.toml",
        &[
            base[0],
            "channel.forward={model=\"constant\",delay_s=0.0}",
            "channel.backward={model=\"constant\",delay_s=0.0}",
        ],
    );
    let paper = run_scene("scenes/paper_sim.toml", &base);
    let large = run_scene(
        "scenes/paper_sim.toml",
        &[
            base[0],
            "channel.forward={model=\"constant\",delay_s=0.5}",
            "channel.backward={model=\"constant\",delay_s=0.5}",
        ],
    );
    let row = |name: &str, s: &coteleop::metrics::Summary| {
        format!(
            "{name}: master {:.3} mm, locked {:.3} mm, shape {:.3} mm, dropped {}",
            s.master_error_rms_m.unwrap() * 1e3,
            s.locked_error_rms_m.unwrap() * 1e3,
            s.shape_error_rms_m.unwrap() * 1e3,
            s.sponge_dropped
        )
    };
    let msg = format!(
        "{}; {}; {}",
        row("no delay", &zero),
        row("eq. 63", &paper),
        row("0.5 s", &large)
    );
    println!("{msg}");
    let m = |s: &coteleop::metrics::Summary| s.master_error_rms_m.unwrap();
    assert!(m(&zero) < m(&paper) && m(&paper) < m(&large), "{msg}");
    for s in [&zero, &paper, &large] {
        assert!(!s.sponge_dropped, "{msg}");
        assert!(s.locked_error_rms_m.unwrap() < 1e-2, "{msg}");
        assert!(s.shape_error_rms_m.unwrap() < 1e-3, "{msg}");
    }
}
