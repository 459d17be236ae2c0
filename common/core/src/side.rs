//! One side of a run, stepped one control period at a time: its plant, its controller
//! ([`crate::controller`]), its surroundings (the hand or the wall), the newest remote
//! sample it holds and the safe behaviour, and its log. The processes and the in-process
//! run ([`crate::sim`]) call exactly [`Side::step`], so a distributed lockstep run and an
//! in-process run produce the same bytes.
//!
//! One step k (t_k = k·dt): the safe rule, measure τ_ext, run the controller on the newest
//! remote sample, log the row, integrate the plant to t_{k+1}. Before the first remote
//! sample the controller follows [`BeforeFirstSample`] (default: e = ė = 0).

use crate::controller::{Controller, SideController, StepInput};
use crate::log::Log;
use crate::model::{ArmDims, JVec, PVec, RobotModel, TwoLink};
use crate::msg::{Joints, Layout, Port, StateSample};
use crate::plant::{integrate_from, ArmState};
use crate::safe::{SafeAction, SafeRule, SafeStats};
use crate::scenario::{BeforeFirstSample, Scenario};
use crate::who::Role;
use crate::world::Surroundings;
use nalgebra::{DefaultAllocator, U1};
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
    /// Its port values are of another controller's layout than the run's, or it has
    /// another joint count than the receiver's arm: dropped.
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
    /// A sample of another joint count than `joints` (the receiver's arm's) is
    /// [`Reception::WrongLayout`] too.
    pub fn judge(
        s: &StateSample,
        layout: Layout,
        joints: usize,
        dt_s: f64,
        now_s: f64,
        newest: Option<u64>,
    ) -> Self {
        if s.port.layout() != layout || s.joints() != joints || !s.is_consistent() {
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

/// Rows per streamed chunk of [`crate::sim::run_with`] (and a side's log's room).
pub const CHUNK_ROWS: u64 = 500;

/// One side: its arm `M` (the plant and the model its controller uses: the paper's
/// [`TwoLink`] unless [`Side::with_model`] says otherwise), controller, surroundings and
/// log.
#[derive(Debug, Clone)]
pub struct Side<M: RobotModel = TwoLink>
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    /// Master or slave.
    pub role: Role,
    model: M,
    x: ArmState<M::N>,
    ctrl: SideController<M::N, M::P>,
    /// θ̂0: what the log shows as θ̂ for controllers without an estimate.
    theta0: PVec<M::P>,
    /// The run's sample layout ([`crate::control::ControllerKind::layout`]).
    layout: Layout,
    /// What this side's next sample carries besides its state (computed by the last step).
    port_out: Port,
    world: Surroundings,
    remote: Option<StateSample>,
    /// Sequence number of the newest real sample accepted; kept when the remote sample is
    /// forgotten, so only a newer one can take its place.
    newest_seq: Option<u64>,
    ddq_prev: Option<JVec<M::N>>,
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
    /// The row being built (its room kept between steps).
    row: Vec<f64>,
}

fn deg<N: nalgebra::Dim>(n: N, v: &[f64]) -> JVec<N>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    JVec::from_fn_generic(n, U1, |i, _| crate::scenario::joint(v, i).to_radians())
}

impl Side {
    /// Builds `role`'s side of `scn` with the paper's arm.
    pub fn new(scn: &Scenario, role: Role) -> Self {
        Side::with_model(scn, role, TwoLink::new(scn.robot.two_link()))
    }
}

impl<M: RobotModel> Side<M>
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    /// Builds `role`'s side of `scn` with `model` as its arm's dynamics (and its
    /// controller's model). The scenario's joint-indexed keys must have the model's joint
    /// count ([`Scenario::validate`]).
    pub fn with_model(scn: &Scenario, role: Role, model: M) -> Self {
        let n = model.joints();
        let (q0, dq0, world) = match role {
            Role::Master => (
                &scn.master.q0_deg,
                &scn.master.dq0_deg_s,
                Surroundings::Hand(scn.master.operator.clone()),
            ),
            Role::Slave => (
                &scn.slave.q0_deg,
                &scn.slave.dq0_deg_s,
                Surroundings::Wall(scn.slave.wall.clone()),
            ),
        };
        let theta0 = scn.controller.theta0_for(&model.theta(), scn.seed);
        let c = &scn.controller;
        let ctrl = SideController::new(scn, role, n, theta0.clone());
        let layout = c.kind.layout();
        let joints = nalgebra::Dim::value(&n);
        let remote = match scn.before_first_sample {
            BeforeFirstSample::Hold => None,
            BeforeFirstSample::InitialState => {
                let (q, dq) = match role {
                    Role::Master => (&scn.slave.q0_deg, &scn.slave.dq0_deg_s),
                    Role::Slave => (&scn.master.q0_deg, &scn.master.dq0_deg_s),
                };
                let rad = |v: &[f64]| {
                    Joints::from_fn(joints, |i| crate::scenario::joint(v, i).to_radians())
                };
                Some(StateSample {
                    seq: 0,
                    t_s: 0.0,
                    q: rad(q),
                    dq: rad(dq),
                    port: layout.zero(joints),
                })
            }
        };
        let log = Log::arm(
            crate::log::Columns {
                n: joints,
                p: theta0.len(),
                planar: model.planar(),
                model: scn.has_model_columns(),
            },
            (scn.steps() as usize).min(CHUNK_ROWS as usize),
        );
        Self {
            role,
            x: ArmState {
                q: deg(n, q0),
                dq: deg(n, dq0),
            },
            model,
            ctrl,
            theta0,
            layout,
            port_out: layout.zero(joints),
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
            row: Vec::with_capacity(log.header().len()),
            log,
        }
    }

    /// The arm's model.
    pub fn model(&self) -> &M {
        &self.model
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
            q: Joints::from_fn(self.x.q.len(), |i| self.x.q[i]),
            dq: Joints::from_fn(self.x.dq.len(), |i| self.x.dq[i]),
            port: self.port_out,
        }
    }

    /// The run's sample layout.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Energy this side's passivity controller dissipated so far, J (0 without one).
    pub fn pc_dissipated_j(&self) -> f64 {
        Controller::<M>::dissipated_j(&self.ctrl)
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
        let joints = self.x.q.len();
        let r = Reception::judge(s, self.layout, joints, self.dt, now_s, self.newest_seq);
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
        let model = &self.model;
        let world = &self.world;
        let (q, dq) = (&self.x.q, &self.x.dq);
        let (force, tau_ext) = world.force_torque(model, t, q, dq);
        let out = self.ctrl.step(
            model,
            &StepInput {
                t,
                q,
                dq,
                tau_ext: &tau_ext,
                force: &force,
                ddq_prev: self.ddq_prev.as_ref(),
                remote: self.remote.as_ref(),
            },
        );
        if let Some(p) = out.port {
            self.port_out = p;
        }
        let tau = out.tau;
        let th = out.theta_hat.as_ref().unwrap_or(&self.theta0);
        let ddq = model.forward_dynamics(q, dq, &(&tau + &tau_ext));
        let (p, _) = model.tip(q);
        let n = q.len();
        let row = &mut self.row;
        row.clear();
        row.push(t);
        for v in [q, dq, &ddq, &tau, &tau_ext] {
            row.extend_from_slice(v.as_slice());
        }
        match &self.remote {
            Some(r) => {
                row.push(r.t_s);
                row.extend_from_slice(r.q.as_slice());
                row.extend_from_slice(r.dq.as_slice());
            }
            None => row.extend(std::iter::repeat_n(f64::NAN, 1 + 2 * n)),
        }
        row.extend_from_slice(th.as_slice());
        let task = if model.planar() { 2 } else { 3 };
        row.extend_from_slice(&p.as_slice()[..task]);
        row.extend_from_slice(&force.as_slice()[..task]);
        row.push(Controller::<M>::dissipated_j(&self.ctrl));
        if let Some(m) = Controller::<M>::environment(&self.ctrl) {
            row.extend_from_slice(&[m.d_m, m.k_n_per_m, m.b_ns_per_m]);
        }
        self.log.push(row);
        let ext = |t: f64, q: &JVec<M::N>, dq: &JVec<M::N>| world.torque(model, t, q, dq);
        // The first RK4 stage is q̈ at (t, q, q̇) under τ + τ_ext: the ddq just logged.
        let next = integrate_from(model, &self.x, t, self.dt, self.substeps, &tau, &ext, &ddq);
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
    pub fn theta(&self) -> Vec<f64> {
        self.model.theta().as_slice().to_vec()
    }

    /// The arm's joint count.
    pub fn joints(&self) -> usize {
        self.x.q.len()
    }
}

/// What is left of a side when its run is over.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Master or slave.
    pub role: Role,
    /// Its log (empty when the run streamed it out).
    pub log: Log,
    /// Reception counters.
    pub rx: RxStats,
    /// Time of the first non-finite state, if the plant diverged.
    pub diverged_at: Option<f64>,
    /// The safe behaviour's counts.
    pub safe: SafeStats,
    /// The arm's true parameters.
    pub theta: Vec<f64>,
}

impl<M: RobotModel> From<Side<M>> for Finished
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    fn from(s: Side<M>) -> Self {
        Self {
            role: s.role,
            safe: s.safe(),
            theta: s.theta(),
            rx: s.rx,
            diverged_at: s.diverged_at,
            log: s.log,
        }
    }
}
