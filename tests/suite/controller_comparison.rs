//! On paper_sim (±50 % mass uncertainty, the delays of eq. 63), on the same
//! loop and rate (1 kHz): HOSMC's slave-torque ripple (median peak-to-peak
//! above 5 Hz per 1 s window, over the joint's RMS) is at most 1/10 of
//! first-order SMC's on the same sliding surfaces, and HOSMC's locked and
//! shape errors are no worse than the passive-decomposition PD's; the
//! measured ratios are in the messages.

use crate::common::run_scene;
use coteleop::metrics::Summary;

#[test]
fn hosmc_against_smc_and_pd() {
    let hosmc = run_scene("scenes/paper_sim.toml", &[]);
    let smc = run_scene("scenes/paper_sim.toml", &["control.kind=\"smc\""]);
    let pd = run_scene("scenes/paper_sim.toml", &["control.kind=\"pd\""]);
    let ripple = |s: &Summary| s.slave_torque_ripple_ratio_max.unwrap();
    let grasp = |s: &Summary| s.grasp_force_ripple_p2p_max_n.unwrap();
    let locked = |s: &Summary| s.locked_error_rms_m.unwrap();
    let shape = |s: &Summary| s.shape_error_rms_m.unwrap();
    let msg = format!(
        "slave torque ripple / rms: hosmc {:.2e}, smc {:.2e} (smc/hosmc {:.0}), pd {:.2e}; grasp-force ripple (N): hosmc {:.2e}, smc {:.2e}, pd {:.2e}; locked rms (mm): hosmc {:.4}, smc {:.4}, pd {:.4} (pd/hosmc {:.0}); shape rms (mm): hosmc {:.4}, smc {:.4}, pd {:.4} (pd/hosmc {:.0})",
        ripple(&hosmc),
        ripple(&smc),
        ripple(&smc) / ripple(&hosmc),
        ripple(&pd),
        grasp(&hosmc),
        grasp(&smc),
        grasp(&pd),
        locked(&hosmc) * 1e3,
        locked(&smc) * 1e3,
        locked(&pd) * 1e3,
        locked(&pd) / locked(&hosmc),
        shape(&hosmc) * 1e3,
        shape(&smc) * 1e3,
        shape(&pd) * 1e3,
        shape(&pd) / shape(&hosmc),
    );
    println!("{msg}");
    assert!(ripple(&smc) >= 10.0 * ripple(&hosmc), "{msg}");
    assert!(grasp(&smc) >= 10.0 * grasp(&hosmc), "{msg}");
    assert!(locked(&hosmc) <= locked(&pd), "{msg}");
    assert!(shape(&hosmc) <= shape(&pd), "{msg}");
    for s in [&hosmc, &smc, &pd] {
        assert!(
            !s.sponge_dropped,
            "{} drops the sponge: {msg}",
            s.controller
        );
    }
}
