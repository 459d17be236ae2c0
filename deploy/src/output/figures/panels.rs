//! The panels of the paper's figures, each from one run's logs: joint angles, velocities, the
//! synchronisation error, the estimates, the torques, the contact force and the arm poses.

use super::*;

/// The colour of joint `j` (0-based): joint 1 blue, joint 2 orange, as the paper's figures;
/// then green, red, purple, brown, pink, olive.
pub(super) fn joint_color(j: usize) -> RGBColor {
    const MORE: [RGBColor; 8] = [
        BLUE,
        ORANGE,
        GREEN,
        RED,
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(188, 189, 34),
    ];
    MORE[j % MORE.len()]
}

/// Both arms' joint variables: master solid, slave dashed, a colour per joint.
pub(super) fn both_arms(
    d: &RunData,
    pick: impl Fn(&ArmLog) -> &Vec<Vec<f64>>,
    unit: &str,
) -> Vec<Line> {
    let mut lines = Vec::new();
    for (side, dash) in [(Role::Master, Dash::Solid), (Role::Slave, Dash::Dashed)] {
        let arm = d.arm(side);
        for j in 0..pick(arm).len() {
            let color = joint_color(j);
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
    let joints = d.master.q.len();
    let mut lines = Vec::new();
    for j in 0..joints {
        let e: Vec<f64> = (0..n)
            .map(|i| (d.master.q[j][i] - d.slave.q[j][i]).abs())
            .collect();
        let line = Line::new(
            format!("|e{}| = |q_m{} − q_s{}|", j + 1, j + 1, j + 1),
            joint_color(j),
            Dash::Solid,
            series(&d.slave.t[..n], &e, f64::to_degrees),
        );
        // Beyond two joints, the joints thin under the norm the settling times use.
        lines.push(if joints > 2 { line.width(1) } else { line });
    }
    if joints > 2 {
        let e: Vec<f64> = (0..n)
            .map(|i| {
                (0..joints)
                    .map(|j| (d.master.q[j][i] - d.slave.q[j][i]).abs())
                    .fold(0.0, f64::max)
            })
            .collect();
        lines.push(Line::new(
            "max_j |e_j|",
            DARK,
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

/// One side's θ̂ against the true values, dashed in the same colour (Figs 4, 10, 11). An arm
/// from URDF (tens of base parameters, of any sign and scale): the relative error
/// ‖θ̂ − θ‖₂ / ‖θ‖₂ on a log axis instead, the metric `param_error_*` reports.
pub fn estimates_panel(d: &RunData, side: Role, title: &str) -> Panel {
    let arm = d.arm(side);
    let (t0, t1) = d.span();
    if d.param_norm == ParamNorm::Relative {
        let e: Vec<f64> = (0..arm.t.len())
            .map(|i| d.param_norm.error(arm.theta.iter().map(|c| c[i]), &d.theta))
            .collect();
        return Panel::Lines(LinePanel {
            title: title.into(),
            x_label: TIME.into(),
            y_label: format!("‖θ̂ − θ‖ / ‖θ‖ ({} base parameters, log)", d.theta.len()),
            lines: vec![Line::new(
                "relative error",
                BLUE,
                Dash::Solid,
                series(&arm.t, &e, |v| v),
            )],
            y_scale: YScale::Log { floor: 1e-6 },
            legend: Legend::UpperRight,
        });
    }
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
    let lines = (0..arm.tau.len())
        .map(|j| {
            Line::new(
                format!("τ{}", j + 1),
                joint_color(j),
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
    if let (Some(n), 3) = (d.wall.normal, d.force.len()) {
        // A plane: the force along its normal (toward free space) and across it.
        let f = &d.force;
        let along: Vec<f64> = (0..t.len())
            .map(|i| (0..3).map(|a| f[a][i] * n[a]).sum())
            .collect();
        let across: Vec<f64> = (0..t.len())
            .map(|i| {
                (0..3)
                    .map(|a| (f[a][i] - along[i] * n[a]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        return Panel::Lines(LinePanel {
            title,
            x_label: TIME.into(),
            y_label: "contact force [N]".into(),
            lines: vec![
                Line::new("normal F·n", RED, Dash::Solid, series(t, &along, |v| v)),
                Line::new(
                    "tangential |F − (F·n)n|",
                    BLUE,
                    Dash::Solid,
                    series(t, &across, |v| v),
                ),
            ],
            y_scale: YScale::Linear,
            legend: Legend::UpperRight,
        });
    }
    if d.force.len() == 3 {
        let lines = ["Fx", "Fy", "Fz"]
            .iter()
            .enumerate()
            .map(|(a, name)| {
                Line::new(
                    *name,
                    joint_color(a),
                    Dash::Solid,
                    series(t, &d.force[a], |v| v),
                )
            })
            .collect();
        return Panel::Lines(LinePanel {
            title,
            x_label: TIME.into(),
            y_label: "contact force [N]".into(),
            lines,
            y_scale: YScale::Linear,
            legend: Legend::UpperRight,
        });
    }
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
pub(super) fn pale(c: RGBColor, w: f64) -> RGBColor {
    let m = |v: u8| (v as f64 + (255.0 - v as f64) * w).round() as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

/// Six snapshot instants, shared by both arms, spaced evenly in how far the arms have
/// moved (cumulative Σ_j |q̇_j| of both): evenly spaced times would show five copies
/// of the final pose after a two-second transient.
pub(super) fn pose_instants(d: &RunData, shots: usize) -> Vec<usize> {
    let n = d.master.t.len().min(d.slave.t.len());
    if n == 0 {
        return Vec::new();
    }
    let mut travelled = Vec::with_capacity(n);
    let mut acc = 0.0;
    for i in 0..n {
        let v: f64 = [&d.master, &d.slave]
            .iter()
            .map(|a| a.dq.iter().map(|c| c[i].abs()).sum::<f64>())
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
/// the origin, the arm drawn through its joint frames). The paper's arm in its plane; an
/// arm in space seen from the side along +y (x across, z up), the wall's plane cut by the
/// plane y = the path's mean y. Earlier snapshots are paler.
pub fn poses_panel(d: &RunData, side: Role, title: &str) -> Panel {
    let arm = d.arm(side);
    let planar = d.arm.planar();
    // The two base axes drawn.
    let (u, v) = if planar { (0, 1) } else { (0, 2) };
    let fk = |i: usize| -> Option<Vec<(f64, f64)>> {
        let q: Vec<f64> = arm.q.iter().map(|c| c[i]).collect();
        let pts = d.arm.points(&q)?;
        pts.iter()
            .all(|p| p.iter().all(|c| c.is_finite()))
            .then(|| pts.iter().map(|p| (p[u], p[v])).collect())
    };
    let color = if side == Role::Master { BLUE } else { RED };
    let shots = pose_instants(d, 6);
    let mut arms = Vec::new();
    for (k, &i) in shots.iter().enumerate() {
        if let Some(joints) = fk(i) {
            let w = 0.75 * (1.0 - k as f64 / (shots.len().max(2) - 1) as f64);
            arms.push(Arm {
                label: format!("t = {:.2} s", arm.t[i]),
                color: pale(color, w),
                joints,
            });
        }
    }
    let path: Vec<(f64, f64)> = (0..arm.t.len())
        .map(|i| (arm.tip[u][i], arm.tip[v][i]))
        .collect();
    let w = &d.wall;
    let mut lines = vec![Line::new(
        "end-effector path",
        GREY,
        Dash::Solid,
        decimate(&path, BUCKETS),
    )
    .width(1)];
    let (wall_pts, what) = match (w.point_m, w.normal) {
        (Some(p), Some(n)) => {
            let finite: Vec<&(f64, f64)> = path
                .iter()
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .collect();
            let ys: Vec<f64> = arm.tip[1]
                .iter()
                .copied()
                .filter(|y| y.is_finite())
                .collect();
            let y0 = if ys.is_empty() {
                p[1]
            } else {
                ys.iter().sum::<f64>() / ys.len() as f64
            };
            let lo = finite
                .iter()
                .map(|q| q.0.min(q.1))
                .fold(f64::INFINITY, f64::min);
            let hi = finite
                .iter()
                .map(|q| q.0.max(q.1))
                .fold(f64::NEG_INFINITY, f64::max);
            let (lo, hi) = if lo < hi {
                (lo - 0.2, hi + 0.2)
            } else {
                (-1.0, 1.0)
            };
            // n·(x − p) = 0 in the plane y = y0, as z(x) or x(z), whichever is steeper.
            let c = n[1] * (y0 - p[1]);
            let pts = if n[2].abs() >= n[0].abs() {
                let z = |x: f64| p[2] - (n[0] * (x - p[0]) + c) / n[2];
                vec![(lo, z(lo)), (hi, z(hi))]
            } else {
                let x = |z: f64| p[0] - (n[2] * (z - p[2]) + c) / n[0];
                vec![(x(lo), lo), (x(hi), hi)]
            };
            (pts, format!("plane n = [{}, {}, {}]", n[0], n[1], n[2]))
        }
        _ => (
            vec![(w.x_min_m, w.y_m), (w.x_max_m, w.y_m)],
            format!("wall y = {} m", w.y_m),
        ),
    };
    let wall = match (side, w.enabled) {
        (Role::Slave, true) => Line::new(what, DARK, Dash::Solid, wall_pts).width(5),
        (Role::Slave, false) => Line::new("wall (disabled)", GREY, Dash::Dashed, wall_pts),
        (Role::Master, _) => Line::new("slave's wall", GREY, Dash::Dashed, wall_pts),
    };
    lines.push(wall);
    Panel::Poses(PosePanel {
        title: title.into(),
        arms,
        lines,
        axes: if planar { ["x", "y"] } else { ["x", "z"] },
    })
}
