//! Every Zenoh key expression teleop uses, in one place.
//!
//! All keys live under `teleop/<run-id>/`, so several experiments can share one Zenoh
//! network as long as their run ids differ. Master and slave never talk to each other:
//! each publishes on its `state` key, the emulator subscribes to both, impairs, and
//! publishes on the peer's `inbox` key.
//!
//! | key | from → to | payload ([`crate::codec`]) |
//! |---|---|---|
//! | `teleop/<run>/state/master`, `.../state/slave` | side → emulator | `State` |
//! | `teleop/<run>/inbox/master`, `.../inbox/slave` | emulator → side | `State` (realtime) or `Step` (lockstep) |
//! | `teleop/<run>/control` | emulator → sides | `RunInfo` (start), `Stop` |
//! | `teleop/<run>/log/master`, `.../log/slave` | side → observers | `Rows` |
//! | `teleop/<run>/channel/stats` | emulator → observers | JSON (the channel's counters) |
//! | `teleop/<run>/run/master`, `.../run/slave` | queryable on each side | reply: `RunInfo` |
//! | `teleop/<run>/clock` | queryable on the emulator | query: 8 bytes, reply: 24 bytes (clock offset) |
//! | `teleop/<run>/alive/master`, `.../slave`, `.../emulator` | liveliness tokens | none |
//!
//! Nothing here touches Zenoh: these are strings, checked so that a run id cannot
//! inject wildcards or extra chunks.

use crate::who::{Participant, Role};

/// First chunk of every key.
pub const PREFIX: &str = "teleop";

/// Why a string is not a run id.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    /// Empty.
    #[error("run id is empty")]
    Empty,
    /// Contains a character Zenoh gives a meaning to, or whitespace.
    #[error("run id {id:?} contains {bad:?}: use letters, digits, '-', '_' or '.'")]
    BadChar {
        /// The id.
        id: String,
        /// The offending character.
        bad: char,
    },
}

/// A run id: one key chunk of `[A-Za-z0-9._-]`, at most 128 characters.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    /// Checks `id`.
    pub fn new(id: &str) -> Result<Self, KeyError> {
        if id.is_empty() {
            return Err(KeyError::Empty);
        }
        if let Some(bad) = id
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')))
        {
            return Err(KeyError::BadChar {
                id: id.to_string(),
                bad,
            });
        }
        if id.len() > 128 {
            return Err(KeyError::BadChar {
                id: id.to_string(),
                bad: '…',
            });
        }
        Ok(Self(id.to_string()))
    }

    /// The id.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    fn key(&self, rest: &str) -> String {
        format!("{PREFIX}/{}/{rest}", self.0)
    }

    /// Where `role` publishes its state samples.
    pub fn state(&self, role: Role) -> String {
        self.key(&format!("state/{}", Participant::from(role).as_str()))
    }

    /// Where the emulator delivers to `role`.
    pub fn inbox(&self, role: Role) -> String {
        self.key(&format!("inbox/{}", Participant::from(role).as_str()))
    }

    /// Where `role` publishes its log rows for observers (`teleop view`).
    pub fn log(&self, role: Role) -> String {
        self.key(&format!("log/{}", Participant::from(role).as_str()))
    }

    /// Where the emulator publishes the channel's counters for observers.
    pub fn channel_stats(&self) -> String {
        self.key("channel/stats")
    }

    /// Run control from the emulator (start, stop).
    pub fn control(&self) -> String {
        self.key("control")
    }

    /// The queryable on which `role` answers with its run description.
    pub fn run_info(&self, role: Role) -> String {
        self.key(&format!("run/{}", Participant::from(role).as_str()))
    }

    /// The emulator's clock queryable: the sides' clock-offset exchanges.
    pub fn clock(&self) -> String {
        self.key("clock")
    }

    /// Selector matching every side's run-description queryable.
    pub fn run_info_all(&self) -> String {
        self.key("run/*")
    }

    /// The emulator's queryable answering with the channel settings in force (a `get`).
    pub fn channel_config(&self) -> String {
        self.key("channel/config")
    }

    /// The emulator's queryable that changes the channel (a `get` whose payload is
    /// `KEY=VALUE` lines; only the `operator` identity may).
    pub fn channel_set(&self) -> String {
        self.key("channel/set")
    }

    /// Liveliness token of `who`.
    pub fn alive(&self, who: Participant) -> String {
        self.key(&format!("alive/{}", who.as_str()))
    }

    /// Liveliness selector matching every participant of the run.
    pub fn alive_all(&self) -> String {
        self.key("alive/*")
    }

    /// The participant a liveliness key names, if it is one of this run's.
    pub fn participant_of(&self, key: &str) -> Option<Participant> {
        let rest = key.strip_prefix(&self.key("alive/"))?;
        Participant::parse(rest)
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_prefixed_by_the_run_id() {
        let r = RunId::new("exp-1.a_b").expect("valid");
        assert_eq!(r.state(Role::Master), "teleop/exp-1.a_b/state/master");
        assert_eq!(r.inbox(Role::Slave), "teleop/exp-1.a_b/inbox/slave");
        assert_eq!(r.control(), "teleop/exp-1.a_b/control");
        assert_eq!(r.log(Role::Slave), "teleop/exp-1.a_b/log/slave");
        assert_eq!(r.channel_stats(), "teleop/exp-1.a_b/channel/stats");
        assert_eq!(r.run_info(Role::Slave), "teleop/exp-1.a_b/run/slave");
        assert_eq!(r.run_info_all(), "teleop/exp-1.a_b/run/*");
        assert_eq!(
            r.alive(Participant::Emulator),
            "teleop/exp-1.a_b/alive/emulator"
        );
        assert_eq!(r.alive_all(), "teleop/exp-1.a_b/alive/*");
        assert_eq!(
            r.participant_of("teleop/exp-1.a_b/alive/slave"),
            Some(Participant::Slave)
        );
        assert_eq!(r.participant_of("teleop/other/alive/slave"), None);
        assert_eq!(r.participant_of("teleop/exp-1.a_b/alive/x"), None);
    }

    #[test]
    fn run_ids_cannot_inject_key_syntax() {
        assert_eq!(RunId::new(""), Err(KeyError::Empty));
        for bad in ["a/b", "*", "a**", "$x", "a b", "a?b", "a#b"] {
            assert!(RunId::new(bad).is_err(), "{bad}");
        }
        assert!(RunId::new(&"x".repeat(129)).is_err());
    }
}
