//! `teleop up`: the distributed system on this machine, in one command.
//!
//! Starts `teleop-channel-emulator`, `teleop-master` and `teleop-slave` (found beside this
//! executable) on a free loopback port with a fresh run id, shows one progress line per
//! second, waits, then combines their outputs in `--out` into `summary.json` and prints a
//! short summary. Any process failing makes the whole command fail (the others are asked to
//! stop, so every log is still flushed). Each process's own output is in `DIR/logs/`.

use crate::commands::args::ScenarioArgs;
use crate::output::summary::describe;
use anyhow::{bail, Context, Result};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleop_common::keys::RunId;
use teleop_common::metrics::MetricsSpec;
use teleop_common::who::Participant;
use teleop_shell::args::ClockArg;
use teleop_shell::report::{LinkStats, RunSummary, SideReport};
use teleop_shell::rundir::{Staging, VIEW_URL};
use teleop_shell::security::{
    config_file, private_dir, write_kit, Auth, CertFiles, Credentials, Identity, Kit, Topology,
};
use teleop_shell::shutdown::Shutdown;
use teleop_shell::summary_rows::EarlyMetrics;
use teleop_shell::transport::Transport;
mod external;
mod print;
mod programs;
mod view;
use print::print_progress;
pub use print::{change_text, print_summary, safe_text};
pub(crate) use programs::find_programs;
pub use programs::{free_port, write_run_kit};
use view::{end_view, start_view};

/// How long the wait for the processes sleeps at most between looks at the shutdown flag
/// and the progress line; a process's exit wakes it at once.
const WAIT_SLICE: Duration = Duration::from_millis(20);

/// `teleop up --scenario FILE [--set ...] --out DIR --clock sim|realtime [--run-id ID]`
#[derive(clap::Args, Debug, Clone)]
pub struct UpArgs {
    #[command(flatten)]
    pub scn: ScenarioArgs,
    /// Output directory: master.csv, slave.csv, summary.json, scenario.toml, the three
    /// processes' reports and logs/.
    #[arg(long, default_value = "runs/up")]
    pub out: PathBuf,
    /// Lockstep simulated time (logs equal `teleop sim`'s) or real time.
    #[arg(long, value_enum, default_value_t = ClockArg::Realtime)]
    pub clock: ClockArg,
    /// Run id (prefix of every Zenoh key); default: unique per launch.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Seconds the processes wait for each other at start.
    #[arg(long, default_value_t = 30.0)]
    pub start_timeout_s: f64,
    /// No progress lines, only the summary.
    #[arg(long, short)]
    pub quiet: bool,
    /// Realtime: each process keeps the CPUs from idling with a SCHED_IDLE spinning
    /// thread (idle virtual CPUs wake slowly; see docs/distributed.md, "Clocks").
    #[arg(long)]
    pub keep_cpus_awake: bool,
    /// No authentication and no access control (every process started with --insecure),
    /// for experiments with foreign clients. The content checks stay on.
    #[arg(long, conflicts_with = "tls")]
    pub insecure: bool,
    /// Mutual TLS instead of user/password: a fresh CA and certificates per run in
    /// OUT/zenoh/, the emulator listening on tls/127.0.0.1:PORT.
    #[arg(long)]
    pub tls: bool,
    /// Loopback port of the emulator's listener (default: one the OS picks).
    #[arg(long)]
    pub port: Option<u16>,
    /// Lockstep: issue each side at most this many ticks ahead of the other's newest
    /// sample (default: as far as the channel's smallest delay allows; 0: the per-tick
    /// exchange, a side's tick j waiting for the other's sample j). The logs are the same
    /// either way.
    #[arg(long, value_name = "TICKS")]
    pub lookahead_ticks: Option<u64>,
    /// Also start the live view (`teleop view`, read-only, as the observer identity) and
    /// print the URL to open in Foxglove (it holds the view's token, also in OUT/view.url).
    #[arg(long)]
    pub view: bool,
    /// Let the live view's clients change the channel from Foxglove's Parameters panel
    /// (the view then holds the operator identity).
    #[arg(long, requires = "view")]
    pub view_control: bool,
    /// Port of the live view (0: one the OS picks).
    #[arg(long, default_value_t = 8765, value_name = "P")]
    pub view_port: u16,
    /// Record the run live into this MCAP file (through the live view; starts it).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Start everything but this side, which a foreign process plays (a device, a Python
    /// controller; docs/external.md): writes OUT/external.json, the join file it reads,
    /// and waits for it up to --start-timeout-s.
    #[arg(long, value_name = "master|slave", value_parser = ["master", "slave"])]
    pub external: Option<String>,
    /// Zenoh transport of the run's kit, every process's and client's configuration:
    /// `stock` (Zenoh's default, which stock clients speak) or `lowlatency` (lockstep only:
    /// each put is written from the putting thread; a foreign client must load the kit's
    /// configuration as it is). docs/distributed.md, "Transport".
    #[arg(long, value_enum, default_value_t = Transport::Stock)]
    pub transport: Transport,
}

impl Default for UpArgs {
    fn default() -> Self {
        Self {
            scn: ScenarioArgs::default(),
            out: PathBuf::from("runs/up"),
            clock: ClockArg::Realtime,
            run_id: None,
            start_timeout_s: 30.0,
            quiet: false,
            keep_cpus_awake: false,
            insecure: false,
            tls: false,
            port: None,
            lookahead_ticks: None,
            view: false,
            view_control: false,
            view_port: 8765,
            record: None,
            external: None,
            transport: Transport::Stock,
        }
    }
}

impl UpArgs {
    /// The README's main job: paper-free in real time.
    pub fn default_job() -> Self {
        Self::default()
    }

    /// A quiet realtime paper-free run of `duration_s` into `out` (the benches' runs).
    pub fn paper_free_realtime(duration_s: f64, out: PathBuf, keep_cpus_awake: bool) -> Self {
        Self {
            scn: ScenarioArgs {
                scenario: None,
                sets: vec![format!("duration_s={duration_s}")],
            },
            out,
            quiet: true,
            keep_cpus_awake,
            ..Self::default()
        }
    }
}

/// The three programs, in start order.
pub(crate) const PROGRAMS: [(Participant, &str); 3] = [
    (Participant::Emulator, "teleop-channel-emulator"),
    (Participant::Master, "teleop-master"),
    (Participant::Slave, "teleop-slave"),
];

/// Runs the three processes, prints the summary.
pub fn run(a: UpArgs) -> Result<()> {
    let (summary, _) = launch(&a)?;
    print_summary(&summary, &a.out);
    Ok(())
}

#[derive(Debug, Default, Clone, Copy)]
struct Seen {
    step: u64,
    steps: u64,
}

struct Proc {
    name: &'static str,
    child: Child,
    status: Option<ExitStatus>,
    seen: Arc<Mutex<Seen>>,
    log: PathBuf,
}

fn terminate(procs: &mut [Proc]) {
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        // SIGTERM, so the process flushes its log (Child::kill would be SIGKILL).
        let _ = Command::new("kill")
            .arg("-TERM")
            .arg(p.child.id().to_string())
            .status();
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline && procs.iter().any(|p| p.status.is_none()) {
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            p.status = p.child.try_wait().ok().flatten();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    for p in procs.iter_mut().filter(|p| p.status.is_none()) {
        let _ = p.child.kill();
        p.status = p.child.wait().ok();
    }
}

/// Starts the three processes, waits for them, combines their outputs. Returns the summary
/// and the wall time from the first start to the last exit.
pub fn launch(a: &UpArgs) -> Result<(RunSummary, Duration)> {
    let t_launch = Instant::now();
    let phase = |what: &str| tracing::debug!(ms = t_launch.elapsed().as_secs_f64() * 1e3, "{what}");
    if a.transport == Transport::LowLatency && a.clock != ClockArg::Sim {
        bail!(
            "--transport lowlatency is for lockstep runs (--clock sim): its writes block the \
             putting thread, which a realtime control loop must never wait on"
        );
    }
    if a.transport == Transport::LowLatency && a.insecure {
        bail!(
            "--transport lowlatency is written into the run's kit, which --insecure runs do \
             without: drop one of the two"
        );
    }
    let scn = a.scn.load()?;
    let dir = find_programs()?;
    let shutdown = Shutdown::on_signals_in_thread().context("installing signal handlers")?;
    let port = match a.port {
        Some(p) => p,
        None => free_port()?,
    };
    let endpoint = if a.tls {
        format!("tls/127.0.0.1:{port}")
    } else {
        format!("tcp/127.0.0.1:{port}")
    };
    let run_id = a
        .run_id
        .clone()
        .unwrap_or_else(|| format!("up-{}-{port}", std::process::id()));
    RunId::new(&run_id)?;
    let out = &a.out;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    // Fresh credentials for this run, written before anything starts: the children read
    // theirs from a 0600 file (never from the command line), observers get observer.json5.
    let zenoh_dir = out.join("zenoh");
    let _ = std::fs::remove_dir_all(&zenoh_dir);
    let kit_dir = if a.insecure {
        None
    } else {
        Some(write_run_kit(
            &zenoh_dir,
            &run_id,
            &endpoint,
            a.tls,
            a.transport,
        )?)
    };
    // The processes write into a staging directory; its files replace the previous
    // run's only once the run is combined (`rundir`).
    let staging = Staging::new(out).with_context(|| format!("staging in {}", out.display()))?;
    // A previous run's view URL names a view that is gone, its join file a run that is.
    let view_url = out.join(VIEW_URL);
    for stale in [view_url.clone(), out.join(external::JOIN_FILE)] {
        match std::fs::remove_file(&stale) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("removing {}", stale.display()))
            }
            _ => {}
        }
    }
    let foreign = external::role(a);
    let clock = match a.clock {
        ClockArg::Sim => "sim",
        ClockArg::Realtime => "realtime",
    };
    let mut common: Vec<String> = Vec::new();
    if let Some(p) = &a.scn.scenario {
        let p = std::fs::canonicalize(p).with_context(|| format!("scenario {}", p.display()))?;
        common.extend(["--scenario".into(), p.display().to_string()]);
    }
    for s in &a.scn.sets {
        common.extend(["--set".into(), s.clone()]);
    }
    common.extend([
        "--exit-with-parent".into(),
        std::process::id().to_string(),
        "--out".into(),
        staging.dir().display().to_string(),
        "--clock".into(),
        clock.into(),
        "--run-id".into(),
        run_id.clone(),
        "--start-timeout-s".into(),
        a.start_timeout_s.to_string(),
    ]);
    if a.keep_cpus_awake {
        common.push("--keep-cpus-awake".into());
    }
    let mut emulator_only: Vec<String> = Vec::new();
    if let Some(n) = a.lookahead_ticks {
        emulator_only.extend(["--lookahead-ticks".into(), n.to_string()]);
    }
    if a.insecure {
        common.push("--insecure".into());
    }
    if let Some(r) = foreign {
        emulator_only.extend(["--external".into(), r.as_str().into()]);
    }
    if !a.quiet {
        println!(
            "up: {} ({clock} clock, {:.1} s) as run {run_id} on {endpoint}; logs in {}",
            scn.name,
            scn.duration_s,
            logs.display()
        );
        match &kit_dir {
            Some(d) => println!(
                "up: {} links; observe with {}",
                if a.tls { "mutual-TLS" } else { "user/password" },
                d.join(config_file(Identity::Observer)).display()
            ),
            None => println!("up: --insecure: no authentication, no access control"),
        }
    }
    if let Some(r) = foreign {
        let join = external::write_join(
            &scn,
            r,
            &run_id,
            clock,
            kit_dir.as_deref(),
            &endpoint,
            staging.dir(),
            out,
        )?;
        external::print_join(r, &join, a);
    }
    phase("credentials and staging written");
    // A lockstep run's metrics are computed as soon as both sides' rows are written.
    let early = if a.clock == ClockArg::Sim && foreign.is_none() {
        match EarlyMetrics::start(staging.dir(), scn.arm()?.theta(), MetricsSpec::of(&scn)) {
            Ok(e) => Some(e),
            Err(e) => {
                tracing::debug!(error = %e, "no early metrics: the summary computes them");
                None
            }
        }
    } else {
        None
    };
    let started = Instant::now();
    let mut procs: Vec<Proc> = Vec::new();
    // Each process's waiter wakes the loop below at its exit (see `wait_exited`).
    let (exited_tx, exited) = std::sync::mpsc::channel::<()>();
    let mut view: Option<Child> = None;
    for (who, program) in PROGRAMS {
        if foreign.is_some_and(|r| Participant::from(r) == who) {
            continue;
        }
        let name = who.as_str();
        let log = logs.join(format!("{name}.log"));
        let file =
            std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
        let mut cmd = Command::new(dir.join(program));
        cmd.args(&common);
        if who == Participant::Emulator {
            cmd.args(&emulator_only);
        }
        match &kit_dir {
            // The endpoint is in the configuration.
            Some(d) => {
                cmd.arg("--zenoh-config")
                    .arg(d.join(config_file(Identity::from(who))));
            }
            None if who == Participant::Emulator => {
                cmd.args(["--listen", &endpoint]);
            }
            None => {
                cmd.args(["--connect", &endpoint]);
            }
        }
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(file.try_clone()?));
        let mut child = match cmd.spawn() {
            Ok(c) => c,
            Err(e) => {
                terminate(&mut procs);
                return Err(e).with_context(|| format!("starting {program}"));
            }
        };
        let (pid, tx) = (child.id(), exited_tx.clone());
        std::thread::spawn(move || {
            // An error (no such child) means there is nothing to wait for: wake the loop,
            // whose `try_wait` tells.
            let _ = teleop_shell::process::wait_exited(pid);
            let _ = tx.send(());
        });
        let seen = Arc::new(Mutex::new(Seen::default()));
        if let Some(stdout) = child.stdout.take() {
            let (seen, mut file) = (seen.clone(), file);
            std::thread::spawn(move || {
                for line in BufReader::new(stdout).lines().map_while(|l| l.ok()) {
                    if let Some(p) = parse_progress(&line) {
                        if let Ok(mut s) = seen.lock() {
                            *s = p;
                        }
                    } else {
                        let _ = writeln!(file, "{line}");
                    }
                }
            });
        }
        procs.push(Proc {
            name,
            child,
            status: None,
            seen,
            log,
        });
        phase(&format!("{name} started"));
        if who == Participant::Emulator && (a.view || a.record.is_some()) {
            // Before the sides, so its subscriptions are there from their first row.
            match start_view(
                a,
                &run_id,
                kit_dir.as_deref(),
                &endpoint,
                &logs,
                staging.dir(),
                &view_url,
            ) {
                Ok((child, url)) => {
                    if !a.quiet || a.view {
                        println!(
                            "up: live view on {url} ({}): open it in Foxglove (Open connection → Foxglove WebSocket), layout deploy/foxglove/teleop-layout.json",
                            if a.view_control {
                                "its clients may change the channel"
                            } else {
                                "read-only; --view-control to change the channel from it"
                            }
                        );
                    }
                    view = Some(child);
                }
                Err(e) => {
                    terminate(&mut procs);
                    return Err(e);
                }
            }
            phase("view started");
        }
    }
    let limit = Duration::from_secs_f64(a.start_timeout_s + 2.0 * scn.duration_s + 60.0);
    let mut next_line = Instant::now() + Duration::from_secs(1);
    let mut failed = false;
    let mut forwarded = false;
    loop {
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            p.status = p.child.try_wait().context("waiting for a process")?;
            if p.status.is_some_and(|s| !s.success()) {
                failed = true;
            }
        }
        if procs.iter().all(|p| p.status.is_some()) {
            break;
        }
        if failed || started.elapsed() > limit {
            terminate(&mut procs);
            break;
        }
        if shutdown.is_requested() && !forwarded {
            // A terminal's Ctrl-C reaches the children too; a lone SIGTERM does not.
            forwarded = true;
            for p in procs.iter().filter(|p| p.status.is_none()) {
                let _ = Command::new("kill")
                    .arg("-TERM")
                    .arg(p.child.id().to_string())
                    .status();
            }
        }
        if !a.quiet && Instant::now() >= next_line {
            next_line += Duration::from_secs(1);
            print_progress(&procs, started, scn.dt_s);
        }
        // Woken by a waiter as soon as a process ends (a lockstep run takes tens of ms);
        // otherwise often enough to see a shutdown request and print the progress line.
        let _ = exited.recv_timeout(WAIT_SLICE);
    }
    let own_report = match foreign {
        Some(r) => external::await_report(staging.dir(), r, &scn, failed)?,
        None => true,
    };
    let wall = started.elapsed();
    phase("every process ended");
    // What the processes wrote, combined even after a failure when enough is there;
    // before the view ends, so a recording attaches the summary.
    let early = early.and_then(EarlyMetrics::take);
    let combined = teleop_shell::combine::combine_with(staging.dir(), &scn, early);
    // The view ends by itself after the emulator's final status.
    let view_failed = view.map(|c| end_view(c, &logs)).and_then(|r| r.err());
    let bad: Vec<String> = procs
        .iter()
        .filter(|p| !p.status.is_some_and(|s| s.success()))
        .map(|p| {
            let st = p.status.map_or("no status".to_string(), |s| s.to_string());
            format!("{} ({st}; see {})", p.name, p.log.display())
        })
        .collect();
    if !bad.is_empty() {
        let tail = procs
            .iter()
            .filter(|p| !p.status.is_some_and(|s| s.success()))
            .filter_map(|p| last_error_line(&p.log).map(|l| format!("\n  {}: {l}", p.name)))
            .collect::<String>();
        let kept = match combined {
            Ok(summary) => {
                staging
                    .commit()
                    .context("moving the run's files into place")?;
                print_summary(&summary, out);
                format!("the run's files (INCOMPLETE) are in {}", out.display())
            }
            Err(e) => {
                let d = staging.keep();
                format!(
                    "no summary ({e}); the previous run's files in {} are untouched, this run's partial files are in {}",
                    out.display(),
                    d.display()
                )
            }
        };
        if started.elapsed() > limit {
            bail!(
                "the run took longer than {limit:?}; stopped {}{tail}\n{kept}",
                bad.join(", ")
            );
        }
        bail!("failed: {}{tail}\n{kept}", bad.join(", "));
    }
    let summary = combined
        .with_context(|| format!("combining the outputs in {}", staging.dir().display()))?;
    staging
        .commit()
        .context("moving the run's files into place")?;
    phase("combined");
    if let Some(e) = view_failed {
        print_summary(&summary, out);
        bail!("the run completed, but {e}");
    }
    if !own_report {
        print_summary(&summary, out);
        bail!(
            "the external side wrote no report (it died or was killed): the run's files (INCOMPLETE) are in {}",
            out.display()
        );
    }
    if shutdown.is_requested() || summary.master.interrupted || summary.slave.interrupted {
        print_summary(&summary, out);
        bail!("interrupted: the logs hold the rows run so far");
    }
    Ok((summary, wall))
}

fn parse_progress(line: &str) -> Option<Seen> {
    let p = teleop_shell::progress::ProgressLine::parse(line)?;
    Some(Seen {
        step: p.step,
        steps: p.steps,
    })
}

fn last_error_line(log: &Path) -> Option<String> {
    let text = std::fs::read_to_string(log).ok()?;
    text.lines()
        .rev()
        .find(|l| l.contains("ERROR") || l.starts_with("teleop-") || l.starts_with("error: "))
        .map(str::to_string)
}
