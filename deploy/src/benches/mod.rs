//! `teleop bench`: speed figures, printed, never asserted (machines here are shared and
//! noisy). Each figure comes with a baseline measured in the same invocation.
//!
//! - `sim`: the whole 10 s paper-free run as a process (`teleop sim` spawned N times:
//!   start-up, simulation, CSV and JSON writing), against the straightforward NumPy
//!   implementation in `deploy/bench/numpy_baseline.py` (NumPy pinned, in its own virtual
//!   environment `target/bench-py`, made on first use).
//! - `lockstep`: whole `teleop up --clock sim` processes with and without the lookahead
//!   against whole `teleop sim` processes, and where each process's time went.
//! - `sweep`: the 120-point sweep of docs/studies.md ("Sweeps") in-process and `--distributed`.
//! - `router`: concurrent lockstep runs through one zenohd.
//! - `controllers`: one side's control step for each of the six controllers against ACGT.
//! - `realtime`, `security`, `flood`, `soak`: the three-process system in real time.
//! - `speed`: sim, lockstep, sweep and router in one invocation.

pub mod args;
pub mod view;

pub use args::{BenchArgs, What};

use crate::commands::args::ScenarioArgs;
use crate::commands::up::{launch, print_summary, UpArgs};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use teleop_shell::args::ClockArg;

fn stats(mut v: Vec<Duration>) -> (f64, f64, f64) {
    v.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let n = v.len();
    (ms(v[0]), ms(v[n / 2]), ms(v[(n * 9 / 10).min(n - 1)]))
}

fn scratch_dir(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("teleop-bench-{tag}-{}", std::process::id()))
}

/// One side's step for each controller: both sides of paper-free (free arms) and of
/// paper-contact (the hand and the wall), 10 000 steps each, exchanging their samples
/// directly (the channel is not part of a side's step), interleaved over `runs` rounds.
fn bench_controllers(runs: usize) -> Result<()> {
    use teleop_common::control::ControllerKind;
    use teleop_common::side::Side;
    use teleop_common::who::Role;
    let runs = runs.max(1);
    let tasks = [
        ("paper-free", crate::studies::shipped::FREE),
        ("paper-contact", crate::studies::shipped::CONTACT),
    ];
    println!(
        "one side's control step (measure, control, log row, RK4 integrate), 10 000 steps × 2 sides, {runs} rounds:"
    );
    for (name, text) in tasks {
        let scns = ControllerKind::ALL
            .iter()
            .map(|k| {
                let set = k.set();
                teleop_common::scenario::Scenario::from_toml(text, &[set], name, None)
                    .with_context(|| format!("{name} with {}", k.name()))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut times: Vec<Vec<Duration>> = vec![Vec::with_capacity(runs); scns.len()];
        for _ in 0..runs {
            for (i, scn) in scns.iter().enumerate() {
                let (mut m, mut s) = (Side::new(scn, Role::Master), Side::new(scn, Role::Slave));
                let steps = scn.steps().min(10_000);
                let t0 = Instant::now();
                for k in 0..steps {
                    let (a, b) = (m.sample(), s.sample());
                    s.receive(&a);
                    m.receive(&b);
                    m.step();
                    s.step();
                    if k % 1000 == 999 {
                        m.log.clear();
                        s.log.clear();
                    }
                }
                times[i].push(t0.elapsed() / (2 * steps as u32));
                std::hint::black_box((m.sample(), s.sample()));
            }
        }
        let us = |d: Duration| d.as_secs_f64() * 1e6;
        let med: Vec<(f64, f64)> = times
            .into_iter()
            .map(|mut v| {
                v.sort();
                (us(v[0]), us(v[v.len() / 2]))
            })
            .collect();
        let base = med[0].1;
        for (k, (min, m)) in ControllerKind::ALL.iter().zip(&med) {
            println!(
                "  {name} {:>4}: min {min:.3} µs, median {m:.3} µs per side step ({:.2}× ACGT's median)",
                k.name(),
                m / base
            );
        }
    }
    Ok(())
}

/// Times `teleop sim` on the default scenario as a whole process, and the NumPy baseline.
fn bench_sim(a: &BenchArgs) -> Result<()> {
    let exe = std::env::current_exe().context("locating the teleop executable")?;
    let runs = a.runs.max(1);
    // Where the logs go matters on a VM disk: time both a RAM-backed directory (the code's
    // speed) and the temp directory (what a user's disk adds).
    let mut targets = vec![("temp dir", scratch_dir("sim"))];
    if std::path::Path::new("/dev/shm").is_dir() {
        targets.insert(
            0,
            (
                "tmpfs /dev/shm",
                PathBuf::from(format!("/dev/shm/teleop-bench-{}", std::process::id())),
            ),
        );
    }
    println!("paper-free 10 s (10 000 steps × 2 sides), whole `teleop sim` process, {runs} runs:");
    let mut med = f64::NAN;
    for (label, out) in &targets {
        let mut times = Vec::with_capacity(runs);
        // One warm-up run (page cache, dynamic loader).
        let status = Command::new(&exe)
            .args(["sim", "--quiet", "--out"])
            .arg(out)
            .status()?;
        anyhow::ensure!(status.success(), "teleop sim failed: {status}");
        for _ in 0..runs {
            let t0 = Instant::now();
            let status = Command::new(&exe)
                .args(["sim", "--quiet", "--out"])
                .arg(out)
                .status()?;
            times.push(t0.elapsed());
            anyhow::ensure!(status.success(), "teleop sim failed: {status}");
        }
        let (min, m, p90) = stats(times);
        if med.is_nan() {
            med = m;
        }
        println!("  logs to {label}: wall min {min:.1} ms, median {m:.1} ms, p90 {p90:.1} ms (target ≤ 20 ms)");
        let _ = std::fs::remove_dir_all(out);
    }
    // In-process breakdown: simulation alone vs log formatting.
    let scn = teleop_common::scenario::Scenario::load(None, &[])?;
    let mut sim_t = Vec::new();
    let mut csv_t = Vec::new();
    for _ in 0..runs {
        let t0 = Instant::now();
        let run = teleop_common::sim::run(&scn)?;
        sim_t.push(t0.elapsed());
        let t1 = Instant::now();
        let bytes = run.master.log.to_csv().len() + run.slave.log.to_csv().len();
        csv_t.push(t1.elapsed());
        std::hint::black_box(bytes);
    }
    let (_, sim_med, _) = stats(sim_t);
    let (_, csv_med, _) = stats(csv_t);
    println!("  in-process: simulation {sim_med:.1} ms, CSV formatting of both logs {csv_med:.1} ms (medians)");

    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bench/numpy_baseline.py");
    if a.baseline_runs == 0 {
        return Ok(());
    }
    let python = match numpy_python() {
        Ok(p) => p,
        Err(e) => {
            println!("  NumPy baseline skipped: {e:#}");
            return Ok(());
        }
    };
    if !script.exists() {
        println!("  NumPy baseline skipped: {} is missing", script.display());
        return Ok(());
    }
    // Run the baseline on exactly what the Rust run ran (its scenario.toml, overrides
    // applied), not on a file that may have changed since the binary embedded its default.
    let ran = scratch_dir("ran");
    let status = Command::new(&exe)
        .args(["sim", "--quiet", "--out"])
        .arg(&ran)
        .status()?;
    anyhow::ensure!(status.success(), "teleop sim failed: {status}");
    let np_out = scratch_dir("numpy");
    let mut np = Vec::new();
    for _ in 0..a.baseline_runs {
        let t0 = Instant::now();
        let o = Command::new(&python)
            .arg(&script)
            .arg("--scenario")
            .arg(ran.join(teleop_shell::rundir::SCENARIO_TOML))
            .arg("--out")
            .arg(&np_out)
            .output()
            .context("running the NumPy baseline")?;
        np.push(t0.elapsed());
        anyhow::ensure!(
            o.status.success(),
            "NumPy baseline failed: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let (_, np_med, _) = stats(np);
    println!(
        "  NumPy baseline (same run, same outputs), {} runs: median {:.0} ms → teleop sim (first target above) is {:.0}× faster",
        a.baseline_runs,
        np_med,
        np_med / med
    );
    let _ = std::fs::remove_dir_all(&np_out);
    let _ = std::fs::remove_dir_all(&ran);
    Ok(())
}

/// The NumPy the baseline is measured with, pinned.
const NUMPY: &str = "numpy==2.2.6";

/// A Python interpreter with [`NUMPY`]: the virtual environment `target/bench-py` of the
/// workspace, made on first use from the Python registry (python3 with venv and pip).
fn numpy_python() -> Result<PathBuf> {
    let env = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench-py");
    let py = env.join("bin/python");
    let marker = env.join(format!("installed-{NUMPY}"));
    if py.is_file() && marker.is_file() {
        return Ok(py);
    }
    println!(
        "  installing {NUMPY} into {} for the baseline (once)",
        env.display()
    );
    let ok = |c: &mut Command, what: &str| -> Result<()> {
        let st = c.status().with_context(|| what.to_string())?;
        anyhow::ensure!(st.success(), "{what} failed ({st})");
        Ok(())
    };
    ok(
        Command::new("python3").args(["-m", "venv"]).arg(&env),
        "python3 -m venv target/bench-py",
    )?;
    ok(
        Command::new(&py).args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            NUMPY,
        ]),
        "pip install numpy",
    )?;
    std::fs::write(&marker, "").context("writing the install marker")?;
    Ok(py)
}

/// Runs the selected benchmarks.
pub fn run(a: BenchArgs) -> Result<()> {
    if matches!(a.what, What::Sim | What::All | What::Speed) {
        bench_sim(&a)?;
    }
    if matches!(a.what, What::Lockstep | What::All | What::Speed) {
        let scn = ScenarioArgs {
            scenario: a.scenario.clone(),
            sets: a.sets.clone(),
        };
        bench_lockstep(&scn, a.lockstep_runs)?;
    }
    if matches!(a.what, What::Realtime | What::All) {
        bench_realtime(a.realtime_s, a.keep_cpus_awake)?;
    }
    if matches!(a.what, What::Security | What::All) {
        bench_security(&a)?;
    }
    if a.what == What::Flood {
        bench_flood(&a)?;
    }
    if a.what == What::View {
        crate::benches::view::bench_view(&a)?;
    }
    if a.what == What::Soak {
        bench_soak(&a)?;
    }
    if matches!(a.what, What::Sweep | What::All | What::Speed) {
        bench_sweep()?;
    }
    if matches!(a.what, What::Controllers | What::All) {
        bench_controllers(a.runs)?;
    }
    if a.what == What::Router
        || (a.what == What::Speed && (a.zenohd.is_some() || on_path("zenohd").is_some()))
    {
        bench_router(&a)?;
    } else if a.what == What::Speed {
        println!("router: skipped (no zenohd on PATH; give --zenohd PATH)");
    }
    Ok(())
}

/// The path of `name` on PATH, if any.
fn on_path(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join(name))
            .find(|f| f.is_file())
    })
}

/// Waits until something accepts TCP connections on 127.0.0.1:`port` (at most `limit`).
fn wait_for_listener(port: u16, limit: Duration) -> Result<()> {
    let end = Instant::now() + limit;
    loop {
        if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return Ok(());
        }
        anyhow::ensure!(
            Instant::now() < end,
            "nothing listens on 127.0.0.1:{port} after {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// `teleop bench --what router`: 1, 2, 4, 8 concurrent lockstep runs of paper-free (or
/// `--scenario`/`--set`) through one stock `zenohd` with `deploy/zenoh/router.json5` on
/// loopback; every process a client with `deploy/zenoh/client.json5`, unauthenticated
/// (`--insecure`: the router's configuration has no credentials), each run under its own
/// run id.
fn bench_router(a: &BenchArgs) -> Result<()> {
    let zenohd = a
        .zenohd
        .clone()
        .or_else(|| on_path("zenohd"))
        .context("no zenohd: give --zenohd PATH or install it (cargo install zenohd --version 1.10.2 --locked)")?;
    let scn_args = ScenarioArgs {
        scenario: a.scenario.clone(),
        sets: a.sets.clone(),
    };
    let scn = scn_args.load()?;
    let sim = teleop_common::sim::run(&scn)?;
    let (want_m, want_s) = (sim.master.log.to_csv(), sim.slave.log.to_csv());
    let ws = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let tmp = scratch_dir("router");
    std::fs::create_dir_all(&tmp)?;
    let port = crate::commands::up::free_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router_log = std::fs::File::create(tmp.join("zenohd.log"))?;
    let mut router = Command::new(&zenohd)
        .arg("-c")
        .arg(ws.join("deploy/zenoh/router.json5"))
        .arg(format!("--cfg=listen/endpoints:[\"{endpoint}\"]"))
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(router_log)
        .spawn()
        .with_context(|| format!("starting {}", zenohd.display()))?;
    let result = (|| -> Result<()> {
        wait_for_listener(port, Duration::from_secs(10))?;
        let dir = crate::commands::up::find_programs()?;
        let client = ws.join("deploy/zenoh/client.json5");
        println!(
            "{} ({:.0} s simulated, {} steps) through one zenohd ({}) on {endpoint}, lockstep, --insecure:",
            scn.name,
            scn.duration_s,
            scn.steps(),
            zenohd.display()
        );
        // `n` concurrent runs, every process started at once; the wall time from the first
        // start to the last exit, and how many runs' logs equal `teleop sim`'s.
        let concurrent = |n: usize, via_router: bool, tag: &str| -> Result<(f64, usize)> {
            let t0 = Instant::now();
            let mut children = Vec::new();
            let mut outs = Vec::new();
            for i in 0..n {
                let out = tmp.join(format!("{tag}-{n}-{i}"));
                let _ = std::fs::remove_dir_all(&out);
                let run_id = format!("bench-{}-{tag}-{n}-{i}", std::process::id());
                let direct = format!("tcp/127.0.0.1:{}", crate::commands::up::free_port()?);
                for (who, program) in crate::commands::up::PROGRAMS {
                    let mut c = Command::new(dir.join(program));
                    c.arg("--insecure");
                    if via_router {
                        c.arg("--zenoh-config")
                            .arg(&client)
                            .args(["--connect", &endpoint]);
                    } else if who == teleop_common::who::Participant::Emulator {
                        // The default deployment: the emulator listens, the sides connect.
                        c.args(["--listen", &direct]);
                    } else {
                        c.args(["--connect", &direct]);
                    }
                    c.args(["--run-id", &run_id, "--clock", "sim"])
                        .args(["--exit-with-parent", &std::process::id().to_string()])
                        .arg("--out")
                        .arg(&out);
                    scenario_args(&mut c, &scn_args);
                    c.stdin(std::process::Stdio::null())
                        .stdout(std::process::Stdio::null())
                        .stderr(std::fs::File::create(
                            tmp.join(format!("{tag}-{n}-{i}-{program}.log")),
                        )?);
                    children.push((
                        program,
                        c.spawn().with_context(|| format!("starting {program}"))?,
                    ));
                }
                outs.push(out);
            }
            let mut failed = Vec::new();
            for (program, mut c) in children {
                let st = c.wait()?;
                if !st.success() {
                    failed.push(format!("{program}: {st}"));
                }
            }
            let wall = t0.elapsed().as_secs_f64();
            anyhow::ensure!(
                failed.is_empty(),
                "{n} concurrent runs ({tag}): {} (logs in {})",
                failed.join(", "),
                tmp.display()
            );
            let mut equal = 0;
            for out in &outs {
                let m = std::fs::read(out.join(teleop_shell::rundir::MASTER_CSV))?;
                let s = std::fs::read(out.join(teleop_shell::rundir::SLAVE_CSV))?;
                equal += usize::from(m == want_m && s == want_s);
            }
            Ok((wall, equal))
        };
        // One run through the router against the same run on the default loopback
        // deployment (no router), interleaved, best of 3 each.
        let (mut direct, mut routed) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..3 {
            direct = direct.min(concurrent(1, false, "direct")?.0);
            routed = routed.min(concurrent(1, true, "routed")?.0);
        }
        println!(
            "  one run, best of 3: through the router {:.0} ms, without one (the emulator listening, the sides its peers) {:.0} ms: {:.2}× the loopback time",
            routed * 1e3,
            direct * 1e3,
            routed / direct
        );
        let mut base = f64::NAN;
        for &n in &a.router_runs {
            let (wall, equal) = concurrent(n, true, "routed")?;
            let rate = (n as u64 * scn.steps()) as f64 / wall;
            if base.is_nan() {
                base = rate;
            }
            println!(
                "  {n} concurrent run(s): wall {:.0} ms, {:.0} k steps/s in total ({:.2}× one run), logs equal to teleop sim: {equal} of {n}",
                wall * 1e3,
                rate / 1e3,
                rate / base
            );
        }
        Ok(())
    })();
    let _ = router.kill();
    let _ = router.wait();
    if result.is_ok() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

/// `teleop bench --what sweep`: the 120-point sweep of docs/studies.md ("Sweeps") (6 controllers × 5 delays × 4
/// loss rates of paper-free) in-process and `--distributed`, in one invocation.
fn bench_sweep() -> Result<()> {
    let exe = std::env::current_exe().context("locating the teleop executable")?;
    let ws = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let tmp = scratch_dir("sweep");
    let grid = [
        "--grid",
        "controller.kind=acgt,ac,cac,pd,wave,tdpa",
        "--grid",
        "channel.delay_ms=0,100,250,500,750",
        "--grid",
        "channel.loss_p=0,0.1,0.5,0.9",
    ];
    println!("teleop sweep, the 120 points of docs/studies.md (paper-free 10 s each):");
    let mut walls = Vec::new();
    for (label, extra) in [
        ("in-process", None),
        ("--distributed", Some("--distributed")),
    ] {
        let mut c = Command::new(&exe);
        c.arg("sweep")
            .arg("--scenario")
            .arg(ws.join("deploy/scenarios/paper-free.toml"))
            .args(grid)
            .arg("--out")
            .arg(tmp.join(label.trim_start_matches('-')))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        if let Some(e) = extra {
            c.arg(e);
        }
        let w = time_process(c)?;
        walls.push(w);
        println!(
            "  {label:<14} wall {w:.2} s{}",
            if walls.len() == 2 {
                format!(" ({:.1}× in-process)", w / walls[0])
            } else {
                String::new()
            }
        );
    }
    // The two give the same results but for the run times.
    let read = |d: &str| std::fs::read_to_string(tmp.join(d).join("results.csv"));
    // run_s and point_dir differ by design.
    let strip = |csv: String| -> Vec<String> {
        let header: Vec<&str> = csv.lines().next().unwrap_or("").split(',').collect();
        let keep: Vec<bool> = header
            .iter()
            .map(|h| *h != "run_s" && *h != "point_dir")
            .collect();
        csv.lines()
            .map(|l| {
                l.split(',')
                    .zip(&keep)
                    .filter(|(_, k)| **k)
                    .map(|(f, _)| f)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    let same = strip(read("in-process")?) == strip(read("distributed")?);
    println!(
        "  results.csv equal but run times and point directories: {}",
        if same { "yes" } else { "NO" }
    );
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

/// Pushes stale, genuine `State`s (copies of what it hears on `key`) at `key` on `endpoint` at `rate` per second (0: as
/// fast as it can) until `stop`; returns how many it sent.
fn flood(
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
fn bench_flood(a: &BenchArgs) -> Result<()> {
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

/// Resident set size of process `pid`, kB.
fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// Our child processes: (pid, command name).
fn children() -> Vec<(u32, String)> {
    let me = std::process::id();
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        let Some((head, rest)) = stat.rsplit_once(')') else {
            continue;
        };
        let comm = head.split_once('(').map_or("", |(_, c)| c).to_string();
        if rest
            .split_whitespace()
            .nth(1)
            .and_then(|p| p.parse::<u32>().ok())
            == Some(me)
        {
            out.push((pid, comm));
        }
    }
    out
}

/// One long realtime run; RSS of each process sampled every second.
fn bench_soak(a: &BenchArgs) -> Result<()> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let tmp = scratch_dir("soak");
    let dur = a.soak_s;
    let args = UpArgs::paper_free_realtime(dur, tmp.join("up"), a.keep_cpus_awake);
    let stop = AtomicBool::new(false);
    // name → (RSS at 5 s, at 60 s, at the last sample, max), kB.
    type Rss = std::collections::BTreeMap<String, (u64, u64, u64, u64)>;
    let (run, rss): (Result<_>, Rss) = std::thread::scope(|sc| {
        let sampler = sc.spawn(|| {
            let mut rss = Rss::new();
            let t0 = Instant::now();
            while !stop.load(Ordering::Relaxed) {
                let t = t0.elapsed().as_secs_f64();
                for (pid, name) in children() {
                    if let Some(kb) = rss_kb(pid) {
                        let e = rss.entry(name).or_insert((0, 0, 0, 0));
                        if t < 5.0 || e.0 == 0 {
                            e.0 = kb;
                        }
                        if t < 60.0 || e.1 == 0 {
                            e.1 = kb;
                        }
                        e.2 = kb;
                        e.3 = e.3.max(kb);
                    }
                }
                std::thread::sleep(Duration::from_secs(1));
            }
            rss
        });
        let run = crate::commands::up::launch(&args);
        stop.store(true, Ordering::Relaxed);
        (run, sampler.join().unwrap_or_default())
    });
    let (s, wall) = run?;
    println!(
        "soak: paper-free realtime {dur:.0} s, 3 processes (wall {:.1} s):",
        wall.as_secs_f64()
    );
    for (name, (first, at60, last, max)) in &rss {
        println!(
            "  RSS {name:<24} at start {:.1} MB, at 60 s {:.1} MB, at the end {:.1} MB (growth after the first minute {:+.1} MB), max {:.1} MB",
            *first as f64 / 1024.0,
            *at60 as f64 / 1024.0,
            *last as f64 / 1024.0,
            (*last as f64 - *at60 as f64) / 1024.0,
            *max as f64 / 1024.0
        );
    }
    for f in teleop_shell::rundir::RUN_FILES {
        if let Ok(m) = std::fs::metadata(args.out.join(f)) {
            println!("  file {f:<14} {:.1} MB", m.len() as f64 / 1e6);
        }
    }
    for r in [&s.master, &s.slave] {
        if let Some(l) = &r.loop_stats {
            println!(
                "  loop {:<6} steps {} of {}, log rows lost {} | lateness p50 {:.0} / p99 {:.0} / max {:.0} µs, last step {:.0} µs late | missed deadlines {} in {} stalls | step p99.9 {:.1} / max {:.1} µs, of which the hand-over to the publisher p99.9 {:.1} / max {:.1} µs; the put on its own thread p99.9 {:.1} / max {:.1} µs",
                r.role.as_str(),
                r.steps,
                r.steps_planned,
                r.log_rows_lost,
                l.lateness_us.p50,
                l.lateness_us.p99,
                l.lateness_us.max,
                l.final_lateness_us,
                l.missed_deadlines,
                l.missed_episodes,
                l.step_us.p999.unwrap_or(f64::NAN),
                l.step_us.max,
                l.publish_us.p999.unwrap_or(f64::NAN),
                l.publish_us.max,
                l.put_us.p999.unwrap_or(f64::NAN),
                l.put_us.max,
            );
        }
    }
    println!(
        "  {} | settle(0.2°) {}",
        match &s.summary.why_incomplete {
            None => "complete".to_string(),
            Some(why) => format!("INCOMPLETE: {why}"),
        },
        s.summary
            .metrics
            .settle_0_2deg_s
            .map_or("never".into(), |t| format!("{t:.3} s"))
    );
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

/// The three link modes `teleop up` has.
const MODES: [(&str, bool, bool); 3] = [
    ("insecure", true, false),
    ("user/password + ACL", false, false),
    ("mutual TLS + ACL", false, true),
];

/// Lockstep runs interleaved over the modes (so drifts of the machine hit them alike), then
/// one realtime run of `--realtime-s` per mode.
fn bench_security(a: &BenchArgs) -> Result<()> {
    let tmp = scratch_dir("security");
    let up = |insecure: bool, tls: bool, clock: ClockArg, sets: Vec<String>| UpArgs {
        scn: ScenarioArgs {
            scenario: a.scenario.clone(),
            sets,
        },
        out: tmp.join("up"),
        clock,
        quiet: true,
        insecure,
        tls,
        keep_cpus_awake: a.keep_cpus_awake,
        ..UpArgs::default()
    };
    let runs = a.lockstep_runs.max(1);
    let mut walls: Vec<Vec<f64>> = vec![Vec::new(); MODES.len()];
    let scn = up(true, false, ClockArg::Sim, vec![]).scn.load()?;
    let sim = teleop_common::sim::run(&scn)?;
    let mut identical = true;
    for _ in 0..runs {
        for (i, (_, insecure, tls)) in MODES.iter().enumerate() {
            let args = up(*insecure, *tls, ClockArg::Sim, vec![]);
            let (_, wall) = crate::commands::up::launch(&args)?;
            walls[i].push(wall.as_secs_f64());
            for (f, log) in [
                (teleop_shell::rundir::MASTER_CSV, &sim.master.log),
                (teleop_shell::rundir::SLAVE_CSV, &sim.slave.log),
            ] {
                identical &= std::fs::read(args.out.join(f))? == log.to_csv();
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (
            v.first().copied().unwrap_or(f64::NAN),
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN),
        )
    };
    let (_, base) = median(&mut walls[0].clone());
    println!(
        "security cost, lockstep {} ({:.0} s simulated, 3 processes), {runs} runs per mode, interleaved; logs byte-identical to teleop sim: {}",
        scn.name,
        scn.duration_s,
        if identical { "yes" } else { "NO" }
    );
    for (i, (name, _, _)) in MODES.iter().enumerate() {
        let (best, med) = median(&mut walls[i]);
        println!(
            "  {name:<20} wall best {best:.3} s, median {med:.3} s ({:+.1} % vs insecure median)",
            100.0 * (med / base - 1.0)
        );
    }
    let rt_s = a.realtime_s;
    let rt_runs = a.realtime_runs.max(1);
    println!(
        "security cost, realtime {} ({rt_s:.0} s each, {rt_runs} runs per mode, interleaved), end-to-end delay (median over runs of each run's p50 / p99, both directions pooled) and missed deadlines (master + slave):",
        scn.name
    );
    // Per mode: p50s, p99s, missed deadlines.
    let mut rt: Vec<(Vec<f64>, Vec<f64>, Vec<u64>)> = vec![Default::default(); MODES.len()];
    let mut failures: Vec<Vec<String>> = vec![Vec::new(); MODES.len()];
    for _ in 0..rt_runs {
        for (i, (_, insecure, tls)) in MODES.iter().enumerate() {
            let args = up(
                *insecure,
                *tls,
                ClockArg::Realtime,
                vec![format!("duration_s={rt_s}")],
            );
            // A failing mode is a figure too (see docs/security.md, "TLS and a patched zenoh-link-tls").
            let s = match crate::commands::up::launch(&args) {
                Ok((s, _)) => s,
                Err(e) => {
                    failures[i].push(format!("{e:#}"));
                    continue;
                }
            };
            for d in [&s.delay_to_slave, &s.delay_to_master] {
                let e = d.end_to_end_ms.unwrap_or_default();
                rt[i].0.push(e.p50);
                rt[i].1.push(e.p99);
            }
            rt[i].2.push(
                [&s.master, &s.slave]
                    .iter()
                    .filter_map(|r| r.loop_stats.as_ref().map(|l| l.missed_deadlines))
                    .sum(),
            );
        }
    }
    let (_, base_p99) = median(&mut rt[0].1.clone());
    for (i, (name, _, _)) in MODES.iter().enumerate() {
        if !failures[i].is_empty() {
            println!(
                "  {name:<20} {} of {rt_runs} runs FAILED, first: {}",
                failures[i].len(),
                failures[i][0]
            );
        }
        if rt[i].1.is_empty() {
            continue;
        }
        let (_, p50) = median(&mut rt[i].0);
        let (lo, p99) = median(&mut rt[i].1);
        let hi = rt[i].1.last().copied().unwrap_or(f64::NAN);
        println!(
            "  {name:<20} p50 {p50:.3} ms, p99 {p99:.3} ms (runs {lo:.3}–{hi:.3}; {:+.3} ms vs insecure) | missed deadlines {:?}",
            p99 - base_p99,
            rt[i].2
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

/// Best and median of `v` (sorted in place).
fn best_median(v: &mut [f64]) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[0], v[v.len() / 2])
}

/// Adds `--scenario` and every `--set` of `scn` to a command.
fn scenario_args(c: &mut Command, scn: &ScenarioArgs) {
    if let Some(p) = &scn.scenario {
        c.arg("--scenario").arg(p);
    }
    for s in &scn.sets {
        c.args(["--set", s]);
    }
}

/// `teleop ARGS --quiet --out OUT` on `scn`, as a command.
fn teleop_cmd(args: &[&str], scn: &ScenarioArgs, out: &Path) -> Result<Command> {
    let exe = std::env::current_exe().context("locating the teleop executable")?;
    let mut c = Command::new(&exe);
    c.args(args).args(["--quiet", "--out"]).arg(out);
    scenario_args(&mut c, scn);
    c.stdout(std::process::Stdio::null());
    Ok(c)
}

/// Wall time of one whole process of `cmd`, s.
fn time_process(mut cmd: Command) -> Result<f64> {
    let t0 = Instant::now();
    let status = cmd.status()?;
    let wall = t0.elapsed().as_secs_f64();
    anyhow::ensure!(status.success(), "{cmd:?} failed: {status}");
    Ok(wall)
}

/// Wall times of `runs` whole `teleop sim` processes of `scn` (after one warm-up), s.
fn time_sim_process(scn: &ScenarioArgs, out: &Path, runs: usize) -> Result<Vec<f64>> {
    time_process(teleop_cmd(&["sim"], scn, out)?)?;
    (0..runs.max(1))
        .map(|_| time_process(teleop_cmd(&["sim"], scn, out)?))
        .collect()
}

/// `teleop bench` figure: lockstep three-process runs of a scenario (default paper-free)
/// with the lookahead and with the per-tick exchange (`--lookahead-ticks 0`), against the
/// whole `teleop sim` process in the same invocation; best and median of `runs`, whether
/// the logs equal `teleop sim`'s, how far ahead the runs went, and where each process's
/// time went (its own counters, medians over the runs).
fn bench_lockstep(scn: &ScenarioArgs, runs: usize) -> Result<()> {
    let tmp = scratch_dir("lockstep");
    let loaded = scn.load()?;
    let sim = teleop_common::sim::run(&loaded)?;
    let runs = runs.max(1);
    let mut sim_walls = time_sim_process(scn, &tmp.join("sim"), runs)?;
    let (sim_best, sim_med) = best_median(&mut sim_walls);
    println!(
        "lockstep {} ({:.0} s simulated, {} steps per side):",
        loaded.name,
        loaded.duration_s,
        loaded.steps()
    );
    println!(
        "  teleop sim, whole process: best {:.1} ms, median {:.1} ms over {runs} runs (the baseline; warm-up run not counted, as below)",
        sim_best * 1e3,
        sim_med * 1e3
    );
    let out = tmp.join("up");
    for (label, limit) in [
        ("lookahead", None),
        ("per-tick exchange (--lookahead-ticks 0)", Some(0)),
    ] {
        let up = |out: &Path| -> Result<Command> {
            let mut c = teleop_cmd(&["up", "--clock", "sim"], scn, out)?;
            if let Some(n) = limit {
                c.args(["--lookahead-ticks", &n.to_string()]);
            }
            Ok(c)
        };
        // The whole `teleop up` process: start-up, the run, and the summary it writes.
        time_process(up(&out)?)?;
        let mut walls = Vec::new();
        let mut identical = true;
        let mut ahead = Vec::new();
        let mut times: Vec<[teleop_shell::report::LockstepTime; 3]> = Vec::new();
        for _ in 0..runs {
            walls.push(time_process(up(&out)?)?);
            let s: teleop_shell::report::RunSummary = serde_json::from_str(
                &std::fs::read_to_string(out.join(teleop_shell::rundir::SUMMARY_JSON))
                    .context("reading the run's summary.json")?,
            )
            .context("parsing the run's summary.json")?;
            for (f, log) in [
                (teleop_shell::rundir::MASTER_CSV, &sim.master.log),
                (teleop_shell::rundir::SLAVE_CSV, &sim.slave.log),
            ] {
                let got = std::fs::read(out.join(f)).with_context(|| format!("reading {f}"))?;
                identical &= got == log.to_csv();
            }
            ahead.push(s.emulator.lookahead.unwrap_or_default());
            times.push([
                s.master.lockstep_time.unwrap_or_default(),
                s.slave.lockstep_time.unwrap_or_default(),
                s.emulator.lockstep_time.unwrap_or_default(),
            ]);
        }
        let (best, med) = best_median(&mut walls);
        let la = ahead[0];
        println!(
            "  teleop up --clock sim, whole process (3 processes), {label}: wall best {:.1} ms, median {:.1} ms ({:.1}× / {:.1}× teleop sim); logs byte-identical to teleop sim: {}; lookahead used: up to {} ticks ahead, {} batches for {} ticks",
            best * 1e3,
            med * 1e3,
            best / sim_best,
            med / sim_med,
            if identical { "yes" } else { "NO" },
            la.max_ahead,
            la.batches,
            la.ticks
        );
        for (i, who) in ["master", "slave", "emulator"].iter().enumerate() {
            let part = |f: fn(&teleop_shell::report::LockstepTime) -> f64| {
                let mut v: Vec<f64> = times.iter().map(|t| f(&t[i]) * 1e3).collect();
                best_median(&mut v).1
            };
            let work = part(|t| t.work_s);
            let dec = part(|t| t.decode_s);
            let enc = part(|t| t.encode_s);
            let put = part(|t| t.put_s);
            let wait = part(|t| t.wait_s);
            let t = &times[0][i];
            println!(
                "    {who:<8} {} {work:.1} ms, decode {dec:.1}, encode {enc:.1}, Zenoh put {put:.1}, waiting {wait:.1} ms; {} messages in, {} out",
                if i == 2 { "channel" } else { "stepping" },
                t.messages_in,
                t.messages_out
            );
        }
    }
    // The three processes alone, as a user starts them by hand: the run's credentials
    // written before the clock starts, no `teleop up` around them, no summary.
    let dir = crate::commands::up::find_programs()?;
    let mut walls = Vec::new();
    let mut identical = true;
    for r in 0..=runs {
        let port = crate::commands::up::free_port()?;
        let run_id = format!("bench-{}-{r}", std::process::id());
        let kit = tmp.join(format!("kit-{r}"));
        let kit = crate::commands::up::write_run_kit(
            &kit,
            &run_id,
            &format!("tcp/127.0.0.1:{port}"),
            false,
        )?;
        let out = tmp.join(format!("hand-{r}"));
        let t0 = Instant::now();
        let mut children = Vec::new();
        for (who, program) in crate::commands::up::PROGRAMS {
            let mut c = Command::new(dir.join(program));
            c.arg("--zenoh-config")
                .arg(kit.join(teleop_shell::security::config_file(who.into())))
                .args(["--run-id", &run_id, "--clock", "sim", "--out"])
                .arg(&out)
                .args(["--exit-with-parent", &std::process::id().to_string()]);
            scenario_args(&mut c, scn);
            c.stdin(std::process::Stdio::null())
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null());
            children.push(c.spawn().with_context(|| format!("starting {program}"))?);
        }
        for mut c in children {
            let st = c.wait()?;
            anyhow::ensure!(
                st.success(),
                "a process of the hand-started run failed: {st}"
            );
        }
        // The first run warms up, as for the others.
        if r > 0 {
            walls.push(t0.elapsed().as_secs_f64());
        }
        for (f, log) in [
            (teleop_shell::rundir::MASTER_CSV, &sim.master.log),
            (teleop_shell::rundir::SLAVE_CSV, &sim.slave.log),
        ] {
            let got = std::fs::read(out.join(f)).with_context(|| format!("reading {f}"))?;
            identical &= got == log.to_csv();
        }
    }
    let (best, med) = best_median(&mut walls);
    println!(
        "  the 3 processes alone (started directly, authenticated, peer mode; no teleop up, no summary): wall best {:.1} ms, median {:.1} ms ({:.1}× / {:.1}× teleop sim); logs byte-identical to teleop sim: {}",
        best * 1e3,
        med * 1e3,
        best / sim_best,
        med / sim_med,
        if identical { "yes" } else { "NO" }
    );
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

/// `teleop bench` figure: a realtime paper-free run of `duration_s`, its loop statistics
/// and achieved delays (`keep_cpus_awake`: see [`UpArgs::keep_cpus_awake`]).
fn bench_realtime(duration_s: f64, keep_cpus_awake: bool) -> Result<()> {
    let tmp = std::env::temp_dir().join(format!("teleop-bench-realtime-{}", std::process::id()));
    let a = UpArgs::paper_free_realtime(duration_s, tmp.join("up"), keep_cpus_awake);
    let (s, _) = launch(&a)?;
    println!(
        "realtime {} ({duration_s:.0} s, 3 processes):",
        s.summary.scenario
    );
    print_summary(&s, &a.out);
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}
