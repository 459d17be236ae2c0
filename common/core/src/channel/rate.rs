//! Stage 1 of the pipeline ([`super::pipeline`]): the rate limiter
//! ([`ChannelConfig::rate_hz`], [`RateMode`]), which decides whether and when a pushed
//! message *departs* into loss and delay. `latest` holds the newest message to the next
//! slot boundary (`n · period` since the start) and supersedes the one it held; `drop`
//! lets a message through only a full period after the last one that went.
//!
//! The limiter holds the state; [`super::Impairment`] drives it on push, poll and change.

use super::config::{ChannelConfig, RateMode};
use super::queue::Msg;

#[derive(Debug)]
pub(super) enum RateLimiter<T> {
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

/// The rate limit's period, ns (0: no limit).
pub(super) fn rate_period_ns(cfg: &ChannelConfig) -> u64 {
    if cfg.rate_hz > 0.0 {
        // rate_hz <= 1e9 (validated), so the period is at least 1 ns.
        ((1e9 / cfg.rate_hz).round() as u64).max(1)
    } else {
        0
    }
}

pub(super) fn rate_limiter<T>(cfg: &ChannelConfig) -> RateLimiter<T> {
    if cfg.rate_hz > 0.0 {
        let period_ns = rate_period_ns(cfg);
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
    }
}
