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
mod heat;
mod lines;
mod poses;
use heat::draw_heat;
pub use lines::decimate;
use lines::{draw_lines, series_on, style_of};
use poses::draw_poses;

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
    /// The base axes drawn across and up (`["x", "y"]` for the paper's plane).
    pub axes: [&'static str; 2],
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

#[cfg(test)]
mod tests {
    use super::*;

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
