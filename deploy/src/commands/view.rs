//! `teleop view`: a fourth, optional process that joins a run as a Zenoh observer and
//! serves it live over the Foxglove WebSocket protocol (`ws://127.0.0.1:PORT/TOKEN`), with
//! the topics of [`crate::output::feed`]; `--record FILE.mcap` keeps what it shows.
//!
//! It is a subscriber like any other: the sides publish their log rows for it from their
//! log writer threads, only while it subscribes, on publishers that drop rather than block;
//! the Foxglove server drops the oldest messages of a client that does not keep up.
//!
//! Access: a client must connect to the path `/TOKEN`, a fresh 128-bit token per view
//! printed on the console (and written 0600 to `--url-file`); any other request is answered
//! `401` before the protocol starts (docs/security.md). By default the view is read-only:
//! it lists no parameters and refuses every change. With `--operator-config` (or
//! `--insecure --control`) the channel's settings are Foxglove parameters: set from the
//! Parameters panel, they go to the emulator's `channel/set` queryable (the live-change
//! path of `teleop impair`), which only the `operator` identity may query.

use crate::commands::args::ScenarioArgs;
use crate::output::feed::{Counts, Feed};
use crate::output::mcap::{attach_run_files, live_writer, write_run_metadata};
use anyhow::{bail, Context as _, Result};
use foxglove::websocket::{
    AnyClient, GetParametersResponder, Parameter, ParameterHandler, ParameterValue, ServerListener,
    SetParametersResponder, Status,
};
use foxglove::{Context, WebSocketServer, WebSocketServerHandle};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};
use teleop_common::codec::{self, Message, RunInfo};
use teleop_common::keys::RunId;
use teleop_common::who::{Participant, Role};
use teleop_shell::report::ChannelStatus;
use teleop_shell::shutdown::Shutdown;
use zenoh::Wait;
mod feed_loop;
mod params;
mod token;
use feed_loop::{feed_loop, offer, FeedArgs};
use params::Params;
use token::Token;

/// `teleop view (--zenoh-config FILE | --connect EP --insecure) --run-id R [--port P]
/// [--scenario FILE --set ...] [--record FILE.mcap] [--out DIR]`
#[derive(clap::Args, Debug, Clone)]
pub struct ViewArgs {
    /// The run, and the identity the view watches it as (`observer`).
    #[command(flatten)]
    pub client: crate::commands::impair::RunClient,
    /// Give the view's clients control of the channel (Foxglove's Parameters panel): the
    /// `operator` identity's configuration, used instead of `--zenoh-config`. Without it
    /// (or `--control` on an `--insecure` run) the view is read-only.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["zenoh_config", "connect"])]
    pub operator_config: Option<PathBuf>,
    /// Control of the channel on an unauthenticated run (`--connect EP --insecure`).
    #[arg(long, requires = "insecure")]
    pub control: bool,
    /// Write the URL to open (with the view's token) into this file, mode 0600.
    #[arg(long, value_name = "FILE")]
    pub url_file: Option<PathBuf>,
    /// The run's scenario (link lengths, wall, true parameters): the same `--scenario` and
    /// `--set` as the run's processes; checked against the run's fingerprint.
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// Loopback port of the Foxglove WebSocket server (0: one the OS picks).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Also record what is shown into this MCAP file.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Write `view.json` (messages per topic, rows received and missed) into this directory;
    /// a recording attaches the run's files it finds there (`summary.json`, `channel.json`,
    /// `master.json`, `slave.json`, `scenario.toml`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// With `--record` and `--out`: after the run, wait up to this long for the run's
    /// `summary.json` in `--out` before closing the recording (`teleop up` writes it).
    #[arg(long, default_value_t = 0.0, value_name = "S")]
    pub await_summary_s: f64,
    /// Seconds to wait for the run to start.
    #[arg(long, default_value_t = 60.0)]
    pub start_timeout_s: f64,
    /// Keep serving after the run ended, until SIGINT/SIGTERM.
    #[arg(long)]
    pub keep: bool,
    /// End as on SIGTERM when process PID exits (`teleop up` passes its own).
    #[arg(long, value_name = "PID")]
    pub exit_with_parent: Option<u32>,
}

/// Messages the subscribers may queue for the feed thread (a few seconds of rows).
const INBOX: usize = 4096;

/// What came from the run.
enum Input {
    Rows(Role, codec::Rows),
    Status(Box<ChannelStatus>),
    Start(RunInfo),
}

/// `view.json`: what the view received and showed.
#[derive(Debug, Default, Serialize)]
pub struct ViewReport {
    /// The run.
    pub run_id: String,
    /// The run's epoch, UNIX ns.
    pub epoch_unix_ns: u64,
    /// Rows received per side (master, slave).
    pub rows: [u64; 2],
    /// Rows never received (gaps in the row index), per side.
    pub rows_missed: [u64; 2],
    /// `Rows` messages received per side.
    pub row_messages: [u64; 2],
    /// Of those, messages whose rows are not as wide as the arm's log (not shown; their
    /// rows count as received).
    pub row_messages_wrong_width: [u64; 2],
    /// Channel statuses received.
    pub statuses: u64,
    /// Messages the subscribers could not queue (the feed fell behind).
    pub inbox_dropped: u64,
    /// Messages per topic handed to the Foxglove server (and the recording).
    pub messages: Counts,
    /// Most Foxglove clients connected at once.
    pub max_clients: usize,
    /// Connections refused at the handshake (no token, or a wrong one).
    pub connections_refused: u64,
    /// Whether the view's clients could change the channel (`--operator-config`).
    pub control: bool,
    /// Parameter changes clients asked for.
    pub parameter_sets: u64,
    /// Refused parameter changes (by the emulator, or by a read-only view).
    pub parameter_refusals: u64,
    /// Of those, refused because the view is read-only.
    pub parameter_refusals_read_only: u64,
    /// From the first to the last message, s.
    pub span_s: f64,
    /// The recording, if any.
    pub record: Option<String>,
    /// Whether the view saw the run's end (the emulator's final status).
    pub saw_end: bool,
}

/// Runs the command.
pub fn run(a: ViewArgs) -> Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the runtime")?;
    let code = rt.block_on(serve(a));
    rt.shutdown_timeout(Duration::from_millis(200));
    code
}

async fn serve(a: ViewArgs) -> Result<()> {
    let control = a.operator_config.is_some() || a.control;
    let (run, config) = match &a.operator_config {
        Some(f) => (
            RunId::new(&a.client.run_id).with_context(|| format!("--run-id {:?}", a.client.run_id))?,
            crate::commands::impair::client_config(Some(f), None, "--operator-config")?,
        ),
        None => a.client.resolve(
            "--zenoh-config RUN_DIR/zenoh/observer.json5 (--operator-config RUN_DIR/zenoh/operator.json5 to change the channel)",
        )?,
    };
    let scn = a.scn.load()?;
    let fingerprint = codec::fingerprint(&scn.to_toml());
    let shutdown = Shutdown::on_signals().context("installing signal handlers")?;
    teleop_shell::process::exit_with_parent(a.exit_with_parent, &shutdown)?;
    // The run's listener may not be up yet (`teleop up` starts the view right after the
    // emulator): try again until the start timeout, and stop on a signal.
    let start_timeout =
        Duration::try_from_secs_f64(a.start_timeout_s).unwrap_or(Duration::from_secs(60));
    let session = teleop_shell::session::open_config(config, start_timeout, &shutdown, true)
        .await
        .context("--start-timeout-s")?;

    let ctx = Context::new();
    let record = match &a.record {
        Some(p) => Some(live_writer(&ctx, p)?),
        None => None,
    };
    // Every topic before the server serves: see `feed_loop`.
    let mut feed_topics = Some(Feed::new(&ctx, &scn, 0)?);
    let server_cell: Arc<OnceLock<WebSocketServerHandle>> = Arc::default();
    let params = Arc::new(Params {
        session: session.clone(),
        run: run.clone(),
        server: server_cell.clone(),
        control,
        sets: Arc::default(),
        refusals: Arc::default(),
        read_only_refusals: Arc::default(),
    });
    let token = Token::generate()?;
    let refused = Arc::new(AtomicU64::new(0));
    let server = {
        let (token, refused) = (token.clone(), refused.clone());
        WebSocketServer::new()
            .name(format!("teleop {}", run))
            .bind("127.0.0.1", a.port)
            .context(&ctx)
            .request_filter(move |path| {
                let ok = token.admits(path);
                if !ok {
                    refused.fetch_add(1, Ordering::Relaxed);
                }
                ok
            })
            .parameter_handler(params.clone())
            .listener(params.clone())
            .start()
            .await
            .with_context(|| format!("serving on 127.0.0.1:{}", a.port))?
    };
    let port = server.port();
    let _ = server_cell.set(server);
    let url = token.url(port);
    if let Some(f) = &a.url_file {
        // Whole or not at all: a client polls for the file.
        let tmp = f.with_extension("partial");
        teleop_shell::security::write_private(&tmp, &format!("{url}\n"))
            .and_then(|()| {
                std::fs::rename(&tmp, f).map_err(|source| teleop_shell::ShellError::Io {
                    path: f.clone(),
                    source,
                })
            })
            .with_context(|| format!("writing {}", f.display()))?;
    }
    // The one line `teleop up` waits for (and a user reads). The token is a secret: this
    // line goes to the console only (`teleop up` keeps it out of logs/view.log).
    println!(
        "view: {url} (run {run}; {}; open it in Foxglove: Open connection → Foxglove WebSocket)",
        if control {
            "its clients may change the channel"
        } else {
            "read-only"
        }
    );
    use std::io::Write;
    let _ = std::io::stdout().flush();

    let (tx, rx) = std::sync::mpsc::sync_channel::<Input>(INBOX);
    let dropped = Arc::new(AtomicU64::new(0));
    let mut subs = Vec::new();
    for role in [Role::Master, Role::Slave] {
        let (tx, dropped) = (tx.clone(), dropped.clone());
        subs.push(
            session
                .declare_subscriber(run.log(role))
                .callback(move |s| {
                    if let Ok(Message::Rows(r)) = codec::decode(&s.payload().to_bytes()) {
                        offer(&tx, &dropped, Input::Rows(role, r));
                    }
                })
                .await
                .map_err(|e| anyhow::anyhow!("subscribing to the log rows: {e}"))?,
        );
    }
    {
        let (tx, dropped) = (tx.clone(), dropped.clone());
        subs.push(
            session
                .declare_subscriber(run.channel_stats())
                .callback(move |s| {
                    if let Ok(st) = serde_json::from_slice::<ChannelStatus>(&s.payload().to_bytes())
                    {
                        offer(&tx, &dropped, Input::Status(Box::new(st)));
                    }
                })
                .await
                .map_err(|e| anyhow::anyhow!("subscribing to the channel status: {e}"))?,
        );
    }
    {
        let (tx, dropped) = (tx.clone(), dropped.clone());
        subs.push(
            session
                .declare_subscriber(run.control())
                .callback(move |s| {
                    if let Ok(Message::RunInfo(i)) = codec::decode(&s.payload().to_bytes()) {
                        offer(&tx, &dropped, Input::Start(i));
                    }
                })
                .await
                .map_err(|e| anyhow::anyhow!("subscribing to the run control: {e}"))?,
        );
    }
    // A run already going: its sides answer with the epoch.
    {
        let (session, run, tx, shutdown) =
            (session.clone(), run.clone(), tx.clone(), shutdown.clone());
        std::thread::Builder::new()
            .name("run-query".into())
            .spawn(move || {
                while !shutdown.is_requested() {
                    if let Ok(replies) = session
                        .get(run.run_info_all())
                        .timeout(Duration::from_millis(500))
                        .wait()
                    {
                        while let Ok(r) = replies.recv() {
                            if let Ok(s) = r.result() {
                                if let Ok(Message::RunInfo(i)) =
                                    codec::decode(&s.payload().to_bytes())
                                {
                                    if i.epoch_unix_ns != 0 {
                                        let _ = tx.send(Input::Start(i));
                                        return;
                                    }
                                }
                            }
                        }
                    }
                    std::thread::sleep(Duration::from_millis(200));
                }
            })
            .context("spawning the run query")?;
    }
    drop(tx);
    let emulator_gone = Arc::new(AtomicUsize::new(0));
    {
        let gone = emulator_gone.clone();
        let key = run.alive(Participant::Emulator);
        let _ = session
            .liveliness()
            .declare_subscriber(key)
            .history(true)
            .callback(move |s| {
                let v = if s.kind() == zenoh::sample::SampleKind::Delete {
                    2
                } else {
                    1
                };
                gone.store(v, Ordering::Relaxed);
            })
            .background()
            .await;
    }
    let feed_args = FeedArgs {
        run: run.clone(),
        fingerprint,
        scn: scn.clone(),
        start_timeout: Duration::try_from_secs_f64(a.start_timeout_s)
            .unwrap_or(Duration::from_secs(60)),
        keep: a.keep,
    };
    let topics = feed_topics.take().context("the topics")?;
    let sd = shutdown.clone();
    let server_for_count = server_cell.clone();
    let mut report = tokio::task::spawn_blocking(move || {
        feed_loop(
            topics,
            rx,
            feed_args,
            &sd,
            &emulator_gone,
            &server_for_count,
        )
    })
    .await
    .context("the feed thread panicked")??;
    report.inbox_dropped = dropped.load(Ordering::Relaxed);
    report.connections_refused = refused.load(Ordering::Relaxed);
    report.control = control;
    report.parameter_sets = params.sets.load(Ordering::Relaxed);
    report.parameter_refusals = params.refusals.load(Ordering::Relaxed);
    report.parameter_refusals_read_only = params.read_only_refusals.load(Ordering::Relaxed);
    if let Some(m) = record {
        if let Some(p) = &a.record {
            report.record = Some(p.display().to_string());
        }
        write_run_metadata(
            &m,
            &scn,
            &scn.to_toml(),
            std::path::Path::new(&format!("live run {run}")),
        )?;
        // The run's files, from the run directory: the sides' and the emulator's reports
        // are there once they have left; `teleop up` writes summary.json after them.
        if let Some(dir) = &a.out {
            let wait = Duration::try_from_secs_f64(a.await_summary_s).unwrap_or_default();
            let until = Instant::now() + wait;
            let summary = dir.join(teleop_shell::rundir::SUMMARY_JSON);
            while !summary.is_file() && Instant::now() < until && !shutdown.is_requested() {
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        attach_run_files(
            &m,
            a.out.as_deref(),
            report.epoch_unix_ns,
            &[
                (
                    teleop_shell::rundir::SCENARIO_TOML,
                    scn.to_toml().into_bytes(),
                ),
                (
                    teleop_shell::rundir::VIEW_JSON,
                    serde_json::to_vec_pretty(&report)?,
                ),
            ],
        )?;
        m.close().context("finishing the recording")?;
    }
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        teleop_shell::rundir::write_atomic(
            &dir.join(teleop_shell::rundir::VIEW_JSON),
            &serde_json::to_vec_pretty(&report)?,
        )
        .with_context(|| {
            format!(
                "writing {}",
                dir.join(teleop_shell::rundir::VIEW_JSON).display()
            )
        })?;
    }
    drop(subs);
    if let Some(s) = server_cell.get() {
        eprintln!(
            "view: {} rows of the master, {} of the slave ({} and {} missed), {} messages to Foxglove, {} clients at most",
            report.rows[0],
            report.rows[1],
            report.rows_missed[0],
            report.rows_missed[1],
            report.messages.values().sum::<u64>(),
            report.max_clients.max(s.client_count())
        );
    }
    if let Some(s) = Arc::into_inner(server_cell).and_then(|c| c.into_inner()) {
        s.stop().wait().await;
    }
    let _ = session.close().await;
    Ok(())
}
