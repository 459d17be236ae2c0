//! What shaped a realtime run besides the channel model: the host (a side's or the
//! emulator's stalls, samples dropped or late before the channel saw them), the transport
//! (samples lost between a put and the emulator, releases with nobody behind them) and
//! episodes the run rode out (tokens that vanished and came back). `summary.json`'s
//! `caveats`, printed by `teleop up` and `teleop collect`. A run with caveats can still be
//! complete: they say where its remote inputs differ from what `teleop sim` would have given.

use crate::hop::HopAccount;
use crate::report::{Departure, EmulatorReport, SideReport};
use teleop_common::channel::ChannelStats;

/// A stall of a side's loop (or a delay of the emulator's releases) at least this long is a
/// caveat: ten steps of a 1 kHz loop. Shorter ones are the host's usual preemption, counted
/// in the loop statistics (`loop_stats.stalls`) only.
pub const STALL_CAVEAT_MS: f64 = 10.0;

/// The caveats of a realtime run, in words, in a fixed order.
pub(crate) fn caveats(
    master: &SideReport,
    slave: &SideReport,
    emulator: &EmulatorReport,
    hops: [Option<&HopAccount>; 2],
) -> Vec<String> {
    let mut out = Vec::new();
    let channels: [&ChannelStats; 2] = [&emulator.channel_to_slave, &emulator.channel_to_master];
    let releases = [&emulator.release_to_slave, &emulator.release_to_master];
    for (i, side) in [master, slave].into_iter().enumerate() {
        let me = side.role.as_str();
        let peer = side.role.peer().as_str();
        if let Some(l) = &side.loop_stats {
            let s = l.stalls;
            if s.longest_ms >= STALL_CAVEAT_MS {
                out.push(format!(
                    "the {me}'s host stalled its loop {} times (longest {:.1} ms, {:.1} ms in all): its steps caught up back to back on the samples that had arrived by then",
                    s.count, s.longest_ms, s.total_ms
                ));
            }
        }
        if let Some(h) = hops[i] {
            if h.superseded_at_sender > 0 {
                out.push(format!(
                    "{} of the {me}'s samples were dropped at its sender before they were sent (its publisher fell behind): the {peer} never received them",
                    h.superseded_at_sender
                ));
            }
            if h.missing_in_transit > 0 {
                out.push(format!(
                    "{} of the {me}'s samples never reached the emulator (lost in transit, not by the channel model): the {peer} never received them",
                    h.missing_in_transit
                ));
            }
        }
        if channels[i].late > 0 {
            out.push(format!(
                "{} of the {me}'s samples reached the emulator after the channel's delay from their time stamp had run out (their hop to the emulator outlasted the delay: a host stall, a slow link): delivered on arrival, later than the channel model says",
                channels[i].late
            ));
        }
        let r = releases[i];
        if r.lateness_us.count > 0 && r.lateness_us.max / 1e3 >= STALL_CAVEAT_MS {
            out.push(format!(
                "the emulator released samples to the {peer} up to {:.1} ms after their delivery time (its host stalled it)",
                r.lateness_us.max / 1e3
            ));
        }
        if let (Some(released), Some(matched)) = (r.released, r.matched) {
            if released > matched {
                out.push(format!(
                    "{} of the samples released to the {peer} went into a link with nobody behind it (a router or the {peer} unreachable at the time)",
                    released - matched
                ));
            }
        }
    }
    for d in emulator.lost.iter().filter(|d| d.back_at_s.is_some()) {
        out.push(rode_out(d));
    }
    out
}

fn rode_out(d: &Departure) -> String {
    format!(
        "the emulator saw the {}'s token vanish at t = {:.3} s and come back at {:.3} s (a router restart or a reconnection the run rode out)",
        d.who.as_str(),
        d.at_s,
        d.back_at_s.unwrap_or(f64::NAN)
    )
}
