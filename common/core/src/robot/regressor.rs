//! Regressors: the dynamics as a linear function of the inertial parameters θ.
//!
//! θ ([`Chain::theta`]) has 10 entries per moving body, body `i` at `10i..10i+10`:
//! `[m, m·c_x, m·c_y, m·c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz]`, the mass, the first
//! moment (`c` the centre of mass) and the rotational inertia about the **body frame's
//! origin**, all in the body frame's axes (the body frame is the URDF frame of the link the
//! joint moves, which is the joint frame). Pinocchio's `toDynamicParameters` is about the
//! same frame but orders the inertia `I_xx, I_xy, I_yy, I_xz, I_yz, I_zz`.
//!
//! What is provided (`C` the Christoffel-consistent matrix of [`crate::robot::dynamics`],
//! no friction in any of them):
//!
//! | function | `· θ =` |
//! |---|---|
//! | [`Chain::regressor`] `Y(q, q̇, v, a)` | `M(q) a + C(q, q̇) v + g(q)` |
//! | [`Chain::momentum_regressor`] `Y_p(q, v)` | `M(q) v` |
//! | [`Chain::coriolis_t_regressor`] `Y_c(q, q̇, v)` | `C(q, q̇)ᵀ v` |
//! | [`Chain::gravity_regressor`] `Y_g(q)` | `g(q)` |
//!
//! Since `Ṁ = C + Cᵀ`, the plant `τ = M q̈ + C q̇ + g` is also
//! `τ = d/dt[Y_p(q, q̇) θ] − Y_c(q, q̇, q̇) θ + Y_g(q) θ`, which needs no `q̈`: filtering
//! both sides with a stable `F(s)` gives the acceleration-free filtered regressor
//! `s F(s)[Y_p] − F(s)[Y_c − Y_g]` (the crate's two-link model's `Y2` is `−Y_c`, it has no
//! gravity).
//!
//! Base parameters ([`BaseParameters`], computed once when the chain is built): `Y` is
//! stacked at 256 seeded random states (`q` uniform in `[−π, π]` for rotations, within
//! finite limits or `[−1, 1]` m for prismatic joints; `q̇`, `v`, `a` standard normal;
//! the chain's gravity), factorised by Householder QR with column pivoting (largest
//! remaining column norm first), and the rank `r` is the number of leading `|R_kk|` above
//! [`BASE_RTOL`]` · |R_00|`. With `P` the permutation, `R = [R₁ R₂]`, the first `r`
//! permuted parameters are kept: `θ_b = θ₁ + R₁⁻¹R₂ θ₂` and `Y_b` is `Y`'s columns of
//! `θ₁`, so `Y_b θ_b = Y θ` at every state.

use nalgebra::{DMatrix, DVector, SMatrix, Vector3, Vector6};

use super::base::BaseParameters;
pub use super::base::BASE_RTOL;
use super::chain::{Chain, JointKind};
use super::dynamics::Kinematics;
use super::spatial::{cross_force_matrix, cross_motion, inertia_regressor, join};
use crate::rng::Rng;

/// Random states the base parameters are computed from.
pub const BASE_STATES: usize = 256;

/// Seed of those states.
pub const BASE_SEED: u64 = 0x0bad_5eed_0fba_5eed;

type Block = SMatrix<f64, 6, 10>;

impl Chain {
    /// The same chain under another gravity (base frame); the base parameters are
    /// recomputed for it, since which parameters gravity reveals depends on its direction.
    pub fn with_gravity(mut self, gravity: Vector3<f64>) -> Self {
        self.gravity = gravity;
        self.base_params = base_parameters(&self);
        self
    }

    /// Assembles `Y[j, block i] = S_jᵀ A_i + Ṡ_jᵀ B_i` (`j ≤ i`), every vector in body `i`'s
    /// frame; `a` and `b` are in body frames.
    fn assemble(
        &self,
        k: &Kinematics,
        a: &[Block],
        b: Option<(&[Block], &[Vector6<f64>])>,
    ) -> DMatrix<f64> {
        let n = self.dof();
        let mut y = DMatrix::zeros(n, 10 * n);
        for i in 0..n {
            for j in 0..=i {
                let sj = k.x[i].motion_to_child(&k.s[j]);
                let mut row = sj.transpose() * a[i];
                if let Some((bb, sdot)) = b {
                    row += k.x[i].motion_to_child(&sdot[j]).transpose() * bb[i];
                }
                y.view_mut((j, 10 * i), (1, 10)).copy_from(&row);
            }
        }
        y
    }

    /// `Y(q, q̇, v, a)` with `Y θ = M(q) a + C(q, q̇) v + g(q)`; `Y(q, q̇, q̇, q̈) θ` is the
    /// inverse dynamics.
    pub fn regressor(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> DMatrix<f64> {
        for (w, x) in [("q̇", dq), ("v", v), ("a", a)] {
            self.check_len(w, x);
        }
        let k = self.kinematics_of(q, false);
        let vel = Self::body_velocities(&k, dq);
        let mut w = Vector6::zeros();
        let mut alpha = join(&Vector3::zeros(), &(-self.gravity));
        let blocks: Vec<Block> = (0..self.dof())
            .map(|i| {
                w += k.s[i] * v[i];
                alpha += k.s[i] * a[i] + cross_motion(&vel[i], &k.s[i]) * v[i];
                let x = &k.x[i];
                let (al, vb, wb) = (
                    x.motion_to_child(&alpha),
                    x.motion_to_child(&vel[i]),
                    x.motion_to_child(&w),
                );
                // I α + B(v) w, B(v) w = ½(v ×* I w − I (v ×ₘ w) + w ×* I v).
                inertia_regressor(&al)
                    + (cross_force_matrix(&vb) * inertia_regressor(&wb)
                        - inertia_regressor(&cross_motion(&vb, &wb))
                        + cross_force_matrix(&wb) * inertia_regressor(&vb))
                        * 0.5
            })
            .collect();
        self.assemble(&k, &blocks, None)
    }

    /// `Y_p(q, v)` with `Y_p θ = M(q) v` (for the filtered regressor, `v = q̇`).
    pub fn momentum_regressor(&self, q: &DVector<f64>, v: &DVector<f64>) -> DMatrix<f64> {
        self.check_len("v", v);
        let k = self.kinematics_of(q, false);
        let mut w = Vector6::zeros();
        let blocks: Vec<Block> = (0..self.dof())
            .map(|i| {
                w += k.s[i] * v[i];
                inertia_regressor(&k.x[i].motion_to_child(&w))
            })
            .collect();
        self.assemble(&k, &blocks, None)
    }

    /// `Y_c(q, q̇, v)` with `Y_c θ = C(q, q̇)ᵀ v`.
    pub fn coriolis_t_regressor(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        v: &DVector<f64>,
    ) -> DMatrix<f64> {
        self.check_len("q̇", dq);
        self.check_len("v", v);
        let k = self.kinematics_of(q, false);
        let vel = Self::body_velocities(&k, dq);
        let sdot: Vec<Vector6<f64>> = (0..self.dof())
            .map(|i| cross_motion(&vel[i], &k.s[i]))
            .collect();
        let mut w = Vector6::zeros();
        let mut a = Vec::with_capacity(self.dof());
        let mut b = Vec::with_capacity(self.dof());
        for i in 0..self.dof() {
            w += k.s[i] * v[i];
            let x = &k.x[i];
            let (vb, wb) = (x.motion_to_child(&vel[i]), x.motion_to_child(&w));
            let kw = inertia_regressor(&wb);
            // Cᵀ v = Σ_i J̇_iᵀ I_i w_i + J_iᵀ B_iᵀ w_i, Bᵀ w = ½(v ×* I w − I (v ×ₘ w) − w ×* I v).
            a.push(
                (cross_force_matrix(&vb) * kw
                    - inertia_regressor(&cross_motion(&vb, &wb))
                    - cross_force_matrix(&wb) * inertia_regressor(&vb))
                    * 0.5,
            );
            b.push(kw);
        }
        self.assemble(&k, &a, Some((&b, &sdot)))
    }

    /// `Y_g(q) = Y(q, 0, 0, 0)` with `Y_g θ = g(q)`.
    pub fn gravity_regressor(&self, q: &DVector<f64>) -> DMatrix<f64> {
        let z = DVector::zeros(self.dof());
        self.regressor(q, &z, &z, &z)
    }

    /// `Y_b(q, q̇, v, a)` with `Y_b θ_b = Y θ` ([`BaseParameters`]).
    pub fn base_regressor(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> DMatrix<f64> {
        self.base_params.reduce(&self.regressor(q, dq, v, a))
    }

    /// The base parameters `θ_b` of the chain's own θ.
    pub fn theta_base(&self) -> DVector<f64> {
        self.base_params.theta_base(&self.theta())
    }
}

/// The base parameters of `chain` (see the module docs): its regressor stacked at
/// [`BASE_STATES`] seeded states, reduced by [`BaseParameters::from_stacked`].
pub(crate) fn base_parameters(chain: &Chain) -> BaseParameters {
    let n = chain.dof();
    let p = 10 * n;
    let mut rng = Rng::new(BASE_SEED);
    let mut w = DMatrix::zeros(BASE_STATES * n, p);
    for s in 0..BASE_STATES {
        let q = DVector::from_iterator(
            n,
            chain.joints.iter().map(|j| {
                let u = rng.uniform();
                match j.kind {
                    JointKind::Prismatic => {
                        let (lo, hi) = (j.limits.lower, j.limits.upper);
                        if lo.is_finite() && hi.is_finite() && hi > lo {
                            lo + (hi - lo) * u
                        } else {
                            2.0 * u - 1.0
                        }
                    }
                    _ => std::f64::consts::PI * (2.0 * u - 1.0),
                }
            }),
        );
        let mut normal = || DVector::from_fn(n, |_, _| rng.normal());
        let (dq, v, a) = (normal(), normal(), normal());
        w.view_mut((s * n, 0), (n, p))
            .copy_from(&chain.regressor(&q, &dq, &v, &a));
    }
    BaseParameters::from_stacked(w)
}
