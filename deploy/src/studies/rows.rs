//! The controllers the studies compare, one row each: the same eight in the baseline
//! comparison ([`super::baselines`], which adds TDPA with its passivity controllers off)
//! and the outage study ([`super::outage`]). Every row runs with its shipped gains
//! (docs/controllers.md, "Controller gains").

use plotters::style::RGBColor;
use teleop_common::control::ControllerKind;

/// One compared controller.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    /// Its id in tables and tests (`acgt`, …, `tdpa-drift`).
    pub id: &'static str,
    /// Its label in figures and tables.
    pub label: &'static str,
    /// `controller.kind`.
    pub kind: ControllerKind,
    /// Further `--set` overrides that make it this row.
    pub sets: &'static [&'static str],
    /// Its line colour.
    pub color: RGBColor,
}

impl Row {
    /// Its `--set` overrides: the kind, then [`Row::sets`].
    pub fn overrides(&self) -> Vec<String> {
        std::iter::once(self.kind.set())
            .chain(self.sets.iter().map(|s| s.to_string()))
            .collect()
    }
}

/// The eight controllers, in the order the tables list them.
pub const EIGHT: [Row; 8] = [
    Row {
        id: "acgt",
        label: "ACGT",
        kind: ControllerKind::Acgt,
        sets: &[],
        color: RGBColor(31, 119, 180),
    },
    Row {
        id: "ac",
        label: "AC",
        kind: ControllerKind::Ac,
        sets: &[],
        color: RGBColor(255, 127, 14),
    },
    Row {
        id: "cac",
        label: "CAC",
        kind: ControllerKind::Cac,
        sets: &[],
        color: RGBColor(44, 160, 44),
    },
    Row {
        id: "pd",
        label: "P+d",
        kind: ControllerKind::Pd,
        sets: &[],
        color: RGBColor(214, 39, 40),
    },
    Row {
        id: "wave",
        label: "wave (integrals)",
        kind: ControllerKind::Wave,
        sets: &[],
        color: RGBColor(148, 103, 189),
    },
    Row {
        id: "tdpa",
        label: "TDPA",
        kind: ControllerKind::Tdpa,
        sets: &[],
        color: RGBColor(140, 86, 75),
    },
    Row {
        id: "tdpa-drift",
        label: "TDPA, drift compensation",
        kind: ControllerKind::Tdpa,
        sets: &["controller.tdpa.drift_compensation=true"],
        color: RGBColor(227, 119, 194),
    },
    Row {
        id: "mmt",
        label: "MMT",
        kind: ControllerKind::Mmt,
        sets: &[],
        color: RGBColor(23, 190, 207),
    },
];

/// TDPA with its passivity controllers off: the baseline study's diagnostic row.
pub const TDPA_BARE: Row = Row {
    id: "tdpa-bare",
    label: "TDPA, controllers off",
    kind: ControllerKind::Tdpa,
    sets: &["controller.tdpa.passivity_control=false"],
    color: RGBColor(140, 140, 140),
};
