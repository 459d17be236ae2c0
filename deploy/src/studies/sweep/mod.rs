//! `teleop sweep`: the cartesian product of scenario overrides, run in parallel.
//!
//! Each `--grid KEY=V1,V2,...` is one axis; every point of the product is the scenario
//! with `--set` overrides and then one `KEY=Vi` per axis. Points run in-process
//! ([`teleop_common::sim::run`]) on `--jobs` threads, or with `--distributed` through
//! the three processes (`teleop up --clock sim`, one subprocess per point). Output:
//! `results.csv` (one row per point), `results.md` (pivot tables of one metric and all
//! points) and heat maps of that metric for every pair of axes.
//!
//! Two conveniences make "delay × loss" a two-axis sweep: a `channel.` key without a
//! direction (`channel.delay_ms`, `channel.rate_hz`, `channel.jitter.ms`, ...) sets both
//! `channel.to_slave.*` and `channel.to_master.*`, and `channel.loss_p=P` sets Bernoulli
//! loss with probability P in both directions. They work in `--set` too.

use crate::commands::args::ScenarioArgs;
use crate::output::plot::{Cell, Figure, Formats, HeatPanel, Panel};
use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::studies::jobs::{cores, par_map};

mod grid;
mod output;
mod runner;
pub use grid::{parse_axis, Axis};
use grid::{product, Point};
use output::{heat_maps, results_csv, results_md};
use runner::{run_distributed, run_in_process};
use std::time::Instant;
use teleop_common::scenario::Scenario;
use teleop_common::summary::Summary;

/// `teleop sweep --scenario FILE --grid KEY=V1,V2,... [--grid ...] [--jobs N] [--out DIR]
/// [--shard K/N]`, or `teleop sweep merge --out DIR SHARD_DIR...`
#[derive(clap::Args, Debug, Clone)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// `merge`: join the shards of a sweep.
    #[command(subcommand)]
    pub cmd: Option<SweepCmd>,
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// One axis: KEY=V1,V2,... (values parsed like --set). Repeat for more axes; every
    /// combination runs. `channel.KEY` without a direction sets both directions, and
    /// `channel.loss_p=P` is Bernoulli loss P both ways.
    #[arg(long = "grid", value_name = "KEY=V1,V2,...", required = true)]
    pub grid: Vec<String>,
    /// Points run at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output directory for results.csv, results.md and the heat maps.
    #[arg(long, default_value = "runs/sweep")]
    pub out: PathBuf,
    /// Run each point through master, slave and channel emulator
    /// (`teleop up --clock sim --out OUT/points/N`) instead of in-process.
    #[arg(long)]
    pub distributed: bool,
    /// `--distributed`: the Zenoh transport of every point's run (`teleop up
    /// --transport`); `lowlatency` makes the one-round-trip-per-tick points faster. The
    /// results are the same either way.
    #[arg(long, value_enum, default_value_t = teleop_shell::transport::Transport::Stock, requires = "distributed")]
    pub transport: teleop_shell::transport::Transport,
    /// Keep every point's run directory (logs, summary) under OUT/points/ (in-process
    /// runs otherwise keep only their metrics: 80 points of logs are half a gigabyte).
    #[arg(long)]
    pub keep_logs: bool,
    /// The metric of the heat maps and pivot tables.
    #[arg(long, value_enum, default_value_t = Metric::Settle02)]
    pub metric: Metric,
    /// Run only the K-th of N slices of the grid (points whose index is K−1 modulo N),
    /// for an array job of a cluster scheduler; `teleop sweep merge` joins the slices.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
}

/// What `teleop sweep` does besides a sweep.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum SweepCmd {
    /// Join the output directories of `teleop sweep --shard K/N` runs of one grid into one
    /// result: results.csv, results.md and the heat maps, as an unsharded sweep writes them.
    Merge(MergeArgs),
}

/// `teleop sweep merge`
#[derive(clap::Args, Debug, Clone)]
pub struct MergeArgs {
    /// Output directory of the joined result.
    #[arg(long, default_value = "runs/sweep")]
    pub out: PathBuf,
    /// The metric of the heat maps and pivot tables (default: the shards').
    #[arg(long, value_enum)]
    pub metric: Option<Metric>,
    /// The shards' output directories (each holds the `sweep.json` its run wrote).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
}

/// One slice of a grid: the points whose index is `k − 1` modulo `n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// 1-based slice number.
    pub k: usize,
    /// Number of slices.
    pub n: usize,
}

impl Shard {
    fn holds(self, index: usize) -> bool {
        index % self.n == self.k - 1
    }
}

fn parse_shard(s: &str) -> std::result::Result<Shard, String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("{s:?}: expected K/N, e.g. 3/8"))?;
    let (k, n): (usize, usize) = (
        k.trim().parse().map_err(|e| format!("{s:?}: K: {e}"))?,
        n.trim().parse().map_err(|e| format!("{s:?}: N: {e}"))?,
    );
    if n == 0 || k == 0 || k > n {
        return Err(format!("{s:?}: expected 1 <= K <= N"));
    }
    Ok(Shard { k, n })
}

/// What the heat maps and pivot tables show.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// settle(0.2°), s.
    #[value(name = "settle-0.2")]
    Settle02,
    /// settle(2°), s.
    #[value(name = "settle-2")]
    Settle2,
    /// Sync error at t = 1.8 s, degrees.
    #[value(name = "error-1.8")]
    Error18,
    /// Parameter error at the end, the worse side, percent.
    #[value(name = "param-end")]
    ParamEnd,
    /// Largest sync error of the run, degrees.
    #[value(name = "sync-max")]
    SyncMax,
    /// Peak contact force on the slave, N.
    #[value(name = "peak-force")]
    PeakForce,
    /// RMS of the delay-compensated tracking error q_m(t − T) − q_s(t), degrees.
    #[value(name = "tracking-rms")]
    TrackingRms,
    /// The tracking error at the end (position drift), degrees.
    #[value(name = "drift-end")]
    DriftEnd,
    /// RMS force tracking error in contact, N.
    #[value(name = "force-rms")]
    ForceRms,
    /// Energy the channel generated (both ports; positive: active), J.
    #[value(name = "channel-energy")]
    ChannelEnergy,
    /// Energy the passivity controllers dissipated (TDPA), J.
    #[value(name = "pc-dissipated")]
    PcDissipated,
}

impl Metric {
    fn title(self) -> &'static str {
        match self {
            Self::Settle02 => "settle(0.2°)",
            Self::Settle2 => "settle(2°)",
            Self::Error18 => "sync error at 1.8 s",
            Self::ParamEnd => "parameter error at the end (worse side)",
            Self::SyncMax => "largest sync error",
            Self::PeakForce => "peak contact force",
            Self::TrackingRms => "tracking error q_m(t − T) − q_s(t), RMS",
            Self::DriftEnd => "position drift at the end",
            Self::ForceRms => "force tracking error in contact, RMS",
            Self::ChannelEnergy => "energy the channel generated",
            Self::PcDissipated => "energy the passivity controllers dissipated",
        }
    }

    fn unit(self) -> &'static str {
        match self {
            Self::Settle02 | Self::Settle2 => "s",
            Self::Error18 => "°",
            Self::ParamEnd => "%",
            Self::SyncMax => "°",
            Self::PeakForce | Self::ForceRms => "N",
            Self::TrackingRms | Self::DriftEnd => "°",
            Self::ChannelEnergy | Self::PcDissipated => "J",
        }
    }

    fn slug(self) -> &'static str {
        match self {
            Self::Settle02 => "settle-0.2",
            Self::Settle2 => "settle-2",
            Self::Error18 => "error-1.8",
            Self::ParamEnd => "param-end",
            Self::SyncMax => "sync-max",
            Self::PeakForce => "peak-force",
            Self::TrackingRms => "tracking-rms",
            Self::DriftEnd => "drift-end",
            Self::ForceRms => "force-rms",
            Self::ChannelEnergy => "channel-energy",
            Self::PcDissipated => "pc-dissipated",
        }
    }

    /// The metric of one point: a number, or why there is none.
    fn cell(self, o: &std::result::Result<Outcome, String>) -> Cell {
        let s = match o {
            Ok(o) => &o.summary,
            Err(_) => return Cell::Missing("ERR".into()),
        };
        if diverged(s) {
            return Cell::Missing("DIV".into());
        }
        let m = &s.metrics;
        let v = match self {
            Self::Settle02 => m.settle_0_2deg_s,
            Self::Settle2 => m.settle_2deg_s,
            Self::Error18 => m.sync_error_at_1_8s_deg,
            Self::ParamEnd => match (m.param_error_master_end, m.param_error_slave_end) {
                (Some(a), Some(b)) => Some(100.0 * a.max(b)),
                _ => None,
            },
            Self::SyncMax => Some(m.sync_error_max_deg),
            Self::PeakForce => Some(m.peak_contact_force_n),
            Self::TrackingRms => m.tracking_rms_deg,
            Self::DriftEnd => m.drift_end_deg,
            Self::ForceRms => m.force_tracking_rms_n,
            Self::ChannelEnergy => m.channel_energy_j,
            Self::PcDissipated => m.pc_dissipated_j,
        };
        match v {
            Some(v) => Cell::Value(v),
            None if matches!(self, Self::Settle02 | Self::Settle2) => Cell::Missing("DNS".into()),
            None => Cell::Missing("n/a".into()),
        }
    }
}

/// A plant state went non-finite, or the run ended with a non-finite sync error.
fn diverged(s: &Summary) -> bool {
    s.diverged_at_s.is_some() || !s.metrics.sync_error_end_deg.is_some_and(f64::is_finite)
}

/// What a finished point reports.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct Outcome {
    summary: Summary,
    /// Wall time of the point, s.
    seconds: f64,
}

/// Runs the sweep and writes its results (or joins shards: `merge`).
pub fn run(a: SweepArgs) -> Result<()> {
    if let Some(SweepCmd::Merge(m)) = &a.cmd {
        return merge(m);
    }
    let axes: Vec<Axis> = a
        .grid
        .iter()
        .map(|g| parse_axis(g))
        .collect::<Result<_>>()?;
    for (i, ax) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.key == ax.key) {
            bail!("--grid {}: the key is swept twice", ax.key);
        }
    }
    let points = product(&axes, &a.scn.sets);
    if points.len() > 100_000 {
        bail!(
            "the grid has {} points; split it into smaller sweeps",
            points.len()
        );
    }
    // Load every point before running any, so a bad key or value fails in a second,
    // naming the point, instead of after an hour of runs.
    let label = |p: &Point| {
        axes.iter()
            .zip(&p.coords)
            .map(|(ax, &c)| format!("{}={}", ax.key, ax.values[c]))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let scenarios: Vec<Scenario> = points
        .iter()
        .map(|p| {
            Scenario::load(a.scn.scenario.as_deref(), &p.sets)
                .with_context(|| format!("sweep point {} ({})", p.index, label(p)))
        })
        .collect::<Result<_>>()?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let jobs = a.jobs.unwrap_or_else(cores).max(1);
    let bar = indicatif::ProgressBar::new(points.len() as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} points, ETA {eta}",
    ) {
        bar.set_style(style);
    }
    let exe = if a.distributed {
        Some(std::env::current_exe().context("locating the teleop binary for --distributed")?)
    } else {
        None
    };
    let started = Instant::now();
    let work: Vec<(&Point, &Scenario)> = points
        .iter()
        .zip(&scenarios)
        .filter(|(p, _)| a.shard.is_none_or(|s| s.holds(p.index)))
        .collect();
    bar.set_length(work.len() as u64);
    let outcomes: Vec<std::result::Result<Outcome, String>> = par_map(
        &work,
        jobs,
        |(p, scn)| {
            let dir = a.out.join("points").join(format!("{:04}", p.index));
            let t0 = Instant::now();
            let summary = match &exe {
                Some(exe) => {
                    run_distributed(exe, a.scn.scenario.as_deref(), &p.sets, &dir, a.transport)
                }
                None => run_in_process(scn, a.keep_logs.then_some(dir.as_path())),
            };
            summary
                .map(|summary| Outcome {
                    summary,
                    seconds: t0.elapsed().as_secs_f64(),
                })
                .map_err(|e| format!("point {} ({}): {e:#}", p.index, label(p)))
        },
        || bar.inc(1),
    );
    bar.finish();
    if !bar.is_hidden() {
        // indicatif leaves the cursor at the end of the finished bar.
        eprintln!();
    }
    let wall = started.elapsed().as_secs_f64();
    let ran: Vec<&Point> = work.iter().map(|(p, _)| *p).collect();
    let record = Record {
        format: RECORD_FORMAT,
        scenario: a.scn.scenario.clone(),
        sets: a.scn.sets.clone(),
        grid: a.grid.clone(),
        metric: a.metric.slug().to_string(),
        distributed: a.distributed,
        dirs: a.keep_logs || a.distributed,
        points: points.len(),
        shard: a.shard,
        jobs,
        wall_s: wall,
        outcomes: ran
            .iter()
            .map(|p| p.index)
            .zip(outcomes.iter().cloned())
            .collect(),
    };
    let json = serde_json::to_string(&record).context("encoding sweep.json")?;
    std::fs::write(a.out.join(SWEEP_JSON), json).context("writing sweep.json")?;
    write_results(&a, &axes, &ran, &outcomes, jobs, wall, None)
}

/// What a sweep (or one shard of it) ran, written to `sweep.json`: the grid as given and
/// every point's summary, so `teleop sweep merge` can join shards through the same output
/// code.
#[derive(serde::Serialize, serde::Deserialize)]
struct Record {
    format: u32,
    scenario: Option<PathBuf>,
    sets: Vec<String>,
    grid: Vec<String>,
    metric: String,
    distributed: bool,
    /// Point directories were written under `points/`.
    dirs: bool,
    /// Points in the whole grid.
    points: usize,
    shard: Option<Shard>,
    jobs: usize,
    wall_s: f64,
    /// (point index, its outcome or error), the points this run ran.
    outcomes: Vec<(usize, std::result::Result<Outcome, String>)>,
}

const SWEEP_JSON: &str = "sweep.json";
const RECORD_FORMAT: u32 = 1;

/// Writes results.csv, results.md and (for a whole grid) the heat maps of `ran` points;
/// `merged`: the shards' wall times, for the markdown.
fn write_results(
    a: &SweepArgs,
    axes: &[Axis],
    ran: &[&Point],
    outcomes: &[std::result::Result<Outcome, String>],
    jobs: usize,
    wall: f64,
    merged: Option<&[f64]>,
) -> Result<()> {
    let rows: Vec<(&Point, &std::result::Result<Outcome, String>)> =
        ran.iter().copied().zip(outcomes).collect();
    let csv = results_csv(axes, &rows, a.keep_logs || a.distributed);
    std::fs::write(a.out.join("results.csv"), csv).context("writing results.csv")?;
    // A slice of the grid has holes: its maps come from `teleop sweep merge`.
    let heat = match a.shard {
        Some(_) => output::HeatOutput {
            figures: Vec::new(),
            tables: Vec::new(),
        },
        None => heat_maps(axes, &rows, a.metric),
    };
    let mut maps = 0;
    for (stem, fig) in &heat.figures {
        maps += fig.save(&a.out.join(stem), Formats::BOTH)?.len();
    }
    let md = results_md(a, axes, &rows, &heat.tables, jobs, wall, merged);
    std::fs::write(a.out.join("results.md"), md).context("writing results.md")?;

    let failed: Vec<&String> = outcomes.iter().filter_map(|o| o.as_ref().err()).collect();
    let mode = if a.distributed {
        "distributed"
    } else {
        "in-process"
    };
    let what = match (a.shard, merged) {
        (Some(s), _) => format!("shard {}/{} of the grid: ", s.k, s.n),
        (None, Some(w)) => format!("merged from {} shards: ", w.len()),
        (None, None) => String::new(),
    };
    println!(
        "{what}{} points ({mode}, {jobs} jobs) in {wall:.2} s; {} failed → {}/results.csv, results.md, {maps} heat-map files",
        ran.len(),
        failed.len(),
        a.out.display()
    );
    if let Some(first) = failed.first() {
        bail!(
            "{} of {} sweep points failed; the first: {first}",
            failed.len(),
            ran.len()
        );
    }
    Ok(())
}

/// `teleop sweep merge`: reads every shard's `sweep.json`, checks they are slices of one
/// grid that together hold each point exactly once, and writes the joined result.
fn merge(m: &MergeArgs) -> Result<()> {
    let mut records = Vec::new();
    for d in &m.dirs {
        let path = d.join(SWEEP_JSON);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "reading {} (written by teleop sweep --shard K/N)",
                path.display()
            )
        })?;
        let r: Record = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a sweep record", path.display()))?;
        if r.format != RECORD_FORMAT {
            bail!(
                "{}: record format {}, expected {RECORD_FORMAT}",
                path.display(),
                r.format
            );
        }
        records.push((d, r));
    }
    let (d0, first) = &records[0];
    for (d, r) in &records[1..] {
        let same = r.scenario == first.scenario
            && r.sets == first.sets
            && r.grid == first.grid
            && r.distributed == first.distributed
            && r.points == first.points
            && r.shard.map(|s| s.n) == first.shard.map(|s| s.n);
        if !same {
            bail!(
                "{} and {} are not slices of the same sweep (scenario, --set, --grid, --distributed and N must be equal)",
                d0.display(),
                d.display()
            );
        }
    }
    let mut by_index: Vec<Option<std::result::Result<Outcome, String>>> = vec![None; first.points];
    for (d, r) in &records {
        for (i, o) in &r.outcomes {
            let slot = by_index
                .get_mut(*i)
                .with_context(|| format!("{}: point {i} is outside the grid", d.display()))?;
            if slot.is_some() {
                bail!(
                    "point {i} is in more than one shard ({} among them): give each shard once",
                    d.display()
                );
            }
            *slot = Some(o.clone());
        }
    }
    let missing: Vec<usize> = (0..first.points)
        .filter(|&i| by_index[i].is_none())
        .collect();
    if let Some(&i) = missing.first() {
        let n = first.shard.map_or(1, |s| s.n);
        bail!(
            "{} of {} points are in none of the shards given (the first: point {i}, of shard {}/{n}): give every shard's directory",
            missing.len(),
            first.points,
            i % n + 1
        );
    }
    let metric = match m.metric {
        Some(x) => x,
        None => <Metric as clap::ValueEnum>::from_str(&first.metric, false)
            .map_err(|e| anyhow::anyhow!("metric {:?}: {e}", first.metric))?,
    };
    let a = SweepArgs {
        cmd: None,
        scn: ScenarioArgs {
            scenario: first.scenario.clone(),
            sets: first.sets.clone(),
        },
        grid: first.grid.clone(),
        jobs: Some(first.jobs),
        out: m.out.clone(),
        distributed: first.distributed,
        // Only the merge's outputs are written; no point runs again.
        transport: Default::default(),
        keep_logs: first.dirs,
        metric,
        shard: None,
    };
    let axes: Vec<Axis> = a
        .grid
        .iter()
        .map(|g| parse_axis(g))
        .collect::<Result<_>>()?;
    let points = product(&axes, &a.scn.sets);
    anyhow::ensure!(
        points.len() == first.points,
        "the grid has {} points but the shards say {}",
        points.len(),
        first.points
    );
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let outcomes: Vec<std::result::Result<Outcome, String>> =
        by_index.into_iter().flatten().collect();
    let walls: Vec<f64> = records.iter().map(|(_, r)| r.wall_s).collect();
    let wall = walls.iter().copied().fold(0.0, f64::max);
    let ran: Vec<&Point> = points.iter().collect();
    write_results(&a, &axes, &ran, &outcomes, first.jobs, wall, Some(&walls))
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_common::scenario::expand_set;

    #[test]
    fn axes_parse_and_reject_nonsense() {
        let a = parse_axis("channel.delay_ms=0, 100,250").expect("axis");
        assert_eq!(a.key, "channel.delay_ms");
        assert_eq!(a.values, ["0", "100", "250"]);
        assert!(parse_axis("channel.delay_ms").is_err());
        assert!(parse_axis("=1,2").is_err());
        assert!(parse_axis("k=1,,2").is_err());
        assert!(parse_axis("k=1,1").is_err());
    }

    #[test]
    fn channel_conveniences_set_both_directions() {
        assert_eq!(
            expand_set("channel.delay_ms", "100"),
            [
                "channel.to_slave.delay_ms=100",
                "channel.to_master.delay_ms=100"
            ]
        );
        assert_eq!(
            expand_set("channel.loss_p", "0.1"),
            [
                "channel.to_slave.loss.kind=bernoulli",
                "channel.to_slave.loss.p=0.1",
                "channel.to_master.loss.kind=bernoulli",
                "channel.to_master.loss.p=0.1"
            ]
        );
        assert_eq!(
            expand_set("channel.to_slave.delay_ms", "5"),
            ["channel.to_slave.delay_ms=5"]
        );
        assert_eq!(expand_set("controller.kind", "ac"), ["controller.kind=ac"]);
        // The expanded keys are real scenario keys.
        let sets: Vec<String> = [
            expand_set("channel.delay_ms", "100"),
            expand_set("channel.loss_p", "0.1"),
        ]
        .concat();
        let s = Scenario::load(None, &sets).expect("loads");
        assert_eq!(s.channel.to_master.delay_ms, 100.0);
        assert_eq!(s.channel.to_slave.loss.p, 0.1);
    }

    #[test]
    fn product_is_first_axis_slowest() {
        let axes = [
            Axis {
                key: "a".into(),
                values: vec!["1".into(), "2".into()],
            },
            Axis {
                key: "b".into(),
                values: vec!["x".into(), "y".into(), "z".into()],
            },
        ];
        let pts = product(&axes, &["seed=3".into()]);
        assert_eq!(pts.len(), 6);
        assert_eq!(pts[1].coords, [0, 1]);
        assert_eq!(pts[3].coords, [1, 0]);
        assert_eq!(pts[5].sets, ["seed=3", "a=2", "b=z"]);
    }
}
