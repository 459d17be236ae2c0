//! The Foxglove topics of a run, from its log rows: one conversion for the live view
//! (`teleop view`, rows from the sides' `log/<role>` keys) and for recordings
//! (`teleop export` from the CSV logs, `teleop up --record` from the live rows), so a file
//! and a live session show the same topics with the same schemas.
//!
//! Topics (docs/live-view.md, "Topics", lists the fields):
//!
//! | topic | schema | when |
//! |---|---|---|
//! | `/scene` | `foxglove.SceneUpdate` | both arms, the wall, the end-effector paths; every [`SCENE_EVERY`] steps |
//! | `/master/joints`, `/slave/joints` | `teleop.Joints` (JSON) | every logged step |
//! | `/master/remote`, `/slave/remote` | `teleop.Remote` | every logged step |
//! | `/master/torque`, `/slave/torque` | `teleop.Torque` | every logged step |
//! | `/master/estimate`, `/slave/estimate` | `teleop.Estimate` | every logged step |
//! | `/master/effector`, `/slave/effector` | `teleop.Effector` | every logged step |
//! | `/sync` | `teleop.Sync` | every step both arms logged |
//! | `/link/to_slave`, `/link/to_master` | `teleop.Arrival` | each fresh sample a side took |
//! | `/channel/stats` | `teleop.ChannelStatus` | the emulator's counters |
//! | `/events` | `foxglove.Log` | safe behaviour entered / left, channel changes |

pub mod render;

use anyhow::{Context as _, Result};
use foxglove::messages::{
    line_primitive, log, Color, CubePrimitive, LinePrimitive, Log, Point3, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use foxglove::{Channel, ChannelBuilder, Context, PartialMetadata, RawChannel, Schema};
use serde_json::{json, Value};
use std::collections::VecDeque;
use std::sync::Arc;
use teleop_common::arm::Arm;
use teleop_common::channel::schedule::Applied;
use teleop_common::log::Columns;
use teleop_common::metrics::{MetricsSpec, ParamNorm};
use teleop_common::msg::MAX_JOINTS;
use teleop_common::scenario::Scenario;
use teleop_common::who::Role;
use teleop_common::world::Wall;
use teleop_shell::report::ChannelStatus;
mod scene;
pub use scene::FRAME;
use scene::{
    at_point, line_strip, plane_slab, stamp, v3, JOINT_SIZE, LINK_THICKNESS, MASTER,
    PATH_THICKNESS, SLAVE, WALL, WALL_DEPTH,
};

/// The scene is sent every this many steps (100 Hz at the paper's 1 kHz).
pub const SCENE_EVERY: u64 = 10;

/// End-effector path: one point every this many steps, at most [`PATH_POINTS`] of them.
const PATH_EVERY: u64 = 20;
const PATH_POINTS: usize = 2000;

/// Rows of one side the pairing with the other side's keeps waiting (10 s at 1 kHz).
const PAIR_WAIT: usize = 10_000;

/// The JSON schema of each custom topic.
/// The JSON schema of each custom topic for an arm of `cols`: the joint arrays have one
/// element per joint, `theta` one per parameter; an arm in space adds `z` and `fz`.
fn schema(name: &str, cols: Columns) -> Value {
    let num = json!({"type": "number"});
    let array = |n: usize| json!({"type": "array", "items": {"type": ["number", "null"]}, "minItems": n, "maxItems": n});
    let pair = array(cols.n);
    let triple = array(cols.p);
    let effector = if cols.planar {
        json!({"t": num, "x": num, "y": num, "fx": num, "fy": num, "force_n": num})
    } else {
        json!({"t": num, "x": num, "y": num, "z": num, "fx": num, "fy": num, "fz": num, "force_n": num})
    };
    let (title, props) = match name {
        "teleop.Joints" => (
            "Joint state of one arm (rad, rad/s, rad/s²; q_deg in degrees)",
            json!({"t": num, "k": {"type": "integer"}, "q": pair, "dq": pair, "ddq": pair, "q_deg": pair}),
        ),
        "teleop.Remote" => (
            "The remote sample the side uses (null: none, before the first or in the safe behaviour)",
            json!({"t": num, "tr": {"type": ["number", "null"]}, "age_ms": {"type": ["number", "null"]}, "q": pair, "dq": pair, "safe": {"type": "boolean"}}),
        ),
        "teleop.Torque" => (
            "Control torque and external (hand or wall) torque, N·m; e_pc: the energy this side's passivity controller has dissipated so far, J (0 but for TDPA)",
            json!({"t": num, "tau": pair, "tau_ext": pair, "e_pc": {"type": ["number", "null"]}}),
        ),
        "teleop.Estimate" => (
            "Parameter estimate θ̂ against the true θ; error = max|θ̂−θ| / min θ (the paper's arm), ‖θ̂−θ‖₂ / ‖θ‖₂ (an arm from URDF: base parameters)",
            json!({"t": num, "theta_hat": triple, "theta": triple, "error": {"type": ["number", "null"]}}),
        ),
        "teleop.Effector" => (
            "End effector position (m) and the external force on it (N)",
            effector,
        ),
        "teleop.Sync" => (
            "Synchronisation error q_m − q_s at the same step, degrees",
            json!({"t": num, "error_deg": num, "joint_deg": pair}),
        ),
        "teleop.Arrival" => (
            "A fresh remote sample the receiving side took: its delay and the samples skipped since the previous one",
            json!({"t": num, "seq": {"type": "integer"}, "delay_ms": num, "skipped": {"type": "integer"}}),
        ),
        "teleop.ChannelStatus" => (
            "The emulator's channel counters so far (channel.json's fields)",
            json!({"t": num, "end": {"type": "boolean"}, "to_slave": {"type": "object"}, "to_master": {"type": "object"}, "changes": {"type": "integer"}}),
        ),
        _ => ("", json!({})),
    };
    json!({"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title, "type": "object", "properties": props})
}

fn json_channel(
    ctx: &Arc<Context>,
    topic: &str,
    schema_name: &str,
    cols: Columns,
) -> Result<Arc<RawChannel>> {
    let s = serde_json::to_vec(&schema(schema_name, cols))?;
    ChannelBuilder::new(topic)
        .context(ctx)
        .message_encoding("json")
        .schema(Schema::new(schema_name, "jsonschema", s))
        .build_raw()
        .with_context(|| format!("declaring the topic {topic}"))
}

/// JSON of a float; NaN and infinities are null (JSON has neither).
fn f(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// `len` values of `r` from `at`, as a JSON array.
fn arr(r: &[f64], at: usize, len: usize) -> Value {
    Value::Array(r[at..at + len].iter().map(|&v| f(v)).collect())
}

/// The joint angles of a row, inline (at most [`MAX_JOINTS`]).
type JointAngles = [f64; MAX_JOINTS];

/// One side's topics and what its rows imply (the fresh samples, the safe behaviour).
#[derive(Debug)]
struct SideTopics {
    role: Role,
    joints: Arc<RawChannel>,
    remote: Arc<RawChannel>,
    torque: Arc<RawChannel>,
    estimate: Arc<RawChannel>,
    effector: Arc<RawChannel>,
    /// The arrivals at this side: `/link/to_<this side>`.
    arrivals: Arc<RawChannel>,
    theta: Vec<f64>,
    /// `tr` of the previous row (NaN: none).
    last_tr: f64,
    /// Whether this side has had a remote sample.
    had_remote: bool,
    /// Rows (k, q) waiting for the other side's row of the same step.
    waiting: VecDeque<(u64, JointAngles)>,
    /// End-effector points (step, point); the scene of step k shows the last
    /// [`PATH_POINTS`] up to k, whatever order the two sides' rows came in.
    path: VecDeque<(u64, Point3)>,
}

/// Messages written per topic so far.
pub type Counts = std::collections::BTreeMap<String, u64>;

/// Converts a run's rows and channel statuses into Foxglove messages on `ctx`'s channels,
/// so whatever sinks the context has (a WebSocket server, an MCAP writer) get them.
#[derive(Debug)]
pub struct Feed {
    epoch_unix_ns: u64,
    dt_s: f64,
    arm: Arm,
    cols: Columns,
    norm: ParamNorm,
    wall: Wall,
    /// Where the plane is drawn (an arm from URDF): the slave's starting tip on the plane.
    plane_at: Option<[f64; 3]>,
    sides: [SideTopics; 2],
    sync: Arc<RawChannel>,
    scene: Channel<SceneUpdate>,
    events: Channel<Log>,
    status: Arc<RawChannel>,
    changes_seen: usize,
    counts: Counts,
    last_scene_k: Option<u64>,
    /// Keep the last scene at or before this step (`None`: the last one).
    keep_until: Option<u64>,
    kept: Option<(f64, SceneUpdate)>,
}

impl Feed {
    /// The topics of a run of `scn` that started at `epoch_unix_ns` (message times are
    /// `epoch + t`).
    pub fn new(ctx: &Arc<Context>, scn: &Scenario, epoch_unix_ns: u64) -> Result<Self> {
        let arm = scn.arm()?;
        let cols = arm.log_layout(scn.has_model_columns());
        let theta = arm.theta();
        let wall = scn.slave.wall.clone();
        let plane_at = match (wall.point_m, wall.normal) {
            (Some(p), Some(n)) => {
                let q0: Vec<f64> = if scn.slave.q0_deg.is_empty() {
                    vec![0.0; cols.n]
                } else {
                    scn.slave.q0_deg.iter().map(|d| d.to_radians()).collect()
                };
                let tip = arm.points(&q0).and_then(|p| p.last().copied()).unwrap_or(p);
                let d: f64 = (0..3).map(|i| (tip[i] - p[i]) * n[i]).sum();
                Some([tip[0] - d * n[0], tip[1] - d * n[1], tip[2] - d * n[2]])
            }
            _ => None,
        };
        let side = |role: Role| -> Result<SideTopics> {
            let n = role.as_str();
            let th = theta.clone();
            Ok(SideTopics {
                role,
                joints: json_channel(ctx, &format!("/{n}/joints"), "teleop.Joints", cols)?,
                remote: json_channel(ctx, &format!("/{n}/remote"), "teleop.Remote", cols)?,
                torque: json_channel(ctx, &format!("/{n}/torque"), "teleop.Torque", cols)?,
                estimate: json_channel(ctx, &format!("/{n}/estimate"), "teleop.Estimate", cols)?,
                effector: json_channel(ctx, &format!("/{n}/effector"), "teleop.Effector", cols)?,
                arrivals: json_channel(ctx, &format!("/link/to_{n}"), "teleop.Arrival", cols)?,
                theta: th,
                last_tr: f64::NAN,
                had_remote: false,
                waiting: VecDeque::new(),
                path: VecDeque::new(),
            })
        };
        Ok(Self {
            epoch_unix_ns,
            dt_s: scn.dt_s,
            arm,
            cols,
            norm: MetricsSpec::of(scn).param_norm,
            wall,
            plane_at,
            sides: [side(Role::Master)?, side(Role::Slave)?],
            sync: json_channel(ctx, "/sync", "teleop.Sync", cols)?,
            scene: ChannelBuilder::new("/scene").context(ctx).build(),
            events: ChannelBuilder::new("/events").context(ctx).build(),
            status: json_channel(ctx, "/channel/stats", "teleop.ChannelStatus", cols)?,
            changes_seen: 0,
            counts: Counts::new(),
            last_scene_k: None,
            keep_until: Some(0),
            kept: None,
        })
    }

    /// Keep a copy of the last `/scene` message at or before step `k` (`None`: the last
    /// of the run) for [`Feed::kept_scene`]; by default none is kept.
    pub fn keep_scene_until(&mut self, k: Option<u64>) {
        self.keep_until = k;
        self.kept = None;
    }

    /// The scene kept ([`Feed::keep_scene_until`]) and its time, s.
    pub fn kept_scene(&self) -> Option<&(f64, SceneUpdate)> {
        self.kept.as_ref()
    }

    /// The run's epoch (for a feed made before it was known): messages from now on are
    /// stamped `epoch + t`.
    pub fn set_epoch(&mut self, epoch_unix_ns: u64) {
        self.epoch_unix_ns = epoch_unix_ns;
    }

    /// Messages written per topic so far.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    fn time(&self, t_s: f64) -> u64 {
        self.epoch_unix_ns
            .saturating_add((t_s.max(0.0) * 1e9).round() as u64)
    }

    fn put(counts: &mut Counts, ch: &RawChannel, log_time: u64, v: &Value) {
        if let Ok(b) = serde_json::to_vec(v) {
            ch.log_with_meta(&b, PartialMetadata::with_log_time(log_time));
            *counts.entry(ch.topic().to_string()).or_default() += 1;
        }
    }

    fn event(&mut self, t_s: f64, level: log::Level, name: &str, message: String) {
        let at = self.time(t_s);
        let m = Log {
            timestamp: Some(stamp(at)),
            level: level as i32,
            message,
            name: name.to_string(),
            file: String::new(),
            line: 0,
        };
        self.events
            .log_with_meta(&m, PartialMetadata::with_log_time(at));
        *self.counts.entry("/events".into()).or_default() += 1;
    }

    /// The layout of the rows [`Feed::row`] takes: the arm's log columns.
    pub fn columns(&self) -> Columns {
        self.cols
    }

    /// One log row of `role` (the arm's log columns, in order), in step order; a row of
    /// another width is ignored.
    pub fn row(&mut self, role: Role, r: &[f64]) {
        let cols = self.cols;
        let n = cols.n;
        if r.len() != cols.width() || !r[Columns::T].is_finite() {
            return;
        }
        let i = role.index();
        let t = r[Columns::T];
        let at = self.time(t);
        let k = (t / self.dt_s).round() as u64;
        let s = &mut self.sides[i];
        let c = &mut self.counts;
        Self::put(
            c,
            &s.joints,
            at,
            &json!({"t": t, "k": k, "q": arr(r, cols.q(), n), "dq": arr(r, cols.dq(), n), "ddq": arr(r, cols.ddq(), n),
                "q_deg": Value::Array(r[cols.q()..cols.q() + n].iter().map(|v| f(v.to_degrees())).collect())}),
        );
        let tr = r[cols.tr()];
        let safe = s.had_remote && !tr.is_finite();
        Self::put(
            c,
            &s.remote,
            at,
            &json!({"t": t, "tr": f(tr), "age_ms": f((t - tr) * 1e3), "q": arr(r, cols.qr(), n), "dq": arr(r, cols.dqr(), n), "safe": safe}),
        );
        Self::put(
            c,
            &s.torque,
            at,
            &json!({"t": t, "tau": arr(r, cols.tau(), n), "tau_ext": arr(r, cols.tau_ext(), n), "e_pc": f(r[cols.e_pc()])}),
        );
        let th = &r[cols.theta()..cols.theta() + cols.p];
        let err = self.norm.error(th.iter().copied(), &s.theta);
        Self::put(
            c,
            &s.estimate,
            at,
            &json!({"t": t, "theta_hat": arr(th, 0, cols.p), "theta": s.theta, "error": f(err)}),
        );
        let (x, fo) = (cols.x(), cols.f());
        let effector = if cols.planar {
            let (fx, fy) = (r[fo], r[fo + 1]);
            json!({"t": t, "x": f(r[x]), "y": f(r[x + 1]), "fx": f(fx), "fy": f(fy), "force_n": f(fx.hypot(fy))})
        } else {
            let (fx, fy, fz) = (r[fo], r[fo + 1], r[fo + 2]);
            let force = (fx * fx + fy * fy + fz * fz).sqrt();
            json!({"t": t, "x": f(r[x]), "y": f(r[x + 1]), "z": f(r[x + 2]), "fx": f(fx), "fy": f(fy), "fz": f(fz), "force_n": f(force)})
        };
        Self::put(c, &s.effector, at, &effector);
        // A fresh sample: `tr` rose.
        let mut event = None;
        // (NaN `last_tr`: none yet, so any sample is fresh.)
        if tr.is_finite() && (s.last_tr.is_nan() || tr > s.last_tr) {
            let skipped = if s.last_tr.is_finite() {
                ((tr - s.last_tr) / self.dt_s).round() as i64 - 1
            } else {
                0
            };
            Self::put(
                c,
                &s.arrivals,
                at,
                &json!({"t": t, "seq": (tr / self.dt_s).round() as u64, "delay_ms": (t - tr) * 1e3, "skipped": skipped.max(0)}),
            );
            if s.had_remote && !s.last_tr.is_finite() {
                event = Some((
                    log::Level::Info,
                    format!(
                        "{} left the safe behaviour at t = {t:.3} s (a fresh sample {:.1} ms old)",
                        role.as_str(),
                        (t - tr) * 1e3
                    ),
                ));
            }
            s.had_remote = true;
        } else if s.had_remote && !tr.is_finite() && s.last_tr.is_finite() {
            event = Some((
                log::Level::Warning,
                format!(
                    "{} entered the safe behaviour at t = {t:.3} s (no fresh sample since t = {:.3} s)",
                    role.as_str(),
                    s.last_tr
                ),
            ));
        }
        s.last_tr = tr;
        let mut q: JointAngles = [0.0; MAX_JOINTS];
        q[..n].copy_from_slice(&r[cols.q()..cols.q() + n]);
        let tip = Point3 {
            x: r[x],
            y: r[x + 1],
            z: if cols.planar { 0.0 } else { r[x + 2] },
        };
        if k.is_multiple_of(PATH_EVERY) && [tip.x, tip.y, tip.z].iter().all(|v| v.is_finite()) {
            s.path.push_back((k, tip));
            // Room for the points a side can be ahead of the other by.
            if s.path.len() > PATH_POINTS + PAIR_WAIT / PATH_EVERY as usize {
                s.path.pop_front();
            }
        }
        s.waiting.push_back((k, q));
        if s.waiting.len() > PAIR_WAIT {
            s.waiting.pop_front();
        }
        if let Some((level, msg)) = event {
            self.event(t, level, role.as_str(), msg);
        }
        self.pair();
    }

    /// Emits `/sync` and `/scene` for every step both sides have logged.
    fn pair(&mut self) {
        loop {
            let (Some(&(km, m)), Some(&(ks, s))) =
                (self.sides[0].waiting.front(), self.sides[1].waiting.front())
            else {
                return;
            };
            if km < ks {
                self.sides[0].waiting.pop_front();
                continue;
            }
            if ks < km {
                self.sides[1].waiting.pop_front();
                continue;
            }
            self.sides[0].waiting.pop_front();
            self.sides[1].waiting.pop_front();
            let t = km as f64 * self.dt_s;
            let at = self.time(t);
            let n = self.cols.n;
            let d: Vec<f64> = (0..n).map(|j| (m[j] - s[j]).to_degrees()).collect();
            // The ∞-norm, NaN if any joint is NaN.
            let e = d.iter().fold(0.0_f64, |a, v| {
                if a.is_nan() || v.is_nan() {
                    f64::NAN
                } else {
                    a.max(v.abs())
                }
            });
            Self::put(
                &mut self.counts,
                &self.sync,
                at,
                &json!({"t": t, "error_deg": f(e), "joint_deg": arr(&d, 0, n)}),
            );
            if km.is_multiple_of(SCENE_EVERY) && self.last_scene_k.is_none_or(|p| km > p) {
                self.last_scene_k = Some(km);
                let u = self.scene_at(km, at, &m[..n], &s[..n]);
                self.scene
                    .log_with_meta(&u, PartialMetadata::with_log_time(at));
                if self.keep_until.is_none_or(|until| km <= until) {
                    self.kept = Some((t, u));
                }
                *self.counts.entry("/scene".into()).or_default() += 1;
            }
        }
    }

    /// The scene of step `k` (log time `at`) with the master at `qm` and the slave at `qs`.
    pub fn scene_at(&self, k: u64, at: u64, qm: &[f64], qs: &[f64]) -> SceneUpdate {
        let stamp = stamp(at);
        let mut entities = Vec::new();
        for (i, q) in [qm, qs].into_iter().enumerate() {
            let color = if i == 0 { MASTER } else { SLAVE };
            let name = self.sides[i].role.as_str();
            let pts: Vec<Point3> = self
                .arm
                .points(q)
                .unwrap_or_default()
                .into_iter()
                .map(|[x, y, z]| Point3 { x, y, z })
                .collect();
            if !pts.is_empty()
                && pts
                    .iter()
                    .all(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
            {
                entities.push(SceneEntity {
                    timestamp: Some(stamp),
                    frame_id: FRAME.into(),
                    id: format!("{name}_arm"),
                    frame_locked: true,
                    lines: vec![line_strip(pts.clone(), LINK_THICKNESS, color)],
                    spheres: pts
                        .iter()
                        .map(|p| SpherePrimitive {
                            pose: Some(at_point(p)),
                            size: Some(v3(JOINT_SIZE, JOINT_SIZE, JOINT_SIZE)),
                            color: Some(color),
                        })
                        .collect(),
                    ..Default::default()
                });
            }
            let upto = self.sides[i].path.partition_point(|(pk, _)| *pk <= k);
            let path: Vec<Point3> = self.sides[i]
                .path
                .range(upto.saturating_sub(PATH_POINTS)..upto)
                .map(|(_, p)| *p)
                .collect();
            if path.len() >= 2 {
                entities.push(SceneEntity {
                    timestamp: Some(stamp),
                    frame_id: FRAME.into(),
                    id: format!("{name}_path"),
                    frame_locked: true,
                    lines: vec![line_strip(path, PATH_THICKNESS, Color { a: 0.6, ..color })],
                    ..Default::default()
                });
            }
        }
        let w = &self.wall;
        if let (true, Some(c), Some(n)) = (w.enabled, self.plane_at, w.normal) {
            entities.push(SceneEntity {
                timestamp: Some(stamp),
                frame_id: FRAME.into(),
                id: "wall".into(),
                frame_locked: true,
                cubes: vec![plane_slab(c, n)],
                ..Default::default()
            });
        } else if w.enabled && w.point_m.is_none() && w.x_max_m > w.x_min_m {
            // The wall's material is above y_m (the arm pushes in +y).
            entities.push(SceneEntity {
                timestamp: Some(stamp),
                frame_id: FRAME.into(),
                id: "wall".into(),
                frame_locked: true,
                cubes: vec![CubePrimitive {
                    pose: Some(at_point(&Point3 {
                        x: 0.5 * (w.x_min_m + w.x_max_m),
                        y: w.y_m + 0.5 * WALL_DEPTH,
                        z: 0.0,
                    })),
                    size: Some(v3(w.x_max_m - w.x_min_m, WALL_DEPTH, WALL_DEPTH)),
                    color: Some(WALL),
                }],
                ..Default::default()
            });
        }
        SceneUpdate {
            deletions: vec![],
            entities,
        }
    }

    /// A status of the emulator's channel: `/channel/stats`, and an `/events` entry for
    /// each change applied since the previous status.
    pub fn status(&mut self, s: &ChannelStatus) {
        let at = self.time(s.t_s);
        let v = json!({"t": s.t_s, "end": s.end, "to_slave": s.to_slave, "to_master": s.to_master, "changes": s.changes.len()});
        Self::put(&mut self.counts, &self.status, at, &v);
        for a in s.changes.iter().skip(self.changes_seen) {
            self.change(a);
        }
        self.changes_seen = self.changes_seen.max(s.changes.len());
    }

    /// A channel change as an `/events` entry at its own time.
    fn change(&mut self, a: &Applied) {
        let mut what: Vec<String> = a.set.iter().map(|(k, v)| format!("{k}={v}")).collect();
        if let Some(o) = a.outage_s {
            what.push(format!("outage {o} s"));
        }
        self.event(
            a.t_s,
            log::Level::Info,
            "channel",
            format!(
                "channel {:?} changed at t = {:.3} s ({}): {}",
                a.direction,
                a.t_s,
                a.source,
                what.join(", ")
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema_of(topic: &str) -> Option<&'static str> {
        let last = topic.rsplit('/').next()?;
        Some(match (topic, last) {
            ("/sync", _) => "teleop.Sync",
            ("/channel/stats", _) => "teleop.ChannelStatus",
            (_, "joints") => "teleop.Joints",
            (_, "remote") => "teleop.Remote",
            (_, "torque") => "teleop.Torque",
            (_, "estimate") => "teleop.Estimate",
            (_, "effector") => "teleop.Effector",
            (t, _) if t.starts_with("/link/") => "teleop.Arrival",
            _ => return None,
        })
    }

    #[test]
    fn an_arm_from_urdf_is_drawn_through_its_joint_frames_to_the_logged_tip() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        let toml = std::fs::read_to_string(dir.join("panda-contact.toml")).expect("toml");
        let scn = Scenario::from_toml(&toml, &["duration_s=4".into()], "panda-contact", Some(dir))
            .expect("scenario");
        let out = teleop_common::sim::run(&scn).expect("run");
        let ctx = Context::new();
        let mut feed = Feed::new(&ctx, &scn, 0).expect("feed");
        let cols = feed.columns();
        assert_eq!((cols.n, cols.p, cols.planar), (7, 39, false));
        // The scene of step 3500 (the slave on the table from 2.87 s), kept.
        feed.keep_scene_until(Some(3500));
        let rows = out.master.log.rows();
        for k in 0..rows {
            feed.row(Role::Master, out.master.log.row(k));
            feed.row(Role::Slave, out.slave.log.row(k));
        }
        // A row of another width is ignored, not misread.
        feed.row(Role::Slave, &out.slave.log.row(0)[..24]);
        assert_eq!(feed.counts()["/slave/joints"], rows as u64);
        let (t, u) = feed.kept_scene().expect("a scene").clone();
        assert_eq!(t, 3.5);
        for (id, log) in [
            ("master_arm", &out.master.log),
            ("slave_arm", &out.slave.log),
        ] {
            let e = u.entities.iter().find(|e| e.id == id).expect(id);
            let pts = &e.lines[0].points;
            assert_eq!(e.spheres.len(), pts.len());
            assert!(pts.len() >= 4, "{}", pts.len());
            let r = log.row(3500);
            let tip = pts[pts.len() - 1];
            let x = cols.x();
            for (a, b) in [(tip.x, r[x]), (tip.y, r[x + 1]), (tip.z, r[x + 2])] {
                assert!((a - b).abs() < 1e-12, "{id}: {a} against the log's {b}");
            }
        }
        // The table: a slab whose z axis is the plane's normal, its surface at z = 0.40.
        let wall = u.entities.iter().find(|e| e.id == "wall").expect("wall");
        let c = &wall.cubes[0];
        let (p, o) = (
            c.pose.as_ref().and_then(|p| p.position).expect("at"),
            c.pose.as_ref().and_then(|p| p.orientation).expect("turned"),
        );
        assert!(
            (p.z + 0.5 * scene::PLANE_DEPTH - 0.40).abs() < 1e-12,
            "{p:?}"
        );
        assert!((o.w - 1.0).abs() < 1e-12, "{o:?}");
        // The topics carry seven joints and the tip in space.
        let schema = schema("teleop.Joints", cols);
        assert_eq!(schema["properties"]["q"]["minItems"], 7);
        assert!(schema_of_effector_has_z(cols));
        assert!(!render::flat(&u));
    }

    fn schema_of_effector_has_z(cols: Columns) -> bool {
        schema("teleop.Effector", cols)["properties"]
            .get("fz")
            .is_some()
    }

    #[test]
    fn a_tilted_plane_is_drawn_with_its_normal_as_the_slab_z_axis() {
        let n = [0.0, 0.6, 0.8];
        let c = plane_slab([0.1, 0.2, 0.3], n);
        let o = c.pose.as_ref().and_then(|p| p.orientation).expect("turned");
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            o.w, o.x, o.y, o.z,
        ));
        let z = q * nalgebra::Vector3::z();
        assert!((z - nalgebra::Vector3::from(n)).norm() < 1e-12, "{z:?}");
        // Straight down: the rotation half a turn about x.
        let c = plane_slab([0.0; 3], [0.0, 0.0, -1.0]);
        let o = c.pose.as_ref().and_then(|p| p.orientation).expect("turned");
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            o.w, o.x, o.y, o.z,
        ));
        assert!((q * nalgebra::Vector3::z() + nalgebra::Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn every_path_of_the_shipped_layout_is_a_topic_and_field_the_feed_writes() {
        // One second of a run, through the feed, to see which topics it writes.
        let scn = Scenario::load(None, &["duration_s=1".into()]).expect("scenario");
        let out = teleop_common::sim::run(&scn).expect("run");
        let ctx = Context::new();
        let mut feed = Feed::new(&ctx, &scn, 0).expect("feed");
        for k in 0..out.master.log.rows() {
            feed.row(Role::Master, out.master.log.row(k));
            feed.row(Role::Slave, out.slave.log.row(k));
        }
        let topics: Vec<&String> = feed.counts().keys().collect();
        let layout: Value =
            serde_json::from_str(include_str!("../../../foxglove/teleop-layout.json"))
                .expect("layout");
        let mut checked = 0;
        for (id, cfg) in layout["configById"].as_object().expect("panels") {
            for p in cfg["paths"].as_array().into_iter().flatten() {
                let path = p["value"].as_str().expect("a path");
                let (topic, field) = path.split_once('.').expect("topic.field");
                let field = field.split(['[', '.']).next().expect("field");
                if topic != "/channel/stats" {
                    assert!(
                        topics.iter().any(|t| *t == topic),
                        "{id}: {topic} not written"
                    );
                }
                let props =
                    &schema(schema_of(topic).expect("a JSON topic"), Columns::PAPER)["properties"];
                assert!(
                    props.get(field).is_some(),
                    "{id}: {topic} has no field {field}"
                );
                checked += 1;
            }
        }
        assert!(checked >= 20, "{checked}");
        assert_eq!(
            layout["configById"]["RosOut!events"]["topicToRender"],
            "/events"
        );
        assert!(layout["configById"]["3D!scene"]["topics"]["/scene"]["visible"] == true);
        assert!(topics.iter().any(|t| *t == "/scene"));
    }
}
