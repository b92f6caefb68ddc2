//! The mpLP in MPT's convention and its validation.

use serde::{Deserialize, Serialize};

use super::MplpError;
use crate::geometry::HPolytope;

/// `min_z c'z + d'x  s.t.  G z <= w + S x,  Aeq z = beq + Seq x,  A_th x <= b_th`.
///
/// Field names follow the JSON interchange format of `mpc-compile solve-mplp`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mplp {
    /// Cost on the decision variables `z` (length nz).
    pub c: Vec<f64>,
    /// Cost on the parameter `x` (length nx); zero when absent.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub d: Vec<f64>,
    /// Inequality rows on `z` (m × nz).
    #[serde(rename = "G")]
    pub g: Vec<Vec<f64>>,
    /// Inequality right-hand side constant (m).
    pub w: Vec<f64>,
    /// Inequality right-hand side parameter coefficients (m × nx).
    #[serde(rename = "S")]
    pub s: Vec<Vec<f64>>,
    /// Equality rows (me × nz).
    #[serde(rename = "Aeq", default, skip_serializing_if = "Vec::is_empty")]
    pub aeq: Vec<Vec<f64>>,
    /// Equality right-hand side constant (me).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub beq: Vec<f64>,
    /// Equality right-hand side parameter coefficients (me × nx).
    #[serde(rename = "Seq", default, skip_serializing_if = "Vec::is_empty")]
    pub seq: Vec<Vec<f64>>,
    /// Parameter set rows (p × nx); must describe a bounded set.
    #[serde(rename = "A_th")]
    pub a_th: Vec<Vec<f64>>,
    /// Parameter set right-hand side (p).
    pub b_th: Vec<f64>,
}

impl Mplp {
    /// Number of decision variables.
    pub fn nz(&self) -> usize {
        self.c.len()
    }

    /// Number of parameters.
    pub fn nx(&self) -> usize {
        self.a_th.first().map_or(0, Vec::len)
    }

    /// Parameter set as a polytope.
    pub fn parameter_set(&self) -> HPolytope {
        HPolytope::new(self.a_th.clone(), self.b_th.clone())
    }

    /// Check dimensions and finiteness; errors name the offending field.
    pub(crate) fn validate(&self) -> Result<(), MplpError> {
        let nz = self.nz();
        let nx = self.nx();
        let bad = |field: String, msg: String| Err(MplpError::Invalid { field, msg });
        if nz == 0 {
            return bad(
                "c".into(),
                "at least one decision variable is required".into(),
            );
        }
        if nx == 0 {
            return bad(
                "A_th".into(),
                "the parameter set needs at least one row with nx >= 1 columns".into(),
            );
        }
        if !self.d.is_empty() && self.d.len() != nx {
            return bad(
                "d".into(),
                format!("expected length nx = {nx}, found {}", self.d.len()),
            );
        }
        let m = self.g.len();
        check_matrix("G", &self.g, m, nz)?;
        check_vector("w", &self.w, m)?;
        check_matrix("S", &self.s, m, nx)?;
        let me = self.aeq.len();
        check_matrix("Aeq", &self.aeq, me, nz)?;
        check_vector("beq", &self.beq, me)?;
        if me > 0 || !self.seq.is_empty() {
            check_matrix("Seq", &self.seq, me, nx)?;
        }
        check_matrix("A_th", &self.a_th, self.a_th.len(), nx)?;
        check_vector("b_th", &self.b_th, self.a_th.len())?;
        check_vector("c", &self.c, nz)?;
        if !self.d.is_empty() {
            check_vector("d", &self.d, nx)?;
        }
        Ok(())
    }
}

fn check_vector(field: &str, v: &[f64], len: usize) -> Result<(), MplpError> {
    if v.len() != len {
        return Err(MplpError::Invalid {
            field: field.into(),
            msg: format!("expected length {len}, found {}", v.len()),
        });
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(MplpError::Invalid {
            field: format!("{field}[{i}]"),
            msg: "value is not finite".into(),
        });
    }
    Ok(())
}

fn check_matrix(field: &str, a: &[Vec<f64>], rows: usize, cols: usize) -> Result<(), MplpError> {
    if a.len() != rows {
        return Err(MplpError::Invalid {
            field: field.into(),
            msg: format!("expected {rows} rows, found {}", a.len()),
        });
    }
    for (i, r) in a.iter().enumerate() {
        check_vector(&format!("{field}[{i}]"), r, cols)?;
    }
    Ok(())
}
