//! `teleop bench`: speed figures, printed, never asserted (machines here are shared and
//! noisy). Each figure comes with a baseline measured in the same invocation.
//!
//! - `sim`: the whole 10 s paper-free run as a process (`teleop sim` spawned N times:
//!   start-up, simulation, CSV and JSON writing), against the straightforward NumPy
//!   implementation in `deploy/bench/numpy_baseline.py` when python3 with numpy is there.
//! - `lockstep`, `realtime`: the three-process system (see `up`).

use anyhow::{Context, Result};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// What to measure.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum What {
    /// Whole-process in-process run of a scenario.
    Sim,
    /// Three processes, lockstep clock.
    Lockstep,
    /// Three processes, realtime clock: loop period error and missed deadlines.
    Realtime,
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
            .arg(ran.join("scenario.toml"))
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
    Ok(())
}
