//! How a process publishes: the QoS of each of its publishers (lockstep's blocking ones,
//! realtime's that never block, the sides' batched samples, the observers' lower priority),
//! puts from synchronous threads, and whether a remote subscriber matches. Re-exported by
//! [`crate::session`].

use crate::session::zerr;
use crate::ShellError;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use teleop_common::codec::ClockKind;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Session, Wait};

/// How a publisher behaves under congestion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Lockstep: every message matters; the sender waits rather than lose one.
    Reliable,
    /// Realtime: a control loop must never block on the network; drop instead.
    NeverBlock,
}

/// Declares an express (unbatched) publisher on `key`.
pub async fn publisher(
    session: &Session,
    key: String,
    delivery: Delivery,
) -> Result<Publisher<'static>, ShellError> {
    declare(session, key, delivery, Priority::RealTime, true).await
}

/// Declares a side's publisher of its samples to the emulator. Lockstep: express and
/// blocking, as every lockstep message. Realtime: batched (not express) and never blocking:
/// the delay runs from each sample's own time stamp, so the hop's batching (Zenoh waits at
/// most `transport.link.tx.batching.time_limit`, 1 ms, to fill a batch) costs nothing a
/// delay of more than a millisecond does not cover, and the transmission queue's 16
/// batches then hold thousands of samples instead of 16: a transmission task starved by
/// the host no longer drops samples, and a node that forwards them on (the emulator after
/// a stall of its own, a router) passes a pile-up to observers in a few batches, not as
/// that many messages. A slow or stopped observer still costs the run nothing (its copies
/// are dropped, not waited for).
pub async fn state_publisher(
    session: &Session,
    key: String,
    clock: ClockKind,
) -> Result<Publisher<'static>, ShellError> {
    match clock {
        ClockKind::Sim => publisher(session, key, Delivery::Reliable).await,
        ClockKind::Realtime => {
            declare(
                session,
                key,
                Delivery::NeverBlock,
                Priority::RealTime,
                false,
            )
            .await
        }
    }
}

/// Declares a publisher for observers (log rows, channel counters), yielding to the run's
/// own traffic (lower priority). Realtime ([`Delivery::NeverBlock`]) drops rather than
/// block; lockstep waits for room, so a recording of a lockstep run is whole (the rows are
/// sent from the log writer's thread, which only the row queue ties to the loop). Express,
/// so a process's last message is on the wire before it exits.
pub async fn observer_publisher(
    session: &Session,
    key: String,
    delivery: Delivery,
) -> Result<Publisher<'static>, ShellError> {
    declare(session, key, delivery, Priority::DataLow, true).await
}

/// A publisher: `delivery` says whether it blocks or drops when the link is full,
/// `express` whether each message leaves at once or may share a batch.
async fn declare(
    session: &Session,
    key: String,
    delivery: Delivery,
    priority: Priority,
    express: bool,
) -> Result<Publisher<'static>, ShellError> {
    let cc = match delivery {
        Delivery::Reliable => CongestionControl::Block,
        Delivery::NeverBlock => CongestionControl::Drop,
    };
    session
        .declare_publisher(key)
        .congestion_control(cc)
        .priority(priority)
        .express(express)
        .await
        .map_err(zerr("declaring a publisher"))
}

/// Publishes bytes from a synchronous thread.
pub fn put(p: &Publisher<'static>, bytes: Vec<u8>) -> Result<(), ShellError> {
    p.put(bytes).wait().map_err(zerr("publishing"))
}

/// Whether some remote subscriber matches `p`.
pub fn matches(p: &Publisher<'static>) -> bool {
    p.matching_status()
        .wait()
        .map(|m| m.matching())
        .unwrap_or(false)
}

/// A flag that follows whether some remote subscriber matches `p` (Zenoh's matching
/// callback sets it), for loops that must not query the routing tables per message.
pub async fn matching_flag(
    p: &Publisher<'static>,
) -> Result<Arc<std::sync::atomic::AtomicBool>, ShellError> {
    let flag = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let f = flag.clone();
    p.matching_listener()
        .callback(move |m| f.store(m.matching(), Ordering::Relaxed))
        .background()
        .await
        .map_err(zerr("declaring a matching listener"))?;
    // A subscriber known before the listener existed.
    flag.fetch_or(matches(p), Ordering::Relaxed);
    Ok(flag)
}
