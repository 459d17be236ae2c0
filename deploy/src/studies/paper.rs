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
    /// Also write every run directory (logs for `teleop report`) under DIR/<run id>.
    #[arg(long, value_name = "DIR")]
    pub runs: Option<PathBuf>,
    /// Write PNG only (the committed docs keep PNGs; SVGs are for papers and slides).
    #[arg(long)]
    pub no_svg: bool,
    /// Where the outage study goes instead (ACGT, AC, CAC, P+d through a delay step and an
    /// outage: figures and table.md).
    #[arg(long, value_name = "DIR")]
    pub outage_out: Option<PathBuf>,
    /// Where the baseline comparison goes instead (the six controllers and TDPA without
    /// its passivity controllers on both tasks at 0 and 0.5 s: figures and table.md).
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
        "outage study: 8 runs and 3 figures in {:.2} s → {}",
        t_out.elapsed().as_secs_f64(),
        outage_out.join("table.md").display()
    );
    let t_base = Instant::now();
    let baselines_out = a.study_dir(&a.baselines_out, "baselines");
    crate::studies::baselines::study(&baselines_out, jobs, formats)?;
    println!(
        "baselines: 28 runs and 4 figures in {:.2} s → {}",
        t_base.elapsed().as_secs_f64(),
        baselines_out.join("table.md").display()
    );
    println!("wall time {:.2} s", started.elapsed().as_secs_f64());
    Ok(())
}

type Get<'a> = dyn Fn(Group, &str) -> Result<&'a RunData> + 'a;

/// The paper's figures, paired as the paper pairs them.
fn paper_figures<'a>(get: &Get<'a>) -> Result<Vec<(String, Figure)>> {
    let fd = get(Group::FreeDelay, "acgt")?;
    let fd_ac = get(Group::FreeDelay, "ac")?;
    let cac0 = get(Group::FreeNoDelay, "cac")?;
    let cac5 = get(Group::FreeDelay, "cac")?;
    let c = get(Group::Contact, "acgt")?;
    let c_ac = get(Group::Contact, "ac")?;
    let cd = get(Group::ContactDelay, "acgt")?;
    let pair = |title: &str, a: Panel, b: Panel| Figure::row(Some(title.to_string()), vec![a, b]);
    let single = |p: Panel| Figure::single(p);
    let mut v: Vec<(&str, Figure)> = vec![
        (
            "fig01_joint_angles",
            single(figures::angles_panel(
                fd,
                "Fig. 1 — joint angles, ACGT, 0.5 s delay",
            )),
        ),
        (
            "fig02_joint_velocities",
            single(figures::velocities_panel(
                fd,
                "Fig. 2 — joint velocities, ACGT, 0.5 s delay",
            )),
        ),
        (
            "fig03_sync_error",
            pair(
                "Fig. 3 — synchronization errors, free motion, 0.5 s delay",
                figures::sync_error_panel(fd, "(a) ACGT"),
                figures::sync_error_panel(fd_ac, "(b) AC"),
            ),
        ),
        (
            "fig04_estimates",
            Figure {
                title: Some(
                    "Fig. 4 — estimates, free motion, 0.5 s delay: (a) ACGT, (b) AC".into(),
                ),
                cols: 2,
                panels: vec![
                    figures::estimates_panel(fd, Role::Master, "(a) ACGT — master"),
                    figures::estimates_panel(fd, Role::Slave, "(a) ACGT — slave"),
                    figures::estimates_panel(fd_ac, Role::Master, "(b) AC — master"),
                    figures::estimates_panel(fd_ac, Role::Slave, "(b) AC — slave"),
                ],
                size: (1400, 1140),
            },
        ),
        (
            "fig05_cac_sync_error",
            pair(
                "Fig. 5 — synchronization errors of CAC, free motion",
                figures::sync_error_panel(cac0, "(a) without delay"),
                figures::sync_error_panel(cac5, "(b) 0.5 s delay"),
            ),
        ),
        (
            "fig06_joint_angles_contact",
            single(figures::angles_panel(
                c,
                "Fig. 6 — joint angles, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig07_joint_velocities_contact",
            single(figures::velocities_panel(
                c,
                "Fig. 7 — joint velocities, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig08_sync_error_contact",
            single(figures::sync_error_panel(
                c,
                "Fig. 8 — synchronization errors, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig09_torques_contact",
            single(figures::torques_panel(
                c,
                Role::Slave,
                "Fig. 9 — slave control torques, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig10_estimates_contact",
            single(figures::estimates_panel(
                c,
                Role::Slave,
                "Fig. 10 — slave estimates, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig11_estimates_contact_ac",
            single(figures::estimates_panel(
                c_ac,
                Role::Slave,
                "Fig. 11 — slave estimates, wall contact, AC, no delay",
            )),
        ),
        (
            "fig12_poses_contact",
            pair(
                "Fig. 12 — poses during the wall-contact task, ACGT, no delay",
                figures::poses_panel(c, Role::Master, "master"),
                figures::poses_panel(c, Role::Slave, "slave"),
            ),
        ),
        (
            "fig13_contact_delay",
            pair(
                "Fig. 13 — wall contact with 0.5 s delay, ACGT",
                figures::angles_panel(cd, "(a) joint angles"),
                figures::velocities_panel(cd, "(b) joint velocities"),
            ),
        ),
        (
            "fig14_contact_force",
            pair(
                "Fig. 14 — contact force, ACGT",
                figures::force_panel(c, "(a) no delay"),
                figures::force_panel(cd, "(b) 0.5 s delay"),
            ),
        ),
    ];
    Ok(v.drain(..).map(|(s, f)| (s.to_string(), f)).collect())
}

/// What the paper says about each run (section 4), for the measured table.
fn paper_says(g: Group, kind: &str) -> &'static str {
    match (g, kind) {
        (Group::FreeDelay, "acgt") => {
            "≤ 2° from t ≈ 1.8 s, steady at 2.5 s; estimates converge within 2 s (Figs 3a, 4a)"
        }
        (Group::FreeDelay, "ac") => {
            "≈ 10° at 1.8 s, slow creep, steady at ≈ 3 s; estimates stay biased (Figs 3b, 4b)"
        }
        (Group::FreeDelay, "cac") => "unstable (Fig. 5b)",
        (Group::FreeNoDelay, "cac") => "stable, better transient than with delay (Fig. 5a)",
        (Group::Contact, "acgt") => {
            "contact from t = 2 s to 4 s; tracks along the wall; slave estimates stay accurate (Figs 6–10, 12)"
        }
        (Group::Contact, "ac") => "estimates converge to untrue values (Fig. 11)",
        (Group::ContactDelay, "acgt") => {
            "tracking errors converge; contact force larger than without delay (Figs 13, 14)"
        }
        _ => "— (not in the paper)",
    }
}

/// First and last time the slave felt the wall, s.
fn contact_interval(d: &RunData) -> Option<(f64, f64)> {
    let touching = |i: &usize| d.force[0][*i].hypot(d.force[1][*i]) > 0.0;
    let n = d.force[0].len().min(d.force[1].len()).min(d.slave.t.len());
    let first = (0..n).find(touching)?;
    let last = (0..n).rev().find(touching)?;
    Some((d.slave.t[first], d.slave.t[last]))
}

/// Parameter errors are fractions; "converged" and "biased" are judged at this bound.
const PARAM_TOL: f64 = 0.05;

fn secs(v: Option<f64>) -> String {
    v.map_or("never".into(), |x| format!("{x:.3}"))
}

fn pct(v: Option<f64>) -> String {
    v.map_or("—".into(), |x| format!("{:.2}", 100.0 * x))
}

fn verdict(b: Option<bool>) -> &'static str {
    match b {
        Some(true) => "yes",
        Some(false) => "**no**",
        None => "n/a",
    }
}

fn worse(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    Some(a?.max(b?))
}

fn table_md<'a>(done: &[Done], get: &Get<'a>) -> Result<String> {
    let mut md = String::new();
    let _ = writeln!(md, "# Paper section 4, reproduced\n");
    let _ = writeln!(
        md,
        "Generated by `teleop paper` from the embedded `deploy/scenarios/paper-*.toml` (`controller.kind` set per row). \
         Settle times: the earliest t after which max_j |q_m,j − q_s,j| stays within the band (\"never\": not within \
         the run). Parameter error: max_k |θ̂_k − θ_k| / min_k θ_k, master / slave. \"diverged\" marks a non-finite plant state.\n"
    );
    let _ = writeln!(md, "## Measured, per run\n");
    let _ = writeln!(
        md,
        "| run | settle(2°) [s] | settle(0.2°) [s] | error at 1.8 s [°] | param error at 2 s, m / s [%] | param error at end, m / s [%] | peak contact force [N] | the paper reports |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    for d in done {
        let m: &Metrics = &d.data.metrics;
        let mut id = format!(
            "{} — {}",
            d.case.group.describe(),
            d.case.kind.name().to_uppercase()
        );
        if let Some(t) = d.data.diverged_at {
            let _ = write!(id, " (diverged at {t:.2} s)");
        }
        let _ = writeln!(
            md,
            "| {id} | {} | {} | {} | {} / {} | {} / {} | {:.1} | {} |",
            secs(m.settle_2deg_s),
            secs(m.settle_0_2deg_s),
            m.sync_error_at_1_8s_deg
                .map_or("—".into(), |x| format!("{x:.2}")),
            pct(m.param_error_master_at_2s),
            pct(m.param_error_slave_at_2s),
            pct(m.param_error_master_end),
            pct(m.param_error_slave_end),
            m.peak_contact_force_n,
            paper_says(d.case.group, d.case.kind.name())
        );
    }

    // Claims with the criterion used to check each.
    let fd = &get(Group::FreeDelay, "acgt")?.metrics;
    let fd_ac = &get(Group::FreeDelay, "ac")?.metrics;
    let f0 = &get(Group::FreeNoDelay, "acgt")?.metrics;
    let cac0 = get(Group::FreeNoDelay, "cac")?;
    let cac5 = get(Group::FreeDelay, "cac")?;
    let c = get(Group::Contact, "acgt")?;
    let c_ac = &get(Group::Contact, "ac")?.metrics;
    let cd = get(Group::ContactDelay, "acgt")?;
    let tol = 100.0 * PARAM_TOL;
    let contact = contact_interval(c);
    let touched = |d: &RunData| d.metrics.peak_contact_force_n > 0.0;
    let unstable = |d: &RunData| d.diverged_at.is_some() || d.metrics.settle_0_2deg_s.is_none();
    let claims: Vec<(String, &str, String, String, Option<bool>)> = vec![
        (
            "ACGT errors within 2° from t ≈ 1.8 s".into(),
            "3a",
            "settle(2°) ≤ 1.8 s".into(),
            format!("{} s", secs(fd.settle_2deg_s)),
            Some(fd.settle_2deg_s.is_some_and(|t| t <= 1.8)),
        ),
        (
            "ACGT steady state at t = 2.5 s".into(),
            "3a",
            "settle(0.2°) ≤ 2.5 s".into(),
            format!("{} s", secs(fd.settle_0_2deg_s)),
            Some(fd.settle_0_2deg_s.is_some_and(|t| t <= 2.5)),
        ),
        (
            "AC errors about 10° at t = 1.8 s".into(),
            "3b",
            "5° ≤ error(1.8 s) ≤ 20°".into(),
            fd_ac
                .sync_error_at_1_8s_deg
                .map_or("—".into(), |x| format!("{x:.2}°")),
            fd_ac
                .sync_error_at_1_8s_deg
                .map(|e| (5.0..=20.0).contains(&e)),
        ),
        (
            "AC steady only at ≈ 3 s, after ACGT".into(),
            "3b",
            "settle(0.2°) of AC > that of ACGT".into(),
            format!(
                "AC {} s, ACGT {} s",
                secs(fd_ac.settle_0_2deg_s),
                secs(fd.settle_0_2deg_s)
            ),
            Some(match (fd_ac.settle_0_2deg_s, fd.settle_0_2deg_s) {
                (Some(a), Some(b)) => a > b,
                (None, Some(_)) => true,
                _ => false,
            }),
        ),
        (
            "ACGT estimates converge within 2 s".into(),
            "4a",
            format!("param error at 2 s ≤ {tol}% on both sides"),
            format!(
                "{}%",
                pct(worse(
                    fd.param_error_master_at_2s,
                    fd.param_error_slave_at_2s
                ))
            ),
            worse(fd.param_error_master_at_2s, fd.param_error_slave_at_2s).map(|e| e <= PARAM_TOL),
        ),
        (
            "AC estimates stay biased".into(),
            "4b",
            format!("param error at the end > {tol}% on a side"),
            format!(
                "{}%",
                pct(worse(
                    fd_ac.param_error_master_end,
                    fd_ac.param_error_slave_end
                ))
            ),
            worse(fd_ac.param_error_master_end, fd_ac.param_error_slave_end).map(|e| e > PARAM_TOL),
        ),
        (
            "CAC without delay: stable, transient better than ACGT".into(),
            "5a",
            "CAC settles to 0.2° and settle(2°) of CAC ≤ that of ACGT, both without delay".into(),
            format!(
                "CAC {} / {} s, ACGT {} s",
                secs(cac0.metrics.settle_2deg_s),
                secs(cac0.metrics.settle_0_2deg_s),
                secs(f0.settle_2deg_s)
            ),
            Some(
                !unstable(cac0)
                    && match (cac0.metrics.settle_2deg_s, f0.settle_2deg_s) {
                        (Some(a), Some(b)) => a <= b,
                        _ => false,
                    },
            ),
        ),
        (
            "CAC with 0.5 s delay is unstable".into(),
            "5b",
            "does not settle to 0.2° within the run, or diverges".into(),
            match cac5.diverged_at {
                Some(t) => format!("diverged at {t:.2} s"),
                None => format!(
                    "settle(0.2°): {}, final error {:.1}°",
                    cac5.metrics
                        .settle_0_2deg_s
                        .map_or("never".into(), |t| format!("{t:.3} s")),
                    cac5.metrics.sync_error_end_deg.unwrap_or(f64::NAN)
                ),
            },
            Some(unstable(cac5)),
        ),
        (
            "Contact from t = 2 s to t = 4 s".into(),
            "6–9",
            "first and last contact within ±0.5 s of 2 s and 4 s".into(),
            contact.map_or("no contact".into(), |(a, b)| {
                format!("{a:.2} s to {b:.2} s")
            }),
            contact.map(|(a, b)| (a - 2.0).abs() <= 0.5 && (b - 4.0).abs() <= 0.5),
        ),
        (
            "Slave estimates stay accurate during contact".into(),
            "10",
            format!("slave param error ≤ {tol}% at every contact step"),
            format!("max {}%", pct(c.metrics.param_error_slave_max_in_contact)),
            c.metrics
                .param_error_slave_max_in_contact
                .map(|e| e <= PARAM_TOL),
        ),
        (
            "AC estimates converge to untrue values (contact)".into(),
            "11",
            format!("AC slave param error at the end > {tol}%"),
            format!("{}%", pct(c_ac.param_error_slave_end)),
            c_ac.param_error_slave_end.map(|e| e > PARAM_TOL),
        ),
        (
            "With delay, tracking errors still converge (contact)".into(),
            "13",
            "back within 2° after the contact, and ≤ 0.2° at the end of the run".into(),
            format!(
                "settle(2°) {} s, final error {}",
                secs(cd.metrics.settle_2deg_s),
                cd.metrics
                    .sync_error_end_deg
                    .map_or("—".into(), |e| format!("{e:.3}°"))
            ),
            Some(
                cd.diverged_at.is_none()
                    && cd.metrics.settle_2deg_s.is_some()
                    && cd.metrics.sync_error_end_deg.is_some_and(|e| e <= 0.2),
            ),
        ),
        (
            "Delay makes the contact force larger".into(),
            "14",
            "peak force with delay > without".into(),
            format!(
                "{:.1} N vs {:.1} N",
                cd.metrics.peak_contact_force_n, c.metrics.peak_contact_force_n
            ),
            (touched(c) && touched(cd))
                .then_some(cd.metrics.peak_contact_force_n > c.metrics.peak_contact_force_n),
        ),
    ];
    let _ = writeln!(md, "\n## The paper's claims, checked\n");
    let _ = writeln!(
        md,
        "| claim | fig. | criterion used here | measured | holds |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    for (claim, fig, crit, measured, ok) in claims {
        let _ = writeln!(
            md,
            "| {claim} | {fig} | {crit} | {measured} | {} |",
            verdict(ok)
        );
    }
    Ok(md)
}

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
