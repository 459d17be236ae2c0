//! One direction of the network impairment model: pure, seeded, in simulated time.
//!
//! Both the in-process simulator and the `teleop-channel-emulator` process drive an
//! [`Impairment`] per direction (`channel.to_slave`, `channel.to_master`). Nothing here
//! reads a clock: every call takes `now_ns`, integer nanoseconds since the run's common
//! start, and every random draw comes from [`Rng`] streams derived from the seed given to
//! [`Impairment::new`], so a seed reproduces the exact delivery sequence.
//!
//! Each pushed message goes through
//!
//! 1. the **rate limiter** ([`ChannelConfig::rate_hz`], [`RateMode`]), which decides
//!    whether and when the message *departs*;
//! 2. **loss** ([`LossConfig`]), drawn once per departing message;
//! 3. **delay** (`delay_ms` plus [`JitterConfig`], or a [`DelayTrace`]), drawn once per
//!    departing message, lost or not, so that changing the loss settings does not shift
//!    the delays of the messages that get through;
//! 4. **order** ([`Order`]), which decides whether later messages may overtake;
//! 5. the delivery queue, emptied by [`Impairment::poll`].
//!
//! Calls must come with non-decreasing `now_ns`; an earlier time is treated as the latest
//! time already seen. Calls at the same `now_ns` take effect in call order.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

use serde::{Deserialize, Serialize};

use crate::rng::Rng;
use crate::stats::Hist;

/// Stream numbers for [`Rng::derive`]; 0 is left unused on purpose.
const JITTER_STREAM: u64 = 1;
const LOSS_STREAM: u64 = 2;

/// Largest accepted `rate_hz`: the slot period must stay at least 1 ns.
const MAX_RATE_HZ: f64 = 1e9;

/// Settings of one direction of the channel, as found under `channel.to_slave` and
/// `channel.to_master` in a scenario. Every field has a default: an empty table is a
/// perfect channel (no delay, no jitter, no rate limit, no loss, in order).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelConfig {
    /// Constant base delay in milliseconds, finite and `>= 0`. Default 0.
    pub delay_ms: f64,
    /// Random extra delay added to `delay_ms` per message. Default none.
    pub jitter: JitterConfig,
    /// At most this many messages per second leave the sender; `0` (the default) means
    /// unlimited. Finite, in `[0, 1e9]`. The slot period is `round(1e9 / rate_hz)` ns.
    pub rate_hz: f64,
    /// What the rate limiter does with messages that exceed `rate_hz`. Default `latest`.
    pub rate_mode: RateMode,
    /// Message loss. Default none.
    pub loss: LossConfig,
    /// Whether a message may overtake an earlier one. Default `fifo`.
    pub order: Order,
    /// Path of a CSV file of delays (see [`DelayTrace::parse`] for the format). When set
    /// the trace replaces `delay_ms` and `jitter` entirely. The file is read by the
    /// caller, which passes the parsed trace to [`Impairment::new`]; a relative path is
    /// resolved by the caller too (typically against the scenario file's directory).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay_trace: Option<String>,
}

/// Distribution of the per-message jitter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JitterKind {
    /// No jitter: every message gets exactly `delay_ms`.
    #[default]
    None,
    /// Uniform on `[−ms, +ms]`.
    Uniform,
    /// Normal with mean 0 and standard deviation `ms`.
    Normal,
    /// Laplace with mean 0 and standard deviation `ms` (scale `ms / √2`).
    Laplace,
    /// Heavy-tailed, non-negative: Pareto type I with `x_m = ms` and the given `shape`,
    /// shifted to start at 0, i.e. `ms · (U^(−1/shape) − 1)`. Its mean is
    /// `ms / (shape − 1)`, so it *adds* to the average delay.
    Pareto,
}

/// Per-message jitter added to the base delay.
///
/// The delay of a message is `max(0, delay_ms + j_k)` (never negative), where
/// `j_k = c · j_{k−1} + √(1 − c²) · fresh_k` is an AR(1) process over the departing
/// messages with `c = correlation` and `fresh_k` drawn from `kind` (the first message
/// gets `j_0 = fresh_0`). For the zero-mean kinds this keeps the standard deviation at
/// `ms` whatever `c` is; for `pareto` the mean of `j` grows to `√((1+c)/(1−c))` times the
/// uncorrelated mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JitterConfig {
    /// Distribution of the fresh draws (`none`, `uniform`, `normal`, `laplace`,
    /// `pareto`). Default `none`.
    pub kind: JitterKind,
    /// Size in milliseconds, finite and `>= 0`: half-width for `uniform`, standard
    /// deviation for `normal` and `laplace`, `x_m` for `pareto`. Default 0.
    pub ms: f64,
    /// AR(1) coefficient between successive jitter values, in `[0, 1)`. Default 0
    /// (independent draws).
    pub correlation: f64,
    /// Pareto shape `a > 0` (only used by `pareto`; the variance is finite for `a > 2`).
    /// Default 3.
    pub shape: f64,
}

impl Default for JitterConfig {
    fn default() -> Self {
        Self {
            kind: JitterKind::None,
            ms: 0.0,
            correlation: 0.0,
            shape: 3.0,
        }
    }
}

/// Loss model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossKind {
    /// Nothing is lost.
    #[default]
    None,
    /// Each departing message is lost independently with probability `p`.
    Bernoulli,
    /// Two-state Markov chain (Good/Bad), netem's `gemodel` convention.
    GilbertElliott,
}

/// Message loss, applied to every message that leaves the rate limiter.
///
/// `gilbert_elliott` follows netem's `gemodel`: the chain starts in Good; each departing
/// message is lost with probability `1 − k` in Good or `1 − h` in Bad (the state the
/// chain is in when the message departs), then the chain moves Good→Bad with probability
/// `p` or Bad→Good with probability `r`. The long-run loss rate is
/// `π_B (1 − h) + π_G (1 − k)` with `π_B = p / (p + r)`. With the defaults `h = 0`,
/// `k = 1` every message sent in Bad is lost and none in Good (the Gilbert model).
///
/// All four probabilities are validated to lie in `[0, 1]` whatever `kind` is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LossConfig {
    /// `none` (default), `bernoulli` or `gilbert_elliott`.
    pub kind: LossKind,
    /// Bernoulli: loss probability. Gilbert–Elliott: P(Good→Bad). Default 0.
    pub p: f64,
    /// Gilbert–Elliott: P(Bad→Good). Default 1.
    pub r: f64,
    /// Gilbert–Elliott: probability that a message sent in Bad gets through. Default 0.
    pub h: f64,
    /// Gilbert–Elliott: probability that a message sent in Good gets through. Default 1.
    pub k: f64,
}

impl Default for LossConfig {
    fn default() -> Self {
        Self {
            kind: LossKind::None,
            p: 0.0,
            r: 1.0,
            h: 0.0,
            k: 1.0,
        }
    }
}

/// What the rate limiter does when messages come faster than `rate_hz`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RateMode {
    /// Sample and hold, the space-link behaviour. Slot boundaries lie at `n · period`
    /// (`n >= 0`) since the run's start; at each boundary `T` the newest message pushed
    /// at a time `<= T` that has not departed yet departs at `T`. Older pending messages
    /// are superseded and counted in [`ChannelStats::dropped_rate`]; if nothing new was
    /// pushed, nothing departs. A message pushed at exactly `T` makes that slot unless
    /// the slot was already processed by a [`Impairment::poll`] at `T` before the push.
    #[default]
    Latest,
    /// A message departs at once if at least one period has passed since the last
    /// departure (the first always departs); otherwise it is dropped and counted in
    /// [`ChannelStats::dropped_rate`].
    Drop,
}

/// Whether messages may overtake each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Order {
    /// Never reorder: a message is delivered no earlier than the one that departed
    /// before it, `deliver = max(departure + delay, previous deliver)`.
    #[default]
    Fifo,
    /// Deliver by `departure + delay` (ties by sequence number), so a message with a
    /// short delay can overtake one with a long delay.
    Reorder,
}

/// What went wrong building a channel or reading a delay trace.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChannelError {
    /// A setting is out of range. `field` is the key relative to the direction's table
    /// (for example `loss.p`).
    #[error("channel setting `{field}`: expected {expected}, got {got}")]
    Invalid {
        field: &'static str,
        expected: &'static str,
        got: String,
    },
    /// A delay-trace line could not be used. Lines count from 1.
    #[error("delay trace line {line}: expected {expected}, got {got:?}")]
    Trace {
        line: usize,
        expected: &'static str,
        got: String,
    },
    /// The delay trace holds no data row.
    #[error("delay trace: expected at least one row of `delay_ms` or `t_s,delay_ms`, got none")]
    TraceEmpty,
    /// `delay_trace` is set but no parsed trace was handed to [`Impairment::new`].
    #[error("channel setting `delay_trace`: the file {path:?} must be read and parsed by the caller (DelayTrace::parse) and passed to Impairment::new")]
    TraceNotLoaded { path: String },
}

fn invalid(field: &'static str, expected: &'static str, got: f64) -> ChannelError {
    ChannelError::Invalid {
        field,
        expected,
        got: got.to_string(),
    }
}

fn check(
    ok: bool,
    field: &'static str,
    expected: &'static str,
    got: f64,
) -> Result<(), ChannelError> {
    if ok {
        Ok(())
    } else {
        Err(invalid(field, expected, got))
    }
}

impl ChannelConfig {
    /// Checks every numeric setting; the error names the first offending field.
    ///
    /// Everything is checked whether or not the current `kind`s use it, so a typo in an
    /// unused field does not wait to bite until the kind changes.
    pub fn validate(&self) -> Result<(), ChannelError> {
        const NON_NEG_MS: &str = "a finite number of milliseconds >= 0";
        const PROB: &str = "a probability in [0, 1]";
        check(
            self.delay_ms.is_finite() && self.delay_ms >= 0.0,
            "delay_ms",
            NON_NEG_MS,
            self.delay_ms,
        )?;
        let j = &self.jitter;
        check(
            j.ms.is_finite() && j.ms >= 0.0,
            "jitter.ms",
            NON_NEG_MS,
            j.ms,
        )?;
        check(
            (0.0..1.0).contains(&j.correlation),
            "jitter.correlation",
            "a number in [0, 1)",
            j.correlation,
        )?;
        check(
            j.shape.is_finite() && j.shape > 0.0,
            "jitter.shape",
            "a finite number > 0",
            j.shape,
        )?;
        check(
            (0.0..=MAX_RATE_HZ).contains(&self.rate_hz),
            "rate_hz",
            "a rate in Hz in [0, 1e9] (0 = unlimited)",
            self.rate_hz,
        )?;
        let l = &self.loss;
        check((0.0..=1.0).contains(&l.p), "loss.p", PROB, l.p)?;
        check((0.0..=1.0).contains(&l.r), "loss.r", PROB, l.r)?;
        check((0.0..=1.0).contains(&l.h), "loss.h", PROB, l.h)?;
        check((0.0..=1.0).contains(&l.k), "loss.k", PROB, l.k)?;
        Ok(())
    }
}

/// Milliseconds to nanoseconds, rounded; negative or NaN gives 0, huge saturates.
fn ms_to_ns(ms: f64) -> u64 {
    // `as` from f64 saturates and maps NaN to 0, which is exactly what is wanted here.
    (ms * 1e6).round() as u64
}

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

    /// Delay in ns for the `index`-th departing message, departing at `depart_ns`.
    fn delay_ns(&self, index: u64, depart_ns: u64) -> u64 {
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

/// A message handed back by [`Impairment::poll`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Delivery<T> {
    /// Sequence number given to [`Impairment::push`].
    pub seq: u64,
    /// Time of the push, ns.
    pub sent_ns: u64,
    /// Time the message arrives, ns (`<=` the `now_ns` of the poll that returned it).
    pub deliver_ns: u64,
    pub payload: T,
}

/// Counters of one direction. `sent = delivered + lost + dropped_rate + in_flight`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ChannelStats {
    /// Messages pushed.
    pub sent: u64,
    /// Messages returned by `poll`.
    pub delivered: u64,
    /// Messages removed by the loss model.
    pub lost: u64,
    /// Messages removed by the rate limiter (superseded in `latest`, refused in `drop`).
    pub dropped_rate: u64,
    /// Deliveries whose seq is lower than the highest seq delivered before them.
    pub reordered: u64,
    /// Messages held by the rate limiter or on their way.
    pub in_flight: u64,
    /// Achieved delay of the delivered messages.
    pub delay_ms: DelayStats,
}

/// Achieved delay `deliver_ns − sent_ns` (from the push, so it includes any wait in the
/// rate limiter and any fifo hold-back), in milliseconds: count, mean, min, p50, p99, max.
///
/// Recorded in ns in a [`Hist`]: `count`, `mean`, `min` and `max` are exact (to the
/// nanosecond); `p50` and `p99` are nearest-rank percentiles within 1/4096 of the exact
/// value (exact below 8.192 µs, always clamped to `[min, max]`, so a constant delay
/// reports exactly). With no delivery every field is 0.
pub type DelayStats = crate::stats::Quantiles;

/// A message between push and departure.
#[derive(Debug)]
struct Msg<T> {
    seq: u64,
    sent_ns: u64,
    payload: T,
}

/// A message on its way, ordered for the reorder heap (earliest first).
#[derive(Debug)]
struct Flight<T> {
    deliver_ns: u64,
    seq: u64,
    /// Departure counter, so equal (deliver, seq) pairs still pop deterministically.
    tie: u64,
    sent_ns: u64,
    payload: T,
}

impl<T> Flight<T> {
    fn key(&self) -> (u64, u64, u64) {
        (self.deliver_ns, self.seq, self.tie)
    }
}

impl<T> PartialEq for Flight<T> {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}

impl<T> Eq for Flight<T> {}

impl<T> PartialOrd for Flight<T> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl<T> Ord for Flight<T> {
    // Reversed so that `BinaryHeap` (a max-heap) pops the earliest delivery.
    fn cmp(&self, other: &Self) -> Ordering {
        other.key().cmp(&self.key())
    }
}

#[derive(Debug)]
enum Queue<T> {
    /// Non-decreasing `deliver_ns` by construction.
    Fifo(VecDeque<Flight<T>>),
    Reorder(BinaryHeap<Flight<T>>),
}

impl<T> Queue<T> {
    fn len(&self) -> usize {
        match self {
            Queue::Fifo(q) => q.len(),
            Queue::Reorder(h) => h.len(),
        }
    }

    fn next_ns(&self) -> Option<u64> {
        match self {
            Queue::Fifo(q) => q.front().map(|f| f.deliver_ns),
            Queue::Reorder(h) => h.peek().map(|f| f.deliver_ns),
        }
    }

    fn pop_due(&mut self, now_ns: u64) -> Option<Flight<T>> {
        if self.next_ns()? > now_ns {
            return None;
        }
        match self {
            Queue::Fifo(q) => q.pop_front(),
            Queue::Reorder(h) => h.pop(),
        }
    }
}

#[derive(Debug)]
enum RateLimiter<T> {
    Unlimited,
    Latest {
        period_ns: u64,
        /// The earliest slot boundary not processed yet.
        next_slot_ns: u64,
        /// The newest message not forwarded yet, with the boundary it departs at.
        pending: Option<(u64, Msg<T>)>,
    },
    Drop {
        period_ns: u64,
        last_departure_ns: Option<u64>,
    },
}

/// Which slot boundaries a call processes: a push at `t` processes those before `t` (so
/// its own message can still make the slot at `t`), a poll at `t` those up to `t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Through {
    Before,
    Including,
}

#[derive(Debug)]
enum DelayModel {
    Jitter {
        base_ms: f64,
        kind: JitterKind,
        ms: f64,
        correlation: f64,
        innovation_gain: f64,
        shape: f64,
        previous: Option<f64>,
        rng: Rng,
    },
    Trace(DelayTrace),
}

#[derive(Debug)]
enum LossModel {
    None,
    Bernoulli {
        p: f64,
        rng: Rng,
    },
    GilbertElliott {
        p: f64,
        r: f64,
        loss_good: f64,
        loss_bad: f64,
        bad: bool,
        rng: Rng,
    },
}

impl LossModel {
    fn is_lost(&mut self) -> bool {
        match self {
            LossModel::None => false,
            LossModel::Bernoulli { p, rng } => rng.bernoulli(*p),
            LossModel::GilbertElliott {
                p,
                r,
                loss_good,
                loss_bad,
                bad,
                rng,
            } => {
                // Two draws per message whatever happens (see `Rng`), netem's order: the
                // loss depends on the state the message finds, then the chain moves.
                let lost = rng.bernoulli(if *bad { *loss_bad } else { *loss_good });
                let flip = rng.bernoulli(if *bad { *r } else { *p });
                if flip {
                    *bad = !*bad;
                }
                lost
            }
        }
    }
}

/// One direction of the channel carrying payloads of type `T`. See the module docs.
#[derive(Debug)]
pub struct Impairment<T> {
    rate: RateLimiter<T>,
    loss: LossModel,
    delay: DelayModel,
    queue: Queue<T>,
    /// Latest time seen, ns.
    now_ns: u64,
    /// Number of departures so far (trace index, heap tie-break).
    departures: u64,
    /// Fifo: `deliver_ns` of the last message queued.
    last_deliver_ns: u64,
    max_seq_delivered: Option<u64>,
    sent: u64,
    delivered: u64,
    lost: u64,
    dropped_rate: u64,
    reordered: u64,
    delays: Hist,
}

impl<T> Impairment<T> {
    /// Builds one direction from its settings, the parsed trace if `cfg.delay_trace` is
    /// set, and a seed.
    ///
    /// Jitter and loss draw from `Rng::derive(seed, 1)` and `Rng::derive(seed, 2)`; give
    /// the two directions different seeds, or they impair in lockstep. A `trace` passed
    /// while `cfg.delay_trace` is `None` is used all the same.
    pub fn new(
        cfg: &ChannelConfig,
        trace: Option<DelayTrace>,
        seed: u64,
    ) -> Result<Self, ChannelError> {
        cfg.validate()?;
        let delay = match (trace, &cfg.delay_trace) {
            (Some(t), _) => DelayModel::Trace(t),
            (None, Some(path)) => return Err(ChannelError::TraceNotLoaded { path: path.clone() }),
            (None, None) => {
                let c = cfg.jitter.correlation;
                DelayModel::Jitter {
                    base_ms: cfg.delay_ms,
                    kind: cfg.jitter.kind,
                    ms: cfg.jitter.ms,
                    correlation: c,
                    innovation_gain: (1.0 - c * c).sqrt(),
                    shape: cfg.jitter.shape,
                    previous: None,
                    rng: Rng::derive(seed, JITTER_STREAM),
                }
            }
        };
        let l = &cfg.loss;
        let loss = match l.kind {
            LossKind::None => LossModel::None,
            LossKind::Bernoulli => LossModel::Bernoulli {
                p: l.p,
                rng: Rng::derive(seed, LOSS_STREAM),
            },
            LossKind::GilbertElliott => LossModel::GilbertElliott {
                p: l.p,
                r: l.r,
                loss_good: 1.0 - l.k,
                loss_bad: 1.0 - l.h,
                bad: false,
                rng: Rng::derive(seed, LOSS_STREAM),
            },
        };
        let rate = if cfg.rate_hz > 0.0 {
            // rate_hz <= 1e9 (validated), so the period is at least 1 ns.
            let period_ns = ((1e9 / cfg.rate_hz).round() as u64).max(1);
            match cfg.rate_mode {
                RateMode::Latest => RateLimiter::Latest {
                    period_ns,
                    next_slot_ns: 0,
                    pending: None,
                },
                RateMode::Drop => RateLimiter::Drop {
                    period_ns,
                    last_departure_ns: None,
                },
            }
        } else {
            RateLimiter::Unlimited
        };
        let queue = match cfg.order {
            Order::Fifo => Queue::Fifo(VecDeque::new()),
            Order::Reorder => Queue::Reorder(BinaryHeap::new()),
        };
        Ok(Self {
            rate,
            loss,
            delay,
            queue,
            now_ns: 0,
            departures: 0,
            last_deliver_ns: 0,
            max_seq_delivered: None,
            sent: 0,
            delivered: 0,
            lost: 0,
            dropped_rate: 0,
            reordered: 0,
            delays: Hist::new(),
        })
    }

    /// The sender hands message `seq` to the channel at `now_ns`.
    pub fn push(&mut self, now_ns: u64, seq: u64, payload: T) {
        let now = self.advance(now_ns);
        self.sent += 1;
        let msg = Msg {
            seq,
            sent_ns: now,
            payload,
        };
        self.run_slots(now, Through::Before);
        let departing = match &mut self.rate {
            RateLimiter::Unlimited => Some(msg),
            RateLimiter::Drop {
                period_ns,
                last_departure_ns,
            } => {
                if last_departure_ns.is_none_or(|last| now >= last.saturating_add(*period_ns)) {
                    *last_departure_ns = Some(now);
                    Some(msg)
                } else {
                    self.dropped_rate += 1;
                    None
                }
            }
            RateLimiter::Latest {
                next_slot_ns,
                pending,
                ..
            } => {
                // `run_slots` left next_slot_ns at the first boundary >= now.
                if pending.replace((*next_slot_ns, msg)).is_some() {
                    self.dropped_rate += 1;
                }
                None
            }
        };
        if let Some(msg) = departing {
            self.depart(now, msg);
        }
    }

    /// Processes the rate slots up to `now_ns`, then appends every message with
    /// `deliver_ns <= now_ns` to `out`, in delivery order.
    pub fn poll(&mut self, now_ns: u64, out: &mut Vec<Delivery<T>>) {
        let now = self.advance(now_ns);
        self.run_slots(now, Through::Including);
        while let Some(f) = self.queue.pop_due(now) {
            match self.max_seq_delivered {
                Some(max) if f.seq < max => self.reordered += 1,
                Some(max) if f.seq == max => {}
                _ => self.max_seq_delivered = Some(f.seq),
            }
            self.delivered += 1;
            self.delays.record(f.deliver_ns - f.sent_ns);
            out.push(Delivery {
                seq: f.seq,
                sent_ns: f.sent_ns,
                deliver_ns: f.deliver_ns,
                payload: f.payload,
            });
        }
    }

    /// The earliest time at which a `poll` would do something: the next delivery, or the
    /// slot at which a held message departs. `None` when nothing is in flight.
    pub fn next_event_ns(&self) -> Option<u64> {
        let slot = match &self.rate {
            RateLimiter::Latest {
                pending: Some((at, _)),
                ..
            } => Some(*at),
            _ => None,
        };
        match (slot, self.queue.next_ns()) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Counters so far, and the achieved-delay summary.
    pub fn stats(&self) -> ChannelStats {
        let held = matches!(
            self.rate,
            RateLimiter::Latest {
                pending: Some(_),
                ..
            }
        );
        ChannelStats {
            sent: self.sent,
            delivered: self.delivered,
            lost: self.lost,
            dropped_rate: self.dropped_rate,
            reordered: self.reordered,
            in_flight: self.queue.len() as u64 + u64::from(held),
            delay_ms: self.delays.quantiles(1e-6),
        }
    }

    fn advance(&mut self, now_ns: u64) -> u64 {
        self.now_ns = self.now_ns.max(now_ns);
        self.now_ns
    }

    /// `latest` mode: lets the held message depart if its slot is due, and moves the
    /// slot cursor past the boundaries `through` covers.
    fn run_slots(&mut self, now: u64, through: Through) {
        let departing = match &mut self.rate {
            RateLimiter::Latest {
                period_ns,
                next_slot_ns,
                pending,
            } => {
                let p = *period_ns;
                let due = |at: u64| match through {
                    Through::Before => at < now,
                    Through::Including => at <= now,
                };
                let departing = match pending {
                    Some((at, _)) if due(*at) => pending.take(),
                    _ => None,
                };
                let first_unprocessed = match through {
                    Through::Before => now.div_ceil(p).saturating_mul(p),
                    Through::Including => (now / p).saturating_mul(p).saturating_add(p),
                };
                *next_slot_ns = (*next_slot_ns).max(first_unprocessed);
                departing
            }
            RateLimiter::Unlimited | RateLimiter::Drop { .. } => None,
        };
        if let Some((at, msg)) = departing {
            self.depart(at, msg);
        }
    }

    /// Loss, delay and order for a message leaving the rate limiter at `at_ns`.
    fn depart(&mut self, at_ns: u64, msg: Msg<T>) {
        let index = self.departures;
        self.departures += 1;
        let delay_ns = self.draw_delay_ns(index, at_ns);
        if self.loss.is_lost() {
            self.lost += 1;
            return;
        }
        let mut deliver_ns = at_ns.saturating_add(delay_ns);
        let flight = |deliver_ns| Flight {
            deliver_ns,
            seq: msg.seq,
            tie: index,
            sent_ns: msg.sent_ns,
            payload: msg.payload,
        };
        match &mut self.queue {
            Queue::Fifo(q) => {
                deliver_ns = deliver_ns.max(self.last_deliver_ns);
                self.last_deliver_ns = deliver_ns;
                q.push_back(flight(deliver_ns));
            }
            Queue::Reorder(h) => h.push(flight(deliver_ns)),
        }
    }

    fn draw_delay_ns(&mut self, index: u64, at_ns: u64) -> u64 {
        match &mut self.delay {
            DelayModel::Trace(trace) => trace.delay_ns(index, at_ns),
            DelayModel::Jitter {
                base_ms,
                kind,
                ms,
                correlation,
                innovation_gain,
                shape,
                previous,
                rng,
            } => {
                let fresh = match kind {
                    JitterKind::None => return ms_to_ns(*base_ms),
                    JitterKind::Uniform => (2.0 * rng.uniform() - 1.0) * *ms,
                    JitterKind::Normal => rng.normal() * *ms,
                    JitterKind::Laplace => rng.laplace(*ms / std::f64::consts::SQRT_2),
                    JitterKind::Pareto => rng.pareto(*ms, *shape),
                };
                let j = match previous {
                    Some(prev) => *correlation * *prev + *innovation_gain * fresh,
                    None => fresh,
                };
                *previous = Some(j);
                // ms_to_ns maps negative totals to 0: a delay is never negative.
                ms_to_ns(*base_ms + j)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use proptest::prelude::*;

    const MS: u64 = 1_000_000;

    fn cfg(toml_text: &str) -> ChannelConfig {
        toml::from_str(toml_text).expect("valid channel TOML")
    }

    fn channel(c: &ChannelConfig, seed: u64) -> Impairment<u64> {
        Impairment::new(c, None, seed).expect("valid channel")
    }

    /// Pushes `n` messages (seq = payload = k) every `dt_ns` and polls after each push,
    /// then polls once more at `u64::MAX`. Checks that every poll returns exactly the
    /// messages that became due since the previous poll.
    fn drive(ch: &mut Impairment<u64>, n: u64, dt_ns: u64) -> Vec<Delivery<u64>> {
        let mut all = Vec::new();
        let mut out = Vec::new();
        let mut previous_poll: Option<u64> = None;
        let mut check = |out: &mut Vec<Delivery<u64>>, now: u64, previous: Option<u64>| {
            for d in out.iter() {
                assert!(
                    d.deliver_ns <= now,
                    "delivered early: {} > {now}",
                    d.deliver_ns
                );
                if let Some(p) = previous {
                    assert!(d.deliver_ns > p, "delivered late: {} <= {p}", d.deliver_ns);
                }
                assert!(d.deliver_ns >= d.sent_ns);
                assert_eq!(d.seq, d.payload);
            }
            all.append(out);
        };
        for k in 0..n {
            let t = k * dt_ns;
            ch.push(t, k, k);
            ch.poll(t, &mut out);
            check(&mut out, t, previous_poll);
            previous_poll = Some(t);
        }
        ch.poll(u64::MAX, &mut out);
        check(&mut out, u64::MAX, previous_poll);
        all
    }

    fn assert_stats_add_up(s: &ChannelStats) {
        assert_eq!(
            s.sent,
            s.delivered + s.lost + s.dropped_rate + s.in_flight,
            "{s:?}"
        );
        assert_eq!(s.delay_ms.count, s.delivered);
    }

    fn count_reordered(ds: &[Delivery<u64>]) -> u64 {
        let mut max = None;
        let mut n = 0;
        for d in ds {
            match max {
                Some(m) if d.seq < m => n += 1,
                _ => max = Some(d.seq.max(max.unwrap_or(0))),
            }
        }
        n
    }

    #[test]
    fn an_empty_table_is_a_perfect_channel() {
        let c = cfg("");
        assert_eq!(c, ChannelConfig::default());
        assert_eq!(c.jitter.shape, 3.0);
        assert_eq!((c.loss.r, c.loss.h, c.loss.k), (1.0, 0.0, 1.0));
        let mut ch = channel(&c, 1);
        let ds = drive(&mut ch, 100, MS);
        assert_eq!(ds.len(), 100);
        assert!(ds.iter().all(|d| d.deliver_ns == d.sent_ns));
    }

    #[test]
    fn every_key_parses_from_toml() {
        let c = cfg(r#"
            delay_ms = 20.5
            rate_hz = 100
            rate_mode = "drop"
            order = "reorder"
            delay_trace = "trace.csv"
            [jitter]
            kind = "pareto"
            ms = 2.0
            correlation = 0.5
            shape = 2.5
            [loss]
            kind = "gilbert_elliott"
            p = 0.01
            r = 0.3
            h = 0.1
            k = 0.99
        "#);
        assert_eq!(c.delay_ms, 20.5);
        assert_eq!(c.rate_hz, 100.0);
        assert_eq!(c.rate_mode, RateMode::Drop);
        assert_eq!(c.order, Order::Reorder);
        assert_eq!(c.delay_trace.as_deref(), Some("trace.csv"));
        assert_eq!(c.jitter.kind, JitterKind::Pareto);
        assert_eq!(
            (c.jitter.ms, c.jitter.correlation, c.jitter.shape),
            (2.0, 0.5, 2.5)
        );
        assert_eq!(c.loss.kind, LossKind::GilbertElliott);
        assert_eq!(
            (c.loss.p, c.loss.r, c.loss.h, c.loss.k),
            (0.01, 0.3, 0.1, 0.99)
        );
        for kind in ["none", "uniform", "normal", "laplace", "pareto"] {
            cfg(&format!("jitter.kind = \"{kind}\""));
        }
        for kind in ["none", "bernoulli", "gilbert_elliott"] {
            cfg(&format!("loss.kind = \"{kind}\""));
        }
        // Round trip through TOML, the form a run directory may record.
        let text = toml::to_string(&c).expect("serialises");
        assert_eq!(cfg(&text), c);
        assert_eq!(
            cfg(&toml::to_string(&ChannelConfig::default()).expect("ok")),
            ChannelConfig::default()
        );
    }

    #[test]
    fn unknown_keys_and_bad_kinds_are_rejected() {
        for bad in [
            "delay = 3",
            "jitter.sigma = 3",
            "loss.q = 0.1",
            "jitter.kind = \"Gaussian\"",
            "loss.kind = \"gilbert-elliott\"",
            "order = \"lifo\"",
            "rate_mode = \"newest\"",
        ] {
            assert!(
                toml::from_str::<ChannelConfig>(bad).is_err(),
                "{bad} accepted"
            );
        }
    }

    #[test]
    fn invalid_settings_name_the_field() {
        let err = |text: &str| {
            Impairment::<()>::new(&cfg(text), None, 0)
                .map(|_| ())
                .unwrap_err()
        };
        assert_eq!(
            err("loss.p = 1.5"),
            ChannelError::Invalid {
                field: "loss.p",
                expected: "a probability in [0, 1]",
                got: "1.5".into()
            }
        );
        let field = |text: &str| match err(text) {
            ChannelError::Invalid { field, .. } => field,
            other => panic!("unexpected {other:?}"),
        };
        assert_eq!(field("delay_ms = -1"), "delay_ms");
        assert_eq!(field("delay_ms = nan"), "delay_ms");
        assert_eq!(field("delay_ms = inf"), "delay_ms");
        assert_eq!(field("jitter.ms = -0.5"), "jitter.ms");
        assert_eq!(field("jitter.correlation = 1.0"), "jitter.correlation");
        assert_eq!(field("jitter.correlation = -0.1"), "jitter.correlation");
        assert_eq!(field("jitter.shape = 0"), "jitter.shape");
        assert_eq!(field("rate_hz = -10"), "rate_hz");
        assert_eq!(field("rate_hz = 2e9"), "rate_hz");
        assert_eq!(field("loss.r = -0.1"), "loss.r");
        assert_eq!(field("loss.h = 2"), "loss.h");
        assert_eq!(field("loss.k = nan"), "loss.k");
        let msg = err("loss.p = 1.5").to_string();
        assert!(msg.contains("loss.p") && msg.contains("1.5"), "{msg}");
        assert_eq!(
            err("delay_trace = \"x.csv\""),
            ChannelError::TraceNotLoaded {
                path: "x.csv".into()
            }
        );
    }

    #[test]
    fn constant_delay_is_exact() {
        let mut ch = channel(&cfg("delay_ms = 20"), 1);
        let ds = drive(&mut ch, 1000, MS / 2);
        assert_eq!(ds.len(), 1000);
        assert!(ds.iter().all(|d| d.deliver_ns == d.sent_ns + 20 * MS));
        let s = ch.stats();
        assert_stats_add_up(&s);
        let d = &s.delay_ms;
        assert_eq!(
            (d.count, d.mean, d.min, d.p50, d.p99, d.max),
            (1000, 20.0, 20.0, 20.0, 20.0, 20.0)
        );
    }

    #[test]
    fn delays_are_never_negative_and_jitter_varies_them() {
        let c = cfg("delay_ms = 1\norder = \"reorder\"\njitter = { kind = \"uniform\", ms = 10 }");
        let mut ch = channel(&c, 3);
        let ds = drive(&mut ch, 5000, MS);
        assert_eq!(ds.len(), 5000);
        // About 45 % of U(−10, 10) lies below −1 and is clamped to a zero delay.
        let zero = ds.iter().filter(|d| d.deliver_ns == d.sent_ns).count();
        assert!((2000..2500).contains(&zero), "{zero}");
        assert!(ds.iter().all(|d| d.deliver_ns - d.sent_ns <= 11 * MS));
        assert!(ds.iter().any(|d| d.deliver_ns - d.sent_ns > 10 * MS));
    }

    /// Sample standard deviation and lag-1 autocorrelation of the achieved delays.
    fn delay_moments(c: &ChannelConfig, n: u64) -> (f64, f64, f64) {
        let mut ch = channel(c, 11);
        let mut ds = drive(&mut ch, n, MS);
        ds.sort_by_key(|d| d.seq);
        let x: Vec<f64> = ds
            .iter()
            .map(|d| (d.deliver_ns - d.sent_ns) as f64 / MS as f64)
            .collect();
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64;
        let cov = x.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / (x.len() - 1) as f64;
        (m, var.sqrt(), cov / var)
    }

    #[test]
    fn jitter_ms_is_the_standard_deviation() {
        let n = 20_000;
        // (kind, kurtosis): Var(sample variance) ≈ (kurtosis − 1) σ⁴ / n.
        for (kind, kurtosis) in [("normal", 3.0), ("laplace", 6.0), ("uniform", 1.8)] {
            let c = cfg(&format!(
                "delay_ms = 100\norder = \"reorder\"\njitter = {{ kind = \"{kind}\", ms = 4 }}"
            ));
            let (mean, sd, _) = delay_moments(&c, n);
            let want_sd = if kind == "uniform" {
                4.0 / 3f64.sqrt()
            } else {
                4.0
            };
            assert!(
                (mean - 100.0).abs() < 5.0 * want_sd / (n as f64).sqrt(),
                "{kind} mean {mean}"
            );
            let rel = 5.0 * ((kurtosis - 1.0) / n as f64).sqrt();
            assert!(((sd / want_sd).powi(2) - 1.0).abs() < rel, "{kind} sd {sd}");
        }
    }

    #[test]
    fn correlation_keeps_the_sd_and_sets_the_lag_one_autocorrelation() {
        let c = cfg("delay_ms = 100\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 4, correlation = 0.8 }");
        let (_, sd, rho) = delay_moments(&c, 20_000);
        assert!((rho - 0.8).abs() < 0.03, "rho {rho}");
        assert!((sd - 4.0).abs() < 0.4, "sd {sd}");
        let c = cfg("delay_ms = 100\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 4 }");
        let (_, _, rho) = delay_moments(&c, 20_000);
        assert!(rho.abs() < 0.03, "rho {rho}");
    }

    #[test]
    fn pareto_jitter_only_adds_delay() {
        let c = cfg(
            "delay_ms = 10\norder = \"reorder\"\njitter = { kind = \"pareto\", ms = 2, shape = 3 }",
        );
        let mut ch = channel(&c, 5);
        let ds = drive(&mut ch, 5000, MS);
        assert!(ds.iter().all(|d| d.deliver_ns - d.sent_ns >= 10 * MS));
        let mean = ch.stats().delay_ms.mean;
        // Mean extra delay x_m/(a−1) = 1 ms; sd of the mean ≈ √(3/4)·2/√5000 ≈ 0.025 ms.
        assert!((mean - 11.0).abs() < 0.15, "mean {mean}");
    }

    #[test]
    fn fifo_never_reorders_even_with_large_jitter() {
        let c = cfg("delay_ms = 50\njitter = { kind = \"normal\", ms = 30 }");
        let mut ch = channel(&c, 9);
        let ds = drive(&mut ch, 3000, MS / 2);
        assert_eq!(ds.len(), 3000);
        assert!(ds
            .windows(2)
            .all(|w| w[0].seq < w[1].seq && w[0].deliver_ns <= w[1].deliver_ns));
        let s = ch.stats();
        assert_eq!(s.reordered, 0);
        assert_stats_add_up(&s);
        // The jitter is there: the achieved delays spread.
        assert!(s.delay_ms.max - s.delay_ms.min > 50.0, "{:?}", s.delay_ms);
    }

    #[test]
    fn reorder_mode_reorders_and_counts_it() {
        let c = cfg("delay_ms = 50\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 30 }");
        let mut ch = channel(&c, 9);
        let ds = drive(&mut ch, 3000, MS / 2);
        assert_eq!(ds.len(), 3000);
        let s = ch.stats();
        assert!(s.reordered > 100, "{}", s.reordered);
        assert_eq!(s.reordered, count_reordered(&ds));
        assert!(ds.windows(2).all(|w| w[0].deliver_ns <= w[1].deliver_ns));
        let mut seqs: Vec<u64> = ds.iter().map(|d| d.seq).collect();
        seqs.sort_unstable();
        assert!(seqs.iter().copied().eq(0..3000));
        assert_stats_add_up(&s);
    }

    #[test]
    fn bernoulli_loss_rate_is_p() {
        let n = 100_000u64;
        let p = 0.1;
        let mut ch = channel(&cfg("loss = { kind = \"bernoulli\", p = 0.1 }"), 21);
        let ds = drive(&mut ch, n, MS / 2);
        let s = ch.stats();
        assert_stats_add_up(&s);
        assert_eq!(s.delivered, ds.len() as u64);
        let nf = n as f64;
        let bound = 5.0 * (nf * p * (1.0 - p)).sqrt();
        assert!(
            (s.lost as f64 - nf * p).abs() < bound,
            "lost {} of {n}",
            s.lost
        );
    }

    #[test]
    fn gilbert_elliott_loss_rate_is_the_stationary_mix() {
        let (p, r, h, k): (f64, f64, f64, f64) = (0.05, 0.3, 0.2, 0.99);
        let n = 100_000u64;
        let text =
            format!("loss = {{ kind = \"gilbert_elliott\", p = {p}, r = {r}, h = {h}, k = {k} }}");
        let mut ch = channel(&cfg(&text), 22);
        drive(&mut ch, n, MS / 2);
        let s = ch.stats();
        assert_stats_add_up(&s);
        let pi_b = p / (p + r);
        let pi_g = 1.0 - pi_b;
        let (lb, lg) = (1.0 - h, 1.0 - k);
        let m = pi_b * lb + pi_g * lg;
        // Losses are correlated through the chain: with λ = 1 − p − r,
        // n·Var(mean) → m(1−m) + 2 π_B π_G (l_B − l_G)² λ / (1 − λ).
        let lambda = 1.0 - p - r;
        let var1 = m * (1.0 - m) + 2.0 * pi_b * pi_g * (lb - lg).powi(2) * lambda / (1.0 - lambda);
        let bound = 5.0 * (var1 / n as f64).sqrt();
        let rate = s.lost as f64 / n as f64;
        assert!(
            (rate - m).abs() < bound,
            "rate {rate}, expected {m} ± {bound}"
        );
    }

    #[test]
    fn gilbert_elliott_losses_come_in_bursts() {
        let text = "loss = { kind = \"gilbert_elliott\", p = 0.02, r = 0.2 }";
        let mut ch = channel(&cfg(text), 23);
        let ds = drive(&mut ch, 50_000, MS);
        let mut got = vec![false; 50_000];
        for d in &ds {
            got[d.seq as usize] = true;
        }
        let lost: Vec<bool> = got.iter().map(|g| !g).collect();
        let rate = lost.iter().filter(|&&l| l).count() as f64 / lost.len() as f64;
        let pairs =
            lost.windows(2).filter(|w| w[0] && w[1]).count() as f64 / (lost.len() - 1) as f64;
        // Gilbert (h = 0, k = 1): P(lost, lost) = π_B (1 − r) ≈ 0.073, about 9 times what
        // independent losses at the same rate (π_B ≈ 0.091) would give.
        let pi_b = 0.02 / 0.22;
        assert!((rate - pi_b).abs() < 0.02, "rate {rate}");
        assert!((pairs - pi_b * 0.8).abs() < 0.02, "pairs {pairs}");
        assert!(pairs > 5.0 * rate * rate, "pairs {pairs}, rate {rate}");
    }

    fn sequence(c: &ChannelConfig, seed: u64) -> Vec<(u64, u64)> {
        let mut ch = channel(c, seed);
        drive(&mut ch, 2000, MS / 2)
            .iter()
            .map(|d| (d.seq, d.deliver_ns))
            .collect()
    }

    #[test]
    fn a_seed_reproduces_the_delivery_sequence() {
        let c = cfg(r#"
            delay_ms = 20
            order = "reorder"
            jitter = { kind = "laplace", ms = 5, correlation = 0.3 }
            loss = { kind = "gilbert_elliott", p = 0.05, r = 0.5, h = 0.3, k = 0.98 }
        "#);
        let a = sequence(&c, 1234);
        assert_eq!(a, sequence(&c, 1234));
        assert_ne!(a, sequence(&c, 1235));
        // Without randomness the seed does not matter.
        let plain = cfg("delay_ms = 20");
        assert_eq!(sequence(&plain, 1), sequence(&plain, 2));
    }

    #[test]
    fn loss_settings_do_not_shift_the_delays_of_survivors() {
        let base = "delay_ms = 20\norder = \"reorder\"\njitter = { kind = \"normal\", ms = 5 }";
        let all: std::collections::HashMap<u64, u64> =
            sequence(&cfg(base), 7).into_iter().collect();
        let lossy = sequence(
            &cfg(&format!(
                "{base}\nloss = {{ kind = \"bernoulli\", p = 0.3 }}"
            )),
            7,
        );
        assert!(lossy.len() < 1600);
        assert!(lossy.iter().all(|(seq, at)| all.get(seq) == Some(at)));
    }

    #[test]
    fn rate_latest_forwards_the_newest_message_once_per_slot() {
        let mut ch = channel(&cfg("rate_hz = 10\ndelay_ms = 5"), 0);
        let n = 10_000; // 10 s at 1 kHz
        let ds = drive(&mut ch, n, MS);
        // Slots at 0, 100, ..., 9900 ms and the final one at 10 000 ms (drained at the
        // end); each forwards the message pushed exactly at the boundary.
        assert_eq!(ds.len(), 101);
        for (i, d) in ds.iter().enumerate() {
            let slot = i as u64 * 100;
            let newest = slot.min(n - 1);
            assert_eq!(d.seq, newest);
            assert_eq!(d.deliver_ns, (slot + 5) * MS);
        }
        let s = ch.stats();
        assert_eq!(s.dropped_rate, n - 101);
        assert_stats_add_up(&s);
    }

    #[test]
    fn rate_latest_holds_each_sample_to_the_next_boundary() {
        let mut ch: Impairment<u64> = channel(&cfg("rate_hz = 10"), 0);
        let mut out = Vec::new();
        ch.push(30 * MS, 0, 0);
        ch.push(60 * MS, 1, 1);
        assert_eq!(ch.next_event_ns(), Some(100 * MS));
        ch.poll(99 * MS, &mut out);
        assert!(out.is_empty());
        // A push after the slot fired but without a poll in between: the held message
        // still departs at its boundary.
        ch.push(150 * MS, 2, 2);
        assert_eq!(ch.stats().in_flight, 2, "one queued, one held");
        ch.poll(150 * MS, &mut out);
        assert_eq!(
            out.iter()
                .map(|d| (d.seq, d.deliver_ns))
                .collect::<Vec<_>>(),
            [(1, 100 * MS)]
        );
        // Nothing new: nothing departs at 300 ms beyond the held sample at 200 ms.
        ch.poll(1000 * MS, &mut out);
        assert_eq!(
            out.iter()
                .map(|d| (d.seq, d.deliver_ns))
                .collect::<Vec<_>>(),
            [(1, 100 * MS), (2, 200 * MS)]
        );
        assert_eq!(ch.next_event_ns(), None);
        // A poll at a boundary before the push at the same time: the push waits a slot.
        ch.poll(1100 * MS, &mut out);
        ch.push(1100 * MS, 3, 3);
        assert_eq!(ch.next_event_ns(), Some(1200 * MS));
        let s = ch.stats();
        assert_eq!((s.dropped_rate, s.delivered, s.in_flight), (1, 2, 1));
        assert_stats_add_up(&s);
    }

    #[test]
    fn rate_drop_sends_at_most_rate_per_second() {
        let mut ch = channel(&cfg("rate_hz = 10\nrate_mode = \"drop\""), 0);
        let n = 10_000;
        let ds = drive(&mut ch, n, MS);
        assert_eq!(ds.len(), 100);
        assert!(ds
            .iter()
            .enumerate()
            .all(|(i, d)| d.seq == 100 * i as u64 && d.deliver_ns == d.sent_ns));
        for w in ds.windows(11) {
            assert!(w[10].sent_ns - w[0].sent_ns >= 1_000 * MS);
        }
        let s = ch.stats();
        assert_eq!(s.dropped_rate, n - 100);
        assert_stats_add_up(&s);
        // A non-integer period in ns: 3 Hz.
        let mut ch = channel(&cfg("rate_hz = 3\nrate_mode = \"drop\""), 0);
        let ds = drive(&mut ch, 3000, MS);
        assert_eq!(ds.len(), 9);
    }

    #[test]
    fn next_event_is_the_earliest_delivery() {
        let c = cfg("delay_ms = 10\norder = \"reorder\"");
        let mut ch: Impairment<u64> = channel(&c, 0);
        assert_eq!(ch.next_event_ns(), None);
        ch.push(5 * MS, 0, 0);
        ch.push(7 * MS, 1, 1);
        assert_eq!(ch.next_event_ns(), Some(15 * MS));
        let mut out = Vec::new();
        ch.poll(15 * MS, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(ch.next_event_ns(), Some(17 * MS));
        // Time going backwards is treated as the latest time seen.
        ch.push(MS, 2, 2);
        assert_eq!(ch.next_event_ns(), Some(17 * MS));
        ch.poll(100 * MS, &mut out);
        assert_eq!(
            out.iter().map(|d| (d.seq, d.sent_ns)).collect::<Vec<_>>(),
            [(0, 5 * MS), (1, 7 * MS), (2, 15 * MS)]
        );
    }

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

    #[test]
    fn a_trace_replaces_delay_and_jitter() {
        let c = cfg("delay_ms = 100\njitter = { kind = \"normal\", ms = 50 }\ndelay_trace = \"t.csv\"\norder = \"reorder\"");
        let trace = DelayTrace::parse("1\n2\n3\n").expect("valid");
        let mut ch = Impairment::new(&c, Some(trace), 0).expect("valid");
        let ds = drive(&mut ch, 9, 10 * MS);
        let delays: Vec<u64> = ds.iter().map(|d| (d.deliver_ns - d.sent_ns) / MS).collect();
        assert_eq!(delays, [1, 2, 3, 1, 2, 3, 1, 2, 3]);

        let trace = DelayTrace::parse("t_s,delay_ms\n0,5\n0.05,1\n").expect("valid");
        let mut ch = Impairment::new(&cfg(""), Some(trace), 0).expect("valid");
        let ds = drive(&mut ch, 10, 10 * MS);
        let delays: Vec<u64> = ds.iter().map(|d| (d.deliver_ns - d.sent_ns) / MS).collect();
        assert_eq!(delays, [5, 5, 5, 5, 5, 1, 1, 1, 1, 1]);
    }

    #[test]
    fn delay_stats_are_exact_at_the_extremes_and_close_in_between() {
        // 1..=100 ms delays, one message each (a one-column trace is used per message).
        let text: String = (1..=100).map(|d| format!("{d}\n")).collect();
        let trace = DelayTrace::parse(&text).expect("trace");
        let mut ch = Impairment::new(&cfg(r#"order = "reorder""#), Some(trace), 0).expect("valid");
        let ds = drive(&mut ch, 100, 1);
        assert_eq!(ds.len(), 100);
        let s = ch.stats().delay_ms;
        assert_eq!((s.count, s.min, s.max), (100, 1.0, 100.0));
        assert!((s.mean - 50.5).abs() < 1e-9);
        assert!((s.p50 - 50.0).abs() < 50.0 / 4096.0, "{}", s.p50);
        assert!((s.p99 - 99.0).abs() < 99.0 / 4096.0, "{}", s.p99);
    }

    #[test]
    fn empty_stats_serialise_to_json() {
        let ch: Impairment<()> = Impairment::new(&cfg(""), None, 0).expect("valid");
        let s = ch.stats();
        assert_eq!(s, ChannelStats::default());
        let json = serde_json::to_string(&s).expect("serialises");
        let back: ChannelStats = serde_json::from_str(&json).expect("parses");
        assert_eq!(back, s);
    }

    #[test]
    fn ten_simulated_seconds_at_two_khz_keep_up() {
        // Both directions' worth of work for a 10 s run. Speed is measured by
        // `teleop bench`, not asserted here.
        let c = cfg(r#"
            delay_ms = 50
            order = "reorder"
            jitter = { kind = "normal", ms = 10, correlation = 0.5 }
            loss = { kind = "bernoulli", p = 0.01 }
        "#);
        let mut ch = channel(&c, 1);
        let ds = drive(&mut ch, 20_000, MS / 2);
        assert!(ds.len() > 19_000);
        // Queue sizes stay bounded by what is in flight (no accumulation).
        assert!(ch.stats().in_flight < 200, "{:?}", ch.stats());
    }

    fn arb_config() -> impl Strategy<Value = ChannelConfig> {
        (
            0.0..50.0f64,
            prop_oneof![
                Just(JitterKind::None),
                Just(JitterKind::Uniform),
                Just(JitterKind::Normal),
                Just(JitterKind::Laplace),
                Just(JitterKind::Pareto)
            ],
            0.0..40.0f64,
            0.0..0.95f64,
            prop_oneof![Just(0.0), 1.0..300.0f64],
            prop_oneof![Just(RateMode::Latest), Just(RateMode::Drop)],
            prop_oneof![
                Just(LossKind::None),
                Just(LossKind::Bernoulli),
                Just(LossKind::GilbertElliott)
            ],
            (0.0..=1.0f64, 0.0..=1.0f64, 0.0..=1.0f64, 0.0..=1.0f64),
            prop_oneof![Just(Order::Fifo), Just(Order::Reorder)],
        )
            .prop_map(
                |(
                    delay_ms,
                    kind,
                    ms,
                    correlation,
                    rate_hz,
                    rate_mode,
                    loss_kind,
                    (p, r, h, k),
                    order,
                )| {
                    ChannelConfig {
                        delay_ms,
                        jitter: JitterConfig {
                            kind,
                            ms,
                            correlation,
                            shape: 2.5,
                        },
                        rate_hz,
                        rate_mode,
                        loss: LossConfig {
                            kind: loss_kind,
                            p,
                            r,
                            h,
                            k,
                        },
                        order,
                        delay_trace: None,
                    }
                },
            )
    }

    /// Pushes at arbitrary increasing times, polls at other arbitrary times.
    fn drive_irregular(
        ch: &mut Impairment<u64>,
        steps: &[(u64, bool)],
    ) -> Vec<(u64, Delivery<u64>)> {
        let mut t = 0;
        let mut seq = 0;
        let mut out = Vec::new();
        let mut all = Vec::new();
        for &(dt, push) in steps {
            t += dt;
            if push {
                ch.push(t, seq, seq);
                seq += 1;
            } else {
                ch.poll(t, &mut out);
                all.extend(out.drain(..).map(|d| (t, d)));
            }
        }
        ch.poll(u64::MAX, &mut out);
        all.extend(out.drain(..).map(|d| (u64::MAX, d)));
        all
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

        #[test]
        fn invariants_hold_for_any_channel(
            c in arb_config(),
            seed in any::<u64>(),
            steps in proptest::collection::vec((0u64..20_000_000, any::<bool>()), 1..400),
        ) {
            let mut ch = channel(&c, seed);
            let ds = drive_irregular(&mut ch, &steps);
            let s = ch.stats();
            prop_assert_eq!(s.sent, steps.iter().filter(|(_, p)| *p).count() as u64);
            prop_assert_eq!(s.in_flight, 0);
            prop_assert_eq!(s.sent, s.delivered + s.lost + s.dropped_rate);
            prop_assert_eq!(s.delivered, ds.len() as u64);
            prop_assert_eq!(s.reordered, count_reordered(&ds.iter().map(|(_, d)| d.clone()).collect::<Vec<_>>()));
            let base_ns = ms_to_ns(c.delay_ms);
            let mut last_poll_deliver = 0;
            for (polled_at, d) in &ds {
                prop_assert!(d.deliver_ns <= *polled_at);
                prop_assert!(d.deliver_ns >= d.sent_ns);
                prop_assert!(d.deliver_ns >= last_poll_deliver, "poll order follows delivery time");
                last_poll_deliver = d.deliver_ns;
                if c.jitter.kind == JitterKind::None || c.jitter.kind == JitterKind::Pareto {
                    prop_assert!(d.deliver_ns >= d.sent_ns + base_ns);
                }
            }
            if c.order == Order::Fifo {
                prop_assert!(ds.windows(2).all(|w| w[0].1.seq < w[1].1.seq));
                prop_assert_eq!(s.reordered, 0);
            }
            if c.rate_hz > 0.0 && c.rate_mode == RateMode::Drop {
                let period = (1e9 / c.rate_hz).round() as u64;
                // Departures (= sends here, as drop mode never holds) are a period apart.
                let mut sends: Vec<u64> = ds.iter().map(|(_, d)| d.sent_ns).collect();
                sends.sort_unstable();
                prop_assert!(sends.windows(2).all(|w| w[1] - w[0] >= period));
            }
            // Same seed, same everything.
            let mut again = channel(&c, seed);
            let ds2 = drive_irregular(&mut again, &steps);
            prop_assert_eq!(ds, ds2);
            prop_assert_eq!(s, again.stats());
        }

        #[test]
        fn rate_latest_departs_only_on_boundaries_and_only_the_newest(
            rate_hz in 1.0..500.0f64,
            dts in proptest::collection::vec(0u64..10_000_000, 1..300),
        ) {
            let c = ChannelConfig { rate_hz, ..ChannelConfig::default() };
            let period = (1e9 / rate_hz).round() as u64;
            let mut ch = channel(&c, 0);
            let mut t = 0;
            let mut pushes = Vec::new();
            let mut out = Vec::new();
            for (k, dt) in dts.iter().enumerate() {
                t += dt;
                ch.push(t, k as u64, k as u64);
                pushes.push(t);
                ch.poll(t, &mut out);
            }
            ch.poll(u64::MAX, &mut out);
            let mut previous_slot = None;
            for d in &out {
                // No delay configured: delivery happens at the departure boundary.
                prop_assert_eq!(d.deliver_ns % period, 0);
                prop_assert!(previous_slot.is_none_or(|p| d.deliver_ns > p), "one per slot");
                previous_slot = Some(d.deliver_ns);
                // The newest message pushed at or before the boundary...
                let newest = pushes.partition_point(|&p| p <= d.deliver_ns) - 1;
                // ... unless the boundary was polled before a push at the same time.
                prop_assert!(d.seq as usize == newest || pushes[newest] == d.deliver_ns);
            }
        }
    }
}
