//! Lockstep (`--clock sim`): three processes over Zenoh produce the very bytes of
//! `teleop sim` for the same scenario and seed.

use std::path::{Path, PathBuf};
use std::time::Duration;
use teleop_common::log::Log;
use teleop_tests::{json, out_dir, scenario, teleop, RunArgs};

const LIMIT: Duration = Duration::from_secs(60);

fn args(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn assert_same_bytes(a: &Path, b: &Path) {
    for f in ["master.csv", "slave.csv"] {
        let x = std::fs::read(a.join(f)).unwrap_or_else(|e| panic!("{}: {e}", a.join(f).display()));
        let y = std::fs::read(b.join(f)).unwrap_or_else(|e| panic!("{}: {e}", b.join(f).display()));
        assert!(x.len() > 1000, "{f} is nearly empty");
        if x != y {
            let line = x
                .split(|c| *c == b'\n')
                .zip(y.split(|c| *c == b'\n'))
                .position(|(p, q)| p != q);
            panic!(
                "{f} differs between {} and {} (first at line {line:?})",
                a.display(),
                b.display()
            );
        }
    }
}

/// `teleop up --clock sim` against `teleop sim`, and the channel statistics too.
fn up_equals_sim(name: &str) {
    up_equals_sim_at(&scenario(name), name, &["duration_s=2"]);
}

/// [`up_equals_sim`] for any scenario file and overrides; returns the two run directories.
fn up_equals_sim_at(path: &Path, tag: &str, sets: &[&str]) -> (PathBuf, PathBuf) {
    up_equals_sim_with(path, tag, sets, &[])
}

/// [`up_equals_sim_at`] with more options for `teleop up` (`up_args`).
fn up_equals_sim_with(
    path: &Path,
    tag: &str,
    sets: &[&str],
    up_args: &[&str],
) -> (PathBuf, PathBuf) {
    let dir = out_dir(&format!("lockstep-{tag}"));
    let scn = path.display().to_string();
    let (sim, up) = (dir.join("sim"), dir.join("up"));
    let set: Vec<&str> = sets.iter().flat_map(|s| ["--set", *s]).collect();
    let mut a = args(&[
        "sim",
        "--scenario",
        &scn,
        "--out",
        &sim.display().to_string(),
        "-q",
    ]);
    a.extend(args(&set));
    teleop(&a, &dir, "sim", LIMIT);
    let mut a = args(&[
        "up",
        "--clock",
        "sim",
        "--scenario",
        &scn,
        "--out",
        &up.display().to_string(),
    ]);
    a.extend(args(&set));
    a.extend(args(up_args));
    teleop(&a, &dir, "up", LIMIT);
    assert_same_bytes(&sim, &up);
    let (s, u) = (
        json(&sim.join("summary.json")),
        json(&up.join("summary.json")),
    );
    for k in [
        "channel_to_slave",
        "channel_to_master",
        "master_rx",
        "slave_rx",
        "metrics",
        "steps",
        "master_safe",
        "slave_safe",
        "channel_changes",
        "complete",
        "why_incomplete",
    ] {
        assert_eq!(s[k], u[k], "summary field {k}");
    }
    (sim, up)
}

/// The age t − tr of the remote sample at the rows of `csv` with t in `[from, to)`: (min,
/// max) over the rows that hold one.
fn sample_age(csv: &Path, from: f64, to: f64) -> (f64, f64) {
    let log = teleop_common::log::Log::read(csv).expect("log");
    let (t, tr) = (log.column("t").expect("t"), log.column("tr").expect("tr"));
    let ages: Vec<f64> = t
        .iter()
        .zip(&tr)
        .filter(|(t, tr)| **t >= from && **t < to && tr.is_finite())
        .map(|(t, tr)| t - tr)
        .collect();
    assert!(!ages.is_empty(), "no remote sample in [{from}, {to})");
    ages.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        })
}

#[test]
fn a_delay_step_and_an_outage_are_the_same_in_lockstep_and_sim() {
    let (sim, _) = up_equals_sim_at(&scenario("outage"), "outage", &["duration_s=10"]);
    let s = json(&sim.join("summary.json"));
    // The step reaches the slave when the first sample sent after 3 s arrives (4.5 s).
    let (lo, hi) = sample_age(&sim.join("slave.csv"), 0.6, 3.0);
    assert!(
        (lo - 0.5).abs() < 1e-9 && (hi - 0.5).abs() < 1e-9,
        "{lo} {hi}"
    );
    let (lo, hi) = sample_age(&sim.join("slave.csv"), 4.6, 7.0);
    assert!(
        (lo - 1.5).abs() < 1e-9 && (hi - 1.5).abs() < 1e-9,
        "{lo} {hi}"
    );
    // The outage: 2000 samples lost; the slave's held sample (sent at 5.999 s) ages past
    // the bound 1.5 s + margin 1 s at 8.5 s, and the sample sent at 8 s ends it at 9.5 s.
    assert_eq!(s["channel_to_slave"]["outage"], 2000);
    let safe = &s["slave_safe"];
    assert_eq!(safe["entries"], 1, "{safe}");
    assert_eq!(safe["first_at_s"], 8.5, "{safe}");
    assert_eq!(safe["last_resume_at_s"], 9.5, "{safe}");
    assert_eq!(s["master_safe"]["entries"], 0);
    let log = teleop_common::log::Log::read(&sim.join("slave.csv")).expect("log");
    let (t, tr) = (log.column("t").expect("t"), log.column("tr").expect("tr"));
    let nan: Vec<f64> = t
        .iter()
        .zip(&tr)
        .filter(|(_, r)| r.is_nan())
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(nan.len(), 1000, "rows without a remote sample");
    assert!((nan[0] - 8.5).abs() < 1e-9 && (nan[999] - 9.499).abs() < 1e-9);
    let changes = s["channel_changes"].as_array().expect("changes");
    assert_eq!(changes.len(), 2);
    assert_eq!(changes[0]["tick"], 3000);
    assert_eq!(changes[1]["outage_s"], 2.0);
}

#[test]
fn traced_jittered_lossy_and_rescheduled_channels_are_the_same_in_lockstep_and_sim() {
    let dir = out_dir("lockstep-mixed-input");
    std::fs::write(
        dir.join("steps.csv"),
        "t_s,delay_ms\n0,500\n0.8,1000\n1.6,200\n",
    )
    .expect("trace");
    let text = r#"
duration_s = 3.0
dt_s = 0.001
seed = 7
[master]
q0_deg = [45.0, 60.0]
[channel.to_slave]
delay_trace = "steps.csv"
[channel.to_master]
delay_ms = 0.0
jitter = { kind = "normal", ms = 20.0 }
loss = { kind = "bernoulli", p = 0.05 }
order = "reorder"
[[channel.schedule]]
at_s = 1.0
direction = "to_master"
set = { delay_ms = 300.0, "loss.p" = 0.2, order = "fifo", rate_hz = 50 }
[[channel.schedule]]
at_s = 1.5
direction = "both"
outage_s = 0.3
[[channel.schedule]]
at_s = 2.2
direction = "to_slave"
set = { delay_trace = "", delay_ms = 0.0 }
"#;
    let path = dir.join("mixed.toml");
    std::fs::write(&path, text).expect("scenario");
    let (sim, _) = up_equals_sim_at(&path, "mixed", &[]);
    let s = json(&sim.join("summary.json"));
    assert_eq!(s["channel_changes"].as_array().map(Vec::len), Some(3));
    assert!(s["channel_to_master"]["outage"].as_u64() > Some(0));
    assert!(s["channel_to_master"]["lost"].as_u64() > Some(0));
}

#[test]
fn the_low_latency_transport_gives_the_same_bytes_and_is_refused_where_it_cannot_serve() {
    // Zero delay (one round trip per tick) and the default 0.5 s, over the kit's
    // low-latency transport: every configuration of the kit says it, and the logs and
    // metrics are teleop sim's.
    for (tag, sets) in [
        ("ll-zero-delay", &["duration_s=2", "channel.delay_ms=0"][..]),
        ("ll-paper-free", &["duration_s=2"][..]),
    ] {
        let (_, up) = up_equals_sim_with(
            &scenario("paper-free"),
            tag,
            sets,
            &["--transport", "lowlatency"],
        );
        for who in ["master", "slave", "emulator", "observer", "operator"] {
            let f = up.join("zenoh").join(format!("{who}.json5"));
            let text =
                std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            let c: serde_json::Value = json5_value(&text);
            assert_eq!(
                c["transport"]["unicast"]["lowlatency"],
                true,
                "{}",
                f.display()
            );
            assert_eq!(
                c["transport"]["unicast"]["qos"]["enabled"],
                false,
                "{}",
                f.display()
            );
        }
    }
    // The stock kit says nothing of it.
    let (_, up) = up_equals_sim_at(&scenario("paper-free"), "stock-kit", &["duration_s=1"]);
    let text = std::fs::read_to_string(up.join("zenoh/master.json5")).expect("master.json5");
    assert!(
        json5_value(&text)["transport"]["unicast"].is_null(),
        "{text}"
    );
    // Realtime (a control loop must never wait on a write) and --insecure (no kit to
    // write it into) are refused before anything starts.
    let dir = out_dir("lockstep-ll-refused");
    for (extra, needle) in [
        (
            &["--clock", "realtime"][..],
            "is for lockstep runs (--clock sim)",
        ),
        (
            &["--clock", "sim", "--insecure"][..],
            "which --insecure runs do without",
        ),
    ] {
        let mut a = args(&["up", "--transport", "lowlatency", "--out"]);
        a.push(dir.join("up").display().to_string());
        a.extend(args(extra));
        let err = teleop_tests::teleop_refused(&a, &dir, "up-refused", LIMIT);
        assert!(err.contains(needle), "{a:?}: {err}");
        assert!(
            !dir.join("up/zenoh").exists(),
            "{a:?} wrote a kit before refusing"
        );
    }
}

/// A kit made by hand (`teleop creds --transport lowlatency`) for processes started by hand:
/// a lockstep run over it gives `teleop sim`'s bytes; each process on the realtime clock
/// refuses it before it opens a session.
#[test]
fn a_hand_made_low_latency_kit_serves_lockstep_and_each_process_refuses_it_in_realtime() {
    let dir = out_dir("lockstep-ll-creds");
    let run = RunArgs::new("paper-free", &["duration_s=1"], "sim", &dir.join("up")).low_latency();
    let kit = run.kit.clone().expect("a kit");
    let text = std::fs::read_to_string(kit.join("master.json5")).expect("master.json5");
    assert_eq!(
        json5_value(&text)["transport"]["unicast"]["lowlatency"],
        true,
        "{text}"
    );
    let mut emulator = run.emulator("emulator");
    let mut master = run.side("master", &[]);
    let mut slave = run.side("slave", &[]);
    for p in [&mut emulator, &mut master, &mut slave] {
        p.expect_success(LIMIT);
    }
    assert_same_bytes(&sim_of(&dir, &["duration_s=1"]), &run.out);
    let mut realtime = run.clone();
    realtime.clock = "realtime";
    realtime.out = dir.join("realtime");
    std::fs::create_dir_all(&realtime.out).expect("the realtime run's directory");
    for (who, mut p) in [
        ("emulator", realtime.emulator("emulator-rt")),
        ("master", realtime.side("master", &[])),
        ("slave", realtime.side("slave", &[])),
    ] {
        let st = p.wait(LIMIT);
        let err = p.stderr_text();
        assert!(
            !st.success(),
            "the {who} ran realtime over the low-latency transport"
        );
        assert!(
            err.contains("low-latency transport") && err.contains("realtime loop"),
            "{who}: {err}"
        );
    }
}

/// A kit's configuration file (a comment line, then JSON).
fn json5_value(text: &str) -> serde_json::Value {
    let body: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    serde_json::from_str(&body).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn paper_free_lockstep_equals_teleop_sim() {
    up_equals_sim("paper-free");
}

#[test]
fn a_diverging_run_and_a_zero_delay_one_are_the_same_in_lockstep_and_sim() {
    // CAC without local damping at 750 ms: the master's plant goes non-finite at 9.87 s and
    // its NaN samples travel through the channel as in `teleop sim`, counted non-finite by
    // the slave from 10.62 s on (before, a NaN sample was refused on the wire and the run
    // stalled).
    let (sim, _) = up_equals_sim_at(
        &scenario("paper-free"),
        "diverging",
        &[
            "controller.kind=\"cac\"",
            "channel.delay_ms=750",
            "duration_s=11",
        ],
    );
    let s = json(&sim.join("summary.json"));
    assert!(s["diverged_at_s"].as_f64().is_some(), "{s}");
    assert!(s["slave_rx"]["non_finite"].as_u64() > Some(0), "{s}");
    // Zero delay: the bound is 0 and the exchange is one round trip per tick.
    let (_, up) = up_equals_sim_at(
        &scenario("paper-free"),
        "zero-delay",
        &["duration_s=2", "channel.delay_ms=0"],
    );
    let e = json(&up.join("channel.json"));
    assert_eq!(e["lookahead"]["max_ahead"], 0, "{e}");
}

#[test]
fn the_contact_scenarios_are_the_same_in_lockstep_and_sim_and_run_ahead() {
    // The shipped scenarios not covered above, whole; each runs ahead by its delay.
    for (name, ahead) in [
        ("paper-contact", 0),
        ("paper-contact-delay", 500),
        ("outage-contact", 500),
    ] {
        let (_, up) = up_equals_sim_at(&scenario(name), name, &[]);
        let e = json(&up.join("channel.json"));
        let got = e["lookahead"]["max_ahead"]
            .as_u64()
            .expect("lookahead in channel.json");
        // No delay: none; 0.5 s: 500 ticks, and more after outage-contact's step to 1 s.
        assert!(
            (ahead == 0 && got == 0) || (ahead > 0 && got >= ahead),
            "{name}: {}",
            e["lookahead"]
        );
    }
}

#[test]
fn the_passivity_based_controllers_are_the_same_in_lockstep_and_sim() {
    // Wave variables (both drift modes) through space-link's 10 Hz hold, jitter and loss:
    // the emulator impairs wave samples (kind 8 on the wire, layout 1 in the batches)
    // exactly as `teleop sim` does; TDPA (kind 9, layout 2) against the wall at 0.5 s.
    for (name, tag, kind) in [
        ("space-link", "wave-integrals", "controller.kind=\"wave\""),
        ("space-link", "wave-plain", "controller.wave.drift=\"none\""),
        ("paper-contact-delay", "tdpa", "controller.kind=\"tdpa\""),
    ] {
        let mut sets = vec!["duration_s=3", kind];
        if tag == "wave-plain" {
            sets.push("controller.kind=\"wave\"");
        }
        let (sim, up) = up_equals_sim_at(&scenario(name), tag, &sets);
        for dir in [&sim, &up] {
            let s = json(&dir.join("summary.json"));
            for side in ["master_rx", "slave_rx"] {
                assert_eq!(s[side]["wrong_layout"], 0, "{tag}: {s}");
                assert!(s[side]["accepted"].as_u64() > Some(0), "{tag}: {s}");
            }
            let d = s["metrics"]["pc_dissipated_j"]
                .as_f64()
                .expect("pc_dissipated_j");
            // Only TDPA has passivity controllers; against the wall at 0.5 s they work.
            assert!(if tag == "tdpa" { d > 0.0 } else { d == 0.0 }, "{tag}: {d}");
        }
    }
}

#[test]
fn model_mediated_teleoperation_is_the_same_in_lockstep_and_sim() {
    // MMT (kind 10 on the wire, layout 3 in the batches, six model values whatever the
    // joint count) against the wall at 0.5 s through 5 ms normal jitter and 20 % loss: the
    // slave's model reaches the master through the emulator as in `teleop sim`, and both
    // logs carry the model columns.
    let (sim, up) = up_equals_sim_at(
        &scenario("paper-contact-delay"),
        "mmt",
        &[
            "duration_s=4",
            "controller.kind=\"mmt\"",
            "channel.loss_p=0.2",
            "channel.jitter.kind=\"normal\"",
            "channel.jitter.ms=5",
        ],
    );
    for dir in [&sim, &up] {
        let s = json(&dir.join("summary.json"));
        for side in ["master_rx", "slave_rx"] {
            assert_eq!(s[side]["wrong_layout"], 0, "{s}");
            assert!(s[side]["accepted"].as_u64() > Some(0), "{s}");
        }
        let m = &s["metrics"];
        assert!(m["model_at_s"].as_f64().is_some(), "{m}");
        // The master renders what it received: its log's stiffness becomes the slave's.
        let master = Log::read(&dir.join("master.csv")).expect("log");
        let k = master.column("wall_k").expect("wall_k");
        assert!(k.iter().any(|v| *v > 0.0), "the model reached the master");
    }
}

#[test]
fn no_controller_is_the_same_in_lockstep_and_sim_and_applies_no_torque() {
    // `controller.kind = "none"`: each plant on its own, against the wall at 0.5 s.
    let (sim, up) = up_equals_sim_at(
        &scenario("paper-contact-delay"),
        "none",
        &["duration_s=2", "controller.kind=\"none\""],
    );
    for dir in [&sim, &up] {
        for side in ["master", "slave"] {
            let log = Log::read(&dir.join(format!("{side}.csv"))).expect("log");
            for c in ["tau1", "tau2"] {
                let v = log.column(c).expect("a torque column");
                assert_eq!(v.len(), 2000);
                assert!(v.iter().all(|t| *t == 0.0), "{side} {c}");
            }
        }
    }
}

#[test]
fn space_link_lockstep_equals_teleop_sim() {
    // 10 Hz sample-and-hold, jitter and Gilbert–Elliott loss: the seeded channel runs in the
    // emulator process and must draw exactly what it draws in-process.
    up_equals_sim("space-link");
}

#[test]
fn processes_may_start_in_any_order() {
    let dir = out_dir("lockstep-order");
    let run = RunArgs::new("paper-contact", &["duration_s=1.5"], "sim", &dir.join("up"));
    std::fs::create_dir_all(&run.out).expect("out dir");
    // Slave first, then master, the emulator last: the sides connect and wait.
    let mut slave = run.side("slave", &[]);
    slave.wait_for_log("waiting for the emulator", LIMIT);
    let mut master = run.side("master", &[]);
    master.wait_for_log("waiting for the emulator", LIMIT);
    let mut emulator = run.emulator("emulator");
    for p in [&mut emulator, &mut master, &mut slave] {
        p.expect_success(LIMIT);
    }
    let sim = dir.join("sim");
    let mut a = args(&["sim", "--out", &sim.display().to_string(), "-q"]);
    a.extend(run.scenario.clone());
    teleop(&a, &dir, "sim", LIMIT);
    assert_same_bytes(&sim, &run.out);
}

#[test]
fn a_lonely_side_gives_up_with_a_clear_error() {
    let dir = out_dir("lockstep-alone");
    let mut run = RunArgs::new("paper-free", &[], "sim", &dir);
    run.start_timeout_s = 1.0;
    let mut master = run.side("master", &[]);
    let st = master.wait(LIMIT);
    assert!(!st.success());
    let err = master.stderr_text();
    assert!(
        err.contains("no emulator") && err.contains(&run.run_id),
        "{err}"
    );
    // It still leaves a (header-only) log and its report.
    assert!(dir.join("master.csv").is_file() && dir.join("master.json").is_file());
}

#[test]
fn mismatched_scenarios_are_refused() {
    let dir = out_dir("lockstep-mismatch");
    let run = RunArgs::new("paper-free", &["duration_s=1"], "sim", &dir);
    let mut other = run.clone();
    other
        .scenario
        .extend(["--set".into(), "controller.k=100".into()]);
    let mut emulator = run.emulator("emulator");
    let mut master = run.side("master", &[]);
    let mut slave = other.side("slave", &[]);
    for p in [&mut slave, &mut master, &mut emulator] {
        let st = p.wait(LIMIT);
        assert!(!st.success(), "{} accepted a mismatched scenario", p.name);
    }
    let err = emulator.stderr_text() + &slave.stderr_text();
    assert!(
        err.contains("scenario differs") || err.contains("fingerprint"),
        "{err}"
    );
}

/// The deployment across hosts goes through a zenohd router with `deploy/zenoh/client.json5`
/// (no authentication, hence `--insecure`): here the router is a Zenoh session in router
/// mode inside the test, on loopback.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn through_a_router_with_the_shipped_client_config() {
    let dir = out_dir("lockstep-router");
    let port = teleop_tests::free_port();
    let mut cfg =
        zenoh::Config::from_file(teleop_tests::workspace().join("deploy/zenoh/router.json5"))
            .expect("router.json5 parses");
    cfg.insert_json5("listen/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .expect("listen");
    let router = zenoh::open(cfg).await.expect("router");
    let mut run = RunArgs::new("paper-free", &["duration_s=1"], "sim", &dir.join("up"))
        .insecure()
        .through_router(format!("tcp/127.0.0.1:{port}"));
    let client = teleop_tests::workspace()
        .join("deploy/zenoh/client.json5")
        .display()
        .to_string();
    run.scenario.extend(["--zenoh-config".to_string(), client]);
    run_through(&run, router, &dir).await;
}

/// Runs the three processes of `run` as clients of `router`, then compares their logs with
/// `teleop sim` of the same 1 s of paper-free.
async fn run_through(run: &RunArgs, router: zenoh::Session, dir: &Path) {
    let mut emulator = run.emulator_client("emulator");
    let mut master = run.side("master", &[]);
    let mut slave = run.side("slave", &[]);
    for p in [&mut emulator, &mut master, &mut slave] {
        p.expect_success(LIMIT);
    }
    router.close().await.expect("close");
    assert_same_bytes(&sim_of(dir, &["duration_s=1"]), &run.out);
}

/// `teleop sim` of paper-free with `sets`, into `dir/sim`.
fn sim_of(dir: &Path, sets: &[&str]) -> std::path::PathBuf {
    let sim = dir.join("sim");
    let mut a = args(&["sim", "--out", &sim.display().to_string(), "-q"]);
    for s in sets {
        a.extend(args(&["--set", s]));
    }
    a.extend(args(&[
        "--scenario",
        &scenario("paper-free").display().to_string(),
    ]));
    teleop(&a, dir, "sim", LIMIT);
    sim
}

/// The multi-host TLS profile: a router loaded from the shipped `deploy/zenoh/router-tls.json5`
/// (mutual TLS, ACL by certificate common name), certificates and client configurations from
/// `teleop certs`, the three processes its clients. Lockstep equals `teleop sim`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tls_through_a_router_equals_teleop_sim() {
    let dir = out_dir("lockstep-tls");
    let port = teleop_tests::free_port();
    let endpoint = format!("tls/127.0.0.1:{port}");
    let mut run = RunArgs::new("paper-free", &["duration_s=1"], "sim", &dir.join("up"));
    let certs = dir.join("certs");
    teleop(
        &args(&[
            "certs",
            "--out",
            &certs.display().to_string(),
            "--run-id",
            &run.run_id,
            "--endpoint",
            &endpoint,
            "--router",
        ]),
        &dir,
        "certs",
        LIMIT,
    );
    run.kit = Some(certs.clone());
    run.endpoint = endpoint.clone();
    let mut cfg =
        zenoh::Config::from_file(teleop_tests::workspace().join("deploy/zenoh/router-tls.json5"))
            .expect("router-tls.json5 parses");
    let path = |f: &str| serde_json::to_string(&certs.join(f).display().to_string()).expect("json");
    for (k, v) in [
        ("listen/endpoints", format!("[\"{endpoint}\"]")),
        ("transport/link/tls/root_ca_certificate", path("ca.pem")),
        ("transport/link/tls/listen_certificate", path("router.pem")),
        (
            "transport/link/tls/listen_private_key",
            path("router-key.pem"),
        ),
    ] {
        cfg.insert_json5(k, &v).expect("router setting");
    }
    let router = zenoh::open(cfg).await.expect("router");
    run_through(&run, router, &dir).await;
}

#[test]
fn the_panda_is_the_same_in_lockstep_and_sim_for_every_kind_of_sample() {
    // Seven joints on the wire (version 6: `joints` = 7 in every sample, 97 log columns):
    // ACGT in free motion, and against the table plane the wave and TDPA samples (kinds 8
    // and 9) through a jittered, lossy channel.
    for (name, tag, sets) in [
        ("panda-free", "panda-acgt", vec!["duration_s=2"]),
        (
            "panda-contact",
            "panda-wave",
            vec![
                "duration_s=4",
                "controller.kind=\"wave\"",
                "channel.jitter.kind=\"uniform\"",
                "channel.jitter.ms=5.0",
                "channel.loss.kind=\"bernoulli\"",
                "channel.loss.p=0.05",
            ],
        ),
        (
            "panda-contact",
            "panda-tdpa",
            vec!["duration_s=4", "controller.kind=\"tdpa\""],
        ),
    ] {
        let (sim, up) = up_equals_sim_at(&scenario(name), tag, &sets);
        for dir in [&sim, &up] {
            let log = Log::read(&dir.join("slave.csv")).expect("log");
            assert_eq!(log.header().len(), 97, "{tag}: the Panda's columns");
            let s = json(&dir.join("summary.json"));
            for side in ["master_rx", "slave_rx"] {
                assert_eq!(s[side]["wrong_layout"], 0, "{tag}: {s}");
                assert!(s[side]["accepted"].as_u64() > Some(0), "{tag}: {s}");
            }
        }
    }
}

/// Zenoh 1.10.2's `open` of a side waited out its whole scouting delay (500 ms) in about
/// one run in a hundred: the emulator's DeclareFinal could be routed before the side's
/// connector recorded the emulator's id, and the start condition was then never met
/// (vendor/zenoh). Counted over many short runs, where it would show.
#[test]
fn sides_open_their_sessions_without_waiting_out_the_scouting_delay() {
    const RUNS: usize = 40;
    let dir = out_dir("lockstep-open");
    let mut waited = Vec::new();
    for i in 0..RUNS {
        let out = dir.join(format!("run-{i}"));
        let st = std::process::Command::new(teleop_tests::bin_dir().join("teleop"))
            .args([
                "up",
                "--clock",
                "sim",
                "--quiet",
                "--set",
                "duration_s=0.01",
                "--out",
            ])
            .arg(&out)
            // Zenoh's warning is what is counted: not to be filtered away.
            .env("RUST_LOG", "warn")
            .stdout(std::process::Stdio::null())
            .status()
            .expect("starting teleop up");
        assert!(st.success(), "run {i} failed: see {}", out.display());
        for who in ["master", "slave", "emulator"] {
            let log = std::fs::read_to_string(out.join("logs").join(format!("{who}.log")))
                .expect("a process log");
            if log.contains("Scouting delay elapsed") {
                waited.push(format!("run {i}: {who}"));
            }
        }
    }
    assert!(
        waited.is_empty(),
        "sessions that waited out the scouting delay: {waited:?} (logs in {})",
        dir.display()
    );
}

/// A lockstep process frozen mid-run (SIGSTOP, 300 ms, SIGCONT): after 100 ms of silence
/// the others send again what was not acknowledged (`LOCKSTEP_RESEND`), a frozen side
/// wakes to its order and the copies of it waiting together (the coalescing of `114fd01`
/// against the resend path), and the copies change nothing: the logs are still `teleop
/// sim`'s bytes. The per-tick exchange (`--lookahead-ticks 0`) makes the run last long
/// enough to freeze it mid-way; the stop's length is the one fixed time.
#[test]
fn a_frozen_lockstep_process_is_sent_its_samples_again_and_the_logs_do_not_change() {
    let dir = out_dir("lockstep-frozen");
    let sim = dir.join("sim");
    let mut a = args(&["sim", "-q", "--out", &sim.display().to_string()]);
    a.extend(args(&[
        "--scenario",
        &scenario("paper-free").display().to_string(),
    ]));
    teleop(&a, &dir, "sim", LIMIT);
    for who in ["master", "slave", "emulator"] {
        let run = RunArgs::new("paper-free", &[], "sim", &dir.join(who));
        let per_tick = args(&["--lookahead-ticks", "0"]);
        let mut emulator = run.emulator_with("emulator", &per_tick);
        let mut master = run.side("master", &[]);
        let mut slave = run.side("slave", &[]);
        let (frozen, watched, name) = match who {
            "master" => (&master, &mut slave, "slave"),
            "slave" => (&slave, &mut master, "master"),
            _ => (&emulator, &mut master, "master"),
        };
        // 1 s of the 10 s run's simulated time: well under way, far from its end.
        watched.wait_for_run_time(name, 1.0, LIMIT);
        frozen.signal("STOP");
        std::thread::sleep(Duration::from_millis(300));
        frozen.signal("CONT");
        for p in [&mut emulator, &mut master, &mut slave] {
            p.expect_success(LIMIT);
        }
        assert_same_bytes(&sim, &run.out);
        let resent = |f: &str| {
            json(&run.out.join(f))["link"]["resent"]
                .as_u64()
                .unwrap_or(0)
        };
        let (m, s, e) = (
            resent("master.json"),
            resent("slave.json"),
            resent("channel.json"),
        );
        println!("{who} frozen: resent by master {m}, slave {s}, emulator {e}");
        for f in ["master.json", "slave.json", "channel.json"] {
            println!("  {f}: {}", json(&run.out.join(f))["link"]);
        }
        assert!(
            m + s + e > 0,
            "{who} frozen for 300 ms, and nothing was sent again"
        );
    }
}
