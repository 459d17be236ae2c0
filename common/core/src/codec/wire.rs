//! The plumbing every message shares: the bincode options, (de)serialisation, the port
//! values of each sample layout ([`PortWire`]), the wire form of a sample, and the
//! little-endian reads that size a message before it is parsed.

use super::error::{size_error, CodecError};
use super::{Header, Kind, HEADER_BYTES, MAX_MESSAGE_BYTES, VERSION};
use crate::msg::MAX_JOINTS;
use crate::msg::{Joints, Layout, Model, Port, Power, StateSample, Wave};
use bincode::Options;
use serde::{Deserialize, Serialize};

/// A sample's per-joint values as they go on the wire: `[f64; J]` for an arm of `J`
/// joints (1 ..= [`MAX_JOINTS`]), written with no length (the message's `joints` field
/// says it).
pub(super) trait Arr: Serialize + serde::de::DeserializeOwned + Copy {
    /// The joint count.
    const J: usize;
    /// The first `J` values of `j` (NaN past its end: a sample of another joint count is
    /// refused before it is encoded).
    fn of(j: &Joints) -> Self;
    /// Its values.
    fn joints(self) -> Joints;
}

macro_rules! arrays {
    ($($j:literal)*) => {$(
        impl Arr for [f64; $j] {
            const J: usize = $j;
            fn of(j: &Joints) -> Self {
                std::array::from_fn(|i| j.as_slice().get(i).copied().unwrap_or(f64::NAN))
            }
            fn joints(self) -> Joints {
                Joints::from(self)
            }
        }
    )*};
}
arrays!(1 2 3 4 5 6 7 8);

/// Runs `$body` with `$A` the wire array of `$n` joints (an expression of type `usize`),
/// or fails with [`CodecError::BadValue`] on `joints` outside 1 ..= [`MAX_JOINTS`].
macro_rules! with_joints {
    ($n:expr, |$a:ident| $body:expr) => {
        match $n {
            1 => {
                type $a = [f64; 1];
                $body
            }
            2 => {
                type $a = [f64; 2];
                $body
            }
            3 => {
                type $a = [f64; 3];
                $body
            }
            4 => {
                type $a = [f64; 4];
                $body
            }
            5 => {
                type $a = [f64; 5];
                $body
            }
            6 => {
                type $a = [f64; 6];
                $body
            }
            7 => {
                type $a = [f64; 7];
                $body
            }
            8 => {
                type $a = [f64; 8];
                $body
            }
            n => Err(crate::codec::CodecError::BadValue {
                field: "joints",
                got: n as u64,
            }),
        }
    };
}
pub(super) use with_joints;

/// The port values of one layout as they go on the wire: nothing, a wave (w, int, energy:
/// 24 bytes per joint) or a power port (f, e_in: 16 bytes per joint).
pub(super) trait PortWire<A: Arr>: Serialize + serde::de::DeserializeOwned + Copy {
    const LAYOUT: Layout;
    fn from_port(p: &Port) -> Option<Self>;
    fn into_port(self) -> Port;
}

impl<A: Arr> PortWire<A> for () {
    const LAYOUT: Layout = Layout::State;
    fn from_port(p: &Port) -> Option<Self> {
        matches!(p, Port::None).then_some(())
    }
    fn into_port(self) -> Port {
        Port::None
    }
}

/// A [`Wave`] on the wire: w, int, energy, one value per joint each.
#[derive(Serialize, Deserialize, Clone, Copy)]
pub(super) struct WireWave<A> {
    w: A,
    int: A,
    energy: A,
}

/// A [`Power`] on the wire: f, e_in, one value per joint each.
#[derive(Serialize, Deserialize, Clone, Copy)]
pub(super) struct WirePower<A> {
    f: A,
    e_in: A,
}

impl<A: Arr> PortWire<A> for WireWave<A> {
    const LAYOUT: Layout = Layout::Wave;
    fn from_port(p: &Port) -> Option<Self> {
        match p {
            Port::Wave(w) => Some(Self {
                w: A::of(&w.w),
                int: A::of(&w.int),
                energy: A::of(&w.energy),
            }),
            _ => None,
        }
    }
    fn into_port(self) -> Port {
        Port::Wave(Wave {
            w: self.w.joints(),
            int: self.int.joints(),
            energy: self.energy.joints(),
        })
    }
}

impl<A: Arr> PortWire<A> for WirePower<A> {
    const LAYOUT: Layout = Layout::Power;
    fn from_port(p: &Port) -> Option<Self> {
        match p {
            Port::Power(w) => Some(Self {
                f: A::of(&w.f),
                e_in: A::of(&w.e_in),
            }),
            _ => None,
        }
    }
    fn into_port(self) -> Port {
        Port::Power(Power {
            f: self.f.joints(),
            e_in: self.e_in.joints(),
        })
    }
}

/// A [`Model`] on the wire: normal (x, y, z), d, k, b: six f64 whatever the joint count.
#[derive(Serialize, Deserialize, Clone, Copy)]
pub(super) struct WireModel {
    normal: [f64; 3],
    d_m: f64,
    k_n_per_m: f64,
    b_ns_per_m: f64,
}

impl<A: Arr> PortWire<A> for WireModel {
    const LAYOUT: Layout = Layout::Model;
    fn from_port(p: &Port) -> Option<Self> {
        match p {
            Port::Model(m) => Some(Self {
                normal: m.normal,
                d_m: m.d_m,
                k_n_per_m: m.k_n_per_m,
                b_ns_per_m: m.b_ns_per_m,
            }),
            _ => None,
        }
    }
    fn into_port(self) -> Port {
        Port::Model(Model {
            normal: self.normal,
            d_m: self.d_m,
            k_n_per_m: self.k_n_per_m,
            b_ns_per_m: self.b_ns_per_m,
        })
    }
}

/// A state sample without the version/kind header (inside [`super::Steps`] and
/// [`super::States`]).
#[derive(Serialize, Deserialize)]
pub(super) struct WireSample<P, A> {
    seq: u64,
    t_s: f64,
    q: A,
    dq: A,
    port: P,
}

/// The wire form of `s`, or an error naming `field` when its port is not of layout `P`
/// or it has another joint count than the message's.
pub(super) fn wire_sample<P: PortWire<A>, A: Arr>(
    s: &StateSample,
    field: &'static str,
) -> Result<WireSample<P, A>, CodecError> {
    if !s.is_consistent() || s.joints() != A::J {
        return Err(CodecError::BadValue {
            field: "joints",
            got: s.joints() as u64,
        });
    }
    let port = P::from_port(&s.port).ok_or(CodecError::BadValue {
        field,
        got: u64::from(s.port.layout().to_u16()),
    })?;
    Ok(WireSample {
        seq: s.seq,
        t_s: s.t_s,
        q: A::of(&s.q),
        dq: A::of(&s.dq),
        port,
    })
}

impl<P: PortWire<A>, A: Arr> From<WireSample<P, A>> for StateSample {
    fn from(w: WireSample<P, A>) -> Self {
        Self {
            seq: w.seq,
            t_s: w.t_s,
            q: w.q.joints(),
            dq: w.dq.joints(),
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

/// The joint count at `at` (a u16 in 1 ..= [`MAX_JOINTS`]).
pub(super) fn joints_at(
    kind: Kind,
    bytes: &[u8],
    at: usize,
    base: usize,
) -> Result<usize, CodecError> {
    let v = u16_at(bytes, at).ok_or(size_error(kind, base as u128, bytes.len()))?;
    if v == 0 || usize::from(v) > MAX_JOINTS {
        return Err(CodecError::BadValue {
            field: "joints",
            got: u64::from(v),
        });
    }
    Ok(usize::from(v))
}
