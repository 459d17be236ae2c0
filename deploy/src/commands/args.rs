//! Arguments shared by every command that takes a scenario.

use std::path::PathBuf;
use teleop_common::scenario::{Scenario, ScenarioError};

/// `--scenario FILE [--set KEY=VALUE]...`
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ScenarioArgs {
    /// Scenario TOML file (default: the embedded paper-free.toml).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Override a scenario key: --set controller.kind=ac (dotted key, value parsed as TOML;
    /// a bare word is taken as a string).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

impl ScenarioArgs {
    /// Loads and validates the scenario with its overrides.
    pub fn load(&self) -> Result<Scenario, ScenarioError> {
        Scenario::load(self.scenario.as_deref(), &self.sets)
    }
}
