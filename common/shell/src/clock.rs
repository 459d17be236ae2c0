//! Wall-clock time for the realtime mode, and precise waits.
//!
//! The run's epoch is a UNIX time in nanoseconds, so processes on different hosts (with
//! synchronised clocks) agree on what `t` means. Within a process, time is read from the
//! monotonic clock mapped once onto UNIX time at start: an NTP step in the middle of a run
//! cannot make a control period jump.
//!
//! Timers in tokio (and a plain `thread::sleep`) wake up tens of microseconds to a
//! millisecond late, far too coarse for a 1 kHz loop with a 200 µs jitter budget. So
//! [`WallClock::sleep_until`] sleeps until [`SPIN_MARGIN`] before the deadline and then
//! spins to it. The spin is kept short because the machine may have two cores for three
//! processes.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// How long before a deadline a wait stops sleeping and starts spinning.
pub const SPIN_MARGIN: Duration = Duration::from_micros(150);

/// Monotonic time mapped onto UNIX nanoseconds.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    base_unix_ns: u64,
    base: Instant,
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl WallClock {
    /// Maps now.
    pub fn new() -> Self {
        Self::shifted(0)
    }

    /// Maps now, reading `offset_ns` ahead of the host's clock (negative: behind): a
    /// process with it behaves as on a host whose clock is that far off. The sides' hidden
    /// `--inject-clock-offset-ms` gives theirs one, to test the clock-offset estimate
    /// ([`crate::clocksync`]) without skewed hosts.
    pub fn shifted(offset_ns: i64) -> Self {
        let unix = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        let host = u64::try_from(unix.as_nanos()).unwrap_or(u64::MAX);
        Self {
            base_unix_ns: host.saturating_add_signed(offset_ns),
            base: Instant::now(),
        }
    }

    /// Now, UNIX ns.
    pub fn now_unix_ns(&self) -> u64 {
        self.unix_ns_of(Instant::now())
    }

    /// An instant as UNIX ns.
    pub fn unix_ns_of(&self, at: Instant) -> u64 {
        let since = at.saturating_duration_since(self.base).as_nanos();
        self.base_unix_ns
            .saturating_add(u64::try_from(since).unwrap_or(u64::MAX))
    }

    /// The instant of a UNIX time (clamped to this clock's start).
    pub fn instant_of(&self, unix_ns: u64) -> Instant {
        self.base + Duration::from_nanos(unix_ns.saturating_sub(self.base_unix_ns))
    }

    /// Nanoseconds since `epoch_unix_ns` (0 before it).
    pub fn since_ns(&self, epoch_unix_ns: u64) -> u64 {
        self.now_unix_ns().saturating_sub(epoch_unix_ns)
    }

    /// Sleeps, then spins, until `deadline`. Returns the instant it returned at.
    pub fn sleep_until(&self, deadline: Instant) -> Instant {
        spin_sleep_until(deadline, SPIN_MARGIN)
    }
}

/// Priority asked for by the realtime loops (SCHED_FIFO, 1–99).
pub const LOOP_PRIORITY: u8 = 50;

/// Moves the calling thread to SCHED_FIFO at `priority`, so its wake-ups preempt ordinary
/// work (a compile on the same two cores delays a normal thread by milliseconds). Needs
/// root or CAP_SYS_NICE / an rtprio limit; on refusal the loop runs at normal priority and
/// the reason is returned. The kernel's RT throttling (95% by default) still bounds what a
/// runaway loop can take.
pub fn try_realtime_priority(priority: u8) -> Result<(), String> {
    #[cfg(target_os = "linux")]
    {
        use thread_priority::{
            set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy,
            ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        };
        let value = ThreadPriorityValue::try_from(priority).map_err(|e| e.to_string())?;
        set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Crossplatform(value),
            ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
        )
        .map_err(|e| format!("{e:?}"))
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = priority;
        Err("SCHED_FIFO is only asked for on Linux".into())
    }
}

/// A thread at `SCHED_IDLE` that spins until dropped, so the CPU it runs on never goes
/// idle. On a virtual machine an idle virtual CPU is halted, and waking it for a timer can
/// take a millisecond or more: measured here, that is most of the realtime loop's missed
/// deadlines. Anything else that wants the CPU preempts an idle-class thread at once, so it
/// costs power and host CPU time, not latency. Off unless asked for (`--keep-cpus-awake`).
#[derive(Debug)]
pub struct KeepAwake {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl KeepAwake {
    /// Starts the spinning thread (`None` where SCHED_IDLE cannot be had: spinning at
    /// normal priority would steal time from the loops).
    pub fn start() -> Option<Self> {
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let (tx, rx) = std::sync::mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("keep-awake".into())
            .spawn(move || {
                let ok = idle_priority();
                let _ = tx.send(ok);
                if ok {
                    while !flag.load(Ordering::Relaxed) {
                        std::hint::spin_loop();
                    }
                }
            })
            .ok()?;
        if rx.recv().unwrap_or(false) {
            Some(Self {
                stop,
                thread: Some(thread),
            })
        } else {
            let _ = thread.join();
            None
        }
    }
}

impl Drop for KeepAwake {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn idle_priority() -> bool {
    #[cfg(target_os = "linux")]
    {
        use thread_priority::{
            set_thread_priority_and_policy, thread_native_id, NormalThreadSchedulePolicy,
            ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        };
        let Ok(zero) = ThreadPriorityValue::try_from(0u8) else {
            return false;
        };
        set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Crossplatform(zero),
            ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle),
        )
        .is_ok()
    }
    #[cfg(not(target_os = "linux"))]
    {
        false
    }
}

/// Sleeps until `margin` before `deadline`, then spins to it.
pub fn spin_sleep_until(deadline: Instant, margin: Duration) -> Instant {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return now;
        }
        let left = deadline - now;
        if left > margin {
            std::thread::sleep(left - margin);
        } else {
            std::hint::spin_loop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shifted_clock_reads_its_offset_ahead_and_others_are_not_touched() {
        let offset = 250_000_000i64;
        let (host, ahead, behind) = (
            WallClock::new(),
            WallClock::shifted(offset),
            WallClock::shifted(-offset),
        );
        let now = Instant::now();
        let d = |c: &WallClock| c.unix_ns_of(now) as i128 - host.unix_ns_of(now) as i128;
        // The three mappings were taken microseconds apart.
        assert!(
            (d(&ahead) - i128::from(offset)).abs() < 5_000_000,
            "{}",
            d(&ahead)
        );
        assert!(
            (d(&behind) + i128::from(offset)).abs() < 5_000_000,
            "{}",
            d(&behind)
        );
        // A clock made afterwards is the host's again: no process-wide state.
        assert!(d(&WallClock::new()).abs() < 5_000_000);
    }

    #[test]
    fn mapping_round_trips() {
        let c = WallClock::new();
        let now = Instant::now();
        let u = c.unix_ns_of(now);
        let back = c.instant_of(u);
        let diff = if back > now { back - now } else { now - back };
        assert!(diff < Duration::from_micros(1));
        assert_eq!(c.since_ns(u64::MAX), 0);
    }

    #[test]
    fn waits_end_at_or_after_the_deadline() {
        let d = Instant::now() + Duration::from_millis(2);
        let woke = spin_sleep_until(d, SPIN_MARGIN);
        assert!(woke >= d);
    }
}
