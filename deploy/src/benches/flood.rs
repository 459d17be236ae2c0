//! `teleop bench --what flood`: a realtime run under a flood of foreign messages.

use super::*;

/// Pushes stale, genuine `State`s (copies of what it hears on `key`) at `key` on `endpoint` at `rate` per second (0: as
/// fast as it can) until `stop`; returns how many it sent.
pub(super) fn flood(
    endpoint: &str,
    key: &str,
    rate: u64,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<u64> {
    use std::sync::atomic::Ordering;
    use zenoh::Wait;
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| anyhow::anyhow!("flood client config {k}: {e}"))
    };
    set(&mut c, "mode", "\"client\"")?;
    set(&mut c, "connect/endpoints", &format!("[\"{endpoint}\"]"))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    let session = zenoh::open(c)
        .wait()
        .map_err(|e| anyhow::anyhow!("flood client: {e}"))?;
    let publisher = session
        .declare_publisher(key.to_string())
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .wait()
        .map_err(|e| anyhow::anyhow!("flood publisher: {e}"))?;
    // Stale and genuine: copies of the newest sample the emulator delivered to the slave
    // (the flooder hears it on the same key), which the slave already has, so only the
    // newest-sample rule rejects them and nothing forged ever steers the arm.
    let newest: std::sync::Arc<std::sync::Mutex<Option<Vec<u8>>>> = Default::default();
    let keep = newest.clone();
    let _sub = session
        .declare_subscriber(key.to_string())
        .callback(move |s| {
            if let Ok(mut n) = keep.lock() {
                *n = Some(s.payload().to_bytes().into_owned());
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("flood subscriber: {e}"))?;
    let t0 = Instant::now();
    let mut sent = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let Some(msg) = newest.lock().ok().and_then(|n| n.clone()) else {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        if rate > 0 {
            let due = (t0.elapsed().as_secs_f64() * rate as f64) as u64;
            if sent >= due {
                std::thread::sleep(Duration::from_micros(200));
                continue;
            }
        }
        if publisher.put(msg).wait().is_ok() {
            sent += 1;
        }
    }
    let _ = session.close().wait();
    Ok(sent)
}

/// Clean realtime run, then runs with a flooder at 1k, 10k and as fast as it can.
pub(super) fn bench_flood(a: &BenchArgs) -> Result<()> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let tmp = scratch_dir("flood");
    let dur = a.flood_s;
    println!(
        "flood: paper-free realtime {dur:.0} s, insecure, a client pushing stale States at the slave's inbox; slave loop figures:"
    );
    for rate in [None, Some(1_000u64), Some(10_000), Some(0)] {
        let port = crate::commands::up::free_port()?;
        let run_id = format!("flood-{}-{port}", std::process::id());
        let args = UpArgs {
            insecure: true,
            port: Some(port),
            run_id: Some(run_id.clone()),
            ..UpArgs::paper_free_realtime(dur, tmp.join("up"), a.keep_cpus_awake)
        };
        let stop = AtomicBool::new(false);
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let key = format!("teleop/{run_id}/inbox/slave");
        let (run, sent, secs) = std::thread::scope(|sc| {
            let flooder = rate.map(|r| {
                let (endpoint, key, stop) = (&endpoint, &key, &stop);
                sc.spawn(move || {
                    // The emulator listens a moment after launch starts.
                    std::thread::sleep(Duration::from_millis(300));
                    let t0 = Instant::now();
                    let mut sent = 0;
                    while !stop.load(Ordering::Relaxed) {
                        match flood(endpoint, key, r, stop) {
                            Ok(n) => sent += n,
                            Err(_) => std::thread::sleep(Duration::from_millis(100)),
                        }
                    }
                    (sent, t0.elapsed().as_secs_f64())
                })
            });
            let run = crate::commands::up::launch(&args);
            stop.store(true, Ordering::Relaxed);
            let (sent, secs) = flooder
                .map(|h| h.join().unwrap_or((0, 1.0)))
                .unwrap_or((0, 1.0));
            (run, sent, secs)
        });
        let label = match rate {
            None => "clean".to_string(),
            Some(0) => "as fast as it can".to_string(),
            Some(r) => format!("{r}/s"),
        };
        let (s, _) = match run {
            Ok(r) => r,
            Err(e) => {
                println!("  {label:<18} FAILED: {e:#}");
                continue;
            }
        };
        let l = s.slave.loop_stats.clone().unwrap_or_default();
        println!(
            "  {label:<18} flood {:>7.0} msg/s ({} sent, slave rx stale {}) | missed deadlines {} | period error p99 {:.0} / max {:.0} µs | step p99.9 {:.1} / max {:.1} µs | settle(0.2°) {}",
            sent as f64 / secs.max(1e-9),
            sent,
            s.slave.rx.stale,
            l.missed_deadlines,
            l.period_error_us.p99,
            l.period_error_us.max,
            l.step_us.p999.unwrap_or(f64::NAN),
            l.step_us.max,
            s.summary
                .metrics
                .settle_0_2deg_s
                .map_or("never".to_string(), |t| format!("{t:.3} s")),
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}
