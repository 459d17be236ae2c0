//! `teleop paper` (experiments issue).

use anyhow::Result;

/// Arguments of `teleop paper`.
#[derive(clap::Args, Debug, Clone)]
pub struct PaperArgs {}

/// Not built yet.
pub fn run(_a: PaperArgs) -> Result<()> {
    anyhow::bail!("`teleop paper` is not implemented yet")
}
