//! Metrics computed from the logs (docs/scenarios.md, "Logs and metrics").
//!
//! - sync error(t) = max_j |q_m,j(t) − q_s,j(t)|, degrees;
//! - settle(tol) = the earliest time after which the sync error stays ≤ tol (None: never);
//! - parameter error(t) = max_k |θ̂_k(t) − θ_k| / min_k θ_k;
//! - tracking error(t) = max_j |q_m,j(t − T) − q_s,j(t)|, degrees, with T the master →
//!   slave `delay_ms` of the scenario at the start: the error left once the delay is
//!   accounted for (what the passivity-based literature reports); its value at the end
//!   is the position drift;
//! - force tracking error(t) = |F_h(t) + F_e(t − T_back)|, N, in contact: the hand force
//!   on the master against the environment force on the slave as the master can know it
//!   (T_back the slave → master delay), zero for a transparent teleoperator;
//! - port energy = ∫ τ_port·q̇ dt per side, J: the passivity observer of the channel's
//!   port on that side, τ_port being the torque the remote side sets (the coupling: τ
//!   minus what the controller applies without a remote sample, −k q̇, or nothing for
//!   CAC). Positive: the channel delivered energy to that arm. Their sum is the energy
//!   the channel generated overall (positive: active). For the wave and TDPA controllers
//!   every torque is the port's (local damping 0);
//! - passivity-controller dissipation = the last `e_pc` of both logs, J: the energy the
//!   TDPA passivity controllers took out to keep the observed energy non-negative.

mod acc;
mod columns;

pub use acc::MetricsAcc;
pub use columns::Columns;

use crate::log::{Log, LogError};
use serde::{Deserialize, Serialize};

/// JSON has no NaN (serde_json writes `null`): a NaN written reads back as NaN.
fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The larger of two errors; NaN if either is (`f64::max` drops a NaN, which would make a
/// diverged run look synchronised).
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// The joint columns `q1..` of a log (as many as it has).
fn joint_columns(l: &Log, name: &str, who: &str) -> Result<Vec<Vec<f64>>, LogError> {
    let cols: Vec<Vec<f64>> = (1..)
        .map_while(|i| l.column(&format!("{name}{i}")))
        .collect();
    if cols.is_empty() {
        return Err(LogError::MissingColumn {
            path: who.into(),
            column: format!("{name}1"),
        });
    }
    Ok(cols)
}

/// Sync error series in degrees: max over the joints (NaN where either arm is not finite).
pub fn sync_error_deg(master: &Log, slave: &Log) -> Result<Vec<f64>, LogError> {
    let (m, s) = (
        joint_columns(master, "q", "master")?,
        joint_columns(slave, "q", "slave")?,
    );
    let rows = m[0].len().min(s[0].len());
    let joints = m.len().min(s.len());
    Ok((0..rows)
        .map(|i| {
            (1..joints)
                .fold((m[0][i] - s[0][i]).abs(), |acc, j| {
                    nan_max(acc, (m[j][i] - s[j][i]).abs())
                })
                .to_degrees()
        })
        .collect())
}

/// How a parameter error is normalised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamNorm {
    /// The paper's arm: max_k |θ̂_k − θ_k| / min_k θ_k (all θ_k > 0).
    MinTheta,
    /// An arm from URDF (base parameters, of any sign): ‖θ̂ − θ‖₂ / ‖θ‖₂.
    Relative,
}

impl ParamNorm {
    /// The error of `est` against `theta`.
    pub fn error(self, est: impl Iterator<Item = f64>, theta: &[f64]) -> f64 {
        match self {
            Self::MinTheta => {
                let min = theta.iter().copied().fold(f64::INFINITY, f64::min);
                est.zip(theta)
                    .map(|(e, t)| (e - t).abs())
                    .fold(0.0, nan_max)
                    / min
            }
            Self::Relative => {
                let d: f64 = est.zip(theta).map(|(e, t)| (e - t) * (e - t)).sum();
                let n: f64 = theta.iter().map(|t| t * t).sum();
                (d / n).sqrt()
            }
        }
    }
}

/// Parameter error series of one side's log against the true θ.
pub fn param_error(log: &Log, theta: &[f64], norm: ParamNorm) -> Result<Vec<f64>, LogError> {
    let cols: Result<Vec<Vec<f64>>, LogError> = (1..=theta.len())
        .map(|k| {
            let c = format!("theta{k}");
            log.column(&c).ok_or(LogError::MissingColumn {
                path: "log".into(),
                column: c,
            })
        })
        .collect();
    let cols = cols?;
    Ok((0..cols[0].len())
        .map(|i| norm.error(cols.iter().map(|c| c[i]), theta))
        .collect())
}

/// The figures every run reports.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// settle(2°), s.
    pub settle_2deg_s: Option<f64>,
    /// settle(0.2°), s.
    pub settle_0_2deg_s: Option<f64>,
    /// Sync error at t = 1.8 s, degrees.
    pub sync_error_at_1_8s_deg: Option<f64>,
    /// Sync error at the last row, degrees.
    pub sync_error_end_deg: Option<f64>,
    /// Largest sync error, degrees.
    #[serde(deserialize_with = "f64_or_nan")]
    pub sync_error_max_deg: f64,
    /// Master parameter error at t = 2 s (fraction).
    pub param_error_master_at_2s: Option<f64>,
    /// Slave parameter error at t = 2 s (fraction).
    pub param_error_slave_at_2s: Option<f64>,
    /// Master parameter error at the end.
    pub param_error_master_end: Option<f64>,
    /// Slave parameter error at the end.
    pub param_error_slave_end: Option<f64>,
    /// Largest contact force magnitude on the slave, N.
    #[serde(deserialize_with = "f64_or_nan")]
    pub peak_contact_force_n: f64,
    /// Time in contact, s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub contact_time_s: f64,
    /// Largest slave parameter error while in contact (after t = 2 s warm-up is not
    /// excluded: every contact row counts).
    pub param_error_slave_max_in_contact: Option<f64>,
    /// Largest |x_master − x_slave| of the end effectors along the wall while in contact, m.
    pub along_wall_error_max_in_contact_m: Option<f64>,
    /// RMS of the tracking error q_m(t − T) − q_s(t) over the rows from T on, degrees.
    #[serde(default)]
    pub tracking_rms_deg: Option<f64>,
    /// Largest tracking error over the rows from T on, degrees.
    #[serde(default)]
    pub tracking_max_deg: Option<f64>,
    /// The tracking error at the last row: the position drift, degrees.
    #[serde(default)]
    pub drift_end_deg: Option<f64>,
    /// RMS of |F_h(t) + F_e(t − T_back)| over the rows whose F_e is in contact, N; for
    /// `mmt`, whose slave applies what the operator felt, |F_h(t − T) + F_e(t)|.
    #[serde(default)]
    pub force_tracking_rms_n: Option<f64>,
    /// Energy the channel's port delivered to the master arm, J.
    #[serde(default)]
    pub port_energy_master_j: Option<f64>,
    /// Energy the channel's port delivered to the slave arm, J.
    #[serde(default)]
    pub port_energy_slave_j: Option<f64>,
    /// Their sum: the energy the channel generated (positive: active), J.
    #[serde(default)]
    pub channel_energy_j: Option<f64>,
    /// Energy the passivity controllers of both sides dissipated (TDPA; 0 otherwise), J.
    #[serde(default)]
    pub pc_dissipated_j: Option<f64>,
    /// The first time the slave touched the wall, s (absent: never).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_reached_s: Option<f64>,
    /// `mmt`: the first time the slave had a model of the wall, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_at_s: Option<f64>,
    /// `mmt`: |d̂ − d| of the slave's last model, the plane's offset along its normal
    /// against the scenario's wall, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_position_error_m: Option<f64>,
    /// `mmt`: |k̂ − k| / k of the slave's last model (fraction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_stiffness_error: Option<f64>,
}

/// What the metrics need of the run beyond its logs.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsSpec {
    /// Master → slave delay in rows (T / dt).
    pub lag_rows: usize,
    /// Slave → master delay in rows.
    pub back_rows: usize,
    /// The torque the controller applies without a remote sample is −`local_damping`·q̇
    /// (per joint; empty: none).
    pub local_damping: Vec<f64>,
    /// How the parameter errors are normalised.
    pub param_norm: ParamNorm,
    /// The wall's normal for an arm in space (`None`: the planar wall, along x).
    pub wall_normal: Option<[f64; 3]>,
    /// The wall as the scenario has it, for the model's errors: unit normal toward free
    /// space, offset along it (m), stiffness (N/m); `None` without a wall.
    pub wall: Option<([f64; 3], f64, f64)>,
    /// Whether the force tracking error pairs the slave's force now with the hand's
    /// `lag_rows` earlier (`mmt`), rather than the hand's now with the slave's `back_rows`
    /// earlier.
    pub force_forward: bool,
}

impl MetricsSpec {
    /// The delays (each direction's `delay_ms` at the start) and the controller of `scn`.
    pub fn of(scn: &crate::scenario::Scenario) -> Self {
        let rows = |ms: f64| {
            let r = (ms / 1e3 / scn.dt_s).round();
            if r.is_finite() && r > 0.0 {
                r as usize
            } else {
                0
            }
        };
        Self {
            lag_rows: rows(scn.channel.to_slave.delay_ms),
            back_rows: rows(scn.channel.to_master.delay_ms),
            local_damping: match scn.controller.kind {
                crate::control::ControllerKind::Cac
                | crate::control::ControllerKind::Wave
                | crate::control::ControllerKind::Tdpa
                | crate::control::ControllerKind::Mmt
                | crate::control::ControllerKind::None => Vec::new(),
                _ => (0..crate::msg::MAX_JOINTS)
                    .map(|j| scn.controller.k.get(j))
                    .collect(),
            },
            param_norm: if scn.robot.urdf.is_some() {
                ParamNorm::Relative
            } else {
                ParamNorm::MinTheta
            },
            wall_normal: scn.slave.wall.normal,
            wall: scn.slave.wall.enabled.then(|| {
                let w = &scn.slave.wall;
                let (n, d) = match (w.point_m, w.normal) {
                    (Some(p), Some(n)) => {
                        let n = nalgebra::Vector3::from(n).normalize();
                        (n, n.dot(&nalgebra::Vector3::from(p)))
                    }
                    // The line y = y_m, free space below it.
                    _ => (nalgebra::Vector3::new(0.0, -1.0, 0.0), -w.y_m),
                };
                (n.into(), d, w.stiffness_n_per_m)
            }),
            force_forward: scn.controller.kind == crate::control::ControllerKind::Mmt,
        }
    }
}

impl Metrics {
    /// Computes every metric from the two logs, over the rows both have.
    pub fn from_logs(
        master: &Log,
        slave: &Log,
        theta: &[f64],
        spec: MetricsSpec,
    ) -> Result<Self, LogError> {
        let mc = Columns::of(master.header(), "master")?;
        let sc = Columns::of(slave.header(), "slave")?;
        let mut acc = MetricsAcc::new(theta.to_vec(), mc, sc, spec);
        for i in 0..master.rows().min(slave.rows()) {
            acc.push(master.row(i), slave.row(i));
        }
        Ok(acc.finish())
    }
}
