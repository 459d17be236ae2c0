//! `teleop`: run experiments in-process (`sim`), launch the distributed system (`up`), and
//! turn logs into tables and figures.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use teleop_common::scenario::Scenario;

#[derive(Parser, Debug)]
#[command(name = "teleop", version, about = "Bilateral teleoperation testbed under network impairment")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

/// Scenario selection shared by every command that runs something.
#[derive(clap::Args, Debug, Clone)]
struct ScenarioArgs {
    /// Scenario TOML file (default: the embedded paper-free.toml).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Override a scenario key: --set controller.kind=ac (dotted key, value parsed as TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Run master, slave and both channel directions in this process.
    Sim {
        #[command(flatten)]
        scn: ScenarioArgs,
        /// Output directory for master.csv, slave.csv, summary.json.
        #[arg(long, default_value = "runs/sim")]
        out: PathBuf,
    },
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Sim { scn, out } => {
            let scenario = Scenario::load(scn.scenario.as_deref(), &scn.sets)?;
            let run = teleop_common::sim::run(&scenario)?;
            teleop_common::sim::write_run(&out, &scenario, &run)
                .with_context(|| format!("writing {}", out.display()))?;
            let m = &run.summary.metrics;
            let f = |v: Option<f64>| v.map_or("never".to_string(), |x| format!("{x:.3}"));
            println!(
                "{}: {:?}/{:?} settle(2°)={} s settle(0.2°)={} s param err @2s m={} s={} end m={} s={} peak F={:.1} N",
                scenario.name,
                scenario.controller.kind,
                scenario.controller.regressor,
                f(m.settle_2deg_s),
                f(m.settle_0_2deg_s),
                f(m.param_error_master_at_2s),
                f(m.param_error_slave_at_2s),
                f(m.param_error_master_end),
                f(m.param_error_slave_end),
                m.peak_contact_force_n
            );
        }
    }
    Ok(())
}
