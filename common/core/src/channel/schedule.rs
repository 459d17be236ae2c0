//! Changes of the channel during a run: `[[channel.schedule]]` entries of a scenario and
//! live changes, both applied at exact ticks through the same [`Change`].
//!
//! A change sets keys of one direction's table (`delay_ms`, `loss.p`, ... any key of
//! [`ChannelConfig`], dotted keys allowed) on top of the settings in force, or takes the
//! link down for `outage_s` seconds, or both. It applies at the start of its tick, before
//! that tick's messages are sent: a message sent at the tick or later gets the new
//! settings; a message already on its way keeps the delay it departed with (see
//! [`super::Impairment::reconfigure`] for fifo ordering and the rate limiter). Changes of
//! the same tick apply in order: the scenario's entries in file order, then live ones in
//! the order they came.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::config::{ChannelConfig, ChannelError};
use crate::who::Direction;

/// Which direction a change applies to (its `direction` key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Target {
    /// Master → slave.
    ToSlave,
    /// Slave → master.
    ToMaster,
    /// Both.
    #[default]
    Both,
}

impl Target {
    /// Whether the change applies to direction `d`.
    pub fn covers(self, d: Direction) -> bool {
        match self {
            Target::Both => true,
            Target::ToSlave => d == Direction::ToSlave,
            Target::ToMaster => d == Direction::ToMaster,
        }
    }

    /// The key's name: `to_slave`, `to_master` or `both`.
    pub fn as_str(self) -> &'static str {
        match self {
            Target::ToSlave => Direction::ToSlave.as_str(),
            Target::ToMaster => Direction::ToMaster.as_str(),
            Target::Both => "both",
        }
    }
}

/// One `[[channel.schedule]]` entry of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleEntry {
    /// When, s since the start; applied at tick `round(at_s / dt_s)`. In `[0, duration_s]`.
    pub at_s: f64,
    /// `to_slave`, `to_master` or `both` (the default).
    #[serde(default)]
    pub direction: Target,
    /// Keys of the direction's table and their new values, e.g. `{ delay_ms = 1500.0 }`,
    /// `{ "loss.p" = 0.1 }` or `{ loss = { kind = "bernoulli", p = 0.1 } }` (a table sets
    /// each key in it; keys it does not name keep their values).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub set: BTreeMap<String, toml::Value>,
    /// Link down for this many seconds from `at_s`: every message sent in
    /// `[at_s, at_s + outage_s)` is lost. Finite and `> 0`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outage_s: Option<f64>,
    /// Where the entry came from, free text (`teleop` writes `live: ...` for a change made
    /// during a realtime or lockstep run, when it records the run's scenario).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// Where a change came from. Read and written as the text it always was (in
/// `channel.json`, `summary.json` and a recorded scenario's `source`): `schedule[i]`,
/// `live` (what the emulator names a change made during a run), or an entry's own `source`.
/// Text that starts with `live` is a live change wherever it comes from: a recorded run's
/// scenario replays its live changes as schedule entries that keep their source, and they
/// stay live changes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(from = "String", into = "String")]
pub enum ChangeSource {
    /// The i-th `[[channel.schedule]]` entry (from 0), which names no source of its own.
    Schedule(usize),
    /// A live change: `live`, or a text that starts with it (`live: operator`).
    Live(String),
    /// An entry's own `source` text, anything else.
    Named(String),
}

impl ChangeSource {
    /// What the emulator names a change made during a run.
    pub fn live() -> Self {
        Self::Live("live".into())
    }

    /// Whether this is a live change (not from the scenario's schedule).
    pub fn is_live(&self) -> bool {
        matches!(self, Self::Live(_))
    }
}

impl From<String> for ChangeSource {
    fn from(text: String) -> Self {
        if text.starts_with("live") {
            return Self::Live(text);
        }
        let i = text
            .strip_prefix("schedule[")
            .and_then(|r| r.strip_suffix(']'))
            .and_then(|i| i.parse::<usize>().ok())
            .filter(|i| format!("schedule[{i}]") == text);
        match i {
            Some(i) => Self::Schedule(i),
            None => Self::Named(text),
        }
    }
}

impl From<&str> for ChangeSource {
    fn from(text: &str) -> Self {
        Self::from(text.to_string())
    }
}

impl From<ChangeSource> for String {
    fn from(s: ChangeSource) -> Self {
        s.to_string()
    }
}

impl std::fmt::Display for ChangeSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Schedule(i) => write!(f, "schedule[{i}]"),
            Self::Live(t) | Self::Named(t) => f.write_str(t),
        }
    }
}

/// A change ready to apply: when, where, what.
#[derive(Debug, Clone, PartialEq)]
pub struct Change {
    /// The tick it applies at.
    pub tick: u64,
    /// Which direction(s).
    pub direction: Target,
    /// Dotted keys relative to the direction's table, and their values.
    pub set: Vec<(String, toml::Value)>,
    /// Link down for this long from the tick, s.
    pub outage_s: Option<f64>,
    /// Where it came from.
    pub source: ChangeSource,
}

/// A change as it was applied, recorded in `channel.json` and `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Applied {
    /// The tick it applied at.
    pub tick: u64,
    /// `tick · dt_s`.
    pub t_s: f64,
    /// Which direction(s).
    pub direction: Target,
    /// The keys set and their values (dotted keys).
    pub set: BTreeMap<String, toml::Value>,
    /// Link down for this long from `t_s`, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outage_s: Option<f64>,
    /// `schedule[i]` for an entry of the scenario, `live` for a live change.
    pub source: ChangeSource,
}

impl Applied {
    /// Whether this was a live change (not from the scenario's schedule).
    pub fn is_live(&self) -> bool {
        self.source.is_live()
    }

    /// The `[[channel.schedule]]` entry that replays this change at the same tick.
    pub fn to_entry(&self, dt_s: f64) -> ScheduleEntry {
        ScheduleEntry {
            at_s: tick_time(self.tick, dt_s),
            direction: self.direction,
            set: self.set.clone(),
            outage_s: self.outage_s,
            source: Some(self.source.to_string()),
        }
    }
}

impl Change {
    /// The record of this change applied at `dt_s` per tick.
    pub fn applied(&self, dt_s: f64) -> Applied {
        Applied {
            tick: self.tick,
            t_s: tick_time(self.tick, dt_s),
            direction: self.direction,
            set: self.set.iter().cloned().collect(),
            outage_s: self.outage_s,
            source: self.source.clone(),
        }
    }
}

/// `tick · dt_s`, rounded to the nanosecond (3175 · 0.001 is 3.175, not 3.1750000000000003).
pub fn tick_time(tick: u64, dt_s: f64) -> f64 {
    (tick as f64 * dt_s * 1e9).round() / 1e9
}

/// A key that could not be set: `key` is relative to the direction's table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}`: {message}")]
pub struct SetError {
    /// Dotted key, relative to the direction's table (`loss.p`).
    pub key: String,
    /// What was expected.
    pub message: String,
}

/// Flattens a table of settings into dotted keys and leaf values: `{ loss = { p = 0.1 } }`
/// and `{ "loss.p" = 0.1 }` both give `("loss.p", 0.1)`.
pub fn flatten(set: &BTreeMap<String, toml::Value>) -> Vec<(String, toml::Value)> {
    fn walk(prefix: &str, v: &toml::Value, out: &mut Vec<(String, toml::Value)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    walk(&join(prefix, k), v, out);
                }
            }
            other => out.push((prefix.to_string(), other.clone())),
        }
    }
    fn join(a: &str, b: &str) -> String {
        if a.is_empty() {
            b.to_string()
        } else {
            format!("{a}.{b}")
        }
    }
    let mut out = Vec::new();
    for (k, v) in set {
        walk(k, v, &mut out);
    }
    out
}

/// `cfg` with the dotted keys of `set` replaced, checked like a scenario's table
/// (unknown keys, types, ranges). The error names the key.
pub fn apply(
    cfg: &ChannelConfig,
    set: &[(String, toml::Value)],
) -> Result<ChannelConfig, SetError> {
    let mut table = match toml::Value::try_from(cfg) {
        Ok(toml::Value::Table(t)) => t,
        _ => {
            return Err(SetError {
                key: String::new(),
                message: "the settings in force cannot be written as TOML".into(),
            })
        }
    };
    for (key, value) in set {
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(SetError {
                key: key.clone(),
                message: "expected a dotted key such as delay_ms or loss.p".into(),
            });
        }
        let mut t = &mut table;
        for (i, p) in parts[..parts.len() - 1].iter().enumerate() {
            let entry = t
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            t = match entry {
                toml::Value::Table(inner) => inner,
                _ => {
                    return Err(SetError {
                        key: key.clone(),
                        message: format!("`{}` is a value, not a table", parts[..=i].join(".")),
                    })
                }
            };
        }
        t.insert(parts[parts.len() - 1].to_string(), value.clone());
    }
    let new: ChannelConfig =
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            let mut message = e.into_inner().to_string();
            if let Some(i) = message.find("\nin `") {
                message.truncate(i);
            }
            SetError {
                key,
                message: message.trim().to_string(),
            }
        })?;
    new.validate().map_err(|e| SetError {
        key: match &e {
            ChannelError::Invalid { field, .. } => field.to_string(),
            _ => "delay_trace".into(),
        },
        message: e.to_string(),
    })?;
    Ok(new)
}

/// Parses `KEY=VALUE` lines of a live change (blank lines and `#` comments ignored). A key
/// is `channel.to_slave.K`, `channel.to_master.K` or `channel.K` (both directions), `K`
/// any dotted key of the direction's table or `outage_s`; the value is TOML (a bare word
/// is taken as a string). Returns one change per direction named, at `tick`.
pub fn parse_live(text: &str, tick: u64, source: &ChangeSource) -> Result<Vec<Change>, SetError> {
    let mut by_dir: Vec<Change> = Vec::new();
    for raw in text.lines() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            return Err(SetError {
                key: line.to_string(),
                message: "expected KEY=VALUE".into(),
            });
        };
        let (key, value) = (key.trim(), value.trim());
        let rest = key.strip_prefix("channel.").ok_or_else(|| SetError {
            key: key.to_string(),
            message:
                "expected a key under channel. (channel.to_slave.delay_ms, channel.delay_ms, ...)"
                    .into(),
        })?;
        let (direction, k) = if let Some(k) = rest.strip_prefix("to_slave.") {
            (Target::ToSlave, k)
        } else if let Some(k) = rest.strip_prefix("to_master.") {
            (Target::ToMaster, k)
        } else {
            (Target::Both, rest)
        };
        let v = parse_value(value);
        let change = match by_dir.iter_mut().find(|c| c.direction == direction) {
            Some(c) => c,
            None => {
                by_dir.push(Change {
                    tick,
                    direction,
                    set: Vec::new(),
                    outage_s: None,
                    source: source.clone(),
                });
                by_dir.last_mut().ok_or_else(|| SetError {
                    key: key.to_string(),
                    message: "internal".into(),
                })?
            }
        };
        if k == "outage_s" {
            let s = v.as_float().or(v.as_integer().map(|i| i as f64));
            match s {
                Some(s) if s.is_finite() && s > 0.0 => change.outage_s = Some(s),
                _ => {
                    return Err(SetError {
                        key: key.to_string(),
                        message: format!("expected a finite number of seconds > 0, got {value}"),
                    })
                }
            }
        } else {
            change.set.push((k.to_string(), v));
        }
    }
    if by_dir.is_empty() {
        return Err(SetError {
            key: String::new(),
            message: "no KEY=VALUE line".into(),
        });
    }
    Ok(by_dir)
}

/// A `--set` value: TOML, or the bare text as a string.
pub fn parse_value(text: &str) -> toml::Value {
    let doc = format!("v = {text}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(text.to_string())),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

/// Checks the entries of a schedule against the two directions' settings and builds the
/// changes in the order they apply. Errors name the key, e.g.
/// `channel.schedule[1].set.delay_ms`.
pub fn build(
    entries: &[ScheduleEntry],
    to_slave: &ChannelConfig,
    to_master: &ChannelConfig,
    dt_s: f64,
    duration_s: f64,
) -> Result<Vec<Change>, (String, String)> {
    let mut changes: Vec<(usize, Change)> = Vec::with_capacity(entries.len());
    for (i, e) in entries.iter().enumerate() {
        let key = |k: &str| format!("channel.schedule[{i}].{k}");
        if !(e.at_s.is_finite() && e.at_s >= 0.0 && e.at_s <= duration_s) {
            return Err((
                key("at_s"),
                format!(
                    "expected a time in [0, duration_s = {duration_s}] s, got {}",
                    e.at_s
                ),
            ));
        }
        if let Some(o) = e.outage_s {
            if !(o.is_finite() && o > 0.0) {
                return Err((
                    key("outage_s"),
                    format!("expected a finite number of seconds > 0, got {o}"),
                ));
            }
        }
        if e.set.is_empty() && e.outage_s.is_none() {
            return Err((
                key("set"),
                "expected `set = { ... }` or `outage_s`: the entry changes nothing".into(),
            ));
        }
        changes.push((
            i,
            Change {
                tick: (e.at_s / dt_s).round() as u64,
                direction: e.direction,
                set: flatten(&e.set),
                outage_s: e.outage_s,
                source: e
                    .source
                    .clone()
                    .map_or(ChangeSource::Schedule(i), ChangeSource::from),
            },
        ));
    }
    // Stable: entries of the same tick keep their file order.
    changes.sort_by_key(|(_, c)| c.tick);
    // Replay the settings to check every entry against what is in force when it applies.
    let mut cfg = [to_slave.clone(), to_master.clone()];
    for (i, c) in &changes {
        if c.set.is_empty() {
            continue;
        }
        for d in Direction::BOTH {
            if c.direction.covers(d) {
                let d = d.index();
                cfg[d] = apply(&cfg[d], &c.set).map_err(|e| {
                    (
                        format!("channel.schedule[{i}].set.{}", e.key),
                        e.message.clone(),
                    )
                })?;
            }
        }
    }
    Ok(changes.into_iter().map(|(_, c)| c).collect())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn entries(text: &str) -> Vec<ScheduleEntry> {
        #[derive(Deserialize)]
        struct Doc {
            schedule: Vec<ScheduleEntry>,
        }
        toml::from_str::<Doc>(text).unwrap().schedule
    }

    #[test]
    fn entries_become_changes_in_tick_order() {
        let e = entries(
            r#"
            [[schedule]]
            at_s = 6.0
            direction = "to_slave"
            outage_s = 2.0
            [[schedule]]
            at_s = 3.0
            set = { delay_ms = 1500.0, "loss.p" = 0.1, jitter = { kind = "uniform", ms = 2 } }
            "#,
        );
        let base = ChannelConfig::default();
        let c = build(&e, &base, &base, 0.001, 10.0).unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!((c[0].tick, c[0].direction), (3000, Target::Both));
        assert_eq!(c[0].source, ChangeSource::Schedule(1));
        let keys: Vec<&str> = c[0].set.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["delay_ms", "jitter.kind", "jitter.ms", "loss.p"]);
        assert_eq!((c[1].tick, c[1].outage_s), (6000, Some(2.0)));
        let after = apply(&base, &c[0].set).unwrap();
        assert_eq!(after.delay_ms, 1500.0);
        assert_eq!(after.loss.p, 0.1);
        assert_eq!(after.jitter.ms, 2.0);
        // What the entry does not name keeps its value.
        assert_eq!(after.loss.r, 1.0);
    }

    #[test]
    fn a_bad_entry_names_its_key() {
        let base = ChannelConfig::default();
        let err = |text: &str| build(&entries(text), &base, &base, 0.001, 10.0).unwrap_err();
        let ok = "[[schedule]]\nat_s = 1.0\nset = { delay_ms = 5.0 }\n";
        assert_eq!(
            err(&format!(
                "{ok}[[schedule]]\nat_s = 2\nset = {{ delay_ms = -1.0 }}"
            ))
            .0,
            "channel.schedule[1].set.delay_ms"
        );
        assert_eq!(
            err(&format!(
                "{ok}[[schedule]]\nat_s = 2\nset = {{ dealy_ms = 1.0 }}"
            ))
            .0,
            "channel.schedule[1].set.dealy_ms"
        );
        assert!(err(&format!(
            "{ok}[[schedule]]\nat_s = 2\nset = {{ dealy_ms = 1.0 }}"
        ))
        .1
        .contains("dealy_ms"));
        assert_eq!(
            err("[[schedule]]\nat_s = 2\nset = { \"loss.p\" = 2.0 }").0,
            "channel.schedule[0].set.loss.p"
        );
        assert_eq!(
            err("[[schedule]]\nat_s = 2\nset = { delay_ms = \"slow\" }").0,
            "channel.schedule[0].set.delay_ms"
        );
        assert_eq!(
            err("[[schedule]]\nat_s = 11\noutage_s = 1").0,
            "channel.schedule[0].at_s"
        );
        assert_eq!(
            err("[[schedule]]\nat_s = 1\noutage_s = -1").0,
            "channel.schedule[0].outage_s"
        );
        assert_eq!(err("[[schedule]]\nat_s = 1").0, "channel.schedule[0].set");
        // Checked against what is in force then: a later entry may rely on an earlier one.
        let base2 = ChannelConfig::default();
        let later = entries(
            "[[schedule]]\nat_s = 2\nset = { \"loss.p\" = 0.5 }\n[[schedule]]\nat_s = 1\nset = { \"loss.kind\" = \"bernoulli\" }",
        );
        assert!(build(&later, &base2, &base2, 0.001, 10.0).is_ok());
    }

    #[test]
    fn live_lines_parse_per_direction() {
        let c = parse_live(
            "channel.to_slave.delay_ms=1500\n# note\n\nchannel.loss.p = 0.2\nchannel.to_slave.outage_s=2\nchannel.to_master.order=reorder",
            42,
            &ChangeSource::live(),
        )
        .unwrap();
        assert_eq!(c.len(), 3);
        assert_eq!(c[0].direction, Target::ToSlave);
        assert_eq!(
            c[0].set,
            vec![("delay_ms".into(), toml::Value::Integer(1500))]
        );
        assert_eq!(c[0].outage_s, Some(2.0));
        assert_eq!(c[1].direction, Target::Both);
        assert_eq!(c[2].set[0].1, toml::Value::String("reorder".into()));
        assert!(c.iter().all(|c| c.tick == 42));
        let e = parse_live("channel.to_slave.delay_ms", 0, &ChangeSource::live()).unwrap_err();
        assert_eq!(e.message, "expected KEY=VALUE");
        let e = parse_live("to_slave.delay_ms=3", 0, &ChangeSource::live()).unwrap_err();
        assert_eq!(e.key, "to_slave.delay_ms");
        // An integer where a float is expected is accepted, as in a scenario file.
        let cfg = apply(&ChannelConfig::default(), &c[0].set).unwrap();
        assert_eq!(cfg.delay_ms, 1500.0);
    }

    #[test]
    fn an_applied_change_replays_as_an_entry() {
        let source = ChangeSource::from("live: operator");
        let c = &parse_live("channel.to_slave.delay_ms=1500", 2500, &source).unwrap()[0];
        let a = c.applied(0.001);
        assert_eq!(a.t_s, 2.5);
        let e = a.to_entry(0.001);
        let back = build(
            &[e],
            &ChannelConfig::default(),
            &ChannelConfig::default(),
            0.001,
            10.0,
        )
        .unwrap();
        assert_eq!(back[0].tick, 2500);
        assert_eq!(back[0].set, c.set);
        assert_eq!(back[0].source, source);
        assert!(
            back[0].applied(0.001).is_live(),
            "a replayed live change stays live"
        );
    }

    #[test]
    fn a_change_source_reads_and_writes_the_text_it_was() {
        for (text, live) in [
            ("schedule[0]", false),
            ("schedule[12]", false),
            ("schedule[01]", false),
            ("schedule[x]", false),
            ("my step", false),
            ("", false),
            ("live", true),
            ("live: operator", true),
        ] {
            let s = ChangeSource::from(text);
            assert_eq!(s.to_string(), text);
            assert_eq!(s.is_live(), live, "{text}");
            let json = serde_json::to_string(&s).unwrap();
            assert_eq!(json, serde_json::to_string(text).unwrap());
            assert_eq!(serde_json::from_str::<ChangeSource>(&json).unwrap(), s);
        }
        assert_eq!(ChangeSource::from("schedule[3]"), ChangeSource::Schedule(3));
        assert_eq!(
            ChangeSource::from("schedule[01]"),
            ChangeSource::Named("schedule[01]".into())
        );
    }
}
