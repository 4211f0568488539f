//! On paper_sim (±50 % mass uncertainty, the delays of eq. 63), HOSMC's
//! torque chatter index is at least 10x lower than first-order SMC's on the
//! same sliding surfaces and loop, and HOSMC's locked and shape errors are
//! no worse than the passive-decomposition PD's; the measured ratios are in
//! the messages.

mod common;

use common::run_scene;

#[test]
fn hosmc_against_smc_and_pd() {
    let hosmc = run_scene("scenes/paper_sim.toml", &[]);
    let smc = run_scene("scenes/paper_sim.toml", &["control.kind=\"smc\""]);
    let pd = run_scene("scenes/paper_sim.toml", &["control.kind=\"pd\""]);
    let chatter = |s: &coteleop::metrics::Summary| s.torque_chatter_index.unwrap();
    let locked = |s: &coteleop::metrics::Summary| s.locked_error_rms_m.unwrap();
    let shape = |s: &coteleop::metrics::Summary| s.shape_error_rms_m.unwrap();
    let msg = format!(
        "chatter index (1/s): hosmc {:.1}, smc {:.1} (smc/hosmc {:.1}), pd {:.2}; locked rms (mm): hosmc {:.3}, smc {:.3}, pd {:.3} (pd/hosmc {:.1}); shape rms (mm): hosmc {:.3}, smc {:.3}, pd {:.3} (pd/hosmc {:.1})",
        chatter(&hosmc),
        chatter(&smc),
        chatter(&smc) / chatter(&hosmc),
        chatter(&pd),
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
    assert!(chatter(&smc) >= 10.0 * chatter(&hosmc), "{msg}");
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
