//! URDF text through `RobotModel` and one evaluation of its kinematics and
//! dynamics at rest.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../robots/fuzzed.urdf");
    let Ok(model) = coteleop::model::RobotModel::from_urdf_str(text, &path, None) else {
        return;
    };
    let zeros = vec![0.0; model.dof()];
    let _ = coteleop::inspect::evaluate(&model, &zeros, &zeros);
});
