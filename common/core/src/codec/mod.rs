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

mod control;
mod error;
mod rows;
mod state;
mod steps;
mod wire;

pub use control::{
    encode_bound, encode_run_info, encode_stop, Bound, ClockKind, RunInfo, Stop, StopReason,
};
pub use error::CodecError;
pub use rows::{encode_rows, Rows};
pub use state::encode_state;
pub use steps::{encode_states, encode_steps, States, Steps};

use crate::msg::{Layout, StateSample};
use control::{WireBound, WireRunInfo, WireStop};
use error::{exact, finite, size_error};
use rows::WireRows;
use serde::{Deserialize, Serialize};
use state::decode_state;
use steps::{decode_states, decode_steps, out_of_order};
use wire::{count_at, de, joints_at, layout_at};

/// Wire-format version written into, and required of, every message. Version 2 added the
/// run's epoch and scenario fingerprint to [`Stop`], so a stop from another run is told
/// apart; version 3 made the lockstep step order a batch ([`Steps`], kind 2, which
/// replaced the one-tick `Step`) and added the sides' batched samples ([`States`], kind 6);
/// version 4 added the sides' log rows for observers ([`Rows`], kind 7); version 5 added
/// the samples of the passivity-based controllers (kinds 8 [`Kind::Wave`] and 9
/// [`Kind::Power`]) and a sample `layout` to [`Steps`] and [`States`]; version 6 added the
/// arm's joint count (`joints`, a u16 in 1 ..= [`MAX_JOINTS`]) to every message that
/// carries samples, whose per-joint arrays have that many values; version 7 added the
/// model-mediated sample (kind 10 [`Kind::Model`], sample layout 3), whose six port values
/// do not depend on the joint count.
pub const VERSION: u16 = 7;

/// Largest message accepted, bytes: bounds what a hostile length prefix can make the
/// decoder allocate.
pub const MAX_MESSAGE_BYTES: usize = 60 * 1024;

/// Largest message produced, bytes: inside one batch of any Zenoh TCP or TLS link, so none
/// is fragmented. A link's batch is the largest multiple of half its TCP maximum segment
/// that stays under 64 KiB, so never less than 32,747 bytes (49,152 measured on loopback);
/// Zenoh's low-latency transport does not fragment, and its receiving end closes the link
/// on a bigger batch. The rest of the batch holds Zenoh's own header and the key.
pub const SEND_MESSAGE_BYTES: usize = 30 * 1024;

/// Bytes of the common header.
pub const HEADER_BYTES: usize = 20;
/// Bytes of a [`Message::State`] of `layout` for an arm of `joints` joints: the header,
/// `joints` (u16), then q, q̇ and the port's arrays, `joints` f64 each.
pub const fn state_bytes(layout: Layout, joints: usize) -> usize {
    HEADER_BYTES + 2 + 8 * (joints * (2 + layout.per_joint()) + layout.fixed())
}
/// Bytes of a [`Message::State`] of kind [`Kind::State`] for the paper's two-link arm (54).
pub const STATE_BYTES: usize = state_bytes(Layout::State, 2);
/// Bytes of a [`Message::State`] of kind [`Kind::Wave`] for the paper's arm (102).
pub const WAVE_BYTES: usize = state_bytes(Layout::Wave, 2);
/// Bytes of a [`Message::State`] of kind [`Kind::Power`] for the paper's arm (86).
pub const POWER_BYTES: usize = state_bytes(Layout::Power, 2);
/// Bytes of a [`Message::State`] of kind [`Kind::Model`] for the paper's arm (102).
pub const MODEL_BYTES: usize = state_bytes(Layout::Model, 2);
/// Bytes of one sample of layout [`Layout::State`] of the paper's arm inside a
/// [`Message::States`] or a delivery (`seq`, `t_s`, `q`, `dq`: 48).
pub const SAMPLE_BYTES: usize = sample_bytes(Layout::State, 2);
/// Bytes of one bound inside a [`Message::Steps`]: the tick, then the bound.
pub const TICK_BOUND_BYTES: usize = 16;
/// Bytes of a [`Message::Steps`] without bounds and deliveries: header, `layout`,
/// `joints`, `order`, `received`, `ticks` and the two counts.
pub const STEPS_BASE_BYTES: usize = HEADER_BYTES + 44;
/// Bytes of a [`Message::States`] without samples: header, `layout`, `joints`, `orders`,
/// the count.
pub const STATES_BASE_BYTES: usize = HEADER_BYTES + 20;
pub use crate::msg::MAX_JOINTS;

/// Bytes of one sample of `layout` and `joints` joints inside a [`Message::States`]:
/// `seq`, `t_s`, then q, q̇ and the port's arrays, `joints` f64 each.
pub const fn sample_bytes(layout: Layout, joints: usize) -> usize {
    16 + 8 * (joints * (2 + layout.per_joint()) + layout.fixed())
}

/// Bytes of one delivery of `layout` inside a [`Message::Steps`]: the tick, then a sample.
pub const fn delivery_bytes(layout: Layout, joints: usize) -> usize {
    8 + sample_bytes(layout, joints)
}

/// Most samples of `layout` and `joints` joints one [`Message::States`] can carry within
/// [`SEND_MESSAGE_BYTES`].
pub const fn max_samples(layout: Layout, joints: usize) -> usize {
    (SEND_MESSAGE_BYTES - STATES_BASE_BYTES) / sample_bytes(layout, joints)
}
/// Bytes of a [`Message::RunInfo`].
pub const RUN_INFO_BYTES: usize = HEADER_BYTES + 34;
/// Bytes of a [`Message::Stop`].
pub const STOP_BYTES: usize = HEADER_BYTES + 18;
/// Bytes of a [`Message::Bound`].
pub const BOUND_BYTES: usize = HEADER_BYTES + 8;
/// [`Rows`] without its values: header, column count, value count.
pub const ROWS_BASE_BYTES: usize = HEADER_BYTES + 16;
/// Most columns a [`Rows`] message's log may have (an arm of [`MAX_JOINTS`] joints with 10
/// parameters per joint has 146).
pub const MAX_COLUMNS: usize = 256;
/// Most log rows of `columns` columns one [`Rows`] message holds within
/// [`SEND_MESSAGE_BYTES`] (the paper's arm's 24: 159).
pub const fn max_rows(columns: usize) -> usize {
    (SEND_MESSAGE_BYTES - ROWS_BASE_BYTES) / (8 * columns)
}
/// Most log rows of the paper's arm one [`Rows`] message holds (159).
pub const MAX_ROWS: usize = max_rows(crate::log::COLUMNS.len());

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
    /// A model-mediated side's state sample with its environment model (layout
    /// [`Layout::Model`]).
    Model = 10,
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
            10 => Some(Self::Model),
            _ => None,
        }
    }
}

/// Every message of the protocol.
// A sample holds its joints inline (no allocation per sample); the other variants own
// theirs on the heap.
#[allow(clippy::large_enum_variant)]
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

/// Encodes any message.
pub fn encode(m: &Message) -> Result<Vec<u8>, CodecError> {
    match m {
        Message::State(s) => encode_state(s),
        Message::Steps(s) => encode_steps(s),
        Message::RunInfo(r) => Ok(encode_run_info(r)),
        Message::Stop(s) => Ok(encode_stop(s)),
        Message::Bound(b) => Ok(encode_bound(b)),
        Message::States(s) => encode_states(s),
        Message::Rows(r) => encode_rows(r),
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
        Kind::State | Kind::Wave | Kind::Power | Kind::Model => {
            let layout = match kind {
                Kind::Wave => Layout::Wave,
                Kind::Power => Layout::Power,
                Kind::Model => Layout::Model,
                _ => Layout::State,
            };
            let joints = joints_at(kind, bytes, HEADER_BYTES, state_bytes(layout, 1))?;
            exact(kind, state_bytes(layout, joints), n)?;
            wire::with_joints!(joints, |A| match layout {
                Layout::State => decode_state::<(), A>(bytes),
                Layout::Wave => decode_state::<wire::WireWave<A>, A>(bytes),
                Layout::Power => decode_state::<wire::WirePower<A>, A>(bytes),
                Layout::Model => decode_state::<wire::WireModel, A>(bytes),
            })
        }
        Kind::Steps => {
            // The counts must agree with the length, before bincode allocates for them.
            let base = STEPS_BASE_BYTES as u128;
            let layout = layout_at(kind, bytes, STEPS_BASE_BYTES)?;
            let joints = joints_at(kind, bytes, HEADER_BYTES + 2, STEPS_BASE_BYTES)?;
            let nb = count_at(bytes, HEADER_BYTES + 28).ok_or(size_error(kind, base, n))?;
            let at = u128::from(nb) * TICK_BOUND_BYTES as u128 + (HEADER_BYTES + 36) as u128;
            let nd = usize::try_from(at)
                .ok()
                .and_then(|at| count_at(bytes, at))
                .ok_or(size_error(kind, at + 8, n))?;
            let expected = base
                + u128::from(nb) * TICK_BOUND_BYTES as u128
                + u128::from(nd) * delivery_bytes(layout, joints) as u128;
            if expected != n as u128 {
                return Err(size_error(kind, expected, n));
            }
            let m = wire::with_joints!(joints, |A| match layout {
                Layout::State => decode_steps::<(), A>(bytes),
                Layout::Wave => decode_steps::<wire::WireWave<A>, A>(bytes),
                Layout::Power => decode_steps::<wire::WirePower<A>, A>(bytes),
                Layout::Model => decode_steps::<wire::WireModel, A>(bytes),
            })?;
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
            let joints = joints_at(kind, bytes, HEADER_BYTES + 2, STATES_BASE_BYTES)?;
            let nc = count_at(bytes, HEADER_BYTES + 12).ok_or(size_error(
                kind,
                STATES_BASE_BYTES as u128,
                n,
            ))?;
            let expected =
                STATES_BASE_BYTES as u128 + u128::from(nc) * sample_bytes(layout, joints) as u128;
            if expected != n as u128 {
                return Err(size_error(kind, expected, n));
            }
            let m = wire::with_joints!(joints, |A| match layout {
                Layout::State => decode_states::<(), A>(bytes),
                Layout::Wave => decode_states::<wire::WireWave<A>, A>(bytes),
                Layout::Power => decode_states::<wire::WirePower<A>, A>(bytes),
                Layout::Model => decode_states::<wire::WireModel, A>(bytes),
            })?;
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
            if w.columns == 0 || w.columns > MAX_COLUMNS as u64 {
                return Err(CodecError::BadValue {
                    field: "columns",
                    got: w.columns,
                });
            }
            let width = w.columns as usize;
            if !w.values.len().is_multiple_of(width) {
                return Err(CodecError::BadValue {
                    field: "values",
                    got: w.values.len() as u64,
                });
            }
            Ok(Message::Rows(Rows {
                first: w.header.seq,
                t_s: w.header.t_s,
                columns: width,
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
mod tests;

#[cfg(test)]
mod port_tests;
