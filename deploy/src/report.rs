//! `teleop report` (experiments issue).

use anyhow::Result;

/// Arguments of `teleop report`.
#[derive(clap::Args, Debug, Clone)]
pub struct ReportArgs {}

/// Not built yet.
pub fn run(_a: ReportArgs) -> Result<()> {
    anyhow::bail!("`teleop report` is not implemented yet")
}
