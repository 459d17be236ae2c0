//! Arm-pose panels: the links of each arm at chosen instants, in the plane.

use super::*;

/// Margins used by [`draw_poses`]; the equal-aspect ranges are computed from them.
pub(super) const POSE_MARGIN: u32 = 12;

pub(super) const POSE_X_AREA: u32 = 48;

pub(super) const POSE_Y_AREA: u32 = 60;

pub(super) const POSE_CAPTION: u32 = 34;

/// Width of the legend column beside a pose panel: arms fill the plot, so an inset
/// legend would always cover one.
pub(super) const POSE_LEGEND: u32 = 190;

pub(super) fn draw_poses<DB: DrawingBackend>(
    p: &PosePanel,
    area: &DrawingArea<DB, Shift>,
) -> Result<()> {
    let (w, _) = area.dim_in_pixel();
    let (plot_area, legend_area) = area.split_horizontally(w.saturating_sub(POSE_LEGEND));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let pts = p
        .arms
        .iter()
        .flat_map(|a| a.joints.iter())
        .chain(p.lines.iter().flat_map(|l| l.points.iter()));
    for &(x, y) in pts {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !(x0 < x1 && y0 < y1) {
        (x0, x1, y0, y1) = (-3.0, 3.0, -3.0, 3.0);
    }
    let pad = 0.08 * (x1 - x0).max(y1 - y0);
    let (mut x0, mut x1, mut y0, mut y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    // Equal metres per pixel on both axes: widen the short side around its centre.
    let (w, h) = plot_area.dim_in_pixel();
    let pw = w.saturating_sub(2 * POSE_MARGIN + POSE_Y_AREA).max(1) as f64;
    let ph = h
        .saturating_sub(2 * POSE_MARGIN + POSE_X_AREA + POSE_CAPTION)
        .max(1) as f64;
    let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (x0, x1) = (cx - scale * pw / 2.0, cx + scale * pw / 2.0);
    (y0, y1) = (cy - scale * ph / 2.0, cy + scale * ph / 2.0);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(&p.title, (FAMILY, 20))
        .margin(POSE_MARGIN)
        .x_label_area_size(POSE_X_AREA)
        .y_label_area_size(POSE_Y_AREA)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(de)?;
    let fmt = |v: &f64| num_label(*v);
    chart
        .configure_mesh()
        .x_desc(format!("{} [m]", p.axes[0]))
        .y_desc(format!("{} [m]", p.axes[1]))
        .x_label_formatter(&fmt)
        .y_label_formatter(&fmt)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .max_light_lines(1)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(de)?;
    let unlabelled: Vec<Line> = p
        .lines
        .iter()
        .map(|l| Line {
            label: String::new(),
            ..l.clone()
        })
        .collect();
    series_on(&mut chart, &unlabelled, &|y| y)?;
    for arm in &p.arms {
        let style = ShapeStyle {
            color: arm.color.to_rgba(),
            filled: false,
            stroke_width: 4,
        };
        chart
            .draw_series(LineSeries::new(arm.joints.clone(), style))
            .map_err(de)?;
        let dot = arm.color.filled();
        chart
            .draw_series(arm.joints.iter().map(|&(x, y)| Circle::new((x, y), 4, dot)))
            .map_err(de)?;
    }
    // The base is the same for every snapshot.
    if let Some(base) = p.arms.first().and_then(|a| a.joints.first()) {
        chart
            .draw_series(std::iter::once(Circle::new(*base, 7, DARK.filled())))
            .map_err(de)?;
    }
    // Legend column: curves first, then the snapshots in time order.
    let mut entries: Vec<(String, ShapeStyle, Dash)> = p
        .lines
        .iter()
        .filter(|l| !l.label.is_empty())
        .map(|l| {
            (
                l.label.clone(),
                ShapeStyle {
                    stroke_width: l.width.clamp(2, 5),
                    ..style_of(l)
                },
                l.dash,
            )
        })
        .collect();
    for arm in p.arms.iter().filter(|a| !a.label.is_empty()) {
        let style = ShapeStyle {
            color: arm.color.to_rgba(),
            filled: false,
            stroke_width: 4,
        };
        entries.push((arm.label.clone(), style, Dash::Solid));
    }
    let font = (FAMILY, 14)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (k, (label, style, dash)) in entries.into_iter().enumerate() {
        let y = 70 + 24 * k as i32;
        let seg = vec![(4, y), (34, y)];
        match dash {
            Dash::Solid => legend_area
                .draw(&PathElement::new(seg, style))
                .map_err(de)?,
            Dash::Dashed => legend_area
                .draw(&DashedPathElement::new(seg, 7, 4, style))
                .map_err(de)?,
        }
        legend_area
            .draw(&Text::new(label, (42, y), font.clone()))
            .map_err(de)?;
    }
    Ok(())
}
