//! Caps on the sharp vertices of the regions of an `f32` table.
//!
//! The `f32` runtime accepts ẑ in a region when every stored row holds within the membership
//! slop s (the region tolerance and the round-off of the test). At a vertex where the facets
//! meet at a small angle φ, the rows enlarged by s meet about s / sin(φ/2) beyond the vertex,
//! and the region's law is applied that far outside the region: the merged approximate
//! partitions of the UR5 tables have tips of 0.05°, where s = 3e-5 becomes 0.09. A cap is
//! the row `n·ẑ ≤ n·v` through such a vertex `v`, with `n` the normalised sum of the unit
//! normals of the facets there: it holds on the whole region (`n` is in the normal cone at
//! `v`), so exact membership is unchanged, and it cuts the enlarged tip at about √2·s from
//! the vertex. Past two dimensions the ridges get the same treatment ([`ridge_caps`]), and
//! every vertex of the enlarged region still far beyond the region gets a row that cuts it
//! off ([`reach_caps`]). Only `f32` tables get caps; the rounding certificate
//! ([`super::rounding`]) measures the slop on the capped regions.

use crate::controller::{ControllerPiece, Region, ScheduledController};
use crate::dense::{dot, solve_square};
use crate::geometry::{GeometryError, HPolytope};
use crate::tolerances::{
    TABLE_CAP_ACTIVE_ROW, TABLE_CAP_AMPLIFICATION, TABLE_REGION_MEMBERSHIP_F32,
};

/// Why a region's caps could not be computed: its vertices could not be enumerated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("piece {piece} region {region}: {error:?}")]
pub struct CapsError {
    /// The piece.
    pub piece: usize,
    /// The region in the piece.
    pub region: usize,
    /// What the vertex enumeration gave.
    pub error: GeometryError,
}

/// `controller` with a cap added to every region vertex where a unit slop on the active rows
/// moves the vertex by more than [`TABLE_CAP_AMPLIFICATION`] (∞-norm); regions, laws and values
/// are otherwise the same.
pub(crate) fn with_vertex_caps(
    controller: &ScheduledController,
) -> Result<ScheduledController, CapsError> {
    let pieces = controller
        .pieces
        .iter()
        .enumerate()
        .map(|(p, piece)| {
            let c = &piece.controller;
            let regions = c
                .regions
                .iter()
                .enumerate()
                .map(|(r, region)| {
                    capped(region, c.nz).map_err(|error| CapsError {
                        piece: p,
                        region: r,
                        error,
                    })
                })
                .collect::<Result<Vec<Region>, CapsError>>()?;
            let mut capped = piece.controller.clone();
            capped.regions = regions;
            Ok(ControllerPiece {
                vertices: piece.vertices.clone(),
                controller: capped,
            })
        })
        .collect::<Result<Vec<_>, CapsError>>()?;
    Ok(ScheduledController {
        pieces,
        ..controller.clone()
    })
}

fn capped(region: &Region, nz: usize) -> Result<Region, GeometryError> {
    let rows: Vec<Vec<f64>> = region.h.chunks(nz).map(<[f64]>::to_vec).collect();
    let vertices = HPolytope::new(rows.clone(), region.k.clone()).vertices()?;
    let mut out = region.clone();
    for v in &vertices {
        let active: Vec<usize> = (0..rows.len())
            .filter(|&i| (dot(&rows[i], v) - region.k[i]).abs() <= TABLE_CAP_ACTIVE_ROW)
            .collect();
        if active.len() < nz {
            continue;
        }
        if active.len() == nz && !sharp(&rows, &active, nz) {
            continue;
        }
        let mut n = vec![0.0; nz];
        for &i in &active {
            let norm = dot(&rows[i], &rows[i]).sqrt();
            for (x, a) in n.iter_mut().zip(&rows[i]) {
                *x += a / norm;
            }
        }
        let norm = dot(&n, &n).sqrt();
        // Opposite facets through one vertex (a degenerate region): no direction caps it.
        if norm.is_nan() || norm <= TABLE_CAP_ACTIVE_ROW {
            continue;
        }
        n.iter_mut().for_each(|x| *x /= norm);
        // Through the vertex: the largest `n·w` over the vertices is `n·v` up to round-off,
        // and taking it keeps every vertex of the region inside the cap.
        let k = vertices
            .iter()
            .map(|w| dot(&n, w))
            .fold(f64::NEG_INFINITY, f64::max);
        out.h.extend_from_slice(&n);
        out.k.push(k);
    }
    if nz >= 3 {
        ridge_caps(&rows, &region.k, &vertices, &mut out);
        reach_caps(&vertices, &mut out)?;
    }
    Ok(out)
}

/// Passes of [`reach_caps`] at most.
const REACH_PASSES: usize = 4;
/// A vertex of the enlarged region farther than this many slops (∞-norm) from the region
/// gets a cap in [`reach_caps`].
const REACH_SLOPS: f64 = 4.0;

/// Past two dimensions the vertex and ridge caps can leave a flat sliver's enlarged region
/// reaching far out (where three or more nearly parallel facets meet). So, after them: every
/// vertex e of the region enlarged by the `f32` membership tolerance that lies more than
/// [`REACH_SLOPS`] slops beyond the region gets the row along e − p (p its ∞-nearest point of
/// the region) through the region's farthest vertex in that direction, which holds on the
/// region; again on the capped region, [`REACH_PASSES`] times at most.
fn reach_caps(vertices: &[Vec<f64>], out: &mut Region) -> Result<(), GeometryError> {
    let nz = vertices.first().map_or(0, Vec::len);
    let slop = TABLE_REGION_MEMBERSHIP_F32;
    let rows = |r: &Region| -> Vec<Vec<f64>> { r.h.chunks(nz).map(<[f64]>::to_vec).collect() };
    for _ in 0..REACH_PASSES {
        let (current, k) = (rows(out), out.k.clone());
        let enlarged = HPolytope::new(current.clone(), k.iter().map(|k| k + slop).collect());
        let mut added = false;
        for e in enlarged.vertices()? {
            let Ok(p) = super::rounding::nearest_point(&current, &k, &e) else {
                continue;
            };
            let d: Vec<f64> = e.iter().zip(&p).map(|(a, b)| a - b).collect();
            if d.iter().fold(0.0f64, |m, x| m.max(x.abs())) <= REACH_SLOPS * slop {
                continue;
            }
            let norm = dot(&d, &d).sqrt();
            let n: Vec<f64> = d.iter().map(|x| x / norm).collect();
            let top = vertices
                .iter()
                .map(|w| dot(&n, w))
                .fold(f64::NEG_INFINITY, f64::max);
            // Only a row that cuts e off beyond the slop is worth its bytes.
            if dot(&n, &e) > top + 2.0 * slop {
                out.h.extend_from_slice(&n);
                out.k.push(top);
                added = true;
            }
        }
        if !added {
            break;
        }
    }
    Ok(())
}

/// Past two dimensions a region can also be sharp along a ridge (two facets at a small
/// dihedral angle, a thin wedge or a flat sliver) away from any sharp vertex: the rows
/// enlarged by s meet about s / sin(φ/2) beyond the ridge. A cap there is the row through the
/// ridge along the normalised sum of the two unit normals (again in the normal cone, so it
/// holds on the region).
fn ridge_caps(rows: &[Vec<f64>], k: &[f64], vertices: &[Vec<f64>], out: &mut Region) {
    let nz = rows[0].len();
    let active: Vec<Vec<bool>> = vertices
        .iter()
        .map(|v| {
            rows.iter()
                .zip(k)
                .map(|(r, &ki)| (dot(r, v) - ki).abs() <= TABLE_CAP_ACTIVE_ROW)
                .collect()
        })
        .collect();
    let unit: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| {
            let norm = dot(r, r).sqrt();
            r.iter().map(|a| a / norm).collect()
        })
        .collect();
    for i in 0..rows.len() {
        for j in i + 1..rows.len() {
            // A ridge: the two facets share at least nz − 1 vertices.
            let shared = active.iter().filter(|a| a[i] && a[j]).count();
            if shared + 1 < nz {
                continue;
            }
            let sum: Vec<f64> = unit[i].iter().zip(&unit[j]).map(|(a, b)| a + b).collect();
            let norm = dot(&sum, &sum).sqrt();
            if norm.is_nan() || norm <= TABLE_CAP_ACTIVE_ROW {
                continue;
            }
            // A unit slop on both rows moves the ridge by (n̂_i + n̂_j) / (1 + n̂_i·n̂_j).
            let c = dot(&unit[i], &unit[j]);
            let moved = sum.iter().fold(0.0f64, |m, x| m.max(x.abs())) / (1.0 + c);
            if moved <= TABLE_CAP_AMPLIFICATION {
                continue;
            }
            let n: Vec<f64> = sum.iter().map(|x| x / norm).collect();
            let top = vertices
                .iter()
                .map(|w| dot(&n, w))
                .fold(f64::NEG_INFINITY, f64::max);
            out.h.extend_from_slice(&n);
            out.k.push(top);
        }
    }
}

/// Whether a unit slop on the `nz` active rows moves the vertex by more than
/// [`TABLE_CAP_AMPLIFICATION`] (a singular system counts as sharp).
fn sharp(rows: &[Vec<f64>], active: &[usize], nz: usize) -> bool {
    let m: Vec<f64> = active.iter().flat_map(|&i| rows[i].clone()).collect();
    let ones: Vec<f64> = active
        .iter()
        .map(|&i| dot(&rows[i], &rows[i]).sqrt())
        .collect();
    match solve_square(m, ones, nz, TABLE_CAP_ACTIVE_ROW) {
        Some(d) => d.iter().any(|x| x.abs() > TABLE_CAP_AMPLIFICATION),
        None => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sliver triangle (a 0.1° tip at the origin, pointing along −x) and a unit square.
    fn sliver() -> Region {
        let t = 0.1f64.to_radians() / 2.0;
        // Rows of unit norm: the two long sides through the origin and the far side x ≤ 1.
        Region {
            h: vec![-t.sin(), t.cos(), -t.sin(), -t.cos(), 1.0, 0.0],
            k: vec![0.0, 0.0, 1.0],
            law: 0,
            value: None,
        }
    }

    fn farthest_enlarged_vertex(region: &Region, slop: f64) -> f64 {
        let rows: Vec<Vec<f64>> = region.h.chunks(2).map(<[f64]>::to_vec).collect();
        let enlarged = HPolytope::new(rows, region.k.iter().map(|k| k + slop).collect());
        enlarged
            .vertices()
            .unwrap()
            .iter()
            .map(|v| (-v[0]).max(0.0))
            .fold(0.0, f64::max)
    }

    #[test]
    fn the_tip_of_a_sliver_is_capped_and_the_region_kept() {
        let region = sliver();
        let capped = capped(&region, 2).unwrap();
        // One cap (at the tip; the two right-hand corners are blunt), of unit norm, along
        // the tip's bisector −x, through the tip.
        assert_eq!(capped.k.len(), 4, "{capped:?}");
        let cap = &capped.h[6..8];
        assert!(
            (cap[0] + 1.0).abs() < 1e-12 && cap[1].abs() < 1e-12,
            "{cap:?}"
        );
        assert!(capped.k[3].abs() < 1e-12);
        // The region is the same: every vertex of the original satisfies the cap.
        let rows: Vec<Vec<f64>> = region.h.chunks(2).map(<[f64]>::to_vec).collect();
        for v in HPolytope::new(rows, region.k.clone()).vertices().unwrap() {
            assert!(dot(cap, &v) <= capped.k[3] + 1e-12);
        }
        // A slop of 1e-5 reaches 1e-5 / sin(0.05°) = 1.1e-2 beyond the tip without the cap,
        // and the slop itself with it.
        let before = farthest_enlarged_vertex(&region, 1e-5);
        let after = farthest_enlarged_vertex(&capped, 1e-5);
        assert!(before > 1e-2, "{before}");
        assert!(after <= 1.0001e-5, "{after}");
    }

    #[test]
    fn a_thin_wedge_in_three_dimensions_gets_a_cap_on_its_ridge() {
        // The wedge 0 <= x <= 1, |y| <= x·tan(0.05°), |z| <= 1: its ridge is the z-axis
        // segment, where two facets meet at 0.1°; its vertices are not sharp in z.
        let t = 0.05f64.to_radians();
        let region = Region {
            h: vec![
                -t.sin(),
                t.cos(),
                0.0,
                -t.sin(),
                -t.cos(),
                0.0,
                1.0,
                0.0,
                0.0,
                0.0,
                0.0,
                1.0,
                0.0,
                0.0,
                -1.0,
            ],
            k: vec![0.0, 0.0, 1.0, 1.0, 1.0],
            law: 0,
            value: None,
        };
        let capped = capped(&region, 3).unwrap();
        let rows = |r: &Region| -> Vec<Vec<f64>> { r.h.chunks(3).map(<[f64]>::to_vec).collect() };
        // Every vertex of the region satisfies every cap: the region is the same.
        for v in HPolytope::new(rows(&region), region.k.clone())
            .vertices()
            .unwrap()
        {
            for (cap, k) in rows(&capped).iter().zip(&capped.k).skip(region.k.len()) {
                assert!(dot(cap, &v) <= k + 1e-12, "{cap:?} {k} at {v:?}");
            }
        }
        // A slop of 1e-5 reaches 1e-5 / sin(0.05°) = 1.1e-2 behind the ridge (−x) without
        // the cap, the slop itself (times √2 at most) with it.
        let behind = |r: &Region| {
            HPolytope::new(rows(r), r.k.iter().map(|k| k + 1e-5).collect())
                .vertices()
                .unwrap()
                .iter()
                .map(|v| (-v[0]).max(0.0))
                .fold(0.0, f64::max)
        };
        assert!(behind(&region) > 1e-2, "{}", behind(&region));
        assert!(behind(&capped) <= 1.5e-5, "{}", behind(&capped));
    }

    #[test]
    fn a_square_gets_no_cap() {
        let square = Region {
            h: vec![1.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, -1.0],
            k: vec![1.0, 1.0, 1.0, 1.0],
            law: 0,
            value: None,
        };
        assert_eq!(capped(&square, 2).unwrap().k.len(), 4);
    }
}
