//! Terminal ingredients computed by the compiler (docs/formulation.md §11): a local gain K,
//! a λ-contractive polytope of the closed loops, the ∞-norm control Lyapunov weight P built
//! on it, and the maximal robust positively invariant terminal set Z_T of u = K z.
//!
//! Everything works in deviation coordinates x = z − z_ref, u − u_ref = K x, on the vertex
//! systems of the scheduling set (the vertices of Θ its faces use):
//! `x⁺ = (A_j + B_j K) x + E_j v + d_j`, `d_j = A_j z_ref + B_j u_ref + f_j − z_ref`.
//! The closed loop is affine in θ, so what holds at every vertex holds for every θ in the
//! convex hull (the norms and the polytope are convex).
//!
//! One step per module: [`gain`] (K), [`contractive`] (the λ-contractive polytope
//! {‖P0 x‖∞ ≤ 1}), [`lyapunov`] (P = c/(1 − λ*)·P0), [`invariant`] (Z_T); or, without a
//! gain, [`control_invariant`] (a robust control-invariant Z_T of the DP's own stage LP, and
//! the gauge weight that fits it).

pub mod contractive;
pub mod control_invariant;
pub(crate) mod gain;
pub mod invariant;
pub mod lyapunov;

use crate::geometry::HPolytope;

/// Dense row-major matrix.
pub(crate) type Mat = Vec<Vec<f64>>;

/// Default target contraction factor λ of the contractive polytope (`[cost] contraction`).
pub(crate) const DEFAULT_CONTRACTION: f64 = 0.9;

/// Largest number of iterations of each set recursion.
pub(crate) const MAX_ITERATIONS: usize = 200;

/// Largest number of rows of a computed set (row pairs ±p for the contractive polytope).
pub(crate) const MAX_ROWS: usize = 400;

/// The data the terminal ingredients are computed from (validated spec data).
#[derive(Debug, Clone)]
pub struct VertexSystems<'a> {
    /// `A_j` of the vertices used, each nz × nz.
    pub a: Vec<&'a Mat>,
    /// `B_j`, each nz × nu.
    pub b: Vec<&'a Mat>,
    /// `E_j`, each nz × nv (nz empty rows when nv = 0).
    pub e: Vec<&'a Mat>,
    /// `f_j`.
    pub f: Vec<&'a Vec<f64>>,
    /// Indices of these vertices in the spec (for messages).
    pub index: Vec<usize>,
    /// Vertices of the disturbance set V (empty without disturbance).
    pub disturbance: &'a [Vec<f64>],
    /// State set Z.
    pub state: &'a HPolytope,
    /// Input set U.
    pub input: &'a HPolytope,
    /// Stage state weight Q of the cost.
    pub q: &'a Mat,
    /// Stage input weight R of the cost.
    pub r: &'a Mat,
    /// State reference z_ref.
    pub z_ref: &'a [f64],
    /// Input reference u_ref.
    pub u_ref: &'a [f64],
}

/// What the terminal step computed, kept in the validated problem for reports (the values
/// themselves are the problem's `p` and `terminal_set`, which the spec hash covers).
#[derive(Debug, Clone, PartialEq)]
pub enum TerminalIngredients {
    /// From a local gain K: its contractive polytope and Lyapunov weight, its maximal RPI set.
    LocalGain(LocalGainIngredients),
    /// A robust control-invariant set of the stage LP and its gauge weight.
    ControlInvariant(control_invariant::ControlInvariantIngredients),
}

impl TerminalIngredients {
    /// One line for the build log.
    pub fn summary(&self) -> String {
        match self {
            Self::LocalGain(g) => g.summary(),
            Self::ControlInvariant(c) => c.summary(),
        }
    }

    /// The local-gain ingredients, if these are they.
    pub fn local_gain(&self) -> Option<&LocalGainIngredients> {
        match self {
            Self::LocalGain(g) => Some(g),
            Self::ControlInvariant(_) => None,
        }
    }
}

/// The ingredients of a local gain K.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalGainIngredients {
    /// Local gain K (nu × nz), u − u_ref = K (z − z_ref).
    pub gain: Mat,
    /// Largest spectral radius of A_j + B_j K over the vertices.
    pub spectral_radius: f64,
    /// The λ-contractive polytope, when the Lyapunov weight was asked for.
    pub lyapunov: Option<lyapunov::LyapunovWeight>,
    /// The robust invariant set, when asked for.
    pub invariant: Option<invariant::InvariantSet>,
}

impl LocalGainIngredients {
    /// One line for the build log: K, the spectral radius, λ/λ*, c, P's rows, Z_T's rows.
    pub(crate) fn summary(&self) -> String {
        let mut out = format!(
            "terminal ingredients: K = {:?} (largest vertex spectral radius {:.4})",
            self.gain, self.spectral_radius
        );
        if let Some(w) = &self.lyapunov {
            out.push_str(&format!(
                "; P = {:?} = c/(1 − λ*)·P0 with λ = {}, λ* = {:.4}, c = {:.4e}, {} rows after {} \
                 iterations",
                w.p,
                w.polytope.target,
                w.polytope.achieved,
                w.c,
                w.p.len(),
                w.polytope.iterations
            ));
        }
        if let Some(z) = &self.invariant {
            out.push_str(&format!(
                "; Z_T = maximal RPI set of u = K z: {} rows after {} iterations, inradius {:.4e}",
                z.set.len(),
                z.iterations,
                z.inradius
            ));
        }
        out
    }
}

/// Why terminal ingredients could not be computed (one line, names the cause and the fix).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(crate) enum TerminalError {
    /// Step 1 failed.
    #[error("{0}")]
    Gain(String),
    /// Step 1: the LQR of the average system failed.
    #[error("no local gain: LQR of the average system with QᵀQ, RᵀR: {0}")]
    Lqr(#[source] gain::GainError),
    /// Step 1: the spectral radius of a closed loop could not be computed.
    #[error("{0}")]
    SpectralRadius(#[source] gain::GainError),
    /// Step 2: the bounding box of the state set (the start box's scale) failed.
    #[error("the bounding box of the state set could not be computed")]
    StateBoundingBox,
    /// Step 2 failed.
    #[error("{0}")]
    Contractive(String),
    /// Step 3 failed.
    #[error("{0}")]
    Invariant(String),
}

/// Closed-loop matrices A_j + B_j K.
pub fn closed_loops(sys: &VertexSystems<'_>, k: &Mat) -> Vec<Mat> {
    sys.a
        .iter()
        .zip(&sys.b)
        .map(|(a, b)| {
            let nz = a.len();
            (0..nz)
                .map(|r| {
                    (0..nz)
                        .map(|c| {
                            a[r][c]
                                + b[r]
                                    .iter()
                                    .zip(k.iter())
                                    .map(|(bij, krow)| bij * krow[c])
                                    .sum::<f64>()
                        })
                        .collect()
                })
                .collect()
        })
        .collect()
}

/// `m x` for a row-major matrix.
pub fn apply(m: &Mat, x: &[f64]) -> Vec<f64> {
    m.iter().map(|row| crate::dense::dot(row, x)).collect()
}

/// `p m` for a row vector p.
pub fn row_times(p: &[f64], m: &Mat) -> Vec<f64> {
    let cols = m.first().map_or(0, Vec::len);
    (0..cols)
        .map(|c| p.iter().zip(m).map(|(pi, row)| pi * row[c]).sum())
        .collect()
}

/// `‖x‖∞`.
pub(crate) fn inf_norm(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Computes the gain and the requested ingredients.
pub(crate) fn compute(
    sys: &VertexSystems<'_>,
    lyapunov_contraction: Option<f64>,
    robust_invariant: bool,
) -> Result<LocalGainIngredients, TerminalError> {
    let local = gain::local_gain(sys)?;
    let closed = closed_loops(sys, &local.k);
    let lyapunov = match lyapunov_contraction {
        Some(lambda) => {
            let bounds = contractive::start_box(sys.state, sys.z_ref)?;
            let set = contractive::contractive_polytope(&closed, &bounds, lambda).map_err(|e| {
                // The spectral radius is a lower limit of any common contraction factor.
                TerminalError::Contractive(format!(
                    "{e} (λ must exceed the largest vertex spectral radius {:.4} of A_j + B_j K; \
                     or use [terminal] method = \"control_invariant\", whose λ is searched)",
                    local.spectral_radius
                ))
            })?;
            Some(lyapunov::lyapunov_weight(&set, sys.q, sys.r, &local.k)?)
        }
        None => None,
    };
    let invariant = if robust_invariant {
        Some(invariant::robust_invariant_set(sys, &local.k, &closed)?)
    } else {
        None
    };
    Ok(LocalGainIngredients {
        gain: local.k,
        spectral_radius: local.spectral_radius,
        lyapunov,
        invariant,
    })
}
