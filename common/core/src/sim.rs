//! The per-tick step of one side, and the in-process run of both sides and both channel
//! directions. The processes call exactly these functions, so a distributed lockstep run
//! and an in-process run produce the same bytes.
//!
//! One control step k (t_k = k·dt) goes, for the whole system:
//! 1. each side publishes its sample (seq k, t_k, q_k, q̇_k) into its outgoing channel;
//! 2. each channel delivers everything due at t_k; a side keeps the newest by sequence;
//! 3. each side measures τ_ext, runs its controller on the newest remote sample, logs the
//!    row and integrates its plant to t_{k+1}.
//!
//! With zero delay a sample is used in the same step it is sent. Before the first remote
//! sample the controller follows [`BeforeFirstSample`] (default: e = ė = 0).

use crate::channel::schedule::Applied;
use crate::channel::{ChannelStats, Delivery, Network, NetworkError};
use crate::controller::{Controller, SideController, StepInput};
use crate::log::Log;
use crate::metrics::{Columns, Metrics, MetricsAcc};
use crate::model::{RobotModel, TwoLink};
use crate::msg::{Layout, Port, StateSample};
use crate::plant::{integrate, ArmState};
use crate::safe::{SafeAction, SafeRule, SafeStats};
use crate::scenario::{BeforeFirstSample, Scenario, ScenarioError};
use crate::who::Role;
use crate::world::Surroundings;
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// What happened to a received sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reception {
    /// Newer than anything before: now the remote sample.
    Accepted,
    /// Older or equal sequence number than the current one: dropped.
    Stale,
    /// Non-finite q, q̇ or t: dropped.
    NonFinite,
    /// Sequence number and time disagree ([`crate::admit`]): dropped.
    Inconsistent,
    /// Stamped ahead of the receiver's clock ([`crate::admit`]): dropped.
    FromTheFuture,
    /// Its port values are of another controller's layout than the run's: dropped.
    WrongLayout,
}

/// Counters of what a side received.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RxStats {
    /// Samples that became the current remote sample.
    pub accepted: u64,
    /// Samples dropped because a newer one was already held.
    pub stale: u64,
    /// Samples dropped for non-finite values.
    pub non_finite: u64,
    /// Messages that failed to decode (filled in by the process shells).
    pub undecodable: u64,
    /// Samples whose sequence number and time disagree by more than half a step.
    pub inconsistent: u64,
    /// Samples stamped more than `admit::FUTURE_TOLERANCE_S` ahead of the receiver's clock.
    pub from_the_future: u64,
    /// Realtime processes: valid samples replaced in the receive slot by a newer one before
    /// the control loop's next tick took it (newest wins; 0 in `teleop sim` and lockstep).
    #[serde(default)]
    pub superseded: u64,
    /// Realtime emulator: valid samples that arrived after the run's end, when the channel
    /// had closed (never delivered; 0 elsewhere).
    #[serde(default)]
    pub after_end: u64,
    /// Samples whose port values are of another controller's layout than the run's (a
    /// wave where a state was expected, …).
    #[serde(default)]
    pub wrong_layout: u64,
}

impl RxStats {
    /// Counts one reception.
    pub fn count(&mut self, r: Reception) {
        match r {
            Reception::Accepted => self.accepted += 1,
            Reception::Stale => self.stale += 1,
            Reception::NonFinite => self.non_finite += 1,
            Reception::Inconsistent => self.inconsistent += 1,
            Reception::FromTheFuture => self.from_the_future += 1,
            Reception::WrongLayout => self.wrong_layout += 1,
        }
    }
}

impl Reception {
    /// The receive rule, as a pure function: what happens to sample `s` arriving at
    /// `now_s` (s since the epoch) at a receiver with step `dt_s` whose newest accepted
    /// sequence number is `newest`. [`Side::receive_at`] and the realtime receive path of
    /// the processes (which judges in the network callback) both call it.
    /// A sample whose port is not of `layout` (the run's) is [`Reception::WrongLayout`].
    pub fn judge(
        s: &StateSample,
        layout: Layout,
        dt_s: f64,
        now_s: f64,
        newest: Option<u64>,
    ) -> Self {
        if s.port.layout() != layout {
            return Self::WrongLayout;
        }
        if !s.is_finite() {
            return Self::NonFinite;
        }
        match crate::admit::check_sample(s, dt_s, now_s) {
            Ok(()) => {}
            Err(crate::admit::Implausible::Inconsistent) => return Self::Inconsistent,
            Err(crate::admit::Implausible::FromTheFuture) => return Self::FromTheFuture,
        }
        // A start-up prior (InitialState) is stamped seq 0 like the first real sample and
        // is not a real sample: the real sample 0 replaces it.
        if newest.is_some_and(|n| s.seq <= n) {
            return Self::Stale;
        }
        Self::Accepted
    }
}

/// Errors while running.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Bad scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Bad channel configuration.
    #[error(transparent)]
    Network(#[from] NetworkError),
    /// Writing the run directory failed.
    #[error("writing {path}")]
    Io {
        /// File or directory.
        path: std::path::PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

/// One side: its plant, controller, surroundings and log.
#[derive(Debug, Clone)]
pub struct Side {
    /// Master or slave.
    pub role: Role,
    model: TwoLink,
    x: ArmState<2>,
    ctrl: SideController,
    /// θ̂0: what the log shows as θ̂ for controllers without an estimate.
    theta0: Vector3<f64>,
    /// The run's sample layout ([`crate::control::ControllerKind::layout`]).
    layout: Layout,
    /// What this side's next sample carries besides its state (computed by the last step).
    port_out: Port,
    world: Surroundings,
    remote: Option<StateSample>,
    /// Sequence number of the newest real sample accepted; kept when the remote sample is
    /// forgotten, so only a newer one can take its place.
    newest_seq: Option<u64>,
    ddq_prev: Option<Vector2<f64>>,
    k: u64,
    dt: f64,
    substeps: u32,
    /// Time of the first non-finite state, if the plant diverged.
    pub diverged_at: Option<f64>,
    /// Reception counters.
    pub rx: RxStats,
    /// The safe behaviour ([`crate::safe`]).
    safe: SafeRule,
    /// One row per step.
    pub log: Log,
}

fn deg2(v: [f64; 2]) -> Vector2<f64> {
    Vector2::new(v[0].to_radians(), v[1].to_radians())
}

impl Side {
    /// Builds `role`'s side of `scn`.
    pub fn new(scn: &Scenario, role: Role) -> Self {
        let model = TwoLink::new(scn.robot.clone());
        let (q0, dq0, world) = match role {
            Role::Master => (
                scn.master.q0_deg,
                scn.master.dq0_deg_s,
                Surroundings::Hand(scn.master.operator.clone()),
            ),
            Role::Slave => (
                scn.slave.q0_deg,
                scn.slave.dq0_deg_s,
                Surroundings::Wall(scn.slave.wall.clone()),
            ),
        };
        let th = scn.controller.theta0;
        let theta0 = Vector3::new(th[0], th[1], th[2]);
        let c = &scn.controller;
        let ctrl = SideController::new(scn, role, theta0);
        let layout = c.kind.layout();
        let remote = match scn.before_first_sample {
            BeforeFirstSample::Hold => None,
            BeforeFirstSample::InitialState => {
                let (q, dq) = match role {
                    Role::Master => (scn.slave.q0_deg, scn.slave.dq0_deg_s),
                    Role::Slave => (scn.master.q0_deg, scn.master.dq0_deg_s),
                };
                let (q, dq) = (deg2(q), deg2(dq));
                Some(StateSample {
                    seq: 0,
                    t_s: 0.0,
                    q: [q[0], q[1]],
                    dq: [dq[0], dq[1]],
                    port: layout.zero(),
                })
            }
        };
        Self {
            role,
            x: ArmState {
                q: deg2(q0),
                dq: deg2(dq0),
            },
            model,
            ctrl,
            theta0,
            layout,
            port_out: layout.zero(),
            world,
            remote,
            newest_seq: None,
            ddq_prev: None,
            k: 0,
            dt: scn.dt_s,
            substeps: scn.substeps,
            diverged_at: None,
            rx: RxStats::default(),
            safe: SafeRule::new(&scn.safe),
            // Room for one streamed chunk; a log kept whole grows as it goes.
            log: Log::standard((scn.steps() as usize).min(CHUNK_ROWS as usize)),
        }
    }

    /// Steps taken so far.
    pub fn step_index(&self) -> u64 {
        self.k
    }

    /// Time of the next step, s.
    pub fn time(&self) -> f64 {
        self.k as f64 * self.dt
    }

    /// This side's current state as a sample for the peer.
    pub fn sample(&self) -> StateSample {
        StateSample {
            seq: self.k,
            t_s: self.time(),
            q: [self.x.q[0], self.x.q[1]],
            dq: [self.x.dq[0], self.x.dq[1]],
            port: self.port_out,
        }
    }

    /// The run's sample layout.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Energy this side's passivity controller dissipated so far, J (0 without one).
    pub fn pc_dissipated_j(&self) -> f64 {
        self.ctrl.dissipated_j()
    }

    /// Offers a sample delivered at this side's own step time ([`Side::time`]): what
    /// `teleop sim` and lockstep do.
    pub fn receive(&mut self, s: &StateSample) -> Reception {
        self.receive_at(s, self.time())
    }

    /// Offers a received remote sample that arrived at `now_s` (s since the epoch); keeps
    /// it when it is finite, plausible ([`crate::admit::check_sample`]) and newer than
    /// every sample accepted before. Nothing rejected changes the newest-sample mark. In
    /// the safe behaviour an accepted sample is used only if it is fresh enough to end it
    /// ([`SafeRule::fresh`]); its sequence number raises the mark either way.
    pub fn receive_at(&mut self, s: &StateSample, now_s: f64) -> Reception {
        let r = Reception::judge(s, self.layout, self.dt, now_s, self.newest_seq);
        self.rx.count(r);
        if r == Reception::Accepted {
            self.newest_seq = Some(s.seq);
            if self.safe.fresh(now_s, s.t_s) {
                self.remote = Some(*s);
            }
        }
        r
    }

    /// The incoming channel's bound (the largest age a fresh sample can have, s) from
    /// `t_s` on; see [`crate::safe`]. The channel's driver calls it at the start and at
    /// every change, before delivering that tick's samples.
    pub fn incoming_bound(&mut self, t_s: f64, bound_s: f64) {
        self.safe.set_bound(t_s, bound_s);
    }

    /// The safe behaviour's counts so far.
    pub fn safe(&self) -> SafeStats {
        self.safe.stats()
    }

    /// In the safe behaviour now.
    pub fn in_safe(&self) -> bool {
        self.safe.in_safe()
    }

    /// The newest remote sample, if any.
    pub fn remote(&self) -> Option<&StateSample> {
        self.remote.as_ref()
    }

    /// Runs one control step: the safe rule, measure, control, log, integrate.
    pub fn step(&mut self) {
        let t = self.time();
        if self.safe.check(t, self.remote.map(|r| r.t_s)) == SafeAction::Enter {
            // e = ė = 0 from here until a fresh sample: the arm only damps itself.
            self.remote = None;
        }
        let (q, dq) = (self.x.q, self.x.dq);
        let model = &self.model;
        let world = &self.world;
        let (force, tau_ext) = world.force_torque(model, t, &q, &dq);
        let out = self.ctrl.step(
            model,
            &StepInput {
                t,
                q,
                dq,
                tau_ext,
                ddq_prev: self.ddq_prev,
                remote: self.remote.as_ref(),
            },
        );
        if let Some(p) = out.port {
            self.port_out = p;
        }
        let (tau, th) = (out.tau, out.theta_hat.unwrap_or(self.theta0));
        let ddq = model.forward_dynamics(&q, &dq, &(tau + tau_ext));
        let p = model.end_effector(&q);
        let (tr, qr, dqr) = match &self.remote {
            Some(r) => (r.t_s, r.q, r.dq),
            None => (f64::NAN, [f64::NAN; 2], [f64::NAN; 2]),
        };
        self.log.push(&[
            t,
            q[0],
            q[1],
            dq[0],
            dq[1],
            ddq[0],
            ddq[1],
            tau[0],
            tau[1],
            tau_ext[0],
            tau_ext[1],
            tr,
            qr[0],
            qr[1],
            dqr[0],
            dqr[1],
            th[0],
            th[1],
            th[2],
            p.x,
            p.y,
            force.x,
            force.y,
            self.pc_dissipated_j(),
        ]);
        let ext = |t: f64, q: &Vector2<f64>, dq: &Vector2<f64>| world.torque(model, t, q, dq);
        let next = integrate(model, &self.x, t, self.dt, self.substeps, &tau, &ext);
        if self.diverged_at.is_none()
            && !(next.q.iter().chain(next.dq.iter()).all(|v| v.is_finite()))
        {
            self.diverged_at = Some(t);
        }
        self.x = next;
        self.ddq_prev = Some(ddq);
        self.k += 1;
    }

    /// The true parameters of this side's arm.
    pub fn theta(&self) -> [f64; 3] {
        let t = self.model.theta();
        [t[0], t[1], t[2]]
    }
}

/// Statistics of a run, written to `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Controller kind.
    pub controller: crate::control::ControllerKind,
    /// Regressor variant; `None` (null) for a controller that identifies nothing.
    pub regressor: Option<crate::control::RegressorKind>,
    /// Seed.
    pub seed: u64,
    /// Control steps run.
    pub steps: u64,
    /// True θ.
    pub theta: [f64; 3],
    /// Metrics from the logs.
    pub metrics: Metrics,
    /// Master → slave channel statistics.
    pub channel_to_slave: ChannelStats,
    /// Slave → master channel statistics.
    pub channel_to_master: ChannelStats,
    /// What the master received.
    pub master_rx: RxStats,
    /// What the slave received.
    pub slave_rx: RxStats,
    /// First time a plant state was not finite, per side.
    pub diverged_at_s: Option<f64>,
    /// Whether the run went to its planned end and every row counts: `false` when it was
    /// interrupted, a process was lost or stopped it, or a side ended in the safe
    /// behaviour. The metrics then cover only the valid part (`metrics_until_s`).
    #[serde(default = "complete_default")]
    pub complete: bool,
    /// Why the run is incomplete (`null` when complete).
    #[serde(default)]
    pub why_incomplete: Option<String>,
    /// The metrics are computed over the rows with t < this, s (both logs' rows).
    #[serde(default)]
    pub metrics_until_s: f64,
    /// The master's safe behaviour ([`crate::safe`]).
    #[serde(default)]
    pub master_safe: SafeStats,
    /// The slave's safe behaviour.
    #[serde(default)]
    pub slave_safe: SafeStats,
    /// Every change of the channel applied during the run (schedule and live), in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub channel_changes: Vec<Applied>,
}

fn complete_default() -> bool {
    true
}

/// What a summary is made of, however the run was made (in process or by three).
#[derive(Debug, Clone)]
pub struct RunFacts {
    /// Control steps run (the slave's).
    pub steps: u64,
    /// Metrics over the valid rows.
    pub metrics: Metrics,
    /// How many rows of both logs the metrics cover.
    pub metrics_rows: u64,
    /// Master → slave channel statistics.
    pub channel_to_slave: ChannelStats,
    /// Slave → master channel statistics.
    pub channel_to_master: ChannelStats,
    /// What the master received.
    pub master_rx: RxStats,
    /// What the slave received.
    pub slave_rx: RxStats,
    /// First non-finite state of master and slave.
    pub diverged_at_s: [Option<f64>; 2],
    /// Why the run is incomplete, if it is.
    pub why_incomplete: Option<String>,
    /// The safe behaviour of master and slave.
    pub safe: [SafeStats; 2],
    /// The changes of the channel applied during the run.
    pub channel_changes: Vec<Applied>,
}

impl Summary {
    /// The one place a summary is made: `teleop sim` and the distributed run's
    /// `combine` both call it.
    pub fn new(scn: &Scenario, f: RunFacts) -> Self {
        let theta = Side::new(scn, Role::Slave).theta();
        Self {
            scenario: scn.name.clone(),
            controller: scn.controller.kind,
            regressor: scn
                .controller
                .kind
                .identifies()
                .then_some(scn.controller.regressor),
            seed: scn.seed,
            steps: f.steps,
            theta,
            metrics: f.metrics,
            channel_to_slave: f.channel_to_slave,
            channel_to_master: f.channel_to_master,
            master_rx: f.master_rx,
            slave_rx: f.slave_rx,
            diverged_at_s: match f.diverged_at_s {
                [Some(a), Some(b)] => Some(a.min(b)),
                [a, b] => a.or(b),
            },
            complete: f.why_incomplete.is_none(),
            why_incomplete: f.why_incomplete,
            metrics_until_s: f.metrics_rows as f64 * scn.dt_s,
            master_safe: f.safe[0],
            slave_safe: f.safe[1],
            channel_changes: f.channel_changes,
        }
    }
}

/// Why a run whose side `role` ended in the safe behaviour (entered at `since_s`) is
/// incomplete: one wording for `teleop sim` and the distributed runs.
pub fn ended_in_safe(role: Role, since_s: f64) -> String {
    let (name, peer) = match role {
        Role::Master => ("master", "slave"),
        Role::Slave => ("slave", "master"),
    };
    format!(
        "the {name} ended in the safe behaviour (no fresh sample from the {peer} since t = {since_s:.3} s)"
    )
}

/// A finished in-process run.
#[derive(Debug)]
pub struct RunOutput {
    /// Master side (with its log).
    pub master: Side,
    /// Slave side (with its log).
    pub slave: Side,
    /// Summary for `summary.json`.
    pub summary: Summary,
}

/// One step of the whole system in time order, as the in-process run makes it: apply the
/// changes due at t_k, publish both samples at t_k, deliver what is due at t_k. The driver
/// then hands the sides [`Network::bound_updates`] before their deliveries. (A lockstep
/// run drives the same channel out of this order, provably to the same result:
/// [`crate::lookahead`].)
pub fn exchange(
    now_ns: u64,
    net: &mut Network,
    master: &StateSample,
    slave: &StateSample,
    to_slave: &mut Vec<Delivery<StateSample>>,
    to_master: &mut Vec<Delivery<StateSample>>,
) {
    net.apply_due(now_ns);
    net.to_slave.push(now_ns, master.seq, *master);
    net.to_master.push(now_ns, slave.seq, *slave);
    net.to_slave.poll(now_ns, to_slave);
    net.to_master.poll(now_ns, to_master);
}

/// Runs the whole scenario in this process and keeps both logs in memory.
pub fn run(scn: &Scenario) -> Result<RunOutput, SimError> {
    run_with(scn, true, |_, _| Ok(()))
}

/// Runs the scenario, calling `chunk(master_rows, slave_rows)` (row-major, the rows since
/// the last call) every [`CHUNK_ROWS`] steps and at the end. With `keep_logs` false the
/// logs are emptied after each chunk, so memory does not grow with the run's length. An
/// error from `chunk` ends the run with it.
pub fn run_with<F>(scn: &Scenario, keep_logs: bool, mut chunk: F) -> Result<RunOutput, SimError>
where
    F: FnMut(&[f64], &[f64]) -> Result<(), SimError>,
{
    let mut net = Network::new(scn)?;
    let mut master = Side::new(scn, Role::Master);
    let mut slave = Side::new(scn, Role::Slave);
    let mut acc = MetricsAcc::new(
        slave.theta(),
        Columns::standard(),
        Columns::standard(),
        crate::metrics::MetricsSpec::of(scn),
    );
    let dt_ns = scn.dt_ns();
    let (mut to_s, mut to_m) = (Vec::new(), Vec::new());
    let mut sent = 0usize;
    let mut flush = |master: &mut Side, slave: &mut Side, sent: &mut usize| {
        chunk(master.log.values_from(*sent), slave.log.values_from(*sent))?;
        if keep_logs {
            *sent = master.log.rows();
        } else {
            master.log.clear();
            slave.log.clear();
        }
        Ok::<(), SimError>(())
    };
    // The metrics as they stood when each side last entered the safe behaviour: a run
    // that ends in it counts only the rows before (as the distributed runs do).
    let mut at_entry: [Option<(f64, MetricsAcc)>; 2] = [None, None];
    for k in 0..scn.steps() {
        to_s.clear();
        to_m.clear();
        let now_ns = k * dt_ns;
        exchange(
            now_ns,
            &mut net,
            &master.sample(),
            &slave.sample(),
            &mut to_s,
            &mut to_m,
        );
        let t = master.time();
        let [for_slave, for_master] = net.bound_updates(now_ns);
        if let Some((b, _)) = for_slave {
            slave.incoming_bound(t, b);
        }
        if let Some((b, _)) = for_master {
            master.incoming_bound(t, b);
        }
        for d in &to_s {
            slave.receive(&d.payload);
        }
        for d in &to_m {
            master.receive(&d.payload);
        }
        // Only a step enters the safe behaviour (a sample received ends it).
        let before = [master.in_safe(), slave.in_safe()];
        master.step();
        slave.step();
        for (i, side) in [&master, &slave].into_iter().enumerate() {
            if side.in_safe() && !before[i] {
                at_entry[i] = Some((t, acc.clone()));
            }
        }
        if let (Some(m), Some(s)) = (master.log.last_row(), slave.log.last_row()) {
            acc.push(m, s);
        }
        if (k + 1) % CHUNK_ROWS == 0 {
            flush(&mut master, &mut slave, &mut sent)?;
        }
    }
    flush(&mut master, &mut slave, &mut sent)?;
    let mut why: Vec<String> = Vec::new();
    let mut cut: Option<(f64, MetricsAcc)> = None;
    for (i, side) in [&master, &slave].into_iter().enumerate() {
        if let (true, Some((since, snap))) = (side.in_safe(), at_entry[i].take()) {
            why.push(ended_in_safe(side.role, since));
            if cut.as_ref().is_none_or(|(c, _)| since < *c) {
                cut = Some((since, snap));
            }
        }
    }
    let acc = cut.map_or(acc, |(_, snap)| snap);
    let summary = Summary::new(
        scn,
        RunFacts {
            steps: slave.step_index(),
            metrics: acc.finish(),
            metrics_rows: acc.rows(),
            channel_to_slave: net.to_slave.stats(),
            channel_to_master: net.to_master.stats(),
            master_rx: master.rx,
            slave_rx: slave.rx,
            diverged_at_s: [master.diverged_at, slave.diverged_at],
            why_incomplete: (!why.is_empty()).then(|| why.join("; ")),
            safe: [master.safe(), slave.safe()],
            channel_changes: net.applied().to_vec(),
        },
    );
    Ok(RunOutput {
        master,
        slave,
        summary,
    })
}

/// Rows per streamed chunk in [`run_with`].
pub const CHUNK_ROWS: u64 = 500;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::who::Direction;

    fn sample(seq: u64, t_s: f64, q: f64) -> StateSample {
        StateSample::state(seq, t_s, [q; 2], [0.0; 2])
    }

    fn slave() -> Side {
        let scn = Scenario::load(None, &[]).expect("the embedded scenario");
        Side::new(&scn, Role::Slave)
    }

    #[test]
    fn a_forged_future_sample_neither_steers_nor_locks_out() {
        let mut side = slave();
        assert_eq!(
            side.receive_at(&sample(2000, 2.0, 0.3), 2.5),
            Reception::Accepted
        );
        // seq = current + 10000 with a plausible time, then a consistent one 10 s ahead.
        assert_eq!(
            side.receive_at(&sample(12_000, 2.0, 1.0), 2.5),
            Reception::Inconsistent
        );
        assert_eq!(
            side.receive_at(&sample(12_000, 12.0, 1.0), 2.5),
            Reception::FromTheFuture
        );
        assert_eq!(side.remote().map(|r| r.q[0]), Some(0.3));
        // The real stream goes on.
        assert_eq!(
            side.receive_at(&sample(2001, 2.001, 0.31), 2.501),
            Reception::Accepted
        );
        assert_eq!(side.rx.accepted, 2);
        assert_eq!((side.rx.inconsistent, side.rx.from_the_future), (1, 1));
    }

    #[test]
    fn the_newest_sample_mark_survives_the_safe_behaviour() {
        let scn = Scenario::load(None, &["safe.margin_ms=100".into()]).expect("scenario");
        let mut side = Side::new(&scn, Role::Slave);
        side.incoming_bound(0.0, 0.5);
        assert_eq!(side.receive(&sample(0, 0.0, 0.1)), Reception::Accepted);
        for _ in 0..700 {
            side.step();
        }
        // Older than 0.5 + 0.1 s since t = 0.601 s: dropped.
        assert!(side.in_safe() && side.remote().is_none());
        assert_eq!(side.safe().entries, 1);
        assert_eq!(side.safe().first_at_s, Some(0.601));
        assert_eq!(side.receive_at(&sample(0, 0.0, 0.2), 0.7), Reception::Stale);
        // Newer but older than the exit limit (0.5 + 0.05 s): not used, mark raised.
        assert_eq!(
            side.receive_at(&sample(100, 0.1, 0.2), 0.7),
            Reception::Accepted
        );
        assert!(side.in_safe() && side.remote().is_none());
        assert_eq!(side.safe().too_old_to_resume, 1);
        assert_eq!(
            side.receive_at(&sample(90, 0.09, 0.2), 0.7),
            Reception::Stale
        );
        // Fresh: back to normal.
        assert_eq!(
            side.receive_at(&sample(650, 0.65, 0.3), 0.7),
            Reception::Accepted
        );
        assert!(!side.in_safe());
        assert_eq!(side.remote().map(|r| r.q[0]), Some(0.3));
        assert_eq!(side.safe().last_resume_at_s, Some(0.7));
    }

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// With a schedule, no sample is delivered earlier than the network's bound said
        /// when it was sent (the conservative lookahead's guarantee).
        #[test]
        fn scheduled_changes_never_deliver_before_the_bound(
            d0 in 0.0..50.0f64,
            ms in 0.0..20.0f64,
            kind in 0..4usize,
            changes in proptest::collection::vec((0u64..300, 0.0..60.0f64, 0.0..20.0f64, 0..4usize), 0..4),
        ) {
            let kinds = ["none", "uniform", "normal", "pareto"];
            let mut text = format!(
                "duration_s = 0.4\ndt_s = 0.001\nseed = 3\n[channel.to_slave]\ndelay_ms = {d0}\njitter = {{ kind = \"{}\", ms = {ms}, correlation = 0.5 }}\norder = \"reorder\"\n[channel.to_master]\ndelay_ms = {d0}\n",
                kinds[kind]
            );
            for (tick, d, m, k) in &changes {
                text.push_str(&format!(
                    "[[channel.schedule]]\nat_s = {}\ndirection = \"both\"\nset = {{ delay_ms = {d}, \"jitter.ms\" = {m}, \"jitter.kind\" = \"{}\" }}\n",
                    *tick as f64 / 1000.0,
                    kinds[*k]
                ));
            }
            let scn = Scenario::from_toml(&text, &[], "bound", None).expect("scenario");
            let mut net = Network::new(&scn).expect("network");
            let (mut to_s, mut to_m) = (Vec::new(), Vec::new());
            let mut bound = std::collections::HashMap::new();
            for k in 0..scn.steps() {
                let now = k * scn.dt_ns();
                bound.insert(k, Direction::BOTH.map(|d| net.earliest_delivery_ns(d, now)));
                let smp = sample(k, k as f64 * scn.dt_s, 0.0);
                exchange(now, &mut net, &smp, &smp, &mut to_s, &mut to_m);
                for d in to_s.drain(..) {
                    prop_assert!(d.deliver_ns >= bound[&d.seq][0], "to slave seq {}", d.seq);
                }
                for d in to_m.drain(..) {
                    prop_assert!(d.deliver_ns >= bound[&d.seq][1], "to master seq {}", d.seq);
                }
            }
        }
    }

    #[test]
    fn the_start_up_prior_is_replaced_by_the_real_sample_zero() {
        let mut side = slave();
        // paper-free: before_first_sample = initial_state, a prior stamped seq 0.
        assert!(side.remote().is_some());
        assert_eq!(side.receive(&sample(0, 0.0, 0.5)), Reception::Accepted);
        assert_eq!(side.remote().map(|r| r.q[0]), Some(0.5));
        assert_eq!(side.receive(&sample(0, 0.0, 0.6)), Reception::Stale);
    }
}
