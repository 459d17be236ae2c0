//! Delay traces: delays read from a CSV file, per message or over time.

use super::config::{ms_to_ns, ChannelError};

/// Delays read from a CSV file, replacing `delay_ms` + jitter when given.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayTrace {
    kind: TraceKind,
}

#[derive(Debug, Clone, PartialEq)]
enum TraceKind {
    /// Delays in ns, used cyclically, one per departing message.
    PerMessage(Vec<u64>),
    /// Piecewise constant: `delay_ns[i]` from `t_ns[i]` on; `t_ns` non-decreasing.
    ByTime { t_ns: Vec<u64>, delay_ns: Vec<u64> },
}

impl DelayTrace {
    /// Parses a delay trace.
    ///
    /// Format: comma-separated, fields trimmed, blank lines and lines starting with `#`
    /// ignored. The first remaining line is a header if any of its fields is not a
    /// number (its content is free, its column count must match the data). Then either
    ///
    /// - one column `delay_ms`: the delays of successive departing messages, reused
    ///   cyclically (message `k` gets row `k mod n`); or
    /// - two columns `t_s,delay_ms`: a piecewise-constant delay over the departure time
    ///   (seconds since the run's start, non-decreasing, `>= 0`): a message gets the value
    ///   of the last row with `t_s <= departure time`, or the first row's before it.
    ///
    /// The departure time is the push time unless `rate_mode = "latest"` holds the
    /// message to a slot boundary. Delays must be finite and `>= 0`; they are rounded to
    /// whole nanoseconds.
    pub fn parse(text: &str) -> Result<Self, ChannelError> {
        const NUMBER: &str = "a number";
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut header_cols: Option<usize> = None;
        let mut seen_row = false;
        let mut columns: Option<usize> = None;
        let mut t_ns: Vec<u64> = Vec::new();
        let mut delay_ns: Vec<u64> = Vec::new();
        let mut last_t_s = f64::NEG_INFINITY;

        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let trimmed = raw.trim();
            if trimmed.is_empty() || trimmed.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = trimmed.split(',').map(str::trim).collect();
            let first_row = !seen_row;
            seen_row = true;
            let parsed: Vec<Option<f64>> = fields.iter().map(|f| f.parse::<f64>().ok()).collect();
            if first_row && parsed.iter().any(Option::is_none) {
                header_cols = Some(fields.len());
                continue;
            }
            if let Some(bad) = fields.iter().zip(&parsed).find(|(_, p)| p.is_none()) {
                return Err(ChannelError::Trace {
                    line,
                    expected: NUMBER,
                    got: (*bad.0).to_string(),
                });
            }
            let values: Vec<f64> = parsed.into_iter().flatten().collect();
            match columns {
                None => {
                    if values.len() > 2 {
                        return Err(ChannelError::Trace {
                            line,
                            expected: "one column (delay_ms) or two columns (t_s,delay_ms)",
                            got: trimmed.to_string(),
                        });
                    }
                    if header_cols.is_some_and(|h| h != values.len()) {
                        return Err(ChannelError::Trace {
                            line,
                            expected: "as many columns as the header",
                            got: trimmed.to_string(),
                        });
                    }
                    columns = Some(values.len());
                }
                Some(1) if values.len() != 1 => {
                    return Err(ChannelError::Trace {
                        line,
                        expected: "one column (delay_ms), like the first data row",
                        got: trimmed.to_string(),
                    });
                }
                Some(2) if values.len() != 2 => {
                    return Err(ChannelError::Trace {
                        line,
                        expected: "two columns (t_s,delay_ms), like the first data row",
                        got: trimmed.to_string(),
                    });
                }
                Some(_) => {}
            }
            let d = values[values.len() - 1];
            if !(d.is_finite() && d >= 0.0) {
                return Err(ChannelError::Trace {
                    line,
                    expected: "a finite delay_ms >= 0",
                    got: fields[fields.len() - 1].to_string(),
                });
            }
            if values.len() == 2 {
                let t = values[0];
                if !(t.is_finite() && t >= 0.0) {
                    return Err(ChannelError::Trace {
                        line,
                        expected: "a finite t_s >= 0",
                        got: fields[0].to_string(),
                    });
                }
                if t < last_t_s {
                    return Err(ChannelError::Trace {
                        line,
                        expected: "t_s not less than the previous row's",
                        got: fields[0].to_string(),
                    });
                }
                last_t_s = t;
                t_ns.push((t * 1e9).round() as u64);
            }
            delay_ns.push(ms_to_ns(d));
        }

        match columns {
            None => Err(ChannelError::TraceEmpty),
            Some(1) => Ok(Self {
                kind: TraceKind::PerMessage(delay_ns),
            }),
            Some(_) => Ok(Self {
                kind: TraceKind::ByTime { t_ns, delay_ns },
            }),
        }
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        match &self.kind {
            TraceKind::PerMessage(d) => d.len(),
            TraceKind::ByTime { delay_ns, .. } => delay_ns.len(),
        }
    }

    /// Always false for a parsed trace (parsing rejects empty ones).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The largest delay, ns, of a message departing at `at_ns`: the value in force then
    /// for a trace over time, the largest value for a per-message trace.
    pub(crate) fn bound_ns(&self, at_ns: u64) -> u64 {
        match &self.kind {
            TraceKind::PerMessage(d) => d.iter().copied().max().unwrap_or(0),
            TraceKind::ByTime { .. } => self.delay_ns(0, at_ns),
        }
    }

    /// The smallest delay, ns, of a message departing at `from_ns` or later: the smallest
    /// value of a per-message trace; for a trace over time, the smallest of the value in
    /// force at `from_ns` and every later row.
    pub(crate) fn lower_bound_ns(&self, from_ns: u64) -> u64 {
        match &self.kind {
            TraceKind::PerMessage(d) => d.iter().copied().min().unwrap_or(0),
            TraceKind::ByTime { t_ns, delay_ns } => {
                let first = t_ns.partition_point(|&t| t <= from_ns).saturating_sub(1);
                delay_ns[first.min(delay_ns.len().saturating_sub(1))..]
                    .iter()
                    .copied()
                    .min()
                    .unwrap_or(0)
            }
        }
    }

    /// Delay in ns for the `index`-th departing message, departing at `depart_ns`.
    pub(crate) fn delay_ns(&self, index: u64, depart_ns: u64) -> u64 {
        match &self.kind {
            TraceKind::PerMessage(d) => {
                let n = d.len() as u64;
                if n == 0 {
                    0
                } else {
                    d[(index % n) as usize]
                }
            }
            TraceKind::ByTime { t_ns, delay_ns } => {
                let after = t_ns.partition_point(|&t| t <= depart_ns);
                delay_ns.get(after.saturating_sub(1)).copied().unwrap_or(0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn trace_parses_one_column_with_header() {
        let t = DelayTrace::parse("delay_ms\n10\n 20.5 \n\n# comment\n0\n").expect("valid");
        assert_eq!(t.len(), 3);
        assert!(!t.is_empty());
        assert_eq!(t.kind, TraceKind::PerMessage(vec![10 * MS, 20_500_000, 0]));
        let t = DelayTrace::parse("\u{feff}5\n6").expect("valid, no header, BOM");
        assert_eq!(t.kind, TraceKind::PerMessage(vec![5 * MS, 6 * MS]));
    }

    #[test]
    fn trace_parses_two_columns() {
        let t = DelayTrace::parse("t_s, delay_ms\n0.5,10\n1.0,20\n1.0,25\n2,5\n").expect("valid");
        assert_eq!(t.len(), 4);
        let at = |s: f64| t.delay_ns(0, (s * 1e9) as u64) / MS;
        assert_eq!(at(0.0), 10, "before the first row: the first value");
        assert_eq!(at(0.5), 10);
        assert_eq!(at(0.999), 10);
        assert_eq!(at(1.0), 25, "the last row with t_s <= t");
        assert_eq!(at(1.9), 25);
        assert_eq!(at(2.0), 5);
        assert_eq!(at(1e6), 5);
    }

    #[test]
    fn trace_errors_name_the_line() {
        let err = |text: &str| DelayTrace::parse(text).unwrap_err();
        let line = |text: &str| match err(text) {
            ChannelError::Trace { line, .. } => line,
            other => panic!("unexpected {other:?}"),
        };
        assert_eq!(
            err("delay_ms\n10\nabc\n"),
            ChannelError::Trace {
                line: 3,
                expected: "a number",
                got: "abc".into()
            }
        );
        assert_eq!(line("10\n20,3\n"), 2);
        assert_eq!(line("0,10\n1\n"), 2);
        assert_eq!(line("1,2,3\n"), 1);
        assert_eq!(line("t_s,delay_ms\n5\n"), 2);
        assert_eq!(line("# x\n\n10\n-1\n"), 4);
        assert_eq!(line("10\nnan\n"), 2);
        assert_eq!(line("10\ninf\n"), 2);
        assert_eq!(line("0,1\n2,1\n1,1\n"), 3);
        assert_eq!(line("-1,1\n"), 1);
        assert_eq!(line("10\n,\n"), 2);
        assert_eq!(err(""), ChannelError::TraceEmpty);
        assert_eq!(err("delay_ms\n\n# nothing\n"), ChannelError::TraceEmpty);
        let msg = err("delay_ms\n10\nabc\n").to_string();
        assert!(msg.contains("line 3") && msg.contains("abc"), "{msg}");
    }
}
