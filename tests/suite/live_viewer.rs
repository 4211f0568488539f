//! `run --connect`: the recording streamed live to a real Rerun gRPC
//! server (the SDK's own message proxy, the one a viewer hosts, run in the
//! test process), beside the file through one stream with two sinks; and
//! the messages when no viewer answers.

use crate::common::{RrdChunk, coteleop, crate_path, read_rrd, rrd_chunk, temp_dir};
use coteleop::record::rerun_api as rerun;
use rerun::external::re_grpc_server::{self, ServerOptions, shutdown};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::time::{Duration, Instant};

/// A port nobody listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A Rerun gRPC server on a fresh loopback port.
struct Viewer {
    rx: re_log_channel::LogReceiver,
    url: String,
    _handle: re_grpc_server::MessageProxyHandle,
    _runtime: tokio::runtime::Runtime,
}

fn spawn_viewer() -> Viewer {
    let port = free_port();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let _entered = runtime.enter();
    let addr = SocketAddr::from(([127, 0, 0, 1], port));
    let (rx, handle) =
        re_grpc_server::spawn_with_recv(addr, ServerOptions::default(), shutdown::never());
    let start = Instant::now();
    while TcpStream::connect(addr).is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "the gRPC server did not listen"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    Viewer {
        rx,
        url: format!("rerun+http://127.0.0.1:{port}/proxy"),
        _handle: handle,
        _runtime: runtime,
    }
}

/// Every chunk the server received, until it has been quiet for a second.
fn received_chunks(viewer: &Viewer) -> Vec<RrdChunk> {
    let mut out = Vec::new();
    while let Ok(msg) = viewer.rx.recv_timeout(Duration::from_secs(1)) {
        if let Some(re_log_channel::DataSourceMessage::LogMsg(m)) = msg.data() {
            out.extend(rrd_chunk(m).unwrap());
        }
    }
    out
}

/// The chunks as comparable keys, in a fixed order.
fn keys(chunks: &[RrdChunk]) -> Vec<String> {
    let mut k: Vec<String> = chunks
        .iter()
        .map(|c| {
            format!(
                "{} {} {} {} {:?} {:?}",
                c.blueprint, c.is_static, c.entity, c.rows, c.scalars, c.texts
            )
        })
        .collect();
    k.sort();
    k
}

#[test]
fn the_viewer_receives_exactly_what_the_file_holds() {
    let viewer = spawn_viewer();
    let dir = temp_dir("live-two-sinks");
    let rrd = dir.join("paper_sim.rrd");
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", "0.6", "--connect", &viewer.url, "--rrd"])
        .arg(&rrd)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains(&format!("streamed live to   {}", viewer.url)),
        "{stdout}"
    );
    let live = received_chunks(&viewer);
    let file = read_rrd(&rrd).unwrap();
    // The run's own data: the joint series at every step and its summary.
    let q_rows: usize = live
        .iter()
        .filter(|c| c.entity == "/signals/robots/slave1/tau")
        .map(|c| c.rows)
        .sum();
    assert_eq!(
        q_rows, 601,
        "a row of slave1's torques at the start and after every step"
    );
    let summary = live
        .iter()
        .flat_map(|c| &c.texts)
        .find(|t| t.contains("Run summary"))
        .expect("the summary reached the viewer");
    assert!(summary.contains("\"sim_time_s\": 0.6"), "{summary}");
    // The same stream went to both sinks: chunk for chunk the same data.
    assert_eq!(keys(&live), keys(&file));
}

#[test]
fn without_a_viewer_the_run_says_so_and_writes_the_file() {
    let dir = temp_dir("live-no-viewer");
    let rrd = dir.join("paper_sim.rrd");
    let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", "0.2", "--connect", &url, "--rrd"])
        .arg(&rrd)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains(&format!("no Rerun viewer answered at {url}"))
            && stderr.contains(&format!("goes on writing {}", rrd.display())),
        "{stderr}"
    );
    let chunks = read_rrd(&rrd).unwrap();
    assert!(
        chunks
            .iter()
            .any(|c| c.entity == "/signals/robots/slave1/q")
    );

    // Without a file there is nothing to do: it fails at once, saying why.
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--duration", "0.2", "--connect", &url])
        .current_dir(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!("no Rerun viewer answered at {url}"))
            && stderr.contains("nothing ran"),
        "{stderr}"
    );
    assert!(
        !dir.join("paper_sim.rrd.partial").exists()
            && std::fs::read_dir(&dir).unwrap().count() == 1,
        "no file left behind"
    );
}

#[test]
fn a_url_that_is_not_a_viewer_is_refused_before_the_run() {
    let out = coteleop()
        .arg("run")
        .arg(crate_path("scenes/paper_sim.toml"))
        .args(["--connect", "http://127.0.0.1:9876"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--connect http://127.0.0.1:9876")
            && stderr.contains("rerun+http://127.0.0.1:9876/proxy"),
        "{stderr}"
    );
}

#[test]
fn a_tls_viewer_url_is_refused_before_the_run_with_the_way_around() {
    // The build links no TLS provider: refused at once, not reported
    // after 3 s as a viewer that did not answer.
    for url in [
        "rerun+https://127.0.0.1:443/proxy",
        "rerun://127.0.0.1:443/proxy",
    ] {
        let out = coteleop()
            .arg("run")
            .arg(crate_path("scenes/paper_sim.toml"))
            .args(["--duration", "0.2", "--connect", url])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains(&format!("--connect {url}"))
                && stderr.contains("plain gRPC only")
                && stderr.contains("ssh -L 9876"),
            "{stderr}"
        );
    }
}
