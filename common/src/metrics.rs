//! Metrics computed from the logs (README, "Logs and metrics").
//!
//! - sync error(t) = max_j |q_m,j(t) − q_s,j(t)|, degrees;
//! - settle(tol) = the earliest time after which the sync error stays ≤ tol (None: never);
//! - parameter error(t) = max_k |θ̂_k(t) − θ_k| / min_k θ_k.

use crate::log::{Log, LogError};
use serde::{Deserialize, Serialize};

/// Sync error series in degrees (NaN where either arm is not finite).
pub fn sync_error_deg(master: &Log, slave: &Log) -> Result<Vec<f64>, LogError> {
    let col = |l: &Log, c: &str, who: &str| {
        l.column(c).ok_or_else(|| LogError::MissingColumn {
            path: who.into(),
            column: c.into(),
        })
    };
    let (m1, m2) = (col(master, "q1", "master")?, col(master, "q2", "master")?);
    let (s1, s2) = (col(slave, "q1", "slave")?, col(slave, "q2", "slave")?);
    let n = m1.len().min(s1.len());
    Ok((0..n)
        .map(|i| {
            (m1[i] - s1[i])
                .abs()
                .max((m2[i] - s2[i]).abs())
                .to_degrees()
        })
        .collect())
}

/// Earliest `t[i]` such that `err[j] ≤ tol` for every `j ≥ i`; None when the last sample
/// is above `tol` (or not finite).
pub fn settle_time(t: &[f64], err: &[f64], tol: f64) -> Option<f64> {
    let n = t.len().min(err.len());
    let mut first_ok = None;
    for i in (0..n).rev() {
        if err[i] <= tol {
            first_ok = Some(i);
        } else {
            break;
        }
    }
    first_ok.map(|i| t[i])
}

/// Value of `v` at the last sample with `t ≤ at`.
pub fn value_at(t: &[f64], v: &[f64], at: f64) -> Option<f64> {
    let i = t.partition_point(|x| *x <= at + 1e-12);
    (i > 0).then(|| v[i - 1])
}

/// Parameter error series of one side's log against the true θ.
pub fn param_error(log: &Log, theta: [f64; 3]) -> Result<Vec<f64>, LogError> {
    let cols: Result<Vec<Vec<f64>>, LogError> = ["theta1", "theta2", "theta3"]
        .iter()
        .map(|c| {
            log.column(c).ok_or_else(|| LogError::MissingColumn {
                path: "log".into(),
                column: c.to_string(),
            })
        })
        .collect();
    let cols = cols?;
    let min = theta.iter().copied().fold(f64::INFINITY, f64::min);
    Ok((0..cols[0].len())
        .map(|i| {
            (0..3)
                .map(|k| (cols[k][i] - theta[k]).abs())
                .fold(0.0, f64::max)
                / min
        })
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
    pub peak_contact_force_n: f64,
    /// Time in contact, s.
    pub contact_time_s: f64,
    /// Largest slave parameter error while in contact (after t = 2 s warm-up is not
    /// excluded: every contact row counts).
    pub param_error_slave_max_in_contact: Option<f64>,
    /// Largest |x_master − x_slave| of the end effectors along the wall while in contact, m.
    pub along_wall_error_max_in_contact_m: Option<f64>,
}

impl Metrics {
    /// Computes every metric from the two logs.
    pub fn from_logs(master: &Log, slave: &Log, theta: [f64; 3]) -> Result<Self, LogError> {
        let t = slave.column("t").ok_or_else(|| LogError::MissingColumn {
            path: "slave".into(),
            column: "t".into(),
        })?;
        let err = sync_error_deg(master, slave)?;
        let pm = param_error(master, theta)?;
        let ps = param_error(slave, theta)?;
        let last = |v: &[f64]| v.last().copied();
        let mut m = Self {
            settle_2deg_s: settle_time(&t, &err, 2.0),
            settle_0_2deg_s: settle_time(&t, &err, 0.2),
            sync_error_at_1_8s_deg: value_at(&t, &err, 1.8),
            sync_error_end_deg: last(&err),
            sync_error_max_deg: err.iter().copied().fold(0.0, f64::max),
            param_error_master_at_2s: value_at(&t, &pm, 2.0),
            param_error_slave_at_2s: value_at(&t, &ps, 2.0),
            param_error_master_end: last(&pm),
            param_error_slave_end: last(&ps),
            ..Self::default()
        };
        if let (Some(fx), Some(fy), Some(xs), Some(xm)) = (
            slave.column("fx"),
            slave.column("fy"),
            slave.column("x"),
            master.column("x"),
        ) {
            let dt = if t.len() > 1 { t[1] - t[0] } else { 0.0 };
            let mut pmax: Option<f64> = None;
            let mut along: Option<f64> = None;
            for i in 0..fx.len().min(xm.len()).min(ps.len()) {
                let f = fx[i].hypot(fy[i]);
                m.peak_contact_force_n = m.peak_contact_force_n.max(f);
                if f > 0.0 {
                    m.contact_time_s += dt;
                    pmax = Some(pmax.map_or(ps[i], |p: f64| p.max(ps[i])));
                    let d = (xm[i] - xs[i]).abs();
                    along = Some(along.map_or(d, |a: f64| a.max(d)));
                }
            }
            m.param_error_slave_max_in_contact = pmax;
            m.along_wall_error_max_in_contact_m = along;
        }
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settle_is_the_last_entry_into_the_band() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(settle_time(&t, &[5.0, 1.0, 3.0, 1.0, 0.5], 2.0), Some(3.0));
        assert_eq!(settle_time(&t, &[1.0, 1.0, 1.0, 1.0, 1.0], 2.0), Some(0.0));
        assert_eq!(settle_time(&t, &[1.0, 1.0, 1.0, 1.0, 3.0], 2.0), None);
        assert_eq!(settle_time(&t, &[1.0, 1.0, 1.0, 1.0, f64::NAN], 2.0), None);
        assert_eq!(value_at(&t, &[0.0, 1.0, 2.0, 3.0, 4.0], 1.8), Some(1.0));
        assert_eq!(value_at(&t, &[0.0, 1.0, 2.0, 3.0, 4.0], -1.0), None);
    }
}
