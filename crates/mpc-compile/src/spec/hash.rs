//! Canonical serialisation and SHA-256 of a validated [`Problem`].
//!
//! Format (all integers u64 little-endian, all reals `f64::to_bits` little-endian,
//! `-0.0` written as `+0.0`), fields in this fixed order:
//!
//! 1. the 16 bytes `b"mpc-spec-hash-v1"`;
//! 2. `name` as length + UTF-8 bytes;
//! 3. `norm` as one byte (`1` = One, `0xFF` = Inf);
//! 4. `nz, nu, ntheta, nv, horizon, polya_degree, input_degree`;
//! 5. `vertex_penalty, cost_bound`;
//! 6. lists of matrices `a, b, e` (count, then each matrix), list of vectors `f`;
//! 7. polytopes `state_set, input_set, terminal_set` (matrix `a`, vector `b`);
//! 8. `disturbance_vertices` as a matrix;
//! 9. matrices `q, r, p`, vectors `z_ref, u_ref`;
//! 10. `exploration_box`: byte 0 if absent, else byte 1 and vectors lower, upper;
//! 11. only when the scheduling set is not the whole simplex with `split = 1`: the bytes
//!     `b"scheduling"`, the number of faces, each face as its length and its (ascending)
//!     vertex indices, then `split`;
//! 12. only with `[approximation]`: the bytes `b"approximation"`, `tolerance_abs`,
//!     `tolerance_rel` (reals) and `max_regions`; past two states (nz >= 3) then the bytes
//!     `b"approximate stages"`, `max_stage_pieces` and `max_set_facets` (and the bytes
//!     `b"merge fit"` with `merge = "fit"`);
//! 13. only with `[table] precision = "f32"`: the bytes `b"precision f32"` and
//!     `max_rounding_violation` (real).
//!
//! A vector is its length then its entries; a matrix is its row count, its column
//! count (0 without rows) then its entries row by row. Every part is length-prefixed,
//! so distinct problems give distinct byte strings. The hash therefore depends on
//! the validated data only, not on formatting, comments or `1` vs `1.0` in the file;
//! H-form sets enter after row normalisation.

use sha2::{Digest, Sha256};

use super::polytope::HPolytope;
use super::{Norm, Problem};

struct Writer(Sha256);

impl Writer {
    fn int(&mut self, n: usize) {
        self.0.update((n as u64).to_le_bytes());
    }
    fn real(&mut self, x: f64) {
        let x = if x == 0.0 { 0.0 } else { x };
        self.0.update(x.to_bits().to_le_bytes());
    }
    fn vector(&mut self, v: &[f64]) {
        self.int(v.len());
        v.iter().for_each(|&x| self.real(x));
    }
    fn matrix(&mut self, m: &[Vec<f64>]) {
        self.int(m.len());
        self.int(m.first().map_or(0, Vec::len));
        m.iter().flatten().for_each(|&x| self.real(x));
    }
    fn matrices(&mut self, ms: &[Vec<Vec<f64>>]) {
        self.int(ms.len());
        ms.iter().for_each(|m| self.matrix(m));
    }
    fn polytope(&mut self, p: &HPolytope) {
        self.matrix(&p.a);
        self.vector(&p.b);
    }
}

/// SHA-256 of the canonical serialisation described in the module docs.
pub(crate) fn canonical_hash(p: &Problem) -> [u8; 32] {
    let mut w = Writer(Sha256::new());
    w.0.update(b"mpc-spec-hash-v1");
    w.int(p.name.len());
    w.0.update(p.name.as_bytes());
    w.0.update([match p.norm {
        Norm::One => 1u8,
        Norm::Inf => 0xFF,
    }]);
    for n in [
        p.nz,
        p.nu,
        p.ntheta,
        p.nv,
        p.horizon,
        p.polya_degree,
        p.input_degree,
    ] {
        w.int(n);
    }
    w.real(p.vertex_penalty);
    w.real(p.cost_bound);
    w.matrices(&p.a);
    w.matrices(&p.b);
    w.matrices(&p.e);
    w.matrix(&p.f);
    w.polytope(&p.state_set);
    w.polytope(&p.input_set);
    w.polytope(&p.terminal_set);
    w.matrix(&p.disturbance_vertices);
    w.matrix(&p.q);
    w.matrix(&p.r);
    w.matrix(&p.p);
    w.vector(&p.z_ref);
    w.vector(&p.u_ref);
    match &p.exploration_box {
        None => w.0.update([0u8]),
        Some((lo, hi)) => {
            w.0.update([1u8]);
            w.vector(lo);
            w.vector(hi);
        }
    }
    // Appended only for a proper scheduling set, so that a spec without `[scheduling]` and
    // one declaring the whole simplex keep the hash (and the tables) of before.
    if !p.scheduling.is_whole(p.ntheta) {
        w.0.update(b"scheduling");
        w.int(p.scheduling.faces.len());
        for face in &p.scheduling.faces {
            w.int(face.len());
            face.iter().for_each(|&v| w.int(v));
        }
        w.int(p.scheduling.split);
    }
    if let Some(a) = &p.approximation {
        w.0.update(b"approximation");
        w.real(a.tolerance_abs);
        w.real(a.tolerance_rel);
        w.int(a.max_regions);
        // Appended only past two states, so that two-state specs keep their hash.
        if super::Approximation::approximates_stages(p.nz) {
            w.0.update(b"approximate stages");
            w.int(a.max_stage_pieces);
            w.int(a.max_set_facets);
            // Appended only for "fit", so that the specs of before keep their hash.
            if a.merge == super::FirstStageMerge::Fit {
                w.0.update(b"merge fit");
            }
        }
    }
    // Appended only for an f32 table, so that f64 specs keep their hash.
    if p.precision == mpc_runtime::Precision::F32 {
        w.0.update(b"precision f32");
        w.real(p.max_rounding_violation);
    }
    w.0.finalize().into()
}
