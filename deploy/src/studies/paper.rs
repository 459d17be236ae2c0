//! `teleop paper`: every simulation of the paper's section 4, its figures and a table of
//! measured figures next to the paper's claims.
//!
//! Four scenario groups × three controllers (ACGT, AC, CAC), all in-process:
//! free motion with 0.5 s delay (Figs 1–4, 5b), free motion without delay (Fig. 5a),
//! wall contact without delay (Figs 6–12, 14a) and with 0.5 s delay (Figs 13, 14b).
//! The scenario files are embedded at build time, so the command reproduces the same
//! runs from any working directory; `teleop sim --scenario deploy/scenarios/...` runs
//! the same files from disk.

use crate::output::figures::{self, RunData};
use crate::output::plot::{Figure, Formats, Panel};
use crate::studies::jobs::{cores, par_map};
use crate::studies::shipped::{CONTACT, CONTACT_DELAY, FREE};
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use teleop_common::control::ControllerKind;
use teleop_common::metrics::Metrics;
use teleop_common::scenario::Scenario;
use teleop_common::who::Role;
mod plots;
mod table;
use plots::paper_figures;
use table::table_md;

/// `teleop paper [--out DIR] [--jobs N] [--runs DIR] [--no-svg] [--outage-out DIR]
/// [--baselines-out DIR]`
#[derive(clap::Args, Debug, Clone)]
pub struct PaperArgs {
    /// Where everything goes: the paper's figures and table.md in DIR, the outage study in
    /// DIR/outage, the baselines in DIR/baselines (default: docs/paper, docs/outage and
    /// docs/baselines, the committed docs).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Runs at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Also write every run directory (logs for `teleop report`) under `DIR/<run id>`.
    #[arg(long, value_name = "DIR")]
    pub runs: Option<PathBuf>,
    /// Write PNG only (the committed docs keep PNGs; SVGs are for papers and slides).
    #[arg(long)]
    pub no_svg: bool,
    /// Where the outage study goes instead (the eight controllers through a delay step and
    /// an outage: figures and table.md).
    #[arg(long, value_name = "DIR")]
    pub outage_out: Option<PathBuf>,
    /// Where the baseline comparison goes instead (the eight controllers and TDPA without
    /// its passivity controllers: free motion at 0 and 0.5 s, wall contact at 0, 0.5 and
    /// 2 s, the wall pressed twice at 2 s: figures and table.md).
    #[arg(long, value_name = "DIR")]
    pub baselines_out: Option<PathBuf>,
}

impl PaperArgs {
    /// Where the paper's figures and table go.
    fn paper_dir(&self) -> PathBuf {
        self.out.clone().unwrap_or_else(|| "docs/paper".into())
    }

    /// Where study `name` goes: its own option, else `--out`/`name`, else `docs/name`.
    fn study_dir(&self, own: &Option<PathBuf>, name: &str) -> PathBuf {
        own.clone().unwrap_or_else(|| match &self.out {
            Some(d) => d.join(name),
            None => Path::new("docs").join(name),
        })
    }
}

/// The paper's four simulation settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Group {
    /// Free motion, 0.5 s each way (Figs 1–4, 5b).
    FreeDelay,
    /// Free motion, no delay (Fig. 5a).
    FreeNoDelay,
    /// Wall contact, no delay (Figs 6–12, 14).
    Contact,
    /// Wall contact, 0.5 s each way (Figs 13, 14).
    ContactDelay,
}

impl Group {
    const ALL: [Self; 4] = [
        Self::FreeDelay,
        Self::FreeNoDelay,
        Self::Contact,
        Self::ContactDelay,
    ];

    fn id(self) -> &'static str {
        match self {
            Self::FreeDelay => "free-delay",
            Self::FreeNoDelay => "free-nodelay",
            Self::Contact => "contact",
            Self::ContactDelay => "contact-delay",
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Self::FreeDelay => "free motion, 0.5 s delay",
            Self::FreeNoDelay => "free motion, no delay",
            Self::Contact => "wall contact, no delay",
            Self::ContactDelay => "wall contact, 0.5 s delay",
        }
    }

    /// Embedded file text, its name, and the overrides on top of it.
    fn source(self) -> (&'static str, &'static str, &'static [&'static str]) {
        match self {
            Self::FreeDelay => (FREE, "paper-free", &[]),
            Self::FreeNoDelay => (
                FREE,
                "paper-free",
                &[
                    "channel.to_slave.delay_ms=0",
                    "channel.to_master.delay_ms=0",
                ],
            ),
            Self::Contact => (CONTACT, "paper-contact", &[]),
            Self::ContactDelay => (CONTACT_DELAY, "paper-contact-delay", &[]),
        }
    }
}

const KINDS: [ControllerKind; 3] = [
    ControllerKind::Acgt,
    ControllerKind::Ac,
    ControllerKind::Cac,
];

/// One simulation of the set.
#[derive(Debug, Clone)]
struct Case {
    group: Group,
    kind: ControllerKind,
}

impl Case {
    fn id(&self) -> String {
        format!("{}-{}", self.group.id(), self.kind.name())
    }

    fn scenario(&self) -> Result<Scenario> {
        let (text, name, extra) = self.group.source();
        let mut sets = vec![self.kind.set()];
        sets.extend(extra.iter().map(|s| s.to_string()));
        // Relative paths (delay traces) resolve against the source tree's scenarios/.
        let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        Scenario::from_toml(text, &sets, name, Some(base))
            .with_context(|| format!("embedded scenario {name}.toml with {sets:?}"))
    }
}

/// A finished case.
#[derive(Debug)]
struct Done {
    case: Case,
    data: RunData,
    seconds: f64,
}

/// Runs the twelve simulations, draws the figures and writes table.md.
pub fn run(a: PaperArgs) -> Result<()> {
    let started = Instant::now();
    let cases: Vec<Case> = Group::ALL
        .iter()
        .flat_map(|&group| KINDS.iter().map(move |&kind| Case { group, kind }))
        .collect();
    // Parse all twelve first: a broken scenario file fails before any simulation runs.
    let scenarios: Vec<Scenario> = cases.iter().map(Case::scenario).collect::<Result<_>>()?;
    let jobs = a.jobs.unwrap_or_else(cores).max(1);
    let work: Vec<(&Case, &Scenario)> = cases.iter().zip(&scenarios).collect();
    let done: Vec<Result<Done>> = par_map(
        &work,
        jobs,
        |(case, scn)| {
            let t0 = Instant::now();
            let id = case.id();
            let out = teleop_common::sim::run(scn).with_context(|| format!("running {id}"))?;
            if let Some(dir) = &a.runs {
                let d = dir.join(&id);
                teleop_shell::rundir::write_run(&d, scn, &out)
                    .with_context(|| format!("writing {}", d.display()))?;
            }
            let name = format!(
                "{} ({})",
                case.group.describe(),
                case.kind.name().to_uppercase()
            );
            let data = RunData::from_output(name, scn, &out)?;
            Ok(Done {
                case: (*case).clone(),
                data,
                seconds: t0.elapsed().as_secs_f64(),
            })
        },
        || {},
    );
    let done: Vec<Done> = done.into_iter().collect::<Result<_>>()?;
    let sim_s = started.elapsed().as_secs_f64();
    let cpu_s: f64 = done.iter().map(|d| d.seconds).sum();

    let get = |g: Group, k: &str| {
        done.iter()
            .find(|d| d.case.group == g && d.case.kind.name() == k)
            .map(|d| &d.data)
            .with_context(|| format!("run {}-{k} missing", g.id()))
    };
    let figs = paper_figures(&get)?;
    let out = a.paper_dir();
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let formats = Formats {
        png: true,
        svg: !a.no_svg,
    };
    let t_fig = Instant::now();
    let saved: Vec<Result<Vec<PathBuf>>> = par_map(
        &figs,
        jobs,
        |(stem, fig)| fig.save(&out.join(stem), formats),
        || {},
    );
    let mut files = 0;
    for s in saved {
        files += s?.len();
    }
    let fig_s = t_fig.elapsed().as_secs_f64();

    let table = table_md(&done, &get)?;
    let table_path = out.join("table.md");
    std::fs::write(&table_path, &table)
        .with_context(|| format!("writing {}", table_path.display()))?;
    for d in &done {
        println!("{:>22}: {}", d.case.id(), figures::summary_line(&d.data));
    }
    println!(
        "{} runs ({cpu_s:.2} s of simulation on {jobs} threads, {sim_s:.2} s wall), {} figures ({files} files, {fig_s:.2} s), table → {}",
        done.len(),
        figs.len(),
        table_path.display()
    );
    let t_out = Instant::now();
    let outage_out = a.study_dir(&a.outage_out, "outage");
    crate::studies::outage::study(&outage_out, jobs, formats)?;
    println!(
        "outage study: 16 runs and 3 figures in {:.2} s → {}",
        t_out.elapsed().as_secs_f64(),
        outage_out.join("table.md").display()
    );
    let t_base = Instant::now();
    let baselines_out = a.study_dir(&a.baselines_out, "baselines");
    crate::studies::baselines::study(&baselines_out, jobs, formats)?;
    println!(
        "baselines: 54 runs and 6 figures in {:.2} s → {}",
        t_base.elapsed().as_secs_f64(),
        baselines_out.join("table.md").display()
    );
    println!("wall time {:.2} s", started.elapsed().as_secs_f64());
    Ok(())
}

type Get<'a> = dyn Fn(Group, &str) -> Result<&'a RunData> + 'a;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_paper_case_loads_with_its_overrides() {
        for group in Group::ALL {
            for kind in KINDS {
                let s = Case { group, kind }
                    .scenario()
                    .expect("embedded scenario loads");
                assert_eq!(s.controller.kind, kind);
                let delays = (s.channel.to_slave.delay_ms, s.channel.to_master.delay_ms);
                match group {
                    Group::FreeNoDelay | Group::Contact => assert_eq!(delays, (0.0, 0.0)),
                    Group::FreeDelay | Group::ContactDelay => assert_eq!(delays, (500.0, 500.0)),
                }
                let contact = matches!(group, Group::Contact | Group::ContactDelay);
                assert_eq!(s.slave.wall.enabled, contact, "{group:?}");
            }
        }
    }
}
