//! The part of a side process's `main` that master and slave share: configuration,
//! signal handling, the Zenoh session around the library's `run`, and the closing line.

use crate::args::{SideArgs, SideConfig};
use crate::report::SideReport;
use crate::shutdown::Shutdown;
use anyhow::Context;
use std::future::Future;
use std::process::ExitCode;
use teleop_common::keys::Participant;
use teleop_common::sim::Role;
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
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    let session = crate::session::open(&args.common.zenoh, Participant::from(role))
        .await
        .context("opening the Zenoh session")?;
    let out = cfg.run.out.clone();
    let result = run(cfg, session.clone(), shutdown).await;
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, "closing the session");
    }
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
