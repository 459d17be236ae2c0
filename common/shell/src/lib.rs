//! teleop-shell: the async/Zenoh plumbing shared by `teleop-master`, `teleop-slave` and
//! `teleop-channel-emulator`, so the processes stay thin and master and slave are the
//! same code with a different [`Role`](teleop_common::who::Role).
//!
//! - [`args`]: the shared command line and the typed configuration it becomes;
//! - [`session`]: Zenoh configuration (router-less defaults), subscriptions into one
//!   bounded event queue, liveliness, publishers;
//! - [`side`]: a side's life cycle and its lockstep and realtime loops;
//! - [`clock`]: wall-clock epoch and precise (sleep, then spin) waits; [`clocksync`]: a
//!   side's clock offset to the emulator, measured NTP-style;
//! - [`deadlines`]: the realtime loop's deadline accounting, a state machine over given
//!   times; [`ingress`]: what a side's or the emulator's Zenoh callback admits;
//! - [`report`]: the per-process reports and `summary.json`; [`combine`]: `summary.json`
//!   made from them; [`rundir`]: the run directory's files;
//! - [`transport`]: transport settings every configuration of ours carries;
//! - [`progress`]: the `progress` line a process prints and `teleop up` reads;
//! - [`protocol`]: what the sides and the emulator share of the run protocol;
//! - [`shutdown`]: SIGINT/SIGTERM as a flag the loops poll;
//! - [`security`]: identities, credentials, the access-control list and the check that a
//!   process's Zenoh configuration is secure.
//!
//! The numerics are not here: every step is `teleop_common::side::Side::step`, the channel
//! is `teleop_common::channel::Network`, the bytes are `teleop_common::codec`.

pub mod args;
pub mod burst;
mod caveats;
pub mod clock;
pub mod clocksync;
pub mod combine;
pub mod deadlines;
pub mod hop;
pub mod ingress;
pub mod process;
pub mod progress;
pub mod protocol;
pub mod publish;
pub mod report;
pub mod rundir;
pub mod security;
pub mod session;
pub mod shutdown;
pub mod side;
pub mod summary_rows;
pub mod transport;
mod validity;

use std::path::PathBuf;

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
    /// SIGINT or SIGTERM before the process could start its work.
    #[error("{0}")]
    Interrupted(String),
    /// The processes disagree about the run.
    #[error("mismatch: {0}")]
    Mismatch(String),
    /// The emulator stopped the run.
    #[error("the emulator stopped the run: {0}")]
    Stopped(String),
    /// Lockstep: a participant (or the router everything went through) vanished mid-run.
    #[error("lost: {0}")]
    Lost(String),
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
