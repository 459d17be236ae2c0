//! `teleop up`: launch the three processes (distributed issue).

use crate::common_args::ScenarioArgs;
use anyhow::Result;

/// `teleop up --scenario FILE [--set ...] --out DIR --clock sim|realtime`
#[derive(clap::Args, Debug, Clone, Default)]
pub struct UpArgs {
    #[command(flatten)]
    pub scn: ScenarioArgs,
}

impl UpArgs {
    /// The README's main job: paper-free in real time.
    pub fn default_job() -> Self {
        Self::default()
    }
}

/// Not built yet.
pub fn run(_a: UpArgs) -> Result<()> {
    anyhow::bail!("`teleop up` is not implemented yet; use `teleop sim`")
}
