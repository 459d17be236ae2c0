//! teleop-shell: the async/Zenoh plumbing shared by `teleop-master`, `teleop-slave` and
//! `teleop-channel-emulator`, so the processes stay thin and master and slave are the
//! same code with a different [`Role`](teleop_common::sim::Role).
//!
//! - [`args`]: the shared command line and the typed configuration it becomes;
//! - [`session`]: Zenoh configuration (router-less defaults), subscriptions into one
//!   bounded event queue, liveliness, publishers;
//! - [`side`]: a side's life cycle and its lockstep and realtime loops;
//! - [`clock`]: wall-clock epoch and precise (sleep, then spin) waits;
//! - [`stats`]: bounded histograms; [`report`]: the per-process reports and `summary.json`;
//! - [`shutdown`]: SIGINT/SIGTERM as a flag the loops poll;
//! - [`security`]: identities, credentials, the access-control list and the check that a
//!   process's Zenoh configuration is secure.
//!
//! The numerics are not here: every step is `teleop_common::sim::Side::step`, the channel
//! is `teleop_common::sim::Network`, the bytes are `teleop_common::codec`.

pub mod args;
pub mod clock;
pub mod ingress;
pub mod process;
pub mod report;
pub mod rules;
pub mod rundir;
pub mod security;
pub mod session;
pub mod shutdown;
pub mod side;
pub mod stats;

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What can go wrong in a process.
#[derive(Debug, thiserror::Error)]
pub enum ShellError {
    /// Bad scenario.
    #[error(transparent)]
    Scenario(#[from] teleop_common::scenario::ScenarioError),
    /// Bad run id.
    #[error(transparent)]
    Key(#[from] teleop_common::keys::KeyError),
    /// Bad channel configuration.
    #[error(transparent)]
    Sim(#[from] teleop_common::sim::SimError),
    /// A log could not be read back.
    #[error(transparent)]
    Log(#[from] teleop_common::log::LogError),
    /// A bad option.
    #[error("{name}: {message}")]
    Arg {
        /// The option.
        name: &'static str,
        /// What was expected.
        message: String,
    },
    /// Zenoh refused something.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// Waited too long.
    #[error("timeout: {0}")]
    Timeout(String),
    /// The processes disagree about the run.
    #[error("mismatch: {0}")]
    Mismatch(String),
    /// The emulator stopped the run.
    #[error("the emulator stopped the run: {0}")]
    Stopped(String),
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// A report could not be (de)serialised.
    #[error("report: {0}")]
    Report(String),
    /// A bug or a dead thread.
    #[error("internal: {0}")]
    Internal(String),
}

/// Installs the process's tracing subscriber: `RUST_LOG` if set, else `info` for teleop
/// and `warn` for everything else, on stderr.
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new(
            "warn,teleop_shell=info,teleop_master=info,teleop_slave=info,teleop_channel_emulator=info",
        )
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

/// How often a process reports progress: several times per second, so that `teleop up`'s
/// once-a-second line never shows a stale value (reports at a hair over 1 s alias with it).
pub const PROGRESS_EVERY: Duration = Duration::from_millis(250);

/// One `progress` line on stdout every [`PROGRESS_EVERY`]: `progress <who> step=K/N t_s=T`.
/// `teleop up` reads these to show how far a run is.
#[derive(Debug)]
pub struct Progress {
    who: &'static str,
    steps: u64,
    dt_s: f64,
    next: Instant,
}

impl Progress {
    /// Starts the clock; the first line comes after [`PROGRESS_EVERY`].
    pub fn new(who: &'static str, steps: u64, dt_s: f64) -> Self {
        Self {
            who,
            steps,
            dt_s,
            next: Instant::now() + PROGRESS_EVERY,
        }
    }

    /// Prints a line if [`PROGRESS_EVERY`] has passed (and always for the last step).
    pub fn tick(&mut self, k: u64) {
        let now = Instant::now();
        if now >= self.next || k == self.steps {
            self.next = now + PROGRESS_EVERY;
            let mut out = std::io::stdout().lock();
            let _ = writeln!(
                out,
                "progress {} step={k}/{} t_s={:.3}",
                self.who,
                self.steps,
                k as f64 * self.dt_s
            );
            let _ = out.flush();
        }
    }
}
