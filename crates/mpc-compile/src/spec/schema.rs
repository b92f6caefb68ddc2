//! The spec's TOML schema: which tables and keys exist, which are required and what
//! TOML type each has. Produces a [`RawSpec`] of located values; sizes and ranges
//! are checked later by `validate`.

use std::ops::Range;

use super::error::{Ctx, SpecError, SpecErrorKind};
use super::tree::{Located, Mat, Node, Table, Value};

/// Keys of `[problem]`.
const PROBLEM_KEYS: &[&str] = &[
    "name",
    "norm",
    "horizon",
    "polya_degree",
    "input_degree",
    "vertex_penalty",
    "cost_bound",
];
const SYSTEM_KEYS: &[&str] = &["A", "B", "E", "f"];
const COST_KEYS: &[&str] = &["Q", "R", "P", "contraction", "z_ref", "u_ref"];
const BOX_KEYS: &[&str] = &["lower", "upper"];
const SET_KEYS: &[&str] = &["lower", "upper", "A", "b"];
const TERMINAL_KEYS: &[&str] = &[
    "lower",
    "upper",
    "A",
    "b",
    "method",
    "contraction",
    "max_iterations",
    "max_rows",
];

const DISTURBANCE_KEYS: &[&str] = &["lower", "upper", "A", "b", "vertices"];
const SCHEDULING_KEYS: &[&str] = &["pieces", "split"];
const APPROXIMATION_KEYS: &[&str] = &[
    "tolerance_abs",
    "tolerance_rel",
    "max_regions",
    "max_stage_pieces",
    "max_set_facets",
    "merge",
];
const TABLE_KEYS: &[&str] = &["precision", "max_rounding_violation"];
const TOP_KEYS: &[&str] = &[
    "problem",
    "system",
    "state",
    "input",
    "terminal",
    "disturbance",
    "cost",
    "exploration",
    "scheduling",
    "approximation",
    "table",
];

pub(crate) struct RawProblem {
    pub name: Located<String>,
    pub norm: Located<String>,
    pub horizon: Located<usize>,
    pub polya_degree: Located<usize>,
    pub input_degree: Located<usize>,
    /// Absent: [`DEFAULT_VERTEX_PENALTY`].
    pub vertex_penalty: Option<Located<f64>>,
    pub cost_bound: Located<f64>,
}

/// Default of `[problem] vertex_penalty` (ε'): the value of the reference specs and of the
/// paper's example, small enough that the first stage's worst-case cost stays minimal and
/// the penalty only ranks its ties (docs/spec.md, "Choosing vertex_penalty and cost_bound").
pub const DEFAULT_VERTEX_PENALTY: f64 = 1e-3;

/// What a missing `cost_bound` should be.
const COST_BOUND_HINT: &str = "an upper bound on every cost the table must cover, at least \
     N·(max over Z of ‖Q(z − z_ref)‖ + max over U of ‖R(u − u_ref)‖) + max over Z_T of \
     ‖P(z − z_ref)‖ (states whose cost exceeds it are cut from the table); the reference \
     specs give 1e4 (docs/spec.md)";

pub(crate) struct RawSystem {
    pub a: Located<Vec<Located<Mat>>>,
    pub b: Located<Vec<Located<Mat>>>,
    pub e: Option<Located<Vec<Located<Mat>>>>,
    pub f: Option<Located<Vec<Located<Vec<f64>>>>>,
}

/// One of the accepted descriptions of a set.
pub(crate) enum SetForm {
    Box {
        lower: Located<Vec<f64>>,
        upper: Located<Vec<f64>>,
    },
    Halfspaces {
        a: Located<Mat>,
        b: Located<Vec<f64>>,
    },
    /// Only for `[disturbance]`.
    Vertices(Located<Vec<Located<Vec<f64>>>>),
    /// Only for `[terminal]`: a set the compiler computes (`method = "..."`).
    Method(Located<String>),
}

pub(crate) struct RawSet {
    pub form: SetForm,
    /// Span of the table (its header).
    pub span: Range<usize>,
    /// Table name, e.g. `state`.
    pub path: String,
}

/// `[cost] P`: a matrix, or a weight the compiler computes (`P = "lyapunov"`).
pub(crate) enum RawWeight {
    Matrix(Located<Mat>),
    Computed(Located<String>),
}

pub(crate) struct RawCost {
    pub q: Located<Mat>,
    pub r: Located<Mat>,
    pub p: Option<RawWeight>,
    pub contraction: Option<Located<f64>>,
    pub z_ref: Option<Located<Vec<f64>>>,
    pub u_ref: Option<Located<Vec<f64>>>,
}

/// `[scheduling]`: pieces of Θ by vertex indices (absent: the whole simplex), and the
/// subdivision factor.
pub(crate) struct RawScheduling {
    pub pieces: Option<Located<Vec<Located<Vec<usize>>>>>,
    pub split: Option<Located<usize>>,
    /// Span of the table (its header).
    pub span: Range<usize>,
}

/// `[table]`: how the table stores its numbers.
pub(crate) struct RawTable {
    pub precision: Option<Located<String>>,
    pub max_rounding_violation: Option<Located<f64>>,
}

/// `[approximation]`: tolerances and region budget of the approximate first stage.
pub(crate) struct RawApproximation {
    pub tolerance_abs: Option<Located<f64>>,
    pub tolerance_rel: Option<Located<f64>>,
    pub max_regions: Option<Located<usize>>,
    pub max_stage_pieces: Option<Located<usize>>,
    pub max_set_facets: Option<Located<usize>>,
    pub merge: Option<Located<String>>,
    /// Span of the table (its header).
    pub span: Range<usize>,
}

/// `[terminal]` options of a computed set (`method = "control_invariant"`).
#[derive(Default)]
pub(crate) struct RawTerminalOptions {
    pub contraction: Option<Located<f64>>,
    pub max_iterations: Option<Located<usize>>,
    pub max_rows: Option<Located<usize>>,
}

pub(crate) struct RawSpec {
    pub problem: RawProblem,
    pub system: RawSystem,
    pub state: RawSet,
    pub input: RawSet,
    pub terminal: Option<RawSet>,
    pub terminal_options: RawTerminalOptions,
    pub disturbance: Option<RawSet>,
    pub cost: RawCost,
    pub exploration: Option<RawSet>,
    pub scheduling: Option<RawScheduling>,
    pub approximation: Option<RawApproximation>,
    pub table: Option<RawTable>,
}

/// Reads the whole document.
pub(crate) fn read(ctx: Ctx<'_>, root: &Node) -> Result<RawSpec, SpecError> {
    let top = ctx.table(root, "", TOP_KEYS)?;
    let problem = read_problem(ctx, ctx.required(&top, "problem")?)?;
    let system = read_system(ctx, ctx.required(&top, "system")?)?;
    let state = read_set(ctx, ctx.required(&top, "state")?, "state", SET_KEYS)?;
    let input = read_set(ctx, ctx.required(&top, "input")?, "input", SET_KEYS)?;
    let terminal = optional(&top, "terminal", |n| {
        read_set(ctx, n, "terminal", TERMINAL_KEYS)
    })?;
    let terminal_options =
        optional(&top, "terminal", |n| read_terminal_options(ctx, n))?.unwrap_or_default();
    let disturbance = optional(&top, "disturbance", |n| {
        read_set(ctx, n, "disturbance", DISTURBANCE_KEYS)
    })?;
    let cost = read_cost(ctx, ctx.required(&top, "cost")?)?;
    let exploration = optional(&top, "exploration", |n| {
        read_set(ctx, n, "exploration", BOX_KEYS)
    })?;
    let scheduling = optional(&top, "scheduling", |n| read_scheduling(ctx, n))?;
    let approximation = optional(&top, "approximation", |n| read_approximation(ctx, n))?;
    let table = optional(&top, "table", |n| read_table_section(ctx, n))?;
    Ok(RawSpec {
        problem,
        system,
        state,
        input,
        terminal,
        terminal_options,
        disturbance,
        cost,
        exploration,
        scheduling,
        approximation,
        table,
    })
}

fn read_terminal_options(ctx: Ctx<'_>, node: &Node) -> Result<RawTerminalOptions, SpecError> {
    let t = ctx.table(node, "terminal", TERMINAL_KEYS)?;
    let count = |key: &str| {
        optional(&t, key, |n| {
            let path = t.field(key);
            Ok(ctx.at(ctx.count(n, &path)?, n, &path))
        })
    };
    Ok(RawTerminalOptions {
        contraction: optional(&t, "contraction", |n| {
            let path = t.field("contraction");
            Ok(ctx.at(ctx.number(n, &path)?, n, &path))
        })?,
        max_iterations: count("max_iterations")?,
        max_rows: count("max_rows")?,
    })
}

fn read_table_section(ctx: Ctx<'_>, node: &Node) -> Result<RawTable, SpecError> {
    let t = ctx.table(node, "table", TABLE_KEYS)?;
    Ok(RawTable {
        precision: optional(&t, "precision", |n| {
            let path = t.field("precision");
            Ok(ctx.at(ctx.string(n, &path)?, n, &path))
        })?,
        max_rounding_violation: optional(&t, "max_rounding_violation", |n| {
            let path = t.field("max_rounding_violation");
            Ok(ctx.at(ctx.number(n, &path)?, n, &path))
        })?,
    })
}

fn read_approximation(ctx: Ctx<'_>, node: &Node) -> Result<RawApproximation, SpecError> {
    let t = ctx.table(node, "approximation", APPROXIMATION_KEYS)?;
    let number = |key: &str| {
        optional(&t, key, |n| {
            let path = t.field(key);
            Ok(ctx.at(ctx.number(n, &path)?, n, &path))
        })
    };
    let count = |key: &str| {
        optional(&t, key, |n| {
            let path = t.field(key);
            Ok(ctx.at(ctx.count(n, &path)?, n, &path))
        })
    };
    Ok(RawApproximation {
        tolerance_abs: number("tolerance_abs")?,
        tolerance_rel: number("tolerance_rel")?,
        max_regions: count("max_regions")?,
        max_stage_pieces: count("max_stage_pieces")?,
        max_set_facets: count("max_set_facets")?,
        merge: optional(&t, "merge", |n| {
            let path = t.field("merge");
            Ok(ctx.at(ctx.string(n, &path)?, n, &path))
        })?,
        span: node.span.clone(),
    })
}

fn read_scheduling(ctx: Ctx<'_>, node: &Node) -> Result<RawScheduling, SpecError> {
    let t = ctx.table(node, "scheduling", SCHEDULING_KEYS)?;
    let pieces = optional(&t, "pieces", |n| ctx.index_lists(n, &t.field("pieces")))?;
    let split = optional(&t, "split", |n| {
        let path = t.field("split");
        Ok(ctx.at(ctx.count(n, &path)?, n, &path))
    })?;
    Ok(RawScheduling {
        pieces,
        split,
        span: node.span.clone(),
    })
}

fn optional<T>(
    t: &Table<'_>,
    key: &str,
    f: impl FnOnce(&Node) -> Result<T, SpecError>,
) -> Result<Option<T>, SpecError> {
    t.get(key).map(f).transpose()
}

fn read_problem(ctx: Ctx<'_>, node: &Node) -> Result<RawProblem, SpecError> {
    let t = ctx.table(node, "problem", PROBLEM_KEYS)?;
    let string = |key: &str| -> Result<Located<String>, SpecError> {
        let n = ctx.required(&t, key)?;
        let path = t.field(key);
        Ok(ctx.at(ctx.string(n, &path)?, n, &path))
    };
    let count = |key: &str| -> Result<Located<usize>, SpecError> {
        let n = ctx.required(&t, key)?;
        let path = t.field(key);
        Ok(ctx.at(ctx.count(n, &path)?, n, &path))
    };
    let number = |n: &Node, key: &str| -> Result<Located<f64>, SpecError> {
        let path = t.field(key);
        Ok(ctx.at(ctx.number(n, &path)?, n, &path))
    };
    let norm = {
        let n = ctx.required(&t, "norm")?;
        let path = t.field("norm");
        let s = match &n.value {
            Value::Int(1) => Err("; write norm = \"1\" (in quotes)"),
            Value::Float(x) if x.is_infinite() => Err("; write norm = \"inf\" (in quotes)"),
            Value::Int(_) | Value::Float(_) => Err("; write norm = \"1\" or norm = \"inf\""),
            _ => Ok(()),
        };
        match s {
            Ok(()) => ctx.at(ctx.string(n, &path)?, n, &path),
            Err(hint) => {
                return Err(ctx.err(
                    SpecErrorKind::Schema,
                    &n.span,
                    path,
                    format!("expected the string \"1\" or \"inf\", found a number{hint}"),
                ))
            }
        }
    };
    Ok(RawProblem {
        name: string("name")?,
        norm,
        horizon: count("horizon")?,
        polya_degree: count("polya_degree")?,
        input_degree: count("input_degree")?,
        vertex_penalty: optional(&t, "vertex_penalty", |n| number(n, "vertex_penalty"))?,
        cost_bound: number(
            ctx.required_with(&t, "cost_bound", COST_BOUND_HINT)?,
            "cost_bound",
        )?,
    })
}

fn read_system(ctx: Ctx<'_>, node: &Node) -> Result<RawSystem, SpecError> {
    let t = ctx.table(node, "system", SYSTEM_KEYS)?;
    let a = ctx.matrices(ctx.required(&t, "A")?, &t.field("A"), None)?;
    let ntheta = Some(a.value.len());
    let b = ctx.matrices(ctx.required(&t, "B")?, &t.field("B"), ntheta)?;
    let e = optional(&t, "E", |n| ctx.matrices(n, &t.field("E"), ntheta))?;
    let each = format!(
        "one vector per vertex (nθ = {}, the matrices of system.A)",
        a.value.len()
    );
    let f = optional(&t, "f", |n| ctx.vectors(n, &t.field("f"), &each))?;
    Ok(RawSystem { a, b, e, f })
}

fn read_cost(ctx: Ctx<'_>, node: &Node) -> Result<RawCost, SpecError> {
    let t = ctx.table(node, "cost", COST_KEYS)?;
    Ok(RawCost {
        q: ctx.matrix(ctx.required(&t, "Q")?, &t.field("Q"))?,
        r: ctx.matrix(ctx.required(&t, "R")?, &t.field("R"))?,
        p: optional(&t, "P", |n| {
            let path = t.field("P");
            match ctx.string(n, &path) {
                Ok(s) => Ok(RawWeight::Computed(ctx.at(s, n, &path))),
                Err(_) => ctx.matrix(n, &path).map(RawWeight::Matrix),
            }
        })?,
        contraction: optional(&t, "contraction", |n| {
            let path = t.field("contraction");
            Ok(ctx.at(ctx.number(n, &path)?, n, &path))
        })?,
        z_ref: optional(&t, "z_ref", |n| ctx.vector(n, &t.field("z_ref")))?,
        u_ref: optional(&t, "u_ref", |n| ctx.vector(n, &t.field("u_ref")))?,
    })
}

/// A set table: exactly one of `lower`+`upper`, `A`+`b`, or (disturbance only) `vertices`.
fn read_set(ctx: Ctx<'_>, node: &Node, path: &str, keys: &[&str]) -> Result<RawSet, SpecError> {
    let t = ctx.table(node, path, keys)?;
    let has = |k: &str| t.get(k).is_some();
    let forms = [
        has("lower") || has("upper"),
        has("A") || has("b"),
        has("vertices"),
        has("method"),
    ];
    let given = forms.iter().filter(|&&f| f).count();
    let choices = if keys.contains(&"method") {
        "`lower`/`upper` (box), `A`/`b` (A x <= b) or `method` (computed)"
    } else if keys.contains(&"vertices") {
        "`lower`/`upper` (box), `A`/`b` (A x <= b) or `vertices`"
    } else if keys.contains(&"A") {
        "`lower`/`upper` (box) or `A`/`b` (A x <= b)"
    } else {
        "`lower`/`upper` (box)"
    };
    if given != 1 {
        let what = if given == 0 { "no" } else { "more than one" };
        return Err(ctx.err(
            SpecErrorKind::Schema,
            &node.span,
            path,
            format!("{what} set description given; use exactly one of {choices}"),
        ));
    }
    let form = if forms[0] {
        SetForm::Box {
            lower: ctx.vector(ctx.required(&t, "lower")?, &t.field("lower"))?,
            upper: ctx.vector(ctx.required(&t, "upper")?, &t.field("upper"))?,
        }
    } else if forms[1] {
        SetForm::Halfspaces {
            a: ctx.matrix(ctx.required(&t, "A")?, &t.field("A"))?,
            b: ctx.vector(ctx.required(&t, "b")?, &t.field("b"))?,
        }
    } else if forms[2] {
        SetForm::Vertices(ctx.vectors(
            ctx.required(&t, "vertices")?,
            &t.field("vertices"),
            "a list of points, each an array of nv numbers (nv = columns of system.E)",
        )?)
    } else {
        let n = ctx.required(&t, "method")?;
        let path = t.field("method");
        SetForm::Method(ctx.at(ctx.string(n, &path)?, n, &path))
    };
    Ok(RawSet {
        form,
        span: node.span.clone(),
        path: path.to_string(),
    })
}
