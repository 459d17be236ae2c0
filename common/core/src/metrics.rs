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

/// Where the columns the metrics need are in a log's rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Columns {
    t: usize,
    q: Vec<usize>,
    /// q̇ and τ per joint (optional: a log without them has no port energy).
    dq_tau: Option<(Vec<usize>, Vec<usize>)>,
    theta: Vec<usize>,
    /// The tip `x` (`x, y, z` in space) and the force `fx, fy` (`fz`) (optional: a log
    /// without them has no contact metrics).
    contact: Option<(Vec<usize>, Vec<usize>)>,
    /// e_pc (optional: logs without it have no dissipation figure).
    e_pc: Option<usize>,
    /// `wall_d`, `wall_k`, `wall_b` (an `mmt` run's).
    model: Option<[usize; 3]>,
}

impl Columns {
    /// The columns of the standard log ([`crate::log::COLUMNS`]).
    pub fn standard() -> Self {
        let h: Vec<String> = crate::log::COLUMNS.iter().map(|s| s.to_string()).collect();
        Self::of(&h, "log").expect("the standard header holds every column")
    }

    /// Which of `n` columns the metrics read.
    pub fn used(&self, n: usize) -> Vec<bool> {
        let mut v = vec![false; n];
        let mut all: Vec<usize> = vec![self.t];
        all.extend(self.e_pc);
        all.extend(self.model.iter().flatten());
        all.extend(&self.q);
        all.extend(&self.theta);
        if let Some((p, f)) = &self.contact {
            all.extend(p.iter().chain(f));
        }
        if let Some((dq, tau)) = &self.dq_tau {
            all.extend(dq.iter().chain(tau));
        }
        for i in all {
            if let Some(x) = v.get_mut(i) {
                *x = true;
            }
        }
        v
    }

    /// Finds the columns in `header` (`who` names the log in errors).
    pub fn of(header: &[String], who: &str) -> Result<Self, LogError> {
        let opt = |c: &str| header.iter().position(|h| h == c);
        let find = |c: &str| {
            opt(c).ok_or_else(|| LogError::MissingColumn {
                path: who.into(),
                column: c.into(),
            })
        };
        let series = |name: &str| -> Vec<usize> {
            (1..).map_while(|i| opt(&format!("{name}{i}"))).collect()
        };
        let q = series("q");
        if q.is_empty() {
            find("q1")?;
        }
        let theta = series("theta");
        if theta.is_empty() {
            find("theta1")?;
        }
        let (dq, tau) = (series("dq"), series("tau"));
        let dq_tau = (dq.len() == q.len() && tau.len() == q.len()).then_some((dq, tau));
        let axes: &[&str] = if opt("z").is_some() && opt("fz").is_some() {
            &["x", "y", "z"]
        } else {
            &["x", "y"]
        };
        let p: Option<Vec<usize>> = axes.iter().map(|a| opt(a)).collect();
        let f: Option<Vec<usize>> = axes.iter().map(|a| opt(&format!("f{a}"))).collect();
        Ok(Self {
            t: find("t")?,
            q,
            dq_tau,
            theta,
            contact: p.zip(f),
            e_pc: opt("e_pc"),
            model: crate::log::MODEL_COLUMNS
                .iter()
                .map(|c| opt(c))
                .collect::<Option<Vec<_>>>()
                .and_then(|v| v.try_into().ok()),
        })
    }
}

/// The magnitude of a force of 2 (`hypot`) or 3 components.
fn magnitude(f: &[f64]) -> f64 {
    f.iter().skip(1).fold(f[0].abs(), |a, b| a.hypot(*b))
}

/// The metrics computed row by row, in constant memory: what `teleop sim` feeds while it
/// runs and what reading a run's logs back feeds line by line. Both logs' rows go in
/// pairs (row k of master with row k of slave); the time is the slave's.
#[derive(Debug, Clone)]
pub struct MetricsAcc {
    theta: Vec<f64>,
    mc: Columns,
    sc: Columns,
    rows: u64,
    t_first: Option<f64>,
    t_second: Option<f64>,
    settle_2: Option<f64>,
    settle_0_2: Option<f64>,
    contact_rows: u64,
    pmax: Option<f64>,
    along: Option<f64>,
    spec: MetricsSpec,
    /// The master's last `lag_rows + 1` positions and the slave's last `back_rows + 1`
    /// contact forces (fx, fy), oldest first (with `force_forward`: the master's last
    /// `lag_rows + 1` hand forces instead).
    master_q: std::collections::VecDeque<Vec<f64>>,
    slave_f: std::collections::VecDeque<Vec<f64>>,
    /// The slave's model (d, k, b) at its last row that had one.
    model_last: Option<[f64; 3]>,
    tracking_rows: u64,
    tracking_sq: f64,
    tracking_max: f64,
    tracking_end: Option<f64>,
    force_rows: u64,
    force_sq: f64,
    /// Σ τ_port·q̇ per side (× dt at the end).
    port_sum: [f64; 2],
    /// The last e_pc of each side.
    e_pc: [f64; 2],
    m: Metrics,
}

impl MetricsAcc {
    /// An empty accumulator for logs with columns `mc` (master) and `sc` (slave).
    pub fn new(theta: Vec<f64>, mc: Columns, sc: Columns, spec: MetricsSpec) -> Self {
        Self {
            theta,
            mc,
            sc,
            rows: 0,
            t_first: None,
            t_second: None,
            settle_2: None,
            settle_0_2: None,
            contact_rows: 0,
            pmax: None,
            along: None,
            master_q: std::collections::VecDeque::with_capacity(spec.lag_rows + 1),
            slave_f: std::collections::VecDeque::with_capacity(
                if spec.force_forward {
                    spec.lag_rows
                } else {
                    spec.back_rows
                } + 1,
            ),
            model_last: None,
            spec,
            tracking_rows: 0,
            tracking_sq: 0.0,
            tracking_max: 0.0,
            tracking_end: None,
            force_rows: 0,
            force_sq: 0.0,
            port_sum: [0.0; 2],
            e_pc: [0.0; 2],
            m: Metrics::default(),
        }
    }

    /// The tracking error, the force tracking error and the port energy of one row pair.
    fn passivity_metrics(&mut self, master: &[f64], slave: &[f64]) {
        let (mc, sc) = (&self.mc, &self.sc);
        // The oldest buffer is reused once full: no allocation per row after the start.
        let mut qm = if self.master_q.len() > self.spec.lag_rows {
            self.master_q.pop_front().unwrap_or_default()
        } else {
            Vec::with_capacity(mc.q.len())
        };
        qm.clear();
        qm.extend(mc.q.iter().map(|&c| master[c]));
        self.master_q.push_back(qm);
        if self.master_q.len() == self.spec.lag_rows + 1 {
            if let Some(qm) = self.master_q.front() {
                let joints = qm.len().min(sc.q.len());
                let e = (0..joints)
                    .map(|j| (qm[j] - slave[sc.q[j]]).abs())
                    .fold(0.0, nan_max)
                    .to_degrees();
                self.tracking_rows += 1;
                self.tracking_sq += e * e;
                self.tracking_max = nan_max(self.tracking_max, e);
                self.tracking_end = Some(e);
            }
        }
        if let (Some((_, sf)), Some((_, hf))) = (&sc.contact, &mc.contact) {
            // The delayed side's force goes through the buffer: the slave's (the hand
            // answers it `back_rows` later), or with `force_forward` the hand's (the slave
            // applies it `lag_rows` later).
            let (lag, delayed, delayed_row, now, now_row) = if self.spec.force_forward {
                (self.spec.lag_rows, hf, master, sf, slave)
            } else {
                (self.spec.back_rows, sf, slave, hf, master)
            };
            let mut old = if self.slave_f.len() > lag {
                self.slave_f.pop_front().unwrap_or_default()
            } else {
                Vec::with_capacity(delayed.len())
            };
            old.clear();
            old.extend(delayed.iter().map(|&c| delayed_row[c]));
            self.slave_f.push_back(old);
            if self.slave_f.len() == lag + 1 {
                if let Some(old) = self.slave_f.front() {
                    let fe_mag = if self.spec.force_forward {
                        let mag2: f64 = now.iter().map(|&c| now_row[c] * now_row[c]).sum();
                        mag2.sqrt()
                    } else {
                        magnitude(old)
                    };
                    if fe_mag > 0.0 && now.len() == old.len() {
                        let sum: Vec<f64> =
                            now.iter().zip(old).map(|(&h, f)| now_row[h] + f).collect();
                        let e = magnitude(&sum);
                        self.force_rows += 1;
                        self.force_sq += e * e;
                    }
                }
            }
        }
        let c = &self.spec.local_damping;
        for (i, (row, cols)) in [(master, mc), (slave, sc)].into_iter().enumerate() {
            if let Some((dq, tau)) = &cols.dq_tau {
                let term = |j: usize| {
                    let d = c.get(j).copied().unwrap_or(0.0);
                    (row[tau[j]] + d * row[dq[j]]) * row[dq[j]]
                };
                let p = (1..dq.len()).fold(term(0), |p, j| p + term(j));
                self.port_sum[i] += p;
            }
            if let Some(e) = cols.e_pc {
                self.e_pc[i] = row[e];
            }
        }
    }

    /// Rows taken so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn param_error(&self, row: &[f64], c: &Columns) -> f64 {
        self.spec
            .param_norm
            .error(c.theta.iter().map(|&k| row[k]), &self.theta)
    }

    /// Takes row k of both logs.
    pub fn push(&mut self, master: &[f64], slave: &[f64]) {
        let (mc, sc) = (&self.mc, &self.sc);
        let t = slave[sc.t];
        match (self.t_first, self.t_second) {
            (None, _) => self.t_first = Some(t),
            (Some(_), None) => self.t_second = Some(t),
            _ => {}
        }
        // NaN (a diverged plant) stays NaN: it must never count as settled.
        let err = (0..mc.q.len().min(sc.q.len()))
            .map(|j| (master[mc.q[j]] - slave[sc.q[j]]).abs())
            .fold(0.0, nan_max)
            .to_degrees();
        for (settle, tol) in [(&mut self.settle_2, 2.0), (&mut self.settle_0_2, 0.2)] {
            if err <= tol {
                settle.get_or_insert(t);
            } else {
                *settle = None;
            }
        }
        let pm = self.param_error(master, mc);
        let ps = self.param_error(slave, sc);
        let m = &mut self.m;
        if t <= 1.8 + 1e-12 {
            m.sync_error_at_1_8s_deg = Some(err);
        }
        if t <= 2.0 + 1e-12 {
            m.param_error_master_at_2s = Some(pm);
            m.param_error_slave_at_2s = Some(ps);
        }
        m.sync_error_end_deg = Some(err);
        m.sync_error_max_deg = m.sync_error_max_deg.max(err);
        m.param_error_master_end = Some(pm);
        m.param_error_slave_end = Some(ps);
        if let (Some((ps_cols, fs)), Some((pm_cols, _))) = (&sc.contact, &mc.contact) {
            let f = match fs.as_slice() {
                [fx, fy] => slave[*fx].hypot(slave[*fy]),
                cols => magnitude(&cols.iter().map(|&c| slave[c]).collect::<Vec<_>>()),
            };
            m.peak_contact_force_n = m.peak_contact_force_n.max(f);
            if f > 0.0 {
                m.wall_reached_s.get_or_insert(t);
                self.contact_rows += 1;
                self.pmax = Some(self.pmax.map_or(ps, |p| p.max(ps)));
                let d = match (self.spec.wall_normal, pm_cols.len()) {
                    // In space: the part of p_m − p_s along the plane.
                    (Some(n), 3) => {
                        let n = nalgebra::Vector3::from(n).normalize();
                        let v = nalgebra::Vector3::from_fn(|i, _| {
                            master[pm_cols[i]] - slave[ps_cols[i]]
                        });
                        (v - n * v.dot(&n)).norm()
                    }
                    // The planar wall: along x.
                    _ => (master[pm_cols[0]] - slave[ps_cols[0]]).abs(),
                };
                self.along = Some(self.along.map_or(d, |a| a.max(d)));
            }
        }
        if let Some([d, k, b]) = self.sc.model {
            if slave[k] > 0.0 {
                self.m.model_at_s.get_or_insert(t);
                self.model_last = Some([slave[d], slave[k], slave[b]]);
            }
        }
        self.passivity_metrics(master, slave);
        self.rows += 1;
    }

    /// The metrics of the rows taken.
    pub fn finish(&self) -> Metrics {
        let mut m = self.m.clone();
        m.settle_2deg_s = self.settle_2;
        m.settle_0_2deg_s = self.settle_0_2;
        let dt = match (self.t_first, self.t_second) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        m.contact_time_s = self.contact_rows as f64 * dt;
        m.param_error_slave_max_in_contact = self.pmax;
        m.along_wall_error_max_in_contact_m = self.along;
        if self.tracking_rows > 0 {
            m.tracking_rms_deg = Some((self.tracking_sq / self.tracking_rows as f64).sqrt());
            m.tracking_max_deg = Some(self.tracking_max);
            m.drift_end_deg = self.tracking_end;
        }
        if self.force_rows > 0 {
            m.force_tracking_rms_n = Some((self.force_sq / self.force_rows as f64).sqrt());
        }
        if self.mc.dq_tau.is_some() && self.sc.dq_tau.is_some() && self.rows > 0 {
            let [a, b] = self.port_sum.map(|p| p * dt);
            m.port_energy_master_j = Some(a);
            m.port_energy_slave_j = Some(b);
            m.channel_energy_j = Some(a + b);
        }
        if self.mc.e_pc.is_some() && self.sc.e_pc.is_some() && self.rows > 0 {
            m.pc_dissipated_j = Some(self.e_pc[0] + self.e_pc[1]);
        }
        if let (Some([d, k, _]), Some((_, wd, wk))) = (self.model_last, self.spec.wall) {
            m.model_position_error_m = Some((d - wd).abs());
            m.model_stiffness_error = Some((k - wk).abs() / wk);
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A standard row with the given t, q, q̇, τ and force (x, y are 0).
    fn row(t: f64, q: [f64; 2], dq: [f64; 2], tau: [f64; 2], f: [f64; 2]) -> Vec<f64> {
        let mut r = vec![0.0; crate::log::COLUMNS.len()];
        r[0] = t;
        r[1..3].copy_from_slice(&q);
        r[3..5].copy_from_slice(&dq);
        r[7..9].copy_from_slice(&tau);
        r[16..19].copy_from_slice(&[1.0, 1.0, 1.0]);
        r[21..23].copy_from_slice(&f);
        r
    }

    #[test]
    fn tracking_force_and_port_energy_have_their_analytic_values() {
        let (lag, back, k, dt) = (50usize, 30usize, 10.0, 1e-3);
        let spec = MetricsSpec {
            lag_rows: lag,
            back_rows: back,
            local_damping: vec![k; 2],
            param_norm: ParamNorm::MinTheta,
            wall_normal: None,
            wall: None,
            force_forward: false,
        };
        let mut acc = MetricsAcc::new(vec![1.0; 3], Columns::standard(), Columns::standard(), spec);
        let n = 2000;
        let qm = |i: usize| (i as f64 * dt).sin();
        // The environment force at row i; the hand answers it `back` rows later, 2 N off.
        let fe = |i: usize| {
            if i >= 500 {
                [0.0, -10.0 - i as f64 * 1e-3]
            } else {
                [0.0; 2]
            }
        };
        for i in 0..n {
            let t = i as f64 * dt;
            // The slave is the master `lag` rows late: no tracking error.
            let qs = if i >= lag { qm(i - lag) } else { 0.0 };
            let fh = if i >= back {
                let e = fe(i - back);
                [-e[0], -e[1] + 2.0]
            } else {
                [0.0; 2]
            };
            // Port torque τ + k q̇ = 3 on joint 1 at q̇ = 0.5 (master), 0 on the slave.
            let m = row(t, [qm(i), 0.0], [0.5, 0.0], [3.0 - k * 0.5, 0.0], fh);
            let s = row(t, [qs, 0.0], [0.2, 0.0], [-k * 0.2, 0.0], fe(i));
            acc.push(&m, &s);
        }
        let m = acc.finish();
        assert!(m.tracking_max_deg.is_some_and(|e| e < 1e-9), "{m:?}");
        assert!(m.drift_end_deg.is_some_and(|e| e < 1e-9));
        assert!(m.sync_error_max_deg > 1.0, "the sync error sees the delay");
        let f = m.force_tracking_rms_n.expect("contact rows");
        assert!((f - 2.0).abs() < 1e-9, "force tracking RMS {f}");
        let e = m.port_energy_master_j.expect("energy");
        assert!(
            (e - 3.0 * 0.5 * n as f64 * dt).abs() < 1e-9,
            "master port {e}"
        );
        assert!(m.port_energy_slave_j.is_some_and(|e| e.abs() < 1e-12));
        assert_eq!(m.channel_energy_j, Some(e + 0.0));
    }
}
