//! `[robot]` of a scenario: the paper's two-link arm (its parameters) or an arm from URDF.
//! [`crate::arm`] loads it into an arm (`RobotConfig::load`).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::model::TwoLinkParams;

/// `[robot]`: the paper's two-link arm (its parameters) or an arm from URDF.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Length of link 1, l1 (the paper's arm).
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
    /// A URDF file (relative to the scenario file): the arm is its chain from `base` to
    /// `tip`, and the two-link keys above must be left out.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub urdf: Option<PathBuf>,
    /// The chain's first link (default: the URDF's root above the tip).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base: Option<String>,
    /// The link the hand, the wall and the force sensor act on (required with `urdf`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip: Option<String>,
    /// Gravity in the base frame, m/s² (with `urdf`; default `[0, 0, −9.81]`; the paper's
    /// arm is horizontal: no gravity).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gravity_mps2: Option<[f64; 3]>,
}

impl Default for RobotConfig {
    fn default() -> Self {
        let p = TwoLinkParams::default();
        Self {
            l1_m: p.l1_m,
            le_m: p.le_m,
            m1_kg: p.m1_kg,
            me_kg: p.me_kg,
            lc1_m: p.lc1_m,
            lce_m: p.lce_m,
            i1_kg_m2: p.i1_kg_m2,
            ie_kg_m2: p.ie_kg_m2,
            friction_nms_per_rad: p.friction_nms_per_rad,
            urdf: None,
            base: None,
            tip: None,
            gravity_mps2: None,
        }
    }
}

impl RobotConfig {
    /// The paper's arm's parameters.
    pub fn two_link(&self) -> TwoLinkParams {
        TwoLinkParams {
            l1_m: self.l1_m,
            le_m: self.le_m,
            m1_kg: self.m1_kg,
            me_kg: self.me_kg,
            lc1_m: self.lc1_m,
            lce_m: self.lce_m,
            i1_kg_m2: self.i1_kg_m2,
            ie_kg_m2: self.ie_kg_m2,
            friction_nms_per_rad: self.friction_nms_per_rad,
        }
    }
}
