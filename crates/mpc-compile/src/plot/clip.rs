//! Vertices of a 2-D polytope `{p : a·p <= b}` by clipping a box with its half-planes, one
//! at a time ([`crate::geometry::clip_half_plane`], Sutherland–Hodgman): in the plane a
//! convex polygon clipped by a half-plane stays one convex polygon, so each step is a single
//! linear pass, exact up to rounding, with no LP and no vertex enumeration; regions here have
//! a few tens of rows at most.

use crate::geometry::clip_half_plane;
use crate::tolerances::PLOT_MIN_AREA;

/// One half-plane `a[0] x + a[1] y <= b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfPlane {
    /// Normal.
    pub a: [f64; 2],
    /// Offset.
    pub b: f64,
}

/// An axis-aligned box `[x0, x1] × [y0, y1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Lower x.
    pub x0: f64,
    /// Upper x.
    pub x1: f64,
    /// Lower y.
    pub y0: f64,
    /// Upper y.
    pub y1: f64,
}

impl Bounds {
    /// The box's corners, counter-clockwise from `(x0, y0)`.
    pub(crate) fn corners(&self) -> Vec<[f64; 2]> {
        vec![
            [self.x0, self.y0],
            [self.x1, self.y0],
            [self.x1, self.y1],
            [self.x0, self.y1],
        ]
    }

    /// Smallest box holding every point, `None` for no point.
    pub fn of_points<'a>(points: impl IntoIterator<Item = &'a [f64; 2]>) -> Option<Bounds> {
        let mut it = points.into_iter();
        let first = it.next()?;
        let mut b = Bounds {
            x0: first[0],
            x1: first[0],
            y0: first[1],
            y1: first[1],
        };
        for p in it {
            b.x0 = b.x0.min(p[0]);
            b.x1 = b.x1.max(p[0]);
            b.y0 = b.y0.min(p[1]);
            b.y1 = b.y1.max(p[1]);
        }
        Some(b)
    }

    /// Smallest box holding both.
    pub fn union(&self, o: &Bounds) -> Bounds {
        Bounds {
            x0: self.x0.min(o.x0),
            x1: self.x1.max(o.x1),
            y0: self.y0.min(o.y0),
            y1: self.y1.max(o.y1),
        }
    }
}

/// Twice the signed area of a polygon (positive when counter-clockwise).
pub(crate) fn signed_area2(poly: &[[f64; 2]]) -> f64 {
    (0..poly.len())
        .map(|i| {
            let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
            p[0] * q[1] - q[0] * p[1]
        })
        .sum()
}

/// The polygon `bounds ∩ {p : a·p <= b for every half-plane}`, counter-clockwise; `None`
/// when it is empty or has no area relative to its own size (area at most
/// [`PLOT_MIN_AREA`] times the squared diagonal of its bounding box), so that
/// lower-dimensional slices of a region are not drawn as slivers. The test does not depend
/// on `bounds`: a region of width 1e-3 is kept whether the box is ±1 or ±1e6.
pub fn clip_box(bounds: &Bounds, planes: &[HalfPlane]) -> Option<Vec<[f64; 2]>> {
    let mut poly = bounds.corners();
    for h in planes {
        poly = clip_half_plane(&poly, h.a, h.b);
        if poly.len() < 3 {
            return None;
        }
    }
    let b = Bounds::of_points(&poly)?;
    let diagonal2 = (b.x1 - b.x0).powi(2) + (b.y1 - b.y0).powi(2);
    let area = signed_area2(&poly).abs() / 2.0;
    if area.is_finite() && area > 0.0 && area > PLOT_MIN_AREA * diagonal2 {
        Some(poly)
    } else {
        None
    }
}

/// Mean of the vertices (inside the polygon, as it is convex).
#[cfg(test)]
pub(crate) fn vertex_mean(poly: &[[f64; 2]]) -> [f64; 2] {
    let n = poly.len() as f64;
    let (sx, sy) = poly
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
    [sx / n, sy / n]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> Bounds {
        Bounds {
            x0: -1.0,
            x1: 1.0,
            y0: -1.0,
            y1: 1.0,
        }
    }

    /// Same vertex cycle up to the starting vertex, within `tol`.
    fn same_cycle(got: &[[f64; 2]], want: &[[f64; 2]], tol: f64) -> bool {
        // Merge vertices closer than tol (the clipper may repeat a vertex on a tangent line).
        let mut g: Vec<[f64; 2]> = Vec::new();
        for p in got {
            let close = |q: &[f64; 2]| (p[0] - q[0]).abs() < tol && (p[1] - q[1]).abs() < tol;
            if !g.last().is_some_and(close) {
                g.push(*p);
            }
        }
        let last = g.len() - 1;
        if last > 0 && (g[0][0] - g[last][0]).abs() < tol && (g[0][1] - g[last][1]).abs() < tol {
            g.pop();
        }
        if g.len() != want.len() {
            return false;
        }
        (0..g.len()).any(|s| {
            (0..g.len()).all(|i| {
                let (p, q) = (g[(s + i) % g.len()], want[i]);
                (p[0] - q[0]).abs() < tol && (p[1] - q[1]).abs() < tol
            })
        })
    }

    #[test]
    fn square_inside_the_box() {
        // |x| <= 0.5, |y| <= 0.5 given as four half-planes.
        let planes = [
            HalfPlane {
                a: [1.0, 0.0],
                b: 0.5,
            },
            HalfPlane {
                a: [-1.0, 0.0],
                b: 0.5,
            },
            HalfPlane {
                a: [0.0, 1.0],
                b: 0.5,
            },
            HalfPlane {
                a: [0.0, -1.0],
                b: 0.5,
            },
        ];
        let p = clip_box(&unit_box(), &planes).unwrap();
        let want = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]];
        assert!(same_cycle(&p, &want, 1e-12), "{p:?}");
        assert!((signed_area2(&p) / 2.0 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn triangle_from_slanted_rows() {
        // x >= 0, y >= 0, x + y <= 1 (the last row normalised, as tables store unit rows).
        let s = 1.0 / 2f64.sqrt();
        let planes = [
            HalfPlane {
                a: [-1.0, 0.0],
                b: 0.0,
            },
            HalfPlane {
                a: [0.0, -1.0],
                b: 0.0,
            },
            HalfPlane { a: [s, s], b: s },
        ];
        let p = clip_box(&unit_box(), &planes).unwrap();
        let want = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(same_cycle(&p, &want, 1e-12), "{p:?}");
        assert!(signed_area2(&p) > 0.0, "counter-clockwise");
        assert!((signed_area2(&p) / 2.0 - 0.5).abs() < 1e-12);
        let c = vertex_mean(&p);
        assert!((c[0] - 1.0 / 3.0).abs() < 1e-12 && (c[1] - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn box_cuts_an_unbounded_half_plane() {
        let p = clip_box(
            &unit_box(),
            &[HalfPlane {
                a: [1.0, 0.0],
                b: 0.0,
            }],
        )
        .unwrap();
        let want = [[-1.0, -1.0], [0.0, -1.0], [0.0, 1.0], [-1.0, 1.0]];
        assert!(same_cycle(&p, &want, 1e-12), "{p:?}");
    }

    #[test]
    fn small_regions_are_kept_in_a_far_box() {
        // A 1e-3 square and a 20 × 1e-2 strip inside a ±1e6 box (the box that first clips
        // every region of a plot): both kept, with their own vertices.
        let far = Bounds {
            x0: -1e6,
            x1: 1e6,
            y0: -1e6,
            y1: 1e6,
        };
        let rect = |x: f64, y: f64| {
            [
                HalfPlane {
                    a: [1.0, 0.0],
                    b: x,
                },
                HalfPlane {
                    a: [-1.0, 0.0],
                    b: x,
                },
                HalfPlane {
                    a: [0.0, 1.0],
                    b: y,
                },
                HalfPlane {
                    a: [0.0, -1.0],
                    b: y,
                },
            ]
        };
        // Vertices interpolated along the far box's 2e6-long edges carry rounding of
        // about 2e6·ε = 4e-10 (why `scene` clips bounded regions again near themselves).
        for (x, y) in [(5e-4, 5e-4), (10.0, 5e-3)] {
            let p = clip_box(&far, &rect(x, y)).expect("kept");
            let b = Bounds::of_points(&p).unwrap();
            assert!((b.x1 - x).abs() < 1e-9 && (b.y0 + y).abs() < 1e-9, "{b:?}");
            assert!((signed_area2(&p) / 2.0 - 4.0 * x * y).abs() < 1e-5 * x * y);
        }
    }

    #[test]
    fn empty_and_degenerate_regions_are_none() {
        // x <= -2 misses the box.
        assert!(clip_box(
            &unit_box(),
            &[HalfPlane {
                a: [1.0, 0.0],
                b: -2.0
            }]
        )
        .is_none());
        // x <= 0 and x >= 0: a segment, no area.
        let seg = [
            HalfPlane {
                a: [1.0, 0.0],
                b: 0.0,
            },
            HalfPlane {
                a: [-1.0, 0.0],
                b: 0.0,
            },
        ];
        assert!(clip_box(&unit_box(), &seg).is_none());
        // A thin slanted sliver (width 1e-14 along the diagonal): no area relative to its size.
        let s = 1.0 / 2f64.sqrt();
        let sliver = [
            HalfPlane {
                a: [s, -s],
                b: 1e-14,
            },
            HalfPlane {
                a: [-s, s],
                b: 1e-14,
            },
        ];
        assert!(clip_box(&unit_box(), &sliver).is_none());
        // 0·p <= -1: empty.
        assert!(clip_box(
            &unit_box(),
            &[HalfPlane {
                a: [0.0, 0.0],
                b: -1.0
            }]
        )
        .is_none());
    }
}
