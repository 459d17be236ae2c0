//! The command line the three processes share, and the typed configuration it becomes.
//!
//! `--scenario FILE [--set KEY=VALUE]... --out DIR --clock sim|realtime --run-id ID`
//! `[--zenoh-config FILE.json5] [--listen ENDPOINT]... [--connect ENDPOINT]...`

use crate::ShellError;
use std::path::PathBuf;
use std::time::Duration;
use teleop_common::codec::ClockKind;
use teleop_common::keys::RunId;
use teleop_common::scenario::Scenario;
use teleop_common::who::Role;

/// `--clock`.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ClockArg {
    /// Lockstep: the emulator drives every step; the logs equal `teleop sim`'s.
    Sim,
    /// Each side runs its own 1 kHz loop against a shared wall-clock epoch.
    #[default]
    Realtime,
}

impl From<ClockArg> for ClockKind {
    fn from(c: ClockArg) -> Self {
        match c {
            ClockArg::Sim => ClockKind::Sim,
            ClockArg::Realtime => ClockKind::Realtime,
        }
    }
}

/// Zenoh options, as in zenoh's own examples.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ZenohArgs {
    /// Zenoh configuration file (json5), e.g. one written by `teleop creds`. It must
    /// authenticate every link (and, if it listens, enforce an ACL) unless --insecure.
    /// Without it, only with --insecure: peer mode, no multicast scouting, no gossip
    /// autoconnect, Zenoh's stock transport, the emulator listening on tcp/127.0.0.1:7447 and
    /// the sides connecting to it. --listen and --connect override the file's endpoints.
    #[arg(long, value_name = "FILE.json5")]
    pub zenoh_config: Option<PathBuf>,
    /// Endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Endpoint to connect to, e.g. tcp/10.0.0.2:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// No authentication and no access control (the defaults above, or the given file as
    /// it is), for experiments with foreign clients. The content checks stay on.
    #[arg(long)]
    pub insecure: bool,
}

/// Options every process takes.
#[derive(clap::Args, Debug, Clone)]
pub struct CommonArgs {
    /// Scenario TOML file (default: the embedded paper-free.toml).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Override a scenario key (dotted key, value parsed as TOML). All three processes
    /// must be given the same scenario and overrides: they compare fingerprints at start.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Directory for this process's log and report.
    #[arg(long, default_value = "runs/distributed")]
    pub out: PathBuf,
    /// Lockstep simulated time or real time.
    #[arg(long, value_enum, default_value_t = ClockArg::Realtime)]
    pub clock: ClockArg,
    /// Run id: prefixes every Zenoh key, so runs sharing a network stay apart.
    #[arg(long, default_value = "teleop")]
    pub run_id: String,
    /// Seconds to wait for the other processes to appear before giving up.
    #[arg(long, default_value_t = 30.0)]
    pub start_timeout_s: f64,
    /// Lockstep: seconds without progress (no step, no sample) before giving up.
    #[arg(long, default_value_t = 10.0)]
    pub stall_timeout_s: f64,
    /// Realtime: keep this machine's CPUs from going idle with a SCHED_IDLE spinning
    /// thread during the run. Idle virtual CPUs wake slowly; this removes most missed
    /// deadlines there, at the cost of power and host CPU time.
    #[arg(long)]
    pub keep_cpus_awake: bool,
    /// End as on SIGTERM (logs and reports written) when process PID exits, even by
    /// SIGKILL (Linux: the parent-death signal). `teleop up` passes its own pid.
    #[arg(long, value_name = "PID")]
    pub exit_with_parent: Option<u32>,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// The command line of `teleop-master` and `teleop-slave`.
#[derive(clap::Parser, Debug, Clone)]
pub struct SideArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Moved to the scenario (`--set safe.margin_ms=MS`), so `teleop sim`, lockstep and
    /// real time share it; given here it is an error that says so.
    #[arg(long, hide = true)]
    pub safe_timeout_ms: Option<f64>,
    /// Realtime: warn when this side's clock is further than this from the emulator's
    /// (measured at start and every second; see docs/distributed.md, "Clocks").
    #[arg(long, default_value_t = 1.0, value_name = "MS")]
    pub max_clock_offset_ms: f64,
    /// Realtime: measure the clock offset before announcing this side, and refuse to start
    /// when it exceeds --max-clock-offset-ms (or cannot be measured within the start
    /// timeout).
    #[arg(long)]
    pub require_clock_sync: bool,
    /// Test hook: run as if this host's clock were this many ms ahead (negative: behind).
    #[arg(long, hide = true, value_name = "MS", allow_negative_numbers = true)]
    pub inject_clock_offset_ms: Option<f64>,
}

/// The command line of `teleop-channel-emulator`.
#[derive(clap::Parser, Debug, Clone)]
pub struct EmulatorArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Realtime: the announced start epoch lies this many milliseconds ahead, so every
    /// process has the start message before the first step.
    #[arg(long, default_value_t = 300.0)]
    pub start_lead_ms: f64,
    /// Lockstep: issue each side at most this many ticks ahead of the other side's newest
    /// sample (default: as far as the channel's smallest delay allows; 0: the per-tick
    /// exchange, a side's tick j waiting for the other's sample j). The logs are the same
    /// either way.
    #[arg(long, value_name = "TICKS")]
    pub lookahead_ticks: Option<u64>,
    /// A side played by a foreign process (docs/external.md): recorded in
    /// `channel.json`; the run is the same.
    #[arg(long, value_name = "master|slave", value_parser = ["master", "slave"])]
    pub external: Vec<String>,
}

/// What every process needs to know about the run.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// The scenario, after overrides.
    pub scenario: Scenario,
    /// The clock.
    pub clock: ClockKind,
    /// Key prefix.
    pub run_id: RunId,
    /// Output directory.
    pub out: PathBuf,
    /// How long to wait for the others at start.
    pub start_timeout: Duration,
    /// Lockstep: how long without progress before giving up.
    pub stall_timeout: Duration,
    /// See [`CommonArgs::keep_cpus_awake`].
    pub keep_cpus_awake: bool,
}

/// A side's configuration.
#[derive(Debug, Clone)]
pub struct SideConfig {
    /// The run.
    pub run: RunConfig,
    /// See [`SideArgs::max_clock_offset_ms`].
    pub max_clock_offset_ms: f64,
    /// See [`SideArgs::require_clock_sync`].
    pub require_clock_sync: bool,
    /// How far this side's clock reads ahead of the host's, ns (negative: behind): 0 but
    /// for the test hook [`SideArgs::inject_clock_offset_ms`]; see
    /// [`crate::clock::WallClock::shifted`].
    pub clock_offset_ns: i64,
}

/// The emulator's configuration.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// The run.
    pub run: RunConfig,
    /// See [`EmulatorArgs::start_lead_ms`].
    pub start_lead: Duration,
    /// See [`EmulatorArgs::lookahead_ticks`].
    pub lookahead_ticks: Option<u64>,
    /// See [`EmulatorArgs::external`].
    pub external: Vec<Role>,
}

fn seconds(name: &'static str, v: f64) -> Result<Duration, ShellError> {
    Duration::try_from_secs_f64(v)
        .ok()
        .filter(|d| !d.is_zero())
        .ok_or(ShellError::Arg {
            name,
            message: format!("expected a positive number, got {v}"),
        })
}

impl CommonArgs {
    /// Loads the scenario and checks every option.
    pub fn to_config(&self) -> Result<RunConfig, ShellError> {
        let scenario = Scenario::load(self.scenario.as_deref(), &self.sets)?;
        let run_id = RunId::new(&self.run_id)?;
        Ok(RunConfig {
            scenario,
            clock: self.clock.into(),
            run_id,
            out: self.out.clone(),
            start_timeout: seconds("--start-timeout-s", self.start_timeout_s)?,
            stall_timeout: seconds("--stall-timeout-s", self.stall_timeout_s)?,
            keep_cpus_awake: self.keep_cpus_awake,
        })
    }
}

impl SideArgs {
    /// Typed configuration.
    pub fn to_config(&self) -> Result<SideConfig, ShellError> {
        if let Some(ms) = self.safe_timeout_ms {
            return Err(ShellError::Arg {
                name: "--safe-timeout-ms",
                message: format!(
                    "the safe behaviour's margin is a scenario key now, shared by every clock: use --set safe.margin_ms={ms}"
                ),
            });
        }
        if !(self.max_clock_offset_ms.is_finite() && self.max_clock_offset_ms >= 0.0) {
            return Err(ShellError::Arg {
                name: "--max-clock-offset-ms",
                message: format!(
                    "expected a number of ms ≥ 0, got {}",
                    self.max_clock_offset_ms
                ),
            });
        }
        Ok(SideConfig {
            run: self.common.to_config()?,
            max_clock_offset_ms: self.max_clock_offset_ms,
            require_clock_sync: self.require_clock_sync,
            clock_offset_ns: self
                .inject_clock_offset_ms
                .filter(|m| m.is_finite())
                .map_or(0, |ms| (ms * 1e6) as i64),
        })
    }
}

impl EmulatorArgs {
    /// Typed configuration.
    pub fn to_config(&self) -> Result<EmulatorConfig, ShellError> {
        Ok(EmulatorConfig {
            run: self.common.to_config()?,
            start_lead: seconds("--start-lead-ms", self.start_lead_ms / 1e3)?,
            lookahead_ticks: self.lookahead_ticks,
            external: [Role::Master, Role::Slave]
                .into_iter()
                .filter(|r| self.external.iter().any(|e| e == r.as_str()))
                .collect(),
        })
    }
}
