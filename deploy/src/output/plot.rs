//! Figures as plain data, drawn to PNG and SVG by one generic routine.
//!
//! A [`Figure`] is a grid of [`Panel`]s (time series, arm poses, heat maps). Commands build
//! figures from runs and call [`Figure::save`]; nothing else here knows about teleop, so
//! `report`, `paper` and `sweep` share the look and the one place that talks to plotters.
//!
//! Text is rendered with plotters' `ab_glyph` backend from DejaVu Sans embedded in the
//! binary: the default `ttf` feature would need fontconfig and freetype on every machine
//! that draws a plot, and a missing system font would turn into blank labels. SVG files
//! name the family `sans-serif` and leave the glyphs to the viewer.

use anyhow::{anyhow, Context, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// DejaVu Sans (deploy/assets/LICENSE-DejaVu.txt), registered under [`FAMILY`].
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// The family every text style uses: a generic name, so SVG viewers pick a sans font.
pub const FAMILY: &str = "sans-serif";

/// Registers the embedded font once per process; every figure calls it before drawing.
fn ensure_font() -> Result<()> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
            .map_err(|_| "the embedded DejaVuSans.ttf is not a usable font".to_string())
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Tableau-10 colours: distinct for the colour-blind-ish common cases and in greyscale.
pub const BLUE: RGBColor = RGBColor(31, 119, 180);
/// Second series colour.
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
/// Third series colour.
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
/// Fourth series colour; also "bad" reference bands.
pub const RED: RGBColor = RGBColor(214, 39, 40);
/// Reference lines and cells without a value.
pub const GREY: RGBColor = RGBColor(140, 140, 140);
/// Walls and text.
pub const DARK: RGBColor = RGBColor(40, 40, 40);

/// How a line is stroked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dash {
    /// Continuous.
    Solid,
    /// Long dashes: the second arm, or a reference value.
    Dashed,
}

/// One named curve of a time-series panel.
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend text; empty: not in the legend.
    pub label: String,
    /// Stroke colour.
    pub color: RGBColor,
    /// Solid or dashed.
    pub dash: Dash,
    /// Stroke width in pixels.
    pub width: u32,
    /// (x, y) samples; non-finite samples break the line instead of being drawn.
    pub points: Vec<(f64, f64)>,
}

impl Line {
    /// A 2-pixel line.
    pub fn new(
        label: impl Into<String>,
        color: RGBColor,
        dash: Dash,
        points: Vec<(f64, f64)>,
    ) -> Self {
        Self {
            label: label.into(),
            color,
            dash,
            width: 2,
            points,
        }
    }

    /// A thin dashed horizontal reference at `y` over [x0, x1].
    pub fn reference(label: impl Into<String>, color: RGBColor, y: f64, x0: f64, x1: f64) -> Self {
        Self {
            label: label.into(),
            color,
            dash: Dash::Dashed,
            width: 1,
            points: vec![(x0, y), (x1, y)],
        }
    }

    /// With another stroke width.
    pub fn width(mut self, w: u32) -> Self {
        self.width = w;
        self
    }
}

/// Where a panel's legend goes (chosen per plot so it covers the least data).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Legend {
    /// Top right corner.
    UpperRight,
    /// Bottom right corner.
    LowerRight,
}

/// The vertical axis of a time-series panel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YScale {
    /// Linear.
    Linear,
    /// Base-10 logarithmic; values below `floor` are drawn at `floor` (errors that reach
    /// 1e-12 would otherwise squeeze the interesting decades into a sliver).
    Log {
        /// Lowest value drawn.
        floor: f64,
    },
}

/// Curves over a shared x axis.
#[derive(Debug, Clone)]
pub struct LinePanel {
    /// Caption above the panel.
    pub title: String,
    /// X axis description with unit.
    pub x_label: String,
    /// Y axis description with unit.
    pub y_label: String,
    /// Curves, drawn in order (later on top).
    pub lines: Vec<Line>,
    /// Axis scale.
    pub y_scale: YScale,
    /// Legend corner.
    pub legend: Legend,
}

/// One arm configuration: base, elbow, tip, in metres.
#[derive(Debug, Clone)]
pub struct Arm {
    /// Legend text (e.g. the instant).
    pub label: String,
    /// Stroke colour.
    pub color: RGBColor,
    /// Joint positions from base to tip.
    pub joints: Vec<(f64, f64)>,
}

/// Arms drawn in the workspace plane at equal scale in x and y.
#[derive(Debug, Clone)]
pub struct PosePanel {
    /// Caption.
    pub title: String,
    /// Arm snapshots.
    pub arms: Vec<Arm>,
    /// Extra curves in metres: the wall, the end-effector path.
    pub lines: Vec<Line>,
}

/// One heat-map cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// A value on the colour scale.
    Value(f64),
    /// No value, with a short reason drawn in the cell ("DNS", "DIV", "ERR").
    Missing(String),
}

/// A value over two categorical axes.
#[derive(Debug, Clone)]
pub struct HeatPanel {
    /// Caption.
    pub title: String,
    /// X axis description.
    pub x_label: String,
    /// Y axis description.
    pub y_label: String,
    /// One label per column.
    pub x_ticks: Vec<String>,
    /// One label per row.
    pub y_ticks: Vec<String>,
    /// `cells[row][col]`, row 0 at the bottom.
    pub cells: Vec<Vec<Cell>>,
    /// Colour-bar description with unit.
    pub unit: String,
    /// Digits after the point in the cell text.
    pub decimals: usize,
    /// Colour-scale bounds (shared by the panels of one figure); None: this panel's own.
    pub range: Option<(f64, f64)>,
}

/// Anything a figure cell can hold.
#[derive(Debug, Clone)]
pub enum Panel {
    /// Time series.
    Lines(LinePanel),
    /// Arm poses.
    Poses(PosePanel),
    /// Heat map.
    Heat(HeatPanel),
}

/// Which files [`Figure::save`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Formats {
    /// `STEM.png`.
    pub png: bool,
    /// `STEM.svg`.
    pub svg: bool,
}

impl Formats {
    /// PNG and SVG.
    pub const BOTH: Self = Self {
        png: true,
        svg: true,
    };
}

/// Panels in a grid of `cols` columns, with an optional title over all of them.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Title over the whole figure.
    pub title: Option<String>,
    /// Columns of the panel grid.
    pub cols: usize,
    /// Panels, row by row.
    pub panels: Vec<Panel>,
    /// Pixel size (the SVG uses the same units).
    pub size: (u32, u32),
}

impl Figure {
    /// One panel at 1000×600.
    pub fn single(panel: Panel) -> Self {
        Self {
            title: None,
            cols: 1,
            panels: vec![panel],
            size: (1000, 600),
        }
    }

    /// Panels side by side, 700 px each.
    pub fn row(title: Option<String>, panels: Vec<Panel>) -> Self {
        let n = panels.len().max(1) as u32;
        let h = if title.is_some() { 640 } else { 600 };
        Self {
            title,
            cols: panels.len().max(1),
            panels,
            size: (700 * n, h),
        }
    }

    /// Writes `STEM.png` and/or `STEM.svg`; returns the files written.
    pub fn save(&self, stem: &Path, formats: Formats) -> Result<Vec<PathBuf>> {
        ensure_font()?;
        if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut out = Vec::new();
        if formats.png {
            let path = with_suffix(stem, ".png");
            {
                let root = BitMapBackend::new(&path, self.size).into_drawing_area();
                self.draw(&root)
                    .with_context(|| format!("drawing {}", path.display()))?;
            }
            out.push(path);
        }
        if formats.svg {
            let path = with_suffix(stem, ".svg");
            {
                let root = SVGBackend::new(&path, self.size).into_drawing_area();
                self.draw(&root)
                    .with_context(|| format!("drawing {}", path.display()))?;
            }
            out.push(path);
        }
        Ok(out)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        root.fill(&WHITE).map_err(de)?;
        let body = match &self.title {
            Some(t) => root.titled(t, (FAMILY, 24)).map_err(de)?,
            None => root.clone(),
        };
        let cols = self.cols.max(1);
        let rows = self.panels.len().div_ceil(cols).max(1);
        for (panel, area) in self
            .panels
            .iter()
            .zip(body.split_evenly((rows, cols)).iter())
        {
            match panel {
                Panel::Lines(p) => draw_lines(p, area)?,
                Panel::Poses(p) => draw_poses(p, area)?,
                Panel::Heat(p) => draw_heat(p, area)?,
            }
        }
        // Backends write the file on present; an I/O error surfaces here.
        root.present().map_err(de)?;
        Ok(())
    }
}

/// `stem` + `suffix`: stems may hold dots (`heatmap_settle-0.2_...`), which
/// Writes a study into `out` (created if need be): every figure as `out/<stem>.png` (and
/// `.svg`), then `out/table.md`.
pub fn save_study(
    out: &Path,
    figures: &[(String, Figure)],
    table: &str,
    formats: Formats,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for (stem, fig) in figures {
        fig.save(&out.join(stem), formats)?;
    }
    let path = out.join("table.md");
    std::fs::write(&path, table).with_context(|| format!("writing {}", path.display()))
}

/// `Path::with_extension` would take for an extension and replace.
pub fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// plotters' errors are generic over the backend; all we need is their text.
fn de<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow!("plotting failed: {e}")
}

/// Bounds of the finite values, padded by 5 % (a flat series gets ±1).
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(1.0) {
        return (lo - 1.0, hi + 1.0);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// Splits a polyline into runs of finite points (NaN before the first remote sample, or
/// after a plant diverged, must break the line, not bend it to the origin).
fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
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

/// Tick text on a log axis drawn in log10 units: 10^v written as a plain number.
fn pow10_label(v: f64) -> String {
    let x = 10f64.powf(v);
    if (v - v.round()).abs() > 1e-6 {
        return String::new();
    }
    if (-3.0..=4.0).contains(&v.round()) {
        let d = (-v.round()).max(0.0) as usize;
        format!("{x:.d$}")
    } else {
        format!("1e{}", v.round() as i64)
    }
}

/// Tick text on a linear axis: no trailing noise such as 0.30000000000000004.
fn num_label(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.to_string()
        }
    }
}

fn style_of(l: &Line) -> ShapeStyle {
    ShapeStyle {
        color: l.color.to_rgba(),
        filled: false,
        stroke_width: l.width,
    }
}

/// Draws `lines` on a chart whose coordinates are already in axis units.
fn series_on<'a, DB: DrawingBackend + 'a>(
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

fn draw_legend<'a, DB: DrawingBackend + 'a>(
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

fn draw_lines<DB: DrawingBackend>(p: &LinePanel, area: &DrawingArea<DB, Shift>) -> Result<()> {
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

/// Margins used by [`draw_poses`]; the equal-aspect ranges are computed from them.
const POSE_MARGIN: u32 = 12;
const POSE_X_AREA: u32 = 48;
const POSE_Y_AREA: u32 = 60;
const POSE_CAPTION: u32 = 34;

/// Width of the legend column beside a pose panel: arms fill the plot, so an inset
/// legend would always cover one.
const POSE_LEGEND: u32 = 190;

fn draw_poses<DB: DrawingBackend>(p: &PosePanel, area: &DrawingArea<DB, Shift>) -> Result<()> {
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
        .x_desc("x [m]")
        .y_desc("y [m]")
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

/// Viridis at eleven stops, linearly interpolated: perceptually ordered and readable in
/// greyscale, so "short settle time" and "long" differ by lightness too.
fn viridis(u: f64) -> RGBColor {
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

fn draw_heat<DB: DrawingBackend>(p: &HeatPanel, area: &DrawingArea<DB, Shift>) -> Result<()> {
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

    #[test]
    fn labels_are_short() {
        assert_eq!(num_label(0.30000000000000004), "0.3");
        assert_eq!(num_label(-0.0), "0");
        assert_eq!(num_label(2.5), "2.5");
        assert_eq!(pow10_label(-2.0), "0.01");
        assert_eq!(pow10_label(1.0), "10");
        assert_eq!(pow10_label(-6.0), "1e-6");
        assert_eq!(pow10_label(0.5), "");
    }
}
