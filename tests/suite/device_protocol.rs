//! The device wire format (coteleop::device::protocol) against the byte
//! offsets of docs/device-protocol.md, every way a datagram is refused, no
//! panic on any bytes; and the scene errors of the device link.

use crate::common::{crate_path, temp_dir};
use coteleop::device::protocol::{
    DeviceRecord, DropReason, Kind, MAX_DATAGRAM_BYTES, Reply, decode_device, decode_reply,
};
use proptest::prelude::*;

fn encoded(r: &DeviceRecord) -> Vec<u8> {
    let mut buf = [0u8; MAX_DATAGRAM_BYTES];
    let n = r.encode(&mut buf);
    buf[..n].to_vec()
}

#[test]
fn a_state_record_has_the_documented_layout() {
    let r = DeviceRecord::new(
        Kind::DeviceState,
        7,
        1.5,
        3,
        &[0.1, 0.2, 0.3, -1.0, -2.0, -3.0],
    );
    let b = encoded(&r);
    assert_eq!(b.len(), 32 + 16 * 3, "80 bytes for three axes");
    assert_eq!(&b[0..4], &[0x43, 0x54, 0x4C, 0x50]);
    assert_eq!(u16::from_le_bytes([b[4], b[5]]), 1);
    assert_eq!(u16::from_le_bytes([b[6], b[7]]), 1);
    assert_eq!(u64::from_le_bytes(b[8..16].try_into().unwrap()), 7);
    assert_eq!(f64::from_le_bytes(b[16..24].try_into().unwrap()), 1.5);
    assert_eq!(u32::from_le_bytes(b[24..28].try_into().unwrap()), 3);
    assert_eq!(u32::from_le_bytes(b[28..32].try_into().unwrap()), 0);
    assert_eq!(f64::from_le_bytes(b[32..40].try_into().unwrap()), 0.1);
    assert_eq!(f64::from_le_bytes(b[56..64].try_into().unwrap()), -1.0);
    assert_eq!(decode_device(&b, Kind::DeviceState, 3), Ok(r));
}

#[test]
fn a_reply_has_the_documented_layout() {
    let (force, x_l, xd_l) = ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]);
    let slaves = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0];
    let mut buf = [0u8; MAX_DATAGRAM_BYTES];
    let n = Reply {
        sequence: 3,
        timestamp_s: 0.25,
        flags: 2,
        echo_sequence: 99,
        echo_timestamp_s: 12.5,
        sim_time_s: 0.125,
        force_n: &force,
        x_l: &x_l,
        xd_l: &xd_l,
        slaves_x: &slaves,
    }
    .encode(&mut buf);
    let b = &buf[..n];
    assert_eq!(n, 184, "64 + 8 m (3 + k) with m = 3, k = 2");
    assert_eq!(u16::from_le_bytes([b[6], b[7]]), 3);
    assert_eq!(u32::from_le_bytes(b[28..32].try_into().unwrap()), 2);
    assert_eq!(u64::from_le_bytes(b[32..40].try_into().unwrap()), 99);
    assert_eq!(f64::from_le_bytes(b[40..48].try_into().unwrap()), 12.5);
    assert_eq!(f64::from_le_bytes(b[48..56].try_into().unwrap()), 0.125);
    assert_eq!(u32::from_le_bytes(b[56..60].try_into().unwrap()), 2);
    assert_eq!(f64::from_le_bytes(b[64..72].try_into().unwrap()), 1.0);
    assert_eq!(f64::from_le_bytes(b[88..96].try_into().unwrap()), 4.0);
    assert_eq!(f64::from_le_bytes(b[112..120].try_into().unwrap()), 7.0);
    assert_eq!(f64::from_le_bytes(b[136..144].try_into().unwrap()), 10.0);
    let r = decode_reply(b).unwrap();
    assert_eq!(r.force_n, force);
    assert_eq!(
        r.slaves_x,
        vec![vec![10.0, 11.0, 12.0], vec![13.0, 14.0, 15.0]]
    );
}

#[test]
fn every_malformed_datagram_is_refused_with_its_reason() {
    let good = encoded(&DeviceRecord::new(Kind::DeviceState, 1, 0.0, 3, &[0.0; 6]));
    let with = |f: &dyn Fn(&mut Vec<u8>)| {
        let mut b = good.clone();
        f(&mut b);
        decode_device(&b, Kind::DeviceState, 3)
    };
    assert_eq!(with(&|b| b[1] = b'X'), Err(DropReason::BadMagic));
    assert_eq!(with(&|b| b.truncate(3)), Err(DropReason::BadMagic));
    assert_eq!(with(&|b| b[4] = 2), Err(DropReason::BadVersion));
    assert_eq!(with(&|b| b[6] = 9), Err(DropReason::BadKind));
    assert_eq!(with(&|b| b[6] = 2), Err(DropReason::BadKind));
    assert_eq!(with(&|b| b.truncate(20)), Err(DropReason::BadLength));
    assert_eq!(with(&|b| b.push(0)), Err(DropReason::BadLength));
    assert_eq!(with(&|b| b.truncate(72)), Err(DropReason::BadLength));
    assert_eq!(with(&|b| b[24] = 2), Err(DropReason::BadAxes));
    assert_eq!(with(&|b| b[24] = 0), Err(DropReason::BadAxes));
    assert_eq!(
        with(&|b| b[24..28].copy_from_slice(&u32::MAX.to_le_bytes())),
        Err(DropReason::BadAxes)
    );
    for at in [16, 32, 72] {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(
                with(&|b| b[at..at + 8].copy_from_slice(&bad.to_le_bytes())),
                Err(DropReason::NonFinite),
                "{bad} at byte {at}"
            );
        }
    }
    let put =
        |at: usize, v: f64| move |b: &mut Vec<u8>| b[at..at + 8].copy_from_slice(&v.to_le_bytes());
    assert_eq!(
        with(&put(32, 10.5)),
        Err(DropReason::OutOfRange),
        "a position of 10.5 m"
    );
    assert_eq!(
        with(&put(56, -101.0)),
        Err(DropReason::OutOfRange),
        "a velocity of 101 m/s"
    );
    assert!(with(&put(32, 9.9)).is_ok());
    assert!(with(&|_| ()).is_ok());
}

proptest! {
    #[test]
    fn any_bytes_decode_or_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let _ = decode_device(&bytes, Kind::DeviceState, 3);
        let _ = decode_device(&bytes, Kind::DeviceForce, 1);
        let _ = decode_reply(&bytes);
    }

    #[test]
    fn a_record_survives_the_wire(
        axes in 1usize..=6,
        seq in any::<u64>(),
        t in -1e9f64..1e9,
        values in proptest::collection::vec(-9.9f64..9.9, 12),
        force in any::<bool>(),
        flip in any::<(usize, u8)>(),
    ) {
        let kind = if force { Kind::DeviceForce } else { Kind::DeviceState };
        let n = kind.values_per_axis() * axes;
        let r = DeviceRecord::new(kind, seq, t, axes, &values[..n]);
        let mut b = encoded(&r);
        prop_assert_eq!(decode_device(&b, kind, axes), Ok(r));
        // One changed byte: decoded as some record or refused, never more.
        let at = flip.0 % b.len();
        b[at] ^= flip.1;
        let _ = decode_device(&b, kind, axes);
    }
}

/// device_master.toml with `edit` applied, written beside nothing it needs
/// (the URDF paths made absolute).
fn device_scene(name: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let robots = crate_path("robots").display().to_string();
    let text = std::fs::read_to_string(crate_path("scenes/device_master.toml"))
        .unwrap()
        .replace("../robots", &robots);
    let dir = temp_dir(&format!("device-scene-{name}"));
    let path = dir.join("scene.toml");
    std::fs::write(&path, edit(text)).unwrap();
    path
}

fn scene_error(path: &std::path::Path, set: &[&str]) -> String {
    match coteleop::sim::Simulation::from_scene_file(path, set) {
        Ok(_) => panic!("{} was accepted", path.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn device_scenes_that_cannot_run_say_what_to_change() {
    let plain = device_scene("plain", |t| t);
    let cases: Vec<(&[&str], &str)> = vec![
        (
            &["robots.master.urdf=\"x.urdf\""],
            "robots.master.urdf: robot 'master' is an external device",
        ),
        (
            &["device.bind=\"localhost\""],
            "device.bind: \"localhost\" is not an IP address and port",
        ),
        (
            &["device.timeout_ms=0"],
            "device.timeout_ms: must be above 0",
        ),
        (
            &["device.max_force_n=nan"],
            "device.max_force_n: NaN is not a finite number",
        ),
        (
            &["device.inertia_kg=[1.0, 2.0]"],
            "device.inertia_kg: has 2 values",
        ),
        (
            &["device.inertia_kg=[0.0]"],
            "device.inertia_kg: must be masses",
        ),
        (&["device.interpolation=\"cubic\""], "device.interpolation"),
        (
            &["control.kind=\"joint_pd\""],
            "has no master law for the device 'master'",
        ),
        (
            &["robots.slave1.role=\"device\""],
            "robots.slave1.urdf: robot 'slave1' is an external device",
        ),
    ];
    for (set, says) in cases {
        let e = scene_error(&plain, set);
        assert!(e.contains(says), "{set:?}: {e}");
    }
    let no_link = device_scene("no-link", |t| {
        let i = t.find("[device]").unwrap();
        let j = t[i..].find("\n\n").unwrap() + i;
        format!("{}{}", &t[..i], &t[j..])
    });
    let e = scene_error(&no_link, &[]);
    assert!(
        e.contains("device: missing: an external device needs the [device] table"),
        "{e}"
    );
    let two = device_scene("two", |t| {
        format!("{t}\n[robots.master2]\nrole = \"device\"\ntask_axes = \"xyz\"\n")
    });
    let e = scene_error(&two, &[]);
    assert!(
        e.contains("2 robots have role = \"device\"; the loop has one master"),
        "{e}"
    );
    let with_hand = device_scene("hand", |t| {
        format!("{t}\n[operator]\ndamping_n_s_per_m = [1.0, 1.0, 1.0]\n")
    });
    let e = scene_error(&with_hand, &[]);
    assert!(e.contains("operator: the master is a device"), "{e}");
    let unused = scene_error(
        &crate_path("scenes/paper_experiment.toml"),
        &["device.bind=\"127.0.0.1:47001\""],
    );
    assert!(
        unused.contains("device: nothing reads this link"),
        "{unused}"
    );
    let scripted_force = scene_error(
        &crate_path("scenes/device_force.toml"),
        &["operator.damping_n_s_per_m=[1.0, 1.0, 1.0]"],
    );
    assert!(
        scripted_force.contains(
            "operator.damping_n_s_per_m: kind = \"device\" takes F_h as the device measures it"
        ),
        "{scripted_force}"
    );
}

#[test]
fn unattended_runs_refuse_a_device_scene() {
    let mut sim = coteleop::sim::Simulation::from_scene_file(
        crate_path("scenes/device_master.toml"),
        &["sim.duration_s=0.1"],
    )
    .unwrap();
    let e = coteleop::session::run(&mut sim, &coteleop::session::RunOptions::default())
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("listening on 127.0.0.1:47001")
            && e.contains("only `coteleop run` puts a device in the loop"),
        "{e}"
    );
}
