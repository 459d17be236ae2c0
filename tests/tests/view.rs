//! The live view and the recordings, with real clients: the Foxglove protocol's own client
//! library (`@foxglove/ws-protocol`, run by Node) subscribes to `teleop up --view` and sets
//! a parameter; the MCAP files are read back by the `mcap` crate and by the Python `mcap`
//! package.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;
use teleop_tests::{
    free_port, json, node_modules, out_dir, python, realtime_slot, teleop, wait_for_file,
    workspace, Proc,
};

const LIMIT: Duration = Duration::from_secs(120);

/// Every topic of the view.
const TOPICS: [&str; 16] = [
    "/scene",
    "/sync",
    "/master/joints",
    "/master/remote",
    "/master/torque",
    "/master/estimate",
    "/master/effector",
    "/slave/joints",
    "/slave/remote",
    "/slave/torque",
    "/slave/estimate",
    "/slave/effector",
    "/link/to_slave",
    "/link/to_master",
    "/channel/stats",
    "/events",
];

/// The topics with one message per logged step of an arm.
const PER_STEP: [&str; 10] = [
    "/master/joints",
    "/master/remote",
    "/master/torque",
    "/master/estimate",
    "/master/effector",
    "/slave/joints",
    "/slave/remote",
    "/slave/torque",
    "/slave/estimate",
    "/slave/effector",
];

/// What the Rust reader found in a file.
struct Read {
    counts: BTreeMap<String, u64>,
    /// Message bodies per topic, in file order.
    bodies: BTreeMap<String, Vec<Vec<u8>>>,
    summary: mcap::Summary,
    schemas: BTreeMap<String, (String, String)>,
}

fn read_mcap(path: &Path) -> Read {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut counts = BTreeMap::new();
    let mut bodies: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    let mut schemas = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("a valid message");
        let topic = m.channel.topic.clone();
        *counts.entry(topic.clone()).or_insert(0u64) += 1;
        if let Some(s) = &m.channel.schema {
            schemas.insert(
                topic.clone(),
                (m.channel.message_encoding.clone(), s.name.clone()),
            );
        }
        bodies.entry(topic).or_default().push(m.data.to_vec());
    }
    let summary = mcap::Summary::read(&bytes)
        .expect("a summary")
        .expect("the summary section is there");
    Read {
        counts,
        bodies,
        summary,
        schemas,
    }
}

/// Reads `path` with the Python `mcap` package: messages per topic, chunk compressions,
/// metadata and attachment names.
fn read_mcap_python(path: &Path, dir: &Path) -> serde_json::Value {
    let script = dir.join("read_mcap.py");
    std::fs::write(
        &script,
        r#"
import json, sys
from collections import Counter
from mcap.reader import make_reader

with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    counts = Counter(channel.topic for _, channel, _ in reader.iter_messages())
    summary = reader.get_summary()
    out = {
        "counts": counts,
        "compressions": sorted({c.compression for c in summary.chunk_indexes}),
        "chunks": len(summary.chunk_indexes),
        "metadata": {m.name: m.metadata for m in reader.iter_metadata()},
        "attachments": sorted(a.name for a in reader.iter_attachments()),
    }
print(json.dumps(out))
"#,
    )
    .expect("script");
    let py = python();
    let mut p = Proc::spawn(
        "read-mcap",
        py.to_str().expect("utf-8"),
        &[script.display().to_string(), path.display().to_string()],
        dir,
    );
    p.expect_success(Duration::from_secs(60));
    serde_json::from_str(&p.stdout_text()).expect("the reader's JSON")
}

fn node() -> PathBuf {
    std::env::var_os("PATH")
        .and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join("node"))
                .find(|p| p.is_file())
        })
        .expect("node on PATH (the Foxglove client test needs Node)")
}

fn csv_rows(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).expect("csv");
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect())
        .collect()
}

#[test]
fn export_of_the_paper_free_run_is_read_back_by_independent_readers() {
    let dir = out_dir("view-export");
    let run = dir.join("run");
    teleop(
        &["sim".into(), "--out".into(), run.display().to_string()],
        &dir,
        "sim",
        LIMIT,
    );
    let file = dir.join("free.mcap");
    let png = dir.join("scene.png");
    let out = teleop(
        &[
            "export".into(),
            run.display().to_string(),
            "--mcap".into(),
            file.display().to_string(),
            "--snapshot".into(),
            png.display().to_string(),
        ],
        &dir,
        "export",
        LIMIT,
    );
    println!("{out}");
    let r = read_mcap(&file);
    let master = csv_rows(&run.join("master.csv"));
    let slave = csv_rows(&run.join("slave.csv"));
    assert_eq!((master.len(), slave.len()), (10_000, 10_000));
    for t in PER_STEP {
        assert_eq!(r.counts.get(t), Some(&10_000), "{t}: {:?}", r.counts);
    }
    assert_eq!(r.counts.get("/sync"), Some(&10_000));
    assert_eq!(r.counts.get("/scene"), Some(&1_000));
    assert_eq!(r.counts.get("/channel/stats"), Some(&1));
    // One arrival per fresh sample: the rows whose remote sample time rose (column tr).
    for (topic, rows) in [("/link/to_slave", &slave), ("/link/to_master", &master)] {
        let mut last = f64::NEG_INFINITY;
        let fresh = rows
            .iter()
            .filter(|r| {
                let rise = r[11].is_finite() && r[11] > last;
                if r[11].is_finite() {
                    last = last.max(r[11]);
                }
                rise
            })
            .count() as u64;
        assert!(fresh > 9000, "{topic}: {fresh}");
        assert_eq!(r.counts.get(topic), Some(&fresh), "{topic}");
    }
    // The values are the log's, exactly: row 1234 of the slave.
    let j: serde_json::Value =
        serde_json::from_slice(&r.bodies["/slave/joints"][1234]).expect("JSON");
    assert_eq!(j["k"], 1234);
    assert_eq!(j["q"][0].as_f64(), Some(slave[1234][1]));
    assert_eq!(j["dq"][1].as_f64(), Some(slave[1234][4]));
    let e: serde_json::Value =
        serde_json::from_slice(&r.bodies["/master/estimate"][9999]).expect("JSON");
    assert_eq!(e["theta_hat"][2].as_f64(), Some(master[9999][18]));
    // Foxglove's own schemas where the stock panels need them.
    assert_eq!(
        r.schemas["/scene"],
        ("protobuf".to_string(), "foxglove.SceneUpdate".to_string())
    );
    assert_eq!(
        r.schemas["/sync"],
        ("json".to_string(), "teleop.Sync".to_string())
    );
    // Compressed chunks and the indexes a reader seeks with.
    assert!(!r.summary.chunk_indexes.is_empty());
    assert!(r
        .summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "lz4" && !c.message_index_offsets.is_empty()));
    let meta: Vec<&str> = r
        .summary
        .metadata_indexes
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(meta, ["teleop", "scenario"]);
    let att: Vec<&str> = r
        .summary
        .attachment_indexes
        .iter()
        .map(|a| a.name.as_str())
        .collect();
    assert_eq!(att, ["scenario.toml", "summary.json"]);
    let bytes = std::fs::metadata(&file).expect("file").len();
    let csv = std::fs::metadata(run.join("master.csv"))
        .expect("csv")
        .len()
        + std::fs::metadata(run.join("slave.csv")).expect("csv").len();
    println!("mcap {bytes} bytes, csv {csv} bytes");
    // The independent reader agrees.
    let py = read_mcap_python(&file, &dir);
    for (t, n) in &r.counts {
        assert_eq!(py["counts"][t].as_u64(), Some(*n), "python, {t}");
    }
    assert_eq!(py["compressions"], serde_json::json!(["lz4"]));
    assert_eq!(
        py["metadata"]["teleop"]["scenario"], "paper-free",
        "{}",
        py["metadata"]
    );
    assert!(py["metadata"]["scenario"]["toml"]
        .as_str()
        .is_some_and(|t| t.contains("duration_s = 10")));
    assert_eq!(
        py["attachments"],
        serde_json::json!(["scenario.toml", "summary.json"])
    );
    let head = std::fs::read(&png).expect("snapshot");
    assert!(head.starts_with(b"\x89PNG"), "a PNG");
}

#[test]
fn export_of_a_panda_run_carries_its_seven_joints_and_its_tip_in_space() {
    let dir = out_dir("view-export-panda");
    let run = dir.join("run");
    let scn = workspace().join("deploy/scenarios/panda-contact.toml");
    teleop(
        &[
            "sim".into(),
            "--scenario".into(),
            scn.display().to_string(),
            "--set".into(),
            "duration_s=4".into(),
            "--out".into(),
            run.display().to_string(),
        ],
        &dir,
        "sim",
        LIMIT,
    );
    let file = dir.join("panda.mcap");
    let png = dir.join("scene.png");
    teleop(
        &[
            "export".into(),
            run.display().to_string(),
            "--mcap".into(),
            file.display().to_string(),
            "--snapshot".into(),
            png.display().to_string(),
        ],
        &dir,
        "export",
        LIMIT,
    );
    let r = read_mcap(&file);
    for t in PER_STEP {
        assert_eq!(r.counts.get(t), Some(&4_000), "{t}: {:?}", r.counts);
    }
    assert_eq!(r.counts.get("/scene"), Some(&400));
    let slave = csv_rows(&run.join("slave.csv"));
    // Columns: t, q1..q7, dq1..dq7, ..., theta1..theta39, x, y, z, fx, fy, fz, e_pc.
    assert_eq!(slave[0].len(), 97);
    let j: serde_json::Value =
        serde_json::from_slice(&r.bodies["/slave/joints"][3500]).expect("JSON");
    let q = j["q"].as_array().expect("q");
    assert_eq!(q.len(), 7);
    for (i, v) in q.iter().enumerate() {
        assert_eq!(v.as_f64(), Some(slave[3500][1 + i]), "q{}", i + 1);
    }
    let e: serde_json::Value =
        serde_json::from_slice(&r.bodies["/slave/effector"][3500]).expect("JSON");
    let (x, fz) = (3 + 49 + 39 - 1, 3 + 49 + 39 - 1 + 5);
    assert_eq!(e["z"].as_f64(), Some(slave[3500][x + 2]));
    assert_eq!(e["fz"].as_f64(), Some(slave[3500][fz]));
    assert!(
        slave[3500][fz] > 0.0,
        "in contact with the table at 3.5 s (from 2.87 s)"
    );
    let th: serde_json::Value =
        serde_json::from_slice(&r.bodies["/master/estimate"][0]).expect("JSON");
    assert_eq!(th["theta_hat"].as_array().map(Vec::len), Some(39));
    // The independent reader agrees.
    let py = read_mcap_python(&file, &dir);
    for (t, n) in &r.counts {
        assert_eq!(py["counts"][t].as_u64(), Some(*n), "python, {t}");
    }
    assert_eq!(py["metadata"]["teleop"]["scenario"], "panda-contact");
    let head = std::fs::read(&png).expect("snapshot");
    assert!(head.starts_with(b"\x89PNG"), "a PNG");
}

#[test]
fn the_torque_topics_carry_what_the_passivity_controller_dissipated() {
    // TDPA against the wall under 0.5 s: the sides' passivity controllers dissipate.
    let dir = out_dir("view-tdpa");
    let run = dir.join("run");
    teleop(
        &[
            "sim".into(),
            "--scenario".into(),
            workspace()
                .join("deploy/scenarios/paper-contact-delay.toml")
                .display()
                .to_string(),
            "--set".into(),
            "controller.kind=tdpa".into(),
            "--set".into(),
            "duration_s=3".into(),
            "--out".into(),
            run.display().to_string(),
        ],
        &dir,
        "sim",
        LIMIT,
    );
    let file = dir.join("tdpa.mcap");
    teleop(
        &[
            "export".into(),
            run.display().to_string(),
            "--mcap".into(),
            file.display().to_string(),
        ],
        &dir,
        "export",
        LIMIT,
    );
    let r = read_mcap(&file);
    let mut dissipated = 0.0;
    for side in ["master", "slave"] {
        let rows = csv_rows(&run.join(format!("{side}.csv")));
        let bodies = &r.bodies[&format!("/{side}/torque")];
        assert_eq!(bodies.len(), rows.len(), "{side}");
        for (k, (b, row)) in bodies.iter().zip(&rows).enumerate() {
            let m: serde_json::Value = serde_json::from_slice(b).expect("JSON");
            // Column 23 is `e_pc`.
            assert_eq!(m["e_pc"].as_f64(), Some(row[23]), "{side}, row {k}");
        }
        dissipated += rows.last().expect("rows")[23];
    }
    // 0.25 J in these 3 s (22 J in the scenario's 10).
    assert!(dissipated > 0.1, "{dissipated} J");
    let summary = json(&run.join("summary.json"));
    let reported = summary["metrics"]["pc_dissipated_j"]
        .as_f64()
        .expect("metric");
    assert!(
        (reported - dissipated).abs() < 1e-9 * dissipated,
        "{reported} J in summary.json, {dissipated} J in the logs"
    );
}

#[test]
fn a_lockstep_recording_holds_what_the_export_of_its_run_holds() {
    let dir = out_dir("view-record-lockstep");
    let run = dir.join("run");
    let live = dir.join("live.mcap");
    teleop(
        &[
            "up".into(),
            "--clock".into(),
            "sim".into(),
            "--quiet".into(),
            "--record".into(),
            live.display().to_string(),
            "--view-port".into(),
            "0".into(),
            "--set".into(),
            "duration_s=3".into(),
            "--out".into(),
            run.display().to_string(),
        ],
        &dir,
        "up",
        LIMIT,
    );
    let v = json(&run.join("view.json"));
    assert_eq!(v["rows"], serde_json::json!([3000, 3000]), "{v}");
    assert_eq!(v["rows_missed"], serde_json::json!([0, 0]), "{v}");
    let exported = dir.join("exported.mcap");
    teleop(
        &[
            "export".into(),
            run.display().to_string(),
            "--mcap".into(),
            exported.display().to_string(),
        ],
        &dir,
        "export",
        LIMIT,
    );
    let (a, b) = (read_mcap(&live), read_mcap(&exported));
    // Same rows through the same conversion: the same messages, byte for byte.
    for t in PER_STEP
        .iter()
        .chain(&["/sync", "/scene", "/link/to_slave", "/link/to_master"])
    {
        assert_eq!(a.counts.get(*t), b.counts.get(*t), "{t}");
        assert!(a.bodies[*t] == b.bodies[*t], "{t} differs");
    }
    assert_eq!(a.counts["/master/joints"], 3000);
}

/// Runs the Foxglove client library (`node`, its packages in `nm`; its output in `dir`)
/// against the view whose URL `url_file` holds while `up` runs, setting `set` once the first `/sync` came; waits
/// for both to end and returns what the client saw.
fn foxglove_client(
    up: &mut Proc,
    (node, nm): (&Path, &Path),
    dir: &Path,
    url_file: &Path,
    set: &str,
) -> serde_json::Value {
    let script = workspace().join("tests/clients/foxglove-client.cjs");
    let mut client = Proc::spawn(
        "foxglove-client",
        node.to_str().expect("utf-8"),
        &[
            script.display().to_string(),
            nm.display().to_string(),
            url_file.display().to_string(),
            "60".into(),
            set.into(),
        ],
        dir,
    );
    up.expect_success(LIMIT);
    client.expect_success(Duration::from_secs(70));
    serde_json::from_str(&client.stdout_text())
        .unwrap_or_else(|e| panic!("{e}: {}", client.stdout_text()))
}

#[test]
fn the_foxglove_client_library_sees_every_topic_and_sets_the_delay() {
    let _slot = realtime_slot();
    let nm = node_modules();
    let node = node();
    let dir = out_dir("view-live");
    let run = dir.join("run");
    let live = dir.join("live.mcap");
    let port = free_port();
    let steps = 4000u64;
    let mut up = Proc::spawn(
        "up",
        "teleop",
        &[
            "up".into(),
            "--view".into(),
            "--view-control".into(),
            "--view-port".into(),
            port.to_string(),
            "--record".into(),
            live.display().to_string(),
            "--set".into(),
            "duration_s=4".into(),
            "--out".into(),
            run.display().to_string(),
        ],
        &dir,
    );
    // The view writes its URL, token included, once it serves.
    let url_file = run.join("view.url");
    wait_for_file(&url_file, Duration::from_secs(30));
    let c = foxglove_client(
        &mut up,
        (&node, &nm),
        &dir,
        &url_file,
        "channel.to_slave.delay_ms=700",
    );
    println!("client: {}", c["counts"]);
    assert_eq!(
        c["closed"], true,
        "the view closed the connection at the end"
    );
    for t in TOPICS {
        assert!(
            c["counts"][t].as_u64().unwrap_or(0) > 0,
            "{t}: {}",
            c["counts"]
        );
    }
    // The client subscribes as the run starts: it sees (nearly) every step.
    for t in PER_STEP {
        let n = c["counts"][t].as_u64().unwrap_or(0);
        assert!(n >= steps * 9 / 10 && n <= steps, "{t}: {n}");
    }
    assert_eq!(c["schemas"]["/scene"], "protobuf/foxglove.SceneUpdate");
    assert_eq!(c["schemas"]["/events"], "protobuf/foxglove.Log");
    // The parameters are the channel's, and the set one changed the emulator's delay.
    let before = c["before"].as_array().expect("parameters read");
    assert!(
        before.iter().any(|p| p["name"] == "channel.to_slave.delay_ms"
            && p["value"].as_f64() == Some(500.0)),
        "{before:?}"
    );
    assert_eq!(
        c["after"],
        serde_json::json!([{"name": "channel.to_slave.delay_ms", "type": "float64", "value": 700}]),
        "{c}"
    );
    let ch = json(&run.join("channel.json"));
    let changes = ch["changes"].as_array().expect("changes");
    assert_eq!(changes.len(), 1, "{changes:?}");
    assert_eq!(changes[0]["source"], "live");
    assert_eq!(changes[0]["direction"], "to_slave");
    assert_eq!(changes[0]["set"]["delay_ms"], 700.0);
    let s = json(&run.join("summary.json"));
    assert_eq!(s["channel_changes"].as_array().map(Vec::len), Some(1));
    // What the view got, and the recording it made.
    let v = json(&run.join("view.json"));
    assert_eq!(v["rows"], serde_json::json!([steps, steps]), "{v}");
    assert_eq!(v["rows_missed"], serde_json::json!([0, 0]), "{v}");
    assert_eq!(v["parameter_sets"], 1);
    assert_eq!(v["parameter_refusals"], 0);
    assert_eq!(v["control"], true);
    assert!(v["max_clients"].as_u64() >= Some(1));
    let r = read_mcap(&live);
    for t in PER_STEP {
        assert_eq!(r.counts.get(t), Some(&steps), "{t}");
    }
    // The change is an event in the recording.
    let events: Vec<String> = r.bodies["/events"]
        .iter()
        .map(|b| String::from_utf8_lossy(b).into_owned())
        .collect();
    assert!(
        events.iter().any(|e| e.contains("delay_ms=700")),
        "{events:?}"
    );
    let py = read_mcap_python(&live, &dir);
    for (t, n) in &r.counts {
        assert_eq!(py["counts"][t].as_u64(), Some(*n), "python, {t}");
    }
    // A live recording carries the run's files, as an export does.
    let attached = py["attachments"].as_array().expect("attachments");
    for f in [
        "scenario.toml",
        "summary.json",
        "channel.json",
        "master.json",
        "slave.json",
        "view.json",
    ] {
        assert!(attached.iter().any(|n| n == f), "{f}: {attached:?}");
    }
}

#[test]
fn the_view_refuses_a_client_without_its_token_and_a_read_only_view_changes_nothing() {
    let _slot = realtime_slot();
    let nm = node_modules();
    let node = node();
    let py = python();
    let dir = out_dir("view-access");
    let run = dir.join("run");
    let port = free_port();
    let steps = 4000u64;
    // The default: a read-only view (observer identity), reachable with its token only.
    let mut up = Proc::spawn(
        "up",
        "teleop",
        &[
            "up".into(),
            "--view".into(),
            "--view-port".into(),
            port.to_string(),
            "--set".into(),
            "duration_s=4".into(),
            "--out".into(),
            run.display().to_string(),
        ],
        &dir,
    );
    let url_file = run.join("view.url");
    wait_for_file(&url_file, Duration::from_secs(30));
    let url = std::fs::read_to_string(&url_file).expect("view.url");
    let url = url.trim();
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&url_file)
            .expect("view.url")
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600, "view.url mode {mode:o}");
    }
    let token = url
        .strip_prefix(&format!("ws://127.0.0.1:{port}/"))
        .unwrap_or_else(|| panic!("{url}"));
    assert!(
        token.len() == 32 && token.bytes().all(|b| b.is_ascii_hexdigit()),
        "{url}"
    );
    // A client holding nothing, and one guessing a token of the right form: each tries to
    // set the delay toward the slave to 5 ms.
    let anonymous = format!("ws://127.0.0.1:{port}");
    let guess = format!("ws://127.0.0.1:{port}/{}", "0".repeat(32));
    let script = workspace().join("tests/clients/anonymous-view.py");
    let mut intruder = Proc::spawn(
        "anonymous-view",
        py.to_str().expect("utf-8"),
        &[script.display().to_string(), anonymous, guess],
        &dir,
    );
    intruder.expect_success(Duration::from_secs(60));
    let tried: serde_json::Value = serde_json::from_str(&intruder.stdout_text())
        .unwrap_or_else(|e| panic!("{e}: {}", intruder.stdout_text()));
    println!("without the token: {tried}");
    for t in tried.as_array().expect("attempts") {
        assert_eq!(t["refused"], true, "{t}");
        assert_eq!(t["status"], 401, "{t}");
    }
    // The token's holder reads everything, is told the view is read-only, and the change
    // it asks for is refused.
    let c = foxglove_client(
        &mut up,
        (&node, &nm),
        &dir,
        &url_file,
        "channel.to_slave.delay_ms=5",
    );
    // Every topic but `/events`: nothing changed the channel, and this run has no safe
    // behaviour to report.
    for t in TOPICS.iter().filter(|t| **t != "/events") {
        assert!(
            c["counts"][t].as_u64().unwrap_or(0) > 0,
            "{t}: {}",
            c["counts"]
        );
    }
    assert_eq!(c["counts"]["/events"], serde_json::Value::Null, "{c}");
    assert_eq!(c["before"], serde_json::json!([]), "{c}");
    assert_eq!(c["after"], serde_json::json!([]), "{c}");
    let statuses = c["statuses"].as_array().expect("statuses");
    assert!(
        statuses
            .iter()
            .any(|s| s.as_str().is_some_and(|s| s.starts_with("read-only view"))),
        "{statuses:?}"
    );
    // Nothing changed the channel; the view counted the refusals.
    // (`channel.json` and `summary.json` leave out an empty list of changes.)
    let ch = json(&run.join("channel.json"));
    assert_eq!(ch["changes"], serde_json::Value::Null, "{ch}");
    let s = json(&run.join("summary.json"));
    assert_eq!(s["channel_changes"], serde_json::Value::Null, "{s}");
    let v = json(&run.join("view.json"));
    println!("view.json: {v}");
    assert_eq!(v["control"], false, "{v}");
    assert_eq!(v["connections_refused"], 2, "{v}");
    assert_eq!(v["parameter_sets"], 1, "{v}");
    assert_eq!(v["parameter_refusals"], 1, "{v}");
    assert_eq!(v["parameter_refusals_read_only"], 1, "{v}");
    assert_eq!(v["rows"], serde_json::json!([steps, steps]), "{v}");
    // The token stays out of the logs and the run's reports.
    for e in std::fs::read_dir(run.join("logs")).expect("logs") {
        let p = e.expect("entry").path();
        let text = std::fs::read_to_string(&p).unwrap_or_default();
        assert!(!text.contains(token), "{} holds the token", p.display());
    }
    for f in [
        "summary.json",
        "view.json",
        "channel.json",
        "master.json",
        "slave.json",
    ] {
        let text = std::fs::read_to_string(run.join(f)).expect(f);
        assert!(!text.contains(token), "{f} holds the token");
    }
}
