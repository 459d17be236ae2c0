//! Impairments that change during a run: a live change through `teleop impair` (and a stock
//! Python client, the snippet of docs/channel.md ("Live control")) takes effect at the tick the emulator answered with,
//! is recorded, and the run's `scenario.toml` replays it in `teleop sim`; a scheduled delay
//! step and an outage show in a realtime run as in `teleop sim`.

use std::path::{Path, PathBuf};
use std::time::Duration;
use teleop_tests::{
    assert_no_panic, free_port, json, out_dir, python, readme_snippet, realtime_slot, scenario,
    teleop, Proc,
};

const LIMIT: Duration = Duration::from_secs(90);

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

/// `teleop up --run-id RUN --out OUT` plus `extra`, started in `dir`.
fn spawn_up(dir: &Path, out: &Path, run_id: &str, extra: &[&str]) -> Proc {
    let out = out.display().to_string();
    let mut a = s(&["up", "--run-id", run_id, "--out", &out]);
    a.extend(s(extra));
    Proc::spawn("up", "teleop", &a, dir)
}

/// The newest `t=X` of `who` in `teleop up`'s progress lines so far.
fn progress_t(up: &Proc, who: &str) -> f64 {
    up.stdout_text()
        .lines()
        .rev()
        .filter_map(|l| {
            let i = l.find(&format!("{who} t="))?;
            let rest = &l[i + who.len() + 3..];
            rest.split('/').next()?.parse::<f64>().ok()
        })
        .next()
        .unwrap_or(0.0)
}

/// Waits until `up` reports `who` at run time `t_s` or later.
fn wait_until(up: &Proc, who: &str, t_s: f64) {
    teleop_tests::wait_until(
        Duration::from_secs(60),
        || {
            format!(
                "the run to reach t = {t_s}: {}\n{}",
                up.stdout_text(),
                up.stderr_text()
            )
        },
        || progress_t(up, who) >= t_s,
    );
}

/// `teleop impair` with `args`; (exit success, stdout, stderr).
fn impair(dir: &Path, name: &str, args: &[String]) -> (bool, String, String) {
    let mut a = s(&["impair"]);
    a.extend(args.iter().cloned());
    let mut p = Proc::spawn(name, "teleop", &a, dir);
    let ok = p.wait(Duration::from_secs(30)).success();
    (ok, p.stdout_text(), p.stderr_text())
}

/// The first-use age (t − tr) of every remote sample in `csv`, by its send time tr.
fn first_use_ages(csv: &Path) -> Vec<(f64, f64)> {
    let log = teleop_common::log::Log::read(csv).expect("log");
    let (t, tr) = (log.column("t").expect("t"), log.column("tr").expect("tr"));
    let mut out = Vec::new();
    let mut last = f64::NAN;
    for (t, tr) in t.iter().zip(&tr) {
        if tr.is_finite() && *tr != last {
            out.push((*tr, t - tr));
            last = *tr;
        }
    }
    out
}

/// `teleop sim` on the run directory `out`'s `scenario.toml`, into `dir/sim`.
fn replay(dir: &Path, out: &Path) -> PathBuf {
    let sim = dir.join("sim");
    teleop(
        &s(&[
            "sim",
            "-q",
            "--scenario",
            &out.join("scenario.toml").display().to_string(),
            "--out",
            &sim.display().to_string(),
        ]),
        dir,
        "replay",
        LIMIT,
    );
    sim
}

fn tick_of(reply: &str) -> u64 {
    let v: serde_json::Value = serde_json::from_str(reply.trim()).expect("a JSON reply");
    v["tick"].as_u64().expect("tick")
}

#[test]
fn a_live_change_applies_at_its_tick_is_recorded_and_replays_in_sim() {
    let _slot = realtime_slot();
    let dir = out_dir("live-realtime");
    let out = dir.join("up");
    let run_id = format!("live-{}", std::process::id());
    let scn = scenario("outage").display().to_string();
    let mut up = spawn_up(
        &dir,
        &out,
        &run_id,
        &["--scenario", &scn, "--set", "duration_s=10"],
    );
    let zenoh = out.join("zenoh");
    let operator = zenoh.join("operator.json5").display().to_string();
    wait_until(&up, "master", 1.0);
    let base = s(&["--zenoh-config", &operator, "--run-id", &run_id]);
    let mut a = base.clone();
    a.extend(s(&["--set", "channel.to_master.delay_ms=800"]));
    let (ok, reply, err) = impair(&dir, "impair", &a);
    assert!(ok, "{reply}\n{err}");
    let k = tick_of(&reply);
    // A key the channel does not have is refused, naming it.
    let mut a = base.clone();
    a.extend(s(&["--set", "channel.to_slave.dealy_ms=800"]));
    let (ok, _, err) = impair(&dir, "impair-bad-key", &a);
    assert!(!ok && err.contains("channel.to_slave.dealy_ms"), "{err}");
    // The settings in force, for the operator.
    let mut a = base.clone();
    a.push("--show".into());
    let (ok, shown, err) = impair(&dir, "impair-show", &a);
    assert!(
        ok && shown.contains("[channel.to_master]"),
        "{shown}\n{err}"
    );
    assert!(shown.contains("delay_ms = 800"), "{shown}");
    // The observer may look at the run, not change it: its query is denied.
    let observer = zenoh.join("observer.json5").display().to_string();
    let (ok, _, err) = impair(
        &dir,
        "impair-observer",
        &s(&[
            "--zenoh-config",
            &observer,
            "--run-id",
            &run_id,
            "--set",
            "channel.to_slave.delay_ms=2000",
            "--timeout-s",
            "3",
        ]),
    );
    assert!(!ok && err.contains("no answer"), "{err}");
    up.expect_success(LIMIT);
    assert_no_panic(&[&up]);
    let summary = json(&out.join("summary.json"));
    let changes = summary["channel_changes"]
        .as_array()
        .expect("changes")
        .clone();
    assert_eq!(changes.len(), 3, "{changes:?}");
    assert_eq!(changes[0]["tick"], k);
    assert_eq!(changes[0]["source"], "live");
    assert_eq!(changes[0]["direction"], "to_master");
    assert_eq!(changes[1]["tick"], 3000);
    assert_eq!(changes[2]["tick"], 6000);
    assert!((1000..3000).contains(&k), "tick {k}");
    // The change takes effect at its tick: samples sent before k·dt arrived 0.5 s old,
    // from k·dt on (until the step to 1.5 s at 3 s) 0.8 s old.
    let t_k = k as f64 * 1e-3;
    let ages = first_use_ages(&out.join("master.csv"));
    let before: Vec<f64> = ages
        .iter()
        .filter(|(tr, _)| *tr > 0.1 && *tr < t_k - 1e-9)
        .map(|a| a.1)
        .collect();
    let after: Vec<(f64, f64)> = ages
        .iter()
        .filter(|(tr, _)| *tr >= t_k - 1e-9 && *tr < 2.9)
        .copied()
        .collect();
    // The first-use age is the row's time minus the sample's: below the delay by the
    // loop's lateness when it catches up after a stall (measured: 0.794 s for 0.8 s), above
    // it by the emulator's release lateness. So each sample is classed by the midpoint of
    // the two delays; the achieved delay itself is checked on the segments below.
    let odd: Vec<&f64> = before.iter().filter(|a| **a >= 0.65).collect();
    assert!(
        odd.is_empty() && !before.is_empty(),
        "before the change: {odd:?}"
    );
    let odd: Vec<&(f64, f64)> = after.iter().filter(|(_, a)| *a < 0.65).collect();
    assert!(
        odd.is_empty() && !after.is_empty(),
        "after the change: {odd:?}"
    );
    let first_new = after.first().expect("samples after the change").0;
    assert!(
        first_new - t_k < 2.5e-3,
        "first sample with the new delay sent at {first_new}"
    );
    // The achieved end-to-end delay per segment, as the sides measured it.
    let seg = |dir: &str, from: f64| {
        let d = &summary[dir]["segments"];
        d.as_array()
            .and_then(|a| {
                a.iter()
                    .find(|g| (g["from_s"].as_f64().unwrap_or(-1.0) - from).abs() < 1e-6)
            })
            .and_then(|g| g["end_to_end_ms"]["p50"].as_f64())
            .unwrap_or_else(|| panic!("no segment from {from} in {dir}: {d}"))
    };
    // Never below the segment's delay (but for the clocks' offset, a few µs), and nearer
    // it than the run's other delays (0.5, 0.8, 1.5 s): how close it comes is the host's,
    // measured by `teleop bench --what realtime` (a tighter bound would measure the
    // machine).
    let p = seg("delay_to_master", t_k);
    assert!(
        (795.0..1150.0).contains(&p),
        "to master from {t_k}: p50 {p}"
    );
    let p = seg("delay_to_slave", 3.0);
    assert!((1495.0..1850.0).contains(&p), "to slave from 3 s: p50 {p}");
    // The outage: the slave's held sample (sent at 5.999 s, 1.5 s delay) is older than
    // 1.5 s + 1 s at 8.5 s; the sample sent at 8 s arrives at 9.5 s.
    let safe = &summary["slave"]["safe"];
    assert_eq!(safe["entries"], 1, "{safe}");
    let first = safe["first_at_s"].as_f64().expect("first");
    let back = safe["last_resume_at_s"].as_f64().expect("resume");
    // A stalled host can only make both later (the loop's tick, the emulator's release):
    // each within half a second, before the next event of the run.
    assert!(
        (8.48..9.0).contains(&first) && (9.48..10.0).contains(&back),
        "{safe}"
    );
    assert_eq!(summary["master"]["safe"]["entries"], 0);
    // Replayed in process: the live change is a schedule entry at the same tick.
    let sim = replay(&dir, &out);
    let replay = json(&sim.join("summary.json"));
    let rc = replay["channel_changes"].as_array().expect("changes");
    assert_eq!(rc.len(), 3);
    assert_eq!(rc[0]["tick"], k);
    assert_eq!(rc[0]["set"], changes[0]["set"]);
    let ages = first_use_ages(&sim.join("master.csv"));
    let first_new = ages
        .iter()
        .find(|(_, a)| (a - 0.8).abs() < 1e-9)
        .expect("a sample with the new delay")
        .0;
    assert!(
        (first_new - t_k).abs() < 1e-9,
        "replay: {first_new} vs {t_k}"
    );
    assert_eq!(replay["slave_safe"]["entries"], 1);
}

#[test]
fn the_readme_snippet_changes_the_channel_with_a_stock_client() {
    let _slot = realtime_slot();
    let py = python();
    let dir = out_dir("live-stock");
    let script = dir.join("impair.py");
    std::fs::write(&script, readme_snippet("impair-snippet")).expect("script");
    let out = dir.join("up");
    let port = free_port();
    let run_id = format!("live-stock-{}", std::process::id());
    let port_arg = port.to_string();
    let mut up = spawn_up(
        &dir,
        &out,
        &run_id,
        &["--insecure", "--port", &port_arg, "--set", "duration_s=4"],
    );
    wait_until(&up, "master", 1.0);
    let mut client = Proc::spawn(
        "stock-impair",
        py.to_str().expect("utf-8 path"),
        &[
            script.display().to_string(),
            format!("tcp/127.0.0.1:{port}"),
            run_id.clone(),
            "channel.to_slave.delay_ms=700".into(),
            "channel.to_master.loss.kind=bernoulli".into(),
            "channel.to_master.loss.p=0.1".into(),
        ],
        &dir,
    );
    client.expect_success(Duration::from_secs(30));
    let reply = client.stdout_text();
    let k = tick_of(&reply);
    // A refusal comes back as an error reply, with the key at fault.
    let mut bad = Proc::spawn(
        "stock-impair-bad",
        py.to_str().expect("utf-8 path"),
        &[
            script.display().to_string(),
            format!("tcp/127.0.0.1:{port}"),
            run_id.clone(),
            "channel.to_slave.loss.p=1.5".into(),
        ],
        &dir,
    );
    let st = bad.wait(Duration::from_secs(30));
    assert!(!st.success());
    assert!(
        bad.stdout_text().contains("channel.to_slave.loss.p"),
        "{}",
        bad.stdout_text()
    );
    up.expect_success(LIMIT);
    let summary = json(&out.join("summary.json"));
    let changes = summary["channel_changes"].as_array().expect("changes");
    assert_eq!(changes.len(), 2, "{changes:?}");
    assert!(changes.iter().all(|c| c["tick"] == k));
    assert_eq!(
        summary["emulator"]["live_refused"].as_array().map(Vec::len),
        Some(1)
    );
    let ages = first_use_ages(&out.join("slave.csv"));
    let t_k = k as f64 * 1e-3;
    assert!(ages
        .iter()
        .filter(|(tr, _)| *tr >= t_k - 1e-9)
        // Midpoint of 0.5 and 0.7 s (see the realtime test above).
        .all(|(_, a)| *a >= 0.6));
}

#[test]
fn a_live_change_in_lockstep_replays_byte_for_byte() {
    let dir = out_dir("live-lockstep");
    let out = dir.join("up");
    let run_id = format!("live-ls-{}", std::process::id());
    let mut up = spawn_up(
        &dir,
        &out,
        &run_id,
        // One tick ahead per round trip: slow enough (several seconds) for the change to
        // come in the middle, through the batched path all the same.
        &[
            "--clock",
            "sim",
            "--set",
            "duration_s=40",
            "--lookahead-ticks",
            "1",
        ],
    );
    wait_until(&up, "emulator", 3.0);
    let operator = out.join("zenoh/operator.json5").display().to_string();
    let (ok, reply, err) = impair(
        &dir,
        "impair",
        &s(&[
            "--zenoh-config",
            &operator,
            "--run-id",
            &run_id,
            "--set",
            "channel.delay_ms=900",
            "--set",
            "channel.to_slave.outage_s=1.5",
        ]),
    );
    assert!(ok, "{reply}\n{err}");
    let k = tick_of(&reply);
    up.expect_success(LIMIT);
    let sim = replay(&dir, &out);
    for f in ["master.csv", "slave.csv"] {
        let a = std::fs::read(out.join(f)).expect("up log");
        let b = std::fs::read(sim.join(f)).expect("sim log");
        assert!(a == b, "{f}: the lockstep run and its replay differ");
    }
    let replay = json(&sim.join("summary.json"));
    let rc = replay["channel_changes"].as_array().expect("changes");
    assert_eq!(rc.len(), 2, "{rc:?}");
    assert!(rc.iter().all(|c| c["tick"] == k));
    assert!(replay["channel_to_slave"]["outage"].as_u64() > Some(1000));
}
