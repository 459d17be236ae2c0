//! `teleop sim`: the whole system in one process.

use crate::commands::args::ScenarioArgs;
use crate::output::summary::describe;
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
        let s = &run.summary;
        println!("{}", describe(s));
        for c in &s.channel_changes {
            println!(
                "change t={:.3} s (tick {}) {}: {}",
                c.t_s,
                c.tick,
                c.direction.as_str(),
                crate::commands::up::change_text(c)
            );
        }
        if !s.channel_changes.is_empty() || s.master_safe.entries + s.slave_safe.entries > 0 {
            for (name, safe) in [("master", &s.master_safe), ("slave", &s.slave_safe)] {
                println!("safe {name:<6}: {}", crate::commands::up::safe_text(safe));
            }
        }
        if let Some(why) = &s.why_incomplete {
            println!("INCOMPLETE: {why}");
        }
        println!("logs in {}", a.out.display());
    }
    Ok(())
}
