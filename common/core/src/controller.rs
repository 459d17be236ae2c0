//! A side's controller behind one trait, [`Controller`]: what it is given at a step
//! ([`StepInput`]) and what it gives back ([`StepOutput`]). Every controller implements
//! it: the position–position family (ACGT, AC, CAC, P+d, one type: [`Bilateral`]) and the
//! passivity-based ones ([`WaveMaster`], [`WaveSlave`], [`TdpaMaster`], [`TdpaSlave`]) and
//! model-mediated teleoperation ([`MmtMaster`], [`MmtSlave`]).
//!
//! [`SideController::new`] is the one registration: which type a scenario's
//! `controller.kind` makes on which side. A new controller is a type that implements
//! [`Controller`], one variant of [`SideController`] and one arm of its `new`. The enum
//! (rather than a `Box<dyn Controller>`) keeps the 1 kHz step free of an indirection.

use crate::control::{Bilateral, ControllerKind, Input};
use crate::mmt::{MmtMaster, MmtSlave};
use crate::model::{ArmDims, JVec, PVec, RobotModel};
use crate::msg::{Joints, Model, Port, Power, StateSample, Wave};
use crate::passivity::{TdpaMaster, TdpaSlave, WaveMaster, WaveOutput, WaveSlave};
use crate::scenario::Scenario;
use crate::who::Role;
use nalgebra::{DefaultAllocator, Dim, Vector3, U1};

/// What a controller is given at one step.
#[derive(Debug, Clone, Copy)]
pub struct StepInput<'a, N: Dim>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    /// Time since the run's common start, s.
    pub t: f64,
    /// Measured joint positions, rad.
    pub q: &'a JVec<N>,
    /// Measured joint velocities, rad/s.
    pub dq: &'a JVec<N>,
    /// Measured external torque (the hand's on the master, the wall's on the slave), N·m.
    pub tau_ext: &'a JVec<N>,
    /// The same force as the tip's force sensor measures it, base frame, N.
    pub force: &'a Vector3<f64>,
    /// The plant's acceleration at the start of the previous step ([`Input::ddq_prev`]).
    pub ddq_prev: Option<&'a JVec<N>>,
    /// The remote sample in use (`None`: none yet, or the safe behaviour dropped it).
    pub remote: Option<&'a StateSample>,
}

/// What a controller gives back for one step.
#[derive(Debug, Clone)]
pub struct StepOutput<N: Dim, P: Dim>
where
    DefaultAllocator: ArmDims<N, P>,
{
    /// The control torque, N·m.
    pub tau: JVec<N>,
    /// Its parameter estimate θ̂, if it identifies anything (the log shows θ̂0 otherwise).
    pub theta_hat: Option<PVec<P>>,
    /// What this side's next sample carries besides its state (`None`: nothing new).
    pub port: Option<Port>,
}

/// A side's controller: one step at a time, over the side's own model `M`.
pub trait Controller<M: RobotModel>
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    /// Computes this step's torque (and advances any internal state over the step).
    fn step(&mut self, model: &M, input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P>;

    /// Energy its passivity controller dissipated so far, J (0 without one).
    fn dissipated_j(&self) -> f64 {
        0.0
    }

    /// The environment model it holds (MMT: the slave's estimate, the master's rendered
    /// plane; `None` for the other controllers, whose logs have no model columns).
    fn environment(&self) -> Option<Model> {
        None
    }
}

/// A joint vector of `n` from a sample's values.
#[inline]
fn jvec<N: Dim>(n: N, v: &Joints) -> JVec<N>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    JVec::from_fn_generic(n, U1, |i, _| v[i])
}

/// The wave the remote sample carries, if it carries one.
#[inline]
fn incoming_wave<N: Dim>(input: &StepInput<'_, N>) -> Option<Wave>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    match input.remote.map(|r| r.port) {
        Some(Port::Wave(w)) => Some(w),
        _ => None,
    }
}

/// The force and energy the remote sample carries, if it carries them.
#[inline]
fn incoming_power<N: Dim>(input: &StepInput<'_, N>) -> Option<Power>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    match input.remote.map(|r| r.port) {
        Some(Port::Power(p)) => Some(p),
        _ => None,
    }
}

/// A passivity controller's output: its torque (as a joint vector of `n`) and its port.
#[inline]
fn port_output<N: Dim, P: Dim>(n: N, tau: &Joints, port: Port) -> StepOutput<N, P>
where
    DefaultAllocator: ArmDims<N, P>,
{
    StepOutput {
        tau: jvec(n, tau),
        theta_hat: None,
        port: Some(port),
    }
}

/// A wave controller's output: its torque and the wave to send.
#[inline]
fn wave_output<N: Dim, P: Dim>(n: N, o: WaveOutput) -> StepOutput<N, P>
where
    DefaultAllocator: ArmDims<N, P>,
{
    port_output(n, &o.tau, Port::Wave(o.out))
}

/// A TDPA end's output: its torque and the force and energy to send.
#[inline]
fn power_output<N: Dim, P: Dim>(n: N, (tau, out): (Joints, Power)) -> StepOutput<N, P>
where
    DefaultAllocator: ArmDims<N, P>,
{
    port_output(n, &tau, Port::Power(out))
}

impl<M: RobotModel> Controller<M> for Bilateral<M::N, M::P>
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    #[inline]
    fn step(&mut self, model: &M, input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P> {
        let n = model.joints();
        let remote = input.remote.map(|r| (jvec(n, &r.q), jvec(n, &r.dq)));
        let tau = Bilateral::step(
            self,
            model,
            &Input {
                t: input.t,
                q: input.q,
                dq: input.dq,
                tau_ext: input.tau_ext,
                ddq_prev: input.ddq_prev,
                remote: remote.as_ref().map(|(q, dq)| (q, dq)),
            },
        );
        StepOutput {
            tau,
            theta_hat: Some(self.theta_hat().clone()),
            port: None,
        }
    }
}

impl<M: RobotModel> Controller<M> for WaveMaster
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    #[inline]
    fn step(&mut self, model: &M, input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P> {
        let wave = incoming_wave(input);
        let o = WaveMaster::step(self, input.q.as_slice(), input.dq.as_slice(), wave.as_ref());
        wave_output(model.joints(), o)
    }
}

impl<M: RobotModel> Controller<M> for WaveSlave
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    #[inline]
    fn step(&mut self, model: &M, input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P> {
        let wave = incoming_wave(input);
        let o = WaveSlave::step(self, input.q.as_slice(), input.dq.as_slice(), wave.as_ref());
        wave_output(model.joints(), o)
    }
}

impl<M: RobotModel> Controller<M> for TdpaMaster
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    #[inline]
    fn step(&mut self, model: &M, input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P> {
        let power = incoming_power(input);
        power_output(
            model.joints(),
            TdpaMaster::step(
                self,
                input.q.as_slice(),
                input.dq.as_slice(),
                power.as_ref(),
                input.remote.map(|s| s.q.as_slice()),
            ),
        )
    }

    fn dissipated_j(&self) -> f64 {
        self.port.dissipated.iter().sum()
    }
}

impl<M: RobotModel> Controller<M> for TdpaSlave
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    #[inline]
    fn step(&mut self, model: &M, input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P> {
        let power = incoming_power(input);
        let r = match (input.remote, &power) {
            (Some(s), Some(p)) => Some((s.q.as_slice(), s.dq.as_slice(), p)),
            _ => None,
        };
        power_output(
            model.joints(),
            TdpaSlave::step(self, input.q.as_slice(), input.dq.as_slice(), r),
        )
    }

    fn dissipated_j(&self) -> f64 {
        self.port.dissipated.iter().sum()
    }
}

/// An MMT end's output: its torque and the model its sample carries.
#[inline]
fn model_output<N: Dim, P: Dim>((tau, model): (JVec<N>, Model)) -> StepOutput<N, P>
where
    DefaultAllocator: ArmDims<N, P>,
{
    StepOutput {
        tau,
        theta_hat: None,
        port: Some(Port::Model(model)),
    }
}

impl<M: RobotModel> Controller<M> for MmtMaster
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    #[inline]
    fn step(&mut self, model: &M, input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P> {
        model_output(MmtMaster::step(
            self,
            model,
            input.q,
            input.dq,
            input.remote,
        ))
    }

    fn environment(&self) -> Option<Model> {
        Some(self.rendered())
    }
}

impl<M: RobotModel> Controller<M> for MmtSlave
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    #[inline]
    fn step(&mut self, model: &M, input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P> {
        let out = MmtSlave::step(self, model, input.q, input.dq, input.force, input.remote);
        model_output(out)
    }

    fn environment(&self) -> Option<Model> {
        Some(self.estimator.model())
    }
}

/// `controller.kind = "none"`: zero torque, nothing estimated, nothing sent besides the
/// state.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoController;

impl<M: RobotModel> Controller<M> for NoController
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    #[inline]
    fn step(&mut self, model: &M, _input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P> {
        StepOutput {
            tau: JVec::zeros_generic(model.joints(), U1),
            theta_hat: None,
            port: None,
        }
    }
}

/// The controller of one side of a run: the registration of every controller type.
// One per side, stepped every tick: the size difference costs nothing, a box would cost
// an indirection per step.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum SideController<N: Dim, P: Dim>
where
    DefaultAllocator: ArmDims<N, P>,
{
    /// ACGT, AC, CAC or P+d.
    Bilateral(Bilateral<N, P>),
    /// Wave variables, the master's end.
    WaveMaster(WaveMaster),
    /// Wave variables, the slave's end.
    WaveSlave(WaveSlave),
    /// TDPA, the master's end.
    TdpaMaster(TdpaMaster),
    /// TDPA, the slave's end.
    TdpaSlave(TdpaSlave),
    /// Model-mediated teleoperation, the master's end.
    MmtMaster(MmtMaster),
    /// Model-mediated teleoperation, the slave's end.
    MmtSlave(MmtSlave),
    /// None: zero torque.
    None(NoController),
}

impl<N: Dim, P: Dim> SideController<N, P>
where
    DefaultAllocator: ArmDims<N, P>,
{
    /// The controller `scn.controller.kind` makes on `role`'s side of an arm of `n` joints,
    /// starting from the estimate `theta0`.
    pub fn new(scn: &Scenario, role: Role, n: N, theta0: PVec<P>) -> Self {
        let c = &scn.controller;
        let joints = n.value();
        match (c.kind, role) {
            (ControllerKind::Wave, Role::Master) => {
                Self::WaveMaster(WaveMaster::new(&c.wave, joints, scn.dt_s))
            }
            (ControllerKind::Wave, Role::Slave) => {
                // The master's start position is the scenario's: the slave decodes the
                // master's absolute position from the wave integrals.
                let o = Joints::from_fn(joints, |j| {
                    crate::scenario::joint(&scn.master.q0_deg, j).to_radians()
                });
                Self::WaveSlave(WaveSlave::new(&c.wave, joints, scn.dt_s, Some(o)))
            }
            (ControllerKind::Tdpa, Role::Master) => {
                Self::TdpaMaster(TdpaMaster::new(&c.tdpa, joints, scn.dt_s))
            }
            (ControllerKind::Tdpa, Role::Slave) => {
                Self::TdpaSlave(TdpaSlave::new(&c.tdpa, joints, scn.dt_s))
            }
            (ControllerKind::Mmt, Role::Master) => {
                Self::MmtMaster(MmtMaster::new(&c.mmt, joints, scn.dt_s))
            }
            (ControllerKind::Mmt, Role::Slave) => Self::MmtSlave(MmtSlave::new(&c.mmt, joints)),
            (ControllerKind::None, _) => Self::None(NoController),
            (
                ControllerKind::Acgt
                | ControllerKind::Ac
                | ControllerKind::Cac
                | ControllerKind::Pd,
                _,
            ) => Self::Bilateral(Bilateral::new(c, n, theta0, scn.dt_s, role == Role::Slave)),
        }
    }
}

impl<M: RobotModel> Controller<M> for SideController<M::N, M::P>
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    #[inline]
    fn step(&mut self, model: &M, input: &StepInput<'_, M::N>) -> StepOutput<M::N, M::P> {
        // Each arm calls its own type's `step`, statically.
        match self {
            Self::Bilateral(c) => Controller::step(c, model, input),
            Self::WaveMaster(c) => Controller::<M>::step(c, model, input),
            Self::WaveSlave(c) => Controller::<M>::step(c, model, input),
            Self::TdpaMaster(c) => Controller::<M>::step(c, model, input),
            Self::TdpaSlave(c) => Controller::<M>::step(c, model, input),
            Self::MmtMaster(c) => Controller::<M>::step(c, model, input),
            Self::MmtSlave(c) => Controller::<M>::step(c, model, input),
            Self::None(c) => Controller::<M>::step(c, model, input),
        }
    }

    fn dissipated_j(&self) -> f64 {
        match self {
            Self::Bilateral(_)
            | Self::WaveMaster(_)
            | Self::WaveSlave(_)
            | Self::MmtMaster(_)
            | Self::MmtSlave(_)
            | Self::None(_) => 0.0,
            Self::TdpaMaster(c) => c.port.dissipated.iter().sum(),
            Self::TdpaSlave(c) => c.port.dissipated.iter().sum(),
        }
    }

    fn environment(&self) -> Option<Model> {
        match self {
            Self::MmtMaster(c) => Controller::<M>::environment(c),
            Self::MmtSlave(c) => Controller::<M>::environment(c),
            _ => None,
        }
    }
}
