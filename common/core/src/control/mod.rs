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

pub use config::{AcgtConfig, ControllerConfig, ControllerKind, RegressorKind};

use crate::model::RobotModel;
use identifier::Identifier;
use nalgebra::{SMatrix, SVector};

/// What a controller sees at one control step.
#[derive(Debug, Clone, Copy)]
pub struct Input<const N: usize> {
    /// Time since the run's common start, s.
    pub t: f64,
    /// Measured joint positions, rad.
    pub q: SVector<f64, N>,
    /// Measured joint velocities, rad/s.
    pub dq: SVector<f64, N>,
    /// Measured external torque (slave: force sensor mapped by Jᵀ; master: hand force).
    pub tau_ext: SVector<f64, N>,
    /// The plant's true acceleration at the start of the previous step, the one that
    /// step's logged row reports (ideal regressor only): Y(q, q̇, q̇, q̈)θ = τ + τ_ext − Dq̇
    /// holds exactly for that row, so ideal identification data lag one step.
    pub ddq_prev: Option<SVector<f64, N>>,
    /// Newest remote sample (q_r, q̇_r), or None before the first one.
    pub remote: Option<(SVector<f64, N>, SVector<f64, N>)>,
}

/// One side's bilateral controller with its estimate θ̂ and adaptive-law state.
#[derive(Debug, Clone)]
pub struct Bilateral<const N: usize, const P: usize> {
    cfg: ControllerConfig,
    dt: f64,
    theta: SVector<f64, P>,
    ident: Identifier<N, P>,
    contact_projection: bool,
    tau_prev: Option<SVector<f64, N>>,
    /// a_i e^{−f_i t} of eq. (16), advanced by its exact per-step factor e^{−f_i dt}.
    gamma_decaying: SVector<f64, P>,
    gamma_decay: SVector<f64, P>,
    /// Time the recursion above expects at the next step; any other `t` (a process that
    /// skipped steps) recomputes a_i e^{−f_i t} in closed form.
    gamma_t_next: f64,
}

impl<const N: usize, const P: usize> Bilateral<N, P> {
    /// A controller stepping every `dt` seconds from θ̂0. `contact_projection` enables
    /// eq. (41)'s projection on the motion direction (the slave side).
    pub fn new(
        cfg: &ControllerConfig,
        theta0: SVector<f64, P>,
        dt: f64,
        contact_projection: bool,
    ) -> Self {
        Self {
            ident: Identifier::new(cfg.regressor, cfg.lambda_f, cfg.acgt.mu, cfg.acgt.eta, dt),
            cfg: cfg.clone(),
            dt,
            theta: theta0,
            contact_projection,
            tau_prev: None,
            gamma_decaying: SVector::from_fn(|i, _| {
                cfg.acgt.gamma_a.get(i).copied().unwrap_or(1.0)
            }),
            gamma_decay: SVector::from_fn(|i, _| {
                (-cfg.acgt.gamma_f.get(i).copied().unwrap_or(0.0) * dt).exp()
            }),
            gamma_t_next: 0.0,
        }
    }

    /// Current estimate θ̂.
    pub fn theta_hat(&self) -> SVector<f64, P> {
        self.theta
    }

    /// Computes the control torque for this step and advances θ̂ over the step.
    pub fn step<M: RobotModel<N, P>>(&mut self, model: &M, inp: &Input<N>) -> SVector<f64, N> {
        let c = &self.cfg;
        let (lambda, k, beta) = (c.lambda, c.k, c.beta);
        let (e, de) = match inp.remote {
            Some((qr, dqr)) => (inp.q - qr, inp.dq - dqr),
            None => (SVector::zeros(), SVector::zeros()),
        };
        let s = inp.dq + e * lambda;
        let ybar = model.regressor(&inp.q, &inp.dq, &(e * lambda), &(de * lambda));
        let coupling = (e * lambda + de * beta) * k;
        let d = model.friction();
        // −D̂λe: friction is known, so its eq. (10) term uses the true D.
        let mut tau = -(ybar * self.theta) - coupling - d * e * lambda;
        if c.kind != ControllerKind::Cac {
            tau -= inp.dq * k;
        }

        let pair = if c.kind.identifies() {
            self.ident.observe(model, inp, self.tau_prev)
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
            | ControllerKind::None => {}
            ControllerKind::Ac => {
                let g = ybar.transpose() * s;
                let gamma =
                    SVector::<f64, P>::from_fn(|i, _| c.ac_gamma.get(i).copied().unwrap_or(0.0));
                self.theta += g.component_mul(&gamma) * dt;
            }
            ControllerKind::Cac => {
                // θ̂̇ = Γ(Ȳᵀs' + κ Wᵀ(y − Wθ̂)) with s' = ė + λe, stepped semi-implicitly.
                let sc = de + e * lambda;
                let g = ybar.transpose() * sc;
                let gamma =
                    SVector::<f64, P>::from_fn(|i, _| c.cac_gamma.get(i).copied().unwrap_or(0.0));
                let (mut a, mut b) = (SMatrix::<f64, P, P>::identity(), self.theta);
                let mut rhs = g;
                if let Some((y, yt)) = &pair {
                    a += SMatrix::from_diagonal(&gamma) * (y.transpose() * y) * (dt * c.cac_kappa);
                    rhs += y.transpose() * yt * c.cac_kappa;
                }
                b += rhs.component_mul(&gamma) * dt;
                if let Some(th) = crate::linalg::solve(&a, &b) {
                    self.theta = th;
                }
            }
            ControllerKind::Acgt => {
                let g = self.gradient(model, inp, &ybar, &s, &e, &de);
                let a_cfg = &c.acgt;
                // Γ(t) = diag(a_i e^{−f_i t} + b_i).
                if (inp.t - self.gamma_t_next).abs() > 1e-9 {
                    self.gamma_decaying = SVector::from_fn(|i, _| {
                        let a = a_cfg.gamma_a.get(i).copied().unwrap_or(1.0);
                        a * (-a_cfg.gamma_f.get(i).copied().unwrap_or(0.0) * inp.t).exp()
                    });
                }
                self.gamma_t_next = inp.t + dt;
                let inv_gamma = SVector::<f64, P>::from_fn(|i, _| {
                    1.0 / (self.gamma_decaying[i] + a_cfg.gamma_b.get(i).copied().unwrap_or(1.0))
                });
                self.gamma_decaying = self.gamma_decaying.component_mul(&self.gamma_decay);
                let (yty, ytau) = match &pair {
                    Some((y, yt)) => (y.transpose() * y, y.transpose() * yt),
                    None => (SMatrix::zeros(), SVector::zeros()),
                };
                // ξ1 of eq. (15). With N < P joints YᵀY is rank ≤ N, so λmin = 0 exactly.
                let lmin = if N < P {
                    0.0
                } else {
                    crate::linalg::symmetric_min_eigenvalue(&yty).max(0.0)
                };
                let xi1 = a_cfg.alpha * g.norm() / (lmin + a_cfg.delta);
                let xi = xi1 + a_cfg.xi2;
                // Eq. (14) with z = R − Pθ̂ and ε = y − Yθ̂ is linear in θ̂ and stiff for
                // large ξ2·P: step the linear part implicitly (one P×P solve), the gradient
                // term explicitly. I + dt Γ⁻¹ S with S ⪰ 0 is never singular.
                let ginv = SMatrix::<f64, P, P>::from_diagonal(&inv_gamma);
                let a =
                    SMatrix::<f64, P, P>::identity() + ginv * (self.ident.p * xi + yty * xi1) * dt;
                let rhs = g + self.ident.r * xi + ytau * xi1;
                let b = self.theta + rhs.component_mul(&inv_gamma) * dt;
                if let Some(th) = crate::linalg::solve(&a, &b) {
                    self.theta = th;
                }
            }
        }
        self.tau_prev = Some(tau);
        tau
    }

    /// Gradient term Ȳᵀs of eq. (14), or eq. (42)'s Ȳ(q, q̇, ē, ē̇)ᵀ s̄ on the slave in
    /// contact (|τ_e| ≥ ρ): s, e and ė are projected on the motion direction q̇. When q̇ is
    /// too small to define a direction the slave in contact skips the gradient term.
    fn gradient<M: RobotModel<N, P>>(
        &self,
        model: &M,
        inp: &Input<N>,
        ybar: &SMatrix<f64, N, P>,
        s: &SVector<f64, N>,
        e: &SVector<f64, N>,
        de: &SVector<f64, N>,
    ) -> SVector<f64, P> {
        let a = &self.cfg.acgt;
        if !self.contact_projection || inp.tau_ext.norm() < a.rho_nm {
            return ybar.transpose() * s;
        }
        let n2 = inp.dq.norm_squared();
        if n2.sqrt() < a.v_min_rad_s {
            return SVector::zeros();
        }
        let proj = |x: &SVector<f64, N>| inp.dq * (x.dot(&inp.dq) / n2);
        let (sb, eb, deb) = (proj(s), proj(e), proj(de));
        let l = self.cfg.lambda;
        model
            .regressor(&inp.q, &inp.dq, &(eb * l), &(deb * l))
            .transpose()
            * sb
    }
}
