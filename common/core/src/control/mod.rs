//! Bilateral controllers: ACGT (the paper), AC (Nuño et al. 2010), CAC and P+d.
//!
//! All four share the coupling of eq. (5), (7), (8): with the newest remote sample
//! (q_r, q̇_r), `e = q − q_r`, `ė = q̇ − q̇_r`, `s = q̇ + λe`, and eq. (9)'s
//! `Ȳ = Y(q, q̇, λe, λė)`. The control law is eq. (10),
//! `τ = −Ȳθ̂ − k(λe + βė) − k q̇` (CAC drops the local damping `−k q̇`).
//! Substituting gives `M ṡ + C s + D s = Ȳθ̃ − k(λe + βė) − k q̇` with θ̃ = θ − θ̂, so the
//! gradient term enters every adaptive law with a plus sign.
//!
//! Before the first remote sample has arrived the controller is told `remote = None` and
//! uses e = ė = 0: it only damps its own motion (see [`crate::sim`] for the rule that
//! decides what the controller is given).

mod config;
mod identifier;

pub use config::{AcgtConfig, ControllerConfig, ControllerKind, Gain, RegressorKind};

use crate::model::{ArmDims, JVec, PVec, Reg, RobotModel};
use identifier::Identifier;
use nalgebra::{DefaultAllocator, Dim, OMatrix, U1};

/// What a controller sees at one control step.
#[derive(Debug, Clone, Copy)]
pub struct Input<'a, N: Dim>
where
    DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    /// Time since the run's common start, s.
    pub t: f64,
    /// Measured joint positions, rad.
    pub q: &'a JVec<N>,
    /// Measured joint velocities, rad/s.
    pub dq: &'a JVec<N>,
    /// Measured external torque (slave: force sensor mapped by Jᵀ; master: hand force).
    pub tau_ext: &'a JVec<N>,
    /// The plant's true acceleration at the start of the previous step, the one that
    /// step's logged row reports (ideal regressor only): Y(q, q̇, q̇, q̈)θ = τ + τ_ext − Dq̇
    /// holds exactly for that row, so ideal identification data lag one step.
    pub ddq_prev: Option<&'a JVec<N>>,
    /// Newest remote sample (q_r, q̇_r), or None before the first one.
    pub remote: Option<(&'a JVec<N>, &'a JVec<N>)>,
}

/// `m ← diag(d)·m`: row i times d_i.
fn scale_rows<P: Dim>(m: &mut OMatrix<f64, P, P>, d: &PVec<P>)
where
    DefaultAllocator: nalgebra::allocator::Allocator<P, P> + nalgebra::allocator::Allocator<P>,
{
    for (i, di) in d.iter().enumerate() {
        m.row_mut(i).scale_mut(*di);
    }
}

/// θ̂ over one step of an adaptive law whose linear part is stepped implicitly: the θ̂'
/// of `(I + dt·c·D·S) θ̂' = θ̂ + dt·D·r`, `D = diag(d)` (the adaptation gains Γ, or Γ⁻¹),
/// `S` symmetric positive semi-definite (`None`: zero); `None` if no finite solution.
///
/// For an arm sized at run time (from URDF, tens of parameters, where this solve is most of
/// the step) with every `d_i` finite and positive, the same system times `D⁻¹`,
/// `(D⁻¹ + dt·c·S) θ̂' = D⁻¹θ̂ + dt·r`, symmetric positive definite, by Cholesky (half the
/// work of elimination). The paper's fixed-size arm, or a zero gain (that parameter held),
/// keeps the elimination with pivoting of `I + dt·c·D·S` (the paper's logs byte for byte).
fn implicit_step<P: Dim>(
    theta: &PVec<P>,
    d: &PVec<P>,
    s: Option<OMatrix<f64, P, P>>,
    c: f64,
    r: &PVec<P>,
    dt: f64,
) -> Option<PVec<P>>
where
    DefaultAllocator: nalgebra::allocator::Allocator<P, P> + nalgebra::allocator::Allocator<P>,
{
    let p = theta.shape_generic().0;
    let symmetric = P::try_to_usize().is_none()
        && d.iter()
            .all(|v| v.is_finite() && *v > 0.0 && (1.0 / v).is_finite());
    let th = if symmetric {
        let inv_d = d.map(|v| 1.0 / v);
        let mut m = match s {
            Some(mut s) => {
                s *= dt * c;
                s
            }
            None => OMatrix::zeros_generic(p, p),
        };
        for (i, v) in inv_d.iter().enumerate() {
            m[(i, i)] += v;
        }
        let b = theta.component_mul(&inv_d) + r * dt;
        nalgebra::Cholesky::new(m).map(|ch| ch.solve(&b))
    } else {
        let mut a = OMatrix::identity_generic(p, p);
        if let Some(mut s) = s {
            scale_rows(&mut s, d);
            a += s * (dt * c);
        }
        let b = theta + r.component_mul(d) * dt;
        crate::linalg::solve(&a, &b)
    };
    th.filter(|t| t.iter().all(|v| v.is_finite()))
}

/// One side's bilateral controller with its estimate θ̂ and adaptive-law state, for an arm
/// of `N` joints and `P` parameters.
#[derive(Debug, Clone)]
pub struct Bilateral<N: Dim, P: Dim>
where
    DefaultAllocator: ArmDims<N, P>,
{
    cfg: ControllerConfig,
    dt: f64,
    theta: PVec<P>,
    ident: Identifier<N, P>,
    contact_projection: bool,
    tau_prev: Option<JVec<N>>,
    /// a_i e^{−f_i t} of eq. (16), advanced by its exact per-step factor e^{−f_i dt}.
    gamma_decaying: PVec<P>,
    gamma_decay: PVec<P>,
    /// Time the recursion above expects at the next step; any other `t` (a process that
    /// skipped steps) recomputes a_i e^{−f_i t} in closed form.
    gamma_t_next: f64,
    /// The per-joint gains λ, k, β (Λ, K, B of the law, diagonal).
    lambda: JVec<N>,
    k: JVec<N>,
    beta: JVec<N>,
}

impl<N: Dim, P: Dim> Bilateral<N, P>
where
    DefaultAllocator: ArmDims<N, P>,
{
    /// A controller of `n` joints stepping every `dt` seconds from θ̂0 (whose length is
    /// the parameter count). `contact_projection` enables eq. (41)'s projection on the
    /// motion direction (the slave side).
    pub fn new(
        cfg: &ControllerConfig,
        n: N,
        theta0: PVec<P>,
        dt: f64,
        contact_projection: bool,
    ) -> Self {
        let p = P::from_usize(theta0.len());
        Self {
            ident: Identifier::new(
                cfg.regressor,
                cfg.lambda_f,
                cfg.acgt.mu,
                cfg.acgt.eta,
                dt,
                n,
                p,
            ),
            cfg: cfg.clone(),
            dt,
            theta: theta0,
            contact_projection,
            tau_prev: None,
            gamma_decaying: PVec::from_fn_generic(p, U1, |i, _| cfg.acgt.gamma_a.get(i)),
            gamma_decay: PVec::from_fn_generic(p, U1, |i, _| (-cfg.acgt.gamma_f.get(i) * dt).exp()),
            gamma_t_next: 0.0,
            lambda: cfg.lambda.vector(n),
            k: cfg.k.vector(n),
            beta: cfg.beta.vector(n),
        }
    }

    /// Current estimate θ̂.
    pub fn theta_hat(&self) -> &PVec<P> {
        &self.theta
    }

    /// Computes the control torque for this step and advances θ̂ over the step.
    pub fn step<M>(&mut self, model: &M, inp: &Input<'_, N>) -> JVec<N>
    where
        M: RobotModel<N = N, P = P>,
    {
        let c = &self.cfg;
        let (lambda, k, beta) = (&self.lambda, &self.k, &self.beta);
        let (n, p) = (self.lambda.shape_generic().0, self.theta.shape_generic().0);
        let (e, de) = match inp.remote {
            Some((qr, dqr)) => (inp.q - qr, inp.dq - dqr),
            None => (JVec::zeros_generic(n, U1), JVec::zeros_generic(n, U1)),
        };
        let le = e.component_mul(lambda);
        let s = inp.dq + &le;
        let ybar = model.regressor(inp.q, inp.dq, &le, &de.component_mul(lambda));
        let coupling = (&le + de.component_mul(beta)).component_mul(k);
        let d = model.friction();
        // −D̂λe: friction is known, so its eq. (10) term uses the true D.
        let mut tau = -(&ybar * &self.theta) - coupling - (d * &e).component_mul(lambda);
        if c.kind != ControllerKind::Cac {
            tau -= inp.dq.component_mul(k);
        }

        let pair = if c.kind.identifies() {
            self.ident.observe(model, inp, self.tau_prev.as_ref())
        } else {
            None
        };
        let dt = self.dt;
        match c.kind {
            // The passivity-based controllers run elsewhere (`crate::passivity`): here they
            // would be P+d.
            ControllerKind::Pd
            | ControllerKind::Wave
            | ControllerKind::Tdpa
            | ControllerKind::Mmt
            | ControllerKind::None => {}
            ControllerKind::Ac => {
                let g = ybar.tr_mul(&s);
                let gamma = c.ac_gamma.vector(p);
                self.theta += g.component_mul(&gamma) * dt;
            }
            ControllerKind::Cac => {
                // θ̂̇ = Γ(Ȳᵀs' + κ Wᵀ(y − Wθ̂)) with s' = ė + λe, stepped semi-implicitly.
                let sc = &de + &le;
                let g = ybar.tr_mul(&sc);
                let gamma = c.cac_gamma.vector(p);
                let mut rhs = g;
                if let Some(o) = &pair {
                    rhs += &o.ytau * c.cac_kappa;
                }
                // diag(Γ)·YᵀY as a row scaling of YᵀY (no dense P×P×P product).
                let yty = pair.map(|o| o.yty);
                if let Some(th) = implicit_step(&self.theta, &gamma, yty, c.cac_kappa, &rhs, dt) {
                    self.theta = th;
                }
            }
            ControllerKind::Acgt => {
                let g = self.gradient(model, inp, &ybar, &s, &e, &de);
                let a_cfg = &c.acgt;
                // Γ(t) = diag(a_i e^{−f_i t} + b_i).
                if (inp.t - self.gamma_t_next).abs() > 1e-9 {
                    self.gamma_decaying = PVec::from_fn_generic(p, U1, |i, _| {
                        a_cfg.gamma_a.get(i) * (-a_cfg.gamma_f.get(i) * inp.t).exp()
                    });
                }
                self.gamma_t_next = inp.t + dt;
                let inv_gamma = PVec::from_fn_generic(p, U1, |i, _| {
                    1.0 / (self.gamma_decaying[i] + a_cfg.gamma_b.get(i))
                });
                self.gamma_decaying.component_mul_assign(&self.gamma_decay);
                let (yty, ytau) = match pair {
                    Some(o) => (o.yty, o.ytau),
                    None => (OMatrix::zeros_generic(p, p), PVec::zeros_generic(p, U1)),
                };
                // ξ1 of eq. (15). With N < P joints YᵀY is rank ≤ N, so λmin = 0 exactly.
                let lmin = if n.value() < p.value() {
                    0.0
                } else {
                    crate::linalg::symmetric_min_eigenvalue(&yty).max(0.0)
                };
                let xi1 = a_cfg.alpha * g.norm() / (lmin + a_cfg.delta);
                let xi = xi1 + a_cfg.xi2;
                // Eq. (14) with z = R − Pθ̂ and ε = y − Yθ̂ is linear in θ̂ and stiff for
                // large ξ2·P: step the linear part implicitly (one P×P solve), the gradient
                // term explicitly. I + dt Γ⁻¹ S with S ⪰ 0 is never singular
                // ([`implicit_step`]: Γ⁻¹·S as a row scaling, or the symmetric form).
                let rhs = g + &self.ident.r * xi + ytau * xi1;
                let s_mat = &self.ident.p * xi + yty * xi1;
                if let Some(th) = implicit_step(&self.theta, &inv_gamma, Some(s_mat), 1.0, &rhs, dt)
                {
                    self.theta = th;
                }
            }
        }
        self.tau_prev = Some(tau.clone());
        tau
    }

    /// Gradient term Ȳᵀs of eq. (14), or eq. (42)'s Ȳ(q, q̇, ē, ē̇)ᵀ s̄ on the slave in
    /// contact (|τ_e| ≥ ρ): s, e and ė are projected on the motion direction q̇. When q̇ is
    /// too small to define a direction the slave in contact skips the gradient term.
    fn gradient<M>(
        &self,
        model: &M,
        inp: &Input<'_, N>,
        ybar: &Reg<N, P>,
        s: &JVec<N>,
        e: &JVec<N>,
        de: &JVec<N>,
    ) -> PVec<P>
    where
        M: RobotModel<N = N, P = P>,
    {
        let a = &self.cfg.acgt;
        if !self.contact_projection || inp.tau_ext.norm() < a.rho_nm {
            return ybar.tr_mul(s);
        }
        let n2 = inp.dq.norm_squared();
        if n2.sqrt() < a.v_min_rad_s {
            return PVec::zeros_generic(self.theta.shape_generic().0, U1);
        }
        let proj = |x: &JVec<N>| inp.dq * (x.dot(inp.dq) / n2);
        let (sb, eb, deb) = (proj(s), proj(e), proj(de));
        let l = &self.lambda;
        model
            .regressor(inp.q, inp.dq, &eb.component_mul(l), &deb.component_mul(l))
            .tr_mul(&sb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector, SMatrix, SVector};

    /// A symmetric positive semi-definite S = AᵀA of rank `rank`, a θ̂, an r and gains.
    fn system(rank: usize, seed: u64) -> (DMatrix<f64>, DVector<f64>, DVector<f64>, DVector<f64>) {
        let mut rng = crate::rng::Rng::new(seed);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
        let a = DMatrix::from_fn(rank, 5, |_, _| u(-3.0, 3.0));
        let theta = DVector::from_fn(5, |_, _| u(-1.0, 1.0));
        let r = DVector::from_fn(5, |_, _| u(-10.0, 10.0));
        let d = DVector::from_fn(5, |_, _| u(0.01, 20.0));
        (a.tr_mul(&a) * 40.0, theta, r, d)
    }

    #[test]
    fn the_symmetric_implicit_step_solves_the_system_the_elimination_solves() {
        for (seed, rank) in [(1, 5), (2, 2), (3, 1), (4, 3)] {
            let (s, theta, r, d) = system(rank, seed);
            let fixed = |m: &DMatrix<f64>| SMatrix::<f64, 5, 5>::from_column_slice(m.as_slice());
            let fv = |v: &DVector<f64>| SVector::<f64, 5>::from_column_slice(v.as_slice());
            for (c, dt) in [(1.0, 1e-3), (7.5, 1e-3), (1.0, 0.5)] {
                // The fixed-size arm: elimination; the run-time-sized: Cholesky.
                let e = implicit_step(&fv(&theta), &fv(&d), Some(fixed(&s)), c, &fv(&r), dt)
                    .expect("elimination");
                let ch = implicit_step(&theta, &d, Some(s.clone()), c, &r, dt).expect("cholesky");
                let scale = e.norm().max(1.0);
                for i in 0..5 {
                    assert!(
                        (e[i] - ch[i]).abs() <= 1e-12 * scale,
                        "seed {seed} c {c} dt {dt}: {} against {}",
                        e[i],
                        ch[i]
                    );
                }
                // And it is the solution: (I + dt c D S) θ' = θ + dt D r.
                let lhs = &ch + (DMatrix::from_diagonal(&d) * &s * &ch) * (dt * c);
                let rhs = &theta + d.component_mul(&r) * dt;
                assert!((lhs - rhs).norm() <= 1e-9 * scale);
            }
            // S = 0: θ' = θ + dt D r on both paths.
            let none = implicit_step(&theta, &d, None, 1.0, &r, 1e-3).expect("none");
            let want = &theta + d.component_mul(&r) * 1e-3;
            assert!((none - want).norm() <= 1e-14);
        }
    }

    #[test]
    fn a_zero_gain_holds_its_parameter_on_the_elimination_path() {
        let (s, theta, r, mut d) = system(5, 9);
        d[2] = 0.0;
        let th = implicit_step(&theta, &d, Some(s), 1.0, &r, 1e-3).expect("solved");
        assert_eq!(th[2], theta[2]);
        let (s, theta, r, mut d) = system(5, 10);
        d[0] = f64::NAN;
        assert!(implicit_step(&theta, &d, Some(s), 1.0, &r, 1e-3).is_none());
    }
}
