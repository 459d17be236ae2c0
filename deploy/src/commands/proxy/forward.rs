//! The forwarding thread: every route's lanes (one per direction it carries), what comes
//! in from the sides' callbacks, and what goes out at its time.
//!
//! - **Puts and deletes** go through the lane's [`Impairment`] and are put on the other
//!   side at their delivery time, with their payload, encoding and attachment.
//! - **Queries** go through the lane's impairment too; when one is delivered the proxy
//!   asks the other side the same (selector, payload, encoding, attachment) and each reply
//!   comes back through the lane's *reply* impairment (the same settings, its own seeded
//!   streams) before it answers the original query; the query ends once its last reply
//!   is through. The proxy asks every queryable of the other side (`All`, no
//!   consolidation: the original querier consolidates) and declares its own queryables
//!   complete (rmw_zenoh's service clients ask only complete ones).
//! - **Liveliness tokens** are declared on the other side the route's delay (`delay_ms`
//!   in force) after they appeared, and undeclared the same delay after they went: never
//!   lost, never reordered, so the other side's discovery sees the same graph, late.

use super::config::{Proxy, RouteDirection, Unmatched};
use super::send::{answer, describe, put, size, Carried, Data};
use super::{AppliedChange, LaneCounts, LaneReport, ProxyReport, UnmatchedCounts};
use anyhow::Result;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleop_common::channel::{Delivery, Impairment};
use teleop_common::stats::Hist;
use zenoh::key_expr::KeyExpr;
use zenoh::liveliness::LivelinessToken;
use zenoh::query::{ConsolidationMode, Query, QueryTarget, Reply};
use zenoh::sample::{Locality, SourceInfo};
use zenoh::{Session, Wait};

/// How long a forwarded query waits for its replies on the other side. The querier's own
/// timeout is not on the wire, and rmw_zenoh's service clients never time out (an
/// action's `get_result` waits until the goal ends): a query ends when the other side's
/// queryables have all answered, or after this.
const FORWARDED_QUERY_TIMEOUT: Duration = Duration::from_secs(24 * 3600);

/// What comes in from a side's callbacks.
pub(super) enum Event {
    Data(usize, u64, Data),
    /// A token appeared (`true`) or went on side `usize`.
    Token(usize, u64, KeyExpr<'static>, bool),
    /// A query, and the loop guard's stamp once the forwarding thread admitted it.
    Query(usize, u64, Query, Option<SourceInfo>),
    /// A reply to the query the proxy forwarded on lane `usize`.
    Reply(usize, u64, Query, Reply),
    /// A live-control query (`PREFIX/ROUTE/channel/config|set`).
    Control(Query),
}

/// One route's one direction.
pub(super) struct Lane {
    pub(super) route: usize,
    from: usize,
    pub(super) imp: Impairment<Carried>,
    /// The replies to the queries this lane carried, going back.
    pub(super) back: Impairment<Carried>,
    next_change: usize,
    counts: LaneCounts,
    lateness: Hist,
}

/// The keys of the tokens the proxy itself declared, per side, each with the number of
/// echoes still to come (one when it declares a token, one when it drops it): its own
/// liveliness subscriber on that side ignores them (no echo) and forgets a key once its
/// last echo came, so the map holds only the tokens alive or going, however many come
/// and go in a long run ([`own_echo`]).
pub(super) type Declared = Arc<Mutex<[HashMap<String, u32>; 2]>>;

/// Whether a liveliness sample of `key` on side `side` is the echo of a token the proxy
/// declared or dropped there itself; counts it off.
pub(super) fn own_echo(declared: &Declared, side: usize, key: &str) -> bool {
    let Ok(mut d) = declared.lock() else {
        return false;
    };
    let Some(n) = d[side].get_mut(key) else {
        return false;
    };
    *n = n.saturating_sub(1);
    if *n == 0 {
        d[side].remove(key);
    }
    true
}

/// Expects one more echo of `key` on side `side`.
fn expect_echo(declared: &Declared, side: usize, key: &str) {
    if let Ok(mut d) = declared.lock() {
        *d[side].entry(key.to_string()).or_insert(0) += 1;
    }
}

pub(super) struct Forwarder<'a> {
    pub proxy: &'a Proxy,
    pub sessions: &'a [Session],
    pub rx: Receiver<Event>,
    pub tx: SyncSender<Event>,
    pub start: Instant,
    pub until: Option<Instant>,
    pub shutdown: &'a teleop_shell::shutdown::Shutdown,
    pub overflow: Arc<AtomicU64>,
    pub declared: Declared,
    /// The loop guard: the proxies on each side.
    pub seen: super::guard::Shared,
    /// The live-control queryables' key prefix.
    pub control_prefix: Option<String>,
    /// `--record`: what passed, into an MCAP file.
    pub record: Option<std::path::PathBuf>,
    /// UNIX time at `start`, ns.
    pub start_unix_ns: u64,
    /// Per side, the largest message it takes, bytes.
    pub limits: [u64; 2],
}

fn lanes(proxy: &Proxy) -> Result<Vec<Lane>> {
    let mut out = Vec::new();
    for (i, r) in proxy.routes.iter().enumerate() {
        let froms: &[usize] = match r.direction {
            RouteDirection::AToB => &[0],
            RouteDirection::BToA => &[1],
            RouteDirection::Both => &[0, 1],
        };
        for &from in froms {
            // Each lane its own streams, fixed by the seed, the route's place and the way.
            let seed = |back: u64| {
                proxy.seed.wrapping_add(
                    ((i as u64) << 2 | (from as u64) << 1 | back)
                        .wrapping_mul(0x9E37_79B9_7F4A_7C15),
                )
            };
            let imp = |back| {
                Impairment::new(&r.channel, r.trace.clone(), seed(back))
                    .map_err(|e| anyhow::anyhow!("route {}: {e}", r.name))
            };
            out.push(Lane {
                route: i,
                from,
                imp: imp(0)?,
                back: imp(1)?,
                next_change: 0,
                counts: LaneCounts::default(),
                lateness: Hist::new(),
            });
        }
    }
    Ok(out)
}

/// A token's change due on side `to` at `at_ns`.
struct TokenChange {
    to: usize,
    key: KeyExpr<'static>,
    alive: bool,
    lane: Option<usize>,
}

impl Forwarder<'_> {
    pub(super) fn now_ns(&self) -> u64 {
        self.start.elapsed().as_nanos() as u64
    }

    /// Asks side `1 − from` what `q` asks (its selector, payload, encoding and
    /// attachment; every remote queryable, no consolidation), each reply to `on_reply`.
    fn ask_with(
        &self,
        from: usize,
        q: &Query,
        stamp: SourceInfo,
        on_reply: impl Fn(Reply) + Send + Sync + 'static,
    ) -> bool {
        let mut get = self.sessions[1 - from]
            .get(q.selector())
            .allowed_destination(Locality::Remote)
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(FORWARDED_QUERY_TIMEOUT)
            .source_info(stamp);
        if let Some(p) = q.payload() {
            get = get.payload(p.clone());
        }
        if let Some(e) = q.encoding() {
            get = get.encoding(e.clone());
        }
        if let Some(a) = q.attachment() {
            get = get.attachment(a.clone());
        }
        get.callback(on_reply).wait().is_ok()
    }

    /// Asks the other side the query `q` carried on lane `li`; its replies come back as
    /// events, to go through the lane's reply impairment (the callback holds the query
    /// until the last one).
    fn ask(&self, li: usize, from: usize, q: Query, stamp: SourceInfo) -> bool {
        let (tx, start, overflow) = (self.tx.clone(), self.start, self.overflow.clone());
        let held = q.clone();
        self.ask_with(from, &q, stamp, move |reply| {
            let at = start.elapsed().as_nanos() as u64;
            if tx
                .try_send(Event::Reply(li, at, held.clone(), reply))
                .is_err()
            {
                overflow.fetch_add(1, Ordering::Relaxed);
            }
        })
    }

    pub(super) fn run(self) -> Result<ProxyReport> {
        let proxy = self.proxy;
        let mut lanes = lanes(proxy)?;
        let mut applied: Vec<Vec<AppliedChange>> = vec![Vec::new(); lanes.len()];
        let mut unmatched = [UnmatchedCounts::default(); 2];
        let mut seq = 0u64;
        let mut out: Vec<Delivery<Carried>> = Vec::new();
        // Token changes by due time (ns, then arrival order), and the tokens held.
        let mut due_tokens: BTreeMap<(u64, u64), TokenChange> = BTreeMap::new();
        // Each mirrored token with its loop-guard marker (dropped in this order).
        let mut held: HashMap<(usize, String), (LivelinessToken, LivelinessToken)> = HashMap::new();
        // Per side, the tokens not mirrored because they are mirrors from the other side.
        let mut skipped: [HashSet<String>; 2] = Default::default();
        let mut stamps = super::guard::Stamps::new([self.sessions[0].id(), self.sessions[1].id()]);
        let mut token_seq = 0u64;
        let mut recorder = match &self.record {
            Some(path) => {
                let topics: Vec<String> = lanes
                    .iter()
                    .map(|l| {
                        format!(
                            "/proxy/{}/{}",
                            proxy.routes[l.route].name,
                            super::dir_name(l.from)
                        )
                    })
                    .collect();
                Some(super::record::Recorder::new(
                    path,
                    &topics,
                    self.start_unix_ns,
                )?)
            }
            None => None,
        };
        loop {
            if self.shutdown.is_requested() || self.until.is_some_and(|u| Instant::now() >= u) {
                break;
            }
            // The schedules' changes due by now, in every lane (an outage starts on time
            // with no traffic).
            let now = self.now_ns();
            for (li, l) in lanes.iter_mut().enumerate() {
                let r = &proxy.routes[l.route];
                while let Some(c) = r.changes.get(l.next_change).filter(|c| c.at_ns <= now) {
                    l.next_change += 1;
                    if let Some((cfg, trace)) = &c.channel {
                        for imp in [&mut l.imp, &mut l.back] {
                            imp.reconfigure(c.at_ns, cfg, trace.clone())
                                .map_err(|e| anyhow::anyhow!("route {}: {e}", r.name))?;
                        }
                    }
                    if let Some(d) = c.outage_ns {
                        l.imp.outage(c.at_ns, d);
                        l.back.outage(c.at_ns, d);
                    }
                    applied[li].push(AppliedChange {
                        at_s: now as f64 / 1e9,
                        change: c.text.clone(),
                    });
                }
            }
            // Deliveries due.
            for (li, l) in lanes.iter_mut().enumerate() {
                let from = l.from;
                for back in [false, true] {
                    let imp = if back { &mut l.back } else { &mut l.imp };
                    imp.poll(self.now_ns(), &mut out);
                    for d in out.drain(..) {
                        let released = self.now_ns();
                        let late = released.saturating_sub(d.deliver_ns);
                        if let Some(r) = recorder.as_mut() {
                            let (key, kind, size) = describe(&d.payload);
                            r.log(li, &key, kind, size, d.sent_ns, d.deliver_ns, released);
                        }
                        let ok = match d.payload {
                            Carried::Data(m) if size(&m) > self.limits[1 - from] => {
                                l.counts.oversize += 1;
                                true
                            }
                            Carried::Data(m) => {
                                l.counts.forwarded += 1;
                                put(&self.sessions[1 - from], m)
                            }
                            Carried::Query(q, stamp) => {
                                l.counts.queries += 1;
                                self.ask(li, from, q, stamp)
                            }
                            Carried::Reply(q, r) => {
                                l.counts.replies += 1;
                                answer(&q, &r)
                            }
                        };
                        l.lateness.record_ns(late);
                        if !ok {
                            l.counts.put_errors += 1;
                        }
                    }
                }
            }
            // Tokens due.
            let now = self.now_ns();
            while let Some(e) = due_tokens.first_entry() {
                if e.key().0 > now {
                    break;
                }
                let c = e.remove();
                let name = c.key.to_string();
                if c.alive {
                    expect_echo(&self.declared, c.to, &name);
                    let origin = self
                        .seen
                        .lock()
                        .ok()
                        .and_then(|g| g.origin(1 - c.to, &name));
                    let origin = origin.unwrap_or_else(|| self.sessions[1 - c.to].zid());
                    let marker = super::guard::marker_key(origin, &name);
                    let liveliness = self.sessions[c.to].liveliness();
                    let declared = liveliness.declare_token(marker).wait().and_then(|m| {
                        liveliness
                            .declare_token(c.key.clone())
                            .wait()
                            .map(|t| (t, m))
                    });
                    match declared {
                        Ok(t) => {
                            held.insert((c.to, name), t);
                            if let Some(li) = c.lane {
                                lanes[li].counts.tokens += 1;
                            }
                        }
                        Err(_) => {
                            // No token, no echo.
                            own_echo(&self.declared, c.to, &name);
                            match c.lane {
                                Some(li) => lanes[li].counts.put_errors += 1,
                                None => unmatched[1 - c.to].put_errors += 1,
                            }
                        }
                    }
                } else {
                    // Dropping the token undeclares it: its echo, which may come before
                    // the drop returns, is ours too.
                    if let Some(t) = held.remove(&(c.to, name.clone())) {
                        expect_echo(&self.declared, c.to, &name);
                        drop(t);
                    }
                }
            }
            let next = lanes
                .iter()
                .flat_map(|l| [l.imp.next_event_ns(), l.back.next_event_ns()])
                .flatten()
                .min();
            let next_change = lanes
                .iter()
                .filter_map(|l| {
                    proxy.routes[l.route]
                        .changes
                        .get(l.next_change)
                        .map(|c| c.at_ns)
                })
                .min();
            let next_token = due_tokens.keys().next().map(|k| k.0);
            let target = [next, next_change, next_token].into_iter().flatten().min();
            let wait = target.map_or(Duration::from_millis(20), |t| {
                Duration::from_nanos(t.saturating_sub(self.now_ns())).min(Duration::from_millis(20))
            });
            let got = if wait.is_zero() {
                self.rx.try_recv().map_err(|_| RecvTimeoutError::Timeout)
            } else {
                self.rx.recv_timeout(wait)
            };
            let first = match got {
                Ok(e) => Some(e),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => break,
            };
            let events: Vec<Event> = first
                .into_iter()
                .chain(std::iter::from_fn(|| self.rx.try_recv().ok()))
                .collect();
            for ev in events {
                let (from, key) = match &ev {
                    Event::Data(f, _, m) => (*f, m.key.clone()),
                    Event::Token(f, _, k, _) => (*f, k.clone()),
                    Event::Query(f, _, q, _) => (*f, q.key_expr().clone()),
                    Event::Reply(li, at, q, r) => {
                        seq += 1;
                        lanes[*li]
                            .back
                            .push(*at, seq, Carried::Reply(q.clone(), r.clone()));
                        continue;
                    }
                    Event::Control(q) => {
                        self.control(q, &mut lanes, &mut applied);
                        continue;
                    }
                };
                let lane = lanes
                    .iter()
                    .position(|l| l.from == from && proxy.routes[l.route].key.intersects(&key));
                // The loop guard: what came back through another proxy goes no further.
                let mut looped = |lanes: &mut [Lane]| match lane {
                    Some(li) => lanes[li].counts.looped += 1,
                    None => unmatched[from].looped += 1,
                };
                let seen = self.seen.lock().unwrap_or_else(|e| e.into_inner());
                let ev = match ev {
                    Event::Data(f, at, m) => match stamps.admit(&seen, from, m.source.as_ref()) {
                        Some(s) => Event::Data(
                            f,
                            at,
                            Data {
                                source: Some(s),
                                ..m
                            },
                        ),
                        None => {
                            looped(&mut lanes);
                            continue;
                        }
                    },
                    Event::Query(f, at, q, _) => match stamps.admit(&seen, from, q.source_info()) {
                        Some(s) => Event::Query(f, at, q, Some(s)),
                        None => {
                            looped(&mut lanes);
                            continue;
                        }
                    },
                    Event::Token(_, _, k, true) if seen.mirrored(from, k.as_str()) => {
                        skipped[from].insert(k.to_string());
                        looped(&mut lanes);
                        continue;
                    }
                    Event::Token(_, _, k, false) if skipped[from].remove(k.as_str()) => continue,
                    ev => ev,
                };
                drop(seen);
                match (ev, lane) {
                    (Event::Token(_, at, key, alive), lane) => {
                        if lane.is_none() && proxy.default == Unmatched::Drop {
                            unmatched[from].dropped += 1;
                            continue;
                        }
                        let delay_ns = lane.map_or(0, |li| {
                            (lanes[li].imp.config().delay_ms * 1e6).round() as u64
                        });
                        if lane.is_none() {
                            unmatched[from].passed += 1;
                        }
                        token_seq += 1;
                        due_tokens.insert(
                            (at.saturating_add(delay_ns), token_seq),
                            TokenChange {
                                to: 1 - from,
                                key,
                                alive,
                                lane,
                            },
                        );
                    }
                    (Event::Data(_, at, m), Some(li)) => {
                        seq += 1;
                        lanes[li].imp.push(at, seq, Carried::Data(m));
                    }
                    (Event::Query(_, at, q, Some(stamp)), Some(li)) => {
                        seq += 1;
                        lanes[li].imp.push(at, seq, Carried::Query(q, stamp));
                    }
                    (Event::Data(_, _, m), None)
                        if proxy.default == Unmatched::Pass && size(&m) > self.limits[1 - from] =>
                    {
                        unmatched[from].oversize += 1;
                    }
                    (Event::Data(_, _, m), None) => match proxy.default {
                        Unmatched::Pass => {
                            if put(&self.sessions[1 - from], m) {
                                unmatched[from].passed += 1;
                            } else {
                                unmatched[from].put_errors += 1;
                            }
                        }
                        Unmatched::Drop => unmatched[from].dropped += 1,
                    },
                    // Only routes' queryables (and, passing, the catch-all) take queries.
                    (Event::Query(_, _, q, Some(stamp)), None) => match proxy.default {
                        Unmatched::Pass => {
                            unmatched[from].passed += 1;
                            let _ = self.ask_unmatched(from, q, stamp);
                        }
                        Unmatched::Drop => unmatched[from].dropped += 1,
                    },
                    // (A query always has its stamp here.)
                    (Event::Query(_, _, _, None), _)
                    | (Event::Reply(..), _)
                    | (Event::Control(_), _) => {}
                }
            }
        }
        let ran_s = self.start.elapsed().as_secs_f64();
        let recorded = match recorder.as_mut() {
            Some(r) => {
                r.finish()?;
                Some(r.recorded)
            }
            None => None,
        };
        Ok(ProxyReport {
            recorded,
            config: String::new(),
            seed: proxy.seed,
            default: proxy.default,
            ran_s,
            routes: lanes
                .iter()
                .zip(applied)
                .map(|(l, changes)| {
                    let r = &proxy.routes[l.route];
                    LaneReport {
                        route: r.name.clone(),
                        key: r.key.to_string(),
                        direction: super::dir_name(l.from),
                        configured: r.channel.describe(),
                        channel: l.imp.stats(),
                        replies_channel: l.back.stats(),
                        counts: l.counts,
                        release_lateness_us: l.lateness.quantiles_us(),
                        changes,
                    }
                })
                .collect(),
            unmatched_a_to_b: unmatched[0],
            unmatched_b_to_a: unmatched[1],
            queue_overflow: self.overflow.load(Ordering::Relaxed),
            own_tokens_tracked: self
                .declared
                .lock()
                .map_or([0, 0], |d| [d[0].len() as u64, d[1].len() as u64]),
        })
    }

    /// An unmatched query, passing: asked on the other side at once, each reply answered
    /// as it comes (on Zenoh's threads).
    fn ask_unmatched(&self, from: usize, q: Query, stamp: SourceInfo) -> bool {
        let held = q.clone();
        self.ask_with(from, &q, stamp, move |reply| {
            let _ = answer(&held, &reply);
        })
    }
}
