//! teleop-slave: parses the command line, loads the scenario, opens the Zenoh session and
//! runs [`teleop_slave::run`]. See `--help`.

use anyhow::Context;
use clap::Parser;
use std::process::ExitCode;
use teleop_common::keys::Participant;
use teleop_shell::args::SideArgs;
use teleop_shell::shutdown::Shutdown;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> ExitCode {
    teleop_shell::init_tracing();
    match run(SideArgs::parse()).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("teleop-slave: {e:#}");
            ExitCode::FAILURE
        }
    }
}

async fn run(args: SideArgs) -> anyhow::Result<()> {
    let cfg = args.to_config().context("configuration")?;
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    let session = teleop_shell::session::open(&args.common.zenoh, Participant::Slave)
        .await
        .context("opening the Zenoh session")?;
    let out = cfg.run.out.clone();
    let result = teleop_slave::run(cfg, session.clone(), shutdown).await;
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, "closing the session");
    }
    let r = result?;
    println!(
        "slave: {} of {} steps{} | rx accepted {} stale {} non-finite {} undecodable {} | log in {}",
        r.steps,
        r.steps_planned,
        if r.interrupted { " (interrupted)" } else { "" },
        r.rx.accepted,
        r.rx.stale,
        r.rx.non_finite,
        r.rx.undecodable,
        out.join("slave.csv").display()
    );
    Ok(())
}
