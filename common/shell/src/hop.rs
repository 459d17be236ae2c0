//! The account of a realtime side's samples on their hop to the emulator: every sample it
//! sent is taken, refused, late for the run, dropped at its sender, or missing in transit
//! (`summary.json`'s `hop_from_master`, `hop_from_slave`).

use serde::{Deserialize, Serialize};
use teleop_common::side::RxStats;

/// A realtime side's samples on their hop to the emulator, every one accounted for:
/// `sent = superseded_at_sender + accepted + rejected + after_end + missing_in_transit`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HopAccount {
    /// Samples the side's loop produced (one per step it ran).
    pub sent: u64,
    /// Dropped from the side's full send queue before its publisher sent them.
    pub superseded_at_sender: u64,
    /// Taken into the channel by the emulator.
    pub accepted: u64,
    /// Refused by the emulator's checks (stale, non-finite, undecodable, inconsistent,
    /// from the future, of the wrong layout).
    pub rejected: u64,
    /// Reached the emulator after the run's end.
    pub after_end: u64,
    /// Never reached the emulator: lost between the side's put and the emulator's
    /// subscriber (a failed put, a transport queue dropping under load), what is left.
    pub missing_in_transit: u64,
}

impl HopAccount {
    /// The account of `sent` samples, `superseded_at_sender` of them dropped at the sender,
    /// by what the emulator received (`rx`).
    pub fn new(sent: u64, superseded_at_sender: u64, rx: &RxStats) -> Self {
        let rejected = rx.stale
            + rx.non_finite
            + rx.undecodable
            + rx.inconsistent
            + rx.from_the_future
            + rx.wrong_layout;
        let mut a = Self {
            sent,
            superseded_at_sender,
            accepted: rx.accepted,
            rejected,
            after_end: rx.after_end,
            missing_in_transit: 0,
        };
        let accounted = a.superseded_at_sender + a.accepted + a.rejected + a.after_end;
        a.missing_in_transit = a.sent.saturating_sub(accounted);
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_sample_on_the_hop_is_accounted_for_once() {
        let rx = RxStats {
            accepted: 59_800,
            stale: 3,
            undecodable: 1,
            from_the_future: 2,
            after_end: 1,
            ..RxStats::default()
        };
        let a = HopAccount::new(60_000, 10, &rx);
        assert_eq!((a.rejected, a.missing_in_transit), (6, 183));
        assert_eq!(
            a.sent,
            a.superseded_at_sender + a.accepted + a.rejected + a.after_end + a.missing_in_transit
        );
        // More arrivals than sent (copies of delivered samples, stale): nothing missing.
        let flood = RxStats {
            accepted: 100,
            stale: 5_000,
            ..RxStats::default()
        };
        assert_eq!(HopAccount::new(100, 0, &flood).missing_in_transit, 0);
    }
}
