//! The wire format: every message the three processes exchange, one encode, one decode.
//!
//! Messages are bincode 1.3.3 with fixed-width integers, little endian, trailing bytes
//! rejected and a size limit ([`MAX_MESSAGE_BYTES`]), so the layout is plain and fixed: a
//! client in any language reads it with a handful of little-endian loads (docs/wire-format.md
//! has the byte-by-byte table). Every message starts with the same 20-byte [`Header`]:
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | u16 | `version` ([`VERSION`]) |
//! | 2 | u16 | `kind` ([`Kind`]) |
//! | 4 | u64 | `seq`: the sender's step index |
//! | 12 | f64 | `t_s`: sample time, s since the run's common start |
//!
//! and a body fixed by `kind`. Decoding checks, in this order: the header is there, the
//! version is ours, the kind is known, the length is exactly what the kind requires, the
//! bytes parse, and every float is finite. A message that fails any check is an error to
//! count and drop, never a panic: the network can send anything.

use crate::msg::{Layout, Port, Power, StateSample, Wave};
use bincode::Options;
use serde::{Deserialize, Serialize};

/// Wire-format version written into, and required of, every message. Version 2 added the
/// run's epoch and scenario fingerprint to [`Stop`], so a stop from another run is told
/// apart; version 3 made the lockstep step order a batch ([`Steps`], kind 2, which
/// replaced the one-tick `Step`) and added the sides' batched samples ([`States`], kind 6);
/// version 4 added the sides' log rows for observers ([`Rows`], kind 7); version 5 added
/// the samples of the passivity-based controllers (kinds 8 [`Kind::Wave`] and 9
/// [`Kind::Power`]) and a sample `layout` to [`Steps`] and [`States`].
pub const VERSION: u16 = 5;

/// Largest message accepted or produced, bytes: bounds what a hostile length prefix can
/// make the decoder allocate, and keeps every message inside one Zenoh batch (64 KiB), so
/// none is fragmented.
pub const MAX_MESSAGE_BYTES: usize = 60 * 1024;

/// Bytes of the common header.
pub const HEADER_BYTES: usize = 20;
/// Bytes of a [`Message::State`] of kind [`Kind::State`] (no port values).
pub const STATE_BYTES: usize = HEADER_BYTES + 32;
/// Bytes of a [`Message::State`] of kind [`Kind::Wave`].
pub const WAVE_BYTES: usize = STATE_BYTES + 48;
/// Bytes of a [`Message::State`] of kind [`Kind::Power`].
pub const POWER_BYTES: usize = STATE_BYTES + 32;
/// Bytes of one sample of layout [`Layout::State`] inside a [`Message::States`] or a
/// delivery (a `State` without its header's version and kind: `seq`, `t_s`, `q`, `dq`).
pub const SAMPLE_BYTES: usize = 48;
/// Bytes of one bound inside a [`Message::Steps`]: the tick, then the bound.
pub const TICK_BOUND_BYTES: usize = 16;
/// Bytes of a [`Message::Steps`] without bounds and deliveries: header, `layout`,
/// `order`, `received`, `ticks` and the two counts.
pub const STEPS_BASE_BYTES: usize = HEADER_BYTES + 42;
/// Bytes of a [`Message::States`] without samples: header, `layout`, `orders`, the count.
pub const STATES_BASE_BYTES: usize = HEADER_BYTES + 18;

/// Bytes of one sample of `layout` inside a [`Message::States`]: [`SAMPLE_BYTES`], then
/// the port values (wave: 48, power: 32).
pub const fn sample_bytes(layout: Layout) -> usize {
    SAMPLE_BYTES
        + match layout {
            Layout::State => 0,
            Layout::Wave => 48,
            Layout::Power => 32,
        }
}

/// Bytes of one delivery of `layout` inside a [`Message::Steps`]: the tick, then a sample.
pub const fn delivery_bytes(layout: Layout) -> usize {
    8 + sample_bytes(layout)
}

/// Most samples of `layout` one [`Message::States`] can carry within [`MAX_MESSAGE_BYTES`].
pub const fn max_samples(layout: Layout) -> usize {
    (MAX_MESSAGE_BYTES - STATES_BASE_BYTES) / sample_bytes(layout)
}
/// Bytes of a [`Message::RunInfo`].
pub const RUN_INFO_BYTES: usize = HEADER_BYTES + 34;
/// Bytes of a [`Message::Stop`].
pub const STOP_BYTES: usize = HEADER_BYTES + 18;
/// Bytes of a [`Message::Bound`].
pub const BOUND_BYTES: usize = HEADER_BYTES + 8;
/// [`Rows`] without its values: header, column count, value count.
pub const ROWS_BASE_BYTES: usize = HEADER_BYTES + 16;
/// Most log rows one [`Rows`] message holds (333).
pub const MAX_ROWS: usize = (MAX_MESSAGE_BYTES - ROWS_BASE_BYTES) / (8 * crate::log::COLUMNS.len());

/// What a message is; the u16 at offset 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum Kind {
    /// One side's state sample (side → emulator; emulator → side in real time).
    State = 1,
    /// Lockstep, emulator → side: a batch of step orders (ticks, their bounds and deliveries).
    Steps = 2,
    /// The run's start epoch, clock and scenario fingerprint.
    RunInfo = 3,
    /// The emulator ends the run early.
    Stop = 4,
    /// Emulator → side: the incoming channel's bound from tick `seq` on (the safe rule).
    Bound = 5,
    /// Lockstep, side → emulator: consecutive samples.
    States = 6,
    /// Side → observers: consecutive rows of the side's log.
    Rows = 7,
    /// A wave-variable side's state sample with its wave (layout [`Layout::Wave`]).
    Wave = 8,
    /// A TDPA side's state sample with its force and energy (layout [`Layout::Power`]).
    Power = 9,
}

impl Kind {
    fn from_u16(v: u16) -> Option<Self> {
        match v {
            1 => Some(Self::State),
            2 => Some(Self::Steps),
            3 => Some(Self::RunInfo),
            4 => Some(Self::Stop),
            5 => Some(Self::Bound),
            6 => Some(Self::States),
            7 => Some(Self::Rows),
            8 => Some(Self::Wave),
            9 => Some(Self::Power),
            _ => None,
        }
    }
}

/// Which clock a run uses; a u16 on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    /// Lockstep simulated time driven by the emulator (wire value 0).
    Sim,
    /// Each side's own 1 kHz loop against a shared UNIX-time epoch (wire value 1).
    Realtime,
}

impl ClockKind {
    /// The reason as its wire code.
    pub fn to_u16(self) -> u16 {
        match self {
            Self::Sim => 0,
            Self::Realtime => 1,
        }
    }
    fn from_u16(v: u16) -> Option<Self> {
        match v {
            0 => Some(Self::Sim),
            1 => Some(Self::Realtime),
            _ => None,
        }
    }
}

/// Lockstep, emulator → side: step orders for the ticks `k .. k + ticks`. For each tick
/// in turn the side applies that tick's bounds, then its deliveries (in order), then runs
/// the step. `ticks` may be 0: the message only carries entries for tick `k`, and more
/// for it follow (a tick with more deliveries than one message holds).
#[derive(Debug, Clone, PartialEq)]
pub struct Steps {
    /// First tick (header `seq`).
    pub k: u64,
    /// Its time k·dt, s (header `t_s`).
    pub t_s: f64,
    /// The layout of every delivery (the run's controller: [`Layout`]).
    pub layout: Layout,
    /// This message's place among the emulator's messages to this side (0, 1, …): a copy
    /// is told apart, a gap means one was lost.
    pub order: u64,
    /// Samples of this side the emulator has taken (seq `0..received`): the side sends
    /// again only the ones after.
    pub received: u64,
    /// Ticks to run, from `k` on.
    pub ticks: u64,
    /// (tick, bound s) pairs, ticks non-decreasing, within the message's ticks.
    pub bounds: Vec<(u64, f64)>,
    /// (tick, sample) pairs in delivery order, ticks non-decreasing, within its ticks.
    pub deliveries: Vec<(u64, StateSample)>,
}

impl Steps {
    /// Encoded size of a message with `bounds` bounds and `deliveries` deliveries of
    /// `layout`.
    pub fn bytes(layout: Layout, bounds: usize, deliveries: usize) -> usize {
        STEPS_BASE_BYTES + bounds * TICK_BOUND_BYTES + deliveries * delivery_bytes(layout)
    }

    /// The ticks its entries may name: `k .. k + max(ticks, 1)`.
    fn tick_range(&self) -> std::ops::Range<u64> {
        self.k..self.k.saturating_add(self.ticks.max(1))
    }
}

/// Lockstep, side → emulator: consecutive samples, seq `first ..`, and how many of the
/// emulator's [`Steps`] messages the side has taken.
#[derive(Debug, Clone, PartialEq)]
pub struct States {
    /// Sequence number of the first sample (header `seq`; with no samples, the next one).
    pub first: u64,
    /// Its time, s (header `t_s`; 0 with no samples).
    pub t_s: f64,
    /// The layout of every sample (the run's controller: [`Layout`]).
    pub layout: Layout,
    /// [`Steps`] messages taken (orders `0..orders`): the emulator sends again only the
    /// ones after.
    pub orders: u64,
    /// The samples, seq `first, first + 1, …`.
    pub samples: Vec<StateSample>,
}

/// What a run is: sent by the emulator to start it, and by a side to answer who asks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunInfo {
    /// Sender's step index (0 at start).
    pub seq: u64,
    /// Sender's time, s since the epoch (0 at start).
    pub t_s: f64,
    /// Start of the run, UNIX time ns (0 when not started). In lockstep no clock uses it:
    /// it only identifies the run (the emulator's start time).
    pub epoch_unix_ns: u64,
    /// [`fingerprint`] of the scenario the sender runs.
    pub fingerprint: u64,
    /// Control steps in the run.
    pub steps: u64,
    /// Control period, ns.
    pub dt_ns: u64,
    /// The clock.
    pub clock: ClockKind,
}

/// Why the emulator stops a run early; a u16 on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The emulator was interrupted (SIGINT/SIGTERM) (wire value 1).
    Interrupted,
    /// The emulator failed, for example on mismatched scenarios (wire value 2).
    Failed,
    /// A value this version does not know.
    Other(u16),
}

impl StopReason {
    /// The reason as its wire code.
    pub fn to_u16(self) -> u16 {
        match self {
            Self::Interrupted => 1,
            Self::Failed => 2,
            Self::Other(v) => v,
        }
    }
    /// The reason of a wire code.
    pub fn from_u16(v: u16) -> Self {
        match v {
            1 => Self::Interrupted,
            2 => Self::Failed,
            v => Self::Other(v),
        }
    }
}

/// The emulator ends the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// Emulator's tick when it stopped.
    pub seq: u64,
    /// Its time, s.
    pub t_s: f64,
    /// Why.
    pub reason: StopReason,
    /// The run's epoch as announced in its [`RunInfo`] (0 before the start).
    pub epoch_unix_ns: u64,
    /// [`fingerprint`] of the scenario of the run being stopped.
    pub fingerprint: u64,
}

/// The incoming channel's bound for the safe behaviour (`teleop_common::safe`): the
/// largest age a fresh sample can have from tick `k` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The tick it holds from (header `seq`).
    pub k: u64,
    /// `k · dt`, s (header `t_s`).
    pub t_s: f64,
    /// The bound, s; finite, `>= 0`.
    pub bound_s: f64,
}

/// Side → observers, on `teleop/<run>/log/<role>`: consecutive rows of the side's log,
/// exactly as written to `<role>.csv` (the [`crate::log::COLUMNS`], in order; values may be
/// NaN, as in the log). Sent only while someone subscribes, never blocking the side: an
/// observer tells a lost message by a gap in `first`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rows {
    /// Index of the first row among the rows this side has logged (header `seq`).
    pub first: u64,
    /// The first row's `t`, s (header `t_s`); finite.
    pub t_s: f64,
    /// The rows, row-major, [`crate::log::COLUMNS`]`.len()` values each.
    pub values: Vec<f64>,
}

impl Rows {
    /// Rows held.
    pub fn rows(&self) -> usize {
        self.values.len() / crate::log::COLUMNS.len()
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        let w = crate::log::COLUMNS.len();
        &self.values[i * w..(i + 1) * w]
    }
}

/// Every message of the protocol.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// A state sample.
    State(StateSample),
    /// A batch of lockstep step orders.
    Steps(Steps),
    /// Run description.
    RunInfo(RunInfo),
    /// Early stop.
    Stop(Stop),
    /// The incoming channel's bound.
    Bound(Bound),
    /// A batch of lockstep samples.
    States(States),
    /// A side's log rows.
    Rows(Rows),
}

/// Why bytes are not a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CodecError {
    /// Shorter than the header.
    #[error("message of {got} bytes is shorter than the {required}-byte header")]
    TooShort {
        /// Bytes received.
        got: usize,
        /// Header size.
        required: usize,
    },
    /// Another version of the protocol.
    #[error("wire version {got}, expected {expected}")]
    Version {
        /// Our version.
        expected: u16,
        /// What the message says.
        got: u16,
    },
    /// A kind this version does not know.
    #[error("unknown message kind {got}")]
    UnknownKind {
        /// What the message says.
        got: u16,
    },
    /// Wrong length for the kind.
    #[error("{kind:?} message of {got} bytes, expected {expected}")]
    Size {
        /// Kind from the header.
        kind: Kind,
        /// Required length.
        expected: usize,
        /// Received length.
        got: usize,
    },
    /// Larger than [`MAX_MESSAGE_BYTES`].
    #[error("message of {got} bytes exceeds the {limit}-byte limit")]
    TooLarge {
        /// Its size.
        got: usize,
        /// The limit.
        limit: usize,
    },
    /// A NaN or infinity.
    #[error("non-finite value in field `{field}`")]
    NonFinite {
        /// The first offending field.
        field: &'static str,
    },
    /// An enumerated field out of range.
    #[error("field `{field}` has invalid value {got}")]
    BadValue {
        /// Field.
        field: &'static str,
        /// Value.
        got: u64,
    },
    /// bincode refused the bytes (should not happen once the size checks passed).
    #[error("malformed message: {0}")]
    Malformed(String),
}

impl CodecError {
    /// Whether the message was well formed but carried NaN or infinity (counted apart
    /// from other decode failures, as `non_finite`).
    pub fn is_non_finite(&self) -> bool {
        matches!(self, Self::NonFinite { .. })
    }
}

/// The common header.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// [`VERSION`].
    pub version: u16,
    /// [`Kind`] as u16.
    pub kind: u16,
    /// Sender's sequence number.
    pub seq: u64,
    /// Sample time, s.
    pub t_s: f64,
}

/// The port values of one layout as they go on the wire: nothing, a [`Wave`] (w, int,
/// energy: 48 bytes) or a [`Power`] (f, e_in: 32 bytes).
trait PortWire: Serialize + serde::de::DeserializeOwned + Copy {
    const LAYOUT: Layout;
    fn from_port(p: &Port) -> Option<Self>;
    fn into_port(self) -> Port;
}

impl PortWire for () {
    const LAYOUT: Layout = Layout::State;
    fn from_port(p: &Port) -> Option<Self> {
        matches!(p, Port::None).then_some(())
    }
    fn into_port(self) -> Port {
        Port::None
    }
}

impl PortWire for Wave {
    const LAYOUT: Layout = Layout::Wave;
    fn from_port(p: &Port) -> Option<Self> {
        match p {
            Port::Wave(w) => Some(*w),
            _ => None,
        }
    }
    fn into_port(self) -> Port {
        Port::Wave(self)
    }
}

impl PortWire for Power {
    const LAYOUT: Layout = Layout::Power;
    fn from_port(p: &Port) -> Option<Self> {
        match p {
            Port::Power(w) => Some(*w),
            _ => None,
        }
    }
    fn into_port(self) -> Port {
        Port::Power(self)
    }
}

#[derive(Serialize, Deserialize)]
struct WireState<P> {
    header: Header,
    q: [f64; 2],
    dq: [f64; 2],
    port: P,
}

/// A state sample without the version/kind header.
#[derive(Serialize, Deserialize)]
struct WireSample<P> {
    seq: u64,
    t_s: f64,
    q: [f64; 2],
    dq: [f64; 2],
    port: P,
}

/// The wire form of `s`, or an error naming `field` when its port is not of layout `P`.
fn wire_sample<P: PortWire>(
    s: &StateSample,
    field: &'static str,
) -> Result<WireSample<P>, CodecError> {
    let port = P::from_port(&s.port).ok_or(CodecError::BadValue {
        field,
        got: u64::from(s.port.layout().to_u16()),
    })?;
    Ok(WireSample {
        seq: s.seq,
        t_s: s.t_s,
        q: s.q,
        dq: s.dq,
        port,
    })
}

impl<P: PortWire> From<WireSample<P>> for StateSample {
    fn from(w: WireSample<P>) -> Self {
        Self {
            seq: w.seq,
            t_s: w.t_s,
            q: w.q,
            dq: w.dq,
            port: w.port.into_port(),
        }
    }
}

#[derive(Serialize, Deserialize)]
struct WireSteps<P> {
    header: Header,
    layout: u16,
    order: u64,
    received: u64,
    ticks: u64,
    bounds: Vec<(u64, f64)>,
    deliveries: Vec<(u64, WireSample<P>)>,
}

#[derive(Serialize, Deserialize)]
struct WireStates<P> {
    header: Header,
    layout: u16,
    orders: u64,
    samples: Vec<WireSample<P>>,
}

#[derive(Serialize, Deserialize)]
struct WireRows {
    header: Header,
    columns: u64,
    values: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct WireRunInfo {
    header: Header,
    epoch_unix_ns: u64,
    fingerprint: u64,
    steps: u64,
    dt_ns: u64,
    clock: u16,
}

#[derive(Serialize, Deserialize)]
struct WireStop {
    header: Header,
    reason: u16,
    epoch_unix_ns: u64,
    fingerprint: u64,
}

#[derive(Serialize, Deserialize)]
struct WireBound {
    header: Header,
    bound_s: f64,
}

fn options() -> impl Options {
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .with_little_endian()
        .reject_trailing_bytes()
        .with_limit(MAX_MESSAGE_BYTES as u64)
}

fn header(kind: Kind, seq: u64, t_s: f64) -> Header {
    Header {
        version: VERSION,
        kind: kind as u16,
        seq,
        t_s,
    }
}

fn ser<T: Serialize>(v: &T) -> Result<Vec<u8>, CodecError> {
    options()
        .serialize(v)
        .map_err(|e| CodecError::Malformed(e.to_string()))
}

fn state_wire<P: PortWire>(kind: Kind, s: &StateSample, port: P) -> Vec<u8> {
    let w = WireState {
        header: header(kind, s.seq, s.t_s),
        q: s.q,
        dq: s.dq,
        port,
    };
    // Fixed-size plain data cannot exceed the limit: serialisation cannot fail.
    ser(&w).unwrap_or_default()
}

/// Encodes a state sample: kind [`Kind::State`] (52 bytes), [`Kind::Wave`] (100) or
/// [`Kind::Power`] (84), after its port.
pub fn encode_state(s: &StateSample) -> Vec<u8> {
    match s.port {
        Port::None => state_wire(Kind::State, s, ()),
        Port::Wave(w) => state_wire(Kind::Wave, s, w),
        Port::Power(p) => state_wire(Kind::Power, s, p),
    }
}

fn steps_wire<P: PortWire>(m: &Steps) -> Result<Vec<u8>, CodecError> {
    let deliveries = m
        .deliveries
        .iter()
        .map(|(k, d)| Ok((*k, wire_sample::<P>(d, "deliveries.layout")?)))
        .collect::<Result<Vec<_>, CodecError>>()?;
    ser(&WireSteps {
        header: header(Kind::Steps, m.k, m.t_s),
        layout: P::LAYOUT.to_u16(),
        order: m.order,
        received: m.received,
        ticks: m.ticks,
        bounds: m.bounds.clone(),
        deliveries,
    })
}

/// Encodes a batch of step orders ([`Steps::bytes`] bytes). Fails when that is more than
/// [`MAX_MESSAGE_BYTES`], or when a delivery is not of the message's layout.
pub fn encode_steps(m: &Steps) -> Result<Vec<u8>, CodecError> {
    let got = Steps::bytes(m.layout, m.bounds.len(), m.deliveries.len());
    if got > MAX_MESSAGE_BYTES {
        return Err(CodecError::TooLarge {
            got,
            limit: MAX_MESSAGE_BYTES,
        });
    }
    match m.layout {
        Layout::State => steps_wire::<()>(m),
        Layout::Wave => steps_wire::<Wave>(m),
        Layout::Power => steps_wire::<Power>(m),
    }
}

fn states_wire<P: PortWire>(m: &States) -> Result<Vec<u8>, CodecError> {
    let samples = m
        .samples
        .iter()
        .map(|d| wire_sample::<P>(d, "samples.layout"))
        .collect::<Result<Vec<_>, CodecError>>()?;
    ser(&WireStates {
        header: header(Kind::States, m.first, m.t_s),
        layout: P::LAYOUT.to_u16(),
        orders: m.orders,
        samples,
    })
}

/// Encodes a batch of samples (38 + n·[`sample_bytes`] bytes). Fails with more than
/// [`max_samples`] samples, or one not of the message's layout.
pub fn encode_states(m: &States) -> Result<Vec<u8>, CodecError> {
    if m.samples.len() > max_samples(m.layout) {
        return Err(CodecError::TooLarge {
            got: STATES_BASE_BYTES + m.samples.len() * sample_bytes(m.layout),
            limit: MAX_MESSAGE_BYTES,
        });
    }
    match m.layout {
        Layout::State => states_wire::<()>(m),
        Layout::Wave => states_wire::<Wave>(m),
        Layout::Power => states_wire::<Power>(m),
    }
}

/// Encodes log rows (36 + 8·values bytes). Fails with more than [`MAX_ROWS`] rows, a
/// partial row, or a non-finite `t_s`.
pub fn encode_rows(m: &Rows) -> Result<Vec<u8>, CodecError> {
    let w = crate::log::COLUMNS.len();
    if m.values.len() > MAX_ROWS * w {
        return Err(CodecError::TooLarge {
            got: ROWS_BASE_BYTES + 8 * m.values.len(),
            limit: MAX_MESSAGE_BYTES,
        });
    }
    if !m.values.len().is_multiple_of(w) {
        return Err(CodecError::BadValue {
            field: "values",
            got: m.values.len() as u64,
        });
    }
    finite("t_s", m.t_s)?;
    ser(&WireRows {
        header: header(Kind::Rows, m.first, m.t_s),
        columns: w as u64,
        values: m.values.clone(),
    })
}

/// Encodes a run description (54 bytes).
pub fn encode_run_info(r: &RunInfo) -> Vec<u8> {
    let w = WireRunInfo {
        header: header(Kind::RunInfo, r.seq, r.t_s),
        epoch_unix_ns: r.epoch_unix_ns,
        fingerprint: r.fingerprint,
        steps: r.steps,
        dt_ns: r.dt_ns,
        clock: r.clock.to_u16(),
    };
    ser(&w).unwrap_or_default()
}

/// Encodes an early stop (38 bytes).
pub fn encode_stop(s: &Stop) -> Vec<u8> {
    let w = WireStop {
        header: header(Kind::Stop, s.seq, s.t_s),
        reason: s.reason.to_u16(),
        epoch_unix_ns: s.epoch_unix_ns,
        fingerprint: s.fingerprint,
    };
    ser(&w).unwrap_or_default()
}

/// Encodes a bound (28 bytes).
pub fn encode_bound(b: &Bound) -> Vec<u8> {
    let w = WireBound {
        header: header(Kind::Bound, b.k, b.t_s),
        bound_s: b.bound_s,
    };
    ser(&w).unwrap_or_default()
}

/// Encodes any message.
pub fn encode(m: &Message) -> Result<Vec<u8>, CodecError> {
    match m {
        Message::State(s) => Ok(encode_state(s)),
        Message::Steps(s) => encode_steps(s),
        Message::RunInfo(r) => Ok(encode_run_info(r)),
        Message::Stop(s) => Ok(encode_stop(s)),
        Message::Bound(b) => Ok(encode_bound(b)),
        Message::States(s) => encode_states(s),
        Message::Rows(r) => encode_rows(r),
    }
}

/// The first of `ticks` outside the message's ticks or below the one before it.
fn out_of_order(m: &Steps, ticks: impl Iterator<Item = u64>) -> Option<u64> {
    let range = m.tick_range();
    let mut prev = m.k;
    for t in ticks {
        if t < prev || !range.contains(&t) {
            return Some(t);
        }
        prev = t;
    }
    None
}

/// The u64 count at `at`, if the message is long enough to hold it.
fn count_at(bytes: &[u8], at: usize) -> Option<u64> {
    let b: [u8; 8] = bytes.get(at..at + 8)?.try_into().ok()?;
    Some(u64::from_le_bytes(b))
}

/// A length error for `kind` (the expected length as far as it can be told).
fn size_error(kind: Kind, expected: u128, got: usize) -> CodecError {
    CodecError::Size {
        kind,
        expected: usize::try_from(expected).unwrap_or(usize::MAX),
        got,
    }
}

fn finite(field: &'static str, v: f64) -> Result<(), CodecError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(CodecError::NonFinite { field })
    }
}

fn check_sample(s: &StateSample) -> Result<(), CodecError> {
    finite("t_s", s.t_s)?;
    finite("q1", s.q[0])?;
    finite("q2", s.q[1])?;
    finite("dq1", s.dq[0])?;
    finite("dq2", s.dq[1])?;
    for (field, v) in s.port.fields() {
        finite(field, v)?;
    }
    Ok(())
}

/// The u16 at `at`, if the message is long enough to hold it.
fn u16_at(bytes: &[u8], at: usize) -> Option<u16> {
    let b: [u8; 2] = bytes.get(at..at + 2)?.try_into().ok()?;
    Some(u16::from_le_bytes(b))
}

/// The sample layout at offset 20 of a `Steps` or `States` message.
fn layout_at(kind: Kind, bytes: &[u8], base: usize) -> Result<Layout, CodecError> {
    let v = u16_at(bytes, HEADER_BYTES).ok_or(size_error(kind, base as u128, bytes.len()))?;
    Layout::from_u16(v).ok_or(CodecError::BadValue {
        field: "layout",
        got: u64::from(v),
    })
}

fn decode_state<P: PortWire>(bytes: &[u8]) -> Result<Message, CodecError> {
    let w: WireState<P> = de(bytes)?;
    let s = StateSample {
        seq: w.header.seq,
        t_s: w.header.t_s,
        q: w.q,
        dq: w.dq,
        port: w.port.into_port(),
    };
    check_sample(&s)?;
    Ok(Message::State(s))
}

fn decode_steps<P: PortWire>(bytes: &[u8]) -> Result<Steps, CodecError> {
    let w: WireSteps<P> = de(bytes)?;
    Ok(Steps {
        k: w.header.seq,
        t_s: w.header.t_s,
        layout: P::LAYOUT,
        order: w.order,
        received: w.received,
        ticks: w.ticks,
        bounds: w.bounds,
        deliveries: w
            .deliveries
            .into_iter()
            .map(|(k, d)| (k, StateSample::from(d)))
            .collect(),
    })
}

fn decode_states<P: PortWire>(bytes: &[u8]) -> Result<States, CodecError> {
    let w: WireStates<P> = de(bytes)?;
    Ok(States {
        first: w.header.seq,
        t_s: w.header.t_s,
        layout: P::LAYOUT,
        orders: w.orders,
        samples: w.samples.into_iter().map(StateSample::from).collect(),
    })
}

fn de<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, CodecError> {
    options()
        .deserialize(bytes)
        .map_err(|e| CodecError::Malformed(e.to_string()))
}

fn exact(kind: Kind, expected: usize, got: usize) -> Result<(), CodecError> {
    if expected == got {
        Ok(())
    } else {
        Err(CodecError::Size {
            kind,
            expected,
            got,
        })
    }
}

/// Reads only the header (after checking there are enough bytes).
pub fn decode_header(bytes: &[u8]) -> Result<Header, CodecError> {
    if bytes.len() < HEADER_BYTES {
        return Err(CodecError::TooShort {
            got: bytes.len(),
            required: HEADER_BYTES,
        });
    }
    de(&bytes[..HEADER_BYTES])
}

/// Decodes and validates one message.
pub fn decode(bytes: &[u8]) -> Result<Message, CodecError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(CodecError::TooLarge {
            got: bytes.len(),
            limit: MAX_MESSAGE_BYTES,
        });
    }
    let h = decode_header(bytes)?;
    if h.version != VERSION {
        return Err(CodecError::Version {
            expected: VERSION,
            got: h.version,
        });
    }
    let kind = Kind::from_u16(h.kind).ok_or(CodecError::UnknownKind { got: h.kind })?;
    let n = bytes.len();
    match kind {
        Kind::State => {
            exact(kind, STATE_BYTES, n)?;
            decode_state::<()>(bytes)
        }
        Kind::Wave => {
            exact(kind, WAVE_BYTES, n)?;
            decode_state::<Wave>(bytes)
        }
        Kind::Power => {
            exact(kind, POWER_BYTES, n)?;
            decode_state::<Power>(bytes)
        }
        Kind::Steps => {
            // The counts must agree with the length, before bincode allocates for them.
            let base = STEPS_BASE_BYTES as u128;
            let layout = layout_at(kind, bytes, STEPS_BASE_BYTES)?;
            let nb = count_at(bytes, HEADER_BYTES + 26).ok_or(size_error(kind, base, n))?;
            let at = u128::from(nb) * TICK_BOUND_BYTES as u128 + (HEADER_BYTES + 34) as u128;
            let nd = usize::try_from(at)
                .ok()
                .and_then(|at| count_at(bytes, at))
                .ok_or(size_error(kind, at + 8, n))?;
            let expected = base
                + u128::from(nb) * TICK_BOUND_BYTES as u128
                + u128::from(nd) * delivery_bytes(layout) as u128;
            if expected != n as u128 {
                return Err(size_error(kind, expected, n));
            }
            let m = match layout {
                Layout::State => decode_steps::<()>(bytes)?,
                Layout::Wave => decode_steps::<Wave>(bytes)?,
                Layout::Power => decode_steps::<Power>(bytes)?,
            };
            finite("t_s", m.t_s)?;
            if let Some(t) = out_of_order(&m, m.bounds.iter().map(|b| b.0)) {
                return Err(CodecError::BadValue {
                    field: "bounds.tick",
                    got: t,
                });
            }
            if let Some(t) = out_of_order(&m, m.deliveries.iter().map(|d| d.0)) {
                return Err(CodecError::BadValue {
                    field: "deliveries.tick",
                    got: t,
                });
            }
            for (_, b) in &m.bounds {
                finite("bound_s", *b)?;
                if *b < 0.0 {
                    return Err(CodecError::BadValue {
                        field: "bound_s",
                        got: 0,
                    });
                }
            }
            // A diverged plant's samples are carried as they are (the receiving side counts
            // them as non-finite, as in `teleop sim`); their time is always finite.
            for (_, d) in &m.deliveries {
                finite("t_s", d.t_s)?;
            }
            Ok(Message::Steps(m))
        }
        Kind::States => {
            let layout = layout_at(kind, bytes, STATES_BASE_BYTES)?;
            let nc = count_at(bytes, HEADER_BYTES + 10).ok_or(size_error(
                kind,
                STATES_BASE_BYTES as u128,
                n,
            ))?;
            let expected =
                STATES_BASE_BYTES as u128 + u128::from(nc) * sample_bytes(layout) as u128;
            if expected != n as u128 {
                return Err(size_error(kind, expected, n));
            }
            let m = match layout {
                Layout::State => decode_states::<()>(bytes)?,
                Layout::Wave => decode_states::<Wave>(bytes)?,
                Layout::Power => decode_states::<Power>(bytes)?,
            };
            finite("t_s", m.t_s)?;
            for (i, s) in m.samples.iter().enumerate() {
                if Some(s.seq) != m.first.checked_add(i as u64) {
                    return Err(CodecError::BadValue {
                        field: "samples.seq",
                        got: s.seq,
                    });
                }
                finite("t_s", s.t_s)?;
            }
            Ok(Message::States(m))
        }
        Kind::Rows => {
            let nv = count_at(bytes, HEADER_BYTES + 8).ok_or(size_error(
                kind,
                ROWS_BASE_BYTES as u128,
                n,
            ))?;
            let expected = ROWS_BASE_BYTES as u128 + u128::from(nv) * 8;
            if expected != n as u128 {
                return Err(size_error(kind, expected, n));
            }
            let w: WireRows = de(bytes)?;
            finite("t_s", w.header.t_s)?;
            let width = crate::log::COLUMNS.len();
            if w.columns != width as u64 {
                return Err(CodecError::BadValue {
                    field: "columns",
                    got: w.columns,
                });
            }
            if !w.values.len().is_multiple_of(width) {
                return Err(CodecError::BadValue {
                    field: "values",
                    got: w.values.len() as u64,
                });
            }
            Ok(Message::Rows(Rows {
                first: w.header.seq,
                t_s: w.header.t_s,
                values: w.values,
            }))
        }
        Kind::RunInfo => {
            exact(kind, RUN_INFO_BYTES, n)?;
            let w: WireRunInfo = de(bytes)?;
            finite("t_s", w.header.t_s)?;
            let clock = ClockKind::from_u16(w.clock).ok_or(CodecError::BadValue {
                field: "clock",
                got: u64::from(w.clock),
            })?;
            Ok(Message::RunInfo(RunInfo {
                seq: w.header.seq,
                t_s: w.header.t_s,
                epoch_unix_ns: w.epoch_unix_ns,
                fingerprint: w.fingerprint,
                steps: w.steps,
                dt_ns: w.dt_ns,
                clock,
            }))
        }
        Kind::Stop => {
            exact(kind, STOP_BYTES, n)?;
            let w: WireStop = de(bytes)?;
            finite("t_s", w.header.t_s)?;
            Ok(Message::Stop(Stop {
                seq: w.header.seq,
                t_s: w.header.t_s,
                reason: StopReason::from_u16(w.reason),
                epoch_unix_ns: w.epoch_unix_ns,
                fingerprint: w.fingerprint,
            }))
        }
        Kind::Bound => {
            exact(kind, BOUND_BYTES, n)?;
            let w: WireBound = de(bytes)?;
            finite("t_s", w.header.t_s)?;
            finite("bound_s", w.bound_s)?;
            if w.bound_s < 0.0 {
                return Err(CodecError::BadValue {
                    field: "bound_s",
                    got: 0,
                });
            }
            Ok(Message::Bound(Bound {
                k: w.header.seq,
                t_s: w.header.t_s,
                bound_s: w.bound_s,
            }))
        }
    }
}

/// A 64-bit FNV-1a hash of the scenario as run (its TOML after overrides): the three
/// processes compare it at start so a mismatched `--set` is an error, not a silent
/// divergence.
pub fn fingerprint(scenario_toml: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in scenario_toml.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample(seq: u64, t_s: f64, v: [f64; 4]) -> StateSample {
        StateSample::state(seq, t_s, [v[0], v[1]], [v[2], v[3]])
    }

    /// A port of `layout` whose values are `v` (cycled).
    fn port_of(layout: Layout, v: &[f64]) -> Port {
        let g = |i: usize| v[i % v.len()];
        match layout {
            Layout::State => Port::None,
            Layout::Wave => Port::Wave(Wave {
                w: [g(0), g(1)],
                int: [g(2), g(3)],
                energy: [g(4), g(5)],
            }),
            Layout::Power => Port::Power(Power {
                f: [g(0), g(1)],
                e_in: [g(2), g(3)],
            }),
        }
    }

    fn arb_layout() -> impl Strategy<Value = Layout> {
        prop_oneof![Just(Layout::State), Just(Layout::Wave), Just(Layout::Power)]
    }

    fn finite_f64() -> impl Strategy<Value = f64> {
        prop_oneof![
            any::<f64>().prop_filter("finite", |v| v.is_finite()),
            Just(0.0),
            Just(-0.0),
            Just(f64::MIN_POSITIVE),
            Just(f64::MAX),
        ]
    }

    fn arb_sample(layout: Layout) -> impl Strategy<Value = StateSample> {
        (
            any::<u64>(),
            finite_f64(),
            [finite_f64(), finite_f64(), finite_f64(), finite_f64()],
            [
                finite_f64(),
                finite_f64(),
                finite_f64(),
                finite_f64(),
                finite_f64(),
                finite_f64(),
            ],
        )
            .prop_map(move |(seq, t, v, p)| StateSample {
                port: port_of(layout, &p),
                ..sample(seq, t, v)
            })
    }

    fn arb_message() -> impl Strategy<Value = Message> {
        prop_oneof![
            arb_layout()
                .prop_flat_map(arb_sample)
                .prop_map(Message::State),
            (
                any::<u64>(),
                finite_f64(),
                0usize..4,
                proptest::collection::vec(any::<f64>(), 0..100)
            )
                .prop_map(|(first, t_s, rows, pool)| {
                    // Any f64 (NaN and infinities included), `rows` whole rows.
                    let values = (0..rows * crate::log::COLUMNS.len())
                        .map(|i| pool.get(i).copied().unwrap_or(i as f64))
                        .collect();
                    Message::Rows(Rows { first, t_s, values })
                }),
            arb_layout()
                .prop_flat_map(|layout| (
                    Just(layout),
                    0u64..1 << 40,
                    finite_f64(),
                    any::<(u64, u64)>(),
                    0u64..50,
                    proptest::collection::vec((0u64..50, 0.0f64..1e3), 0..10),
                    proptest::collection::vec((0u64..50, arb_sample(layout)), 0..20)
                ))
                .prop_map(
                    |(layout, k, t_s, (order, received), ticks, mut bounds, mut deliveries)| {
                        // Entries within the message's ticks, in tick order.
                        let span = ticks.max(1);
                        for b in &mut bounds {
                            b.0 = k + b.0 % span;
                        }
                        for d in &mut deliveries {
                            d.0 = k + d.0 % span;
                        }
                        bounds.sort_by_key(|b| b.0);
                        deliveries.sort_by_key(|d| d.0);
                        Message::Steps(Steps {
                            k,
                            t_s,
                            layout,
                            order,
                            received,
                            ticks,
                            bounds,
                            deliveries,
                        })
                    }
                ),
            arb_layout()
                .prop_flat_map(|layout| (
                    Just(layout),
                    0u64..1 << 40,
                    any::<u64>(),
                    proptest::collection::vec(arb_sample(layout), 0..20)
                ))
                .prop_map(|(layout, first, orders, mut samples)| {
                    for (i, s) in samples.iter_mut().enumerate() {
                        s.seq = first + i as u64;
                    }
                    let t_s = samples.first().map_or(0.0, |s| s.t_s);
                    Message::States(States {
                        first,
                        t_s,
                        layout,
                        orders,
                        samples,
                    })
                }),
            (
                any::<u64>(),
                finite_f64(),
                any::<u64>(),
                any::<u64>(),
                any::<u64>(),
                any::<u64>(),
                any::<bool>()
            )
                .prop_map(
                    |(seq, t_s, epoch_unix_ns, fingerprint, steps, dt_ns, rt)| {
                        Message::RunInfo(RunInfo {
                            seq,
                            t_s,
                            epoch_unix_ns,
                            fingerprint,
                            steps,
                            dt_ns,
                            clock: if rt {
                                ClockKind::Realtime
                            } else {
                                ClockKind::Sim
                            },
                        })
                    }
                ),
            (
                any::<u64>(),
                finite_f64(),
                1u16..=2,
                any::<u64>(),
                any::<u64>()
            )
                .prop_map(|(seq, t_s, r, epoch_unix_ns, fingerprint)| {
                    Message::Stop(Stop {
                        seq,
                        t_s,
                        reason: StopReason::from_u16(r),
                        epoch_unix_ns,
                        fingerprint,
                    })
                }),
            (any::<u64>(), finite_f64(), 0.0f64..1e6)
                .prop_map(|(k, t_s, bound_s)| Message::Bound(Bound { k, t_s, bound_s })),
        ]
    }

    #[test]
    fn bound_layout_is_the_documented_one() {
        let b = encode_bound(&Bound {
            k: 3000,
            t_s: 3.0,
            bound_s: 1.5,
        });
        assert_eq!(b.len(), BOUND_BYTES);
        assert_eq!(&b[2..4], &5u16.to_le_bytes());
        assert_eq!(&b[4..12], &3000u64.to_le_bytes());
        assert_eq!(&b[20..28], &1.5f64.to_le_bytes());
        let mut bad = b.clone();
        bad[20..28].copy_from_slice(&(-1.0f64).to_le_bytes());
        assert!(decode(&bad).is_err());
        bad[20..28].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(decode(&bad).expect_err("NaN").is_non_finite());
        assert!(matches!(decode(&b[..27]), Err(CodecError::Size { .. })));
    }

    #[test]
    fn state_layout_is_the_documented_one() {
        let s = sample(0x0102_0304_0506_0708, 1.5, [1.0, -2.0, 0.25, 3.0]);
        let b = encode_state(&s);
        assert_eq!(b.len(), STATE_BYTES);
        assert_eq!(&b[0..2], &VERSION.to_le_bytes());
        assert_eq!(&b[2..4], &1u16.to_le_bytes());
        assert_eq!(&b[4..12], &s.seq.to_le_bytes());
        assert_eq!(&b[12..20], &1.5f64.to_le_bytes());
        assert_eq!(&b[20..28], &1.0f64.to_le_bytes());
        assert_eq!(&b[28..36], &(-2.0f64).to_le_bytes());
        assert_eq!(&b[36..44], &0.25f64.to_le_bytes());
        assert_eq!(&b[44..52], &3.0f64.to_le_bytes());
    }

    #[test]
    fn steps_states_run_info_and_stop_layouts() {
        let d = sample(7, 0.007, [1.0, 2.0, 3.0, 4.0]);
        let b = encode_steps(&Steps {
            k: 9,
            t_s: 0.009,
            layout: Layout::State,
            order: 3,
            received: 8,
            ticks: 2,
            bounds: vec![(10, 0.5)],
            deliveries: vec![(9, d), (10, d)],
        })
        .expect("fits");
        assert_eq!(b.len(), 62 + 16 + 2 * 56);
        assert_eq!(&b[2..4], &2u16.to_le_bytes());
        assert_eq!(&b[4..12], &9u64.to_le_bytes());
        assert_eq!(&b[20..22], &0u16.to_le_bytes());
        assert_eq!(&b[22..30], &3u64.to_le_bytes());
        assert_eq!(&b[30..38], &8u64.to_le_bytes());
        assert_eq!(&b[38..46], &2u64.to_le_bytes());
        assert_eq!(&b[46..54], &1u64.to_le_bytes());
        assert_eq!(&b[54..62], &10u64.to_le_bytes());
        assert_eq!(&b[62..70], &0.5f64.to_le_bytes());
        assert_eq!(&b[70..78], &2u64.to_le_bytes());
        assert_eq!(&b[78..86], &9u64.to_le_bytes());
        assert_eq!(&b[86..94], &7u64.to_le_bytes());
        assert_eq!(&b[94..102], &0.007f64.to_le_bytes());
        assert_eq!(&b[134..142], &10u64.to_le_bytes());
        // An entry outside the message's ticks, or going back, is rejected.
        let mut bad = b.clone();
        bad[134..142].copy_from_slice(&11u64.to_le_bytes());
        assert!(matches!(
            decode(&bad),
            Err(CodecError::BadValue {
                field: "deliveries.tick",
                ..
            })
        ));
        bad[134..142].copy_from_slice(&8u64.to_le_bytes());
        assert!(matches!(decode(&bad), Err(CodecError::BadValue { .. })));
        // A count that disagrees with the length is a length error, before any allocation.
        let mut bad = b.clone();
        bad[46..54].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(decode(&bad), Err(CodecError::Size { .. })));
        // Another layout changes every delivery's size: the length no longer agrees.
        let mut bad = b.clone();
        bad[20..22].copy_from_slice(&1u16.to_le_bytes());
        assert!(matches!(decode(&bad), Err(CodecError::Size { .. })));
        bad[20..22].copy_from_slice(&3u16.to_le_bytes());
        assert_eq!(
            decode(&bad),
            Err(CodecError::BadValue {
                field: "layout",
                got: 3
            })
        );
        let b = encode_states(&States {
            first: 5,
            t_s: 0.005,
            layout: Layout::State,
            orders: 4,
            samples: vec![sample(5, 0.005, [1.0; 4]), sample(6, 0.006, [2.0; 4])],
        })
        .expect("fits");
        assert_eq!(b.len(), 38 + 2 * 48);
        assert_eq!(&b[2..4], &6u16.to_le_bytes());
        assert_eq!(&b[4..12], &5u64.to_le_bytes());
        assert_eq!(&b[20..22], &0u16.to_le_bytes());
        assert_eq!(&b[22..30], &4u64.to_le_bytes());
        assert_eq!(&b[30..38], &2u64.to_le_bytes());
        assert_eq!(&b[38..46], &5u64.to_le_bytes());
        assert_eq!(&b[86..94], &6u64.to_le_bytes());
        // Samples must be consecutive.
        let mut bad = b.clone();
        bad[86..94].copy_from_slice(&7u64.to_le_bytes());
        assert!(matches!(
            decode(&bad),
            Err(CodecError::BadValue {
                field: "samples.seq",
                ..
            })
        ));
        let r = RunInfo {
            seq: 0,
            t_s: 0.0,
            epoch_unix_ns: 11,
            fingerprint: 12,
            steps: 13,
            dt_ns: 14,
            clock: ClockKind::Realtime,
        };
        let b = encode_run_info(&r);
        assert_eq!(b.len(), RUN_INFO_BYTES);
        assert_eq!(&b[20..28], &11u64.to_le_bytes());
        assert_eq!(&b[28..36], &12u64.to_le_bytes());
        assert_eq!(&b[36..44], &13u64.to_le_bytes());
        assert_eq!(&b[44..52], &14u64.to_le_bytes());
        assert_eq!(&b[52..54], &1u16.to_le_bytes());
        let b = encode_stop(&Stop {
            seq: 1,
            t_s: 0.0,
            reason: StopReason::Failed,
            epoch_unix_ns: 21,
            fingerprint: 22,
        });
        assert_eq!(b.len(), STOP_BYTES);
        assert_eq!(b.len(), 38);
        assert_eq!(&b[20..22], &2u16.to_le_bytes());
        assert_eq!(&b[22..30], &21u64.to_le_bytes());
        assert_eq!(&b[30..38], &22u64.to_le_bytes());
    }

    #[test]
    fn wrong_version_kind_and_size_are_rejected() {
        let mut b = encode_state(&sample(1, 0.0, [0.0; 4]));
        b[0] = 1;
        assert_eq!(
            decode(&b),
            Err(CodecError::Version {
                expected: VERSION,
                got: 1
            })
        );
        let mut b = encode_state(&sample(1, 0.0, [0.0; 4]));
        b[2] = 99;
        assert_eq!(decode(&b), Err(CodecError::UnknownKind { got: 99 }));
        let mut b = encode_state(&sample(1, 0.0, [0.0; 4]));
        b.push(0);
        assert!(matches!(
            decode(&b),
            Err(CodecError::Size {
                kind: Kind::State,
                ..
            })
        ));
        assert!(matches!(
            decode(&b[..10]),
            Err(CodecError::TooShort { got: 10, .. })
        ));
        assert!(matches!(
            decode(&[]),
            Err(CodecError::TooShort { got: 0, .. })
        ));
        // A batch whose count disagrees with its length.
        let d = sample(7, 0.0, [0.0; 4]);
        let mut b = encode_states(&States {
            first: 7,
            t_s: 0.0,
            layout: Layout::State,
            orders: 0,
            samples: vec![d],
        })
        .expect("fits");
        b[30..38].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(
            decode(&b),
            Err(CodecError::Size {
                kind: Kind::States,
                ..
            })
        ));
        // Unknown clock.
        let mut b = encode_run_info(&RunInfo {
            seq: 0,
            t_s: 0.0,
            epoch_unix_ns: 0,
            fingerprint: 0,
            steps: 0,
            dt_ns: 0,
            clock: ClockKind::Sim,
        });
        b[52] = 7;
        assert_eq!(
            decode(&b),
            Err(CodecError::BadValue {
                field: "clock",
                got: 7
            })
        );
        let big = vec![0u8; MAX_MESSAGE_BYTES + 1];
        assert!(matches!(decode(&big), Err(CodecError::TooLarge { .. })));
    }

    #[test]
    fn non_finite_values_are_rejected_by_field() {
        for (i, field) in ["t_s", "q1", "q2", "dq1", "dq2"].iter().enumerate() {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut v = [0.0, 1.0, 2.0, 3.0, 4.0];
                v[i] = bad;
                let s = sample(3, v[0], [v[1], v[2], v[3], v[4]]);
                let e = decode(&encode_state(&s)).expect_err("non-finite");
                assert_eq!(e, CodecError::NonFinite { field });
                assert!(e.is_non_finite());
                let step = Steps {
                    k: 1,
                    t_s: 0.0,
                    layout: Layout::State,
                    order: 0,
                    received: 0,
                    ticks: 1,
                    bounds: vec![],
                    deliveries: vec![(1, s)],
                };
                let batch = States {
                    first: 3,
                    t_s: 0.0,
                    layout: Layout::State,
                    orders: 0,
                    samples: vec![s],
                };
                // In lockstep batches a diverged plant's q and q̇ pass (the receiving
                // side judges them, as in `teleop sim`); a time never does.
                let steps = decode(&encode_steps(&step).expect("fits"));
                let states = decode(&encode_states(&batch).expect("fits"));
                if i == 0 {
                    assert!(steps.expect_err("t_s in a step").is_non_finite());
                    assert!(states.expect_err("t_s in a batch").is_non_finite());
                } else {
                    assert!(matches!(steps, Ok(Message::Steps(_))), "{steps:?}");
                    assert!(matches!(states, Ok(Message::States(_))), "{states:?}");
                }
            }
        }
    }

    #[test]
    fn too_many_samples_do_not_encode() {
        for layout in [Layout::State, Layout::Wave, Layout::Power] {
            let d = StateSample {
                port: layout.zero(),
                ..sample(0, 0.0, [0.0; 4])
            };
            let many = |n: usize| States {
                first: 0,
                t_s: 0.0,
                layout,
                orders: 0,
                samples: (0..n as u64).map(|i| StateSample { seq: i, ..d }).collect(),
            };
            let most = max_samples(layout);
            assert!(matches!(
                encode_states(&many(most + 1)),
                Err(CodecError::TooLarge { .. })
            ));
            let b = encode_states(&many(most)).expect("the largest batch fits");
            assert!(b.len() <= MAX_MESSAGE_BYTES);
            assert_eq!(decode(&b), Ok(Message::States(many(most))));
            let steps = |n: usize| Steps {
                k: 0,
                t_s: 0.0,
                layout,
                order: 0,
                received: 0,
                ticks: 1,
                bounds: vec![],
                deliveries: vec![(0, d); n],
            };
            let fits = (MAX_MESSAGE_BYTES - STEPS_BASE_BYTES) / delivery_bytes(layout);
            assert!(encode_steps(&steps(fits)).is_ok());
            assert!(matches!(
                encode_steps(&steps(fits + 1)),
                Err(CodecError::TooLarge { .. })
            ));
        }
    }

    #[test]
    fn wave_and_power_samples_have_the_documented_layout() {
        let wave = Wave {
            w: [1.0, 2.0],
            int: [3.0, 4.0],
            energy: [5.0, 6.0],
        };
        let s = StateSample {
            port: Port::Wave(wave),
            ..sample(7, 0.007, [0.1, 0.2, 0.3, 0.4])
        };
        let b = encode_state(&s);
        assert_eq!(b.len(), WAVE_BYTES);
        assert_eq!(b.len(), 100);
        assert_eq!(&b[2..4], &8u16.to_le_bytes());
        assert_eq!(&b[44..52], &0.4f64.to_le_bytes());
        for (i, v) in [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0].iter().enumerate() {
            assert_eq!(&b[52 + 8 * i..60 + 8 * i], &v.to_le_bytes());
        }
        assert_eq!(decode(&b), Ok(Message::State(s)));
        let power = Power {
            f: [-1.0, -2.0],
            e_in: [0.5, 0.25],
        };
        let p = StateSample {
            port: Port::Power(power),
            ..s
        };
        let b = encode_state(&p);
        assert_eq!(b.len(), POWER_BYTES);
        assert_eq!(b.len(), 84);
        assert_eq!(&b[2..4], &9u16.to_le_bytes());
        for (i, v) in [-1.0f64, -2.0, 0.5, 0.25].iter().enumerate() {
            assert_eq!(&b[52 + 8 * i..60 + 8 * i], &v.to_le_bytes());
        }
        assert_eq!(decode(&b), Ok(Message::State(p)));
        // The kind fixes the length: a wave message of a power sample's size is refused.
        let mut bad = b.clone();
        bad[2..4].copy_from_slice(&8u16.to_le_bytes());
        assert!(matches!(
            decode(&bad),
            Err(CodecError::Size {
                kind: Kind::Wave,
                expected: 100,
                got: 84
            })
        ));
        // A non-finite port value is refused by name.
        let mut nan = wave;
        nan.energy[1] = f64::NAN;
        let e = decode(&encode_state(&StateSample {
            port: Port::Wave(nan),
            ..s
        }));
        assert_eq!(e, Err(CodecError::NonFinite { field: "energy2" }));
        // Batches: the layout at offset 20, each sample 96 (wave) or 80 (power) bytes.
        let batch = States {
            first: 7,
            t_s: 0.007,
            layout: Layout::Wave,
            orders: 1,
            samples: vec![s, StateSample { seq: 8, ..s }],
        };
        let b = encode_states(&batch).expect("fits");
        assert_eq!(b.len(), 38 + 2 * 96);
        assert_eq!(&b[20..22], &1u16.to_le_bytes());
        assert_eq!(&b[38 + 96..46 + 96], &8u64.to_le_bytes());
        assert_eq!(decode(&b), Ok(Message::States(batch.clone())));
        // A sample of another layout than the batch's does not encode.
        let mixed = States {
            samples: vec![s, StateSample { seq: 8, ..p }],
            ..batch
        };
        assert_eq!(
            encode_states(&mixed),
            Err(CodecError::BadValue {
                field: "samples.layout",
                got: 2
            })
        );
        let steps = Steps {
            k: 7,
            t_s: 0.007,
            layout: Layout::Power,
            order: 0,
            received: 0,
            ticks: 1,
            bounds: vec![],
            deliveries: vec![(7, p)],
        };
        let b = encode_steps(&steps).expect("fits");
        assert_eq!(b.len(), 62 + 8 + 80);
        assert_eq!(&b[20..22], &2u16.to_le_bytes());
        assert_eq!(decode(&b), Ok(Message::Steps(steps.clone())));
        let wrong = Steps {
            deliveries: vec![(7, s)],
            ..steps
        };
        assert!(matches!(
            encode_steps(&wrong),
            Err(CodecError::BadValue {
                field: "deliveries.layout",
                ..
            })
        ));
    }

    #[test]
    fn rows_must_be_whole_and_of_the_log_width() {
        let w = crate::log::COLUMNS.len();
        let m = Rows {
            first: 7,
            t_s: 0.007,
            values: vec![f64::NAN; 2 * w],
        };
        let b = encode_rows(&m).expect("two rows");
        assert_eq!(b.len(), ROWS_BASE_BYTES + 16 * w);
        let Ok(Message::Rows(back)) = decode(&b) else {
            panic!("decodes")
        };
        assert_eq!((back.first, back.rows()), (7, 2));
        assert!(back.row(1).iter().all(|v| v.is_nan()));
        let partial = Rows {
            values: vec![0.0; w + 1],
            ..m.clone()
        };
        assert!(encode_rows(&partial).is_err());
        // A row of another width, crafted: the column count is checked.
        let mut other = b.clone();
        other[HEADER_BYTES..HEADER_BYTES + 8].copy_from_slice(&(w as u64 + 1).to_le_bytes());
        assert_eq!(
            decode(&other),
            Err(CodecError::BadValue {
                field: "columns",
                got: w as u64 + 1
            })
        );
        let too_many = Rows {
            values: vec![0.0; (MAX_ROWS + 1) * w],
            ..m.clone()
        };
        assert!(matches!(
            encode_rows(&too_many),
            Err(CodecError::TooLarge { .. })
        ));
        let most = Rows {
            values: vec![0.0; MAX_ROWS * w],
            ..m
        };
        assert!(encode_rows(&most).expect("the largest fits").len() <= MAX_MESSAGE_BYTES);
    }

    #[test]
    fn fingerprint_tells_scenarios_apart() {
        assert_eq!(fingerprint("a = 1"), fingerprint("a = 1"));
        assert_ne!(fingerprint("a = 1"), fingerprint("a = 2"));
    }

    proptest! {
        #[test]
        fn every_message_round_trips(m in arb_message()) {
            let b = encode(&m).expect("encodes");
            prop_assert!(b.len() <= MAX_MESSAGE_BYTES);
            let back = decode(&b).expect("decodes");
            // Bitwise comparison of floats, so -0.0 and 0.0 are told apart.
            prop_assert_eq!(format!("{back:?}"), format!("{m:?}"));
            prop_assert_eq!(encode(&back).expect("re-encodes"), b);
        }

        #[test]
        fn every_truncation_and_extension_is_an_error(m in arb_message(), extra in 1usize..64) {
            let b = encode(&m).expect("encodes");
            for n in 0..b.len() {
                prop_assert!(decode(&b[..n]).is_err(), "truncated to {n}");
            }
            let mut longer = b.clone();
            longer.extend(std::iter::repeat_n(0u8, extra));
            // A step can only grow by whole deliveries and then its count disagrees.
            prop_assert!(decode(&longer).is_err());
        }

        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = decode(&bytes);
        }

        #[test]
        fn random_bytes_behind_a_valid_header_never_panic(
            kind in 0u16..8,
            body in proptest::collection::vec(any::<u8>(), 0..200),
        ) {
            let mut b = Vec::new();
            b.extend_from_slice(&VERSION.to_le_bytes());
            b.extend_from_slice(&kind.to_le_bytes());
            b.extend_from_slice(&[0u8; 16]);
            b.extend_from_slice(&body);
            if let Ok(m) = decode(&b) {
                // Whatever decodes re-encodes to the same bytes.
                prop_assert_eq!(encode(&m).expect("re-encodes"), b);
            }
        }
    }
}
