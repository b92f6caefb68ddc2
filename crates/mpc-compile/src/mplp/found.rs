//! The critical regions found so far during exploration, with the two lookups it
//! needs: by optimal basis, and "which region contains this point".
//!
//! The point lookup goes through a uniform grid over the parameter domain listing,
//! per cell, the regions whose bounding box meets the cell, instead of scanning
//! every region (the scan took 40 % of a 13 600-region UR5 solve). Candidates come
//! out in insertion order, so the first region that contains a point is the one a
//! linear scan finds: the grid changes speed, not results.

use std::collections::HashMap;

use super::CriticalRegion;
use crate::geometry::HPolytope;

/// Regions found so far, in output order.
pub(crate) struct FoundRegions {
    /// The regions, in the order found (the output order).
    pub regions: Vec<CriticalRegion>,
    /// Their polytopes (rows normalised), same order.
    pub polys: Vec<HPolytope>,
    /// Sorted optimal basis → region id.
    pub by_basis: HashMap<Vec<usize>, usize>,
    index: RegionIndex,
    min_radius: f64,
}

impl FoundRegions {
    /// Nothing found yet, over the parameter box `lo..hi`; regions whose inscribed
    /// ball is below `min_radius` are refused as lower-dimensional.
    pub(crate) fn new(lo: &[f64], hi: &[f64], min_radius: f64) -> Self {
        Self {
            regions: Vec::new(),
            polys: Vec::new(),
            by_basis: HashMap::new(),
            index: RegionIndex::new(lo, hi),
            min_radius,
        }
    }

    /// First region (in output order) containing `x` with margin `min_radius`.
    pub(crate) fn containing(&self, x: &[f64]) -> Option<usize> {
        // The stored (padded) bounding box first: a cell's candidates mostly only
        // overlap the cell, and two comparisons per coordinate reject them.
        self.index
            .candidates(x)
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| self.index.box_contains(i, x))
            .find(|&i| self.polys[i].contains_strictly(x, self.min_radius))
    }

    /// Add the region of the sorted basis `key`; None (nothing added) when it is
    /// lower-dimensional. `domain_box` bounds every region.
    pub(crate) fn add(
        &mut self,
        key: Vec<usize>,
        region: CriticalRegion,
        region_box: Option<(Vec<f64>, Vec<f64>)>,
        domain_box: &(Vec<f64>, Vec<f64>),
    ) -> Option<usize> {
        let poly = region.polytope();
        match poly.chebyshev_ball() {
            Some((_, r)) if r >= self.min_radius => {}
            _ => return None,
        }
        let id = self.regions.len();
        // `region_box`: the region's bounding box if its construction computed it.
        let (lo, hi) = region_box
            .or_else(|| poly.bounding_box())
            .unwrap_or_else(|| domain_box.clone());
        let pad = |v: &[f64], d: f64| -> Vec<f64> { v.iter().map(|x| x + d).collect() };
        let r = self.min_radius;
        self.index.insert(id as u32, &pad(&lo, -r), &pad(&hi, r));
        self.by_basis.insert(key, id);
        self.polys.push(poly);
        self.regions.push(region);
        Some(id)
    }
}

/// Cells of a new index (spread evenly over the dimensions).
const INITIAL_CELLS: f64 = 256.0;
/// The grid is refined (twice the resolution per dimension) when there are more
/// regions than this many per cell on average, up to [`MAX_CELLS`].
const REGIONS_PER_CELL: usize = 2;
/// Upper bound on the number of cells.
const MAX_CELLS: usize = 1 << 20;

/// Grid of region ids over a box, refined as regions accumulate.
pub(super) struct RegionIndex {
    lo: Vec<f64>,
    hi: Vec<f64>,
    width: Vec<f64>,
    resolution: usize,
    cells: Vec<Vec<u32>>,
    /// Every box inserted, by id (kept to re-insert on refinement).
    boxes: Vec<(Vec<f64>, Vec<f64>)>,
}

impl RegionIndex {
    /// An empty index over the box `lo..hi`.
    pub(crate) fn new(lo: &[f64], hi: &[f64]) -> Self {
        let nx = lo.len().max(1);
        let resolution = (INITIAL_CELLS.powf(1.0 / nx as f64).floor() as usize).max(1);
        let mut index = Self {
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            width: Vec::new(),
            resolution: 0,
            cells: Vec::new(),
            boxes: Vec::new(),
        };
        index.set_resolution(resolution);
        index
    }

    /// Empty grid of `resolution` cells per dimension; boxes are re-inserted by the caller.
    fn set_resolution(&mut self, resolution: usize) {
        self.resolution = resolution;
        self.width = self
            .lo
            .iter()
            .zip(&self.hi)
            // Guard, not a tolerance: a zero-width box still has a positive cell size.
            .map(|(l, h)| ((h - l) / resolution as f64).max(1e-300))
            .collect();
        self.cells = vec![Vec::new(); resolution.pow(self.lo.len() as u32)];
    }

    fn coordinate(&self, k: usize, x: f64) -> usize {
        let c = ((x - self.lo[k]) / self.width[k]).floor();
        if c.is_nan() || c < 0.0 {
            0
        } else {
            (c as usize).min(self.resolution - 1)
        }
    }

    /// Register region `id` (ids must be inserted in increasing order) with its
    /// bounding box `lo..hi`.
    pub(crate) fn insert(&mut self, id: u32, lo: &[f64], hi: &[f64]) {
        debug_assert_eq!(id as usize, self.boxes.len());
        self.boxes.push((lo.to_vec(), hi.to_vec()));
        let finer = self.cells.len() << self.lo.len();
        if self.boxes.len() > REGIONS_PER_CELL * self.cells.len() && finer <= MAX_CELLS {
            // Refine and re-insert everything in id order (candidate order is unchanged).
            self.set_resolution(2 * self.resolution);
            for id in 0..self.boxes.len() {
                let (lo, hi) = std::mem::take(&mut self.boxes[id]);
                self.mark(id as u32, &lo, &hi);
                self.boxes[id] = (lo, hi);
            }
        } else {
            self.mark(id, lo, hi);
        }
    }

    /// Add `id` to every cell the box `lo..hi` meets.
    /// Whether the box stored for `id` contains `x`.
    pub(crate) fn box_contains(&self, id: usize, x: &[f64]) -> bool {
        let (lo, hi) = &self.boxes[id];
        x.iter()
            .zip(lo.iter().zip(hi))
            .all(|(&v, (&l, &h))| l <= v && v <= h)
    }

    fn mark(&mut self, id: u32, lo: &[f64], hi: &[f64]) {
        let nx = self.lo.len();
        let first: Vec<usize> = (0..nx).map(|k| self.coordinate(k, lo[k])).collect();
        let last: Vec<usize> = (0..nx).map(|k| self.coordinate(k, hi[k])).collect();
        // Odometer over the cell range.
        let mut at = first.clone();
        loop {
            let cell = at
                .iter()
                .rev()
                .fold(0usize, |acc, &c| acc * self.resolution + c);
            self.cells[cell].push(id);
            let mut k = 0;
            loop {
                if k == nx {
                    return;
                }
                if at[k] < last[k] {
                    at[k] += 1;
                    break;
                }
                at[k] = first[k];
                k += 1;
            }
        }
    }

    /// Regions whose bounding box may contain `x`, in insertion order.
    pub(crate) fn candidates(&self, x: &[f64]) -> &[u32] {
        let cell = (0..self.lo.len()).rev().fold(0usize, |acc, k| {
            acc * self.resolution + self.coordinate(k, x[k])
        });
        &self.cells[cell]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random boxes: the candidates of a point are (in order) a superset of the boxes
    /// containing it, for 2, 3 and 4 dimensions, across a grid refinement.
    #[test]
    fn candidates_cover_every_box_containing_the_point() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for nx in 2..=4 {
            let lo = vec![-2.0; nx];
            let hi = vec![3.0; nx];
            let mut index = RegionIndex::new(&lo, &hi);
            let mut boxes = Vec::new();
            // Enough boxes to refine the grid once in every dimension tested.
            for id in 0..1500u32 {
                let a: Vec<f64> = (0..nx).map(|_| rng.random_range(-2.0..3.0)).collect();
                let b: Vec<f64> = a.iter().map(|v| v + rng.random_range(0.0..0.8)).collect();
                index.insert(id, &a, &b);
                boxes.push((a, b));
            }
            for _ in 0..2000 {
                let x: Vec<f64> = (0..nx).map(|_| rng.random_range(-2.5..3.5)).collect();
                let c = index.candidates(&x);
                assert!(c.windows(2).all(|w| w[0] < w[1]));
                for (id, (a, b)) in boxes.iter().enumerate() {
                    let inside = (0..nx).all(|k| a[k] <= x[k] && x[k] <= b[k]);
                    if inside {
                        assert!(c.contains(&(id as u32)), "box {id} missing at {x:?}");
                    }
                }
            }
        }
    }
}
