//! Passivity-based bilateral baselines: wave variables (scattering) and the passivity
//! observer that measures the energy a channel port generates.
//!
//! **Wave variables** (Anderson & Spong 1989; Niemeyer & Slotine 1991), per joint with
//! wave impedance b > 0, in the velocity–force architecture. The master encodes its
//! velocity q̇_m and the force it applies to the channel F_m into the forward wave u_m and
//! feels −F_m; the slave decodes the incoming wave u_s(t) = u_m(t − T) into a desired
//! velocity q̇_sd, tracks it with a local PD controller whose effort F_s drives the arm, and
//! returns the wave v_s; the master receives v_m(t) = v_s(t − T):
//!
//! - master: F_m = b q̇_m − √(2b) v_m, u_m = √(2b) q̇_m − v_m;
//! - slave: q̇_sd = (√(2b) u_s − F_s)/b, v_s = u_s − √(2/b) F_s.
//!
//! The channel's power F_m q̇_m − F_s q̇_sd equals ½(u_m² − v_m²) − ½(u_s² − v_s²): what the
//! waves carry in is stored in flight and comes out T later, so the channel is passive for
//! any constant delay T (Niemeyer & Slotine 1991).
//!
//! **Position drift.** Plain waves carry velocities: the slave's desired position is the
//! integral of q̇_sd, so an initial offset never closes, and any distortion of the waves
//! (held samples of a 10 Hz link, losses) accumulates into position drift. The correction
//! of Niemeyer & Slotine 2004 transmits *wave integrals*, U_m = √(2b) q_m − V_m with V the
//! integral of v: the slave decodes its desired position directly, q_sd = (√(2b) U_s −
//! p_s)/b with p_s = ∫F_s, which a held or lost sample only delays; decoded from the
//! master's start position (the scenario's), it also closes the initial offset.
//! [`WaveDrift::Integrals`] switches it on.
//!
//! **The passivity observer** (Hannaford & Ryu 2002) integrates the power a port
//! exchanges with its arm, ∫ τ_port·q̇ dt, the *port torque* being the part of the torque
//! the remote side sets: a passive channel never delivers, over both ports, more than it
//! was given. For runs it is computed from the logs, for every controller
//! ([`crate::metrics`]); the tests here keep their own per port.

use crate::gain::Gain;
use crate::msg::Joints;
pub use crate::msg::{Power, Wave};
use serde::{Deserialize, Serialize};

/// Which position-drift correction the wave controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WaveDrift {
    /// Plain wave variables: velocities only; the slave integrates its desired velocity.
    None,
    /// Wave integrals (Niemeyer & Slotine 2004): the slave decodes its desired position.
    Integrals,
}

/// `[controller.wave]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WaveConfig {
    /// Wave impedance b per joint, N·m·s/rad (one number: every joint).
    pub b: Gain,
    /// Position-drift correction.
    pub drift: WaveDrift,
    /// The slave's local controller: position gain, N·m/rad (per joint).
    pub kp: Gain,
    /// The slave's local controller: velocity gain, N·m·s/rad (per joint).
    pub kd: Gain,
}

/// The shipped gains, chosen by the rule of the ACGT gains (docs/controllers.md, "Controller gains"):
/// a grid search on `paper-free` (0.5 s each way) over b ∈ {1 … 500}·[1, 0.4],
/// kp ∈ {10 … 400}, kd ∈ {5 … 400}. No point meets ACGT's criteria (settle(2°) ≤ 1.5 s,
/// settle(0.2°) ≤ 2.5 s), so the one that settles to 0.2° first: b = [200, 80], kp = 100,
/// kd = 40 (settle(0.2°) 5.28 s).
impl Default for WaveConfig {
    fn default() -> Self {
        Self {
            b: Gain::Each(vec![200.0, 80.0]),
            drift: WaveDrift::Integrals,
            kp: Gain::One(100.0),
            kd: Gain::One(40.0),
        }
    }
}

/// Time over which a rebuilt wave closes its gap to the received integral, s.
const REBUILD_S: f64 = 0.2;

/// Rebuilds a wave from the received integrals without ever releasing more wave energy
/// than the sender put in (the energy-limited reconstruction of Niemeyer & Slotine 2004):
/// each step the rebuilt wave closes the gap between the received integral and its own,
/// as fast as the energy received and not yet spent allows. A held or lost sample then
/// only delays the integral; what it carried comes out later, never twice.
#[derive(Debug, Clone, Copy)]
struct Rebuild {
    int: Joints,
    spent: Joints,
}

impl Rebuild {
    fn new(n: usize) -> Self {
        Self {
            int: Joints::zeros(n),
            spent: Joints::zeros(n),
        }
    }

    fn step(&mut self, rx: &Wave, dt: f64) -> Wave {
        let n = self.int.len().min(rx.w.len());
        let mut out = Wave::zeros(self.int.len());
        for j in 0..n {
            // Closing the gap over `REBUILD_S` rather than in one step: the energy a wave
            // costs grows with its square, so a gentle catch-up keeps energy in hand.
            let want = (rx.int[j] - self.int[j]) / REBUILD_S.max(dt);
            let left = (rx.energy[j] - self.spent[j]).max(0.0);
            let most = (2.0 * left / dt).sqrt();
            let w = if want.is_finite() {
                want.clamp(-most, most)
            } else {
                0.0
            };
            self.int[j] += w * dt;
            self.spent[j] += 0.5 * w * w * dt;
            out.w[j] = w;
            out.int[j] = self.int[j];
            out.energy[j] = self.spent[j];
        }
        out
    }
}

/// What one step of a wave side produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveOutput {
    /// Torque on the arm, N·m.
    pub tau: Joints,
    /// The wave to send.
    pub out: Wave,
    /// The port's force on the arm (master −F_m, slave F_s), N·m: see `PortEnergy` in
    /// the tests.
    pub port_tau: Joints,
}

/// The incoming wave a side uses this step: as received (plain), or rebuilt from the
/// received integrals (wave integrals); zero without one (before the first, or in the
/// safe behaviour), the rebuilt integral then held.
fn incoming(drift: WaveDrift, rebuild: &mut Rebuild, remote: Option<&Wave>, dt: f64) -> Wave {
    match (drift, remote) {
        (WaveDrift::Integrals, None) => Wave {
            w: Joints::zeros(rebuild.int.len()),
            int: rebuild.int,
            energy: rebuild.spent,
        },
        (_, None) => Wave::zeros(rebuild.int.len()),
        (WaveDrift::None, Some(w)) => *w,
        (WaveDrift::Integrals, Some(w)) => rebuild.step(w, dt),
    }
}

/// The master's wave encoder.
#[derive(Debug, Clone)]
pub struct WaveMaster {
    cfg: WaveConfig,
    dt: f64,
    /// Position at the first step (wave integrals are relative to it).
    q0: Option<Joints>,
    rebuild: Rebuild,
    /// What has been sent: the integral and the energy of u_m.
    sent: Wave,
}

impl WaveMaster {
    /// A master of `n` joints stepping every `dt`.
    pub fn new(cfg: &WaveConfig, n: usize, dt: f64) -> Self {
        Self {
            cfg: cfg.clone(),
            dt,
            q0: None,
            rebuild: Rebuild::new(n),
            sent: Wave::zeros(n),
        }
    }

    /// One step at (q, q̇) with the newest returned wave (`None` before the first: v = 0).
    pub fn step(&mut self, q: &[f64], dq: &[f64], remote: Option<&Wave>) -> WaveOutput {
        let q0 = *self.q0.get_or_insert_with(|| joints(q));
        let v = incoming(self.cfg.drift, &mut self.rebuild, remote, self.dt);
        let mut tau = Joints::zeros(q.len());
        for j in 0..tau.len() {
            let b = self.cfg.b.get(j);
            let r = (2.0 * b).sqrt();
            tau[j] = -(b * dq[j] - r * v.w[j]);
            let u = r * dq[j] - v.w[j];
            self.sent.w[j] = u;
            self.sent.energy[j] += 0.5 * u * u * self.dt;
            self.sent.int[j] = match self.cfg.drift {
                // U_m = √(2b)(q_m − q_m0) − V_m, with V_m the integral of the v used: the
                // integral of u_m, exact whatever was held or lost on the way.
                WaveDrift::Integrals => r * (q[j] - q0[j]) - v.int[j],
                WaveDrift::None => self.sent.int[j] + u * self.dt,
            };
        }
        WaveOutput {
            tau,
            out: self.sent,
            port_tau: tau,
        }
    }
}

/// The slave's wave decoder and local controller.
#[derive(Debug, Clone)]
pub struct WaveSlave {
    cfg: WaveConfig,
    dt: f64,
    /// The origin of the decoded position: the master's start position when known, else
    /// the slave's own position at the first wave (wave integrals are relative to it).
    origin: Option<Joints>,
    q0: Joints,
    /// Desired position q_sd (plain waves: the integral of q̇_sd; `None` before the first
    /// wave, when the slave holds where it is).
    q_sd: Option<Joints>,
    /// p_s = ∫F_s dt since the first wave.
    p: Joints,
    rebuild: Rebuild,
    /// What has been sent: the integral and the energy of v_s.
    sent: Wave,
}

impl WaveSlave {
    /// A slave stepping every `dt`. With wave integrals, `origin` is the master's start
    /// position (rad), so the slave tracks where the master is, not only how far it moved
    /// (`None`: its own position at the first wave); plain waves ignore it.
    pub fn new(cfg: &WaveConfig, n: usize, dt: f64, origin: Option<Joints>) -> Self {
        Self {
            cfg: cfg.clone(),
            dt,
            origin,
            q0: Joints::zeros(n),
            q_sd: None,
            p: Joints::zeros(n),
            rebuild: Rebuild::new(n),
            sent: Wave::zeros(n),
        }
    }

    /// The desired position the local controller tracks, if a wave has come.
    pub fn desired(&self) -> Option<Joints> {
        self.q_sd
    }

    /// One step at (q, q̇) with the newest incoming wave (`None` before the first: the
    /// slave damps its own motion and returns v = 0).
    pub fn step(&mut self, q: &[f64], dq: &[f64], remote: Option<&Wave>) -> WaveOutput {
        let (kps, kds) = (&self.cfg.kp, &self.cfg.kd);
        if remote.is_none() {
            // No wave to answer: the returned wave is zero, its integral held.
            self.sent.w = Joints::zeros(q.len());
            return WaveOutput {
                tau: Joints::from_fn(dq.len(), |j| -dq[j] * kds.get(j)),
                out: self.sent,
                port_tau: Joints::zeros(q.len()),
            };
        }
        let u = incoming(self.cfg.drift, &mut self.rebuild, remote, self.dt);
        if self.q_sd.is_none() {
            self.q0 = self.origin.unwrap_or_else(|| joints(q));
        }
        let mut q_sd = self.q_sd.unwrap_or_else(|| joints(q));
        let mut tau = Joints::zeros(q.len());
        for j in 0..tau.len() {
            let b = self.cfg.b.get(j);
            let (kp, kd) = (kps.get(j), kds.get(j));
            let r = (2.0 * b).sqrt();
            let g = (2.0 / b).sqrt();
            if self.cfg.drift == WaveDrift::Integrals {
                q_sd[j] = self.q0[j] + (r * u.int[j] - self.p[j]) / b;
            }
            // F = kp(q_sd − q) + kd(q̇_sd − q̇) with q̇_sd = (√(2b) u − F)/b, solved for F.
            let f = (kp * (q_sd[j] - q[j]) + kd * (r * u.w[j] / b - dq[j])) / (1.0 + kd / b);
            let dq_sd = (r * u.w[j] - f) / b;
            tau[j] = f;
            let v = u.w[j] - g * f;
            self.p[j] += f * self.dt;
            self.sent.w[j] = v;
            self.sent.energy[j] += 0.5 * v * v * self.dt;
            self.sent.int[j] = match self.cfg.drift {
                // V_s = U_s − √(2/b) p_s: the integral of v_s.
                WaveDrift::Integrals => u.int[j] - g * self.p[j],
                WaveDrift::None => self.sent.int[j] + v * self.dt,
            };
            if self.cfg.drift == WaveDrift::None {
                q_sd[j] += dq_sd * self.dt;
            }
        }
        self.q_sd = Some(q_sd);
        WaveOutput {
            tau,
            out: self.sent,
            port_tau: tau,
        }
    }
}

/// `[controller.tdpa]`: the time-domain passivity approach (Ryu, Artigas & Preusche
/// 2010) on a position–force coupling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TdpaConfig {
    /// The slave's position controller toward the delayed master position: stiffness,
    /// N·m/rad (per joint).
    pub kp: Gain,
    /// Its damping on the velocity error, N·m·s/rad (per joint).
    pub kd: Gain,
    /// The passivity controllers (off: the bare coupling, unstable under delay).
    pub passivity_control: bool,
    /// Passivity-preserving position drift compensation (docs/controllers.md, "TDPA"):
    /// at each port a spring toward the remote position as received, whose output each
    /// step is limited to the energy the port's observer still holds.
    pub drift_compensation: bool,
    /// The compensator's stiffness, N·m/rad (per joint).
    pub drift_gain: Gain,
    /// The compensator's damping on the arm's own velocity, N·m·s/rad (per joint): it only
    /// takes energy, so the observer always lets it act.
    pub drift_damping: Gain,
}

/// The shipped gains, chosen by the rule of the ACGT gains (docs/controllers.md, "Controller gains"):
/// a grid search on `paper-free` over kp ∈ {25 … 400}, kd ∈ {1 … 20}. No point settles
/// (the passivity controllers hold back the energy of the initial offset, which no
/// operator supplies), so the one with the smallest tracking RMS: kp = 100, kd = 20.
impl Default for TdpaConfig {
    fn default() -> Self {
        Self {
            kp: Gain::One(100.0),
            kd: Gain::One(20.0),
            passivity_control: true,
            drift_compensation: false,
            drift_gain: Gain::One(10.0),
            drift_damping: Gain::One(0.0),
        }
    }
}

/// One port of a TDPA channel: the energy bookkeeping of Ryu et al. and its passivity
/// controller, per joint. The port torque τ (what the channel applies to the arm) and the
/// arm's velocity q̇ give the power τ·q̇ delivered to the arm: positive, energy leaves the
/// channel (`e_out`); negative, it enters (`e_in`). The observer W = E_in(remote, as
/// received) − E_out(here) says how much the channel can still give; when a step would
/// make it negative, the controller adds the damping α that dissipates exactly the
/// deficit: τ' = τ − α q̇, α = −W/(q̇² dt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TdpaPort {
    /// Energy out of the channel at this port (to the arm), J.
    pub e_out: Joints,
    /// Energy into the channel at this port (from the arm), J.
    pub e_in: Joints,
    /// Energy the passivity controller dissipated, J.
    pub dissipated: Joints,
    /// The smallest W observed after the controller, J.
    pub w_min: f64,
    /// Energy the drift compensator delivered to the arm, J (out of the observer's
    /// surplus, so within `e_out`).
    pub respent: Joints,
}

impl TdpaPort {
    /// A port of `n` joints, nothing exchanged yet.
    pub fn new(n: usize) -> Self {
        Self {
            e_out: Joints::zeros(n),
            e_in: Joints::zeros(n),
            dissipated: Joints::zeros(n),
            w_min: 0.0,
            respent: Joints::zeros(n),
        }
    }

    /// The drift compensator's torque `tau` added to this step's port torque `out` (already
    /// accounted by [`TdpaPort::step`]), per joint: what it takes from the arm always; what
    /// it gives, only up to the energy the observer still holds (W = E_in,remote − E_out ≥
    /// 0 stays true). Returns the port torque with the compensation.
    pub fn compensate(
        &mut self,
        out: &Joints,
        tau: &Joints,
        dq: &[f64],
        remote_e_in: &Joints,
        dt: f64,
    ) -> Joints {
        let mut total = *out;
        for j in 0..total.len().min(remote_e_in.len()) {
            let p = tau[j] * dq[j] * dt;
            let scale = if p <= 0.0 {
                1.0
            } else {
                let w = remote_e_in[j] - self.e_out[j];
                if w <= 0.0 {
                    0.0
                } else {
                    (w / p).min(1.0)
                }
            };
            let p = scale * p;
            if p > 0.0 {
                self.e_out[j] += p;
                self.respent[j] += p;
            } else {
                self.e_in[j] -= p;
            }
            total[j] += scale * tau[j];
        }
        total
    }

    /// The port torque of this step after the passivity controller (if `control`), and
    /// the energies updated, given the remote port's energy input as received.
    pub fn step(
        &mut self,
        tau: &Joints,
        dq: &[f64],
        remote_e_in: &Joints,
        control: bool,
        dt: f64,
    ) -> Joints {
        let mut out = *tau;
        for j in 0..out.len().min(remote_e_in.len()) {
            let p = tau[j] * dq[j] * dt;
            let w = remote_e_in[j] - self.e_out[j] - p.max(0.0);
            if control && w < 0.0 && dq[j].abs() > 1e-9 {
                let alpha = -w / (dq[j] * dq[j] * dt);
                out[j] = tau[j] - alpha * dq[j];
                self.dissipated[j] += alpha * dq[j] * dq[j] * dt;
            }
            let p = out[j] * dq[j] * dt;
            if p > 0.0 {
                self.e_out[j] += p;
            } else {
                self.e_in[j] -= p;
            }
            let w = remote_e_in[j] - self.e_out[j];
            self.w_min = self.w_min.min(w);
        }
        out
    }
}

/// The master of a TDPA position–force coupling: it sends its state and energy input,
/// feels the slave's controller force.
#[derive(Debug, Clone)]
pub struct TdpaMaster {
    control: bool,
    /// The drift compensator's stiffness and damping, when it is on.
    drift: Option<(Gain, Gain)>,
    dt: f64,
    /// The energy input last received from the slave (kept while none comes).
    remote_e_in: Joints,
    /// Its port's energies and passivity controller.
    pub port: TdpaPort,
}

impl TdpaMaster {
    /// A master of `n` joints stepping every `dt`.
    pub fn new(cfg: &TdpaConfig, n: usize, dt: f64) -> Self {
        Self {
            control: cfg.passivity_control,
            drift: cfg
                .drift_compensation
                .then(|| (cfg.drift_gain.clone(), cfg.drift_damping.clone())),
            dt,
            remote_e_in: Joints::zeros(n),
            port: TdpaPort::new(n),
        }
    }

    /// The torque on the master (−F_s as received, after the passivity controller, and
    /// the drift compensator's toward the slave's position `q_s` as received) and what to
    /// send.
    pub fn step(
        &mut self,
        q: &[f64],
        dq: &[f64],
        remote: Option<&Power>,
        q_s: Option<&[f64]>,
    ) -> (Joints, Power) {
        // Without a sample (before the first, in the safe behaviour) no force is reflected;
        // the energy the slave's port took in so far stays what was last received.
        let n = dq.len();
        let f = match remote {
            Some(r) => {
                self.remote_e_in = r.e_in;
                r.f
            }
            None => Joints::zeros(n),
        };
        let tau = Joints::from_fn(n, |j| -f[j]);
        let mut tau = self
            .port
            .step(&tau, dq, &self.remote_e_in, self.control, self.dt);
        if let (Some((k, b)), Some(qs), Some(_)) = (&self.drift, q_s, remote) {
            let dc = Joints::from_fn(n, |j| (qs[j] - q[j]) * k.get(j) - dq[j] * b.get(j));
            tau = self
                .port
                .compensate(&tau, &dc, dq, &self.remote_e_in, self.dt);
        }
        (
            tau,
            Power {
                f: Joints::zeros(n),
                e_in: self.port.e_in,
            },
        )
    }
}

/// The slave of a TDPA position–force coupling: a PD controller toward the master's
/// delayed position and velocity, its force sent back.
#[derive(Debug, Clone)]
pub struct TdpaSlave {
    kp: Gain,
    kd: Gain,
    control: bool,
    /// The drift compensator's stiffness and damping, when it is on.
    drift: Option<(Gain, Gain)>,
    dt: f64,
    /// Its port's energies and passivity controller.
    pub port: TdpaPort,
}

impl TdpaSlave {
    /// A slave of `n` joints stepping every `dt`.
    pub fn new(cfg: &TdpaConfig, n: usize, dt: f64) -> Self {
        Self {
            kp: cfg.kp.clone(),
            kd: cfg.kd.clone(),
            control: cfg.passivity_control,
            drift: cfg
                .drift_compensation
                .then(|| (cfg.drift_gain.clone(), cfg.drift_damping.clone())),
            dt,
            port: TdpaPort::new(n),
        }
    }

    /// The torque on the slave and what to send, given the master's state and power as
    /// received (`None` before the first: the slave only damps itself).
    pub fn step(
        &mut self,
        q: &[f64],
        dq: &[f64],
        remote: Option<(&[f64], &[f64], &Power)>,
    ) -> (Joints, Power) {
        let n = q.len();
        let Some((qm, dqm, p)) = remote else {
            return (
                Joints::from_fn(n, |j| -dq[j] * self.kd.get(j)),
                Power {
                    f: Joints::zeros(n),
                    e_in: self.port.e_in,
                },
            );
        };
        let f = Joints::from_fn(n, |j| {
            (qm[j] - q[j]) * self.kp.get(j) + (dqm[j] - dq[j]) * self.kd.get(j)
        });
        let f = self.port.step(&f, dq, &p.e_in, self.control, self.dt);
        // The coupling's force goes to the master; the compensator is this port's own.
        let tau = match &self.drift {
            Some((k, b)) => {
                let dc = Joints::from_fn(n, |j| (qm[j] - q[j]) * k.get(j) - dq[j] * b.get(j));
                self.port.compensate(&f, &dc, dq, &p.e_in, self.dt)
            }
            None => f,
        };
        (
            tau,
            Power {
                f,
                e_in: self.port.e_in,
            },
        )
    }
}

/// The first `n` values of `v` as [`Joints`] (a model's joint vector into a sample's).
pub fn joints(v: &[f64]) -> Joints {
    Joints::from_fn(v.len(), |j| v[j])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{RobotModel, TwoLink};
    use crate::plant::{integrate, ArmState};
    use nalgebra::SVector;

    fn v(j: &Joints) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(j[0], j[1])
    }
    use std::collections::VecDeque;

    const DT: f64 = 1e-3;

    /// The passivity observer of one port: the energy the channel delivered to the arm
    /// through it, ∫ τ_port·q̇ dt, split into what it gave (power > 0) and took.
    #[derive(Debug, Clone, Copy, Default, PartialEq)]
    struct PortEnergy {
        /// ∫ τ_port·q̇ dt: energy delivered to the arm (net), J.
        generated_j: f64,
        /// Of it, the steps where the port delivered energy, J (≥ 0).
        out_j: f64,
        /// The steps where the port absorbed energy, J (≥ 0).
        in_j: f64,
    }

    impl PortEnergy {
        /// Adds one step of length `dt` with port torque `tau` and joint velocity `dq`.
        fn add(&mut self, tau: &Joints, dq: &SVector<f64, 2>, dt: f64) {
            let tau = v(tau);
            let e = tau.dot(dq) * dt;
            if e.is_finite() {
                self.generated_j += e;
                if e > 0.0 {
                    self.out_j += e;
                } else {
                    self.in_j -= e;
                }
            }
        }
    }

    /// A pure delay of `ticks` steps with a sample-and-hold at `hold` steps (1: every
    /// sample), the two directions of a wave link.
    /// A wave link, both directions: a delay of `delay_s` that swings by ± `swing_s`
    /// (sinusoidally, 0.2 Hz; fifo: nothing overtakes), sending only every `hold` ticks (a
    /// rate limit); the receiver holds the newest wave.
    struct Link {
        queues: [VecDeque<(u64, Wave)>; 2],
        last_at: [u64; 2],
        delay_s: f64,
        swing_s: f64,
        hold: u64,
        held: [Option<Wave>; 2],
    }

    impl Link {
        fn new(delay_s: f64, hold: u64, swing_s: f64) -> Self {
            Self {
                queues: [VecDeque::new(), VecDeque::new()],
                last_at: [0; 2],
                delay_s,
                swing_s,
                hold,
                held: [None, None],
            }
        }

        /// Sends this tick's waves and returns what the slave and the master hold now.
        fn exchange(&mut self, k: u64, m: Wave, s: Wave) -> (Option<Wave>, Option<Wave>) {
            let t = k as f64 * DT;
            let d = self.delay_s + self.swing_s * (2.0 * std::f64::consts::PI * 0.2 * t).sin();
            let due = k + (d.max(0.0) / DT).round() as u64;
            for (i, w) in [m, s].into_iter().enumerate() {
                if k.is_multiple_of(self.hold) {
                    let at = due.max(self.last_at[i]);
                    self.last_at[i] = at;
                    self.queues[i].push_back((at, w));
                }
                while self.queues[i].front().is_some_and(|(at, _)| *at <= k) {
                    self.held[i] = self.queues[i].pop_front().map(|(_, w)| w);
                }
            }
            (self.held[0], self.held[1])
        }
    }

    struct Run {
        /// Joint error q_m(t − T) − q_s(t) at the end, rad (max over joints).
        end_error: f64,
        /// Largest |q| reached by either arm, rad.
        max_q: f64,
        /// The channel's energy balance, min over the run: energy put in by both ports
        /// minus energy delivered, J (≥ 0 for a passive channel).
        min_stored_j: f64,
        /// Final kinetic-ish measure: the largest |q̇| over the last second, rad/s.
        end_speed: f64,
    }

    /// Master pushed by a torque pulse for 0.5 s, then held by a damping hand; slave in
    /// free space; both start `offset` rad apart on joint 1.
    fn run(
        cfg: &WaveConfig,
        delay_s: f64,
        hold: u64,
        seconds: f64,
        offset: f64,
        shake_s: f64,
        swing_s: f64,
    ) -> Run {
        let model = TwoLink::paper();
        let mut xm = ArmState {
            q: SVector::<f64, 2>::new(0.3, 0.6),
            dq: SVector::zeros(),
        };
        let mut xs = ArmState {
            q: SVector::<f64, 2>::new(0.3 + offset, 0.6),
            dq: SVector::zeros(),
        };
        let mut master = WaveMaster::new(cfg, 2, DT);
        let mut slave = WaveSlave::new(cfg, 2, DT, None);
        let mut link = Link::new(delay_s, hold, swing_s);
        let (mut in_m, mut in_s): (Option<Wave>, Option<Wave>) = (None, None);
        let mut history: VecDeque<SVector<f64, 2>> = VecDeque::new();
        let lag = (delay_s / DT).round() as usize;
        let steps = (seconds / DT).round() as u64;
        let (mut em, mut es) = (PortEnergy::default(), PortEnergy::default());
        let mut r = Run {
            end_error: 0.0,
            max_q: 0.0,
            min_stored_j: 0.0,
            end_speed: 0.0,
        };
        for k in 0..steps {
            let t = k as f64 * DT;
            let om = master.step(xm.q.as_slice(), xm.dq.as_slice(), in_m.as_ref());
            let os = slave.step(xs.q.as_slice(), xs.dq.as_slice(), in_s.as_ref());
            em.add(&om.port_tau, &xm.dq, DT);
            es.add(&os.port_tau, &xs.dq, DT);
            // Energy delivered by the channel to both arms, with the sign of a store.
            r.min_stored_j = r.min_stored_j.min(-(em.generated_j + es.generated_j));
            // The operator pushes for 0.5 s, then holds the master with a damping hand.
            let zero = |_: f64, _: &SVector<f64, 2>, _: &SVector<f64, 2>| SVector::zeros();
            let push = |t: f64, _: &SVector<f64, 2>, dq: &SVector<f64, 2>| {
                if t < 0.5 {
                    SVector::<f64, 2>::new(0.5, -0.25)
                } else if t < shake_s {
                    // Then shakes it back and forth, as an operator exploring.
                    let w = 2.0 * std::f64::consts::PI * 1.3;
                    SVector::<f64, 2>::new(0.6 * (w * t).sin(), -0.4 * (0.7 * w * t).cos())
                        - dq * 0.5
                } else {
                    -dq * 2.0
                }
            };
            xm = integrate(&model, &xm, t, DT, 1, &v(&om.tau), &push);
            xs = integrate(&model, &xs, t, DT, 1, &v(&os.tau), &zero);
            let (a, b) = link.exchange(k, om.out, os.out);
            in_s = a;
            in_m = b;
            history.push_back(xm.q);
            if history.len() > lag + 1 {
                history.pop_front();
            }
            r.max_q = r.max_q.max(xm.q.abs().max()).max(xs.q.abs().max());
            if t > seconds - 1.0 {
                r.end_speed = r.end_speed.max(xm.dq.abs().max()).max(xs.dq.abs().max());
            }
        }
        let qm_delayed = history.front().copied().unwrap_or(xm.q);
        r.end_error = (qm_delayed - xs.q).abs().max();
        eprintln!(
            "delay {delay_s} hold {hold} {:?}: qm {:?} qs {:?} qsd {:?} end err {}",
            cfg.drift,
            xm.q.as_slice(),
            xs.q.as_slice(),
            slave.desired(),
            r.end_error
        );
        let _ = model.theta();
        r
    }

    /// The tests' wave gains: a low wave impedance (b = [5, 2], kp = 150, kd = 20), as in
    /// the literature's demonstrations, where the drift of plain waves is largest (with
    /// the shipped b = [200, 80] plain waves drift about 20 times less).
    fn cfg(drift: WaveDrift) -> WaveConfig {
        WaveConfig {
            drift,
            b: Gain::Each(vec![5.0, 2.0]),
            kp: Gain::One(150.0),
            kd: Gain::One(20.0),
        }
    }

    #[test]
    fn wave_variables_are_stable_and_passive_for_any_constant_delay() {
        for delay in [0.0, 0.05, 0.5, 2.0] {
            for drift in [WaveDrift::None, WaveDrift::Integrals] {
                let r = run(&cfg(drift), delay, 1, 12.0, 0.0, 0.5, 0.0);
                // The channel never gives back more than it got (discretisation aside),
                // whatever the delay: the arms can only spend what the hand put in.
                assert!(
                    r.min_stored_j > -1e-3,
                    "delay {delay} {drift:?}: the channel generated {} J",
                    -r.min_stored_j
                );
                assert!(
                    r.max_q < 10.0,
                    "delay {delay} {drift:?}: |q| reached {}",
                    r.max_q
                );
            }
        }
    }

    #[test]
    fn plain_waves_drift_and_wave_integrals_bound_it() {
        // 0.5 s each way swinging ± 0.3 s (fifo), the waves held at 10 Hz (a rate-limited
        // link), the operator shaking the master for 28 s, then holding it.
        let plain = run(&cfg(WaveDrift::None), 0.5, 100, 36.0, 0.0, 28.0, 0.3);
        let integrals = run(&cfg(WaveDrift::Integrals), 0.5, 100, 36.0, 0.0, 28.0, 0.3);
        // Measured (swing 0.3 / 0.45 s, 12 / 28 s of shaking): plain waves 0.0055-0.033
        // rad, wave integrals 0.0009-0.0023 rad; this case: 0.029 against 0.0009.
        assert!(
            plain.end_error > 0.01,
            "plain waves: end error {} rad",
            plain.end_error
        );
        assert!(
            integrals.end_error < 0.003,
            "wave integrals: end error {} rad",
            integrals.end_error
        );
        // The rebuilt waves never carry more energy than was sent: passive when held too.
        assert!(
            integrals.min_stored_j > -1e-3,
            "wave integrals, held: the channel generated {} J",
            -integrals.min_stored_j
        );
        eprintln!(
            "held at 10 Hz: plain waves end {:.4} rad off, the channel's least stored energy {:.4} J; wave integrals {:.5} rad, {:.4} J",
            plain.end_error, plain.min_stored_j, integrals.end_error, integrals.min_stored_j
        );
    }

    struct TdpaRun {
        max_q: f64,
        w_min: f64,
        dissipated: f64,
        end_speed: f64,
    }

    /// A TDPA coupling over a constant delay: the master pushed for 0.5 s, then held by a
    /// light damping hand; the slave in free space.
    fn tdpa_run(cfg: &TdpaConfig, delay_s: f64, seconds: f64) -> TdpaRun {
        let model = TwoLink::paper();
        let mut xm = ArmState {
            q: SVector::<f64, 2>::new(0.3, 0.6),
            dq: SVector::zeros(),
        };
        let mut xs = xm;
        let mut master = TdpaMaster::new(cfg, 2, DT);
        let mut slave = TdpaSlave::new(cfg, 2, DT);
        let lag = (delay_s / DT).round() as usize;
        let mut to_slave: VecDeque<(SVector<f64, 2>, SVector<f64, 2>, Power)> = VecDeque::new();
        let mut to_master: VecDeque<Power> = VecDeque::new();
        let (mut at_slave, mut at_master) = (None, None);
        let mut r = TdpaRun {
            max_q: 0.0,
            w_min: 0.0,
            dissipated: 0.0,
            end_speed: 0.0,
        };
        let steps = (seconds / DT).round() as u64;
        for k in 0..steps {
            let t = k as f64 * DT;
            let (tm, pm) = master.step(xm.q.as_slice(), xm.dq.as_slice(), at_master.as_ref(), None);
            let (ts, ps) = slave.step(
                xs.q.as_slice(),
                xs.dq.as_slice(),
                at_slave
                    .as_ref()
                    .map(|(q, dq, p): &(SVector<f64, 2>, SVector<f64, 2>, Power)| {
                        (q.as_slice(), dq.as_slice(), p)
                    }),
            );
            let push = |t: f64, _: &SVector<f64, 2>, dq: &SVector<f64, 2>| {
                if t < 0.5 {
                    SVector::<f64, 2>::new(0.5, -0.25)
                } else {
                    -dq * 0.2
                }
            };
            let zero = |_: f64, _: &SVector<f64, 2>, _: &SVector<f64, 2>| SVector::zeros();
            to_slave.push_back((xm.q, xm.dq, pm));
            to_master.push_back(ps);
            xm = integrate(&model, &xm, t, DT, 1, &v(&tm), &push);
            xs = integrate(&model, &xs, t, DT, 1, &v(&ts), &zero);
            if to_slave.len() > lag {
                at_slave = to_slave.pop_front();
            }
            if to_master.len() > lag {
                at_master = to_master.pop_front();
            }
            let q = xm.q.abs().max().max(xs.q.abs().max());
            if !q.is_finite() {
                r.max_q = f64::INFINITY;
                break;
            }
            r.max_q = r.max_q.max(q);
            if t > seconds - 1.0 {
                r.end_speed = r.end_speed.max(xm.dq.abs().max()).max(xs.dq.abs().max());
            }
        }
        r.w_min = master.port.w_min.min(slave.port.w_min);
        r.dissipated = master
            .port
            .dissipated
            .iter()
            .chain(slave.port.dissipated.iter())
            .sum();
        r
    }

    #[test]
    fn tdpa_keeps_the_observed_energy_non_negative_and_the_bare_coupling_is_unstable() {
        // A lightly damped coupling (kd = 2; the shipped 20 damps the bare coupling's
        // runaway to |q| 5.5 rad in this test), as in Ryu et al.'s demonstrations.
        let on = TdpaConfig {
            kd: Gain::One(2.0),
            ..TdpaConfig::default()
        };
        let off = TdpaConfig {
            passivity_control: false,
            ..on.clone()
        };
        let bare = tdpa_run(&off, 0.5, 20.0);
        let tdpa = tdpa_run(&on, 0.5, 20.0);
        eprintln!(
            "0.5 s: bare coupling max |q| {:.3} rad, W min {:.4} J; with the passivity controllers max |q| {:.3} rad, W min {:.2e} J, dissipated {:.3} J, end speed {:.4} rad/s",
            bare.max_q, bare.w_min, tdpa.max_q, tdpa.w_min, tdpa.dissipated, tdpa.end_speed
        );
        assert!(
            bare.w_min < -0.1,
            "the bare coupling stayed passive: {}",
            bare.w_min
        );
        assert!(
            bare.max_q > 10.0,
            "the bare coupling stayed bounded: {}",
            bare.max_q
        );
        assert!(tdpa.w_min > -1e-9, "observed energy went to {}", tdpa.w_min);
        assert!(tdpa.max_q < 10.0, "|q| reached {}", tdpa.max_q);
        assert!(tdpa.dissipated > 0.0);
    }

    #[test]
    fn the_observer_splits_energy_by_direction() {
        let mut e = PortEnergy::default();
        let tau = Joints::from([2.0, 0.0]);
        e.add(&tau, &nalgebra::Vector2::new(1.0, 0.0), 0.5);
        e.add(&tau, &nalgebra::Vector2::new(-0.5, 0.0), 1.0);
        assert!((e.generated_j - 0.0).abs() < 1e-12);
        assert!((e.out_j - 1.0).abs() < 1e-12 && (e.in_j - 1.0).abs() < 1e-12);
        e.add(&tau, &nalgebra::Vector2::new(f64::NAN, 0.0), 1.0);
        assert!(e.generated_j.is_finite());
    }
}
