//! `teleop bench --what sim`: the whole 10 s paper-free run as a process against the NumPy
//! baseline in `deploy/bench/numpy_baseline.py`.

use super::*;

/// Times `teleop sim` on the default scenario as a whole process, and the NumPy baseline.
pub(super) fn bench_sim(a: &BenchArgs) -> Result<()> {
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
pub(super) const NUMPY: &str = "numpy==2.2.6";

/// A Python interpreter with [`NUMPY`]: the virtual environment `target/bench-py` of the
/// workspace, made on first use from the Python registry (python3 with venv and pip).
pub(super) fn numpy_python() -> Result<PathBuf> {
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
