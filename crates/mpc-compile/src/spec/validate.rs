//! Semantic validation: ranges, sizes and geometry of a [`RawSpec`], producing the
//! checked [`Problem`] (its terminal ingredients are the next step, `ingredients`). Cheap
//! checks (ranges, sizes) run before the LP-based geometric ones so that the first error
//! reported is the most direct one.

use std::ops::Range;

use super::error::{Ctx, SpecError, SpecErrorKind};
use super::polytope::{box_vertices, GeometryError, HPolytope, MAX_BOX_VERTEX_DIM, MAX_VERTEX_DIM};
use super::scheduling::SchedulingSet;
use super::schema::{RawSet, RawSpec, RawWeight, SetForm};
use super::tree::{Located, Mat};
use super::Approximation;
use super::{Norm, Problem};

/// Largest accepted horizon N.
pub(crate) const MAX_HORIZON: usize = 20;
/// Largest accepted Pólya degree Np.
pub(crate) const MAX_POLYA_DEGREE: usize = 8;
/// Largest accepted input polynomial degree d.
pub(crate) const MAX_INPUT_DEGREE: usize = 2;

/// A set after its size checks, before its geometric checks.
struct Shaped {
    poly: HPolytope,
    /// Box sets are non-empty and bounded by construction; no LP needed.
    is_box: bool,
    span: Range<usize>,
    path: String,
    symbol: &'static str,
}

/// A spec that passed every check, with what it asks the terminal step to compute.
pub(crate) struct Checked {
    /// The problem; `p` and `terminal_set` are placeholders where `request` asks for them.
    pub problem: Problem,
    /// The terminal ingredients to compute ([`super::ingredients::complete`]).
    pub request: TerminalRequest,
}

/// What the spec asks the compiler to compute, with the spec items errors point at.
pub(crate) struct TerminalRequest {
    /// `P = "lyapunov"`.
    pub weight: Option<Located<String>>,
    /// `[terminal] method = "robust_invariant"` or `"control_invariant"`.
    pub invariant: Option<Located<String>>,
    /// Contraction factor λ of the Lyapunov weight's polytope (`Some` with `weight` and the
    /// robust invariant set of the local gain).
    pub contraction: Option<f64>,
    /// Options of `method = "control_invariant"` (`Some` exactly then).
    pub control_invariant: Option<crate::terminal::control_invariant::ControlInvariantOptions>,
}

/// Check a read spec (ranges, sizes, geometry) into a problem; the terminal ingredients it
/// asks for are computed by the next step, [`super::ingredients::complete`].
pub(crate) fn validate(ctx: Ctx<'_>, raw: RawSpec) -> Result<Checked, SpecError> {
    use SpecErrorKind::{Geometry, Schema, Value};
    let p = &raw.problem;

    // --- [problem] scalars -------------------------------------------------------
    let name = p.name.value.clone();
    if name.is_empty() || name.chars().any(char::is_control) {
        return Err(err_at(
            ctx,
            Value,
            &p.name,
            "expected a non-empty name without control characters",
        ));
    }
    let norm = match p.norm.value.as_str() {
        "1" => Norm::One,
        "inf" => Norm::Inf,
        other => {
            return Err(err_at(
                ctx,
                Value,
                &p.norm,
                format!("expected \"1\" or \"inf\", found \"{other}\""),
            ))
        }
    };
    in_range(ctx, &p.horizon, 1, MAX_HORIZON, "horizon N")?;
    in_range(ctx, &p.polya_degree, 0, MAX_POLYA_DEGREE, "Pólya degree Np")?;
    in_range(ctx, &p.input_degree, 0, MAX_INPUT_DEGREE, "input degree d")?;
    let vertex_penalty = p
        .vertex_penalty
        .as_ref()
        .map_or(super::schema::DEFAULT_VERTEX_PENALTY, |x| x.value);
    for (x, what) in p
        .vertex_penalty
        .iter()
        .map(|x| (x, "vertex penalty ε'"))
        .chain([(&p.cost_bound, "cost bound")])
    {
        if x.value <= 0.0 {
            return Err(err_at(
                ctx,
                Value,
                x,
                format!("{what} must be > 0, found {}", x.value),
            ));
        }
    }

    // --- [system] sizes ----------------------------------------------------------
    let s = &raw.system;
    let ntheta = s.a.value.len();
    let nz = s.a.value[0].value.len();
    // The runtime's limits (mpc_runtime::MAX_NTHETA, MAX_NZ, MAX_NU), checked before any work.
    if ntheta > mpc_runtime::MAX_NTHETA {
        return Err(err_at(
            ctx,
            SpecErrorKind::Dimension,
            &s.a,
            format!(
                "{ntheta} vertex matrices (nθ = {ntheta}); the runtime evaluates at most nθ = {}",
                mpc_runtime::MAX_NTHETA
            ),
        ));
    }
    if nz > mpc_runtime::MAX_NZ {
        return Err(err_at(
            ctx,
            SpecErrorKind::Dimension,
            &s.a.value[0],
            format!(
                "nz = {nz} states; the runtime evaluates at most nz = {}",
                mpc_runtime::MAX_NZ
            ),
        ));
    }
    for a in &s.a.value {
        rows_cols(ctx, a, nz, nz, &format!("each A_j is nz × nz, nz = {nz}"))?;
    }
    vertex_count(ctx, &s.b, ntheta)?;
    let nu = s.b.value[0].value[0].len();
    if nu > mpc_runtime::MAX_NU {
        return Err(err_at(
            ctx,
            SpecErrorKind::Dimension,
            &s.b.value[0],
            format!(
                "nu = {nu} inputs; the runtime evaluates at most nu = {}",
                mpc_runtime::MAX_NU
            ),
        ));
    }
    for b in &s.b.value {
        rows_cols(
            ctx,
            b,
            nz,
            nu,
            &format!("nu = {nu}, the columns of system.B[0]"),
        )?;
    }
    let nv = match &s.e {
        Some(e) => {
            vertex_count(ctx, e, ntheta)?;
            let nv = e.value[0].value[0].len();
            for m in &e.value {
                rows_cols(
                    ctx,
                    m,
                    nz,
                    nv,
                    &format!("nv = {nv}, the columns of system.E[0]"),
                )?;
            }
            nv
        }
        None => 0,
    };
    let f = match &s.f {
        Some(f) => {
            vertex_count(ctx, f, ntheta)?;
            for v in &f.value {
                length(ctx, v, nz, "nz")?;
            }
            f.value.iter().map(|v| v.value.clone()).collect()
        }
        None => vec![vec![0.0; nz]; ntheta],
    };
    match (&s.e, &raw.disturbance) {
        (Some(e), None) => {
            return Err(err_at(
                ctx,
                Schema,
                e,
                "given, but there is no [disturbance] table",
            ))
        }
        (None, Some(d)) => {
            return Err(ctx.err(
                Schema,
                &d.span,
                &d.path,
                "a [disturbance] table is given but system.E is missing",
            ))
        }
        _ => {}
    }

    // --- [cost] sizes ------------------------------------------------------------
    let c = &raw.cost;
    columns(ctx, &c.q, nz, "nz")?;
    columns(ctx, &c.r, nu, "nu")?;
    let lyapunov = match &c.p {
        Some(RawWeight::Matrix(pm)) => {
            columns(ctx, pm, nz, "nz")?;
            false
        }
        Some(RawWeight::Computed(name)) => {
            if name.value != "lyapunov" {
                return Err(err_at(
                    ctx,
                    Value,
                    name,
                    format!(
                        "expected a matrix or \"lyapunov\", found \"{}\"",
                        name.value
                    ),
                ));
            }
            if norm != Norm::Inf {
                return Err(err_at(
                    ctx,
                    Value,
                    name,
                    "P = \"lyapunov\" needs norm = \"inf\": the weight is the gauge ‖P0 z‖∞ of a \
                     contractive polytope, which a 1-norm ‖P z‖₁ cannot express; give P as a matrix",
                ));
            }
            true
        }
        None => false,
    };
    let contraction = match &c.contraction {
        Some(l) if !lyapunov => {
            return Err(err_at(
                ctx,
                Schema,
                l,
                "only used with P = \"lyapunov\" (the contraction factor of its polytope)",
            ))
        }
        Some(l) if !(l.value > 0.0 && l.value < 1.0) => {
            return Err(err_at(
                ctx,
                Value,
                l,
                format!("contraction factor λ must be in (0, 1), found {}", l.value),
            ))
        }
        Some(l) => Some(l.value),
        None if lyapunov => Some(crate::terminal::DEFAULT_CONTRACTION),
        None => None,
    };
    if let Some(z) = &c.z_ref {
        length(ctx, z, nz, "nz")?;
    }
    if let Some(u) = &c.u_ref {
        length(ctx, u, nu, "nu")?;
    }

    // --- sets: sizes and box ordering ---------------------------------------------
    let state = shape_set(ctx, &raw.state, nz, "z")?;
    let input = shape_set(ctx, &raw.input, nu, "u")?;
    let robust_invariant = match raw.terminal.as_ref().map(|t| &t.form) {
        Some(SetForm::Method(m))
            if m.value == "robust_invariant" || m.value == "control_invariant" =>
        {
            true
        }
        Some(SetForm::Method(m)) => {
            return Err(err_at(
                ctx,
                Value,
                m,
                format!(
                    "expected \"control_invariant\" or \"robust_invariant\", found \"{}\"",
                    m.value
                ),
            ))
        }
        _ => false,
    };
    let control_invariant = terminal_method_options(ctx, &raw, nz)?;
    let terminal = raw
        .terminal
        .as_ref()
        .filter(|_| !robust_invariant)
        .map(|t| shape_set(ctx, t, nz, "z"))
        .transpose()?;
    let exploration_box = match &raw.exploration {
        Some(ex) => {
            let SetForm::Box { lower, upper } = &ex.form else {
                unreachable!("schema admits only lower/upper for [exploration]")
            };
            length(ctx, lower, nz, "nz")?;
            length(ctx, upper, nz, "nz")?;
            for i in 0..nz {
                if lower.value[i] >= upper.value[i] {
                    return Err(ctx.err(
                        Value,
                        lower.part(i),
                        lower.part_path(i),
                        format!(
                            "lower bound {} must be < upper bound {} (exploration box must have interior)",
                            lower.value[i], upper.value[i]
                        ),
                    ));
                }
            }
            Some((lower.value.clone(), upper.value.clone()))
        }
        None => None,
    };
    let disturbance = match &raw.disturbance {
        Some(d) => match &d.form {
            SetForm::Vertices(pts) => {
                for v in &pts.value {
                    length(ctx, v, nv, "nv = columns of system.E")?;
                }
                None
            }
            _ => Some(shape_set(ctx, d, nv, "v")?),
        },
        None => None,
    };

    // --- geometry (LPs) ----------------------------------------------------------
    for set in [Some(&state), Some(&input), terminal.as_ref()]
        .into_iter()
        .flatten()
    {
        check_geometry(ctx, set)?;
    }
    let disturbance_vertices = match (&raw.disturbance, &disturbance) {
        (Some(d), None) => {
            let SetForm::Vertices(pts) = &d.form else {
                unreachable!("only the vertex form skips shaping")
            };
            pts.value.iter().map(|v| v.value.clone()).collect()
        }
        (Some(d), Some(set)) => disturbance_vertices(ctx, d, set)?,
        (None, _) => Vec::new(),
    };
    if let Some(d) = raw
        .disturbance
        .as_ref()
        .filter(|_| disturbance_vertices.is_empty())
    {
        return Err(ctx.err(
            Geometry,
            &d.span,
            &d.path,
            "vertex enumeration found no vertex",
        ));
    }
    let mats = |l: &Located<Vec<Located<Mat>>>| -> Vec<Mat> {
        l.value.iter().map(|m| m.value.clone()).collect()
    };
    let e = match &s.e {
        Some(e) => mats(e),
        None => vec![vec![Vec::new(); nz]; ntheta],
    };
    let scheduling = match &raw.scheduling {
        Some(sch) => super::scheduling::validate(ctx, sch, ntheta)?,
        None => SchedulingSet::whole(ntheta),
    };
    let (precision, max_rounding_violation) = table_section(ctx, raw.table.as_ref())?;
    let approximation = match &raw.approximation {
        Some(a) => Some(approximation(ctx, a, nz, p.cost_bound.value)?),
        None => None,
    };
    let q = c.q.value.clone();
    let r = c.r.value.clone();
    let z_ref = c.z_ref.as_ref().map_or(vec![0.0; nz], |v| v.value.clone());
    let u_ref = c.u_ref.as_ref().map_or(vec![0.0; nu], |v| v.value.clone());
    let a_list = mats(&s.a);
    let b_list = mats(&s.b);
    // `P = "lyapunov"` and `[terminal] method = "robust_invariant"` stand in for matrices the
    // terminal step computes; until then P is Q and the terminal set is Z.
    let p_weight = match &c.p {
        Some(RawWeight::Matrix(m)) => m.value.clone(),
        _ => q.clone(),
    };
    let terminal_set = terminal.map_or_else(|| state.poly.clone(), |t| t.poly);
    let request = TerminalRequest {
        weight: match &c.p {
            Some(RawWeight::Computed(name)) if lyapunov => Some(name.clone()),
            _ => None,
        },
        invariant: match raw.terminal.as_ref().map(|t| &t.form) {
            Some(SetForm::Method(m)) if robust_invariant => Some(m.clone()),
            _ => None,
        },
        contraction: contraction.filter(|_| control_invariant.is_none()),
        control_invariant,
    };
    let problem = Problem {
        name,
        nz,
        nu,
        ntheta,
        nv,
        a: a_list,
        b: b_list,
        e,
        f,
        state_set: state.poly,
        input_set: input.poly,
        terminal_set,
        disturbance_vertices,
        norm,
        p: p_weight,
        q,
        r,
        z_ref,
        u_ref,
        horizon: p.horizon.value,
        polya_degree: p.polya_degree.value,
        input_degree: p.input_degree.value,
        vertex_penalty,
        cost_bound: p.cost_bound.value,
        exploration_box,
        scheduling,
        approximation,
        precision,
        max_rounding_violation,
        terminal_ingredients: None,
    };
    Ok(Checked { problem, request })
}

/// The options of `[terminal] method = "control_invariant"` (`None` for any other form); they
/// are refused with any other form, `[cost] contraction` is refused with this method (its
/// contraction is `[terminal] contraction`).
fn terminal_method_options(
    ctx: Ctx<'_>,
    raw: &RawSpec,
    nz: usize,
) -> Result<Option<crate::terminal::control_invariant::ControlInvariantOptions>, SpecError> {
    use crate::terminal::control_invariant::ControlInvariantOptions;
    use SpecErrorKind::{Schema, Value};
    let o = &raw.terminal_options;
    let is_control = matches!(
        raw.terminal.as_ref().map(|t| &t.form),
        Some(SetForm::Method(m)) if m.value == "control_invariant"
    );
    if !is_control {
        let stray = [
            o.contraction.as_ref().map(|l| (&l.span, &l.path)),
            o.max_iterations.as_ref().map(|l| (&l.span, &l.path)),
            o.max_rows.as_ref().map(|l| (&l.span, &l.path)),
        ];
        if let Some((span, path)) = stray.into_iter().flatten().next() {
            return Err(ctx.err(
                Schema,
                span,
                path,
                "only used with method = \"control_invariant\" (an option of the computed set)",
            ));
        }
        return Ok(None);
    }
    if let Some(l) = &raw.cost.contraction {
        return Err(err_at(
            ctx,
            Schema,
            l,
            "not used with [terminal] method = \"control_invariant\": P = \"lyapunov\" is then \
             the gauge of the terminal set, whose contraction is [terminal] contraction",
        ));
    }
    let mut opts = ControlInvariantOptions::default();
    if let Some(l) = &o.contraction {
        if !(l.value > 0.0 && l.value < 1.0) {
            return Err(err_at(
                ctx,
                Value,
                l,
                format!(
                    "contraction factor λ must be in (0, 1), found {} (leave it out to search \
                     0.99, 0.98, 0.95, ... and keep the first that converges)",
                    l.value
                ),
            ));
        }
        opts.contraction = Some(l.value);
    }
    if let Some(l) = &o.max_iterations {
        if !(1..=MAX_TERMINAL_ITERATIONS).contains(&l.value) {
            return Err(err_at(
                ctx,
                Value,
                l,
                format!(
                    "max_iterations must be in 1..={MAX_TERMINAL_ITERATIONS}, found {}",
                    l.value
                ),
            ));
        }
        opts.max_iterations = l.value;
    }
    if let Some(l) = &o.max_rows {
        if !(nz + 1..=MAX_TERMINAL_ROWS).contains(&l.value) {
            return Err(err_at(
                ctx,
                Value,
                l,
                format!(
                    "max_rows must be in {}..={MAX_TERMINAL_ROWS} (a bounded set in nz = {nz} \
                     needs nz + 1 rows), found {}",
                    nz + 1,
                    l.value
                ),
            ));
        }
        opts.max_rows = l.value;
    }
    Ok(Some(opts))
}

/// Largest `[terminal] max_iterations` (each step is one stage LP per scheduling piece).
pub(crate) const MAX_TERMINAL_ITERATIONS: usize = 10_000;

/// Largest `[terminal] max_rows`.
pub(crate) const MAX_TERMINAL_ROWS: usize = 10_000;

/// `[table]`: the precision (`"f64"`, the default, or `"f32"`) and the rounding limit.
fn table_section(
    ctx: Ctx<'_>,
    t: Option<&super::schema::RawTable>,
) -> Result<(mpc_runtime::Precision, f64), SpecError> {
    use mpc_runtime::Precision;
    use SpecErrorKind::Value;
    let Some(t) = t else {
        return Ok((Precision::F64, super::DEFAULT_MAX_ROUNDING_VIOLATION));
    };
    let precision = match &t.precision {
        None => Precision::F64,
        Some(p) => match p.value.as_str() {
            "f64" => Precision::F64,
            "f32" => Precision::F32,
            other => {
                return Err(err_at(
                    ctx,
                    Value,
                    p,
                    format!("expected \"f64\" or \"f32\", found \"{other}\""),
                ))
            }
        },
    };
    let limit = match &t.max_rounding_violation {
        None => super::DEFAULT_MAX_ROUNDING_VIOLATION,
        Some(m) if m.value.is_finite() && m.value > 0.0 => m.value,
        Some(m) => {
            return Err(err_at(
                ctx,
                Value,
                m,
                format!(
                    "max_rounding_violation must be finite and > 0 (in the units of the \
                     constraints), found {}",
                    m.value
                ),
            ))
        }
    };
    Ok((precision, limit))
}

/// Default of `[approximation].max_regions`.
pub(crate) const DEFAULT_MAX_REGIONS: usize = 10_000;
/// Default of `[approximation].max_stage_pieces` (nz >= 3).
pub(crate) const DEFAULT_MAX_STAGE_PIECES: usize = 5_000;
/// Default of `[approximation].max_set_facets` (nz >= 3).
pub(crate) const DEFAULT_MAX_SET_FACETS: usize = 5_000;

fn approximation(
    ctx: Ctx<'_>,
    a: &super::schema::RawApproximation,
    nz: usize,
    cost_bound: f64,
) -> Result<Approximation, SpecError> {
    use SpecErrorKind::Value;
    for t in [&a.tolerance_abs, &a.tolerance_rel].into_iter().flatten() {
        if t.value < 0.0 {
            return Err(err_at(
                ctx,
                Value,
                t,
                format!("a tolerance must be >= 0, found {}", t.value),
            ));
        }
    }
    if let Some(t) = a.tolerance_abs.as_ref().filter(|t| t.value >= cost_bound) {
        return Err(err_at(
            ctx,
            Value,
            t,
            format!(
                "tolerance_abs = {:e} is not below problem.cost_bound = {cost_bound:e}, the \
                 largest cost a table holds: every law would meet it; give a tolerance below \
                 the cost bound",
                t.value
            ),
        ));
    }
    let min_rel = crate::tolerances::APPROXIMATION_MIN_REL;
    if let Some(t) = a
        .tolerance_rel
        .as_ref()
        .filter(|t| t.value > 0.0 && t.value < min_rel)
    {
        return Err(err_at(
            ctx,
            Value,
            t,
            format!(
                "tolerance_rel = {:e} is below {min_rel:e}, the relative accuracy of the LP \
                 values the certificate compares; give at least {min_rel:e}, or 0 with a \
                 tolerance_abs (without [approximation] the first stage is exact)",
                t.value
            ),
        ));
    }
    let tolerance_abs = a.tolerance_abs.as_ref().map_or(0.0, |t| t.value);
    let tolerance_rel = a.tolerance_rel.as_ref().map_or(0.0, |t| t.value);
    if tolerance_abs == 0.0 && tolerance_rel == 0.0 {
        return Err(ctx.err(
            Value,
            &a.span,
            "approximation",
            "give tolerance_abs > 0 or tolerance_rel > 0 (without [approximation] the first stage is exact)",
        ));
    }
    if nz < 2 {
        return Err(ctx.err(
            Value,
            &a.span,
            "approximation",
            format!("the approximate DP needs nz >= 2 states; this problem has nz = {nz}"),
        ));
    }
    let merge = match &a.merge {
        None => super::FirstStageMerge::Extend,
        Some(m) if nz == 2 => {
            return Err(err_at(
                ctx,
                Value,
                m,
                "merge applies to nz >= 3; with nz = 2 the first stage's triangles are merged \
                 with fitted laws always",
            ))
        }
        Some(m) => match m.value.as_str() {
            "extend" => super::FirstStageMerge::Extend,
            "fit" => super::FirstStageMerge::Fit,
            other => {
                return Err(err_at(
                    ctx,
                    Value,
                    m,
                    format!("expected \"extend\" or \"fit\", found \"{other}\""),
                ))
            }
        },
    };
    if nz == 2 {
        if let Some(m) = a.max_stage_pieces.as_ref().or(a.max_set_facets.as_ref()) {
            return Err(err_at(
                ctx,
                Value,
                m,
                "max_stage_pieces and max_set_facets apply to nz >= 3, where the intermediate \
                 stages are approximated; with nz = 2 they are exact",
            ));
        }
    }
    for m in [&a.max_stage_pieces, &a.max_set_facets]
        .into_iter()
        .flatten()
    {
        if m.value < 4 {
            return Err(err_at(
                ctx,
                Value,
                m,
                format!("a stage budget must be >= 4, found {}", m.value),
            ));
        }
    }
    let max_regions = a
        .max_regions
        .as_ref()
        .map_or(DEFAULT_MAX_REGIONS, |m| m.value);
    if let Some(m) = a.max_regions.as_ref().filter(|m| m.value < 2) {
        return Err(err_at(
            ctx,
            Value,
            m,
            format!("max_regions must be >= 2, found {}", m.value),
        ));
    }
    Ok(Approximation {
        tolerance_abs,
        tolerance_rel,
        max_regions,
        max_stage_pieces: a
            .max_stage_pieces
            .as_ref()
            .map_or(DEFAULT_MAX_STAGE_PIECES, |m| m.value),
        max_set_facets: a
            .max_set_facets
            .as_ref()
            .map_or(DEFAULT_MAX_SET_FACETS, |m| m.value),
        merge,
    })
}

fn err_at<T>(
    ctx: Ctx<'_>,
    kind: SpecErrorKind,
    l: &Located<T>,
    msg: impl Into<String>,
) -> SpecError {
    ctx.err(kind, &l.span, &l.path, msg)
}

fn in_range(
    ctx: Ctx<'_>,
    x: &Located<usize>,
    lo: usize,
    hi: usize,
    what: &str,
) -> Result<(), SpecError> {
    if x.value < lo || x.value > hi {
        return Err(err_at(
            ctx,
            SpecErrorKind::Value,
            x,
            format!("{what} must be in {lo}..={hi}, found {}", x.value),
        ));
    }
    Ok(())
}

/// A per-vertex list must have one entry per vertex system (as many as `system.A`).
fn vertex_count<T>(ctx: Ctx<'_>, l: &Located<Vec<T>>, ntheta: usize) -> Result<(), SpecError> {
    if l.value.len() != ntheta {
        return Err(err_at(
            ctx,
            SpecErrorKind::Dimension,
            l,
            format!(
                "expected {ntheta} vertex entries (one per matrix of system.A), found {}",
                l.value.len()
            ),
        ));
    }
    Ok(())
}

/// A vertex matrix must have `rows` rows and `cols` columns; `why` explains `cols`.
fn rows_cols(
    ctx: Ctx<'_>,
    m: &Located<Mat>,
    rows: usize,
    cols: usize,
    why: &str,
) -> Result<(), SpecError> {
    if m.value.len() != rows {
        return Err(err_at(
            ctx,
            SpecErrorKind::Dimension,
            m,
            format!(
                "expected {} (nz = {rows}, the rows of system.A[0]), found {}",
                plural(rows, "row"),
                m.value.len()
            ),
        ));
    }
    let found = m.value[0].len();
    if found != cols {
        return Err(ctx.err(
            SpecErrorKind::Dimension,
            m.part(0),
            m.part_path(0),
            format!("expected {} ({why}), found {found}", plural(cols, "column")),
        ));
    }
    Ok(())
}

/// `n thing` or `n things`.
fn plural(n: usize, thing: &str) -> String {
    if n == 1 {
        format!("1 {thing}")
    } else {
        format!("{n} {thing}s")
    }
}

fn columns(ctx: Ctx<'_>, m: &Located<Mat>, cols: usize, name: &str) -> Result<(), SpecError> {
    let found = m.value[0].len();
    if found != cols {
        return Err(ctx.err(
            SpecErrorKind::Dimension,
            m.part(0),
            m.part_path(0),
            format!(
                "expected {} ({name} = {cols}), found {found}",
                plural(cols, "column")
            ),
        ));
    }
    Ok(())
}

fn length(ctx: Ctx<'_>, v: &Located<Vec<f64>>, n: usize, name: &str) -> Result<(), SpecError> {
    if v.value.len() != n {
        return Err(err_at(
            ctx,
            SpecErrorKind::Dimension,
            v,
            format!(
                "expected {} ({name}), found {}",
                plural(n, "entry").replace("entrys", "entries"),
                v.value.len()
            ),
        ));
    }
    Ok(())
}

/// Size checks of a box or H-form set and conversion to a normalised [`HPolytope`].
fn shape_set(
    ctx: Ctx<'_>,
    set: &RawSet,
    dim: usize,
    symbol: &'static str,
) -> Result<Shaped, SpecError> {
    let dim_name = match symbol {
        "z" => "nz",
        "u" => "nu",
        _ => "nv",
    };
    let (poly, is_box) = match &set.form {
        SetForm::Box { lower, upper } => {
            length(ctx, lower, dim, dim_name)?;
            length(ctx, upper, dim, dim_name)?;
            for i in 0..dim {
                if lower.value[i] > upper.value[i] {
                    return Err(ctx.err(
                        SpecErrorKind::Value,
                        lower.part(i),
                        lower.part_path(i),
                        format!(
                            "lower bound {} exceeds upper bound {} ({})",
                            lower.value[i],
                            upper.value[i],
                            upper.part_path(i)
                        ),
                    ));
                }
            }
            (HPolytope::from_box(&lower.value, &upper.value), true)
        }
        SetForm::Halfspaces { a, b } => {
            columns(ctx, a, dim, dim_name)?;
            if b.value.len() != a.value.len() {
                return Err(err_at(
                    ctx,
                    SpecErrorKind::Dimension,
                    b,
                    format!(
                        "expected {} (one per row of {}), found {}",
                        plural(a.value.len(), "entry").replace("entrys", "entries"),
                        a.path,
                        b.value.len()
                    ),
                ));
            }
            let mut rows = Vec::with_capacity(a.value.len());
            let mut rhs = Vec::with_capacity(a.value.len());
            for (i, (row, &bi)) in a.value.iter().zip(&b.value).enumerate() {
                let norm = row.iter().map(|x| x * x).sum::<f64>().sqrt();
                if norm == 0.0 || !norm.is_finite() {
                    return Err(ctx.err(
                        SpecErrorKind::Value,
                        a.part(i),
                        a.part_path(i),
                        "row must be non-zero (and not overflow when normalised)",
                    ));
                }
                rows.push(row.iter().map(|x| canonical(x / norm)).collect());
                rhs.push(canonical(bi / norm));
            }
            (HPolytope { a: rows, b: rhs }, false)
        }
        SetForm::Vertices(_) | SetForm::Method(_) => {
            unreachable!("vertex and computed forms are not shaped")
        }
    };
    Ok(Shaped {
        poly,
        is_box,
        span: set.span.clone(),
        path: set.path.clone(),
        symbol,
    })
}

fn canonical(x: f64) -> f64 {
    if x == 0.0 {
        0.0
    } else {
        x
    }
}

fn geometry_err(ctx: Ctx<'_>, set: &Shaped, e: GeometryError) -> SpecError {
    let msg = match e {
        GeometryError::Lp(m) => format!("geometric check failed (LP solver: {m})"),
        GeometryError::DimensionTooLarge(n) if set.is_box => format!(
            "a box of dimension {n} has 2^{n} vertices; box disturbances support \
             dimension <= {MAX_BOX_VERTEX_DIM}"
        ),
        GeometryError::DimensionTooLarge(n) => format!(
            "vertex enumeration of an H-form set supports dimension <= {MAX_VERTEX_DIM}, \
             found {n}; give the set by `vertices` instead"
        ),
        GeometryError::TooManySubsets(k) => format!(
            "vertex enumeration would try {k} row subsets; reduce the rows or give `vertices`"
        ),
    };
    ctx.err(SpecErrorKind::Geometry, &set.span, &set.path, msg)
}

/// Non-emptiness and boundedness of an H-form set.
fn check_geometry(ctx: Ctx<'_>, set: &Shaped) -> Result<(), SpecError> {
    if set.is_box {
        return Ok(());
    }
    if set
        .poly
        .is_empty_set()
        .map_err(|e| geometry_err(ctx, set, e))?
    {
        return Err(ctx.err(
            SpecErrorKind::Geometry,
            &set.span,
            &set.path,
            format!("the set {{ {0} : A {0} <= b }} is empty", set.symbol),
        ));
    }
    let ext = set.poly.extent().map_err(|e| geometry_err(ctx, set, e))?;
    for i in 0..set.poly.dim() {
        for (bound, side) in [(&ext.lower[i], "lower"), (&ext.upper[i], "upper")] {
            if bound.is_none() {
                return Err(ctx.err(
                    SpecErrorKind::Geometry,
                    &set.span,
                    &set.path,
                    format!(
                        "the set is unbounded: {}[{i}] has no {side} bound (sets must be bounded)",
                        set.symbol
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn disturbance_vertices(
    ctx: Ctx<'_>,
    raw: &RawSet,
    set: &Shaped,
) -> Result<Vec<Vec<f64>>, SpecError> {
    match &raw.form {
        SetForm::Box { lower, upper } => {
            box_vertices(&lower.value, &upper.value).map_err(|e| geometry_err(ctx, set, e))
        }
        _ => {
            check_geometry(ctx, set)?;
            set.poly.vertices().map_err(|e| geometry_err(ctx, set, e))
        }
    }
}
