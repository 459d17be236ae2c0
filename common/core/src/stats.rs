//! Bounded-memory histograms: the channel's achieved delays (in ns) and the processes'
//! loop timing and end-to-end delays (in µs).
//!
//! Runs may last hours at 1 kHz, so samples are binned, not kept: a log-linear histogram
//! over whole units (ns or µs, the caller's choice), exact below 8192 units and within
//! 1/4096 of the value above (±61 µs at 500 ms in µs; ±61 ns in ns), in about 1 MB whose
//! untouched pages the OS never materialises. O(1) per sample.

use serde::{Deserialize, Serialize};

/// Sub-buckets per power of two above the exact range.
const SUB_BITS: u32 = 12;
const SUB: usize = 1 << SUB_BITS;
/// Values below this are binned exactly.
const EXACT: u64 = 2 * SUB as u64;
const OCTAVES: usize = 64 - SUB_BITS as usize - 1;

/// A histogram of non-negative integer values (whole µs or ns).
#[derive(Clone)]
pub struct Hist {
    counts: Vec<u32>,
    count: u64,
    sum: f64,
    min: u64,
    max: u64,
}

impl std::fmt::Debug for Hist {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hist")
            .field("count", &self.count)
            .field("min", &self.min)
            .field("max", &self.max)
            .finish()
    }
}

impl Default for Hist {
    fn default() -> Self {
        Self::new()
    }
}

fn bucket(v: u64) -> usize {
    if v < EXACT {
        return v as usize;
    }
    let e = 63 - v.leading_zeros(); // >= SUB_BITS + 1
    let shift = e - SUB_BITS;
    let m = (v >> shift) as usize; // in [SUB, 2 SUB)
    EXACT as usize + (shift as usize - 1) * SUB + (m - SUB)
}

/// Midpoint of a bucket, µs.
fn middle(i: usize) -> f64 {
    if i < EXACT as usize {
        return i as f64;
    }
    let j = i - EXACT as usize;
    let shift = j / SUB + 1;
    let m = (j % SUB + SUB) as f64;
    let width = (1u64 << shift) as f64;
    m * width + (width - 1.0) / 2.0
}

impl Hist {
    /// An empty histogram.
    pub fn new() -> Self {
        Self {
            counts: vec![0; EXACT as usize + OCTAVES * SUB],
            count: 0,
            sum: 0.0,
            min: u64::MAX,
            max: 0,
        }
    }

    /// Records one value (in the histogram's unit).
    pub fn record(&mut self, us: u64) {
        let i = bucket(us).min(self.counts.len() - 1);
        self.counts[i] = self.counts[i].saturating_add(1);
        self.count += 1;
        self.sum += us as f64;
        self.min = self.min.min(us);
        self.max = self.max.max(us);
    }

    /// Records a duration in nanoseconds (rounded to µs).
    pub fn record_ns(&mut self, ns: u64) {
        self.record(ns.saturating_add(500) / 1000);
    }

    /// Number of values recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Nearest-rank percentile `p` in [0, 100], in the histogram's unit, clamped to
    /// [min, max] (so a constant value reports exactly).
    pub fn percentile(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((p / 100.0) * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        // No bin below the smallest value's holds anything: start there (a 500 ms delay
        // in ns is half a million empty bins in).
        let first = bucket(self.min).min(self.counts.len() - 1);
        for (i, c) in self.counts.iter().enumerate().skip(first) {
            seen += u64::from(*c);
            if seen >= rank {
                return middle(i).clamp(self.min as f64, self.max as f64);
            }
        }
        self.max as f64
    }

    /// Summary in microseconds.
    pub fn quantiles_us(&self) -> Quantiles {
        self.quantiles(1.0)
    }

    /// Summary in milliseconds.
    pub fn quantiles_ms(&self) -> Quantiles {
        self.quantiles(1e-3)
    }

    /// Summary with every value multiplied by `scale` (e.g. 1e-6 for ns → ms).
    pub fn quantiles(&self, scale: f64) -> Quantiles {
        if self.count == 0 {
            return Quantiles::default();
        }
        Quantiles {
            count: self.count,
            mean: self.sum / self.count as f64 * scale,
            min: self.min as f64 * scale,
            p50: self.percentile(50.0) * scale,
            p99: self.percentile(99.0) * scale,
            p999: Some(self.percentile(99.9) * scale),
            max: self.max as f64 * scale,
        }
    }
}

/// Count, mean, extremes and percentiles of a histogram, in the unit its field name says.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Values recorded.
    pub count: u64,
    /// Mean.
    pub mean: f64,
    /// Smallest.
    pub min: f64,
    /// Median (nearest rank).
    pub p50: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// 99.9th percentile (nearest rank; `null` where the source keeps none).
    #[serde(default)]
    pub p999: Option<f64>,
    /// Largest.
    pub max: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_are_monotonic_and_fine() {
        let mut prev = 0;
        for v in [
            0u64,
            1,
            100,
            8191,
            8192,
            8193,
            10_000,
            500_000,
            500_064,
            1 << 40,
        ] {
            let b = bucket(v);
            assert!(b >= prev, "{v}");
            prev = b;
            let m = middle(b);
            assert!(
                (m - v as f64).abs() <= (v as f64 / SUB as f64).max(0.5),
                "{v} -> {m}"
            );
        }
        assert!(bucket(u64::MAX) < EXACT as usize + OCTAVES * SUB);
    }

    #[test]
    fn percentiles_are_close() {
        let mut h = Hist::new();
        for v in 1..=1000u64 {
            h.record(v * 1000);
        }
        let q = h.quantiles_ms();
        assert_eq!(q.count, 1000);
        assert!((q.p50 - 500.0).abs() < 0.1, "{}", q.p50);
        assert!((q.p99 - 990.0).abs() < 0.3, "{}", q.p99);
        assert_eq!((q.min, q.max), (1.0, 1000.0));
        assert_eq!(Hist::new().quantiles_us(), Quantiles::default());
    }
}
