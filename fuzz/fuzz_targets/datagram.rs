//! Device datagrams: the header and both record kinds, and the reply decoder.
#![no_main]

use coteleop::device::protocol::{Kind, decode_device, decode_header, decode_reply};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = decode_header(data);
    for axes in [1, 2, 3] {
        let _ = decode_device(data, Kind::DeviceState, axes);
        let _ = decode_device(data, Kind::DeviceForce, axes);
    }
    let _ = decode_reply(data);
});
