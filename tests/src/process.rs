//! A child process of a test ([`Proc`]: killed when dropped, its output in files), what it
//! shows (its progress, its log) and how long it may take.

use super::*;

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

impl Drop for Proc {
    fn drop(&mut self) {
        if self.status.is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

pub(super) fn read(p: &Path) -> String {
    let mut s = String::new();
    if let Ok(mut f) = std::fs::File::open(p) {
        let _ = f.read_to_string(&mut s);
    }
    s
}

/// Runs `teleop` with `args`, expecting success within `limit`; returns its stdout.
pub fn teleop(args: &[String], dir: &Path, name: &str, limit: Duration) -> String {
    let mut p = Proc::spawn(name, "teleop", args, dir);
    p.expect_success(limit);
    p.stdout_text()
}

/// Runs `teleop` with `args`, expecting it to refuse (a failure exit) within `limit`;
/// returns its stderr.
pub fn teleop_refused(args: &[String], dir: &Path, name: &str, limit: Duration) -> String {
    let mut p = Proc::spawn(name, "teleop", args, dir);
    let status = p.wait(limit);
    assert!(!status.success(), "teleop {args:?} was accepted");
    p.stderr_text()
}

/// Asserts that no process wrote a panic message.
pub fn assert_no_panic(procs: &[&Proc]) {
    for p in procs {
        let err = p.stderr_text();
        assert!(!err.contains("panicked"), "{} panicked:\n{err}", p.name);
    }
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
