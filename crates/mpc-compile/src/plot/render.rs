//! Drawing a [`Scene`] with plotters into PNG or SVG bytes (in memory, so that the caller can
//! write the file atomically).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::font::{ensure_registered, FAMILY};
use super::{Format, PlotError, Scene};

/// Image size without colour bar, in pixels.
const SIZE: (u32, u32) = (820, 720);
/// Size of one panel of [`render_grid`] without colour bar.
const GRID_PANEL: (u32, u32) = (640, 580);
/// Height of [`render_grid`]'s heading.
const HEADING: u32 = 44;
/// Extra width of the colour bar.
const BAR_WIDTH: u32 = 150;

fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

fn rgb(c: (u8, u8, u8)) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

fn bar(scene: &Scene) -> u32 {
    if scene.colour_bar.is_some() {
        BAR_WIDTH
    } else {
        0
    }
}

/// Draws `scene` in `format`; the bytes are the whole file.
pub fn render(scene: &Scene, format: Format) -> Result<Vec<u8>, PlotError> {
    let size = (SIZE.0 + bar(scene), SIZE.1);
    render_with(size, format, &Job::One(scene))
}

/// What [`render_with`] paints.
enum Job<'a> {
    One(&'a Scene),
    Grid {
        scenes: &'a [Scene],
        heading: &'a str,
        grid: (usize, usize),
    },
}

fn paint<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    job: &Job<'_>,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(draw_err)?;
    match job {
        Job::One(scene) => draw(root, scene, 18),
        Job::Grid {
            scenes,
            heading,
            grid,
        } => {
            let (top, body) = root.split_vertically(HEADING);
            let style =
                TextStyle::from((FAMILY, 20).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
            let at = ((top.dim_in_pixel().0 / 2) as i32, (HEADING / 2) as i32);
            top.draw_text(heading, &style, at).map_err(draw_err)?;
            for (area, scene) in body.split_evenly(*grid).iter().zip(scenes.iter()) {
                draw(area, scene, 15)?;
            }
            Ok(())
        }
    }
}

/// Draws `scenes` (one per scheduling piece) as a grid of panels, `columns` to a row, under
/// the one-line `heading`; the bytes are the whole file.
pub fn render_grid(
    scenes: &[Scene],
    heading: &str,
    columns: usize,
    format: Format,
) -> Result<Vec<u8>, PlotError> {
    let columns = columns.clamp(1, scenes.len().max(1));
    let rows = scenes.len().div_ceil(columns).max(1);
    let cell = (
        GRID_PANEL.0 + scenes.iter().map(bar).max().unwrap_or(0),
        GRID_PANEL.1,
    );
    let size = (cell.0 * columns as u32, HEADING + cell.1 * rows as u32);
    let job = Job::Grid {
        scenes,
        heading,
        grid: (rows, columns),
    };
    render_with(size, format, &job)
}

fn render_with(size: (u32, u32), format: Format, job: &Job<'_>) -> Result<Vec<u8>, PlotError> {
    if !ensure_registered() {
        return Err(PlotError::Draw("the built-in font was rejected".into()));
    }
    match format {
        Format::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                paint(&root, job)?;
                root.present().map_err(draw_err)?;
            }
            Ok(text.into_bytes())
        }
        Format::Png => {
            let mut pixels = vec![0u8; size.0 as usize * size.1 as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
                paint(&root, job)?;
                root.present().map_err(draw_err)?;
            }
            encode_png(&pixels, size)
        }
    }
}

fn encode_png(rgb8: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, PlotError> {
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

/// Draws `scene` on `root` (white already), its colour bar in the rightmost
/// [`BAR_WIDTH`] pixels when it has one, the title at `title_px`.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    scene: &Scene,
    title_px: u32,
) -> Result<(), PlotError> {
    let (main, bar) = if scene.colour_bar.is_some() {
        let (a, b) = root.split_horizontally(root.dim_in_pixel().0.saturating_sub(BAR_WIDTH));
        (a, Some(b))
    } else {
        (root.clone(), None)
    };
    let v = &scene.view;
    let mut chart = ChartBuilder::on(&main)
        .caption(&scene.title, (FAMILY, title_px))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(if scene.y_label.is_some() { 70 } else { 12 })
        .build_cartesian_2d(v.x0..v.x1, v.y0..v.y1)
        .map_err(draw_err)?;
    {
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh()
            .x_desc(scene.x_label.as_str())
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 16));
        match &scene.y_label {
            Some(y) => {
                mesh.y_desc(y.as_str());
            }
            None => {
                mesh.y_labels(0);
            }
        }
        mesh.draw().map_err(draw_err)?;
    }
    chart
        .draw_series(
            scene
                .cells
                .iter()
                .map(|(b, c)| Rectangle::new([(b.x0, b.y0), (b.x1, b.y1)], rgb(*c).filled())),
        )
        .map_err(draw_err)?;
    let as_tuples = |p: &[[f64; 2]]| p.iter().map(|q| (q[0], q[1])).collect::<Vec<_>>();
    if let Some(fills) = &scene.fills {
        chart
            .draw_series(
                scene
                    .polygons
                    .iter()
                    .zip(fills)
                    .map(|(p, c)| Polygon::new(as_tuples(&p.vertices), rgb(*c).filled())),
            )
            .map_err(draw_err)?;
    }
    chart
        .draw_series(scene.polygons.iter().map(|p| {
            let mut ring = as_tuples(&p.vertices);
            ring.push(ring[0]);
            PathElement::new(ring, BLACK.stroke_width(1))
        }))
        .map_err(draw_err)?;
    if !scene.trajectory.is_empty() {
        let pts = as_tuples(&scene.trajectory);
        let red = RGBColor(200, 0, 0);
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), red.stroke_width(2)))
            .map_err(draw_err)?;
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, red.filled())))
            .map_err(draw_err)?;
        // The start, so that the direction of the run can be read.
        chart
            .draw_series(std::iter::once(Circle::new(pts[0], 7, red.stroke_width(2))))
            .map_err(draw_err)?;
    }
    if let (Some(area), Some((label, lo, hi))) = (bar, &scene.colour_bar) {
        draw_colour_bar(&area, label, *lo, *hi)?;
    }
    Ok(())
}

fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    label: &str,
    lo: f64,
    hi: f64,
) -> Result<(), PlotError> {
    let (y0, y1) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, hi + 0.5)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(label, (FAMILY, 16))
        .margin_top(40)
        .margin_bottom(62)
        .margin_right(14)
        .right_y_label_area_size(80)
        .build_cartesian_2d(0.0..1.0, y0..y1)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style((FAMILY, 13))
        .draw()
        .map_err(draw_err)?;
    const STEPS: usize = 128;
    chart
        .draw_series((0..STEPS).map(|i| {
            let (a, b) = (i as f64 / STEPS as f64, (i + 1) as f64 / STEPS as f64);
            let c = super::colour::map_colour((a + b) / 2.0);
            Rectangle::new(
                [(0.0, y0 + a * (y1 - y0)), (1.0, y0 + b * (y1 - y0))],
                rgb(c).filled(),
            )
        }))
        .map_err(draw_err)?;
    Ok(())
}
