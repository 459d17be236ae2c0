//! Run control: what a run is ([`RunInfo`], with its [`ClockKind`]), its early end
//! ([`Stop`], with its [`StopReason`]), and the safe behaviour's channel [`Bound`].

#[cfg(doc)]
use super::fingerprint;
use super::wire::{header, ser};
use super::{Header, Kind};
use serde::{Deserialize, Serialize};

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
    pub(super) fn from_u16(v: u16) -> Option<Self> {
        match v {
            0 => Some(Self::Sim),
            1 => Some(Self::Realtime),
            _ => None,
        }
    }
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

#[derive(Serialize, Deserialize)]
pub(super) struct WireRunInfo {
    pub(super) header: Header,
    pub(super) epoch_unix_ns: u64,
    pub(super) fingerprint: u64,
    pub(super) steps: u64,
    pub(super) dt_ns: u64,
    pub(super) clock: u16,
}

#[derive(Serialize, Deserialize)]
pub(super) struct WireStop {
    pub(super) header: Header,
    pub(super) reason: u16,
    pub(super) epoch_unix_ns: u64,
    pub(super) fingerprint: u64,
}

#[derive(Serialize, Deserialize)]
pub(super) struct WireBound {
    pub(super) header: Header,
    pub(super) bound_s: f64,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{decode, CodecError, BOUND_BYTES};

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
}
