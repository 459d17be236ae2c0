//! `teleop bench`: speed figures, printed, never asserted (machines here are shared and
//! noisy). Each figure comes with a baseline measured in the same invocation.
//!
//! - `sim`: the whole 10 s paper-free run as a process (`teleop sim` spawned N times:
//!   start-up, simulation, CSV and JSON writing), against the straightforward NumPy
//!   implementation in `deploy/bench/numpy_baseline.py` (NumPy pinned, in its own virtual
//!   environment `target/bench-py`, made on first use).
//! - `lockstep`: whole `teleop up --clock sim` processes with and without the lookahead
//!   against whole `teleop sim` processes, where each process's time went, and the
//!   per-tick exchange against Zenoh's own loopback round trip ([`rtt`]).
//! - `sweep`: the 120-point sweep of docs/studies.md ("Sweeps") in-process and `--distributed`.
//! - `router`: concurrent lockstep runs through one zenohd.
//! - `controllers`: one side's control step for each of the seven controllers against ACGT.
//! - `dynamics`: the serial-chain dynamics from URDF (the two-link arm as a chain, the Panda).
//! - `realtime`, `security`, `flood`, `soak`: the three-process system in real time.
//! - `proxy`: `teleop proxy` at zero impairment against the same clients connected directly.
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
mod controllers;
mod dynamics;
mod flood;
mod lockstep;
mod proxy;
mod realtime;
mod router;
pub mod rtt;
mod security;
mod sim;
mod soak;
mod sweep;
use controllers::bench_controllers;
use dynamics::bench_dynamics;
use flood::bench_flood;
use lockstep::bench_lockstep;
use proxy::bench_proxy;
use realtime::bench_realtime;
use router::bench_router;
use security::bench_security;
use sim::bench_sim;
use soak::bench_soak;
use sweep::bench_sweep;

/// The time per side step of `steps` steps of both sides, exchanging their samples
/// directly.
fn side_steps<M: teleop_common::model::RobotModel>(
    mut m: teleop_common::side::Side<M>,
    mut s: teleop_common::side::Side<M>,
    steps: u64,
) -> Duration
where
    nalgebra::DefaultAllocator: teleop_common::model::ArmDims<M::N, M::P>,
{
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
    std::hint::black_box((m.sample(), s.sample()));
    t0.elapsed() / (2 * steps as u32)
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
    if a.what == What::Proxy {
        bench_proxy()?;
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
    if matches!(a.what, What::Dynamics | What::All) {
        bench_dynamics(a.runs)?;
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
