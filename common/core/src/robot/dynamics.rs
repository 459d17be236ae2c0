//! Rigid-body dynamics of a [`Chain`], every quantity computed in the base frame.
//!
//! `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` is the torque the joints apply (friction excluded:
//! [`Chain::forward_dynamics`] adds the known viscous `D q̇`). Algorithms (Featherstone
//! 2008): recursive Newton–Euler for `τ`, `g` and `C q̇`; composite rigid bodies for `M`;
//! Cholesky for the forward dynamics. `C` is the Christoffel-consistent matrix
//! (`C_ij = Σ_k Γ_ijk q̇_k`, Γ the Christoffel symbols of `M`, so `Ṁ − 2C` is skew), from
//! the body-level factorisation (Niemeyer & Slotine 1991; Echeverria, Wensing et al.):
//! `C = Σ_i J_iᵀ (I_i J̇_i + B_i J_i)` with `B(I, v) = ½((v×*)I − I(v×) + (Iv)×̄*)`,
//! `J_i` the base-frame spatial Jacobian of body `i` and `(f×̄*) u = u ×* f`; for a chain
//! `C_jk = S_jᵀ (Iᶜ_m Ṡ_k + Bᶜ_m S_k)` with `m = max(j, k)`, `Iᶜ`, `Bᶜ` the sums over the
//! bodies `m..N` and `Ṡ_k = v_k ×ₘ S_k`.

use nalgebra::{Cholesky, DMatrix, DVector, Matrix6, Vector3, Vector6};

use super::chain::Chain;
use super::spatial::{
    ang, cross_force, cross_force_matrix, cross_motion, join, lin, skew, Transform,
};

/// The chain's geometry at one `q`, in the base frame.
#[derive(Debug, Clone)]
pub(crate) struct Kinematics {
    /// Body `i`'s frame in the base frame.
    pub x: Vec<Transform>,
    /// Joint `i`'s motion subspace in the base frame.
    pub s: Vec<Vector6<f64>>,
    /// Body `i`'s spatial inertia in the base frame.
    pub inertia: Vec<Matrix6<f64>>,
}

/// `u ↦ v ×ₘ u` as a matrix.
fn cross_motion_matrix(v: &Vector6<f64>) -> Matrix6<f64> {
    -cross_force_matrix(v).transpose()
}

/// `u ↦ u ×* f` as a matrix (skew-symmetric).
fn cross_force_bar_matrix(f: &Vector6<f64>) -> Matrix6<f64> {
    let (n, fl) = (skew(&ang(f)), skew(&lin(f)));
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-n));
    x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-fl));
    x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-fl));
    x
}

impl Chain {
    pub(crate) fn kinematics(&self, q: &DVector<f64>) -> Kinematics {
        self.kinematics_of(q, true)
    }

    /// The frames and motion subspaces at `q`, and the bodies' inertias only if
    /// `inertia` (the regressors and the tip need none: `Kinematics::inertia` is then
    /// empty).
    pub(crate) fn kinematics_of(&self, q: &DVector<f64>, inertia: bool) -> Kinematics {
        self.check_len("q", q);
        let n = self.dof();
        let mut x = Vec::with_capacity(n);
        let mut s = Vec::with_capacity(n);
        let with_inertia = inertia;
        let mut inertia = Vec::with_capacity(if with_inertia { n } else { 0 });
        let mut prev = Transform::identity();
        for (j, &qi) in self.joints.iter().zip(q.iter()) {
            let xi = prev.compose(&j.placement(qi));
            s.push(xi.motion_to_parent(&j.subspace()));
            if with_inertia {
                inertia.push(j.inertial.transformed(&xi).matrix());
            }
            x.push(xi);
            prev = xi;
        }
        Kinematics { x, s, inertia }
    }

    /// Spatial velocities `v_i` (base frame) of every body.
    pub(crate) fn body_velocities(k: &Kinematics, dq: &DVector<f64>) -> Vec<Vector6<f64>> {
        let mut v = Vector6::zeros();
        k.s.iter()
            .zip(dq.iter())
            .map(|(s, &d)| {
                v += s * d;
                v
            })
            .collect()
    }

    fn rnea(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        ddq: &DVector<f64>,
        gravity: &Vector3<f64>,
    ) -> DVector<f64> {
        self.rnea_with(&self.kinematics(q), dq, ddq, gravity)
    }

    /// Newton–Euler over kinematics already computed (with inertias).
    fn rnea_with(
        &self,
        k: &Kinematics,
        dq: &DVector<f64>,
        ddq: &DVector<f64>,
        gravity: &Vector3<f64>,
    ) -> DVector<f64> {
        self.check_len("q̇", dq);
        self.check_len("q̈", ddq);
        let n = self.dof();
        let mut v = Vector6::zeros();
        // The base accelerates upwards instead of gravity pulling down.
        let mut a = join(&Vector3::zeros(), &(-gravity));
        let mut f = Vec::with_capacity(n);
        for i in 0..n {
            let sd = k.s[i] * dq[i];
            v += sd;
            a += k.s[i] * ddq[i] + cross_motion(&v, &sd);
            let iv = k.inertia[i] * v;
            f.push(k.inertia[i] * a + cross_force(&v, &iv));
        }
        let mut tau = DVector::zeros(n);
        let mut fc = Vector6::zeros();
        for i in (0..n).rev() {
            fc += f[i];
            tau[i] = k.s[i].dot(&fc);
        }
        tau
    }

    /// Inverse dynamics `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` (recursive Newton–Euler; no friction).
    pub fn inverse_dynamics(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        ddq: &DVector<f64>,
    ) -> DVector<f64> {
        self.rnea(q, dq, ddq, &self.gravity)
    }

    /// Gravity torque `g(q) = ID(q, 0, 0)`.
    pub fn gravity_torque(&self, q: &DVector<f64>) -> DVector<f64> {
        let z = DVector::zeros(self.dof());
        self.rnea(q, &z, &z, &self.gravity)
    }

    /// Coriolis and centrifugal torque `C(q, q̇) q̇` (Newton–Euler without gravity).
    pub fn bias(&self, q: &DVector<f64>, dq: &DVector<f64>) -> DVector<f64> {
        let z = DVector::zeros(self.dof());
        self.rnea(q, dq, &z, &Vector3::zeros())
    }

    /// Inertia matrix `M(q)` (composite rigid bodies), symmetric positive definite.
    pub fn mass_matrix(&self, q: &DVector<f64>) -> DMatrix<f64> {
        self.mass_matrix_with(&self.kinematics(q))
    }

    /// Composite rigid bodies over kinematics already computed (with inertias).
    fn mass_matrix_with(&self, k: &Kinematics) -> DMatrix<f64> {
        let n = self.dof();
        let mut m = DMatrix::zeros(n, n);
        let mut ic = Matrix6::zeros();
        for i in (0..n).rev() {
            ic += k.inertia[i];
            let f = ic * k.s[i];
            for j in 0..=i {
                let mij = k.s[j].dot(&f);
                m[(i, j)] = mij;
                m[(j, i)] = mij;
            }
        }
        m
    }

    /// The Christoffel-consistent Coriolis matrix `C(q, q̇)` (see the module docs):
    /// `C q̇` is [`Chain::bias`] and `Ṁ − 2C` is skew-symmetric.
    pub fn coriolis(&self, q: &DVector<f64>, dq: &DVector<f64>) -> DMatrix<f64> {
        self.check_len("q̇", dq);
        let k = self.kinematics(q);
        let n = self.dof();
        let v = Self::body_velocities(&k, dq);
        let sdot: Vec<Vector6<f64>> = (0..n).map(|i| cross_motion(&v[i], &k.s[i])).collect();
        let mut c = DMatrix::zeros(n, n);
        let (mut ic, mut bc) = (Matrix6::zeros(), Matrix6::zeros());
        for m in (0..n).rev() {
            let im = &k.inertia[m];
            ic += im;
            bc += (cross_force_matrix(&v[m]) * im - im * cross_motion_matrix(&v[m])
                + cross_force_bar_matrix(&(im * v[m])))
                * 0.5;
            // Entries with max(j, k) = m: row m against columns 0..=m, column m against rows 0..m.
            let row = k.s[m].transpose() * ic;
            let row_b = k.s[m].transpose() * bc;
            for kk in 0..=m {
                c[(m, kk)] = (row * sdot[kk])[0] + (row_b * k.s[kk])[0];
            }
            let col = ic * sdot[m] + bc * k.s[m];
            for j in 0..m {
                c[(j, m)] = k.s[j].dot(&col);
            }
        }
        c
    }

    /// Forward dynamics `q̈ = M⁻¹ (τ − C q̇ − g − D q̇)` by Cholesky, `D` the known viscous
    /// friction ([`Chain::damping`]); `None` if `M` is not positive definite.
    pub fn forward_dynamics(
        &self,
        q: &DVector<f64>,
        dq: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> Option<DVector<f64>> {
        self.check_len("τ", tau);
        let z = DVector::zeros(self.dof());
        // One pass of kinematics for both (the same values as two).
        let k = self.kinematics(q);
        let rhs =
            tau - self.rnea_with(&k, dq, &z, &self.gravity) - self.damping().component_mul(dq);
        Cholesky::new(self.mass_matrix_with(&k)).map(|ch| ch.solve(&rhs))
    }

    /// The origin of every moving body's frame (its joint's), base to tip, in the base
    /// frame: what a drawing of the chain joins with straight links.
    pub fn joint_origins(&self, q: &DVector<f64>) -> Vec<Vector3<f64>> {
        self.kinematics_of(q, false)
            .x
            .iter()
            .map(|x| x.translation)
            .collect()
    }

    /// The tip link's frame in the base frame (forward kinematics).
    pub fn tip_pose(&self, q: &DVector<f64>) -> Transform {
        let k = self.kinematics_of(q, false);
        k.x.last().map_or(self.tip, |x| x.compose(&self.tip))
    }

    /// The tip frame's geometric Jacobian in the base frame, 6×N, rows `[ṗ; ω]`: the
    /// velocity of the tip frame's origin, then the angular velocity, both in base axes.
    pub fn tip_jacobian(&self, q: &DVector<f64>) -> DMatrix<f64> {
        let k = self.kinematics_of(q, false);
        let p =
            k.x.last()
                .map_or(self.tip, |x| x.compose(&self.tip))
                .translation;
        let mut jac = DMatrix::zeros(6, self.dof());
        for (c, s) in k.s.iter().enumerate() {
            // Base-frame motion [ω; v_O] → velocity of the point p: v_O + ω × p.
            let w = ang(s);
            let vp = lin(s) + w.cross(&p);
            jac.fixed_view_mut::<3, 1>(0, c).copy_from(&vp);
            jac.fixed_view_mut::<3, 1>(3, c).copy_from(&w);
        }
        jac
    }

    /// Kinetic energy `½ q̇ᵀ M q̇`.
    pub fn kinetic_energy(&self, q: &DVector<f64>, dq: &DVector<f64>) -> f64 {
        0.5 * dq.dot(&(self.mass_matrix(q) * dq))
    }

    /// Potential energy `−Σ m_i gᵀ c_i` (zero at the base origin), so that `g = ∂U/∂q`.
    pub fn potential_energy(&self, q: &DVector<f64>) -> f64 {
        let k = self.kinematics(q);
        let h: Vector3<f64> = k
            .inertia
            .iter()
            .map(|i| Vector3::new(i[(2, 4)], i[(0, 5)], i[(1, 3)]))
            .sum();
        -self.gravity.dot(&h)
    }
}
