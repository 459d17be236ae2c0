//! A held message through a TLS router, reproduced in a minimal program: two clients (the
//! `master` and `emulator` identities of a `teleop certs --router` kit) play ping-pong
//! through a router (an in-process Zenoh router loading the kit's `router.json5`, ACL
//! included, or with `--no-acl` without it), as lockstep does: each waits for the other's
//! message before it sends the next, with blocking, express, real-time puts. A round trip
//! longer than `--hold-ms` is a hold: the program waits up to 2 s for it, resending every
//! 100 ms as lockstep does, and prints how long the hold lasted and whether the resend
//! freed it.
//!
//! ```sh
//! teleop certs --out /tmp/hm --router --run-id hm --endpoint tls/127.0.0.1:17500
//! cargo run --release -p teleop-tests --example held_message -- /tmp/hm hm 17500 20000 8000
//! ```
//!
//! Arguments: KIT RUN_ID PORT ROUNDS PAYLOAD_BYTES [--burst K] [--no-acl] [--hold-ms MS]
//! (`--burst K`: K messages back to back per round, the last one's answer awaited;
//! `--slow-every M`: the emulator's callback sleeps 20 ms on every M-th message).

use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

fn config(path: &std::path::Path, endpoint: &str, router: bool) -> zenoh::Config {
    let mut c = zenoh::Config::from_file(path).expect("the kit's configuration");
    let list = format!("[\"{endpoint}\"]");
    let key = if router {
        "listen/endpoints"
    } else {
        "connect/endpoints"
    };
    c.insert_json5(key, &list).expect("endpoint");
    c
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 6 {
        eprintln!("usage: held_message KIT RUN_ID PORT ROUND_TRIPS PAYLOAD_BYTES [--no-acl] [--hold-ms MS]");
        std::process::exit(2);
    }
    let kit = std::path::PathBuf::from(&a[1]);
    let run = &a[2];
    let endpoint = format!("tls/127.0.0.1:{}", a[3]);
    let n: u64 = a[4].parse().expect("ROUND_TRIPS");
    let size: usize = a[5].parse().expect("PAYLOAD_BYTES");
    let no_acl = a.iter().any(|x| x == "--no-acl");
    let burst: u64 = a
        .iter()
        .position(|x| x == "--burst")
        .and_then(|i| a.get(i + 1))
        .map_or(1, |v| v.parse().expect("--burst"));
    let slow_every: u64 = a
        .iter()
        .position(|x| x == "--slow-every")
        .and_then(|i| a.get(i + 1))
        .map_or(0, |v| v.parse().expect("--slow-every"));
    let hold_ms: u64 = a
        .iter()
        .position(|x| x == "--hold-ms")
        .and_then(|i| a.get(i + 1))
        .map_or(100, |v| v.parse().expect("--hold-ms"));
    let mut rc = config(&kit.join("router.json5"), &endpoint, true);
    if no_acl {
        rc.insert_json5("access_control/enabled", "false")
            .expect("acl off");
    }
    let router = zenoh::open(rc).wait().expect("router");
    let master = zenoh::open(config(&kit.join("master.json5"), &endpoint, false))
        .wait()
        .expect("master");
    let emulator = zenoh::open(config(&kit.join("emulator.json5"), &endpoint, false))
        .wait()
        .expect("emulator");
    let (ping_key, pong_key) = (
        format!("teleop/{run}/state/master"),
        format!("teleop/{run}/inbox/master"),
    );
    let declare = |s: &zenoh::Session, key: String| {
        s.declare_publisher(key)
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .expect("publisher")
    };
    let ping = declare(&master, ping_key.clone());
    let pong = declare(&emulator, pong_key.clone());
    // The emulator answers each ping with a pong of the same sequence number.
    let (etx, erx) = sync_channel::<u64>(1024);
    let _esub = emulator
        .declare_subscriber(ping_key)
        .callback(move |s| {
            let b = s.payload().to_bytes();
            let seq = u64::from_le_bytes(b[..8].try_into().expect("seq"));
            // A receiver that is slow now and then (a host stall, a busy callback): its
            // socket fills, and so does the router's send side towards it.
            if slow_every > 0 && seq % slow_every == 0 {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = etx.try_send(seq);
        })
        .wait()
        .expect("emulator's subscriber");
    let payload = move |seq: u64| {
        let mut v = vec![0u8; size.max(8)];
        v[..8].copy_from_slice(&seq.to_le_bytes());
        v
    };
    // Ends when the emulator's subscriber, and with it the sender, is dropped.
    std::thread::spawn(move || {
        while let Ok(seq) = erx.recv() {
            pong.put(payload(seq)).wait().expect("pong");
        }
    });
    let (mtx, mrx) = sync_channel::<u64>(1024);
    let _msub = master
        .declare_subscriber(pong_key)
        .callback(move |s| {
            let b = s.payload().to_bytes();
            let _ = mtx.try_send(u64::from_le_bytes(b[..8].try_into().expect("seq")));
        })
        .wait()
        .expect("master's subscriber");
    // Both subscriptions known at both ends before the first ping.
    let t0 = Instant::now();
    while !(ping.matching_status().wait().expect("m").matching()) {
        assert!(t0.elapsed() < Duration::from_secs(20), "no match");
        std::thread::sleep(Duration::from_millis(5));
    }
    let wait_for = |rx: &Receiver<u64>, seq: u64, limit: Duration| -> Option<Duration> {
        let t = Instant::now();
        loop {
            let left = limit.checked_sub(t.elapsed())?;
            match rx.recv_timeout(left) {
                Ok(s) if s == seq => return Some(t.elapsed()),
                Ok(_) => continue,
                Err(RecvTimeoutError::Timeout) => return None,
                Err(e) => panic!("{e}"),
            }
        }
    };
    // Warm-up: until a pong comes back.
    let mut warm = 0;
    loop {
        ping.put(payload(1 << 40)).wait().expect("ping");
        if wait_for(&mrx, 1 << 40, Duration::from_millis(200)).is_some() {
            break;
        }
        warm += 1;
        assert!(warm < 100, "no pong in 20 s");
    }
    let mut lat: Vec<f64> = Vec::with_capacity(n as usize);
    let (mut holds, mut freed_by_resend, mut stuck) = (0u64, 0u64, 0u64);
    let started = Instant::now();
    for round in 0..n {
        let t = Instant::now();
        // A burst of messages (the lookahead's several in flight), the last awaited.
        for i in 0..burst {
            ping.put(payload(round * burst + i)).wait().expect("ping");
        }
        let seq = round * burst + burst - 1;
        if let Some(d) = wait_for(&mrx, seq, Duration::from_millis(hold_ms)) {
            lat.push(d.as_secs_f64() * 1e3);
            continue;
        }
        holds += 1;
        // Held: wait on, resending every 100 ms as lockstep does, for up to 2 s.
        let mut resent = 0;
        let got = loop {
            if let Some(_d) = wait_for(&mrx, seq, Duration::from_millis(100)) {
                break true;
            }
            if t.elapsed() > Duration::from_secs(2) {
                break false;
            }
            ping.put(payload(seq)).wait().expect("resend");
            resent += 1;
        };
        let took = t.elapsed().as_secs_f64() * 1e3;
        lat.push(took);
        if !got {
            stuck += 1;
        } else if resent > 0 {
            freed_by_resend += 1;
        }
        println!("hold at round {round}: {took:.1} ms, {resent} resends, answered {got}");
    }
    let wall = started.elapsed().as_secs_f64();
    lat.sort_by(f64::total_cmp);
    let q = |p: f64| lat[((lat.len() as f64 - 1.0) * p) as usize];
    println!(
        "{n} rounds of {burst} × {size} bytes through a TLS router ({}) in {wall:.2} s: holds (> {hold_ms} ms) {holds}, freed by a resend {freed_by_resend}, stuck {stuck}; round trip p50 {:.3} / p99 {:.3} / max {:.3} ms",
        if no_acl { "no ACL" } else { "the kit's ACL" },
        q(0.5),
        q(0.99),
        q(1.0)
    );
    drop(router);
}
