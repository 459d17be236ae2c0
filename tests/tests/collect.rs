//! A run started by hand, one output directory per process as on three hosts, combined by
//! `teleop collect`; and the clock offset each side measures to the emulator, with an
//! offset injected into the slave's clock (the sides' test hook `--inject-clock-offset-ms`).

use std::path::{Path, PathBuf};
use std::time::Duration;
use teleop_tests::{json, out_dir, scenario, teleop, Proc, RunArgs};

const LIMIT: Duration = Duration::from_secs(120);

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

/// Runs the three processes of `run`, each with its own `--out` under `dir/hosts/`, and
/// returns those three directories (emulator, master, slave) and the processes.
fn by_hand(run: &RunArgs, dir: &Path, slave_extra: &[String]) -> ([PathBuf; 3], [Proc; 3]) {
    let hosts = ["emulator", "master", "slave"].map(|h| dir.join("hosts").join(h));
    let with_out = |i: usize| {
        let mut r = run.clone();
        r.out = hosts[i].clone();
        std::fs::create_dir_all(&r.out).expect("a host directory");
        r
    };
    let procs = [
        with_out(0).emulator("emulator"),
        with_out(1).side("master", &[]),
        with_out(2).side("slave", slave_extra),
    ];
    (hosts, procs)
}

fn collect(dir: &Path, sets: &[&str], srcs: &[PathBuf], out: &Path) -> Proc {
    let mut a = args(&[
        "collect",
        "--scenario",
        &scenario("paper-free").display().to_string(),
        "--out",
        &out.display().to_string(),
    ]);
    for s in sets {
        a.extend(args(&["--set", s]));
    }
    a.extend(srcs.iter().map(|p| p.display().to_string()));
    Proc::spawn("collect", "teleop", &a, dir)
}

/// The summary fields of a lockstep run that do not depend on the run's id or its wall
/// time: the metrics, the channel statistics, the receive counters, the delays.
const SAME_IN_EVERY_LOCKSTEP_RUN: [&str; 19] = [
    "scenario",
    "controller",
    "regressor",
    "seed",
    "steps",
    "theta",
    "metrics",
    "channel_to_slave",
    "channel_to_master",
    "master_rx",
    "slave_rx",
    "diverged_at_s",
    "complete",
    "why_incomplete",
    "metrics_until_s",
    "master_safe",
    "slave_safe",
    "delay_to_slave",
    "delay_to_master",
];

#[test]
fn collect_of_a_run_by_hand_equals_teleop_up() {
    let dir = out_dir("collect");
    let sets = ["duration_s=2"];
    let run = RunArgs::new("paper-free", &sets, "sim", &dir.join("by-hand"));
    let (hosts, mut procs) = by_hand(&run, &dir, &[]);
    for p in &mut procs {
        p.expect_success(LIMIT);
    }
    // Each lockstep side wrote the summary's binary copy of its rows beside its log.
    for f in ["master.rows", "slave.rows"] {
        assert!(
            hosts.iter().any(|h| h.join(f).is_file()),
            "no {f} in {hosts:?}"
        );
    }
    let collected = dir.join("collected");
    let mut c = collect(&dir, &sets, &hosts, &collected);
    c.expect_success(LIMIT);
    // The console summary of `teleop up`.
    let printed = c.stdout_text();
    assert!(printed.contains("settle(0.2°)"), "{printed}");
    assert!(printed.contains("delay master→slave"), "{printed}");
    assert!(collected.join("scenario.toml").is_file());
    let up = dir.join("up");
    teleop(
        &args(&[
            "up",
            "--clock",
            "sim",
            "--scenario",
            &scenario("paper-free").display().to_string(),
            "--set",
            "duration_s=2",
            "--out",
            &up.display().to_string(),
            "-q",
        ]),
        &dir,
        "up",
        LIMIT,
    );
    let (a, b) = (
        json(&collected.join("summary.json")),
        json(&up.join("summary.json")),
    );
    for k in SAME_IN_EVERY_LOCKSTEP_RUN {
        assert_eq!(a[k], b[k], "summary.json {k}: collect vs up");
    }
    assert_eq!(a["clock"], "sim");
    assert_eq!(a["run_id"], run.run_id.as_str());
    // The summary's binary copies of the rows were read and removed (the metrics above,
    // from them, equal collect's from the CSVs).
    for f in ["master.rows", "slave.rows"] {
        assert!(!up.join(f).exists(), "{f} left in the run directory");
    }
    for f in ["master.csv", "slave.csv"] {
        let x = std::fs::read(collected.join(f)).expect("collected csv");
        let y = std::fs::read(up.join(f)).expect("up csv");
        assert!(x == y, "{f}");
    }
    assert_eq!(
        std::fs::read_to_string(collected.join("scenario.toml")).expect("scenario.toml"),
        std::fs::read_to_string(up.join("scenario.toml")).expect("scenario.toml")
    );

    // Refusals: another scenario, a missing file, files of two runs.
    let mut wrong = collect(&dir, &["duration_s=3"], &hosts, &dir.join("wrong"));
    assert!(!wrong.wait(LIMIT).success());
    assert!(
        wrong.stderr_text().contains("scenario fingerprint"),
        "{}",
        wrong.stderr_text()
    );
    let mut missing = collect(&dir, &sets, &hosts[..2], &dir.join("missing"));
    assert!(!missing.wait(LIMIT).success());
    let err = missing.stderr_text();
    assert!(err.contains("slave.csv, slave.json not found"), "{err}");
    let up_sides = dir.join("up-sides");
    std::fs::create_dir_all(&up_sides).expect("a directory");
    for f in ["master.csv", "master.json", "slave.csv", "slave.json"] {
        std::fs::copy(up.join(f), up_sides.join(f)).expect("copying up's files");
    }
    let mixed = [hosts[0].clone(), up_sides];
    let mut two = collect(&dir, &sets, &mixed, &dir.join("two"));
    assert!(!two.wait(LIMIT).success());
    let err = two.stderr_text();
    assert!(err.contains("are not one run's files"), "{err}");
    assert!(!dir.join("two").join("summary.json").exists());
}

/// A 1.5 s realtime run by hand with the slave's clock `inject_ms` ahead; returns the
/// master's and the slave's first estimates and the slave's stderr.
fn offset_run(inject_ms: f64) -> (serde_json::Value, serde_json::Value, String) {
    let dir = out_dir(&format!("clock-{inject_ms}"));
    let run = RunArgs::new("paper-free", &["duration_s=1.5"], "realtime", &dir);
    let extra = args(&["--inject-clock-offset-ms", &inject_ms.to_string()]);
    let (hosts, mut procs) = by_hand(&run, &dir, &extra);
    for p in &mut procs {
        p.expect_success(LIMIT);
    }
    let m = json(&hosts[1].join("master.json"));
    let s = json(&hosts[2].join("slave.json"));
    (
        m["clock_offset"].clone(),
        s["clock_offset"].clone(),
        procs[2].stderr_text(),
    )
}

/// The true offset lies within the estimate's uncertainty (half the round trip); the
/// processes map their clocks onto UNIX time at start, a few µs apart, hence the 20 µs.
fn assert_within(c: &serde_json::Value, truth_ms: f64, who: &str) {
    let e = &c["start"];
    let offset = e["offset_ms"].as_f64().unwrap_or(f64::NAN);
    let u = e["uncertainty_ms"].as_f64().unwrap_or(f64::NAN);
    eprintln!("{who}: injected {truth_ms} ms, estimated {offset:+.4} ms ± {u:.4} ms");
    assert!(
        (offset - truth_ms).abs() <= u + 0.02,
        "{who}: {offset} ± {u} vs {truth_ms}"
    );
    assert!(u < 2.0, "{who}: uncertainty {u} ms on loopback");
    assert!(c["estimates"].as_u64() >= Some(2), "{who}: {c}");
}

#[test]
fn the_clock_offset_estimate_finds_an_injected_offset() {
    let _slot = teleop_tests::realtime_slot();
    for inject in [0.0, 2.0, 20.0] {
        let (m, s, slave_err) = offset_run(inject);
        assert_within(&m, 0.0, "master");
        assert_within(&s, inject, "slave");
        let warned = slave_err.contains("beyond --max-clock-offset-ms 1");
        assert_eq!(
            warned,
            inject > 1.0,
            "warning with {inject} ms:\n{slave_err}"
        );
        assert_eq!(s["exceeded"], inject > 1.0, "{s}");
        assert_eq!(m["exceeded"], false, "{m}");
    }
}

#[test]
fn require_clock_sync_refuses_a_skewed_side() {
    let _slot = teleop_tests::realtime_slot();
    let dir = out_dir("clock-refuse");
    let mut run = RunArgs::new("paper-free", &["duration_s=1"], "realtime", &dir);
    run.start_timeout_s = 3.0;
    let mut emulator = run.emulator("emulator");
    let mut slave = run.side(
        "slave",
        &args(&["--require-clock-sync", "--inject-clock-offset-ms", "-20"]),
    );
    let st = slave.wait(LIMIT);
    assert!(!st.success());
    let err = slave.stderr_text();
    let said: Option<f64> = err
        .split("--require-clock-sync: this host's clock is ")
        .nth(1)
        .and_then(|t| t.split(" ms").next())
        .and_then(|v| v.parse().ok());
    assert!(
        said.is_some_and(|v| (v + 20.0).abs() < 0.5)
            && err.contains("beyond --max-clock-offset-ms 1"),
        "{err}"
    );
    // It never announced itself: the emulator gives up waiting for it.
    assert!(!emulator.wait(LIMIT).success());
    assert!(
        emulator.stderr_text().contains("did not appear"),
        "{}",
        emulator.stderr_text()
    );
}
