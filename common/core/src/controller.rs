//! A side's controller behind one trait, [`Controller`]: what it is given at a step
//! ([`StepInput`]) and what it gives back ([`StepOutput`]). Every controller implements
//! it: the position–position family (ACGT, AC, CAC, P+d, one type: [`Bilateral`]) and the
//! passivity-based ones ([`WaveMaster`], [`WaveSlave`], [`TdpaMaster`], [`TdpaSlave`]).
//!
//! [`SideController::new`] is the one registration: which type a scenario's
//! `controller.kind` makes on which side. A new controller is a type that implements
//! [`Controller`], one variant of [`SideController`] and one arm of its `new`. The enum
//! (rather than a `Box<dyn Controller>`) keeps the 1 kHz step free of an indirection.

use crate::control::{Bilateral, ControllerKind, Input};
use crate::model::TwoLink;
use crate::msg::{Port, Power, StateSample, Wave};
use crate::passivity::{TdpaMaster, TdpaSlave, WaveMaster, WaveOutput, WaveSlave};
use crate::scenario::Scenario;
use crate::who::Role;
use nalgebra::{Vector2, Vector3};

/// What a controller is given at one step.
#[derive(Debug, Clone, Copy)]
pub struct StepInput<'a> {
    /// Time since the run's common start, s.
    pub t: f64,
    /// Measured joint positions, rad.
    pub q: Vector2<f64>,
    /// Measured joint velocities, rad/s.
    pub dq: Vector2<f64>,
    /// Measured external torque (the hand's on the master, the wall's on the slave), N·m.
    pub tau_ext: Vector2<f64>,
    /// The plant's acceleration at the start of the previous step ([`Input::ddq_prev`]).
    pub ddq_prev: Option<Vector2<f64>>,
    /// The remote sample in use (`None`: none yet, or the safe behaviour dropped it).
    pub remote: Option<&'a StateSample>,
}

/// What a controller gives back for one step.
#[derive(Debug, Clone, Copy)]
pub struct StepOutput {
    /// The control torque, N·m.
    pub tau: Vector2<f64>,
    /// Its parameter estimate θ̂, if it identifies anything (the log shows θ̂0 otherwise).
    pub theta_hat: Option<Vector3<f64>>,
    /// What this side's next sample carries besides its state (`None`: nothing new).
    pub port: Option<Port>,
}

/// A side's controller: one step at a time, over the side's own model.
pub trait Controller {
    /// Computes this step's torque (and advances any internal state over the step).
    fn step(&mut self, model: &TwoLink, input: &StepInput<'_>) -> StepOutput;

    /// Energy its passivity controller dissipated so far, J (0 without one).
    fn dissipated_j(&self) -> f64 {
        0.0
    }
}

#[inline]
fn remote_state(input: &StepInput<'_>) -> Option<(Vector2<f64>, Vector2<f64>)> {
    input
        .remote
        .map(|r| (Vector2::from(r.q), Vector2::from(r.dq)))
}

/// The wave the remote sample carries, if it carries one.
#[inline]
fn incoming_wave(input: &StepInput<'_>) -> Option<Wave> {
    match input.remote.map(|r| r.port) {
        Some(Port::Wave(w)) => Some(w),
        _ => None,
    }
}

/// The force and energy the remote sample carries, if it carries them.
#[inline]
fn incoming_power(input: &StepInput<'_>) -> Option<Power> {
    match input.remote.map(|r| r.port) {
        Some(Port::Power(p)) => Some(p),
        _ => None,
    }
}

/// A wave controller's output: its torque and the wave to send.
#[inline]
fn wave_output(o: WaveOutput) -> StepOutput {
    StepOutput {
        tau: o.tau,
        theta_hat: None,
        port: Some(Port::Wave(o.out)),
    }
}

/// A TDPA end's output: its torque and the force and energy to send.
#[inline]
fn power_output((tau, out): (Vector2<f64>, Power)) -> StepOutput {
    StepOutput {
        tau,
        theta_hat: None,
        port: Some(Port::Power(out)),
    }
}

impl Controller for Bilateral<2, 3> {
    #[inline]
    fn step(&mut self, model: &TwoLink, input: &StepInput<'_>) -> StepOutput {
        let tau = Bilateral::step(
            self,
            model,
            &Input {
                t: input.t,
                q: input.q,
                dq: input.dq,
                tau_ext: input.tau_ext,
                ddq_prev: input.ddq_prev,
                remote: remote_state(input),
            },
        );
        StepOutput {
            tau,
            theta_hat: Some(self.theta_hat()),
            port: None,
        }
    }
}

impl Controller for WaveMaster {
    #[inline]
    fn step(&mut self, _model: &TwoLink, input: &StepInput<'_>) -> StepOutput {
        let wave = incoming_wave(input);
        wave_output(WaveMaster::step(self, &input.q, &input.dq, wave.as_ref()))
    }
}

impl Controller for WaveSlave {
    #[inline]
    fn step(&mut self, _model: &TwoLink, input: &StepInput<'_>) -> StepOutput {
        let wave = incoming_wave(input);
        wave_output(WaveSlave::step(self, &input.q, &input.dq, wave.as_ref()))
    }
}

impl Controller for TdpaMaster {
    #[inline]
    fn step(&mut self, _model: &TwoLink, input: &StepInput<'_>) -> StepOutput {
        let power = incoming_power(input);
        power_output(TdpaMaster::step(self, &input.dq, power.as_ref()))
    }

    fn dissipated_j(&self) -> f64 {
        self.port.dissipated.iter().sum()
    }
}

impl Controller for TdpaSlave {
    #[inline]
    fn step(&mut self, _model: &TwoLink, input: &StepInput<'_>) -> StepOutput {
        let power = incoming_power(input);
        let remote = remote_state(input);
        let r = match (&remote, &power) {
            (Some((qr, dqr)), Some(p)) => Some((qr, dqr, p)),
            _ => None,
        };
        power_output(TdpaSlave::step(self, &input.q, &input.dq, r))
    }

    fn dissipated_j(&self) -> f64 {
        self.port.dissipated.iter().sum()
    }
}

/// `controller.kind = "none"`: zero torque, nothing estimated, nothing sent besides the
/// state.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoController;

impl Controller for NoController {
    #[inline]
    fn step(&mut self, _model: &TwoLink, _input: &StepInput<'_>) -> StepOutput {
        StepOutput {
            tau: Vector2::zeros(),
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
pub enum SideController {
    /// ACGT, AC, CAC or P+d.
    Bilateral(Bilateral<2, 3>),
    /// Wave variables, the master's end.
    WaveMaster(WaveMaster),
    /// Wave variables, the slave's end.
    WaveSlave(WaveSlave),
    /// TDPA, the master's end.
    TdpaMaster(TdpaMaster),
    /// TDPA, the slave's end.
    TdpaSlave(TdpaSlave),
    /// None: zero torque.
    None(NoController),
}

impl SideController {
    /// The controller `scn.controller.kind` makes on `role`'s side, starting from the
    /// estimate `theta0`.
    pub fn new(scn: &Scenario, role: Role, theta0: Vector3<f64>) -> Self {
        let c = &scn.controller;
        match (c.kind, role) {
            (ControllerKind::Wave, Role::Master) => {
                Self::WaveMaster(WaveMaster::new(&c.wave, scn.dt_s))
            }
            (ControllerKind::Wave, Role::Slave) => {
                // The master's start position is the scenario's: the slave decodes the
                // master's absolute position from the wave integrals.
                let o = scn.master.q0_deg.map(f64::to_radians);
                Self::WaveSlave(WaveSlave::new(&c.wave, scn.dt_s, Some(o)))
            }
            (ControllerKind::Tdpa, Role::Master) => {
                Self::TdpaMaster(TdpaMaster::new(&c.tdpa, scn.dt_s))
            }
            (ControllerKind::Tdpa, Role::Slave) => {
                Self::TdpaSlave(TdpaSlave::new(&c.tdpa, scn.dt_s))
            }
            (ControllerKind::None, _) => Self::None(NoController),
            (
                ControllerKind::Acgt
                | ControllerKind::Ac
                | ControllerKind::Cac
                | ControllerKind::Pd,
                _,
            ) => Self::Bilateral(Bilateral::new(c, theta0, scn.dt_s, role == Role::Slave)),
        }
    }
}

impl Controller for SideController {
    #[inline]
    fn step(&mut self, model: &TwoLink, input: &StepInput<'_>) -> StepOutput {
        // Each arm calls its own type's `step`, statically.
        match self {
            Self::Bilateral(c) => Controller::step(c, model, input),
            Self::WaveMaster(c) => Controller::step(c, model, input),
            Self::WaveSlave(c) => Controller::step(c, model, input),
            Self::TdpaMaster(c) => Controller::step(c, model, input),
            Self::TdpaSlave(c) => Controller::step(c, model, input),
            Self::None(c) => Controller::step(c, model, input),
        }
    }

    fn dissipated_j(&self) -> f64 {
        match self {
            Self::Bilateral(c) => c.dissipated_j(),
            Self::WaveMaster(c) => c.dissipated_j(),
            Self::WaveSlave(c) => c.dissipated_j(),
            Self::TdpaMaster(c) => c.dissipated_j(),
            Self::TdpaSlave(c) => c.dissipated_j(),
            Self::None(c) => c.dissipated_j(),
        }
    }
}
