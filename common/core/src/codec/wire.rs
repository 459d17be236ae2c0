//! The plumbing every message shares: the bincode options, (de)serialisation, the port
//! values of each sample layout ([`PortWire`]), the wire form of a sample, and the
//! little-endian reads that size a message before it is parsed.

use super::error::{size_error, CodecError};
use super::{Header, Kind, HEADER_BYTES, MAX_MESSAGE_BYTES, VERSION};
use crate::msg::{Layout, Port, Power, StateSample, Wave};
use bincode::Options;
use serde::{Deserialize, Serialize};

/// The port values of one layout as they go on the wire: nothing, a [`Wave`] (w, int,
/// energy: 48 bytes) or a [`Power`] (f, e_in: 32 bytes).
pub(super) trait PortWire: Serialize + serde::de::DeserializeOwned + Copy {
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

/// A state sample without the version/kind header.
#[derive(Serialize, Deserialize)]
pub(super) struct WireSample<P> {
    seq: u64,
    t_s: f64,
    q: [f64; 2],
    dq: [f64; 2],
    port: P,
}

/// The wire form of `s`, or an error naming `field` when its port is not of layout `P`.
pub(super) fn wire_sample<P: PortWire>(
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

fn options() -> impl Options {
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .with_little_endian()
        .reject_trailing_bytes()
        .with_limit(MAX_MESSAGE_BYTES as u64)
}

pub(super) fn header(kind: Kind, seq: u64, t_s: f64) -> Header {
    Header {
        version: VERSION,
        kind: kind as u16,
        seq,
        t_s,
    }
}

pub(super) fn ser<T: Serialize>(v: &T) -> Result<Vec<u8>, CodecError> {
    options()
        .serialize(v)
        .map_err(|e| CodecError::Malformed(e.to_string()))
}

pub(super) fn de<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, CodecError> {
    options()
        .deserialize(bytes)
        .map_err(|e| CodecError::Malformed(e.to_string()))
}

/// The u64 count at `at`, if the message is long enough to hold it.
pub(super) fn count_at(bytes: &[u8], at: usize) -> Option<u64> {
    let b: [u8; 8] = bytes.get(at..at + 8)?.try_into().ok()?;
    Some(u64::from_le_bytes(b))
}

/// The u16 at `at`, if the message is long enough to hold it.
fn u16_at(bytes: &[u8], at: usize) -> Option<u16> {
    let b: [u8; 2] = bytes.get(at..at + 2)?.try_into().ok()?;
    Some(u16::from_le_bytes(b))
}

/// The sample layout at offset 20 of a `Steps` or `States` message.
pub(super) fn layout_at(kind: Kind, bytes: &[u8], base: usize) -> Result<Layout, CodecError> {
    let v = u16_at(bytes, HEADER_BYTES).ok_or(size_error(kind, base as u128, bytes.len()))?;
    Layout::from_u16(v).ok_or(CodecError::BadValue {
        field: "layout",
        got: u64::from(v),
    })
}
