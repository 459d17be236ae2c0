//! `teleop bench --what view`: what the live view costs a realtime run. The same run
//! without a view, with a view and no Foxglove client, with a client that reads
//! everything, and with a client that subscribes to everything and then stops reading,
//! interleaved in one invocation: the sides' loop statistics and the end-to-end delay of
//! each, and the reading client's messages per topic per second.

use crate::benches::args::BenchArgs;
use crate::commands::args::ScenarioArgs;
use crate::commands::up::{free_port, launch, UpArgs};
use anyhow::{Context as _, Result};
use futures_util::{SinkExt, StreamExt};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_shell::rundir::VIEW_URL;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message as WsMessage;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Variant {
    NoView,
    ViewAlone,
    Reader,
    Stalled,
}

const VARIANTS: [(Variant, &str); 4] = [
    (Variant::NoView, "no view"),
    (Variant::ViewAlone, "view, no client"),
    (Variant::Reader, "view + reading client"),
    (Variant::Stalled, "view + stalled client"),
];

/// What a client saw.
#[derive(Debug, Default)]
struct Seen {
    counts: BTreeMap<String, u64>,
    first: Option<Instant>,
    last: Option<Instant>,
    connected: bool,
}

/// A Foxglove WebSocket client as the app is one: subscribes to every advertised channel,
/// at the URL (with the view's token) that `teleop up` writes to `url_file`.
/// `read`: keep reading (counting per topic); otherwise stop reading once subscribed,
/// until `done`.
async fn client(url_file: PathBuf, read: bool, done: Arc<AtomicBool>) -> Result<Seen> {
    let mut seen = Seen::default();
    let t0 = Instant::now();
    let ws = loop {
        let Ok(url) = std::fs::read_to_string(&url_file) else {
            if t0.elapsed() < Duration::from_secs(30) && !done.load(Ordering::Relaxed) {
                tokio::time::sleep(Duration::from_millis(5)).await;
                continue;
            }
            return Ok(seen);
        };
        let mut req = url.trim().into_client_request()?;
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            "foxglove.sdk.v1".parse().context("header")?,
        );
        match tokio_tungstenite::connect_async(req).await {
            Ok((ws, _)) => break ws,
            Err(_) if t0.elapsed() < Duration::from_secs(30) && !done.load(Ordering::Relaxed) => {
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            Err(e) => return Err(e).context("connecting to the view"),
        }
    };
    seen.connected = true;
    let (mut tx, mut rx) = ws.split();
    let mut topics: BTreeMap<u32, String> = BTreeMap::new();
    let mut next_sub = 0u32;
    while let Some(m) = rx.next().await {
        let Ok(m) = m else { break };
        match m {
            WsMessage::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(&t).unwrap_or_default();
                if v["op"] == "advertise" {
                    let mut subs = Vec::new();
                    for ch in v["channels"].as_array().into_iter().flatten() {
                        let (Some(id), Some(topic)) = (ch["id"].as_u64(), ch["topic"].as_str())
                        else {
                            continue;
                        };
                        topics.insert(next_sub, topic.to_string());
                        subs.push(serde_json::json!({"id": next_sub, "channelId": id}));
                        next_sub += 1;
                    }
                    let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                    tx.send(WsMessage::Text(msg.to_string().into())).await?;
                    if !read {
                        // Subscribed to everything: from here on, never read again.
                        while !done.load(Ordering::Relaxed) {
                            tokio::time::sleep(Duration::from_millis(20)).await;
                        }
                        return Ok(seen);
                    }
                }
            }
            WsMessage::Binary(b) if b.first() == Some(&1) && b.len() >= 13 => {
                let sub = u32::from_le_bytes([b[1], b[2], b[3], b[4]]);
                if let Some(t) = topics.get(&sub) {
                    *seen.counts.entry(t.clone()).or_default() += 1;
                    let now = Instant::now();
                    seen.first.get_or_insert(now);
                    seen.last = Some(now);
                }
            }
            WsMessage::Close(_) => break,
            _ => {}
        }
    }
    Ok(seen)
}

/// Median of `v` (sorted in place); NaN when empty.
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

#[derive(Default)]
struct Figures {
    p50: Vec<f64>,
    p99: Vec<f64>,
    missed: Vec<u64>,
    step_p99: Vec<f64>,
    period_p99: Vec<f64>,
    rates: Vec<BTreeMap<String, f64>>,
    failures: Vec<String>,
}

/// Runs the bench.
pub fn bench_view(a: &BenchArgs) -> Result<()> {
    let tmp = std::env::temp_dir().join(format!("teleop-bench-view-{}", std::process::id()));
    let runs = a.realtime_runs.max(1);
    let duration = a.realtime_s;
    let mut figs: Vec<Figures> = VARIANTS.iter().map(|_| Figures::default()).collect();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?;
    for _ in 0..runs {
        for (i, (v, _)) in VARIANTS.iter().enumerate() {
            let port = free_port()?;
            let args = UpArgs {
                scn: ScenarioArgs {
                    scenario: a.scenario.clone(),
                    sets: std::iter::once(format!("duration_s={duration}"))
                        .chain(a.sets.iter().cloned())
                        .collect(),
                },
                out: tmp.join("up"),
                quiet: true,
                keep_cpus_awake: a.keep_cpus_awake,
                view: *v != Variant::NoView,
                view_port: port,
                ..UpArgs::default()
            };
            let done = Arc::new(AtomicBool::new(false));
            // The previous run's URL names a view that is gone.
            let url_file = args.out.join(VIEW_URL);
            let _ = std::fs::remove_file(&url_file);
            let reader = match v {
                Variant::Reader | Variant::Stalled => {
                    Some(rt.spawn(client(url_file, *v == Variant::Reader, done.clone())))
                }
                _ => None,
            };
            let result = launch(&args);
            done.store(true, Ordering::Relaxed);
            let seen = match reader {
                Some(h) => Some(
                    rt.block_on(async { tokio::time::timeout(Duration::from_secs(30), h).await })
                        .context("the client did not end")?
                        .context("the client panicked")??,
                ),
                None => None,
            };
            let s = match result {
                Ok((s, _)) => s,
                Err(e) => {
                    figs[i].failures.push(format!("{e:#}"));
                    continue;
                }
            };
            let f = &mut figs[i];
            for d in [&s.delay_to_slave, &s.delay_to_master] {
                let e = d.end_to_end_ms.unwrap_or_default();
                f.p50.push(e.p50);
                f.p99.push(e.p99);
            }
            let loops: Vec<_> = [&s.master, &s.slave]
                .iter()
                .filter_map(|r| r.loop_stats.clone())
                .collect();
            f.missed
                .push(loops.iter().map(|l| l.missed_deadlines).sum());
            f.step_p99
                .push(loops.iter().map(|l| l.step_us.p99).fold(0.0, f64::max));
            f.period_p99.push(
                loops
                    .iter()
                    .map(|l| l.period_error_us.p99)
                    .fold(0.0, f64::max),
            );
            if let Some(seen) = seen.filter(|s| s.connected && *v == Variant::Reader) {
                let span = match (seen.first, seen.last) {
                    (Some(a), Some(b)) => b.duration_since(a).as_secs_f64().max(1e-9),
                    _ => f64::NAN,
                };
                f.rates.push(
                    seen.counts
                        .iter()
                        .map(|(t, n)| (t.clone(), *n as f64 / span))
                        .collect(),
                );
            }
        }
    }
    let scn = ScenarioArgs {
        scenario: a.scenario.clone(),
        sets: a.sets.clone(),
    }
    .load()?;
    println!(
        "live view cost, realtime {} ({duration:.0} s each, {runs} runs per variant, interleaved): end-to-end delay (median over runs of each run's p50 / p99, both directions pooled), missed deadlines (master + slave, per run), step p99 and period error p99 (the larger side, median over runs):",
        scn.name
    );
    let base_p99 = median(&mut figs[0].p99.clone());
    for (i, (_, name)) in VARIANTS.iter().enumerate() {
        let f = &mut figs[i];
        for e in &f.failures {
            println!("  {name:<22} a run FAILED: {e}");
        }
        if f.p99.is_empty() {
            continue;
        }
        let p99 = median(&mut f.p99);
        println!(
            "  {name:<22} e2e p50 {:.3} ms, p99 {p99:.3} ms ({:+.3} ms vs no view) | missed deadlines {:?} | step p99 {:.0} µs | period error p99 {:.0} µs",
            median(&mut f.p50),
            p99 - base_p99,
            f.missed,
            median(&mut f.step_p99),
            median(&mut f.period_p99),
        );
    }
    let r = &figs[2].rates;
    if !r.is_empty() {
        println!("  the reading client, messages per second per topic (first to last message; each run):");
        let topics: std::collections::BTreeSet<&String> = r.iter().flat_map(|m| m.keys()).collect();
        for t in topics {
            let v: Vec<String> = r
                .iter()
                .map(|m| m.get(t).map_or("-".into(), |x| format!("{x:.1}")))
                .collect();
            println!("    {t:<18} {}", v.join(", "));
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}
