//! The part of a side process's `main` that master and slave share: configuration,
//! signal handling, the Zenoh session around the library's `run`, and the closing line.
//! Also [`without_package_env`], for the tools that start a nested `cargo build`.

use crate::args::{SideArgs, SideConfig};
use crate::report::SideReport;
use crate::shutdown::Shutdown;
use anyhow::Context;
use std::future::Future;
use std::process::ExitCode;
use teleop_common::who::{Participant, Role};
use zenoh::Session;

/// Runs `run` (the side library's entry point) as `role`'s process and turns its result
/// into an exit code, printing errors as one cause chain.
pub async fn side_main<F, Fut>(role: Role, args: SideArgs, run: F) -> ExitCode
where
    F: FnOnce(SideConfig, Session, Shutdown) -> Fut,
    Fut: Future<Output = anyhow::Result<SideReport>>,
{
    let name = Participant::from(role).as_str();
    match side_process(role, args, run).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("teleop-{name}: {e:#}");
            ExitCode::FAILURE
        }
    }
}

async fn side_process<F, Fut>(role: Role, args: SideArgs, run: F) -> anyhow::Result<()>
where
    F: FnOnce(SideConfig, Session, Shutdown) -> Fut,
    Fut: Future<Output = anyhow::Result<SideReport>>,
{
    let name = Participant::from(role).as_str();
    let cfg = args.to_config().context("configuration")?;
    if cfg.clock_offset_ns != 0 {
        let ms = cfg.clock_offset_ns as f64 / 1e6;
        tracing::warn!(ms, "test hook: this process's clock is shifted");
    }
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    exit_with_parent(args.common.exit_with_parent, &shutdown)?;
    let session = crate::session::open(
        &args.common.zenoh,
        Participant::from(role),
        cfg.run.clock,
        cfg.run.start_timeout,
        &shutdown,
    )
    .await
    .context("opening the Zenoh session")?;
    let out = cfg.run.out.clone();
    let result = run(cfg, session.clone(), shutdown).await;
    let t0 = std::time::Instant::now();
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, "closing the session");
    }
    tracing::debug!(ms = t0.elapsed().as_secs_f64() * 1e3, "session closed");
    let r = result?;
    println!(
        "{name}: {} of {} steps{} | rx accepted {} stale {} non-finite {} undecodable {} | log in {}",
        r.steps,
        r.steps_planned,
        if r.interrupted { " (interrupted)" } else { "" },
        r.rx.accepted,
        r.rx.stale,
        r.rx.non_finite,
        r.rx.undecodable,
        out.join(format!("{name}.csv")).display()
    );
    Ok(())
}

/// Ends the process with `code` at once, without tearing down the async runtime: once the
/// session is closed and every file written, waiting for the runtime's and Zenoh's
/// threads to wind down only delays the exit (by about 20 ms, measured in lockstep runs).
/// Standard output is flushed first.
pub fn exit(code: std::process::ExitCode) -> ! {
    use std::io::Write;
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    std::process::exit(if code == std::process::ExitCode::SUCCESS {
        0
    } else {
        1
    })
}

/// Blocks until this process's child `pid` has ended, without reaping it: the child's
/// `try_wait` still returns its status afterwards. A launcher waits for a wake-up from
/// this (one thread per child) instead of polling its children.
pub fn wait_exited(pid: u32) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use rustix::process::{waitid, Pid, WaitId, WaitIdOptions};
        let pid = i32::try_from(pid)
            .ok()
            .and_then(Pid::from_raw)
            .ok_or_else(|| std::io::Error::other(format!("not a process id: {pid}")))?;
        loop {
            match waitid(
                WaitId::Pid(pid),
                WaitIdOptions::EXITED | WaitIdOptions::NOWAIT,
            ) {
                Ok(_) => return Ok(()),
                Err(rustix::io::Errno::INTR) => continue,
                Err(e) => return Err(e.into()),
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        Err(std::io::Error::other(
            "waiting without reaping needs a unix system",
        ))
    }
}

/// `--exit-with-parent PID`: asks the kernel for SIGTERM (which [`Shutdown`] handles) when
/// our parent exits, and ends at once if `PID` is already gone (it died before the ask).
pub fn exit_with_parent(pid: Option<u32>, shutdown: &Shutdown) -> anyhow::Result<()> {
    let Some(pid) = pid else { return Ok(()) };
    #[cfg(target_os = "linux")]
    {
        rustix::process::set_parent_process_death_signal(Some(rustix::process::Signal::TERM))
            .context("asking for the parent-death signal")?;
        let parent = rustix::process::getppid().map_or(0, |p| p.as_raw_nonzero().get());
        if u32::try_from(parent).ok() != Some(pid) {
            tracing::warn!(pid, parent, "the parent is gone: ending");
            shutdown.request();
        }
        Ok(())
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = (pid, shutdown);
        anyhow::bail!("--exit-with-parent needs Linux")
    }
}

/// Removes from `c`'s environment what Cargo sets for the package it runs (`CARGO_PKG_*`,
/// `CARGO_MANIFEST_DIR`, ...), keeping Cargo's configuration (`CARGO_HOME`,
/// `CARGO_TARGET_DIR`, `CARGO_BUILD_*`, ...). Some build scripts (ring's) ask to be rerun when
/// those variables change, so a nested `cargo build` that inherits them would rebuild ring
/// and everything above it, zenoh included, and the outer build would rebuild them back.
pub fn without_package_env(c: &mut std::process::Command) {
    const KEEP: [&str; 10] = [
        "CARGO_HOME",
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_",
        "CARGO_PROFILE_",
        "CARGO_REGISTRIES_",
        "CARGO_REGISTRY_",
        "CARGO_NET_",
        "CARGO_HTTP_",
        "CARGO_TERM_",
        "CARGO_INCREMENTAL",
    ];
    for (k, _) in std::env::vars_os() {
        let Some(name) = k.to_str() else { continue };
        let package = name.starts_with("CARGO_") && !KEEP.iter().any(|p| name.starts_with(p));
        if package || name == "OUT_DIR" {
            c.env_remove(&k);
        }
    }
}
