//! Realtime: the end-to-end delay of the accepted samples, [`E2e`], overall and by bound.

use teleop_common::stats::Hist;

/// Most segments of the end-to-end delay a side keeps (later changes share the last).
const E2E_SEGMENTS: usize = 256;

/// Realtime end-to-end delay (arrival − sample time) of the accepted samples, overall and
/// split at each bound the emulator sent after the first, by the samples' send time.
#[derive(Debug, Default)]
pub(super) struct E2e {
    pub(super) all: Hist,
    segments: Vec<(f64, Hist)>,
    /// The last bound received (the emulator repeats them: only a new value splits).
    bound_s: Option<f64>,
}

impl E2e {
    /// A bound for tick time `from_s` arrived: a new segment from then on if it differs
    /// from the one before (the first one starts none).
    pub(super) fn phase(&mut self, from_s: f64, bound_s: f64) {
        let previous = self.bound_s.replace(bound_s);
        if previous.is_none_or(|b| b == bound_s) || self.segments.len() >= E2E_SEGMENTS {
            return;
        }
        if self.segments.is_empty() {
            // Everything recorded so far was sent before this first change.
            self.segments.push((0.0, self.all.clone()));
        }
        self.segments.push((from_s, Hist::new()));
    }

    pub(super) fn record(&mut self, sample_t_s: f64, ns: u64) {
        self.all.record_ns(ns);
        if let Some(i) = self.segments.iter().rposition(|(a, _)| *a <= sample_t_s) {
            self.segments[i].1.record_ns(ns);
        }
    }

    pub(super) fn segments(&self) -> Vec<crate::report::E2eSegment> {
        self.segments
            .iter()
            .map(|(from_s, h)| crate::report::E2eSegment {
                from_s: *from_s,
                delay_ms: h.quantiles_ms(),
            })
            .collect()
    }
}
