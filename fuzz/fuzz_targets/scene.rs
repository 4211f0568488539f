//! A scene's TOML text, then `--set` overrides, through load and compile
//! and a few steps. Input: the TOML, optionally followed by a line `%%`
//! and one `KEY=VALUE` override per line.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

/// Steps run after a scene compiles: enough to reach the controllers, the
/// channel and the sponge once each.
const STEPS: usize = 5;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let (scene, sets) = match text.split_once("\n%%\n") {
        Some((scene, sets)) => (scene, sets.lines().map(str::to_string).collect()),
        None => (text, Vec::new()),
    };
    // In the scenes folder, so the shipped robots resolve.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes/fuzzed.toml");
    let Ok(loaded) = coteleop::scene::load_str(scene, &path, &sets) else {
        return;
    };
    // Devices would bind sockets: the loader and compile are what is fuzzed.
    let Ok(mut sim) = coteleop::runner::Simulation::from_loaded(&loaded) else {
        return;
    };
    if sim.model().device.is_some() {
        return;
    }
    for _ in 0..STEPS {
        if sim.is_finished() || sim.step().is_err() {
            break;
        }
    }
});
