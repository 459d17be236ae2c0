//! teleop-channel-emulator: parses the command line, loads the scenario, opens the Zenoh
//! session and runs [`teleop_channel_emulator::run`]. See `--help`.

use anyhow::Context;
use clap::Parser;
use std::process::ExitCode;
use teleop_common::who::Participant;
use teleop_shell::args::EmulatorArgs;
use teleop_shell::shutdown::Shutdown;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> ExitCode {
    teleop_shell::init_tracing();
    let code = match run(EmulatorArgs::parse()).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("teleop-channel-emulator: {e:#}");
            ExitCode::FAILURE
        }
    };
    teleop_shell::process::exit(code)
}

async fn run(args: EmulatorArgs) -> anyhow::Result<()> {
    let cfg = args.to_config().context("configuration")?;
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    teleop_shell::process::exit_with_parent(args.common.exit_with_parent, &shutdown)?;
    let session = teleop_shell::session::open(
        &args.common.zenoh,
        Participant::Emulator,
        cfg.run.clock,
        cfg.run.start_timeout,
        &shutdown,
    )
    .await
    .context("opening the Zenoh session")?;
    let out = cfg.run.out.clone();
    let result = teleop_channel_emulator::run(cfg, session.clone(), shutdown).await;
    let t0 = std::time::Instant::now();
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, "closing the session");
    }
    tracing::debug!(ms = t0.elapsed().as_secs_f64() * 1e3, "session closed");
    let report = result?;
    let d = |s: &teleop_common::channel::ChannelStats| {
        format!(
            "sent {} delivered {} lost {} dropped {}",
            s.sent, s.delivered, s.lost, s.dropped_rate
        )
    };
    println!(
        "emulator: to slave {} | to master {} | report in {}",
        d(&report.channel_to_slave),
        d(&report.channel_to_master),
        out.join(teleop_shell::report::EMULATOR_JSON).display()
    );
    Ok(())
}
