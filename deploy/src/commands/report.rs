//! `teleop report RUN_DIR`: the paper's plots from one run's logs
//! ([`crate::output::figures`]), as PNG and SVG.

use crate::output::figures::{figures, summary_line, RunData};
use crate::output::plot::Formats;
use anyhow::Result;
use std::path::PathBuf;

/// `teleop report RUN_DIR [--out DIR]`
#[derive(clap::Args, Debug, Clone)]
pub struct ReportArgs {
    /// Run directory with master.csv and slave.csv (summary.json, scenario.toml optional).
    pub run_dir: PathBuf,
    /// Where the figures go (default: RUN_DIR/figures).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Reads the run, draws every figure as PNG and SVG, prints the files written.
pub fn run(a: ReportArgs) -> Result<()> {
    let data = RunData::load(&a.run_dir)?;
    let out = a.out.clone().unwrap_or_else(|| a.run_dir.join("figures"));
    let mut written = 0;
    for (stem, fig) in figures(&data) {
        let files = fig.save(&out.join(stem), Formats::BOTH)?;
        written += files.len();
    }
    println!("{}", summary_line(&data));
    println!("{written} files in {}", out.display());
    Ok(())
}
