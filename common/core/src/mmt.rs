//! Model-mediated teleoperation (`controller.kind = "mmt"`, `[controller.mmt]`): the
//! master touches a local model of the slave's environment instead of the delayed force.
//!
//! - The slave estimates the plane it touches ([`PlaneEstimator`]): whenever its tip force
//!   sensor reads more than `contact_threshold_n`, the normal is the direction of the
//!   force summed over contact (frictionless contact pushes along the normal) and recursive
//!   least squares with forgetting fits f_n = k (d − n·p) − b n·v to the normal force f_n,
//!   the tip position p and velocity v. It sends its estimate (normal, d, k, b) with every
//!   sample ([`Port::Model`]); until `min_samples` contact samples it sends no model.
//! - The master renders the newest estimate it received to the operator as a push-only
//!   spring–damper wall, F = n·max(0, k δ − b n·v), δ = d − n·p. A new estimate moves the
//!   rendered plane toward its offset at most `surface_speed_m_s`, and a first model whose
//!   plane lies behind the master's tip starts at the tip: the operator never feels a step.
//!   Its samples carry the model it rendered at that step.
//! - The slave tracks the master's delayed position with a joint-space impedance,
//!   τ = kp (q_m − q_s) + kd (q̇_m − q̇_s), plus, when the master's sample carries a model,
//!   the force the operator felt there, pushed into the wall (τ += −Jᵀ F_model(p_m, v_m)):
//!   in contact the slave presses as hard as the operator did. In free motion (no model)
//!   it is position tracking; without a remote sample, local damping −kd q̇.
//!
//! Both sides compensate gravity with the arm's own model and the master adds
//! `master_damping`; nothing is adapted. No loop closes through the delay in free motion:
//! the master feeds nothing back but the model.

use crate::gain::Gain;
use crate::model::{ArmDims, JVec, RobotModel};
use crate::msg::{Model, Port, StateSample};
use nalgebra::{DefaultAllocator, Matrix3, Vector3, U1};
use serde::{Deserialize, Serialize};

/// `[controller.mmt]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MmtConfig {
    /// The slave's stiffness toward the master's delayed position, N·m/rad (per joint).
    pub kp: Gain,
    /// The slave's damping on the velocity difference, N·m·s/rad (per joint).
    pub kd: Gain,
    /// The master's own damping, N·m·s/rad (per joint).
    pub master_damping: Gain,
    /// Whether the slave adds the force the operator felt on the model (off: impedance
    /// tracking only).
    pub force_feedforward: bool,
    /// The estimator's forgetting factor λ, in (0, 1] (1: no forgetting).
    pub forgetting: f64,
    /// Contact: a tip force above this, N.
    pub contact_threshold_n: f64,
    /// Contact samples before the slave sends a model.
    pub min_samples: u32,
    /// Fastest the master's rendered plane moves toward a new estimate, m/s.
    pub surface_speed_m_s: f64,
}

/// The shipped gains, chosen by the one rule (docs/controllers.md, "Controller gains").
impl Default for MmtConfig {
    fn default() -> Self {
        Self {
            kp: Gain::One(200.0),
            kd: Gain::One(80.0),
            master_damping: Gain::One(0.0),
            force_feedforward: true,
            forgetting: 0.999,
            contact_threshold_n: 1.0,
            min_samples: 50,
            surface_speed_m_s: 0.05,
        }
    }
}

impl MmtConfig {
    /// Checks the constants that are not per-joint gains: what
    /// [`crate::scenario::Scenario::validate`] asks of `[controller.mmt]`.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.forgetting > 0.0 && self.forgetting <= 1.0) {
            return Err((
                "controller.mmt.forgetting",
                format!("expected a number in (0, 1], got {}", self.forgetting),
            ));
        }
        for (key, v) in [
            (
                "controller.mmt.contact_threshold_n",
                self.contact_threshold_n,
            ),
            ("controller.mmt.surface_speed_m_s", self.surface_speed_m_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, format!("expected a positive number, got {v}")));
            }
        }
        if self.min_samples == 0 {
            return Err((
                "controller.mmt.min_samples",
                "expected at least 1 contact sample".into(),
            ));
        }
        Ok(())
    }
}

/// The push-only spring–damper force of plane `m` on a tip at `p` moving at `v`, N
/// (zero for no model or outside the plane).
pub fn model_force(m: &Model, p: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    if !usable(m) {
        return Vector3::zeros();
    }
    let n = Vector3::from(m.normal);
    let depth = m.d_m - n.dot(p);
    if depth <= 0.0 {
        return Vector3::zeros();
    }
    let f = m.k_n_per_m * depth - m.b_ns_per_m * n.dot(v);
    if f > 0.0 {
        n * f
    } else {
        Vector3::zeros()
    }
}

/// Whether a received model may be rendered: a positive stiffness, a non-negative
/// damping, a unit normal, finite values (docs/wire-format.md, `Model`).
pub fn usable(m: &Model) -> bool {
    m.is_some() && m.b_ns_per_m >= 0.0 && m.values().iter().all(|v| v.is_finite())
}

/// Recursive least squares on the slave's force sensor: the plane it touches.
#[derive(Debug, Clone)]
pub struct PlaneEstimator {
    forgetting: f64,
    threshold: f64,
    min_samples: u32,
    /// Σ F over the contact samples: its direction is the normal.
    force_sum: Vector3<f64>,
    /// The reference offset n·p at the first contact sample (the regressor is centred on
    /// it, so the offset is not lost against a 2 m lever).
    c: Option<f64>,
    /// θ = [k (d − c), k, b].
    theta: Vector3<f64>,
    p: Matrix3<f64>,
    samples: u32,
    /// The estimate as of the last sample taken ([`PlaneEstimator::model`]).
    current: Model,
}

impl PlaneEstimator {
    /// An estimator with `cfg`'s forgetting, threshold and sample count; nothing seen.
    pub fn new(cfg: &MmtConfig) -> Self {
        Self {
            forgetting: cfg.forgetting,
            threshold: cfg.contact_threshold_n,
            min_samples: cfg.min_samples,
            force_sum: Vector3::zeros(),
            c: None,
            theta: Vector3::zeros(),
            p: Matrix3::from_diagonal(&Vector3::new(1e4, 1e12, 1e8)),
            samples: 0,
            current: Model::NONE,
        }
    }

    /// Contact samples taken so far.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Takes one measurement: the tip at `p` moving at `v` under the environment's force
    /// `f` (base frame). Below the threshold (free motion) or non-finite: nothing.
    pub fn observe(&mut self, p: &Vector3<f64>, v: &Vector3<f64>, f: &Vector3<f64>) {
        let mag = f.norm();
        let finite = p.iter().chain(v.iter()).all(|x| x.is_finite());
        if !(mag.is_finite() && mag > self.threshold && finite) {
            return;
        }
        self.force_sum += f;
        let n = self.force_sum.normalize();
        let c = *self.c.get_or_insert(n.dot(p));
        let phi = Vector3::new(1.0, -(n.dot(p) - c), -n.dot(v));
        let y = n.dot(f);
        let pphi = self.p * phi;
        let gain = pphi / (self.forgetting + phi.dot(&pphi));
        self.theta += gain * (y - phi.dot(&self.theta));
        let p = (self.p - gain * pphi.transpose()) / self.forgetting;
        self.p = (p + p.transpose()) * 0.5;
        self.samples += 1;
        self.current = self.estimate();
    }

    /// The estimate, or [`Model::NONE`] before `min_samples` contact samples or while the
    /// stiffness estimate is not positive (it changes only when a contact sample is taken).
    pub fn model(&self) -> Model {
        self.current
    }

    /// [`PlaneEstimator::model`] from the state.
    fn estimate(&self) -> Model {
        let (Some(c), k) = (self.c, self.theta[1]) else {
            return Model::NONE;
        };
        if self.samples < self.min_samples || !(k > 0.0 && k.is_finite()) {
            return Model::NONE;
        }
        Model {
            normal: self.force_sum.normalize().into(),
            d_m: c + self.theta[0] / k,
            k_n_per_m: k,
            b_ns_per_m: self.theta[2].max(0.0),
        }
    }
}

/// A tip's position, velocity and 3×N linear Jacobian.
type Tip<N> = (
    Vector3<f64>,
    Vector3<f64>,
    nalgebra::OMatrix<f64, nalgebra::U3, N>,
);

/// The tip's position and velocity at `q`, `dq`.
fn tip_state<M: RobotModel>(model: &M, q: &JVec<M::N>, dq: &JVec<M::N>) -> Tip<M::N>
where
    DefaultAllocator: ArmDims<M::N, M::P>,
{
    let (p, j) = model.tip(q);
    let v = &j * dq;
    (p, v, j)
}

/// The master's end: renders the slave's newest estimate.
#[derive(Debug, Clone)]
pub struct MmtMaster {
    damping: Vec<f64>,
    speed: f64,
    dt: f64,
    /// The plane rendered now ([`Model::NONE`] until the first usable estimate).
    rendered: Model,
}

impl MmtMaster {
    /// The master of `cfg` for an arm of `joints` joints stepped every `dt` s.
    pub fn new(cfg: &MmtConfig, joints: usize, dt: f64) -> Self {
        Self {
            damping: (0..joints).map(|j| cfg.master_damping.get(j)).collect(),
            speed: cfg.surface_speed_m_s,
            dt,
            rendered: Model::NONE,
        }
    }

    /// The plane rendered now.
    pub fn rendered(&self) -> Model {
        self.rendered
    }

    /// Moves the rendered plane toward `target` (a usable estimate) with the tip at `p`.
    fn follow(&mut self, target: &Model, p: &Vector3<f64>) {
        let n = Vector3::from(target.normal);
        let d = if usable(&self.rendered) {
            let step = self.speed * self.dt;
            self.rendered.d_m + (target.d_m - self.rendered.d_m).clamp(-step, step)
        } else {
            // The first model: a plane behind the tip starts at the tip.
            target.d_m.min(n.dot(p))
        };
        self.rendered = Model { d_m: d, ..*target };
    }
}

impl MmtMaster {
    /// One step at `q`, `dq` with the remote sample `remote`: the torque, and the plane
    /// rendered (what this step's sample carries).
    pub fn step<M: RobotModel>(
        &mut self,
        model: &M,
        q: &JVec<M::N>,
        dq: &JVec<M::N>,
        remote: Option<&StateSample>,
    ) -> (JVec<M::N>, Model)
    where
        DefaultAllocator: ArmDims<M::N, M::P>,
    {
        let (p, v, j) = tip_state(model, q, dq);
        if let Some(Port::Model(m)) = remote.map(|r| r.port) {
            if usable(&m) {
                self.follow(&m, &p);
            }
        }
        let f = model_force(&self.rendered, &p, &v);
        let mut tau = model.gravity(q) + model.tip_torque(&j, &f);
        for (i, t) in tau.iter_mut().enumerate() {
            *t -= self.damping[i] * dq[i];
        }
        (tau, self.rendered)
    }
}

/// The slave's end: estimates the plane, tracks the master.
#[derive(Debug, Clone)]
pub struct MmtSlave {
    kp: Vec<f64>,
    kd: Vec<f64>,
    feedforward: bool,
    /// The plane estimator.
    pub estimator: PlaneEstimator,
}

impl MmtSlave {
    /// The slave of `cfg` for an arm of `joints` joints.
    pub fn new(cfg: &MmtConfig, joints: usize) -> Self {
        Self {
            kp: (0..joints).map(|j| cfg.kp.get(j)).collect(),
            kd: (0..joints).map(|j| cfg.kd.get(j)).collect(),
            feedforward: cfg.force_feedforward,
            estimator: PlaneEstimator::new(cfg),
        }
    }
}

impl MmtSlave {
    /// One step at `q`, `dq` with the tip force sensor reading `force` and the remote
    /// sample `remote`: the torque, and the estimate (what this step's sample carries).
    pub fn step<M: RobotModel>(
        &mut self,
        model: &M,
        q: &JVec<M::N>,
        dq: &JVec<M::N>,
        force: &Vector3<f64>,
        remote: Option<&StateSample>,
    ) -> (JVec<M::N>, Model)
    where
        DefaultAllocator: ArmDims<M::N, M::P>,
    {
        let n = model.joints();
        let (p, v, j) = tip_state(model, q, dq);
        self.estimator.observe(&p, &v, force);
        let mut tau = model.gravity(q);
        match remote {
            Some(r) => {
                let qm = JVec::<M::N>::from_fn_generic(n, U1, |i, _| r.q[i]);
                let dqm = JVec::<M::N>::from_fn_generic(n, U1, |i, _| r.dq[i]);
                for i in 0..tau.len() {
                    tau[i] += self.kp[i] * (qm[i] - q[i]) + self.kd[i] * (dqm[i] - dq[i]);
                }
                if let (true, Port::Model(m)) = (self.feedforward, r.port) {
                    let (pm, vm, _) = tip_state(model, &qm, &dqm);
                    let f = model_force(&m, &pm, &vm);
                    tau -= model.tip_torque(&j, &f);
                }
            }
            None => {
                for i in 0..tau.len() {
                    tau[i] -= self.kd[i] * dq[i];
                }
            }
        }
        (tau, self.estimator.model())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The estimator recovers a plane's offset, stiffness and damping from noiseless
    /// contact samples of a tip pressing and sliding on it.
    #[test]
    fn the_estimator_recovers_the_plane_it_is_pressed_against() {
        let (d, k, b) = (-2.232, 1e4, 100.0);
        let n = Vector3::new(0.0, -1.0, 0.0);
        let mut est = PlaneEstimator::new(&MmtConfig::default());
        assert_eq!(est.model(), Model::NONE);
        for i in 0..2000 {
            let t = i as f64 * 1e-3;
            // Penetration 2..8 mm, varying; sliding along x.
            let depth = 5e-3 + 3e-3 * (7.0 * t).sin();
            let ddepth = 3e-3 * 7.0 * (7.0 * t).cos();
            let p = Vector3::new(1.0 - 0.1 * t, 2.232 + depth, 0.0);
            let vel = Vector3::new(-0.1, ddepth, 0.0);
            let f = n * (k * (d - n.dot(&p)) - b * n.dot(&vel));
            est.observe(&p, &vel, &f);
        }
        let m = est.model();
        assert!(usable(&m), "{m:?}");
        assert!((m.d_m - d).abs() < 1e-6, "{m:?}");
        assert!((m.k_n_per_m - k).abs() / k < 1e-4, "{m:?}");
        assert!((m.b_ns_per_m - b).abs() < 0.1, "{m:?}");
        assert!((Vector3::from(m.normal) - n).norm() < 1e-12);
    }

    #[test]
    fn free_motion_gives_no_model_and_the_rendered_force_only_pushes() {
        let mut est = PlaneEstimator::new(&MmtConfig::default());
        let z = Vector3::zeros();
        for _ in 0..100 {
            est.observe(&z, &z, &Vector3::new(0.0, 0.5, 0.0));
        }
        assert_eq!(est.samples(), 0);
        assert_eq!(est.model(), Model::NONE);
        let m = Model {
            normal: [0.0, -1.0, 0.0],
            d_m: -2.0,
            k_n_per_m: 1000.0,
            b_ns_per_m: 10.0,
        };
        // 1 cm in: 10 N outward; outside: nothing; pulled out fast: nothing (no pull).
        let inside = Vector3::new(0.0, 2.01, 0.0);
        assert!((model_force(&m, &inside, &z) - Vector3::new(0.0, -10.0, 0.0)).norm() < 1e-9);
        assert_eq!(model_force(&m, &Vector3::new(0.0, 1.99, 0.0), &z), z);
        assert_eq!(model_force(&m, &inside, &Vector3::new(0.0, -2.0, 0.0)), z);
        // A model that is no model renders nothing.
        let bad = Model {
            normal: [0.0, -2.0, 0.0],
            ..m
        };
        assert_eq!(model_force(&bad, &inside, &z), z);
    }

    #[test]
    fn bad_constants_are_errors_that_name_their_key() {
        let bad = |f: &dyn Fn(&mut MmtConfig)| {
            let mut c = MmtConfig::default();
            f(&mut c);
            c.validate().expect_err("refused").0
        };
        assert_eq!(bad(&|c| c.forgetting = 0.0), "controller.mmt.forgetting");
        assert_eq!(bad(&|c| c.forgetting = 1.5), "controller.mmt.forgetting");
        assert_eq!(
            bad(&|c| c.contact_threshold_n = f64::NAN),
            "controller.mmt.contact_threshold_n"
        );
        assert_eq!(
            bad(&|c| c.surface_speed_m_s = 0.0),
            "controller.mmt.surface_speed_m_s"
        );
        assert_eq!(bad(&|c| c.min_samples = 0), "controller.mmt.min_samples");
        assert!(MmtConfig::default().validate().is_ok());
    }

    #[test]
    fn the_master_never_feels_a_step_when_a_model_arrives() {
        let mut master = MmtMaster::new(&MmtConfig::default(), 2, 1e-3);
        let target = Model {
            normal: [0.0, -1.0, 0.0],
            d_m: -2.232,
            k_n_per_m: 1e4,
            b_ns_per_m: 0.0,
        };
        // The tip is 4 cm behind the plane: the rendered plane starts at the tip ...
        let tip = Vector3::new(0.0, 2.272, 0.0);
        master.follow(&target, &tip);
        assert!((master.rendered().d_m - (-2.272)).abs() < 1e-12);
        assert_eq!(
            model_force(&master.rendered(), &tip, &Vector3::zeros()),
            Vector3::zeros()
        );
        // ... and moves toward the estimate at 5 cm/s: 0.5 s to cover 2.5 cm.
        for _ in 0..500 {
            master.follow(&target, &tip);
        }
        assert!(
            (master.rendered().d_m - (-2.247)).abs() < 1e-9,
            "{:?}",
            master.rendered()
        );
    }
}
