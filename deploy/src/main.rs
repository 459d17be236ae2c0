//! `teleop`: run experiments in-process (`sim`), launch the distributed system (`up`),
//! combine a run started by hand (`collect`), turn logs into tables and figures (`report`,
//! `paper`, `sweep`), measure speed (`bench`), show a run live in Foxglove (`view`) and
//! keep it as MCAP (`export`).
//!
//! [`commands`]: one module per subcommand, each with its own clap `Args`; [`studies`]:
//! `paper` and `sweep`; [`output`]: figures, the Foxglove feed, MCAP and the console's
//! summaries; [`benches`]: `bench`.

mod benches;
mod commands;
mod output;
mod studies;

use benches as bench;
use commands::{collect, creds, export, impair, report, sim as sim_cmd, up, view};
use studies::{paper, sweep};

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "teleop",
    version,
    about = "Bilateral teleoperation testbed under network impairment"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Run master, slave and both channel directions in this process.
    Sim(sim_cmd::SimArgs),
    /// Launch master, slave and channel emulator as three processes over Zenoh.
    Up(up::UpArgs),
    /// Combine the per-process outputs of a run started by hand (one directory per host)
    /// into one run directory with summary.json and scenario.toml, as `teleop up` writes.
    Collect(collect::CollectArgs),
    /// Plot a run directory's logs (PNG and SVG).
    Report(report::ReportArgs),
    /// Describe the scenario's arm: its joints, tip, and parameter vector θ (an arm from
    /// URDF: its base parameters in the URDF's standard ones).
    Robot(commands::robot::RobotArgs),
    /// Serve a running experiment live over the Foxglove WebSocket protocol (an observer).
    View(view::ViewArgs),
    /// Write a run directory as an MCAP recording (Foxglove, Rerun): the live view's topics.
    Export(export::ExportArgs),
    /// Run every paper scenario and write the paper's figures and a table.
    Paper(paper::PaperArgs),
    /// Run the cartesian product of scenario overrides in parallel.
    Sweep(sweep::SweepArgs),
    /// Change the channel of a running experiment (delay, jitter, rate, loss, an outage), or
    /// show it: a query to the emulator, as the `operator` identity.
    Impair(impair::ImpairArgs),
    /// Put any Zenoh traffic behind the channel's impairments: forward between two Zenoh
    /// sides what the routes of a proxy.toml match, each route through its own channel.
    Proxy(commands::proxy::ProxyArgs),
    /// Measure speed: whole-process runs against a baseline measured in the same run.
    Bench(bench::BenchArgs),
    /// Write a run's credentials: a Zenoh user/password dictionary and one configuration
    /// per identity (master, slave, emulator, observer, operator), for runs started by hand.
    Creds(creds::KitArgs),
    /// Write a CA, one certificate per identity and the matching Zenoh configurations, for
    /// mutual-TLS runs (across hosts, through zenohd).
    Certs(creds::CertsArgs),
    /// Run a Zenoh router from a zenohd configuration (`teleop certs --router`'s
    /// router.json5, deploy/zenoh/router*.json5), built from teleop's zenoh and its fixed
    /// TLS link: the router for runs across hosts, nothing else to install.
    Router(commands::router::RouterArgs),
    /// `teleop bench`'s pong process for Zenoh's own round trip (not for users).
    #[command(hide = true)]
    ZenohPong(bench::rtt::PongArgs),
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The cause chain on one line, without a backtrace: these are user errors.
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.cmd {
        // No subcommand: the main job, `teleop up` on its embedded default.
        None => up::run(up::UpArgs::default_job()),
        Some(Cmd::Sim(a)) => sim_cmd::run(a),
        Some(Cmd::Robot(a)) => commands::robot::run(&a),
        Some(Cmd::Up(a)) => up::run(a),
        Some(Cmd::Collect(a)) => collect::run(a),
        Some(Cmd::Report(a)) => report::run(a),
        Some(Cmd::Export(a)) => export::run(a),
        Some(Cmd::View(a)) => view::run(a),
        Some(Cmd::Paper(a)) => paper::run(a),
        Some(Cmd::Sweep(a)) => sweep::run(a),
        Some(Cmd::Bench(a)) => bench::run(a),
        Some(Cmd::Impair(a)) => impair::run(a),
        Some(Cmd::Proxy(a)) => commands::proxy::run(a),
        Some(Cmd::Creds(a)) => creds::run_creds(a),
        Some(Cmd::Certs(a)) => creds::run_certs(a),
        Some(Cmd::Router(a)) => commands::router::run(a),
        Some(Cmd::ZenohPong(a)) => bench::rtt::pong(a),
    }
}
