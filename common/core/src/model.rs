//! Robot models: the generic [`RobotModel`] trait and the paper's two-link planar arm.
//!
//! Every controller in [`crate::control`] is written against one regressor,
//! `Y(q, q̇, v, a)·θ = M(q)·a + C(q, q̇)·v`, so the plant regressor is `Y(q, q̇, q̇, q̈)` and
//! eq. (9)'s `Ȳ` is `Y(q, q̇, λe, λė)`. That only works if `C` is the Christoffel form
//! (property P2, `Ṁ − 2C` skew), not the matrix printed in eq. (51).

use nalgebra::allocator::Allocator;
use nalgebra::{
    DefaultAllocator, Dim, OMatrix, OVector, SMatrix, SVector, Vector2, Vector3, U1, U2, U3,
};
use serde::{Deserialize, Serialize};

/// The matrix shapes a model of `N` joints and `P` parameters needs: one bound
/// (`DefaultAllocator: ArmDims<N, P>`) for all of them. `N` and `P` are nalgebra
/// dimensions: fixed ([`U2`](type@U2), [`U3`](type@U3): the paper's arm, on the stack)
/// or known at run time ([`nalgebra::Dyn`]: an arm from URDF).
pub trait ArmDims<N: Dim, P: Dim>:
    Allocator<N>
    + Allocator<N, N>
    + Allocator<N, P>
    + Allocator<P, N>
    + Allocator<P>
    + Allocator<P, P>
    + Allocator<U3, N>
    + Allocator<N, U3>
    + Allocator<U1, N>
    + Allocator<U1, P>
{
}

impl<N: Dim, P: Dim, T> ArmDims<N, P> for T where
    T: Allocator<N>
        + Allocator<N, N>
        + Allocator<N, P>
        + Allocator<P, N>
        + Allocator<P>
        + Allocator<P, P>
        + Allocator<U3, N>
        + Allocator<N, U3>
        + Allocator<U1, N>
        + Allocator<U1, P>
{
}

/// A joint-space vector of a model with `N` joints.
pub type JVec<N> = OVector<f64, N>;
/// A joint-space matrix.
pub type JMat<N> = OMatrix<f64, N, N>;
/// A regressor: `N` rows, `P` parameter columns.
pub type Reg<N, P> = OMatrix<f64, N, P>;
/// A parameter vector.
pub type PVec<P> = OVector<f64, P>;

/// A rigid manipulator whose dynamics are linear in its parameters θ: `N` joints, `P`
/// parameters (nalgebra dimensions, see [`ArmDims`]).
pub trait RobotModel
where
    DefaultAllocator: ArmDims<Self::N, Self::P>,
{
    /// The joint dimension.
    type N: Dim;
    /// The parameter dimension.
    type P: Dim;
    /// Number of joints.
    fn joints(&self) -> Self::N;
    /// Number of parameters.
    fn params(&self) -> Self::P;
    /// Whether the arm moves in a plane (the base's x-y plane: its tip has x and y only, and
    /// the logs show no z), or in space.
    fn planar(&self) -> bool {
        false
    }
    /// The true parameter vector θ.
    fn theta(&self) -> PVec<Self::P>;
    /// Inertia matrix M(q) (property P1: symmetric positive definite).
    fn inertia(&self, q: &JVec<Self::N>) -> JMat<Self::N>;
    /// Coriolis/centrifugal matrix in Christoffel form, so that Ṁ = C + Cᵀ (property P2).
    fn coriolis(&self, q: &JVec<Self::N>, dq: &JVec<Self::N>) -> JMat<Self::N>;
    /// Gravity torque g(q) (zero for an arm in the horizontal plane).
    fn gravity(&self, _q: &JVec<Self::N>) -> JVec<Self::N> {
        JVec::zeros_generic(self.joints(), U1)
    }
    /// Viscous joint friction D (diagonal, positive semi-definite); known, not estimated.
    fn friction(&self) -> &JMat<Self::N>;
    /// Regressor with `Y(q, q̇, v, a)·θ = M(q)·a + C(q, q̇)·v + g(q)` (property P3 when
    /// v = q̇, a = q̈).
    fn regressor(
        &self,
        q: &JVec<Self::N>,
        dq: &JVec<Self::N>,
        v: &JVec<Self::N>,
        a: &JVec<Self::N>,
    ) -> Reg<Self::N, Self::P>;
    /// Momentum regressor `Y1(q, q̇)·θ = M(q)·q̇` (Slotine & Li filtered regressor).
    fn momentum_regressor(&self, q: &JVec<Self::N>, dq: &JVec<Self::N>) -> Reg<Self::N, Self::P>;
    /// `Y2(q, q̇)·θ = −Cᵀ(q, q̇)·q̇ + g(q)`: `τ = d/dt(Y1 θ) + Y2 θ`.
    fn coriolis_t_regressor(&self, q: &JVec<Self::N>, dq: &JVec<Self::N>) -> Reg<Self::N, Self::P>;
    /// The tip's position in the base frame (m) and its 3×N linear Jacobian, so that
    /// ẋ = J(q) q̇ and τ = Jᵀ F. A planar arm's z row is zero.
    fn tip(&self, q: &JVec<Self::N>) -> (Vector3<f64>, OMatrix<f64, U3, Self::N>);
    /// τ = Jᵀ F for a force `f` on the tip (a planar arm uses x and y only).
    fn tip_torque(&self, j: &OMatrix<f64, U3, Self::N>, f: &Vector3<f64>) -> JVec<Self::N> {
        j.tr_mul(f)
    }

    /// Joint acceleration `M⁻¹(τ − C q̇ − D q̇ − g)` for a total joint torque `tau`.
    fn forward_dynamics(
        &self,
        q: &JVec<Self::N>,
        dq: &JVec<Self::N>,
        tau: &JVec<Self::N>,
    ) -> JVec<Self::N> {
        let m = self.inertia(q);
        let rhs = tau - self.coriolis(q, dq) * dq - self.friction() * dq - self.gravity(q);
        match m.cholesky() {
            Some(ch) => ch.solve(&rhs),
            None => JVec::from_element_generic(self.joints(), U1, f64::NAN),
        }
    }
}

/// Physical description of the two-link arm (Table I); masses in kg, lengths in m,
/// inertias in kg·m². The offset angle δe of Table I is 0, so η = 0 and is not estimated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TwoLinkParams {
    /// Length of link 1, l1.
    pub l1_m: f64,
    /// Length of link 2, le.
    pub le_m: f64,
    /// Mass of link 1, m1.
    pub m1_kg: f64,
    /// Mass of link 2, me.
    pub me_kg: f64,
    /// Centre of mass of link 1, lc1.
    pub lc1_m: f64,
    /// Centre of mass of link 2, lce.
    pub lce_m: f64,
    /// Inertia of link 1 about its centre of mass, I1.
    pub i1_kg_m2: f64,
    /// Inertia of link 2 about its centre of mass, Ie.
    pub ie_kg_m2: f64,
    /// Viscous joint friction D = diag(d1, d2), N·m·s/rad.
    pub friction_nms_per_rad: [f64; 2],
}

impl TwoLinkParams {
    /// Checks the arm: what [`crate::scenario::Scenario::validate`] asks of `[robot]`. The error names the scenario key at fault and why.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let r = self;
        if [
            r.l1_m, r.le_m, r.m1_kg, r.me_kg, r.lc1_m, r.lce_m, r.i1_kg_m2, r.ie_kg_m2,
        ]
        .iter()
        .any(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err((
                "robot",
                "expected positive lengths, masses and inertias".into(),
            ));
        }
        if r.friction_nms_per_rad
            .iter()
            .any(|v| !(v.is_finite() && *v >= 0.0))
        {
            return Err((
                "robot.friction_nms_per_rad",
                "expected non-negative numbers".into(),
            ));
        }
        Ok(())
    }
}

impl Default for TwoLinkParams {
    fn default() -> Self {
        Self {
            l1_m: 1.0,
            le_m: 2.0,
            m1_kg: 1.0,
            me_kg: 3.0,
            lc1_m: 0.5,
            lce_m: 1.0,
            i1_kg_m2: 1.0 / 12.0,
            ie_kg_m2: 2.0 / 5.0,
            friction_nms_per_rad: [0.0, 0.0],
        }
    }
}

/// The paper's two-link planar arm in the horizontal plane (no gravity), θ = [α β ε].
#[derive(Debug, Clone, PartialEq)]
pub struct TwoLink {
    /// The physical description it was built from.
    pub params: TwoLinkParams,
    theta: Vector3<f64>,
    friction: SMatrix<f64, 2, 2>,
}

impl TwoLink {
    /// Builds the model and its parameter vector α = I1 + m1 lc1² + Ie + me lce² + me l1²,
    /// β = Ie + me lce², ε = me l1 lce (δe = 0).
    pub fn new(p: TwoLinkParams) -> Self {
        let alpha = p.i1_kg_m2
            + p.m1_kg * p.lc1_m * p.lc1_m
            + p.ie_kg_m2
            + p.me_kg * p.lce_m * p.lce_m
            + p.me_kg * p.l1_m * p.l1_m;
        let beta = p.ie_kg_m2 + p.me_kg * p.lce_m * p.lce_m;
        let eps = p.me_kg * p.l1_m * p.lce_m;
        let friction = SMatrix::<f64, 2, 2>::from_diagonal(&Vector2::new(
            p.friction_nms_per_rad[0],
            p.friction_nms_per_rad[1],
        ));
        Self {
            params: p,
            theta: Vector3::new(alpha, beta, eps),
            friction,
        }
    }

    /// The arm of Table I.
    pub fn paper() -> Self {
        Self::new(TwoLinkParams::default())
    }
}

type V2 = SVector<f64, 2>;

impl RobotModel for TwoLink {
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
        self.theta
    }

    fn inertia(&self, q: &V2) -> SMatrix<f64, 2, 2> {
        let [a, b, e] = [self.theta[0], self.theta[1], self.theta[2]];
        let c2 = q[1].cos();
        let m12 = b + e * c2;
        SMatrix::<f64, 2, 2>::new(a + 2.0 * e * c2, m12, m12, b)
    }

    fn coriolis(&self, q: &V2, dq: &V2) -> SMatrix<f64, 2, 2> {
        // h = ε sin q2 − η cos q2 with η = 0; eq. (51) as printed violates P2.
        let h = self.theta[2] * q[1].sin();
        SMatrix::<f64, 2, 2>::new(-h * dq[1], -h * (dq[0] + dq[1]), h * dq[0], 0.0)
    }

    fn friction(&self) -> &SMatrix<f64, 2, 2> {
        &self.friction
    }

    fn regressor(&self, q: &V2, dq: &V2, v: &V2, a: &V2) -> SMatrix<f64, 2, 3> {
        let (s2, c2) = q[1].sin_cos();
        SMatrix::<f64, 2, 3>::new(
            a[0],
            a[1],
            c2 * (2.0 * a[0] + a[1]) - s2 * (dq[1] * v[0] + (dq[0] + dq[1]) * v[1]),
            0.0,
            a[0] + a[1],
            c2 * a[0] + s2 * dq[0] * v[0],
        )
    }

    fn momentum_regressor(&self, q: &V2, dq: &V2) -> SMatrix<f64, 2, 3> {
        let c2 = q[1].cos();
        SMatrix::<f64, 2, 3>::new(
            dq[0],
            dq[1],
            c2 * (2.0 * dq[0] + dq[1]),
            0.0,
            dq[0] + dq[1],
            c2 * dq[0],
        )
    }

    fn coriolis_t_regressor(&self, q: &V2, dq: &V2) -> SMatrix<f64, 2, 3> {
        let s2 = q[1].sin();
        SMatrix::<f64, 2, 3>::new(0.0, 0.0, 0.0, 0.0, 0.0, s2 * dq[0] * (dq[0] + dq[1]))
    }

    fn tip(&self, q: &V2) -> (Vector3<f64>, SMatrix<f64, 3, 2>) {
        let (p, j) = self.kinematics(q);
        (
            Vector3::new(p.x, p.y, 0.0),
            SMatrix::<f64, 3, 2>::new(j[(0, 0)], j[(0, 1)], j[(1, 0)], j[(1, 1)], 0.0, 0.0),
        )
    }

    fn tip_torque(&self, j: &SMatrix<f64, 3, 2>, f: &Vector3<f64>) -> V2 {
        planar_tip_torque(j, f)
    }

    fn forward_dynamics(&self, q: &V2, dq: &V2, tau: &V2) -> V2 {
        // Closed form with one sin/cos: this runs 5 times per control step.
        let [a, b, e] = [self.theta[0], self.theta[1], self.theta[2]];
        let (s2, c2) = q[1].sin_cos();
        let (m11, m12, m22) = (a + 2.0 * e * c2, b + e * c2, b);
        let h = e * s2;
        let d = &self.friction;
        let r0 = tau[0] + h * dq[1] * dq[0] + h * (dq[0] + dq[1]) * dq[1]
            - d[(0, 0)] * dq[0]
            - d[(0, 1)] * dq[1];
        let r1 = tau[1] - h * dq[0] * dq[0] - d[(1, 0)] * dq[0] - d[(1, 1)] * dq[1];
        let det = m11 * m22 - m12 * m12;
        V2::new((m22 * r0 - m12 * r1) / det, (m11 * r1 - m12 * r0) / det)
    }
}

/// τ = Jᵀ F of a two-joint arm in the base's x-y plane: the x and y rows only, as the
/// 2×2 Jacobian gives it (the z row of a planar arm is zero).
pub fn planar_tip_torque(j: &SMatrix<f64, 3, 2>, f: &Vector3<f64>) -> V2 {
    j.fixed_rows::<2>(0).transpose() * f.fixed_rows::<2>(0)
}

impl TwoLink {
    /// End-effector position in the plane (m) and its 2×2 Jacobian, sharing their
    /// trigonometry: the surroundings need them at every RK4 stage.
    pub fn kinematics(&self, q: &V2) -> (Vector2<f64>, SMatrix<f64, 2, 2>) {
        let (l1, le) = (self.params.l1_m, self.params.le_m);
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        (
            Vector2::new(l1 * c1 + le * c12, l1 * s1 + le * s12),
            SMatrix::<f64, 2, 2>::new(-l1 * s1 - le * s12, -le * s12, l1 * c1 + le * c12, le * c12),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn random_state(rng: &mut Rng) -> (V2, V2, V2, V2) {
        let mut r = |s: f64| (2.0 * rng.uniform() - 1.0) * s;
        (
            V2::new(r(std::f64::consts::PI), r(std::f64::consts::PI)),
            V2::new(r(5.0), r(5.0)),
            V2::new(r(5.0), r(5.0)),
            V2::new(r(20.0), r(20.0)),
        )
    }

    #[test]
    fn theta_matches_table_one() {
        let th = TwoLink::paper().theta();
        assert!((th[0] - (1.0 / 12.0 + 0.25 + 0.4 + 3.0 + 3.0)).abs() < 1e-12);
        assert!((th[0] - 6.7333).abs() < 1e-4);
        assert!((th[1] - 3.4).abs() < 1e-12);
        assert!((th[2] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn p1_inertia_is_symmetric_positive_definite_and_bounded() {
        let arm = TwoLink::paper();
        let mut rng = Rng::new(11);
        for _ in 0..2000 {
            let (q, ..) = random_state(&mut rng);
            let m = arm.inertia(&q);
            assert_eq!(m[(0, 1)], m[(1, 0)]);
            let eig = m.symmetric_eigenvalues();
            let (lo, hi) = (eig.min(), eig.max());
            // Bounds over all q2: λ ∈ [λmin(q2=π), λmax(q2=0)].
            assert!(lo > 0.05, "λmin = {lo} at q = {q:?}");
            assert!(hi < 20.0, "λmax = {hi}");
        }
    }

    #[test]
    fn p2_mdot_minus_two_c_is_skew_symmetric() {
        let arm = TwoLink::paper();
        let mut rng = Rng::new(12);
        let h = 1e-6;
        for _ in 0..2000 {
            let (q, dq, x, _) = random_state(&mut rng);
            // Ṁ by central difference along q̇.
            let mdot = (arm.inertia(&(q + dq * h)) - arm.inertia(&(q - dq * h))) / (2.0 * h);
            let n = mdot - 2.0 * arm.coriolis(&q, &dq);
            let skew_err = (n + n.transpose()).abs().max();
            assert!(skew_err < 1e-7, "Ṁ−2C not skew: {skew_err}");
            // Equivalent quadratic-form statement: xᵀ(Ṁ − 2C)x = 0.
            assert!((x.transpose() * n * x)[0].abs() < 1e-6);
        }
    }

    #[test]
    fn printed_eq51_coriolis_fails_p2_but_gives_same_c_qdot() {
        // Guard against reintroducing the misprint: eq. (51)'s matrix.
        let arm = TwoLink::paper();
        let eps = arm.theta()[2];
        let (q, dq) = (V2::new(0.3, 0.9), V2::new(1.1, -0.7));
        let s2 = q[1].sin();
        let printed = SMatrix::<f64, 2, 2>::new(
            -2.0 * eps * s2 * dq[1],
            -eps * s2 * dq[1],
            eps * s2 * dq[0],
            0.0,
        );
        assert!((printed * dq - arm.coriolis(&q, &dq) * dq).norm() < 1e-12);
        let h = 1e-6;
        let mdot = (arm.inertia(&(q + dq * h)) - arm.inertia(&(q - dq * h))) / (2.0 * h);
        let n = mdot - 2.0 * printed;
        assert!((n + n.transpose()).abs().max() > 1e-2);
    }

    #[test]
    fn p3_regressor_reproduces_dynamics() {
        let arm = TwoLink::paper();
        let th = arm.theta();
        let mut rng = Rng::new(13);
        for _ in 0..2000 {
            let (q, dq, v, a) = random_state(&mut rng);
            let lhs = arm.regressor(&q, &dq, &v, &a) * th;
            let rhs = arm.inertia(&q) * a + arm.coriolis(&q, &dq) * v;
            assert!((lhs - rhs).norm() < 1e-10 * (1.0 + rhs.norm()));
            // Plant regressor: Y(q, q̇, q̇, q̈)θ = M q̈ + C q̇.
            let lhs = arm.regressor(&q, &dq, &dq, &a) * th;
            let rhs = arm.inertia(&q) * a + arm.coriolis(&q, &dq) * dq;
            assert!((lhs - rhs).norm() < 1e-10 * (1.0 + rhs.norm()));
            // Filtered-regressor pieces.
            assert!((arm.momentum_regressor(&q, &dq) * th - arm.inertia(&q) * dq).norm() < 1e-10);
            let y2 = arm.coriolis_t_regressor(&q, &dq) * th;
            assert!((y2 + arm.coriolis(&q, &dq).transpose() * dq).norm() < 1e-10);
        }
    }

    #[test]
    fn forward_dynamics_inverts_inverse_dynamics() {
        let arm = TwoLink::new(TwoLinkParams {
            friction_nms_per_rad: [0.3, 0.1],
            ..TwoLinkParams::default()
        });
        let mut rng = Rng::new(14);
        for _ in 0..1000 {
            let (q, dq, tau, _) = random_state(&mut rng);
            let a = arm.forward_dynamics(&q, &dq, &tau);
            let back = arm.inertia(&q) * a + arm.coriolis(&q, &dq) * dq + *arm.friction() * dq;
            assert!((back - tau).norm() < 1e-10);
            // The generic trait default (Cholesky) agrees with the closed form.
            let m = arm.inertia(&q);
            let rhs = tau - arm.coriolis(&q, &dq) * dq - *arm.friction() * dq;
            let a2 = m.cholesky().expect("P1").solve(&rhs);
            assert!((a - a2).norm() < 1e-9);
        }
    }

    #[test]
    fn jacobian_matches_finite_difference() {
        let arm = TwoLink::paper();
        let mut rng = Rng::new(15);
        for _ in 0..500 {
            let (q, dq, ..) = random_state(&mut rng);
            let h = 1e-6;
            let fd =
                (arm.kinematics(&(q + dq * h)).0 - arm.kinematics(&(q - dq * h)).0) / (2.0 * h);
            assert!((fd - arm.kinematics(&q).1 * dq).norm() < 1e-6);
        }
    }
}
