//! What the controllers are told to be: [`ControllerKind`], [`RegressorKind`], the gains
//! ([`ControllerConfig`], [`AcgtConfig`]) with their defaults, and the check of their ranges.

pub use crate::gain::Gain;
use nalgebra::{allocator::Allocator, DefaultAllocator, Dim, OVector, U1};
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
    /// Model-mediated teleoperation: the master touches a local model of the slave's
    /// environment, estimated at the slave ([`crate::mmt`], `[controller.mmt]`).
    Mmt,
    /// No controller: zero control torque on both sides, each plant on its own (the
    /// operator's hand and the wall still act on it), so its dynamics can be checked against
    /// another implementation by letting it move freely. Not one of the compared
    /// controllers ([`ControllerKind::ALL`]).
    None,
}

impl ControllerKind {
    /// Every controller, in the order the comparisons list them ([`ControllerKind::None`] is
    /// not one).
    pub const ALL: [Self; 7] = [
        Self::Acgt,
        Self::Ac,
        Self::Cac,
        Self::Pd,
        Self::Wave,
        Self::Tdpa,
        Self::Mmt,
    ];

    /// What its samples carry besides the state.
    pub fn layout(self) -> crate::msg::Layout {
        match self {
            Self::Wave => crate::msg::Layout::Wave,
            Self::Tdpa => crate::msg::Layout::Power,
            Self::Mmt => crate::msg::Layout::Model,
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
            Self::Mmt => "mmt",
            Self::None => "none",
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
    /// a_i of eq. (16): Γ(t) = diag(a_i e^{−f_i t} + b_i), per parameter.
    pub gamma_a: Gain,
    /// b_i of eq. (16).
    pub gamma_b: Gain,
    /// f_i of eq. (16), constant, 1/s.
    pub gamma_f: Gain,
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
            gamma_a: Gain::One(1.0),
            gamma_b: Gain::One(0.5),
            gamma_f: Gain::One(1.0),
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
    /// Initial estimate θ̂0, one value per parameter (the paper's arm: [α β ε]; an arm
    /// from URDF: its base parameters, `teleop robot` lists them).
    pub theta0: Vec<f64>,
    /// θ̂0 as the arm's true parameters each scaled by 1 + s·u, u uniform in [−1, 1] from
    /// the scenario's seed (instead of `theta0`).
    pub theta0_scale: Option<f64>,
    /// k of eq. (10), N·m·s/rad (per joint: K = diag(k)).
    pub k: Gain,
    /// λ of eq. (8), 1/s (per joint: Λ = diag(λ)).
    pub lambda: Gain,
    /// β of eq. (10), s (per joint).
    pub beta: Gain,
    /// λf of the filtered regressor, 1/s.
    pub lambda_f: f64,
    /// ACGT constants.
    pub acgt: AcgtConfig,
    /// AC gradient gain Γ_AC (diagonal, per parameter).
    pub ac_gamma: Gain,
    /// CAC gradient gain (diagonal, per parameter).
    pub cac_gamma: Gain,
    /// CAC weight of the prediction-error term.
    pub cac_kappa: f64,
    /// Wave-variable constants (`kind = "wave"`).
    pub wave: crate::passivity::WaveConfig,
    /// TDPA constants (`kind = "tdpa"`).
    pub tdpa: crate::passivity::TdpaConfig,
    /// Model-mediated teleoperation constants (`kind = "mmt"`).
    pub mmt: crate::mmt::MmtConfig,
}

/// The random stream θ̂0's perturbation draws from (`controller.theta0_scale`): apart from
/// the channels' streams of the same seed.
pub const THETA0_STREAM: u64 = 0x7e7a_0001;

impl ControllerConfig {
    /// θ̂0 for an arm whose true parameters are `theta`: `theta0` as given, or, with
    /// `theta0_scale` s, θ_i (1 + s u_i) with u_i uniform in [−1, 1] drawn from the
    /// scenario `seed` (`THETA0_STREAM`); both sides draw the same.
    pub fn theta0_for<P: Dim>(&self, theta: &OVector<f64, P>, seed: u64) -> OVector<f64, P>
    where
        DefaultAllocator: Allocator<P>,
    {
        let p = theta.shape_generic().0;
        match self.theta0_scale {
            None => OVector::from_fn_generic(p, U1, |i, _| {
                self.theta0.get(i).copied().unwrap_or(f64::NAN)
            }),
            Some(s) => {
                let mut rng = crate::rng::Rng::derive(seed, THETA0_STREAM);
                OVector::from_fn_generic(p, U1, |i, _| {
                    theta[i] * (1.0 + s * (2.0 * rng.uniform() - 1.0))
                })
            }
        }
    }

    /// Checks every gain for an arm of `joints` joints and `params` parameters: what
    /// [`crate::scenario::Scenario::validate`] asks of `[controller]`. The error names the
    /// scenario key at fault and why.
    pub fn validate(&self, joints: usize, params: usize) -> Result<(), (&'static str, String)> {
        let c = self;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        const POS: &str = "a positive number";
        const NON_NEG: &str = "a non-negative number";
        c.k.check("controller.k", joints, "joint", positive, POS)?;
        c.lambda
            .check("controller.lambda", joints, "joint", positive, POS)?;
        if !positive(c.lambda_f) {
            return Err((
                "controller.lambda_f",
                format!("expected a positive number, got {}", c.lambda_f),
            ));
        }
        c.beta
            .check("controller.beta", joints, "joint", non_negative, NON_NEG)?;
        match c.theta0_scale {
            Some(s) if !(s.is_finite() && (0.0..1.0).contains(&s)) => {
                return Err((
                    "controller.theta0_scale",
                    format!("expected a number in [0, 1), got {s}"),
                ));
            }
            Some(_) => {}
            None => {
                if c.theta0.len() != params {
                    return Err((
                        "controller.theta0",
                        format!(
                            "expected {params} numbers (one per parameter), got {}; or give `controller.theta0_scale`",
                            c.theta0.len()
                        ),
                    ));
                }
                if let Some(v) = c.theta0.iter().find(|v| !v.is_finite()) {
                    return Err((
                        "controller.theta0",
                        format!("expected finite numbers, got {v}"),
                    ));
                }
            }
        }
        for (key, g) in [
            ("controller.ac_gamma", &c.ac_gamma),
            ("controller.cac_gamma", &c.cac_gamma),
            ("controller.acgt.gamma_a", &c.acgt.gamma_a),
            ("controller.acgt.gamma_f", &c.acgt.gamma_f),
        ] {
            g.check(
                key,
                params,
                "parameter",
                non_negative,
                "finite non-negative numbers",
            )?;
        }
        c.acgt.gamma_b.check(
            "controller.acgt.gamma_b",
            params,
            "parameter",
            positive,
            "positive numbers (Γ(t) > 0)",
        )?;
        let a = &c.acgt;
        for (key, v) in [
            ("controller.acgt.mu", a.mu),
            ("controller.acgt.eta", a.eta),
            ("controller.acgt.delta", a.delta),
            // ρ = 0 would put the slave "in contact" whenever |τe| ≥ 0, i.e. always.
            ("controller.acgt.rho_nm", a.rho_nm),
        ] {
            if !positive(v) {
                return Err((key, format!("expected a positive number, got {v}")));
            }
        }
        // The per-joint gains of a controller that does not run need not match the arm
        // (the defaults are the paper's arm's), but their values must be valid.
        let count = |g: &Gain, kind: ControllerKind| match g {
            Gain::Each(v) if c.kind != kind => v.len(),
            _ => joints,
        };
        let (wave, tdpa, mmt) = (
            ControllerKind::Wave,
            ControllerKind::Tdpa,
            ControllerKind::Mmt,
        );
        c.wave.b.check(
            "controller.wave.b",
            count(&c.wave.b, wave),
            "joint",
            positive,
            "positive wave impedances",
        )?;
        for (key, g, kind) in [
            ("controller.wave.kp", &c.wave.kp, wave),
            ("controller.wave.kd", &c.wave.kd, wave),
            ("controller.tdpa.kp", &c.tdpa.kp, tdpa),
            ("controller.tdpa.kd", &c.tdpa.kd, tdpa),
            ("controller.tdpa.drift_gain", &c.tdpa.drift_gain, tdpa),
            ("controller.tdpa.drift_damping", &c.tdpa.drift_damping, tdpa),
            ("controller.mmt.kp", &c.mmt.kp, mmt),
            ("controller.mmt.kd", &c.mmt.kd, mmt),
            ("controller.mmt.master_damping", &c.mmt.master_damping, mmt),
        ] {
            g.check(key, count(g, kind), "joint", non_negative, NON_NEG)?;
        }
        for (key, v) in [
            ("controller.acgt.xi2", a.xi2),
            ("controller.acgt.alpha", a.alpha),
            ("controller.acgt.v_min_rad_s", a.v_min_rad_s),
            ("controller.cac_kappa", c.cac_kappa),
        ] {
            if !non_negative(v) {
                return Err((key, format!("expected a non-negative number, got {v}")));
            }
        }
        c.mmt.validate()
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
            theta0: vec![4.1, 1.9, 1.7],
            theta0_scale: None,
            k: Gain::One(150.0),
            lambda: Gain::One(1.2),
            beta: Gain::One(0.15),
            lambda_f: 20.0,
            acgt: AcgtConfig::default(),
            ac_gamma: Gain::One(2.0),
            cac_gamma: Gain::One(2.0),
            cac_kappa: 1.0,
            wave: crate::passivity::WaveConfig::default(),
            tdpa: crate::passivity::TdpaConfig::default(),
            mmt: crate::mmt::MmtConfig::default(),
        }
    }
}
