//! `teleop sweep` (experiments issue).

use anyhow::Result;

/// Arguments of `teleop sweep`.
#[derive(clap::Args, Debug, Clone)]
pub struct SweepArgs {}

/// Not built yet.
pub fn run(_a: SweepArgs) -> Result<()> {
    anyhow::bail!("`teleop sweep` is not implemented yet")
}
