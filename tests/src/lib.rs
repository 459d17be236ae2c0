//! Harness for the integration tests in `tests/tests/`: the real binaries, spawned as
//! child processes over loopback.
//!
//! - [`bin_dir`] builds `teleop`, `teleop-master`, `teleop-slave` and
//!   `teleop-channel-emulator` in release mode once per test process (a no-op when they
//!   are fresh; `cargo test` alone does not build other packages' binaries) and returns
//!   `target/release`. `TELEOP_BIN_DIR` points elsewhere and skips the build. It builds
//!   them as `cargo build --release --workspace --all-targets`, the same package and target
//!   selection as the README's test command (`cargo test --workspace --release`): Cargo
//!   unifies dependency features over what it builds together and the tests'
//!   dev-dependencies (proptest) add features to shared crates (regex-syntax, bitflags, ...),
//!   so any other selection would compile zenoh and its dependents a second time.
//! - [`Proc`] kills its child when dropped, so a failing test leaves nothing running.
//! - [`free_port`] and [`run_id`] keep parallel tests apart: every run gets its own
//!   OS-chosen loopback port and its own key prefix.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::OnceLock;
use std::time::{Duration, Instant};
use teleop_shell::progress::ProgressLine;

/// Serialises the realtime runs of one test binary: several 1 kHz runs at once on a
/// two-core machine would measure the machine, not the code.
pub fn realtime_slot() -> std::sync::MutexGuard<'static, ()> {
    static SLOT: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SLOT.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The shipped scenario `name` (without `.toml`).
pub fn scenario(name: &str) -> PathBuf {
    workspace()
        .join("deploy/scenarios")
        .join(format!("{name}.toml"))
}

/// Directory holding the four binaries, built on first use.
pub fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        if let Some(d) = std::env::var_os("TELEOP_BIN_DIR") {
            return PathBuf::from(d);
        }
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| workspace().join("target"));
        let mut cargo = Command::new(env!("CARGO"));
        teleop_shell::process::without_package_env(&mut cargo);
        let status = cargo
            .current_dir(workspace())
            .args(["build", "--release", "--workspace", "--all-targets"])
            .status();
        let dir = target.join("release");
        match status {
            Ok(s) if s.success() => {}
            other => eprintln!("cargo build of the binaries: {other:?}; using what is in {}", dir.display()),
        }
        for p in ["teleop", "teleop-master", "teleop-slave", "teleop-channel-emulator"] {
            assert!(
                dir.join(p).is_file(),
                "{p} is missing from {}: run `cargo build --release --bins` first (or set TELEOP_BIN_DIR)",
                dir.display()
            );
        }
        dir
    })
}

/// A fresh, empty directory for one test's outputs.
pub fn out_dir(tag: &str) -> PathBuf {
    let d = workspace()
        .join("target/test-runs")
        .join(format!("{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("creating the test directory");
    d
}

/// A loopback port that was free a moment ago (the OS picks it).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("binding 127.0.0.1:0");
    l.local_addr().expect("local address").port()
}

/// A run id unique to this test process and call.
pub fn run_id(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A child process, killed when dropped; stdout and stderr go to `<dir>/<name>.out|.err`.
#[derive(Debug)]
pub struct Proc {
    /// Short name for messages.
    pub name: String,
    child: Child,
    status: Option<ExitStatus>,
    /// Its stderr file.
    pub stderr: PathBuf,
    /// Its stdout file.
    pub stdout: PathBuf,
}

impl Proc {
    /// Starts `program` (a name in [`bin_dir`]) with `args`.
    pub fn spawn(name: &str, program: &str, args: &[String], dir: &Path) -> Self {
        let mut c = Command::new(bin_dir().join(program));
        c.args(args);
        Self::spawn_command(name, c, dir)
    }

    /// Starts `c` as it is (stdout and stderr to `<dir>/<name>.out|.err`).
    pub fn spawn_command(name: &str, mut c: Command, dir: &Path) -> Self {
        let stdout = dir.join(format!("{name}.out"));
        let stderr = dir.join(format!("{name}.err"));
        let program = format!("{:?}", c.get_program());
        let child = c
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&stdout).expect("stdout file"))
            .stderr(std::fs::File::create(&stderr).expect("stderr file"))
            .spawn()
            .unwrap_or_else(|e| panic!("starting {program}: {e}"));
        Self {
            name: name.into(),
            child,
            status: None,
            stderr,
            stdout,
        }
    }

    /// OS process id.
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// Waits at most `limit` for the exit; panics (killing it) past that.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        let end = Instant::now() + limit;
        loop {
            if let Some(s) = self.status {
                return s;
            }
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
                return s;
            }
            if Instant::now() > end {
                let _ = self.child.kill();
                panic!(
                    "{} did not exit within {limit:?}; stderr:\n{}",
                    self.name,
                    self.stderr_text()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for a successful exit.
    pub fn expect_success(&mut self, limit: Duration) {
        let s = self.wait(limit);
        assert!(
            s.success(),
            "{} exited with {s}; stderr:\n{}",
            self.name,
            self.stderr_text()
        );
    }

    /// SIGKILL, now.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        self.status = self.child.wait().ok();
    }

    /// SIGTERM (lets the process flush its logs).
    pub fn terminate(&self) {
        let _ = Command::new("kill")
            .arg("-TERM")
            .arg(self.id().to_string())
            .status();
    }

    /// Sends `signal` (`STOP`, `CONT`, ...) with kill(1).
    pub fn signal(&self, signal: &str) {
        let _ = Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(self.id().to_string())
            .status();
    }

    /// Everything it wrote on stderr so far.
    pub fn stderr_text(&self) -> String {
        read(&self.stderr)
    }

    /// Everything it wrote on stdout so far.
    pub fn stdout_text(&self) -> String {
        read(&self.stdout)
    }

    /// Whether it is still running (its exit, once seen, is kept for [`Proc::wait`]).
    pub fn running(&mut self) -> bool {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status.is_none()
    }

    /// Waits until `seen(stdout, stderr)` holds (at most `limit`); panics with both texts
    /// past that, or as soon as the process ends without it.
    pub fn wait_for(
        &mut self,
        what: &str,
        limit: Duration,
        mut seen: impl FnMut(&str, &str) -> bool,
    ) {
        let name = self.name.clone();
        wait_until(
            limit,
            || format!("{name}: {what}"),
            || {
                let (out, err) = (self.stdout_text(), self.stderr_text());
                if seen(&out, &err) {
                    return true;
                }
                assert!(
                    self.running(),
                    "{name} ended before {what}: {:?}\nstdout:\n{out}\nstderr:\n{err}",
                    self.status
                );
                false
            },
        );
    }

    /// Waits until a line of its stderr (its log) contains `needle`.
    pub fn wait_for_log(&mut self, needle: &str, limit: Duration) {
        self.wait_for(&format!("a log line with {needle:?}"), limit, |_, err| {
            err.contains(needle)
        });
    }

    /// Waits until a line of its stdout contains `needle`.
    pub fn wait_for_stdout(&mut self, needle: &str, limit: Duration) {
        self.wait_for(&format!("{needle:?} on stdout"), limit, |out, _| {
            out.contains(needle)
        });
    }

    /// The newest progress line `who` printed on its stdout (a side prints its own; `teleop
    /// up` passes its processes' on).
    pub fn progress(&self, who: &str) -> Option<ProgressLine> {
        self.stdout_text()
            .lines()
            .rev()
            .filter_map(ProgressLine::parse)
            .find(|l| l.who == who)
    }

    /// Waits until `who` reports run time `t_s` or later (its progress lines come every
    /// 250 ms); returns the run time reported.
    pub fn wait_for_run_time(&mut self, who: &str, t_s: f64, limit: Duration) -> f64 {
        let mut at = f64::NAN;
        self.wait_for(&format!("{who} at t = {t_s} s"), limit, |out, _| {
            let newest = out
                .lines()
                .rev()
                .filter_map(ProgressLine::parse)
                .find(|l| l.who == who);
            at = newest.map_or(f64::NAN, |l| l.t_s);
            at >= t_s
        });
        at
    }
}

/// How often [`wait_until`] looks again: what the tests wait for is in another process (a
/// line of its output, a file it writes, a port it listens on), which notifies nobody.
pub const POLL: Duration = Duration::from_millis(10);

/// Waits until `ready()` holds, looking every [`POLL`]; panics with `what()` past `limit`.
/// The one bounded wait of the tests: they wait for events through it, never for a time.
pub fn wait_until<W: std::fmt::Display>(
    limit: Duration,
    what: impl FnOnce() -> W,
    ready: impl FnMut() -> bool,
) {
    if !within(limit, ready) {
        panic!("waited {limit:?} in vain for {}", what());
    }
}

/// Waits until some remote subscriber matches `publisher` (at most `limit`): a put sent
/// before the subscriber's declaration arrives is lost. Zenoh's matching listener says when.
pub async fn matched(publisher: &zenoh::pubsub::Publisher<'_>, what: &str, limit: Duration) {
    let listener = publisher
        .matching_listener()
        .await
        .expect("a matching listener");
    if publisher
        .matching_status()
        .await
        .is_ok_and(|m| m.matching())
    {
        return;
    }
    let seen = tokio::time::timeout(limit, async {
        while let Ok(m) = listener.recv_async().await {
            if m.matching() {
                return true;
            }
        }
        false
    })
    .await;
    assert!(
        matches!(seen, Ok(true)),
        "{what} matched no subscriber within {limit:?}"
    );
}

/// [`matched`], for a test without a runtime.
pub fn matched_blocking(publisher: &zenoh::pubsub::Publisher<'_>, what: &str, limit: Duration) {
    use zenoh::Wait;
    let listener = publisher
        .matching_listener()
        .wait()
        .expect("a matching listener");
    if publisher
        .matching_status()
        .wait()
        .is_ok_and(|m| m.matching())
    {
        return;
    }
    let end = Instant::now() + limit;
    loop {
        let left = end.saturating_duration_since(Instant::now());
        match listener.recv_timeout(left) {
            Ok(Some(m)) if m.matching() => return,
            Ok(Some(_)) => {}
            _ => panic!("{what} matched no subscriber within {limit:?}"),
        }
    }
}

/// Tries `attempt` until it gives a value (at most `limit`, again every [`POLL`]); panics with
/// `what` and the last error past that. For a peer that is not there yet: a router that
/// does not listen yet, a run that has not started yet.
pub async fn eventually<T, E: std::fmt::Display>(
    limit: Duration,
    what: &str,
    mut attempt: impl AsyncFnMut() -> Result<T, E>,
) -> T {
    let end = Instant::now() + limit;
    let mut poll = tokio::time::interval(POLL);
    loop {
        poll.tick().await;
        match attempt().await {
            Ok(v) => return v,
            Err(e) if Instant::now() > end => panic!("waited {limit:?} in vain for {what}: {e}"),
            Err(_) => {}
        }
    }
}

/// Whether `ready()` comes to hold within `limit`, looking every [`POLL`].
pub fn within(limit: Duration, mut ready: impl FnMut() -> bool) -> bool {
    let end = Instant::now() + limit;
    while !ready() {
        if Instant::now() > end {
            return false;
        }
        std::thread::sleep(POLL);
    }
    true
}

fn read(p: &Path) -> String {
    let mut s = String::new();
    if let Ok(mut f) = std::fs::File::open(p) {
        let _ = f.read_to_string(&mut s);
    }
    s
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Arguments every process of one run shares.
#[derive(Debug, Clone)]
pub struct RunArgs {
    /// `--scenario` and `--set` arguments.
    pub scenario: Vec<String>,
    /// `sim` or `realtime`.
    pub clock: &'static str,
    /// Key prefix.
    pub run_id: String,
    /// Output directory.
    pub out: PathBuf,
    /// The emulator's endpoint.
    pub endpoint: String,
    /// `--start-timeout-s`.
    pub start_timeout_s: f64,
    /// The run's security kit (`teleop creds`), each process started with its own
    /// configuration from it; `None`: every process with `--insecure`.
    pub kit: Option<PathBuf>,
}

impl RunArgs {
    /// A run of the shipped scenario `name` with overrides.
    pub fn new(name: &str, sets: &[&str], clock: &'static str, out: &Path) -> Self {
        let mut scenario = vec![
            "--scenario".to_string(),
            scenario(name).display().to_string(),
        ];
        for s in sets {
            scenario.extend(["--set".to_string(), s.to_string()]);
        }
        let mut run = Self {
            scenario,
            clock,
            run_id: run_id(name),
            out: out.to_path_buf(),
            endpoint: format!("tcp/127.0.0.1:{}", free_port()),
            start_timeout_s: 20.0,
            kit: None,
        };
        run.kit = Some(run.write_kit(&[]));
        run
    }

    /// Writes fresh credentials for this run with `teleop creds` (plus `extra` options).
    fn write_kit(&self, extra: &[&str]) -> PathBuf {
        std::fs::create_dir_all(&self.out).expect("creating the run directory");
        let dir = self.out.join(format!("zenoh-{}", self.run_id));
        let mut a: Vec<String> = ["creds", "--out", &dir.display().to_string()]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(["--run-id".into(), self.run_id.clone()]);
        a.extend(["--endpoint".into(), self.endpoint.clone()]);
        a.extend(extra.iter().map(|s| s.to_string()));
        teleop(&a, &self.out, "creds", Duration::from_secs(30));
        dir
    }

    /// The same run without authentication (`--insecure`), for tests with foreign clients.
    pub fn insecure(mut self) -> Self {
        self.kit = None;
        self
    }

    /// The same run with every process a client of the router at `endpoint`
    /// (`teleop creds --router`; the router's configuration is `kit/router.json5`).
    pub fn through_router(mut self, endpoint: String) -> Self {
        self.endpoint = endpoint;
        if self.kit.is_some() {
            self.kit = Some(self.write_kit(&["--router"]));
        }
        self
    }

    /// How `who` reaches the others: its configuration from the kit, or `--insecure` with
    /// `--listen` (the emulator without a router) or `--connect`.
    fn zenoh_args(&self, who: &str, listens: bool) -> Vec<String> {
        match &self.kit {
            Some(d) => vec![
                "--zenoh-config".into(),
                d.join(format!("{who}.json5")).display().to_string(),
            ],
            None => vec![
                "--insecure".into(),
                if listens { "--listen" } else { "--connect" }.into(),
                self.endpoint.clone(),
            ],
        }
    }

    fn common(&self) -> Vec<String> {
        let mut a = self.scenario.clone();
        a.extend([
            "--clock".into(),
            self.clock.into(),
            "--run-id".into(),
            self.run_id.clone(),
            "--out".into(),
            self.out.display().to_string(),
            "--start-timeout-s".into(),
            self.start_timeout_s.to_string(),
        ]);
        a
    }

    /// Starts the emulator (listening on the run's endpoint).
    pub fn emulator(&self, name: &str) -> Proc {
        let mut a = self.common();
        a.extend(self.zenoh_args("emulator", true));
        Proc::spawn(name, "teleop-channel-emulator", &a, &self.out)
    }

    /// Starts the emulator as a client of the run's router (see [`RunArgs::through_router`]).
    pub fn emulator_client(&self, name: &str) -> Proc {
        let mut a = self.common();
        a.extend(self.zenoh_args("emulator", false));
        Proc::spawn(name, "teleop-channel-emulator", &a, &self.out)
    }

    /// Starts a side (`master` or `slave`), connecting to the emulator, plus `extra` args.
    pub fn side(&self, role: &str, extra: &[String]) -> Proc {
        let mut a = self.common();
        a.extend(self.zenoh_args(role, false));
        a.extend(extra.iter().cloned());
        Proc::spawn(role, &format!("teleop-{role}"), &a, &self.out)
    }
}

/// Asserts that `side`'s report in `dir` ran all `steps`, entered the safe behaviour and
/// came back from it (`context` goes into the messages).
pub fn assert_safe_and_resumed(dir: &Path, side: &str, steps: u64, context: &str) {
    let r = json(&dir.join(format!("{side}.json")));
    assert_eq!(r["steps"], steps, "{side}");
    let safe = &r["safe"];
    assert!(
        safe["entries"].as_u64() >= Some(1),
        "{side} never went to the safe behaviour: {safe}"
    );
    let (first, back) = (
        safe["first_at_s"].as_f64(),
        safe["last_resume_at_s"].as_f64(),
    );
    assert!(
        first.zip(back).is_some_and(|(f, b)| b > f),
        "{side}: no resume after the safe behaviour ({safe}; {context})"
    );
    assert!(safe["in_safe_at_end_since_s"].is_null(), "{side}: {safe}");
}

/// The sync error (degrees) at the last row of the run in `dir`, and the master's rows.
pub fn last_rows_synchronised(dir: &Path) -> (f64, usize) {
    use teleop_common::log::Log;
    let m = Log::read(&dir.join("master.csv")).expect("master.csv");
    let s = Log::read(&dir.join("slave.csv")).expect("slave.csv");
    let e = teleop_common::metrics::sync_error_deg(&m, &s).expect("sync error");
    (*e.last().expect("rows"), m.rows())
}

/// The ids of the running processes whose parent is `ppid` (from /proc).
pub fn children_of(ppid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in rd.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        if let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) {
            // pid (comm) state ppid ...: comm may hold spaces, so split after the last ')'.
            let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
            let mut f = rest.split_whitespace();
            let state = f.next().unwrap_or("");
            if f.next().and_then(|p| p.parse::<u32>().ok()) == Some(ppid) && state != "Z" {
                out.push(pid);
            }
        }
    }
    out
}

/// Whether process `pid` is still running (not gone, not a zombie).
pub fn is_running(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => {
            let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
            rest.split_whitespace().next() != Some("Z")
        }
        Err(_) => false,
    }
}

/// Runs `teleop` with `args`, expecting success within `limit`; returns its stdout.
pub fn teleop(args: &[String], dir: &Path, name: &str, limit: Duration) -> String {
    let mut p = Proc::spawn(name, "teleop", args, dir);
    p.expect_success(limit);
    p.stdout_text()
}

/// Reads a JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Asserts that no process wrote a panic message.
pub fn assert_no_panic(procs: &[&Proc]) {
    for p in procs {
        let err = p.stderr_text();
        assert!(!err.contains("panicked"), "{} panicked:\n{err}", p.name);
    }
}

/// The Python interpreter of the test clients' virtual environment, `target/py-clients`,
/// made on first use with the pinned packages of [`PYTHON_PACKAGES`] from the Python
/// registry. Panics (the test fails) when it cannot be made: a test whose client is missing
/// fails, it does not skip.
pub fn python() -> PathBuf {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| {
        let env = workspace().join("target/py-clients");
        let py = env.join("bin/python");
        let marker = env.join(format!("installed-{}", PYTHON_PACKAGES.join("+")));
        if marker.is_file() && py.is_file() {
            return py;
        }
        let run = |c: &mut Command, what: &str| {
            let st = c.status().unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(st.success(), "{what} failed ({st})");
        };
        run(
            Command::new("python3").args(["-m", "venv"]).arg(&env),
            "python3 -m venv target/py-clients",
        );
        run(
            Command::new(&py)
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                ])
                .args(PYTHON_PACKAGES),
            "pip install of the test clients",
        );
        std::fs::write(&marker, "").expect("writing the install marker");
        py
    })
    .clone()
}

/// The Python packages the foreign-client tests use, pinned.
pub const PYTHON_PACKAGES: &[&str] =
    &["eclipse-zenoh==1.10.2", "mcap==1.6.0", "websockets==15.0.1"];

/// The Node packages of the Foxglove client test, pinned: the protocol's own client
/// library and the WebSocket it runs over.
pub const NODE_PACKAGES: &[&str] = &["@foxglove/ws-protocol@0.8.0", "ws@8.18.3"];

/// `target/node-clients/node_modules`, made on first use with [`NODE_PACKAGES`] from the
/// npm registry (what `NODE_PATH` must be for `tests/clients/*.cjs`). Panics (the test
/// fails) when it cannot be made.
pub fn node_modules() -> PathBuf {
    static NM: OnceLock<PathBuf> = OnceLock::new();
    NM.get_or_init(|| {
        let root = workspace().join("target/node-clients");
        let nm = root.join("node_modules");
        let marker = root.join(format!(
            "installed-{}",
            NODE_PACKAGES.join("+").replace('/', "_")
        ));
        if marker.is_file() && nm.is_dir() {
            return nm;
        }
        std::fs::create_dir_all(&root).expect("creating target/node-clients");
        // A package.json of our own, so npm installs here and nowhere above.
        std::fs::write(
            root.join("package.json"),
            "{\"name\": \"teleop-test-clients\", \"private\": true}\n",
        )
        .expect("writing package.json");
        let st = Command::new("npm")
            .current_dir(&root)
            .args([
                "install",
                "--no-audit",
                "--no-fund",
                "--silent",
                "--no-save",
            ])
            .args(NODE_PACKAGES)
            .status()
            .unwrap_or_else(|e| {
                panic!("npm install of the Foxglove client: {e} (is Node installed?)")
            });
        assert!(
            st.success(),
            "npm install of the Foxglove client failed ({st})"
        );
        std::fs::write(&marker, "").expect("writing the install marker");
        nm
    })
    .clone()
}

/// The Python block after the HTML comment `<!-- MARKER:start -->` in the documentation:
/// the snippets the tests run as they stand (`impair-snippet` in `docs/channel.md`,
/// `observer-snippet` and `stock-snippet` in `docs/security.md`). The marker is looked for
/// in `README.md` and in every `docs/*.md` page; it must occur exactly once over all of
/// them, else this panics, naming the pages that hold it.
pub fn readme_snippet(marker: &str) -> String {
    let tag = format!("<!-- {marker}:start -->");
    let ws = workspace();
    let mut pages = vec![ws.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(ws.join("docs"))
        .unwrap_or_else(|e| panic!("reading {}: {e}", ws.join("docs").display()))
        .filter_map(|entry| entry.ok().map(|entry| entry.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    pages.extend(docs);
    let mut found = Vec::new();
    for page in &pages {
        let text = std::fs::read_to_string(page)
            .unwrap_or_else(|e| panic!("reading {}: {e}", page.display()));
        for (at, _) in text.match_indices(&tag) {
            found.push((page.clone(), text[at..].to_string()));
        }
    }
    let (page, from) = match found.as_slice() {
        [one] => one,
        [] => panic!("no {tag} in README.md or docs/*.md"),
        many => panic!(
            "{tag} occurs {} times, expected once: {}",
            many.len(),
            many.iter()
                .map(|(p, _)| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    from.split("```python\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .unwrap_or_else(|| panic!("no python block after {tag} in {}", page.display()))
        .to_string()
}

/// Waits until `path` exists (at most `limit`).
pub fn wait_for_file(path: &Path, limit: Duration) {
    wait_until(
        limit,
        || format!("{} to appear", path.display()),
        || path.is_file(),
    );
}

/// The stock Zenoh router the router tests run: `zenohd` [`ZENOHD_VERSION`] from the crate
/// registry, installed on first use with `cargo install zenohd --version V --locked --root
/// target/zenohd` (its build in `target/zenohd/build`, kept, so a rebuild is incremental)
/// and cached there between runs. Panics (the test fails) when it cannot be installed.
pub fn zenohd() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let root = workspace().join("target/zenohd");
        let bin = root.join("bin/zenohd");
        let marker = root.join(format!("installed-{ZENOHD_VERSION}"));
        if marker.is_file() && bin.is_file() {
            return bin;
        }
        let mut cargo = Command::new(env!("CARGO"));
        teleop_shell::process::without_package_env(&mut cargo);
        let st = cargo
            .env("CARGO_TARGET_DIR", root.join("build"))
            .args([
                "install",
                "zenohd",
                "--version",
                ZENOHD_VERSION,
                "--locked",
                "--root",
            ])
            .arg(&root)
            .status()
            .unwrap_or_else(|e| panic!("cargo install zenohd: {e}"));
        assert!(
            st.success(),
            "cargo install zenohd {ZENOHD_VERSION} failed ({st})"
        );
        std::fs::write(&marker, "").expect("writing the install marker");
        bin
    })
    .clone()
}

/// The zenohd the router tests install (the version of the zenoh crate the processes use).
pub const ZENOHD_VERSION: &str = "1.10.2";

/// Where a multi-host test's processes run: the router's host (router and emulator), the
/// master's and the slave's. As root (CI), three network namespaces joined by two veth
/// pairs (router host ↔ master host, router host ↔ slave host) on private addresses that
/// exist only inside them; otherwise all three are this host's loopback.
#[derive(Debug)]
pub struct Hosts {
    /// The namespaces (router, master, slave), `None` on loopback.
    pub netns: Option<[String; 3]>,
    /// The address the master's host reaches the router at.
    pub router_for_master: String,
    /// The address the slave's host reaches the router at.
    pub router_for_slave: String,
}

/// A host of [`Hosts`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Host {
    /// Router and emulator.
    Router,
    /// The master.
    Master,
    /// The slave.
    Slave,
}

impl Hosts {
    /// Network namespaces when this process may make them (root and `ip netns` working),
    /// loopback otherwise. Each call gets its own namespaces and subnets.
    pub fn new() -> Self {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let root = Command::new("id")
            .arg("-u")
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
        if root {
            if let Some(h) = Self::namespaces(pid, n) {
                return h;
            }
            eprintln!("network namespaces could not be made: the hosts are this host's loopback");
        }
        Self {
            netns: None,
            router_for_master: "127.0.0.1".into(),
            router_for_slave: "127.0.0.1".into(),
        }
    }

    fn namespaces(pid: u32, n: u32) -> Option<Self> {
        let tag = format!("{}{n}", pid % 100_000);
        let ns = [
            format!("teleop-{tag}-r"),
            format!("teleop-{tag}-m"),
            format!("teleop-{tag}-s"),
        ];
        // Private subnets 10.A.B.0/24 (A from the pid, B from the call): parallel test
        // processes get different ones, and none exists outside the namespaces.
        let a = 100 + pid % 150;
        let b = (2 * n) % 250;
        let nets = [format!("10.{a}.{b}"), format!("10.{a}.{}", b + 1)];
        let ip = |args: &[&str]| {
            Command::new("ip")
                .args(args)
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        };
        let hosts = Self {
            netns: Some(ns.clone()),
            router_for_master: format!("{}.1", nets[0]),
            router_for_slave: format!("{}.1", nets[1]),
        };
        for name in &ns {
            if !ip(&["netns", "add", name]) || !ip(&["-n", name, "link", "set", "lo", "up"]) {
                return None; // `hosts` drops: what was made is removed
            }
        }
        for (i, net) in nets.iter().enumerate() {
            let (near, far) = (format!("tr{tag}{i}a"), format!("tr{tag}{i}b"));
            let other = &ns[i + 1];
            let ok = ip(&[
                "link", "add", &near, "netns", &ns[0], "type", "veth", "peer", "name", &far,
                "netns", other,
            ]) && ip(&[
                "-n",
                &ns[0],
                "addr",
                "add",
                &format!("{net}.1/24"),
                "dev",
                &near,
            ]) && ip(&[
                "-n",
                other,
                "addr",
                "add",
                &format!("{net}.2/24"),
                "dev",
                &far,
            ]) && ip(&["-n", &ns[0], "link", "set", &near, "up"])
                && ip(&["-n", other, "link", "set", &far, "up"]);
            if !ok {
                return None;
            }
        }
        Some(hosts)
    }

    /// Whether the hosts are namespaces (otherwise loopback).
    pub fn separate(&self) -> bool {
        self.netns.is_some()
    }

    /// A command running `program` on `host`.
    pub fn command(&self, host: Host, program: &Path) -> Command {
        match &self.netns {
            Some(ns) => {
                let i = match host {
                    Host::Router => 0,
                    Host::Master => 1,
                    Host::Slave => 2,
                };
                let mut c = Command::new("ip");
                c.args(["netns", "exec", &ns[i]]).arg(program);
                c
            }
            None => Command::new(program),
        }
    }

    /// The address `host` reaches the router at.
    pub fn router_address(&self, host: Host) -> &str {
        match host {
            Host::Router => "127.0.0.1",
            Host::Master => &self.router_for_master,
            Host::Slave => &self.router_for_slave,
        }
    }
}

impl Default for Hosts {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        if let Some(ns) = &self.netns {
            for name in ns {
                // Its veth ends go with it.
                let _ = Command::new("ip")
                    .args(["netns", "del", name])
                    .stderr(Stdio::null())
                    .status();
            }
        }
    }
}
