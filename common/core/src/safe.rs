//! The safe behaviour: what a side does when the newest remote sample has grown too old
//! (a link outage, a dead or stalled emulator). The same rule runs in `teleop sim`, in
//! lockstep and in real time, inside [`crate::side::Side`].
//!
//! The age limit comes from the delay actually in force on the incoming direction: the
//! channel tells the side its bound (the largest age a fresh sample can have, see
//! [`crate::channel::Impairment::bound_ns`]) at the start and whenever it changes (a
//! schedule entry, a live change, a step of a delay trace). The limit is that bound plus
//! `safe.margin_ms`. When the bound falls, the old one stays in force for the old bound
//! plus the margin (the messages sent before the change may still be on their way, with
//! the delay they departed with, and a fifo link releases the ones held behind them in a
//! burst that takes a while to come in), so a delay decrease cannot trip the rule.
//!
//! - **Entry**: before a step, when the held remote sample is older than the limit, the
//!   side drops it and runs with e = ė = 0 (as before the first sample: the arm damps
//!   itself and stays where it is; the adaptive law keeps running on local data).
//! - **Exit** (hysteresis): a sample newer than every one seen ends it only if it is at
//!   most `bound + margin/2` old when it arrives. An older one is not used (it is stale
//!   teleoperation), but its sequence number still raises the newest-sample mark. So the
//!   rule enters once per outage and cannot flap while samples arrive around the limit.
//! - Until the channel has given a bound, the rule does nothing.

use serde::{Deserialize, Serialize};

/// `[safe]` of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafeConfig {
    /// Whether the rule runs at all. Default true.
    pub enabled: bool,
    /// Added to the channel's bound to give the age limit, ms; finite, `>= 0`. Default
    /// 1000.
    pub margin_ms: f64,
}

impl SafeConfig {
    /// Checks the margin: what [`crate::scenario::Scenario::validate`] asks of `[safe]`. The error names the scenario key at fault and why.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.margin_ms.is_finite() && self.margin_ms >= 0.0) {
            return Err((
                "safe.margin_ms",
                format!(
                    "expected a finite number of ms >= 0, got {}",
                    self.margin_ms
                ),
            ));
        }
        Ok(())
    }
}

impl Default for SafeConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            margin_ms: 1000.0,
        }
    }
}

/// The safe behaviour's record, per side, in `summary.json` and `<role>.json`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SafeStats {
    /// The largest age limit used during the run (bound + margin), s; 0 if the channel
    /// never gave a bound.
    pub max_age_s: f64,
    /// Times the held remote sample was dropped as too old.
    pub entries: u64,
    /// Steps run in the safe behaviour.
    pub steps: u64,
    /// First entry, s.
    pub first_at_s: Option<f64>,
    /// Last return to normal (a fresh sample accepted), s.
    pub last_resume_at_s: Option<f64>,
    /// The run ended in the safe behaviour, entered at this time (s): the rows from here
    /// on are not teleoperation and no metric counts them.
    #[serde(default)]
    pub in_safe_at_end_since_s: Option<f64>,
    /// Bounds the channel gave (the first one included).
    #[serde(default)]
    pub bound_changes: u64,
    /// Fresh samples not used while in the safe behaviour, because they were older than
    /// the exit limit.
    #[serde(default)]
    pub too_old_to_resume: u64,
}

/// What [`SafeRule::check`] asks of the side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafeAction {
    /// Nothing to change.
    Keep,
    /// The held sample is too old: the rule entered the safe behaviour at this check and
    /// the side drops the sample (while in it the side holds none; see `fresh`).
    Enter,
}

/// The rule's state. See the module docs.
#[derive(Debug, Clone)]
pub struct SafeRule {
    enabled: bool,
    margin_s: f64,
    bound_s: Option<f64>,
    /// A larger bound still in force until the given time.
    old: Option<(f64, f64)>,
    in_safe: bool,
    since: Option<f64>,
    stats: SafeStats,
}

impl SafeRule {
    /// A rule with `cfg`'s margin; inactive until [`SafeRule::set_bound`].
    pub fn new(cfg: &SafeConfig) -> Self {
        Self {
            enabled: cfg.enabled,
            margin_s: cfg.margin_ms / 1e3,
            bound_s: None,
            old: None,
            in_safe: false,
            since: None,
            stats: SafeStats::default(),
        }
    }

    /// The incoming channel's bound from `t_s` on is `bound_s`.
    pub fn set_bound(&mut self, t_s: f64, bound_s: f64) {
        if self.bound_s == Some(bound_s) {
            // A repeat (the realtime emulator repeats its bounds): nothing changes.
            return;
        }
        self.stats.bound_changes += 1;
        if let Some(prev) = self.bound_in_force(t_s) {
            if bound_s < prev {
                // Messages sent under the larger bound may arrive up to `prev` from now,
                // and a burst of them released at once (fifo) takes a while to come in.
                let until = t_s + prev + self.margin_s;
                self.old = Some(match self.old {
                    Some((b, u)) if b >= prev => (b, u.max(until)),
                    _ => (prev, until),
                });
            }
        }
        self.bound_s = Some(bound_s);
        if let Some(l) = self.limit(t_s) {
            self.stats.max_age_s = self.stats.max_age_s.max(l);
        }
    }

    fn bound_in_force(&self, t_s: f64) -> Option<f64> {
        let b = self.bound_s?;
        Some(match self.old {
            Some((old, until)) if t_s < until => b.max(old),
            _ => b,
        })
    }

    /// The age limit at `t_s`, s (`None`: no bound yet).
    pub fn limit(&self, t_s: f64) -> Option<f64> {
        self.bound_in_force(t_s).map(|b| b + self.margin_s)
    }

    /// Before the step at `t_s`, with the held remote sample's time (`None`: none held).
    pub fn check(&mut self, t_s: f64, remote_t_s: Option<f64>) -> SafeAction {
        if !self.enabled {
            return SafeAction::Keep;
        }
        let mut action = SafeAction::Keep;
        if let (false, Some(r), Some(limit)) = (self.in_safe, remote_t_s, self.limit(t_s)) {
            if t_s - r > limit {
                self.stats.entries += 1;
                self.stats.first_at_s.get_or_insert(t_s);
                self.in_safe = true;
                self.since = Some(t_s);
                action = SafeAction::Enter;
            }
        }
        if self.in_safe {
            self.stats.steps += 1;
        }
        action
    }

    /// A sample newer than every one seen, stamped `sample_t_s`, arrived at `now_s`:
    /// whether the side may use it. Outside the safe behaviour always; inside it only if
    /// it is at most `bound + margin/2` old, which ends the safe behaviour.
    pub fn fresh(&mut self, now_s: f64, sample_t_s: f64) -> bool {
        if !self.in_safe {
            return true;
        }
        let exit = self
            .bound_in_force(now_s)
            .map_or(f64::INFINITY, |b| b + self.margin_s / 2.0);
        if now_s - sample_t_s <= exit {
            self.in_safe = false;
            self.stats.last_resume_at_s = Some(now_s);
            true
        } else {
            self.stats.too_old_to_resume += 1;
            false
        }
    }

    /// In the safe behaviour now.
    pub fn in_safe(&self) -> bool {
        self.in_safe
    }

    /// The counts so far (`in_safe_at_end_since_s` set if in the safe behaviour now).
    pub fn stats(&self) -> SafeStats {
        SafeStats {
            in_safe_at_end_since_s: if self.in_safe { self.since } else { None },
            ..self.stats
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(margin_ms: f64) -> SafeRule {
        SafeRule::new(&SafeConfig {
            enabled: true,
            margin_ms,
        })
    }

    #[test]
    fn no_bound_no_rule() {
        let mut r = rule(100.0);
        assert_eq!(r.check(10.0, Some(0.0)), SafeAction::Keep);
        r.set_bound(10.0, 0.5);
        assert_eq!(r.check(10.0, Some(0.0)), SafeAction::Enter);
    }

    #[test]
    fn enters_once_counts_steps_and_resumes() {
        let mut r = rule(100.0);
        r.set_bound(0.0, 0.5);
        assert_eq!(r.check(1.0, Some(0.5)), SafeAction::Keep);
        assert_eq!(r.check(1.2, Some(0.5)), SafeAction::Enter);
        assert!(r.in_safe());
        for k in 0..100 {
            assert_eq!(r.check(1.2 + k as f64 * 1e-3, None), SafeAction::Keep);
        }
        assert!(r.fresh(1.4, 0.9));
        assert!(!r.in_safe());
        assert_eq!(r.check(1.401, Some(0.9)), SafeAction::Keep);
        let s = r.stats();
        assert_eq!(s.in_safe_at_end_since_s, None);
        assert_eq!((s.entries, s.steps), (1, 101));
        assert_eq!(s.first_at_s, Some(1.2));
        assert_eq!(s.last_resume_at_s, Some(1.4));
        assert!((s.max_age_s - 0.6).abs() < 1e-12);
    }

    #[test]
    fn samples_older_than_the_exit_limit_do_not_end_it() {
        // The delay grew to 2.5 s without the bound knowing: one entry, no flapping.
        let mut r = rule(1000.0);
        r.set_bound(0.0, 0.5);
        let mut entries = 0;
        let mut used = 0;
        for k in 0..5000u64 {
            let t = 3.0 + k as f64 * 1e-3;
            let sample_t = t - 2.5;
            if r.fresh(t, sample_t) {
                used += 1;
            }
            if r.check(t, Some(sample_t)) == SafeAction::Enter {
                entries += 1;
            }
        }
        assert_eq!(entries, 1);
        assert_eq!(used, 1);
        assert!(r.stats().too_old_to_resume > 4000);
    }

    #[test]
    fn a_smaller_bound_waits_for_the_old_messages() {
        let mut r = rule(100.0);
        r.set_bound(0.0, 2.5);
        r.set_bound(5.0, 0.1);
        // Until 7.6 s (2.5 s + the margin after the change) the old bound is in force.
        assert!((r.limit(7.55).unwrap_or(0.0) - 2.6).abs() < 1e-12);
        assert!((r.limit(7.65).unwrap_or(0.0) - 0.2).abs() < 1e-12);
        // A sample sent just before the change, arriving 2.5 s later, is fine.
        assert_eq!(r.check(7.49, Some(4.999)), SafeAction::Keep);
        // A larger bound takes effect at once.
        r.set_bound(8.0, 1.0);
        assert!((r.limit(8.0).unwrap_or(0.0) - 1.1).abs() < 1e-12);
    }

    #[test]
    fn disabled_never_acts() {
        let mut r = SafeRule::new(&SafeConfig {
            enabled: false,
            margin_ms: 0.0,
        });
        r.set_bound(0.0, 0.0);
        assert_eq!(r.check(100.0, Some(0.0)), SafeAction::Keep);
        assert_eq!(r.stats().entries, 0);
    }
}
