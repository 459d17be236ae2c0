//! `teleop proxy --config proxy.toml`: the channel emulator's impairments for any Zenoh
//! traffic. The proxy joins two Zenoh sides, `a` and `b`, that cannot see each other, and
//! forwards between them what its routes match (puts and deletes: payload, encoding,
//! attachment), each route through its own seeded [`Impairment`] (the very model of
//! `[channel.to_slave]`) with its schedule; unmatched traffic passes unimpaired or is
//! dropped. It runs in real time until Ctrl-C or `--duration-s`, then writes `proxy.json`.
//!
//! Loops: each side's subscriber (on `**`, remote publications only: the proxy never
//! takes back what it put itself) hands what arrives to one forwarding thread through a
//! bounded queue (overflow counted); that thread owns every route's impairment, pushes
//! arrivals, and puts each delivery on the other side at its time (sleep, then poll).
//!
//! [`Impairment`]: teleop_common::channel::Impairment

mod config;
mod control;
mod forward;
mod guard;
mod kit;
mod record;
mod send;

use anyhow::{Context, Result};
use config::{Proxy, Unmatched};
use forward::{Declared, Event, Forwarder};
use send::Data;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleop_common::channel::ChannelStats;
use teleop_common::stats::Quantiles;
use zenoh::key_expr::KeyExpr;
use zenoh::sample::{Locality, SampleKind};
use zenoh::Wait;

/// `teleop proxy --config FILE [--out proxy.json] [--duration-s S] [--check]`
#[derive(clap::Args, Debug, Clone)]
pub struct ProxyArgs {
    /// The proxy's configuration (docs/proxy.md).
    #[arg(long)]
    pub config: PathBuf,
    /// Where the report goes.
    #[arg(long, default_value = "proxy.json")]
    pub out: PathBuf,
    /// Stop after this many seconds (default: at Ctrl-C / SIGTERM).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Check the configuration and print the routes, then exit.
    #[arg(long)]
    pub check: bool,
    /// Where the live-control credentials go (default: `proxy-kit` next to `--out`).
    #[arg(long, value_name = "DIR")]
    pub kit: Option<PathBuf>,
    /// Record what passed into this MCAP file (one topic per route and direction).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
}

/// Messages waiting for the forwarding thread, per proxy.
const QUEUE: usize = 65_536;

#[derive(Debug, Serialize)]
struct LaneReport {
    route: String,
    key: String,
    direction: &'static str,
    configured: String,
    /// The impairment model's counters and achieved delays (arrival at the proxy to
    /// delivery), as `channel.json`'s.
    channel: ChannelStats,
    /// The replies to the queries it carried, on their way back (the same settings, their
    /// own streams).
    replies_channel: ChannelStats,
    /// What it forwarded and what it could not.
    #[serde(flatten)]
    counts: LaneCounts,
    /// How late the puts left against the model's delivery times, µs.
    release_lateness_us: Quantiles,
    /// The schedule's changes applied, in order.
    changes: Vec<AppliedChange>,
}

/// A lane's counts (`proxy.json`, per lane).
#[derive(Debug, Default, Clone, Copy, Serialize)]
struct LaneCounts {
    /// Puts and deletes put on the other side.
    pub(super) forwarded: u64,
    /// Queries asked on the other side.
    pub(super) queries: u64,
    /// Replies answered on this side.
    pub(super) replies: u64,
    /// Liveliness tokens declared on the other side.
    pub(super) tokens: u64,
    /// Messages larger than the other side takes (`max_message_bytes`): not forwarded.
    pub(super) oversize: u64,
    /// Puts, deletes, queries and tokens that came back through another proxy (the loop
    /// guard): not forwarded.
    pub(super) looped: u64,
    /// Puts the other side's session refused (a message too large for its transport, a
    /// closed session): not forwarded.
    pub(super) put_errors: u64,
}

#[derive(Debug, Clone, Serialize)]
struct AppliedChange {
    at_s: f64,
    change: String,
}

#[derive(Debug, Default, Clone, Copy, Serialize)]
struct UnmatchedCounts {
    passed: u64,
    dropped: u64,
    put_errors: u64,
    oversize: u64,
    looped: u64,
}

#[derive(Debug, Serialize)]
struct ProxyReport {
    config: String,
    seed: u64,
    default: Unmatched,
    ran_s: f64,
    routes: Vec<LaneReport>,
    unmatched_a_to_b: UnmatchedCounts,
    unmatched_b_to_a: UnmatchedCounts,
    /// Messages lost because the forwarding thread's queue was full.
    queue_overflow: u64,
    /// Keys of the proxy's own tokens it still follows, on sides a and b: the ones alive,
    /// or dropped and their echo not yet seen.
    own_tokens_tracked: [u64; 2],
    /// `--record`: the passages written to the MCAP file.
    #[serde(skip_serializing_if = "Option::is_none")]
    recorded: Option<u64>,
}

const SIDES: [&str; 2] = ["a", "b"];

fn dir_name(from: usize) -> &'static str {
    if from == 0 {
        "a_to_b"
    } else {
        "b_to_a"
    }
}

/// Runs the proxy.
pub fn run(a: ProxyArgs) -> Result<()> {
    let proxy = Proxy::load(&a.config)?;
    for r in &proxy.routes {
        println!(
            "route {}: {} {:?}: {}{}",
            r.name,
            r.key,
            r.direction,
            r.channel.describe(),
            if r.changes.is_empty() {
                String::new()
            } else {
                format!(", {} scheduled changes", r.changes.len())
            }
        );
    }
    println!("unmatched traffic: {:?}", proxy.default);
    if a.check {
        return Ok(());
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the runtime")?;
    let shutdown = teleop_shell::shutdown::Shutdown::on_signals_in_thread()
        .context("installing signal handlers")?;
    let mut sessions = Vec::new();
    let mut limits = [0u64; 2];
    for (i, (name, side)) in [("a", &proxy.a), ("b", &proxy.b)].into_iter().enumerate() {
        let cfg = side.config(&proxy.dir, name)?;
        limits[i] = side.limit(&cfg);
        let s = rt
            .block_on(async { zenoh::open(cfg).await })
            .map_err(|e| anyhow::anyhow!("opening side {name}'s session: {e}"))?;
        sessions.push(s);
    }
    let (tx, rx) = sync_channel::<Event>(QUEUE);
    let overflow = Arc::new(AtomicU64::new(0));
    let declared: Declared = Arc::new(Mutex::new([Default::default(), Default::default()]));
    let start = Instant::now();
    let start_unix_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let mut keep = Declarations::default();
    // The loop guard first (docs/proxy.md, "Loops"): the other proxies on each side, then
    // this one's presence there.
    let seen: guard::Shared = Default::default();
    let own: Vec<_> = sessions.iter().map(|s| s.zid()).collect();
    for (i, s) in sessions.iter().enumerate() {
        let (seen, own) = (seen.clone(), own.clone());
        let key = format!("{}/**", guard::PREFIX);
        let sub = s
            .liveliness()
            .declare_subscriber(key.as_str())
            .history(true)
            .callback(move |t| {
                let new = seen
                    .lock()
                    .ok()
                    .and_then(|mut g| g.token(i, t.key_expr().as_str(), t.kind()));
                if let Some(zid) = new.filter(|z| !own.contains(z)) {
                    println!("proxy: another proxy on side {} ({zid})", SIDES[i]);
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("following {key} on side {}: {e}", SIDES[i]))?;
        keep.tokens.push(sub);
    }
    for s in &sessions {
        let key = guard::presence_key(s.zid());
        let t = s
            .liveliness()
            .declare_token(key.as_str())
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring {key}: {e}"))?;
        keep.presence.push(t);
    }
    for (i, s) in sessions.iter().enumerate() {
        declare_side(&proxy, i, s, &tx, &overflow, &declared, start, &mut keep)?;
    }
    // Live control: on a session of its own (apart from both sides: a side's traffic
    // never reaches it, and its access control says who may change the channel).
    let mut control_session = None;
    if let Some(c) = &proxy.control {
        let kit = a.kit.clone().unwrap_or_else(|| {
            a.out
                .parent()
                .unwrap_or(std::path::Path::new(""))
                .join("proxy-kit")
        });
        let (cfg, operator) = kit::control_config(c, &proxy.dir, &kit)?;
        let session = rt
            .block_on(async { zenoh::open(cfg).await })
            .map_err(|e| anyhow::anyhow!("opening the control session: {e}"))?;
        control_session = Some(session.clone());
        let key = format!("{}/*/channel/*", c.prefix);
        let tx = tx.clone();
        let overflow = overflow.clone();
        let q = session
            .declare_queryable(key.as_str())
            .callback(move |query| {
                if tx.try_send(Event::Control(query)).is_err() {
                    overflow.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the control queryable {key}: {e}"))?;
        keep.queryables.push(q);
        match operator {
            Some(f) => println!(
                "proxy: live control on {key}, for the identity {} only: its configuration is {} (keep it private)",
                kit::OPERATOR,
                f.display()
            ),
            None => println!("proxy: live control on {key}"),
        }
    }
    println!(
        "proxy: ready ({} routes between a and b)",
        proxy.routes.len()
    );
    let until = a
        .duration_s
        .map(|s| start + Duration::from_secs_f64(s.max(0.0)));
    let report = Forwarder {
        proxy: &proxy,
        sessions: &sessions,
        rx,
        tx,
        start,
        until,
        shutdown: &shutdown,
        overflow: overflow.clone(),
        declared,
        seen,
        control_prefix: proxy.control.as_ref().map(|c| c.prefix.clone()),
        record: a.record.clone(),
        start_unix_ns,
        limits,
    }
    .run()?;
    let report = ProxyReport {
        config: a.config.display().to_string(),
        ..report
    };
    drop(keep);
    for s in sessions.into_iter().chain(control_session) {
        let _ = rt.block_on(async { s.close().await });
    }
    let json = serde_json::to_vec_pretty(&report)?;
    teleop_shell::rundir::write_atomic(&a.out, &json)
        .with_context(|| format!("writing {}", a.out.display()))?;
    for l in &report.routes {
        println!(
            "{} {}: sent {}, delivered {}, lost {}, rate-dropped {}, outage {}, forwarded {}, queries {}, replies {}, tokens {}, oversize {}, looped {}, put errors {} | delay p50 {:.3} / p99 {:.3} ms",
            l.route,
            l.direction,
            l.channel.sent,
            l.channel.delivered,
            l.channel.lost,
            l.channel.dropped_rate,
            l.channel.outage,
            l.counts.forwarded,
            l.counts.queries,
            l.counts.replies,
            l.counts.tokens,
            l.counts.oversize,
            l.counts.looped,
            l.counts.put_errors,
            l.channel.delay_ms.p50,
            l.channel.delay_ms.p99
        );
    }
    println!("proxy: report in {}", a.out.display());
    Ok(())
}

/// What the proxy declared on the sides (kept until the end).
#[derive(Default)]
struct Declarations {
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    tokens: Vec<zenoh::pubsub::Subscriber<()>>,
    queryables: Vec<zenoh::query::Queryable<()>>,
    presence: Vec<zenoh::liveliness::LivelinessToken>,
}

/// The key expressions the proxy listens to on side `side`: `**` (which matches every key
/// but those with a chunk starting with `@`, such as rmw_zenoh's `@ros2_lv/...` tokens),
/// plus each route key from this side that has such a chunk. With `default = "drop"`,
/// queryables only on the routes' keys (a catch-all would answer every query).
fn listened(proxy: &Proxy, side: usize, catch_all: bool) -> Vec<KeyExpr<'static>> {
    let mut keys: Vec<KeyExpr<'static>> = Vec::new();
    if catch_all {
        keys.push(KeyExpr::new("**").expect("a key expression"));
    }
    for r in &proxy.routes {
        let from_here = match r.direction {
            config::RouteDirection::AToB => side == 0,
            config::RouteDirection::BToA => side == 1,
            config::RouteDirection::Both => true,
        };
        let verbatim = r.key.as_str().split('/').any(|c| c.starts_with('@'));
        if from_here && (verbatim || !catch_all) {
            let k: KeyExpr<'static> = r.key.clone().into();
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
    }
    keys
}

#[allow(clippy::too_many_arguments)]
fn declare_side(
    proxy: &Proxy,
    i: usize,
    s: &zenoh::Session,
    tx: &SyncSender<Event>,
    overflow: &Arc<AtomicU64>,
    declared: &Declared,
    start: Instant,
    keep: &mut Declarations,
) -> Result<()> {
    let side = SIDES[i];
    let send = {
        let (tx, overflow) = (tx.clone(), overflow.clone());
        move |e: Event| {
            if tx.try_send(e).is_err() {
                overflow.fetch_add(1, Ordering::Relaxed);
            }
        }
    };
    let at = move || start.elapsed().as_nanos() as u64;
    // Data: every key (the catch-all) plus the verbatim route keys.
    for key in listened(proxy, i, true) {
        let send = send.clone();
        let sub = s
            .declare_subscriber(key.clone())
            .allowed_origin(Locality::Remote)
            .callback(move |sample| {
                send(Event::Data(
                    i,
                    at(),
                    Data {
                        key: sample.key_expr().clone().into_owned(),
                        kind: sample.kind(),
                        payload: sample.payload().clone(),
                        encoding: sample.encoding().clone(),
                        attachment: sample.attachment().cloned(),
                        source: sample.source_info().cloned(),
                        qos: (
                            sample.congestion_control(),
                            sample.priority(),
                            sample.express(),
                        ),
                        timestamp: sample.timestamp().cloned(),
                    },
                ))
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to {key} on side {side}: {e}"))?;
        keep.subscribers.push(sub);
    }
    // Liveliness tokens, but for the ones the proxy declared here itself.
    for key in listened(proxy, i, true) {
        let (send, declared) = (send.clone(), declared.clone());
        let sub = s
            .liveliness()
            .declare_subscriber(key.clone())
            .history(true)
            .callback(move |sample| {
                let k = sample.key_expr().clone().into_owned();
                if !forward::own_echo(&declared, i, k.as_str()) {
                    send(Event::Token(i, at(), k, sample.kind() == SampleKind::Put));
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("following the tokens of {key} on side {side}: {e}"))?;
        keep.tokens.push(sub);
    }
    // Queries: the catch-all when unmatched traffic passes, else the routes' keys.
    for key in listened(proxy, i, proxy.default == Unmatched::Pass) {
        let send = send.clone();
        let q = s
            .declare_queryable(key.clone())
            .complete(true)
            .allowed_origin(Locality::Remote)
            .callback(move |query| send(Event::Query(i, at(), query, None)))
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the queryable {key} on side {side}: {e}"))?;
        keep.queryables.push(q);
    }
    Ok(())
}
