//! A foreign side (docs/external.md): `teleop up --external master` with the Python client
//! library's examples as the master, in both clocks, and foreign sides that misbehave.
//! Each run is bounded; the Python interpreter is the test clients' (`target/py-clients`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use teleop_tests::{json, out_dir, python, realtime_slot, workspace, Proc};

const LIMIT: Duration = Duration::from_secs(90);

fn sha256(p: &Path) -> String {
    let o = Command::new("sha256sum")
        .arg(p)
        .output()
        .expect("sha256sum");
    String::from_utf8_lossy(&o.stdout)
        .split_whitespace()
        .next()
        .unwrap_or_default()
        .to_string()
}

/// `teleop up --external master` into `out`; returns it and the join file (once written).
fn up_external(dir: &Path, out: &Path, clock: &str, args: &[&str]) -> (Proc, PathBuf) {
    up_external_as("master", dir, out, clock, args)
}

/// `teleop up --external ROLE` into `out`.
fn up_external_as(
    role: &str,
    dir: &Path,
    out: &Path,
    clock: &str,
    args: &[&str],
) -> (Proc, PathBuf) {
    let mut a: Vec<String> = [
        "up",
        "--external",
        role,
        "--quiet",
        "--clock",
        clock,
        "--out",
        &out.display().to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend(args.iter().map(|s| s.to_string()));
    let mut up = Proc::spawn("up", "teleop", &a, dir);
    let join = out.join("external.json");
    up.wait_for("the join file", LIMIT, |_, _| join.is_file());
    (up, join)
}

/// The test clients' interpreter with the client library installed from the repository
/// path, as its README says (`pip install deploy/clients/python`), once per test binary.
fn client_python() -> PathBuf {
    static PY: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PY.get_or_init(|| {
        let py = python();
        let st = Command::new(&py)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "--no-deps",
                "--force-reinstall",
            ])
            .arg(workspace().join("deploy/clients/python"))
            .status()
            .expect("pip");
        assert!(
            st.success(),
            "pip install deploy/clients/python failed ({st})"
        );
        py
    })
    .clone()
}

/// One of the library's examples, run by the test clients' interpreter.
fn example(dir: &Path, name: &str, script: &str, args: &[String]) -> Proc {
    let mut c = Command::new(client_python());
    c.arg(
        workspace()
            .join("deploy/clients/python/examples")
            .join(script),
    )
    .args(args);
    Proc::spawn_command(name, c, dir)
}

fn sim(dir: &Path, out: &Path, sets: &[&str]) {
    let mut a: Vec<String> = vec![
        "sim".into(),
        "--quiet".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    for s in sets {
        a.extend(["--set".into(), s.to_string()]);
    }
    let mut p = Proc::spawn("sim", "teleop", &a, dir);
    p.expect_success(LIMIT);
}

#[test]
fn a_replayed_master_drives_the_slave_to_teleop_sims_bytes_in_lockstep() {
    replayed_master("ext-replay", &[]);
}

#[test]
fn a_replayed_master_over_the_low_latency_transport_loads_it_from_the_kit() {
    // The stock Python Zenoh loads the kit's configuration as it is, low-latency
    // transport included, and the bytes are teleop sim's.
    replayed_master("ext-replay-ll", &["--transport", "lowlatency"]);
}

/// A master replaying teleop sim's master.csv in lockstep, `up_args` given to `teleop up`.
fn replayed_master(tag: &str, up_args: &[&str]) {
    let dir = out_dir(tag);
    let rec = dir.join("rec");
    sim(&dir, &rec, &["duration_s=3"]);
    let out = dir.join("run");
    let mut a = vec!["--set", "duration_s=3"];
    a.extend_from_slice(up_args);
    let (mut up, join) = up_external(&dir, &out, "sim", &a);
    let mut py = example(
        &dir,
        "replay",
        "replay_master.py",
        &[
            "--join".into(),
            join.display().to_string(),
            "--csv".into(),
            rec.join("master.csv").display().to_string(),
        ],
    );
    py.expect_success(LIMIT);
    up.expect_success(LIMIT);
    assert_eq!(
        sha256(&out.join("slave.csv")),
        sha256(&rec.join("slave.csv")),
        "teleop's slave driven by the replayed master.csv must log what teleop sim's did"
    );
    assert_eq!(
        sha256(&out.join("master.csv")),
        sha256(&rec.join("master.csv")),
        "the replay's own log"
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(s["complete"], true, "{}", s["why_incomplete"]);
    assert_eq!(s["master"]["external"], true);
    assert_eq!(s["emulator"]["external"], serde_json::json!(["master"]));
    let sim_summary = json(&rec.join("summary.json"));
    assert_eq!(
        s["metrics"], sim_summary["metrics"],
        "the same metrics as teleop sim's"
    );
}

#[test]
fn a_replayed_slave_against_the_wall_gives_teleop_sims_bytes_in_lockstep() {
    let dir = out_dir("ext-replay-slave");
    let scn = teleop_tests::scenario("paper-contact")
        .display()
        .to_string();
    let rec = dir.join("rec");
    let mut a: Vec<String> = vec![
        "sim".into(),
        "--quiet".into(),
        "--scenario".into(),
        scn.clone(),
    ];
    a.extend([
        "--set".into(),
        "duration_s=3".into(),
        "--out".into(),
        rec.display().to_string(),
    ]);
    Proc::spawn("sim", "teleop", &a, &dir).expect_success(LIMIT);
    let out = dir.join("run");
    let (mut up, join) = up_external_as(
        "slave",
        &dir,
        &out,
        "sim",
        &["--scenario", &scn, "--set", "duration_s=3"],
    );
    let mut py = example(
        &dir,
        "replay",
        "replay_master.py",
        &[
            "--join".into(),
            join.display().to_string(),
            "--csv".into(),
            rec.join("slave.csv").display().to_string(),
        ],
    );
    py.expect_success(LIMIT);
    up.expect_success(LIMIT);
    for f in ["master.csv", "slave.csv"] {
        assert_eq!(sha256(&out.join(f)), sha256(&rec.join(f)), "{f}");
    }
    let s = json(&out.join("summary.json"));
    assert_eq!(s["slave"]["external"], true);
    assert_eq!(s["emulator"]["external"], serde_json::json!(["slave"]));
    assert_eq!(s["metrics"], json(&rec.join("summary.json"))["metrics"]);
}

#[test]
fn a_python_pd_master_converges_with_teleops_slave_in_real_time() {
    let _slot = realtime_slot();
    let dir = out_dir("ext-pd");
    let out = dir.join("run");
    let (mut up, join) = up_external(&dir, &out, "realtime", &["--set", "duration_s=6"]);
    let mut py = example(
        &dir,
        "pd",
        "pd_master.py",
        &["--join".into(), join.display().to_string()],
    );
    py.expect_success(LIMIT);
    up.expect_success(LIMIT);
    let s = json(&out.join("summary.json"));
    println!(
        "pd master: settle(0.2°) {} s, end sync error {}°, timing {}, arrivals {}",
        s["metrics"]["settle_0_2deg_s"],
        s["metrics"]["sync_error_end_deg"],
        s["master"]["timing"],
        s["emulator"]["arrivals_from_master"]
    );
    assert_eq!(s["complete"], true, "{}", s["why_incomplete"]);
    // Every accepted sample's arrival is timed (the last may come after the channel closed).
    let a = &s["emulator"]["arrivals_from_master"];
    assert_eq!(
        a["samples"], s["emulator"]["rx_from_master"]["accepted"],
        "{a}"
    );
    assert!(a["samples"].as_u64().expect("a count") >= 5999, "{a}");
    assert!(
        a["period_ms"]["p50"].as_f64().expect("a number") > 0.5,
        "{a}"
    );
    let (end, rows) = teleop_tests::last_rows_synchronised(&out);
    assert_eq!(rows, 6000);
    assert!(
        end < 0.2,
        "the slave follows the Python master: {end}° apart at the end"
    );
}

#[test]
fn a_device_master_fed_positions_runs_through_the_space_link() {
    let _slot = realtime_slot();
    let dir = out_dir("ext-device");
    // The device's stream: a recorded trajectory, one `t q1 q2` line per ms.
    let rec = dir.join("rec");
    sim(&dir, &rec, &["duration_s=5"]);
    let log = teleop_common::log::Log::read(&rec.join("master.csv")).expect("master.csv");
    let (t, q1, q2) = (
        log.column("t").expect("a log column"),
        log.column("q1").expect("a log column"),
        log.column("q2").expect("a log column"),
    );
    let stream: String = (0..log.rows())
        .map(|i| format!("{} {} {}\n", t[i], q1[i], q2[i]))
        .collect();
    let positions = dir.join("positions.txt");
    std::fs::write(&positions, stream).expect("positions");
    let out = dir.join("run");
    let scn = teleop_tests::scenario("space-link").display().to_string();
    let (mut up, join) = up_external(
        &dir,
        &out,
        "realtime",
        &["--scenario", &scn, "--set", "duration_s=5"],
    );
    let mut py = example(
        &dir,
        "device",
        "device_master.py",
        &[
            "--join".into(),
            join.display().to_string(),
            "--input".into(),
            positions.display().to_string(),
        ],
    );
    py.expect_success(LIMIT);
    up.expect_success(LIMIT);
    let s = json(&out.join("summary.json"));
    println!(
        "device master through the space link: {}",
        serde_json::to_string(&s["metrics"]).expect("test setup")
    );
    assert_eq!(s["complete"], true, "{}", s["why_incomplete"]);
    assert_eq!(s["master"]["external"], true);
    let a = &s["emulator"]["arrivals_from_master"];
    assert_eq!(
        a["samples"], s["emulator"]["rx_from_master"]["accepted"],
        "{a}"
    );
    assert!(a["samples"].as_u64().expect("a count") >= 4999, "{a}");
    assert!(s["slave"]["rx"]["accepted"].as_u64().expect("a count") > 0);
}

/// A foreign process written with the stock Python client alone: `script` gets the
/// Zenoh configuration file and the run id as its arguments.
fn rogue(dir: &Path, name: &str, script: &str, config: &Path, run_id: &str) -> Proc {
    let path = dir.join(format!("{name}.py"));
    std::fs::write(&path, script).expect("script");
    let mut c = Command::new(python());
    c.arg(&path).arg(config).arg(run_id);
    Proc::spawn_command(name, c, dir)
}

fn join_json(join: &Path) -> serde_json::Value {
    json(join)
}

/// Writes a copy of the join file with `edit` applied; returns its path.
fn edited_join(join: &Path, name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
    let mut j = join_json(join);
    edit(&mut j);
    let p = join.with_file_name(name);
    std::fs::write(&p, serde_json::to_vec_pretty(&j).expect("test setup")).expect("join copy");
    p
}

fn failed_with(up: &mut Proc, needle: &str) {
    let st = up.wait(LIMIT);
    let text = format!("{}{}", up.stdout_text(), up.stderr_text());
    assert!(!st.success(), "teleop up should fail:\n{text}");
    assert!(
        text.contains(needle),
        "the error should say {needle:?}:\n{text}"
    );
}

#[test]
fn a_foreign_side_with_the_slaves_credentials_cannot_play_the_master() {
    let dir = out_dir("ext-identity");
    let out = dir.join("run");
    let (mut up, join) = up_external(&dir, &out, "sim", &["--start-timeout-s", "4"]);
    let kit = out.join("zenoh/slave.json5");
    let wrong = edited_join(&join, "wrong.json", |j| {
        j["zenoh_config"] = kit.display().to_string().into()
    });
    let rec = dir.join("rec");
    sim(&dir, &rec, &["duration_s=1"]);
    let mut py = example(
        &dir,
        "replay",
        "replay_master.py",
        &[
            "--join".into(),
            wrong.display().to_string(),
            "--csv".into(),
            rec.join("master.csv").display().to_string(),
        ],
    );
    failed_with(&mut up, "master of run");
    // The access-control list kept it out: the emulator never saw a master.
    assert!(
        !py.wait(LIMIT).success(),
        "the impostor must not complete a run"
    );
    assert!(!out.join("summary.json").exists());
}

#[test]
fn a_foreign_side_of_another_scenario_is_refused() {
    let dir = out_dir("ext-fingerprint");
    let out = dir.join("run");
    let (mut up, join) = up_external(&dir, &out, "sim", &["--set", "duration_s=1"]);
    // The side's own scenario: another duration, its own (consistent) fingerprint.
    let j = join_json(&join);
    let theirs = std::fs::read_to_string(j["scenario"].as_str().expect("a string"))
        .expect("test setup")
        .replacen("duration_s = 1.0", "duration_s = 2.0", 1);
    assert!(theirs.contains("duration_s = 2.0"), "{theirs}");
    let path = dir.join("theirs.toml");
    std::fs::write(&path, &theirs).expect("test setup");
    let fp = format!("{:016x}", teleop_common::codec::fingerprint(&theirs));
    let wrong = edited_join(&join, "theirs.json", |j| {
        j["scenario"] = path.display().to_string().into();
        j["fingerprint"] = fp.into();
        j["steps"] = 2000.into();
    });
    let rec = dir.join("rec");
    sim(&dir, &rec, &["duration_s=2"]);
    let mut py = example(
        &dir,
        "replay",
        "replay_master.py",
        &[
            "--join".into(),
            wrong.display().to_string(),
            "--csv".into(),
            rec.join("master.csv").display().to_string(),
        ],
    );
    failed_with(&mut up, "fingerprint");
    // The emulator's stop carries the side's fingerprint too: it ends at once, not at a
    // timeout of its own.
    let st = py.wait(LIMIT);
    assert!(!st.success(), "the refused side must not report success");
}

#[test]
fn a_side_that_announces_itself_and_never_answers_is_named() {
    let dir = out_dir("ext-silent");
    let out = dir.join("run");
    let (mut up, join) = up_external(&dir, &out, "sim", &["--start-timeout-s", "4"]);
    let j = join_json(&join);
    let script = r#"
import sys, time, zenoh
s = zenoh.open(zenoh.Config.from_file(sys.argv[1]))
tok = s.liveliness().declare_token(f"teleop/{sys.argv[2]}/alive/master")
time.sleep(15)
"#;
    let mut p = rogue(
        &dir,
        "silent",
        script,
        Path::new(j["zenoh_config"].as_str().expect("a string")),
        j["run_id"].as_str().expect("a string"),
    );
    failed_with(&mut up, "did not answer its run-description query");
    p.kill();
}

#[test]
fn inconsistent_samples_from_a_foreign_master_are_counted_and_ignored() {
    let _slot = realtime_slot();
    let dir = out_dir("ext-inconsistent");
    let out = dir.join("run");
    let (mut up, join) = up_external(&dir, &out, "realtime", &["--set", "duration_s=3"]);
    let j = join_json(&join);
    // A second session of the master's identity: after the start, 100 samples whose seq
    // and t_s disagree (t_s 10 ms past seq·dt), a plausible seq each.
    let script = r#"
import os, struct, sys, threading, time, zenoh
s = zenoh.open(zenoh.Config.from_file(sys.argv[1]))
run = sys.argv[2]
epoch = []
got = threading.Event()
def on_control(sample):
    b = bytes(sample.payload.to_bytes())
    if len(b) == 54 and struct.unpack_from("<HH", b)[1] == 3:
        e = struct.unpack_from("<Q", b, 20)[0]
        if e:
            epoch.append(e); got.set()
sub = s.declare_subscriber(f"teleop/{run}/control", on_control)
pub = s.declare_publisher(f"teleop/{run}/state/master")
print("subscribed", flush=True)
if not got.wait(30):
    print("no start", file=sys.stderr, flush=True)
    os._exit(3)
start = epoch[0] / 1e9
while time.time() < start + 1.0:
    time.sleep(0.001)
for i in range(100):
    k = int((time.time() - start) / 1e-3)
    pub.put(struct.pack("<HHQdH4d", 7, 1, k, k * 1e-3 + 0.01, 2, 0.1, 0.2, 0.0, 0.0))
    time.sleep(0.002)
print("sent 100", flush=True)
s.close()
os._exit(0)  # not the interpreter's exit, which may wait on the Zenoh runtime's threads
"#;
    let mut r = rogue(
        &dir,
        "rogue",
        script,
        Path::new(j["zenoh_config"].as_str().expect("a string")),
        j["run_id"].as_str().expect("a string"),
    );
    // The run's start is one message on `control`: the rogue must listen before the
    // master that completes the run joins (its own start-up may take longer under load).
    r.wait_for_stdout("subscribed", LIMIT);
    let mut py = example(
        &dir,
        "pd",
        "pd_master.py",
        &["--join".into(), join.display().to_string()],
    );
    py.expect_success(LIMIT);
    up.expect_success(LIMIT);
    r.expect_success(LIMIT);
    let c = json(&out.join("channel.json"));
    assert_eq!(
        c["rx_from_master"]["inconsistent"], 100,
        "{}",
        c["rx_from_master"]
    );
    // Every real sample counts, the last possibly after the channel closed.
    let rx = &c["rx_from_master"];
    let real =
        rx["accepted"].as_u64().expect("a count") + rx["after_end"].as_u64().expect("a count");
    assert_eq!(real, 3000, "{rx}");
    let s = json(&out.join("summary.json"));
    assert_eq!(s["complete"], true, "{}", s["why_incomplete"]);
}

#[test]
fn a_foreign_master_that_dies_mid_run_leaves_an_incomplete_run_with_its_rows() {
    let _slot = realtime_slot();
    let dir = out_dir("ext-dies");
    let out = dir.join("run");
    let (mut up, join) = up_external(&dir, &out, "realtime", &["--set", "duration_s=5"]);
    let staging = PathBuf::from(join_json(&join)["out"].as_str().expect("a string"));
    let py = example(
        &dir,
        "pd",
        "pd_master.py",
        &["--join".into(), join.display().to_string()],
    );
    let csv = staging.join("master.csv");
    teleop_tests::wait_until(
        LIMIT,
        || "1500 rows in the foreign master's log",
        || std::fs::read(&csv).is_ok_and(|b| b.iter().filter(|&&c| c == b'\n').count() > 1500),
    );
    py.signal("KILL");
    failed_with(&mut up, "wrote no report");
    let s = json(&out.join("summary.json"));
    assert_eq!(s["complete"], false);
    let why = s["why_incomplete"].as_str().expect("a string");
    assert!(why.contains("master"), "{why}");
    assert!(
        s["slave_safe"]["entries"].as_u64().expect("a count") >= 1,
        "{}",
        s["slave_safe"]
    );
    let rows = s["master"]["steps"].as_u64().expect("a count");
    assert!((1500..5000).contains(&rows), "{rows}");
    let m = teleop_common::log::Log::read(&out.join("master.csv")).expect("its rows are kept");
    assert!(m.rows() as u64 >= rows);
    assert_eq!(json(&out.join("slave.json"))["steps"], 5000);
}

#[test]
fn the_client_librarys_own_unit_tests_pass() {
    let o = Command::new(client_python())
        .args(["-m", "unittest", "discover", "-v"])
        .arg(workspace().join("deploy/clients/python/tests"))
        .output()
        .expect("python -m unittest");
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("OK"), "{text}");
}
