//! teleop-channel-emulator: the network between master and slave.
//!
//! It subscribes to both sides' state keys, runs each message through the same
//! [`Network`] (two seeded [`teleop_common::channel::Impairment`]s) as `teleop sim`, and
//! publishes what comes out on the peer's inbox key.
//!
//! - **Lockstep** (`--clock sim`): the emulator drives the run through
//!   [`Lookahead`]: each side's samples go into its direction in order as they come, and
//!   each side is issued every tick the channel's smallest delay allows (with its bound
//!   and deliveries), packed into `Steps` messages; the side runs them (and any others
//!   already waiting) and answers with its samples in a `States` message. With a bound of
//!   0 a side's tick j waits for the other's sample j, which exists after the other's tick
//!   j − 1: the sides settle at about two ticks per round trip. The logs equal `teleop sim`'s.
//! - **Realtime**: it announces a start epoch (UNIX ns, `--start-lead-ms` ahead), stamps
//!   each arriving sample with its arrival time since the epoch (the Zenoh callback judges
//!   it, [`teleop_shell::ingress`]: only samples newer than every one before from that
//!   side pass, so a flood of stale or forged ones costs the release loop nothing), pushes it into the
//!   impairment, and a release loop on an OS thread (sleep, then spin) publishes every
//!   delivery at its delivery time. Restarted in the middle of a realtime run, it asks the
//!   sides for the run's epoch and carries on (with fresh impairment state).
//!
//! - **Changes during the run**: the scenario's `[[channel.schedule]]` and live changes
//!   (queries on `teleop/<run>/channel/set`, answered by the loop, which owns the channel;
//!   `.../channel/config` shows it) apply through [`Network::apply_due`] at their ticks;
//!   each side gets the bound of its incoming direction for the safe behaviour (lockstep:
//!   in the step orders, at its tick; realtime: as a `Bound` message at once and every
//!   `BOUND_REPEAT`). A live change applies in lockstep at
//!   [`Lookahead::live_tick`], the first tick nothing was issued or pushed for.
//!
//! It writes `channel.json` ([`EmulatorReport`]) when it ends.
//!
//! Files: this one sets the run up and holds `Emulator`'s state, its start, stop and
//! report; `lockstep.rs` and `realtime.rs` are the two clocks' loops; `release.rs` is what
//! goes out in real time (each delivery at its time, the bounds, their counts);
//! `control.rs` answers the live-control queries; `start.rs` waits for the sides and
//! starts the run (or joins the one going on).

mod arrivals;
mod control;
mod lockstep;
mod realtime;
mod release;
mod start;

use anyhow::Context;
use crossbeam_queue::ArrayQueue;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_common::admit::{self, Implausible};
use teleop_common::channel::schedule;
use teleop_common::channel::Delivery as Delivered;
use teleop_common::channel::Network;
use teleop_common::codec::Bound;
use teleop_common::codec::{self, ClockKind, Message, RunInfo, Stop, StopReason};
use teleop_common::lookahead::{self, Lookahead, Offered};
use teleop_common::msg::StateSample;
use teleop_common::side::RxStats;
use teleop_common::stats::Hist;
use teleop_common::who::{Participant, Role};
use teleop_shell::args::EmulatorConfig;
use teleop_shell::clock::{WallClock, SPIN_MARGIN};
use teleop_shell::ingress::{Handover, Inlet};
use teleop_shell::progress::Progress;
use teleop_shell::protocol::{check_run_info, count_rejection, LOCKSTEP_RESEND};
use teleop_shell::report::{
    write_json, ChannelStatus, EmulatorReport, LinkStats, LockstepTime, ReleaseStats,
    EMULATOR_JSON, STATUS_EVERY,
};
use teleop_shell::session::{self, announce, put, Delivery, Event, Events};
use teleop_shell::shutdown::Shutdown;
use teleop_shell::ShellError;
use zenoh::pubsub::Publisher;
use zenoh::query::{Query, QueryTarget};
use zenoh::{Session, Wait};

const SLICE: Duration = Duration::from_millis(50);

/// Lockstep: most ticks issued to a side at once (a batch goes out as several messages
/// when its deliveries need it).
const MAX_BATCH_TICKS: u64 = 1000;

/// Lockstep: a side issued ticks whose samples have not come back, this many or more, is
/// issued no more until they have (its ticks run since then are issued together). Topped
/// up while it runs, a side runs both orders before it answers: its peer, which waits for
/// those samples, then idles meanwhile, and the two sides take turns instead of running
/// side by side (paper-free, 0.5 s each way: turns of about 1000 ticks each instead of
/// rounds of 500 together). Below it (short delays, the per-tick exchange) a side is
/// topped up at once, so it does not wait a round trip for its next tick.
const HOLD_BACKLOG_TICKS: u64 = 100;

/// After the run, how long the emulator waits for the sides to leave when an observer
/// subscribes (their last log rows reach it through the emulator).
const OBSERVER_LINGER: Duration = Duration::from_secs(2);

/// Lockstep, without an observer: how long after the run the emulator waits for teleop's
/// own sides to leave (they close within milliseconds of their last step).
const SIDES_LINGER: Duration = Duration::from_millis(500);

/// Realtime: how long after the run the emulator waits for the sides' last samples, to
/// count them (`rx.after_end`).
const AFTER_END_WAIT: Duration = Duration::from_millis(50);

/// Live-control queries that may wait for the loop; more are refused as busy.
const QUERIES_WAITING: usize = 16;

/// Realtime: the emulator repeats the bounds this often (a side that missed one, or a
/// restarted emulator, is back in step within this time).
const BOUND_REPEAT: Duration = Duration::from_secs(1);

/// Realtime: admitted samples a side's inlet holds before the release loop takes them
/// (4 s at 1 kHz; the loop takes them within a millisecond).
const INLET_CAPACITY: usize = 4096;

/// Runs the emulator until the run ends, then writes `channel.json` into the out dir.
pub async fn run(
    cfg: EmulatorConfig,
    session: Session,
    shutdown: Shutdown,
) -> anyhow::Result<EmulatorReport> {
    let run = &cfg.run;
    let clock = WallClock::new();
    // The channel (delay trace included) is checked before anything is written.
    let net = Network::new(&run.scenario).context("building the channel")?;
    std::fs::create_dir_all(&run.out).with_context(|| format!("creating {}", run.out.display()))?;
    let delivery = match run.clock {
        ClockKind::Sim => Delivery::Reliable,
        ClockKind::Realtime => Delivery::NeverBlock,
    };
    let mut events = Events::new();
    // Realtime: each side's samples are judged in the callback into a FIFO (`ingress`);
    // lockstep: every message, in order, through the queue.
    let joints = run.scenario.joints()?;
    // Lockstep takes no sample through an inlet (only their zero counters reach the
    // report): a queue of one, not thousands of slots to fault in before the sides can join.
    let capacity = match run.clock {
        ClockKind::Realtime => INLET_CAPACITY,
        ClockKind::Sim => 1,
    };
    let inlet = || {
        Arc::new(Inlet::new(
            run.scenario.dt_s,
            run.scenario.controller.kind.layout(),
            joints,
            Handover::Fifo(capacity),
        ))
    };
    let inlets = [inlet(), inlet()];
    for (role, inlet) in [Role::Master, Role::Slave].into_iter().zip(&inlets) {
        match run.clock {
            ClockKind::Realtime => {
                events
                    .inlet(&session, run.run_id.state(role), inlet.clone(), clock)
                    .await?
            }
            ClockKind::Sim => {
                events
                    .data(&session, run.run_id.state(role), role.into(), clock)
                    .await?
            }
        }
    }
    events.presence(&session, &run.run_id, clock).await?;
    let to_master = session::publisher(&session, run.run_id.inbox(Role::Master), delivery).await?;
    let to_slave = session::publisher(&session, run.run_id.inbox(Role::Slave), delivery).await?;
    // Whether each side's subscription is known, kept by Zenoh's matching callbacks so the
    // release loop reads an atomic, not the routing tables (to slave, to master).
    let subscribed = [
        session::matching_flag(&to_slave).await?,
        session::matching_flag(&to_master).await?,
    ];
    let control = session::publisher(&session, run.run_id.control(), Delivery::Reliable).await?;
    let status =
        session::observer_publisher(&session, run.run_id.channel_stats(), delivery).await?;
    // Live control: the queries wait in a small queue for the loop, which owns the channel.
    let queries: Arc<ArrayQueue<Query>> = Arc::new(ArrayQueue::new(QUERIES_WAITING));
    let loop_thread: Arc<std::sync::OnceLock<std::thread::Thread>> = Arc::default();
    let mut queryables = Vec::new();
    for key in [run.run_id.channel_config(), run.run_id.channel_set()] {
        let (q, wake) = (queries.clone(), loop_thread.clone());
        let qa = session
            .declare_queryable(key.clone())
            .callback(move |query| {
                if let Err(query) = q.push(query) {
                    let _ = query
                        .reply_err("the emulator is busy with other changes: try again")
                        .wait();
                } else if let Some(t) = wake.get() {
                    t.unpark();
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("declaring {key}: {e}"))?;
        queryables.push(qa);
    }
    // The sides' clock-offset exchanges, answered in the callback (`clocksync`).
    let answers_clock = clock;
    let clock_queryable = session
        .declare_queryable(run.run_id.clock())
        .callback(move |q| {
            let now = answers_clock.now_unix_ns();
            let request = q
                .payload()
                .map(|p| p.to_bytes().into_owned())
                .unwrap_or_default();
            match teleop_shell::clocksync::answer(&request, now) {
                Some(reply) => {
                    let key = q.key_expr().clone();
                    if let Err(e) = q.reply(key, reply.to_vec()).wait() {
                        tracing::debug!(error = %e, "cannot answer a clock query");
                    }
                }
                None => {
                    let _ = q.reply_err("a clock query carries 8 bytes (t1)").wait();
                }
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("declaring the clock queryable: {e}"))?;
    queryables.push(clock_queryable);
    let _token = announce(&session, &run.run_id, Participant::Emulator).await?;
    tracing::info!(run_id = %run.run_id, clock = ?run.clock, "waiting for master and slave");

    let (tx, rx) = tokio::sync::oneshot::channel();
    let mut emu = Emulator {
        cfg: cfg.clone(),
        clock,
        session: session.clone(),
        events,
        inlets,
        to_master,
        to_slave,
        control,
        status,
        shutdown,
        la: Lookahead::with_network(net, &run.scenario, cfg.lookahead_ticks),
        epoch_unix_ns: 0,
        resumed_at_s: None,
        ticks: 0,
        interrupted: false,
        rx_from: [RxStats::default(); 2],
        link: LinkStats::default(),
        lateness: [Hist::new(), Hist::new()],
        pending: Vec::new(),
        realtime_priority: false,
        their_fingerprints: Vec::new(),
        queries,
        live_refused: Vec::new(),
        lockstep_time: LockstepTime::default(),
        had_router: false,
        released: [(0, 0); 2],
        release_batches: [0; 2],
        burst: Vec::new(),
        subscribed,
        arrivals: [0, 1].map(|_| arrivals::Arrivals::new(run.scenario.dt_ns())),
    };
    std::thread::Builder::new()
        .name("emulator-loop".into())
        .spawn(move || {
            let _ = loop_thread.set(std::thread::current());
            let r = emu.run();
            let _ = tx.send((emu, r));
        })
        .context("spawning the emulator thread")?;
    let (mut emu, result) = rx.await.context("the emulator loop panicked")?;
    tracing::debug!("the loop ended");
    emu.count_after_end();
    drop(queryables);
    // A query that came as the run ended gets an answer, not a timeout.
    while let Some(q) = emu.queries.pop() {
        let _ = q.reply_err("the run has ended: nothing was changed").wait();
    }
    let report = emu.report();
    write_json(&run.out.join(EMULATOR_JSON), &report)?;
    tracing::debug!("report written");
    // With an observer (`teleop view`) connected through us, stay until the sides have
    // gone: their last log rows, published as they finish, travel through this process.
    // After a lockstep run stay as well until teleop's own sides have gone, a shorter
    // while: a session that closed first sends them reconnecting to its port while they
    // finish their logs and close.
    let (linger, poll, wait_for) = if session::matches(&emu.status) {
        (
            OBSERVER_LINGER,
            Duration::from_millis(2),
            vec![Role::Master, Role::Slave],
        )
    } else if run.clock == ClockKind::Sim && result.is_ok() {
        let own = [Role::Master, Role::Slave]
            .into_iter()
            .filter(|r| !cfg.external.contains(r))
            .collect();
        (SIDES_LINGER, Duration::from_micros(200), own)
    } else {
        (Duration::ZERO, Duration::ZERO, Vec::new())
    };
    let until = Instant::now() + linger;
    while Instant::now() < until
        && wait_for
            .iter()
            .any(|r| emu.events.is_present(Participant::from(*r)))
    {
        std::thread::sleep(poll);
    }
    result?;
    Ok(report)
}

struct Emulator {
    cfg: EmulatorConfig,
    clock: WallClock,
    session: Session,
    events: Events,
    /// Realtime: the judged samples of master and slave.
    inlets: [Arc<Inlet>; 2],
    to_master: Publisher<'static>,
    to_slave: Publisher<'static>,
    control: Publisher<'static>,
    /// The channel's counters for observers ([`ChannelStatus`]).
    status: Publisher<'static>,
    shutdown: Shutdown,
    /// The channel, and in lockstep how far each side has been issued.
    la: Lookahead,
    epoch_unix_ns: u64,
    resumed_at_s: Option<f64>,
    ticks: u64,
    interrupted: bool,
    /// From master, from slave.
    rx_from: [RxStats; 2],
    link: LinkStats,
    /// Release lateness to slave, to master.
    lateness: [Hist; 2],
    /// Data that came before the run was set up.
    pending: Vec<Event>,
    /// The release loop got SCHED_FIFO.
    realtime_priority: bool,
    /// Scenario fingerprints the sides answered with that differ from ours: a stop for a
    /// mismatched start carries each of them too, so every side ends at once.
    their_fingerprints: Vec<u64>,
    /// Live-control queries waiting for the loop.
    queries: Arc<ArrayQueue<Query>>,
    /// Live changes refused, with why.
    live_refused: Vec<String>,
    /// Lockstep: where the time went.
    lockstep_time: LockstepTime,
    /// The session was connected to a router when the run started.
    had_router: bool,
    /// To slave, to master: messages put, and of them those put while the receiving
    /// side's subscription was known (matched).
    released: [(u64, u64); 2],
    /// To slave, to master: `States` batches released (several samples due at once).
    release_batches: [u64; 2],
    /// The samples due at once, reused (realtime).
    burst: Vec<StateSample>,
    /// To slave, to master: the receiving side's subscription is known now.
    subscribed: [Arc<AtomicBool>; 2],
    /// Realtime: from master, from slave, how the samples arrived.
    arrivals: [arrivals::Arrivals; 2],
}

impl Emulator {
    fn mine(&self) -> RunInfo {
        let scn = &self.cfg.run.scenario;
        RunInfo {
            seq: 0,
            t_s: 0.0,
            epoch_unix_ns: self.epoch_unix_ns,
            fingerprint: codec::fingerprint(&scn.to_toml()),
            steps: scn.steps(),
            dt_ns: scn.dt_ns(),
            clock: self.cfg.run.clock,
        }
    }

    fn run(&mut self) -> Result<(), ShellError> {
        // One deadline for the whole start: the sides' own start timeouts begin later, so
        // the emulator's diagnosis (who is missing, who does not answer) comes first.
        let deadline = Instant::now() + self.cfg.run.start_timeout;
        if !self.wait_for_sides(deadline)? {
            return Ok(());
        }
        let r = self
            .start(deadline)
            .and_then(|started| match (started, self.cfg.run.clock) {
                (false, _) => Ok(()),
                (true, ClockKind::Sim) => self.lockstep(),
                (true, ClockKind::Realtime) => self.realtime(),
            });
        self.publish_status(self.ticks, true);
        if let Err(e) = &r {
            tracing::error!(error = %e, "stopping the run");
            self.stop(StopReason::Failed);
        }
        r
    }

    /// Realtime: counts the samples that came after the run's end (a side's last ones,
    /// sent at the end and late by a host stall), waiting a moment for them: they are no
    /// delivery, but nothing that arrived goes uncounted.
    fn count_after_end(&mut self) {
        if self.cfg.run.clock != ClockKind::Realtime || self.interrupted {
            return;
        }
        let last = self.cfg.run.scenario.steps();
        let until = Instant::now() + AFTER_END_WAIT;
        loop {
            for (i, inlet) in self.inlets.iter().enumerate() {
                while inlet.take().is_some() {
                    self.rx_from[i].after_end += 1;
                }
            }
            let all = self
                .rx_from
                .iter()
                .all(|r| r.accepted + r.after_end >= last);
            if all || Instant::now() >= until {
                return;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Publishes the channel's counters so far for observers, if one subscribes.
    fn publish_status(&self, tick: u64, end: bool) {
        if !session::matches(&self.status) {
            return;
        }
        let s = ChannelStatus {
            tick,
            t_s: tick as f64 * self.cfg.run.scenario.dt_s,
            end,
            to_slave: self.la.net.to_slave.stats(),
            to_master: self.la.net.to_master.stats(),
            changes: self.la.net.applied().to_vec(),
        };
        match serde_json::to_vec(&s) {
            Ok(b) => {
                if let Err(e) = put(&self.status, b) {
                    tracing::debug!(error = %e, "cannot publish the channel status");
                }
            }
            Err(e) => tracing::debug!(error = %e, "channel status not serialisable"),
        }
    }

    /// Sends `Stop` for this run (our fingerprint and epoch; see `teleop_common::admit`),
    /// and one per mismatched fingerprint a side reported, so that side stops too.
    fn stop(&self, reason: StopReason) {
        let ours = self.mine().fingerprint;
        for fingerprint in std::iter::once(ours).chain(self.their_fingerprints.iter().copied()) {
            let s = Stop {
                seq: self.ticks,
                t_s: 0.0,
                reason,
                epoch_unix_ns: self.epoch_unix_ns,
                fingerprint,
            };
            if let Err(e) = put(&self.control, codec::encode_stop(&s)) {
                tracing::warn!(error = %e, "cannot send the stop message");
            }
        }
    }

    fn report(&self) -> EmulatorReport {
        let mut link = self.link;
        link.queue_overflow = self.events.overflowed();
        let mut rx_from = self.rx_from;
        let realtime = self.cfg.run.clock == ClockKind::Realtime;
        if realtime {
            for (rx, inlet) in rx_from.iter_mut().zip(&self.inlets) {
                *rx = teleop_shell::ingress::combine(*rx, &inlet.rx);
                link.wrong_kind += inlet.rx.wrong_kind.load(Ordering::Relaxed);
                link.before_start += inlet.rx.before_start.load(Ordering::Relaxed);
                link.queue_overflow += inlet.rx.overflow.load(Ordering::Relaxed);
            }
        }
        EmulatorReport {
            clock: self.cfg.run.clock,
            run_id: self.cfg.run.run_id.to_string(),
            epoch_unix_ns: self.epoch_unix_ns,
            resumed_at_s: self.resumed_at_s,
            ticks: self.ticks,
            interrupted: self.interrupted,
            channel_to_slave: self.la.net.to_slave.stats(),
            channel_to_master: self.la.net.to_master.stats(),
            release_to_slave: self.release_stats(0),
            release_to_master: self.release_stats(1),
            rx_from_master: rx_from[0],
            rx_from_slave: rx_from[1],
            link,
            lost: teleop_shell::report::departures(&self.events.departures(), self.epoch_unix_ns),
            changes: self.la.net.applied().to_vec(),
            live_refused: self
                .live_refused
                .iter()
                .chain(self.la.net.refused())
                .cloned()
                .collect(),
            lookahead: (self.cfg.run.clock == ClockKind::Sim).then(|| self.la.stats()),
            lockstep_time: (self.cfg.run.clock == ClockKind::Sim).then_some(self.lockstep_time),
            fingerprint: teleop_shell::report::fingerprint_hex(&self.cfg.run.scenario),
            external: self.cfg.external.clone(),
            arrivals_from_master: realtime.then(|| self.arrivals[0].stats()),
            arrivals_from_slave: realtime.then(|| self.arrivals[1].stats()),
        }
    }
}
