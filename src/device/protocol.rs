//! The device wire format: fixed-layout little-endian UDP datagrams, one
//! record each (`docs/device-protocol.md` gives the byte offsets).
//!
//! Every datagram starts with the same 32-byte header: magic, version,
//! kind, sequence number, the sender's timestamp, the number of task axes
//! and flags. A device sends [`Kind::DeviceState`] (X_m and Xdot_m, the
//! master's end effector) or [`Kind::DeviceForce`] (F_h, the operator's
//! force); the simulation answers every control update with
//! [`Kind::SimReply`] (F_m to render, and the slaves' side of the loop).
//! Decoding never allocates and refuses anything that is not exactly one
//! well-formed record, saying why ([`DropReason`]).

/// The first four bytes of every datagram.
pub const MAGIC: [u8; 4] = *b"CTLP";
/// The protocol version this build speaks.
pub const VERSION: u16 = 1;
/// Bytes of the common header.
pub const HEADER_BYTES: usize = 32;
/// Bytes of the reply's block after the header (echo, sim time, slaves).
pub const REPLY_BLOCK_BYTES: usize = 32;
/// The most task axes a record carries (x, y, z, rx, ry, rz).
pub const MAX_AXES: usize = 6;
/// The most slaves a reply describes.
pub const MAX_SLAVES: usize = 16;
/// The largest datagram either side sends, bytes.
pub const MAX_DATAGRAM_BYTES: usize =
    HEADER_BYTES + REPLY_BLOCK_BYTES + 8 * (3 * MAX_AXES + MAX_SLAVES * MAX_AXES);

/// The largest position a device record may carry, m (a workspace, not a
/// room, away from where it engaged).
pub const MAX_POSITION_M: f64 = 10.0;
/// The largest velocity a device record may carry, m/s.
pub const MAX_VELOCITY_M_S: f64 = 100.0;
/// The largest force a device record may carry, N.
pub const MAX_FORCE_N: f64 = 10_000.0;

/// Reply flag: no valid datagram for `timeout_ms`; the slaves hold and
/// F_m is zero.
pub const FLAG_SAFE: u32 = 1;
/// Reply flag: F_m was clamped to `max_force_n`.
pub const FLAG_CLAMPED: u32 = 2;

/// What a datagram carries (header bytes 6-7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum Kind {
    /// Device to simulation: X_m (m axes), then Xdot_m (m axes); m, m/s.
    DeviceState = 1,
    /// Device to simulation: F_h (m axes), N.
    DeviceForce = 2,
    /// Simulation to device: the reply block, then F_m, X_L(t - T_b),
    /// Xdot_L(t - T_b) (m axes each) and every slave's X (m axes each).
    SimReply = 3,
}

impl Kind {
    fn from_u16(v: u16) -> Option<Self> {
        match v {
            1 => Some(Self::DeviceState),
            2 => Some(Self::DeviceForce),
            3 => Some(Self::SimReply),
            _ => None,
        }
    }

    /// f64 values per task axis in a device's record.
    pub fn values_per_axis(self) -> usize {
        match self {
            Self::DeviceState => 2,
            Self::DeviceForce => 1,
            Self::SimReply => 3,
        }
    }
}

/// Why a datagram was dropped; each is counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DropReason {
    /// The first four bytes are not [`MAGIC`].
    BadMagic,
    /// Another protocol version.
    BadVersion,
    /// A kind this side does not take (a reply sent to the simulation, a
    /// force record to a scene that reads positions...).
    BadKind,
    /// Not exactly the length its header implies.
    BadLength,
    /// An axis count other than the scene's.
    BadAxes,
    /// A NaN or infinite value or timestamp.
    NonFinite,
    /// A value no device reaches: a position beyond [`MAX_POSITION_M`], a
    /// velocity beyond [`MAX_VELOCITY_M_S`], a force beyond
    /// [`MAX_FORCE_N`].
    OutOfRange,
    /// A device record whose flags are not 0 (flags belong to replies).
    BadFlags,
    /// A sequence number not above the last one taken (late or repeated).
    Reordered,
    /// From another address than the session's sender, while the session
    /// lasts (until `timeout_ms` of its silence).
    ForeignSender,
}

impl DropReason {
    /// Every reason, in the order the summary lists them.
    pub const ALL: [DropReason; 10] = [
        Self::BadMagic,
        Self::BadVersion,
        Self::BadKind,
        Self::BadLength,
        Self::BadAxes,
        Self::BadFlags,
        Self::NonFinite,
        Self::OutOfRange,
        Self::Reordered,
        Self::ForeignSender,
    ];

    /// The summary's key.
    pub fn key(self) -> &'static str {
        match self {
            Self::BadMagic => "bad_magic",
            Self::BadVersion => "bad_version",
            Self::BadKind => "bad_kind",
            Self::BadLength => "bad_length",
            Self::BadAxes => "bad_axes",
            Self::NonFinite => "non_finite",
            Self::OutOfRange => "out_of_range",
            Self::BadFlags => "bad_flags",
            Self::Reordered => "reordered",
            Self::ForeignSender => "foreign_sender",
        }
    }
}

/// One decoded device record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceRecord {
    /// What it carries.
    pub kind: Kind,
    /// The sender's sequence number.
    pub sequence: u64,
    /// The sender's timestamp, s (its own clock).
    pub timestamp_s: f64,
    /// Task axes.
    pub axes: usize,
    /// `values_per_axis * axes` values: X_m then Xdot_m, or F_h.
    values: [f64; 2 * MAX_AXES],
}

impl DeviceRecord {
    /// A record to send (for device drivers and tests); `values` as
    /// [`DeviceRecord::values`] returns them.
    pub fn new(kind: Kind, sequence: u64, timestamp_s: f64, axes: usize, values: &[f64]) -> Self {
        let mut v = [0.0; 2 * MAX_AXES];
        v[..values.len()].copy_from_slice(values);
        Self {
            kind,
            sequence,
            timestamp_s,
            axes,
            values: v,
        }
    }

    /// The values: X_m (axes) then Xdot_m (axes), or F_h (axes).
    pub fn values(&self) -> &[f64] {
        &self.values[..self.kind.values_per_axis() * self.axes]
    }

    /// Writes the record into `out`; its length in bytes.
    pub fn encode(&self, out: &mut [u8; MAX_DATAGRAM_BYTES]) -> usize {
        write_header(
            out,
            self.kind,
            self.sequence,
            self.timestamp_s,
            self.axes as u32,
            0,
        );
        let mut at = HEADER_BYTES;
        for v in self.values() {
            put_f64(out, &mut at, *v);
        }
        at
    }
}

/// Decodes a device record, checking it against the scene: `kind` and
/// `axes` are what the scene reads.
pub fn decode_device(bytes: &[u8], kind: Kind, axes: usize) -> Result<DeviceRecord, DropReason> {
    let header = decode_header(bytes)?;
    if header.kind != kind {
        return Err(DropReason::BadKind);
    }
    if header.axes as usize != axes {
        return Err(DropReason::BadAxes);
    }
    let n = kind.values_per_axis() * axes;
    if bytes.len() != HEADER_BYTES + 8 * n {
        return Err(DropReason::BadLength);
    }
    if header.flags != 0 {
        return Err(DropReason::BadFlags);
    }
    let mut values = [0.0; 2 * MAX_AXES];
    let mut at = HEADER_BYTES;
    for v in values.iter_mut().take(n) {
        *v = get_f64(bytes, &mut at);
    }
    if !header.timestamp_s.is_finite() || values[..n].iter().any(|v| !v.is_finite()) {
        return Err(DropReason::NonFinite);
    }
    let within = |v: &[f64], bound: f64| v.iter().all(|x| x.abs() <= bound);
    let in_range = match kind {
        Kind::DeviceState => {
            within(&values[..axes], MAX_POSITION_M)
                && within(&values[axes..2 * axes], MAX_VELOCITY_M_S)
        }
        Kind::DeviceForce | Kind::SimReply => within(&values[..axes], MAX_FORCE_N),
    };
    if !in_range {
        return Err(DropReason::OutOfRange);
    }
    Ok(DeviceRecord {
        kind,
        sequence: header.sequence,
        timestamp_s: header.timestamp_s,
        axes,
        values,
    })
}

/// The common header, decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Header {
    /// What the datagram carries.
    pub kind: Kind,
    /// The sender's sequence number.
    pub sequence: u64,
    /// The sender's timestamp, s.
    pub timestamp_s: f64,
    /// Task axes.
    pub axes: u32,
    /// Flags ([`FLAG_SAFE`], [`FLAG_CLAMPED`] in replies; 0 from devices).
    pub flags: u32,
}

/// Decodes the header (the length is checked by the kind's decoder).
pub fn decode_header(bytes: &[u8]) -> Result<Header, DropReason> {
    if bytes.len() < 4 || bytes[..4] != MAGIC {
        return Err(DropReason::BadMagic);
    }
    if bytes.len() < HEADER_BYTES {
        return Err(DropReason::BadLength);
    }
    if u16::from_le_bytes([bytes[4], bytes[5]]) != VERSION {
        return Err(DropReason::BadVersion);
    }
    let kind =
        Kind::from_u16(u16::from_le_bytes([bytes[6], bytes[7]])).ok_or(DropReason::BadKind)?;
    let mut at = 8;
    let sequence = get_u64(bytes, &mut at);
    let timestamp_s = get_f64(bytes, &mut at);
    let axes = get_u32(bytes, &mut at);
    let flags = get_u32(bytes, &mut at);
    if axes == 0 || axes as usize > MAX_AXES {
        return Err(DropReason::BadAxes);
    }
    Ok(Header {
        kind,
        sequence,
        timestamp_s,
        axes,
        flags,
    })
}

/// What the simulation sends back at a control update.
#[derive(Debug, Clone, Copy)]
pub struct Reply<'a> {
    /// The simulation's own sequence number.
    pub sequence: u64,
    /// The simulation's wall clock since the link opened, s.
    pub timestamp_s: f64,
    /// [`FLAG_SAFE`], [`FLAG_CLAMPED`].
    pub flags: u32,
    /// The sequence number of the device record this reply answers (the
    /// newest one taken; 0 before any).
    pub echo_sequence: u64,
    /// That record's own timestamp, returned unchanged: the device's round
    /// trip is its clock now minus this.
    pub echo_timestamp_s: f64,
    /// Simulation time, s.
    pub sim_time_s: f64,
    /// F_m, the force for the device to render, N (clamped).
    pub force_n: &'a [f64],
    /// X_L(t - T_b) as the master side received it, in the master's
    /// coordinates (the workspace offset removed), m.
    pub x_l: &'a [f64],
    /// Xdot_L(t - T_b), m/s.
    pub xd_l: &'a [f64],
    /// Each slave's task position now, world task coordinates, m:
    /// `axes` values per slave, slave after slave.
    pub slaves_x: &'a [f64],
}

impl Reply<'_> {
    /// Writes the reply into `out`; its length in bytes.
    pub fn encode(&self, out: &mut [u8; MAX_DATAGRAM_BYTES]) -> usize {
        let axes = self.force_n.len();
        let slaves = self.slaves_x.len() / axes.max(1);
        write_header(
            out,
            Kind::SimReply,
            self.sequence,
            self.timestamp_s,
            axes as u32,
            self.flags,
        );
        let mut at = HEADER_BYTES;
        put_u64(out, &mut at, self.echo_sequence);
        put_f64(out, &mut at, self.echo_timestamp_s);
        put_f64(out, &mut at, self.sim_time_s);
        put_u32(out, &mut at, slaves as u32);
        put_u32(out, &mut at, 0);
        for v in self
            .force_n
            .iter()
            .chain(self.x_l)
            .chain(self.xd_l)
            .chain(self.slaves_x)
        {
            put_f64(out, &mut at, *v);
        }
        at
    }
}

/// A reply, decoded (for device drivers written in Rust, and the tests).
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedReply {
    /// The header.
    pub header: Header,
    /// See [`Reply::echo_sequence`].
    pub echo_sequence: u64,
    /// See [`Reply::echo_timestamp_s`].
    pub echo_timestamp_s: f64,
    /// Simulation time, s.
    pub sim_time_s: f64,
    /// F_m, N.
    pub force_n: Vec<f64>,
    /// X_L(t - T_b), m.
    pub x_l: Vec<f64>,
    /// Xdot_L(t - T_b), m/s.
    pub xd_l: Vec<f64>,
    /// Slaves' task positions, one vector per slave, m.
    pub slaves_x: Vec<Vec<f64>>,
}

/// Decodes a reply.
pub fn decode_reply(bytes: &[u8]) -> Result<DecodedReply, DropReason> {
    let header = decode_header(bytes)?;
    if header.kind != Kind::SimReply {
        return Err(DropReason::BadKind);
    }
    if bytes.len() < HEADER_BYTES + REPLY_BLOCK_BYTES {
        return Err(DropReason::BadLength);
    }
    let mut at = HEADER_BYTES;
    let echo_sequence = get_u64(bytes, &mut at);
    let echo_timestamp_s = get_f64(bytes, &mut at);
    let sim_time_s = get_f64(bytes, &mut at);
    let slaves = get_u32(bytes, &mut at) as usize;
    at += 4;
    let m = header.axes as usize;
    if slaves > MAX_SLAVES || bytes.len() != HEADER_BYTES + REPLY_BLOCK_BYTES + 8 * m * (3 + slaves)
    {
        return Err(DropReason::BadLength);
    }
    let mut take = |n: usize| -> Vec<f64> { (0..n).map(|_| get_f64(bytes, &mut at)).collect() };
    let force_n = take(m);
    let x_l = take(m);
    let xd_l = take(m);
    let slaves_x = (0..slaves).map(|_| take(m)).collect();
    Ok(DecodedReply {
        header,
        echo_sequence,
        echo_timestamp_s,
        sim_time_s,
        force_n,
        x_l,
        xd_l,
        slaves_x,
    })
}

fn write_header(
    out: &mut [u8; MAX_DATAGRAM_BYTES],
    kind: Kind,
    sequence: u64,
    timestamp_s: f64,
    axes: u32,
    flags: u32,
) {
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&VERSION.to_le_bytes());
    out[6..8].copy_from_slice(&(kind as u16).to_le_bytes());
    let mut at = 8;
    put_u64(out, &mut at, sequence);
    put_f64(out, &mut at, timestamp_s);
    put_u32(out, &mut at, axes);
    put_u32(out, &mut at, flags);
}

fn put_u64(out: &mut [u8], at: &mut usize, v: u64) {
    out[*at..*at + 8].copy_from_slice(&v.to_le_bytes());
    *at += 8;
}

fn put_f64(out: &mut [u8], at: &mut usize, v: f64) {
    put_u64(out, at, v.to_bits());
}

fn put_u32(out: &mut [u8], at: &mut usize, v: u32) {
    out[*at..*at + 4].copy_from_slice(&v.to_le_bytes());
    *at += 4;
}

/// The callers check the length first.
fn get_u64(bytes: &[u8], at: &mut usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[*at..*at + 8]);
    *at += 8;
    u64::from_le_bytes(b)
}

fn get_f64(bytes: &[u8], at: &mut usize) -> f64 {
    f64::from_bits(get_u64(bytes, at))
}

fn get_u32(bytes: &[u8], at: &mut usize) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[*at..*at + 4]);
    *at += 4;
    u32::from_le_bytes(b)
}
