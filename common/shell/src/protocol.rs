//! What the sides and the emulator share of the run's protocol: the lockstep resend
//! interval, how a rejected message is counted, and the check that a start message
//! describes the run a process was configured for.

use crate::ShellError;
use std::time::Duration;
use teleop_common::codec::{CodecError, RunInfo};
use teleop_common::side::RxStats;

/// Lockstep: after this long without progress a process sends its last message again (a
/// side its sample, the emulator its step order). Lockstep needs every message; a copy is
/// recognised by its sequence number and changes nothing, so a message lost or held on the
/// way (seen through a zenohd-style router with an access-control list) costs this long
/// instead of the stall timeout.
pub const LOCKSTEP_RESEND: Duration = Duration::from_millis(100);

/// Counts a message the codec rejected.
pub fn count_rejection(rx: &mut RxStats, e: &CodecError) {
    if e.is_non_finite() {
        rx.non_finite += 1;
    } else {
        rx.undecodable += 1;
    }
    tracing::debug!(error = %e, "dropped a message");
}

/// A start message must describe the run we were configured for.
pub fn check_run_info(mine: &RunInfo, theirs: &RunInfo, me: &str) -> Result<(), ShellError> {
    if theirs.clock != mine.clock {
        return Err(ShellError::Mismatch(format!(
            "the emulator runs clock {:?}, {me} was started with {:?}",
            theirs.clock, mine.clock
        )));
    }
    if theirs.fingerprint != mine.fingerprint {
        return Err(ShellError::Mismatch(format!(
            "the emulator's scenario differs from {me}'s (fingerprint {:016x} vs {:016x}): give all three processes the same --scenario and --set",
            theirs.fingerprint, mine.fingerprint
        )));
    }
    Ok(())
}
