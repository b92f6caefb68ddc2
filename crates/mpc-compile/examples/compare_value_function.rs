//! Diagnostic: stage j = 1 of a spec solved twice, by its critical-region
//! partition and by the value-function exploration (`mplp::solve_value_function`);
//! prints both piece counts, the partition pieces missing among the value pieces,
//! and the largest difference of the max of the value pieces from the exact value at
//! every region's Chebyshev centre.
//!
//! `cargo run --release -p mpc-compile --example compare_value_function -- SPEC.toml`

use mpc_compile::dp::{terminal_cost_to_go, CostToGo, StageBuilder};
use mpc_compile::geometry::HPolytope;
use mpc_compile::mplp::{solve_screened, solve_value_function, MplpOptions};
use mpc_compile::spec::Problem;

fn max_of(pieces: &[(Vec<f64>, f64)], x: &[f64]) -> f64 {
    pieces
        .iter()
        .map(|(a, b)| a.iter().zip(x).map(|(u, v)| u * v).sum::<f64>() + b)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: compare_value_function SPEC.toml");
    let problem = Problem::from_file(std::path::Path::new(&path)).expect("spec");
    let options = MplpOptions::default();
    let state = HPolytope::new(problem.state_set.a.clone(), problem.state_set.b.clone())
        .remove_redundant(1e-9);
    let mut next: CostToGo = terminal_cost_to_go(&problem).expect("terminal");
    for stage in (1..problem.horizon).rev() {
        let lp = StageBuilder::new(&problem, stage, &next)
            .expect("stage")
            .build(&state)
            .expect("stage");
        let vf = solve_value_function(&lp.mplp, Some(&lp.screening), &options, &|_, _| {})
            .expect("value function");
        if stage > 1 {
            next = CostToGo {
                pieces: vf.pieces,
                feasible: vf.feasible_set,
            };
            continue;
        }
        let partition =
            solve_screened(&lp.mplp, Some(&lp.screening), &options, &|_, _| {}).expect("partition");
        println!(
            "stage {stage}: partition {} regions, {} pieces; value function {} epigraph vertices, {} pieces",
            partition.regions.len(),
            partition.value_pieces.len(),
            vf.vertices,
            vf.pieces.len()
        );
        let mut worst = 0.0f64;
        for r in &partition.regions {
            let Some((c, radius)) = r.polytope().chebyshev_ball() else {
                continue;
            };
            let exact = r.value(&c);
            let by_pieces = max_of(&vf.pieces, &c);
            let gap = (by_pieces - exact).abs() / (1.0 + exact.abs());
            if gap > 1e-9 {
                println!("  centre {c:?} (radius {radius:e}): pieces {by_pieces} vs exact {exact}");
            }
            worst = worst.max(gap);
        }
        println!("  largest relative gap at region centres: {worst:e}");
        let missing = partition
            .value_pieces
            .iter()
            .filter(|(a, b)| {
                let scale = 1.0 + b.abs() + a.iter().map(|v| v.abs()).sum::<f64>();
                !vf.pieces.iter().any(|(pa, pb)| {
                    (pb - b).abs() <= 1e-9 * scale
                        && pa.iter().zip(a).all(|(p, q)| (p - q).abs() <= 1e-9 * scale)
                })
            })
            .count();
        println!("  partition pieces not among the value pieces (1e-9): {missing}");
    }
}
