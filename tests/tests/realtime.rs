//! Realtime (`--clock realtime`): each side's own 1 kHz loop against a shared epoch.
//! Timing figures are benchmarks, not asserted here (CI machines are noisy); what is
//! asserted is behaviour: convergence, the safe behaviour when the emulator dies, and
//! robustness to garbage on the wire.

use std::time::{Duration, Instant};
use teleop_common::codec;
use teleop_common::keys::RunId;
use teleop_common::log::Log;
use teleop_common::msg::{Layout, StateSample};
use teleop_common::who::Role;
use teleop_tests::{
    assert_no_panic, free_port, json, matched, out_dir, realtime_slot, teleop, RunArgs,
};
use zenoh::Wait;

const LIMIT: Duration = Duration::from_secs(60);

#[test]
fn a_realtime_run_converges() {
    let _slot = realtime_slot();
    let dir = out_dir("rt-converge");
    let out = dir.join("up");
    let a: Vec<String> = [
        "up",
        "--set",
        "duration_s=4",
        "--out",
        &out.display().to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let stdout = teleop(&a, &dir, "up", LIMIT);
    assert!(stdout.contains("settle(0.2°)"), "{stdout}");
    let s = json(&out.join("summary.json"));
    let settle = s["metrics"]["settle_0_2deg_s"].as_f64();
    assert!(settle.is_some_and(|t| t < 3.5), "settle(0.2°) = {settle:?}");
    assert_eq!(s["steps"], 4000);
    for d in ["delay_to_slave", "delay_to_master"] {
        let p50 = s[d]["end_to_end_ms"]["p50"].as_f64().unwrap_or(0.0);
        // 500 ms configured: never faster, and nearer it than twice it; how close it comes
        // is the host's, measured by `teleop bench --what realtime`.
        assert!((499.9..750.0).contains(&p50), "{d} median {p50} ms");
    }
    for side in ["master", "slave"] {
        assert!(s[side]["loop_stats"]["period_error_us"]["count"].as_u64() > Some(3000));
        assert_eq!(
            s[side]["safe"]["entries"], 0,
            "{side} went to the safe behaviour"
        );
    }
}

#[test]
fn the_emulator_can_die_and_come_back() {
    let _slot = realtime_slot();
    let dir = out_dir("rt-restart");
    let run = RunArgs::new("paper-free", &["duration_s=9"], "realtime", &dir);
    let mut emulator = run.emulator("emulator-1");
    let mut master = run.side("master", &[]);
    let mut slave = run.side("slave", &[]);
    // Let the arms settle (≈ 2.1 s after the epoch), then kill the emulator outright, and
    // start another once the sides have gone on alone for 2 s of run time.
    master.wait_for_run_time("master", 3.5, LIMIT);
    emulator.kill();
    let killed = Instant::now();
    let dead_at = master.progress("master").map_or(3.5, |l| l.t_s);
    master.wait_for_run_time("master", dead_at + 2.0, LIMIT);
    let mut emulator2 = run.emulator("emulator-2");
    let restarted = killed.elapsed().as_secs_f64();
    for p in [&mut emulator2, &mut master, &mut slave] {
        p.expect_success(LIMIT);
    }
    assert_no_panic(&[&emulator, &emulator2, &master, &slave]);
    let c = json(&dir.join("channel.json"));
    assert!(
        c["resumed_at_s"].as_f64().is_some(),
        "the second emulator did not resume: {c}"
    );
    for side in ["master", "slave"] {
        teleop_tests::assert_safe_and_resumed(
            &dir,
            side,
            9000,
            &format!("restart {restarted:.1} s after the kill"),
        );
    }
    // Resynchronised: the arms agree again at the end.
    let (err, rows) = teleop_tests::last_rows_synchronised(&dir);
    assert_eq!(rows, 9000);
    assert!(err < 0.2, "sync error at the end {err}°");
}

#[test]
fn sigterm_flushes_the_logs() {
    let _slot = realtime_slot();
    let dir = out_dir("rt-sigterm");
    let run = RunArgs::new("paper-free", &["duration_s=30"], "realtime", &dir);
    let mut emulator = run.emulator("emulator");
    let mut master = run.side("master", &[]);
    let mut slave = run.side("slave", &[]);
    // Mid-run (the logs hold rows), then SIGTERM.
    for (p, who) in [(&mut master, "master"), (&mut slave, "slave")] {
        p.wait_for_run_time(who, 2.5, LIMIT);
    }
    for p in [&master, &slave, &emulator] {
        p.terminate();
    }
    for p in [&mut master, &mut slave, &mut emulator] {
        p.expect_success(Duration::from_secs(10));
    }
    for side in ["master", "slave"] {
        let r = json(&dir.join(format!("{side}.json")));
        assert_eq!(r["interrupted"], true);
        let rows = Log::read(&dir.join(format!("{side}.csv")))
            .expect("log")
            .rows() as u64;
        assert_eq!(
            Some(rows),
            r["steps"].as_u64(),
            "{side}: every step run is in the log"
        );
        assert!(rows > 500 && rows < 30_000, "{side}: {rows} rows");
    }
    assert_eq!(json(&dir.join("channel.json"))["interrupted"], true);
}

// The guard only serialises whole tests (the other holders are synchronous tests): holding
// it across awaits is the point.
#[allow(clippy::await_holding_lock)]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn garbage_and_nan_are_counted_and_ignored() {
    let _slot = realtime_slot();
    let dir = out_dir("rt-garbage");
    // A foreign client that writes straight into the sides: --insecure (see tests/security.rs
    // for what an authenticated run lets through).
    let run = RunArgs::new("paper-free", &["duration_s=3"], "realtime", &dir).insecure();
    // The sides also listen, so this test can reach their inboxes directly.
    let side_ports = [free_port(), free_port()];
    let listen = |p: u16| vec!["--listen".to_string(), format!("tcp/127.0.0.1:{p}")];
    let mut emulator = run.emulator("emulator");
    let mut master = run.side("master", &listen(side_ports[0]));
    let mut slave = run.side("slave", &listen(side_ports[1]));

    let mut cfg = zenoh::Config::default();
    let connect: Vec<String> = side_ports
        .iter()
        .map(|p| format!("tcp/127.0.0.1:{p}"))
        .collect();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/autoconnect", "[]".into()),
        ("listen/endpoints", "[]".into()),
        (
            "connect/endpoints",
            serde_json::to_string(&connect).expect("json"),
        ),
    ] {
        cfg.insert_json5(k, &v).expect("config");
    }
    let session = zenoh::open(cfg).await.expect("session");
    let id = RunId::new(&run.run_id).expect("run id");
    const GARBAGE: u64 = 25;
    const NAN: u64 = 10;
    // Valid wave and TDPA samples (kinds 8 and 9) in a run of ACGT: another layout.
    const WRONG_LAYOUT: u64 = 10;
    for role in [Role::Master, Role::Slave] {
        let p = session
            .declare_publisher(id.inbox(role))
            .await
            .expect("publisher");
        matched(&p, &format!("the {role:?} inbox"), Duration::from_secs(20)).await;
        for i in 0..GARBAGE {
            // Never a valid message: starts with an impossible version, or is cut short.
            let bytes: Vec<u8> = match i % 3 {
                0 => vec![0xff; (i as usize % 70) + 1],
                1 => codec::encode_state(&StateSample::state(i, 0.0, [0.0; 2], [0.0; 2]))
                    .expect("two joints")[..30]
                    .to_vec(),
                _ => {
                    let mut b =
                        codec::encode_state(&StateSample::state(i, 0.0, [0.0; 2], [0.0; 2]))
                            .expect("two joints");
                    b[0] = 9; // version 9
                    b
                }
            };
            p.put(bytes).wait().expect("put");
        }
        for i in 0..NAN {
            let s = StateSample::state(1_000_000 + i, 0.0, [f64::NAN, 0.0], [0.0, f64::INFINITY]);
            p.put(codec::encode_state(&s).expect("two joints"))
                .wait()
                .expect("put");
        }
        for i in 0..WRONG_LAYOUT {
            let port = if i % 2 == 0 {
                Layout::Wave.zero(2)
            } else {
                Layout::Power.zero(2)
            };
            let s = StateSample {
                port,
                ..StateSample::state(2_000_000 + i, 0.0, [0.0; 2], [0.0; 2])
            };
            p.put(codec::encode_state(&s).expect("two joints"))
                .wait()
                .expect("put");
        }
    }
    for p in [&mut emulator, &mut master, &mut slave] {
        p.expect_success(LIMIT);
    }
    session.close().await.expect("close");
    assert_no_panic(&[&emulator, &master, &slave]);
    for side in ["master", "slave"] {
        let r = json(&dir.join(format!("{side}.json")));
        assert_eq!(r["steps"], 3000, "{side} did not run to the end");
        assert_eq!(r["rx"]["undecodable"], GARBAGE, "{side}: {}", r["rx"]);
        assert_eq!(r["rx"]["non_finite"], NAN, "{side}: {}", r["rx"]);
        assert_eq!(r["rx"]["wrong_layout"], WRONG_LAYOUT, "{side}: {}", r["rx"]);
        assert!(
            r["rx"]["accepted"].as_u64() > Some(2000),
            "{side} stopped accepting: {}",
            r["rx"]
        );
    }
    let (err, _) = teleop_tests::last_rows_synchronised(&dir);
    assert!(err < 0.2, "sync error at the end {err}°");
}
