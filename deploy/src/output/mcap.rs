//! MCAP files as teleop writes them (`teleop export`, `teleop up --record`, `teleop view
//! --record`): one set of options, the `teleop` and `scenario` metadata records, the run's
//! files as attachments.

use crate::output::feed;
use anyhow::{Context as _, Result};
use foxglove::{Context, McapAttachment, McapCompression, McapWriteOptions, McapWriter};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use teleop_common::scenario::Scenario;
use teleop_shell::rundir;

/// Attachments, when present in the run directory, with their media type.
const ATTACHED: [(&str, &str); 6] = [
    (rundir::SCENARIO_TOML, "application/toml"),
    (rundir::SUMMARY_JSON, "application/json"),
    (rundir::CHANNEL_JSON, "application/json"),
    (rundir::MASTER_JSON, "application/json"),
    (rundir::SLAVE_JSON, "application/json"),
    (rundir::VIEW_JSON, "application/json"),
];

/// The MCAP options of every file teleop writes: LZ4 chunks of 1 MiB, all indexes.
pub fn write_options() -> McapWriteOptions {
    McapWriteOptions::new()
        .compression(Some(McapCompression::Lz4))
        .chunk_size(Some(1 << 20))
        .profile("")
        .library(format!("teleop {}", env!("CARGO_PKG_VERSION")))
}

/// Runs the command.
pub fn read_opt(p: &Path) -> Result<Option<Vec<u8>>> {
    match std::fs::read(p) {
        Ok(b) => Ok(Some(b)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).with_context(|| format!("reading {}", p.display())),
    }
}

/// Attaches the run's files ([`ATTACHED`], in that order) found in `dir`; where one is
/// not there, its stand-in from `fallback` (a live recording's own `view.json`, the
/// scenario it was given), if any.
pub fn attach_run_files<W: std::io::Write + std::io::Seek + Send + 'static>(
    mcap: &foxglove::McapWriterHandle<W>,
    dir: Option<&Path>,
    epoch: u64,
    fallback: &[(&str, Vec<u8>)],
) -> Result<()> {
    for (name, media) in ATTACHED {
        let data = match dir.map(|d| read_opt(&d.join(name))).transpose()?.flatten() {
            Some(d) => Some(d),
            None => fallback
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, d)| d.clone()),
        };
        if let Some(data) = data {
            mcap.attach(&McapAttachment {
                log_time: epoch,
                create_time: epoch,
                name: name.into(),
                media_type: media.into(),
                data: data.into(),
            })
            .with_context(|| format!("attaching {name}"))?;
        }
    }
    Ok(())
}

/// The `teleop` metadata record: what ran, and where from.
pub fn write_run_metadata<W: std::io::Write + std::io::Seek + Send + 'static>(
    mcap: &foxglove::McapWriterHandle<W>,
    scn: &Scenario,
    toml: &str,
    source: &Path,
) -> Result<()> {
    let mut m = BTreeMap::new();
    m.insert("scenario".to_string(), scn.name.clone());
    m.insert(
        "controller".to_string(),
        format!("{:?}", scn.controller.kind).to_lowercase(),
    );
    m.insert("duration_s".to_string(), scn.duration_s.to_string());
    m.insert("dt_s".to_string(), scn.dt_s.to_string());
    m.insert("seed".to_string(), scn.seed.to_string());
    m.insert("source".to_string(), source.display().to_string());
    m.insert("frame".to_string(), feed::FRAME.to_string());
    mcap.write_metadata("teleop", m)
        .context("writing the teleop metadata")?;
    let mut s = BTreeMap::new();
    s.insert("toml".to_string(), toml.to_string());
    mcap.write_metadata("scenario", s)
        .context("writing the scenario metadata")?;
    Ok(())
}

/// The MCAP writer of a live recording, on `ctx` (`teleop up --record`, `teleop view
/// --record`): the same options as an export.
pub fn live_writer(
    ctx: &Arc<Context>,
    path: &Path,
) -> Result<foxglove::McapWriterHandle<std::io::BufWriter<std::fs::File>>> {
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e).with_context(|| format!("replacing {}", path.display())),
    }
    McapWriter::with_options(write_options())
        .context(ctx)
        .create_new_buffered_file(path)
        .with_context(|| format!("creating {}", path.display()))
}
