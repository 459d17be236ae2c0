//! A foreign client with Zenoh's default configuration sees every sample of a run that
//! reaches the network (every one the emulator gets, counted in its `channel.json`): the
//! stock-client snippet of docs/security.md ("Observing a run with a stock Zenoh client"), run as it stands against an `--insecure` realtime run.

use std::time::Duration;
use teleop_tests::{
    assert_no_panic, json, matched_blocking, out_dir, python, readme_snippet, realtime_slot,
    wait_until, Proc, RunArgs,
};
use zenoh::Wait;

const LIMIT: Duration = Duration::from_secs(60);

#[test]
fn stock_clients_see_every_sample() {
    let _slot = realtime_slot();
    let py = python();
    for attempt in 0..2 {
        let dir = out_dir(&format!("observe-stock-{attempt}"));
        let script = dir.join("stock.py");
        std::fs::write(&script, readme_snippet("stock-snippet")).expect("script");
        let steps = 3000u64;
        let run = RunArgs::new("paper-free", &["duration_s=3"], "realtime", &dir).insecure();
        let mut emulator = run.emulator("emulator");
        // The client connects to the emulator's listener: wait for it.
        let port = run.endpoint.rsplit(':').next().expect("port").to_string();
        wait_until(
            Duration::from_secs(20),
            || "the emulator to listen",
            || std::net::TcpStream::connect(format!("127.0.0.1:{port}")).is_ok(),
        );
        let mut client = Proc::spawn(
            "stock-client",
            py.to_str().expect("utf-8 path"),
            &[
                script.display().to_string(),
                run.endpoint.clone(),
                run.run_id.clone(),
                "12".into(),
            ],
            &dir,
        );
        client.wait_for_stdout("subscribed", Duration::from_secs(20));
        // The subscription has reached the emulator, which passes it on to the peers that
        // join it (as the sides will): a peer's publisher on a key only the client's
        // `state/*` covers matches it.
        subscription_reached(&run.endpoint, &format!("teleop/{}/state/probe", run.run_id));
        let mut master = run.side("master", &[]);
        let mut slave = run.side("slave", &[]);
        for p in [&mut emulator, &mut master, &mut slave] {
            p.expect_success(LIMIT);
        }
        client.expect_success(LIMIT);
        assert_no_panic(&[&emulator, &master, &slave]);
        let out = client.stdout_text();
        println!("{out}");
        // What reached the emulator from each side, by its own counters: a realtime side
        // never blocks on a put, so a long host stall can drop samples at its publisher
        // before they reach the network (seen: 79 of 3000 in a 3 s run with 110 missed
        // deadlines); those reach no subscriber at all.
        let report = json(&run.out.join("channel.json"));
        for side in ["master", "slave"] {
            let key = format!("teleop/{}/state/{side}", run.run_id);
            let line = out
                .lines()
                .find(|l| l.starts_with(&format!("{key} ")))
                .unwrap_or_else(|| panic!("nothing on {key}:\n{out}"));
            let f: Vec<u64> = line
                .split_whitespace()
                .skip(1)
                .filter_map(|w| w.parse().ok())
                .collect();
            let rx = &report[format!("rx_from_{side}")];
            let arrived: u64 = [
                "accepted",
                "stale",
                "non_finite",
                "undecodable",
                "inconsistent",
                "from_the_future",
                "after_end",
            ]
            .iter()
            .filter_map(|k| rx[*k].as_u64())
            .sum();
            if arrived == steps {
                assert_eq!(
                    f,
                    vec![steps, 0, steps - 1],
                    "{key}: count, first, last seq (attempt {attempt})"
                );
            } else {
                // The stock client saw exactly what the network carried, no less.
                println!("{key}: {} of {steps} samples reached the network", arrived);
                assert_eq!(f.first(), Some(&arrived), "{key}: the stock client missed samples the emulator got (attempt {attempt}): {rx}");
            }
        }
    }
}

/// Waits until a peer joining the emulator at `endpoint` sees a subscriber for `key` (at most
/// 20 s), then leaves.
fn subscription_reached(endpoint: &str, key: &str) {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/autoconnect", "[]".into()),
        ("listen/endpoints", "[]".into()),
        ("connect/endpoints", format!("[\"{endpoint}\"]")),
    ] {
        c.insert_json5(k, &v).expect("config");
    }
    let session = zenoh::open(c).wait().expect("a probe session");
    let probe = session
        .declare_publisher(key.to_string())
        .wait()
        .expect("publisher");
    matched_blocking(
        &probe,
        "the stock client's subscription",
        Duration::from_secs(20),
    );
    drop(probe);
    session.close().wait().expect("close");
}
