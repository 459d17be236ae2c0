//! Typed scenarios: TOML files with `--set KEY=VALUE` overrides.
//!
//! Unknown keys and bad values are errors that name the dotted key and what was expected.
//! Defaults live in the `Default` impls of the embedded types (one place each).

use crate::channel::schedule::ScheduleEntry;
use crate::channel::ChannelConfig;
use crate::control::ControllerConfig;
use crate::robot::RobotConfig;
use crate::safe::SafeConfig;
use crate::world::{Operator, Wall};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The paper's free-motion run (Figs 1–4), the default of every command: both arms at
/// rest, q_m(0) = [45° 60°], q_s(0) = [0° 0°], 0.5 s delay each way; everything else is
/// the typed defaults (ACGT with the paper's gains). `deploy/scenarios/paper-free.toml`
/// ships the same run with comments (a test holds them equal).
pub const DEFAULT_SCENARIO: &str = r#"description = "Paper Figs 1-4: free motion, 0.5 s delay each way, ACGT"
duration_s = 10.0
dt_s = 0.001
seed = 1

[master]
q0_deg = [45.0, 60.0]

[slave]
q0_deg = [0.0, 0.0]

[channel.to_slave]
delay_ms = 500.0

[channel.to_master]
delay_ms = 500.0
"#;

/// Everything wrong with a scenario, said so a user can fix it.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not TOML at all.
    #[error("scenario is not valid TOML: {0}")]
    Syntax(String),
    /// A `--set` argument without `=`.
    #[error("--set {arg:?}: expected KEY=VALUE (dotted key, value parsed as TOML)")]
    SetSyntax {
        /// The argument as given.
        arg: String,
    },
    /// A `--set` through something that is not a table.
    #[error("--set {key}: `{prefix}` is a value, not a table")]
    SetPath {
        /// The full key.
        key: String,
        /// The part of it that is not a table.
        prefix: String,
    },
    /// A key or value the schema rejects.
    #[error("scenario key `{key}`: {message}")]
    Key {
        /// Dotted key path.
        key: String,
        /// What was expected.
        message: String,
    },
}

/// Joint `i` of a per-joint scenario value (an empty list: 0 for every joint).
pub fn joint(v: &[f64], i: usize) -> f64 {
    v.get(i).copied().unwrap_or(0.0)
}

/// One arm's starting state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MasterConfig {
    /// Initial joint angles, degrees, one per joint (empty: all 0).
    pub q0_deg: Vec<f64>,
    /// Initial joint speeds, degrees/s, one per joint (empty: all 0).
    pub dq0_deg_s: Vec<f64>,
    /// The human hand on the master.
    pub operator: Operator,
}

/// The slave arm's starting state and environment.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlaveConfig {
    /// Initial joint angles, degrees, one per joint (empty: all 0).
    pub q0_deg: Vec<f64>,
    /// Initial joint speeds, degrees/s, one per joint (empty: all 0).
    pub dq0_deg_s: Vec<f64>,
    /// The wall the slave may touch.
    pub wall: Wall,
}

/// Both directions of the network.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Channels {
    /// Master → slave.
    pub to_slave: ChannelConfig,
    /// Slave → master.
    pub to_master: ChannelConfig,
    /// Changes during the run, applied at exact ticks ([`crate::channel::schedule`]).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub schedule: Vec<ScheduleEntry>,
}

/// What a controller uses before the first remote sample arrives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeforeFirstSample {
    /// e = ė = 0: the arm only damps its own motion (logged `tr`, `qr`, `dqr` are NaN).
    Hold,
    /// The remote's configured initial state, stamped t = 0, known from the shared
    /// scenario (a start-up handshake). The default: every shipped scenario uses it.
    #[default]
    InitialState,
}

/// A complete experiment description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name (defaults to the file stem).
    #[serde(default)]
    pub name: String,
    /// What the scenario reproduces.
    #[serde(default)]
    pub description: String,
    /// Length of the run, s.
    pub duration_s: f64,
    /// Control period, s (1 kHz: 0.001).
    pub dt_s: f64,
    /// Seed of every random draw.
    pub seed: u64,
    /// RK4 substeps per control step.
    #[serde(default = "one")]
    pub substeps: u32,
    /// What the controller does before the first remote sample.
    #[serde(default)]
    pub before_first_sample: BeforeFirstSample,
    /// The true arm (both sides use the same one): the paper's two-link arm or a URDF
    /// ([`crate::arm`]).
    #[serde(default)]
    pub robot: RobotConfig,
    /// Controller and gains.
    #[serde(default)]
    pub controller: ControllerConfig,
    /// Master side.
    #[serde(default)]
    pub master: MasterConfig,
    /// Slave side.
    #[serde(default)]
    pub slave: SlaveConfig,
    /// The network.
    #[serde(default)]
    pub channel: Channels,
    /// The safe behaviour when remote samples grow old ([`crate::safe`]).
    #[serde(default)]
    pub safe: SafeConfig,
    /// Directory the scenario came from (for relative paths such as delay traces).
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
}

fn one() -> u32 {
    1
}

impl Scenario {
    /// Loads `path` (or the embedded default when `None`) and applies `--set` overrides.
    pub fn load(path: Option<&Path>, sets: &[String]) -> Result<Self, ScenarioError> {
        match path {
            None => Self::from_toml(DEFAULT_SCENARIO, sets, "paper-free", None),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|source| ScenarioError::Io {
                    path: p.to_path_buf(),
                    source,
                })?;
                let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("scenario");
                Self::from_toml(&text, sets, stem, p.parent().map(Path::to_path_buf))
            }
        }
    }

    /// Parses TOML text, applies overrides, deserialises and validates.
    pub fn from_toml(
        text: &str,
        sets: &[String],
        default_name: &str,
        base_dir: Option<PathBuf>,
    ) -> Result<Self, ScenarioError> {
        let mut doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ScenarioError::Syntax(e.to_string()))?;
        for arg in sets {
            for a in expand_set_arg(arg) {
                apply_set(&mut doc, &a)?;
            }
        }
        let value = toml::Value::Table(doc);
        let mut scn: Scenario = serde_path_to_error::deserialize(value).map_err(|e| {
            let key = e.path().to_string();
            // toml appends "in `key`" on a line of its own; the key is already named.
            let mut message = e.into_inner().to_string();
            if let Some(i) = message.find("\nin `") {
                message.truncate(i);
            }
            ScenarioError::Key {
                key,
                message: message.trim().to_string(),
            }
        })?;
        if scn.name.is_empty() {
            scn.name = default_name.to_string();
        }
        // A URDF path is relative to the scenario file; kept absolute from here on, so the
        // resolved scenario (what the processes are given) names the same file.
        if let (Some(dir), Some(p)) = (&base_dir, &scn.robot.urdf) {
            if p.is_relative() {
                let joined = dir.join(p);
                scn.robot.urdf = Some(std::path::absolute(&joined).unwrap_or(joined));
            }
        }
        scn.base_dir = base_dir;
        scn.validate()?;
        Ok(scn)
    }

    /// Number of control steps.
    pub fn steps(&self) -> u64 {
        (self.duration_s / self.dt_s).round() as u64
    }

    /// Control period in integer nanoseconds.
    pub fn dt_ns(&self) -> u64 {
        (self.dt_s * 1e9).round() as u64
    }

    /// Checks ranges the types cannot express.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let bad = |key: &str, message: String| {
            Err(ScenarioError::Key {
                key: key.into(),
                message,
            })
        };
        if !(self.dt_s.is_finite() && self.dt_s >= 1e-6 && self.dt_s <= 0.1) {
            return bad(
                "dt_s",
                format!("expected a period in [1e-6, 0.1] s, got {}", self.dt_s),
            );
        }
        let ns = self.dt_s * 1e9;
        if (ns - ns.round()).abs() > 1e-6 {
            return bad(
                "dt_s",
                format!("expected a whole number of nanoseconds, got {}", self.dt_s),
            );
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return bad(
                "duration_s",
                format!("expected a positive duration, got {}", self.duration_s),
            );
        }
        if self.steps() > 100_000_000 {
            return bad("duration_s", "more than 1e8 control steps".into());
        }
        if self.substeps == 0 || self.substeps > 1000 {
            return bad(
                "substeps",
                format!("expected 1..=1000, got {}", self.substeps),
            );
        }
        let arm = self.arm()?;
        let (joints, params) = (arm.joints(), arm.params());
        if let Err((key, message)) = self.controller.validate(joints, params) {
            return bad(key, message);
        }
        for (dir, ch) in [
            ("to_slave", &self.channel.to_slave),
            ("to_master", &self.channel.to_master),
        ] {
            if let Err(e) = ch.validate() {
                let field = match &e {
                    crate::channel::ChannelError::Invalid { field, .. } => *field,
                    _ => "delay_trace",
                };
                return bad(&format!("channel.{dir}.{field}"), e.to_string());
            }
        }
        if let Err((key, message)) = crate::channel::schedule::build(
            &self.channel.schedule,
            &self.channel.to_slave,
            &self.channel.to_master,
            self.dt_s,
            self.duration_s,
        ) {
            return bad(&key, message);
        }
        if let Err((key, message)) = self.safe.validate() {
            return bad(key, message);
        }
        for (key, arr) in [
            ("master.q0_deg", &self.master.q0_deg),
            ("master.dq0_deg_s", &self.master.dq0_deg_s),
            ("slave.q0_deg", &self.slave.q0_deg),
            ("slave.dq0_deg_s", &self.slave.dq0_deg_s),
        ] {
            if !(arr.is_empty() || arr.len() == joints) {
                return bad(
                    key,
                    format!(
                        "expected {joints} numbers (one per joint), got {}",
                        arr.len()
                    ),
                );
            }
            if arr.iter().any(|v| !v.is_finite()) {
                return bad(key, format!("expected finite numbers, got {arr:?}"));
            }
        }
        if let Err((key, message)) = self.slave.wall.validate() {
            return bad(key, message);
        }
        if let Err((key, message)) = self.master.operator.validate() {
            return bad(key, message);
        }
        Ok(())
    }

    /// The scenario as TOML (what was actually run, after overrides).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

const DIRECTIONS: [&str; 2] = ["to_slave", "to_master"];

/// Rewrites one `KEY=VALUE` into scenario overrides, expanding two conveniences:
/// `channel.X` without a direction (`channel.delay_ms`, `channel.jitter.ms`, ...) sets `X`
/// in both directions, and `channel.loss_p=P` means Bernoulli loss P in both.
/// `channel.schedule...` is left alone. Every command that takes `--set` expands them.
pub fn expand_set(key: &str, value: &str) -> Vec<String> {
    if let Some(rest) = key.strip_prefix("channel.") {
        let directed = DIRECTIONS.iter().chain(&["schedule"]).any(|d| {
            rest == *d || rest.starts_with(&format!("{d}.")) || rest.starts_with(&format!("{d}["))
        });
        if !directed {
            if rest == "loss_p" {
                return DIRECTIONS
                    .iter()
                    .flat_map(|d| {
                        [
                            format!("channel.{d}.loss.kind=bernoulli"),
                            format!("channel.{d}.loss.p={value}"),
                        ]
                    })
                    .collect();
            }
            return DIRECTIONS
                .iter()
                .map(|d| format!("channel.{d}.{rest}={value}"))
                .collect();
        }
    }
    vec![format!("{key}={value}")]
}

/// [`expand_set`] for a raw `KEY=VALUE` (a malformed one passes through, so
/// [`apply_set`] reports it in its own words).
pub fn expand_set_arg(arg: &str) -> Vec<String> {
    match arg.split_once('=') {
        Some((k, v)) => expand_set(k.trim(), v.trim()),
        None => vec![arg.to_string()],
    }
}

/// Applies one `KEY=VALUE` override to a TOML table. The value is parsed as TOML; a bare
/// word that is not valid TOML (`ac`, `filtered`) is taken as a string. A part of the key
/// may index an array of tables: `channel.schedule[0].outage_s=2`.
pub fn apply_set(doc: &mut toml::Table, arg: &str) -> Result<(), ScenarioError> {
    let Some((key, raw)) = arg.split_once('=') else {
        return Err(ScenarioError::SetSyntax {
            arg: arg.to_string(),
        });
    };
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(ScenarioError::SetSyntax {
            arg: arg.to_string(),
        });
    }
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or(toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    let mut table = doc;
    for (i, part) in parts[..parts.len() - 1].iter().enumerate() {
        let path_err = || ScenarioError::SetPath {
            key: key.to_string(),
            prefix: parts[..=i].join("."),
        };
        let (name, index) = match part.split_once('[') {
            Some((name, rest)) => {
                let index = rest
                    .strip_suffix(']')
                    .and_then(|n| n.parse::<usize>().ok())
                    .ok_or_else(|| ScenarioError::SetSyntax {
                        arg: arg.to_string(),
                    })?;
                (name, Some(index))
            }
            None => (*part, None),
        };
        let entry = match index {
            None => table
                .entry(name.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new())),
            Some(n) => {
                let len = match table.get(name) {
                    Some(toml::Value::Array(a)) => a.len(),
                    _ => 0,
                };
                match table.get_mut(name) {
                    Some(toml::Value::Array(a)) if n < len => &mut a[n],
                    _ => {
                        return Err(ScenarioError::Key {
                            key: parts[..=i].join("."),
                            message: format!("no such entry: `{name}` has {len} (indices from 0)"),
                        })
                    }
                }
            }
        };
        table = match entry {
            toml::Value::Table(t) => t,
            _ => return Err(path_err()),
        };
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_scenario_loads() {
        let s = Scenario::load(None, &[]).expect("default");
        assert_eq!(s.master.q0_deg, [45.0, 60.0]);
        assert_eq!(s.steps(), 10_000);
    }

    #[test]
    fn set_overrides_and_bare_words() {
        let s = Scenario::load(
            None,
            &[
                "controller.kind=ac".into(),
                "channel.to_slave.delay_ms=250".into(),
            ],
        )
        .expect("overrides");
        assert_eq!(s.controller.kind, crate::control::ControllerKind::Ac);
        assert_eq!(s.channel.to_slave.delay_ms, 250.0);
        let s = Scenario::load(None, &["controller.kind=\"cac\"".into()]).expect("quoted");
        assert_eq!(s.controller.kind, crate::control::ControllerKind::Cac);
    }

    #[test]
    fn unknown_keys_and_bad_values_name_the_key() {
        let err = Scenario::load(None, &["controller.gain=3".into()]).expect_err("unknown");
        let msg = err.to_string();
        assert!(msg.contains("controller") && msg.contains("gain"), "{msg}");
        let err = Scenario::load(None, &["controller.kind=fuzzy".into()]).expect_err("variant");
        let msg = err.to_string();
        assert!(
            msg.contains("controller.kind") && msg.contains("acgt"),
            "{msg}"
        );
        let err = Scenario::load(None, &["dt_s=-1".into()]).expect_err("range");
        assert!(err.to_string().contains("dt_s"));
        let err = Scenario::load(None, &["channel.to_master.jitter.kind=gaussian".into()])
            .expect_err("jitter kind");
        assert!(
            err.to_string().contains("channel.to_master.jitter.kind"),
            "{err}"
        );
        let err = Scenario::load(None, &["seed".into()]).expect_err("no =");
        assert!(matches!(err, ScenarioError::SetSyntax { .. }));
        let err = Scenario::load(None, &["seed.x=1".into()]).expect_err("through a value");
        assert!(matches!(err, ScenarioError::SetPath { .. }), "{err}");
        let err = Scenario::load(None, &["controller.acgt.rho_nm=0".into()]).expect_err("rho");
        assert!(err.to_string().contains("controller.acgt.rho_nm"), "{err}");
        let err = Scenario::load(None, &["controller.k=nan".into()]).expect_err("nan");
        assert!(err.to_string().contains("controller.k"), "{err}");
    }

    #[test]
    fn the_default_is_the_shipped_paper_free_run() {
        let p =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios/paper-free.toml");
        let shipped = Scenario::load(Some(&p), &[]).expect("paper-free.toml");
        let default = Scenario::load(None, &[]).expect("default");
        assert_eq!(default.name, shipped.name);
        assert_eq!(default.to_toml(), shipped.to_toml());
    }

    #[test]
    fn shipped_scenarios_load() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios");
        for f in [
            "paper-free",
            "paper-contact",
            "paper-contact-delay",
            "space-link",
            "outage",
            "outage-contact",
            "contact-twice",
        ] {
            let p = dir.join(format!("{f}.toml"));
            let s = Scenario::load(Some(&p), &[]).unwrap_or_else(|e| panic!("{f}: {e}"));
            assert_eq!(s.name, f);
        }
    }

    /// Every leaf key of a TOML table, dotted, with its value (arrays are leaves).
    fn leaves(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(inner) => leaves(&key, inner, out),
                other => out.push((key, other.clone())),
            }
        }
    }

    fn same(a: &toml::Value, b: &toml::Value) -> bool {
        let num = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
        match (a, b) {
            (toml::Value::Array(x), toml::Value::Array(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q))
            }
            _ => match (num(a), num(b)) {
                (Some(x), Some(y)) => x == y,
                _ => a == b,
            },
        }
    }

    #[test]
    fn shipped_scenarios_repeat_no_default() {
        // The code's defaults of the controller, robot, start-up and safe rule are the
        // single source: a shipped scenario that repeats one is a second copy that drifts.
        let defaults: toml::Table = toml::from_str(
            &Scenario::from_toml("duration_s = 1.0\ndt_s = 0.001\nseed = 0", &[], "d", None)
                .expect("defaults")
                .to_toml(),
        )
        .expect("defaults as TOML");
        let mut want = Vec::new();
        leaves("", &defaults, &mut want);
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios");
        let mut repeats = Vec::new();
        for entry in std::fs::read_dir(&dir).expect("scenarios") {
            let p = entry.expect("entry").path();
            if p.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            let t: toml::Table =
                toml::from_str(&std::fs::read_to_string(&p).expect("read")).expect("TOML");
            let mut got = Vec::new();
            leaves("", &t, &mut got);
            for (k, v) in got {
                // The task itself (arms, wall, hand, network) is stated in full; the
                // controller, the robot, the start-up and the safe rule come from the code.
                let shared = [
                    "controller.",
                    "robot.",
                    "safe.",
                    "before_first_sample",
                    "substeps",
                ];
                if !shared.iter().any(|p| k.starts_with(p)) {
                    continue;
                }
                if let Some((_, d)) = want.iter().find(|(dk, _)| *dk == k) {
                    if same(&v, d) {
                        repeats.push(format!("{}: `{k} = {v}`", p.display()));
                    }
                }
            }
        }
        assert!(
            repeats.is_empty(),
            "these repeat the default, drop them:\n{}",
            repeats.join("\n")
        );
    }

    #[test]
    fn channel_keys_without_a_direction_set_both() {
        let s = Scenario::load(
            None,
            &[
                "channel.delay_ms=800".into(),
                "channel.loss_p=0.1".into(),
                "channel.jitter.kind=uniform".into(),
            ],
        )
        .expect("shorthand");
        for c in [&s.channel.to_slave, &s.channel.to_master] {
            assert_eq!(c.delay_ms, 800.0);
            assert_eq!(c.loss.kind, crate::channel::LossKind::Bernoulli);
            assert_eq!(c.loss.p, 0.1);
            assert_eq!(c.jitter.kind, crate::channel::JitterKind::Uniform);
        }
        let s = Scenario::load(None, &["channel.to_slave.delay_ms=5".into()]).expect("one");
        assert_eq!(
            (s.channel.to_slave.delay_ms, s.channel.to_master.delay_ms),
            (5.0, 500.0)
        );
    }

    #[test]
    fn a_set_may_index_a_schedule_entry() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios/outage.toml");
        let s =
            Scenario::load(Some(&p), &["channel.schedule[1].outage_s=4".into()]).expect("indexed");
        assert_eq!(s.channel.schedule[1].outage_s, Some(4.0));
        let e = Scenario::load(Some(&p), &["channel.schedule[5].outage_s=4".into()])
            .expect_err("no such entry");
        assert!(e.to_string().contains("channel.schedule[5]"), "{e}");
        let e = Scenario::load(Some(&p), &["channel.schedule[0].set.delay_ms=-3".into()])
            .expect_err("bad value");
        assert!(
            e.to_string().contains("channel.schedule[0].set.delay_ms"),
            "{e}"
        );
    }
}
