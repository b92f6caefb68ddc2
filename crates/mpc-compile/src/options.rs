//! The error of every options struct's `validate()`, and the checks they share.
//!
//! Modelled on Clarabel's settings (`DefaultSettings::validate` returning which field is
//! bad): each options struct of the library has `validate(&self) -> Result<(), OptionsError>`,
//! called where the options enter the library (the entry point returns the error before any
//! work), and the error names the struct, the field, the value and the rule it breaks.

/// An option outside its domain.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{options}.{field} = {value}: {expected}")]
pub struct OptionsError {
    /// The options struct (`MplpOptions`, `CompileOptions`, ...).
    pub options: &'static str,
    /// The field, with the path of a nested struct (`simplex.pivot_tol`).
    pub field: String,
    /// The value given.
    pub value: String,
    /// What the field must be ("a finite number > 0", ...).
    pub expected: String,
}

impl OptionsError {
    /// The error for `field` of `options` with `value`, which must be `expected`.
    pub(crate) fn new(
        options: &'static str,
        field: &str,
        value: impl std::fmt::Debug,
        expected: impl Into<String>,
    ) -> Self {
        Self {
            options,
            field: field.to_string(),
            value: format!("{value:?}"),
            expected: expected.into(),
        }
    }

    /// The same error seen from an enclosing options struct: `outer.prefix.field`.
    pub(crate) fn within(self, options: &'static str, prefix: &str) -> Self {
        Self {
            options,
            field: format!("{prefix}.{}", self.field),
            ..self
        }
    }
}

/// `Ok` when `v` is finite and > 0.
pub(crate) fn positive(options: &'static str, field: &str, v: f64) -> Result<(), OptionsError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(OptionsError::new(options, field, v, "a finite number > 0"))
    }
}

/// `Ok` when `v` is finite and >= 0.
pub(crate) fn non_negative(options: &'static str, field: &str, v: f64) -> Result<(), OptionsError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(OptionsError::new(options, field, v, "a finite number >= 0"))
    }
}

/// `Ok` when `v` is in `1..=max` (a count with a limit).
pub(crate) fn count_in(
    options: &'static str,
    field: &str,
    v: usize,
    max: usize,
) -> Result<(), OptionsError> {
    if (1..=max).contains(&v) {
        Ok(())
    } else {
        Err(OptionsError::new(
            options,
            field,
            v,
            format!("in 1..={max}"),
        ))
    }
}

/// `Ok` when every entry of `v` is finite.
pub(crate) fn all_finite(
    options: &'static str,
    field: &str,
    v: &[f64],
) -> Result<(), OptionsError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(OptionsError::new(
            options,
            &format!("{field}[{i}]"),
            v[i],
            "finite",
        )),
        None => Ok(()),
    }
}

/// `Ok` when the count `v` is at least 1 (a `usize` count is passed `as u64`).
pub(crate) fn at_least_one(options: &'static str, field: &str, v: u64) -> Result<(), OptionsError> {
    if v >= 1 {
        Ok(())
    } else {
        Err(OptionsError::new(options, field, v, "at least 1"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_struct_field_value_and_rule() {
        let e = positive("SimplexOptions", "pivot_tol", -1e-9).unwrap_err();
        assert_eq!(
            e.to_string(),
            "SimplexOptions.pivot_tol = -1e-9: a finite number > 0"
        );
        let e = e.within("MplpOptions", "simplex");
        assert_eq!(
            e.to_string(),
            "MplpOptions.simplex.pivot_tol = -1e-9: a finite number > 0"
        );
        assert!(positive("X", "f", f64::NAN).is_err());
        assert!(positive("X", "f", f64::INFINITY).is_err());
        assert!(positive("X", "f", 0.0).is_err());
        assert!(positive("X", "f", 1e-300).is_ok());
        assert!(non_negative("X", "f", 0.0).is_ok());
        assert!(non_negative("X", "f", -0.0).is_ok());
        assert!(non_negative("X", "f", -1e-300).is_err());
        assert!(at_least_one("X", "n", 0).is_err());
        assert!(at_least_one("X", "n", 1).is_ok());
        assert_eq!(
            count_in("X", "steps", 0, 9).unwrap_err().to_string(),
            "X.steps = 0: in 1..=9"
        );
        assert!(count_in("X", "steps", 9, 9).is_ok() && count_in("X", "steps", 10, 9).is_err());
        assert_eq!(
            all_finite("X", "z0", &[1.0, f64::NAN])
                .unwrap_err()
                .to_string(),
            "X.z0[1] = NaN: finite"
        );
    }
}
