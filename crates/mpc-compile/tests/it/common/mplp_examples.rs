//! Reference mpLPs of the integration tests and the benchmarks.
//!
//! A file of the tests, not a module of the library: the benchmarks include it with
//! `#[path = "../tests/it/common/mplp_examples.rs"] mod mplp_examples;`, which builds it from
//! the library's public `Mplp` alone (a cargo feature would put test data back into the
//! library's sources and into the feature set `cargo test --workspace` unifies).

use mpc_compile::mplp::Mplp;

/// Condensed MPC LP of the double integrator `A = [1 1; 0 1]`, `B = [0; 1]`,
/// `|x|∞ <= 5`, `|u| <= 1`, `Q = I`, `R = 1`, terminal weight `P = Q`, in epigraph
/// form, parameter `x_0` in the box `[-5, 5]²`.
///
/// Decision vector: `u_0..u_{N-1}`, then the state epigraphs (`t_{k,i}` per
/// component for the 1-norm, `t_k` for the ∞-norm, k = 0..N), then the input
/// epigraphs `r_0..r_{N-1}`. Value: `Σ_{k<N} ‖x_k‖ + |u_k|  +  ‖x_N‖`.
pub fn double_integrator_mpc(horizon: usize, one_norm: bool) -> Mplp {
    let n = horizon;
    let t_per_stage = if one_norm { 2 } else { 1 };
    let nt = t_per_stage * (n + 1);
    let nz = n + nt + n;
    let t_index = |k: usize, i: usize| n + k * t_per_stage + if one_norm { i } else { 0 };
    let r_index = |k: usize| n + nt + k;

    // x_k = Φ_k x_0 + Σ_{i<k} Γ_{k,i} u_i  with A^p = [1 p; 0 1], A^p B = [p; 1].
    let phi = |k: usize| [[1.0, k as f64], [0.0, 1.0]];
    let gamma = |k: usize, i: usize| {
        let p = (k - 1 - i) as f64;
        [p, 1.0]
    };

    let mut g = Vec::new();
    let mut w = Vec::new();
    let mut s = Vec::new();
    // State rows: for each k, component i, sign σ:  σ x_{k,i} ... as  coeff·u + σΦ x0.
    for k in 0..=n {
        for i in 0..2 {
            for sigma in [1.0, -1.0] {
                let mut urow = vec![0.0; nz];
                for (j, u) in urow.iter_mut().enumerate().take(k) {
                    *u = sigma * gamma(k, j)[i];
                }
                let srow: Vec<f64> = (0..2).map(|c| -sigma * phi(k)[i][c]).collect();
                // Epigraph: σ x_{k,i} <= t  ⇔  σΓu − t <= −σΦ x0.
                let mut erow = urow.clone();
                erow[t_index(k, i)] -= 1.0;
                g.push(erow);
                w.push(0.0);
                s.push(srow.clone());
                // State constraint for k >= 1: σ x_{k,i} <= 5.
                if k >= 1 {
                    g.push(urow);
                    w.push(5.0);
                    s.push(srow);
                }
            }
        }
    }
    for k in 0..n {
        for sigma in [1.0, -1.0] {
            let mut row = vec![0.0; nz];
            row[k] = sigma;
            g.push(row.clone());
            w.push(1.0);
            s.push(vec![0.0, 0.0]);
            row[r_index(k)] = -1.0;
            g.push(row);
            w.push(0.0);
            s.push(vec![0.0, 0.0]);
        }
    }
    let mut c = vec![0.0; nz];
    for v in c.iter_mut().skip(n) {
        *v = 1.0;
    }
    Mplp {
        c,
        d: Vec::new(),
        g,
        w,
        s,
        aeq: Vec::new(),
        beq: Vec::new(),
        seq: Vec::new(),
        a_th: vec![
            vec![1.0, 0.0],
            vec![-1.0, 0.0],
            vec![0.0, 1.0],
            vec![0.0, -1.0],
        ],
        b_th: vec![5.0; 4],
    }
}
