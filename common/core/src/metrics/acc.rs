//! The metrics computed row by row, in constant memory: [`MetricsAcc`].

use super::{nan_max, Columns, Metrics, MetricsSpec};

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
    /// The master's last `lag_rows + 1` positions, and the delayed side's forces of the
    /// force tracking error, oldest first: the slave's last `back_rows + 1` contact forces
    /// (fx, fy), or with `force_forward` the master's last `lag_rows + 1` hand forces.
    master_q: std::collections::VecDeque<Vec<f64>>,
    delayed_f: std::collections::VecDeque<Vec<f64>>,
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
    /// θ̂ of each side (master, slave) at the last row at or before 2 s, and at the last
    /// row: their errors are computed once, by [`MetricsAcc::finish`].
    theta_at_2s: Option<[Vec<f64>; 2]>,
    theta_end: [Vec<f64>; 2],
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
            delayed_f: std::collections::VecDeque::with_capacity(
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
            theta_at_2s: None,
            theta_end: [Vec::new(), Vec::new()],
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
            let mut old = if self.delayed_f.len() > lag {
                self.delayed_f.pop_front().unwrap_or_default()
            } else {
                Vec::with_capacity(delayed.len())
            };
            old.clear();
            old.extend(delayed.iter().map(|&c| delayed_row[c]));
            self.delayed_f.push_back(old);
            if self.delayed_f.len() == lag + 1 {
                if let Some(old) = self.delayed_f.front() {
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

    /// The parameter error of θ̂ as taken from a row.
    fn theta_error(&self, theta: &[f64]) -> f64 {
        self.spec
            .param_norm
            .error(theta.iter().copied(), &self.theta)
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
        // θ̂ kept, its error computed once at the end: the same function of the same
        // values as computing it on every row.
        let keep = |into: &mut [Vec<f64>; 2]| {
            for (v, (row, c)) in into.iter_mut().zip([(master, mc), (slave, sc)]) {
                v.clear();
                v.extend(c.theta.iter().map(|&k| row[k]));
            }
        };
        if t <= 2.0 + 1e-12 {
            keep(self.theta_at_2s.get_or_insert_with(Default::default));
        }
        keep(&mut self.theta_end);
        let m = &mut self.m;
        if t <= 1.8 + 1e-12 {
            m.sync_error_at_1_8s_deg = Some(err);
        }
        m.sync_error_end_deg = Some(err);
        m.sync_error_max_deg = m.sync_error_max_deg.max(err);
        if let (Some((ps_cols, fs)), Some((pm_cols, _))) = (&sc.contact, &mc.contact) {
            let f = match fs.as_slice() {
                [fx, fy] => slave[*fx].hypot(slave[*fy]),
                cols => magnitude(&cols.iter().map(|&c| slave[c]).collect::<Vec<_>>()),
            };
            m.peak_contact_force_n = m.peak_contact_force_n.max(f);
            if f > 0.0 {
                m.wall_reached_s.get_or_insert(t);
                self.contact_rows += 1;
                let ps = self.param_error(slave, sc);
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
        if let Some([tm, ts]) = &self.theta_at_2s {
            m.param_error_master_at_2s = Some(self.theta_error(tm));
            m.param_error_slave_at_2s = Some(self.theta_error(ts));
        }
        if self.rows > 0 {
            m.param_error_master_end = Some(self.theta_error(&self.theta_end[0]));
            m.param_error_slave_end = Some(self.theta_error(&self.theta_end[1]));
        }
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
    use crate::metrics::ParamNorm;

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
