//! `teleop sim`: the whole system in one process.

use crate::common_args::{describe, ScenarioArgs};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// `teleop sim --scenario FILE [--set KEY=VALUE]... --out DIR`
#[derive(clap::Args, Debug, Clone)]
pub struct SimArgs {
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// Output directory for master.csv, slave.csv, summary.json, scenario.toml.
    #[arg(long, default_value = "runs/sim")]
    pub out: PathBuf,
    /// Print nothing.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the scenario in-process and writes the run directory.
pub fn run(a: SimArgs) -> Result<()> {
    let scenario = a.scn.load()?;
    let run = teleop_shell::rundir::run_and_write(&scenario, &a.out)
        .with_context(|| format!("running {} into {}", scenario.name, a.out.display()))?;
    if !a.quiet {
        println!("{}", describe(&run.summary));
        println!("logs in {}", a.out.display());
    }
    Ok(())
}
