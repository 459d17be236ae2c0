//! Zenoh sessions, presence and message plumbing shared by the three processes.
//!
//! Lessons that shaped this module:
//! - a put sent before the remote subscriber's declaration has arrived is silently
//!   dropped, so every process declares its subscribers and queryables *before* its
//!   liveliness token: once a peer's token is seen, its subscribers are known too;
//! - a subscriber whose channel nobody reads stalls the whole session, so subscribers use
//!   callbacks that copy into bounded queues with `try_send` and count what overflows;
//! - the 1 kHz loops run on OS threads and use the synchronous API (`.wait()`).

use crate::args::ZenohArgs;
use crate::ShellError;
use std::collections::HashSet;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use teleop_common::keys::RunId;
use teleop_common::who::Participant;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// Default endpoint of the emulator in the router-less setup.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// Capacity of each receive queue, messages (a few seconds of traffic at 1 kHz).
pub const QUEUE_CAPACITY: usize = 8192;

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".into())
}

fn set(c: &mut zenoh::Config, key: &str, json5: &str) -> Result<(), ShellError> {
    c.insert_json5(key, json5)
        .map_err(|e| ShellError::Zenoh(format!("config {key} = {json5}: {e}")))
}

/// Reads a Zenoh configuration file as `zenoh::Config::from_file` does. A `.json5` or
/// `.json` file that is plain JSON after its leading `//` comment lines (what `teleop
/// creds` and `teleop certs` write) is read with a JSON parser: Zenoh's JSON5 reader took
/// about 1.5 ms for the emulator's 12 KB access-control list, on the path every run
/// starts on, and JSON is JSON5. Any other file, one that names plugins (whose external
/// configuration files only Zenoh's reader loads) and one Zenoh finds invalid go through
/// `from_file`, so the errors are Zenoh's.
pub fn read_config_file(p: &std::path::Path) -> Result<zenoh::Config, ShellError> {
    let json_named = p
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e == "json5" || e == "json");
    if json_named {
        if let Some(c) = std::fs::read_to_string(p)
            .ok()
            .and_then(|t| plain_json_config(&t))
        {
            return Ok(c);
        }
    }
    zenoh::Config::from_file(p)
        .map_err(|e| ShellError::Zenoh(format!("reading {}: {e}", p.display())))
}

/// [`read_config_file`]'s JSON path: the configuration in `text` if it is plain JSON after
/// its leading `//` comment lines, names no plugins and is valid; None otherwise.
pub(crate) fn plain_json_config(text: &str) -> Option<zenoh::Config> {
    let mut body = text.trim_start();
    while body.starts_with("//") {
        body = body.split_once('\n').map_or("", |(_, r)| r).trim_start();
    }
    let v = serde_json::from_str::<serde_json::Value>(body).ok()?;
    if !v.is_object() || v.get("plugins").is_some() {
        return None;
    }
    zenoh::Config::from_deserializer(v).ok()
}

/// The Zenoh configuration of `who`: the file if given (which must be secure unless
/// `--insecure`), else, with `--insecure` only, the router-less defaults; then
/// `--listen`/`--connect` on top.
pub fn zenoh_config(z: &ZenohArgs, who: Participant) -> Result<zenoh::Config, ShellError> {
    let mut c = match &z.zenoh_config {
        Some(p) => read_config_file(p)?,
        None if !z.insecure => {
            return Err(ShellError::Arg {
                name: "--zenoh-config",
                message: format!(
                    "no credentials: a run is authenticated by default. Make them with `teleop creds --out DIR --run-id RUN` and start the {} with --zenoh-config DIR/{}.json5 (`teleop up` does this for you), or pass --insecure for a run without authentication",
                    who.as_str(),
                    who.as_str()
                ),
            });
        }
        None => insecure_defaults(who)?,
    };
    if !z.listen.is_empty() {
        set(&mut c, "listen/endpoints", &json_list(&z.listen))?;
    }
    if !z.connect.is_empty() {
        set(&mut c, "connect/endpoints", &json_list(&z.connect))?;
    }
    if z.insecure {
        eprintln!(
            "teleop-{}: --insecure: no authentication, no access control; anyone who can reach this process's endpoints can join the run",
            who.as_str()
        );
    } else if let Err(why) = crate::security::check_secure(&c) {
        let file = z
            .zenoh_config
            .as_ref()
            .map_or(String::new(), |p| format!(" {}", p.display()));
        return Err(ShellError::Arg {
            name: "--zenoh-config",
            message: format!(
                "the Zenoh configuration{file} is not secure: {why}. Use the files `teleop creds --out DIR --run-id RUN` (or `teleop certs`) writes, or pass --insecure"
            ),
        });
    }
    Ok(c)
}

fn set_tx_queue(c: &mut zenoh::Config) -> Result<(), ShellError> {
    set(
        c,
        "transport/link/tx/queue/size/real_time",
        &crate::transport::TX_QUEUE_REAL_TIME.to_string(),
    )
}

/// Today's router-less configuration without authentication (`--insecure`).
fn insecure_defaults(who: Participant) -> Result<zenoh::Config, ShellError> {
    let mut c = zenoh::Config::default();
    set(&mut c, "mode", "\"peer\"")?;
    // Multicast scouting does not work everywhere (containers, CI): explicit
    // endpoints only. Gossip stays on (zenoh wants it to de-duplicate) but
    // connects to nobody, so the sides never link to each other.
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/autoconnect", "[]")?;
    // The stock transport (no `lowlatency`, QoS on), which a stock Zenoh client or
    // zenohd also speaks: a link whose ends disagree on it loses the stream silently.
    set_tx_queue(&mut c)?;
    set(
        &mut c,
        "connect/retry",
        &crate::transport::connect_retry().to_string(),
    )?;
    let (listen, connect) = match who {
        Participant::Emulator => (vec![DEFAULT_ENDPOINT.to_string()], vec![]),
        _ => (vec![], vec![DEFAULT_ENDPOINT.to_string()]),
    };
    set(&mut c, "listen/endpoints", &json_list(&listen))?;
    set(&mut c, "connect/endpoints", &json_list(&connect))?;
    Ok(c)
}

/// Refuses Zenoh's low-latency transport (`transport.unicast.lowlatency: true`) for a
/// process on the realtime clock: its writes block the putting thread, and a 1 kHz control
/// loop must never wait on the network (docs/distributed.md, "Transport"). `teleop up`
/// refuses the combination before it starts anything; this catches a kit made by hand
/// (`teleop creds --transport lowlatency`) used for a realtime run.
pub fn refuse_blocking_transport(
    c: &zenoh::Config,
    clock: teleop_common::codec::ClockKind,
    who: Participant,
) -> Result<(), ShellError> {
    let low_latency = c
        .get_json("transport/unicast/lowlatency")
        .is_ok_and(|v| v.trim() == "true");
    if low_latency && clock == teleop_common::codec::ClockKind::Realtime {
        return Err(ShellError::Arg {
            name: "--zenoh-config",
            message: format!(
                "the Zenoh configuration asks for the low-latency transport (transport.unicast.lowlatency: true), which is for lockstep runs (--clock sim): its writes block the putting thread, which the {}'s realtime loop must never wait on. Use a stock kit (`teleop creds` without --transport) for a realtime run",
                who.as_str()
            ),
        });
    }
    Ok(())
}

/// Opens the session of `who`, a process on `clock`, within `limit` and unless `shutdown`
/// is asked for first (see [`open_config`]).
pub async fn open(
    z: &ZenohArgs,
    who: Participant,
    clock: teleop_common::codec::ClockKind,
    limit: std::time::Duration,
    shutdown: &crate::shutdown::Shutdown,
) -> Result<Session, ShellError> {
    let c = zenoh_config(z, who)?;
    refuse_blocking_transport(&c, clock, who)?;
    // A client whose router refuses the connection fails at once (Zenoh's
    // `connect.exit_on_failure`): it tries again until the start timeout, so the processes
    // and the router can start in any order. A peer keeps trying by itself.
    let client = c
        .get_json("mode")
        .is_ok_and(|m| m.trim_matches('"') == "client");
    open_config(c, limit, shutdown, client).await
}

/// Opens a session of configuration `c` within `limit`, unless `shutdown` is asked for
/// first; `retry`: an attempt that fails (a client whose peer does not listen yet) is made
/// again until then. A client configuration whose router cannot be reached (not started,
/// a wrong address, a firewall) keeps Zenoh trying for ever (`connect.timeout_ms: -1`,
/// what rides out a router restart during a run): the wait is bounded here, and the
/// error names the endpoints.
pub async fn open_config(
    c: zenoh::Config,
    limit: std::time::Duration,
    shutdown: &crate::shutdown::Shutdown,
    retry: bool,
) -> Result<Session, ShellError> {
    let endpoints = endpoints_of(&c);
    let t0 = std::time::Instant::now();
    let mut tick = tokio::time::interval(std::time::Duration::from_millis(20));
    let mut warned = false;
    loop {
        // On a thread of its own: a client that cannot reach its router blocks the thread
        // that opens it (measured: the runtime's worker, so no timer or signal was seen).
        // Given up on, the thread is left behind; the process exits soon after.
        let (tx, mut rx) = tokio::sync::oneshot::channel();
        let attempt = c.clone();
        std::thread::Builder::new()
            .name("zenoh-open".into())
            .spawn(move || {
                let _ = tx.send(zenoh::open(attempt).wait());
            })
            .map_err(|e| ShellError::Internal(format!("spawning the session thread: {e}")))?;
        let failed = loop {
            tokio::select! {
                r = &mut rx => match r {
                    Ok(Ok(s)) => {
                        tracing::debug!(ms = t0.elapsed().as_secs_f64() * 1e3, "session open");
                        return Ok(s);
                    }
                    Ok(Err(e)) => break e.to_string(),
                    Err(_) => break "the opening thread ended without a session".to_string(),
                },
                _ = tick.tick() => {
                    if shutdown.is_requested() {
                        return Err(ShellError::Interrupted(format!(
                            "interrupted while opening the Zenoh session ({endpoints})"
                        )));
                    }
                    if t0.elapsed() >= limit {
                        return Err(ShellError::Timeout(format!(
                            "could not open the Zenoh session within the start timeout ({limit:?}): nothing answered at {endpoints}"
                        )));
                    }
                }
            }
        };
        if !retry || t0.elapsed() >= limit {
            return Err(ShellError::Zenoh(format!(
                "opening the session ({endpoints}): {failed}"
            )));
        }
        if !warned {
            warned = true;
            tracing::warn!(error = %failed, "the session did not open yet: trying again until the start timeout");
        }
        // Not every 20 ms: each attempt that fails logs Zenoh's own warnings.
        tokio::time::sleep(RETRY.min(limit.saturating_sub(t0.elapsed()))).await;
    }
}

/// Time between two attempts to open a session that failed (see [`open_config`]).
const RETRY: std::time::Duration = std::time::Duration::from_millis(250);

/// `connect tcp/…, listen tcp/…` of a configuration, for messages.
fn endpoints_of(c: &zenoh::Config) -> String {
    let list = |key: &str| {
        c.get_json(key)
            .ok()
            .and_then(|j| serde_json::from_str::<Vec<String>>(&j).ok())
            .unwrap_or_default()
    };
    let (connect, listen) = (list("connect/endpoints"), list("listen/endpoints"));
    let mut parts = Vec::new();
    if !connect.is_empty() {
        parts.push(format!("connect {}", connect.join(", ")));
    }
    if !listen.is_empty() {
        parts.push(format!("listen {}", listen.join(", ")));
    }
    if parts.is_empty() {
        "no endpoint configured".into()
    } else {
        parts.join("; ")
    }
}

pub(crate) fn zerr(what: &str) -> impl Fn(zenoh::Error) -> ShellError + '_ {
    move |e| ShellError::Zenoh(format!("{what}: {e}"))
}

/// Something that arrived for a process, in arrival order.
#[derive(Debug)]
pub enum Event {
    /// Bytes on a data key (inbox for a side, a side's state key for the emulator).
    Data {
        /// Who sent it: for the emulator the side whose state key it came on.
        from: Participant,
        /// Arrival, UNIX ns.
        at_unix_ns: u64,
        /// The payload.
        bytes: Vec<u8>,
    },
    /// A participant's liveliness token appeared (`true`) or vanished.
    Presence(Participant, bool),
}

/// A participant's liveliness token that vanished during the run: when, and when it was
/// declared again if it was (a router restart, a reconnection).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Absence {
    /// Whose token.
    pub who: Participant,
    /// When it vanished, UNIX ns.
    pub left_unix_ns: u64,
    /// When it was seen again, UNIX ns (`None`: not by the end).
    pub back_unix_ns: Option<u64>,
}

/// The receiving end of every subscription of a process.
#[derive(Debug)]
pub struct Events {
    /// Queue filled by the callbacks.
    pub rx: Receiver<Event>,
    tx: SyncSender<Event>,
    overflow: Arc<AtomicU64>,
    present: Arc<Mutex<HashSet<Participant>>>,
    /// Tokens that vanished: who, when, and when the token came back if it did (UNIX ns).
    /// Read after the loops end.
    departures: Arc<Mutex<Vec<Absence>>>,
    // Kept alive for as long as the events are read.
    subscribers: Vec<Subscriber<()>>,
}

impl Events {
    /// An empty set of subscriptions.
    pub fn new() -> Self {
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE_CAPACITY);
        Self {
            rx,
            tx,
            overflow: Arc::new(AtomicU64::new(0)),
            present: Arc::new(Mutex::new(HashSet::new())),
            departures: Arc::new(Mutex::new(Vec::new())),
            subscribers: Vec::new(),
        }
    }

    fn sender(&self) -> (SyncSender<Event>, Arc<AtomicU64>) {
        (self.tx.clone(), self.overflow.clone())
    }

    /// Subscribes to a data key; each sample becomes an [`Event::Data`] from `from`.
    pub async fn data(
        &mut self,
        session: &Session,
        key: String,
        from: Participant,
        clock: crate::clock::WallClock,
    ) -> Result<(), ShellError> {
        let (tx, overflow) = self.sender();
        let sub = session
            .declare_subscriber(key)
            .callback(move |s| {
                let at_unix_ns = clock.now_unix_ns();
                let bytes = s.payload().to_bytes().into_owned();
                push(
                    &tx,
                    &overflow,
                    Event::Data {
                        from,
                        at_unix_ns,
                        bytes,
                    },
                );
            })
            .await
            .map_err(zerr("declaring a subscriber"))?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Subscribes to a data key whose samples the callback judges into `inlet` (the
    /// realtime receive path, [`crate::ingress`]).
    pub async fn inlet(
        &mut self,
        session: &Session,
        key: String,
        inlet: Arc<crate::ingress::Inlet>,
        clock: crate::clock::WallClock,
    ) -> Result<(), ShellError> {
        let sub = session
            .declare_subscriber(key)
            .callback(move |s| {
                let at_unix_ns = clock.now_unix_ns();
                inlet.offer(&s.payload().to_bytes(), at_unix_ns);
            })
            .await
            .map_err(zerr("declaring a subscriber"))?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Subscribes to the control key; `control` judges each message in the callback.
    pub async fn control(
        &mut self,
        session: &Session,
        run: &RunId,
        control: Arc<crate::ingress::Control>,
    ) -> Result<(), ShellError> {
        let sub = session
            .declare_subscriber(run.control())
            .callback(move |s| control.offer(&s.payload().to_bytes()))
            .await
            .map_err(zerr("declaring the control subscriber"))?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Follows the run's liveliness tokens (history included), stamping them with `clock`.
    pub async fn presence(
        &mut self,
        session: &Session,
        run: &RunId,
        clock: crate::clock::WallClock,
    ) -> Result<(), ShellError> {
        let (tx, overflow) = self.sender();
        let present = self.present.clone();
        let departures = self.departures.clone();
        let run2 = run.clone();
        let sub = session
            .liveliness()
            .declare_subscriber(run.alive_all())
            .history(true)
            .callback(move |s| {
                let Some(who) = run2.participant_of(s.key_expr().as_str()) else {
                    return;
                };
                let alive = s.kind() == SampleKind::Put;
                if let Ok(mut d) = departures.lock() {
                    let now = clock.now_unix_ns();
                    if alive {
                        tracing::debug!(who = who.as_str(), "present");
                        if let Some(a) = d.iter_mut().rev().find(|a| a.who == who) {
                            a.back_unix_ns.get_or_insert(now);
                        }
                    } else {
                        tracing::warn!(who = who.as_str(), "left");
                        if d.len() < 64 {
                            d.push(Absence {
                                who,
                                left_unix_ns: now,
                                back_unix_ns: None,
                            });
                        }
                    }
                }
                if let Ok(mut p) = present.lock() {
                    if alive {
                        p.insert(who);
                    } else {
                        p.remove(&who);
                    }
                }
                push(&tx, &overflow, Event::Presence(who, alive));
            })
            .await
            .map_err(zerr("declaring the liveliness subscriber"))?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Whether `who`'s token is currently seen.
    pub fn is_present(&self, who: Participant) -> bool {
        self.present
            .lock()
            .map(|p| p.contains(&who))
            .unwrap_or(false)
    }

    /// Participants whose token vanished, with the times (UNIX ns), in order.
    pub fn departures(&self) -> Vec<Absence> {
        self.departures
            .lock()
            .map(|d| d.clone())
            .unwrap_or_default()
    }

    /// Events lost because the queue was full.
    pub fn overflowed(&self) -> u64 {
        self.overflow.load(Ordering::Relaxed)
    }
}

impl Default for Events {
    fn default() -> Self {
        Self::new()
    }
}

fn push(tx: &SyncSender<Event>, overflow: &AtomicU64, e: Event) {
    match tx.try_send(e) {
        Ok(()) => {}
        Err(TrySendError::Full(_)) => {
            overflow.fetch_add(1, Ordering::Relaxed);
        }
        // The reader is gone: the run is over.
        Err(TrySendError::Disconnected(_)) => {}
    }
}

/// Receives the next event, polling (with yields) for up to `spin` before blocking for at
/// most `timeout`. Lockstep is a chain of round trips: a blocked thread on an idle
/// virtual CPU can take tens of microseconds to wake, more than the whole message hop, so a
/// short poll right after sending pays for itself.
pub fn recv_spinning(
    rx: &Receiver<Event>,
    spin: std::time::Duration,
    timeout: std::time::Duration,
) -> Result<Event, std::sync::mpsc::RecvTimeoutError> {
    let until = std::time::Instant::now() + spin;
    loop {
        match rx.try_recv() {
            Ok(e) => return Ok(e),
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                return Err(std::sync::mpsc::RecvTimeoutError::Disconnected)
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => {}
        }
        if std::time::Instant::now() >= until {
            return rx.recv_timeout(timeout);
        }
        std::thread::yield_now();
    }
}

/// Declares `who`'s liveliness token. Call it after every subscriber and queryable.
pub async fn announce(
    session: &Session,
    run: &RunId,
    who: Participant,
) -> Result<LivelinessToken, ShellError> {
    session
        .liveliness()
        .declare_token(run.alive(who))
        .await
        .map_err(zerr("declaring the liveliness token"))
}

pub use crate::publish::{
    matches, matching_flag, observer_publisher, publisher, put, state_publisher, Delivery,
};

/// Routers this session is connected to now.
pub fn routers(session: &Session) -> usize {
    session.info().routers_zid().wait().count()
}

/// Why `who`'s liveliness token vanished, in words. A session that was connected to a
/// router (`had_router`) and is connected to none now lost the router or the link to it:
/// every token behind it vanished at once, `who`'s included, whatever `who` did. The
/// router list is looked at for up to 100 ms (the link's loss and the tokens' may be seen
/// in either order).
pub fn departure_cause(session: &Session, who: &str, had_router: bool) -> String {
    if had_router {
        let until = std::time::Instant::now() + std::time::Duration::from_millis(100);
        loop {
            if routers(session) == 0 {
                return format!("the Zenoh router (or the link to it) was lost, and {who} with it");
            }
            if std::time::Instant::now() >= until {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
    }
    format!("{who} left")
}
