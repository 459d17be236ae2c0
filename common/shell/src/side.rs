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

use crate::args::SideConfig;
use crate::clock::WallClock;
use crate::deadlines::Deadlines;
use crate::ingress::{Control, Handover, Inlet};
use crate::progress::Progress;
use crate::protocol::{count_rejection, LOCKSTEP_RESEND};
use crate::report::{write_json, LinkStats, LockstepTime, LoopStats, SideReport};
use crate::rundir::{csv_name, json_name, CsvWriter, RowTap};
use crate::session::{self, announce, put, Delivery, Event, Events};
use crate::shutdown::Shutdown;
use crate::ShellError;
use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleop_common::codec::{self, ClockKind, Message, RunInfo, StopReason};
use teleop_common::lookahead::{Intake, Taken};
use teleop_common::msg::StateSample;
use teleop_common::side::{Reception, Side};
use teleop_common::stats::Hist;
use teleop_common::who::{Participant, Role};
use zenoh::pubsub::Publisher;
use zenoh::{Session, Wait};

/// Lockstep: how long to poll for the next step order before blocking.
pub const LOCKSTEP_SPIN: Duration = Duration::from_micros(300);

/// How often blocking waits look at the shutdown flag.
const SLICE: Duration = Duration::from_millis(50);

/// How often the wait for the start looks at the control judge.
const START_POLL: Duration = Duration::from_micros(500);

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
    let publisher = Arc::new(session::publisher(&session, run.run_id.state(role), delivery).await?);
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

    let side = Side::new(scn, role);
    let csv = run.out.join(csv_name(role));
    let log_publisher =
        session::observer_publisher(&session, run.run_id.log(role), delivery).await?;
    let log_messages = Arc::new(AtomicU64::new(0));
    let rows_per_message = match run.clock {
        ClockKind::Realtime => LOG_ROWS_PER_MESSAGE,
        ClockKind::Sim => codec::MAX_ROWS,
    };
    let tap = LogTap::new(log_publisher, log_messages.clone(), rows_per_message);
    let writer = CsvWriter::create_with_tap(&csv, Some(Box::new(tap)))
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

/// Realtime: log rows per `Rows` message at most (lockstep fills them, [`codec::MAX_ROWS`]).
const LOG_ROWS_PER_MESSAGE: usize = 50;

/// A partial batch of log rows goes out once its first row has waited this long (realtime:
/// 50 messages a second per side).
const LOG_ROWS_WAIT: Duration = Duration::from_millis(20);

/// Publishes the side's log rows for observers, on the log writer's thread (never the
/// loop's): [`codec::Rows`] of up to `per_message` rows on `teleop/<run>/log/<role>`,
/// only while someone subscribes (otherwise the rows are only counted, so the row index
/// stays the log's); see [`session::observer_publisher`].
struct LogTap {
    publisher: Publisher<'static>,
    per_message: usize,
    batch: Vec<f64>,
    first: u64,
    next: u64,
    since: Instant,
    published: Arc<AtomicU64>,
}

impl LogTap {
    fn new(publisher: Publisher<'static>, published: Arc<AtomicU64>, per_message: usize) -> Self {
        Self {
            publisher,
            per_message,
            batch: Vec::with_capacity(per_message * teleop_common::log::COLUMNS.len()),
            first: 0,
            next: 0,
            since: Instant::now(),
            published,
        }
    }

    fn flush(&mut self) {
        if self.batch.is_empty() {
            return;
        }
        let m = codec::Rows {
            first: self.first,
            t_s: self.batch[0],
            values: std::mem::take(&mut self.batch),
        };
        if session::matches(&self.publisher) {
            match codec::encode_rows(&m) {
                Ok(b) => match put(&self.publisher, b) {
                    Ok(()) => {
                        self.published.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(e) => tracing::debug!(error = %e, "cannot publish log rows"),
                },
                Err(e) => tracing::debug!(error = %e, "log rows not encodable"),
            }
        }
        self.batch = m.values;
        self.batch.clear();
    }
}

impl RowTap for LogTap {
    fn row(&mut self, row: &[f64]) {
        if self.batch.is_empty() {
            self.first = self.next;
            self.since = Instant::now();
        }
        self.batch.extend_from_slice(row);
        self.next += 1;
        if self.batch.len() >= self.per_message * row.len().max(1) {
            self.flush();
        }
    }

    fn idle(&mut self) {
        if self.since.elapsed() >= LOG_ROWS_WAIT {
            self.flush();
        }
    }

    fn finish(&mut self) {
        self.flush();
    }
}

/// Realtime: samples the publisher thread may fall behind by (64 ms at 1 kHz).
const OUTBOX: usize = 64;

/// Realtime: the way out for the loop's samples. The Zenoh put runs on a thread of its own
/// (it took up to 78 ms now and then on the loop thread, measured); the loop hands each
/// sample over through a lock-free queue of [`OUTBOX`] samples and wakes the thread, which
/// sends them in order. A publisher that falls further behind than that loses the oldest
/// (counted), never the loop's time.
struct Outbox {
    slot: Arc<ArrayQueue<StateSample>>,
    done: Arc<AtomicBool>,
    errors: Arc<AtomicU64>,
    /// Samples dropped from a full queue before the thread sent them (not sent).
    superseded: u64,
    thread: Option<std::thread::JoinHandle<Hist>>,
}

impl Outbox {
    fn start(publisher: Arc<Publisher<'static>>) -> Result<Self, ShellError> {
        let slot = Arc::new(ArrayQueue::<StateSample>::new(OUTBOX));
        let done = Arc::new(AtomicBool::new(false));
        let errors = Arc::new(AtomicU64::new(0));
        let (q, d, e) = (slot.clone(), done.clone(), errors.clone());
        let thread = std::thread::Builder::new()
            .name("publisher".into())
            .spawn(move || {
                let mut put_time = Hist::new();
                loop {
                    while let Some(s) = q.pop() {
                        let t0 = Instant::now();
                        if let Err(err) = put(&publisher, codec::encode_state(&s)) {
                            if e.fetch_add(1, Ordering::Relaxed) == 0 {
                                tracing::warn!(error = %err, "cannot publish (counted, not fatal)");
                            }
                        }
                        put_time.record_ns(t0.elapsed().as_nanos() as u64);
                    }
                    if d.load(Ordering::Acquire) {
                        return put_time;
                    }
                    std::thread::park_timeout(Duration::from_millis(5));
                }
            })
            .map_err(|source| ShellError::Io {
                path: "publisher thread".into(),
                source,
            })?;
        Ok(Self {
            slot,
            done,
            errors,
            superseded: 0,
            thread: Some(thread),
        })
    }

    /// Hands `s` over (no lock, no allocation) and wakes the publisher.
    fn send(&mut self, s: StateSample) {
        if self.slot.force_push(s).is_some() {
            self.superseded += 1;
        }
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
    }

    /// Sends what is left, stops the thread; returns the put times.
    fn finish(mut self) -> Hist {
        self.done.store(true, Ordering::Release);
        match self.thread.take() {
            Some(t) => {
                t.thread().unpark();
                t.join().unwrap_or_else(|_| Hist::new())
            }
            None => Hist::new(),
        }
    }
}

struct SideLoop {
    role: Role,
    /// To tell a lost router from a departed emulator.
    session: Session,
    /// The session was connected to a router when the run started.
    had_router: bool,
    cfg: SideConfig,
    clock: WallClock,
    events: Events,
    /// Realtime: the judged inbox.
    inlet: Option<Arc<Inlet>>,
    /// The control key, judged in its callback.
    control: Arc<Control>,
    publisher: Arc<Publisher<'static>>,
    info: Arc<Mutex<RunInfo>>,
    shutdown: Shutdown,
    side: Side,
    /// The log, streamed to disk as the run goes.
    writer: CsvWriter,
    link: LinkStats,
    interrupted: bool,
    /// The epoch of the start message we accepted (`None` before it).
    epoch_unix_ns: Option<u64>,
    loop_stats: Option<LoopStats>,
    e2e: Option<E2e>,
    wall_s: f64,
    /// Data that arrived before the start message.
    pending: Vec<Event>,
    /// Lockstep: where the time went.
    lockstep_time: Option<LockstepTime>,
    /// `Rows` messages the log writer published for observers.
    log_messages: Arc<AtomicU64>,
}

impl SideLoop {
    fn name(&self) -> &'static str {
        Participant::from(self.role).as_str()
    }

    fn epoch(&self) -> u64 {
        self.epoch_unix_ns.unwrap_or(0)
    }

    fn run(&mut self) -> Result<(), ShellError> {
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

    fn stopped(&mut self, reason: StopReason) -> Result<(), ShellError> {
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
    fn log_row(&mut self, wait: bool) {
        if let Some(row) = self.side.log.last_row() {
            if wait {
                self.writer.push_waiting(row);
            } else {
                self.writer.push(row);
            }
        }
        self.side.log.clear();
    }

    /// Lockstep: sends `samples` (consecutive) as [`codec::States`] messages, saying how
    /// many step-order messages this side has taken.
    fn publish_samples(
        &self,
        samples: &[StateSample],
        orders: u64,
        time: &mut LockstepTime,
    ) -> Result<(), ShellError> {
        let layout = self.side.layout();
        for chunk in samples.chunks(codec::max_samples(layout)) {
            let t0 = Instant::now();
            let m = codec::States {
                first: chunk[0].seq,
                t_s: chunk[0].t_s,
                layout,
                orders,
                samples: chunk.to_vec(),
            };
            let b = codec::encode_states(&m).map_err(|e| ShellError::Internal(e.to_string()))?;
            let t1 = LockstepTime::lap(&mut time.encode_s, t0);
            put(&self.publisher, b)?;
            LockstepTime::lap(&mut time.put_s, t1);
            time.messages_out += 1;
        }
        Ok(())
    }

    fn lockstep(&mut self) -> Result<(), ShellError> {
        let steps = self.cfg.run.scenario.steps();
        let mut progress = Progress::new(self.name(), steps, self.cfg.run.scenario.dt_s);
        let mut intake = Intake::default();
        let mut time = LockstepTime::default();
        // Samples the emulator has not said it has (sent again after a silence); each batch
        // of ticks run adds its samples, sent at once.
        let mut unacked: Vec<StateSample> = vec![self.side.sample()];
        self.publish_samples(&unacked, 0, &mut time)?;
        let mut last = Instant::now();
        let mut resent_at = Instant::now();
        let pending = std::mem::take(&mut self.pending);
        let mut pending = pending.into_iter();
        let result = loop {
            if self.side.step_index() >= steps {
                break Ok(());
            }
            if self.shutdown.is_requested() {
                self.interrupted = true;
                break Ok(());
            }
            if let Some(r) = self.control.stop() {
                break self.stopped(r);
            }
            let t0 = Instant::now();
            let next = pending
                .next()
                .map(Ok)
                .unwrap_or_else(|| session::recv_spinning(&self.events.rx, LOCKSTEP_SPIN, SLICE));
            let t1 = LockstepTime::lap(&mut time.wait_s, t0);
            let ev = match next {
                Ok(e) => e,
                Err(RecvTimeoutError::Timeout) => {
                    if last.elapsed() > self.cfg.run.stall_timeout {
                        break Err(ShellError::Timeout(format!(
                            "no step order for {:?} at step {}: the emulator is gone or stalled",
                            self.cfg.run.stall_timeout,
                            self.side.step_index()
                        )));
                    }
                    if last.elapsed() > LOCKSTEP_RESEND && resent_at.elapsed() > LOCKSTEP_RESEND {
                        if let Err(e) = self.publish_samples(&unacked, intake.orders(), &mut time) {
                            break Err(e);
                        }
                        self.link.resent += 1;
                        resent_at = Instant::now();
                    }
                    continue;
                }
                Err(RecvTimeoutError::Disconnected) => {
                    break Err(ShellError::Internal("event queue closed".into()))
                }
            };
            let decoded = match ev {
                Event::Data { bytes, .. } => {
                    time.messages_in += 1;
                    codec::decode(&bytes)
                }
                Event::Presence(Participant::Emulator, false) => {
                    // Nothing can drive the run any more: end now, not at the stall timeout.
                    break Err(ShellError::Lost(format!(
                        "{} at step {}",
                        session::departure_cause(&self.session, "the emulator", self.had_router),
                        self.side.step_index()
                    )));
                }
                Event::Presence(..) => continue,
            };
            let t2 = LockstepTime::lap(&mut time.decode_s, t1);
            let m = match decoded {
                Ok(Message::Steps(m)) => m,
                Ok(_) => {
                    self.link.wrong_kind += 1;
                    continue;
                }
                Err(e) => {
                    count_rejection(&mut self.side.rx, &e);
                    continue;
                }
            };
            let received = m.received;
            let taken = intake.take(m, self.side.step_index());
            let t3 = LockstepTime::lap(&mut time.decode_s, t2);
            let ticks = match taken {
                Taken::Run(ticks) => ticks,
                Taken::Copy | Taken::Gap | Taken::WrongTick => {
                    self.link.unexpected_steps += 1;
                    continue;
                }
            };
            unacked.retain(|s| s.seq >= received);
            let fresh = unacked.len();
            for o in &ticks {
                if let Some(b) = o.bound_s {
                    self.side.incoming_bound(self.side.time(), b);
                }
                for d in &o.deliveries {
                    self.side.receive(d);
                }
                self.side.step();
                self.log_row(true);
                unacked.push(self.side.sample());
            }
            LockstepTime::lap(&mut time.work_s, t3);
            if ticks.is_empty() {
                continue;
            }
            tracing::trace!(k = ticks[0].k, ticks = ticks.len(), "steps");
            if let Err(e) = self.publish_samples(&unacked[fresh..], intake.orders(), &mut time) {
                break Err(e);
            }
            last = Instant::now();
            progress.tick(self.side.step_index());
            // A restarted emulator asks: a lockstep run under way cannot resume.
            if let Ok(mut i) = self.info.lock() {
                i.seq = self.side.step_index();
            }
        };
        self.lockstep_time = Some(time);
        result
    }

    fn realtime(&mut self) -> Result<(), ShellError> {
        let scn = &self.cfg.run.scenario;
        let steps = scn.steps();
        let dt_ns = scn.dt_ns();
        let epoch = self.epoch();
        let Some(inlet) = self.inlet.clone() else {
            return Err(ShellError::Internal(
                "a realtime side without an inlet".into(),
            ));
        };
        let mut progress = Progress::new(self.name(), steps, scn.dt_s);
        let mut e2e = E2e::default();
        let mut deadlines = Deadlines::new(dt_ns);
        let mut stop = None;
        let mut outbox = Outbox::start(self.publisher.clone())?;
        let _awake = self
            .cfg
            .run
            .keep_cpus_awake
            .then(crate::clock::KeepAwake::start)
            .flatten();
        let priority = crate::clock::try_realtime_priority(crate::clock::LOOP_PRIORITY);
        match &priority {
            Ok(()) => tracing::info!("control loop on SCHED_FIFO"),
            Err(e) => tracing::info!(reason = %e, "control loop at normal priority"),
        }
        while self.side.step_index() < steps {
            let k = self.side.step_index();
            let deadline_ns = epoch.saturating_add(k.saturating_mul(dt_ns));
            let deadline = self.clock.instant_of(deadline_ns);
            // Long waits (before the epoch) in slices, so a signal is seen.
            loop {
                if self.shutdown.is_requested() {
                    self.interrupted = true;
                    break;
                }
                let left = deadline.saturating_duration_since(Instant::now());
                if left <= Duration::from_millis(30) {
                    break;
                }
                std::thread::sleep(left - Duration::from_millis(25));
            }
            if self.interrupted {
                break;
            }
            let start = self.clock.sleep_until(deadline);
            let t = self.side.time();
            if deadlines.started(deadline_ns, self.clock.unix_ns_of(start), t) {
                tracing::debug!(k, "missed deadline");
            }
            // Our sample first: it is the one the peer waits for.
            let put_at = Instant::now();
            outbox.send(self.side.sample());
            deadlines.published(put_at.elapsed().as_nanos() as u64);
            // Bounded work whatever arrived: one stop flag, at most one sample.
            if let Some(r) = self.control.stop() {
                stop = Some(r);
                break;
            }
            // The emulator's bounds (a handful per change at most, bounded per tick).
            for _ in 0..4 {
                let Some(b) = inlet.take_bound() else { break };
                self.side.incoming_bound(t, b.bound_s);
                e2e.phase(b.t_s, b.bound_s);
            }
            if let Some(a) = inlet.take() {
                let since_ns = a.at_unix_ns.saturating_sub(epoch);
                let was_safe = self.side.in_safe();
                if self.side.receive_at(&a.sample, since_ns as f64 / 1e9) == Reception::Accepted {
                    let sample_ns = (a.sample.t_s * 1e9).max(0.0) as u64;
                    e2e.record(a.sample.t_s, since_ns.saturating_sub(sample_ns));
                    if was_safe && !self.side.in_safe() {
                        tracing::info!(t, "remote samples are back");
                    }
                }
            }
            let was_safe = self.side.in_safe();
            self.side.step();
            if self.side.in_safe() && !was_safe {
                tracing::warn!(
                    t,
                    "remote sample too old: safe behaviour (e = ė = 0) until fresh samples return"
                );
            }
            self.log_row(false);
            tracing::trace!(k, "step");
            deadlines.took(start.elapsed().as_nanos() as u64);
            progress.tick(self.side.step_index());
            if self.shutdown.is_requested() {
                self.interrupted = true;
                break;
            }
        }
        let superseded = outbox.superseded;
        let errors = outbox.errors.load(Ordering::Relaxed);
        let put_time = outbox.finish();
        self.link.send_superseded += superseded;
        self.link.put_errors += errors;
        let mut stats = deadlines.stats(priority.is_ok());
        stats.put_us = put_time.quantiles_us();
        self.loop_stats = Some(stats);
        self.e2e = Some(e2e);
        match stop {
            Some(r) => self.stopped(r),
            None => Ok(()),
        }
    }

    /// Writes the log and the report, whatever state the run ended in.
    fn finish(
        mut self,
        out: &std::path::Path,
        ended_early: Option<String>,
        clock_offset: Option<crate::clocksync::ClockOffset>,
    ) -> Result<SideReport, ShellError> {
        self.link.queue_overflow = self.events.overflowed();
        self.link.control_ignored += self.control.ignored();
        let c = self.control.rx.snapshot();
        self.side.rx.undecodable += c.undecodable;
        self.side.rx.non_finite += c.non_finite;
        if let Some(inlet) = &self.inlet {
            self.side.rx = crate::ingress::combine(self.side.rx, &inlet.rx);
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
            diverged_at_s: self.side.diverged_at,
            rx: self.side.rx,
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

/// Most segments of the end-to-end delay a side keeps (later changes share the last).
const E2E_SEGMENTS: usize = 256;

/// Realtime end-to-end delay (arrival − sample time) of the accepted samples, overall and
/// split at each bound the emulator sent after the first, by the samples' send time.
#[derive(Debug, Default)]
struct E2e {
    all: Hist,
    segments: Vec<(f64, Hist)>,
    /// The last bound received (the emulator repeats them: only a new value splits).
    bound_s: Option<f64>,
}

impl E2e {
    /// A bound for tick time `from_s` arrived: a new segment from then on if it differs
    /// from the one before (the first one starts none).
    fn phase(&mut self, from_s: f64, bound_s: f64) {
        let previous = self.bound_s.replace(bound_s);
        if previous.is_none_or(|b| b == bound_s) || self.segments.len() >= E2E_SEGMENTS {
            return;
        }
        if self.segments.is_empty() {
            // Everything recorded so far was sent before this first change.
            self.segments.push((0.0, self.all.clone()));
        }
        self.segments.push((from_s, Hist::new()));
    }

    fn record(&mut self, sample_t_s: f64, ns: u64) {
        self.all.record_ns(ns);
        if let Some(i) = self.segments.iter().rposition(|(a, _)| *a <= sample_t_s) {
            self.segments[i].1.record_ns(ns);
        }
    }

    fn segments(&self) -> Vec<crate::report::E2eSegment> {
        self.segments
            .iter()
            .map(|(from_s, h)| crate::report::E2eSegment {
                from_s: *from_s,
                delay_ms: h.quantiles_ms(),
            })
            .collect()
    }
}
