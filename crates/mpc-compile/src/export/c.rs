//! C99 code generation: a table becomes `PREFIX.h` / `PREFIX.c` with the data in `static
//! const` arrays and `PREFIX_evaluate`, which follows `mpc_runtime::Table::evaluate` step by
//! step and in the same floating-point operation order (so results agree to the last bit
//! unless the C compiler is told to reassociate or contract, which the file refuses).
//!
//! Output is deterministic: the text depends only on the table bytes, the prefix and the
//! crate version; doubles are printed with `%.17g` semantics ([`super::cfmt`]).

use std::fmt::Write as _;

use mpc_runtime::{TableError, THETA_TOL};

use super::cfmt::c_double_literal;
use crate::table::tree::{read_tree, PointLocationTree, TreeNode};
use crate::table::{read_back, ExplicitController};

/// Status codes returned by the generated `PREFIX_evaluate`, with their macro suffixes and
/// meanings; the runtime's `EvalError` maps onto them one to one (see [`status_of`]).
pub(crate) const STATUS_CODES: [(i32, &str, &str); 6] = [
    (0, "OK", "u and *region written"),
    (
        1,
        "OUTSIDE",
        "the state is outside every region (outside the feasible set); u unchanged",
    ),
    (
        2,
        "THETA_OFF_SIMPLEX",
        "theta has a component < -THETA_TOL or |sum - 1| > THETA_TOL; u unchanged",
    ),
    (
        3,
        "NONFINITE_INPUT",
        "z or theta contains NaN or an infinity; u unchanged",
    ),
    (
        4,
        "NONFINITE_RESULT",
        "zhat or u overflowed to a non-finite value; u unchanged",
    ),
    (5, "NULL_ARGUMENT", "z, theta or u is NULL; u unchanged"),
];

/// The extra status code of tables with scheduling pieces (format version 2).
pub(crate) const STATUS_OFF_SCHEDULING_SET: (i32, &str, &str) = (
    6,
    "THETA_OFF_SCHEDULING_SET",
    "theta is on the simplex but in no scheduling piece of the table; u unchanged",
);

/// The status code the generated C function returns for a runtime result (`None` for
/// errors the C interface cannot produce: wrong slice lengths and `Corrupt`).
pub fn status_of(result: &Result<mpc_runtime::Evaluation, mpc_runtime::EvalError>) -> Option<i32> {
    use mpc_runtime::EvalError as E;
    match result {
        Ok(_) => Some(0),
        Err(E::Outside { .. }) => Some(1),
        Err(E::ThetaOffSimplex { .. }) => Some(2),
        Err(E::NonFiniteInput { .. }) => Some(3),
        Err(E::NonFiniteResult { .. }) => Some(4),
        Err(E::ThetaOffSchedulingSet { .. }) => Some(6),
        Err(_) => None,
    }
}

/// The two generated files.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CSource {
    /// Contents of `PREFIX.h`.
    pub header: String,
    /// Contents of `PREFIX.c`.
    pub source: String,
}

/// Why a table could not be exported to C.
#[derive(Debug, thiserror::Error)]
pub enum ExportCError {
    /// The runtime's parser rejected the table.
    #[error("not a valid table: {0}")]
    Table(#[from] TableError),
    /// The prefix is not usable as a C identifier prefix.
    #[error("bad prefix '{0}': use a C identifier of at most 40 characters (letters, digits, '_', not starting with a digit or '__')")]
    BadPrefix(String),
    /// More regions than the `int *region` output can hold.
    #[error("{0} regions do not fit the C int region index")]
    TooManyRegions(usize),
}

/// Checks that `prefix` can start C identifiers: `[A-Za-z_][A-Za-z0-9_]*`, at most 40
/// characters, not reserved (`__…` or `_` followed by an upper-case letter).
pub(crate) fn check_prefix(prefix: &str) -> Result<(), ExportCError> {
    let bad = || ExportCError::BadPrefix(prefix.to_string());
    let mut chars = prefix.chars();
    let first = chars.next().ok_or_else(bad)?;
    if !(first.is_ascii_alphabetic() || first == '_') || prefix.len() > 40 {
        return Err(bad());
    }
    if !chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(bad());
    }
    let second = prefix.chars().nth(1);
    if first == '_' && second.is_some_and(|c| c == '_' || c.is_ascii_uppercase()) {
        return Err(bad());
    }
    Ok(())
}

/// Generates `PREFIX.h` and `PREFIX.c` for the table `bytes` (validated by the runtime). A
/// version-2 table (scheduling pieces) gets the piece location and one partition per piece
/// ([`super::c_pieces`]); a version-1 table the single partition.
pub fn export_c(bytes: &[u8], prefix: &str) -> Result<CSource, ExportCError> {
    check_prefix(prefix)?;
    if mpc_runtime::Table::parse(bytes)?.format_version() != mpc_runtime::format::FORMAT_VERSION {
        return super::c_pieces::export_c_pieces(bytes, prefix);
    }
    let c = read_back(bytes)?;
    let tree = read_tree(bytes)?;
    if c.regions.len() > i32::MAX as usize {
        return Err(ExportCError::TooManyRegions(c.regions.len()));
    }
    let g = Gen {
        c: &c,
        tree: tree.as_ref(),
        p: prefix,
        m: prefix.to_ascii_uppercase(),
        hash: crate::encoding::hex(&c.spec_hash),
    };
    Ok(CSource {
        header: g.header(),
        source: g.source(),
    })
}

struct Gen<'a> {
    c: &'a ExplicitController,
    tree: Option<&'a PointLocationTree>,
    /// Function and array prefix as given.
    p: &'a str,
    /// Macro prefix (upper case).
    m: String,
    hash: String,
}

/// Writes `name[len] = { ... }` with `per_line` values a line; C has no empty arrays, so an
/// empty one gets a single unused zero.
pub(super) fn array<T>(
    out: &mut String,
    ty: &str,
    name: &str,
    values: &[T],
    per_line: usize,
    fmt: impl Fn(&T) -> String,
) {
    let len = values.len().max(1);
    let _ = writeln!(out, "static const {ty} {name}[{len}] = {{");
    if values.is_empty() {
        out.push_str("    0 /* empty; never read */\n");
    }
    for line in values.chunks(per_line.max(1)) {
        let items: Vec<String> = line.iter().map(&fmt).collect();
        let _ = writeln!(out, "    {},", items.join(", "));
    }
    out.push_str("};\n\n");
}

pub(super) fn dbl(x: &f64) -> String {
    c_double_literal(*x)
}

pub(super) fn u32s(x: &u32) -> String {
    format!("{x}u")
}

impl Gen<'_> {
    fn header(&self) -> String {
        let (p, m, c) = (self.p, &self.m, self.c);
        let mut h = String::new();
        let _ = writeln!(
            h,
            "/* {p}.h: explicit LPV-MPC controller generated by mpc-compile export-c {}.\n \
             * Source table: format version {}, spec hash {}.\n \
             * Do not edit; regenerate from the table instead.\n */",
            env!("CARGO_PKG_VERSION"),
            mpc_runtime::format::FORMAT_VERSION,
            self.hash
        );
        let _ = writeln!(h, "#ifndef {m}_H_INCLUDED\n#define {m}_H_INCLUDED\n");
        let dims = [
            ("NZ", c.nz, "state dimension (length of z)"),
            ("NU", c.nu, "input dimension (length of u)"),
            (
                "NTHETA",
                c.ntheta,
                "scheduling parameters (length of theta)",
            ),
            ("DEGREE", c.degree, "degree of the law in theta"),
            ("MONOMIALS", c.monomials.len(), "monomials of that degree"),
            ("REGIONS", c.regions.len(), "critical regions"),
            ("LAWS", c.laws.len(), "distinct affine laws"),
        ];
        for (name, v, what) in dims {
            let _ = writeln!(h, "#define {m}_{name} {v} /* {what} */");
        }
        let _ = writeln!(
            h,
            "#define {m}_REGION_TOLERANCE {} /* zhat in region r iff H_r zhat - k_r <= this, row-wise */",
            c_double_literal(c.region_tolerance)
        );
        let _ = writeln!(
            h,
            "#define {m}_THETA_TOL {} /* accepted theta: every theta_i >= -THETA_TOL, |sum - 1| <= THETA_TOL */",
            c_double_literal(THETA_TOL)
        );
        let _ = writeln!(h, "#define {m}_SPEC_HASH \"{}\"\n", self.hash);
        h.push_str("/* Status codes of the evaluation function. */\n");
        for (code, name, what) in STATUS_CODES {
            let _ = writeln!(h, "#define {m}_{name} {code} /* {what} */");
        }
        let _ = writeln!(
            h,
            "\n#ifdef __cplusplus\nextern \"C\" {{\n#endif\n\n\
/* Evaluates the explicit controller at state z ({m}_NZ values) and measured scheduling\n \
* parameter theta ({m}_NTHETA values on the unit simplex), exactly as mpc-runtime's\n \
* Table::evaluate does:\n \
*   1. theta is checked against {m}_THETA_TOL, negative components are set to 0 and the\n \
*      result is divided by its sum;\n \
*   2. zhat = sum_j theta_j (A_j z + f_j);\n \
*   3. the region is the FIRST region in table order with H_r zhat - k_r <= {m}_REGION_TOLERANCE\n \
*      in every row, {};\n \
*   4. u = sum_alpha theta^alpha (F_alpha zhat + g_alpha) with the law of that region.\n \
* On {m}_OK, u ({m}_NU values) and *region (if region is not NULL) are written. On any other\n \
* status u is left unchanged and *region (if not NULL) is set to -1. No allocation, no\n \
* recursion, fixed stack use; the function is reentrant. */\n\
int {p}_evaluate(const double *z, const double *theta, double *u, int *region);\n\n\
#ifdef __cplusplus\n}}\n#endif\n\n#endif /* {m}_H_INCLUDED */",
            if self.tree.is_some() {
                "found through the point-location tree\n *      (which gives the same region as the sequential search)"
            } else {
                "found by sequential search"
            }
        );
        h
    }

    fn source(&self) -> String {
        let (p, m, c) = (self.p, &self.m, self.c);
        let mut s = String::new();
        let _ = writeln!(
            s,
            "/* {p}.c: generated by mpc-compile export-c {} (spec hash {}). Do not edit. */\n\n\
#include \"{p}.h\"\n\n#include <math.h> /* isfinite, isnan (macros; no libm needed) */\n#include <stddef.h>\n#include <stdint.h>\n\n\
/* Results equal the Rust runtime's bit for bit with IEEE double arithmetic in source order:\n \
* no -ffast-math, and no contraction of a*b+c into FMA (GCC contracts by default in GNU\n \
* mode on FMA targets; compile with -std=c99 or -ffp-contract=off). */\n\
#if defined(__FAST_MATH__)\n#error \"{p}.c must not be compiled with -ffast-math\"\n#endif\n\
#if defined(__clang__)\n#pragma STDC FP_CONTRACT OFF\n#endif\n",
            env!("CARGO_PKG_VERSION"),
            self.hash
        );
        let nz = c.nz;
        let a: Vec<f64> = c.a_vertices.concat();
        s.push_str("/* A_j, row-major, j = 0 .. NTHETA-1 */\n");
        array(&mut s, "double", &format!("{p}_a_vertices"), &a, nz, dbl);
        s.push_str("/* f_j */\n");
        array(
            &mut s,
            "double",
            &format!("{p}_f_vertices"),
            &c.f_vertices.concat(),
            nz,
            dbl,
        );
        s.push_str("/* exponent vectors alpha of the monomials, in law-block order */\n");
        array(
            &mut s,
            "uint32_t",
            &format!("{p}_monomials"),
            &c.monomials.concat(),
            c.ntheta,
            u32s,
        );
        let mut offsets = vec![0u32];
        for r in &c.regions {
            offsets.push(offsets[offsets.len() - 1] + r.k.len() as u32);
        }
        s.push_str("/* rows of region r are row_offsets[r] .. row_offsets[r+1]-1 */\n");
        array(
            &mut s,
            "uint32_t",
            &format!("{p}_row_offsets"),
            &offsets,
            8,
            u32s,
        );
        let h: Vec<f64> = c.regions.iter().flat_map(|r| r.h.iter().copied()).collect();
        let k: Vec<f64> = c.regions.iter().flat_map(|r| r.k.iter().copied()).collect();
        s.push_str("/* H (unit-norm rows, nz values a line) and k of all regions */\n");
        array(&mut s, "double", &format!("{p}_h"), &h, nz, dbl);
        array(&mut s, "double", &format!("{p}_k"), &k, 4, dbl);
        let laws: Vec<u32> = c.regions.iter().map(|r| r.law as u32).collect();
        array(
            &mut s,
            "uint32_t",
            &format!("{p}_region_law"),
            &laws,
            8,
            u32s,
        );
        s.push_str("/* F[law][monomial][nu][nz] and g[law][monomial][nu] */\n");
        let f: Vec<f64> = c.laws.iter().flat_map(|l| l.f.iter().copied()).collect();
        let g: Vec<f64> = c.laws.iter().flat_map(|l| l.g.iter().copied()).collect();
        array(&mut s, "double", &format!("{p}_law_f"), &f, nz, dbl);
        array(&mut s, "double", &format!("{p}_law_g"), &g, 4, dbl);
        if let Some(t) = self.tree {
            self.tree_arrays(&mut s, t);
        }
        let _ = writeln!(
            s,
            "static double {p}_dot(const double *a, const double *x)\n{{\n    \
    double s = 0.0;\n    size_t i;\n    for (i = 0; i < {m}_NZ; i++) {{\n        s += a[i] * x[i];\n    }}\n    return s;\n}}\n\n\
/* The runtime's membership test: every row has H_i zhat - k_i <= tol (NaN: not contained). */\n\
static int {p}_contains(size_t r, const double *zhat)\n{{\n    \
    size_t i;\n    for (i = {p}_row_offsets[r]; i < {p}_row_offsets[r + 1]; i++) {{\n        \
        double v = {p}_dot(&{p}_h[i * {m}_NZ], zhat) - {p}_k[i];\n        \
        if (isnan(v) || v > {m}_REGION_TOLERANCE) {{\n            return 0;\n        }}\n    }}\n    return 1;\n}}\n"
        );
        s.push_str(&self.locate());
        s.push_str(&self.evaluate());
        s
    }

    fn tree_arrays(&self, s: &mut String, t: &PointLocationTree) {
        let p = self.p;
        let mut words = Vec::with_capacity(4 * t.nodes.len());
        for n in &t.nodes {
            match *n {
                TreeNode::Internal { plane, left, right } => {
                    words.extend([0, plane as u32, left as u32, right as u32])
                }
                TreeNode::Leaf { first, count } => words.extend([1, first as u32, count as u32, 0]),
            }
        }
        let _ = writeln!(
            s,
            "/* point-location tree: {} nodes in preorder, [0, plane, left, right] or [1, first, count, 0] */",
            t.nodes.len()
        );
        array(s, "uint32_t", &format!("{p}_tree_nodes"), &words, 4, u32s);
        let planes: Vec<f64> = t
            .planes
            .iter()
            .flat_map(|(a, b)| a.iter().copied().chain([*b]))
            .collect();
        s.push_str("/* split planes a' then b: go left iff a'zhat <= b */\n");
        array(
            s,
            "double",
            &format!("{p}_tree_planes"),
            &planes,
            self.c.nz + 1,
            dbl,
        );
        s.push_str("/* candidate regions of the leaves, increasing within a leaf */\n");
        array(
            s,
            "uint32_t",
            &format!("{p}_tree_leaves"),
            &t.leaves,
            8,
            u32s,
        );
    }

    fn locate(&self) -> String {
        let (p, m) = (self.p, &self.m);
        let head = format!(
            "/* First region containing zhat (table order), -1 if none. */\nstatic long {p}_locate(const double *zhat)\n{{\n"
        );
        let body = match self.tree {
            None => format!(
                "    size_t r;\n    for (r = 0; r < {m}_REGIONS; r++) {{\n        if ({p}_contains(r, zhat)) {{\n            return (long)r;\n        }}\n    }}\n    return -1;\n"
            ),
            Some(t) => format!(
                "    /* Children follow parents, so a descent takes fewer than {nodes} steps. */\n    \
size_t n = 0, steps, c, first, count;\n    \
for (steps = 0; steps < {nodes}u && {p}_tree_nodes[4 * n] == 0u; steps++) {{\n        \
    const double *pl = &{p}_tree_planes[{p}_tree_nodes[4 * n + 1] * ({m}_NZ + 1)];\n        \
    n = {p}_dot(pl, zhat) <= pl[{m}_NZ] ? {p}_tree_nodes[4 * n + 2] : {p}_tree_nodes[4 * n + 3];\n    }}\n    \
if ({p}_tree_nodes[4 * n] != 1u) {{\n        return -1; /* cannot happen for a validated table */\n    }}\n    \
first = {p}_tree_nodes[4 * n + 1];\n    count = {p}_tree_nodes[4 * n + 2];\n    \
for (c = 0; c < count; c++) {{\n        size_t r = {p}_tree_leaves[first + c];\n        \
    if ({p}_contains(r, zhat)) {{\n            return (long)r;\n        }}\n    }}\n    return -1;\n",
                nodes = t.nodes.len()
            ),
        };
        format!("{head}{body}}}\n\n")
    }

    fn evaluate(&self) -> String {
        let (p, m) = (self.p, &self.m);
        format!(
            "int {p}_evaluate(const double *z, const double *theta, double *u, int *region)
{{
    double th[{m}_NTHETA];
    double zhat[{m}_NZ];
    double acc[{m}_NU];
    double mn, sum, dev, csum, w;
    size_t i, j, k, e, law;
    long r;

    if (region != NULL) {{
        *region = -1;
    }}
    if (z == NULL || theta == NULL || u == NULL) {{
        return {m}_NULL_ARGUMENT;
    }}
    for (i = 0; i < {m}_NZ; i++) {{
        if (!isfinite(z[i])) {{
            return {m}_NONFINITE_INPUT;
        }}
    }}
    for (i = 0; i < {m}_NTHETA; i++) {{
        if (!isfinite(theta[i])) {{
            return {m}_NONFINITE_INPUT;
        }}
    }}
    mn = theta[0];
    sum = 0.0;
    for (i = 0; i < {m}_NTHETA; i++) {{
        if (theta[i] < mn) {{
            mn = theta[i];
        }}
        sum += theta[i];
    }}
    dev = sum - 1.0;
    if (mn < -{m}_THETA_TOL || dev > {m}_THETA_TOL || -dev > {m}_THETA_TOL) {{
        return {m}_THETA_OFF_SIMPLEX;
    }}
    /* Renormalise: clamp at 0, divide by the sum (>= 1 - THETA_TOL > 0). */
    csum = 0.0;
    for (i = 0; i < {m}_NTHETA; i++) {{
        th[i] = theta[i] > 0.0 ? theta[i] : 0.0;
        csum += th[i];
    }}
    for (i = 0; i < {m}_NTHETA; i++) {{
        th[i] /= csum;
    }}
    for (i = 0; i < {m}_NZ; i++) {{
        zhat[i] = 0.0;
    }}
    for (j = 0; j < {m}_NTHETA; j++) {{
        for (i = 0; i < {m}_NZ; i++) {{
            zhat[i] += th[j] * ({p}_dot(&{p}_a_vertices[(j * {m}_NZ + i) * {m}_NZ], z) + {p}_f_vertices[j * {m}_NZ + i]);
        }}
    }}
    for (i = 0; i < {m}_NZ; i++) {{
        if (!isfinite(zhat[i])) {{
            return {m}_NONFINITE_RESULT;
        }}
    }}
    r = {p}_locate(zhat);
    if (r < 0) {{
        return {m}_OUTSIDE;
    }}
    law = {p}_region_law[r];
    for (i = 0; i < {m}_NU; i++) {{
        acc[i] = 0.0;
    }}
    for (k = 0; k < {m}_MONOMIALS; k++) {{
        /* theta^alpha by repeated multiplication, as the runtime does */
        w = 1.0;
        for (j = 0; j < {m}_NTHETA; j++) {{
            for (e = 0; e < {p}_monomials[k * {m}_NTHETA + j]; e++) {{
                w *= th[j];
            }}
        }}
        for (i = 0; i < {m}_NU; i++) {{
            size_t row = (law * {m}_MONOMIALS + k) * {m}_NU + i;
            acc[i] += w * ({p}_dot(&{p}_law_f[row * {m}_NZ], zhat) + {p}_law_g[row]);
        }}
    }}
    for (i = 0; i < {m}_NU; i++) {{
        if (!isfinite(acc[i])) {{
            return {m}_NONFINITE_RESULT;
        }}
    }}
    for (i = 0; i < {m}_NU; i++) {{
        u[i] = acc[i];
    }}
    if (region != NULL) {{
        *region = (int)r;
    }}
    return {m}_OK;
}}
"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes() {
        for ok in ["lpv", "Ctrl_1", "_x", "a"] {
            assert!(check_prefix(ok).is_ok(), "{ok}");
        }
        for bad in ["", "1a", "a-b", "__x", "_X", "a b", "é", &"a".repeat(41)] {
            assert!(check_prefix(bad).is_err(), "{bad}");
        }
    }
}
