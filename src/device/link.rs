//! The UDP link to an external device: it takes the newest valid record at
//! every step, holds it (or extrapolates it with the device's velocity)
//! between records, goes safe when the device falls silent, and sends the
//! reply. One socket, non-blocking; a bounded drain per step, so a flood
//! costs at most [`MAX_DATAGRAMS_PER_POLL`] decodes a step and never stalls
//! the loop.

use super::protocol::{
    self, DeviceRecord, DropReason, FLAG_CLAMPED, FLAG_SAFE, Kind, MAX_DATAGRAM_BYTES, Reply,
};
use super::{DeviceError, DeviceInput, DeviceModel, DeviceReport, Interpolation};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Datagrams read per step at most; the rest wait in the socket's buffer
/// (where the kernel drops what overflows).
pub const MAX_DATAGRAMS_PER_POLL: usize = 256;

/// The open link.
pub struct DeviceLink {
    model: DeviceModel,
    socket: UdpSocket,
    /// Where replies go: the scene's peer, else the session's sender.
    peer: Option<SocketAddr>,
    /// The session's sender: the first valid record's address. Records
    /// from any other are dropped until the session has been silent for
    /// `timeout_s`; then the next valid sender starts a new one.
    sender: Option<SocketAddr>,
    opened: Instant,
    newest: Option<Taken>,
    /// Mean time between records taken, s (for velocity extrapolation).
    interval_s: f64,
    safe: bool,
    warned: bool,
    reply_sequence: u64,
    buf: [u8; MAX_DATAGRAM_BYTES],
    report: DeviceReport,
}

/// The newest record taken and when it arrived.
#[derive(Debug, Clone, Copy)]
struct Taken {
    record: DeviceRecord,
    at: Instant,
}

impl DeviceLink {
    /// Binds the scene's address.
    pub fn open(model: &DeviceModel) -> Result<Self, DeviceError> {
        let socket = UdpSocket::bind(model.bind).map_err(|e| DeviceError::Bind {
            addr: model.bind,
            message: e.to_string(),
        })?;
        socket
            .set_nonblocking(true)
            .map_err(|e| DeviceError::Bind {
                addr: model.bind,
                message: e.to_string(),
            })?;
        Ok(Self {
            peer: model.peer,
            sender: None,
            model: model.clone(),
            socket,
            opened: Instant::now(),
            newest: None,
            interval_s: 0.0,
            safe: false,
            warned: false,
            reply_sequence: 0,
            buf: [0; MAX_DATAGRAM_BYTES],
            report: DeviceReport::new(model),
        })
    }

    /// The address it listens on (the scene's, or the port the system
    /// chose for port 0).
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// Waits for the first valid record, up to the scene's `wait_s`, and
    /// writes it into `input`. `interrupt` (a signal) ends the wait.
    pub fn wait_first(
        &mut self,
        input: &mut DeviceInput,
        interrupt: Option<&Arc<AtomicBool>>,
    ) -> Result<(), DeviceError> {
        let start = Instant::now();
        let wait = Duration::from_secs_f64(self.model.wait_s);
        loop {
            self.drain(Instant::now());
            if self.newest.is_some() {
                self.report.wait_s = start.elapsed().as_secs_f64();
                self.fill(Instant::now(), input);
                return Ok(());
            }
            if interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
                return Err(DeviceError::Interrupted);
            }
            if start.elapsed() >= wait {
                return Err(DeviceError::NoDevice {
                    bind: self.model.bind,
                    wait_s: self.model.wait_s,
                    dropped: self.report.dropped_total(),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Takes what arrived and writes the device's values for a control
    /// update at wall time `now` into `input`.
    pub fn poll(&mut self, now: Instant, input: &mut DeviceInput) {
        self.drain(now);
        self.fill(now, input);
    }

    /// Reads at most [`MAX_DATAGRAMS_PER_POLL`] datagrams; keeps the
    /// newest valid record.
    fn drain(&mut self, now: Instant) {
        for _ in 0..MAX_DATAGRAMS_PER_POLL {
            let (len, from) = match self.socket.recv_from(&mut self.buf) {
                Ok(x) => x,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                // A reply to a closed port comes back as an error on Linux
                // (ICMP port unreachable): not the device's data, go on.
                Err(_) => {
                    self.report.receive_errors += 1;
                    continue;
                }
            };
            self.report.datagrams += 1;
            // A datagram longer than any record fills the buffer exactly.
            let decoded = if len >= self.buf.len() {
                Err(DropReason::BadLength)
            } else {
                protocol::decode_device(&self.buf[..len], self.model.kind(), self.model.axes)
            };
            let record = match decoded {
                Ok(r) => r,
                Err(reason) => {
                    self.report.drop(reason);
                    continue;
                }
            };
            // After a silence past the timeout a device may have restarted
            // its count: its next record starts a new session.
            let session_over = self
                .newest
                .is_some_and(|n| now.duration_since(n.at).as_secs_f64() > self.model.timeout_s);
            // One device: another sender cannot take the session over
            // while it lasts.
            if !session_over && self.sender.is_some_and(|s| s != from) {
                self.report.drop(DropReason::ForeignSender);
                continue;
            }
            if !session_over
                && self
                    .newest
                    .is_some_and(|n| record.sequence <= n.record.sequence)
            {
                self.report.drop(DropReason::Reordered);
                continue;
            }
            self.sender = Some(from);
            if self.model.peer.is_none() {
                self.peer = Some(from);
            }
            if let Some(prev) = self.newest {
                let gap = now.duration_since(prev.at).as_secs_f64();
                self.report.max_gap_ms = self.report.max_gap_ms.max(gap * 1e3);
                // Mean interval over the last few records.
                self.interval_s = if self.interval_s == 0.0 {
                    gap
                } else {
                    0.9 * self.interval_s + 0.1 * gap
                };
            }
            self.report.taken += 1;
            self.newest = Some(Taken { record, at: now });
        }
    }

    /// The values for now: the newest record, held or extrapolated; safe
    /// (held still, no force) after `timeout_s` of silence.
    fn fill(&mut self, now: Instant, input: &mut DeviceInput) {
        let Some(newest) = self.newest else {
            return;
        };
        let age_s = now.duration_since(newest.at).as_secs_f64();
        let silent = age_s > self.model.timeout_s;
        if silent && !self.safe {
            self.report.timeouts += 1;
            if !self.warned {
                self.warned = true;
                eprintln!(
                    "warning: device: nothing valid on {} for {:.0} ms; safe: the slaves hold, the master force is zero (counted in the summary; warned once)",
                    self.model.bind,
                    self.model.timeout_s * 1e3
                );
            }
        }
        self.safe = silent;
        input.safe = silent;
        let m = self.model.axes;
        let values = newest.record.values();
        match self.model.kind() {
            Kind::DeviceState => {
                let (x, xd) = values.split_at(m);
                let ahead_s = match self.model.interpolation {
                    Interpolation::Hold => 0.0,
                    // No further than one device period past the record.
                    Interpolation::Velocity => age_s.min(self.interval_s),
                };
                for a in 0..m {
                    if silent {
                        // Hold where the device was last seen, at rest.
                        input.xd_m[a] = 0.0;
                    } else {
                        input.x_m[a] = x[a] + xd[a] * ahead_s;
                        input.xd_m[a] = xd[a];
                    }
                }
            }
            Kind::DeviceForce | Kind::SimReply => {
                for a in 0..m {
                    input.force_n[a] = if silent { 0.0 } else { values[a] };
                }
            }
        }
        if silent {
            self.report.safe_updates += 1;
        }
    }

    /// Sends the reply of a control update: `force_n` (F_m, clamped here
    /// to `max_force_n` by its magnitude) and the slaves' side. Zero force
    /// while safe.
    pub fn reply(
        &mut self,
        sim_time_s: f64,
        force_n: &mut [f64],
        x_l: &[f64],
        xd_l: &[f64],
        slaves_x: &[f64],
    ) {
        let mut flags = 0;
        if self.safe {
            force_n.iter_mut().for_each(|f| *f = 0.0);
            flags |= FLAG_SAFE;
        }
        let norm = force_n.iter().map(|f| f * f).sum::<f64>().sqrt();
        if norm > self.model.max_force_n {
            let k = self.model.max_force_n / norm;
            force_n.iter_mut().for_each(|f| *f *= k);
            flags |= FLAG_CLAMPED;
            self.report.clamped_updates += 1;
        }
        let Some(peer) = self.peer else {
            return;
        };
        self.reply_sequence += 1;
        let (echo_sequence, echo_timestamp_s) = self
            .newest
            .map_or((0, 0.0), |n| (n.record.sequence, n.record.timestamp_s));
        let len = Reply {
            sequence: self.reply_sequence,
            timestamp_s: self.opened.elapsed().as_secs_f64(),
            flags,
            echo_sequence,
            echo_timestamp_s,
            sim_time_s,
            force_n,
            x_l,
            xd_l,
            slaves_x,
        }
        .encode(&mut self.buf);
        match self.socket.send_to(&self.buf[..len], peer) {
            Ok(_) => self.report.replies += 1,
            Err(_) => self.report.send_errors += 1,
        }
    }

    /// The counts so far.
    pub fn report(&self) -> &DeviceReport {
        &self.report
    }
}
