//! MPT-style pictures of a table's first-stage partition in ẑ space (`mpc-compile plot`).
//!
//! [`scene`] turns an [`ExplicitController`] and [`PlotOptions`] into a backend-free
//! [`Scene`] (region polygons in the chosen [`Slice`], optional heat-map cells, colour bar,
//! trajectory); [`render`] draws it as PNG or SVG bytes with plotters and the font shipped in
//! `assets/fonts/` (no system font lookup). Usage: docs/plots.md.

pub mod clip;
pub(crate) mod colour;
mod font;
mod render;
pub(crate) mod slice;
pub mod space;
pub mod time_plot;
pub mod trajectory;

use std::path::Path;

use crate::options::{all_finite, count_in, OptionsError};
use crate::table::ExplicitController;
use crate::tolerances::PLOT_SIMPLEX_SUM;
use clip::{clip_box, Bounds, HalfPlane};
use colour::{law_colour, map_colour, Rgb};
pub use render::{render, render_grid};
pub use slice::Slice;
pub use space::Space;

/// Why a plot could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output extension is neither `.png` nor `.svg`.
    #[error("cannot tell the image format of '{0}': use a .png or .svg file name")]
    Format(String),
    /// A bad `--slice`.
    #[error("{0}")]
    Slice(String),
    /// An option outside its domain ([`PlotOptions::validate`]).
    #[error("options: {0}")]
    Options(#[from] OptionsError),
    /// A bad colouring request (`--value` without values, `--law` out of range, bad θ).
    #[error("{0}")]
    Colouring(String),
    /// A trajectory file that cannot be read.
    #[error("trajectory {0}")]
    Trajectory(String),
    /// A trajectory file whose contents are not a trajectory of the table's states.
    #[error("trajectory '{path}': {error}")]
    TrajectoryFile {
        /// The file.
        path: String,
        /// What is wrong.
        #[source]
        error: trajectory::TrajectoryError,
    },
    /// plotters or the PNG encoder failed.
    #[error("drawing failed: {0}")]
    Draw(String),
}

/// Output image format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// PNG raster.
    Png,
    /// SVG vector.
    Svg,
}

impl Format {
    /// The format named by the extension of `path` (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Format, PlotError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            _ => Err(PlotError::Format(path.display().to_string())),
        }
    }
}

/// What the region colours show.
#[derive(Clone, Debug, PartialEq)]
pub enum Colouring {
    /// One colour per law id (regions sharing an affine law share a colour).
    Law,
    /// The stored value function, sampled on a grid (heat map).
    Value,
    /// Input component `k` (0-based) of the law at scheduling parameter `theta`, sampled on
    /// a grid (heat map).
    Input {
        /// Component.
        k: usize,
        /// A point of the unit simplex (length nθ).
        theta: Vec<f64>,
    },
}

/// Settings of a plot.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotOptions {
    /// Name shown in the title (the table's file stem).
    pub name: String,
    /// The plane shown.
    pub slice: Slice,
    /// Region colours.
    pub colouring: Colouring,
    /// Heat-map cells per axis (for [`Colouring::Value`] and [`Colouring::Input`]).
    pub grid: usize,
    /// States to overlay as a polyline with markers (projected onto the plane's axes).
    pub trajectory: Option<Vec<Vec<f64>>>,
    /// `(i, P)` when the controller is piece i of a table with P scheduling pieces: the title
    /// names the piece, and [`Colouring::Input`] then takes the piece's barycentric
    /// coordinates λ.
    pub piece: Option<(usize, usize)>,
    /// The space of the axes: ẑ (the regions as stored) or z at a fixed θ (the controller
    /// given to [`scene`] is then already mapped by [`space::in_z_space`]); names the axes
    /// and the title.
    pub space: Space,
}

impl PlotOptions {
    /// Checks the options that need no controller: `grid` in `1..=MAX_GRID`, the trajectory's
    /// states finite.
    pub(crate) fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "PlotOptions";
        count_in(S, "grid", self.grid, MAX_GRID)?;
        for (k, z) in self.trajectory.iter().flatten().enumerate() {
            all_finite(S, &format!("trajectory[{k}]"), z)?;
        }
        Ok(())
    }
}

/// Largest number of heat-map cells per axis ([`PlotOptions::grid`]).
pub const MAX_GRID: usize = 2000;

/// A heat-map rectangle with its colour.
pub(crate) type Cell = (Bounds, Rgb);

/// One region as drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionPolygon {
    /// Region index in table order.
    pub region: usize,
    /// Law id.
    pub law: usize,
    /// Vertices in plane coordinates, counter-clockwise.
    pub vertices: Vec<[f64; 2]>,
}

/// Everything to draw, independent of the backend.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Title line.
    pub title: String,
    /// Horizontal axis label.
    pub x_label: String,
    /// Vertical axis label (`None` for nz = 1, whose vertical axis is a dummy band).
    pub y_label: Option<String>,
    /// Visible box.
    pub view: Bounds,
    /// Regions with area in the plane, in table order.
    pub polygons: Vec<RegionPolygon>,
    /// Fill colour per polygon when colouring by law; `None` for heat maps.
    pub fills: Option<Vec<Rgb>>,
    /// Heat-map cells (horizontal runs of equal colour).
    pub cells: Vec<Cell>,
    /// Colour bar: label and value range of the heat map.
    pub colour_bar: Option<(String, f64, f64)>,
    /// Trajectory in plane coordinates.
    pub trajectory: Vec<[f64; 2]>,
    /// Regions that are unbounded in the plane (drawn cut at the view box).
    pub unbounded: usize,
}

/// Half-size of the box that first clips every region, to find the bounded ones.
const FAR: f64 = 1e6;

/// Region polygons and boxes of a scene, before colouring.
struct Geometry {
    planes: Vec<Option<Vec<HalfPlane>>>,
    polygons: Vec<RegionPolygon>,
    view: Bounds,
    clip: Bounds,
    trajectory: Vec<[f64; 2]>,
    unbounded: usize,
}

fn scene_geometry(c: &ExplicitController, opts: &PlotOptions) -> Result<Geometry, PlotError> {
    let s = &opts.slice;
    if s.nz != c.nz || s.point.len() != c.nz {
        return Err(PlotError::Slice(format!(
            "the slice is for nz = {}, the table has nz = {}",
            s.nz, c.nz
        )));
    }
    check_colouring(c, &opts.colouring)?;
    // nz = 1 draws intervals as bands y ∈ [0, 1] inside a view y ∈ [-0.5, 1.5].
    let (band, view_y) = if s.y.is_none() {
        (Some((0.0, 1.0)), Some((-0.5, 1.5)))
    } else {
        (None, None)
    };
    let planes: Vec<Option<Vec<HalfPlane>>> = c
        .regions
        .iter()
        .map(|r| s.restrict(&r.h, &r.k, c.region_tolerance))
        .collect();
    let far = Bounds {
        x0: -FAR,
        x1: FAR,
        y0: band.map_or(-FAR, |b| b.0),
        y1: band.map_or(FAR, |b| b.1),
    };
    // The content box: every vertex after the far clip that is not on the far box, so that
    // bounded regions count whole and an unbounded one by the vertices where it meets its
    // neighbours; then the trajectory.
    let near_far = |v: f64| v.abs() >= 0.999 * FAR;
    let mut xs = Span::default();
    let mut ys = Span::default();
    let mut unbounded = 0;
    for hp in planes.iter().flatten() {
        if let Some(p) = clip_box(&far, hp) {
            let b = Bounds::of_points(&p).expect("a polygon has vertices");
            if near_far(b.x0)
                || near_far(b.x1)
                || (band.is_none() && (near_far(b.y0) || near_far(b.y1)))
            {
                unbounded += 1;
            }
            // Vertices clipped from the far box carry its scale's rounding (1e6·ε, times the
            // conditioning of nearly parallel rows): a bounded region is clipped again from a
            // box just around it, whose vertices are as exact as the view's own clip.
            let exact = (!near_far(b.x0) && !near_far(b.x1) && !near_far(b.y0) && !near_far(b.y1))
                .then(|| {
                    let (mx, my) = (0.1 * (b.x1 - b.x0), 0.1 * (b.y1 - b.y0));
                    let near = Bounds {
                        x0: b.x0 - mx,
                        x1: b.x1 + mx,
                        y0: if band.is_some() { b.y0 } else { b.y0 - my },
                        y1: if band.is_some() { b.y1 } else { b.y1 + my },
                    };
                    clip_box(&near, hp)
                })
                .flatten();
            let vertices = exact.as_ref().unwrap_or(&p);
            for q in vertices
                .iter()
                .filter(|q| !near_far(q[0]) && !near_far(q[1]))
            {
                xs.add(q[0]);
                ys.add(q[1]);
            }
        }
    }
    let trajectory: Vec<[f64; 2]> = opts
        .trajectory
        .iter()
        .flatten()
        .map(|z| s.project(z))
        .collect();
    for q in &trajectory {
        xs.add(q[0]);
        ys.add(q[1]);
    }
    let ((x0, x1), (y0, y1)) = (xs.or_unit(), ys.or_unit());
    let view = with_margin(Bounds { x0, x1, y0, y1 }, view_y);
    let clip = Bounds {
        y0: band.map_or(view.y0, |b| b.0),
        y1: band.map_or(view.y1, |b| b.1),
        ..view
    };
    let polygons: Vec<RegionPolygon> = planes
        .iter()
        .enumerate()
        .filter_map(|(i, hp)| {
            let vertices = clip_box(&clip, hp.as_ref()?)?;
            Some(RegionPolygon {
                region: i,
                law: c.regions[i].law,
                vertices,
            })
        })
        .collect();
    Ok(Geometry {
        planes,
        polygons,
        view,
        clip,
        trajectory,
        unbounded,
    })
}

/// Builds the scene of `c` under `opts`.
pub fn scene(c: &ExplicitController, opts: &PlotOptions) -> Result<Scene, PlotError> {
    opts.validate()?;
    let g = scene_geometry(c, opts)?;
    let (fills, cells, colour_bar) = match &opts.colouring {
        Colouring::Law => (
            Some(g.polygons.iter().map(|p| law_colour(p.law)).collect()),
            Vec::new(),
            None,
        ),
        colouring => {
            let (cells, range) = heat_cells(&grid(c, opts, &g));
            let label = match colouring {
                Colouring::Input { k, .. } => format!("u{}", k + 1),
                _ => "value".to_string(),
            };
            if let Some((lo, hi)) = range {
                // A range wider than f64 (values near ±1e308) has no colour scale: plotters'
                // tick search would never end.
                if !(hi - lo).is_finite() {
                    return Err(PlotError::Colouring(format!(
                        "{label} spans {lo:e} .. {hi:e}, a range that overflows f64; it cannot be drawn (see mpc-compile check)"
                    )));
                }
            }
            (None, cells, range.map(|(lo, hi)| (label, lo, hi)))
        }
    };
    let s = &opts.slice;
    Ok(Scene {
        title: title(c, opts, g.polygons.len()),
        x_label: format!("{}{}", opts.space.symbol(), s.x + 1),
        y_label: s.y.map(|y| format!("{}{}", opts.space.symbol(), y + 1)),
        view: g.view,
        polygons: g.polygons,
        fills,
        cells,
        colour_bar,
        trajectory: g.trajectory,
        unbounded: g.unbounded,
    })
}

fn check_colouring(c: &ExplicitController, colouring: &Colouring) -> Result<(), PlotError> {
    let bad = |m: String| Err(PlotError::Colouring(m));
    match colouring {
        Colouring::Law => Ok(()),
        Colouring::Value => match c.regions.first().map(|r| r.value.is_some()) {
            Some(true) => Ok(()),
            _ => bad("--value: the table stores no value function (rebuild it with values)".into()),
        },
        Colouring::Input { k, theta } => {
            if *k >= c.nu {
                return bad(format!(
                    "--law {}: the table has nu = {} (use 1..={})",
                    k + 1,
                    c.nu,
                    c.nu
                ));
            }
            if theta.len() != c.ntheta {
                return bad(format!(
                    "--theta has {} entries, the table has ntheta = {}",
                    theta.len(),
                    c.ntheta
                ));
            }
            let sum: f64 = theta.iter().sum();
            if theta.iter().any(|t| !t.is_finite() || *t < 0.0)
                || (sum - 1.0).abs() > PLOT_SIMPLEX_SUM
            {
                return bad("--theta must lie on the unit simplex (entries >= 0, sum 1)".into());
            }
            Ok(())
        }
    }
}

/// The range of the values added, for the view box.
#[derive(Clone, Copy, Debug, Default)]
struct Span(Option<(f64, f64)>);

impl Span {
    fn add(&mut self, v: f64) {
        self.0 = Some(self.0.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))));
    }

    /// The range; without values or with a single value (unbounded regions meeting at one
    /// point), a width of 2 around it.
    fn or_unit(self) -> (f64, f64) {
        match self.0 {
            Some((lo, hi)) if hi > lo => (lo, hi),
            Some((v, _)) => (v - 1.0, v + 1.0),
            None => (-1.0, 1.0),
        }
    }
}

/// `content` grown by 4 % per side (at least a small absolute amount), with the vertical
/// range replaced by `fixed_y` when given.
fn with_margin(b: Bounds, fixed_y: Option<(f64, f64)>) -> Bounds {
    let pad = |lo: f64, hi: f64| {
        // 1e-9: a layout floor (a flat range still gets a visible margin), not a tolerance.
        let m = 0.04 * (hi - lo).max(1e-9 * (1.0 + lo.abs().max(hi.abs())));
        (lo - m, hi + m)
    };
    let (x0, x1) = pad(b.x0, b.x1);
    let (y0, y1) = fixed_y.unwrap_or_else(|| pad(b.y0, b.y1));
    Bounds { x0, x1, y0, y1 }
}

fn title(c: &ExplicitController, opts: &PlotOptions, drawn: usize) -> String {
    let piece = opts
        .piece
        .map_or(String::new(), |(i, n)| format!(", piece {i} of {n}"));
    let over = match &opts.space {
        Space::Zhat => String::new(),
        Space::Z { theta } => {
            let th: Vec<String> = theta.iter().map(|v| format!("{v:.3}")).collect();
            format!(" over z at θ = ({})", th.join(", "))
        }
    };
    let mut t = format!(
        "{}{piece}{over}: {} regions, {} laws",
        opts.name,
        c.regions.len(),
        c.laws.len()
    );
    let fixed = opts.slice.fixed();
    if !fixed.is_empty() {
        let sym = opts.space.symbol();
        let f: Vec<String> = fixed
            .iter()
            .map(|(i, v)| format!("{sym}{} = {v}", i + 1))
            .collect();
        t.push_str(&format!(" (slice {}: {drawn} meet it)", f.join(", ")));
    }
    match &opts.colouring {
        Colouring::Law => {}
        Colouring::Value => t.push_str(", value"),
        // Over z without pieces the law's θ is the one the title already names.
        Colouring::Input { k, .. } if opts.piece.is_none() && opts.space != Space::Zhat => {
            t.push_str(&format!(", u{}", k + 1));
        }
        Colouring::Input { k, theta } => {
            let th: Vec<String> = theta.iter().map(|v| format!("{v:.3}")).collect();
            let var = if opts.piece.is_some() { "λ" } else { "θ" };
            t.push_str(&format!(", u{} at {var} = ({})", k + 1, th.join(", ")));
        }
    }
    t
}

/// The plotted scalar at plane point `p` of region `r`.
fn scalar(
    c: &ExplicitController,
    slice: &Slice,
    r: usize,
    p: [f64; 2],
    colouring: &Colouring,
) -> f64 {
    let z = slice.lift(p);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let region = &c.regions[r];
    match colouring {
        Colouring::Input { k, theta } => {
            let law = &c.laws[region.law];
            let (fb, gb) = (c.nu * c.nz, c.nu);
            c.monomials
                .iter()
                .enumerate()
                .map(|(m, alpha)| {
                    let w: f64 = theta
                        .iter()
                        .zip(alpha)
                        .map(|(t, &e)| t.powi(e as i32))
                        .product();
                    let row = &law.f[m * fb + k * c.nz..m * fb + (k + 1) * c.nz];
                    w * (dot(row, &z) + law.g[m * gb + k])
                })
                .sum()
        }
        _ => region
            .value
            .as_ref()
            .map_or(f64::NAN, |(a, b)| dot(a, &z) + b),
    }
}

/// Heat-map samples: the plotted scalar at the centre of each cell of a regular grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// The gridded box.
    pub bounds: Bounds,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y (1 for nz = 1).
    pub ny: usize,
    /// Row-major from `(x0, y0)`: the scalar of the first region (table order, as the
    /// runtime decides) containing the cell centre within the tolerance, `None` outside.
    pub values: Vec<Option<f64>>,
}

impl Grid {
    /// Plane coordinates of the centre of cell `(ix, iy)`.
    pub fn centre(&self, ix: usize, iy: usize) -> [f64; 2] {
        let b = &self.bounds;
        [
            b.x0 + (ix as f64 + 0.5) * (b.x1 - b.x0) / self.nx as f64,
            b.y0 + (iy as f64 + 0.5) * (b.y1 - b.y0) / self.ny as f64,
        ]
    }
}

/// The heat-map samples of `opts.colouring` over the scene's region box (`None` when
/// colouring by law).
pub fn sample_grid(c: &ExplicitController, opts: &PlotOptions) -> Result<Option<Grid>, PlotError> {
    opts.validate()?;
    let s = scene_geometry(c, opts)?;
    Ok(match opts.colouring {
        Colouring::Law => None,
        _ => Some(grid(c, opts, &s)),
    })
}

fn grid(c: &ExplicitController, opts: &PlotOptions, g: &Geometry) -> Grid {
    let nx = opts.grid.max(1);
    let ny = if opts.slice.y.is_none() { 1 } else { nx };
    let mut out = Grid {
        bounds: g.clip,
        nx,
        ny,
        values: Vec::with_capacity(nx * ny),
    };
    // Candidate regions with their boxes; a region without area in the plane is never the
    // first to contain a cell centre except on a set of measure zero.
    let boxes: Vec<(usize, Bounds)> = g
        .polygons
        .iter()
        .map(|p| (p.region, Bounds::of_points(&p.vertices).expect("non-empty")))
        .collect();
    let tol = c.region_tolerance;
    for iy in 0..ny {
        for ix in 0..nx {
            let p = out.centre(ix, iy);
            let hit = boxes.iter().find(|(r, b)| {
                p[0] >= b.x0 - tol
                    && p[0] <= b.x1 + tol
                    && p[1] >= b.y0 - tol
                    && p[1] <= b.y1 + tol
                    && g.planes[*r].as_ref().is_some_and(|hp| {
                        hp.iter()
                            .all(|h| h.a[0] * p[0] + h.a[1] * p[1] <= h.b + tol)
                    })
            });
            out.values
                .push(hit.map(|(r, _)| scalar(c, &opts.slice, *r, p, &opts.colouring)));
        }
    }
    out
}

/// Cells of `g` coloured on the map over the sampled range, horizontal runs of equal colour
/// merged; with the range.
fn heat_cells(g: &Grid) -> (Vec<Cell>, Option<(f64, f64)>) {
    let finite = g.values.iter().flatten().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
        (a.min(v), b.max(v))
    });
    if lo > hi {
        return (Vec::new(), None);
    }
    let span = if hi > lo { hi - lo } else { 1.0 };
    let colour_of = |v: f64| map_colour((v - lo) / span);
    let b = &g.bounds;
    let (dx, dy) = ((b.x1 - b.x0) / g.nx as f64, (b.y1 - b.y0) / g.ny as f64);
    let mut cells = Vec::new();
    for iy in 0..g.ny {
        let row = &g.values[iy * g.nx..(iy + 1) * g.nx];
        let mut ix = 0;
        while ix < g.nx {
            let Some(v) = row[ix] else {
                ix += 1;
                continue;
            };
            let col = colour_of(v);
            let start = ix;
            ix += 1;
            while ix < g.nx && row[ix].is_some_and(|w| colour_of(w) == col) {
                ix += 1;
            }
            cells.push((
                Bounds {
                    x0: b.x0 + start as f64 * dx,
                    x1: b.x0 + ix as f64 * dx,
                    y0: b.y0 + iy as f64 * dy,
                    y1: b.y0 + (iy + 1) as f64 * dy,
                },
                col,
            ));
        }
    }
    (cells, Some((lo, hi)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::{AffineLaw, Region};

    /// Two regions split at ẑ1 = 0 within the box |ẑ| <= 1, law 1 on the left, 0 on the right.
    fn two_halves() -> ExplicitController {
        let sq = |extra: [f64; 2], b: f64| {
            let mut h = vec![0.0, 1.0, 0.0, -1.0];
            h.extend_from_slice(&extra);
            let mut k = vec![1.0, 1.0];
            k.push(b);
            (h, k)
        };
        let (hl, kl) = sq([1.0, 0.0], 0.0);
        let (hr, kr) = sq([-1.0, 0.0], 0.0);
        let mut hl = hl;
        hl.extend_from_slice(&[-1.0, 0.0]);
        let mut kl = kl;
        kl.push(1.0);
        let mut hr = hr;
        hr.extend_from_slice(&[1.0, 0.0]);
        let mut kr = kr;
        kr.push(1.0);
        ExplicitController {
            nz: 2,
            nu: 1,
            ntheta: 1,
            degree: 0,
            monomials: vec![vec![0]],
            a_vertices: vec![vec![1.0, 0.0, 0.0, 1.0]],
            f_vertices: vec![vec![0.0, 0.0]],
            laws: vec![
                AffineLaw {
                    f: vec![1.0, 0.0],
                    g: vec![0.0],
                },
                AffineLaw {
                    f: vec![0.0, 0.0],
                    g: vec![-1.0],
                },
            ],
            regions: vec![
                Region {
                    h: hl,
                    k: kl,
                    law: 1,
                    value: Some((vec![0.0, 0.0], 3.0)),
                },
                Region {
                    h: hr,
                    k: kr,
                    law: 0,
                    value: Some((vec![1.0, 0.0], 0.0)),
                },
            ],
            region_tolerance: 1e-9,
            spec_hash: [0; 32],
        }
    }

    fn opts(colouring: Colouring) -> PlotOptions {
        PlotOptions {
            name: "t".into(),
            slice: Slice::default_for(2).unwrap(),
            colouring,
            grid: 20,
            trajectory: None,
            piece: None,
            space: Space::Zhat,
        }
    }

    #[test]
    fn polygons_view_and_law_colours() {
        let s = scene(&two_halves(), &opts(Colouring::Law)).unwrap();
        assert_eq!(s.polygons.len(), 2);
        assert_eq!(s.unbounded, 0);
        let areas: Vec<f64> = s
            .polygons
            .iter()
            .map(|p| clip::signed_area2(&p.vertices) / 2.0)
            .collect();
        assert!(areas.iter().all(|a| (a - 2.0).abs() < 1e-12), "{areas:?}");
        assert!(
            (s.view.x0 + 1.08).abs() < 1e-12 && (s.view.y1 - 1.08).abs() < 1e-12,
            "{:?}",
            s.view
        );
        let fills = s.fills.unwrap();
        assert_eq!(fills, vec![law_colour(1), law_colour(0)]);
        assert!(s.title.contains("2 regions, 2 laws"));
    }

    #[test]
    fn heat_maps_span_the_sampled_range() {
        let c = two_halves();
        // Value: 3 on the left, ẑ1 in (0, 1] on the right.
        let s = scene(&c, &opts(Colouring::Value)).unwrap();
        let (_, lo, hi) = s.colour_bar.unwrap();
        assert!(lo > 0.0 && lo < 0.1 && hi == 3.0, "{lo} {hi}");
        // u1 at θ = 1: -1 on the left, ẑ1 on the right.
        let s = scene(
            &c,
            &opts(Colouring::Input {
                k: 0,
                theta: vec![1.0],
            }),
        )
        .unwrap();
        let (_, lo, hi) = s.colour_bar.unwrap();
        assert!(lo == -1.0 && hi < 1.0 && hi > 0.9, "{lo} {hi}");
        assert!(!s.cells.is_empty() && s.fills.is_none());
    }

    #[test]
    fn bad_colourings_are_errors() {
        let c = two_halves();
        assert!(scene(
            &c,
            &opts(Colouring::Input {
                k: 1,
                theta: vec![1.0]
            })
        )
        .is_err());
        assert!(scene(
            &c,
            &opts(Colouring::Input {
                k: 0,
                theta: vec![0.5]
            })
        )
        .is_err());
        assert!(scene(
            &c,
            &opts(Colouring::Input {
                k: 0,
                theta: vec![0.5, 0.5]
            })
        )
        .is_err());
        let mut no_values = c.clone();
        no_values.regions.iter_mut().for_each(|r| r.value = None);
        assert!(scene(&no_values, &opts(Colouring::Value)).is_err());
    }

    #[test]
    fn formats_from_extensions() {
        assert_eq!(
            Format::from_path(Path::new("a/b.PNG")).unwrap(),
            Format::Png
        );
        assert_eq!(Format::from_path(Path::new("b.svg")).unwrap(), Format::Svg);
        assert!(Format::from_path(Path::new("b.jpg")).is_err());
        assert!(Format::from_path(Path::new("b")).is_err());
    }
}
