//! One side (master or slave) as a process: the same [`Side`] as `teleop sim`, driven
//! by the emulator's batches of step orders (lockstep, [`codec::Steps`], answered with
//! batches of samples, [`codec::States`]; see [`teleop_common::lookahead`]) or by its own
//! 1 kHz loop (realtime).
//!
//! Life cycle: declare the inbox, control and presence subscriptions, the state publisher
//! and the run-description queryable, then the liveliness token; wait for the emulator's
//! start message (a [`RunInfo`] whose scenario fingerprint and clock must equal ours);
//! run; write `<role>.csv` and `<role>.json` whatever happened (a signal, a stop message,
//! a stall), with every row that exists.
//!
//! Receive path: in real time the Zenoh callbacks decode and judge every message
//! ([`crate::ingress`]) and the loop takes, per tick, one stop flag and at most one sample
//! (the newest valid one), so its cost does not depend on the traffic. Lockstep reads
//! every message in order from the queue of [`Events`].
//!
//! Safe behaviour: the rule of [`teleop_common::safe`] runs inside [`Side`] in both clocks,
//! on the bounds the emulator sends (in lockstep inside the step orders, applied at their
//! tick before its deliveries, so the bytes equal `teleop sim`'s; in real time as
//! [`codec::Bound`] messages on the inbox key, at the start, at every change and once a
//! second). A lockstep side also waits for its step orders and gives up after
//! `--stall-timeout-s`.
//!
//! Where it is: the start here ([`run_side`]); the loop's state, the wait for the start
//! and the log and report at the end in `step_loop`; the two clocks' loops in `lockstep`
//! and `realtime`; the realtime publisher thread in `outbox` and the end-to-end delays in
//! `e2e`; the log rows for observers in `log_tap`.
//!
//! [`Side`]: teleop_common::side::Side

mod e2e;
mod lockstep;
mod log_tap;
mod outbox;
mod realtime;
mod step_loop;

use crate::args::SideConfig;
use crate::clock::WallClock;
use crate::ingress::{Control, Handover, Inlet};
use crate::report::{LinkStats, SideReport};
use crate::rundir::{csv_name, CsvWriter};
use crate::session::{self, announce, Delivery, Events};
use crate::shutdown::Shutdown;
use crate::ShellError;
use log_tap::LogTap;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use step_loop::SideLoop;
use teleop_common::arm::AnySide;
use teleop_common::codec::{self, ClockKind, RunInfo};
use teleop_common::who::{Participant, Role};
use zenoh::{Session, Wait};

/// Lockstep: how long to poll for the next step order before blocking.
pub const LOCKSTEP_SPIN: Duration = Duration::from_micros(300);

/// How often blocking waits look at the shutdown flag.
const SLICE: Duration = Duration::from_millis(50);

/// How often the wait for the start looks at the control judge.
const START_POLL: Duration = Duration::from_micros(500);

/// Realtime: log rows per `Rows` message at most (lockstep fills them, [`codec::max_rows`]).
const LOG_ROWS_PER_MESSAGE: usize = 50;

/// Runs `role`'s side of the run until it ends, then writes its log and report.
pub async fn run_side(
    role: Role,
    cfg: SideConfig,
    session: Session,
    shutdown: Shutdown,
) -> Result<SideReport, ShellError> {
    let run = &cfg.run;
    let me = Participant::from(role);
    let clock = WallClock::shifted(cfg.clock_offset_ns);
    std::fs::create_dir_all(&run.out).map_err(|source| ShellError::Io {
        path: run.out.clone(),
        source,
    })?;
    let scn = &run.scenario;
    let arm = scn.arm()?;
    let joints = arm.joints();
    let fingerprint = codec::fingerprint(&scn.to_toml());
    let info = Arc::new(Mutex::new(RunInfo {
        seq: 0,
        t_s: 0.0,
        epoch_unix_ns: 0,
        fingerprint,
        steps: scn.steps(),
        dt_ns: scn.dt_ns(),
        clock: run.clock,
    }));
    let delivery = match run.clock {
        ClockKind::Sim => Delivery::Reliable,
        ClockKind::Realtime => Delivery::NeverBlock,
    };
    // Subscriptions and queryable first, the token last (see `session`).
    let mut events = Events::new();
    // Realtime: samples are judged in the callback and the newest handed over
    // (`ingress`); lockstep: every message, in order, through the queue.
    let inlet = match run.clock {
        ClockKind::Realtime => {
            let inlet = Arc::new(Inlet::new(
                scn.dt_s,
                scn.controller.kind.layout(),
                joints,
                Handover::Newest,
            ));
            events
                .inlet(&session, run.run_id.inbox(role), inlet.clone(), clock)
                .await?;
            Some(inlet)
        }
        ClockKind::Sim => {
            events
                .data(
                    &session,
                    run.run_id.inbox(role),
                    Participant::Emulator,
                    clock,
                )
                .await?;
            None
        }
    };
    let control = Arc::new(Control::new(fingerprint, run.clock, inlet.clone()));
    events
        .control(&session, &run.run_id, control.clone())
        .await?;
    events.presence(&session, &run.run_id, clock).await?;
    let publisher =
        Arc::new(session::state_publisher(&session, run.run_id.state(role), run.clock).await?);
    let (q_info, reply_key) = (info.clone(), run.run_id.run_info(role));
    let _queryable = session
        .declare_queryable(run.run_id.run_info(role))
        .callback(move |q| {
            let bytes = q_info
                .lock()
                .map(|i| codec::encode_run_info(&i))
                .unwrap_or_default();
            if let Err(e) = q.reply(reply_key.clone(), bytes).wait() {
                tracing::warn!(error = %e, "cannot answer a run query");
            }
        })
        .await
        .map_err(session::zerr("declaring the run queryable"))?;
    // Realtime: the clock offset to the emulator, measured while the run goes on (first,
    // before announcing this side, when a refusal is asked for).
    let mut clock_monitor = (run.clock == ClockKind::Realtime).then(|| {
        crate::clocksync::Monitor::start(
            session.clone(),
            run.run_id.clock(),
            cfg.max_clock_offset_ms,
            me.as_str(),
            clock,
        )
    });
    if let (true, Some(m)) = (cfg.require_clock_sync, clock_monitor.as_mut()) {
        check_clock(m, &cfg, &shutdown).await?;
    }
    let _token = announce(&session, &run.run_id, me).await?;
    tracing::info!(role = me.as_str(), run_id = %run.run_id, clock = ?run.clock, "waiting for the emulator");

    let side = AnySide::new(scn, role, arm);
    let csv = run.out.join(csv_name(role));
    let log_publisher =
        session::observer_publisher(&session, run.run_id.log(role), delivery).await?;
    let log_messages = Arc::new(AtomicU64::new(0));
    let columns = side.log().header().to_vec();
    let rows_per_message = match run.clock {
        ClockKind::Realtime => LOG_ROWS_PER_MESSAGE,
        ClockKind::Sim => codec::max_rows(columns.len()),
    };
    let tap = LogTap::new(
        log_publisher,
        log_messages.clone(),
        rows_per_message,
        columns.len(),
    );
    let mut taps: Vec<Box<dyn crate::rundir::RowTap>> = vec![Box::new(tap)];
    if run.clock == ClockKind::Sim {
        // The summary's copy of the rows (`summary_rows`): lockstep runs are short and
        // their summary is on the run's critical path.
        let rows = run.out.join(crate::summary_rows::rows_name(role));
        let file = crate::summary_rows::RowsFile::create(&rows, &columns)
            .map_err(|source| ShellError::Io { path: rows, source })?;
        taps.push(Box::new(file));
    }
    let writer = CsvWriter::create_with_tap(&csv, &columns, Some(Box::new(taps)))
        .map_err(|source| ShellError::Io { path: csv, source })?;
    let (tx, rx) = tokio::sync::oneshot::channel();
    let thread_cfg = cfg.clone();
    let loop_session = session.clone();
    std::thread::Builder::new()
        .name(format!("{}-loop", me.as_str()))
        .spawn(move || {
            let mut l = SideLoop {
                role,
                session: loop_session,
                had_router: false,
                cfg: thread_cfg,
                clock,
                events,
                inlet,
                control,
                publisher,
                info,
                shutdown,
                side,
                writer,
                link: LinkStats::default(),
                interrupted: false,
                epoch_unix_ns: None,
                loop_stats: None,
                e2e: None,
                wall_s: 0.0,
                pending: Vec::new(),
                lockstep_time: None,
                log_messages,
            };
            let r = l.run();
            let _ = tx.send((l, r));
        })
        .map_err(|source| ShellError::Io {
            path: "thread".into(),
            source,
        })?;
    let (l, result) = rx
        .await
        .map_err(|_| ShellError::Internal("the side loop panicked".into()))?;
    let ended_early = result.as_ref().err().map(|e| e.to_string());
    let clock_offset = clock_monitor.take().map(|m| m.report());
    let report = l.finish(&run.out, ended_early, clock_offset)?;
    result.map(|()| report)
}

/// `--require-clock-sync`: waits (within the start timeout) for the first clock-offset
/// estimate and refuses to start without one or beyond the tolerance.
async fn check_clock(
    m: &mut crate::clocksync::Monitor,
    cfg: &SideConfig,
    shutdown: &Shutdown,
) -> Result<(), ShellError> {
    let limit = cfg.run.start_timeout;
    let t0 = Instant::now();
    let first = loop {
        if shutdown.is_requested() {
            return Err(ShellError::Interrupted(
                "interrupted while measuring the clock offset".into(),
            ));
        }
        let left = limit.saturating_sub(t0.elapsed());
        if left.is_zero() {
            break None;
        }
        if let Some(e) = m.first(left.min(SLICE)).await {
            break Some(e);
        }
    };
    let tol = cfg.max_clock_offset_ms;
    match first {
        None => Err(ShellError::Timeout(format!(
            "--require-clock-sync: no clock-offset answer from the emulator of run {} within {limit:?}",
            cfg.run.run_id
        ))),
        Some(e) if e.exceeds(tol) => Err(ShellError::Mismatch(format!(
            "--require-clock-sync: this host's clock is {:+.3} ms (± {:.3} ms) from the emulator's, beyond --max-clock-offset-ms {tol}: synchronise the hosts' clocks (chrony, PTP) or raise the tolerance",
            e.offset_ms, e.uncertainty_ms
        ))),
        Some(_) => Ok(()),
    }
}
