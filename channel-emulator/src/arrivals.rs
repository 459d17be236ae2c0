//! Realtime: how each side's samples arrive here (`arrivals_from_master`,
//! `arrivals_from_slave` in `channel.json`): the intervals between the arrivals of
//! consecutive accepted samples, their jitter against the step, and the sequence numbers
//! that never came. The same for every side, ours or a foreign one: what a hardware
//! user needs to see of a device's timing.

use teleop_common::stats::Hist;
use teleop_shell::report::ArrivalStats;

/// One side's arrivals so far.
pub(crate) struct Arrivals {
    dt_ns: u64,
    period: Hist,
    last: Option<(u64, u64)>,
    samples: u64,
    sq_dev_ms: f64,
    gaps: u64,
    missing: u64,
    longest_ns: u64,
}

impl Arrivals {
    pub(crate) fn new(dt_ns: u64) -> Self {
        Self {
            dt_ns,
            period: Hist::new(),
            last: None,
            samples: 0,
            sq_dev_ms: 0.0,
            gaps: 0,
            missing: 0,
            longest_ns: 0,
        }
    }

    /// An accepted sample `seq`, stamped on arrival at `at_ns` (any fixed origin). The
    /// inlet passes only samples newer than every one before, so `seq` grows.
    pub(crate) fn push(&mut self, seq: u64, at_ns: u64) {
        self.samples += 1;
        if let Some((s0, t0)) = self.last {
            let d = at_ns.saturating_sub(t0);
            self.period.record_ns(d);
            let dev = (d as f64 - self.dt_ns as f64) / 1e6;
            self.sq_dev_ms += dev * dev;
            self.longest_ns = self.longest_ns.max(d);
            if seq > s0 + 1 {
                self.gaps += 1;
                self.missing += seq - s0 - 1;
            }
        }
        self.last = Some((seq, at_ns));
    }

    pub(crate) fn stats(&self) -> ArrivalStats {
        let n = self.period.count();
        ArrivalStats {
            samples: self.samples,
            period_ms: self.period.quantiles_ms(),
            jitter_ms: if n == 0 {
                0.0
            } else {
                (self.sq_dev_ms / n as f64).sqrt()
            },
            gaps: self.gaps,
            missing: self.missing,
            longest_silence_ms: self.longest_ns as f64 / 1e6,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periods_gaps_and_jitter_are_counted() {
        let mut a = Arrivals::new(1_000_000);
        // 0, 1, 2 every 1 ms; 3 and 4 lost; 5 at 5 ms; 6 late by 2 ms.
        for (seq, at) in [
            (0, 0),
            (1, 1_000_000),
            (2, 2_000_000),
            (5, 5_000_000),
            (6, 8_000_000),
        ] {
            a.push(seq, at);
        }
        let s = a.stats();
        assert_eq!(s.samples, 5);
        assert_eq!(s.period_ms.count, 4);
        assert_eq!((s.gaps, s.missing), (1, 2));
        assert!((s.longest_silence_ms - 3.0).abs() < 1e-9);
        assert!((s.period_ms.p50 - 1.0).abs() < 1e-9, "{:?}", s.period_ms);
        // Deviations 0, 0, 2, 2 ms: RMS √2.
        assert!((s.jitter_ms - 2f64.sqrt()).abs() < 1e-9, "{}", s.jitter_ms);
    }
}
