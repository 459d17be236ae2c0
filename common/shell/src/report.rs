//! What each process writes beside its log, and the `summary.json` made from all three.
//!
//! - a side writes `<role>.csv` and `<role>.json` ([`SideReport`]);
//! - the emulator writes `channel.json` ([`EmulatorReport`]);
//! - [`crate::combine`] reads them back (plus the scenario) and writes `summary.json`
//!   ([`RunSummary`]): the in-process [`Summary`] with metrics computed from the logs, the
//!   emulator's channel statistics, and the distributed extras (loop statistics, receive
//!   counters, safe-mode counts, end-to-end delays).

pub use crate::hop::HopAccount;
use crate::ShellError;
use serde::{Deserialize, Serialize};
use std::path::Path;
use teleop_common::channel::ChannelStats;
use teleop_common::codec::ClockKind;

use teleop_common::scenario::Scenario;
use teleop_common::side::RxStats;
use teleop_common::stats::Quantiles;
use teleop_common::summary::Summary;
use teleop_common::who::{Participant, Role};

/// The channel as the emulator sees it during a run: JSON on `teleop/<run>/channel/stats`,
/// every [`STATUS_EVERY`] in real time and once at the end (both clocks), only while an
/// observer subscribes. The counters are those of `channel.json`, so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelStatus {
    /// The emulator's tick.
    pub tick: u64,
    /// `tick · dt`, s.
    pub t_s: f64,
    /// The run ended: these are the final counters.
    pub end: bool,
    /// Master → slave so far.
    pub to_slave: ChannelStats,
    /// Slave → master so far.
    pub to_master: ChannelStats,
    /// Every change applied so far (schedule and live), as in `channel.json`.
    pub changes: Vec<teleop_common::channel::schedule::Applied>,
}

/// How often the realtime emulator publishes a [`ChannelStatus`].
pub const STATUS_EVERY: std::time::Duration = std::time::Duration::from_millis(100);

/// Messages a process received and dropped for reasons outside [`RxStats`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkStats {
    /// Valid messages of a kind not expected on that key or in that clock.
    pub wrong_kind: u64,
    /// Lockstep: step orders for a tick other than the next one (duplicates, strays).
    pub unexpected_steps: u64,
    /// Messages lost because a receive queue was full.
    pub queue_overflow: u64,
    /// Lockstep: messages sent again after [`crate::protocol::LOCKSTEP_RESEND`] without
    /// progress (a message lost or held on the way; the copies change nothing).
    pub resent: u64,
    /// Control messages ignored: not for this run (another scenario's or epoch's start
    /// or stop), or of a kind not expected then.
    pub control_ignored: u64,
    /// Realtime: samples that came before the run's epoch was known (dropped).
    #[serde(default)]
    pub before_start: u64,
    /// Realtime: own samples dropped from the full send queue (4,096) before the publisher
    /// thread sent them (not sent).
    #[serde(default)]
    pub send_superseded: u64,
    /// Realtime: `States` batches the publisher sent (a catch-up after a stall travels
    /// as one message) and the samples in them; every other sample went as a `State`.
    #[serde(default)]
    pub send_batches: u64,
    /// The samples in those batches.
    #[serde(default)]
    pub send_batched: u64,
    /// Realtime: puts that failed (not sent).
    #[serde(default)]
    pub put_errors: u64,
    /// `Rows` messages of this side's log published for observers (`teleop view`); rows
    /// are published only while an observer subscribes, so 0 without one.
    #[serde(default)]
    pub log_messages: u64,
}

/// Timing of a realtime control loop.
///
/// A step's *lateness* is how long after its deadline `epoch + k·dt` it started; its
/// *period error* is |(start_k − start_{k−1}) − dt|. A step is a *missed deadline* when it
/// starts more than one period late. Steps are never skipped: after a stall the loop runs
/// the late steps back to back until it is on time again, so `t = k·dt` stays exact.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopStats {
    /// Whether the loop thread got SCHED_FIFO.
    pub realtime_priority: bool,
    /// Period error, µs.
    pub period_error_us: Quantiles,
    /// Lateness, µs.
    pub lateness_us: Quantiles,
    /// Steps started more than one period late.
    pub missed_deadlines: u64,
    /// Times (s) of the first missed deadlines (at most 32).
    pub missed_at_s: Vec<f64>,
    /// Runs of consecutive missed deadlines: one stall of the machine makes one episode
    /// however many late steps it takes to catch up.
    pub missed_episodes: u64,
    /// Host stalls: each run of consecutive missed deadlines is one stall, as long as its
    /// peak lateness (the time the loop did not run: a vCPU preempted, a process stopped).
    #[serde(default)]
    pub stalls: Stalls,
    /// Time spent in one step (receive, control, integrate, publish), µs.
    pub step_us: Quantiles,
    /// Lateness of the last step run, µs: how far t has drifted behind the wall clock
    /// by the end (the loop never skips a step, so a drift would show here).
    #[serde(default)]
    pub final_lateness_us: f64,
    /// The part of `step_us` spent handing the step's sample to the publisher thread, µs.
    #[serde(default)]
    pub publish_us: Quantiles,
    /// The Zenoh put of each sample on the publisher thread, µs (off the loop).
    #[serde(default)]
    pub put_us: Quantiles,
}

/// A realtime loop's host stalls (runs of missed deadlines).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Stalls {
    /// How many.
    pub count: u64,
    /// The longest, ms.
    pub longest_ms: f64,
    /// All of them together, ms.
    pub total_ms: f64,
}

pub use teleop_common::safe::SafeStats;

/// The end-to-end delay of the samples sent from `from_s` to the next segment's start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct E2eSegment {
    /// Start, s since the epoch (the tick of a change of the incoming channel).
    pub from_s: f64,
    /// Arrival − sample time of the accepted samples sent in it, ms.
    pub delay_ms: Quantiles,
}

/// `<role>.json`: what one side saw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideReport {
    /// Master or slave.
    pub role: Role,
    /// The clock.
    pub clock: ClockKind,
    /// Run id.
    pub run_id: String,
    /// Start of the run, UNIX ns (lockstep: the emulator's start time, which only names
    /// the run).
    pub epoch_unix_ns: u64,
    /// Steps run.
    pub steps: u64,
    /// Steps the scenario asks for.
    #[serde(default)]
    pub steps_planned: u64,
    /// Stopped early by a signal or a stop message.
    #[serde(default)]
    pub interrupted: bool,
    /// First time the plant state was not finite.
    pub diverged_at_s: Option<f64>,
    /// Receive counters (`undecodable` and `non_finite` include codec rejections).
    #[serde(default)]
    pub rx: RxStats,
    /// Other drops.
    #[serde(default)]
    pub link: LinkStats,
    /// Realtime loop timing.
    #[serde(default)]
    pub loop_stats: Option<LoopStats>,
    /// The safe behaviour (both clocks).
    pub safe: Option<SafeStats>,
    /// Realtime: arrival time minus sample time of accepted remote samples, ms: the
    /// achieved one-way delay end to end (sender loop → emulator → this side).
    pub e2e_delay_ms: Option<Quantiles>,
    /// Realtime: the same, split at each change of the incoming channel (empty when it
    /// never changed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub e2e_segments: Vec<E2eSegment>,
    /// Wall time of the run (from start message to last step), s.
    #[serde(default)]
    pub wall_s: f64,
    /// Why the run ended before its last step other than a signal (a stop from the
    /// emulator, a stall, an error); `null` otherwise.
    #[serde(default)]
    pub ended_early: Option<String>,
    /// Participants whose presence vanished during the run.
    #[serde(default)]
    pub lost: Vec<Departure>,
    /// Log rows dropped because the disk did not keep up (a realtime loop never waits).
    #[serde(default)]
    pub log_rows_lost: u64,
    /// Lockstep: where this process's time went.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lockstep_time: Option<LockstepTime>,
    /// Realtime: this side's clock against the emulator's ([`crate::clocksync`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock_offset: Option<crate::clocksync::ClockOffset>,
    /// The scenario's fingerprint (16 hex digits), the same in every process of a run.
    #[serde(default)]
    pub fingerprint: String,
    /// This side was played by a foreign process (`teleop up --external`, the Python
    /// client library), which wrote this report itself (docs/external.md).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub external: bool,
    /// A foreign side's own loop timing, as it reports it (realtime).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<ExternalTiming>,
}

/// A foreign side's loop timing, from its own report.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ExternalTiming {
    /// Intervals between its steps' starts, ms.
    pub period_ms: Quantiles,
    /// Steps that started more than one period after their deadline.
    #[serde(default)]
    pub late_steps: u64,
    /// The largest lateness, ms.
    #[serde(default)]
    pub max_lateness_ms: f64,
}

/// Realtime: one side's samples as the emulator received them (every side, ours and
/// foreign ones): the intervals between the arrivals of consecutive accepted samples and
/// the sequence numbers that never arrived.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ArrivalStats {
    /// Samples accepted.
    pub samples: u64,
    /// Interval between consecutive accepted arrivals, ms.
    pub period_ms: Quantiles,
    /// Root mean square of (interval − dt), ms: the period jitter the emulator sees.
    pub jitter_ms: f64,
    /// Jumps in the accepted sequence numbers (a sample lost, rejected or overtaken).
    pub gaps: u64,
    /// Sequence numbers skipped by those jumps.
    pub missing: u64,
    /// The longest interval without an accepted sample, ms.
    pub longest_silence_ms: f64,
}

/// Per-direction timing of the emulator's releases.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ReleaseStats {
    /// Whether the release thread got SCHED_FIFO.
    pub realtime_priority: bool,
    /// Actual release minus scheduled delivery time, µs (realtime).
    pub lateness_us: Quantiles,
    /// Realtime: samples put on the receiving side's inbox key (the channel's deliveries
    /// that left the emulator).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub released: Option<u64>,
    /// Realtime: of `released`, those put while the receiving side's subscription was
    /// known to this session (matched); the rest went into a link with nobody behind it
    /// (a router gone, a side gone). Lockstep resends every step order until it is taken.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matched: Option<u64>,
    /// Realtime: releases of several consecutive samples due at once (after a stall of the
    /// emulator) sent as one `States` batch.
    #[serde(default)]
    pub batches: u64,
}

/// `channel.json`: what the emulator saw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EmulatorReport {
    /// The clock.
    pub clock: ClockKind,
    /// Run id.
    pub run_id: String,
    /// Start of the run, UNIX ns (lockstep: the emulator's start time, which only names
    /// the run).
    pub epoch_unix_ns: u64,
    /// This emulator joined a run already going (realtime restart) at this time, s.
    pub resumed_at_s: Option<f64>,
    /// Lockstep ticks driven.
    pub ticks: u64,
    /// Stopped early.
    pub interrupted: bool,
    /// Master → slave.
    pub channel_to_slave: ChannelStats,
    /// Slave → master.
    pub channel_to_master: ChannelStats,
    /// Master → slave release timing.
    pub release_to_slave: ReleaseStats,
    /// Slave → master release timing.
    pub release_to_master: ReleaseStats,
    /// What came in from the master.
    pub rx_from_master: RxStats,
    /// What came in from the slave.
    pub rx_from_slave: RxStats,
    /// Other drops.
    pub link: LinkStats,
    /// Sides whose presence vanished during the run.
    #[serde(default)]
    pub lost: Vec<Departure>,
    /// Every change of the channel applied during the run (the scenario's schedule and
    /// live changes), in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<teleop_common::channel::schedule::Applied>,
    /// Live changes refused (the query's text and why).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub live_refused: Vec<String>,
    /// Lockstep: how far ahead the sides were issued.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lookahead: Option<teleop_common::lookahead::LookaheadStats>,
    /// Lockstep: where this process's time went.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lockstep_time: Option<LockstepTime>,
    /// The scenario's fingerprint (16 hex digits), the same in every process of a run.
    #[serde(default)]
    pub fingerprint: String,
    /// The sides played by foreign processes (`--external`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub external: Vec<Role>,
    /// Realtime: the master's samples as they arrived here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arrivals_from_master: Option<ArrivalStats>,
    /// Realtime: the slave's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arrivals_from_slave: Option<ArrivalStats>,
}

/// Lockstep: where one process's time went in its run loop, s, by its own clock, and the
/// messages it exchanged. The parts add up to the loop's time but for bookkeeping.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LockstepTime {
    /// A side: running its steps (control, integration, handing rows to the log writer).
    /// The emulator: the channel (pushing samples, taking each tick's deliveries).
    pub work_s: f64,
    /// Decoding and checking the messages received.
    pub decode_s: f64,
    /// Packing and encoding the messages sent.
    pub encode_s: f64,
    /// Zenoh puts.
    pub put_s: f64,
    /// Waiting for the next message (spinning, then blocking).
    pub wait_s: f64,
    /// Messages received.
    pub messages_in: u64,
    /// Messages sent.
    pub messages_out: u64,
}

impl LockstepTime {
    /// Adds the time since `t0` to `part` and returns now (for the next part).
    pub fn lap(part: &mut f64, t0: std::time::Instant) -> std::time::Instant {
        let now = std::time::Instant::now();
        *part += now.duration_since(t0).as_secs_f64();
        now
    }
}

/// One direction's delays, side by side.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DirectionDelay {
    /// The scenario's `delay_ms` at the start, ms (a trace replaces it: see `configured`).
    pub configured_ms: f64,
    /// The direction's settings at the start, in words (`500 ms`, `trace x.csv`, ...).
    #[serde(default)]
    pub configured: String,
    /// Scheduled delay in the emulator (delivery − arrival at the emulator), ms: the
    /// impairment model's achieved delay, as `teleop sim` reports it.
    pub emulator_ms: Quantiles,
    /// Realtime: sample time to arrival at the receiving side, ms.
    pub end_to_end_ms: Option<Quantiles>,
    /// The same between changes of the channel, by send time (empty when nothing
    /// changed): the emulator's from its model, end to end from the receiving side.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub segments: Vec<DelaySegment>,
}

/// A direction's delays from `from_s` to the next change.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DelaySegment {
    /// Start, s.
    pub from_s: f64,
    /// The impairment model's achieved delay, ms.
    pub emulator_ms: Quantiles,
    /// Realtime: end to end, ms (the receiving side's segment starting at the same tick).
    pub end_to_end_ms: Option<Quantiles>,
}

/// `summary.json` of a distributed run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// The same fields as `teleop sim`'s summary.
    #[serde(flatten)]
    pub summary: Summary,
    /// The clock.
    pub clock: ClockKind,
    /// Run id.
    pub run_id: String,
    /// Master → slave delays.
    pub delay_to_slave: DirectionDelay,
    /// Slave → master delays.
    pub delay_to_master: DirectionDelay,
    /// Master's report.
    pub master: SideReport,
    /// Slave's report.
    pub slave: SideReport,
    /// Emulator's report.
    pub emulator: EmulatorReport,
    /// Realtime: every sample the master sent, accounted for on its hop to the emulator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hop_from_master: Option<HopAccount>,
    /// Realtime: the same for the slave.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hop_from_slave: Option<HopAccount>,
    /// Realtime: what shaped the run besides the channel model (host stalls, samples
    /// dropped, lost or late before the channel saw them, episodes ridden out), in words;
    /// empty when nothing did. A run can be complete and have caveats.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub caveats: Vec<String>,
}

/// The scenario's fingerprint as the reports write it (16 hex digits).
pub fn fingerprint_hex(scn: &Scenario) -> String {
    format!("{:016x}", teleop_common::codec::fingerprint(&scn.to_toml()))
}

/// Writes `value` as pretty JSON.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), ShellError> {
    let json = serde_json::to_vec_pretty(value)
        .map_err(|e| ShellError::Report(format!("{}: {e}", path.display())))?;
    crate::rundir::write_atomic(path, &json).map_err(|source| ShellError::Io {
        path: path.into(),
        source,
    })
}

pub(crate) fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, ShellError> {
    let text = std::fs::read(path).map_err(|source| ShellError::Io {
        path: path.into(),
        source,
    })?;
    serde_json::from_slice(&text)
        .map_err(|e| ShellError::Report(format!("{}: {e}", path.display())))
}

pub use crate::rundir::{csv_name, json_name, CHANNEL_JSON as EMULATOR_JSON};

/// A participant whose liveliness token vanished during the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Departure {
    /// `master`, `slave` or `emulator`.
    pub who: Participant,
    /// When, s since the run's epoch (negative: before it).
    pub at_s: f64,
    /// When its token was seen again, s since the epoch (`null`: not by the end). A
    /// departure that came back is an episode the run rode out (a router restart, a
    /// reconnection), not a loss.
    #[serde(default)]
    pub back_at_s: Option<f64>,
}

/// Turns the departures a process saw into report entries.
pub fn departures(seen: &[crate::session::Absence], epoch_unix_ns: u64) -> Vec<Departure> {
    let s = |t: u64| (t as f64 - epoch_unix_ns as f64) / 1e9;
    seen.iter()
        .map(|a| Departure {
            who: a.who,
            at_s: s(a.left_unix_ns),
            back_at_s: a.back_unix_ns.map(s),
        })
        .collect()
}
