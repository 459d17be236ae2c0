//! The realtime loop's deadline accounting ([`Deadlines`]) as a plain state machine over
//! times given to it, so tests drive it with any clock they like. The loop in
//! [`crate::side`] reads the wall clock and feeds it; nothing here reads a clock. (The
//! safe behaviour is in the core, `teleop_common::safe`, for every clock.)

use crate::report::{LoopStats, Stalls};
use teleop_common::stats::Hist;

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
    /// The current episode's peak lateness, and the stalls' longest and total, ns.
    peak_ns: u64,
    longest_ns: u64,
    total_ns: u64,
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
            peak_ns: 0,
            longest_ns: 0,
            total_ns: 0,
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
            self.peak_ns = 0;
        }
        if missed && lateness > self.peak_ns {
            // An episode's length is its peak lateness: the first late step's, as a rule
            // (the loop then catches up back to back).
            self.total_ns += lateness - self.peak_ns;
            self.peak_ns = lateness;
            self.longest_ns = self.longest_ns.max(lateness);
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
            stalls: Stalls {
                count: self.episodes,
                longest_ms: self.longest_ns as f64 / 1e6,
                total_ms: self.total_ns as f64 / 1e6,
            },
            step_us: self.step.quantiles_us(),
            final_lateness_us: self.last_lateness_ns as f64 / 1e3,
            publish_us: self.publish.quantiles_us(),
            put_us: Default::default(),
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
        // One stall, as long as its first late step's lateness: step 10 is due at 10 ms
        // and starts at 9.02 + 5 = 14.02 ms, 4.02 ms late.
        assert_eq!(st.stalls.count, 1);
        assert!(
            (st.stalls.longest_ms - 4.02).abs() < 1e-9,
            "{:?}",
            st.stalls
        );
        assert!((st.stalls.total_ms - 4.02).abs() < 1e-9, "{:?}", st.stalls);
        assert_eq!(st.missed_at_s.len(), 4);
        assert!((st.missed_at_s[0] - 0.010).abs() < 1e-12);
    }

    #[test]
    fn stalls_add_up_by_their_peaks() {
        let mut d = Deadlines::new(MS);
        // Two stalls, 3.5 ms and 7 ms, each caught up at once; on time in between.
        let mut k = 0u64;
        let on_time = |d: &mut Deadlines, k: &mut u64, n: u64| {
            for _ in 0..n {
                d.started(*k * MS, *k * MS, 0.0);
                *k += 1;
            }
        };
        on_time(&mut d, &mut k, 5);
        for late in [3_500_000u64, 2_600_000, 1_700_000, 800_000] {
            d.started(k * MS, k * MS + late, 0.0);
            k += 1;
        }
        on_time(&mut d, &mut k, 5);
        for late in [7_000_000u64, 6_100_000, 5_200_000] {
            d.started(k * MS, k * MS + late, 0.0);
            k += 1;
        }
        let st = d.stats(false);
        assert_eq!(st.stalls.count, 2);
        assert!((st.stalls.longest_ms - 7.0).abs() < 1e-9, "{:?}", st.stalls);
        assert!((st.stalls.total_ms - 10.5).abs() < 1e-9, "{:?}", st.stalls);
    }
}
