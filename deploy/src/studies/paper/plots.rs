//! The paper's figures (Figs 1-5) from the runs of `teleop paper`.

use super::*;

/// The paper's figures, paired as the paper pairs them.
pub(super) fn paper_figures<'a>(get: &Get<'a>) -> Result<Vec<(String, Figure)>> {
    let fd = get(Group::FreeDelay, "acgt")?;
    let fd_ac = get(Group::FreeDelay, "ac")?;
    let cac0 = get(Group::FreeNoDelay, "cac")?;
    let cac5 = get(Group::FreeDelay, "cac")?;
    let c = get(Group::Contact, "acgt")?;
    let c_ac = get(Group::Contact, "ac")?;
    let cd = get(Group::ContactDelay, "acgt")?;
    let pair = |title: &str, a: Panel, b: Panel| Figure::row(Some(title.to_string()), vec![a, b]);
    let single = |p: Panel| Figure::single(p);
    let mut v: Vec<(&str, Figure)> = vec![
        (
            "fig01_joint_angles",
            single(figures::angles_panel(
                fd,
                "Fig. 1 — joint angles, ACGT, 0.5 s delay",
            )),
        ),
        (
            "fig02_joint_velocities",
            single(figures::velocities_panel(
                fd,
                "Fig. 2 — joint velocities, ACGT, 0.5 s delay",
            )),
        ),
        (
            "fig03_sync_error",
            pair(
                "Fig. 3 — synchronization errors, free motion, 0.5 s delay",
                figures::sync_error_panel(fd, "(a) ACGT"),
                figures::sync_error_panel(fd_ac, "(b) AC"),
            ),
        ),
        (
            "fig04_estimates",
            Figure {
                title: Some(
                    "Fig. 4 — estimates, free motion, 0.5 s delay: (a) ACGT, (b) AC".into(),
                ),
                cols: 2,
                panels: vec![
                    figures::estimates_panel(fd, Role::Master, "(a) ACGT — master"),
                    figures::estimates_panel(fd, Role::Slave, "(a) ACGT — slave"),
                    figures::estimates_panel(fd_ac, Role::Master, "(b) AC — master"),
                    figures::estimates_panel(fd_ac, Role::Slave, "(b) AC — slave"),
                ],
                size: (1400, 1140),
            },
        ),
        (
            "fig05_cac_sync_error",
            pair(
                "Fig. 5 — synchronization errors of CAC, free motion",
                figures::sync_error_panel(cac0, "(a) without delay"),
                figures::sync_error_panel(cac5, "(b) 0.5 s delay"),
            ),
        ),
        (
            "fig06_joint_angles_contact",
            single(figures::angles_panel(
                c,
                "Fig. 6 — joint angles, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig07_joint_velocities_contact",
            single(figures::velocities_panel(
                c,
                "Fig. 7 — joint velocities, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig08_sync_error_contact",
            single(figures::sync_error_panel(
                c,
                "Fig. 8 — synchronization errors, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig09_torques_contact",
            single(figures::torques_panel(
                c,
                Role::Slave,
                "Fig. 9 — slave control torques, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig10_estimates_contact",
            single(figures::estimates_panel(
                c,
                Role::Slave,
                "Fig. 10 — slave estimates, wall contact, ACGT, no delay",
            )),
        ),
        (
            "fig11_estimates_contact_ac",
            single(figures::estimates_panel(
                c_ac,
                Role::Slave,
                "Fig. 11 — slave estimates, wall contact, AC, no delay",
            )),
        ),
        (
            "fig12_poses_contact",
            pair(
                "Fig. 12 — poses during the wall-contact task, ACGT, no delay",
                figures::poses_panel(c, Role::Master, "master"),
                figures::poses_panel(c, Role::Slave, "slave"),
            ),
        ),
        (
            "fig13_contact_delay",
            pair(
                "Fig. 13 — wall contact with 0.5 s delay, ACGT",
                figures::angles_panel(cd, "(a) joint angles"),
                figures::velocities_panel(cd, "(b) joint velocities"),
            ),
        ),
        (
            "fig14_contact_force",
            pair(
                "Fig. 14 — contact force, ACGT",
                figures::force_panel(c, "(a) no delay"),
                figures::force_panel(cd, "(b) 0.5 s delay"),
            ),
        ),
    ];
    Ok(v.drain(..).map(|(s, f)| (s.to_string(), f)).collect())
}
