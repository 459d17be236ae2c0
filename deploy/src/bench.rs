//! `teleop bench`: speed figures printed, never asserted.

use anyhow::Result;

/// Arguments of `teleop bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {}

/// Not built yet.
pub fn run(_a: BenchArgs) -> Result<()> {
    anyhow::bail!("`teleop bench` is not implemented yet")
}
