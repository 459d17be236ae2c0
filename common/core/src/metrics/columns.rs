//! Where the columns the metrics read are in a log's rows: [`Columns`], found by name.

use crate::log::LogError;

/// Where the columns the metrics need are in a log's rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Columns {
    pub(super) t: usize,
    pub(super) q: Vec<usize>,
    /// q̇ and τ per joint (optional: a log without them has no port energy).
    pub(super) dq_tau: Option<(Vec<usize>, Vec<usize>)>,
    pub(super) theta: Vec<usize>,
    /// The tip `x` (`x, y, z` in space) and the force `fx, fy` (`fz`) (optional: a log
    /// without them has no contact metrics).
    pub(super) contact: Option<(Vec<usize>, Vec<usize>)>,
    /// e_pc (optional: logs without it have no dissipation figure).
    pub(super) e_pc: Option<usize>,
    /// `wall_d`, `wall_k`, `wall_b` (an `mmt` run's).
    pub(super) model: Option<[usize; 3]>,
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
