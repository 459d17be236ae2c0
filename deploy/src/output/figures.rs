//! The paper's plots of one run's logs: [`figures`] for `teleop report`, the panels for
//! `teleop paper`.
//!
//! A run directory (written by `teleop sim`, `teleop up` or `teleop paper --runs DIR`)
//! holds `master.csv` and `slave.csv`, and usually `summary.json` and `scenario.toml`.
//! The logs are required; the other two only refine labels (the true θ, the link lengths,
//! the wall), and without them the paper's arm and wall are assumed.
//!
//! [`RunData`] is the in-memory form both `report` and `paper` plot from; the `*_panel`
//! functions turn one aspect of a run into a [`Panel`], so `paper` can pair panels from
//! different runs the way the paper's figures do.

use crate::output::plot::{
    decimate, Arm, Dash, Figure, Legend, Line, LinePanel, Panel, PosePanel, YScale, BLUE, DARK,
    GREEN, GREY, ORANGE, RED,
};
use anyhow::{bail, Context, Result};
use plotters::style::RGBColor;
use std::path::Path;
use teleop_common::arm::Arm as RobotArm;
use teleop_common::log::{Columns, Log};
use teleop_common::metrics::{Metrics, MetricsSpec, ParamNorm};
use teleop_common::model::{TwoLink, TwoLinkParams};
use teleop_common::scenario::Scenario;
use teleop_common::who::Role;
use teleop_common::world::Wall;
mod panels;
pub use panels::{
    angles_panel, estimates_panel, force_panel, poses_panel, sync_error_panel, torques_panel,
    velocities_panel,
};

/// Every figure of one run, paired with its file stem (each saved as .png and .svg).
pub fn figures(d: &RunData) -> Vec<(&'static str, Figure)> {
    let both = |a: Panel, b: Panel| Figure::row(Some(d.name.clone()), vec![a, b]);
    vec![
        (
            "joint_angles",
            Figure::single(angles_panel(d, &format!("Joint angles — {}", d.name))),
        ),
        (
            "joint_velocities",
            Figure::single(velocities_panel(
                d,
                &format!("Joint velocities — {}", d.name),
            )),
        ),
        (
            "sync_error",
            Figure::single(sync_error_panel(
                d,
                &format!("Synchronization error — {}", d.name),
            )),
        ),
        (
            "estimates",
            both(
                estimates_panel(d, Role::Master, "Parameter estimates — master"),
                estimates_panel(d, Role::Slave, "Parameter estimates — slave"),
            ),
        ),
        (
            "torques",
            both(
                torques_panel(d, Role::Master, "Control torques — master"),
                torques_panel(d, Role::Slave, "Control torques — slave"),
            ),
        ),
        (
            "contact_force",
            Figure::single(force_panel(d, &format!("Contact force — {}", d.name))),
        ),
        (
            "poses",
            both(
                poses_panel(d, Role::Master, "Master poses"),
                poses_panel(d, Role::Slave, "Slave poses"),
            ),
        ),
    ]
}

/// One line of metrics, as `teleop sim` prints them.
pub fn summary_line(d: &RunData) -> String {
    let m = &d.metrics;
    let s = |v: Option<f64>| v.map_or("never".to_string(), |x| format!("{x:.3} s"));
    let mut line = match &d.incomplete {
        Some(why) => format!("INCOMPLETE: {why}. "),
        None => String::new(),
    };
    line += &format!(
        "{}: settle(2°) {}, settle(0.2°) {}, peak contact force {:.1} N",
        d.name,
        s(m.settle_2deg_s),
        s(m.settle_0_2deg_s),
        m.peak_contact_force_n
    );
    if let Some(t) = d.diverged_at {
        line.push_str(&format!(", DIVERGED at {t:.3} s"));
    }
    let passivity = crate::output::summary::passivity_text(m);
    if !passivity.is_empty() {
        line.push_str("; ");
        line.push_str(&passivity);
    }
    line
}

/// The columns of one side's log that the figures use, in SI units: one vector per joint,
/// parameter or coordinate.
#[derive(Debug, Clone)]
pub struct ArmLog {
    /// Time, s.
    pub t: Vec<f64>,
    /// Joint angles, rad.
    pub q: Vec<Vec<f64>>,
    /// Joint velocities, rad/s.
    pub dq: Vec<Vec<f64>>,
    /// Control torques, N·m.
    pub tau: Vec<Vec<f64>>,
    /// Estimates θ̂ (the paper's arm: [α β ε]; an arm from URDF: its base parameters).
    pub theta: Vec<Vec<f64>>,
    /// The tip: x, y (and z for an arm in space), m.
    pub tip: Vec<Vec<f64>>,
}

fn column(log: &Log, file: &str, name: &str) -> Result<Vec<f64>> {
    log.column(name).with_context(|| {
        format!(
            "{file}: no column `{name}` (it has: {})",
            log.header().join(",")
        )
    })
}

impl ArmLog {
    fn from_log(log: &Log, file: &str, cols: Columns) -> Result<Self> {
        if log.rows() == 0 {
            bail!("{file}: no data rows");
        }
        let c = |name: &str| column(log, file, name);
        let each = |name: &str, count: usize| -> Result<Vec<Vec<f64>>> {
            (1..=count).map(|i| c(&format!("{name}{i}"))).collect()
        };
        let axes: &[&str] = if cols.planar {
            &["x", "y"]
        } else {
            &["x", "y", "z"]
        };
        Ok(Self {
            t: c("t")?,
            q: each("q", cols.n)?,
            dq: each("dq", cols.n)?,
            tau: each("tau", cols.n)?,
            theta: each("theta", cols.p)?,
            tip: axes.iter().map(|a| c(a)).collect::<Result<_>>()?,
        })
    }
}

/// One run, ready to plot.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Title text: scenario and controller.
    pub name: String,
    /// Master columns.
    pub master: ArmLog,
    /// Slave columns.
    pub slave: ArmLog,
    /// Contact force on the slave's end effector, N: fx, fy (and fz in space).
    pub force: Vec<Vec<f64>>,
    /// True θ.
    pub theta: Vec<f64>,
    /// The arm (drawn from its joint frames).
    pub arm: RobotArm,
    /// How θ̂'s error is measured (the paper's arm: max|θ̂−θ|/min θ; URDF: relative).
    pub param_norm: ParamNorm,
    /// The slave's wall.
    pub wall: Wall,
    /// Metrics of the logs (docs/scenarios.md, "Logs and metrics").
    pub metrics: Metrics,
    /// First non-finite plant state, if any.
    pub diverged_at: Option<f64>,
    /// Why these logs are not a whole run (logs of unequal length, or an incomplete run
    /// by its `summary.json`), if they are not.
    pub incomplete: Option<String>,
}

/// What a run's figures need besides its logs: the arm, the wall, the metrics' delays.
struct Setting {
    arm: RobotArm,
    wall: Wall,
    spec: MetricsSpec,
}

impl RunData {
    /// Reads a run directory. The logs must be there with the standard columns; a
    /// missing or unreadable `summary.json`/`scenario.toml` only costs labels.
    pub fn load(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            bail!(
                "{}: not a run directory (expected a directory with master.csv and slave.csv, as \
                 written by `teleop sim --out DIR`)",
                dir.display()
            );
        }
        let read = |f: &str| {
            let p = dir.join(f);
            Log::read(&p).with_context(|| format!("reading the run log {}", p.display()))
        };
        let (master, slave) = (
            read(teleop_shell::rundir::MASTER_CSV)?,
            read(teleop_shell::rundir::SLAVE_CSV)?,
        );
        let scn = match std::fs::read_to_string(dir.join(teleop_shell::rundir::SCENARIO_TOML)) {
            Ok(text) => match Scenario::from_toml(&text, &[], "run", Some(dir.to_path_buf())) {
                Ok(s) => Some(s),
                Err(e) => {
                    tracing::warn!(error = %e, "scenario.toml unreadable; assuming the paper's arm and wall");
                    None
                }
            },
            Err(_) => None,
        };
        let summary: Option<serde_json::Value> =
            match std::fs::read(dir.join(teleop_shell::rundir::SUMMARY_JSON)) {
                Ok(bytes) => match serde_json::from_slice(&bytes) {
                    Ok(v) => Some(v),
                    Err(e) => {
                        tracing::warn!(error = %e, "summary.json unreadable; ignoring it");
                        None
                    }
                },
                Err(_) => None,
            };
        // Without scenario.toml, the paper's arm.
        let arm = match &scn {
            Some(s) => s.arm().context("loading the run's arm (scenario.toml)")?,
            None => RobotArm::Paper(TwoLink::new(TwoLinkParams::default())),
        };
        let wall = scn
            .as_ref()
            .map(|s| s.slave.wall.clone())
            .unwrap_or_default();
        let theta = summary
            .as_ref()
            .and_then(|v| v.get("theta"))
            .and_then(|t| serde_json::from_value::<Vec<f64>>(t.clone()).ok())
            .filter(|t| t.iter().all(|x| x.is_finite()))
            .unwrap_or_else(|| arm.theta());
        let text = |key: &str| {
            summary
                .as_ref()
                .and_then(|v| v.get(key))
                .and_then(|s| s.as_str())
                .map(str::to_string)
        };
        let dir_name = dir.file_name().map(|s| s.to_string_lossy().into_owned());
        let scenario_name = text("scenario")
            .or_else(|| scn.as_ref().map(|s| s.name.clone()))
            .or(dir_name)
            .unwrap_or_else(|| "run".into());
        let controller = text("controller").or_else(|| {
            scn.as_ref().and_then(|s| {
                serde_json::to_value(s.controller.kind)
                    .ok()?
                    .as_str()
                    .map(str::to_string)
            })
        });
        let name = match controller {
            Some(c) => format!("{scenario_name} ({})", c.to_uppercase()),
            None => scenario_name,
        };
        let diverged_at = summary
            .as_ref()
            .and_then(|v| v.get("diverged_at_s"))
            .and_then(|t| t.as_f64());
        // Without scenario.toml, the delays and gains of the embedded default.
        let spec = match &scn {
            Some(s) => MetricsSpec::of(s),
            None => MetricsSpec::of(&Scenario::load(None, &[])?),
        };
        let setting = Setting { arm, wall, spec };
        let mut d = Self::build(name, &master, &slave, theta, setting, diverged_at)?;
        if let Some(why) = text("why_incomplete") {
            d.incomplete = Some(why);
        }
        Ok(d)
    }

    /// Wraps an in-process run (no files involved).
    pub fn from_output(
        name: String,
        scn: &Scenario,
        out: &teleop_common::sim::RunOutput,
    ) -> Result<Self> {
        Self::build(
            name,
            &out.master.log,
            &out.slave.log,
            out.summary.theta.clone(),
            Setting {
                arm: scn.arm()?,
                wall: scn.slave.wall.clone(),
                spec: MetricsSpec::of(scn),
            },
            out.summary.diverged_at_s,
        )
    }

    fn build(
        name: String,
        master: &Log,
        slave: &Log,
        theta: Vec<f64>,
        setting: Setting,
        diverged_at: Option<f64>,
    ) -> Result<Self> {
        let Setting { arm, wall, spec } = setting;
        // The logs' columns are the arm's (a log of another arm is an error naming both),
        // with an `mmt` run's model columns after them.
        let cols = arm.log_layout(teleop_common::log::has_model_columns(master.header()));
        let m = ArmLog::from_log(master, teleop_shell::rundir::MASTER_CSV, cols)?;
        let s = ArmLog::from_log(slave, teleop_shell::rundir::SLAVE_CSV, cols)?;
        // Every column there is not enough: a log of another arm (a Panda's beside the
        // paper's scenario.toml) has q1, q2 and theta1..3 too. Logs from before the
        // `e_pc` column (the last) are the arm's but for it.
        let names = cols.names();
        for (file, log) in [
            (teleop_shell::rundir::MASTER_CSV, master),
            (teleop_shell::rundir::SLAVE_CSV, slave),
        ] {
            let h = log.header();
            if h != names.as_slice() && h != &names[..names.len() - 1] {
                bail!(
                    "{file}: its {} columns are not those of the run's arm ({} joints, {} parameters: {} columns, {})",
                    h.len(),
                    cols.n,
                    cols.p,
                    names.len(),
                    names.join(",")
                );
            }
        }
        let axes: &[&str] = if cols.planar {
            &["fx", "fy"]
        } else {
            &["fx", "fy", "fz"]
        };
        let force = axes
            .iter()
            .map(|a| column(slave, teleop_shell::rundir::SLAVE_CSV, a))
            .collect::<Result<Vec<_>>>()?;
        let param_norm = spec.param_norm;
        let metrics =
            Metrics::from_logs(master, slave, &theta, spec).context("computing metrics")?;
        let incomplete = (master.rows() != slave.rows()).then(|| {
            format!(
                "{} has {} rows and {} has {}: the metrics cover the first {}",
                teleop_shell::rundir::MASTER_CSV,
                master.rows(),
                teleop_shell::rundir::SLAVE_CSV,
                slave.rows(),
                master.rows().min(slave.rows())
            )
        });
        Ok(Self {
            incomplete,
            name,
            master: m,
            slave: s,
            force,
            theta,
            arm,
            param_norm,
            wall,
            metrics,
            diverged_at,
        })
    }

    fn arm(&self, side: Role) -> &ArmLog {
        match side {
            Role::Master => &self.master,
            Role::Slave => &self.slave,
        }
    }

    /// First and last time stamp.
    pub(crate) fn span(&self) -> (f64, f64) {
        let t = &self.slave.t;
        (
            t.first().copied().unwrap_or(0.0),
            t.last().copied().unwrap_or(1.0),
        )
    }
}

/// Curve resolution: 800 min/max buckets, enough for a 1000-px-wide panel.
const BUCKETS: usize = 800;

pub(crate) fn series(t: &[f64], v: &[f64], f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = t.iter().zip(v).map(|(&t, &v)| (t, f(v))).collect();
    decimate(&pts, BUCKETS)
}

pub(crate) const TIME: &str = "time t [s]";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_logs_and_columns_are_errors_that_name_them() {
        let dir = std::env::temp_dir().join(format!("teleop-report-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let err = RunData::load(&dir).expect_err("no dir");
        assert!(err.to_string().contains("not a run directory"), "{err}");
        std::fs::create_dir_all(&dir).expect("mkdir");
        let err = RunData::load(&dir).expect_err("no logs");
        assert!(format!("{err:#}").contains("master.csv"), "{err:#}");
        std::fs::write(dir.join("master.csv"), "t,q1\n0,0\n").expect("write");
        std::fs::write(dir.join("slave.csv"), "t,q1\n0,0\n").expect("write");
        let err = RunData::load(&dir).expect_err("short header");
        assert!(format!("{err:#}").contains("no column `q2`"), "{err:#}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
