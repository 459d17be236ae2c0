//! Realtime: the way out for the loop's samples, [`Outbox`], a publisher thread fed through
//! a lock-free queue.

use crate::burst::{encode, runs};
use crate::session::put;
use crate::ShellError;
use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_common::msg::StateSample;
use teleop_common::stats::Hist;
use zenoh::pubsub::Publisher;

/// Realtime: samples the publisher thread may fall behind by (4.096 s at 1 kHz: longer than
/// any channel delay a sample could still be delivered within).
const OUTBOX: usize = 4096;

/// Realtime: the way out for the loop's samples. The Zenoh put runs on a thread of its own
/// (it took up to 78 ms now and then on the loop thread, measured); the loop hands each
/// sample over through a lock-free queue of [`OUTBOX`] samples and wakes the thread, which
/// sends what it finds: one sample as a `State`, several (the loop's catch-up after a host
/// stall, run back to back faster than one put each) as `States` batches of consecutive
/// samples (`orders` = 0), so a burst travels as one message. A publisher that falls
/// further behind than the queue loses the oldest (counted), never the loop's time.
pub(super) struct Outbox {
    slot: Arc<ArrayQueue<StateSample>>,
    done: Arc<AtomicBool>,
    pub(super) errors: Arc<AtomicU64>,
    /// Samples dropped from a full queue before the thread sent them (not sent).
    pub(super) superseded: u64,
    /// `States` batches sent and the samples in them (the rest went as `State`s).
    pub(super) batches: Arc<AtomicU64>,
    pub(super) batched: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<Hist>>,
}

impl Outbox {
    pub(super) fn start(publisher: Arc<Publisher<'static>>) -> Result<Self, ShellError> {
        let slot = Arc::new(ArrayQueue::<StateSample>::new(OUTBOX));
        let done = Arc::new(AtomicBool::new(false));
        let errors = Arc::new(AtomicU64::new(0));
        let (batches, batched) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
        let (q, d, e) = (slot.clone(), done.clone(), errors.clone());
        let (nb, ns) = (batches.clone(), batched.clone());
        let thread = std::thread::Builder::new()
            .name("publisher".into())
            .spawn(move || {
                let mut put_time = Hist::new();
                let mut burst: Vec<StateSample> = Vec::with_capacity(OUTBOX);
                loop {
                    while !q.is_empty() {
                        burst.clear();
                        while let Some(s) = q.pop() {
                            burst.push(s);
                        }
                        for part in runs(&burst) {
                            let t0 = Instant::now();
                            let sent = encode(part)
                                .map_err(|e| ShellError::Internal(e.to_string()))
                                .and_then(|b| put(&publisher, b));
                            if let Err(err) = sent {
                                if e.fetch_add(1, Ordering::Relaxed) == 0 {
                                    tracing::warn!(error = %err, "cannot publish (counted, not fatal)");
                                }
                            }
                            if part.len() > 1 {
                                nb.fetch_add(1, Ordering::Relaxed);
                                ns.fetch_add(part.len() as u64, Ordering::Relaxed);
                            }
                            put_time.record_ns(t0.elapsed().as_nanos() as u64);
                        }
                    }
                    if d.load(Ordering::Acquire) {
                        return put_time;
                    }
                    std::thread::park_timeout(Duration::from_millis(5));
                }
            })
            .map_err(|source| ShellError::Io {
                path: "publisher thread".into(),
                source,
            })?;
        Ok(Self {
            slot,
            done,
            errors,
            superseded: 0,
            batches,
            batched,
            thread: Some(thread),
        })
    }

    /// Hands `s` over (no lock, no allocation) and wakes the publisher.
    pub(super) fn send(&mut self, s: StateSample) {
        if self.slot.force_push(s).is_some() {
            self.superseded += 1;
        }
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
    }

    /// Sends what is left, stops the thread; returns the put times.
    pub(super) fn finish(mut self) -> Hist {
        self.done.store(true, Ordering::Release);
        match self.thread.take() {
            Some(t) => {
                t.thread().unpark();
                t.join().unwrap_or_else(|_| Hist::new())
            }
            None => Hist::new(),
        }
    }
}
