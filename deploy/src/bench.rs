//! `teleop bench`: speed figures, printed, never asserted (machines here are shared and
//! noisy). Each figure comes with a baseline measured in the same invocation.
//!
//! - `sim`: the whole 10 s paper-free run as a process (`teleop sim` spawned N times:
//!   start-up, simulation, CSV and JSON writing), against the straightforward NumPy
//!   implementation in `deploy/bench/numpy_baseline.py` when python3 with numpy is there.
//! - `lockstep`, `realtime`: the three-process system (see `up`).

use crate::common_args::ScenarioArgs;
use crate::up::UpArgs;
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};
use teleop_shell::args::ClockArg;

/// What to measure.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum What {
    /// Whole-process in-process run of a scenario.
    Sim,
    /// Three processes, lockstep clock.
    Lockstep,
    /// Three processes, realtime clock: loop period error and missed deadlines.
    Realtime,
    /// The cost of security: lockstep wall time and realtime end-to-end delay with
    /// user/password + ACL and with mutual TLS, against `--insecure`, in one invocation.
    Security,
    /// All of the above.
    All,
}

/// Arguments of `teleop bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// What to measure.
    #[arg(long, value_enum, default_value = "sim")]
    pub what: What,
    /// Repetitions of the whole-process run.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Repetitions of the NumPy baseline (0 skips it).
    #[arg(long, default_value_t = 3)]
    pub baseline_runs: usize,
    /// Repetitions of the lockstep three-process run.
    #[arg(long, default_value_t = 3)]
    pub lockstep_runs: usize,
    /// Scenario of the lockstep bench (default: the embedded paper-free).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Realtime bench duration, s.
    #[arg(long, default_value_t = 60.0)]
    pub realtime_s: f64,
    /// Realtime runs per mode of `--what security` (interleaved; medians reported).
    #[arg(long, default_value_t = 3)]
    pub realtime_runs: usize,
    /// Realtime: keep the CPUs from idling (see `teleop up --keep-cpus-awake`).
    #[arg(long)]
    pub keep_cpus_awake: bool,
}

fn stats(mut v: Vec<Duration>) -> (f64, f64, f64) {
    v.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    let n = v.len();
    (ms(v[0]), ms(v[n / 2]), ms(v[(n * 9 / 10).min(n - 1)]))
}

fn scratch_dir(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("teleop-bench-{tag}-{}", std::process::id()))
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
    let has_numpy = Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !script.exists() || !has_numpy {
        println!(
            "  NumPy baseline skipped: needs python3 with numpy and {}",
            script.display()
        );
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
        let o = Command::new("python3")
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

/// Runs the selected benchmarks.
pub fn run(a: BenchArgs) -> Result<()> {
    if matches!(a.what, What::Sim | What::All) {
        bench_sim(&a)?;
    }
    if matches!(a.what, What::Lockstep | What::All) {
        crate::up::bench_lockstep(a.scenario.as_deref(), a.lockstep_runs)?;
    }
    if matches!(a.what, What::Realtime | What::All) {
        crate::up::bench_realtime(a.realtime_s, a.keep_cpus_awake)?;
    }
    if matches!(a.what, What::Security | What::All) {
        bench_security(&a)?;
    }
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
            let (_, wall) = crate::up::launch(&args)?;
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
            // A failing mode is a figure too (see the README on TLS in real time).
            let s = match crate::up::launch(&args) {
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
