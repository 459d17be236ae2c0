//! Harness for the integration tests in `tests/tests/`: the real binaries, spawned as
//! child processes over loopback.
//!
//! - [`bin_dir`] builds `teleop`, `teleop-master`, `teleop-slave` and
//!   `teleop-channel-emulator` in release mode once per test process (a no-op when they
//!   are fresh; `cargo test` alone does not build other packages' binaries) and returns
//!   `target/release`. `TELEOP_BIN_DIR` points elsewhere and skips the build. It builds
//!   them as `cargo build --release --workspace --all-targets`, the same package and target
//!   selection as the README's test command (`cargo test --workspace --release`): Cargo
//!   unifies dependency features over what it builds together and the tests'
//!   dev-dependencies (proptest) add features to shared crates (regex-syntax, bitflags, ...),
//!   so any other selection would compile zenoh and its dependents a second time.
//! - [`Proc`] kills its child when dropped, so a failing test leaves nothing running.
//! - [`free_port`] and [`run_id`] keep parallel tests apart: every run gets its own
//!   OS-chosen loopback port and its own key prefix.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};
use teleop_shell::progress::ProgressLine;
mod clients;
mod process;
mod router;
mod run;
mod slurm;
mod wait;
pub use clients::{node_modules, python, readme_snippet, NODE_PACKAGES, PYTHON_PACKAGES};
pub use process::{assert_no_panic, children_of, is_running, teleop, teleop_refused, Proc};
pub use router::{zenohd, Host, Hosts, ZENOHD_VERSION};
pub use run::{assert_safe_and_resumed, json, last_rows_synchronised, RunArgs};
pub use slurm::{Cluster, NODE_CPUS, SLURM_PACKAGES};
pub use wait::{eventually, matched, matched_blocking, wait_for_file, wait_until, within, POLL};

/// Serialises the realtime runs of one test binary: several 1 kHz runs at once on a
/// two-core machine would measure the machine, not the code.
pub fn realtime_slot() -> std::sync::MutexGuard<'static, ()> {
    static SLOT: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SLOT.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The shipped scenario `name` (without `.toml`).
pub fn scenario(name: &str) -> PathBuf {
    workspace()
        .join("deploy/scenarios")
        .join(format!("{name}.toml"))
}

/// Directory holding the four binaries, built on first use.
pub fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        if let Some(d) = std::env::var_os("TELEOP_BIN_DIR") {
            return PathBuf::from(d);
        }
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| workspace().join("target"));
        let mut cargo = Command::new(env!("CARGO"));
        teleop_shell::process::without_package_env(&mut cargo);
        let status = cargo
            .current_dir(workspace())
            .args(["build", "--release", "--workspace", "--all-targets"])
            .status();
        let dir = target.join("release");
        match status {
            Ok(s) if s.success() => {}
            other => eprintln!("cargo build of the binaries: {other:?}; using what is in {}", dir.display()),
        }
        for p in ["teleop", "teleop-master", "teleop-slave", "teleop-channel-emulator"] {
            assert!(
                dir.join(p).is_file(),
                "{p} is missing from {}: run `cargo build --release --bins` first (or set TELEOP_BIN_DIR)",
                dir.display()
            );
        }
        dir
    })
}

/// A fresh, empty directory for one test's outputs.
pub fn out_dir(tag: &str) -> PathBuf {
    let d = workspace()
        .join("target/test-runs")
        .join(format!("{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("creating the test directory");
    d
}

/// A loopback port that was free a moment ago (the OS picks it).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("binding 127.0.0.1:0");
    l.local_addr().expect("local address").port()
}

/// A run id unique to this test process and call.
pub fn run_id(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}
