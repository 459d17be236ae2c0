//! The impairment pipeline of one direction: pure, seeded, in simulated time.
//!
//! Both the in-process simulator and the `teleop-channel-emulator` process drive an
//! [`Impairment`] per direction (`channel.to_slave`, `channel.to_master`). Nothing here
//! reads a clock: every call takes `now_ns`, integer nanoseconds since the run's common
//! start, and every random draw comes from [`Rng`] streams derived from the seed given to
//! [`Impairment::new`], so a seed reproduces the exact delivery sequence.
//!
//! Each pushed message goes through
//!
//! 1. the **rate limiter** ([`rate`](super::rate): [`ChannelConfig::rate_hz`],
//!    [`RateMode`]), which decides whether and when the message *departs*;
//! 2. **loss** ([`loss`](super::loss): [`LossConfig`]), drawn once per departing message;
//! 3. **delay** ([`delay`](super::delay): `delay_ms` plus [`JitterConfig`], or a
//!    [`DelayTrace`]), drawn once per departing message, lost or not, so that changing the
//!    loss settings does not shift the delays of the messages that get through;
//! 4. **order** ([`queue`](super::queue): [`Order`]), which decides whether later
//!    messages may overtake;
//! 5. the delivery queue ([`queue`](super::queue)), emptied by [`Impairment::poll`].
//!
//! This module holds the [`Impairment`] that drives the stages (in that order, with the
//! random draws in a fixed order) and its counters ([`ChannelStats`]); the delivery
//! bounds are in [`delay`](super::delay).
//!
//! Calls must come with non-decreasing `now_ns`; an earlier time is treated as the latest
//! time already seen. Calls at the same `now_ns` take effect in call order.

use serde::{Deserialize, Serialize};

use super::config::*;
use super::delay::{bound_ns_of, delay_lower_bound_carrying_ns, DelayModel};
use super::loss::LossModel;
use super::queue::{Flight, Msg, Queue};
use super::rate::{rate_limiter, RateLimiter};
use super::trace::DelayTrace;
use crate::rng::Rng;
use crate::stats::Hist;

/// Stream numbers for [`Rng::derive`]; 0 is left unused on purpose.
const JITTER_STREAM: u64 = 1;
const LOSS_STREAM: u64 = 2;

/// A message handed back by [`Impairment::poll`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Delivery<T> {
    /// Sequence number given to [`Impairment::push`].
    pub seq: u64,
    /// Time of the push, ns.
    pub sent_ns: u64,
    /// Time the message arrives, ns (`<=` the `now_ns` of the poll that returned it).
    pub deliver_ns: u64,
    pub payload: T,
}

/// Counters of one direction. `sent = delivered + lost + dropped_rate + outage + in_flight`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ChannelStats {
    /// Messages pushed.
    pub sent: u64,
    /// Messages returned by `poll`.
    pub delivered: u64,
    /// Messages removed by the loss model.
    pub lost: u64,
    /// Messages removed by the rate limiter (superseded in `latest`, refused in `drop`).
    pub dropped_rate: u64,
    /// Deliveries whose seq is lower than the highest seq delivered before them.
    pub reordered: u64,
    /// Messages held by the rate limiter or on their way.
    pub in_flight: u64,
    /// Messages sent while the link was down (an outage of the schedule or a live change).
    #[serde(default)]
    pub outage: u64,
    /// Messages that reached the channel more than [`LATE_NS`] after the time their delay
    /// from their own time stamp gave them (the realtime emulator, after a sender's stall
    /// longer than the delay): delivered on arrival, counted here. 0 in process and in
    /// lockstep.
    #[serde(default)]
    pub late: u64,
    /// Achieved delay of the delivered messages.
    pub delay_ms: DelayStats,
    /// The achieved delay between changes of the configuration: one segment from the
    /// start and one from each change on, by the time the message was sent. Empty when
    /// nothing changed during the run.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub segments: Vec<Segment>,
}

/// Achieved delay of the messages sent from `from_s` to the next segment's start.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Start of the segment, s since the run's start.
    pub from_s: f64,
    /// Achieved delay of the messages sent in it and delivered.
    pub delay_ms: DelayStats,
}

/// Achieved delay `deliver_ns − sent_ns` (from the push, so it includes any wait in the
/// rate limiter and any fifo hold-back), in milliseconds: count, mean, min, p50, p99, max.
///
/// Recorded in ns in a [`Hist`]: `count`, `mean`, `min` and `max` are exact (to the
/// nanosecond); `p50` and `p99` are nearest-rank percentiles within 1/4096 of the exact
/// value (exact below 8.192 µs, always clamped to `[min, max]`, so a constant delay
/// reports exactly). With no delivery every field is 0.
pub type DelayStats = crate::stats::Quantiles;

/// Which slot boundaries a call processes: a push at `t` processes those before `t` (so
/// its own message can still make the slot at `t`), a poll at `t` those up to `t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Through {
    Before,
    Including,
}

/// How far past its due time a message must reach the channel to count as `late`: 1 ms.
pub const LATE_NS: u64 = 1_000_000;

/// One direction of the channel carrying payloads of type `T`. See the module docs.
#[derive(Debug)]
pub struct Impairment<T> {
    cfg: ChannelConfig,
    rate: RateLimiter<T>,
    loss: LossModel,
    delay: DelayModel,
    jitter_rng: Rng,
    /// The AR(1) jitter's previous value.
    jitter_previous: Option<f64>,
    loss_rng: Rng,
    queue: Queue<T>,
    /// Latest time seen, ns.
    now_ns: u64,
    /// Number of departures so far (trace index, heap tie-break).
    departures: u64,
    /// Fifo: `deliver_ns` of the last message queued.
    last_deliver_ns: u64,
    /// The time stamp the last message without a rate limit departed at (stamps never go
    /// back).
    last_stamp_ns: u64,
    late: u64,
    /// Link-down windows `[from, until)` in ns, in the order they were added.
    outages: Vec<(u64, u64)>,
    max_seq_delivered: Option<u64>,
    sent: u64,
    delivered: u64,
    lost: u64,
    dropped_rate: u64,
    outage: u64,
    reordered: u64,
    delays: Hist,
    /// Start (ns, the tick of the change) and achieved delays of each segment: the first
    /// from 0, then one per change; a message belongs to the one in force when it was pushed.
    segments: Vec<(u64, Hist)>,
}

impl<T> Impairment<T> {
    /// Builds one direction from its settings, the parsed trace if `cfg.delay_trace` is
    /// set, and a seed.
    ///
    /// Jitter and loss draw from `Rng::derive(seed, 1)` and `Rng::derive(seed, 2)`; give
    /// the two directions different seeds, or they impair in lockstep. A `trace` passed
    /// while `cfg.delay_trace` is `None` is used all the same.
    pub fn new(
        cfg: &ChannelConfig,
        trace: Option<DelayTrace>,
        seed: u64,
    ) -> Result<Self, ChannelError> {
        cfg.validate()?;
        let delay = DelayModel::new(cfg, trace)?;
        let queue = Queue::new(cfg.order);
        Ok(Self {
            cfg: cfg.clone(),
            rate: rate_limiter(cfg),
            loss: LossModel::new(&cfg.loss, false),
            delay,
            jitter_rng: Rng::derive(seed, JITTER_STREAM),
            jitter_previous: None,
            loss_rng: Rng::derive(seed, LOSS_STREAM),
            queue,
            now_ns: 0,
            departures: 0,
            last_deliver_ns: 0,
            last_stamp_ns: 0,
            late: 0,
            outages: Vec::new(),
            max_seq_delivered: None,
            sent: 0,
            delivered: 0,
            lost: 0,
            dropped_rate: 0,
            outage: 0,
            reordered: 0,
            delays: Hist::new(),
            segments: Vec::new(),
        })
    }

    /// The settings in force.
    pub fn config(&self) -> &ChannelConfig {
        &self.cfg
    }

    /// Replaces the settings at `now_ns` (a trace must come with a `delay_trace`, as for
    /// [`Impairment::new`]). What this does to the messages already handed over:
    ///
    /// - a message already on its way keeps the delivery time (the delay) it departed
    ///   with; only messages departing from now on get the new delay, loss and order;
    /// - `fifo` stays first in, first out across the change: after a delay decrease the
    ///   new messages wait behind the ones in flight (`deliver = max(departure + delay,
    ///   previous deliver)`), as on a real FIFO link; switching to `reorder` lets them
    ///   overtake from now on, switching to `fifo` queues new messages behind every one
    ///   in flight;
    /// - a message the `latest` rate limiter holds departs at its slot if the limiter
    ///   stays `latest`, at once if the limit is lifted or becomes `drop`; slots of a new
    ///   rate lie at `n · period` since the start, as always;
    /// - the random streams go on (a change does not replay or skip draws); a
    ///   Gilbert–Elliott chain keeps its state while it stays one;
    /// - a trace given per message goes on from the current departure count.
    ///
    /// On an error nothing changes.
    pub fn reconfigure(
        &mut self,
        now_ns: u64,
        cfg: &ChannelConfig,
        trace: Option<DelayTrace>,
    ) -> Result<(), ChannelError> {
        cfg.validate()?;
        let delay = DelayModel::new(cfg, trace)?;
        let now = self.advance(now_ns);
        // Slots before now are processed under the old settings.
        self.run_slots(now, Through::Before);
        self.delay = delay;
        if cfg.jitter.kind == JitterKind::None || self.cfg.jitter.kind != cfg.jitter.kind {
            self.jitter_previous = None;
        }
        self.loss = LossModel::new(&cfg.loss, self.loss.is_bad());
        if cfg.rate_hz != self.cfg.rate_hz || cfg.rate_mode != self.cfg.rate_mode {
            let held = match std::mem::replace(&mut self.rate, rate_limiter(cfg)) {
                RateLimiter::Latest { pending, .. } => pending,
                _ => None,
            };
            match &mut self.rate {
                RateLimiter::Latest {
                    period_ns,
                    next_slot_ns,
                    pending,
                } => {
                    *next_slot_ns = now.div_ceil(*period_ns).saturating_mul(*period_ns);
                    *pending = held;
                }
                RateLimiter::Unlimited | RateLimiter::Drop { .. } => {
                    if let Some((_, msg)) = held {
                        self.depart(now, msg);
                    }
                }
            }
        }
        if cfg.order != self.cfg.order {
            let old = std::mem::replace(&mut self.queue, Queue::new(cfg.order));
            let mut flights: Vec<Flight<T>> = match old {
                Queue::Fifo(q) => q.into_iter().collect(),
                Queue::Reorder(h) => h.into_vec(),
            };
            // `Flight`'s order is reversed (earliest is greatest): sort descending.
            flights.sort_by(|a, b| b.cmp(a));
            match &mut self.queue {
                Queue::Fifo(q) => {
                    self.last_deliver_ns = flights.last().map_or(self.last_deliver_ns, |f| {
                        f.deliver_ns.max(self.last_deliver_ns)
                    });
                    q.extend(flights);
                }
                Queue::Reorder(h) => h.extend(flights),
            }
        }
        self.cfg = cfg.clone();
        self.new_segment(now_ns.min(now));
        Ok(())
    }

    /// Takes the link down for `[at_ns, at_ns + duration_ns)`: every message sent in that
    /// window (by its origin time, see [`Impairment::push_from`]) is dropped when it
    /// departs (counted in `outage`). Its random draws are made all the same, so the draws
    /// of the messages after the outage are those of a run without it.
    pub fn outage(&mut self, at_ns: u64, duration_ns: u64) {
        self.advance(at_ns);
        self.outages
            .push((at_ns, at_ns.saturating_add(duration_ns)));
        self.new_segment(at_ns);
    }

    /// Whether the link is down at `at_ns`.
    pub fn is_down(&self, at_ns: u64) -> bool {
        self.outages.iter().any(|&(a, b)| a <= at_ns && at_ns < b)
    }

    /// The largest age, ns, a sample sent at or after `at_ns` can have when it is
    /// delivered and until the next one may arrive: the largest delay the settings in
    /// force give (jitter up to its `1 − BOUND_QUANTILE_TAIL` quantile, the trace value in
    /// force at `at_ns` or the largest of a per-message trace) plus one rate-limit period.
    /// Messages already on their way keep the delay they departed with: the receiver
    /// keeps an older, larger bound until they are in (see [`crate::safe`]).
    pub fn bound_ns(&self, at_ns: u64) -> u64 {
        bound_ns_of(&self.cfg, self.delay.trace(), at_ns)
    }

    /// The earliest a message pushed at `push_ns` (no earlier than the latest time seen)
    /// can be delivered under the settings in force: its earliest departure (the next slot
    /// of a `latest` rate limit) plus
    /// [`delay_lower_bound_ns`](super::delay::delay_lower_bound_ns) from then. Messages
    /// already held or on their way are at [`Impairment::next_event_ns`] or later.
    pub fn earliest_delivery_ns(&self, push_ns: u64) -> u64 {
        let depart = match &self.rate {
            RateLimiter::Latest { period_ns, .. } => {
                push_ns.div_ceil(*period_ns).saturating_mul(*period_ns)
            }
            RateLimiter::Unlimited | RateLimiter::Drop { .. } => push_ns,
        };
        depart.saturating_add(delay_lower_bound_carrying_ns(
            &self.cfg,
            self.delay.trace(),
            depart,
            self.jitter_carry_ms(),
        ))
    }

    /// The magnitude of the AR(1) jitter's state, ms: the next draws go on from it.
    pub fn jitter_carry_ms(&self) -> f64 {
        self.jitter_previous.map_or(0.0, f64::abs)
    }

    fn new_segment(&mut self, at_ns: u64) {
        if self.segments.last().is_some_and(|(a, _)| *a == at_ns) {
            return;
        }
        if self.segments.is_empty() {
            // Everything delivered so far was sent before this first change.
            self.segments.push((0, self.delays.clone()));
        }
        self.segments.push((at_ns, Hist::new()));
    }

    /// The sender hands message `seq` to the channel at `now_ns`.
    pub fn push(&mut self, now_ns: u64, seq: u64, payload: T) {
        self.enter(now_ns, now_ns, false, seq, payload);
    }

    /// [`Impairment::push`] of a message that was sent at `origin_ns` (its own time stamp)
    /// and reached the channel at `now_ns` (the realtime emulator pushes at arrival). An
    /// outage drops it by its origin, so the samples sent in the window are lost however
    /// late they come. Without a rate limit its delay runs from its origin (never before
    /// the previous message's), so a burst that arrives late after a sender's stall leaves
    /// at the times its samples were stamped with, as in process; one that arrives after
    /// that time is delivered on arrival (counted `late` beyond [`LATE_NS`]). A rate
    /// limiter acts on arrivals.
    pub fn push_from(&mut self, now_ns: u64, origin_ns: u64, seq: u64, payload: T) {
        self.enter(now_ns, origin_ns, true, seq, payload);
    }

    /// A push at `now_ns` of a message stamped `origin_ns`; `stamped`: its delay runs from
    /// the stamp ([`Impairment::push_from`]), else from the push (time going backwards is
    /// the latest time seen).
    fn enter(&mut self, now_ns: u64, origin_ns: u64, stamped: bool, seq: u64, payload: T) {
        let now = self.advance(now_ns);
        self.sent += 1;
        let unlimited = matches!(self.rate, RateLimiter::Unlimited);
        let stamp = if unlimited && stamped {
            origin_ns.min(now).max(self.last_stamp_ns)
        } else {
            now
        };
        let msg = Msg {
            seq,
            sent_ns: stamp,
            arrived_ns: now,
            cut: !self.outages.is_empty() && self.is_down(origin_ns),
            segment: self.segments.len().saturating_sub(1),
            payload,
        };
        self.run_slots(now, Through::Before);
        if unlimited {
            self.last_stamp_ns = stamp;
            self.depart(stamp, msg);
            return;
        }
        let departing = match &mut self.rate {
            RateLimiter::Unlimited => Some(msg),
            RateLimiter::Drop {
                period_ns,
                last_departure_ns,
            } => {
                if last_departure_ns.is_none_or(|last| now >= last.saturating_add(*period_ns)) {
                    *last_departure_ns = Some(now);
                    Some(msg)
                } else {
                    self.dropped_rate += 1;
                    None
                }
            }
            RateLimiter::Latest {
                next_slot_ns,
                pending,
                ..
            } => {
                // `run_slots` left next_slot_ns at the first boundary >= now.
                if pending.replace((*next_slot_ns, msg)).is_some() {
                    self.dropped_rate += 1;
                }
                None
            }
        };
        if let Some(msg) = departing {
            self.depart(now, msg);
        }
    }

    /// Processes the rate slots up to `now_ns`, then appends every message with
    /// `deliver_ns <= now_ns` to `out`, in delivery order.
    pub fn poll(&mut self, now_ns: u64, out: &mut Vec<Delivery<T>>) {
        let now = self.advance(now_ns);
        self.poll_ahead(Some(now), now, out);
    }

    /// [`Impairment::poll`] at `now_ns` of a channel whose input stands at `input_ns`
    /// (every push up to it made, none after; `None`: no push yet), which may be before or
    /// after `now_ns`: processes the rate slots up to `input_ns`, then appends every
    /// message with `deliver_ns <= now_ns`. The same as polling at `now_ns` in time order,
    /// provided nothing pushed after `input_ns`, and no message still held, can be
    /// delivered at or before `now_ns`: `now_ns` below [`Impairment::earliest_delivery_ns`]
    /// of a push just after `input_ns` (the conservative lookahead of a lockstep run,
    /// `crate::lookahead`). Polls must not go back in time. `poll(t)` is
    /// `poll_ahead(Some(t), t)`.
    pub fn poll_ahead(&mut self, input_ns: Option<u64>, now_ns: u64, out: &mut Vec<Delivery<T>>) {
        if let Some(input_ns) = input_ns {
            let input = self.advance(input_ns);
            self.run_slots(input, Through::Including);
        }
        while let Some(f) = self.queue.pop_due(now_ns) {
            match self.max_seq_delivered {
                Some(max) if f.seq < max => self.reordered += 1,
                Some(max) if f.seq == max => {}
                _ => self.max_seq_delivered = Some(f.seq),
            }
            self.delivered += 1;
            let d = f.deliver_ns - f.sent_ns;
            self.delays.record(d);
            if let Some((_, h)) = self.segments.get_mut(f.segment) {
                h.record(d);
            }
            out.push(Delivery {
                seq: f.seq,
                sent_ns: f.sent_ns,
                deliver_ns: f.deliver_ns,
                payload: f.payload,
            });
        }
    }

    /// The earliest time at which a `poll` would do something: the next delivery, or the
    /// slot at which a held message departs. `None` when nothing is in flight.
    pub fn next_event_ns(&self) -> Option<u64> {
        let slot = match &self.rate {
            RateLimiter::Latest {
                pending: Some((at, _)),
                ..
            } => Some(*at),
            _ => None,
        };
        match (slot, self.queue.next_ns()) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Counters so far, and the achieved-delay summary.
    pub fn stats(&self) -> ChannelStats {
        let held = matches!(
            self.rate,
            RateLimiter::Latest {
                pending: Some(_),
                ..
            }
        );
        ChannelStats {
            sent: self.sent,
            delivered: self.delivered,
            lost: self.lost,
            dropped_rate: self.dropped_rate,
            reordered: self.reordered,
            in_flight: self.queue.len() as u64 + u64::from(held),
            outage: self.outage,
            late: self.late,
            delay_ms: self.delays.quantiles(1e-6),
            segments: self
                .segments
                .iter()
                .map(|(at, h)| Segment {
                    from_s: *at as f64 / 1e9,
                    delay_ms: h.quantiles(1e-6),
                })
                .collect(),
        }
    }

    fn advance(&mut self, now_ns: u64) -> u64 {
        self.now_ns = self.now_ns.max(now_ns);
        self.now_ns
    }

    /// `latest` mode: lets the held message depart if its slot is due, and moves the
    /// slot cursor past the boundaries `through` covers.
    fn run_slots(&mut self, now: u64, through: Through) {
        let departing = match &mut self.rate {
            RateLimiter::Latest {
                period_ns,
                next_slot_ns,
                pending,
            } => {
                let p = *period_ns;
                let due = |at: u64| match through {
                    Through::Before => at < now,
                    Through::Including => at <= now,
                };
                let departing = match pending {
                    Some((at, _)) if due(*at) => pending.take(),
                    _ => None,
                };
                let first_unprocessed = match through {
                    Through::Before => now.div_ceil(p).saturating_mul(p),
                    Through::Including => (now / p).saturating_mul(p).saturating_add(p),
                };
                *next_slot_ns = (*next_slot_ns).max(first_unprocessed);
                departing
            }
            RateLimiter::Unlimited | RateLimiter::Drop { .. } => None,
        };
        if let Some((at, msg)) = departing {
            self.depart(at, msg);
        }
    }

    /// Loss, delay and order for a message leaving the rate limiter at `at_ns`.
    fn depart(&mut self, at_ns: u64, msg: Msg<T>) {
        let index = self.departures;
        self.departures += 1;
        let delay_ns = self.delay.draw_ns(
            index,
            at_ns,
            &mut self.jitter_rng,
            &mut self.jitter_previous,
        );
        let lost = self.loss.is_lost(&mut self.loss_rng);
        if msg.cut {
            self.outage += 1;
            return;
        }
        if lost {
            self.lost += 1;
            return;
        }
        let segment = msg.segment;
        let mut deliver_ns = at_ns.saturating_add(delay_ns);
        if deliver_ns < msg.arrived_ns {
            // It came after its time: on arrival.
            if msg.arrived_ns - deliver_ns > LATE_NS {
                self.late += 1;
            }
            deliver_ns = msg.arrived_ns;
        }
        let flight = |deliver_ns| Flight {
            deliver_ns,
            seq: msg.seq,
            tie: index,
            sent_ns: msg.sent_ns,
            segment,
            payload: msg.payload,
        };
        match &mut self.queue {
            Queue::Fifo(q) => {
                deliver_ns = deliver_ns.max(self.last_deliver_ns);
                self.last_deliver_ns = deliver_ns;
                q.push_back(flight(deliver_ns));
            }
            Queue::Reorder(h) => h.push(flight(deliver_ns)),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use proptest::prelude::*;

    const MS: u64 = 1_000_000;

    fn cfg(toml_text: &str) -> ChannelConfig {
        toml::from_str(toml_text).expect("valid channel TOML")
    }

    fn channel(c: &ChannelConfig, seed: u64) -> Impairment<u64> {
        Impairment::new(c, None, seed).expect("valid channel")
    }

    /// Pushes `n` messages (seq = payload = k) every `dt_ns` and polls after each push,
    /// then polls once more at `u64::MAX`. Checks that every poll returns exactly the
    /// messages that became due since the previous poll.
    fn drive(ch: &mut Impairment<u64>, n: u64, dt_ns: u64) -> Vec<Delivery<u64>> {
        let mut all = Vec::new();
        let mut out = Vec::new();
        let mut previous_poll: Option<u64> = None;
        let mut check = |out: &mut Vec<Delivery<u64>>, now: u64, previous: Option<u64>| {
            for d in out.iter() {
                assert!(
                    d.deliver_ns <= now,
                    "delivered early: {} > {now}",
                    d.deliver_ns
                );
                if let Some(p) = previous {
                    assert!(d.deliver_ns > p, "delivered late: {} <= {p}", d.deliver_ns);
                }
                assert!(d.deliver_ns >= d.sent_ns);
                assert_eq!(d.seq, d.payload);
            }
            all.append(out);
        };
        for k in 0..n {
            let t = k * dt_ns;
            ch.push(t, k, k);
            ch.poll(t, &mut out);
            check(&mut out, t, previous_poll);
            previous_poll = Some(t);
        }
        ch.poll(u64::MAX, &mut out);
        check(&mut out, u64::MAX, previous_poll);
        all
    }

    fn assert_stats_add_up(s: &ChannelStats) {
        assert_eq!(
            s.sent,
            s.delivered + s.lost + s.dropped_rate + s.outage + s.in_flight,
            "{s:?}"
        );
        assert_eq!(s.delay_ms.count, s.delivered);
    }

    fn count_reordered(ds: &[Delivery<u64>]) -> u64 {
        let mut max = None;
        let mut n = 0;
        for d in ds {
            match max {
                Some(m) if d.seq < m => n += 1,
                _ => max = Some(d.seq.max(max.unwrap_or(0))),
            }
        }
        n
    }

    #[test]
    fn an_empty_table_is_a_perfect_channel() {
        let c = cfg("");
        assert_eq!(c, ChannelConfig::default());
        assert_eq!(c.jitter.shape, 3.0);
        assert_eq!((c.loss.r, c.loss.h, c.loss.k), (1.0, 0.0, 1.0));
        let mut ch = channel(&c, 1);
        let ds = drive(&mut ch, 100, MS);
        assert_eq!(ds.len(), 100);
        assert!(ds.iter().all(|d| d.deliver_ns == d.sent_ns));
    }

    #[test]
    fn invalid_settings_name_the_field() {
        let err = |text: &str| {
            Impairment::<()>::new(&cfg(text), None, 0)
                .map(|_| ())
                .unwrap_err()
        };
        assert_eq!(
            err("loss.p = 1.5"),
            ChannelError::Invalid {
                field: "loss.p",
                expected: "a probability in [0, 1]",
                got: "1.5".into()
            }
        );
        let field = |text: &str| match err(text) {
            ChannelError::Invalid { field, .. } => field,
            other => panic!("unexpected {other:?}"),
        };
        assert_eq!(field("delay_ms = -1"), "delay_ms");
        assert_eq!(field("delay_ms = nan"), "delay_ms");
        assert_eq!(field("delay_ms = inf"), "delay_ms");
        assert_eq!(field("jitter.ms = -0.5"), "jitter.ms");
        assert_eq!(field("jitter.correlation = 1.0"), "jitter.correlation");
        assert_eq!(field("jitter.correlation = -0.1"), "jitter.correlation");
        assert_eq!(field("jitter.shape = 0"), "jitter.shape");
        assert_eq!(field("rate_hz = -10"), "rate_hz");
        assert_eq!(field("rate_hz = 2e9"), "rate_hz");
        assert_eq!(field("loss.r = -0.1"), "loss.r");
        assert_eq!(field("loss.h = 2"), "loss.h");
        assert_eq!(field("loss.k = nan"), "loss.k");
        let msg = err("loss.p = 1.5").to_string();
        assert!(msg.contains("loss.p") && msg.contains("1.5"), "{msg}");
        assert_eq!(
            err("delay_trace = \"x.csv\""),
            ChannelError::TraceNotLoaded {
                path: "x.csv".into()
            }
        );
    }

    #[test]
    fn a_late_burst_leaves_at_its_stamps_and_what_came_after_its_time_on_arrival() {
        // 500 ms; a sender stalled from 1.000 s to 1.200 s sends its 200 samples then.
        let mut ch = channel(&cfg("delay_ms = 500"), 1);
        let mut out = Vec::new();
        for k in 0..1000u64 {
            ch.push_from(k * MS + MS / 10, k * MS, k, k);
        }
        for k in 1000..1200u64 {
            ch.push_from(1200 * MS + (k - 1000) * 1000, k * MS, k, k);
        }
        for k in 1200..2000u64 {
            ch.push_from(k * MS + MS / 10, k * MS, k, k);
        }
        // One stamped 1.9 s arriving at 2.6 s (after its 2.4 s): on arrival, late.
        ch.poll(2400 * MS, &mut out);
        ch.push_from(2600 * MS, 1900 * MS, 2000, 2000);
        ch.poll(u64::MAX, &mut out);
        assert_eq!(out.len(), 2001);
        for d in &out[..2000] {
            assert_eq!(
                (d.sent_ns, d.deliver_ns),
                (d.seq * MS, d.seq * MS + 500 * MS),
                "{}",
                d.seq
            );
        }
        // Stamps never go back: the straggler leaves as stamped 1.999 s, on arrival.
        let last = &out[2000];
        assert_eq!((last.sent_ns, last.deliver_ns), (1999 * MS, 2600 * MS));
        let s = ch.stats();
        assert_eq!((s.late, s.delivered, s.delay_ms.max), (1, 2001, 601.0));
        assert_stats_add_up(&s);
        // In process (push = push_from at the stamp) nothing is ever late.
        let mut sim = channel(&cfg("delay_ms = 500"), 1);
        let ds = drive(&mut sim, 3000, MS);
        assert!(ds.iter().all(|d| d.deliver_ns == d.sent_ns + 500 * MS));
        assert_eq!(sim.stats().late, 0);
    }

    #[test]
    fn a_rate_limit_acts_on_arrivals() {
        let mut ch = channel(
            &cfg("delay_ms = 100\nrate_hz = 10\nrate_mode = \"drop\""),
            1,
        );
        let mut out = Vec::new();
        // A burst of 200 samples stamped over 200 ms, all arriving within 1 ms.
        for k in 0..200u64 {
            ch.push_from(200 * MS + k * 5000, k * MS, k, k);
        }
        ch.poll(u64::MAX, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!((out[0].sent_ns, out[0].deliver_ns), (200 * MS, 300 * MS));
        assert_eq!(ch.stats().dropped_rate, 199);
    }

    #[test]
    fn constant_delay_is_exact() {
        let mut ch = channel(&cfg("delay_ms = 20"), 1);
        let ds = drive(&mut ch, 1000, MS / 2);
        assert_eq!(ds.len(), 1000);
        assert!(ds.iter().all(|d| d.deliver_ns == d.sent_ns + 20 * MS));
        let s = ch.stats();
        assert_stats_add_up(&s);
        let d = &s.delay_ms;
        assert_eq!(
            (d.count, d.mean, d.min, d.p50, d.p99, d.max),
            (1000, 20.0, 20.0, 20.0, 20.0, 20.0)
        );
    }

    #[test]
    fn delays_are_never_negative_and_jitter_varies_them() {
        let c = cfg("delay_ms = 1\norder = \"reorder\"\njitter = { kind = \"uniform\", ms = 10 }");
        let mut ch = channel(&c, 3);
        let ds = drive(&mut ch, 5000, MS);
        assert_eq!(ds.len(), 5000);
        // About 45 % of U(−10, 10) lies below −1 and is clamped to a zero delay.
        let zero = ds.iter().filter(|d| d.deliver_ns == d.sent_ns).count();
        assert!((2000..2500).contains(&zero), "{zero}");
        assert!(ds.iter().all(|d| d.deliver_ns - d.sent_ns <= 11 * MS));
        assert!(ds.iter().any(|d| d.deliver_ns - d.sent_ns > 10 * MS));
    }

    /// Sample standard deviation and lag-1 autocorrelation of the achieved delays.
    fn delay_moments(c: &ChannelConfig, n: u64) -> (f64, f64, f64) {
        let mut ch = channel(c, 11);
        let mut ds = drive(&mut ch, n, MS);
        ds.sort_by_key(|d| d.seq);
        let x: Vec<f64> = ds
            .iter()
            .map(|d| (d.deliver_ns - d.sent_ns) as f64 / MS as f64)
            .collect();
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64;
        let cov = x.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / (x.len() - 1) as f64;
        (m, var.sqrt(), cov / var)
    }

    #[test]
    fn jitter_ms_is_the_standard_deviation() {
        let n = 20_000;
        // (kind, kurtosis): Var(sample variance) ≈ (kurtosis − 1) σ⁴ / n.
        for (kind, kurtosis) in [("normal", 3.0), ("laplace", 6.0), ("uniform", 1.8)] {
            let c = cfg(&format!(
                "delay_ms = 100\norder = \"reorder\"\njitter = {{ kind = \"{kind}\", ms = 4 }}"
            ));
            let (mean, sd, _) = delay_moments(&c, n);
            let want_sd = if kind == "uniform" {
                4.0 / 3f64.sqrt()
            } else {
                4.0
            };
            assert!(
                (mean - 100.0).abs() < 5.0 * want_sd / (n as f64).sqrt(),
                "{kind} mean {mean}"
            );
            let rel = 5.0 * ((kurtosis - 1.0) / n as f64).sqrt();
            assert!(((sd / want_sd).powi(2) - 1.0).abs() < rel, "{kind} sd {sd}");
        }
    }

    #[test]
    fn correlation_keeps_the_sd_and_sets_the_lag_one_autocorrelation() {
        let c = cfg("delay_ms = 100\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 4, correlation = 0.8 }");
        let (_, sd, rho) = delay_moments(&c, 20_000);
        assert!((rho - 0.8).abs() < 0.03, "rho {rho}");
        assert!((sd - 4.0).abs() < 0.4, "sd {sd}");
        let c = cfg("delay_ms = 100\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 4 }");
        let (_, _, rho) = delay_moments(&c, 20_000);
        assert!(rho.abs() < 0.03, "rho {rho}");
    }

    #[test]
    fn pareto_jitter_only_adds_delay() {
        let c = cfg(
            "delay_ms = 10\norder = \"reorder\"\njitter = { kind = \"pareto\", ms = 2, shape = 3 }",
        );
        let mut ch = channel(&c, 5);
        let ds = drive(&mut ch, 5000, MS);
        assert!(ds.iter().all(|d| d.deliver_ns - d.sent_ns >= 10 * MS));
        let mean = ch.stats().delay_ms.mean;
        // Mean extra delay x_m/(a−1) = 1 ms; sd of the mean ≈ √(3/4)·2/√5000 ≈ 0.025 ms.
        assert!((mean - 11.0).abs() < 0.15, "mean {mean}");
    }

    #[test]
    fn fifo_never_reorders_even_with_large_jitter() {
        let c = cfg("delay_ms = 50\njitter = { kind = \"normal\", ms = 30 }");
        let mut ch = channel(&c, 9);
        let ds = drive(&mut ch, 3000, MS / 2);
        assert_eq!(ds.len(), 3000);
        assert!(ds
            .windows(2)
            .all(|w| w[0].seq < w[1].seq && w[0].deliver_ns <= w[1].deliver_ns));
        let s = ch.stats();
        assert_eq!(s.reordered, 0);
        assert_stats_add_up(&s);
        // The jitter is there: the achieved delays spread.
        assert!(s.delay_ms.max - s.delay_ms.min > 50.0, "{:?}", s.delay_ms);
    }

    #[test]
    fn reorder_mode_reorders_and_counts_it() {
        let c = cfg("delay_ms = 50\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 30 }");
        let mut ch = channel(&c, 9);
        let ds = drive(&mut ch, 3000, MS / 2);
        assert_eq!(ds.len(), 3000);
        let s = ch.stats();
        assert!(s.reordered > 100, "{}", s.reordered);
        assert_eq!(s.reordered, count_reordered(&ds));
        assert!(ds.windows(2).all(|w| w[0].deliver_ns <= w[1].deliver_ns));
        let mut seqs: Vec<u64> = ds.iter().map(|d| d.seq).collect();
        seqs.sort_unstable();
        assert!(seqs.iter().copied().eq(0..3000));
        assert_stats_add_up(&s);
    }

    #[test]
    fn bernoulli_loss_rate_is_p() {
        let n = 100_000u64;
        let p = 0.1;
        let mut ch = channel(&cfg("loss = { kind = \"bernoulli\", p = 0.1 }"), 21);
        let ds = drive(&mut ch, n, MS / 2);
        let s = ch.stats();
        assert_stats_add_up(&s);
        assert_eq!(s.delivered, ds.len() as u64);
        let nf = n as f64;
        let bound = 5.0 * (nf * p * (1.0 - p)).sqrt();
        assert!(
            (s.lost as f64 - nf * p).abs() < bound,
            "lost {} of {n}",
            s.lost
        );
    }

    #[test]
    fn gilbert_elliott_loss_rate_is_the_stationary_mix() {
        let (p, r, h, k): (f64, f64, f64, f64) = (0.05, 0.3, 0.2, 0.99);
        let n = 100_000u64;
        let text =
            format!("loss = {{ kind = \"gilbert_elliott\", p = {p}, r = {r}, h = {h}, k = {k} }}");
        let mut ch = channel(&cfg(&text), 22);
        drive(&mut ch, n, MS / 2);
        let s = ch.stats();
        assert_stats_add_up(&s);
        let pi_b = p / (p + r);
        let pi_g = 1.0 - pi_b;
        let (lb, lg) = (1.0 - h, 1.0 - k);
        let m = pi_b * lb + pi_g * lg;
        // Losses are correlated through the chain: with λ = 1 − p − r,
        // n·Var(mean) → m(1−m) + 2 π_B π_G (l_B − l_G)² λ / (1 − λ).
        let lambda = 1.0 - p - r;
        let var1 = m * (1.0 - m) + 2.0 * pi_b * pi_g * (lb - lg).powi(2) * lambda / (1.0 - lambda);
        let bound = 5.0 * (var1 / n as f64).sqrt();
        let rate = s.lost as f64 / n as f64;
        assert!(
            (rate - m).abs() < bound,
            "rate {rate}, expected {m} ± {bound}"
        );
    }

    #[test]
    fn gilbert_elliott_losses_come_in_bursts() {
        let text = "loss = { kind = \"gilbert_elliott\", p = 0.02, r = 0.2 }";
        let mut ch = channel(&cfg(text), 23);
        let ds = drive(&mut ch, 50_000, MS);
        let mut got = vec![false; 50_000];
        for d in &ds {
            got[d.seq as usize] = true;
        }
        let lost: Vec<bool> = got.iter().map(|g| !g).collect();
        let rate = lost.iter().filter(|&&l| l).count() as f64 / lost.len() as f64;
        let pairs =
            lost.windows(2).filter(|w| w[0] && w[1]).count() as f64 / (lost.len() - 1) as f64;
        // Gilbert (h = 0, k = 1): P(lost, lost) = π_B (1 − r) ≈ 0.073, about 9 times what
        // independent losses at the same rate (π_B ≈ 0.091) would give.
        let pi_b = 0.02 / 0.22;
        assert!((rate - pi_b).abs() < 0.02, "rate {rate}");
        assert!((pairs - pi_b * 0.8).abs() < 0.02, "pairs {pairs}");
        assert!(pairs > 5.0 * rate * rate, "pairs {pairs}, rate {rate}");
    }

    fn sequence(c: &ChannelConfig, seed: u64) -> Vec<(u64, u64)> {
        let mut ch = channel(c, seed);
        drive(&mut ch, 2000, MS / 2)
            .iter()
            .map(|d| (d.seq, d.deliver_ns))
            .collect()
    }

    #[test]
    fn a_seed_reproduces_the_delivery_sequence() {
        let c = cfg(r#"
            delay_ms = 20
            order = "reorder"
            jitter = { kind = "laplace", ms = 5, correlation = 0.3 }
            loss = { kind = "gilbert_elliott", p = 0.05, r = 0.5, h = 0.3, k = 0.98 }
        "#);
        let a = sequence(&c, 1234);
        assert_eq!(a, sequence(&c, 1234));
        assert_ne!(a, sequence(&c, 1235));
        // Without randomness the seed does not matter.
        let plain = cfg("delay_ms = 20");
        assert_eq!(sequence(&plain, 1), sequence(&plain, 2));
    }

    #[test]
    fn loss_settings_do_not_shift_the_delays_of_survivors() {
        let base = "delay_ms = 20\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 5 }";
        let all: std::collections::HashMap<u64, u64> =
            sequence(&cfg(base), 7).into_iter().collect();
        let lossy = sequence(
            &cfg(&format!(
                "{base}\nloss = {{ kind = \"bernoulli\", p = 0.3 }}"
            )),
            7,
        );
        assert!(lossy.len() < 1600);
        assert!(lossy.iter().all(|(seq, at)| all.get(seq) == Some(at)));
    }

    #[test]
    fn rate_latest_forwards_the_newest_message_once_per_slot() {
        let mut ch = channel(&cfg("rate_hz = 10\ndelay_ms = 5"), 0);
        let n = 10_000; // 10 s at 1 kHz
        let ds = drive(&mut ch, n, MS);
        // Slots at 0, 100, ..., 9900 ms and the final one at 10 000 ms (drained at the
        // end); each forwards the message pushed exactly at the boundary.
        assert_eq!(ds.len(), 101);
        for (i, d) in ds.iter().enumerate() {
            let slot = i as u64 * 100;
            let newest = slot.min(n - 1);
            assert_eq!(d.seq, newest);
            assert_eq!(d.deliver_ns, (slot + 5) * MS);
        }
        let s = ch.stats();
        assert_eq!(s.dropped_rate, n - 101);
        assert_stats_add_up(&s);
    }

    #[test]
    fn rate_latest_holds_each_sample_to_the_next_boundary() {
        let mut ch: Impairment<u64> = channel(&cfg("rate_hz = 10"), 0);
        let mut out = Vec::new();
        ch.push(30 * MS, 0, 0);
        ch.push(60 * MS, 1, 1);
        assert_eq!(ch.next_event_ns(), Some(100 * MS));
        ch.poll(99 * MS, &mut out);
        assert!(out.is_empty());
        // A push after the slot fired but without a poll in between: the held message
        // still departs at its boundary.
        ch.push(150 * MS, 2, 2);
        assert_eq!(ch.stats().in_flight, 2, "one queued, one held");
        ch.poll(150 * MS, &mut out);
        assert_eq!(
            out.iter()
                .map(|d| (d.seq, d.deliver_ns))
                .collect::<Vec<_>>(),
            [(1, 100 * MS)]
        );
        // Nothing new: nothing departs at 300 ms beyond the held sample at 200 ms.
        ch.poll(1000 * MS, &mut out);
        assert_eq!(
            out.iter()
                .map(|d| (d.seq, d.deliver_ns))
                .collect::<Vec<_>>(),
            [(1, 100 * MS), (2, 200 * MS)]
        );
        assert_eq!(ch.next_event_ns(), None);
        // A poll at a boundary before the push at the same time: the push waits a slot.
        ch.poll(1100 * MS, &mut out);
        ch.push(1100 * MS, 3, 3);
        assert_eq!(ch.next_event_ns(), Some(1200 * MS));
        let s = ch.stats();
        assert_eq!((s.dropped_rate, s.delivered, s.in_flight), (1, 2, 1));
        assert_stats_add_up(&s);
    }

    #[test]
    fn rate_drop_sends_at_most_rate_per_second() {
        let mut ch = channel(&cfg("rate_hz = 10\nrate_mode = \"drop\""), 0);
        let n = 10_000;
        let ds = drive(&mut ch, n, MS);
        assert_eq!(ds.len(), 100);
        assert!(ds
            .iter()
            .enumerate()
            .all(|(i, d)| d.seq == 100 * i as u64 && d.deliver_ns == d.sent_ns));
        for w in ds.windows(11) {
            assert!(w[10].sent_ns - w[0].sent_ns >= 1_000 * MS);
        }
        let s = ch.stats();
        assert_eq!(s.dropped_rate, n - 100);
        assert_stats_add_up(&s);
        // A non-integer period in ns: 3 Hz.
        let mut ch = channel(&cfg("rate_hz = 3\nrate_mode = \"drop\""), 0);
        let ds = drive(&mut ch, 3000, MS);
        assert_eq!(ds.len(), 9);
    }

    /// Pushes message k at k ms for k in `from..to` and polls after each push.
    fn run_span(ch: &mut Impairment<u64>, from: u64, to: u64, out: &mut Vec<Delivery<u64>>) {
        for k in from..to {
            ch.push(k * MS, k, k);
            ch.poll(k * MS, out);
        }
    }

    #[test]
    fn a_change_keeps_the_delay_of_messages_in_flight() {
        let mut ch = channel(&cfg("delay_ms = 500"), 1);
        let mut out = Vec::new();
        run_span(&mut ch, 0, 1000, &mut out);
        ch.reconfigure(1000 * MS, &cfg("delay_ms = 1500"), None)
            .unwrap();
        run_span(&mut ch, 1000, 4000, &mut out);
        ch.poll(u64::MAX, &mut out);
        assert_eq!(out.len(), 4000);
        for d in &out {
            let want = if d.seq < 1000 { 500 } else { 1500 };
            assert_eq!(d.deliver_ns - d.sent_ns, want * MS, "seq {}", d.seq);
        }
        // Nothing arrives between 1.5 s (the last old one) and 2.5 s (the first new one).
        assert!(!out
            .iter()
            .any(|d| d.deliver_ns > 1499 * MS && d.deliver_ns < 2500 * MS));
        let s = ch.stats();
        assert_eq!(s.segments.len(), 2);
        assert_eq!(
            (s.segments[0].delay_ms.count, s.segments[0].delay_ms.p50),
            (1000, 500.0)
        );
        assert_eq!(
            (s.segments[1].from_s, s.segments[1].delay_ms.p50),
            (1.0, 1500.0)
        );
    }

    #[test]
    fn fifo_holds_new_messages_behind_old_ones_after_a_decrease() {
        let mut ch = channel(&cfg("delay_ms = 2500"), 1);
        let mut out = Vec::new();
        run_span(&mut ch, 0, 1000, &mut out);
        ch.reconfigure(1000 * MS, &cfg("delay_ms = 100"), None)
            .unwrap();
        run_span(&mut ch, 1000, 5000, &mut out);
        ch.poll(u64::MAX, &mut out);
        assert!(out
            .windows(2)
            .all(|w| w[0].seq < w[1].seq && w[0].deliver_ns <= w[1].deliver_ns));
        // The first new message waits for the last old one (sent at 0.999 s, due 3.499 s).
        let first_new = out.iter().find(|d| d.seq == 1000).unwrap();
        assert_eq!(first_new.deliver_ns, 3499 * MS);
        // Once the old ones are in, the new delay holds.
        let late = out.iter().find(|d| d.seq == 4000).unwrap();
        assert_eq!(late.deliver_ns - late.sent_ns, 100 * MS);
        // reorder lets them overtake instead.
        let mut ch = channel(&cfg("delay_ms = 2500"), 1);
        let mut out = Vec::new();
        run_span(&mut ch, 0, 1000, &mut out);
        ch.reconfigure(1000 * MS, &cfg("delay_ms = 100\norder = \"reorder\""), None)
            .unwrap();
        run_span(&mut ch, 1000, 5000, &mut out);
        ch.poll(u64::MAX, &mut out);
        let first_new = out.iter().find(|d| d.seq == 1000).unwrap();
        assert_eq!(first_new.deliver_ns, 1100 * MS);
        assert!(ch.stats().reordered > 0);
    }

    #[test]
    fn an_outage_drops_what_is_sent_in_it_and_keeps_the_draws_of_the_rest() {
        let c = cfg("delay_ms = 50\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 5 }\nloss = { kind = \"bernoulli\", p = 0.1 }");
        let mut plain = channel(&c, 7);
        let mut a = Vec::new();
        run_span(&mut plain, 0, 3000, &mut a);
        plain.poll(u64::MAX, &mut a);
        let mut cut = channel(&c, 7);
        let mut b = Vec::new();
        run_span(&mut cut, 0, 1000, &mut b);
        cut.outage(1000 * MS, 500 * MS);
        assert!(cut.is_down(1499 * MS) && !cut.is_down(1500 * MS));
        run_span(&mut cut, 1000, 3000, &mut b);
        cut.poll(u64::MAX, &mut b);
        assert!(b.iter().all(|d| !(1000..1500).contains(&d.seq)));
        // Outside the outage the same messages arrive with the same delays.
        let outside: Vec<(u64, u64)> = a
            .iter()
            .filter(|d| !(1000..1500).contains(&d.seq))
            .map(|d| (d.seq, d.deliver_ns))
            .collect();
        let mut got: Vec<(u64, u64)> = b.iter().map(|d| (d.seq, d.deliver_ns)).collect();
        got.sort_unstable();
        let mut want = outside;
        want.sort_unstable();
        assert_eq!(got, want);
        let s = cut.stats();
        assert_stats_add_up(&s);
        // Every message sent in the outage counts there, whatever the loss draw said.
        assert_eq!(s.outage, 500);
        let window_delivered = a.iter().filter(|d| (1000..1500).contains(&d.seq)).count() as u64;
        assert_eq!(s.lost, plain.stats().lost - (500 - window_delivered));
    }

    #[test]
    fn lifting_a_rate_limit_releases_the_held_message() {
        let mut ch = channel(&cfg("rate_hz = 10"), 1);
        let mut out = Vec::new();
        ch.push(150 * MS, 1, 1);
        ch.poll(150 * MS, &mut out);
        assert!(out.is_empty());
        ch.reconfigure(160 * MS, &cfg(""), None).unwrap();
        ch.poll(160 * MS, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].deliver_ns, 160 * MS);
        // And a new limit holds the next one to its slot.
        ch.reconfigure(170 * MS, &cfg("rate_hz = 10"), None)
            .unwrap();
        ch.push(180 * MS, 2, 2);
        ch.poll(199 * MS, &mut out);
        assert_eq!(out.len(), 1);
        ch.poll(200 * MS, &mut out);
        assert_eq!(out.len(), 2);
        assert_eq!(out[1].deliver_ns, 200 * MS);
    }

    #[test]
    fn the_bound_covers_delay_jitter_trace_and_rate() {
        let b = |text: &str| channel(&cfg(text), 1).bound_ns(0) as f64 / MS as f64;
        assert_eq!(b("delay_ms = 500"), 500.0);
        assert_eq!(b("delay_ms = 500\nrate_hz = 10"), 600.0);
        assert_eq!(
            b("delay_ms = 500\njitter = { kind = \"uniform\", ms = 20 }"),
            520.0
        );
        assert!(
            (b("delay_ms = 500\njitter = { kind = \"normal\", ms = 20 }") - 595.06).abs() < 0.01
        );
        // A per-message trace: its largest value; over time: the value in force.
        let per = DelayTrace::parse("500\n2500\n100").unwrap();
        let ch: Impairment<u64> = Impairment::new(&cfg(""), Some(per), 1).unwrap();
        assert_eq!(ch.bound_ns(0), 2500 * MS);
        let by_time = DelayTrace::parse("t_s,delay_ms\n0,500\n1,2500\n2,100").unwrap();
        let ch: Impairment<u64> = Impairment::new(&cfg(""), Some(by_time), 1).unwrap();
        assert_eq!(
            [0, 1500, 2500].map(|t| ch.bound_ns(t * MS) / MS),
            [500, 2500, 100]
        );
        // Normal jitter of σ: fewer than 1e-5 of the draws above the bound.
        let c = cfg("delay_ms = 100\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 10 }");
        let mut ch = channel(&c, 3);
        let bound = ch.bound_ns(0);
        let ds = drive(&mut ch, 100_000, MS);
        assert!(
            ds.iter()
                .filter(|d| d.deliver_ns - d.sent_ns > bound)
                .count()
                <= 1
        );
    }

    #[test]
    fn next_event_is_the_earliest_delivery() {
        let c = cfg("delay_ms = 10\norder = \"reorder\"");
        let mut ch: Impairment<u64> = channel(&c, 0);
        assert_eq!(ch.next_event_ns(), None);
        ch.push(5 * MS, 0, 0);
        ch.push(7 * MS, 1, 1);
        assert_eq!(ch.next_event_ns(), Some(15 * MS));
        let mut out = Vec::new();
        ch.poll(15 * MS, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(ch.next_event_ns(), Some(17 * MS));
        // Time going backwards is treated as the latest time seen.
        ch.push(MS, 2, 2);
        assert_eq!(ch.next_event_ns(), Some(17 * MS));
        ch.poll(100 * MS, &mut out);
        assert_eq!(
            out.iter().map(|d| (d.seq, d.sent_ns)).collect::<Vec<_>>(),
            [(0, 5 * MS), (1, 7 * MS), (2, 15 * MS)]
        );
    }

    #[test]
    fn a_trace_replaces_delay_and_jitter() {
        let c = cfg("delay_ms = 100\njitter = { kind = \"normal\", ms = 50 }\ndelay_trace = \"t.csv\"\norder = \"reorder\"");
        let trace = DelayTrace::parse("1\n2\n3\n").expect("valid");
        let mut ch = Impairment::new(&c, Some(trace), 0).expect("valid");
        let ds = drive(&mut ch, 9, 10 * MS);
        let delays: Vec<u64> = ds.iter().map(|d| (d.deliver_ns - d.sent_ns) / MS).collect();
        assert_eq!(delays, [1, 2, 3, 1, 2, 3, 1, 2, 3]);

        let trace = DelayTrace::parse("t_s,delay_ms\n0,5\n0.05,1\n").expect("valid");
        let mut ch = Impairment::new(&cfg(""), Some(trace), 0).expect("valid");
        let ds = drive(&mut ch, 10, 10 * MS);
        let delays: Vec<u64> = ds.iter().map(|d| (d.deliver_ns - d.sent_ns) / MS).collect();
        assert_eq!(delays, [5, 5, 5, 5, 5, 1, 1, 1, 1, 1]);
    }

    #[test]
    fn delay_stats_are_exact_at_the_extremes_and_close_in_between() {
        // 1..=100 ms delays, one message each (a one-column trace is used per message).
        let text: String = (1..=100).map(|d| format!("{d}\n")).collect();
        let trace = DelayTrace::parse(&text).expect("trace");
        let mut ch = Impairment::new(&cfg(r#"order = "reorder""#), Some(trace), 0).expect("valid");
        let ds = drive(&mut ch, 100, 1);
        assert_eq!(ds.len(), 100);
        let s = ch.stats().delay_ms;
        assert_eq!((s.count, s.min, s.max), (100, 1.0, 100.0));
        assert!((s.mean - 50.5).abs() < 1e-9);
        assert!((s.p50 - 50.0).abs() < 50.0 / 4096.0, "{}", s.p50);
        assert!((s.p99 - 99.0).abs() < 99.0 / 4096.0, "{}", s.p99);
    }

    #[test]
    fn empty_stats_serialise_to_json() {
        let ch: Impairment<()> = Impairment::new(&cfg(""), None, 0).expect("valid");
        let s = ch.stats();
        assert_eq!(s, ChannelStats::default());
        let json = serde_json::to_string(&s).expect("serialises");
        let back: ChannelStats = serde_json::from_str(&json).expect("parses");
        assert_eq!(back, s);
    }

    #[test]
    fn ten_simulated_seconds_at_two_khz_keep_up() {
        // Both directions' worth of work for a 10 s run. Speed is measured by
        // `teleop bench`, not asserted here.
        let c = cfg(r#"
            delay_ms = 50
            order = "reorder"
            jitter = { kind = "normal", ms = 10, correlation = 0.5 }
            loss = { kind = "bernoulli", p = 0.01 }
        "#);
        let mut ch = channel(&c, 1);
        let ds = drive(&mut ch, 20_000, MS / 2);
        assert!(ds.len() > 19_000);
        // Queue sizes stay bounded by what is in flight (no accumulation).
        assert!(ch.stats().in_flight < 200, "{:?}", ch.stats());
    }

    fn arb_config() -> impl Strategy<Value = ChannelConfig> {
        (
            0.0..50.0f64,
            prop_oneof![
                Just(JitterKind::None),
                Just(JitterKind::Uniform),
                Just(JitterKind::Normal),
                Just(JitterKind::Laplace),
                Just(JitterKind::Pareto)
            ],
            0.0..40.0f64,
            0.0..0.95f64,
            prop_oneof![Just(0.0), 1.0..300.0f64],
            prop_oneof![Just(RateMode::Latest), Just(RateMode::Drop)],
            prop_oneof![
                Just(LossKind::None),
                Just(LossKind::Bernoulli),
                Just(LossKind::GilbertElliott)
            ],
            (0.0..=1.0f64, 0.0..=1.0f64, 0.0..=1.0f64, 0.0..=1.0f64),
            prop_oneof![Just(Order::Fifo), Just(Order::Reorder)],
        )
            .prop_map(
                |(
                    delay_ms,
                    kind,
                    ms,
                    correlation,
                    rate_hz,
                    rate_mode,
                    loss_kind,
                    (p, r, h, k),
                    order,
                )| {
                    ChannelConfig {
                        delay_ms,
                        jitter: JitterConfig {
                            kind,
                            ms,
                            correlation,
                            shape: 2.5,
                        },
                        rate_hz,
                        rate_mode,
                        loss: LossConfig {
                            kind: loss_kind,
                            p,
                            r,
                            h,
                            k,
                        },
                        order,
                        delay_trace: None,
                    }
                },
            )
    }

    fn arb_trace() -> impl Strategy<Value = DelayTrace> {
        prop_oneof![
            proptest::collection::vec(0.0..80.0f64, 1..20).prop_map(|d| {
                let text: Vec<String> = d.iter().map(|v| v.to_string()).collect();
                DelayTrace::parse(&text.join("\n")).expect("trace")
            }),
            proptest::collection::vec((0.0..0.02f64, 0.0..80.0f64), 1..20).prop_map(|rows| {
                let mut t = 0.0;
                let text: Vec<String> = rows
                    .iter()
                    .map(|(dt, d)| {
                        t += dt;
                        format!("{t},{d}")
                    })
                    .collect();
                DelayTrace::parse(&text.join("\n")).expect("trace")
            }),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// The lookahead's bound: no message is ever delivered earlier than
        /// `earliest_delivery_ns` said when it was pushed, for any settings and trace.
        #[test]
        fn no_delivery_is_earlier_than_its_bound(
            c in arb_config(),
            trace in proptest::option::of(arb_trace()),
            seed in any::<u64>(),
            gaps in proptest::collection::vec(0u64..3_000_000, 1..300),
        ) {
            let mut ch: Impairment<u64> = Impairment::new(&c, trace, seed).expect("valid");
            let mut bound = std::collections::HashMap::new();
            let mut out = Vec::new();
            let mut t = 0;
            for (k, g) in gaps.iter().enumerate() {
                t += g;
                bound.insert(k as u64, ch.earliest_delivery_ns(t));
                ch.push(t, k as u64, k as u64);
                ch.poll(t, &mut out);
            }
            ch.poll(u64::MAX, &mut out);
            for d in &out {
                prop_assert!(d.deliver_ns >= bound[&d.seq], "seq {} at {} < bound {}", d.seq, d.deliver_ns, bound[&d.seq]);
            }
        }
    }

    #[test]
    fn the_lower_bound_of_each_model() {
        let b = |text: &str| channel(&cfg(text), 1).earliest_delivery_ns(0) / MS;
        assert_eq!(b("delay_ms = 500"), 500);
        assert_eq!(
            b("delay_ms = 500\njitter = { kind = \"uniform\", ms = 20 }"),
            479
        );
        assert_eq!(
            b("delay_ms = 5\njitter = { kind = \"uniform\", ms = 20 }"),
            0
        );
        assert_eq!(
            b("delay_ms = 500\njitter = { kind = \"normal\", ms = 1 }"),
            0
        );
        assert_eq!(
            b("delay_ms = 500\njitter = { kind = \"laplace\", ms = 1 }"),
            0
        );
        assert_eq!(
            b("delay_ms = 500\njitter = { kind = \"pareto\", ms = 20 }"),
            500
        );
        // Pushed at 150 ms with a 10 Hz latest limit: departs at 200 ms at the earliest.
        let ch = channel(&cfg("delay_ms = 500\nrate_hz = 10"), 1);
        assert_eq!(ch.earliest_delivery_ns(150 * MS), 700 * MS);
        let tr = DelayTrace::parse("t_s,delay_ms\n0,500\n3,2500\n6,100").unwrap();
        let ch: Impairment<u64> = Impairment::new(&cfg(""), Some(tr), 1).unwrap();
        assert_eq!(ch.earliest_delivery_ns(1000 * MS), 1100 * MS);
        assert_eq!(ch.earliest_delivery_ns(7000 * MS), 7100 * MS);
    }

    /// Pushes at arbitrary increasing times, polls at other arbitrary times.
    fn drive_irregular(
        ch: &mut Impairment<u64>,
        steps: &[(u64, bool)],
    ) -> Vec<(u64, Delivery<u64>)> {
        let mut t = 0;
        let mut seq = 0;
        let mut out = Vec::new();
        let mut all = Vec::new();
        for &(dt, push) in steps {
            t += dt;
            if push {
                ch.push(t, seq, seq);
                seq += 1;
            } else {
                ch.poll(t, &mut out);
                all.extend(out.drain(..).map(|d| (t, d)));
            }
        }
        ch.poll(u64::MAX, &mut out);
        all.extend(out.drain(..).map(|d| (u64::MAX, d)));
        all
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

        #[test]
        fn invariants_hold_for_any_channel(
            c in arb_config(),
            seed in any::<u64>(),
            steps in proptest::collection::vec((0u64..20_000_000, any::<bool>()), 1..400),
        ) {
            let mut ch = channel(&c, seed);
            let ds = drive_irregular(&mut ch, &steps);
            let s = ch.stats();
            prop_assert_eq!(s.sent, steps.iter().filter(|(_, p)| *p).count() as u64);
            prop_assert_eq!(s.in_flight, 0);
            prop_assert_eq!(s.sent, s.delivered + s.lost + s.dropped_rate);
            prop_assert_eq!(s.delivered, ds.len() as u64);
            prop_assert_eq!(s.reordered, count_reordered(&ds.iter().map(|(_, d)| d.clone()).collect::<Vec<_>>()));
            let base_ns = ms_to_ns(c.delay_ms);
            let mut last_poll_deliver = 0;
            for (polled_at, d) in &ds {
                prop_assert!(d.deliver_ns <= *polled_at);
                prop_assert!(d.deliver_ns >= d.sent_ns);
                prop_assert!(d.deliver_ns >= last_poll_deliver, "poll order follows delivery time");
                last_poll_deliver = d.deliver_ns;
                if c.jitter.kind == JitterKind::None || c.jitter.kind == JitterKind::Pareto {
                    prop_assert!(d.deliver_ns >= d.sent_ns + base_ns);
                }
            }
            if c.order == Order::Fifo {
                prop_assert!(ds.windows(2).all(|w| w[0].1.seq < w[1].1.seq));
                prop_assert_eq!(s.reordered, 0);
            }
            if c.rate_hz > 0.0 && c.rate_mode == RateMode::Drop {
                let period = (1e9 / c.rate_hz).round() as u64;
                // Departures (= sends here, as drop mode never holds) are a period apart.
                let mut sends: Vec<u64> = ds.iter().map(|(_, d)| d.sent_ns).collect();
                sends.sort_unstable();
                prop_assert!(sends.windows(2).all(|w| w[1] - w[0] >= period));
            }
            // Same seed, same everything.
            let mut again = channel(&c, seed);
            let ds2 = drive_irregular(&mut again, &steps);
            prop_assert_eq!(ds, ds2);
            prop_assert_eq!(s, again.stats());
        }

        #[test]
        fn rate_latest_departs_only_on_boundaries_and_only_the_newest(
            rate_hz in 1.0..500.0f64,
            dts in proptest::collection::vec(0u64..10_000_000, 1..300),
        ) {
            let c = ChannelConfig { rate_hz, ..ChannelConfig::default() };
            let period = (1e9 / rate_hz).round() as u64;
            let mut ch = channel(&c, 0);
            let mut t = 0;
            let mut pushes = Vec::new();
            let mut out = Vec::new();
            for (k, dt) in dts.iter().enumerate() {
                t += dt;
                ch.push(t, k as u64, k as u64);
                pushes.push(t);
                ch.poll(t, &mut out);
            }
            ch.poll(u64::MAX, &mut out);
            let mut previous_slot = None;
            for d in &out {
                // No delay configured: delivery happens at the departure boundary.
                prop_assert_eq!(d.deliver_ns % period, 0);
                prop_assert!(previous_slot.is_none_or(|p| d.deliver_ns > p), "one per slot");
                previous_slot = Some(d.deliver_ns);
                // The newest message pushed at or before the boundary...
                let newest = pushes.partition_point(|&p| p <= d.deliver_ns) - 1;
                // ... unless the boundary was polled before a push at the same time.
                prop_assert!(d.seq as usize == newest || pushes[newest] == d.deliver_ns);
            }
        }
    }
}
