//! Line figures for the UR5 comparison: panels side by side, each with its own legend,
//! written as `<stem>.png` and `<stem>.svg`.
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

/// One line of a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// Legend entry (an empty label leaves the curve out of the legend).
    pub label: String,
    /// Points in drawing order; non-finite points, and on a log axis non-positive y, are
    /// skipped (the line joins the remaining points).
    pub xy: Vec<(f64, f64)>,
    /// Dashed instead of solid.
    pub dashed: bool,
}

/// One plot of a figure.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Caption above the plot.
    pub title: String,
    /// Horizontal axis label.
    pub x_label: String,
    /// Vertical axis label.
    pub y_label: String,
    /// Logarithmic vertical axis.
    pub log_y: bool,
    /// Lines; colour `i` of a fixed palette goes to curve `i`.
    pub curves: Vec<Curve>,
}

/// Why a figure could not be written.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// `panels` was empty.
    #[error("a figure needs at least one panel")]
    NoPanels,
    /// plotters, the font or the PNG encoder failed.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// Writing a file failed.
    #[error("writing {path}: {source}")]
    Io {
        /// Target file.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
}

/// Pixel size of one panel.
const PANEL: (u32, u32) = (640, 480);
const FAMILY: &str = "sans-serif";
/// Colour of curve `i` (cyclic), the usual ten-colour categorical palette.
const PALETTE: [(u8, u8, u8); 10] = [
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

/// Colour of curve `i`.
pub fn curve_colour(i: usize) -> RGBColor {
    let (r, g, b) = PALETTE[i % PALETTE.len()];
    RGBColor(r, g, b)
}

/// Writes `<stem>.png` and `<stem>.svg`: the panels side by side, shared legend per panel.
/// Returns the two paths (PNG first).
pub fn write_figure(stem: &Path, panels: &[Panel]) -> Result<Vec<PathBuf>, FigureError> {
    if panels.is_empty() {
        return Err(FigureError::NoPanels);
    }
    if !font_registered() {
        return Err(FigureError::Draw("the built-in font was rejected".into()));
    }
    let size = (PANEL.0 * panels.len() as u32, PANEL.1);
    let with_ext = |ext: &str| {
        let mut s = stem.as_os_str().to_owned();
        s.push(ext);
        PathBuf::from(s)
    };

    let mut pixels = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        draw_all(&root, panels)?;
        root.present().map_err(draw_err)?;
    }
    let png = encode_png(&pixels, size)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_all(&root, panels)?;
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
    crate::cli::output::write_atomically(path, bytes).map_err(|source| FigureError::Io {
        path: path.display().to_string(),
        source,
    })
}

fn draw_all<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
) -> Result<(), FigureError> {
    root.fill(&WHITE).map_err(draw_err)?;
    for (area, panel) in root.split_evenly((1, panels.len())).iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    Ok(())
}

/// The drawable points of each curve.
fn clean(panel: &Panel) -> Vec<Vec<(f64, f64)>> {
    panel
        .curves
        .iter()
        .map(|c| {
            c.xy.iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite() && (!panel.log_y || *y > 0.0))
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

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), FigureError> {
    let pts = clean(panel);
    let xr = range(pts.iter().flatten().map(|p| p.0), false);
    let xr = if pts.iter().all(Vec::is_empty) {
        0.0..1.0
    } else {
        xr
    };
    let yr = range(pts.iter().flatten().map(|p| p.1), panel.log_y);
    let mut b = ChartBuilder::on(area);
    b.caption(&panel.title, (FAMILY, 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(72);
    if panel.log_y {
        finish(&mut b, xr, yr.log_scale(), panel, &pts)
    } else {
        finish(&mut b, xr, yr, panel, &pts)
    }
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

fn finish<DB, Y>(
    b: &mut ChartBuilder<'_, '_, DB>,
    xr: Range<f64>,
    yr: Y,
    panel: &Panel,
    pts: &[Vec<(f64, f64)>],
) -> Result<(), FigureError>
where
    DB: DrawingBackend,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = b.build_cartesian_2d(xr, yr).map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .draw()
        .map_err(draw_err)?;
    let mut labelled = false;
    for (i, (curve, p)) in panel.curves.iter().zip(pts).enumerate() {
        let style = curve_colour(i).stroke_width(2);
        let anno = if curve.dashed {
            chart.draw_series(DashedLineSeries::new(p.iter().copied(), 8, 5, style))
        } else {
            chart.draw_series(LineSeries::new(p.iter().copied(), style))
        }
        .map_err(draw_err)?;
        if !curve.label.is_empty() {
            labelled = true;
            let dashed = curve.dashed;
            anno.label(curve.label.as_str()).legend(move |(x, y)| {
                // One element type for both kinds: two strokes, joined when solid.
                let gap = if dashed { 5 } else { 0 };
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (8, 0)], style)
                    + PathElement::new(vec![(8 + gap, 0), (20, 0)], style)
            });
        }
    }
    if labelled {
        chart
            .configure_series_labels()
            .label_font((FAMILY, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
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
                        dashed: false,
                    },
                    Curve {
                        label: "aux02".into(),
                        xy: t.iter().map(|&x| (x, 0.5 * (-0.5 * x).exp())).collect(),
                        dashed: true,
                    },
                ],
            },
            Panel {
                title: "θ1".into(),
                x_label: "t [s]".into(),
                y_label: "θ1".into(),
                log_y: false,
                curves: vec![Curve {
                    label: "θ1".into(),
                    xy: t.iter().map(|&x| (x, x.sin())).collect(),
                    dashed: false,
                }],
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
                dashed: false,
            }],
        };
        let stem = tmp_stem("empty");
        assert_eq!(write_figure(&stem, &[p]).unwrap().len(), 2);
        std::fs::remove_dir_all(stem.parent().unwrap()).unwrap();
        assert!(write_figure(Path::new("/no/such/dir/fig"), &panels()).is_err());
    }

    #[test]
    fn ranges() {
        assert_eq!(range([1.0, 3.0].into_iter(), false), 0.92..3.08);
        assert_eq!(range([2.0].into_iter(), true), 1.0..4.0);
        assert_eq!(range(std::iter::empty(), true), 1.0..10.0);
    }
}
