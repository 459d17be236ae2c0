//! `teleop proxy` between stock Zenoh clients (Python `eclipse-zenoh`, the pinned one): a
//! publisher on side a, a subscriber on side b, each connected to the proxy's listener of
//! its side only (docs/proxy.md). Bounded in time; loopback; ports the OS picked.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use teleop_tests::{free_port, json, out_dir, python, realtime_slot, workspace, Proc};

const LIMIT: Duration = Duration::from_secs(120);

struct Received {
    seq: u64,
    delay_ms: f64,
    attachment: String,
}

fn median(v: &[f64]) -> f64 {
    let mut d = v.to_vec();
    d.sort_by(f64::total_cmp);
    quantile(&d, 0.5)
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Starts the proxy on `config` (its text, ports filled in); waits until it is ready.
fn start_proxy(dir: &Path, config: &str) -> (Proc, PathBuf) {
    start_proxy_with(dir, config, &[])
}

/// [`start_proxy`] with more arguments.
fn start_proxy_with(dir: &Path, config: &str, extra: &[String]) -> (Proc, PathBuf) {
    let file = dir.join("proxy.toml");
    std::fs::write(&file, config).expect("proxy.toml");
    let report = dir.join("proxy.json");
    let args: Vec<String> = [
        "proxy",
        "--config",
        &file.display().to_string(),
        "--out",
        &report.display().to_string(),
        "--duration-s",
        "100",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(extra.iter().cloned())
    .collect();
    let mut p = Proc::spawn("proxy", "teleop", &args, dir);
    p.wait_for_stdout("proxy: ready", LIMIT);
    (p, report)
}

/// Publishes `n` messages on `key` at `rate` Hz from side a and receives `keyexpr` on
/// side b; returns what the subscriber got.
fn pub_sub(dir: &Path, pa: u16, pb: u16, key: &str, keyexpr: &str, n: u64) -> Vec<Received> {
    let clients = workspace().join("tests/clients");
    let out = dir.join("received.txt");
    let mut sub = Command::new(python());
    sub.arg(clients.join("proxy-sub.py"))
        .arg(format!("tcp/127.0.0.1:{pb}"))
        .arg(keyexpr)
        .arg(&out)
        .args(["1.5", "60"]);
    let mut sub = Proc::spawn_command("sub", sub, dir);
    let mut publ = Command::new(python());
    publ.arg(clients.join("proxy-pub.py"))
        .arg(format!("tcp/127.0.0.1:{pa}"))
        .arg(key)
        .arg(n.to_string())
        .arg("1000");
    let mut publ = Proc::spawn_command("pub", publ, dir);
    publ.expect_success(LIMIT);
    sub.expect_success(LIMIT);
    std::fs::read_to_string(&out)
        .expect("the subscriber's lines")
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(' ').collect();
            Received {
                seq: f[0].parse().expect("seq"),
                delay_ms: f[1].parse().expect("delay"),
                attachment: f.get(2).unwrap_or(&"").to_string(),
            }
        })
        .collect()
}

/// Ends the proxy as Ctrl-C would and reads its report.
fn stop(mut proxy: Proc, report: &Path) -> serde_json::Value {
    proxy.terminate();
    proxy.expect_success(LIMIT);
    json(report)
}

#[test]
fn ten_thousand_messages_through_uniform_jitter_and_bernoulli_loss() {
    let _slot = realtime_slot();
    let dir = out_dir("proxy-jitter");
    let (pa, pb) = (free_port(), free_port());
    let config = format!(
        r#"
seed = 11
[a]
listen = ["tcp/127.0.0.1:{pa}"]
[b]
listen = ["tcp/127.0.0.1:{pb}"]
[[route]]
name = "chatter"
key = "demo/chatter/**"
direction = "a_to_b"
channel = {{ delay_ms = 50.0, order = "reorder", jitter = {{ kind = "uniform", ms = 10.0 }}, loss = {{ kind = "bernoulli", p = 0.05 }} }}
"#
    );
    let (proxy, report) = start_proxy(&dir, &config);
    let n = 10_000u64;
    let got = pub_sub(&dir, pa, pb, "demo/chatter/x", "demo/**", n);
    let r = stop(proxy, &report);
    let lane = &r["routes"][0];
    let ch = &lane["channel"];
    let lost = n - got.len() as u64;
    // Binomial(10000, 0.05): mean 500, sd 21.8; the two-sided 99 % interval.
    println!(
        "received {} of {n}, lost {lost}; proxy: {}",
        got.len(),
        serde_json::to_string(ch).unwrap_or_default()
    );
    assert!((444..=556).contains(&lost), "lost {lost}");
    assert_eq!(ch["sent"], n);
    assert_eq!(ch["lost"], lost, "every delivery reached the subscriber");
    assert_eq!(lane["forwarded"], n - lost);
    assert!(
        got.iter().all(|m| m.attachment == "att"),
        "attachments forwarded"
    );
    // The model's delays: uniform on [40, 60] ms.
    let (p50, p99) = (
        ch["delay_ms"]["p50"].as_f64().expect("p50"),
        ch["delay_ms"]["p99"].as_f64().expect("p99"),
    );
    assert!((49.4..=50.6).contains(&p50), "model p50 {p50}");
    assert!((59.3..=60.0).contains(&p99), "model p99 {p99}");
    // What the subscriber saw: the model plus the proxy's two hops. What the hops add is
    // the host's (`teleop bench --what proxy` measures it); a bound on it here would
    // measure the machine (a stalled host once put the subscriber's p99 9.5 ms above the
    // model's). So the test bounds what tells the model from a wrong one: nothing faster
    // than the model's 40 ms; the fastest percent in the model's lower half (without the
    // jitter nothing arrives before 50 ms); the median below the model's 60 ms maximum
    // (the delay applied twice puts every message at 80 ms or more).
    let mut d: Vec<f64> = got.iter().map(|m| m.delay_ms).collect();
    d.sort_by(f64::total_cmp);
    let (s01, s50, s99) = (quantile(&d, 0.01), quantile(&d, 0.5), quantile(&d, 0.99));
    println!(
        "subscriber: min {:.3} ms, p1 {s01:.3} ms, p50 {s50:.3} ms (model {p50:.3}), \
         p99 {s99:.3} ms (model {p99:.3})",
        d[0]
    );
    assert!(
        d[0] >= 40.0,
        "nothing faster than the model allows: {}",
        d[0]
    );
    assert!((40.0..50.0).contains(&s01), "subscriber p1 {s01}: jitter");
    assert!(
        (p50..60.0).contains(&s50),
        "subscriber p50 {s50} against {p50}"
    );
    // Reorder: messages overtake each other, as configured.
    let overtaken = got.windows(2).filter(|w| w[1].seq < w[0].seq).count();
    assert!(
        overtaken > 100,
        "{overtaken} overtakings with order = reorder"
    );
    assert!(ch["reordered"].as_u64().expect("reordered") > 100);
    // The subscriber's hello came back through the proxy unmatched, unimpaired.
    assert!(r["unmatched_b_to_a"]["passed"].as_u64().expect("passed") >= 1);
    assert_eq!(r["queue_overflow"], 0);
}

#[test]
fn a_delay_step_and_an_outage_on_schedule_in_order() {
    let _slot = realtime_slot();
    let dir = out_dir("proxy-schedule");
    let (pa, pb) = (free_port(), free_port());
    let config = format!(
        r#"
default = "drop"
[a]
listen = ["tcp/127.0.0.1:{pa}"]
[b]
listen = ["tcp/127.0.0.1:{pb}"]
[[route]]
name = "hello"
key = "proxy-test/**"
direction = "b_to_a"
[[route]]
name = "chatter"
key = "demo/**"
direction = "a_to_b"
channel = {{ delay_ms = 20.0 }}
[[route.schedule]]
at_s = 4.0
set = {{ delay_ms = 100.0 }}
[[route.schedule]]
at_s = 6.0
outage_s = 1.0
"#
    );
    let mcap = dir.join("passed.mcap");
    let (proxy, report) = start_proxy_with(
        &dir,
        &config,
        &["--record".into(), mcap.display().to_string()],
    );
    let n = 8_000u64;
    let got = pub_sub(&dir, pa, pb, "demo/x", "demo/**", n);
    let r = stop(proxy, &report);
    let lane = &r["routes"][1];
    let ch = &lane["channel"];
    println!("proxy: {}", serde_json::to_string(lane).unwrap_or_default());
    let outage = ch["outage"].as_u64().expect("outage");
    // 1 s of a 1 kHz stream, give or take the publisher's own timing.
    assert!(
        (980..=1020).contains(&outage),
        "{outage} lost to the outage"
    );
    assert_eq!(got.len() as u64, n - outage, "everything else arrived");
    assert!(
        got.windows(2).all(|w| w[0].seq < w[1].seq),
        "fifo: in order"
    );
    let early: Vec<f64> = got.iter().take(300).map(|m| m.delay_ms).collect();
    let late: Vec<f64> = got.iter().rev().take(300).map(|m| m.delay_ms).collect();
    assert!(
        // Never faster than the model; the median nearer the model's delay than any
        // other value in force (what the hops add is the host's, measured by `teleop
        // bench --what proxy`: a tighter bound would measure the machine).
        early.iter().all(|&d| d >= 20.0) && (20.0..60.0).contains(&median(&early)),
        "before the step: {early:?}"
    );
    assert!(
        // The step's 100 ms in force, applied once (twice would be 200 ms).
        late.iter().all(|&d| d >= 100.0) && (100.0..150.0).contains(&median(&late)),
        "after it: {late:?}"
    );
    assert_eq!(lane["changes"].as_array().map(Vec::len), Some(2));
    // What passed, recorded: read back with the `mcap` Python library.
    let o = Command::new(python())
        .arg("-c")
        .arg(
            "import sys, json, collections\nfrom mcap.reader import make_reader\n\
             n = collections.Counter(); k = collections.Counter()\n\
             for _, ch, m in make_reader(open(sys.argv[1], 'rb')).iter_messages():\n\
             \x20   d = json.loads(m.data); n[ch.topic] += 1; k[d['kind']] += 1\n\
             \x20   assert d['released_s'] >= d['due_s'] >= d['arrived_s'] and d['size'] == (16 if d['key'] == 'demo/x' else 5), d\n\
             print(json.dumps({'topics': n, 'kinds': k}))",
        )
        .arg(&mcap)
        .output()
        .expect("python mcap");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(
        m["topics"]["/proxy/chatter/a_to_b"], lane["forwarded"],
        "{m}"
    );
    let hellos = r["routes"][0]["forwarded"].as_u64().expect("hellos");
    assert_eq!(m["topics"]["/proxy/hello/b_to_a"], hellos, "{m}");
    assert_eq!(m["kinds"]["put"], n - outage + hellos, "{m}");
    assert_eq!(r["recorded"].as_u64(), Some(n - outage + hellos), "{m}");
    // The unmatched traffic was dropped and counted (nothing else was published).
    assert_eq!(r["unmatched_a_to_b"]["passed"], 0);
}

#[test]
fn a_bad_proxy_file_names_its_key() {
    let dir = out_dir("proxy-bad");
    let sides = "[a]\nlisten = [\"tcp/127.0.0.1:1\"]\n[b]\nlisten = [\"tcp/127.0.0.1:2\"]\n";
    for (body, needle) in [
        (
            "[[route]]\nkey = \"a/**\"\ndirection = \"a_to_b\"\nchannel = { loss = { kind = \"bernoulli\", p = 1.5 } }\n",
            "route[0].channel",
        ),
        (
            "[[route]]\nkey = \"a/**\"\ndirection = \"a_to_b\"\nchannel = { delay_mss = 1.0 }\n",
            "route[0].channel.delay_mss",
        ),
        ("[[route]]\nkey = \"a/**x\"\ndirection = \"a_to_b\"\n", "route[0].key"),
        ("[[route]]\nkey = \"a/**\"\ndirection = \"up\"\n", "route[0].direction"),
        (
            "[[route]]\nkey = \"a/**\"\ndirection = \"both\"\n[[route.schedule]]\nat_s = 1.0\nset = { \"loss.p\" = 2.0 }\n",
            "route[0].schedule[0].set",
        ),
        ("default = \"maybe\"\n", "default"),
        // A control session that only connects, unauthenticated: refused.
        (
            "[control]\nconnect = [\"tcp/127.0.0.1:3\"]\n",
            "control.connect",
        ),
    ] {
        let file = dir.join("bad.toml");
        std::fs::write(&file, format!("{body}{sides}")).expect("file");
        let a = ["proxy", "--check", "--config", &file.display().to_string()].map(String::from);
        let err = teleop_tests::teleop_refused(&a, &dir, "proxy-check", LIMIT);
        assert!(err.contains(needle), "{body}: the error should name {needle}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// Runs `script` on side a and side b at once (each `python SCRIPT ENDPOINT SIDE OUT`);
/// returns both reports.
fn both_sides(
    dir: &Path,
    script: &str,
    pa: u16,
    pb: u16,
) -> (serde_json::Value, serde_json::Value) {
    let path = workspace().join("tests/clients").join(script);
    let spawn = |side: &str, port: u16| {
        let mut c = Command::new(python());
        c.arg(&path)
            .arg(format!("tcp/127.0.0.1:{port}"))
            .arg(side)
            .arg(dir.join(format!("{side}.json")));
        Proc::spawn_command(side, c, dir)
    };
    let mut b = spawn("b", pb);
    let mut a = spawn("a", pa);
    a.expect_success(LIMIT);
    b.expect_success(LIMIT);
    (json(&dir.join("a.json")), json(&dir.join("b.json")))
}

#[test]
fn a_query_and_a_liveliness_token_through_100_ms_routes() {
    let _slot = realtime_slot();
    let dir = out_dir("proxy-graph");
    let (pa, pb) = (free_port(), free_port());
    let config = format!(
        r#"
default = "drop"
[a]
listen = ["tcp/127.0.0.1:{pa}"]
[b]
listen = ["tcp/127.0.0.1:{pb}"]
[[route]]
name = "hello"
key = "proxy-test/**"
direction = "a_to_b"
[[route]]
name = "service"
key = "svc/**"
direction = "a_to_b"
channel = {{ delay_ms = 100.0 }}
[[route]]
name = "graph"
key = "robots/**"
direction = "b_to_a"
channel = {{ delay_ms = 100.0 }}
"#
    );
    let (proxy, report) = start_proxy(&dir, &config);
    let (a, b) = both_sides(&dir, "proxy-graph.py", pa, pb);
    let r = stop(proxy, &report);
    println!("a: {a}\nb: {b}");
    // The query goes a → b through 100 ms, its reply back through the route's reply lane.
    for (i, q) in a["queries"].as_array().expect("queries").iter().enumerate() {
        assert_eq!(
            q["replies"],
            serde_json::json!([format!("pong:ping{i}")]),
            "{q}"
        );
        let rtt = q["round_trip_ms"].as_f64().expect("ms");
        assert!(
            // Both lanes' 100 ms, once each: one missing or doubled would be 100 or
            // 300 ms (the hops' own time is the host's: `teleop bench --what proxy`).
            (200.0..250.0).contains(&rtt),
            "query {i}: {rtt} ms through 2 × 100 ms"
        );
    }
    assert_eq!(r["routes"][1]["queries"], 3);
    assert_eq!(r["routes"][1]["replies"], 3);
    // The token: on side a 100 ms after it was declared on b, gone 100 ms after it went.
    let t = a["tokens"].as_array().expect("token events");
    assert_eq!(t.len(), 2, "{t:?}");
    assert_eq!(t[0][0], "robots/r1");
    assert!(t[0][1].as_str().expect("kind").contains("PUT"));
    assert!(t[1][1].as_str().expect("kind").contains("DELETE"));
    let appeared = (t[0][2].as_f64().expect("t") - b["declared"].as_f64().expect("t")) * 1e3;
    let gone = (t[1][2].as_f64().expect("t") - b["undeclared"].as_f64().expect("t")) * 1e3;
    println!(
        "token seen on a {appeared:.1} ms after it was declared on b, gone {gone:.1} ms after"
    );
    // The route's 100 ms, once: not delayed or delayed twice would be 0 or 200 ms.
    assert!(
        (100.0..150.0).contains(&appeared),
        "appeared after {appeared} ms"
    );
    assert!((100.0..150.0).contains(&gone), "gone after {gone} ms");
    assert_eq!(r["routes"][2]["tokens"], 1);
    // The token came and went: the proxy follows none of its own any more.
    assert_eq!(r["own_tokens_tracked"], serde_json::json!([0, 0]), "{r}");
}

#[test]
fn ros2_shaped_traffic_one_topic_delayed_another_not() {
    let _slot = realtime_slot();
    let dir = out_dir("proxy-ros2");
    let (pa, pb) = (free_port(), free_port());
    // rmw_zenoh's layout (docs/proxy-ros2.md): /cmd_vel delayed 200 ms, its graph tokens
    // delayed 100 ms both ways, /chatter and everything else unimpaired.
    let config = format!(
        r#"
[a]
listen = ["tcp/127.0.0.1:{pa}"]
[b]
listen = ["tcp/127.0.0.1:{pb}"]
[[route]]
name = "cmd_vel"
key = "0/cmd_vel/**"
direction = "a_to_b"
channel = {{ delay_ms = 200.0 }}
[[route]]
name = "graph"
key = "@ros2_lv/0/**"
direction = "both"
channel = {{ delay_ms = 100.0 }}
"#
    );
    let (proxy, report) = start_proxy(&dir, &config);
    let script = workspace().join("tests/clients/ros2-shaped.py");
    let spawn = |role: &str, port: u16| {
        let mut c = Command::new(python());
        c.arg(&script)
            .arg(format!("tcp/127.0.0.1:{port}"))
            .arg(role)
            .arg(dir.join(format!("{role}.json")))
            .args(["--n", "300"]);
        Proc::spawn_command(role, c, dir.as_path())
    };
    let mut sub = spawn("sub", pb);
    let mut publ = spawn("pub", pa);
    publ.expect_success(LIMIT);
    sub.expect_success(LIMIT);
    let r = stop(proxy, &report);
    let s = json(&dir.join("sub.json"));
    println!(
        "sub: {}",
        serde_json::to_string(&s["topics"]).unwrap_or_default()
    );
    let (cmd, chatter) = (&s["topics"]["/cmd_vel"], &s["topics"]["/chatter"]);
    assert_eq!(cmd["received"], 300);
    assert_eq!(chatter["received"], 300);
    assert_eq!(
        cmd["attachments_ok"], 300,
        "rmw_zenoh's attachment forwarded unchanged"
    );
    let p50 = |t: &serde_json::Value| t["delay_ms"]["p50"].as_f64().expect("p50");
    // Medians nearer their own route's delay than any other in the file (200, 100, 0 ms;
    // what the hops add is the host's, measured by `teleop bench --what proxy`).
    assert!(
        (200.0..250.0).contains(&p50(cmd)),
        "/cmd_vel p50 {}",
        p50(cmd)
    );
    assert!(p50(chatter) < 50.0, "/chatter p50 {}", p50(chatter));
    // The talker's node and publisher tokens reached the listener's side, and went.
    let seen = s["tokens_seen"].as_array().expect("tokens");
    let talker: Vec<&serde_json::Value> = seen
        .iter()
        .filter(|t| {
            t["key"]
                .as_str()
                .is_some_and(|k| k.contains("shaped_talker"))
        })
        .collect();
    assert_eq!(talker.len(), 3, "NN + 2 MP: {seen:?}");
    assert!(
        talker.iter().all(|t| !t["disappeared_ms"].is_null()),
        "{talker:?}"
    );
    // And the listener's reached the talker's side (both ways).
    let p = json(&dir.join("pub.json"));
    let listener = p["tokens_seen"]
        .as_array()
        .expect("tokens")
        .iter()
        .filter(|t| {
            t["key"]
                .as_str()
                .is_some_and(|k| k.contains("shaped_listener"))
        })
        .count();
    assert_eq!(listener, 3, "NN + 2 MS: {}", p["tokens_seen"]);
    let graph: u64 = r["routes"]
        .as_array()
        .expect("routes")
        .iter()
        .filter(|l| l["route"] == "graph")
        .map(|l| l["tokens"].as_u64().expect("tokens"))
        .sum();
    assert_eq!(graph, 6);
    assert_eq!(r["own_tokens_tracked"], serde_json::json!([0, 0]), "{r}");
}

#[test]
fn a_live_change_takes_effect_and_a_bad_one_changes_nothing() {
    let _slot = realtime_slot();
    let dir = out_dir("proxy-live");
    let (pa, pb, pc) = (free_port(), free_port(), free_port());
    let config = format!(
        r#"
[a]
listen = ["tcp/127.0.0.1:{pa}"]
[b]
listen = ["tcp/127.0.0.1:{pb}"]
[control]
listen = ["tcp/127.0.0.1:{pc}"]
prefix = "lab/proxy"
[[route]]
name = "chatter"
key = "demo/**"
direction = "a_to_b"
channel = {{ delay_ms = 20.0 }}
"#
    );
    let (proxy, report) = start_proxy(&dir, &config);
    // 2.5 s after it starts (the stream runs 4 s from about 1 s): a bad change, then 80 ms.
    // The operator connects with the configuration the proxy wrote; nobody else may.
    let operator = dir.join("proxy-kit/operator.json5");
    let mut op = Command::new(python());
    op.arg(workspace().join("tests/clients/proxy-operator.py"))
        .arg(&operator)
        .args(["lab/proxy", "chatter", "2.5", "loss.p=2", "delay_ms=80"]);
    let mut op = Proc::spawn_command("operator", op, &dir);
    let mut nobody = Command::new(python());
    nobody
        .arg(workspace().join("tests/clients/proxy-operator.py"))
        .arg(format!("tcp/127.0.0.1:{pc}"))
        .args(["lab/proxy", "chatter", "1.0", "delay_ms=500"]);
    let mut nobody = Proc::spawn_command("nobody", nobody, &dir);
    let got = pub_sub(&dir, pa, pb, "demo/x", "demo/**", 4000);
    op.expect_success(LIMIT);
    nobody.expect_success(LIMIT);
    let r = stop(proxy, &report);
    let refused = nobody.stdout_text();
    println!("a client without credentials: {refused}");
    assert!(
        refused.contains("refused") || refused.contains("\"none\": true"),
        "a client without credentials was answered: {refused}"
    );
    let kit = std::fs::read_to_string(&operator).expect("operator.json5");
    assert!(!kit.contains("dictionary"), "{kit}");
    let answers: Vec<serde_json::Value> = op
        .stdout_text()
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    println!("operator: {answers:?}");
    assert!(
        answers[0]["err"]
            .as_str()
            .is_some_and(|e| e.contains("loss.p")),
        "{}",
        answers[0]
    );
    assert!(
        answers[1]["ok"]
            .as_str()
            .is_some_and(|t| t.contains("delay_ms = 80.0")),
        "{}",
        answers[1]
    );
    assert!(
        answers[2]["ok"]
            .as_str()
            .is_some_and(|t| t.contains("delay_ms = 80.0")),
        "{}",
        answers[2]
    );
    assert_eq!(got.len(), 4000);
    let early: Vec<f64> = got.iter().take(200).map(|m| m.delay_ms).collect();
    let late: Vec<f64> = got.iter().rev().take(200).map(|m| m.delay_ms).collect();
    assert!(
        // Never faster than the model; the median nearer 20 ms than the change's 80 ms
        // (what the hops add is the host's, measured by `teleop bench --what proxy`).
        early.iter().all(|&d| d >= 20.0) && (20.0..50.0).contains(&median(&early)),
        "before: {early:?}"
    );
    assert!(
        // The change's 80 ms in force, applied once (twice would be 160 ms).
        late.iter().all(|&d| d >= 80.0) && (80.0..120.0).contains(&median(&late)),
        "after: {late:?}"
    );
    let changes = r["routes"][0]["changes"].as_array().expect("changes");
    assert_eq!(changes.len(), 1, "only the good change: {changes:?}");
    assert!(changes[0]["change"]
        .as_str()
        .is_some_and(|c| c.starts_with("live: delay_ms=80")));
}

#[test]
fn a_message_larger_than_the_other_side_takes_is_counted_not_forwarded() {
    let dir = out_dir("proxy-sizes");
    let (pa, pb) = (free_port(), free_port());
    let config = format!(
        r#"
[a]
listen = ["tcp/127.0.0.1:{pa}"]
[b]
listen = ["tcp/127.0.0.1:{pb}"]
max_message_bytes = 1000
[[route]]
name = "demo"
key = "demo/**"
direction = "a_to_b"
"#
    );
    let (proxy, report) = start_proxy(&dir, &config);
    let (_, b) = both_sides(&dir, "proxy-sizes.py", pa, pb);
    let r = stop(proxy, &report);
    let got = b["got"].as_array().expect("got");
    let keys: Vec<&str> = got.iter().filter_map(|g| g[0].as_str()).collect();
    assert_eq!(
        keys,
        ["demo/small"; 5]
            .iter()
            .copied()
            .chain(["demo/done"])
            .collect::<Vec<_>>(),
        "{got:?}"
    );
    assert_eq!(r["routes"][0]["oversize"], 3, "{}", r["routes"][0]);
    assert_eq!(r["routes"][0]["forwarded"], 6);
    assert_eq!(
        r["unmatched_a_to_b"]["oversize"], 3,
        "{}",
        r["unmatched_a_to_b"]
    );
}
