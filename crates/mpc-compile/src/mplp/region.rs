//! The critical region of an optimal basis: under its law `z = K x + k` every other
//! LP row becomes a row `(G_j K − S_j) x <= w_j − G_j k` in the parameter, and the
//! region is what these rows cut out of the domain. Two parameters: a polygon
//! clipped row by row; other dimensions: an incremental double description. Both
//! run the same loop ([`InternalForm::region_and_box`]); [`RegionShape`] is what differs.

use super::form::InternalForm;
use super::screening::forms_hold_at;
use super::CriticalRegion;
use crate::dense::dot;
use crate::geometry::{DoubleDescription, EdgeSource, HPolytope, Polygon};
use crate::tolerances::{MPLP_ROW_ZERO, REGION_REDUNDANCY, REGION_ROW_SLACK, REGION_VERTEX_TIGHT};

/// Bounding box `(lo, hi)` of a polytope.
pub(crate) type BoundingBox = (Vec<f64>, Vec<f64>);

/// The starting polygon of the 2-D region construction (None in other dimensions).
pub(super) fn domain_polygon(domain: &HPolytope, lo: &[f64], hi: &[f64]) -> Option<Polygon> {
    (lo.len() == 2).then(|| {
        let reach = lo.iter().chain(hi).fold(1.0f64, |r, v| r.max(v.abs()));
        Polygon::from_polytope(domain, 2.0 * reach, REGION_REDUNDANCY)
    })
}

impl InternalForm {
    /// Critical region of a basis inside `domain`, with its law.
    pub(super) fn region(
        &self,
        basis: &[usize],
        x0: &[f64],
        domain: &HPolytope,
        domain_box: &BoundingBox,
        domain_polygon: Option<&Polygon>,
    ) -> Option<CriticalRegion> {
        self.region_and_box(basis, x0, domain, domain_box, domain_polygon)
            .map(|(region, _)| region)
    }

    /// [`Self::region`] with the region's bounding box when its construction
    /// computed it (in more than two dimensions), so that it is not computed again.
    pub(super) fn region_and_box(
        &self,
        basis: &[usize],
        x0: &[f64],
        domain: &HPolytope,
        domain_box: &BoundingBox,
        domain_polygon: Option<&Polygon>,
    ) -> Option<(CriticalRegion, Option<BoundingBox>)> {
        let (gain, offset) = self.law(basis)?;
        // Column `col` of K, contiguous: the row loop is the hot spot.
        let gain_columns: Vec<Vec<f64>> = (0..self.nx)
            .map(|col| gain.iter().map(|krow| krow[col]).collect())
            .collect();
        let mut cut = RegionRows::default();
        // Screened groups whose generators hold at x0 wait: once the rows of the
        // others have cut out a smaller set, most are seen to hold on all of it.
        let mut waiting: Vec<(usize, Vec<f64>, Vec<f64>)> = Vec::new();
        for (si, seg) in self.screen.segments().iter().enumerate() {
            if !seg.generators.is_empty() {
                let (coeff, rhs) =
                    self.screen
                        .forms_along_law(seg.generators.clone(), &gain_columns, &offset);
                if forms_hold_at(&coeff, &rhs, &[x0]) {
                    waiting.push((si, coeff, rhs));
                    continue;
                }
            }
            self.push_region_rows(
                seg.rows.clone(),
                basis,
                &gain_columns,
                &offset,
                domain_box,
                &mut cut,
            )?;
        }
        // Screened groups left waiting are read only where their generators fail at
        // some vertex of what the other rows cut out.
        let mut shape = match domain_polygon {
            Some(start) => RegionShape::Polygon(start.clone()),
            None => RegionShape::from_domain(domain, domain_box, x0),
        };
        shape.cut_by(&cut, 0);
        for (si, coeff, rhs) in &waiting {
            if shape.is_empty() {
                return None;
            }
            if forms_hold_at(coeff, rhs, &shape.vertices()) {
                continue;
            }
            let first = cut.len();
            let rows = self.screen.segments()[*si].rows.clone();
            self.push_region_rows(rows, basis, &gain_columns, &offset, domain_box, &mut cut)?;
            shape.cut_by(&cut, first);
        }
        let (poly, region_box) = shape.facets(&cut, domain)?;
        let (value_a, value_b) = self.value_of_law(&gain, &offset);
        let region = CriticalRegion {
            a: poly.a,
            b: poly.b,
            gain,
            offset,
            value_a,
            value_b,
            basis: basis.to_vec(),
        };
        Some((region, region_box))
    }

    /// Appends to `cut` the region rows of LP rows `rows` (basis rows excluded) under
    /// the law `z = K x + k`: slack_j(x) = w_j + S_j x − G_j (K x + k) >= 0, i.e.
    /// (G_j K − S_j) x <= w_j − G_j k, normalised. Rows strictly slack on the whole
    /// domain box are left out. None if a row is violated for every x.
    fn push_region_rows(
        &self,
        rows: std::ops::Range<usize>,
        basis: &[usize],
        gain_columns: &[Vec<f64>],
        offset: &[f64],
        domain_box: &BoundingBox,
        cut: &mut RegionRows,
    ) -> Option<()> {
        let (lo, hi) = domain_box;
        let mut coeff = vec![0.0; self.nx];
        for j in rows {
            if basis.contains(&j) {
                continue;
            }
            let gj = self.lp.row(j);
            for ((cv, column), sv) in coeff.iter_mut().zip(gain_columns).zip(self.s_row(j)) {
                *cv = dot(gj, column) - sv;
            }
            let rhs = self.w[j] - dot(gj, offset);
            let norm = coeff.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm <= MPLP_ROW_ZERO {
                if rhs < -REGION_ROW_SLACK {
                    return None; // basis infeasible everywhere
                }
                continue; // identically satisfied (structural degeneracy)
            }
            // Rows strictly slack on the whole domain box cannot shape the
            // region (which lies in the domain); skip them before allocating.
            let box_max: f64 = coeff
                .iter()
                .enumerate()
                .map(|(k, &v)| if v > 0.0 { v * hi[k] } else { v * lo[k] })
                .sum();
            if box_max < rhs - REGION_ROW_SLACK * norm {
                continue;
            }
            cut.a.extend(coeff.iter().map(|v| v / norm));
            cut.b.push(rhs / norm);
        }
        Some(())
    }
}

/// Normalised rows `a_i x <= b_i` cutting out a critical region (flat `a`).
#[derive(Default)]
pub(super) struct RegionRows {
    a: Vec<f64>,
    b: Vec<f64>,
}

impl RegionRows {
    fn len(&self) -> usize {
        self.b.len()
    }

    /// Clip a two-dimensional polygon by rows `first..`.
    fn clip(&self, polygon: &mut Polygon, first: usize) {
        for i in first..self.b.len() {
            polygon.clip(
                [self.a[2 * i], self.a[2 * i + 1]],
                self.b[i],
                EdgeSource::Row(i),
            );
        }
    }
}

/// What a region is cut out of, by the region rows in turn: the domain polygon (two
/// parameters; its edges name their rows) or the double description of the domain's
/// box cut by the domain rows (other dimensions; rows are added nearest to `x0`
/// first, and a row that no vertex violates costs one pass over the vertices).
enum RegionShape<'a> {
    Polygon(Polygon),
    Vertices {
        dd: DoubleDescription,
        x0: &'a [f64],
    },
}

impl<'a> RegionShape<'a> {
    /// The double description of the domain's box cut by the domain rows.
    fn from_domain(domain: &HPolytope, (lo, hi): &BoundingBox, x0: &'a [f64]) -> Self {
        let mut dd = DoubleDescription::from_box(lo, hi, REGION_VERTEX_TIGHT);
        for (a, &b) in domain.a.iter().zip(&domain.b) {
            dd.add(a.clone(), b);
        }
        Self::Vertices { dd, x0 }
    }

    /// Cut by rows `first..` of `cut`.
    fn cut_by(&mut self, cut: &RegionRows, first: usize) {
        match self {
            Self::Polygon(polygon) => cut.clip(polygon, first),
            Self::Vertices { dd, x0 } => {
                let nx = x0.len();
                let slack = |i: usize| cut.b[i] - dot(&cut.a[i * nx..(i + 1) * nx], x0);
                // Slacks computed once (not in the comparator); (slack, index) is
                // a total order, so the unstable sort gives the same order.
                let mut order: Vec<(f64, usize)> =
                    (first..cut.len()).map(|i| (slack(i), i)).collect();
                order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                for (_, i) in order {
                    dd.add(cut.a[i * nx..(i + 1) * nx].to_vec(), cut.b[i]);
                }
            }
        }
    }

    /// Nothing is left.
    fn is_empty(&self) -> bool {
        match self {
            Self::Polygon(polygon) => polygon.is_empty(),
            Self::Vertices { dd, .. } => dd.alive().next().is_none(),
        }
    }

    /// The vertices of what is left.
    fn vertices(&self) -> Vec<&[f64]> {
        match self {
            Self::Polygon(polygon) => polygon.vertices().iter().map(|v| &v[..]).collect(),
            Self::Vertices { dd, .. } => dd.alive().map(|g| &dd.generator(g).point[..]).collect(),
        }
    }

    /// The facets of what is left (polygon: its edges; double description: rows whose
    /// tight vertices span nx − 1 dimensions), with the vertices' bounding box where
    /// the double description has it; None if nothing is left.
    fn facets(
        self,
        cut: &RegionRows,
        domain: &HPolytope,
    ) -> Option<(HPolytope, Option<BoundingBox>)> {
        let (mut rows, mut rhs) = (Vec::new(), Vec::new());
        match self {
            Self::Polygon(polygon) => {
                if polygon.is_empty() {
                    return None;
                }
                for source in polygon.facets() {
                    match source {
                        EdgeSource::Row(i) => {
                            rows.push(cut.a[2 * i..2 * i + 2].to_vec());
                            rhs.push(cut.b[i]);
                        }
                        EdgeSource::Domain(k) => {
                            rows.push(domain.a[k].clone());
                            rhs.push(domain.b[k]);
                        }
                        EdgeSource::Enclosure => return None, // not reached: the domain is bounded
                    }
                }
                Some((HPolytope::new(rows, rhs), None))
            }
            Self::Vertices { dd, .. } => {
                let region_box = dd.vertex_box()?;
                for id in (0..dd.rows() as u32).filter(|&id| dd.is_facet(id)) {
                    let (a, b) = dd.row(id);
                    rows.push(a.clone());
                    rhs.push(*b);
                }
                Some((HPolytope::new(rows, rhs), Some(region_box)))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mplp::Mplp;

    /// `min z s.t. z >= x_k` for every k, over the box `[−1, 1]^nx`: `z = max_k x_k`.
    fn max_of(nx: usize) -> Mplp {
        let unit = |k: usize| (0..nx).map(|j| if j == k { -1.0 } else { 0.0 }).collect();
        let mut a_th = Vec::new();
        for k in 0..nx {
            let mut row = vec![0.0; nx];
            row[k] = 1.0;
            a_th.push(row.clone());
            row[k] = -1.0;
            a_th.push(row);
        }
        Mplp {
            c: vec![1.0],
            d: vec![],
            g: vec![vec![-1.0]; nx],
            w: vec![0.0; nx],
            s: (0..nx).map(unit).collect(),
            aeq: vec![],
            beq: vec![],
            seq: vec![],
            b_th: vec![1.0; 2 * nx],
            a_th,
        }
    }

    /// Rows of a polytope, sorted, for comparing two descriptions of one set.
    fn sorted_rows(p: &HPolytope) -> Vec<Vec<f64>> {
        let mut rows: Vec<Vec<f64>> =
            p.a.iter()
                .zip(&p.b)
                .map(|(a, &b)| a.iter().copied().chain([b]).collect())
                .collect();
        rows.sort_by(|u, v| u.partial_cmp(v).unwrap());
        rows
    }

    #[test]
    fn one_parameter_region_of_a_basis() {
        let p = max_of(1);
        let (form, _) = InternalForm::new(&p, None, 1e7);
        let domain = p.parameter_set();
        let bx = domain.bounding_box().unwrap();
        // z >= x active: z = x, on the whole interval (the box rows are slack there).
        let (region, region_box) = form
            .region_and_box(&[0], &[0.3], &domain, &bx, None)
            .unwrap();
        assert_eq!(
            (region.gain.clone(), region.offset.clone()),
            (vec![vec![1.0]], vec![0.0])
        );
        assert_eq!((region.value_a.clone(), region.value_b), (vec![1.0], 0.0));
        assert_eq!(region_box, Some((vec![-1.0], vec![1.0])));
        assert_eq!(
            sorted_rows(&region.polytope()),
            vec![vec![-1.0, 1.0], vec![1.0, 1.0]]
        );
    }

    #[test]
    fn two_parameter_region_is_the_same_by_polygon_and_by_double_description() {
        let p = max_of(2);
        let (form, _) = InternalForm::new(&p, None, 1e7);
        let domain = p.parameter_set();
        let bx = domain.bounding_box().unwrap();
        let polygon = domain_polygon(&domain, &bx.0, &bx.1);
        assert!(polygon.is_some());
        // Basis {z >= x1}: z = x1 where x1 >= x2, the triangle (−1,−1), (1,−1), (1,1).
        let x0 = [0.5, -0.2];
        let (by_polygon, no_box) = form
            .region_and_box(&[0], &x0, &domain, &bx, polygon.as_ref())
            .unwrap();
        let (by_dd, dd_box) = form.region_and_box(&[0], &x0, &domain, &bx, None).unwrap();
        assert!(no_box.is_none());
        assert_eq!(dd_box, Some((vec![-1.0, -1.0], vec![1.0, 1.0])));
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let expected = vec![vec![-s, s, 0.0], vec![0.0, -1.0, 1.0], vec![1.0, 0.0, 1.0]];
        for region in [&by_polygon, &by_dd] {
            let rows = sorted_rows(&region.polytope());
            assert_eq!(rows.len(), 3, "{rows:?}");
            for (got, want) in rows.iter().zip(&expected) {
                assert!(
                    got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-12),
                    "{rows:?}"
                );
            }
            assert_eq!(region.optimiser(&[0.7, 0.1]), vec![0.7]);
        }
        // A basis whose region misses the domain has none.
        let outside = InternalForm::new(&max_of(2), None, 1e7).0;
        let empty_domain = HPolytope::new(
            vec![
                vec![1.0, 0.0],
                vec![-1.0, 0.0],
                vec![0.0, 1.0],
                vec![0.0, -1.0],
                vec![1.0, -1.0],
            ],
            vec![1.0, 1.0, 1.0, 1.0, -0.5],
        );
        let ebx = empty_domain.bounding_box().unwrap();
        let epoly = domain_polygon(&empty_domain, &ebx.0, &ebx.1);
        assert!(outside
            .region(&[0], &[-0.5, 0.5], &empty_domain, &ebx, epoly.as_ref())
            .is_none());
        assert!(outside
            .region(&[0], &[-0.5, 0.5], &empty_domain, &ebx, None)
            .is_none());
    }
}
