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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn cfg(toml_text: &str) -> ChannelConfig {
        let c: ChannelConfig = toml::from_str(toml_text).expect("valid channel TOML");
        c.validate().expect("valid settings");
        c
    }

    /// The slot period is round(1e9 / rate_hz) ns, at least 1; 0 without a limit.
    #[test]
    fn the_period_is_the_rounded_inverse_rate() {
        for (rate, want) in [
            ("0", 0),
            ("10", 100_000_000),
            ("1", 1_000_000_000),
            ("0.5", 2_000_000_000),
            ("2000", 500_000),
            // 333 333 333.3 and 142 857 142.86: rounded to the nearest ns.
            ("3", 333_333_333),
            ("7", 142_857_143),
            // 1.67 ns rounds to 2; the largest valid rate gives the 1 ns minimum.
            ("6e8", 2),
            ("1e9", 1),
        ] {
            assert_eq!(
                rate_period_ns(&cfg(&format!("rate_hz = {rate}"))),
                want,
                "rate_hz = {rate}"
            );
        }
        // The mode does not change the period.
        assert_eq!(
            rate_period_ns(&cfg("rate_hz = 10\nrate_mode = \"drop\"")),
            100_000_000
        );
    }

    #[test]
    fn no_rate_means_no_limiter_whatever_the_mode() {
        for text in ["", "rate_mode = \"latest\"", "rate_mode = \"drop\""] {
            assert!(
                matches!(rate_limiter::<u64>(&cfg(text)), RateLimiter::Unlimited),
                "{text}"
            );
        }
    }

    /// `latest` starts at the first slot boundary, 0 (boundaries lie at n·period since
    /// the start), with nothing held.
    #[test]
    fn latest_starts_at_slot_zero_with_nothing_held() {
        for mode in ["", "rate_mode = \"latest\"\n"] {
            match rate_limiter::<u64>(&cfg(&format!("{mode}rate_hz = 10"))) {
                RateLimiter::Latest {
                    period_ns,
                    next_slot_ns,
                    pending,
                } => {
                    assert_eq!(period_ns, 100_000_000);
                    assert_eq!(next_slot_ns, 0);
                    assert!(pending.is_none());
                }
                other => panic!("{mode:?}: {other:?}"),
            }
        }
    }

    /// `drop` starts with no departure yet, so the first message always departs.
    #[test]
    fn drop_starts_with_no_departure() {
        match rate_limiter::<u64>(&cfg("rate_hz = 250\nrate_mode = \"drop\"")) {
            RateLimiter::Drop {
                period_ns,
                last_departure_ns,
            } => {
                assert_eq!(period_ns, 4_000_000);
                assert_eq!(last_departure_ns, None);
            }
            other => panic!("{other:?}"),
        }
    }
}
