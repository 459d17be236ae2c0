//! Draws a `/scene` message as the Foxglove 3D panel shows it from above (every entity
//! lies in the z = 0 plane): what `teleop export --snapshot` writes, and the picture of the
//! scene in docs/live-view.md ("Recordings").

use crate::output::plot::{Arm, Dash, Line, Panel, PosePanel};
use foxglove::messages::{Color, SceneUpdate};
use plotters::style::RGBColor;

fn rgb(c: Option<&Color>) -> RGBColor {
    let c = c.copied().unwrap_or(Color {
        r: 0.0,
        g: 0.0,
        b: 0.0,
        a: 1.0,
    });
    // Translucent colours over white, as they look in the panel.
    let mix = |v: f64| (255.0 * (1.0 - c.a * (1.0 - v.clamp(0.0, 1.0)))).round() as u8;
    RGBColor(mix(c.r), mix(c.g), mix(c.b))
}

/// The scene's entities: arms (a line strip with a sphere at each joint) as arms, other
/// lines (the paths) as lines, cubes (the wall) as their outline.
pub fn scene_panel(u: &SceneUpdate, title: &str) -> Panel {
    let mut arms = Vec::new();
    let mut lines = Vec::new();
    for e in &u.entities {
        for l in &e.lines {
            let pts: Vec<(f64, f64)> = l.points.iter().map(|p| (p.x, p.y)).collect();
            if e.spheres.is_empty() {
                lines.push(Line::new(
                    e.id.clone(),
                    rgb(l.color.as_ref()),
                    Dash::Solid,
                    pts,
                ));
            } else {
                arms.push(Arm {
                    label: e.id.clone(),
                    color: rgb(l.color.as_ref()),
                    joints: pts,
                });
            }
        }
        for c in &e.cubes {
            let (Some(p), Some(s)) = (c.pose.as_ref().and_then(|p| p.position), c.size) else {
                continue;
            };
            let (x0, x1, y0, y1) = (
                p.x - s.x / 2.0,
                p.x + s.x / 2.0,
                p.y - s.y / 2.0,
                p.y + s.y / 2.0,
            );
            lines.push(
                Line::new(
                    e.id.clone(),
                    rgb(c.color.as_ref()),
                    Dash::Solid,
                    vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)],
                )
                .width(3),
            );
        }
    }
    Panel::Poses(PosePanel {
        title: title.into(),
        arms,
        lines,
    })
}

/// Writes `u` (the scene at `t_s`) as a PNG at `path`.
pub fn save_scene(u: &SceneUpdate, t_s: f64, path: &std::path::Path) -> anyhow::Result<()> {
    let stem = path.with_extension("");
    let fig = crate::output::plot::Figure::single(scene_panel(
        u,
        &format!("/scene at t = {t_s:.3} s (from above): master blue, slave red"),
    ));
    let written = fig
        .save(
            &stem,
            crate::output::plot::Formats {
                png: true,
                svg: false,
            },
        )?
        .remove(0);
    if written != path {
        std::fs::rename(&written, path)?;
    }
    Ok(())
}
