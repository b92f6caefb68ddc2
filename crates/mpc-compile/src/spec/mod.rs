//! Problem spec: a TOML file describing one subsystem of the problem class
//! (docs/formulation.md §1) is read and validated into a [`Problem`].
//!
//! Layers (private modules): `tree` parses TOML into values that keep their spans;
//! `schema` knows the tables and keys; `validate` checks ranges, sizes and geometry
//! (through [`crate::lp::reference`](mod@crate::lp::reference)); `ingredients` then computes
//! the terminal weight and set a spec asks for ([`crate::terminal`]), a step of its own that
//! reading a spec runs last; `hash` gives the canonical SHA-256. Every error is a
//! [`SpecError`] naming file, line:column and field path. The schema is documented
//! in `docs/spec.md`.

mod error;
mod hash;
mod polytope;
mod scheduling;
mod schema;
mod tree;
mod validate;

use std::path::Path;

pub use crate::encoding::hex;
pub use error::{SpecError, SpecErrorKind};
pub(crate) use polytope::HPolytope;
pub use scheduling::SchedulingSet;
pub use schema::DEFAULT_VERTEX_PENALTY;
pub(crate) use validate::DEFAULT_MAX_SET_FACETS;

pub(crate) use error::{line_col, Ctx};
pub(crate) use validate::Checked;

/// Largest spec file read (bytes): the largest stored spec has 2 kB.
pub const MAX_SPEC_BYTES: usize = 1 << 20;

/// What to do about a read error (the part after the OS message).
pub fn io_hint(e: &std::io::Error, path: &Path) -> &'static str {
    match e.kind() {
        std::io::ErrorKind::NotFound => "check the path",
        std::io::ErrorKind::PermissionDenied => "check the file permissions",
        std::io::ErrorKind::InvalidData => "the file is not UTF-8 text; give a text file",
        _ if path.is_dir() => "it is a directory; give a file",
        _ => "check that it is a readable file",
    }
}

/// Norm of every cost term.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Norm {
    /// ‖x‖₁ = Σ|x_i| (spec value `"1"`).
    One,
    /// ‖x‖∞ = max|x_i| (spec value `"inf"`).
    Inf,
}

/// A validated problem of the class of docs/formulation.md §1 (one subsystem).
///
/// Dynamics `z⁺ = Σ_j θ_j (A_j z + B_j u + E_j v + f_j)` with θ on the unit simplex of
/// dimension `ntheta`. Matrices are dense row-major `Vec<Vec<f64>>`; every invariant
/// below holds after [`Problem::from_toml_str`] succeeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// `[problem].name`: non-empty, no control characters.
    pub name: String,
    /// State dimension (rows of `A_0`), >= 1.
    pub nz: usize,
    /// Input dimension (columns of `B_0`), >= 1.
    pub nu: usize,
    /// Number of vertex systems nθ (1 = LTI), >= 1.
    pub ntheta: usize,
    /// Disturbance dimension (columns of `E_0`); 0 without disturbance.
    pub nv: usize,
    /// `ntheta` matrices `nz × nz`.
    pub a: Vec<Vec<Vec<f64>>>,
    /// `ntheta` matrices `nz × nu`.
    pub b: Vec<Vec<Vec<f64>>>,
    /// `ntheta` matrices `nz × nv`; with `nv = 0` each is `nz` empty rows.
    pub e: Vec<Vec<Vec<f64>>>,
    /// `ntheta` affine terms of length `nz`; zeros when absent in the spec.
    pub f: Vec<Vec<f64>>,
    /// Z, dimension `nz`, non-empty and bounded.
    pub state_set: HPolytope,
    /// U, dimension `nu`, non-empty and bounded.
    pub input_set: HPolytope,
    /// Z_T, dimension `nz`, non-empty and bounded; equals `state_set` when absent.
    pub terminal_set: HPolytope,
    /// Vertices of V, each of length `nv`; empty without disturbance. Box: 2^nv
    /// vertices in bit order (see [`box_vertices`](crate::geometry::box_vertices)); H-form: enumerated and sorted
    /// lexicographically; vertex form: as listed.
    pub disturbance_vertices: Vec<Vec<f64>>,
    /// Norm of all cost terms.
    pub norm: Norm,
    /// Stage state weight, any rows × `nz`.
    pub q: Vec<Vec<f64>>,
    /// Stage input weight, any rows × `nu`.
    pub r: Vec<Vec<f64>>,
    /// Terminal weight, any rows × `nz`; equals `q` when absent.
    pub p: Vec<Vec<f64>>,
    /// State reference (cost on `z − z_ref`), length `nz`, default zeros.
    pub z_ref: Vec<f64>,
    /// Input reference (cost on `u − u_ref`), length `nu`, default zeros.
    pub u_ref: Vec<f64>,
    /// Horizon N in `1..=MAX_HORIZON`.
    pub horizon: usize,
    /// Pólya degree Np in `0..=MAX_POLYA_DEGREE`.
    pub polya_degree: usize,
    /// Degree d of `u(θ) = Σ_{|α|=d} θ^α u_α`, in `0..=MAX_INPUT_DEGREE`.
    pub input_degree: usize,
    /// ε' > 0 of the first-stage vertex-prediction penalty (default [`DEFAULT_VERTEX_PENALTY`]).
    pub vertex_penalty: f64,
    /// Epigraph bound: `0 <= w <= cost_bound`, > 0.
    pub cost_bound: f64,
    /// Box (lower, upper), each of length `nz`, lower < upper, of the first-stage
    /// parameter ẑ; `None` lets the compiler compute it.
    pub exploration_box: Option<(Vec<f64>, Vec<f64>)>,
    /// The set S ⊆ Θ that θ can take (`[scheduling]`); the whole simplex when absent.
    pub scheduling: SchedulingSet,
    /// `[approximation]`: an ε-suboptimal first stage of bounded size; exact when `None`.
    pub approximation: Option<Approximation>,
    /// `[table] precision`: how the table stores its numbers (`f64` by default).
    pub precision: mpc_runtime::Precision,
    /// `[table] max_rounding_violation`: largest certified violation of the input and
    /// successor constraints (in their units) that rounding to `f32` may cause; an `f32`
    /// build whose certificate exceeds it fails. Default [`DEFAULT_MAX_ROUNDING_VIOLATION`].
    pub max_rounding_violation: f64,
    /// How `p` and `terminal_set` were computed when the spec asks the compiler for them
    /// (`P = "lyapunov"`, `[terminal] method = "robust_invariant"`; docs/formulation.md §11);
    /// `None` when both are given or defaulted. Reports only: the hash covers `p` and
    /// `terminal_set` themselves.
    pub terminal_ingredients: Option<crate::terminal::TerminalIngredients>,
}

/// Default of `[table] max_rounding_violation`: 1e-2 in the units of the constraints (the
/// spec's input and state rows are normalised to unit 2-norm). The certificate is a worst
/// case: the `f32` membership tolerance, amplified by the sharpest angle of a region, times
/// the law's gain, so it lies far above what rounding does at sampled points (`verify`
/// reports both); 2.5e-3 is certified for the Besselmann example.
pub(crate) const DEFAULT_MAX_ROUNDING_VIOLATION: f64 = 1e-2;

/// Tolerances and budget of the approximate first stage (`[approximation]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Approximation {
    /// The table's cost may exceed the optimum by at most
    /// `max(tolerance_abs, tolerance_rel · J*)` at every feasible ẑ.
    pub tolerance_abs: f64,
    /// See `tolerance_abs`.
    pub tolerance_rel: f64,
    /// Largest number of regions per piece; reaching it first fails the build (unless the
    /// reached bound is accepted with `build --accept-bound`).
    pub max_regions: usize,
    /// nz ≥ 3 only (the intermediate stages are approximated too): the largest number of
    /// simplices of an intermediate stage's value envelope.
    pub max_stage_pieces: usize,
    /// nz ≥ 3 only: the largest number of simplicial facets of a stage's inner feasible set.
    pub max_set_facets: usize,
    /// nz ≥ 3 only: how the first stage's simplices are merged into regions.
    pub merge: FirstStageMerge,
}

/// How the first stage's simplices are merged into regions past two states
/// (`[approximation] merge`; docs/formulation.md §5, "Approximate dynamic program past two
/// states", step 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FirstStageMerge {
    /// A region grows with its seed simplex's law only (`"extend"`, the default).
    #[default]
    Extend,
    /// When the law extends no further, a law fitted to the region and a neighbour (with the
    /// simplices that keep their union convex) replaces it (`"fit"`): about half the regions,
    /// for several times the merge's work.
    Fit,
}

impl Approximation {
    /// Whether the intermediate stages are approximated too (nz ≥ 3): their exact value
    /// functions have too many affine pieces for the stage before.
    pub fn approximates_stages(nz: usize) -> bool {
        nz >= 3
    }
}

/// Parse and check spec text into a problem and what it asks the terminal step to compute
/// ([`crate::ingredients`], which the readers [`Problem::from_toml_str`] and friends run next).
pub(crate) fn check_str<'a>(
    text: &'a str,
    file_name: &'a str,
) -> Result<(Ctx<'a>, validate::Checked), SpecError> {
    let ctx = Ctx {
        file: file_name,
        src: text,
    };
    let root = tree::parse(ctx)?;
    let raw = schema::read(ctx, &root)?;
    Ok((ctx, validate::validate(ctx, raw)?))
}

impl Problem {
    /// SHA-256 of a canonical serialisation of the validated problem: fixed field
    /// order, u64 little-endian sizes, `f64::to_bits` little-endian reals (`-0.0`
    /// as `+0.0`), every list length-prefixed. Independent of formatting and
    /// comments of the source file; see `docs/spec.md` for the byte layout.
    pub fn canonical_hash(&self) -> [u8; 32] {
        hash::canonical_hash(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
[problem]
name = "t"
norm = "1"
horizon = 2
polya_degree = 0
input_degree = 0
vertex_penalty = 0.5
cost_bound = 100

[system]
A = [[[1.0, 0.1], [0.0, 1.0]]]
B = [[[0.0], [0.1]]]
f = [[0.5, -0.5]]

[state]
lower = [-1, -2]
upper = [1, 2]

[input]
A = [[2.0], [-3.0]]
b = [2.0, 3.0]

[cost]
Q = [[1, 0], [0, 1], [1, 1]]
R = [[1]]
z_ref = [0.25, 0]
u_ref = [-0.5]
"#;

    fn parse(extra: &str) -> Problem {
        Problem::from_toml_str(&format!("{BASE}{extra}"), "t.toml")
            .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn lti_with_h_form_and_references() {
        let p = parse("");
        assert_eq!((p.nz, p.nu, p.ntheta, p.nv), (2, 1, 1, 0));
        assert_eq!(p.norm, Norm::One);
        assert_eq!(p.f, vec![vec![0.5, -0.5]]);
        // H-form rows normalised to unit length: 2u <= 2 → u <= 1; -3u <= 3 → -u <= 1
        assert_eq!(p.input_set.a, vec![vec![1.0], vec![-1.0]]);
        assert_eq!(p.input_set.b, vec![1.0, 1.0]);
        assert_eq!(p.q.len(), 3);
        assert_eq!(p.p, p.q);
        assert_eq!(
            (p.z_ref.clone(), p.u_ref.clone()),
            (vec![0.25, 0.0], vec![-0.5])
        );
        assert_eq!(p.e, vec![vec![Vec::<f64>::new(), Vec::new()]]);
    }

    #[test]
    fn box_disturbance_vertices_in_bit_order() {
        let text = BASE.replace(
            "f = [[0.5, -0.5]]",
            "f = [[0.5, -0.5]]\nE = [[[1.0, 0.0], [0.0, 1.0]]]",
        );
        let p = Problem::from_toml_str(
            &format!("{text}\n[disturbance]\nlower = [-0.1, -0.2]\nupper = [0.1, 0.2]\n"),
            "t.toml",
        )
        .unwrap();
        assert_eq!(p.nv, 2);
        assert_eq!(
            p.disturbance_vertices,
            vec![
                vec![-0.1, -0.2],
                vec![0.1, -0.2],
                vec![-0.1, 0.2],
                vec![0.1, 0.2]
            ]
        );
    }

    #[test]
    fn h_form_and_vertex_disturbances() {
        let text = BASE.replace("f = [[0.5, -0.5]]", "E = [[[1.0, 0.0], [0.0, 1.0]]]");
        // triangle v >= 0, v0 + v1 <= 1 (unnormalised rows)
        let h = Problem::from_toml_str(
            &format!("{text}\n[disturbance]\nA = [[-2, 0], [0, -1], [3, 3]]\nb = [0, 0, 3]\n"),
            "t.toml",
        )
        .unwrap();
        let v = &h.disturbance_vertices;
        assert_eq!(v.len(), 3, "{v:?}");
        let expect = [[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]];
        for (got, want) in v.iter().zip(expect) {
            assert!((got[0] - want[0]).abs() < 1e-12 && (got[1] - want[1]).abs() < 1e-12);
        }
        let listed = Problem::from_toml_str(
            &format!("{text}\n[disturbance]\nvertices = [[1, 0], [0, 0], [0, 1]]\n"),
            "t.toml",
        )
        .unwrap();
        assert_eq!(
            listed.disturbance_vertices,
            vec![vec![1.0, 0.0], vec![0.0, 0.0], vec![0.0, 1.0]]
        );
    }

    #[test]
    fn terminal_exploration_and_hash() {
        let base = parse("");
        let p = parse(
            "P = [[2, 0], [0, 2]]\n\n[terminal]\nlower = [-0.5, -0.5]\nupper = [0.5, 0.5]\n\n\
             [exploration]\nlower = [-3, -3]\nupper = [3, 3]\n",
        );
        assert_eq!(p.p, vec![vec![2.0, 0.0], vec![0.0, 2.0]]);
        assert_eq!(p.terminal_set.b, vec![0.5, 0.5, 0.5, 0.5]);
        assert_ne!(p.terminal_set, p.state_set);
        assert_eq!(p.exploration_box, Some((vec![-3.0, -3.0], vec![3.0, 3.0])));
        assert_ne!(p.canonical_hash(), base.canonical_hash());
        // only the exploration box differs
        let q =
            parse("P = [[2, 0], [0, 2]]\n\n[terminal]\nlower = [-0.5, -0.5]\nupper = [0.5, 0.5]\n");
        assert_ne!(p.canonical_hash(), q.canonical_hash());
        // -0.0 and 0.0 are the same datum
        let neg = Problem::from_toml_str(
            &BASE.replace("z_ref = [0.25, 0]", "z_ref = [0.25, -0.0]"),
            "t.toml",
        )
        .unwrap();
        assert_eq!(neg.canonical_hash(), base.canonical_hash());
        assert_eq!(neg.z_ref[1].to_bits(), 0.0f64.to_bits());
    }
}
