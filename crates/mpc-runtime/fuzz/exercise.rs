//! What one fuzz input exercises, shared by the libFuzzer target (`fuzz_targets/parse_eval.rs`)
//! and the stable-toolchain mutation driver (`crates/mpc-runtime/tests/it/fuzz_mutation.rs`):
//! any byte string must give a parse error or a table whose every entry point returns
//! without panicking, whatever z and θ are.

use mpc_runtime::Table;

/// Parses `data` and, when it is a table, calls every entry point on inputs steered by it.
pub fn exercise(data: &[u8]) {
    // The last bytes (when present) steer the evaluation inputs so that one
    // input exercises both the parser and the evaluator.
    let Ok(table) = Table::parse(data) else {
        return;
    };
    let d = table.dims();
    let mut z = [0.0f64; 32];
    let mut theta = [0.0f64; 32];
    for (i, v) in z.iter_mut().enumerate().take(d.nz) {
        let b = data
            .get(data.len().wrapping_sub(1 + i))
            .copied()
            .unwrap_or(0);
        *v = (f64::from(b) - 128.0) / 8.0;
    }
    let n = d.ntheta.max(1);
    for v in theta.iter_mut().take(d.ntheta) {
        *v = 1.0 / n as f64;
    }
    let mut u = [0.0f64; 32];
    let nz = d.nz.min(32);
    let nt = d.ntheta.min(32);
    let nu = d.nu.min(32);
    let _ = table.evaluate(&z[..nz], &theta[..nt], &mut u[..nu]);
    let _ = table.evaluate_with_fallback(&z[..nz], &theta[..nt], &mut u[..nu]);
    let _ = table.locate(&z[..nz]);
    let _ = table.locate_sequential(&z[..nz]);
    // Wrong lengths and non-finite inputs must be errors, not panics.
    let _ = table.evaluate(&z[..0], &theta[..nt], &mut u[..nu]);
    // Pieces (version 2): every partition, and θ at the vertices and at a byte-steered point.
    let _ = table.locate_piece(&theta[..nt]);
    for p in 0..table.piece_count().min(64) {
        let Some(part) = table.partition(p) else {
            continue;
        };
        let _ = part.locate(&z[..nz]);
        let _ = part.locate_sequential(&z[..nz]);
        let _ = part.least_violated(&z[..nz]);
        let _ = part.region(0).map(|r| r.value_at(&z[..nz]));
        let _ = part.monomial(0);
        let _ = part.tree_node(0);
        if let Some(v) = part.vertex(0) {
            let mut th = [0.0f64; 32];
            for (t, x) in th.iter_mut().zip(v.iter()) {
                *t = x;
            }
            let _ = table.locate_piece(&th[..nt]);
            let _ = table.evaluate(&z[..nz], &th[..nt], &mut u[..nu]);
        }
        let _ = table.approximation(p);
    }
    let _ = table.signature();
    if nt > 0 {
        let b = f64::from(data.first().copied().unwrap_or(0)) / 255.0;
        theta[0] = b;
        if nt > 1 {
            theta[1] = 1.0 - b;
            for v in theta.iter_mut().take(nt).skip(2) {
                *v = 0.0;
            }
        }
        let _ = table.evaluate_with_fallback(&z[..nz], &theta[..nt], &mut u[..nu]);
    }
    theta[0] = f64::NAN;
    let _ = table.evaluate(&z[..nz], &theta[..nt], &mut u[..nu]);
}
