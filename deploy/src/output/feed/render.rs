//! Draws a `/scene` message as the Foxglove 3D panel shows it: from above when every entity
//! lies in the z = 0 plane (the paper's arm), from the side otherwise: what `teleop export --snapshot` writes, and the picture of the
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

/// Whether every point of the scene lies in the z = 0 plane (the paper's arm): then it is
/// drawn from above, otherwise from the side (x across, z up).
pub fn flat(u: &SceneUpdate) -> bool {
    u.entities.iter().all(|e| {
        e.lines.iter().all(|l| l.points.iter().all(|p| p.z == 0.0))
            && e.cubes.iter().all(|c| {
                c.pose
                    .as_ref()
                    .is_none_or(|p| p.position.is_none_or(|v| v.z == 0.0))
            })
    })
}

/// The 12 edges of a cube primitive, in the base frame.
fn cube_edges(c: &foxglove::messages::CubePrimitive) -> Option<Vec<[nalgebra::Vector3<f64>; 2]>> {
    let (p, s) = (c.pose.as_ref()?, c.size?);
    let v = p.position?;
    let o = p.orientation?;
    let r =
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z));
    let centre = nalgebra::Vector3::new(v.x, v.y, v.z);
    let corner = |i: usize| {
        let sign = |b: usize| if i >> b & 1 == 1 { 0.5 } else { -0.5 };
        centre + r * nalgebra::Vector3::new(sign(0) * s.x, sign(1) * s.y, sign(2) * s.z)
    };
    let mut edges = Vec::new();
    for i in 0..8 {
        for b in 0..3 {
            if i >> b & 1 == 0 {
                edges.push([corner(i), corner(i | 1 << b)]);
            }
        }
    }
    Some(edges)
}

/// The scene's entities: arms (a line strip with a sphere at each joint) as arms, other
/// lines (the paths) as lines, cubes (the wall) as their outline. A flat scene ([`flat`])
/// from above; one in space from the side, seen along +y (x across, z up).
pub fn scene_panel(u: &SceneUpdate, title: &str) -> Panel {
    let flat = flat(u);
    let at = |x: f64, y: f64, z: f64| if flat { (x, y) } else { (x, z) };
    let mut arms = Vec::new();
    let mut lines = Vec::new();
    for e in &u.entities {
        for l in &e.lines {
            let pts: Vec<(f64, f64)> = l.points.iter().map(|p| at(p.x, p.y, p.z)).collect();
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
            // From above, the paper's wall: its footprint; in space, its 12 edges.
            let outlines: Vec<Vec<(f64, f64)>> = if flat {
                let (Some(p), Some(s)) = (c.pose.as_ref().and_then(|p| p.position), c.size) else {
                    continue;
                };
                let (x0, x1, y0, y1) = (
                    p.x - s.x / 2.0,
                    p.x + s.x / 2.0,
                    p.y - s.y / 2.0,
                    p.y + s.y / 2.0,
                );
                vec![vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]]
            } else {
                cube_edges(c)
                    .into_iter()
                    .flatten()
                    .map(|[a, b]| vec![at(a.x, a.y, a.z), at(b.x, b.y, b.z)])
                    .collect()
            };
            for (k, pts) in outlines.into_iter().enumerate() {
                let label = if k == 0 { e.id.clone() } else { String::new() };
                lines.push(Line::new(label, rgb(c.color.as_ref()), Dash::Solid, pts).width(3));
            }
        }
    }
    Panel::Poses(PosePanel {
        title: title.into(),
        arms,
        lines,
        axes: if flat { ["x", "y"] } else { ["x", "z"] },
    })
}

/// Writes `u` (the scene at `t_s`) as a PNG at `path`.
pub fn save_scene(u: &SceneUpdate, t_s: f64, path: &std::path::Path) -> anyhow::Result<()> {
    let stem = path.with_extension("");
    let fig = crate::output::plot::Figure::single(scene_panel(
        u,
        &format!(
            "/scene at t = {t_s:.3} s ({}): master blue, slave red",
            if flat(u) {
                "from above"
            } else {
                "from the side, along +y"
            }
        ),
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
