//! A two-joint [`Chain`] as the plant of today's planar runs: [`PlanarChain`] gives the
//! per-tick core ([`crate::side::Side::with_model`]) the chain's own M(q), C(q, q̇), g(q),
//! damping, tip position and Jacobian (in the base's x-y plane) through
//! [`RobotModel`], while the controllers keep the two-link regressor and θ of
//! [`TwoLink`] (the paper's parameterisation, which the chain's base parameters do not
//! follow). It is how the general dynamics are checked against the hand-written arm on
//! whole runs: the paper's scenarios with `deploy/robots/two-link/two_link.urdf` as the
//! plant reproduce today's joint logs (`the_general_dynamics_reproduce_the_paper_runs`).

use nalgebra::{DVector, SMatrix, SVector, Vector3, U2, U3};

use super::Chain;
use crate::model::{RobotModel, TwoLink};

type V2 = SVector<f64, 2>;

/// A two-joint chain moving in its base's x-y plane, with a [`TwoLink`]'s regressor.
#[derive(Debug, Clone)]
pub struct PlanarChain {
    chain: Chain,
    arm: TwoLink,
    friction: SMatrix<f64, 2, 2>,
}

impl PlanarChain {
    /// `chain` as the plant, `arm` for θ and the regressors; `None` unless the chain has
    /// exactly two joints.
    pub fn new(chain: Chain, arm: TwoLink) -> Option<Self> {
        (chain.dof() == 2).then(|| {
            let dmp = chain.damping();
            let friction = SMatrix::<f64, 2, 2>::from_diagonal(&V2::new(dmp[0], dmp[1]));
            Self {
                chain,
                arm,
                friction,
            }
        })
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }
}

fn d(v: &V2) -> DVector<f64> {
    DVector::from_column_slice(v.as_slice())
}

impl RobotModel for PlanarChain {
    type N = U2;
    type P = U3;

    fn joints(&self) -> U2 {
        U2
    }

    fn params(&self) -> U3 {
        U3
    }

    fn planar(&self) -> bool {
        true
    }

    fn theta(&self) -> Vector3<f64> {
        self.arm.theta()
    }

    fn inertia(&self, q: &V2) -> SMatrix<f64, 2, 2> {
        let m = self.chain.mass_matrix(&d(q));
        SMatrix::<f64, 2, 2>::from_fn(|i, j| m[(i, j)])
    }

    fn coriolis(&self, q: &V2, dq: &V2) -> SMatrix<f64, 2, 2> {
        let c = self.chain.coriolis(&d(q), &d(dq));
        SMatrix::<f64, 2, 2>::from_fn(|i, j| c[(i, j)])
    }

    fn friction(&self) -> &SMatrix<f64, 2, 2> {
        &self.friction
    }

    fn regressor(&self, q: &V2, dq: &V2, v: &V2, a: &V2) -> SMatrix<f64, 2, 3> {
        self.arm.regressor(q, dq, v, a)
    }

    fn momentum_regressor(&self, q: &V2, dq: &V2) -> SMatrix<f64, 2, 3> {
        self.arm.momentum_regressor(q, dq)
    }

    fn coriolis_t_regressor(&self, q: &V2, dq: &V2) -> SMatrix<f64, 2, 3> {
        self.arm.coriolis_t_regressor(q, dq)
    }

    fn tip(&self, q: &V2) -> (Vector3<f64>, SMatrix<f64, 3, 2>) {
        let p = self.chain.tip_pose(&d(q)).translation;
        let j = self.chain.tip_jacobian(&d(q));
        (
            Vector3::new(p[0], p[1], 0.0),
            SMatrix::<f64, 3, 2>::from_fn(|r, c| if r < 2 { j[(r, c)] } else { 0.0 }),
        )
    }

    fn tip_torque(&self, j: &SMatrix<f64, 3, 2>, f: &Vector3<f64>) -> V2 {
        crate::model::planar_tip_torque(j, f)
    }

    /// The chain's own forward dynamics (Cholesky of its M; gravity and damping
    /// included): `M q̈ = τ − C q̇ − g − D q̇`.
    fn forward_dynamics(&self, q: &V2, dq: &V2, tau: &V2) -> V2 {
        match self.chain.forward_dynamics(&d(q), &d(dq), &d(tau)) {
            Some(a) => V2::new(a[0], a[1]),
            None => V2::repeat(f64::NAN),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::sim::{run, run_with_plants};

    const TWO_LINK: &str = include_str!("../../../../deploy/robots/two-link/two_link.urdf");

    /// The largest joint-angle difference between two runs' logs, rad, and the rows.
    fn worst_q(a: &crate::log::Log, b: &crate::log::Log) -> (f64, usize) {
        let col = |l: &crate::log::Log, c: &str| l.column(c).expect("a joint-angle column");
        let (qa, qb, ra, rb) = (col(a, "q1"), col(b, "q1"), col(a, "q2"), col(b, "q2"));
        assert_eq!(qa.len(), qb.len());
        let w = qa
            .iter()
            .zip(&qb)
            .chain(ra.iter().zip(&rb))
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        (w, qa.len())
    }

    #[test]
    fn the_general_dynamics_reproduce_the_paper_runs() {
        let chain = Chain::from_urdf_str(TWO_LINK, Some("base"), "ee")
            .expect("the two-link URDF loads")
            .with_gravity(Vector3::zeros());
        for (name, text) in [
            (
                "paper-free",
                include_str!("../../../../deploy/scenarios/paper-free.toml"),
            ),
            (
                "paper-contact",
                include_str!("../../../../deploy/scenarios/paper-contact.toml"),
            ),
        ] {
            let scn = Scenario::from_toml(text, &[], name, None).expect("scenario");
            let today = run(&scn).expect("today's run");
            let arm = TwoLink::new(scn.robot.two_link());
            let plant = || PlanarChain::new(chain.clone(), arm.clone()).expect("two joints");
            let general =
                run_with_plants(&scn, [plant(), plant()], true, |_, _| Ok(())).expect("run");
            for (side, a, b) in [
                ("master", &today.master.log, &general.master.log),
                ("slave", &today.slave.log, &general.slave.log),
            ] {
                let (w, rows) = worst_q(a, b);
                eprintln!("{name} {side}: {rows} rows, largest joint-angle difference {w:.3e} rad");
                assert!(w <= 1e-9, "{name} {side}: {w:e} rad");
            }
        }
    }
}
