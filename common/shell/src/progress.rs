//! The progress line: one format ([`ProgressLine`]'s `Display`) that the processes print
//! ([`Progress`]) and one parser ([`ProgressLine::parse`]) that `teleop up` reads it with:
//! `progress <who> step=K/N t_s=T`.

use std::io::Write;
use std::time::{Duration, Instant};

/// One progress report: `who` has done `step` of `steps` steps, run time `t_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct ProgressLine {
    /// `master`, `slave` or `emulator`.
    pub who: String,
    /// Steps done.
    pub step: u64,
    /// Steps of the run.
    pub steps: u64,
    /// Run time of `step`, s.
    pub t_s: f64,
}

impl ProgressLine {
    /// The line of `who` after `k` of `steps` steps of `dt_s`.
    pub fn new(who: &str, k: u64, steps: u64, dt_s: f64) -> Self {
        Self {
            who: who.to_string(),
            step: k,
            steps,
            t_s: k as f64 * dt_s,
        }
    }

    /// Reads a line printed by [`Progress`]; `None` for any other line.
    pub fn parse(line: &str) -> Option<Self> {
        let mut w = line.strip_prefix("progress ")?.split_whitespace();
        let who = w.next()?.to_string();
        let (k, n) = w.next()?.strip_prefix("step=")?.split_once('/')?;
        let t_s = w.next()?.strip_prefix("t_s=")?.parse().ok()?;
        Some(Self {
            who,
            step: k.parse().ok()?,
            steps: n.parse().ok()?,
            t_s,
        })
    }
}

impl std::fmt::Display for ProgressLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "progress {} step={}/{} t_s={:.3}",
            self.who, self.step, self.steps, self.t_s
        )
    }
}

/// How often a process reports progress: several times per second, so that `teleop up`'s
/// once-a-second line never shows a stale value (reports at a hair over 1 s alias with it).
pub const PROGRESS_EVERY: Duration = Duration::from_millis(250);

/// One `progress` line on stdout every [`PROGRESS_EVERY`]: `progress <who> step=K/N t_s=T`.
/// `teleop up` reads these to show how far a run is. The lines are printed by a thread of
/// their own: a loop's [`Progress::tick`] is one atomic store, so a stalled reader of
/// stdout (a full pipe) or the stdout lock can never hold up a realtime loop.
#[derive(Debug)]
pub struct Progress {
    k: std::sync::Arc<std::sync::atomic::AtomicU64>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Progress {
    /// Starts the printer; the first line comes after [`PROGRESS_EVERY`].
    pub fn new(who: &'static str, steps: u64, dt_s: f64) -> Self {
        use std::sync::atomic::Ordering;
        let k = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (k2, stop2) = (k.clone(), stop.clone());
        let print = move |k: u64| {
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{}", ProgressLine::new(who, k, steps, dt_s));
            let _ = out.flush();
        };
        let thread = std::thread::Builder::new()
            .name("progress".into())
            .spawn(move || {
                let mut next = Instant::now() + PROGRESS_EVERY;
                let mut last = None;
                loop {
                    let done = stop2.load(Ordering::Acquire);
                    let now = k2.load(Ordering::Relaxed);
                    if done || now >= steps {
                        // The last line, always.
                        if last != Some(now) {
                            print(now);
                        }
                        return;
                    }
                    if Instant::now() >= next {
                        next += PROGRESS_EVERY;
                        print(now);
                        last = Some(now);
                    }
                    // Woken at once by the drop: a finished run does not wait out the nap.
                    std::thread::park_timeout(Duration::from_millis(20));
                }
            })
            .ok();
        Self { k, stop, thread }
    }

    /// Records that `k` steps are done.
    pub fn tick(&mut self, k: u64) {
        self.k.store(k, std::sync::atomic::Ordering::Relaxed);
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Release);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_parses_back() {
        let l = ProgressLine::new("master", 1500, 10_000, 0.001);
        let text = l.to_string();
        assert_eq!(text, "progress master step=1500/10000 t_s=1.500");
        assert_eq!(ProgressLine::parse(&text), Some(l));
        assert_eq!(ProgressLine::parse("up: something else"), None);
        assert_eq!(ProgressLine::parse("progress master step=x/10 t_s=0"), None);
    }
}
