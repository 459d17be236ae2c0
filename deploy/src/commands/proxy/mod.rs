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

mod config;

use anyhow::{Context, Result};
use config::{Proxy, RouteDirection, Unmatched};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_common::channel::{ChannelStats, Delivery, Impairment};
use teleop_common::stats::{Hist, Quantiles};
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::key_expr::KeyExpr;
use zenoh::sample::{Locality, SampleKind};
use zenoh::{Session, Wait};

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
}

/// Messages waiting for the forwarding thread, per proxy.
const QUEUE: usize = 65_536;

/// What the proxy carries.
#[derive(Debug, Clone)]
struct Msg {
    key: KeyExpr<'static>,
    kind: SampleKind,
    payload: ZBytes,
    encoding: Encoding,
    attachment: Option<ZBytes>,
}

/// One route's one direction.
struct Lane {
    route: usize,
    from: usize,
    imp: Impairment<Msg>,
    next_change: usize,
    forwarded: u64,
    put_errors: u64,
    /// Actual put time minus the model's delivery time, µs.
    lateness: Hist,
}

#[derive(Debug, Serialize)]
struct LaneReport {
    route: String,
    key: String,
    direction: &'static str,
    configured: String,
    /// The impairment model's counters and achieved delays (arrival at the proxy to
    /// delivery), as `channel.json`'s.
    channel: ChannelStats,
    /// Deliveries put on the other side.
    forwarded: u64,
    /// Puts the other side's session refused (a message too large for its transport, a
    /// closed session): not forwarded.
    put_errors: u64,
    /// How late the puts left against the model's delivery times, µs.
    release_lateness_us: Quantiles,
    /// The schedule's changes applied, in order.
    changes: Vec<AppliedChange>,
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
    for (name, side) in [("a", &proxy.a), ("b", &proxy.b)] {
        let cfg = side.config(&proxy.dir, name)?;
        let s = rt
            .block_on(async { zenoh::open(cfg).await })
            .map_err(|e| anyhow::anyhow!("opening side {name}'s session: {e}"))?;
        sessions.push(s);
    }
    let (tx, rx) = sync_channel::<(usize, u64, Msg)>(QUEUE);
    let overflow = Arc::new(AtomicU64::new(0));
    let start = Instant::now();
    let mut subscribers = Vec::new();
    for (i, s) in sessions.iter().enumerate() {
        let (tx, overflow): (SyncSender<_>, _) = (tx.clone(), overflow.clone());
        let sub = s
            .declare_subscriber("**")
            .allowed_origin(Locality::Remote)
            .callback(move |sample| {
                let m = Msg {
                    key: sample.key_expr().clone().into_owned(),
                    kind: sample.kind(),
                    payload: sample.payload().clone(),
                    encoding: sample.encoding().clone(),
                    attachment: sample.attachment().cloned(),
                };
                let at = start.elapsed().as_nanos() as u64;
                if tx.try_send((i, at, m)).is_err() {
                    overflow.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing on side {}: {e}", SIDES[i]))?;
        subscribers.push(sub);
    }
    drop(tx);
    println!(
        "proxy: ready ({} routes between a and b)",
        proxy.routes.len()
    );
    let until = a
        .duration_s
        .map(|s| start + Duration::from_secs_f64(s.max(0.0)));
    let report = forward(&proxy, &sessions, rx, start, until, &shutdown, &overflow)?;
    let report = ProxyReport {
        config: a.config.display().to_string(),
        ..report
    };
    drop(subscribers);
    for s in sessions {
        let _ = rt.block_on(async { s.close().await });
    }
    let json = serde_json::to_vec_pretty(&report)?;
    teleop_shell::rundir::write_atomic(&a.out, &json)
        .with_context(|| format!("writing {}", a.out.display()))?;
    for l in &report.routes {
        println!(
            "{} {}: sent {}, delivered {}, lost {}, rate-dropped {}, outage {}, forwarded {}, put errors {} | delay p50 {:.3} / p99 {:.3} ms",
            l.route,
            l.direction,
            l.channel.sent,
            l.channel.delivered,
            l.channel.lost,
            l.channel.dropped_rate,
            l.channel.outage,
            l.forwarded,
            l.put_errors,
            l.channel.delay_ms.p50,
            l.channel.delay_ms.p99
        );
    }
    println!("proxy: report in {}", a.out.display());
    Ok(())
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
            let seed = proxy
                .seed
                .wrapping_add(((i as u64) << 1 | from as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let imp = Impairment::new(&r.channel, r.trace.clone(), seed)
                .map_err(|e| anyhow::anyhow!("route {}: {e}", r.name))?;
            out.push(Lane {
                route: i,
                from,
                imp,
                next_change: 0,
                forwarded: 0,
                put_errors: 0,
                lateness: Hist::new(),
            });
        }
    }
    Ok(out)
}

fn put(s: &Session, m: Msg) -> bool {
    let r = match m.kind {
        SampleKind::Put => s
            .put(m.key, m.payload)
            .encoding(m.encoding)
            .attachment(m.attachment)
            .wait(),
        SampleKind::Delete => s.delete(m.key).attachment(m.attachment).wait(),
    };
    r.is_ok()
}

#[allow(clippy::too_many_arguments)]
fn forward(
    proxy: &Proxy,
    sessions: &[Session],
    rx: Receiver<(usize, u64, Msg)>,
    start: Instant,
    until: Option<Instant>,
    shutdown: &teleop_shell::shutdown::Shutdown,
    overflow: &AtomicU64,
) -> Result<ProxyReport> {
    let mut lanes = lanes(proxy)?;
    let mut applied: Vec<Vec<AppliedChange>> = vec![Vec::new(); lanes.len()];
    let mut unmatched = [UnmatchedCounts::default(); 2];
    let mut seq = 0u64;
    let mut out: Vec<Delivery<Msg>> = Vec::new();
    let now_ns = || start.elapsed().as_nanos() as u64;
    loop {
        if shutdown.is_requested() || until.is_some_and(|u| Instant::now() >= u) {
            break;
        }
        // The schedules' changes due by now, in every lane (an outage starts on time
        // with no traffic).
        let now = now_ns();
        for (li, l) in lanes.iter_mut().enumerate() {
            let r = &proxy.routes[l.route];
            while let Some(c) = r.changes.get(l.next_change).filter(|c| c.at_ns <= now) {
                l.next_change += 1;
                if let Some((cfg, trace)) = &c.channel {
                    l.imp
                        .reconfigure(c.at_ns, cfg, trace.clone())
                        .map_err(|e| anyhow::anyhow!("route {}: {e}", r.name))?;
                }
                if let Some(d) = c.outage_ns {
                    l.imp.outage(c.at_ns, d);
                }
                applied[li].push(AppliedChange {
                    at_s: now as f64 / 1e9,
                    change: c.text.clone(),
                });
            }
        }
        // Deliveries due.
        for l in lanes.iter_mut() {
            l.imp.poll(now_ns(), &mut out);
            for d in out.drain(..) {
                let late = now_ns().saturating_sub(d.deliver_ns);
                l.lateness.record_ns(late);
                if put(&sessions[1 - l.from], d.payload) {
                    l.forwarded += 1;
                } else {
                    l.put_errors += 1;
                }
            }
        }
        let next = lanes.iter().filter_map(|l| l.imp.next_event_ns()).min();
        let next_change = lanes
            .iter()
            .filter_map(|l| {
                proxy.routes[l.route]
                    .changes
                    .get(l.next_change)
                    .map(|c| c.at_ns)
            })
            .min();
        let target = [next, next_change].into_iter().flatten().min();
        let wait = target.map_or(Duration::from_millis(20), |t| {
            Duration::from_nanos(t.saturating_sub(now_ns())).min(Duration::from_millis(20))
        });
        let got = if wait.is_zero() {
            rx.try_recv().map_err(|_| RecvTimeoutError::Timeout)
        } else {
            rx.recv_timeout(wait)
        };
        let first = match got {
            Ok(e) => Some(e),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        for (from, at, m) in first
            .into_iter()
            .chain(std::iter::from_fn(|| rx.try_recv().ok()))
        {
            let lane = lanes
                .iter_mut()
                .find(|l| l.from == from && proxy.routes[l.route].key.includes(&m.key));
            match lane {
                Some(l) => {
                    seq += 1;
                    l.imp.push(at, seq, m);
                }
                None => match proxy.default {
                    Unmatched::Pass => {
                        if put(&sessions[1 - from], m) {
                            unmatched[from].passed += 1;
                        } else {
                            unmatched[from].put_errors += 1;
                        }
                    }
                    Unmatched::Drop => unmatched[from].dropped += 1,
                },
            }
        }
    }
    let ran_s = start.elapsed().as_secs_f64();
    Ok(ProxyReport {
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
                    direction: dir_name(l.from),
                    configured: r.channel.describe(),
                    channel: l.imp.stats(),
                    forwarded: l.forwarded,
                    put_errors: l.put_errors,
                    release_lateness_us: l.lateness.quantiles_us(),
                    changes,
                }
            })
            .collect(),
        unmatched_a_to_b: unmatched[0],
        unmatched_b_to_a: unmatched[1],
        queue_overflow: overflow.load(Ordering::Relaxed),
    })
}
