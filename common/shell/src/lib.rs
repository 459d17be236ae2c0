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
//! - [`report`]: the per-process reports and `summary.json`; [`rundir`]: the run
//!   directory's files;
//! - [`transport`]: transport settings every configuration of ours carries;
//! - [`shutdown`]: SIGINT/SIGTERM as a flag the loops poll;
//! - [`security`]: identities, credentials, the access-control list and the check that a
//!   process's Zenoh configuration is secure.
//!
//! The numerics are not here: every step is `teleop_common::sim::Side::step`, the channel
//! is `teleop_common::channel::Network`, the bytes are `teleop_common::codec`.

pub mod args;
pub mod clock;
pub mod clocksync;
pub mod deadlines;
pub mod ingress;
pub mod process;
pub mod report;
pub mod rundir;
pub mod security;
pub mod session;
pub mod shutdown;
pub mod side;
pub mod transport;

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

/// How often a process reports progress: several times per second, so that `teleop up`'s
/// once-a-second line never shows a stale value (reports at a hair over 1 s alias with it).
pub const PROGRESS_EVERY: Duration = Duration::from_millis(250);

/// One `progress` line on stdout every [`PROGRESS_EVERY`]: `progress <who> step=K/N t_s=T`.
/// `teleop up` reads these to show how far a run is. The lines are printed by a thread of
/// their own: a loop's [`Progress::tick`] is one atomic store, so a stalled reader of
/// stdout (a full pipe) or the stdout lock can never hold up a realtime loop.
#[derive(Debug)]
pub struct Progress {
    k: std::sync::Arc<std::sync::atomic::AtomicU64>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Progress {
    /// Starts the printer; the first line comes after [`PROGRESS_EVERY`].
    pub fn new(who: &'static str, steps: u64, dt_s: f64) -> Self {
        use std::sync::atomic::Ordering;
        let k = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (k2, stop2) = (k.clone(), stop.clone());
        let print = move |k: u64| {
            let mut out = std::io::stdout().lock();
            let _ = writeln!(
                out,
                "progress {who} step={k}/{steps} t_s={:.3}",
                k as f64 * dt_s
            );
            let _ = out.flush();
        };
        let thread = std::thread::Builder::new()
            .name("progress".into())
            .spawn(move || {
                let mut next = Instant::now() + PROGRESS_EVERY;
                let mut last = None;
                loop {
                    let done = stop2.load(Ordering::Acquire);
                    let now = k2.load(Ordering::Relaxed);
                    if done || now >= steps {
                        // The last line, always.
                        if last != Some(now) {
                            print(now);
                        }
                        return;
                    }
                    if Instant::now() >= next {
                        next += PROGRESS_EVERY;
                        print(now);
                        last = Some(now);
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            })
            .ok();
        Self { k, stop, thread }
    }

    /// Records that `k` steps are done.
    pub fn tick(&mut self, k: u64) {
        self.k.store(k, std::sync::atomic::Ordering::Relaxed);
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
