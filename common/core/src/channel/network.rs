//! Both directions of the channel of a run ([`Network`]): the two seeded
//! [`Impairment`]s, the changes the run makes to them (the scenario's schedule and live
//! changes, each applied at its tick), and the bounds each side is handed for its safe
//! behaviour. `teleop sim`, the lockstep emulator ([`crate::lookahead`]) and the realtime
//! emulator drive the same `Network`, so a setting read from a scenario acts here and
//! nowhere else.

use super::schedule::{self, Applied, Change, SetError, Target};
use super::{ChannelConfig, ChannelError, DelayTrace, Impairment, JitterKind};
use crate::msg::StateSample;
use crate::scenario::{Scenario, ScenarioError};
use crate::who::Direction;
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Why a scenario's channel cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum NetworkError {
    /// Bad scenario (its schedule).
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Bad channel configuration.
    #[error("channel {direction}")]
    Channel {
        /// Which direction (`to_slave`, `to_master`, or `schedule` for a trace a change
        /// names).
        direction: &'static str,
        /// Cause.
        source: ChannelError,
    },
}

/// Both channel directions of a scenario, and the changes the run makes to them.
#[derive(Debug)]
pub struct Network {
    /// Master → slave.
    pub to_slave: Impairment<StateSample>,
    /// Slave → master.
    pub to_master: Impairment<StateSample>,
    /// Every change, scheduled and live, in the order it applies (by tick; the
    /// scenario's before live ones of the same tick), each with its place in that order
    /// (`id`: the schedule's entries 0.., live ones after them as they come).
    changes: Vec<(u64, Change)>,
    /// Per direction (to slave, to master): how many of `changes` it has passed.
    cursor: [usize; 2],
    next_id: u64,
    /// Delay traces by the path given in the scenario.
    traces: HashMap<String, DelayTrace>,
    base_dir: Option<PathBuf>,
    dt_ns: u64,
    dt_s: f64,
    /// (id, record) of every change applied, in the order applied.
    applied: Vec<(u64, Applied)>,
    /// Changes that could not be applied when their tick came, with why.
    refused: Vec<String>,
    /// The bound last handed to the slave and to the master, ns, with the time (ns) it
    /// holds from.
    bounds: [Option<(u64, u64)>; 2],
    /// Per direction (to slave, to master): the settings in force at the tick of the last
    /// bound computed, and how many of `changes` they include. Kept apart from the
    /// channels' own settings, which a lockstep run with lookahead applies only as the
    /// samples come in, later than the bounds of the ticks it issues ahead.
    bound_cfg: [(ChannelConfig, usize); 2],
}

/// Stream ids for the two directions' random draws.
const STREAM_TO_SLAVE: u64 = 0x6d32_7300;
const STREAM_TO_MASTER: u64 = 0x7332_6d00;

/// Reads the delay trace at `p` (relative to `base_dir` when given).
pub fn load_trace(base_dir: Option<&Path>, p: &str) -> Result<DelayTrace, ChannelError> {
    let path = match base_dir {
        Some(d) => d.join(p),
        None => PathBuf::from(p),
    };
    let text = std::fs::read_to_string(&path).map_err(|e| ChannelError::Invalid {
        field: "delay_trace",
        expected: "a readable CSV file",
        got: format!("{}: {e}", path.display()),
    })?;
    DelayTrace::parse(&text)
}

impl Network {
    /// Builds both directions, seeded from the scenario, with its schedule; reads every
    /// delay trace the scenario or its schedule names.
    pub fn new(scn: &Scenario) -> Result<Self, NetworkError> {
        let seed_of = |stream: u64| scn.seed ^ stream.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let schedule = schedule::build(
            &scn.channel.schedule,
            &scn.channel.to_slave,
            &scn.channel.to_master,
            scn.dt_s,
            scn.duration_s,
        )
        .map_err(|(key, message)| ScenarioError::Key { key, message })?;
        let base = scn.base_dir.as_deref();
        let mut traces = HashMap::new();
        let mut want = |cfg: &ChannelConfig, direction: &'static str| -> Result<(), NetworkError> {
            if let Some(p) = cfg.trace_path() {
                if !traces.contains_key(p) {
                    let t = load_trace(base, p)
                        .map_err(|source| NetworkError::Channel { direction, source })?;
                    traces.insert(p.to_string(), t);
                }
            }
            Ok(())
        };
        want(&scn.channel.to_slave, "to_slave")?;
        want(&scn.channel.to_master, "to_master")?;
        for c in &schedule {
            for (k, v) in &c.set {
                if let (true, Some(p)) = (k == "delay_trace", v.as_str()) {
                    if !p.is_empty() {
                        let cfg = ChannelConfig {
                            delay_trace: Some(p.to_string()),
                            ..ChannelConfig::default()
                        };
                        want(&cfg, "schedule")?;
                    }
                }
            }
        }
        let trace_of = |cfg: &ChannelConfig| cfg.trace_path().and_then(|p| traces.get(p).cloned());
        let build = |d: Direction| {
            let (cfg, stream) = match d {
                Direction::ToSlave => (&scn.channel.to_slave, STREAM_TO_SLAVE),
                Direction::ToMaster => (&scn.channel.to_master, STREAM_TO_MASTER),
            };
            Impairment::new(cfg, trace_of(cfg), seed_of(stream)).map_err(|source| {
                NetworkError::Channel {
                    direction: d.as_str(),
                    source,
                }
            })
        };
        // to_slave first: its error is the one reported when both are bad.
        let to_slave = build(Direction::ToSlave)?;
        let to_master = build(Direction::ToMaster)?;
        let next_id = schedule.len() as u64;
        Ok(Self {
            to_slave,
            to_master,
            changes: (0..).zip(schedule).collect(),
            cursor: [0, 0],
            next_id,
            traces,
            base_dir: scn.base_dir.clone(),
            dt_ns: scn.dt_ns(),
            dt_s: scn.dt_s,
            applied: Vec::new(),
            refused: Vec::new(),
            bounds: [None, None],
            bound_cfg: [
                (scn.channel.to_slave.clone(), 0),
                (scn.channel.to_master.clone(), 0),
            ],
        })
    }

    /// Applies every change whose tick is at or before `now_ns` to both directions (the
    /// scenario's first, then live ones). `teleop sim` and lockstep call it at each tick
    /// before the tick's messages are sent.
    pub fn apply_due(&mut self, now_ns: u64) {
        for d in Direction::BOTH {
            self.apply_due_to(now_ns, d);
        }
    }

    /// [`Network::apply_due`] for one direction. The
    /// realtime emulator calls it with each arriving sample's own time before pushing it,
    /// so a change at tick K applies to exactly the samples stamped K·dt or later, however
    /// late they reach it, as in `teleop sim`.
    pub fn apply_due_to(&mut self, now_ns: u64, d: Direction) {
        let i = d.index();
        while let Some((id, change)) = self.changes.get(self.cursor[i]).cloned() {
            if change.tick.saturating_mul(self.dt_ns) > now_ns {
                break;
            }
            self.cursor[i] += 1;
            if !change.direction.covers(d) {
                continue;
            }
            // Checked when it was scheduled or queued; a live change queued behind a
            // scheduled one of the same tick may no longer fit: it is refused, and said.
            match self.apply(&change, d) {
                Ok(()) => {
                    // Recorded once, when its first direction applies it.
                    if !self.applied.iter().any(|(i, _)| *i == id) {
                        self.applied.push((id, change.applied(self.dt_s)));
                    }
                }
                Err(e) => self.refused.push(format!(
                    "{} at tick {} ({}): `{}`: {}",
                    change.source,
                    change.tick,
                    d.as_str(),
                    e.key,
                    e.message
                )),
            }
        }
    }

    /// Checks live changes against the settings in force (and reads any delay trace they
    /// name) and queues them for their tick, which must not be before the last change
    /// applied. The error names the key (`channel.to_slave.delay_ms`).
    pub fn queue_live(&mut self, changes: Vec<Change>) -> Result<(), SetError> {
        for c in &changes {
            for d in Direction::BOTH {
                if !c.direction.covers(d) || c.set.is_empty() {
                    continue;
                }
                let key = |k: &str| {
                    if c.direction == Target::Both {
                        format!("channel.{k}")
                    } else {
                        format!("channel.{}.{k}", d.as_str())
                    }
                };
                let cfg = self.config(d);
                let new = schedule::apply(cfg, &c.set).map_err(|e| SetError {
                    key: key(&e.key),
                    message: e.message,
                })?;
                if let Some(p) = new.trace_path() {
                    if !self.traces.contains_key(p) {
                        let t = load_trace(self.base_dir.as_deref(), p).map_err(|e| SetError {
                            key: key("delay_trace"),
                            message: e.to_string(),
                        })?;
                        self.traces.insert(p.to_string(), t);
                    }
                }
            }
        }
        for c in changes {
            // After every change of the same tick or earlier: the scenario's first, then
            // live ones as they came. Nothing applied yet lies behind it (its tick is in
            // the future of every direction).
            let at = self.changes.partition_point(|(_, x)| x.tick <= c.tick);
            self.changes.insert(at, (self.next_id, c));
            self.next_id += 1;
        }
        Ok(())
    }

    /// One direction.
    pub fn direction(&self, d: Direction) -> &Impairment<StateSample> {
        match d {
            Direction::ToSlave => &self.to_slave,
            Direction::ToMaster => &self.to_master,
        }
    }

    /// [`Network::direction`], to drive it.
    pub fn direction_mut(&mut self, d: Direction) -> &mut Impairment<StateSample> {
        match d {
            Direction::ToSlave => &mut self.to_slave,
            Direction::ToMaster => &mut self.to_master,
        }
    }

    fn config(&self, d: Direction) -> &ChannelConfig {
        self.direction(d).config()
    }

    fn apply(&mut self, c: &Change, d: Direction) -> Result<(), SetError> {
        let at_ns = c.tick.saturating_mul(self.dt_ns);
        if !c.set.is_empty() {
            let new = schedule::apply(self.config(d), &c.set)?;
            let trace = new.trace_path().and_then(|p| self.traces.get(p).cloned());
            self.direction_mut(d)
                .reconfigure(at_ns, &new, trace)
                .map_err(|e| SetError {
                    key: "delay_trace".into(),
                    message: e.to_string(),
                })?;
        }
        if let Some(o) = c.outage_s {
            self.direction_mut(d)
                .outage(at_ns, (o * 1e9).round() as u64);
        }
        Ok(())
    }

    /// The earliest a message pushed at `push_ns` into direction `d` can be delivered, over the settings in force and every change still
    /// to come in that direction (each as it will stand, cumulatively; a future change's
    /// rate limit is not counted, which only lowers the bound). A hard lower bound: the
    /// conservative lookahead of a lockstep run may issue everything before it. Live
    /// changes not queued yet are not known.
    pub fn earliest_delivery_ns(&self, d: Direction, push_ns: u64) -> u64 {
        use super::delay::{delay_lower_bound_carrying_ns, uniform_reach_ms};
        let ch = self.direction(d);
        let mut best = ch.earliest_delivery_ns(push_ns);
        let mut cfg = ch.config().clone();
        // The AR(1) jitter's state goes on across a change that keeps its kind
        // (`Impairment::reconfigure`): by then it may be as large as the reach of every
        // setting of that kind since, or as it is now.
        let mut carry = ch.jitter_carry_ms().max(uniform_reach_ms(&cfg));
        for (_, c) in &self.changes[self.cursor[d.index()].min(self.changes.len())..] {
            if !c.direction.covers(d) || c.set.is_empty() {
                continue;
            }
            let Ok(next) = schedule::apply(&cfg, &c.set) else {
                continue;
            };
            if next.jitter.kind == JitterKind::None || next.jitter.kind != cfg.jitter.kind {
                carry = 0.0;
            }
            cfg = next;
            let from = push_ns.max(c.tick.saturating_mul(self.dt_ns));
            let trace = cfg.trace_path().and_then(|p| self.traces.get(p));
            let at = from.saturating_add(delay_lower_bound_carrying_ns(&cfg, trace, from, carry));
            best = best.min(at);
            carry = carry.max(uniform_reach_ms(&cfg));
        }
        best
    }

    /// Changes refused when their tick came (see [`Network::apply_due`]).
    pub fn refused(&self) -> &[String] {
        &self.refused
    }

    /// The changes applied so far (in either direction), in the order they apply: by
    /// tick, the scenario's before live ones.
    pub fn applied(&self) -> Vec<Applied> {
        let mut v = self.applied.clone();
        v.sort_by_key(|(id, a)| (a.tick, *id));
        v.into_iter().map(|(_, a)| a).collect()
    }

    /// The bounds ([`Impairment::bound_ns`], s) for the slave (of master → slave) and the
    /// master (of slave → master) at `now_ns`, each only if it differs from the last one
    /// returned, with the time (ns) it holds from: the tick of the change that made it, or
    /// `now_ns` (a trace's step). What the driver hands the sides ([`crate::side::Side::incoming_bound`]).
    pub fn bound_updates(&mut self, now_ns: u64) -> [Option<(f64, u64)>; 2] {
        Direction::BOTH.map(|d| self.bound_update(d, now_ns))
    }

    /// [`Network::bound_updates`] for direction `d`, from
    /// the settings every change up to `now_ns` makes, whether or not the channel itself
    /// has applied them yet (see [`crate::lookahead`]). Calls must not go back in time.
    pub fn bound_update(&mut self, d: Direction, now_ns: u64) -> Option<(f64, u64)> {
        let i = d.index();
        let mut from = None;
        while let Some((_, c)) = self.changes.get(self.bound_cfg[i].1) {
            if c.tick.saturating_mul(self.dt_ns) > now_ns {
                break;
            }
            self.bound_cfg[i].1 += 1;
            if !c.direction.covers(d) {
                continue;
            }
            // As `apply` does it: a change that does not fit is refused and changes nothing.
            if !c.set.is_empty() {
                match schedule::apply(&self.bound_cfg[i].0, &c.set) {
                    Ok(n) if n.trace_path().is_none_or(|p| self.traces.contains_key(p)) => {
                        self.bound_cfg[i].0 = n;
                    }
                    _ => continue,
                }
            }
            from = Some(c.tick.saturating_mul(self.dt_ns));
        }
        let cfg = &self.bound_cfg[i].0;
        let trace = cfg.trace_path().and_then(|p| self.traces.get(p));
        // Without a change or a trace the bound stays what it was.
        if from.is_none() && trace.is_none() && self.bounds[i].is_some() {
            return None;
        }
        let b = super::delay::bound_ns_of(cfg, trace, now_ns);
        if self.bounds[i].map(|(b, _)| b) == Some(b) {
            return None;
        }
        let from = from.unwrap_or(now_ns);
        self.bounds[i] = Some((b, from));
        Some((b as f64 / 1e9, from))
    }

    /// The bounds last returned by [`Network::bound_updates`] (s, and the time in ns each
    /// holds from), slave's and master's.
    pub fn bounds(&self) -> [Option<(f64, u64)>; 2] {
        self.bounds
            .map(|b| b.map(|(b, from)| (b as f64 / 1e9, from)))
    }

    /// Both directions' settings in force, as the `[channel.to_slave]` and
    /// `[channel.to_master]` tables of a scenario.
    pub fn config_toml(&self) -> String {
        #[derive(Serialize)]
        struct Both<'a> {
            to_slave: &'a ChannelConfig,
            to_master: &'a ChannelConfig,
        }
        #[derive(Serialize)]
        struct Doc<'a> {
            channel: Both<'a>,
        }
        toml::to_string(&Doc {
            channel: Both {
                to_slave: self.to_slave.config(),
                to_master: self.to_master.config(),
            },
        })
        .unwrap_or_default()
    }
}
