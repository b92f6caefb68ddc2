//! Line figures for the UR5 comparison: panels in a grid, each with its own legend,
//! written as `<stem>.png` and `<stem>.svg`. Colours come from one definition, [`palette`]:
//! a controller has the same colour in every figure.
//!
//! Text is drawn with the DejaVu Sans font embedded from `assets/fonts/` at the workspace
//! root (the same file `mpc-compile plot` uses; see `assets/fonts/README.md`), through
//! plotters' `ab_glyph` backend, so no system font or fontconfig is needed. Files are
//! written atomically (temporary file in the same directory, fsync, rename).

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

pub use crate::error::FigureError;

/// How a curve is drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Stroke {
    /// Solid line.
    #[default]
    Solid,
    /// Dashed line.
    Dashed,
    /// One small dot per point, no line (a scatter of samples).
    Dots,
}

/// An sRGB colour.
pub type Rgb = (u8, u8, u8);

/// The one colour definition of every figure: a controller keeps its colour across fig5,
/// fig5_time, fig5_error, fig6, dcsv and sweep; the desired path and reference lines have
/// colours no controller uses.
pub mod palette {
    use super::Rgb;
    use crate::study::run::ControllerKind;

    /// The usual ten-colour categorical palette (curves without an explicit colour take
    /// entry `i mod 10`).
    pub const CATEGORICAL: [Rgb; 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];

    /// The desired path (dashed).
    pub const DESIRED: Rgb = (0, 0, 0);

    /// Bounds, planes and floors drawn for reference.
    pub const REFERENCE: Rgb = (110, 110, 110);

    /// A second reference line in the same panel.
    pub const REFERENCE_2: Rgb = CATEGORICAL[5];

    /// A third reference line in the same panel.
    pub const REFERENCE_3: Rgb = CATEGORICAL[4];

    /// The colour of a controller, in every figure.
    pub fn controller(kind: ControllerKind) -> Rgb {
        match kind {
            ControllerKind::Aux02 => CATEGORICAL[0],
            ControllerKind::Aux16 => CATEGORICAL[1],
            // The same controller on its deployment tables: the same colour.
            ControllerKind::Aux16N | ControllerKind::Aux16NF32 => CATEGORICAL[2],
            ControllerKind::Aux16W => CATEGORICAL[3],
            // Not in the compare figures; a colour of its own for any other plot.
            ControllerKind::Aux16NFlex4 => CATEGORICAL[4],
        }
    }
}

/// One line of a panel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curve {
    /// Legend entry (an empty label leaves the curve out of the legend).
    pub label: String,
    /// Points in drawing order; non-finite points, and on a log axis non-positive
    /// coordinates, are skipped (the line joins the remaining points).
    pub xy: Vec<(f64, f64)>,
    /// Line style.
    pub stroke: Stroke,
    /// Colour; `None` takes entry `i` of [`palette::CATEGORICAL`] for curve `i`.
    pub colour: Option<Rgb>,
}

impl Curve {
    /// The colour curve `i` of its panel is drawn in.
    pub fn colour_at(&self, i: usize) -> RGBColor {
        let (r, g, b) = self
            .colour
            .unwrap_or(palette::CATEGORICAL[i % palette::CATEGORICAL.len()]);
        RGBColor(r, g, b)
    }
}

/// Shape of a [`Marker`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Shape {
    /// Filled circle.
    #[default]
    Circle,
    /// Hollow square.
    Square,
}

/// A single labelled point drawn in black over the curves (start and end of a path).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Marker {
    /// Legend entry.
    pub label: String,
    /// Position in data coordinates.
    pub at: (f64, f64),
    /// Shape.
    pub shape: Shape,
}

/// A zoomed copy of a panel's data window drawn in the corner of the plot that holds the
/// fewest points, with the window outlined in the main plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Inset {
    /// Horizontal data window.
    pub x: Range<f64>,
    /// Vertical data window.
    pub y: Range<f64>,
}

/// One plot of a figure.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Panel {
    /// Caption above the plot.
    pub title: String,
    /// Horizontal axis label.
    pub x_label: String,
    /// Vertical axis label.
    pub y_label: String,
    /// Logarithmic horizontal axis.
    pub log_x: bool,
    /// Logarithmic vertical axis.
    pub log_y: bool,
    /// Lines (colours: [`Curve::colour`]).
    pub curves: Vec<Curve>,
    /// Labelled points drawn over the curves.
    pub markers: Vec<Marker>,
    /// Optional zoom inset (linear axes only; ignored on a log panel).
    pub inset: Option<Inset>,
    /// Both axes measure one quantity in one unit (a path in space; linear axes): when the
    /// data span of one axis would cover less than [`INVISIBLE_PX`] pixels at the other
    /// axis's scale, that axis is widened to the same scale (its label says so); otherwise,
    /// when the scales differ by more than [`STRETCH_NOTE`], the stretched axis's label
    /// states the factor.
    pub same_unit: bool,
    /// Vertical data range, instead of the one fitted to the points.
    pub y_range: Option<Range<f64>>,
    /// Lines of text drawn in the top left of the plotting area (what the panel shows when
    /// its curves alone would mislead, e.g. values below a numerical floor).
    pub note: Vec<String>,
}

/// See [`Panel::same_unit`]: an axis whose data would cover fewer pixels than this at the
/// other axis's scale is drawn at that scale.
pub const INVISIBLE_PX: f64 = 3.0;
/// See [`Panel::same_unit`]: scales differing by more than this factor are stated.
pub const STRETCH_NOTE: f64 = 1.5;
/// The inset window's outline is drawn at least this many pixels wide and high (centred on
/// the window), so that a window far smaller than the plot still reads as a box.
const MIN_OUTLINE_PX: i32 = 10;

/// Pixel size of one panel.
const PANEL: (u32, u32) = (640, 480);
const FAMILY: &str = "sans-serif";

static DEJAVU_SANS: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/fonts/DejaVuSans.ttf"
));

fn font_registered() -> bool {
    static DONE: OnceLock<bool> = OnceLock::new();
    *DONE.get_or_init(|| {
        [FontStyle::Normal, FontStyle::Bold]
            .into_iter()
            .all(|style| register_font(FAMILY, style, DEJAVU_SANS).is_ok())
    })
}

fn draw_err<E: std::fmt::Display>(e: E) -> FigureError {
    FigureError::Draw(e.to_string())
}

/// Writes `<stem>.png` and `<stem>.svg`: the panels side by side in one row. Returns the
/// two paths (PNG first).
pub fn write_figure(stem: &Path, panels: &[Panel]) -> Result<Vec<PathBuf>, FigureError> {
    write_figure_grid(stem, panels, panels.len().max(1))
}

/// Writes `<stem>.png` and `<stem>.svg`: the panels row by row, `columns` to a row, each with
/// its legend in a strip below its plot (outside the data). Returns the two paths (PNG first).
pub fn write_figure_grid(
    stem: &Path,
    panels: &[Panel],
    columns: usize,
) -> Result<Vec<PathBuf>, FigureError> {
    if panels.is_empty() {
        return Err(FigureError::NoPanels);
    }
    if !font_registered() {
        return Err(FigureError::Draw("the built-in font was rejected".into()));
    }
    let columns = columns.clamp(1, panels.len());
    let rows = panels.len().div_ceil(columns);
    let size = (PANEL.0 * columns as u32, PANEL.1 * rows as u32);
    let with_ext = |ext: &str| {
        let mut s = stem.as_os_str().to_owned();
        s.push(ext);
        PathBuf::from(s)
    };

    let mut pixels = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw_all(&root, panels, (rows, columns))?;
        root.present().map_err(draw_err)?;
    }
    let png = encode_png(&pixels, size)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_all(&root, panels, (rows, columns))?;
        root.present().map_err(draw_err)?;
    }
    let paths = vec![with_ext(".png"), with_ext(".svg")];
    write_atomically(&paths[0], &png)?;
    write_atomically(&paths[1], svg.as_bytes())?;
    Ok(paths)
}

fn encode_png(rgb8: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, FigureError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Best);
    let mut writer = enc.write_header().map_err(draw_err)?;
    writer.write_image_data(rgb8).map_err(draw_err)?;
    writer.finish().map_err(draw_err)?;
    Ok(out)
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), FigureError> {
    crate::study::output::write_atomically(path, bytes).map_err(|source| FigureError::Io {
        path: path.display().to_string(),
        source,
    })
}

fn draw_all<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
    grid: (usize, usize),
) -> Result<(), FigureError> {
    root.fill(&WHITE).map_err(draw_err)?;
    for (area, panel) in root.split_evenly(grid).iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    Ok(())
}

/// True when the point can be drawn on the panel's axes.
fn drawable(panel: &Panel, (x, y): (f64, f64)) -> bool {
    x.is_finite() && y.is_finite() && (!panel.log_x || x > 0.0) && (!panel.log_y || y > 0.0)
}

/// The drawable points of each curve.
fn clean(panel: &Panel) -> Vec<Vec<(f64, f64)>> {
    panel
        .curves
        .iter()
        .map(|c| {
            c.xy.iter()
                .copied()
                .filter(|&p| drawable(panel, p))
                .collect()
        })
        .collect()
}

/// `[lo, hi]` of the values, widened when empty or flat; multiplicative padding on a log axis.
fn range(values: impl Iterator<Item = f64>, log: bool) -> Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    match (lo <= hi, log) {
        (false, false) => 0.0..1.0,
        (false, true) => 1.0..10.0,
        (true, true) if hi > lo => lo / 1.25..hi * 1.25,
        (true, true) => lo / 2.0..hi * 2.0,
        (true, false) if hi > lo => {
            let m = 0.04 * (hi - lo);
            lo - m..hi + m
        }
        (true, false) => {
            let m = 0.5 * lo.abs().max(1e-12);
            lo - m..hi + m
        }
    }
}

/// Legend entries of a panel: (label, what to draw as its sample).
enum Key {
    Curve(RGBColor, Stroke),
    Marker(Shape),
}

fn legend_entries(panel: &Panel) -> Vec<(&str, Key)> {
    let curves = panel
        .curves
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.label.is_empty())
        .map(|(i, c)| (c.label.as_str(), Key::Curve(c.colour_at(i), c.stroke)));
    let markers = panel
        .markers
        .iter()
        .filter(|m| !m.label.is_empty())
        .map(|m| (m.label.as_str(), Key::Marker(m.shape)));
    curves.chain(markers).collect()
}

const LEGEND_ROW: i32 = 18;
const LEGEND_FONT: u32 = 13;
/// Width of one legend entry: 28 px of sample and an estimate of the label's width (the
/// embedded font averages about 7.5 px a character at 13 px).
fn entry_width(label: &str) -> i32 {
    34 + (label.chars().count() as f64 * 7.5) as i32
}

/// Positions (x, y) of the legend entries laid out left to right, wrapping at `width`.
fn legend_layout(entries: &[(&str, Key)], width: i32) -> Vec<(i32, i32)> {
    let (mut x, mut y) = (8, 0);
    entries
        .iter()
        .map(|(label, _)| {
            let w = entry_width(label);
            if x > 8 && x + w > width {
                x = 8;
                y += LEGEND_ROW;
            }
            let at = (x, y);
            x += w;
            at
        })
        .collect()
}

fn legend_height(entries: &[(&str, Key)], width: i32) -> u32 {
    match legend_layout(entries, width).last() {
        None => 0,
        Some(&(_, y)) => (y + LEGEND_ROW + 8) as u32,
    }
}

fn marker_element<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    shape: Shape,
    (x, y): (i32, i32),
) -> Result<(), FigureError> {
    match shape {
        Shape::Circle => area.draw(&Circle::new((x, y), 5, BLACK.filled())),
        Shape::Square => area.draw(&Rectangle::new(
            [(x - 5, y - 5), (x + 5, y + 5)],
            BLACK.stroke_width(2),
        )),
    }
    .map_err(draw_err)
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(&str, Key)],
) -> Result<(), FigureError> {
    let width = area.dim_in_pixel().0 as i32;
    for ((label, key), (x, y)) in entries.iter().zip(legend_layout(entries, width)) {
        let mid = y + LEGEND_ROW / 2 + 2;
        match key {
            Key::Curve(colour, stroke) => {
                let style = colour.stroke_width(2);
                let segments: &[(i32, i32)] = match stroke {
                    Stroke::Solid => &[(0, 24)],
                    Stroke::Dashed => &[(0, 9), (15, 24)],
                    Stroke::Dots => &[],
                };
                for &(a, b) in segments {
                    area.draw(&PathElement::new(vec![(x + a, mid), (x + b, mid)], style))
                        .map_err(draw_err)?;
                }
                if *stroke == Stroke::Dots {
                    for dx in [4, 12, 20] {
                        area.draw(&Circle::new((x + dx, mid), 2, colour.filled()))
                            .map_err(draw_err)?;
                    }
                }
            }
            Key::Marker(shape) => marker_element(area, *shape, (x + 12, mid))?,
        }
        area.draw(&Text::new(
            label.to_string(),
            (x + 28, mid - 7),
            (FAMILY, LEGEND_FONT).into_font(),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), FigureError> {
    let entries = legend_entries(panel);
    let width = area.dim_in_pixel().0 as i32;
    let height = area.dim_in_pixel().1;
    let legend = legend_height(&entries, width - 16).min(height / 3);
    let (plot, strip) = area.split_vertically(height - legend);
    draw_legend(&strip, &entries)?;

    let pts = clean(panel);
    let marks: Vec<(f64, f64)> = panel
        .markers
        .iter()
        .map(|m| m.at)
        .filter(|&p| drawable(panel, p))
        .collect();
    let all = || pts.iter().flatten().chain(&marks);
    let mut xr = range(all().map(|p| p.0), panel.log_x);
    let mut yr = panel
        .y_range
        .clone()
        .unwrap_or_else(|| range(all().map(|p| p.1), panel.log_y));
    let mut labels = (panel.x_label.clone(), panel.y_label.clone());
    if panel.same_unit && !panel.log_x && !panel.log_y {
        // The plotting area's size in pixels: the panel less the margins (12 each side),
        // the label areas (72 left, 44 below) and the caption (about 30).
        let (w, h) = plot.dim_in_pixel();
        let px = (
            (w as f64 - 24.0 - 72.0).max(1.0),
            (h as f64 - 24.0 - 44.0 - 30.0).max(1.0),
        );
        (xr, yr, labels) = same_unit_ranges(xr, yr, px, labels);
    }
    let mut b = ChartBuilder::on(&plot);
    b.caption(&panel.title, (FAMILY, 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(72);
    let main = Frame {
        outline: Some((xr.clone(), yr.clone())),
        ticks: (10, 10),
        snap: snap(&xr, panel.log_x, &yr, panel.log_y),
        labels: labels.clone(),
    };
    let plot_px = match (panel.log_x, panel.log_y) {
        (false, false) => finish(&mut b, xr.clone(), yr.clone(), panel, &pts, &main)?,
        (false, true) => finish(
            &mut b,
            xr.clone(),
            yr.clone().log_scale(),
            panel,
            &pts,
            &main,
        )?,
        (true, false) => finish(
            &mut b,
            xr.clone().log_scale(),
            yr.clone(),
            panel,
            &pts,
            &main,
        )?,
        (true, true) => finish(
            &mut b,
            xr.clone().log_scale(),
            yr.clone().log_scale(),
            panel,
            &pts,
            &main,
        )?,
    };
    if let (Some(inset), false, false) = (&panel.inset, panel.log_x, panel.log_y) {
        draw_inset(&plot, plot_px, (xr, yr), panel, inset, &pts)?;
    }
    Ok(())
}

/// Draws the inset in the corner of the plotting area (pixel ranges `px`, data ranges
/// `data`) that holds the fewest points.
fn draw_inset<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    px: (Range<i32>, Range<i32>),
    data: (Range<f64>, Range<f64>),
    panel: &Panel,
    inset: &Inset,
    pts: &[Vec<(f64, f64)>],
) -> Result<(), FigureError> {
    let (xs, ys) = (&data.0, &data.1);
    // Each corner's inset rectangle as a fraction of the data window; the corner whose
    // rectangle covers the fewest points gets the inset (ties: top right first).
    const SIZE: f64 = 0.44;
    let fraction = |x: f64, y: f64| {
        (
            (x - xs.start) / (xs.end - xs.start),
            (y - ys.start) / (ys.end - ys.start),
        )
    };
    let covered = |corner: usize| {
        let right = corner % 2 == 1;
        let upper = corner >= 2;
        pts.iter()
            .flatten()
            .filter(|&&(x, y)| {
                let (fx, fy) = fraction(x, y);
                (if right { fx >= 1.0 - SIZE } else { fx <= SIZE })
                    && (if upper { fy >= 1.0 - SIZE } else { fy <= SIZE })
            })
            .count()
    };
    let corner = [3, 2, 1, 0]
        .into_iter()
        .min_by_key(|&c| covered(c))
        .unwrap_or(3);
    let (w, h) = (px.0.end - px.0.start, px.1.end - px.1.start);
    let (iw, ih) = ((w as f64 * SIZE) as i32, (h as f64 * SIZE) as i32);
    let base = plot.get_base_pixel();
    let left = if corner % 2 == 1 {
        px.0.end - iw - 4
    } else {
        px.0.start + 4
    } - base.0;
    let top = if corner >= 2 {
        px.1.start + 4
    } else {
        px.1.end - ih - 4
    } - base.1;
    let area = plot.clone().shrink((left, top), (iw, ih));
    area.fill(&WHITE).map_err(draw_err)?;
    area.draw(&Rectangle::new(
        [(0, 0), (iw - 1, ih - 1)],
        BLACK.stroke_width(1),
    ))
    .map_err(draw_err)?;
    let inside = |&(x, y): &(f64, f64)| inset.x.contains(&x) && inset.y.contains(&y);
    let clipped: Vec<Vec<(f64, f64)>> = pts
        .iter()
        .map(|c| c.iter().copied().filter(inside).collect())
        .collect();
    let zoom = Panel {
        title: String::new(),
        x_label: String::new(),
        y_label: String::new(),
        curves: panel.curves.clone(),
        markers: panel
            .markers
            .iter()
            .filter(|m| inside(&m.at))
            .cloned()
            .collect(),
        ..Panel::default()
    };
    let mut b = ChartBuilder::on(&area);
    b.margin(6).x_label_area_size(22).y_label_area_size(56);
    let frame = Frame {
        outline: None,
        ticks: (4, 5),
        snap: snap(&inset.x, false, &inset.y, false),
        labels: (String::new(), String::new()),
    };
    finish(
        &mut b,
        inset.x.clone(),
        inset.y.clone(),
        &zoom,
        &clipped,
        &frame,
    )?;
    Ok(())
}

/// How [`finish`] frames a plot.
struct Frame {
    /// Data window of the main plot: the panel's inset window is outlined, clipped to it.
    outline: Option<(Range<f64>, Range<f64>)>,
    /// Largest number of tick labels (x, y).
    ticks: (usize, usize),
    /// Tick values below these magnitudes print as 0 (x, y): on a linear axis a tick at
    /// zero comes out of the tick arithmetic as ±1e-16 times the span.
    snap: (f64, f64),
    /// Axis labels (x, y).
    labels: (String, String),
}

/// [`Panel::same_unit`]: the ranges and labels for a plotting area of `px` pixels.
fn same_unit_ranges(
    xr: Range<f64>,
    yr: Range<f64>,
    px: (f64, f64),
    (x_label, y_label): (String, String),
) -> (Range<f64>, Range<f64>, (String, String)) {
    let (sx, sy) = ((xr.end - xr.start) / px.0, (yr.end - yr.start) / px.1);
    let widen = |r: &Range<f64>, units_per_px: f64, n: f64| {
        let (mid, half) = (0.5 * (r.start + r.end), 0.5 * units_per_px * n);
        mid - half..mid + half
    };
    // Pixels the narrow axis's data would cover at the other axis's scale.
    if (xr.end - xr.start) / sy < INVISIBLE_PX {
        let x = widen(&xr, sy, px.0);
        let note = format!("{x_label}, same scale as y (spread below {INVISIBLE_PX} px)");
        return (x, yr, (note, y_label));
    }
    if (yr.end - yr.start) / sx < INVISIBLE_PX {
        let y = widen(&yr, sx, px.1);
        let note = format!("{y_label}, same scale as x (spread below {INVISIBLE_PX} px)");
        return (xr, y, (x_label, note));
    }
    let ratio = sx / sy;
    if ratio > STRETCH_NOTE {
        let note = format!("{y_label}, stretched {} against x", factor(ratio));
        (xr, yr, (x_label, note))
    } else if 1.0 / ratio > STRETCH_NOTE {
        let note = format!("{x_label}, stretched {} against y", factor(1.0 / ratio));
        (xr, yr, (note, y_label))
    } else {
        (xr, yr, (x_label, y_label))
    }
}

/// "12×" or "3.4×" or "2e+03×" for a scale ratio.
fn factor(r: f64) -> String {
    if r >= 1e4 {
        format!("{r:.0e}×")
    } else if r >= 10.0 {
        format!("{r:.0}×")
    } else {
        format!("{r:.1}×")
    }
}

/// [`Frame::snap`] of linear axes (1e-9 of the span), 0 for log axes.
fn snap(x: &Range<f64>, log_x: bool, y: &Range<f64>, log_y: bool) -> (f64, f64) {
    let one = |r: &Range<f64>, log: bool| {
        if log {
            0.0
        } else {
            1e-9 * (r.end - r.start).abs()
        }
    };
    (one(x, log_x), one(y, log_y))
}

/// A tick label on an axis whose [`Frame::snap`] is `snap` (1e-9 of the span on a linear axis,
/// 0 on a log axis): values below `snap` print as 0, and on a narrow axis far from zero (span
/// under 1e-3 of the value, e.g. x = −0.48720 … −0.48721 m) the label gets the decimals the
/// span needs, which [`tick`]'s four would print as one repeated value.
fn linear_tick(v: f64, snap: f64) -> String {
    if snap == 0.0 {
        return tick(v);
    }
    if v.abs() < snap {
        return "0".into();
    }
    let span = snap * 1e9;
    if span < 1e-3 * v.abs() {
        let decimals = (-(span / 10.0).log10()).ceil().clamp(0.0, 15.0) as usize;
        return format!("{v:.decimals$}");
    }
    if v.abs() < 1e-3 {
        // Linear ticks such as 2.5e-5 and 2e-5 need the second digit [`tick`] drops.
        let t = format!("{v:.1e}");
        return t.replace(".0e", "e");
    }
    tick(v)
}

/// Short tick labels: plain decimals in [1e-3, 1e4), otherwise one-digit scientific
/// (log-axis ticks such as 9.999999999e-5 read as 1e-4).
fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e4).contains(&a) {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.to_string()
        }
    } else {
        format!("{v:.0e}")
    }
}

/// Draws axes, curves and markers, and the outline of the panel's inset window when
/// `frame.outline` is set. Returns the pixel ranges of the plotting area (absolute).
fn finish<DB, X, Y>(
    b: &mut ChartBuilder<'_, '_, DB>,
    xr: X,
    yr: Y,
    panel: &Panel,
    pts: &[Vec<(f64, f64)>],
    frame: &Frame,
) -> Result<(Range<i32>, Range<i32>), FigureError>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = b.build_cartesian_2d(xr, yr).map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(frame.labels.0.as_str())
        .y_desc(frame.labels.1.as_str())
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .x_labels(frame.ticks.0)
        .y_labels(frame.ticks.1)
        .x_label_formatter(&|v| linear_tick(*v, frame.snap.0))
        .y_label_formatter(&|v| linear_tick(*v, frame.snap.1))
        .draw()
        .map_err(draw_err)?;
    for (i, (curve, p)) in panel.curves.iter().zip(pts).enumerate() {
        let colour = curve.colour_at(i);
        let style = colour.stroke_width(2);
        match curve.stroke {
            Stroke::Dashed => chart
                .draw_series(DashedLineSeries::new(p.iter().copied(), 8, 5, style))
                .map(|_| ()),
            Stroke::Solid => chart
                .draw_series(LineSeries::new(p.iter().copied(), style))
                .map(|_| ()),
            Stroke::Dots => chart
                .draw_series(
                    p.iter()
                        .map(|&xy| Circle::new(xy, 1, colour.mix(0.6).filled())),
                )
                .map(|_| ()),
        }
        .map_err(draw_err)?;
    }
    for m in &panel.markers {
        if drawable(panel, m.at) {
            let at = chart.backend_coord(&m.at);
            let area = chart.plotting_area().strip_coord_spec();
            let base = area.get_base_pixel();
            marker_element(&area, m.shape, (at.0 - base.0, at.1 - base.1))?;
        }
    }
    if let (Some((xs, ys)), Some(inset)) = (&frame.outline, &panel.inset) {
        let clip = |v: f64, r: &Range<f64>| v.clamp(r.start, r.end);
        let a = chart.backend_coord(&(clip(inset.x.start, xs), clip(inset.y.start, ys)));
        let b = chart.backend_coord(&(clip(inset.x.end, xs), clip(inset.y.end, ys)));
        // At least MIN_OUTLINE_PX each way, centred on the window.
        let grow = |lo: i32, hi: i32| {
            let (lo, hi) = (lo.min(hi), lo.max(hi));
            let short = (MIN_OUTLINE_PX - (hi - lo)).max(0);
            (lo - short / 2, hi + short - short / 2)
        };
        let (x0, x1) = grow(a.0, b.0);
        let (y0, y1) = grow(a.1, b.1);
        let area = chart.plotting_area().strip_coord_spec();
        let base = area.get_base_pixel();
        area.draw(&Rectangle::new(
            [(x0 - base.0, y0 - base.1), (x1 - base.0, y1 - base.1)],
            BLACK.stroke_width(1),
        ))
        .map_err(draw_err)?;
    }
    if !panel.note.is_empty() {
        let area = chart.plotting_area().strip_coord_spec();
        for (k, line) in panel.note.iter().enumerate() {
            area.draw(&Text::new(
                line.clone(),
                (10, 14 + 18 * k as i32),
                (FAMILY, 14).into_font(),
            ))
            .map_err(draw_err)?;
        }
    }
    Ok(chart.plotting_area().get_pixel_range())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panels() -> Vec<Panel> {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        vec![
            Panel {
                title: "tracking error".into(),
                x_label: "t [s]".into(),
                y_label: "‖e‖ [m]".into(),
                log_y: true,
                curves: vec![
                    Curve {
                        label: "aux16".into(),
                        // One zero and one NaN point: skipped on the log axis.
                        xy: t
                            .iter()
                            .map(|&x| (x, if x == 0.0 { 0.0 } else { (-x).exp() }))
                            .chain([(5.0, f64::NAN)])
                            .collect(),
                        stroke: Stroke::Solid,
                        colour: None,
                    },
                    Curve {
                        label: "aux02".into(),
                        xy: t.iter().map(|&x| (x, 0.5 * (-0.5 * x).exp())).collect(),
                        stroke: Stroke::Dashed,
                        colour: None,
                    },
                ],
                ..Panel::default()
            },
            Panel {
                title: "θ1".into(),
                x_label: "t [s]".into(),
                y_label: "θ1".into(),
                log_y: false,
                curves: vec![Curve {
                    label: "θ1".into(),
                    xy: t.iter().map(|&x| (x, x.sin())).collect(),
                    stroke: Stroke::Solid,
                    colour: None,
                }],
                ..Panel::default()
            },
        ]
    }

    fn tmp_stem(name: &str) -> PathBuf {
        // One directory per test: the tests run in parallel and each removes its own.
        let dir = std::env::temp_dir().join(format!("ur5-figures-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn two_panels_to_png_and_svg() {
        let stem = tmp_stem("cmp.v1");
        let paths = write_figure(&stem, &panels()).unwrap();
        assert_eq!(paths[0].file_name().unwrap(), "cmp.v1.png");
        assert_eq!(paths[1].file_name().unwrap(), "cmp.v1.svg");
        let png = std::fs::read(&paths[0]).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(
            u32::from_be_bytes(png[16..20].try_into().unwrap()),
            2 * PANEL.0
        );
        let svg = std::fs::read_to_string(&paths[1]).unwrap();
        assert!(svg.starts_with("<svg"));
        for text in ["tracking error", "aux16", "aux02", "‖e‖ [m]", "θ1"] {
            assert!(svg.contains(text), "{text}");
        }
        // Deterministic: a second write gives the same bytes.
        let again = write_figure(&stem, &panels()).unwrap();
        assert_eq!(std::fs::read(&again[0]).unwrap(), png);
        assert_eq!(std::fs::read_to_string(&again[1]).unwrap(), svg);
        std::fs::remove_dir_all(stem.parent().unwrap()).unwrap();
    }

    #[test]
    fn empty_inputs() {
        assert!(matches!(
            write_figure(Path::new("unused"), &[]),
            Err(FigureError::NoPanels)
        ));
        // A log panel whose points are all unusable still draws (default range).
        let p = Panel {
            title: "empty".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            log_y: true,
            curves: vec![Curve {
                label: String::new(),
                xy: vec![(0.0, -1.0), (1.0, 0.0), (f64::INFINITY, 1.0)],
                stroke: Stroke::Solid,
                colour: None,
            }],
            ..Panel::default()
        };
        let stem = tmp_stem("empty");
        assert_eq!(write_figure(&stem, &[p]).unwrap().len(), 2);
        std::fs::remove_dir_all(stem.parent().unwrap()).unwrap();
        assert!(write_figure(Path::new("/no/such/dir/fig"), &panels()).is_err());
    }

    #[test]
    fn grid_with_markers_inset_and_scatter() {
        // Two rows of two: a path with start/end markers and an end-point inset, and a
        // log–log scatter; the legend strip names the markers.
        let path: Vec<(f64, f64)> = (0..=100)
            .map(|i| {
                let s = i as f64 / 100.0;
                (s, s * s)
            })
            .collect();
        let xy = Panel {
            title: "path".into(),
            curves: vec![Curve {
                label: "aux16 (N 2, Np 2)".into(),
                xy: path,
                stroke: Stroke::Solid,
                colour: None,
            }],
            markers: vec![
                Marker {
                    label: "start".into(),
                    at: (0.0, 0.0),
                    shape: Shape::Circle,
                },
                Marker {
                    label: "end".into(),
                    at: (1.0, 1.0),
                    shape: Shape::Square,
                },
            ],
            inset: Some(Inset {
                x: 0.9..1.01,
                y: 0.8..1.02,
            }),
            ..Panel::default()
        };
        let scatter = Panel {
            title: "scatter".into(),
            log_x: true,
            log_y: true,
            curves: vec![Curve {
                label: "samples".into(),
                // The zero point is skipped on the log axes.
                xy: vec![(0.0, 1.0), (1e-3, 1e2), (1.0, 1.0), (1e3, 1e-2)],
                stroke: Stroke::Dots,
                colour: None,
            }],
            ..Panel::default()
        };
        let panels = [xy.clone(), scatter.clone(), xy, scatter];
        let stem = tmp_stem("grid");
        let paths = write_figure_grid(&stem, &panels, 2).unwrap();
        let png = std::fs::read(&paths[0]).unwrap();
        let dim = |at: usize| u32::from_be_bytes(png[at..at + 4].try_into().unwrap());
        assert_eq!((dim(16), dim(20)), (2 * PANEL.0, 2 * PANEL.1));
        let svg = std::fs::read_to_string(&paths[1]).unwrap();
        for text in ["start", "end", "samples", "aux16 (N 2, Np 2)"] {
            assert!(svg.contains(text), "{text}");
        }
        std::fs::remove_dir_all(stem.parent().unwrap()).unwrap();
    }

    #[test]
    fn legend_wraps_inside_the_panel() {
        let keys: Vec<(&str, Key)> = (0..6)
            .map(|i| {
                (
                    "aux16n (N 3, Np 5)",
                    Key::Curve(Curve::default().colour_at(i), Stroke::Solid),
                )
            })
            .collect();
        let at = legend_layout(&keys, 600);
        assert!(at.iter().all(|&(x, _)| x + entry_width(keys[0].0) <= 600));
        assert!(
            at.last().unwrap().1 > 0,
            "six long entries need a second row"
        );
    }

    #[test]
    fn narrow_linear_axes_get_the_decimals_they_need() {
        // Span 1e-5 m at x = −0.4872 m: two ticks 2e-6 apart must print differently.
        let snap = 1e-9 * 1e-5;
        assert_ne!(linear_tick(-0.487200, snap), linear_tick(-0.487202, snap));
        assert_eq!(linear_tick(-0.487202, snap), "-0.487202");
        // An ordinary axis keeps the short labels, a tick at ±1e-16 of the span prints 0.
        assert_eq!(linear_tick(0.25, 1e-9), "0.25");
        assert_eq!(linear_tick(-1e-16, 1e-9), "0");
        assert_eq!(linear_tick(1e-5, 0.0), "1e-5");
        assert_eq!(linear_tick(2.5e-5, 4e-14), "2.5e-5");
        assert_eq!(linear_tick(2e-5, 4e-14), "2e-5");
    }

    #[test]
    fn same_unit_axes_widen_an_invisible_spread_or_state_the_stretch() {
        let labels = || ("x [mm]".to_string(), "y [mm]".to_string());
        // x spreads 3e-5 mm against 310 mm of y on 500 × 300 px: widened to y's scale.
        let (x, y, (xl, yl)) = same_unit_ranges(0.0..3e-5, 0.0..310.0, (500.0, 300.0), labels());
        assert_eq!(y, 0.0..310.0);
        let per_px = (x.end - x.start) / 500.0;
        assert!((per_px - 310.0 / 300.0).abs() < 1e-12, "{x:?}");
        assert!((0.5 * (x.start + x.end) - 1.5e-5).abs() < 1e-9);
        assert!(xl.contains("same scale as y") && yl == "y [mm]", "{xl}");
        // 6 mm against 310 mm: visible (about 6 px), kept, and the stretch is stated.
        let (x, _, (xl, _)) = same_unit_ranges(0.0..6.0, 0.0..310.0, (500.0, 300.0), labels());
        assert_eq!(x, 0.0..6.0);
        // 1.033 mm/px on y against 0.012 mm/px on x.
        assert!(xl.contains("stretched 86× against y"), "{xl}");
        // Equal scales: nothing said.
        let (_, _, l) = same_unit_ranges(0.0..5.0, 0.0..3.0, (500.0, 300.0), labels());
        assert_eq!(l, labels());
        // The other way round: y invisible.
        let (_, y, (_, yl)) =
            same_unit_ranges(0.0..310.0, 1.0..1.0 + 1e-6, (500.0, 300.0), labels());
        assert!(
            ((y.end - y.start) / 300.0 - 310.0 / 500.0).abs() < 1e-12
                && yl.contains("same scale as x")
        );
    }

    #[test]
    fn curves_take_their_own_colour_or_the_palette() {
        let c = Curve {
            colour: Some((1, 2, 3)),
            ..Curve::default()
        };
        assert_eq!(c.colour_at(5), RGBColor(1, 2, 3));
        let d = Curve::default();
        let (r, g, b) = palette::CATEGORICAL[2];
        assert_eq!(d.colour_at(12), RGBColor(r, g, b));
    }

    #[test]
    fn ranges() {
        assert_eq!(range([1.0, 3.0].into_iter(), false), 0.92..3.08);
        assert_eq!(range([2.0].into_iter(), true), 1.0..4.0);
        assert_eq!(range(std::iter::empty(), true), 1.0..10.0);
    }
}
