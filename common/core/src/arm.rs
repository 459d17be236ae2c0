//! Which arm a run uses, loaded once: the paper's two-link arm ([`TwoLink`], fixed sizes on
//! the stack) or any serial chain from URDF ([`ChainArm`], sizes known at run time), and a
//! side over either ([`AnySide`]) for the code that runs whatever the scenario names.
//!
//! `[robot]` ([`RobotConfig`]) names the arm: without `urdf`, the paper's arm of Table I
//! (its keys `l1_m` … `friction_nms_per_rad`); with `urdf = "PATH"` (relative to the
//! scenario file) and `tip = "LINK"`, the chain from the URDF's root (or `base`) to the tip,
//! under `gravity_mps2` (base frame; default `[0, 0, −9.81]`). A chain's controllers
//! estimate its base parameters ([`crate::robot::BaseParameters`]): θ of the logs and of
//! `controller.theta0` is that vector, in the order `teleop robot` lists.

use nalgebra::{DMatrix, DVector, Dyn, Matrix3xX, Vector3};

use crate::log::Log;
use crate::model::{RobotModel, TwoLink, TwoLinkParams};
use crate::msg::{Layout, StateSample};
use crate::robot::{Chain, RobotConfig, STANDARD_GRAVITY};
use crate::safe::SafeStats;
use crate::scenario::{Scenario, ScenarioError};
use crate::side::{Reception, RxStats, Side};
use crate::who::Role;

impl RobotConfig {
    /// Loads the arm; `base_dir` is the scenario file's directory. Errors name the key.
    pub fn load(&self, base_dir: Option<&std::path::Path>) -> Result<Arm, (&'static str, String)> {
        let Some(path) = &self.urdf else {
            if self.tip.is_some() || self.base.is_some() {
                return Err(("robot.tip", "`tip` and `base` need `robot.urdf`".into()));
            }
            if self.gravity_mps2.is_some() {
                return Err((
                    "robot.gravity_mps2",
                    "the paper's arm is horizontal (no gravity); give `robot.urdf` for an arm under gravity".into(),
                ));
            }
            self.two_link().validate()?;
            return Ok(Arm::Paper(TwoLink::new(self.two_link())));
        };
        if self.two_link() != TwoLinkParams::default() {
            return Err((
                "robot",
                "the two-link keys (l1_m … friction_nms_per_rad) describe the paper's arm; an arm from `robot.urdf` takes its values from the URDF".into(),
            ));
        }
        let Some(tip) = &self.tip else {
            return Err((
                "robot.tip",
                "an arm from `robot.urdf` needs its `tip` link".into(),
            ));
        };
        let g = self
            .gravity_mps2
            .map(Vector3::from)
            .unwrap_or(Vector3::from(STANDARD_GRAVITY));
        if !g.iter().all(|v| v.is_finite()) {
            return Err(("robot.gravity_mps2", "expected finite numbers".into()));
        }
        let full = match base_dir {
            Some(d) if path.is_relative() => d.join(path),
            _ => path.clone(),
        };
        let chain = Chain::from_urdf_file(&full, self.base.as_deref(), tip)
            .map_err(|e| ("robot.urdf", format!("{}: {e}", full.display())))?
            .with_gravity(g);
        if chain.dof() > crate::msg::MAX_JOINTS {
            return Err((
                "robot.urdf",
                format!(
                    "the chain has {} joints; at most {} are supported",
                    chain.dof(),
                    crate::msg::MAX_JOINTS
                ),
            ));
        }
        Ok(Arm::Chain(ChainArm::new(chain)))
    }
}

/// An arm from URDF as a [`RobotModel`]: its chain's dynamics, the regressors reduced to
/// its base parameters.
#[derive(Debug, Clone)]
pub struct ChainArm {
    chain: Chain,
    theta: DVector<f64>,
    friction: DMatrix<f64>,
}

impl ChainArm {
    /// The model of `chain`.
    pub fn new(chain: Chain) -> Self {
        let theta = chain.theta_base();
        let friction = DMatrix::from_diagonal(&chain.damping());
        Self {
            chain,
            theta,
            friction,
        }
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }
}

impl RobotModel for ChainArm {
    type N = Dyn;
    type P = Dyn;

    fn joints(&self) -> Dyn {
        Dyn(self.chain.dof())
    }

    fn params(&self) -> Dyn {
        Dyn(self.theta.len())
    }

    fn theta(&self) -> DVector<f64> {
        self.theta.clone()
    }

    fn inertia(&self, q: &DVector<f64>) -> DMatrix<f64> {
        self.chain.mass_matrix(q)
    }

    fn coriolis(&self, q: &DVector<f64>, dq: &DVector<f64>) -> DMatrix<f64> {
        self.chain.coriolis(q, dq)
    }

    fn gravity(&self, q: &DVector<f64>) -> DVector<f64> {
        self.chain.gravity_torque(q)
    }

    fn friction(&self) -> &DMatrix<f64> {
        &self.friction
    }

    fn regressor(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> DMatrix<f64> {
        self.chain.base_regressor(q, dq, v, a)
    }

    fn momentum_regressor(&self, q: &DVector<f64>, dq: &DVector<f64>) -> DMatrix<f64> {
        self.chain
            .base_parameters()
            .reduce(&self.chain.momentum_regressor(q, dq))
    }

    fn coriolis_t_regressor(&self, q: &DVector<f64>, dq: &DVector<f64>) -> DMatrix<f64> {
        // Y2 θ = −Cᵀ q̇ + g = −Y_c(q, q̇, q̇) θ + Y_g θ.
        let y = self.chain.gravity_regressor(q) - self.chain.coriolis_t_regressor(q, dq, dq);
        self.chain.base_parameters().reduce(&y)
    }

    fn tip(&self, q: &DVector<f64>) -> (Vector3<f64>, Matrix3xX<f64>) {
        let p = self.chain.tip_pose(q).translation;
        let j = self.chain.tip_jacobian(q);
        (p, j.fixed_rows::<3>(0).into_owned())
    }

    fn forward_dynamics(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> DVector<f64> {
        self.chain
            .forward_dynamics(q, dq, tau)
            .unwrap_or_else(|| DVector::from_element(q.len(), f64::NAN))
    }
}

/// The arm of a run, loaded (one per process: the size difference costs nothing).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum Arm {
    /// The paper's two-link arm.
    Paper(TwoLink),
    /// A chain from URDF.
    Chain(ChainArm),
}

impl Arm {
    /// Joint count.
    pub fn joints(&self) -> usize {
        match self {
            Self::Paper(_) => 2,
            Self::Chain(c) => c.chain.dof(),
        }
    }

    /// Parameter count (θ's length).
    pub fn params(&self) -> usize {
        match self {
            Self::Paper(_) => 3,
            Self::Chain(c) => c.theta.len(),
        }
    }

    /// Whether it moves in the base's x-y plane only (the logs show x, y and no z).
    pub fn planar(&self) -> bool {
        matches!(self, Self::Paper(_))
    }

    /// The true parameter vector.
    pub fn theta(&self) -> Vec<f64> {
        match self {
            Self::Paper(m) => m.theta().as_slice().to_vec(),
            Self::Chain(c) => c.theta.as_slice().to_vec(),
        }
    }

    /// The points a drawing of the arm joins, base frame, m: the base, each joint's frame
    /// origin (an arm from URDF: where consecutive joints share an origin, once), the tip.
    /// `q` has one value per joint (a shorter one: `None`).
    pub fn points(&self, q: &[f64]) -> Option<Vec<[f64; 3]>> {
        if q.len() != self.joints() {
            return None;
        }
        match self {
            Self::Paper(m) => {
                let (l1, le) = (m.params.l1_m, m.params.le_m);
                let elbow = [l1 * q[0].cos(), l1 * q[0].sin(), 0.0];
                let tip = [
                    elbow[0] + le * (q[0] + q[1]).cos(),
                    elbow[1] + le * (q[0] + q[1]).sin(),
                    0.0,
                ];
                Some(vec![[0.0; 3], elbow, tip])
            }
            Self::Chain(c) => {
                let q = DVector::from_column_slice(q);
                let mut pts: Vec<[f64; 3]> = vec![[0.0; 3]];
                let origins = c.chain.joint_origins(&q);
                let tip = c.chain.tip_pose(&q).translation;
                for p in origins.iter().chain(std::iter::once(&tip)) {
                    let p = [p.x, p.y, p.z];
                    let last = pts[pts.len() - 1];
                    let d = (0..3).map(|i| (p[i] - last[i]).powi(2)).sum::<f64>();
                    if d > 1e-18 {
                        pts.push(p);
                    }
                }
                Some(pts)
            }
        }
    }

    /// The log's columns for this arm, without a model's (a run's logs:
    /// `arm.log_layout(scn.has_model_columns())`).
    pub fn columns(&self) -> Vec<String> {
        crate::log::arm_columns(self.joints(), self.params(), self.planar())
    }

    /// The log layout of this arm, with the model's columns or not.
    pub fn log_layout(&self, model: bool) -> crate::log::Columns {
        crate::log::Columns {
            n: self.joints(),
            p: self.params(),
            planar: self.planar(),
            model,
        }
    }
}

impl Scenario {
    /// Whether this run's logs have [`crate::log::MODEL_COLUMNS`] (an `mmt` run).
    pub fn has_model_columns(&self) -> bool {
        self.controller.kind == crate::control::ControllerKind::Mmt
    }

    /// The scenario's arm's joint count (the URDF read again).
    pub fn joints(&self) -> Result<usize, ScenarioError> {
        Ok(self.arm()?.joints())
    }

    /// The scenario's arm, loaded (the URDF read and checked).
    pub fn arm(&self) -> Result<Arm, ScenarioError> {
        self.robot
            .load(self.base_dir.as_deref())
            .map_err(|(key, message)| ScenarioError::Key {
                key: key.into(),
                message,
            })
    }
}

/// A side over whichever arm the scenario names: the same [`Side`] API, dispatched once per
/// call to the arm's own fixed- or run-time-sized code.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum AnySide {
    /// The paper's arm.
    Paper(Side<TwoLink>),
    /// An arm from URDF.
    Chain(Side<ChainArm>),
}

macro_rules! each {
    ($self:expr, $s:ident => $e:expr) => {
        match $self {
            AnySide::Paper($s) => $e,
            AnySide::Chain($s) => $e,
        }
    };
}

impl AnySide {
    /// `role`'s side of `scn` on `arm` (the scenario's, [`Scenario::arm`]).
    pub fn new(scn: &Scenario, role: Role, arm: Arm) -> Self {
        match arm {
            Arm::Paper(m) => Self::Paper(Side::with_model(scn, role, m)),
            Arm::Chain(m) => Self::Chain(Side::with_model(scn, role, m)),
        }
    }

    /// Loads the scenario's arm and builds `role`'s side on it.
    pub fn of(scn: &Scenario, role: Role) -> Result<Self, ScenarioError> {
        Ok(Self::new(scn, role, scn.arm()?))
    }

    /// Master or slave.
    pub fn role(&self) -> Role {
        each!(self, s => s.role)
    }
    /// One row per step.
    pub fn log(&self) -> &Log {
        each!(self, s => &s.log)
    }
    /// One row per step, to empty.
    pub fn log_mut(&mut self) -> &mut Log {
        each!(self, s => &mut s.log)
    }
    /// Reception counters.
    pub fn rx(&self) -> RxStats {
        each!(self, s => s.rx)
    }
    /// Reception counters, to add to.
    pub fn rx_mut(&mut self) -> &mut RxStats {
        each!(self, s => &mut s.rx)
    }
    /// Time of the first non-finite state, if the plant diverged.
    pub fn diverged_at(&self) -> Option<f64> {
        each!(self, s => s.diverged_at)
    }
    /// [`Side::step_index`].
    pub fn step_index(&self) -> u64 {
        each!(self, s => s.step_index())
    }
    /// [`Side::time`].
    pub fn time(&self) -> f64 {
        each!(self, s => s.time())
    }
    /// [`Side::sample`].
    pub fn sample(&self) -> StateSample {
        each!(self, s => s.sample())
    }
    /// [`Side::layout`].
    pub fn layout(&self) -> Layout {
        each!(self, s => s.layout())
    }
    /// [`Side::joints`].
    pub fn joints(&self) -> usize {
        each!(self, s => s.joints())
    }
    /// [`Side::receive`].
    pub fn receive(&mut self, x: &StateSample) -> Reception {
        each!(self, s => s.receive(x))
    }
    /// [`Side::receive_at`].
    pub fn receive_at(&mut self, x: &StateSample, now_s: f64) -> Reception {
        each!(self, s => s.receive_at(x, now_s))
    }
    /// [`Side::incoming_bound`].
    pub fn incoming_bound(&mut self, t_s: f64, bound_s: f64) {
        each!(self, s => s.incoming_bound(t_s, bound_s))
    }
    /// [`Side::safe`].
    pub fn safe(&self) -> SafeStats {
        each!(self, s => s.safe())
    }
    /// [`Side::in_safe`].
    pub fn in_safe(&self) -> bool {
        each!(self, s => s.in_safe())
    }
    /// [`Side::remote`].
    pub fn remote(&self) -> Option<&StateSample> {
        each!(self, s => s.remote())
    }
    /// [`Side::pc_dissipated_j`].
    pub fn pc_dissipated_j(&self) -> f64 {
        each!(self, s => s.pc_dissipated_j())
    }
    /// [`Side::step`].
    pub fn step(&mut self) {
        each!(self, s => s.step())
    }
    /// [`Side::theta`].
    pub fn theta(&self) -> Vec<f64> {
        each!(self, s => s.theta())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PANDA: &str = include_str!("../../../deploy/scenarios/panda-free.toml");

    fn panda(sets: &[&str]) -> Result<Scenario, ScenarioError> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/scenarios");
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml(PANDA, &sets, "panda-free", Some(dir))
    }

    fn key_of(r: Result<Scenario, ScenarioError>) -> (String, String) {
        match r {
            Err(ScenarioError::Key { key, message }) => (key, message),
            other => panic!("expected a key error, got {other:?}"),
        }
    }

    #[test]
    fn the_drawn_chain_runs_from_the_base_to_the_tip_the_model_reports() {
        let scn = panda(&[]).expect("panda");
        let arm = scn.arm().expect("arm");
        let Arm::Chain(c) = &arm else {
            panic!("a chain")
        };
        let mut rng = crate::rng::Rng::new(7);
        for _ in 0..20 {
            let q: Vec<f64> = (0..7).map(|_| 4.0 * rng.uniform() - 2.0).collect();
            let pts = arm.points(&q).expect("points");
            let (tip, _) = c.tip(&DVector::from_column_slice(&q));
            let last = pts[pts.len() - 1];
            assert!(
                (0..3).all(|i| (last[i] - tip[i]).abs() < 1e-12),
                "{last:?} {tip:?}"
            );
            assert_eq!(pts[0], [0.0; 3]);
            // The Panda's joints 1-2, 3-4 (at q = 0 no), 5-6 share origins: fewer points
            // than joints + 2, and no two consecutive ones equal.
            assert!(pts.len() <= 9 && pts.len() >= 4, "{}", pts.len());
            assert!(pts.windows(2).all(|w| w[0] != w[1]));
        }
        assert!(arm.points(&[0.0; 6]).is_none());
        let paper = Scenario::load(None, &[])
            .expect("paper")
            .arm()
            .expect("arm");
        let q = [0.3, -1.1];
        let pts = paper.points(&q).expect("points");
        let Arm::Paper(m) = &paper else {
            panic!("paper")
        };
        let (tip, _) = m.tip(&nalgebra::Vector2::new(q[0], q[1]));
        assert_eq!(pts.len(), 3);
        assert!((pts[2][0] - tip.x).abs() < 1e-12 && (pts[2][1] - tip.y).abs() < 1e-12);
    }

    #[test]
    fn a_wrong_robot_is_an_error_that_names_its_key_and_element() {
        for (sets, key, says) in [
            (
                vec!["robot.urdf=\"nowhere.urdf\""],
                "robot.urdf",
                "nowhere.urdf",
            ),
            (
                vec!["robot.tip=\"panda_link99\""],
                "robot.urdf",
                "panda_link99",
            ),
            (
                vec!["robot.base=\"panda_link3\"", "robot.tip=\"panda_link1\""],
                "robot.urdf",
                "panda_link1",
            ),
            (vec!["robot.l1_m=2.0"], "robot", "two-link keys"),
            (
                vec!["robot.gravity_mps2=[0.0, 0.0, nan]"],
                "robot.gravity_mps2",
                "finite",
            ),
            (
                vec!["master.q0_deg=[0.0, 0.0]"],
                "master.q0_deg",
                "7 numbers",
            ),
            (
                vec!["controller.k=[1.0, 2.0]"],
                "controller.k",
                "7 (one per joint)",
            ),
            (
                vec!["controller.theta0_scale=1.5"],
                "controller.theta0_scale",
                "[0, 1)",
            ),
            (
                vec!["slave.wall.normal=[0.0, 0.0, 1.0]"],
                "slave.wall.point_m",
                "point_m",
            ),
            (
                vec![
                    "slave.wall.point_m=[0.0, 0.0, 0.0]",
                    "slave.wall.normal=[0.0, 0.0, 0.0]",
                ],
                "slave.wall.normal",
                "non-zero",
            ),
            (
                vec!["controller.kind=\"wave\"", "controller.wave.b=[1.0, 2.0]"],
                "controller.wave.b",
                "7 (one per joint)",
            ),
        ] {
            let (k, m) = key_of(panda(&sets));
            assert_eq!(k, key, "{sets:?}: {m}");
            assert!(m.contains(says), "{sets:?}: {m}");
        }
        // θ̂0 given explicitly must have one value per base parameter.
        let s = panda(&[]).expect("the shipped scenario");
        let p = s.arm().expect("loads").params();
        let (k, m) = key_of(
            panda(&["controller.theta0=[1.0, 2.0, 3.0]"]).and_then(|mut s| {
                s.controller.theta0_scale = None;
                s.validate().map(|_| s)
            }),
        );
        assert_eq!(k, "controller.theta0");
        assert!(m.contains(&format!("{p} numbers")), "{m}");
        // The paper's arm refuses the keys of an arm from URDF.
        let (k, _) = key_of(Scenario::load(None, &["robot.tip=\"ee\"".into()]));
        assert_eq!(k, "robot.tip");
        let (k, _) = key_of(Scenario::load(
            None,
            &["robot.gravity_mps2=[0.0, -9.81, 0.0]".into()],
        ));
        assert_eq!(k, "robot.gravity_mps2");
    }

    #[test]
    fn the_panda_runs_and_its_perturbed_estimate_is_seeded() {
        let s = panda(&["duration_s=0.3"]).expect("scenario");
        let arm = s.arm().expect("loads");
        assert_eq!((arm.joints(), arm.params(), arm.planar()), (7, 39, false));
        let out = crate::sim::run(&s).expect("runs");
        let cols = arm.columns();
        assert_eq!(out.slave.log.header(), cols.as_slice());
        assert_eq!(out.slave.log.rows(), 300);
        assert!(out.summary.diverged_at_s.is_none());
        // θ̂0: each base parameter off by at most 40 %, the same for the same seed, and
        // other for another.
        let theta = arm.theta();
        let row = out.slave.log.row(0);
        let at = out.slave.log.index("theta1").expect("theta1");
        let th0: Vec<f64> = row[at..at + theta.len()].to_vec();
        for (e, t) in th0.iter().zip(&theta) {
            assert!((e - t).abs() <= 0.4 * t.abs() + 1e-15, "{e} vs {t}");
        }
        assert!(th0
            .iter()
            .zip(&theta)
            .any(|(e, t)| (e - t).abs() > 0.01 * t.abs()));
        let again = crate::sim::run(&s).expect("runs");
        assert_eq!(again.slave.log.row(0), row);
        let other = panda(&["duration_s=0.3", "seed=2"]).expect("scenario");
        let other = crate::sim::run(&other).expect("runs");
        assert_ne!(&other.slave.log.row(0)[at..at + theta.len()], &th0[..]);
    }
}
