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
use teleop_common::log::Log;
use teleop_common::metrics::{Metrics, MetricsSpec};
use teleop_common::model::{RobotModel, TwoLink, TwoLinkParams};
use teleop_common::scenario::Scenario;
use teleop_common::who::Role;
use teleop_common::world::Wall;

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

/// The columns of one side's log that the figures use, in SI units.
#[derive(Debug, Clone)]
pub struct ArmLog {
    /// Time, s.
    pub t: Vec<f64>,
    /// Joint angles, rad.
    pub q: [Vec<f64>; 2],
    /// Joint velocities, rad/s.
    pub dq: [Vec<f64>; 2],
    /// Control torques, N·m.
    pub tau: [Vec<f64>; 2],
    /// Estimates θ̂ = [α β ε].
    pub theta: [Vec<f64>; 3],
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
    fn from_log(log: &Log, file: &str) -> Result<Self> {
        if log.rows() == 0 {
            bail!("{file}: no data rows");
        }
        let c = |name: &str| column(log, file, name);
        Ok(Self {
            t: c("t")?,
            q: [c("q1")?, c("q2")?],
            dq: [c("dq1")?, c("dq2")?],
            tau: [c("tau1")?, c("tau2")?],
            theta: [c("theta1")?, c("theta2")?, c("theta3")?],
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
    /// Contact force on the slave's end effector, N: (fx, fy).
    pub force: [Vec<f64>; 2],
    /// True θ.
    pub theta: [f64; 3],
    /// Link lengths l1, le, m.
    pub links: (f64, f64),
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
struct Setting<'a> {
    robot: &'a TwoLinkParams,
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
        let robot = scn.as_ref().map(|s| s.robot.clone()).unwrap_or_default();
        let wall = scn
            .as_ref()
            .map(|s| s.slave.wall.clone())
            .unwrap_or_default();
        let theta = summary
            .as_ref()
            .and_then(|v| v.get("theta"))
            .and_then(|t| serde_json::from_value::<[f64; 3]>(t.clone()).ok())
            .filter(|t| t.iter().all(|x| x.is_finite()))
            .unwrap_or_else(|| theta_of(&robot));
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
        let setting = Setting {
            robot: &robot,
            wall,
            spec,
        };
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
            out.summary.theta,
            Setting {
                robot: &scn.robot,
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
        theta: [f64; 3],
        setting: Setting<'_>,
        diverged_at: Option<f64>,
    ) -> Result<Self> {
        let Setting { robot, wall, spec } = setting;
        let m = ArmLog::from_log(master, teleop_shell::rundir::MASTER_CSV)?;
        let s = ArmLog::from_log(slave, teleop_shell::rundir::SLAVE_CSV)?;
        let force = [
            column(slave, teleop_shell::rundir::SLAVE_CSV, "fx")?,
            column(slave, teleop_shell::rundir::SLAVE_CSV, "fy")?,
        ];
        let metrics =
            Metrics::from_logs(master, slave, theta, spec).context("computing metrics")?;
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
            links: (robot.l1_m, robot.le_m),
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

fn theta_of(robot: &TwoLinkParams) -> [f64; 3] {
    let t = TwoLink::new(robot.clone()).theta();
    [t[0], t[1], t[2]]
}

/// Curve resolution: 800 min/max buckets, enough for a 1000-px-wide panel.
const BUCKETS: usize = 800;

pub(crate) fn series(t: &[f64], v: &[f64], f: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, f64)> = t.iter().zip(v).map(|(&t, &v)| (t, f(v))).collect();
    decimate(&pts, BUCKETS)
}

pub(crate) const TIME: &str = "time t [s]";

/// Both arms' joint variables: master solid, slave dashed, joint 1 blue, joint 2 orange.
fn both_arms(d: &RunData, pick: impl Fn(&ArmLog) -> &[Vec<f64>; 2], unit: &str) -> Vec<Line> {
    let mut lines = Vec::new();
    for (side, dash) in [(Role::Master, Dash::Solid), (Role::Slave, Dash::Dashed)] {
        let arm = d.arm(side);
        for (j, color) in [BLUE, ORANGE].into_iter().enumerate() {
            lines.push(Line::new(
                format!("{} q{}{unit}", side.as_str(), j + 1),
                color,
                dash,
                series(&arm.t, &pick(arm)[j], f64::to_degrees),
            ));
        }
    }
    lines
}

/// Joint angles of both arms in degrees (Figs 1, 6).
pub fn angles_panel(d: &RunData, title: &str) -> Panel {
    Panel::Lines(LinePanel {
        title: title.into(),
        x_label: TIME.into(),
        y_label: "joint angle [°]".into(),
        lines: both_arms(d, |a| &a.q, ""),
        y_scale: YScale::Linear,
        legend: Legend::UpperRight,
    })
}

/// Joint velocities of both arms in degrees per second (Figs 2, 7).
pub fn velocities_panel(d: &RunData, title: &str) -> Panel {
    let mut lines = both_arms(d, |a| &a.dq, "");
    for l in &mut lines {
        l.label = l.label.replace(" q", " q̇");
    }
    Panel::Lines(LinePanel {
        title: title.into(),
        x_label: TIME.into(),
        y_label: "joint velocity [°/s]".into(),
        lines,
        y_scale: YScale::Linear,
        legend: Legend::UpperRight,
    })
}

/// |q_m,j − q_s,j| per joint on a log axis with the 2° and 0.2° bands (Figs 3, 5, 8):
/// settling into 0.2° is invisible on the paper's linear axes.
pub fn sync_error_panel(d: &RunData, title: &str) -> Panel {
    let (t0, t1) = d.span();
    let n = d.master.t.len().min(d.slave.t.len());
    let mut lines = Vec::new();
    for (j, color) in [BLUE, ORANGE].into_iter().enumerate() {
        let e: Vec<f64> = (0..n)
            .map(|i| (d.master.q[j][i] - d.slave.q[j][i]).abs())
            .collect();
        lines.push(Line::new(
            format!("|e{}| = |q_m{} − q_s{}|", j + 1, j + 1, j + 1),
            color,
            Dash::Solid,
            series(&d.slave.t[..n], &e, f64::to_degrees),
        ));
    }
    let s = |v: Option<f64>| v.map_or("not settled".to_string(), |x| format!("settled {x:.2} s"));
    lines.push(Line::reference(
        format!("2° band ({})", s(d.metrics.settle_2deg_s)),
        RED,
        2.0,
        t0,
        t1,
    ));
    lines.push(Line::reference(
        format!("0.2° band ({})", s(d.metrics.settle_0_2deg_s)),
        GREEN,
        0.2,
        t0,
        t1,
    ));
    Panel::Lines(LinePanel {
        title: title.into(),
        x_label: TIME.into(),
        y_label: "synchronization error [°] (log)".into(),
        lines,
        y_scale: YScale::Log { floor: 1e-4 },
        legend: Legend::UpperRight,
    })
}

/// One side's θ̂ against the true values, dashed in the same colour (Figs 4, 10, 11).
pub fn estimates_panel(d: &RunData, side: Role, title: &str) -> Panel {
    let arm = d.arm(side);
    let (t0, t1) = d.span();
    let mut lines = Vec::new();
    for (k, (name, color)) in [("α", BLUE), ("β", ORANGE), ("ε", GREEN)]
        .into_iter()
        .enumerate()
    {
        lines.push(Line::new(
            format!("{name} estimate"),
            color,
            Dash::Solid,
            series(&arm.t, &arm.theta[k], |v| v),
        ));
        lines.push(Line::reference(
            format!("{name} true = {:.4}", d.theta[k]),
            color,
            d.theta[k],
            t0,
            t1,
        ));
    }
    Panel::Lines(LinePanel {
        title: title.into(),
        x_label: TIME.into(),
        y_label: "estimate [kg·m²]".into(),
        lines,
        y_scale: YScale::Linear,
        legend: Legend::LowerRight,
    })
}

/// One side's control torques τ (Fig. 9).
pub fn torques_panel(d: &RunData, side: Role, title: &str) -> Panel {
    let arm = d.arm(side);
    let lines = [BLUE, ORANGE]
        .into_iter()
        .enumerate()
        .map(|(j, c)| {
            Line::new(
                format!("τ{}", j + 1),
                c,
                Dash::Solid,
                series(&arm.t, &arm.tau[j], |v| v),
            )
        })
        .collect();
    Panel::Lines(LinePanel {
        title: title.into(),
        x_label: TIME.into(),
        y_label: "control torque [N·m]".into(),
        lines,
        y_scale: YScale::Linear,
        legend: Legend::UpperRight,
    })
}

/// The wall's force on the slave's end effector: normal and tangential (Fig. 14).
pub fn force_panel(d: &RunData, title: &str) -> Panel {
    let t = &d.slave.t;
    let title = if d.metrics.peak_contact_force_n > 0.0 {
        format!("{title} (peak {:.1} N)", d.metrics.peak_contact_force_n)
    } else {
        format!("{title} (no contact in this run)")
    };
    Panel::Lines(LinePanel {
        title,
        x_label: TIME.into(),
        y_label: "contact force [N]".into(),
        lines: vec![
            // The wall pushes along −y, so the normal force is −fy.
            Line::new(
                "normal −Fy",
                RED,
                Dash::Solid,
                series(t, &d.force[1], |v| -v),
            ),
            Line::new(
                "tangential Fx",
                BLUE,
                Dash::Solid,
                series(t, &d.force[0], |v| v),
            ),
        ],
        y_scale: YScale::Linear,
        legend: Legend::UpperRight,
    })
}

/// Blends `c` toward white by `w` ∈ [0, 1]: earlier snapshots are paler.
fn pale(c: RGBColor, w: f64) -> RGBColor {
    let m = |v: u8| (v as f64 + (255.0 - v as f64) * w).round() as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

/// Six snapshot instants, shared by both arms, spaced evenly in how far the arms have
/// moved (cumulative |q̇1| + |q̇2| of both): evenly spaced times would show five copies
/// of the final pose after a two-second transient.
fn pose_instants(d: &RunData, shots: usize) -> Vec<usize> {
    let n = d.master.t.len().min(d.slave.t.len());
    if n == 0 {
        return Vec::new();
    }
    let mut travelled = Vec::with_capacity(n);
    let mut acc = 0.0;
    for i in 0..n {
        let v: f64 = [&d.master, &d.slave]
            .iter()
            .map(|a| a.dq[0][i].abs() + a.dq[1][i].abs())
            .sum();
        if v.is_finite() {
            acc += v;
        }
        travelled.push(acc);
    }
    if acc <= 0.0 {
        return (0..shots)
            .map(|k| k * (n - 1) / (shots - 1).max(1))
            .collect();
    }
    let mut out: Vec<usize> = (0..shots)
        .map(|k| {
            let target = acc * k as f64 / (shots - 1).max(1) as f64;
            travelled.partition_point(|&s| s < target).min(n - 1)
        })
        .collect();
    // Motion decays forever; the last shot shows where the arms came to rest.
    if let Some(last) = out.last_mut() {
        *last = n - 1;
    }
    out.dedup();
    out
}

/// One arm at several instants with the wall and the end-effector path (Fig. 12; base at
/// the origin, link lengths from the scenario). Earlier snapshots are paler.
pub fn poses_panel(d: &RunData, side: Role, title: &str) -> Panel {
    let arm = d.arm(side);
    let (l1, le) = d.links;
    let fk = |i: usize| {
        let (a, b) = (arm.q[0][i], arm.q[1][i]);
        let elbow = (l1 * a.cos(), l1 * a.sin());
        (
            elbow,
            (elbow.0 + le * (a + b).cos(), elbow.1 + le * (a + b).sin()),
        )
    };
    let color = if side == Role::Master { BLUE } else { RED };
    let shots = pose_instants(d, 6);
    let mut arms = Vec::new();
    for (k, &i) in shots.iter().enumerate() {
        let (elbow, tip) = fk(i);
        if [elbow.0, elbow.1, tip.0, tip.1]
            .iter()
            .all(|v| v.is_finite())
        {
            let w = 0.75 * (1.0 - k as f64 / (shots.len().max(2) - 1) as f64);
            arms.push(Arm {
                label: format!("t = {:.2} s", arm.t[i]),
                color: pale(color, w),
                joints: vec![(0.0, 0.0), elbow, tip],
            });
        }
    }
    let path: Vec<(f64, f64)> = (0..arm.t.len()).map(|i| fk(i).1).collect();
    let w = &d.wall;
    let mut lines = vec![Line::new(
        "end-effector path",
        GREY,
        Dash::Solid,
        decimate(&path, BUCKETS),
    )
    .width(1)];
    let wall_pts = vec![(w.x_min_m, w.y_m), (w.x_max_m, w.y_m)];
    let wall = match (side, w.enabled) {
        (Role::Slave, true) => {
            Line::new(format!("wall y = {} m", w.y_m), DARK, Dash::Solid, wall_pts).width(5)
        }
        (Role::Slave, false) => Line::new("wall (disabled)", GREY, Dash::Dashed, wall_pts),
        (Role::Master, _) => Line::new("slave's wall", GREY, Dash::Dashed, wall_pts),
    };
    lines.push(wall);
    Panel::Poses(PosePanel {
        title: title.into(),
        arms,
        lines,
    })
}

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
