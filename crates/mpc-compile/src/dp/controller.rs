//! Assembly of the table content from the first-stage explicit solution.

use std::collections::HashMap;

use super::StageLayout;
use crate::controller::{AffineLaw, ExplicitController, Region};
use crate::mplp::MplpSolution;
use crate::spec::Problem;
use crate::tolerances::TABLE_REGION_MEMBERSHIP;

/// Regions of the first-stage solution with their `u_α` laws; identical laws are
/// shared. Region order is the mpLP output order (the tie rule).
pub(crate) fn controller_from_first_stage(
    problem: &Problem,
    layout: &StageLayout,
    solution: &MplpSolution,
) -> ExplicitController {
    let nz = problem.nz;
    let nu = problem.nu;
    let n_mono = layout.n_mono();
    let mut laws: Vec<AffineLaw> = Vec::new();
    let mut law_index: HashMap<Vec<u64>, usize> = HashMap::new();
    let mut regions = Vec::with_capacity(solution.regions.len());
    for cr in &solution.regions {
        let mut f = Vec::with_capacity(n_mono * nu * nz);
        let mut g = Vec::with_capacity(n_mono * nu);
        for a in 0..n_mono {
            for i in 0..nu {
                let var = layout.u(a, i);
                f.extend_from_slice(&cr.gain[var]);
                g.push(cr.offset[var]);
            }
        }
        // Canonicalise -0.0 so that equal laws share one entry deterministically.
        let key: Vec<u64> = f
            .iter()
            .chain(&g)
            .map(|v| if *v == 0.0 { 0 } else { v.to_bits() })
            .collect();
        let law = *law_index.entry(key).or_insert_with(|| {
            laws.push(AffineLaw { f, g });
            laws.len() - 1
        });
        regions.push(Region {
            h: cr.a.iter().flatten().copied().collect(),
            k: cr.b.clone(),
            law,
            value: Some((cr.value_a.clone(), cr.value_b)),
        });
    }
    ExplicitController {
        nz,
        nu,
        ntheta: problem.ntheta,
        degree: problem.input_degree,
        monomials: layout.monomials.clone(),
        a_vertices: problem
            .a
            .iter()
            .map(|m| m.iter().flatten().copied().collect())
            .collect(),
        f_vertices: problem.f.clone(),
        laws,
        regions,
        region_tolerance: TABLE_REGION_MEMBERSHIP,
        spec_hash: problem.canonical_hash(),
    }
}
