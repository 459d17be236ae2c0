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
//! p_s)/b with p_s = ∫F_s, which a held or lost sample only delays; absolute positions in
//! U_m also close the initial offset. [`WaveDrift::Integrals`] switches it on.
//!
//! **The passivity observer** ([`PortEnergy`]; Hannaford & Ryu 2002) integrates the power
//! a port exchanges with its arm. For any controller, the *port torque* is the part of the
//! torque that the remote side sets (the coupling), and `generated_j` = ∫ τ_port·q̇ dt the
//! energy the channel delivered to the arm through that port: a passive channel never
//! delivers, over both ports, more than it was given.

use nalgebra::SVector;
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
    /// Wave impedance b per joint, N·m·s/rad.
    pub b: [f64; 2],
    /// Position-drift correction.
    pub drift: WaveDrift,
    /// The slave's local controller: position gain, N·m/rad.
    pub kp: f64,
    /// The slave's local controller: velocity gain, N·m·s/rad.
    pub kd: f64,
}

impl Default for WaveConfig {
    fn default() -> Self {
        Self {
            b: [5.0, 2.0],
            drift: WaveDrift::Integrals,
            kp: 150.0,
            kd: 20.0,
        }
    }
}

/// A wave, its integral and its energy, per joint (what one side sends the other).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wave {
    /// The wave u (forward) or v (returned).
    pub w: [f64; 2],
    /// Its integral U or V since the start.
    pub int: [f64; 2],
    /// The energy it carried since the start, ½∫w² dt, J.
    pub energy: [f64; 2],
}

/// Time over which a rebuilt wave closes its gap to the received integral, s.
const REBUILD_S: f64 = 0.2;

/// Rebuilds a wave from the received integrals without ever releasing more wave energy
/// than the sender put in (the energy-limited reconstruction of Niemeyer & Slotine 2004):
/// each step the rebuilt wave closes the gap between the received integral and its own,
/// as fast as the energy received and not yet spent allows. A held or lost sample then
/// only delays the integral; what it carried comes out later, never twice.
#[derive(Debug, Clone, Copy, Default)]
struct Rebuild {
    int: [f64; 2],
    spent: [f64; 2],
}

impl Rebuild {
    fn step(&mut self, rx: &Wave, dt: f64) -> Wave {
        let mut out = Wave::default();
        for j in 0..2 {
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
    pub tau: SVector<f64, 2>,
    /// The wave to send.
    pub out: Wave,
    /// The port's force on the arm (master −F_m, slave F_s), N·m: see [`PortEnergy`].
    pub port_tau: SVector<f64, 2>,
}

/// The incoming wave a side uses this step: as received (plain), or rebuilt from the
/// received integrals (wave integrals); zero before the first.
fn incoming(drift: WaveDrift, rebuild: &mut Rebuild, remote: Option<&Wave>, dt: f64) -> Wave {
    match (drift, remote) {
        (_, None) => Wave::default(),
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
    q0: Option<[f64; 2]>,
    rebuild: Rebuild,
    /// What has been sent: the integral and the energy of u_m.
    sent: Wave,
}

impl WaveMaster {
    /// A master stepping every `dt`.
    pub fn new(cfg: &WaveConfig, dt: f64) -> Self {
        Self {
            cfg: cfg.clone(),
            dt,
            q0: None,
            rebuild: Rebuild::default(),
            sent: Wave::default(),
        }
    }

    /// One step at (q, q̇) with the newest returned wave (`None` before the first: v = 0).
    pub fn step(
        &mut self,
        q: &SVector<f64, 2>,
        dq: &SVector<f64, 2>,
        remote: Option<&Wave>,
    ) -> WaveOutput {
        let q0 = *self.q0.get_or_insert([q[0], q[1]]);
        let v = incoming(self.cfg.drift, &mut self.rebuild, remote, self.dt);
        let mut tau = SVector::<f64, 2>::zeros();
        for j in 0..2 {
            let b = self.cfg.b[j];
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
    /// Position at the first wave (wave integrals are relative to it).
    q0: [f64; 2],
    /// Desired position q_sd (plain waves: the integral of q̇_sd; `None` before the first
    /// wave, when the slave holds where it is).
    q_sd: Option<[f64; 2]>,
    /// p_s = ∫F_s dt since the first wave.
    p: [f64; 2],
    rebuild: Rebuild,
    /// What has been sent: the integral and the energy of v_s.
    sent: Wave,
}

impl WaveSlave {
    /// A slave stepping every `dt`.
    pub fn new(cfg: &WaveConfig, dt: f64) -> Self {
        Self {
            cfg: cfg.clone(),
            dt,
            q0: [0.0; 2],
            q_sd: None,
            p: [0.0; 2],
            rebuild: Rebuild::default(),
            sent: Wave::default(),
        }
    }

    /// The desired position the local controller tracks, if a wave has come.
    pub fn desired(&self) -> Option<[f64; 2]> {
        self.q_sd
    }

    /// One step at (q, q̇) with the newest incoming wave (`None` before the first: the
    /// slave damps its own motion and returns v = 0).
    pub fn step(
        &mut self,
        q: &SVector<f64, 2>,
        dq: &SVector<f64, 2>,
        remote: Option<&Wave>,
    ) -> WaveOutput {
        let (kp, kd) = (self.cfg.kp, self.cfg.kd);
        if remote.is_none() {
            return WaveOutput {
                tau: -dq * kd,
                out: self.sent,
                port_tau: SVector::zeros(),
            };
        }
        let u = incoming(self.cfg.drift, &mut self.rebuild, remote, self.dt);
        if self.q_sd.is_none() {
            self.q0 = [q[0], q[1]];
        }
        let mut q_sd = self.q_sd.unwrap_or([q[0], q[1]]);
        let mut tau = SVector::<f64, 2>::zeros();
        for j in 0..2 {
            let b = self.cfg.b[j];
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

/// The passivity observer of one port: the energy the channel delivered to the arm
/// through it, ∫ τ_port·q̇ dt, split into what it gave (power > 0) and took.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PortEnergy {
    /// ∫ τ_port·q̇ dt: energy delivered to the arm (net), J.
    pub generated_j: f64,
    /// Of it, the steps where the port delivered energy, J (≥ 0).
    pub out_j: f64,
    /// The steps where the port absorbed energy, J (≥ 0).
    pub in_j: f64,
}

impl PortEnergy {
    /// Adds one step of length `dt` with port torque `tau` and joint velocity `dq`.
    pub fn add(&mut self, tau: &SVector<f64, 2>, dq: &SVector<f64, 2>, dt: f64) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{RobotModel, TwoLink};
    use crate::plant::{integrate, ArmState};
    use std::collections::VecDeque;

    const DT: f64 = 1e-3;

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
                if k % self.hold == 0 {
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
        let mut master = WaveMaster::new(cfg, DT);
        let mut slave = WaveSlave::new(cfg, DT);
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
            let om = master.step(&xm.q, &xm.dq, in_m.as_ref());
            let os = slave.step(&xs.q, &xs.dq, in_s.as_ref());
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
            xm = integrate::<2, 3, _, _>(&model, &xm, t, DT, 1, &om.tau, &push);
            xs = integrate::<2, 3, _, _>(&model, &xs, t, DT, 1, &os.tau, &zero);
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
        if let (Some(a), Some(b)) = (in_s, in_m) {
            eprintln!(
                "  slave rebuild int {:?} rx int {:?} energy left {:?}; master rebuild int {:?} rx int {:?} left {:?}",
                slave.rebuild.int,
                a.int,
                [a.energy[0] - slave.rebuild.spent[0], a.energy[1] - slave.rebuild.spent[1]],
                master.rebuild.int,
                b.int,
                [b.energy[0] - master.rebuild.spent[0], b.energy[1] - master.rebuild.spent[1]]
            );
        }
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

    fn cfg(drift: WaveDrift) -> WaveConfig {
        WaveConfig {
            drift,
            ..WaveConfig::default()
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
        // 0.5 s each way, the waves held at 10 Hz (a rate-limited link).
        let plain = run(&cfg(WaveDrift::None), 0.5, 100, 20.0, 0.0, 12.0, 0.3);
        let integrals = run(&cfg(WaveDrift::Integrals), 0.5, 100, 20.0, 0.0, 12.0, 0.3);
        assert!(
            plain.end_error > 0.1,
            "plain waves: end error {} rad",
            plain.end_error
        );
        assert!(
            integrals.end_error < 0.01,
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

    #[test]
    fn the_observer_splits_energy_by_direction() {
        let mut e = PortEnergy::default();
        let tau = SVector::<f64, 2>::new(2.0, 0.0);
        e.add(&tau, &nalgebra::Vector2::new(1.0, 0.0), 0.5);
        e.add(&tau, &nalgebra::Vector2::new(-0.5, 0.0), 1.0);
        assert!((e.generated_j - 0.0).abs() < 1e-12);
        assert!((e.out_j - 1.0).abs() < 1e-12 && (e.in_j - 1.0).abs() < 1e-12);
        e.add(&tau, &nalgebra::Vector2::new(f64::NAN, 0.0), 1.0);
        assert!(e.generated_j.is_finite());
    }
}
