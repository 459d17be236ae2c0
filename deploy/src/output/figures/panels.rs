//! The panels of the paper's figures, each from one run's logs: joint angles, velocities, the
//! synchronisation error, the estimates, the torques, the contact force and the arm poses.

use super::*;

/// Both arms' joint variables: master solid, slave dashed, joint 1 blue, joint 2 orange.
pub(super) fn both_arms(
    d: &RunData,
    pick: impl Fn(&ArmLog) -> &[Vec<f64>; 2],
    unit: &str,
) -> Vec<Line> {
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
pub(super) fn pale(c: RGBColor, w: f64) -> RGBColor {
    let m = |v: u8| (v as f64 + (255.0 - v as f64) * w).round() as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

/// Six snapshot instants, shared by both arms, spaced evenly in how far the arms have
/// moved (cumulative |q̇1| + |q̇2| of both): evenly spaced times would show five copies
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
