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

use crate::model::RobotModel;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Which bilateral controller runs on both sides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// The paper's adaptive controller with guaranteed transient performance (eq. 10, 14–16,
    /// 41–42).
    Acgt,
    /// Nuño, Ortega, Basañez (2010): eq. (10) with the plain gradient law θ̂̇ = Γ Ȳᵀs.
    Ac,
    /// Composite adaptive control (Slotine & Li composite law) without local damping.
    Cac,
    /// Eq. (10) with θ̂ frozen at θ̂0: proportional coupling plus local damping.
    Pd,
    /// Wave variables (scattering) in the velocity–force architecture, with or without
    /// the wave-integral drift correction ([`crate::passivity`], `[controller.wave]`).
    Wave,
    /// The time-domain passivity approach on a position–force coupling
    /// ([`crate::passivity`], `[controller.tdpa]`).
    Tdpa,
}

impl ControllerKind {
    /// Every controller, in the order the comparisons list them.
    pub const ALL: [Self; 6] = [
        Self::Acgt,
        Self::Ac,
        Self::Cac,
        Self::Pd,
        Self::Wave,
        Self::Tdpa,
    ];

    /// What its samples carry besides the state.
    pub fn layout(self) -> crate::msg::Layout {
        match self {
            Self::Wave => crate::msg::Layout::Wave,
            Self::Tdpa => crate::msg::Layout::Power,
            _ => crate::msg::Layout::State,
        }
    }

    /// Whether it identifies θ from a regressor (`controller.regressor` matters): ACGT and
    /// CAC.
    pub fn identifies(self) -> bool {
        matches!(self, Self::Acgt | Self::Cac)
    }

    /// Its scenario name (`controller.kind`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Acgt => "acgt",
            Self::Ac => "ac",
            Self::Cac => "cac",
            Self::Pd => "pd",
            Self::Wave => "wave",
            Self::Tdpa => "tdpa",
        }
    }

    /// The `--set` override that selects it: `controller.kind="acgt"`.
    pub fn set(self) -> String {
        format!("controller.kind=\"{}\"", self.name())
    }
}

/// How the identification part of ACGT and CAC obtains its regressor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RegressorKind {
    /// `Y(q, q̇, q̇, q̈)` with the plant's true acceleration (simulation only).
    Ideal,
    /// Slotine & Li's filtered regressor `W(q, q̇)` and filtered torque (Remark 3): no
    /// acceleration needed, the default for processes.
    Filtered,
}

/// ACGT adaptive-law constants (eq. 14–16, 41).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AcgtConfig {
    /// μ of eq. (14): gain of the low-pass filters P and R.
    pub mu: f64,
    /// η of eq. (14): bandwidth of the low-pass filters P and R, 1/s.
    pub eta: f64,
    /// ξ2 of eq. (14).
    pub xi2: f64,
    /// α of eq. (15).
    pub alpha: f64,
    /// δ of eq. (15).
    pub delta: f64,
    /// a_i of eq. (16): Γ(t) = diag(a_i e^{−f_i t} + b_i).
    pub gamma_a: [f64; 3],
    /// b_i of eq. (16).
    pub gamma_b: [f64; 3],
    /// f_i of eq. (16), constant, 1/s.
    pub gamma_f: [f64; 3],
    /// ρ of eq. (41): contact threshold on |τ_e|, N·m.
    pub rho_nm: f64,
    /// Below this joint speed the motion direction of eq. (41) is undefined and the slave
    /// skips the gradient term, rad/s.
    pub v_min_rad_s: f64,
}

/// The single source of the ACGT constants: the values every shipped scenario uses (a
/// scenario names only what differs; a test checks that none repeats a default).
impl Default for AcgtConfig {
    fn default() -> Self {
        Self {
            mu: 5.0,
            eta: 1.0,
            xi2: 50.0,
            alpha: 0.1,
            delta: 1.0,
            gamma_a: [1.0; 3],
            gamma_b: [0.5; 3],
            gamma_f: [1.0; 3],
            rho_nm: 0.5,
            v_min_rad_s: 1e-3,
        }
    }
}

/// Controller selection and gains; one configuration serves both sides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Which controller.
    pub kind: ControllerKind,
    /// Regressor variant for the identification terms.
    pub regressor: RegressorKind,
    /// Initial estimate θ̂0 = [α β ε].
    pub theta0: [f64; 3],
    /// k of eq. (10), N·m·s/rad.
    pub k: f64,
    /// λ of eq. (8), 1/s.
    pub lambda: f64,
    /// β of eq. (10), s.
    pub beta: f64,
    /// λf of the filtered regressor, 1/s.
    pub lambda_f: f64,
    /// ACGT constants.
    pub acgt: AcgtConfig,
    /// AC gradient gain Γ_AC (diagonal).
    pub ac_gamma: [f64; 3],
    /// CAC gradient gain (diagonal).
    pub cac_gamma: [f64; 3],
    /// CAC weight of the prediction-error term.
    pub cac_kappa: f64,
    /// Wave-variable constants (`kind = "wave"`).
    pub wave: crate::passivity::WaveConfig,
    /// TDPA constants (`kind = "tdpa"`).
    pub tdpa: crate::passivity::TdpaConfig,
}

impl ControllerConfig {
    /// Checks every gain: what [`crate::scenario::Scenario::validate`] asks of `[controller]`. The error names the scenario key at fault and why.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let c = self;
        for (key, v) in [
            ("controller.k", c.k),
            ("controller.lambda", c.lambda),
            ("controller.lambda_f", c.lambda_f),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, format!("expected a positive number, got {v}")));
            }
        }
        if !(c.beta.is_finite() && c.beta >= 0.0) {
            return Err((
                "controller.beta",
                format!("expected a non-negative number, got {}", c.beta),
            ));
        }
        for (key, arr) in [
            ("controller.theta0", c.theta0),
            ("controller.ac_gamma", c.ac_gamma),
            ("controller.cac_gamma", c.cac_gamma),
            ("controller.acgt.gamma_a", c.acgt.gamma_a),
            ("controller.acgt.gamma_b", c.acgt.gamma_b),
            ("controller.acgt.gamma_f", c.acgt.gamma_f),
        ] {
            if arr.iter().any(|v| !v.is_finite() || *v < 0.0) {
                return Err((
                    key,
                    format!("expected finite non-negative numbers, got {arr:?}"),
                ));
            }
        }
        if c.acgt.gamma_b.iter().any(|v| *v <= 0.0) {
            return Err((
                "controller.acgt.gamma_b",
                "expected positive numbers (Γ(t) > 0)".into(),
            ));
        }
        let a = &c.acgt;
        for (key, v) in [
            ("controller.acgt.mu", a.mu),
            ("controller.acgt.eta", a.eta),
            ("controller.acgt.delta", a.delta),
            // ρ = 0 would put the slave "in contact" whenever |τe| ≥ 0, i.e. always.
            ("controller.acgt.rho_nm", a.rho_nm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, format!("expected a positive number, got {v}")));
            }
        }
        if c.wave.b.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err((
                "controller.wave.b",
                format!("expected positive wave impedances, got {:?}", c.wave.b),
            ));
        }
        for (key, v) in [
            ("controller.acgt.xi2", a.xi2),
            ("controller.acgt.alpha", a.alpha),
            ("controller.acgt.v_min_rad_s", a.v_min_rad_s),
            ("controller.cac_kappa", c.cac_kappa),
            ("controller.wave.kp", c.wave.kp),
            ("controller.wave.kd", c.wave.kd),
            ("controller.tdpa.kp", c.tdpa.kp),
            ("controller.tdpa.kd", c.tdpa.kd),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, format!("expected a non-negative number, got {v}")));
            }
        }
        Ok(())
    }
}

/// The single source of the controller defaults: the paper's free-motion settings. ACGT with
/// the filtered regressor (Remark 3: no acceleration needed, what the processes run),
/// θ̂0 = [4.1 1.9 1.7] as in the paper, and gains chosen by a grid search over
/// k ∈ {100..300}, λ ∈ {1..3}, β ∈ {0.1..0.5}: the lowest k that meets settle(2°) ≤ 1.5 s
/// and settle(0.2°) ≤ 2.5 s with margin (k = 150, λ = 1.2, β = 0.15).
impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Acgt,
            regressor: RegressorKind::Filtered,
            theta0: [4.1, 1.9, 1.7],
            k: 150.0,
            lambda: 1.2,
            beta: 0.15,
            lambda_f: 20.0,
            acgt: AcgtConfig::default(),
            ac_gamma: [2.0; 3],
            cac_gamma: [2.0; 3],
            cac_kappa: 1.0,
            wave: crate::passivity::WaveConfig::default(),
            tdpa: crate::passivity::TdpaConfig::default(),
        }
    }
}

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

/// Exact discretisation coefficients of `ż = −a z + u(t)` over a step `h`
/// with `u` linear between samples (first-order hold; also exact for a held `u`).
#[derive(Debug, Clone, Copy)]
struct Foh {
    decay: f64,
    held: f64,
    ramp: f64,
}

impl Foh {
    fn new(a: f64, h: f64) -> Self {
        let decay = (-a * h).exp();
        // φ1 = ∫0^h e^{−a(h−σ)} dσ, φ2 = ∫0^h e^{−a(h−σ)} σ/h dσ; expm1 keeps small a·h exact.
        let held = -(-a * h).exp_m1() / a;
        let ramp = (h - held) / (a * h);
        Self { decay, held, ramp }
    }

    fn step<T>(&self, z: T, u0: T, u1: T) -> T
    where
        T: Copy
            + std::ops::Mul<f64, Output = T>
            + std::ops::Add<Output = T>
            + std::ops::Sub<Output = T>,
    {
        z * self.decay + u0 * self.held + (u1 - u0) * self.ramp
    }
}

/// Per-step data of the filtered regressor.
#[derive(Debug, Clone, Copy)]
struct FilterState<const N: usize, const P: usize> {
    y1: SMatrix<f64, N, P>,
    y2: SMatrix<f64, N, P>,
    z1: SMatrix<f64, N, P>,
    z2: SMatrix<f64, N, P>,
    /// Filtered control torque (held over each step: exact).
    yf_tau: SVector<f64, N>,
    /// Filtered external minus friction torque (first-order hold between samples).
    yf_ext: SVector<f64, N>,
    ext: SVector<f64, N>,
}

/// The identification pipeline shared by ACGT and CAC: it yields, at each step, a pair
/// (Y, y) with y = Yθ in the absence of noise, and keeps eq. (14)'s low-pass filters
/// P = μ∫e^{−η(t−σ)}YᵀY dσ and R = μ∫e^{−η(t−σ)}Yᵀy dσ, so z = Pθ̃ = R − Pθ̂.
#[derive(Debug, Clone)]
struct Identifier<const N: usize, const P: usize> {
    kind: RegressorKind,
    lambda_f: f64,
    foh_f: Foh,
    pr_decay: f64,
    pr_gain: f64,
    p: SMatrix<f64, P, P>,
    r: SVector<f64, P>,
    filt: Option<FilterState<N, P>>,
    prev: Option<(SVector<f64, N>, SVector<f64, N>, SVector<f64, N>)>,
}

impl<const N: usize, const P: usize> Identifier<N, P> {
    fn new(kind: RegressorKind, lambda_f: f64, mu: f64, eta: f64, dt: f64) -> Self {
        let pr_decay = (-eta * dt).exp();
        Self {
            kind,
            lambda_f,
            foh_f: Foh::new(lambda_f, dt),
            pr_decay,
            pr_gain: -mu * (-eta * dt).exp_m1() / eta,
            p: SMatrix::zeros(),
            r: SVector::zeros(),
            filt: None,
            prev: None,
        }
    }

    /// Newest (Y, y) pair. `tau_prev` is the control torque applied over the last step.
    fn observe<M: RobotModel<N, P>>(
        &mut self,
        model: &M,
        inp: &Input<N>,
        tau_prev: Option<SVector<f64, N>>,
    ) -> Option<(SMatrix<f64, N, P>, SVector<f64, N>)> {
        let d = model.friction();
        let pair = match self.kind {
            RegressorKind::Ideal => {
                // Y(q, q̇, q̇, q̈)θ = τ + τ_ext − D q̇ over the step that just ended.
                let pair = match (self.prev, inp.ddq_prev, tau_prev) {
                    (Some((q, dq, ext)), Some(ddq), Some(tau)) => {
                        Some((model.regressor(&q, &dq, &dq, &ddq), tau + ext - d * dq))
                    }
                    _ => None,
                };
                self.prev = Some((inp.q, inp.dq, inp.tau_ext));
                pair
            }
            RegressorKind::Filtered => {
                let lf = self.lambda_f;
                let y1 = model.momentum_regressor(&inp.q, &inp.dq);
                let y2 = model.coriolis_t_regressor(&inp.q, &inp.dq);
                let ext = inp.tau_ext - d * inp.dq;
                let next = match (self.filt, tau_prev) {
                    (Some(f), Some(tau)) => FilterState {
                        y1,
                        y2,
                        z1: self.foh_f.step(f.z1, f.y1, y1),
                        z2: self.foh_f.step(f.z2, f.y2, y2),
                        // ẏ = −λf y + λf u: the control torque is held, so this is exact.
                        yf_tau: f.yf_tau * self.foh_f.decay + tau * (lf * self.foh_f.held),
                        yf_ext: self.foh_f.step(f.yf_ext, f.ext * lf, ext * lf),
                        ext,
                    },
                    // Z1(0) = Y1(0)/λf makes the filtered derivative of M q̇ start at zero,
                    // like the filtered torque (so y_f = Wθ holds from t = 0 even when the
                    // arm starts moving).
                    _ => FilterState {
                        y1,
                        y2,
                        z1: y1 / lf,
                        z2: SMatrix::zeros(),
                        yf_tau: SVector::zeros(),
                        yf_ext: SVector::zeros(),
                        ext,
                    },
                };
                self.filt = Some(next);
                let w = (next.y1 - next.z1 * lf + next.z2) * lf;
                Some((w, next.yf_tau + next.yf_ext))
            }
        };
        if let Some((y, tau)) = &pair {
            let yt = y.transpose();
            self.p = self.p * self.pr_decay + yt * y * self.pr_gain;
            self.r = self.r * self.pr_decay + yt * tau * self.pr_gain;
        }
        pair
    }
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
            ControllerKind::Pd | ControllerKind::Wave | ControllerKind::Tdpa => {}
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn foh_is_exact_for_linear_input() {
        // ż = −a z + u0 + (u1−u0) t/h from z(0)=z0, closed form at t = h.
        let (a, h, z0, u0, u1) = (7.0_f64, 0.01_f64, 0.3_f64, 2.0_f64, -1.0_f64);
        let f = Foh::new(a, h);
        let slope = (u1 - u0) / h;
        // Particular solution z_p(t) = c0 + c1 t with c1 = slope/a, c0 = (u0 − c1)/a.
        let c1 = slope / a;
        let c0 = (u0 - c1) / a;
        let exact = c0 + c1 * h + (z0 - c0) * (-a * h).exp();
        assert!((f.step(z0, u0, u1) - exact).abs() < 1e-14);
    }
}
