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
use teleop_common::who::Participant;
use teleop_shell::args::ClockArg;
use teleop_shell::report::{LinkStats, RunSummary, SideReport};
use teleop_shell::rundir::{Staging, VIEW_URL};
use teleop_shell::security::{
    config_file, private_dir, write_kit, Auth, CertFiles, Credentials, Identity, Kit, Topology,
};
use teleop_shell::shutdown::Shutdown;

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
    /// sample (default: as far as the channel's smallest delay allows; 0: one round trip
    /// per tick). The logs are the same either way.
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

/// The package selection every release build of the binaries uses: `cargo run --release -p
/// teleop` (the README's main command), the build below and the integration tests' harness.
/// Cargo unifies the features of shared dependencies over the packages it builds together,
/// and `teleop` depends on everything the three processes depend on, so building the three
/// with `teleop` among them reuses every dependency `cargo run -p teleop` just compiled
/// (built alone, the three would ask for fewer features and recompile about 20 crates).
pub const BIN_PACKAGES: [&str; 4] = [
    "teleop",
    "teleop-master",
    "teleop-slave",
    "teleop-channel-emulator",
];

/// Finds the three binaries beside this executable. Under `cargo run` (which builds only
/// `teleop`) missing ones are built first with the same profile and the same package
/// selection as [`BIN_PACKAGES`].
pub(crate) fn find_programs() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating this executable")?;
    let dir = exe
        .parent()
        .context("this executable has no directory")?
        .to_path_buf();
    let missing = |d: &Path| PROGRAMS.iter().any(|(_, p)| !d.join(p).is_file());
    if missing(&dir) {
        if let Some(cargo) = std::env::var_os("CARGO") {
            eprintln!("up: building teleop-master, teleop-slave and teleop-channel-emulator first");
            let mut c = Command::new(cargo);
            teleop_shell::process::without_package_env(&mut c);
            let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../Cargo.toml");
            c.arg("build").arg("--manifest-path").arg(manifest);
            for p in BIN_PACKAGES {
                c.args(["-p", p]);
            }
            if dir.file_name().is_some_and(|n| n == "release") {
                c.arg("--release");
            }
            let st = c.status().context("running cargo build")?;
            if !st.success() {
                bail!("cargo build of the three processes failed ({st})");
            }
        }
    }
    for (_, p) in PROGRAMS {
        if !dir.join(p).is_file() {
            bail!(
                "{p} not found beside {}: build the workspace's binaries first (cargo build --release --bins)",
                exe.display()
            );
        }
    }
    Ok(dir)
}

/// Writes a run's security kit into `dir` (peer topology, the ACL for `run_id`): TLS
/// certificates and configurations, or fresh user/password credentials. Returns `dir`
/// made absolute.
pub fn write_run_kit(dir: &Path, run_id: &str, endpoint: &str, tls: bool) -> Result<PathBuf> {
    let auth = if tls {
        private_dir(dir)?;
        let dir = std::fs::canonicalize(dir)?;
        crate::commands::creds::make_certs(&dir, &[])?;
        Auth::Tls(CertFiles { dir })
    } else {
        Auth::UsrPwd(Credentials::generate()?)
    };
    let kit = Kit {
        run: run_id.to_string(),
        endpoint: endpoint.to_string(),
        auth,
        topology: Topology::Peer,
    };
    write_kit(dir, &kit)
        .with_context(|| format!("writing the run's credentials into {}", dir.display()))
}

/// A free TCP port on 127.0.0.1 (the OS picks it; it is released just before use).
pub fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("finding a free port")?;
    Ok(l.local_addr()?.port())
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
        Some(write_run_kit(&zenoh_dir, &run_id, &endpoint, a.tls)?)
    };
    // The processes write into a staging directory; its files replace the previous
    // run's only once the run is combined (`rundir`).
    let staging = Staging::new(out).with_context(|| format!("staging in {}", out.display()))?;
    // A previous run's view URL names a view that is gone.
    let view_url = out.join(VIEW_URL);
    match std::fs::remove_file(&view_url) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("removing {}", view_url.display()))
        }
        _ => {}
    }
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
    phase("credentials and staging written");
    let started = Instant::now();
    let mut procs: Vec<Proc> = Vec::new();
    let mut view: Option<Child> = None;
    for (who, program) in PROGRAMS {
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
    while procs.iter().any(|p| p.status.is_none()) {
        for p in procs.iter_mut().filter(|p| p.status.is_none()) {
            p.status = p.child.try_wait().context("waiting for a process")?;
            if p.status.is_some_and(|s| !s.success()) {
                failed = true;
            }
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
        // Short, so the end of a fast run is seen at once (a lockstep run takes tens of ms).
        std::thread::sleep(Duration::from_millis(2));
    }
    let wall = started.elapsed();
    phase("every process ended");
    // What the processes wrote, combined even after a failure when enough is there;
    // before the view ends, so a recording attaches the summary.
    let combined = teleop_shell::report::combine(staging.dir(), &scn);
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
    if shutdown.is_requested() || summary.master.interrupted || summary.slave.interrupted {
        print_summary(&summary, out);
        bail!("interrupted: the logs hold the rows run so far");
    }
    Ok((summary, wall))
}

/// How long the live view may take to serve.
const VIEW_READY: Duration = Duration::from_secs(20);

/// Starts `teleop view` for the run and waits for its URL line.
fn start_view(
    a: &UpArgs,
    run_id: &str,
    kit: Option<&Path>,
    endpoint: &str,
    logs: &Path,
    out: &Path,
    url_file: &Path,
) -> Result<(Child, String)> {
    let log = logs.join("view.log");
    let file =
        std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
    let exe = std::env::current_exe().context("locating this executable")?;
    let mut cmd = Command::new(exe);
    cmd.arg("view").args(["--run-id", run_id]);
    if let Some(p) = &a.scn.scenario {
        cmd.arg("--scenario").arg(std::fs::canonicalize(p)?);
    }
    for set in &a.scn.sets {
        cmd.args(["--set", set]);
    }
    cmd.args(["--exit-with-parent", &std::process::id().to_string()]);
    // It waits for the run as long as the sides do, plus the time they may take to start.
    cmd.args(["--start-timeout-s", &(a.start_timeout_s + 10.0).to_string()]);
    match (kit, a.view_control) {
        (Some(d), false) => {
            cmd.arg("--zenoh-config")
                .arg(d.join(config_file(Identity::Observer)));
        }
        (Some(d), true) => {
            cmd.arg("--operator-config")
                .arg(d.join(config_file(Identity::Operator)));
        }
        (None, control) => {
            cmd.args(["--connect", endpoint, "--insecure"]);
            if control {
                cmd.arg("--control");
            }
        }
    }
    cmd.arg("--port").arg(a.view_port.to_string());
    cmd.arg("--url-file").arg(url_file);
    cmd.arg("--out").arg(out);
    if let Some(r) = &a.record {
        cmd.arg("--record").arg(r);
        cmd.args(["--await-summary-s", "10"]);
    }
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::from(file.try_clone()?));
    let mut child = cmd.spawn().context("starting teleop view")?;
    let (tx, rx) = std::sync::mpsc::channel();
    if let Some(stdout) = child.stdout.take() {
        let mut file = file;
        std::thread::spawn(move || {
            let mut sent = false;
            for line in BufReader::new(stdout).lines().map_while(|l| l.ok()) {
                if !sent {
                    if let Some(url) = line
                        .strip_prefix("view: ")
                        .and_then(|l| l.split_whitespace().next())
                    {
                        let _ = tx.send(url.to_string());
                        sent = true;
                        // The URL holds the view's token: not into the log.
                        let _ = writeln!(file, "{}", line.replace(url, &redacted(url)));
                        continue;
                    }
                }
                let _ = writeln!(file, "{line}");
            }
        });
    }
    let deadline = Instant::now() + VIEW_READY;
    loop {
        if let Ok(url) = rx.recv_timeout(Duration::from_millis(20)) {
            return Ok((child, url));
        }
        if let Some(st) = child.try_wait()? {
            bail!(
                "the live view exited ({st}) before serving: {}",
                last_error_line(&log).unwrap_or_else(|| format!("see {}", log.display()))
            );
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            bail!(
                "the live view did not serve within {VIEW_READY:?}; see {}",
                log.display()
            );
        }
    }
}

/// A view URL without its token: `ws://127.0.0.1:P/<token>`.
fn redacted(url: &str) -> String {
    let end = url.find("://").map_or(0, |i| i + 3);
    match url[end..].find('/') {
        Some(i) => format!("{}/<token>", &url[..end + i]),
        None => url.to_string(),
    }
}

/// Waits for the view to end after the run (it ends by itself within a second of the
/// emulator's final status; SIGTERM after 10 s); an error names why it failed.
fn end_view(mut c: Child, logs: &Path) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(10);
    let st = loop {
        if let Some(st) = c.try_wait()? {
            break st;
        }
        if Instant::now() > deadline {
            let _ = Command::new("kill")
                .arg("-TERM")
                .arg(c.id().to_string())
                .status();
            break c.wait()?;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    if st.success() {
        Ok(())
    } else {
        let log = logs.join("view.log");
        bail!(
            "the live view failed ({st}): {}",
            last_error_line(&log).unwrap_or_else(|| format!("see {}", log.display()))
        )
    }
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

fn print_progress(procs: &[Proc], started: Instant, dt_s: f64) {
    let parts: Vec<String> = procs
        .iter()
        .map(|p| {
            let s = p.seen.lock().map(|s| *s).unwrap_or_default();
            match p.status {
                Some(st) if st.success() => format!("{} done", p.name),
                Some(st) => format!("{} FAILED ({st})", p.name),
                None if s.steps == 0 => format!("{} starting", p.name),
                None => format!(
                    "{} t={:.2}/{:.2} s",
                    p.name,
                    s.step as f64 * dt_s,
                    s.steps as f64 * dt_s
                ),
            }
        })
        .collect();
    println!(
        "up: {:5.1} s | {}",
        started.elapsed().as_secs_f64(),
        parts.join(" | ")
    );
}

fn loop_line(r: &SideReport) -> Option<String> {
    let l = r.loop_stats.as_ref()?;
    let safe = r.safe.map_or(0, |s| s.entries);
    Some(format!(
        "loop {:<6}: period error p50 {:.0} / p99 {:.0} / max {:.0} µs, missed deadlines {} (in {} stalls), step p99 {:.0} µs{}, safe-mode entries {safe}",
        r.role.as_str(),
        l.period_error_us.p50,
        l.period_error_us.p99,
        l.period_error_us.max,
        l.missed_deadlines,
        l.missed_episodes,
        l.step_us.p99,
        if l.realtime_priority { " (SCHED_FIFO)" } else { " (normal priority)" },
    ))
}

/// What a change did, in words: `delay_ms=1500, outage 2 s (source schedule[0])`.
pub fn change_text(c: &teleop_common::channel::schedule::Applied) -> String {
    let mut parts: Vec<String> = c.set.iter().map(|(k, v)| format!("{k}={v}")).collect();
    if let Some(o) = c.outage_s {
        parts.push(format!("outage {o} s"));
    }
    format!("{} ({})", parts.join(", "), c.source)
}

/// The safe behaviour's counts, in words.
/// A side's clock offset in words.
pub fn clock_text(c: &teleop_shell::clocksync::ClockOffset) -> String {
    let Some(start) = &c.start else {
        return "offset to the emulator not measured (no answer)".into();
    };
    let mut t = format!(
        "{:+.3} ms ± {:.3} ms from the emulator's at start",
        start.offset_ms, start.uncertainty_ms
    );
    if let (Some(lo), Some(hi)) = (c.offset_min_ms, c.offset_max_ms) {
        t.push_str(&format!(
            "; {} estimates between {lo:+.3} and {hi:+.3} ms",
            c.estimates
        ));
    }
    if c.failed > 0 {
        t.push_str(&format!(", {} exchanges unanswered", c.failed));
    }
    if c.exceeded {
        t.push_str(&format!(
            " — BEYOND --max-clock-offset-ms {}: end-to-end delays are shifted by it",
            c.tolerance_ms
        ));
    }
    t
}

pub fn safe_text(s: &teleop_common::safe::SafeStats) -> String {
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3} s"));
    let mut t = format!(
        "entries {}, steps {}, first {}, last resume {}, age limit up to {:.3} s, bounds {}, too old to resume {}",
        s.entries,
        s.steps,
        opt(s.first_at_s),
        opt(s.last_resume_at_s),
        s.max_age_s,
        s.bound_changes,
        s.too_old_to_resume
    );
    if let Some(since) = s.in_safe_at_end_since_s {
        t.push_str(&format!(", IN SAFE AT THE END since {since:.3} s"));
    }
    t
}

/// Every receive counter of one receiver, in one line.
fn rx_line(rx: &teleop_common::side::RxStats, l: &LinkStats) -> String {
    format!(
        "accepted {}, superseded {}, stale {}, non-finite {}, undecodable {}, inconsistent {}, from the future {}, wrong layout {}, wrong kind {}, before start {}, control ignored {}, queue overflow {}, unexpected steps {}, resent {}",
        rx.accepted,
        rx.superseded,
        rx.stale,
        rx.non_finite,
        rx.undecodable,
        rx.inconsistent,
        rx.from_the_future,
        rx.wrong_layout,
        l.wrong_kind,
        l.before_start,
        l.control_ignored,
        l.queue_overflow,
        l.unexpected_steps,
        l.resent,
    )
}

/// The short summary: metrics, delays, loop statistics, receive counters.
pub fn print_summary(s: &RunSummary, out: &Path) {
    println!("{}", describe(&s.summary));
    for (name, d) in [
        ("master→slave", &s.delay_to_slave),
        ("slave→master", &s.delay_to_master),
    ] {
        let mut line = format!(
            "delay {name}: configured {} | emulator p50 {:.3} / p99 {:.3} ms",
            d.configured, d.emulator_ms.p50, d.emulator_ms.p99
        );
        if let Some(e) = &d.end_to_end_ms {
            line.push_str(&format!(
                " | end to end p50 {:.3} / p99 {:.3} / max {:.3} ms",
                e.p50, e.p99, e.max
            ));
        }
        println!("{line}");
        for g in &d.segments {
            let mut line = format!(
                "  sent from {:7.3} s: emulator p50 {:.3} / p99 {:.3} ms ({} delivered)",
                g.from_s, g.emulator_ms.p50, g.emulator_ms.p99, g.emulator_ms.count
            );
            if let Some(e) = &g.end_to_end_ms {
                line.push_str(&format!(
                    " | end to end p50 {:.3} / p99 {:.3} ms",
                    e.p50, e.p99
                ));
            }
            println!("{line}");
        }
    }
    for c in &s.summary.channel_changes {
        println!(
            "change t={:.3} s (tick {}) {}: {}",
            c.t_s,
            c.tick,
            c.direction.as_str(),
            change_text(c)
        );
    }
    for r in [&s.master, &s.slave] {
        if let Some(c) = &r.clock_offset {
            println!("clock {:<6}: {}", r.role.as_str(), clock_text(c));
        }
    }
    for (name, r) in [
        ("to slave", &s.emulator.release_to_slave),
        ("to master", &s.emulator.release_to_master),
    ] {
        if let (Some(released), Some(matched)) = (r.released, r.matched) {
            let unmatched = released - matched.min(released);
            println!(
                "release {name}: {released} samples released, {matched} to a known subscriber{}",
                if unmatched > 0 {
                    format!(", {unmatched} INTO A LINK WITH NOBODY BEHIND IT")
                } else {
                    String::new()
                }
            );
        }
    }
    for r in [&s.master, &s.slave] {
        if let Some(safe) = &r.safe {
            println!("safe {:<6}: {}", r.role.as_str(), safe_text(safe));
        }
    }
    for r in [&s.master, &s.slave] {
        if let Some(l) = loop_line(r) {
            println!("{l}");
        }
        println!("rx   {:<6}: {}", r.role.as_str(), rx_line(&r.rx, &r.link));
        if r.link.send_superseded + r.link.put_errors > 0 {
            println!(
                "send {:<6}: {} samples dropped before the publisher sent them, {} puts failed",
                r.role.as_str(),
                r.link.send_superseded,
                r.link.put_errors
            );
        }
        if r.log_rows_lost > 0 {
            println!(
                "log  {:<6}: {} ROWS LOST (the disk did not keep up)",
                r.role.as_str(),
                r.log_rows_lost
            );
        }
    }
    for (name, rx) in [
        ("from master", &s.emulator.rx_from_master),
        ("from slave", &s.emulator.rx_from_slave),
    ] {
        println!(
            "rx   emulator {name}: {}",
            rx_line(rx, &LinkStats::default())
        );
    }
    let l = &s.emulator.link;
    println!(
        "link emulator: wrong kind {}, before start {}, queue overflow {}, unexpected steps {}, resent {}",
        l.wrong_kind, l.before_start, l.queue_overflow, l.unexpected_steps, l.resent
    );
    println!("logs in {}", out.display());
}
