//! Settings of one direction of the channel and their validation.

use serde::{Deserialize, Serialize};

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
    /// Path of a CSV file of delays (see [`super::DelayTrace::parse`] for the format).
    /// When set the trace replaces `delay_ms` and `jitter` entirely; the empty string
    /// means no trace (how a change during a run goes back to `delay_ms`). The file is
    /// read by the caller, which passes the parsed trace to [`super::Impairment::new`]; a
    /// relative path is resolved by the caller too (against the scenario file's
    /// directory).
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
    ///
    /// [`ChannelStats::dropped_rate`]: crate::channel::ChannelStats::dropped_rate
    /// [`Impairment::poll`]: crate::channel::Impairment::poll
    #[default]
    Latest,
    /// A message departs at once if at least one period has passed since the last
    /// departure (the first always departs); otherwise it is dropped and counted in
    /// [`ChannelStats::dropped_rate`].
    ///
    /// [`ChannelStats::dropped_rate`]: crate::channel::ChannelStats::dropped_rate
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
    /// `delay_trace` is set but no parsed trace was handed to [`super::Impairment::new`].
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
    /// One line for people: `500 ms`, `500 ms + normal jitter 20 ms, 10 Hz latest,
    /// gilbert_elliott loss`, `trace traces/x.csv`.
    pub fn describe(&self) -> String {
        let mut out = match self.trace_path() {
            Some(p) => format!("trace {p}"),
            None => {
                let mut d = format!("{} ms", self.delay_ms);
                if self.jitter.kind != JitterKind::None {
                    let kind = key_name(&self.jitter.kind);
                    d.push_str(&format!(" + {kind} jitter {} ms", self.jitter.ms));
                }
                d
            }
        };
        if self.rate_hz > 0.0 {
            out.push_str(&format!(
                ", {} Hz {}",
                self.rate_hz,
                key_name(&self.rate_mode)
            ));
        }
        if self.loss.kind != LossKind::None {
            out.push_str(&format!(", {} loss", key_name(&self.loss.kind)));
        }
        if self.order == Order::Reorder {
            out.push_str(", reorder");
        }
        out
    }

    /// The delay trace's path, if one is set (the empty string is none).
    pub fn trace_path(&self) -> Option<&str> {
        self.delay_trace.as_deref().filter(|p| !p.is_empty())
    }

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

/// A unit enum's name as in a scenario file.
fn key_name<T: Serialize>(v: &T) -> String {
    match toml::Value::try_from(v) {
        Ok(toml::Value::String(s)) => s,
        _ => "?".into(),
    }
}

/// Milliseconds to nanoseconds, rounded; negative or NaN gives 0, huge saturates.
pub(crate) fn ms_to_ns(ms: f64) -> u64 {
    // `as` from f64 saturates and maps NaN to 0, which is exactly what is wanted here.
    (ms * 1e6).round() as u64
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn cfg(toml_text: &str) -> ChannelConfig {
        toml::from_str(toml_text).expect("valid channel TOML")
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
}
