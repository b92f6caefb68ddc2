//! The terminal step: the Lyapunov weight `P = "lyapunov"` and the robust invariant terminal
//! set `[terminal] method = "robust_invariant"` computed from a checked problem
//! (docs/formulation.md §11). Reading a spec ([`super::Problem::from_toml_str`]) runs it after
//! validation, so an empty or non-contractive terminal set is a spec error at the item that
//! asked for it.

use super::error::{Ctx, SpecError, SpecErrorKind};
use super::validate::Checked;
use super::Problem;
use crate::terminal::{TerminalError, VertexSystems};

/// The problem of `checked` with the terminal weight and set it asks for computed.
pub(crate) fn complete(ctx: Ctx<'_>, checked: Checked) -> Result<Problem, SpecError> {
    let Checked {
        mut problem,
        request,
    } = checked;
    let lyapunov = request.weight.is_some();
    let robust_invariant = request.invariant.is_some();
    if !(lyapunov || robust_invariant) {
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
    problem.terminal_ingredients = Some(ingredients);
    Ok(problem)
}
