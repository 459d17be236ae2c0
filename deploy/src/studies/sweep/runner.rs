//! Running one point: in this process, or through the three processes.

use super::*;

pub(super) fn run_in_process(scn: &Scenario, keep: Option<&Path>) -> Result<Summary> {
    let out = teleop_common::sim::run(scn).context("running the scenario")?;
    if let Some(dir) = keep {
        teleop_shell::rundir::write_run(dir, scn, &out)
            .with_context(|| format!("writing {}", dir.display()))?;
    }
    // As summary.json holds it (an undefined metric, NaN, is null there): the same
    // numbers as a `--distributed` point, which reads its summary.json, and as
    // `teleop sweep merge`, which reads sweep.json.
    let json = serde_json::to_string(&out.summary).context("encoding the summary")?;
    serde_json::from_str(&json).context("decoding the summary")
}

/// One point through the three processes: `teleop up ... --clock sim`, then the
/// summary it wrote.
pub(super) fn run_distributed(
    exe: &Path,
    scenario: Option<&Path>,
    sets: &[String],
    dir: &Path,
    transport: teleop_shell::transport::Transport,
) -> Result<Summary> {
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("up");
    if let Some(s) = scenario {
        cmd.arg("--scenario").arg(s);
    }
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    cmd.arg("--out").arg(dir).arg("--clock").arg("sim");
    cmd.args(["--transport", transport.name()]);
    cmd.stdin(std::process::Stdio::null());
    let out = cmd
        .output()
        .with_context(|| format!("starting {} up", exe.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().rev().take(12).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        bail!(
            "`teleop up --clock sim` failed ({}):\n{}",
            out.status,
            tail.join("\n")
        );
    }
    let path = dir.join(teleop_shell::rundir::SUMMARY_JSON);
    let bytes = std::fs::read(&path)
        .with_context(|| format!("`teleop up` succeeded but left no {}", path.display()))?;
    serde_json::from_slice(&bytes).with_context(|| format!("parsing {}", path.display()))
}
