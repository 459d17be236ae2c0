//! Heat-map panels (the sweeps' grids), coloured by viridis.

use super::*;

/// Viridis at eleven stops, linearly interpolated: perceptually ordered and readable in
/// greyscale, so "short settle time" and "long" differ by lightness too.
pub(super) fn viridis(u: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 11] = [
        (68, 1, 84),
        (72, 36, 117),
        (65, 68, 135),
        (53, 95, 141),
        (42, 120, 142),
        (33, 145, 140),
        (34, 168, 132),
        (68, 191, 112),
        (122, 209, 81),
        (189, 223, 38),
        (253, 231, 37),
    ];
    let u = if u.is_finite() {
        u.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let f = u * (STOPS.len() - 1) as f64;
    let i = (f.floor() as usize).min(STOPS.len() - 2);
    let w = f - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * w).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

pub(super) fn draw_heat<DB: DrawingBackend>(
    p: &HeatPanel,
    area: &DrawingArea<DB, Shift>,
) -> Result<()> {
    let nx = p.x_ticks.len().max(1);
    let ny = p.y_ticks.len().max(1);
    let values = p.cells.iter().flatten().filter_map(|c| match c {
        Cell::Value(v) if v.is_finite() => Some(*v),
        _ => None,
    });
    let own = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = p.range.unwrap_or(own);
    let (lo, hi) = if lo.is_finite() && hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo - 0.5, lo + 0.5)
    } else {
        (0.0, 1.0)
    };
    let (w, _) = area.dim_in_pixel();
    let (map_area, bar_area) = area.split_horizontally(w.saturating_sub(150));
    let mut chart = ChartBuilder::on(&map_area)
        .caption(&p.title, (FAMILY, 20))
        .margin(12)
        .x_label_area_size(56)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)
        .map_err(de)?;
    // Ticks are drawn by hand at cell centres: plotters' automatic key points would not
    // land on categories.
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .disable_y_axis()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .axis_desc_style((FAMILY, 16))
        .draw()
        .map_err(de)?;
    let cell_text = (FAMILY, 15).into_font();
    for (j, row) in p.cells.iter().enumerate() {
        for (i, cell) in row.iter().enumerate() {
            let (x, y) = (i as f64, j as f64);
            let (fill, text, dark_bg) = match cell {
                Cell::Value(v) if v.is_finite() => {
                    let u = (v - lo) / (hi - lo);
                    (
                        viridis(u),
                        format!("{v:.prec$}", prec = p.decimals),
                        u < 0.6,
                    )
                }
                Cell::Value(_) => (GREY, "NaN".to_string(), false),
                Cell::Missing(why) => {
                    let bg = if why == "DIV" || why == "ERR" {
                        DARK
                    } else {
                        GREY
                    };
                    (bg, why.clone(), why == "DIV" || why == "ERR")
                }
            };
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x, y), (x + 1.0, y + 1.0)],
                    fill.filled(),
                )))
                .map_err(de)?;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x, y), (x + 1.0, y + 1.0)],
                    WHITE.stroke_width(1),
                )))
                .map_err(de)?;
            let color = if dark_bg { WHITE } else { BLACK };
            let style = cell_text
                .clone()
                .color(&color)
                .pos(Pos::new(HPos::Center, VPos::Center));
            chart
                .draw_series(std::iter::once(Text::new(text, (x + 0.5, y + 0.5), style)))
                .map_err(de)?;
        }
    }
    // Tick labels at cell centres, in the coordinates of `area` (map_coordinate gives
    // absolute backend pixels).
    let tick = (FAMILY, 14).into_font().color(&BLACK);
    let plot = chart.plotting_area();
    let (bx, by) = area.get_base_pixel();
    for (i, t) in p.x_ticks.iter().enumerate() {
        let (px, py) = plot.map_coordinate(&(i as f64 + 0.5, 0.0));
        let style = tick.clone().pos(Pos::new(HPos::Center, VPos::Top));
        area.draw(&Text::new(t.clone(), (px - bx, py + 8 - by), style))
            .map_err(de)?;
    }
    for (j, t) in p.y_ticks.iter().enumerate() {
        let (px, py) = plot.map_coordinate(&(0.0, j as f64 + 0.5));
        let style = tick.clone().pos(Pos::new(HPos::Right, VPos::Center));
        area.draw(&Text::new(t.clone(), (px - 8 - bx, py - by), style))
            .map_err(de)?;
    }
    // Colour bar.
    let mut bar = ChartBuilder::on(&bar_area)
        .margin_top(60)
        .margin_bottom(68)
        .margin_right(24)
        .y_label_area_size(0)
        .right_y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(de)?;
    let fmt = |v: &f64| num_label(*v);
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&fmt)
        .y_desc(&p.unit)
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 14))
        .draw()
        .map_err(de)?;
    let n = 64;
    bar.draw_series((0..n).map(|k| {
        let a = lo + (hi - lo) * k as f64 / n as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / n as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            viridis((k as f64 + 0.5) / n as f64).filled(),
        )
    }))
    .map_err(de)?;
    Ok(())
}
