//! Offline construction of the binary point-location tree (Tøndel, Johansen & Bemporad 2003
//! style) stored in the table's tree sections.
//!
//! Each internal node splits on a hyperplane `a'ẑ <= b` taken from the region facets; each
//! leaf lists, in table order, every region that can contain a point of the leaf cell. The
//! runtime checks a leaf's candidates in order with the table tolerance, so the tree answer
//! equals the sequential answer provided no region that can contain a point of the cell is
//! left out. To make "can contain" robust to floating point (in the runtime's dot products
//! and in the LP solver), a region is dropped from a cell only when the LP
//! `{H_r ẑ <= k_r + tol + δ‖h‖} ∩ {cell halfspaces relaxed by δ}` is reported infeasible,
//! with `δ = margin · (1 + scale)` far above both rounding errors (about 1e-13 relative) and
//! the LP tolerance (1e-9): a point accepted by the runtime satisfies that system with slack
//! of about δ in every row, which no LP solver reports as infeasible.

use std::collections::BTreeSet;

use mpc_runtime::{Table, TableError, MAX_TREE_DEPTH};

use super::{ExplicitController, TableWriteError};
use crate::lp::simplex::{solve_boxed, SimplexOptions, SimplexOutcome};
use crate::options::{at_least_one, positive, OptionsError};
use crate::tolerances::{POLYTOPE_ROW_ZERO, TABLE_TREE_MARGIN, TABLE_TREE_MARGIN_F32};

/// Box |ẑ_i| ≤ TREE_LP_BIG that starts the simplex (regions lie in the bounded exploration
/// box, far inside it); an optimum on this box means "unbounded" for the bounding boxes.
const TREE_LP_BIG: f64 = 1e7;

/// Tuning of [`build_tree`].
#[derive(Clone, Debug, PartialEq)]
pub struct TreeOptions {
    /// Maximum depth (at most `mpc_runtime::MAX_TREE_DEPTH`).
    pub max_depth: usize,
    /// A node with at most this many candidates becomes a leaf.
    pub max_leaf: usize,
    /// Relative safety margin δ/(1 + scale), see the module documentation.
    pub margin: f64,
    /// At most this many candidate hyperplanes are scored per node (a deterministic,
    /// evenly spaced subset when there are more).
    pub max_candidate_planes: usize,
    /// Split candidates tried exactly (with LPs) per node before giving up and making a leaf.
    pub tries: usize,
    /// Upper bound on the node count; past it, remaining nodes become leaves.
    pub max_nodes: usize,
    /// Round every split plane to `f32` before it splits (an `f32` table stores them so; the
    /// cells are then the ones the runtime sees).
    pub planes_f32: bool,
}

impl TreeOptions {
    /// Checks every field: `max_depth` at most the runtime's `MAX_TREE_DEPTH`, `margin` finite
    /// and > 0, `max_candidate_planes` and `tries` at least 1 (`max_leaf` and `max_nodes` may
    /// be 0: every node a leaf).
    ///
    /// # Examples
    ///
    /// ```
    /// use mpc_compile::table::TreeOptions;
    ///
    /// let bad = TreeOptions { max_depth: 1000, ..TreeOptions::default() };
    /// assert!(bad.validate().unwrap_err().to_string().starts_with("TreeOptions.max_depth = 1000"));
    /// ```
    pub fn validate(&self) -> Result<(), OptionsError> {
        const S: &str = "TreeOptions";
        if self.max_depth > MAX_TREE_DEPTH {
            return Err(OptionsError::new(
                S,
                "max_depth",
                self.max_depth,
                "at most the runtime's MAX_TREE_DEPTH",
            ));
        }
        positive(S, "margin", self.margin)?;
        at_least_one(S, "max_candidate_planes", self.max_candidate_planes as u64)?;
        at_least_one(S, "tries", self.tries as u64)
    }

    /// The options for an `f32` table: planes rounded to `f32`, and the margin
    /// [`TABLE_TREE_MARGIN_F32`], above the `f32` round-off of the runtime's dot products.
    pub(crate) fn for_f32(&self) -> TreeOptions {
        TreeOptions {
            margin: self.margin.max(TABLE_TREE_MARGIN_F32),
            planes_f32: true,
            ..self.clone()
        }
    }
}

impl Default for TreeOptions {
    fn default() -> Self {
        TreeOptions {
            max_depth: 40,
            max_leaf: 1,
            margin: TABLE_TREE_MARGIN,
            max_candidate_planes: 256,
            tries: 4,
            max_nodes: 1 << 20,
            planes_f32: false,
        }
    }
}

/// One node in preorder; mirrors the runtime's `TreeNode`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TreeNode {
    /// Internal node: split on `planes[plane]`: `left` if `a'ẑ <= b`, else `right`.
    Internal {
        /// Index into [`PointLocationTree::planes`].
        plane: usize,
        /// Left child (always this node's index + 1).
        left: usize,
        /// Right child (first node after the left subtree).
        right: usize,
    },
    /// Candidates `leaves[first .. first + count]`.
    Leaf {
        /// First entry in [`PointLocationTree::leaves`].
        first: usize,
        /// Number of candidates.
        count: usize,
    },
}

/// The tree as flat arrays in the table's order (preorder nodes, planes in the order of the
/// internal nodes, leaf entries in the order of the leaves).
#[derive(Clone, Debug, PartialEq)]
pub struct PointLocationTree {
    /// Nodes in preorder; node 0 is the root.
    pub nodes: Vec<TreeNode>,
    /// Split hyperplanes `(a, b)`, `a` of unit 2-norm.
    pub planes: Vec<(Vec<f64>, f64)>,
    /// Candidate region indices of all leaves, each list strictly increasing.
    pub leaves: Vec<u32>,
    /// Edges on the longest root-to-leaf path.
    pub depth: usize,
}

/// Size figures of a tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TreeSummary {
    /// All nodes.
    pub nodes: usize,
    /// Leaves.
    pub leaves: usize,
    /// Depth.
    pub depth: usize,
    /// Total candidates over all leaves.
    pub leaf_entries: usize,
    /// Largest leaf.
    pub max_leaf: usize,
    /// Bytes of the three tree sections.
    pub bytes: usize,
    /// `bytes / regions`.
    pub bytes_per_region: f64,
}

impl PointLocationTree {
    /// Size figures for a controller with `nz` states and `regions` regions.
    pub fn summary(&self, nz: usize, regions: usize) -> TreeSummary {
        let mut leaves = 0;
        let mut max_leaf = 0;
        for n in &self.nodes {
            if let TreeNode::Leaf { count, .. } = n {
                leaves += 1;
                max_leaf = max_leaf.max(*count);
            }
        }
        let bytes = self.nodes.len() * mpc_runtime::format::NODE_LEN
            + self.planes.len() * (nz + 1) * 8
            + self.leaves.len() * 4;
        TreeSummary {
            nodes: self.nodes.len(),
            leaves,
            depth: self.depth,
            leaf_entries: self.leaves.len(),
            max_leaf,
            bytes,
            bytes_per_region: bytes as f64 / regions.max(1) as f64,
        }
    }
}

/// A halfspace `a'x <= b` with `a` of unit norm.
#[derive(Clone, Debug)]
struct Half {
    a: Vec<f64>,
    b: f64,
}

struct Builder<'c> {
    c: &'c ExplicitController,
    opts: &'c TreeOptions,
    /// Absolute margin δ.
    delta: f64,
    /// Per region: enlarged rows `(h, k + tol + δ‖h‖)`.
    rows: Vec<(Vec<Vec<f64>>, Vec<f64>)>,
    /// Per region: bounding box of the enlarged region (±inf when unbounded).
    boxes: Vec<(Vec<f64>, Vec<f64>)>,
    out: PointLocationTree,
    lp_count: usize,
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Whether `ray` (multipliers of the rows `a x <= b`, then of the box rows `±x_i <= big`, as
/// the simplex reports them) proves the system empty: with `ρ = Σ r_i a_i` (the box rows
/// included), every x in the box has `Σ r_i (a_i x) = ρ'x >= −‖ρ‖₁·big`, so `r'b` below that
/// contradicts `a x <= b`. The simplex's own claim of infeasibility is not enough: on
/// ill-conditioned rows it has reported an empty intersection of a region with a cell that
/// holds a point deep inside the region, and the tree then dropped the region there.
fn farkas_proves_empty(a: &[Vec<f64>], b: &[f64], ray: &[f64], big: f64) -> bool {
    let n = a.first().map_or(0, Vec::len);
    if ray.len() != a.len() + 2 * n || ray.iter().any(|r| !(r.is_finite() && *r >= 0.0)) {
        return false;
    }
    let mut rho = vec![0.0; n];
    let mut rhs = 0.0;
    for ((row, &bi), &r) in a.iter().zip(b).zip(ray) {
        for (x, &ai) in rho.iter_mut().zip(row) {
            *x += r * ai;
        }
        rhs += r * bi;
    }
    for (k, pair) in ray[a.len()..].chunks(2).enumerate() {
        rho[k] += pair[0] - pair[1];
        rhs += (pair[0] + pair[1]) * big;
    }
    let charge = rho.iter().map(|x| x.abs()).sum::<f64>() * big;
    rhs < -charge
}

/// A lower bound of `min c'x s.t. a x <= b, |x_i| <= big` that the multipliers of `opt`'s
/// basis prove: `λ >= 0` on the basis rows (the box rows past `a`), `ρ = c + Σ λ_r a_r`, and
/// `c'x >= −λ'b − ‖ρ‖₁·big` for every x of the set. None for a negative multiplier. The
/// simplex's own optimum is not used: on ill-conditioned rows it has reported a minimum of
/// z_3 of 1.2e6 for a region whose vertices have z_3 <= 4, and the region's box then left it
/// out of cells it meets.
fn dual_lower_bound(
    c: &[f64],
    a: &[Vec<f64>],
    b: &[f64],
    opt: &crate::lp::simplex::OptimalBasis,
    big: f64,
) -> Option<f64> {
    let mut rho = c.to_vec();
    let mut bound = 0.0;
    for (&r, &l) in opt.basis.iter().zip(&opt.lambda) {
        if !(l.is_finite() && l >= -1e-12) {
            return None;
        }
        let l = l.max(0.0);
        if r < a.len() {
            for (x, &ai) in rho.iter_mut().zip(&a[r]) {
                *x += l * ai;
            }
            bound -= l * b[r];
        } else {
            let j = r - a.len();
            let (k, sign) = (j / 2, if j % 2 == 0 { 1.0 } else { -1.0 });
            rho[k] += l * sign;
            bound -= l * big;
        }
    }
    let charge = rho.iter().map(|x| x.abs()).sum::<f64>() * big;
    Some(bound - charge)
}

/// Range of `a'x` over the box `[lo, hi]`.
fn box_range(a: &[f64], lo: &[f64], hi: &[f64]) -> (f64, f64) {
    let mut min = 0.0;
    let mut max = 0.0;
    for ((&ai, &l), &h) in a.iter().zip(lo).zip(hi) {
        if ai == 0.0 {
            continue;
        }
        let (p, q) = (ai * l, ai * h);
        min += p.min(q);
        max += p.max(q);
    }
    (min, max)
}

impl<'c> Builder<'c> {
    fn new(c: &'c ExplicitController, opts: &'c TreeOptions) -> Self {
        let scale = c
            .regions
            .iter()
            .flat_map(|r| r.k.iter())
            .fold(0.0f64, |m, k| m.max(k.abs()));
        let delta = opts.margin * (1.0 + scale);
        let nz = c.nz;
        let rows: Vec<(Vec<Vec<f64>>, Vec<f64>)> = c
            .regions
            .iter()
            .map(|r| {
                let h: Vec<Vec<f64>> = r.h.chunks(nz).map(|x| x.to_vec()).collect();
                let k = h
                    .iter()
                    .zip(&r.k)
                    .map(|(row, k)| k + c.region_tolerance + delta * norm(row).max(1.0))
                    .collect();
                (h, k)
            })
            .collect();
        Builder {
            c,
            opts,
            delta,
            rows,
            boxes: Vec::new(),
            out: PointLocationTree {
                nodes: Vec::new(),
                planes: Vec::new(),
                leaves: Vec::new(),
                depth: 0,
            },
            lp_count: 0,
        }
    }

    /// `true` unless the LP proves `region ∩ cell` (both enlarged) empty.
    fn may_intersect(&mut self, r: usize, cell: &[Half]) -> bool {
        let nz = self.c.nz;
        let (h, k) = &self.rows[r];
        let mut a: Vec<Vec<f64>> = h.clone();
        let mut b: Vec<f64> = k.clone();
        for s in cell {
            a.push(s.a.clone());
            b.push(s.b + self.delta);
        }
        self.lp_count += 1;
        // Only a proven infeasibility (Farkas ray) drops the region; failures keep it.
        let (outcome, _) = solve_boxed(
            &vec![0.0; nz],
            &a,
            &b,
            TREE_LP_BIG,
            &SimplexOptions::default(),
        );
        let SimplexOutcome::Infeasible { ray } = outcome else {
            return true;
        };
        !farkas_proves_empty(&a, &b, &ray, TREE_LP_BIG)
    }

    /// Bounding boxes of the enlarged regions; `None` for regions proven empty.
    fn compute_boxes(&mut self) -> Vec<bool> {
        let nz = self.c.nz;
        let mut nonempty = Vec::with_capacity(self.rows.len());
        for r in 0..self.rows.len() {
            let (h, k) = &self.rows[r];
            let mut lo = vec![f64::NEG_INFINITY; nz];
            let mut hi = vec![f64::INFINITY; nz];
            let mut empty = false;
            for i in 0..nz {
                for sign in [1.0, -1.0] {
                    let mut cost = vec![0.0; nz];
                    cost[i] = sign;
                    self.lp_count += 1;
                    match solve_boxed(&cost, h, k, TREE_LP_BIG, &SimplexOptions::default()) {
                        (SimplexOutcome::Optimal(opt), false) => {
                            // The simplex's optimum is not trusted: the bound is the one its
                            // multipliers prove (weak duality), widened by δ.
                            let Some(value) = dual_lower_bound(&cost, h, k, &opt, TREE_LP_BIG)
                            else {
                                continue;
                            };
                            if sign > 0.0 {
                                lo[i] = value - self.delta;
                            } else {
                                hi[i] = -value + self.delta;
                            }
                        }
                        (SimplexOutcome::Infeasible { ray }, _)
                            if farkas_proves_empty(h, k, &ray, TREE_LP_BIG) =>
                        {
                            empty = true;
                        }
                        // On the start box (unbounded direction) or failed: no bound.
                        _ => {}
                    }
                }
            }
            nonempty.push(!empty);
            self.boxes.push((lo, hi));
        }
        nonempty
    }

    /// Distinct unit-norm facet hyperplanes of the candidates, sign-canonical, in a
    /// deterministic order.
    fn candidate_planes(&self, set: &[usize]) -> Vec<Half> {
        let mut seen = BTreeSet::new();
        let mut planes = Vec::new();
        for &r in set {
            let region = &self.c.regions[r];
            for (row, &k) in region.h.chunks(self.c.nz).zip(&region.k) {
                let n = norm(row);
                if n.is_nan() || n <= POLYTOPE_ROW_ZERO {
                    continue;
                }
                let mut a: Vec<f64> = row.iter().map(|x| x / n).collect();
                let mut b = k / n;
                // Canonical sign: first non-zero component positive (a plane and its
                // opposite split the same way).
                if a.iter().find(|x| **x != 0.0).is_some_and(|x| *x < 0.0) {
                    a.iter_mut().for_each(|x| *x = -*x);
                    b = -b;
                }
                if self.opts.planes_f32 {
                    a.iter_mut().for_each(|x| *x = f64::from(*x as f32));
                    b = f64::from(b as f32);
                }
                let key: Vec<u64> = a.iter().chain([&b]).map(|x| (x + 0.0).to_bits()).collect();
                if seen.insert(key) {
                    planes.push(Half { a, b });
                }
            }
        }
        let cap = self.opts.max_candidate_planes.max(1);
        if planes.len() > cap {
            let step = planes.len() as f64 / cap as f64;
            planes = (0..cap)
                .map(|i| planes[(i as f64 * step) as usize].clone())
                .collect();
        }
        planes
    }

    /// The region's box lies beyond the plane by more than the margins (its box is widened by
    /// δ, the cell relaxed by δ): it cannot meet the `a'x <= b` side. NaN never excludes.
    fn box_excludes_left(&self, min: f64, p: &Half) -> bool {
        min > p.b + 2.0 * self.delta
    }

    /// As [`Self::box_excludes_left`] for the `a'x >= b` side.
    fn box_excludes_right(&self, max: f64, p: &Half) -> bool {
        max < p.b - 2.0 * self.delta
    }

    /// Conservative box-based counts of candidates that may meet each side.
    fn box_score(&self, set: &[usize], p: &Half) -> (usize, usize) {
        let mut nl = 0;
        let mut nr = 0;
        for &r in set {
            let (lo, hi) = &self.boxes[r];
            let (min, max) = box_range(&p.a, lo, hi);
            if !self.box_excludes_left(min, p) {
                nl += 1;
            }
            if !self.box_excludes_right(max, p) {
                nr += 1;
            }
        }
        (nl, nr)
    }

    /// Exact (LP) candidate lists of both children of a split.
    fn split_sets(&mut self, set: &[usize], cell: &[Half], p: &Half) -> (Vec<usize>, Vec<usize>) {
        let left_half = Half {
            a: p.a.clone(),
            b: p.b,
        };
        let right_half = Half {
            a: p.a.iter().map(|x| -x).collect(),
            b: -p.b,
        };
        let mut left = Vec::new();
        let mut right = Vec::new();
        for &r in set {
            let (lo, hi) = &self.boxes[r];
            let (min, max) = box_range(&p.a, lo, hi);
            let mut cell_l = cell.to_vec();
            cell_l.push(left_half.clone());
            if !self.box_excludes_left(min, p) && self.may_intersect(r, &cell_l) {
                left.push(r);
            }
            let mut cell_r = cell.to_vec();
            cell_r.push(right_half.clone());
            if !self.box_excludes_right(max, p) && self.may_intersect(r, &cell_r) {
                right.push(r);
            }
        }
        (left, right)
    }

    fn leaf(&mut self, set: &[usize], depth: usize) {
        self.out.depth = self.out.depth.max(depth);
        self.out.nodes.push(TreeNode::Leaf {
            first: self.out.leaves.len(),
            count: set.len(),
        });
        self.out.leaves.extend(set.iter().map(|&r| r as u32));
    }

    fn build(&mut self, set: &[usize], cell: &mut Vec<Half>, depth: usize) {
        if set.len() <= self.opts.max_leaf
            || depth >= self.opts.max_depth
            || self.out.nodes.len() + 2 > self.opts.max_nodes
        {
            self.leaf(set, depth);
            return;
        }
        let mut scored: Vec<(usize, usize, usize, Half)> = self
            .candidate_planes(set)
            .into_iter()
            .enumerate()
            .map(|(i, p)| {
                let (nl, nr) = self.box_score(set, &p);
                (nl.max(nr), nl + nr, i, p)
            })
            .collect();
        scored.sort_by_key(|(worst, total, i, _)| (*worst, *total, *i));
        let mut chosen = None;
        for (_, _, _, p) in scored.into_iter().take(self.opts.tries.max(1)) {
            let (l, r) = self.split_sets(set, cell, &p);
            if l.len().max(r.len()) < set.len() {
                chosen = Some((p, l, r));
                break;
            }
        }
        let Some((p, l, r)) = chosen else {
            self.leaf(set, depth);
            return;
        };
        let me = self.out.nodes.len();
        let plane = self.out.planes.len();
        self.out.planes.push((p.a.clone(), p.b));
        self.out.nodes.push(TreeNode::Internal {
            plane,
            left: me + 1,
            right: 0,
        });
        cell.push(Half {
            a: p.a.clone(),
            b: p.b,
        });
        self.build(&l, cell, depth + 1);
        cell.pop();
        let right_index = self.out.nodes.len();
        if let TreeNode::Internal { right, .. } = &mut self.out.nodes[me] {
            *right = right_index;
        }
        cell.push(Half {
            a: p.a.iter().map(|x| -x).collect(),
            b: -p.b,
        });
        self.build(&r, cell, depth + 1);
        cell.pop();
    }
}

/// Builds the tree of a validated controller. Deterministic: same controller and options,
/// same tree. Regions whose enlarged polytope is empty appear in no leaf (the sequential
/// search cannot return them either).
pub fn build_tree(
    c: &ExplicitController,
    opts: &TreeOptions,
) -> Result<PointLocationTree, TableWriteError> {
    opts.validate()?;
    let mut b = Builder::new(c, opts);
    let nonempty = b.compute_boxes();
    let root: Vec<usize> = (0..c.regions.len()).filter(|&r| nonempty[r]).collect();
    b.build(&root, &mut Vec::new(), 0);
    Ok(b.out)
}

/// Reads the tree of a table back (for `inspect` and tests); `None` when it has none.
pub fn read_tree(bytes: &[u8]) -> Result<Option<PointLocationTree>, TableError> {
    let t = Table::parse(bytes)?;
    let Some(stats) = t.tree_stats() else {
        return Ok(None);
    };
    let missing = TableError::Overflow;
    let mut nodes = Vec::with_capacity(stats.nodes);
    for i in 0..stats.nodes {
        nodes.push(match t.tree_node(i).ok_or(missing)? {
            mpc_runtime::TreeNode::Internal { plane, left, right } => {
                TreeNode::Internal { plane, left, right }
            }
            mpc_runtime::TreeNode::Leaf { first, count } => TreeNode::Leaf { first, count },
            _ => return Err(missing),
        });
    }
    let mut planes = Vec::with_capacity(stats.internal_nodes);
    for p in 0..stats.internal_nodes {
        let (a, b) = t.tree_plane(p).ok_or(missing)?;
        planes.push((a.iter().collect(), b));
    }
    let leaves = t
        .tree_leaf(0, stats.leaf_entries)
        .ok_or(missing)?
        .iter()
        .collect();
    Ok(Some(PointLocationTree {
        nodes,
        planes,
        leaves,
        depth: stats.depth,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{AffineLaw, Region};

    /// A four-state simplex of a UR5 table (piece 2, region 721) whose z_3-maximum the simplex
    /// once reported as −1.2e6 (its vertices have z_3 in [1.495, 4.0]), with the region's
    /// rows as stored.
    fn sliver_prone() -> (Vec<Vec<f64>>, Vec<f64>) {
        let rows = vec![
            vec![
                0.665124614180646,
                3.801259158247014e-18,
                -0.7451261307930246,
                0.04895198484702557,
            ],
            vec![
                -0.43415106682737514,
                7.769283707479397e-17,
                -0.9002732214895895,
                -0.03195274387918159,
            ],
            vec![
                1.7421066256480098e-5,
                -0.14523385762409594,
                -0.9819081498293062,
                0.12150519163772053,
            ],
            vec![
                -1.754903218658561e-5,
                0.1463006686562144,
                0.9891207272812952,
                0.015372082009211233,
            ],
            vec![
                -1.6466615981912208e-8,
                -7.599379997726487e-17,
                0.996503267183032,
                -0.08355380597879696,
            ],
        ];
        let k = vec![
            0.8151984547373888,
            -2.6054145835461777,
            -1.5209169510917568,
            3.5898808453089446,
            2.7379651940806244,
        ];
        (rows, k)
    }

    #[test]
    fn the_boxes_contain_the_region_whatever_the_simplex_reports() {
        let (rows, k) = sliver_prone();
        let vertices = crate::geometry::HPolytope::new(rows.clone(), k.clone())
            .vertices()
            .expect("a simplex");
        let c = ExplicitController {
            nz: 4,
            nu: 1,
            ntheta: 1,
            degree: 0,
            monomials: vec![vec![0]],
            a_vertices: Vec::new(),
            f_vertices: Vec::new(),
            laws: vec![AffineLaw {
                f: vec![0.0; 4],
                g: vec![0.0],
            }],
            regions: vec![Region {
                h: rows.iter().flatten().copied().collect(),
                k: k.clone(),
                law: 0,
                value: None,
            }],
            region_tolerance: 1e-9,
            spec_hash: [0; 32],
        };
        let opts = TreeOptions::default();
        let mut b = Builder::new(&c, &opts);
        assert_eq!(b.compute_boxes(), vec![true]);
        let (lo, hi) = &b.boxes[0];
        for v in &vertices {
            for i in 0..4 {
                assert!(
                    lo[i] <= v[i] && v[i] <= hi[i],
                    "vertex {v:?} outside [{lo:?}, {hi:?}]"
                );
            }
        }
    }

    #[test]
    fn a_farkas_ray_proves_emptiness_only_when_it_does() {
        // x <= 0 and −x <= −1 (x >= 1): empty; ray (1, 1) on the rows, 0 on the box.
        let a = vec![vec![1.0], vec![-1.0]];
        let b = vec![0.0, -1.0];
        assert!(farkas_proves_empty(&a, &b, &[1.0, 1.0, 0.0, 0.0], 1e7));
        // The same multipliers on x <= 1, x >= 0 prove nothing.
        assert!(!farkas_proves_empty(
            &a,
            &[1.0, 0.0],
            &[1.0, 1.0, 0.0, 0.0],
            1e7
        ));
        // A ray with a residual: its charge at the box outweighs the gap.
        assert!(!farkas_proves_empty(
            &a,
            &b,
            &[1.0, 1.0 + 1e-6, 0.0, 0.0],
            1e7
        ));
        // Negative or non-finite multipliers, or a wrong length, prove nothing.
        assert!(!farkas_proves_empty(&a, &b, &[1.0, -1.0, 0.0, 0.0], 1e7));
        assert!(!farkas_proves_empty(
            &a,
            &b,
            &[f64::NAN, 1.0, 0.0, 0.0],
            1e7
        ));
        assert!(!farkas_proves_empty(&a, &b, &[1.0, 1.0], 1e7));
    }

    #[test]
    fn the_dual_bound_is_below_the_minimum() {
        // min x over 1 <= x <= 3: the simplex's basis proves x >= 1.
        let a = vec![vec![1.0], vec![-1.0]];
        let b = vec![3.0, -1.0];
        let (SimplexOutcome::Optimal(opt), false) =
            solve_boxed(&[1.0], &a, &b, 1e7, &SimplexOptions::default())
        else {
            panic!("optimal");
        };
        let bound = dual_lower_bound(&[1.0], &a, &b, &opt, 1e7).unwrap();
        assert!(
            (bound - 1.0).abs() < 1e-9 && bound <= 1.0 + 1e-12,
            "{bound}"
        );
        // A basis whose multipliers were tampered with gives a weaker bound, never a wrong one.
        let mut wrong = opt.clone();
        wrong.lambda.iter_mut().for_each(|l| *l *= 2.0);
        assert!(dual_lower_bound(&[1.0], &a, &b, &wrong, 1e7).unwrap() <= 1.0);
    }
}
