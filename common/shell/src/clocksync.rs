//! How far a side's clock is from the emulator's, measured NTP-style over Zenoh queries.
//!
//! In real time every process reads `t` from its own host's clock against the run's epoch,
//! so an offset between two hosts' clocks shifts every delay measured end to end. Each side
//! measures its offset to the emulator: it sends a query on `teleop/<run>/clock` whose
//! payload is its send time t1 (8 bytes, little-endian UNIX ns); the emulator answers with
//! t1, its receive time t2 and its reply time t3 (24 bytes); the side notes the arrival t4.
//!
//! - offset (side − emulator) = ((t1 − t2) + (t4 − t3)) / 2;
//! - round trip = (t4 − t1) − (t3 − t2); the true offset lies within ± round trip / 2 of
//!   the estimate (the uncertainty), whatever the asymmetry of the two paths.
//!
//! Of a burst of exchanges, the one with the smallest round trip is kept (its bound is the
//! tightest). A burst of [`START_EXCHANGES`] at start, then one of [`PERIODIC_EXCHANGES`]
//! every [`PERIOD`] while the run goes on, on the runtime's threads (never the loop's).

use crate::clock::WallClock;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use zenoh::Session;

/// Bytes of a query's payload (t1).
pub const REQUEST_LEN: usize = 8;
/// Bytes of a reply (t1, t2, t3).
pub const REPLY_LEN: usize = 24;
/// Exchanges of the first burst.
pub const START_EXCHANGES: usize = 16;
/// Exchanges of each later burst.
pub const PERIODIC_EXCHANGES: usize = 4;
/// Time between later bursts.
pub const PERIOD: Duration = Duration::from_secs(1);
/// How long one exchange may take.
const EXCHANGE_TIMEOUT: Duration = Duration::from_millis(500);

/// The emulator's answer to the query payload `request`, read at `now_unix_ns` (t2 = t3:
/// the reply is made in the query's callback). `None` for a payload of the wrong size.
pub fn answer(request: &[u8], now_unix_ns: u64) -> Option<[u8; REPLY_LEN]> {
    let t1: [u8; REQUEST_LEN] = request.try_into().ok()?;
    let mut out = [0u8; REPLY_LEN];
    out[..8].copy_from_slice(&t1);
    out[8..16].copy_from_slice(&now_unix_ns.to_le_bytes());
    out[16..].copy_from_slice(&now_unix_ns.to_le_bytes());
    Some(out)
}

/// One exchange's four timestamps, UNIX ns (t1, t4 the side's clock; t2, t3 the emulator's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exchange {
    /// Query sent (side).
    pub t1: u64,
    /// Query received (emulator).
    pub t2: u64,
    /// Reply sent (emulator).
    pub t3: u64,
    /// Reply received (side).
    pub t4: u64,
}

impl Exchange {
    /// Decodes a reply to the query sent at `t1`, received at `t4`. `None`: the wrong size,
    /// or the reply of another query.
    pub fn from_reply(reply: &[u8], t1: u64, t4: u64) -> Option<Self> {
        let b: [u8; REPLY_LEN] = reply.try_into().ok()?;
        let word = |i: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&b[i * 8..i * 8 + 8]);
            u64::from_le_bytes(w)
        };
        (word(0) == t1 && t4 >= t1).then(|| Self {
            t1,
            t2: word(1),
            t3: word(2),
            t4,
        })
    }

    /// Side clock minus emulator clock, ns.
    pub fn offset_ns(&self) -> f64 {
        ((self.t1 as f64 - self.t2 as f64) + (self.t4 as f64 - self.t3 as f64)) / 2.0
    }

    /// Time on the wire both ways, ns (the emulator's own time taken out).
    pub fn round_trip_ns(&self) -> f64 {
        ((self.t4 - self.t1) as f64 - (self.t3 as f64 - self.t2 as f64)).max(0.0)
    }
}

/// The estimate of one burst: its minimum-round-trip exchange.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Time of the estimate since the side started measuring, s.
    pub at_s: f64,
    /// This side's clock minus the emulator's, ms (positive: the side's clock is ahead).
    pub offset_ms: f64,
    /// The true offset lies within ± this of `offset_ms`, ms (half the round trip).
    pub uncertainty_ms: f64,
    /// The round trip of the exchange kept, ms.
    pub round_trip_ms: f64,
    /// Exchanges of the burst that were answered.
    pub exchanges: u32,
}

impl Estimate {
    /// The best of `exchanges` (smallest round trip); `None` if there is none.
    pub fn best_of(exchanges: &[Exchange], at_s: f64) -> Option<Self> {
        let best = exchanges
            .iter()
            .min_by(|a, b| a.round_trip_ns().total_cmp(&b.round_trip_ns()))?;
        Some(Self {
            at_s,
            offset_ms: best.offset_ns() / 1e6,
            uncertainty_ms: best.round_trip_ns() / 2e6,
            round_trip_ms: best.round_trip_ns() / 1e6,
            exchanges: u32::try_from(exchanges.len()).unwrap_or(u32::MAX),
        })
    }

    /// Whether the offset is outside `tolerance_ms` even at the near end of its uncertainty.
    pub fn exceeds(&self, tolerance_ms: f64) -> bool {
        self.offset_ms.abs() - self.uncertainty_ms > tolerance_ms
    }
}

/// `clock_offset` in a side's report: what it measured of its clock against the
/// emulator's (realtime only; lockstep uses no clock).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ClockOffset {
    /// The tolerance (`--max-clock-offset-ms`), ms.
    pub tolerance_ms: f64,
    /// The first estimate (before the run's first step when the emulator answered in time).
    pub start: Option<Estimate>,
    /// The last estimate.
    pub last: Option<Estimate>,
    /// Estimates made (the first included).
    pub estimates: u64,
    /// Smallest and largest offset of all estimates, ms.
    pub offset_min_ms: Option<f64>,
    /// See `offset_min_ms`.
    pub offset_max_ms: Option<f64>,
    /// Largest uncertainty of all estimates, ms.
    pub uncertainty_max_ms: Option<f64>,
    /// Exchanges sent after the first answer that got no valid answer in time.
    pub failed: u64,
    /// Some estimate exceeded the tolerance (see [`Estimate::exceeds`]).
    pub exceeded: bool,
}

impl ClockOffset {
    fn add(&mut self, e: Estimate) {
        self.start.get_or_insert(e);
        self.last = Some(e);
        self.estimates += 1;
        let min = |a: Option<f64>, v: f64| Some(a.map_or(v, |a| a.min(v)));
        let max = |a: Option<f64>, v: f64| Some(a.map_or(v, |a| a.max(v)));
        self.offset_min_ms = min(self.offset_min_ms, e.offset_ms);
        self.offset_max_ms = max(self.offset_max_ms, e.offset_ms);
        self.uncertainty_max_ms = max(self.uncertainty_max_ms, e.uncertainty_ms);
        self.exceeded |= e.exceeds(self.tolerance_ms);
    }
}

/// One exchange over `key`; `None` when nothing valid came back in time.
pub async fn exchange(session: &Session, key: &str, clock: &WallClock) -> Option<Exchange> {
    let t1 = clock.now_unix_ns();
    let replies = session
        .get(key)
        .payload(t1.to_le_bytes().to_vec())
        .timeout(EXCHANGE_TIMEOUT)
        .await
        .ok()?;
    while let Ok(reply) = replies.recv_async().await {
        let t4 = clock.now_unix_ns();
        if let Ok(sample) = reply.result() {
            if let Some(x) = Exchange::from_reply(&sample.payload().to_bytes(), t1, t4) {
                return Some(x);
            }
        }
    }
    None
}

/// The side's running measurement: the first burst, then one every [`PERIOD`] until
/// dropped.
#[derive(Debug)]
pub struct Monitor {
    state: Arc<Mutex<ClockOffset>>,
    first: tokio::sync::watch::Receiver<Option<Estimate>>,
    task: tokio::task::JoinHandle<()>,
}

impl Monitor {
    /// Starts measuring against the emulator's queryable `key` (on the current runtime).
    /// `who` names the side in the warnings; `clock` is the side's.
    pub fn start(
        session: Session,
        key: String,
        tolerance_ms: f64,
        who: &'static str,
        clock: WallClock,
    ) -> Self {
        let state = Arc::new(Mutex::new(ClockOffset {
            tolerance_ms,
            ..ClockOffset::default()
        }));
        let (tx, first) = tokio::sync::watch::channel(None);
        let shared = state.clone();
        let task = tokio::spawn(async move {
            let t0 = std::time::Instant::now();
            let mut warned = false;
            let mut answered = false;
            loop {
                let n = if answered {
                    PERIODIC_EXCHANGES
                } else {
                    START_EXCHANGES
                };
                let mut got = Vec::with_capacity(n);
                let mut failed = 0;
                for _ in 0..n {
                    match exchange(&session, &key, &clock).await {
                        Some(x) => got.push(x),
                        // No emulator yet: try again later, not 16 times at once.
                        None if !answered => break,
                        None => failed += 1,
                    }
                }
                let estimate = Estimate::best_of(&got, t0.elapsed().as_secs_f64());
                if let Ok(mut s) = shared.lock() {
                    if answered {
                        s.failed += failed;
                    }
                    if let Some(e) = estimate {
                        s.add(e);
                    }
                }
                match estimate {
                    Some(e) => {
                        if !answered {
                            tracing::info!(
                                offset_ms = e.offset_ms,
                                uncertainty_ms = e.uncertainty_ms,
                                "clock offset to the emulator"
                            );
                            let _ = tx.send(Some(e));
                        }
                        answered = true;
                        if e.exceeds(tolerance_ms) && !warned {
                            warned = true;
                            tracing::warn!(
                                "{who}'s clock is {:+.3} ms (± {:.3} ms) from the emulator's, beyond --max-clock-offset-ms {tolerance_ms}: every end-to-end delay is shifted by it; synchronise the hosts' clocks (chrony, PTP)",
                                e.offset_ms,
                                e.uncertainty_ms
                            );
                        }
                        tokio::time::sleep(PERIOD).await;
                    }
                    // Not there yet (or not answering): try again soon.
                    None => tokio::time::sleep(Duration::from_millis(100)).await,
                }
            }
        });
        Self { state, first, task }
    }

    /// Waits up to `limit` for the first estimate.
    pub async fn first(&mut self, limit: Duration) -> Option<Estimate> {
        let r = tokio::time::timeout(limit, self.first.wait_for(|e| e.is_some())).await;
        match r {
            Ok(Ok(e)) => *e,
            _ => None,
        }
    }

    /// What was measured so far.
    pub fn report(&self) -> ClockOffset {
        self.state.lock().map(|s| s.clone()).unwrap_or_default()
    }
}

impl Drop for Monitor {
    fn drop(&mut self) {
        self.task.abort();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x(t1: u64, offset: i64, out: u64, back: u64) -> Exchange {
        // The emulator's clock is the side's minus `offset`.
        let t2 = (t1 + out) as i64 - offset;
        Exchange {
            t1,
            t2: t2 as u64,
            t3: t2 as u64 + 10,
            t4: t1 + out + 10 + back,
        }
    }

    #[test]
    fn a_symmetric_exchange_gives_the_offset_exactly() {
        for offset in [0, 2_000_000, -20_000_000, 20_000_000] {
            let e = x(1_000_000_000_000, offset, 50_000, 50_000);
            assert_eq!(e.offset_ns(), offset as f64);
            assert_eq!(e.round_trip_ns(), 100_000.0);
        }
    }

    #[test]
    fn the_uncertainty_bounds_any_asymmetry() {
        // All the way out one way, nothing back: the estimate is off by half the round trip.
        let e = x(1_000_000_000_000, 2_000_000, 200_000, 0);
        let est = Estimate::best_of(&[e], 0.0).expect("an estimate");
        assert!((est.offset_ms - 2.0).abs() <= est.uncertainty_ms + 1e-12);
        assert!((est.uncertainty_ms - 0.1).abs() < 1e-12);
    }

    #[test]
    fn the_smallest_round_trip_is_kept() {
        let a = x(1_000_000_000_000, 5_000_000, 3_000_000, 100_000);
        let b = x(1_000_000_100_000, 5_000_000, 40_000, 40_000);
        let est = Estimate::best_of(&[a, b], 1.0).expect("an estimate");
        assert!((est.offset_ms - 5.0).abs() < 1e-9);
        assert!((est.round_trip_ms - 0.08).abs() < 1e-9);
        assert_eq!(est.exchanges, 2);
        assert!(Estimate::best_of(&[], 0.0).is_none());
    }

    #[test]
    fn replies_round_trip_and_bad_ones_are_refused() {
        let t1 = 123_456_789u64;
        let r = answer(&t1.to_le_bytes(), 200_000_000).expect("8 bytes");
        let e = Exchange::from_reply(&r, t1, 300_000_000).expect("valid");
        assert_eq!((e.t2, e.t3), (200_000_000, 200_000_000));
        assert!(answer(&[0u8; 7], 1).is_none());
        assert!(Exchange::from_reply(&r[..23], t1, 300_000_000).is_none());
        // The reply to another query (another t1).
        assert!(Exchange::from_reply(&r, t1 + 1, 300_000_000).is_none());
    }

    #[test]
    fn exceeding_counts_the_uncertainty_in_the_offsets_favour() {
        let e = |offset_ms, uncertainty_ms| Estimate {
            at_s: 0.0,
            offset_ms,
            uncertainty_ms,
            round_trip_ms: 2.0 * uncertainty_ms,
            exchanges: 1,
        };
        assert!(!e(1.05, 0.1).exceeds(1.0));
        assert!(e(-1.2, 0.1).exceeds(1.0));
        let mut c = ClockOffset {
            tolerance_ms: 1.0,
            ..ClockOffset::default()
        };
        c.add(e(0.2, 0.05));
        c.add(e(-0.4, 0.08));
        assert_eq!(c.start.map(|s| s.offset_ms), Some(0.2));
        assert_eq!(c.last.map(|s| s.offset_ms), Some(-0.4));
        assert_eq!((c.offset_min_ms, c.offset_max_ms), (Some(-0.4), Some(0.2)));
        assert_eq!(c.uncertainty_max_ms, Some(0.08));
        assert!(!c.exceeded);
        c.add(e(3.0, 0.1));
        assert!(c.exceeded);
    }
}
