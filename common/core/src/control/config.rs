//! What the controllers are told to be: [`ControllerKind`], [`RegressorKind`], the gains
//! ([`ControllerConfig`], [`AcgtConfig`]) with their defaults, and the check of their ranges.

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
    /// No controller: zero control torque on both sides, each plant on its own (the
    /// operator's hand and the wall still act on it), so its dynamics can be checked against
    /// another implementation by letting it move freely. Not one of the compared
    /// controllers ([`ControllerKind::ALL`]).
    None,
}

impl ControllerKind {
    /// Every controller, in the order the comparisons list them ([`ControllerKind::None`] is
    /// not one).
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
