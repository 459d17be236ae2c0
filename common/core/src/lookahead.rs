//! Lockstep with conservative lookahead (Chandy–Misra–Bryant): the emulator's side of a
//! lockstep run, as a state machine with no I/O, so it is tested in-process against
//! [`crate::sim::run`].
//!
//! [`crate::sim::run`] exchanges samples tick by tick: at tick k both samples k go into
//! the channels, then everything due at k comes out and both sides step. A side's step
//! k needs only its deliveries of tick k, and a sample pushed at tick p cannot be
//! delivered before [`Network::earliest_delivery_ns`] of p. So once the samples of the
//! other side are in up to tick p − 1, every tick j with j·dt below the earliest
//! delivery of a push just after (p − 1)·dt can be issued: nothing still to come can be
//! due at it. With a constant 0.5 s delay that is 500 ticks ahead of the samples; with a
//! bound of 0 (zero delay, normal or Laplace jitter) it is exactly the per-tick
//! exchange (tick j needs the peer's sample j).
//!
//! The channels are driven as [`crate::sim::exchange`] drives them, but each direction on
//! its own: changes due at a tick apply before that tick's sample is pushed, samples are
//! pushed in order as they come, and the deliveries of a tick are taken with
//! [`crate::channel::Impairment::poll_ahead`], which processes rate slots only up to the
//! input. The bound of each issued tick comes from [`Network::bound_update`], which
//! follows the schedule ahead of the channels. Live changes apply at [`Lookahead::live_tick`]:
//! the first tick nothing has been done for in either direction, so they reach neither a
//! sample already pushed nor a tick already issued.

use crate::channel::Delivery;
use crate::channel::Network;
use crate::codec::{Steps, SEND_MESSAGE_BYTES};
use crate::msg::{Layout, StateSample};
use crate::scenario::Scenario;
use crate::sim::SimError;
use crate::who::Role;

/// The order to run one tick: the incoming channel's new bound if it changed, the
/// deliveries due (in delivery order), then the step.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOrder {
    /// Tick index.
    pub k: u64,
    /// [`crate::side::Side::incoming_bound`] before the deliveries, s.
    pub bound_s: Option<f64>,
    /// Remote samples due at this tick, in delivery order.
    pub deliveries: Vec<StateSample>,
}

/// What became of a sample offered to [`Lookahead::offer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Offered {
    /// The next one of its side: pushed into its channel.
    Pushed,
    /// Already pushed (a repeat).
    Stale,
    /// Past the next expected one (one before it was lost): not taken.
    Ahead,
    /// Sample `steps`: the side has run its last tick.
    Last,
}

/// How far ahead a run went: counts of what was issued.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct LookaheadStats {
    /// Calls of [`Lookahead::issue`] that issued at least one tick.
    pub batches: u64,
    /// Ticks issued (both sides).
    pub ticks: u64,
    /// The largest number of ticks a receiver was issued ahead of the peer's newest
    /// sample pushed (0: the per-tick exchange).
    pub max_ahead: u64,
}

/// The emulator's lockstep state. Index 0 is the master, 1 the slave, for the samples a
/// side sends and the ticks it is issued.
#[derive(Debug)]
pub struct Lookahead {
    /// The channel (the realtime emulator uses it alone).
    pub net: Network,
    dt_ns: u64,
    steps: u64,
    /// Samples of each side pushed into its outgoing channel (0..pushed).
    pushed: [u64; 2],
    /// Ticks issued to each side (0..issued).
    issued: [u64; 2],
    /// Most ticks issued ahead of the peer's samples (None: as far as the bound allows;
    /// Some(0): the per-tick exchange, for comparison).
    limit: Option<u64>,
    stats: LookaheadStats,
    scratch: Vec<Delivery<StateSample>>,
}

impl Lookahead {
    /// The state at the start of `scn`'s run, with its channel (see [`Network::new`]).
    /// `limit`: at most this many ticks ahead of the peer's samples (None: the bound).
    pub fn new(scn: &Scenario, limit: Option<u64>) -> Result<Self, SimError> {
        Ok(Self::with_network(Network::new(scn)?, scn, limit))
    }

    /// [`Lookahead::new`] with the channel built already.
    pub fn with_network(net: Network, scn: &Scenario, limit: Option<u64>) -> Self {
        Self {
            net,
            dt_ns: scn.dt_ns(),
            steps: scn.steps(),
            pushed: [0, 0],
            issued: [0, 0],
            limit,
            stats: LookaheadStats::default(),
            scratch: Vec::new(),
        }
    }

    /// Counts so far.
    pub fn stats(&self) -> LookaheadStats {
        self.stats
    }

    /// Samples of side `i` pushed so far (the next one expected is this).
    pub fn pushed(&self, i: usize) -> u64 {
        self.pushed[i]
    }

    /// Ticks issued to side `i` so far.
    pub fn issued(&self, i: usize) -> u64 {
        self.issued[i]
    }

    /// Ticks issued to side `i` whose samples have not come back (its sample k exists once
    /// it has run tick k − 1).
    pub fn unanswered(&self, i: usize) -> u64 {
        (self.issued[i] + 1).saturating_sub(self.pushed[i])
    }

    /// The tick a live change queued now applies at: the first one for which nothing has
    /// been pushed or issued in either direction.
    pub fn live_tick(&self) -> u64 {
        self.pushed
            .iter()
            .chain(self.issued.iter())
            .copied()
            .max()
            .unwrap_or(0)
    }

    /// Every tick has been issued to both sides and every sample pushed.
    pub fn all_issued(&self) -> bool {
        self.issued == [self.steps; 2] && self.pushed == [self.steps; 2]
    }

    /// Offers side `i`'s sample `s`; samples are taken in sequence order only.
    pub fn offer(&mut self, i: usize, s: &StateSample) -> Offered {
        let next = self.pushed[i];
        if s.seq == self.steps && next == self.steps {
            return Offered::Last;
        }
        if s.seq < next {
            return Offered::Stale;
        }
        if s.seq > next || next >= self.steps {
            return Offered::Ahead;
        }
        let d = Role::of_index(i).outgoing();
        let at = s.seq.saturating_mul(self.dt_ns);
        self.net.apply_due_to(at, d);
        self.net.direction_mut(d).push(at, s.seq, *s);
        self.pushed[i] += 1;
        Offered::Pushed
    }

    /// The number of ticks side `r` can be issued now (ticks 0..horizon): those before
    /// the earliest delivery of the peer's next sample.
    pub fn horizon(&self, r: usize) -> u64 {
        let from = 1 - r;
        let p = self.pushed[from];
        if p >= self.steps {
            return self.steps;
        }
        // Just after the last sample pushed: a message the rate limiter still holds
        // departs after it, and the next sample at p·dt.
        let push = if p == 0 {
            0
        } else {
            (p - 1).saturating_mul(self.dt_ns) + 1
        };
        let earliest = self
            .net
            .earliest_delivery_ns(Role::of_index(r).incoming(), push);
        let mut h = earliest.div_ceil(self.dt_ns);
        if let Some(limit) = self.limit {
            h = h.min(p.saturating_add(limit));
        }
        // Tick p − 1 (and below) can always be issued once the peer's sample p − 1 is in.
        h.max(p).min(self.steps)
    }

    /// Issues side `r` every tick it can be issued now, at most `max` of them, into `out`
    /// (replacing what it held); returns how many.
    pub fn issue(&mut self, r: usize, max: u64, out: &mut Ticks) -> u64 {
        let h = self.horizon(r).min(self.issued[r].saturating_add(max));
        let from = 1 - r;
        let d = Role::of_index(r).incoming();
        let p = self.pushed[from];
        let input = p.checked_sub(1).map(|k| k.saturating_mul(self.dt_ns));
        let n = h.saturating_sub(self.issued[r]);
        out.first = self.issued[r];
        out.n = n;
        out.bounds.clear();
        out.deliveries.clear();
        for k in self.issued[r]..h {
            let now = k.saturating_mul(self.dt_ns);
            if let Some(b) = self.net.bound_update(d, now) {
                out.bounds.push((k, b.0));
            }
            self.scratch.clear();
            self.net
                .direction_mut(d)
                .poll_ahead(input, now, &mut self.scratch);
            out.deliveries
                .extend(self.scratch.iter().map(|d| (k, d.payload)));
        }
        if n > 0 {
            self.stats.batches += 1;
            self.stats.ticks += n;
            self.stats.max_ahead = self.stats.max_ahead.max(h.saturating_sub(p));
        }
        self.issued[r] = h;
        n
    }

    /// Once every sample is in: processes the channels up to the last tick as
    /// [`crate::sim::run`]'s last poll does (a held message's slot), so their counters
    /// equal its. Returns the deliveries that came out, which the bound says are none.
    pub fn settle(&mut self) -> usize {
        let Some(last) = self.steps.checked_sub(1) else {
            return 0;
        };
        let at = last.saturating_mul(self.dt_ns);
        self.scratch.clear();
        for i in 0..2 {
            if self.pushed[i] == self.steps {
                self.net
                    .direction_mut(Role::of_index(i).outgoing())
                    .poll_ahead(Some(at), at, &mut self.scratch);
            }
        }
        self.scratch.len()
    }
}

/// Packs the ticks issued ([`Lookahead::issue`]) into [`Steps`] messages of at most
/// [`SEND_MESSAGE_BYTES`], numbered from `*next_order` on (which it advances), each saying
/// the receiver's samples taken so far (`received`). A tick with more deliveries than one
/// message holds goes out as messages of 0 ticks carrying its first deliveries, then one
/// that runs it.
pub fn pack(
    ticks: &Ticks,
    dt_s: f64,
    layout: Layout,
    joints: usize,
    next_order: &mut u64,
    received: u64,
) -> Vec<Steps> {
    let mut out = Vec::new();
    let mut cur: Option<Steps> = None;
    let flush = |cur: &mut Option<Steps>, out: &mut Vec<Steps>| {
        if let Some(m) = cur.take() {
            out.push(m);
        }
    };
    let fresh = |k: u64, order: &mut u64| {
        let m = Steps {
            k,
            t_s: k as f64 * dt_s,
            layout,
            joints,
            order: *order,
            received,
            ticks: 0,
            bounds: Vec::new(),
            deliveries: Vec::new(),
        };
        *order += 1;
        m
    };
    for (k, bound_s, deliveries) in ticks.iter() {
        let nb = usize::from(bound_s.is_some());
        let fits = |m: &Steps, nd: usize| {
            Steps::bytes(layout, joints, m.bounds.len() + nb, m.deliveries.len() + nd)
                <= SEND_MESSAGE_BYTES
        };
        if cur.as_ref().is_some_and(|m| !fits(m, deliveries.len())) {
            flush(&mut cur, &mut out);
        }
        let mut m = cur.take().unwrap_or_else(|| fresh(k, next_order));
        if let Some(b) = bound_s {
            m.bounds.push((k, b));
        }
        let mut rest = deliveries;
        // One tick alone too large: its deliveries go ahead in messages of 0 ticks.
        while Steps::bytes(
            layout,
            joints,
            m.bounds.len(),
            m.deliveries.len() + rest.len(),
        ) > SEND_MESSAGE_BYTES
        {
            let room = (SEND_MESSAGE_BYTES
                - Steps::bytes(layout, joints, m.bounds.len(), m.deliveries.len()))
                / crate::codec::delivery_bytes(layout, joints);
            let (now, later) = rest.split_at(room.min(rest.len()));
            m.deliveries.extend_from_slice(now);
            rest = later;
            out.push(m);
            m = fresh(k, next_order);
        }
        m.deliveries.extend_from_slice(rest);
        m.ticks += 1;
        cur = Some(m);
    }
    flush(&mut cur, &mut out);
    out
}

/// The ticks a side is to run ([`Taken::Run`]): `len` consecutive ticks from `first`, with
/// the bounds and deliveries of each in tick order, kept as they came in the messages (no
/// allocation per tick).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Ticks {
    first: u64,
    n: u64,
    bounds: Vec<(u64, f64)>,
    deliveries: Vec<(u64, StateSample)>,
}

impl Ticks {
    /// The first tick.
    pub fn first(&self) -> u64 {
        self.first
    }

    /// How many ticks.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// No tick to run (a message of 0 ticks).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Each tick in order: its index, the incoming bound it sets (the last one given for
    /// it) and its deliveries in delivery order. Bounds and deliveries outside the ticks,
    /// which [`crate::codec::decode`] refuses, are passed over.
    pub fn iter(&self) -> TickIter<'_> {
        TickIter {
            t: self,
            k: self.first,
            b: 0,
            d: 0,
        }
    }

    /// Consecutive tick orders in this form (None if they are not consecutive).
    pub fn from_orders(orders: &[TickOrder]) -> Option<Self> {
        let first = orders.first().map_or(0, |o| o.k);
        let mut t = Ticks {
            first,
            ..Ticks::default()
        };
        for (i, o) in orders.iter().enumerate() {
            if o.k != first.checked_add(i as u64)? {
                return None;
            }
            if let Some(b) = o.bound_s {
                t.bounds.push((o.k, b));
            }
            t.deliveries.extend(o.deliveries.iter().map(|d| (o.k, *d)));
        }
        t.n = orders.len() as u64;
        Some(t)
    }

    /// The same as one [`TickOrder`] per tick.
    pub fn orders(&self) -> Vec<TickOrder> {
        self.iter()
            .map(|(k, bound_s, d)| TickOrder {
                k,
                bound_s,
                deliveries: d.iter().map(|(_, s)| *s).collect(),
            })
            .collect()
    }
}

/// [`Ticks::iter`].
#[derive(Debug)]
pub struct TickIter<'a> {
    t: &'a Ticks,
    k: u64,
    b: usize,
    d: usize,
}

impl<'a> Iterator for TickIter<'a> {
    type Item = (u64, Option<f64>, &'a [(u64, StateSample)]);

    fn next(&mut self) -> Option<Self::Item> {
        if self.k >= self.t.first.saturating_add(self.t.n) {
            return None;
        }
        let k = self.k;
        self.k += 1;
        let mut bound = None;
        while let Some(&(at, b)) = self.t.bounds.get(self.b) {
            if at > k {
                break;
            }
            if at == k {
                bound = Some(b);
            }
            self.b += 1;
        }
        while self.t.deliveries.get(self.d).is_some_and(|(at, _)| *at < k) {
            self.d += 1;
        }
        let start = self.d;
        while self
            .t
            .deliveries
            .get(self.d)
            .is_some_and(|(at, _)| *at == k)
        {
            self.d += 1;
        }
        Some((k, bound, &self.t.deliveries[start..self.d]))
    }
}

/// What a side makes of a [`Steps`] message ([`Intake::take`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Taken {
    /// The next message: run these ticks, in order (none for a message of 0 ticks).
    Run(Ticks),
    /// A copy of one taken before (the emulator sends again after a silence).
    Copy,
    /// Orders are missing before it (one was lost): dropped; the emulator sends them all
    /// again after a silence.
    Gap,
    /// Its first tick is not the side's next one although its order is: refused.
    WrongTick,
}

/// A side's end of [`pack`]: takes the emulator's messages in order and turns them back
/// into tick orders.
#[derive(Debug, Default)]
pub struct Intake {
    next_order: u64,
    /// What messages of 0 ticks carried for the tick the next one runs.
    carried: Ticks,
}

impl Intake {
    /// Messages taken so far (what the side's [`crate::codec::States`] say in `orders`).
    pub fn orders(&self) -> u64 {
        self.next_order
    }

    /// Takes `m` for a side whose next step is `next_tick`.
    pub fn take(&mut self, m: Steps, next_tick: u64) -> Taken {
        if m.order < self.next_order {
            return Taken::Copy;
        }
        if m.order > self.next_order {
            return Taken::Gap;
        }
        if m.k != next_tick {
            return Taken::WrongTick;
        }
        self.next_order += 1;
        // What a message of 0 ticks carried comes first (the same tick, in order).
        let c = &mut self.carried;
        if c.bounds.is_empty() {
            c.bounds = m.bounds;
        } else {
            c.bounds.extend(m.bounds);
        }
        if c.deliveries.is_empty() {
            c.deliveries = m.deliveries;
        } else {
            c.deliveries.extend(m.deliveries);
        }
        if m.ticks == 0 {
            return Taken::Run(Ticks {
                first: m.k,
                ..Ticks::default()
            });
        }
        let mut run = std::mem::take(c);
        (run.first, run.n) = (m.k, m.ticks);
        Taken::Run(run)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::rng::Rng;
    use crate::side::Side;
    use crate::sim::{self};
    use crate::who::Role;
    use proptest::prelude::*;

    /// Runs `scn` as the emulator and two sides would, in one process: at each turn a
    /// randomly chosen side runs every tick it has been issued and hands its samples back,
    /// and the emulator issues what it can. Returns both logs as CSV and the channel stats.
    fn run_lookahead(
        scn: &Scenario,
        limit: Option<u64>,
        seed: u64,
    ) -> (Vec<u8>, Vec<u8>, String, LookaheadStats) {
        run_lookahead_live(scn, limit, seed, None).0
    }

    /// [`run_lookahead`] with the live change `live.1` queued at turn `live.0`; also
    /// returns the tick it applied at.
    #[allow(clippy::type_complexity)]
    fn run_lookahead_live(
        scn: &Scenario,
        limit: Option<u64>,
        seed: u64,
        live: Option<(u64, &str)>,
    ) -> ((Vec<u8>, Vec<u8>, String, LookaheadStats), Option<u64>) {
        let mut live_tick = None;
        let mut la = Lookahead::new(scn, limit).unwrap();
        let mut sides = [Side::new(scn, Role::Master), Side::new(scn, Role::Slave)];
        // What is on its way to each side: the emulator's messages, encoded.
        let mut inbox: [Vec<Vec<u8>>; 2] = [Vec::new(), Vec::new()];
        let mut intake = [Intake::default(), Intake::default()];
        let mut order = [0u64; 2];
        let mut outbox: [Vec<StateSample>; 2] = [vec![sides[0].sample()], vec![sides[1].sample()]];
        let mut rng = Rng::derive(seed, 7);
        let mut turns = 0u64;
        let mut orders = Ticks::default();
        while !(la.all_issued() && inbox.iter().all(Vec::is_empty)) {
            turns += 1;
            assert!(turns < 10 * scn.steps() + 100, "no progress");
            if let Some((at, text)) = live {
                if turns == at {
                    let tick = la.live_tick();
                    let changes = crate::channel::schedule::parse_live(
                        text,
                        tick,
                        &crate::channel::schedule::ChangeSource::live(),
                    )
                    .unwrap();
                    la.net.queue_live(changes).unwrap();
                    live_tick = Some(tick);
                }
            }
            // The emulator takes whatever samples arrived, in a random amount.
            for (i, out) in outbox.iter_mut().enumerate() {
                let take = (rng.uniform() * (out.len() + 1) as f64) as usize;
                for s in out.drain(..take.min(out.len())) {
                    la.offer(i, &s);
                }
            }
            for (r, q) in inbox.iter_mut().enumerate() {
                la.issue(r, 1 + (rng.uniform() * 700.0) as u64, &mut orders);
                for m in pack(
                    &orders,
                    scn.dt_s,
                    scn.controller.kind.layout(),
                    2,
                    &mut order[r],
                    la.pushed(r),
                ) {
                    q.push(crate::codec::encode_steps(&m).unwrap());
                }
            }
            let i = usize::from(rng.uniform() < 0.5);
            for b in std::mem::take(&mut inbox[i]) {
                let crate::codec::Message::Steps(m) = crate::codec::decode(&b).unwrap() else {
                    panic!("not a Steps message")
                };
                let side = &mut sides[i];
                let Taken::Run(ticks) = intake[i].take(m, side.step_index()) else {
                    panic!("a message out of order")
                };
                for o in ticks.orders() {
                    assert_eq!(o.k, side.step_index());
                    if let Some(b) = o.bound_s {
                        side.incoming_bound(side.time(), b);
                    }
                    for d in &o.deliveries {
                        side.receive(d);
                    }
                    side.step();
                    outbox[i].push(side.sample());
                }
            }
        }
        assert_eq!(
            la.settle(),
            0,
            "a delivery came out after its tick was issued"
        );
        let stats =
            serde_json::to_string(&[la.net.to_slave.stats(), la.net.to_master.stats()]).unwrap();
        (
            (
                sides[0].log.to_csv(),
                sides[1].log.to_csv(),
                stats,
                la.stats(),
            ),
            live_tick,
        )
    }

    #[test]
    fn ticks_give_each_tick_its_bound_and_deliveries() {
        let d = |seq| StateSample::state(seq, 0.0, [0.0; 2], [0.0; 2]);
        let t = Ticks {
            first: 10,
            n: 4,
            bounds: vec![(10, 0.5), (12, 0.25), (12, 0.125)],
            deliveries: vec![(10, d(1)), (10, d(2)), (13, d(3))],
        };
        assert_eq!((t.first(), t.len(), t.is_empty()), (10, 4, false));
        let got: Vec<(u64, Option<f64>, Vec<u64>)> = t
            .iter()
            .map(|(k, b, ds)| (k, b, ds.iter().map(|(_, s)| s.seq).collect()))
            .collect();
        assert_eq!(
            got,
            vec![
                (10, Some(0.5), vec![1, 2]),
                (11, None, vec![]),
                // A later bound of the same tick replaces an earlier one.
                (12, Some(0.125), vec![]),
                (13, None, vec![3]),
            ]
        );
        assert_eq!(t.orders().len(), 4);
        assert!(Ticks::default().is_empty());
        assert_eq!(Ticks::default().iter().count(), 0);
    }

    #[test]
    fn packed_orders_come_back_whole_even_past_one_message() {
        let d = StateSample::state(1, 0.001, [0.5; 2], [0.25; 2]);
        let mut orders: Vec<TickOrder> = (10..2010)
            .map(|k| TickOrder {
                k,
                bound_s: (k % 700 == 0).then_some(0.5),
                deliveries: vec![StateSample { seq: k, ..d }],
            })
            .collect();
        // A tick with 3000 deliveries: three messages' worth.
        orders[5].deliveries = (0..3000).map(|i| StateSample { seq: i, ..d }).collect();
        let mut order = 4;
        let ticks = Ticks::from_orders(&orders).unwrap();
        assert_eq!(ticks.orders(), orders);
        let msgs = pack(&ticks, 0.001, Layout::State, 2, &mut order, 77);
        assert!(msgs.len() >= 5, "{}", msgs.len());
        let mut intake = Intake {
            next_order: 4,
            ..Intake::default()
        };
        let mut back = Vec::new();
        for m in msgs {
            let b = crate::codec::encode_steps(&m).unwrap();
            assert!(b.len() <= SEND_MESSAGE_BYTES);
            let crate::codec::Message::Steps(m) = crate::codec::decode(&b).unwrap() else {
                panic!("not a Steps")
            };
            assert_eq!(m.received, 77);
            let next = back.last().map_or(10, |o: &TickOrder| o.k + 1);
            match intake.take(m.clone(), next) {
                Taken::Run(v) => back.extend(v.orders()),
                other => panic!("{other:?}"),
            }
            // A copy is told apart and changes nothing.
            assert_eq!(intake.take(m, next), Taken::Copy);
        }
        assert_eq!(back, orders);
        assert_eq!(order, intake.orders());
    }

    fn reference(scn: &Scenario) -> (Vec<u8>, Vec<u8>, String) {
        let out = sim::run(scn).unwrap();
        let s = &out.summary;
        let stats =
            serde_json::to_string(&[s.channel_to_slave.clone(), s.channel_to_master.clone()])
                .unwrap();
        (out.master.log.to_csv(), out.slave.log.to_csv(), stats)
    }

    fn first_difference(a: &[u8], b: &[u8]) {
        let (a, b) = (String::from_utf8_lossy(a), String::from_utf8_lossy(b));
        for (i, (x, y)) in a.lines().zip(b.lines()).enumerate() {
            if x != y {
                eprintln!("row {i}:\n{x}\n{y}");
                return;
            }
        }
    }

    fn scenario(sets: &[&str]) -> Scenario {
        let mut v: Vec<String> = vec!["duration_s=2.0".into()];
        v.extend(sets.iter().map(|s| s.to_string()));
        Scenario::load(None, &v).unwrap()
    }

    #[test]
    fn a_constant_delay_runs_half_a_second_ahead() {
        let scn = scenario(&[]);
        let (m, s, st) = reference(&scn);
        let (lm, ls, lst, stats) = run_lookahead(&scn, None, 1);
        assert!(m == lm && s == ls, "logs differ from teleop sim");
        assert_eq!(st, lst);
        assert_eq!(stats.max_ahead, 500, "{stats:?}");
    }

    #[test]
    fn a_live_change_applies_at_the_first_tick_not_issued_and_replays() {
        // A decrease: a tick issued ahead under the old delay must not be reached by it.
        let mut ticks = Vec::new();
        for (turn, seed) in [(1, 4), (2, 5), (3, 6), (5, 7)] {
            let scn = scenario(&["duration_s=8"]);
            let ((lm, ls, _, _), tick) = run_lookahead_live(
                &scn,
                None,
                seed,
                Some((turn, "channel.delay_ms=20\nchannel.to_master.outage_s=0.2")),
            );
            let tick = tick.unwrap();
            assert!(tick < scn.steps(), "{tick}");
            ticks.push(tick);
            let at_s = tick as f64 * scn.dt_s;
            let replay = scenario(&["duration_s=8", &format!(
                "channel.schedule=[{{at_s={at_s}, direction=\"both\", set={{delay_ms=20}}}}, {{at_s={at_s}, direction=\"to_master\", outage_s=0.2}}]"
            )]);
            let (m, s, _) = reference(&replay);
            assert!(
                m == lm && s == ls,
                "turn {turn}: the live change does not replay at tick {tick}"
            );
        }
        // Some of them in the middle of the run, ahead of the other side's samples.
        assert!(ticks.iter().filter(|&&t| t > 500).count() >= 2, "{ticks:?}");
    }

    #[test]
    fn zero_delay_is_the_per_tick_exchange() {
        let scn = scenario(&["channel.delay_ms=0"]);
        let (m, s, _) = reference(&scn);
        let (lm, ls, _, stats) = run_lookahead(&scn, None, 2);
        first_difference(&m, &lm);
        assert!(m == lm && s == ls, "logs differ from teleop sim");
        assert_eq!(stats.max_ahead, 0, "{stats:?}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Any channel the scenario can describe, a schedule of changes, any interleaving
        /// of the three parties: the logs and channel counters equal `teleop sim`'s.
        #[test]
        fn logs_equal_sim_for_any_channel_and_interleaving(
            delay in prop::sample::select(vec![0.0, 0.3, 1.0, 20.0, 150.0, 500.0]),
            jitter in prop::sample::select(vec!["none", "uniform", "normal", "laplace", "pareto"]),
            jitter_ms in prop::sample::select(vec![0.5, 5.0, 40.0]),
            rate in prop::sample::select(vec![0.0, 10.0, 3.0, 333.0]),
            rate_mode in prop::sample::select(vec!["latest", "drop"]),
            order in prop::sample::select(vec!["fifo", "reorder"]),
            loss in prop::sample::select(vec![0.0, 0.2]),
            step_at in 0.0f64..2.0,
            step_to in prop::sample::select(vec![0.0, 2.0, 80.0, 700.0]),
            outage in prop::sample::select(vec![0.001, 0.05, 0.4]),
            seed in 0u64..1000,
        ) {
            let sets = [
                format!("channel.delay_ms={delay}"),
                format!("channel.jitter.kind=\"{jitter}\""),
                format!("channel.jitter.ms={jitter_ms}"),
                format!("channel.rate_hz={rate}"),
                format!("channel.rate_mode=\"{rate_mode}\""),
                format!("channel.order=\"{order}\""),
                format!("channel.loss_p={loss}"),
                format!("seed={seed}"),
                format!("channel.schedule=[{{at_s={step_at:.3}, direction=\"to_slave\", set={{delay_ms={step_to}}}}}, {{at_s={:.3}, direction=\"both\", outage_s={outage}}}]", step_at / 2.0),
            ];
            let refs: Vec<&str> = sets.iter().map(String::as_str).collect();
            let scn = scenario(&refs);
            let (m, s, st) = reference(&scn);
            let (lm, ls, lst, _) = run_lookahead(&scn, None, seed);
            prop_assert!(m == lm, "master log differs");
            prop_assert!(s == ls, "slave log differs");
            prop_assert_eq!(st, lst);
        }
    }
}
