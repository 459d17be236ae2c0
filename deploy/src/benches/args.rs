//! The arguments of `teleop bench`: what to measure, and how much of it.

use std::path::PathBuf;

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
    /// A flooding client pushing stale `State`s (copies of delivered ones) at the slave's inbox (insecure runs) at
    /// 1k, 10k and as fast as it can, against a clean run in the same invocation.
    Flood,
    /// One long realtime run (`--soak-s`): RSS of the three processes over time, file
    /// sizes, lateness and the drift of t.
    Soak,
    /// Concurrent lockstep runs (`--router-runs`, distinct run ids) through one `zenohd`
    /// router on loopback: total steps per second, and whether every run's logs equal
    /// `teleop sim`'s.
    Router,
    /// `teleop proxy` at zero impairment: the delay it adds at 1 kHz (p50/p99) and
    /// messages/s at 64 B and 8 KiB, against the same in-process clients connected directly.
    Proxy,
    /// `teleop sweep` of the 120-point grid of docs/studies.md ("Sweeps") in-process and `--distributed`.
    Sweep,
    /// The CPU time of one side's control step (measure, control, log, integrate) for
    /// each of the seven controllers, against ACGT in the same invocation (`--runs`).
    Controllers,
    /// The serial-chain dynamics from URDF: a side's step with the two-link arm as a general
    /// chain against its hand-written dynamics (`--runs`), and each call's CPU time for the
    /// 7-joint Franka Panda.
    Dynamics,
    /// What the live view costs a realtime run (`--realtime-s`, `--realtime-runs`): no
    /// view, a view without client, with a reading client, with a stalled client.
    View,
    /// The speed figures in one invocation: `sim` (with the NumPy baseline), `lockstep`
    /// (with and without the lookahead, against `teleop sim`), `sweep` and, when a zenohd
    /// is found, `router`.
    Speed,
    /// All of the above but flood, soak and router.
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
    /// Repetitions of the lockstep three-process runs (and of their `teleop sim` baseline).
    #[arg(long, default_value_t = 5)]
    pub lockstep_runs: usize,
    /// Scenario of the lockstep bench (default: the embedded paper-free).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Overrides of the lockstep bench's scenario (`--set channel.delay_ms=0`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Realtime bench duration, s.
    #[arg(long, default_value_t = 60.0)]
    pub realtime_s: f64,
    /// Realtime runs per mode of `--what security` (interleaved; medians reported).
    #[arg(long, default_value_t = 3)]
    pub realtime_runs: usize,
    /// Realtime: keep the CPUs from idling (see `teleop up --keep-cpus-awake`).
    #[arg(long)]
    pub keep_cpus_awake: bool,
    /// Duration of each flood run, s.
    #[arg(long, default_value_t = 6.0)]
    pub flood_s: f64,
    /// Duration of the soak run, s.
    #[arg(long, default_value_t = 600.0)]
    pub soak_s: f64,
    /// `--what router`: the zenohd binary (default: `zenohd` on PATH; `cargo install
    /// zenohd --version 1.10.2 --locked`).
    #[arg(long, value_name = "PATH")]
    pub zenohd: Option<PathBuf>,
    /// `--what router`: numbers of concurrent runs to measure.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8")]
    pub router_runs: Vec<usize>,
}
