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
use crate::model::{RobotModel, TwoLink};
use crate::msg::{Layout, Port, StateSample};
use crate::plant::{integrate, ArmState};
use crate::safe::{SafeAction, SafeRule, SafeStats};
use crate::scenario::{BeforeFirstSample, Scenario};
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

/// Rows per streamed chunk of [`crate::sim::run_with`] (and a side's log's room).
pub const CHUNK_ROWS: u64 = 500;

/// One side: its plant, controller, surroundings and log. The plant is `M`, the paper's
/// [`TwoLink`] unless [`Side::with_plant`] says otherwise; the controllers always get the
/// two-link model (its θ and regressor).
#[derive(Debug, Clone)]
pub struct Side<M = TwoLink> {
    /// Master or slave.
    pub role: Role,
    model: TwoLink,
    plant: M,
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
        Side::with_plant(scn, role, TwoLink::new(scn.robot.clone()))
    }
}

impl<M: RobotModel<2, 3>> Side<M> {
    /// Builds `role`'s side of `scn` with `plant` as its arm's dynamics.
    pub fn with_plant(scn: &Scenario, role: Role, plant: M) -> Self {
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
            plant,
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
        let model = &self.plant;
        let world = &self.world;
        let (force, tau_ext) = world.force_torque(model, t, &q, &dq);
        let out = self.ctrl.step(
            &self.model,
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
