//! The side loop, [`SideLoop`]: its state, the wait for the start, the dispatch to the
//! clock's loop ([`lockstep`](super::lockstep) or [`realtime`](super::realtime)) and the
//! log and report at the end.

use super::e2e::E2e;
use super::START_POLL;
use crate::args::SideConfig;
use crate::clock::WallClock;
use crate::ingress::{Control, Inlet};
use crate::report::{write_json, LinkStats, LockstepTime, LoopStats, SideReport};
use crate::rundir::{csv_name, json_name, CsvWriter};
use crate::session::{self, Event, Events};
use crate::shutdown::Shutdown;
use crate::ShellError;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleop_common::arm::AnySide;
use teleop_common::codec::{ClockKind, RunInfo, StopReason};
use teleop_common::who::{Participant, Role};
use zenoh::pubsub::Publisher;
use zenoh::Session;

pub(super) struct SideLoop {
    pub(super) role: Role,
    /// To tell a lost router from a departed emulator.
    pub(super) session: Session,
    /// The session was connected to a router when the run started.
    pub(super) had_router: bool,
    pub(super) cfg: SideConfig,
    pub(super) clock: WallClock,
    pub(super) events: Events,
    /// Realtime: the judged inbox.
    pub(super) inlet: Option<Arc<Inlet>>,
    /// The control key, judged in its callback.
    pub(super) control: Arc<Control>,
    pub(super) publisher: Arc<Publisher<'static>>,
    pub(super) info: Arc<Mutex<RunInfo>>,
    pub(super) shutdown: Shutdown,
    pub(super) side: AnySide,
    /// The log, streamed to disk as the run goes.
    pub(super) writer: CsvWriter,
    pub(super) link: LinkStats,
    pub(super) interrupted: bool,
    /// The epoch of the start message we accepted (`None` before it).
    pub(super) epoch_unix_ns: Option<u64>,
    pub(super) loop_stats: Option<LoopStats>,
    pub(super) e2e: Option<E2e>,
    pub(super) wall_s: f64,
    /// Data that arrived before the start message.
    pub(super) pending: Vec<Event>,
    /// Lockstep: where the time went.
    pub(super) lockstep_time: Option<LockstepTime>,
    /// `Rows` messages the log writer published for observers.
    pub(super) log_messages: Arc<AtomicU64>,
}

impl SideLoop {
    pub(super) fn name(&self) -> &'static str {
        Participant::from(self.role).as_str()
    }

    pub(super) fn epoch(&self) -> u64 {
        self.epoch_unix_ns.unwrap_or(0)
    }

    pub(super) fn run(&mut self) -> Result<(), ShellError> {
        let Some(start) = self.wait_for_start()? else {
            return Ok(());
        };
        if let Ok(mut i) = self.info.lock() {
            i.epoch_unix_ns = start.epoch_unix_ns;
        }
        self.epoch_unix_ns = Some(start.epoch_unix_ns);
        self.had_router = session::routers(&self.session) > 0;
        self.wait_for_matching()?;
        let t0 = Instant::now();
        let r = match self.cfg.run.clock {
            ClockKind::Sim => self.lockstep(),
            ClockKind::Realtime => self.realtime(),
        };
        self.wall_s = t0.elapsed().as_secs_f64();
        r
    }

    /// Waits for the emulator's start message. `None`: interrupted before it came.
    fn wait_for_start(&mut self) -> Result<Option<RunInfo>, ShellError> {
        let deadline = Instant::now() + self.cfg.run.start_timeout;
        let clock = self.cfg.run.clock;
        loop {
            if self.shutdown.is_requested() {
                self.interrupted = true;
                return Ok(None);
            }
            if let Some(r) = self.control.stop() {
                return self.stopped(r).map(|()| None);
            }
            if let Some(i) = self.control.start() {
                tracing::info!(epoch_unix_ns = i.epoch_unix_ns, "run started");
                return Ok(Some(*i));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                let run = &self.cfg.run.run_id;
                if let Some(i) = self.control.foreign() {
                    return Err(ShellError::Mismatch(format!(
                        "within {:?} the only start messages of run {run} were for another run (scenario fingerprint {:016x}, clock {:?}; {} runs {:016x}, clock {clock:?}): give all three processes the same --scenario, --set and --clock",
                        self.cfg.run.start_timeout,
                        i.fingerprint,
                        i.clock,
                        self.name(),
                        self.control.identity().fingerprint,
                    )));
                }
                return Err(if self.events.is_present(Participant::Emulator) {
                    ShellError::Timeout(format!(
                        "the emulator of run {run} is there but did not start the run within {:?}: is the other side running with --run-id {run}?",
                        self.cfg.run.start_timeout
                    ))
                } else {
                    ShellError::Timeout(format!(
                        "no emulator for run {run} within {:?}: start teleop-channel-emulator with --run-id {run} and check --connect/--listen",
                        self.cfg.run.start_timeout
                    ))
                });
            }
            // Lockstep data that comes before the start is kept for the run.
            match self.events.rx.recv_timeout(left.min(START_POLL)) {
                Ok(e @ Event::Data { .. }) if self.pending.len() < session::QUEUE_CAPACITY => {
                    self.pending.push(e)
                }
                Ok(Event::Data { .. }) => self.link.queue_overflow += 1,
                Ok(Event::Presence(..)) | Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(ShellError::Internal("event queue closed".into()))
                }
            }
        }
    }

    pub(super) fn stopped(&mut self, reason: StopReason) -> Result<(), ShellError> {
        match reason {
            StopReason::Interrupted => {
                tracing::warn!("the emulator stopped the run (interrupted)");
                self.interrupted = true;
                Ok(())
            }
            StopReason::Failed => Err(ShellError::Stopped("it failed; its log says why".into())),
            StopReason::Other(code) => Err(ShellError::Stopped(format!("reason code {code}"))),
        }
    }

    /// The emulator's subscription on our state key must be known before the first put.
    fn wait_for_matching(&self) -> Result<(), ShellError> {
        let deadline = Instant::now() + Duration::from_secs(5);
        while !session::matches(&self.publisher) {
            if Instant::now() > deadline {
                return Err(ShellError::Timeout(
                    "the emulator started the run but its subscription never arrived".into(),
                ));
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        Ok(())
    }

    /// Hands the row the last step logged to the writer and empties the in-memory log.
    pub(super) fn log_row(&mut self, wait: bool) {
        if let Some(row) = self.side.log().last_row() {
            if wait {
                self.writer.push_waiting(row);
            } else {
                self.writer.push(row);
            }
        }
        self.side.log_mut().clear();
    }

    /// Writes the log and the report, whatever state the run ended in.
    pub(super) fn finish(
        mut self,
        out: &std::path::Path,
        ended_early: Option<String>,
        clock_offset: Option<crate::clocksync::ClockOffset>,
    ) -> Result<SideReport, ShellError> {
        self.link.queue_overflow = self.events.overflowed();
        self.link.control_ignored += self.control.ignored();
        let c = self.control.rx.snapshot();
        self.side.rx_mut().undecodable += c.undecodable;
        self.side.rx_mut().non_finite += c.non_finite;
        if let Some(inlet) = &self.inlet {
            *self.side.rx_mut() = crate::ingress::combine(self.side.rx(), &inlet.rx);
            self.link.wrong_kind += inlet.rx.wrong_kind.load(Ordering::Relaxed);
            self.link.before_start += inlet.rx.before_start.load(Ordering::Relaxed);
            self.link.queue_overflow += inlet.rx.overflow.load(Ordering::Relaxed);
        }
        let log_rows_lost = self.writer.lost();
        let epoch = self.epoch();
        let log_messages = self.log_messages.clone();
        let lost = crate::report::departures(&self.events.departures(), epoch);
        let csv = out.join(csv_name(self.role));
        self.writer
            .finish()
            .map_err(|source| ShellError::Io { path: csv, source })?;
        self.link.log_messages = log_messages.load(Ordering::Relaxed);
        let report = SideReport {
            role: self.role,
            clock: self.cfg.run.clock,
            run_id: self.cfg.run.run_id.to_string(),
            epoch_unix_ns: epoch,
            steps: self.side.step_index(),
            steps_planned: self.cfg.run.scenario.steps(),
            interrupted: self.interrupted,
            diverged_at_s: self.side.diverged_at(),
            rx: self.side.rx(),
            link: self.link,
            loop_stats: self.loop_stats,
            safe: Some(self.side.safe()),
            e2e_delay_ms: self.e2e.as_ref().map(|e| e.all.quantiles_ms()),
            e2e_segments: self.e2e.as_ref().map(E2e::segments).unwrap_or_default(),
            wall_s: self.wall_s,
            ended_early,
            lost,
            log_rows_lost,
            lockstep_time: self.lockstep_time,
            clock_offset,
            fingerprint: crate::report::fingerprint_hex(&self.cfg.run.scenario),
            external: false,
            timing: None,
        };
        write_json(&out.join(json_name(self.role)), &report)?;
        tracing::info!(
            steps = report.steps,
            interrupted = report.interrupted,
            "logs written"
        );
        Ok(report)
    }
}
