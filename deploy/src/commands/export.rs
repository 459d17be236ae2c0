//! `teleop export RUN_DIR --mcap FILE.mcap`: a run directory as an MCAP recording with the
//! live view's topics and schemas ([`crate::output::feed`]), every logged step of both arms, the
//! scenario and the reports as metadata and attachments; LZ4-compressed chunks with
//! message, chunk, metadata and attachment indexes, so a reader seeks.

use crate::output::feed::{self, Counts, Feed};
use crate::output::mcap::{attach_run_files, read_opt, write_options, write_run_metadata};
use anyhow::{bail, Context as _, Result};
use foxglove::{Context, McapWriter};
use std::io::BufReader;
use std::path::{Path, PathBuf};

use std::time::Instant;
use teleop_common::log::RowReader;
use teleop_common::scenario::Scenario;
use teleop_common::who::Role;
use teleop_shell::report::{ChannelStatus, EmulatorReport};
use teleop_shell::rundir;

/// `teleop export RUN_DIR --mcap FILE.mcap [--snapshot FILE.png [--at T]]`
#[derive(clap::Args, Debug, Clone)]
pub struct ExportArgs {
    /// A run directory (`teleop up`, `teleop sim`, a sweep point): master.csv, slave.csv,
    /// scenario.toml; summary.json, channel.json and the processes' reports when present.
    pub run_dir: PathBuf,
    /// The MCAP file to write (replaced if it exists).
    #[arg(long)]
    pub mcap: PathBuf,
    /// Also draw the `/scene` message at `--at` (seconds; default the last one) from above,
    /// as a PNG: the picture of the 3D panel.
    #[arg(long)]
    pub snapshot: Option<PathBuf>,
    /// Time of the snapshot, s.
    #[arg(long, requires = "snapshot")]
    pub at: Option<f64>,
}

/// What an export wrote.
#[derive(Debug)]
pub struct Exported {
    /// Messages per topic.
    pub counts: Counts,
    /// File size, bytes.
    pub bytes: u64,
    /// Wall time, s.
    pub seconds: f64,
}

pub fn run(a: ExportArgs) -> Result<()> {
    let e = export(&a.run_dir, &a.mcap, a.snapshot.as_deref(), a.at)?;
    // Written, not printed: a closed pipe (`| head`) ends the listing, not the program.
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    let _ = writeln!(
        o,
        "{}: {} bytes, {} messages, {:.3} s",
        a.mcap.display(),
        e.bytes,
        e.counts.values().sum::<u64>(),
        e.seconds
    );
    for (topic, n) in &e.counts {
        let _ = writeln!(o, "  {topic:<20} {n}");
    }
    if let Some(p) = &a.snapshot {
        let _ = writeln!(o, "snapshot: {}", p.display());
    }
    Ok(())
}

/// The run's epoch (UNIX ns) from the processes' reports; 0 for an in-process run.
fn epoch_of(dir: &Path) -> u64 {
    [rundir::MASTER_JSON, rundir::CHANNEL_JSON]
        .iter()
        .filter_map(|n| std::fs::read(dir.join(n)).ok())
        .filter_map(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .find_map(|v| v["epoch_unix_ns"].as_u64())
        .unwrap_or(0)
}

/// Exports `dir` into `out`; see the module docs.
pub fn export(
    dir: &Path,
    out: &Path,
    snapshot: Option<&Path>,
    at: Option<f64>,
) -> Result<Exported> {
    let t0 = Instant::now();
    if !dir.join(rundir::MASTER_CSV).is_file() || !dir.join(rundir::SLAVE_CSV).is_file() {
        bail!(
            "{} is not a run directory: it needs master.csv and slave.csv",
            dir.display()
        );
    }
    let scn_path = dir.join(rundir::SCENARIO_TOML);
    let toml = std::fs::read_to_string(&scn_path).with_context(|| {
        format!(
            "reading {} (the export needs the scenario that ran: link lengths, wall, true θ)",
            scn_path.display()
        )
    })?;
    let scn = Scenario::from_toml(&toml, &[], "run", None)
        .with_context(|| format!("parsing {}", scn_path.display()))?;
    let epoch = epoch_of(dir);
    // The arm's columns (scenario.toml names the arm; its URDF path is absolute there).
    let cols = scn
        .arm()
        .with_context(|| format!("loading the arm of {}", scn_path.display()))?
        .log_layout(scn.has_model_columns())
        .names();
    let open = |role: &str| -> Result<RowReader<BufReader<std::fs::File>>> {
        let p = dir.join(format!("{role}.csv"));
        let f = std::fs::File::open(&p).with_context(|| format!("opening {}", p.display()))?;
        let r = RowReader::new(
            BufReader::with_capacity(1 << 16, f),
            &p.display().to_string(),
        )?;
        // Logs written before the `e_pc` column (the last) have every other column.
        let h = r.header();
        let old = &cols[..cols.len() - 1];
        if h.ne(&cols) && h.ne(old) {
            bail!(
                "{}: the columns are not those of the scenario's arm ({})",
                p.display(),
                cols.join(",")
            );
        }
        Ok(r)
    };
    let mut readers = [open("master")?, open("slave")?];
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    match std::fs::remove_file(out) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e).with_context(|| format!("replacing {}", out.display())),
    }
    let ctx = Context::new();
    let mcap = McapWriter::with_options(write_options())
        .context(&ctx)
        .create_new_buffered_file(out)
        .with_context(|| format!("creating {}", out.display()))?;
    let mut feed = Feed::new(&ctx, &scn, epoch)?;
    if snapshot.is_some() {
        feed.keep_scene_until(at.map(|t| (t / scn.dt_s).round() as u64));
    }
    // Both logs in step order, a row of each in turn, so the pairing waits for nothing.
    let mut row = Vec::with_capacity(cols.len());
    let mut open_ = [true, true];
    while open_.iter().any(|o| *o) {
        for (i, role) in [Role::Master, Role::Slave].into_iter().enumerate() {
            if open_[i] {
                if readers[i].next_row(&mut row)? {
                    // An older log without `e_pc`: its passivity controller dissipated
                    // nothing (there was none).
                    row.resize(cols.len(), 0.0);
                    feed.row(role, &row);
                } else {
                    open_[i] = false;
                }
            }
        }
    }
    // The emulator's counters exist only at the end of a run; its changes at their time.
    if let Some(b) = read_opt(&dir.join(rundir::CHANNEL_JSON))? {
        let r: EmulatorReport = serde_json::from_slice(&b).context("parsing channel.json")?;
        feed.status(&ChannelStatus {
            tick: r.ticks,
            t_s: r.ticks as f64 * scn.dt_s,
            end: true,
            to_slave: r.channel_to_slave,
            to_master: r.channel_to_master,
            changes: r.changes,
        });
    } else if let Some(b) = read_opt(&dir.join(rundir::SUMMARY_JSON))? {
        // An in-process run: the channel statistics are in the summary.
        let v: serde_json::Value = serde_json::from_slice(&b).context("parsing summary.json")?;
        if let (Ok(to_slave), Ok(to_master)) = (
            serde_json::from_value(v["channel_to_slave"].clone()),
            serde_json::from_value(v["channel_to_master"].clone()),
        ) {
            let steps = v["steps"].as_u64().unwrap_or(scn.steps());
            feed.status(&ChannelStatus {
                tick: steps,
                t_s: steps as f64 * scn.dt_s,
                end: true,
                to_slave,
                to_master,
                changes: serde_json::from_value(v["channel_changes"].clone()).unwrap_or_default(),
            });
        }
    }
    write_run_metadata(&mcap, &scn, &toml, dir)?;
    attach_run_files(&mcap, Some(dir), epoch, &[])?;
    let scene = feed.kept_scene().cloned();
    let counts = feed.counts().clone();
    drop(feed);
    mcap.close()
        .with_context(|| format!("finishing {}", out.display()))?;
    if let Some(png) = snapshot {
        let Some((t, u)) = scene else {
            bail!("no /scene message to draw (the logs have no step both arms logged)");
        };
        feed::render::save_scene(&u, t, png)?;
    }
    let bytes = std::fs::metadata(out)
        .with_context(|| format!("reading {}", out.display()))?
        .len();
    Ok(Exported {
        counts,
        bytes,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
