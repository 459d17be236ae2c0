//! `teleop collect --out DIR SRC...`: one run directory from the per-process outputs of a
//! run started by hand (one directory per host, copied back by whatever the user uses),
//! with the `summary.json`, `scenario.toml` and console summary `teleop up` writes, by
//! the same code ([`teleop_shell::combine::combine`], [`crate::commands::up::print_summary`]).
//!
//! Each of `master.csv`, `master.json`, `slave.csv`, `slave.json` and `channel.json` must
//! be in exactly one SRC (or in several with the same bytes); `view.json` is taken along
//! when there is one. The three reports must be of one run: the same run id, clock,
//! scenario fingerprint (that of `--scenario`/`--set`, which must be the run's) and epoch.

use crate::commands::args::ScenarioArgs;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use teleop_shell::report::{fingerprint_hex, EmulatorReport, SideReport};
use teleop_shell::rundir::{
    Staging, CHANNEL_JSON, MASTER_CSV, MASTER_JSON, SLAVE_CSV, SLAVE_JSON, VIEW_JSON,
};

/// `teleop collect [--scenario FILE] [--set K=V]... --out DIR SRC...`
#[derive(clap::Args, Debug, Clone)]
pub struct CollectArgs {
    /// The run's scenario and overrides, as given to the three processes (checked against
    /// the fingerprint in their reports).
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// The run directory to write (created; a previous run's files in it are replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// The processes' output directories (their `--out`), in any order.
    #[arg(required = true, value_name = "SRC")]
    pub src: Vec<PathBuf>,
    /// No console summary.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The files a run's processes write.
const PROCESS_FILES: [&str; 5] = [MASTER_CSV, MASTER_JSON, SLAVE_CSV, SLAVE_JSON, CHANNEL_JSON];

pub fn run(a: CollectArgs) -> Result<()> {
    let summary = collect(&a)?;
    if !a.quiet {
        crate::commands::up::print_summary(&summary, &a.out);
    }
    Ok(())
}

/// Finds `name` in the sources: exactly one copy (or identical copies).
fn find(name: &str, src: &[PathBuf]) -> Result<Option<PathBuf>> {
    let mut found: Option<(PathBuf, Vec<u8>)> = None;
    for d in src {
        let p = d.join(name);
        let bytes = match std::fs::read(&p) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(e).with_context(|| format!("reading {}", p.display())),
        };
        match &found {
            None => found = Some((p, bytes)),
            Some((_, b)) if *b == bytes => {}
            Some((first, _)) => bail!(
                "{name} is in {} and in {} with different contents: give each process's output once",
                first.display(),
                p.display()
            ),
        }
    }
    Ok(found.map(|(p, _)| p))
}

fn read<T: serde::de::DeserializeOwned>(p: &Path) -> Result<T> {
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a teleop report", p.display()))
}

/// Checks that the three reports are of one run, the one `fingerprint` describes.
pub fn check_one_run(
    fingerprint: &str,
    master: &SideReport,
    slave: &SideReport,
    emulator: &EmulatorReport,
) -> Result<()> {
    let reports = [
        (
            MASTER_JSON,
            &master.run_id,
            master.clock,
            &master.fingerprint,
            master.epoch_unix_ns,
        ),
        (
            SLAVE_JSON,
            &slave.run_id,
            slave.clock,
            &slave.fingerprint,
            slave.epoch_unix_ns,
        ),
        (
            CHANNEL_JSON,
            &emulator.run_id,
            emulator.clock,
            &emulator.fingerprint,
            emulator.epoch_unix_ns,
        ),
    ];
    for (name, run_id, clock, fp, epoch) in reports {
        if fp.is_empty() {
            bail!("{name} holds no scenario fingerprint: it was written by an older teleop");
        }
        if *run_id != emulator.run_id {
            bail!(
                "{name} is of run {run_id:?}, {CHANNEL_JSON} of run {:?}: these are not one run's files",
                emulator.run_id
            );
        }
        if clock != emulator.clock {
            bail!(
                "{name} ran clock {clock:?}, {CHANNEL_JSON} {:?}",
                emulator.clock
            );
        }
        if fp != fingerprint {
            bail!(
                "{name} ran scenario fingerprint {fp}, --scenario/--set here give {fingerprint}: give collect the run's scenario and overrides"
            );
        }
        // A side that never started reports epoch 0; one that did, the emulator's epoch.
        if epoch != emulator.epoch_unix_ns && epoch != 0 {
            bail!(
                "{name} started at epoch {epoch} ns, {CHANNEL_JSON} at {} ns: these are files of two runs with the same run id",
                emulator.epoch_unix_ns
            );
        }
    }
    Ok(())
}

/// Builds the run directory; returns the summary written.
pub fn collect(a: &CollectArgs) -> Result<teleop_shell::report::RunSummary> {
    let scn = a.scn.load()?;
    for d in &a.src {
        if !d.is_dir() {
            bail!("{} is not a directory", d.display());
        }
    }
    let mut files = Vec::new();
    let mut missing = Vec::new();
    for name in PROCESS_FILES {
        match find(name, &a.src)? {
            Some(p) => files.push((name, p)),
            None => missing.push(name),
        }
    }
    if !missing.is_empty() {
        let looked: Vec<String> = a.src.iter().map(|d| d.display().to_string()).collect();
        bail!(
            "{} not found in {}: copy every process's --out back (the emulator writes {CHANNEL_JSON}, each side its .csv and .json)",
            missing.join(", "),
            looked.join(", ")
        );
    }
    let path = |n: &str| {
        files
            .iter()
            .find(|(f, _)| *f == n)
            .map(|(_, p)| p.clone())
            .context("a file found above")
    };
    let master: SideReport = read(&path(MASTER_JSON)?)?;
    let slave: SideReport = read(&path(SLAVE_JSON)?)?;
    let emulator: EmulatorReport = read(&path(CHANNEL_JSON)?)?;
    check_one_run(&fingerprint_hex(&scn), &master, &slave, &emulator)?;
    if let Some(v) = find(VIEW_JSON, &a.src)? {
        files.push((VIEW_JSON, v));
    }
    let staging =
        Staging::new(&a.out).with_context(|| format!("staging in {}", a.out.display()))?;
    for (name, p) in &files {
        std::fs::copy(p, staging.path(name))
            .with_context(|| format!("copying {} into {}", p.display(), a.out.display()))?;
    }
    let summary = teleop_shell::combine::combine(staging.dir(), &scn)
        .with_context(|| format!("combining the outputs in {}", staging.dir().display()))?;
    staging
        .commit()
        .context("moving the run's files into place")?;
    Ok(summary)
}
