//! Time-series panels: lines (gaps where a value is not finite), decimation, the legend.

use super::*;

/// Splits a polyline into runs of finite points (NaN before the first remote sample, or
/// after a plant diverged, must break the line, not bend it to the origin).
pub(super) fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut cur = Vec::new();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            cur.push((x, y));
        } else if !cur.is_empty() {
            runs.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        runs.push(cur);
    }
    runs
}

/// Keeps at most `2·buckets` points: the minimum and maximum of each bucket in time
/// order, so spikes and oscillations survive while a 10 000-sample log becomes a polyline
/// no wider than the picture needs (and an SVG a few kilobytes per curve).
pub fn decimate(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    if buckets == 0 || points.len() <= 2 * buckets {
        return points.to_vec();
    }
    let chunk = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for c in points.chunks(chunk) {
        // A non-finite sample must stay in, or the gap it marks would be bridged.
        if let Some(bad) = c.iter().find(|p| !(p.0.is_finite() && p.1.is_finite())) {
            out.push(*bad);
            continue;
        }
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in c.iter().enumerate() {
            if p.1 < c[lo].1 {
                lo = i;
            }
            if p.1 > c[hi].1 {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(c[a]);
        if b != a {
            out.push(c[b]);
        }
    }
    out
}

pub(super) fn style_of(l: &Line) -> ShapeStyle {
    ShapeStyle {
        color: l.color.to_rgba(),
        filled: false,
        stroke_width: l.width,
    }
}

/// Draws `lines` on a chart whose coordinates are already in axis units.
pub(super) fn series_on<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    lines: &[Line],
    map_y: &dyn Fn(f64) -> f64,
) -> Result<bool> {
    let mut labelled = false;
    for line in lines {
        let style = style_of(line);
        let pts: Vec<(f64, f64)> = line.points.iter().map(|&(x, y)| (x, map_y(y))).collect();
        for (k, run) in finite_runs(&pts).into_iter().enumerate() {
            let anno = match line.dash {
                Dash::Solid => chart.draw_series(LineSeries::new(run, style)).map_err(de)?,
                Dash::Dashed => chart
                    .draw_series(DashedLineSeries::new(run, 9, 6, style))
                    .map_err(de)?,
            };
            if k == 0 && !line.label.is_empty() {
                labelled = true;
                let legend_style = ShapeStyle {
                    stroke_width: line.width.max(2),
                    ..style
                };
                match line.dash {
                    Dash::Solid => anno.label(line.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], legend_style)
                    }),
                    Dash::Dashed => anno.label(line.label.clone()).legend(move |(x, y)| {
                        DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, legend_style)
                    }),
                };
            }
        }
    }
    Ok(labelled)
}

pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    legend: Legend,
) -> Result<()> {
    let pos = match legend {
        Legend::UpperRight => SeriesLabelPosition::UpperRight,
        Legend::LowerRight => SeriesLabelPosition::LowerRight,
    };
    chart
        .configure_series_labels()
        .position(pos)
        .margin(8)
        .legend_area_size(30)
        .background_style(WHITE.mix(0.85))
        .border_style(GREY)
        .label_font((FAMILY, 14))
        .draw()
        .map_err(de)?;
    Ok(())
}

pub(super) fn draw_lines<DB: DrawingBackend>(
    p: &LinePanel,
    area: &DrawingArea<DB, Shift>,
) -> Result<()> {
    let map_y = |y: f64| match p.y_scale {
        YScale::Linear => y,
        YScale::Log { floor } => {
            if y.is_nan() {
                y
            } else {
                y.max(floor).log10()
            }
        }
    };
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for l in &p.lines {
        for &(x, y) in &l.points {
            let y = map_y(y);
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    // No finite x at all leaves (∞, −∞): also caught here.
    if x0 >= x1 {
        (x0, x1) = if x0.is_finite() {
            (x0 - 1.0, x0 + 1.0)
        } else {
            (0.0, 1.0)
        };
    }
    // A log ends one step short of a round duration (9.999 s): end the axis on it.
    let step = 10f64.powf((x1 - x0).log10().floor() - 1.0);
    let x1 = (x1 / step - 1e-9).ceil() * step;
    let (y0, y1) = match p.y_scale {
        YScale::Linear => padded(y0, y1),
        // Whole decades, so the ticks land on powers of ten.
        YScale::Log { floor } => {
            let lo = if y0.is_finite() {
                y0.floor()
            } else {
                floor.log10()
            };
            let hi = if y1.is_finite() {
                (y1 + 0.05).ceil()
            } else {
                lo + 1.0
            };
            (lo, hi.max(lo + 1.0))
        }
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FAMILY, 20))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(de)?;
    let is_log = matches!(p.y_scale, YScale::Log { .. });
    let decades = (y1 - y0).round().max(1.0) as usize;
    let y_fmt = |v: &f64| {
        if is_log {
            pow10_label(*v)
        } else {
            num_label(*v)
        }
    };
    let x_fmt = |v: &f64| num_label(*v);
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .x_labels(10)
        .y_labels(if is_log { decades + 1 } else { 8 })
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 16))
        .max_light_lines(1)
        .bold_line_style(RGBColor(220, 220, 220))
        .draw()
        .map_err(de)?;
    if series_on(&mut chart, &p.lines, &map_y)? {
        draw_legend(&mut chart, p.legend)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes_and_gaps() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, (i as f64 * 0.01).sin()))
            .collect();
        let d = decimate(&pts, 500);
        assert!(d.len() <= 1000 && d.len() >= 500, "{}", d.len());
        let max = d.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        assert!((max - 1.0).abs() < 1e-3);
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "time order kept");
        let mut gap = pts.clone();
        gap[5000].1 = f64::NAN;
        assert_eq!(finite_runs(&decimate(&gap, 500)).len(), 2);
    }
}
