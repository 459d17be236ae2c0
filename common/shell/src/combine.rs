//! `summary.json` from the three processes' outputs ([`crate::report`]): their reports
//! and logs read back, with the scenario, into a [`RunSummary`].

use crate::hop::HopAccount;
use crate::report::{
    json_name, read_json, write_json, DelaySegment, DirectionDelay, EmulatorReport, RunSummary,
    SideReport, EMULATOR_JSON,
};
use crate::validity::validity;
use crate::ShellError;
use std::path::Path;
use teleop_common::codec::ClockKind;
use teleop_common::metrics::Metrics;
use teleop_common::scenario::Scenario;
use teleop_common::stats::Quantiles;
use teleop_common::summary::{RunFacts, Summary};
use teleop_common::who::Role;

/// Reads the three processes' outputs in `dir` and writes `summary.json` and
/// `scenario.toml` there.
pub fn combine(dir: &Path, scn: &Scenario) -> Result<RunSummary, ShellError> {
    combine_with(dir, scn, None)
}

/// [`combine`], given the metrics of every row pair already
/// ([`crate::summary_rows::EarlyMetrics`]: computed while the processes were ending): used
/// if they took no more rows than the run's valid ones, as [`crate::summary_rows::metrics`]
/// would then compute the same.
pub fn combine_with(
    dir: &Path,
    scn: &Scenario,
    early: Option<(Metrics, u64)>,
) -> Result<RunSummary, ShellError> {
    let master: SideReport = read_json(&dir.join(json_name(Role::Master)))?;
    let slave: SideReport = read_json(&dir.join(json_name(Role::Slave)))?;
    let emulator: EmulatorReport = read_json(&dir.join(EMULATOR_JSON))?;
    let theta = scn.arm()?.theta();
    let (why_incomplete, valid_rows) = validity(scn, &master, &slave, &emulator);
    let spec = teleop_common::metrics::MetricsSpec::of(scn);
    let (metrics, metrics_rows) = match early {
        Some((m, rows)) if rows <= valid_rows => (m, rows),
        _ => crate::summary_rows::metrics(dir, theta.clone(), valid_rows, spec)?,
    };
    let summary = Summary::new(
        scn,
        RunFacts {
            theta,
            steps: slave.steps,
            metrics,
            metrics_rows,
            channel_to_slave: emulator.channel_to_slave.clone(),
            channel_to_master: emulator.channel_to_master.clone(),
            master_rx: master.rx,
            slave_rx: slave.rx,
            diverged_at_s: [master.diverged_at_s, slave.diverged_at_s],
            why_incomplete,
            safe: [
                master.safe.unwrap_or_default(),
                slave.safe.unwrap_or_default(),
            ],
            channel_changes: emulator.changes.clone(),
        },
    );
    let ms = |q: &teleop_common::channel::DelayStats| Quantiles {
        count: q.count,
        mean: q.mean,
        min: q.min,
        p50: q.p50,
        p99: q.p99,
        p999: None,
        max: q.max,
    };
    let direction = |cfg: &teleop_common::channel::ChannelConfig,
                     ch: &teleop_common::channel::ChannelStats,
                     side: &SideReport| DirectionDelay {
        configured_ms: cfg.delay_ms,
        configured: cfg.describe(),
        emulator_ms: ms(&ch.delay_ms),
        end_to_end_ms: side.e2e_delay_ms,
        segments: ch
            .segments
            .iter()
            .map(|g| DelaySegment {
                from_s: g.from_s,
                emulator_ms: ms(&g.delay_ms),
                end_to_end_ms: side
                    .e2e_segments
                    .iter()
                    .find(|e| (e.from_s - g.from_s).abs() < 2.5 * scn.dt_s)
                    .map(|e| e.delay_ms),
            })
            .collect(),
    };
    // The run's scenario, with every live change as a schedule entry at the tick it was
    // applied: `teleop sim --scenario` on it replays the session's channel.
    let mut replay = scn.clone();
    replay.channel.schedule.extend(
        emulator
            .changes
            .iter()
            .filter(|c| c.is_live())
            .map(|c| c.to_entry(scn.dt_s)),
    );
    let realtime = emulator.clock == ClockKind::Realtime;
    let hop_from_master = realtime.then(|| {
        HopAccount::new(
            master.steps,
            master.link.send_superseded,
            &emulator.rx_from_master,
        )
    });
    let hop_from_slave = realtime.then(|| {
        HopAccount::new(
            slave.steps,
            slave.link.send_superseded,
            &emulator.rx_from_slave,
        )
    });
    let caveats = if realtime {
        crate::caveats::caveats(
            &master,
            &slave,
            &emulator,
            [hop_from_master.as_ref(), hop_from_slave.as_ref()],
        )
    } else {
        Vec::new()
    };
    let out = RunSummary {
        hop_from_master,
        hop_from_slave,
        caveats,
        clock: emulator.clock,
        run_id: emulator.run_id.clone(),
        delay_to_slave: direction(&scn.channel.to_slave, &emulator.channel_to_slave, &slave),
        delay_to_master: direction(&scn.channel.to_master, &emulator.channel_to_master, &master),
        summary,
        master,
        slave,
        emulator,
    };
    write_json(&dir.join(crate::rundir::SUMMARY_JSON), &out)?;
    let toml = dir.join(crate::rundir::SCENARIO_TOML);
    crate::rundir::write_atomic(&toml, replay.to_toml().as_bytes()).map_err(|source| {
        ShellError::Io {
            path: toml.clone(),
            source,
        }
    })?;
    Ok(out)
}
