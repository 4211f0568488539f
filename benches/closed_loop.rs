//! The whole step loop (`cargo bench --bench closed_loop`): paper_sim and
//! paper_experiment with and without recording, then the scaling tables
//! (sponge resolution, slave count). Prints the same table as
//! `coteleop bench --scaling`: medians of microseconds per step, the
//! real-time factor, the time per phase, and the tracking errors.

use coteleop::app::bench::{closed_loop_table, scaling_tables};
use std::path::Path;

const REPEATS: usize = 3;

fn main() {
    // `cargo bench` passes flags such as --bench; nothing to parse.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    // Each scene for its own duration: the recorder's first flushes touch
    // fresh memory (~40 ms once), which a 5 s run would spread over too few
    // steps.
    let sets: Vec<String> = Vec::new();
    println!(
        "closed loop, dt = 1 ms, each scene for its own duration, median of {REPEATS} runs; phases in us per step; errors in mm"
    );
    let scenes = ["paper_sim", "paper_experiment"].map(|n| root.join(format!("scenes/{n}.toml")));
    closed_loop_table(&scenes, &sets, REPEATS).expect("scenes run");
    scaling_tables(
        &root.join("scenes"),
        coteleop::app::bench::SCALING_DURATION_S,
        REPEATS,
        &[],
    )
    .expect("scaling runs");
}
