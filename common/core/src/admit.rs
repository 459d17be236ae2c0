//! What a receiver admits: content rules that hold with or without authentication.
//!
//! Authentication and the access-control list (see docs/security.md) decide *who*
//! may put on a key. These rules decide whether *what* arrived can be part of this run, so
//! that a buggy peer, a stray message from another run, or anything a foreign client sends
//! to a run started with `--insecure` cannot steer an arm or end the run:
//!
//! - a state sample's sequence number and time must agree, |seq·dt − t_s| ≤ dt/2
//!   ([`Implausible::Inconsistent`]);
//! - it must not come from the receiver's future: neither t_s nor seq·dt may be more than
//!   [`FUTURE_TOLERANCE_S`] ahead of the receiver's own clock — its step time in `teleop sim`
//!   and lockstep, the arrival time since the epoch in real time
//!   ([`Implausible::FromTheFuture`]);
//! - only a sample that passes both may become the remote sample and advance the
//!   newest-sample mark ([`crate::side::Side::receive_at`]), so a forged high sequence number
//!   cannot lock the real stream out;
//! - a `Stop` must name this run: the scenario fingerprint and, once the run has started,
//!   its epoch ([`stop_is_for`]); a `RunInfo` must carry our fingerprint and clock to start
//!   us ([`start_is_for`]).
//!
//! These rules stop strays and mistakes, not a deliberate attacker on an unauthenticated
//! link: without authentication everything a sender needs to forge a plausible message can
//! be read off the wire. That is what authentication and the ACL are for.

use crate::codec::{ClockKind, RunInfo, Stop};
use crate::msg::StateSample;

/// How far ahead of the receiver's clock a sample may be stamped, s: room for the clock
/// offset between hosts (which NTP keeps to a millisecond or so) and for a sample sent at
/// the very deadline of its step.
pub const FUTURE_TOLERANCE_S: f64 = 0.05;

/// Why a well-formed state sample is not admitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Implausible {
    /// Its sequence number and its time disagree by more than half a step.
    Inconsistent,
    /// Stamped (seq or t_s) more than [`FUTURE_TOLERANCE_S`] ahead of the receiver's clock.
    FromTheFuture,
}

/// Checks a state sample against the run's step `dt_s` and the receiver's clock `now_s`
/// (s since the run's epoch).
pub fn check_sample(s: &StateSample, dt_s: f64, now_s: f64) -> Result<(), Implausible> {
    let seq_time = s.seq as f64 * dt_s;
    if (seq_time - s.t_s).abs() > dt_s / 2.0 {
        return Err(Implausible::Inconsistent);
    }
    let limit = now_s + FUTURE_TOLERANCE_S;
    if s.t_s > limit || seq_time > limit {
        return Err(Implausible::FromTheFuture);
    }
    Ok(())
}

/// The identity of a run as a side knows it: what a control message must carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunIdentity {
    /// Fingerprint of the scenario this process runs.
    pub fingerprint: u64,
    /// The epoch of the start message we accepted; `None` before the start.
    pub epoch_unix_ns: Option<u64>,
}

/// Whether `stop` ends the run `me`: the fingerprint must be ours and, once started, the
/// epoch too (before the start any epoch is accepted: the side does not know it yet).
pub fn stop_is_for(stop: &Stop, me: &RunIdentity) -> bool {
    stop.fingerprint == me.fingerprint
        && me
            .epoch_unix_ns
            .is_none_or(|epoch| stop.epoch_unix_ns == epoch)
}

/// What a start message means to a side that runs `fingerprint` with `clock`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartVerdict {
    /// Our run: start it.
    Ours,
    /// Another scenario (another run's start, or a user who gave the processes different
    /// `--scenario`/`--set`): ignore it, count it, and say so if the start never comes.
    OtherScenario,
    /// Our scenario, another clock: the processes were started with different `--clock`.
    OtherClock,
}

/// Judges a start message.
pub fn start_is_for(info: &RunInfo, fingerprint: u64, clock: ClockKind) -> StartVerdict {
    if info.fingerprint != fingerprint {
        StartVerdict::OtherScenario
    } else if info.clock != clock {
        StartVerdict::OtherClock
    } else {
        StartVerdict::Ours
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::StopReason;

    fn s(seq: u64, t_s: f64) -> StateSample {
        StateSample::state(seq, t_s, [0.0; 2], [0.0; 2])
    }

    const DT: f64 = 1e-3;

    #[test]
    fn consistent_samples_from_the_past_pass() {
        for k in [0u64, 1, 999, 10_000, 10_000_000] {
            let t = k as f64 * DT;
            assert_eq!(check_sample(&s(k, t), DT, t), Ok(()), "k = {k}");
            assert_eq!(check_sample(&s(k, t), DT, t + 0.5), Ok(()), "k = {k}");
        }
        // Within half a step either way.
        assert_eq!(check_sample(&s(100, 0.1004), DT, 1.0), Ok(()));
        assert_eq!(check_sample(&s(100, 0.0996), DT, 1.0), Ok(()));
    }

    #[test]
    fn a_sequence_number_that_disagrees_with_the_time_is_rejected() {
        // The attack that once locked a slave out: seq = current + 10000, t_s plausible.
        assert_eq!(
            check_sample(&s(2_000 + 10_000, 2.0), DT, 2.5),
            Err(Implausible::Inconsistent)
        );
        assert_eq!(
            check_sample(&s(100, 0.1006), DT, 1.0),
            Err(Implausible::Inconsistent)
        );
        assert_eq!(
            check_sample(&s(u64::MAX, 0.0), DT, 1.0),
            Err(Implausible::Inconsistent)
        );
    }

    #[test]
    fn samples_from_the_future_are_rejected() {
        // Consistent, but 10 s ahead of the receiver.
        assert_eq!(
            check_sample(&s(12_000, 12.0), DT, 2.0),
            Err(Implausible::FromTheFuture)
        );
        // Just inside and just outside the tolerance.
        assert_eq!(check_sample(&s(2_049, 2.049), DT, 2.0), Ok(()));
        assert_eq!(
            check_sample(&s(2_051, 2.051), DT, 2.0),
            Err(Implausible::FromTheFuture)
        );
    }

    fn stop(fingerprint: u64, epoch_unix_ns: u64) -> Stop {
        Stop {
            seq: 0,
            t_s: 0.0,
            reason: StopReason::Interrupted,
            epoch_unix_ns,
            fingerprint,
        }
    }

    #[test]
    fn a_stop_must_name_the_run() {
        let before = RunIdentity {
            fingerprint: 7,
            epoch_unix_ns: None,
        };
        let running = RunIdentity {
            fingerprint: 7,
            epoch_unix_ns: Some(1_000),
        };
        assert!(stop_is_for(&stop(7, 0), &before));
        assert!(stop_is_for(&stop(7, 55), &before));
        assert!(!stop_is_for(&stop(8, 0), &before));
        assert!(stop_is_for(&stop(7, 1_000), &running));
        assert!(!stop_is_for(&stop(7, 999), &running), "another run's epoch");
        assert!(
            !stop_is_for(&stop(7, 0), &running),
            "a stop without an epoch"
        );
        assert!(!stop_is_for(&stop(0, 1_000), &running));
    }

    #[test]
    fn a_start_must_carry_our_scenario_and_clock() {
        let info = RunInfo {
            seq: 0,
            t_s: 0.0,
            epoch_unix_ns: 5,
            fingerprint: 9,
            steps: 10,
            dt_ns: 1_000_000,
            clock: ClockKind::Realtime,
        };
        assert_eq!(
            start_is_for(&info, 9, ClockKind::Realtime),
            StartVerdict::Ours
        );
        assert_eq!(
            start_is_for(&info, 8, ClockKind::Realtime),
            StartVerdict::OtherScenario
        );
        assert_eq!(
            start_is_for(&info, 9, ClockKind::Sim),
            StartVerdict::OtherClock
        );
    }
}
