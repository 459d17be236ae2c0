//! `teleop up --external ROLE`: everything but that side, which a foreign process plays
//! (docs/external.md). The run's join file (`OUT/external.json`) tells it where to
//! connect, with which credentials and scenario, and where to write its log and report;
//! after the run the side's report is waited for, or, when it wrote none (it died), made
//! from its log so the run still has its summary, marked incomplete.

use super::*;
use serde::Serialize;
use teleop_common::scenario::Scenario;
use teleop_common::who::Role;
use teleop_shell::report::{EmulatorReport, EMULATOR_JSON};
use teleop_shell::rundir::{csv_name, json_name};

/// The join file's name in `--out`.
pub const JOIN_FILE: &str = "external.json";

/// How long after the others ended the foreign side's report is waited for.
const REPORT_WAIT: Duration = Duration::from_secs(10);

/// `OUT/external.json`: what a foreign side needs to join the run.
#[derive(Debug, Serialize)]
struct Join<'a> {
    role: &'a str,
    run_id: &'a str,
    clock: &'a str,
    /// The side's Zenoh configuration (credentials and endpoint); `null` with --insecure.
    zenoh_config: Option<PathBuf>,
    /// The emulator's endpoint (in the configuration too).
    connect: &'a str,
    /// The run's scenario, normalised: its bytes are the fingerprint's.
    scenario: PathBuf,
    /// Where the side writes `<role>.csv` and `<role>.json`.
    out: PathBuf,
    fingerprint: String,
    dt_s: f64,
    steps: u64,
    joints: usize,
    layout: u16,
    /// The header of `<role>.csv`.
    columns: Vec<String>,
}

/// Parses `--external`.
pub(super) fn role(a: &UpArgs) -> Option<Role> {
    match a.external.as_deref() {
        Some("master") => Some(Role::Master),
        Some("slave") => Some(Role::Slave),
        _ => None,
    }
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("resolving {}", p.display()))
}

/// Writes the scenario into the staging directory and the join file into `out`; returns
/// the join file's path.
#[allow(clippy::too_many_arguments)]
pub(super) fn write_join(
    scn: &Scenario,
    role: Role,
    run_id: &str,
    clock: &str,
    kit_dir: Option<&Path>,
    endpoint: &str,
    staging: &Path,
    out: &Path,
) -> Result<PathBuf> {
    let toml = scn.to_toml();
    let scenario = staging.join(teleop_shell::rundir::SCENARIO_TOML);
    teleop_shell::rundir::write_atomic(&scenario, toml.as_bytes())
        .with_context(|| format!("writing {}", scenario.display()))?;
    let arm = scn.arm()?;
    let join = Join {
        role: role.as_str(),
        run_id,
        clock,
        zenoh_config: kit_dir
            .map(|d| absolute(&d.join(config_file(Identity::from(Participant::from(role))))))
            .transpose()?,
        connect: endpoint,
        scenario: absolute(&scenario)?,
        out: absolute(staging)?,
        fingerprint: teleop_shell::report::fingerprint_hex(scn),
        dt_s: scn.dt_s,
        steps: scn.steps(),
        joints: arm.joints(),
        layout: scn.controller.kind.layout().to_u16(),
        columns: arm.log_layout(scn.has_model_columns()).names(),
    };
    let path = out.join(JOIN_FILE);
    let json = serde_json::to_vec_pretty(&join)?;
    teleop_shell::rundir::write_atomic(&path, &json)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// Prints how to join.
pub(super) fn print_join(role: Role, join: &Path, a: &UpArgs) {
    let name = role.as_str();
    println!(
        "up: the {name} is external: start it now (the emulator waits {} s for it, --start-timeout-s)",
        a.start_timeout_s
    );
    println!("up:   join file {}", join.display());
    if role == Role::Master {
        println!(
            "up:   e.g. python3 deploy/clients/python/examples/replay_master.py --join {} --csv RUN/master.csv",
            join.display()
        );
    }
    println!("up:   the protocol and the Python client library: docs/external.md");
}

/// After the run: waits for the foreign side's report in `staging`; when it wrote none,
/// writes one made from its log (every row it has, `ended_early` saying so), if there is a
/// log. Returns whether the report is the side's own.
pub(super) fn await_report(
    staging: &Path,
    role: Role,
    scn: &Scenario,
    others_failed: bool,
) -> Result<bool> {
    let path = staging.join(json_name(role));
    let emulator = || {
        serde_json::from_slice::<EmulatorReport>(
            &std::fs::read(staging.join(EMULATOR_JSON)).unwrap_or_default(),
        )
        .ok()
    };
    // A side the emulator saw leave for good has nothing more to write.
    let gone = emulator().is_some_and(|e| {
        e.lost
            .iter()
            .any(|d| d.who == Participant::from(role) && d.back_at_s.is_none())
    });
    let wait = if others_failed || gone {
        Duration::from_secs(1)
    } else {
        REPORT_WAIT
    };
    let until = Instant::now() + wait;
    while Instant::now() < until {
        if path.is_file() {
            return Ok(true);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let csv = staging.join(csv_name(role));
    let Ok(text) = std::fs::read(&csv) else {
        return Ok(false);
    };
    let Some(emulator) = emulator() else {
        return Ok(false);
    };
    // Whole rows only: a killed writer may leave half a line.
    let lines = text.split(|&b| b == b'\n').count().saturating_sub(2) as u64;
    let report = SideReport {
        role,
        clock: emulator.clock,
        run_id: emulator.run_id.clone(),
        epoch_unix_ns: emulator.epoch_unix_ns,
        steps: lines,
        steps_planned: scn.steps(),
        interrupted: false,
        diverged_at_s: None,
        rx: Default::default(),
        link: LinkStats::default(),
        loop_stats: None,
        safe: None,
        e2e_delay_ms: None,
        e2e_segments: Vec::new(),
        wall_s: 0.0,
        ended_early: Some(format!(
            "(external) wrote no report within {wait:?} of the run's end: its log has {lines} rows"
        )),
        lost: Vec::new(),
        log_rows_lost: 0,
        lockstep_time: None,
        clock_offset: None,
        fingerprint: teleop_shell::report::fingerprint_hex(scn),
        external: true,
        timing: None,
    };
    teleop_shell::report::write_json(&path, &report)?;
    Ok(false)
}
