//! Stage 3 of the pipeline ([`super::pipeline`]): the delay of each message leaving the
//! rate limiter (`DelayModel`): `delay_ms` plus an AR(1) jitter
//! ([`JitterConfig`](super::JitterConfig)), or a [`DelayTrace`]. It is drawn once per
//! departing message, lost or not, so that changing the loss settings does not shift the
//! delays of the messages that get through.
//!
//! Also the bounds on that delay the receivers and the lookahead work with: the largest
//! delay ([`bound_ns_of`], with one rate-limit period) and the smallest
//! ([`delay_lower_bound_ns`], [`delay_lower_bound_carrying_ns`]).

use super::config::{ms_to_ns, ChannelConfig, ChannelError, JitterKind};
use super::rate::rate_period_ns;
use super::trace::DelayTrace;
use crate::rng::Rng;

/// Quantile of the fresh jitter draw the delay bound allows for
/// ([`Impairment::bound_ns`](super::Impairment::bound_ns)).
pub const BOUND_QUANTILE_TAIL: f64 = 1e-6;

#[derive(Debug)]
pub(super) enum DelayModel {
    Jitter {
        base_ms: f64,
        kind: JitterKind,
        ms: f64,
        correlation: f64,
        innovation_gain: f64,
        shape: f64,
    },
    Trace(DelayTrace),
}

impl DelayModel {
    pub(super) fn new(
        cfg: &ChannelConfig,
        trace: Option<DelayTrace>,
    ) -> Result<Self, ChannelError> {
        Ok(match (trace, cfg.trace_path()) {
            (Some(t), _) => DelayModel::Trace(t),
            (None, Some(path)) => {
                return Err(ChannelError::TraceNotLoaded {
                    path: path.to_string(),
                })
            }
            (None, None) => {
                let c = cfg.jitter.correlation;
                DelayModel::Jitter {
                    base_ms: cfg.delay_ms,
                    kind: cfg.jitter.kind,
                    ms: cfg.jitter.ms,
                    correlation: c,
                    innovation_gain: (1.0 - c * c).sqrt(),
                    shape: cfg.jitter.shape,
                }
            }
        })
    }

    /// The trace, if the delay comes from one.
    pub(super) fn trace(&self) -> Option<&DelayTrace> {
        match self {
            DelayModel::Trace(t) => Some(t),
            DelayModel::Jitter { .. } => None,
        }
    }

    /// The delay, ns, of departure number `index` at `at_ns`. The jitter draws from `rng`
    /// and goes on from `previous`, its AR(1) state, which it updates; a constant delay
    /// draws nothing.
    pub(super) fn draw_ns(
        &self,
        index: u64,
        at_ns: u64,
        rng: &mut Rng,
        previous: &mut Option<f64>,
    ) -> u64 {
        match self {
            DelayModel::Trace(trace) => trace.delay_ns(index, at_ns),
            DelayModel::Jitter {
                base_ms,
                kind,
                ms,
                correlation,
                innovation_gain,
                shape,
            } => {
                let fresh = match kind {
                    JitterKind::None => return ms_to_ns(*base_ms),
                    JitterKind::Uniform => (2.0 * rng.uniform() - 1.0) * *ms,
                    JitterKind::Normal => rng.normal() * *ms,
                    JitterKind::Laplace => rng.laplace(*ms / std::f64::consts::SQRT_2),
                    JitterKind::Pareto => rng.pareto(*ms, *shape),
                };
                let j = match *previous {
                    Some(prev) => *correlation * prev + *innovation_gain * fresh,
                    None => fresh,
                };
                *previous = Some(j);
                // ms_to_ns maps negative totals to 0: a delay is never negative.
                ms_to_ns(*base_ms + j)
            }
        }
    }
}

/// The largest delay, ns, a message departing at `at_ns` under `cfg` (with `trace` if it
/// names one) gets, allowing for the jitter up to its `1 − BOUND_QUANTILE_TAIL` quantile
/// (an AR(1) correlation keeps the spread of the zero-mean kinds; for `pareto` the
/// quantile of one fresh draw is used).
fn delay_upper_bound_ns(cfg: &ChannelConfig, trace: Option<&DelayTrace>, at_ns: u64) -> u64 {
    if let Some(t) = trace {
        return t.bound_ns(at_ns);
    }
    let (ms, shape) = (cfg.jitter.ms, cfg.jitter.shape);
    let tail = BOUND_QUANTILE_TAIL;
    let extra = match cfg.jitter.kind {
        JitterKind::None => 0.0,
        JitterKind::Uniform => ms,
        // Φ⁻¹(1 − 1e-6) = 4.753.
        JitterKind::Normal => 4.753 * ms,
        // P(X > x) = ½·exp(−x√2/σ).
        JitterKind::Laplace => ms / std::f64::consts::SQRT_2 * (0.5 / tail).ln(),
        JitterKind::Pareto => ms * (tail.powf(-1.0 / shape) - 1.0),
    };
    ms_to_ns(cfg.delay_ms + extra)
}

/// [`Impairment::bound_ns`](super::Impairment::bound_ns) of a direction whose settings
/// in force at `at_ns` are `cfg` (with `trace` if it names one): what a driver that runs
/// ahead of the channel's own state computes the bound of a later tick with.
pub fn bound_ns_of(cfg: &ChannelConfig, trace: Option<&DelayTrace>, at_ns: u64) -> u64 {
    delay_upper_bound_ns(cfg, trace, at_ns).saturating_add(rate_period_ns(cfg))
}

/// The smallest delay, ns, `cfg` (with `trace` if it names one) can give a message
/// departing at `from_ns` or later: a hard lower bound, never above what the model draws
/// (tested against it). Constant delay: the delay; uniform jitter: the delay minus the
/// largest the AR(1) jitter can reach, `ms·√((1+c)/(1−c))`, floored at 0; normal and
/// Laplace: 0 (unbounded below); Pareto: the delay (it only adds); a trace: its smallest
/// value from `from_ns` on.
pub fn delay_lower_bound_ns(cfg: &ChannelConfig, trace: Option<&DelayTrace>, from_ns: u64) -> u64 {
    delay_lower_bound_carrying_ns(cfg, trace, from_ns, 0.0)
}

/// The largest |jitter| the AR(1) uniform jitter of `cfg` reaches from a fresh start,
/// `ms·√((1+c)/(1−c))`, ms (0 for the other kinds).
pub fn uniform_reach_ms(cfg: &ChannelConfig) -> f64 {
    let j = &cfg.jitter;
    match j.kind {
        JitterKind::Uniform => j.ms * ((1.0 + j.correlation) / (1.0 - j.correlation)).sqrt(),
        _ => 0.0,
    }
}

/// [`delay_lower_bound_ns`] when the AR(1) jitter goes on from a value as large as
/// `carry_ms` in magnitude, left by earlier settings of the same kind (a change keeps the
/// jitter's state): |jitter| then stays within max(`carry_ms`, the reach of `cfg`).
pub fn delay_lower_bound_carrying_ns(
    cfg: &ChannelConfig,
    trace: Option<&DelayTrace>,
    from_ns: u64,
    carry_ms: f64,
) -> u64 {
    if let Some(t) = trace {
        return t.lower_bound_ns(from_ns);
    }
    let base = cfg.delay_ms;
    match cfg.jitter.kind {
        JitterKind::None | JitterKind::Pareto => ms_to_ns(base),
        JitterKind::Normal | JitterKind::Laplace => 0,
        JitterKind::Uniform => {
            let reach = uniform_reach_ms(cfg).max(carry_ms);
            // One ns below, for the rounding of the AR(1) arithmetic.
            ms_to_ns(base - reach).saturating_sub(1)
        }
    }
}
