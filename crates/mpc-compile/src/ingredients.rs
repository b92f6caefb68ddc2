//! The terminal step, the last step of reading a spec: the Lyapunov weight `P = "lyapunov"`
//! and the terminal sets `[terminal] method = "robust_invariant"` (of a local gain) and
//! `"control_invariant"` (of the dynamic program's own stage LP, [`crate::dp::OneStep`])
//! computed from a checked problem (docs/formulation.md §11). The readers
//! [`Problem::from_toml_str`], [`Problem::from_bytes`] and [`Problem::from_file`] live here, above
//! the dynamic program, and run it after [`crate::spec`]'s parsing and checks, so an empty or
//! non-contractive terminal set is a spec error at the item that asked for it.

use std::path::Path;

use crate::dp::OneStep;
use crate::geometry::HPolytope;
use crate::spec::MAX_SPEC_BYTES;
use crate::spec::{io_hint, line_col, Checked, Ctx, Problem, SpecError, SpecErrorKind};
use crate::terminal::control_invariant::{self as ci, ControlInvariantOptions};
use crate::terminal::{TerminalError, TerminalIngredients, VertexSystems};

impl Problem {
    /// Parses and validates spec text, then computes the terminal ingredients it asks for;
    /// `file_name` is used in error messages only.
    ///
    /// # Examples
    ///
    /// An LTI system (nθ = 1) with a box state set, an H-form input set and defaults for the
    /// optional parts (`P = Q`, `Z_T = Z`, no disturbance, no offset `f`):
    ///
    /// ```
    /// use mpc_compile::spec::{Norm, Problem, SpecErrorKind};
    ///
    /// let text = r#"
    /// [problem]
    /// name = "integrator"
    /// norm = "1"
    /// horizon = 2
    /// polya_degree = 0
    /// input_degree = 0
    /// vertex_penalty = 0.001
    /// cost_bound = 100
    ///
    /// [system]
    /// A = [[[1.0]]]
    /// B = [[[1.0]]]
    ///
    /// [state]
    /// lower = [-1.0]
    /// upper = [1.0]
    ///
    /// [input]
    /// A = [[1.0], [-1.0]]
    /// b = [0.5, 0.5]
    ///
    /// [cost]
    /// Q = [[1.0]]
    /// R = [[0.1]]
    /// "#;
    /// let p = Problem::from_toml_str(text, "integrator.toml").unwrap();
    /// assert_eq!((p.nz, p.nu, p.ntheta, p.nv, p.horizon), (1, 1, 1, 0, 2));
    /// assert_eq!(p.norm, Norm::One);
    /// assert_eq!(p.p, p.q);
    /// assert_eq!(p.terminal_set, p.state_set);
    ///
    /// // A horizon of 0 is a value error at the line of `horizon`.
    /// let err = Problem::from_toml_str(&text.replace("horizon = 2", "horizon = 0"), "i.toml")
    ///     .unwrap_err();
    /// assert_eq!((err.kind, err.path.as_str(), err.line()), (SpecErrorKind::Value, "problem.horizon", Some(5)));
    /// assert!(err.to_string().starts_with("i.toml:5:"), "{err}");
    /// ```
    pub fn from_toml_str(text: &str, file_name: &str) -> Result<Problem, SpecError> {
        let (ctx, checked) = crate::spec::check_str(text, file_name)?;
        complete(ctx, checked)
    }

    /// Reads and validates a spec file; errors name the path as given. Only a regular file
    /// of at most [`MAX_SPEC_BYTES`] is read ([`crate::input::read_bounded`]: `/dev/zero`, a
    /// FIFO or a huge file is refused before it is read). The command-line tools read specs only through here,
    /// so their I/O errors are the ones docs/spec.md shows.
    pub fn from_file(path: &Path) -> Result<Problem, SpecError> {
        use crate::input::InputError;
        let file = path.display().to_string();
        let io_error = |message: String| SpecError {
            kind: SpecErrorKind::Io,
            file: file.clone(),
            position: None,
            path: "(file)".into(),
            message,
        };
        // The one bounded reader: a regular file only (a FIFO would block, a device never
        // ends), its size checked before a byte is read.
        let bytes = crate::input::read_bounded(path, MAX_SPEC_BYTES as u64).map_err(|e| {
            io_error(match e {
                InputError::Io { source } => {
                    format!("cannot read: {source} ({})", io_hint(&source, path))
                }
                InputError::NotRegular { .. } => format!("cannot read: {e} (give a spec file)"),
                InputError::TooLarge { .. } => format!(
                    "larger than {MAX_SPEC_BYTES} bytes; a problem spec is a small text file"
                ),
            })
        })?;
        Problem::from_bytes(&bytes, &file)
    }

    /// [`from_toml_str`](Self::from_toml_str) of raw bytes: text that is not UTF-8 is a
    /// [`SpecErrorKind::Syntax`] error at the line and column of the first invalid byte,
    /// with its byte offset.
    pub fn from_bytes(bytes: &[u8], file_name: &str) -> Result<Problem, SpecError> {
        match std::str::from_utf8(bytes) {
            Ok(text) => Problem::from_toml_str(text, file_name),
            Err(e) => {
                let offset = e.valid_up_to();
                // The valid prefix is text: its lines and characters give the position.
                let prefix = std::str::from_utf8(&bytes[..offset]).unwrap_or_default();
                Err(SpecError {
                    kind: SpecErrorKind::Syntax,
                    file: file_name.to_string(),
                    position: Some(line_col(prefix, offset)),
                    path: "(file)".into(),
                    message: format!(
                        "not UTF-8 text: invalid byte 0x{:02X} at byte offset {offset}; a spec is a UTF-8 TOML file",
                        bytes[offset]
                    ),
                })
            }
        }
    }
}

/// The problem of `checked` with the terminal weight and set it asks for computed.
fn complete(ctx: Ctx<'_>, checked: Checked) -> Result<Problem, SpecError> {
    let Checked {
        mut problem,
        request,
    } = checked;
    let lyapunov = request.weight.is_some();
    let robust_invariant = request.invariant.is_some();
    if !(lyapunov || robust_invariant) {
        return Ok(problem);
    }
    if let Some(opts) = &request.control_invariant {
        let at_set = request
            .invariant
            .as_ref()
            .expect("control_invariant is a [terminal] method");
        let at = |failure: Failure| {
            let (l, m) = match failure {
                Failure::Set(m) => (at_set, m),
                Failure::Weight(m) => (request.weight.as_ref().unwrap_or(at_set), m),
            };
            ctx.err(SpecErrorKind::Geometry, &l.span, &l.path, m)
        };
        let computed = control_invariant(&problem, opts, lyapunov).map_err(at)?;
        problem.terminal_set = computed.set.set.clone();
        if let Some(w) = &computed.weight {
            problem.p = w.p.clone();
        }
        problem.terminal_ingredients = Some(TerminalIngredients::ControlInvariant(computed));
        return Ok(problem);
    }
    let p = &problem;
    // The vertices of Θ the scheduling faces use: the closed loop is affine in θ, so what
    // holds at these holds on every piece (docs/formulation.md §11).
    let mut used: Vec<usize> = p.scheduling.faces.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    let sys = VertexSystems {
        a: used.iter().map(|&j| &p.a[j]).collect(),
        b: used.iter().map(|&j| &p.b[j]).collect(),
        e: used.iter().map(|&j| &p.e[j]).collect(),
        f: used.iter().map(|&j| &p.f[j]).collect(),
        index: used.clone(),
        disturbance: &p.disturbance_vertices,
        state: &p.state_set,
        input: &p.input_set,
        q: &p.q,
        r: &p.r,
        z_ref: &p.z_ref,
        u_ref: &p.u_ref,
    };
    let ingredients = crate::terminal::compute(&sys, request.contraction, robust_invariant)
        .map_err(|err| {
            // A failure of the invariant set, or of the gain when only the set was asked
            // for, is reported at `[terminal]`; any other at `P`.
            let at_terminal = matches!(err, TerminalError::Invariant(_)) || !lyapunov;
            let at = match (&request.invariant, &request.weight) {
                (Some(method), _) if at_terminal => method,
                (_, Some(weight)) => weight,
                _ => unreachable!("terminal ingredients are computed only when asked for"),
            };
            ctx.err(SpecErrorKind::Geometry, &at.span, &at.path, err.to_string())
        })?;
    if lyapunov {
        problem.p = ingredients
            .lyapunov
            .as_ref()
            .expect("computed when P = \"lyapunov\"")
            .p
            .clone();
    }
    if let Some(invariant) = &ingredients.invariant {
        problem.terminal_set = invariant.set.clone();
    }
    problem.terminal_ingredients = Some(TerminalIngredients::LocalGain(ingredients));
    Ok(problem)
}

/// Which spec item a failure of the control-invariant step belongs to.
enum Failure {
    /// `[terminal] method`.
    Set(String),
    /// `[cost] P`.
    Weight(String),
}

impl Failure {
    fn set(e: ci::ControlInvariantError) -> Self {
        Failure::Set(e.to_string())
    }
}

/// Relative tolerance within which a computed set counts as symmetric about z_ref (its rows
/// come from LP solutions); the symmetrised set is what the invariance check then checks.
const SYMMETRY: f64 = 1e-6;

/// Points of the grid that measures the shares of the state box.
const SHARE_POINTS: usize = 40_000;

/// `[terminal] method = "control_invariant"`: the set by the λ-contractive iteration of the
/// stage LP, symmetrised when its gauge is to be the weight, checked at its vertices; the gauge
/// weight; the outer estimate of C∞ and the shares of the state box, for the report.
fn control_invariant(
    problem: &Problem,
    opts: &ControlInvariantOptions,
    weight: bool,
) -> Result<ci::ControlInvariantIngredients, Failure> {
    let one_step = OneStep::new(problem);
    let state = problem.state_set.clone();
    let z_ref = &problem.z_ref;
    let mut pre = |s: &HPolytope| one_step.pre(s).map_err(|e| e.to_string());
    let mut found =
        ci::control_invariant_set(&state, z_ref, &mut pre, opts).map_err(Failure::set)?;
    let p0 = if weight {
        let p0 = ci::symmetric_rows(&found.set, z_ref, SYMMETRY).ok_or_else(|| {
            Failure::Weight(
                "P = \"lyapunov\" with method = \"control_invariant\" is the gauge ‖P0 (z − \
                 z_ref)‖∞ of the terminal set, which needs the set symmetric about z_ref, and the \
                 computed one is not (the constraints, disturbance or offsets are not); give P \
                 as a matrix"
                    .into(),
            )
        })?;
        found.set = ci::pairs_set(&p0, z_ref);
        Some(p0)
    } else {
        None
    };
    let vertices = found
        .set
        .vertices()
        .map_err(|e| Failure::Set(format!("the vertices of the terminal set: {e:?}")))?;
    let mut cost =
        |z: &[f64], t: &HPolytope| one_step.stage_cost_at(z, t).map_err(|e| e.to_string());
    let vertices_checked =
        ci::check_invariant(&found.set, &state, &vertices, &mut cost).map_err(Failure::set)?;
    let weight = p0
        .map(|p0| ci::gauge_weight(&p0, z_ref, &vertices, found.margin, &mut cost))
        .transpose()
        .map_err(|e| Failure::Weight(e.to_string()))?;
    let outer =
        ci::outer_estimate(&state, z_ref, &mut pre, opts.max_iterations).map_err(Failure::set)?;
    let (lo, hi) = state
        .bounding_box()
        .ok_or_else(|| Failure::Set("the bounding box of the state set failed".into()))?;
    let s = ci::box_shares((&lo, &hi), &[&found.set, &outer.0, &state], SHARE_POINTS);
    Ok(ci::ControlInvariantIngredients {
        set: found,
        weight,
        vertices_checked,
        outer,
        shares: [s[0], s[1], s[2]],
    })
}
