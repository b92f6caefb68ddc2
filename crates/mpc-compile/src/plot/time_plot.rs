//! Time plot of one simulated run (`mpc-compile simulate --plot`): stacked panels of the
//! states, the inputs (held over each step, with the bounds of a box input set dashed), θ and,
//! when there is one, the disturbance, against the step k. Steps that did not go well are
//! shaded in every panel: a fallback step orange, a step whose state violates Z red, and the
//! step at which the run left the table is a black vertical line.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::font::{ensure_registered, FAMILY};
use super::{Format, PlotError};
use crate::simulation::{Simulation, StepStatus};
use crate::spec::Problem;

/// Width of the image and height of one panel, in pixels.
const WIDTH: u32 = 1200;
const PANEL_HEIGHT: u32 = 300;
/// Height of the title above the panels.
const TITLE_HEIGHT: u32 = 56;

/// Series colours (the Tableau 10 palette): series i of every panel has colour i, so z1, u1,
/// θ1 and v1 share one colour.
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

/// Shading of a fallback step and of a step whose state violates Z.
const FALLBACK_SHADE: (u8, u8, u8) = (255, 200, 120);
const INFEASIBLE_SHADE: (u8, u8, u8) = (250, 150, 150);

/// One curve of a panel: its label and a value per step (`None` where it has none).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// `values[k]` at step k.
    pub values: Vec<Option<f64>>,
    /// Dashed horizontal lines in the series' colour (its bounds).
    pub bounds: Vec<f64>,
}

/// One panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Vertical axis label.
    pub name: String,
    /// Curves.
    pub series: Vec<Series>,
    /// Draw each value held over [k, k+1) (inputs, θ, disturbance: applied during the step)
    /// instead of joining the points (states).
    pub held: bool,
}

/// Everything the time plot draws.
#[derive(Clone, Debug, PartialEq)]
pub struct TimePlot {
    /// First title line.
    pub title: String,
    /// Second title line (counts and what the shading means).
    pub subtitle: String,
    /// Panels, top to bottom.
    pub panels: Vec<Panel>,
    /// Last step index on the axis (the final state's k).
    pub last: usize,
    /// Per step: its status (for the shading).
    pub status: Vec<StepStatus>,
}

fn box_bounds(problem: &Problem) -> Option<Vec<(f64, f64)>> {
    let set = &problem.input_set;
    let nu = problem.nu;
    let mut lower = vec![f64::NEG_INFINITY; nu];
    let mut upper = vec![f64::INFINITY; nu];
    for (row, &b) in set.a.iter().zip(&set.b) {
        let nonzero: Vec<usize> = (0..nu).filter(|&i| row[i] != 0.0).collect();
        match nonzero.as_slice() {
            [i] if row[*i] > 0.0 => upper[*i] = upper[*i].min(b / row[*i]),
            [i] => lower[*i] = lower[*i].max(b / row[*i]),
            _ => return None,
        }
    }
    Some(lower.into_iter().zip(upper).collect())
}

/// The plot of `run` of the table named `name` on `problem`'s plant.
pub fn time_plot(problem: &Problem, run: &Simulation, name: &str) -> TimePlot {
    let column = |f: &dyn Fn(&crate::simulation::Step) -> Option<f64>| -> Vec<Option<f64>> {
        run.steps.iter().map(f).collect()
    };
    let bounds = box_bounds(problem);
    let states = (0..problem.nz)
        .map(|i| Series {
            label: format!("z{}", i + 1),
            values: column(&|s| Some(s.z[i])),
            bounds: Vec::new(),
        })
        .collect();
    let inputs = (0..problem.nu)
        .map(|i| Series {
            label: format!("u{}", i + 1),
            values: column(&|s| s.u.as_ref().map(|u| u[i])),
            bounds: bounds
                .as_ref()
                .map_or_else(Vec::new, |b| vec![b[i].0, b[i].1]),
        })
        .collect();
    let thetas = (0..problem.ntheta)
        .map(|i| Series {
            label: format!("θ{}", i + 1),
            values: column(&|s| s.theta.as_ref().map(|t| t[i])),
            bounds: Vec::new(),
        })
        .collect();
    let mut panels = vec![
        Panel {
            name: "state z".into(),
            series: states,
            held: false,
        },
        Panel {
            name: if bounds.is_some() {
                "input u (bounds dashed)".into()
            } else {
                "input u".into()
            },
            series: inputs,
            held: true,
        },
        Panel {
            name: "scheduling θ".into(),
            series: thetas,
            held: true,
        },
    ];
    if problem.nv > 0 {
        panels.push(Panel {
            name: "disturbance v".into(),
            series: (0..problem.nv)
                .map(|i| Series {
                    label: format!("v{}", i + 1),
                    values: column(&|s| s.v.as_ref().map(|v| v[i])),
                    bounds: Vec::new(),
                })
                .collect(),
            held: true,
        });
    }
    let applied = run.steps.iter().filter(|s| s.u.is_some()).count();
    let mut parts = vec![format!("{} inside", run.inside)];
    if run.fallback > 0 {
        parts.push(format!("{} fallback (orange)", run.fallback));
    }
    if run.fallback_used > run.fallback {
        parts.push(format!("{} used the fallback", run.fallback_used));
    }
    if run.infeasible > 0 {
        parts.push(format!("{} outside Z (red)", run.infeasible));
    }
    if run.outside > 0 {
        parts.push("left the table (black line)".into());
    }
    TimePlot {
        title: format!(
            "{name} on {}: {applied} steps from z0 = ({}), total stage cost {:.4}",
            problem.name,
            run.steps
                .first()
                .map(|s| s
                    .z
                    .iter()
                    .map(|v| format!("{v}"))
                    .collect::<Vec<_>>()
                    .join(", "))
                .unwrap_or_default(),
            run.total_cost
        ),
        subtitle: format!("steps: {}", parts.join(", ")),
        panels,
        last: run.steps.last().map_or(0, |s| s.k),
        status: run.steps.iter().map(|s| s.status).collect(),
    }
}

fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

fn rgb(c: (u8, u8, u8)) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

/// Draws `plot` as PNG or SVG bytes (the whole file).
pub fn render_time_plot(plot: &TimePlot, format: Format) -> Result<Vec<u8>, PlotError> {
    if !ensure_registered() {
        return Err(PlotError::Draw("the built-in font was rejected".into()));
    }
    let size = (
        WIDTH,
        TITLE_HEIGHT + PANEL_HEIGHT * plot.panels.len().max(1) as u32,
    );
    match format {
        Format::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                draw(&root, plot)?;
                root.present().map_err(draw_err)?;
            }
            Ok(text.into_bytes())
        }
        Format::Png => {
            let mut pixels = vec![0u8; size.0 as usize * size.1 as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
                draw(&root, plot)?;
                root.present().map_err(draw_err)?;
            }
            let mut out = Vec::new();
            let mut enc = png::Encoder::new(&mut out, size.0, size.1);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::Best);
            let mut writer = enc.write_header().map_err(draw_err)?;
            writer.write_image_data(&pixels).map_err(draw_err)?;
            writer.finish().map_err(draw_err)?;
            Ok(out)
        }
    }
}

/// The vertical range of a panel: its values and bounds, with 6 % margins (a flat range gets
/// ±0.5, or ±5 % of its magnitude).
fn y_range(panel: &Panel) -> (f64, f64) {
    let values = panel
        .series
        .iter()
        .flat_map(|s| s.values.iter().flatten().chain(&s.bounds))
        .filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
        (a.min(v), b.max(v))
    });
    if lo > hi {
        return (-1.0, 1.0);
    }
    if hi - lo <= 1e-12 * (1.0 + lo.abs().max(hi.abs())) {
        let m = (0.05 * lo.abs()).max(0.5);
        return (lo - m, hi + m);
    }
    let m = 0.06 * (hi - lo);
    (lo - m, hi + m)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    plot: &TimePlot,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (head, body) = root.split_vertically(TITLE_HEIGHT);
    head.draw(&Text::new(
        plot.title.as_str(),
        (14, 6),
        (FAMILY, 20).into_font(),
    ))
    .map_err(draw_err)?;
    head.draw(&Text::new(
        plot.subtitle.as_str(),
        (14, 32),
        (FAMILY, 16).into_font(),
    ))
    .map_err(draw_err)?;
    let areas = body.split_evenly((plot.panels.len().max(1), 1));
    let x1 = plot.last.max(1) as f64;
    for (panel, area) in plot.panels.iter().zip(&areas) {
        let (y0, y1) = y_range(panel);
        let mut chart = ChartBuilder::on(area)
            .margin_left(14)
            .margin_right(24)
            .margin_top(8)
            .margin_bottom(4)
            .x_label_area_size(44)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..x1, y0..y1)
            .map_err(draw_err)?;
        let span = y1 - y0;
        let x_fmt = |x: &f64| {
            // Steps are integers; a tick between two (a 1-step run) keeps its decimals.
            if (x - x.round()).abs() < 1e-9 {
                format!("{}", x.round() as i64)
            } else {
                format!("{x:.1}")
            }
        };
        let y_fmt = move |y: &f64| {
            // A tick at round-off distance from 0 is 0 (no "-0.0").
            let y = if y.abs() < 1e-9 * span { 0.0 } else { *y };
            let text = format!("{y:.6}");
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        };
        chart
            .configure_mesh()
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_desc("step k")
            .y_desc(panel.name.as_str())
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 17))
            .draw()
            .map_err(draw_err)?;
        // Shading after the grid and before the curves, which stay on top; the final state
        // (the last row) is no step and is not shaded.
        for (k, status) in plot
            .status
            .iter()
            .enumerate()
            .take(plot.status.len().saturating_sub(1).max(1))
        {
            let shade = match status {
                StepStatus::Fallback => Some(FALLBACK_SHADE),
                StepStatus::Infeasible => Some(INFEASIBLE_SHADE),
                _ => None,
            };
            if let Some(c) = shade {
                let (a, b) = (k as f64, ((k + 1) as f64).min(x1));
                let (a, b) = if a >= b { (a - 0.5, a) } else { (a, b) };
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, y0), (b, y1)],
                        rgb(c).mix(0.5).filled(),
                    )))
                    .map_err(draw_err)?;
            }
            if *status == StepStatus::Outside {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(k as f64, y0), (k as f64, y1)],
                        BLACK.stroke_width(3),
                    )))
                    .map_err(draw_err)?;
            }
        }
        for (i, s) in panel.series.iter().enumerate() {
            let colour = rgb(PALETTE[i % PALETTE.len()]);
            for b in &s.bounds {
                if b.is_finite() {
                    chart
                        .draw_series(DashedLineSeries::new(
                            [(0.0, *b), (x1, *b)],
                            8,
                            6,
                            colour.stroke_width(1),
                        ))
                        .map_err(draw_err)?;
                }
            }
            // Runs of consecutive steps with a value, each one polyline.
            let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
            let mut current: Vec<(f64, f64)> = Vec::new();
            for (k, v) in s.values.iter().enumerate() {
                match v {
                    Some(v) if v.is_finite() => {
                        let k = k as f64;
                        if panel.held {
                            current.push((k, *v));
                            current.push(((k + 1.0).min(x1), *v));
                        } else {
                            current.push((k, *v));
                        }
                    }
                    _ => {
                        if !current.is_empty() {
                            runs.push(std::mem::take(&mut current));
                        }
                    }
                }
            }
            if !current.is_empty() {
                runs.push(current);
            }
            let style = colour.stroke_width(2);
            let mut first = true;
            for r in runs {
                let series = chart
                    .draw_series(LineSeries::new(r.clone(), style))
                    .map_err(draw_err)?;
                if first {
                    series.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(3))
                    });
                    first = false;
                }
                if !panel.held && r.len() <= 60 {
                    chart
                        .draw_series(r.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                        .map_err(draw_err)?;
                }
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font((FAMILY, 15))
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_and_empty_ranges_get_room() {
        let p = |values: Vec<Option<f64>>, bounds: Vec<f64>| Panel {
            name: "p".into(),
            series: vec![Series {
                label: "x".into(),
                values,
                bounds,
            }],
            held: false,
        };
        assert_eq!(y_range(&p(vec![None], vec![])), (-1.0, 1.0));
        assert_eq!(y_range(&p(vec![Some(0.0), Some(0.0)], vec![])), (-0.5, 0.5));
        let (lo, hi) = y_range(&p(vec![Some(0.0), Some(1.0)], vec![-1.0, 2.0]));
        assert!(
            (lo + 1.18).abs() < 1e-12 && (hi - 2.18).abs() < 1e-12,
            "{lo} {hi}"
        );
    }
}
