//! A device in the loop over loopback UDP: a thread plays the haptic
//! device of scenes/device_master.toml, speaking the protocol as
//! docs/device-protocol.md writes it (encoded and decoded here by hand, not
//! with the crate's own codec). It lifts the grasp, falls silent, sends
//! malformed, late and flooding datagrams, and checks the force it gets
//! back against the master law (eq. 21-22) computed on its own side.

use crate::common::{coteleop, crate_path, temp_dir};
use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const M_KG: f64 = 0.045;
const LAMBDA: f64 = 1.0;
const K_M: f64 = 2.0;
const RATE_BOUND: f64 = 0.2;
const LIFT_M: f64 = 0.03;
/// Below the law's largest force in the lift, so some replies are clamped.
const MAX_FORCE_N: f64 = 0.04;

fn header(kind: u16, seq: u64, t: f64, axes: u32) -> Vec<u8> {
    let mut b = Vec::with_capacity(80);
    b.extend_from_slice(b"CTLP");
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&kind.to_le_bytes());
    b.extend_from_slice(&seq.to_le_bytes());
    b.extend_from_slice(&t.to_le_bytes());
    b.extend_from_slice(&axes.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    b
}

fn state(seq: u64, t: f64, x: [f64; 3], xd: [f64; 3]) -> Vec<u8> {
    let mut b = header(1, seq, t, 3);
    for v in x.iter().chain(&xd) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

/// One reply, as the device reads it.
struct Reply {
    flags: u32,
    echo_seq: u64,
    force: [f64; 3],
    x_l: [f64; 3],
    xd_l: [f64; 3],
    slaves_z: Vec<f64>,
    /// 1 for a reply to the device's first session, 0 for the current.
    session: usize,
}

fn parse_reply(b: &[u8]) -> Reply {
    assert_eq!(&b[0..4], b"CTLP");
    assert_eq!(u16::from_le_bytes([b[6], b[7]]), 3, "a reply");
    assert_eq!(u32_at(b, 24), 3, "three axes");
    let k = u32_at(b, 56) as usize;
    assert_eq!(k, 2, "two slaves");
    assert_eq!(b.len(), 64 + 8 * 3 * (3 + k));
    let v = |i: usize| f64_at(b, 64 + 8 * i);
    Reply {
        flags: u32_at(b, 28),
        echo_seq: u64::from_le_bytes(b[32..40].try_into().unwrap()),
        force: [v(0), v(1), v(2)],
        x_l: [v(3), v(4), v(5)],
        xd_l: [v(6), v(7), v(8)],
        slaves_z: (0..k).map(|s| v(9 + 3 * s + 2)).collect(),
        session: 0,
    }
}

/// The device's lift: z from 0 to LIFT_M over 1.5 s (smooth), then held.
fn lift(t: f64) -> (f64, f64) {
    let u = (t / 1.5).clamp(0.0, 1.0);
    let z = LIFT_M * u * u * (3.0 - 2.0 * u);
    let zd = if t < 1.5 {
        LIFT_M * 6.0 * u * (1.0 - u) / 1.5
    } else {
        0.0
    };
    (z, zd)
}

/// Eq. 21-22 on the device's side: M_m diagonal, C_m = G_m = 0.
fn master_law(x: &[f64; 3], xd: &[f64; 3], x_l: &[f64; 3], xd_l: &[f64; 3]) -> [f64; 3] {
    let mut f = [0.0; 3];
    for a in 0..3 {
        let e = x[a] - x_l[a];
        let psi = LAMBDA * (1.0 + xd_l[a].signum()) * xd_l[a];
        let acc = -LAMBDA * (xd[a] - (1.0 - RATE_BOUND) * xd_l[a]) + RATE_BOUND * psi;
        f[a] = M_KG * acc - K_M * (xd[a] + LAMBDA * e);
    }
    f
}

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn a_device_master_drives_the_grasp_and_feels_the_master_law() {
    let port = free_udp_port();
    let dir = temp_dir("device-master");
    let summary_path = dir.join("summary.json");
    let child = coteleop()
        .arg("run")
        .arg(crate_path("scenes/device_master.toml"))
        .args(["--duration", "4", "--no-record", "--summary"])
        .arg(&summary_path)
        .args([
            "--set",
            &format!("device.bind=\"127.0.0.1:{port}\""),
            "--set",
            "device.wait_s=20",
            "--set",
            "control.master.delay_rate_bound=0.2",
            "--set",
            &format!("device.max_force_n={MAX_FORCE_N}"),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_nonblocking(true).unwrap();
    // Another local process that tries to take the master over.
    let intruder = UdpSocket::bind("127.0.0.1:0").unwrap();
    intruder.set_nonblocking(true).unwrap();
    let mut intruder_sent = 0u64;
    let sim = format!("127.0.0.1:{port}");
    let mut sent: std::collections::HashMap<u64, ([f64; 3], [f64; 3], Instant)> =
        Default::default();
    let mut replies = Vec::new();
    let mut rtts_us = Vec::new();
    let mut answered = std::collections::HashSet::new();
    let mut seq = 0u64;
    let mut buf = [0u8; 1024];
    let start = Instant::now();
    let mut malformed_sent = false;
    let mut restarted = false;
    // The records of the first session, once the device restarted.
    let mut sessions = Vec::new();
    let mut flood_sent = 0u64;
    // The device runs until the simulation's replies stop.
    let mut last_reply = Instant::now();
    loop {
        let t = start.elapsed().as_secs_f64();
        let (z, zd) = lift(t);
        let (x, xd) = ([0.0, 0.0, z], [0.0, 0.0, zd]);
        // Silent for 0.3 s from 2.0 s: the link goes safe. Then the device
        // comes back restarted, its sequence from 1: a new session.
        let silent = (2.0..2.3).contains(&t);
        if t >= 2.3 && !restarted {
            restarted = true;
            seq = 0;
            sessions.push(std::mem::take(&mut sent));
        }
        if !silent {
            seq += 1;
            sock.send_to(&state(seq, t, x, xd), &sim).unwrap();
            sent.insert(seq, (x, xd, Instant::now()));
        }
        if t > 1.0 && !malformed_sent {
            malformed_sent = true;
            let good = state(seq + 1, t, x, xd);
            let mut bad_magic = good.clone();
            bad_magic[0] = b'X';
            let mut bad_version = good.clone();
            bad_version[4] = 2;
            let short = good[..good.len() - 8].to_vec();
            let mut nan = state(seq + 1, t, x, xd);
            nan[32 + 16..32 + 24].copy_from_slice(&f64::NAN.to_le_bytes());
            let mut two_axes = header(1, seq + 1, t, 2);
            two_axes.extend_from_slice(&[0u8; 32]);
            let mut force_kind = header(2, seq + 1, t, 3);
            force_kind.extend_from_slice(&[0u8; 24]);
            let late = state(seq - 5, t, x, xd);
            let mut flagged = state(seq + 1, t, x, xd);
            flagged[28] = 1;
            for d in [
                &flagged,
                &bad_magic,
                &bad_version,
                &short,
                &nan,
                &two_axes,
                &force_kind,
                &late,
            ] {
                sock.send_to(d, &sim).unwrap();
            }
        }
        // From 1.2 to 1.6 s the intruder sends valid records far away,
        // with a sequence number far ahead.
        if (1.2..1.6).contains(&t) {
            let far = state(1_000_000_000 + intruder_sent, t, [0.3, 0.3, 0.6], [0.0; 3]);
            if intruder.send_to(&far, &sim).is_ok() {
                intruder_sent += 1;
            }
        }
        // A flood at 3.0 s: 3000 datagrams of garbage as fast as possible.
        if t > 3.0 && flood_sent == 0 {
            let junk = [0xABu8; 48];
            for _ in 0..3000 {
                if sock.send_to(&junk, &sim).is_ok() {
                    flood_sent += 1;
                }
            }
        }
        loop {
            match sock.recv_from(&mut buf) {
                Ok((n, _)) => {
                    let mut r = parse_reply(&buf[..n]);
                    // Which session's record it answers: the new one's
                    // numbers stay below the old one's in this test.
                    r.session = usize::from(!restarted || r.echo_seq > seq);
                    // The round trip: a record's send to the first reply
                    // that answers it.
                    if r.flags == 0
                        && answered.insert(r.echo_seq)
                        && let Some((_, _, at)) = sent.get(&r.echo_seq)
                    {
                        rtts_us.push(at.elapsed().as_secs_f64() * 1e6);
                    }
                    replies.push(r);
                    last_reply = Instant::now();
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(_) => break,
            }
        }
        if (replies.len() > 100 && last_reply.elapsed() > Duration::from_millis(500))
            || start.elapsed() > Duration::from_secs(30)
        {
            break;
        }
        std::thread::sleep(Duration::from_micros(
            1000u64.saturating_sub((start.elapsed().as_micros() % 1000) as u64),
        ));
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary_path).unwrap()).unwrap();
    let dev = &summary["device"];

    // Every malformed datagram is dropped and counted by kind; the flood
    // lands in bad_magic as far as the socket buffer kept it.
    for key in [
        "bad_version",
        "bad_length",
        "non_finite",
        "bad_axes",
        "bad_kind",
        "bad_flags",
        "reordered",
    ] {
        assert_eq!(dev["dropped"][key], 1, "{key}: {dev}");
    }
    // The intruder took nothing and was answered nothing: every one of its
    // records is counted as another sender's.
    assert!(intruder_sent > 100, "{intruder_sent}");
    assert_eq!(dev["dropped"]["foreign_sender"], intruder_sent, "{dev}");
    let mut b = [0u8; 1024];
    assert!(
        intruder.recv_from(&mut b).is_err(),
        "a reply to the intruder"
    );
    let bad_magic = dev["dropped"]["bad_magic"].as_u64().unwrap();
    assert!(
        bad_magic > 1 && bad_magic <= 1 + flood_sent,
        "bad_magic {bad_magic} of {flood_sent} flooded: {dev}"
    );
    assert_eq!(summary["sponge_dropped"], false, "{summary}");

    // The silence: one timeout, about 200 updates safe (0.3 s less the
    // 0.1 s timeout), a warning printed once, zero force meanwhile.
    assert_eq!(dev["timeouts"], 1, "{dev}");
    let safe_updates = dev["safe_updates"].as_u64().unwrap();
    assert!((150..=260).contains(&safe_updates), "{dev}");
    assert_eq!(stderr.matches("warning: device: nothing valid").count(), 1);
    let safe: Vec<&Reply> = replies.iter().filter(|r| r.flags & 1 != 0).collect();
    assert!(safe.len() as u64 >= safe_updates - 10, "{}", safe.len());
    assert!(safe.iter().all(|r| r.force == [0.0; 3]));

    // The force is the master law on what the device sent and the X_L the
    // master side received (hold: X_m is the record itself); above
    // max_force_n, the law's direction at that magnitude, flagged CLAMPED.
    let (mut checked, mut clamped, mut restarted_checked) = (0, 0, 0);
    for r in replies.iter().filter(|r| r.flags & 1 == 0) {
        let records = if r.session == 1 { &sessions[0] } else { &sent };
        let Some((x, xd, _)) = records.get(&r.echo_seq) else {
            continue;
        };
        let law = master_law(x, xd, &r.x_l, &r.xd_l);
        let norm = law.iter().map(|f| f * f).sum::<f64>().sqrt();
        let expected = if norm > MAX_FORCE_N {
            assert_eq!(
                r.flags, 2,
                "clamped, flagged: seq {} law {law:?} sent {:?}",
                r.echo_seq, r.force
            );
            clamped += 1;
            law.map(|f| f * MAX_FORCE_N / norm)
        } else {
            assert_eq!(r.flags, 0, "{law:?} needs no clamping");
            law
        };
        for (want, got) in expected.iter().zip(&r.force) {
            assert!(
                (want - got).abs() <= 1e-12 * (1.0 + want.abs()),
                "law {law:?} expected {expected:?}, sent {:?}",
                r.force
            );
        }
        checked += 1;
        restarted_checked += usize::from(r.session == 0);
    }
    assert!(checked > 3000, "{checked} replies checked");
    // The restarted device was taken again, its low numbers not "late".
    assert!(
        restarted_checked > 1000,
        "{restarted_checked} after the restart"
    );
    assert!(clamped > 10, "{clamped} replies clamped");
    assert!(dev["clamped_updates"].as_u64().unwrap() >= clamped, "{dev}");

    // The sponge moved with the device: the slaves and the grasped sponge
    // are LIFT_M higher at the end.
    let first = &replies[0].slaves_z;
    let last = &replies.last().unwrap().slaves_z;
    for (z0, z1) in first.iter().zip(last) {
        assert!(
            (z1 - z0 - LIFT_M).abs() < 0.005,
            "a slave rose {:.4} m for the device's {LIFT_M}",
            z1 - z0
        );
    }
    let centroid_z = summary["sponge_centroid_final_m"][2].as_f64().unwrap();
    assert!(
        (centroid_z - 0.3505 - LIFT_M).abs() < 0.008,
        "sponge centroid z {centroid_z}"
    );
    rtts_us.sort_by(f64::total_cmp);
    eprintln!(
        "loopback round trip over {} replies: p50 {:.0} us, p99 {:.0} us",
        rtts_us.len(),
        rtts_us[rtts_us.len() / 2],
        rtts_us[rtts_us.len() * 99 / 100]
    );
}

#[test]
fn the_reference_emulator_drives_a_force_input() {
    // The shipped Python emulator, an independent client of the protocol.
    if Command::new("python3").arg("--version").output().is_err() {
        panic!("python3 is needed for the reference device emulator");
    }
    let port = free_udp_port();
    let dir = temp_dir("device-force");
    let summary_path = dir.join("summary.json");
    let child = coteleop()
        .arg("run")
        .arg(crate_path("scenes/device_force.toml"))
        .args(["--duration", "2", "--no-record", "--summary"])
        .arg(&summary_path)
        .args(["--set", &format!("device.bind=\"127.0.0.1:{port}\"")])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let emulator = Command::new("python3")
        .arg(crate_path("examples/device/device_emulator.py"))
        .args([
            "--sim",
            &format!("127.0.0.1:{port}"),
            "--mode",
            "force",
            "--rate",
            "500",
            "--duration",
            "3",
            "--amplitude",
            "0.0",
            "0.0",
            "0.05",
            "--offset",
            "0.0",
            "--phase-deg",
            "0.0",
            "--drop-every",
            "7",
            "--reorder-every",
            "11",
            "--corrupt-every",
            "13",
        ])
        .output()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let said = String::from_utf8_lossy(&emulator.stdout);
    assert!(emulator.status.success(), "{said}");
    assert!(said.contains("round trip"), "{said}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary_path).unwrap()).unwrap();
    let dev = &summary["device"];
    // 500 Hz into a 1 kHz loop: every update replied, about 1000 records
    // taken, the corrupted and the reordered ones dropped.
    assert_eq!(dev["replies"], 2000, "{dev}");
    let taken = dev["taken"].as_u64().unwrap();
    assert!((550..=1000).contains(&taken), "{dev}");
    assert!(dev["dropped"]["bad_magic"].as_u64().unwrap() > 50, "{dev}");
    assert!(dev["dropped"]["reordered"].as_u64().unwrap() > 50, "{dev}");
    assert_eq!(dev["timeouts"], 0, "{dev}");
    assert_eq!(summary["sponge_dropped"], false);
}

/// Nobody sends: the run waits `wait_s`, says nobody answered, and exits
/// 3, a status of its own (not a diverged run's 1).
#[test]
fn no_device_within_wait_s_exits_3() {
    let port = free_udp_port();
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/device_master.toml"))
        .args(["--no-record", "--set"])
        .arg(format!("device.bind=\"127.0.0.1:{port}\""))
        .args(["--set", "device.wait_s=0.3"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains(&port.to_string()), "{stderr}");
}
