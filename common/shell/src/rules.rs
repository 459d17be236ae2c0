//! The realtime loop's rules as plain state machines over times given to them, so tests
//! drive them with any clock they like: deadline accounting ([`Deadlines`]) and the safe
//! behaviour when the remote sample grows old ([`SafeRule`]). The loop in
//! [`crate::side`] reads the wall clock and feeds them; nothing here reads a clock.

use crate::report::{LoopStats, SafeStats};
use crate::stats::Hist;

/// How many missed-deadline times a report keeps.
pub const MISSED_KEPT: usize = 32;

/// Lateness, period error and missed deadlines of a periodic loop.
#[derive(Debug, Clone)]
pub struct Deadlines {
    dt_ns: u64,
    period: Hist,
    late: Hist,
    step: Hist,
    publish: Hist,
    missed: u64,
    missed_at: Vec<f64>,
    episodes: u64,
    was_missed: bool,
    prev_start_ns: Option<u64>,
    last_lateness_ns: u64,
}

impl Deadlines {
    /// Accounting for a loop of period `dt_ns`.
    pub fn new(dt_ns: u64) -> Self {
        Self {
            dt_ns,
            period: Hist::new(),
            late: Hist::new(),
            step: Hist::new(),
            publish: Hist::new(),
            missed: 0,
            missed_at: Vec::with_capacity(MISSED_KEPT),
            episodes: 0,
            was_missed: false,
            prev_start_ns: None,
            last_lateness_ns: 0,
        }
    }

    /// A step due at `deadline_ns` started at `start_ns` (any common time base, ns); `t_s`
    /// is its time in the run. Returns whether it missed its deadline (started more than
    /// one period late).
    pub fn started(&mut self, deadline_ns: u64, start_ns: u64, t_s: f64) -> bool {
        let lateness = start_ns.saturating_sub(deadline_ns);
        self.last_lateness_ns = lateness;
        self.late.record_ns(lateness);
        let missed = lateness > self.dt_ns;
        if missed && !self.was_missed {
            self.episodes += 1;
        }
        self.was_missed = missed;
        if missed {
            self.missed += 1;
            if self.missed_at.len() < MISSED_KEPT {
                self.missed_at.push(t_s);
            }
        }
        if let Some(p) = self.prev_start_ns {
            let d = start_ns.saturating_sub(p) as i128 - self.dt_ns as i128;
            self.period.record_ns(d.unsigned_abs() as u64);
        }
        self.prev_start_ns = Some(start_ns);
        missed
    }

    /// The step took `ns` of CPU-side time (receive, control, integrate, publish).
    pub fn took(&mut self, ns: u64) {
        self.step.record_ns(ns);
    }

    /// Publishing the step's sample (the Zenoh put) took `ns`.
    pub fn published(&mut self, ns: u64) {
        self.publish.record_ns(ns);
    }

    /// The report.
    pub fn stats(&self, realtime_priority: bool) -> LoopStats {
        LoopStats {
            realtime_priority,
            period_error_us: self.period.quantiles_us(),
            lateness_us: self.late.quantiles_us(),
            missed_deadlines: self.missed,
            missed_at_s: self.missed_at.clone(),
            missed_episodes: self.episodes,
            step_us: self.step.quantiles_us(),
            final_lateness_us: self.last_lateness_ns as f64 / 1e3,
            publish_us: self.publish.quantiles_us(),
            put_us: Default::default(),
        }
    }
}

/// What [`SafeRule::check`] asks of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafeAction {
    /// Nothing to change.
    Keep,
    /// The remote sample is too old: drop it (e = ė = 0 until a fresh one comes).
    Forget,
}

/// The realtime safe behaviour: when the newest remote sample is older than `max_age_s`,
/// drop it; a fresh sample (newer than anything seen) ends it.
#[derive(Debug, Clone)]
pub struct SafeRule {
    in_safe: bool,
    /// Entry time of the current episode.
    since: Option<f64>,
    stats: SafeStats,
}

impl SafeRule {
    /// A rule that allows samples up to `max_age_s` old.
    pub fn new(max_age_s: f64) -> Self {
        Self {
            in_safe: false,
            since: None,
            stats: SafeStats {
                max_age_s,
                ..SafeStats::default()
            },
        }
    }

    /// Before step `t_s`, with the remote sample's time `remote_t_s` (`None`: none held).
    pub fn check(&mut self, t_s: f64, remote_t_s: Option<f64>) -> SafeAction {
        let mut action = SafeAction::Keep;
        if let Some(r) = remote_t_s {
            if t_s - r > self.stats.max_age_s {
                self.stats.entries += 1;
                self.stats.first_at_s.get_or_insert(t_s);
                if !self.in_safe {
                    tracing::warn!(
                        t = t_s,
                        age_s = t_s - r,
                        "remote sample too old: safe behaviour (e = ė = 0) until samples return"
                    );
                }
                self.in_safe = true;
                self.since = Some(t_s);
                action = SafeAction::Forget;
            }
        }
        if self.in_safe {
            self.stats.steps += 1;
        }
        action
    }

    /// A fresh remote sample was accepted before step `t_s`.
    pub fn fresh(&mut self, t_s: f64) {
        if self.in_safe {
            self.in_safe = false;
            self.stats.last_resume_at_s = Some(t_s);
            tracing::info!(t = t_s, "remote samples are back");
        }
    }

    /// In the safe behaviour now.
    pub fn in_safe(&self) -> bool {
        self.in_safe
    }

    /// The counts, as at the end of the run.
    pub fn stats(&self) -> SafeStats {
        SafeStats {
            in_safe_at_end_since_s: if self.in_safe { self.since } else { None },
            ..self.stats
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn one_stall_is_one_episode_of_missed_deadlines() {
        let mut d = Deadlines::new(MS);
        // On time for 10 steps, then a 5 ms stall, caught up back to back.
        let mut start = 0;
        for k in 0..10u64 {
            start = k * MS + 20_000;
            assert!(!d.started(k * MS, start, k as f64 * 1e-3));
        }
        let resume = start + 5 * MS;
        for k in 10..16u64 {
            let s = resume + (k - 10) * 10_000;
            d.started(k * MS, s, k as f64 * 1e-3);
        }
        let st = d.stats(false);
        // Steps 10..=13 start more than 1 ms late; 14 and 15 are within a period.
        assert_eq!(st.missed_deadlines, 4);
        assert_eq!(st.missed_episodes, 1);
        assert_eq!(st.missed_at_s.len(), 4);
        assert!((st.missed_at_s[0] - 0.010).abs() < 1e-12);
    }

    #[test]
    fn the_safe_rule_enters_once_counts_steps_and_resumes() {
        let mut r = SafeRule::new(0.6);
        assert_eq!(r.check(1.0, Some(0.5)), SafeAction::Keep);
        assert_eq!(r.check(1.2, Some(0.5)), SafeAction::Forget);
        assert!(r.in_safe());
        // The sample is gone: no new entry while none comes.
        for k in 0..100 {
            assert_eq!(r.check(1.2 + k as f64 * 1e-3, None), SafeAction::Keep);
        }
        r.fresh(1.4);
        assert!(!r.in_safe());
        assert_eq!(r.check(1.401, Some(0.9)), SafeAction::Keep);
        let s = r.stats();
        assert_eq!(s.in_safe_at_end_since_s, None);
        assert_eq!(s.entries, 1);
        assert_eq!(s.steps, 101);
        assert_eq!(s.first_at_s, Some(1.2));
        assert_eq!(s.last_resume_at_s, Some(1.4));
    }
}
