//! The realtime receive path: decode and judge in the Zenoh callback, hand the loop only
//! what it needs through lock-free, preallocated structures.
//!
//! A flood of messages (valid-format stale samples at tens of thousands per second, say)
//! must not cost the 1 kHz loop anything. So the callback thread, not the loop, does all
//! per-message work: it decodes, applies the receive rule ([`Reception::judge`]) against
//! the run's epoch and the newest sequence number seen, counts every outcome in atomics,
//! and only a sample newer than every one before reaches an [`Inlet`]'s queue:
//!
//! - a side's inlet holds one sample and the newest wins (`force_push`): the loop takes at
//!   most one per tick, whatever arrived; a valid sample replaced before the loop took it
//!   is counted as `superseded`;
//! - the emulator's inlets are FIFOs (every valid sample enters the impairment model, as
//!   in `teleop sim`); since only samples newer than all before pass and a sample may not
//!   come from the future, their number is bounded by the run's steps, not by the
//!   traffic. A full FIFO drops and counts (`overflow`).
//!
//! Nothing here locks or allocates on the loop's side: [`ArrayQueue`] is lock-free and
//! preallocated, counters are atomics, and the wake-up is a futex (`Thread::unpark`).
//! Control messages are judged in their callback too ([`Control`]): a stop for this run
//! sets an atomic the loop reads each tick. Lockstep keeps its reliable, ordered queue
//! ([`crate::session::Events`]): every message matters there and the emulator paces it.

use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use teleop_common::admit::{self, RunIdentity, StartVerdict};
use teleop_common::codec::{self, Bound, ClockKind, Message, RunInfo, StopReason};
use teleop_common::msg::{Layout, StateSample};
use teleop_common::side::{Reception, RxStats};

/// A sample the callback admitted, with its arrival time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrival {
    /// The sample.
    pub sample: StateSample,
    /// Arrival, UNIX ns.
    pub at_unix_ns: u64,
}

/// Receive counters shared between a callback and a loop.
#[derive(Debug, Default)]
pub struct AtomicRx {
    accepted: AtomicU64,
    stale: AtomicU64,
    non_finite: AtomicU64,
    undecodable: AtomicU64,
    inconsistent: AtomicU64,
    from_the_future: AtomicU64,
    superseded: AtomicU64,
    wrong_layout: AtomicU64,
    /// Valid messages of another kind than a state sample.
    pub wrong_kind: AtomicU64,
    /// Samples that arrived before the run's epoch was known.
    pub before_start: AtomicU64,
    /// Admitted samples dropped because the FIFO was full.
    pub overflow: AtomicU64,
}

fn inc(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

impl AtomicRx {
    /// Counts one reception.
    pub fn count(&self, r: Reception) {
        inc(match r {
            Reception::Accepted => &self.accepted,
            Reception::Stale => &self.stale,
            Reception::NonFinite => &self.non_finite,
            Reception::Inconsistent => &self.inconsistent,
            Reception::FromTheFuture => &self.from_the_future,
            Reception::WrongLayout => &self.wrong_layout,
        });
    }

    /// Counts a message the codec rejected.
    pub fn count_rejection(&self, e: &codec::CodecError) {
        inc(if e.is_non_finite() {
            &self.non_finite
        } else {
            &self.undecodable
        });
        tracing::trace!(error = %e, "dropped a message");
    }

    /// The counters now.
    pub fn snapshot(&self) -> RxStats {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        RxStats {
            accepted: g(&self.accepted),
            stale: g(&self.stale),
            non_finite: g(&self.non_finite),
            undecodable: g(&self.undecodable),
            inconsistent: g(&self.inconsistent),
            from_the_future: g(&self.from_the_future),
            superseded: g(&self.superseded),
            after_end: 0,
            wrong_layout: g(&self.wrong_layout),
        }
    }
}

/// The counters of a receiver whose samples passed an inlet: `loop_rx` is what its loop
/// counted (`accepted`: samples that became the remote sample), the rest comes from the
/// callback's judgement.
pub fn combine(loop_rx: RxStats, inlet: &AtomicRx) -> RxStats {
    let i = inlet.snapshot();
    RxStats {
        accepted: loop_rx.accepted,
        stale: loop_rx.stale + i.stale,
        non_finite: loop_rx.non_finite + i.non_finite,
        undecodable: loop_rx.undecodable + i.undecodable,
        inconsistent: loop_rx.inconsistent + i.inconsistent,
        from_the_future: loop_rx.from_the_future + i.from_the_future,
        superseded: loop_rx.superseded + i.superseded,
        after_end: loop_rx.after_end,
        wrong_layout: loop_rx.wrong_layout + i.wrong_layout,
    }
}

/// How an inlet hands samples on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handover {
    /// One slot, the newest wins (a side's control loop).
    Newest,
    /// A FIFO of this many samples (the emulator: every sample enters the channel model).
    Fifo(usize),
}

/// The admitted samples of one source, and the counters of everything it sent.
#[derive(Debug)]
pub struct Inlet {
    dt_s: f64,
    layout: Layout,
    joints: usize,
    /// The run's epoch, UNIX ns; 0 until known.
    epoch: AtomicU64,
    /// 1 + the newest sequence number admitted; 0: none yet.
    newest: AtomicU64,
    queue: ArrayQueue<Arrival>,
    handover: Handover,
    /// Counters.
    pub rx: AtomicRx,
    wake: OnceLock<std::thread::Thread>,
    /// The emulator's bounds for the safe rule ([`Bound`]), newest kept when full.
    bounds: ArrayQueue<Bound>,
    /// Bounds dropped from a full queue.
    pub bounds_dropped: AtomicU64,
}

/// Bounds a side's inlet holds between two ticks.
const BOUNDS_KEPT: usize = 16;

impl Inlet {
    /// An inlet for a run with step `dt_s` whose samples are of `layout` and have
    /// `joints` joints.
    pub fn new(dt_s: f64, layout: Layout, joints: usize, handover: Handover) -> Self {
        let cap = match handover {
            Handover::Newest => 1,
            Handover::Fifo(n) => n.max(1),
        };
        Self {
            dt_s,
            layout,
            joints,
            epoch: AtomicU64::new(0),
            newest: AtomicU64::new(0),
            queue: ArrayQueue::new(cap),
            handover,
            rx: AtomicRx::default(),
            wake: OnceLock::new(),
            bounds: ArrayQueue::new(BOUNDS_KEPT),
            bounds_dropped: AtomicU64::new(0),
        }
    }

    /// Sets the run's epoch (the first call wins; later ones are ignored).
    pub fn set_epoch(&self, epoch_unix_ns: u64) {
        let _ = self.epoch.compare_exchange(
            0,
            epoch_unix_ns.max(1),
            Ordering::AcqRel,
            Ordering::Acquire,
        );
    }

    /// The epoch, if known.
    pub fn epoch(&self) -> Option<u64> {
        match self.epoch.load(Ordering::Acquire) {
            0 => None,
            e => Some(e),
        }
    }

    /// Unparks `thread` after every admitted sample (the emulator sleeps until one comes).
    pub fn wake(&self, thread: std::thread::Thread) {
        let _ = self.wake.set(thread);
    }

    /// Called by the network callback with a message's bytes and its arrival time. A
    /// realtime `States` batch (a side's catch-up after a stall, the emulator's releases
    /// after its own, `orders` = 0) is taken sample by sample: each judged as a `State`
    /// arriving now, in order (a side's inlet then keeps the newest).
    pub fn offer(&self, bytes: &[u8], at_unix_ns: u64) {
        let s = match codec::decode(bytes) {
            Ok(Message::State(s)) => s,
            Ok(Message::States(b)) => {
                for s in b.samples {
                    self.admit(s, at_unix_ns);
                }
                return;
            }
            Ok(Message::Bound(b)) if self.handover == Handover::Newest => {
                if self.bounds.force_push(b).is_some() {
                    inc(&self.bounds_dropped);
                }
                return;
            }
            Ok(_) => return inc(&self.rx.wrong_kind),
            Err(e) => return self.rx.count_rejection(&e),
        };
        self.admit(s, at_unix_ns);
    }

    /// Judges one sample that arrived at `at_unix_ns` and hands it on if admitted.
    fn admit(&self, s: StateSample, at_unix_ns: u64) {
        // What the sample is does not depend on when it came: another controller's layout
        // is counted as such even before the run's epoch is known.
        if s.port.layout() != self.layout || s.joints() != self.joints {
            return self.rx.count(Reception::WrongLayout);
        }
        let Some(epoch) = self.epoch() else {
            return inc(&self.rx.before_start);
        };
        let now_s = at_unix_ns.saturating_sub(epoch) as f64 / 1e9;
        let newest = self.newest.load(Ordering::Acquire).checked_sub(1);
        let verdict = Reception::judge(&s, self.layout, self.joints, self.dt_s, now_s, newest);
        if verdict != Reception::Accepted {
            return self.rx.count(verdict);
        }
        // Two callbacks racing: only the one that raises the mark hands its sample on.
        let mark = s.seq.saturating_add(1);
        if self.newest.fetch_max(mark, Ordering::AcqRel) >= mark {
            return self.rx.count(Reception::Stale);
        }
        let a = Arrival {
            sample: s,
            at_unix_ns,
        };
        match self.handover {
            Handover::Newest => {
                if self.queue.force_push(a).is_some() {
                    inc(&self.rx.superseded);
                }
            }
            Handover::Fifo(_) => {
                if self.queue.push(a).is_err() {
                    return inc(&self.rx.overflow);
                }
            }
        }
        inc(&self.rx.accepted);
        if let Some(t) = self.wake.get() {
            t.unpark();
        }
    }

    /// Takes the oldest admitted sample (for [`Handover::Newest`]: the newest one).
    pub fn take(&self) -> Option<Arrival> {
        self.queue.pop()
    }

    /// Takes the oldest bound the emulator sent that the loop has not taken yet.
    pub fn take_bound(&self) -> Option<Bound> {
        self.bounds.pop()
    }
}

/// A side's control key, judged in its callback: the start (kept for the loop that waits
/// for it), a stop for this run (an atomic the loops read), everything else counted.
#[derive(Debug)]
pub struct Control {
    fingerprint: u64,
    clock: ClockKind,
    /// The data inlet whose epoch the start message sets (`None` in lockstep).
    inlet: Option<Arc<Inlet>>,
    /// The epoch of the accepted start, UNIX ns; 0: not started.
    epoch: AtomicU64,
    start: OnceLock<RunInfo>,
    /// The first start message for another run, to explain a start that never comes.
    foreign: OnceLock<RunInfo>,
    /// 0: no stop; else 1 + the reason's code.
    stop: AtomicU32,
    /// Control messages not for this run, or of a kind not expected.
    ignored: AtomicU64,
    /// Control messages the codec rejected.
    pub rx: AtomicRx,
}

impl Control {
    /// The control judge of a side running `fingerprint` with `clock`.
    pub fn new(fingerprint: u64, clock: ClockKind, inlet: Option<Arc<Inlet>>) -> Self {
        Self {
            fingerprint,
            clock,
            inlet,
            epoch: AtomicU64::new(0),
            start: OnceLock::new(),
            foreign: OnceLock::new(),
            stop: AtomicU32::new(0),
            ignored: AtomicU64::new(0),
            rx: AtomicRx::default(),
        }
    }

    /// What a stop must carry now.
    pub fn identity(&self) -> RunIdentity {
        RunIdentity {
            fingerprint: self.fingerprint,
            epoch_unix_ns: match self.epoch.load(Ordering::Acquire) {
                0 => None,
                e => Some(e),
            },
        }
    }

    /// Called by the network callback.
    pub fn offer(&self, bytes: &[u8]) {
        match codec::decode(bytes) {
            Ok(Message::RunInfo(i)) => {
                match admit::start_is_for(&i, self.fingerprint, self.clock) {
                    StartVerdict::Ours => {
                        if self.start.set(i).is_ok() {
                            self.epoch.store(i.epoch_unix_ns.max(1), Ordering::Release);
                            if let Some(inlet) = &self.inlet {
                                inlet.set_epoch(i.epoch_unix_ns);
                            }
                        } else if self.start.get().map(|s| s.epoch_unix_ns) != Some(i.epoch_unix_ns)
                        {
                            // Another emulator's start for the same scenario: not our run.
                            inc(&self.ignored);
                        }
                    }
                    StartVerdict::OtherScenario | StartVerdict::OtherClock => {
                        if self.foreign.set(i).is_ok() {
                            tracing::warn!(
                                fingerprint = format!("{:016x}", i.fingerprint),
                                clock = ?i.clock,
                                "ignored a start message for another run (scenario or clock differs)"
                            );
                        }
                        inc(&self.ignored);
                    }
                }
            }
            Ok(Message::Stop(s)) if admit::stop_is_for(&s, &self.identity()) => {
                let _ = self.stop.compare_exchange(
                    0,
                    u32::from(s.reason.to_u16()) + 1,
                    Ordering::AcqRel,
                    Ordering::Acquire,
                );
            }
            Ok(_) => inc(&self.ignored),
            Err(e) => self.rx.count_rejection(&e),
        }
    }

    /// The accepted start message, once it came.
    pub fn start(&self) -> Option<&RunInfo> {
        self.start.get()
    }

    /// The first start message for another run, if one came.
    pub fn foreign(&self) -> Option<&RunInfo> {
        self.foreign.get()
    }

    /// A stop for this run, once one came.
    pub fn stop(&self) -> Option<StopReason> {
        match self.stop.load(Ordering::Acquire) {
            0 => None,
            c => Some(StopReason::from_u16((c - 1) as u16)),
        }
    }

    /// Control messages ignored.
    pub fn ignored(&self) -> u64 {
        self.ignored.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;
    const EPOCH: u64 = 1_000_000_000_000;

    fn bytes(seq: u64) -> Vec<u8> {
        codec::encode_state(&StateSample::state(
            seq,
            seq as f64 * DT,
            [0.1; 2],
            [0.0; 2],
        ))
        .expect("two joints")
    }

    fn at(t_s: f64) -> u64 {
        EPOCH + (t_s * 1e9) as u64
    }

    #[test]
    fn the_newest_wins_and_a_flood_of_stale_samples_never_reaches_the_loop() {
        let inlet = Inlet::new(DT, Layout::State, 2, Handover::Newest);
        inlet.offer(&bytes(5), at(0.5));
        assert_eq!(inlet.rx.before_start.load(Ordering::Relaxed), 1);
        inlet.set_epoch(EPOCH);
        inlet.offer(&bytes(500), at(0.6));
        inlet.offer(&bytes(501), at(0.6));
        for _ in 0..10_000 {
            inlet.offer(&bytes(100), at(0.6));
        }
        inlet.offer(b"garbage", at(0.6));
        let a = inlet.take().expect("a sample");
        assert_eq!(a.sample.seq, 501);
        assert!(inlet.take().is_none());
        let rx = inlet.rx.snapshot();
        assert_eq!(
            (rx.accepted, rx.superseded, rx.stale, rx.undecodable),
            (2, 1, 10_000, 1)
        );
    }

    #[test]
    fn a_wrong_layout_is_counted_as_such_before_and_after_the_start() {
        let inlet = Inlet::new(DT, Layout::State, 2, Handover::Newest);
        let wave = |seq| {
            codec::encode_state(&StateSample {
                port: Layout::Wave.zero(2),
                ..StateSample::state(seq, seq as f64 * DT, [0.0; 2], [0.0; 2])
            })
            .expect("two joints")
        };
        inlet.offer(&wave(5), at(0.5));
        inlet.set_epoch(EPOCH);
        inlet.offer(&wave(6), at(0.5));
        assert!(inlet.take().is_none());
        let rx = inlet.rx.snapshot();
        assert_eq!((rx.wrong_layout, rx.accepted), (2, 0));
        assert_eq!(inlet.rx.before_start.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn a_realtime_batch_is_taken_sample_by_sample() {
        let batch = |first: u64, n: u64| {
            codec::encode_states(&codec::States {
                first,
                t_s: first as f64 * DT,
                layout: Layout::State,
                joints: 2,
                orders: 0,
                samples: (first..first + n)
                    .map(|k| StateSample::state(k, k as f64 * DT, [0.1; 2], [0.0; 2]))
                    .collect(),
            })
            .expect("a batch")
        };
        let inlet = Inlet::new(DT, Layout::State, 2, Handover::Fifo(1000));
        inlet.set_epoch(EPOCH);
        inlet.offer(&bytes(99), at(1.0));
        // 100..299 back to back after a stall, with one already taken (99) and one stale
        // copy of the batch's last sample after it.
        inlet.offer(&batch(98, 202), at(1.0));
        inlet.offer(&bytes(299), at(1.0));
        let seqs: Vec<u64> = std::iter::from_fn(|| inlet.take().map(|a| a.sample.seq)).collect();
        assert_eq!(seqs, (99..300).collect::<Vec<u64>>());
        let rx = inlet.rx.snapshot();
        assert_eq!((rx.accepted, rx.stale), (201, 3));
        // A side's inlet takes a batch (the emulator's releases after a stall of its own)
        // sample by sample too, and keeps the newest: the others are superseded.
        let side = Inlet::new(DT, Layout::State, 2, Handover::Newest);
        side.set_epoch(EPOCH);
        side.offer(&batch(100, 3), at(1.0));
        assert_eq!(side.take().map(|a| a.sample.seq), Some(102));
        assert!(side.take().is_none());
        let rx = side.rx.snapshot();
        assert_eq!((rx.accepted, rx.superseded), (3, 2));
        assert_eq!(side.rx.wrong_kind.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn a_fifo_keeps_every_admitted_sample_in_order_and_counts_overflow() {
        let inlet = Inlet::new(DT, Layout::State, 2, Handover::Fifo(2));
        inlet.set_epoch(EPOCH);
        for k in [10, 11, 11, 12] {
            inlet.offer(&bytes(k), at(1.0));
        }
        // From the future: seq 5000 at t = 1 s.
        inlet.offer(&bytes(5000), at(1.0));
        assert_eq!(inlet.take().map(|a| a.sample.seq), Some(10));
        assert_eq!(inlet.take().map(|a| a.sample.seq), Some(11));
        assert!(inlet.take().is_none());
        let rx = inlet.rx.snapshot();
        assert_eq!((rx.accepted, rx.stale, rx.from_the_future), (2, 1, 1));
        assert_eq!(inlet.rx.overflow.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn control_accepts_our_start_and_only_a_stop_for_this_run() {
        let inlet = Arc::new(Inlet::new(DT, Layout::State, 2, Handover::Newest));
        let c = Control::new(7, ClockKind::Realtime, Some(inlet.clone()));
        let info = RunInfo {
            seq: 0,
            t_s: 0.0,
            epoch_unix_ns: EPOCH,
            fingerprint: 7,
            steps: 10,
            dt_ns: 1_000_000,
            clock: ClockKind::Realtime,
        };
        c.offer(&codec::encode_run_info(&RunInfo {
            fingerprint: 8,
            ..info
        }));
        assert!(c.start().is_none());
        assert_eq!(c.foreign().map(|i| i.fingerprint), Some(8));
        c.offer(&codec::encode_run_info(&info));
        assert_eq!(c.start().map(|i| i.epoch_unix_ns), Some(EPOCH));
        assert_eq!(inlet.epoch(), Some(EPOCH));
        let stop = |epoch_unix_ns| {
            codec::encode_stop(&codec::Stop {
                seq: 0,
                t_s: 0.0,
                reason: StopReason::Interrupted,
                epoch_unix_ns,
                fingerprint: 7,
            })
        };
        c.offer(&stop(EPOCH + 1));
        assert_eq!(c.stop(), None);
        c.offer(&stop(EPOCH));
        assert_eq!(c.stop(), Some(StopReason::Interrupted));
        assert_eq!(c.ignored(), 2);
    }
}
