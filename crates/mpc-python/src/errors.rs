//! The Python exceptions of the module, and the conversions of the library's errors.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    lpvmpc,
    SpecError,
    PyValueError,
    "A problem definition is invalid: `field` names the keyword (or the TOML field of a \
     file), `toml_field` the spec field, `line` the line of the TOML text (or None), `kind` \
     the class (schema, value, dimension, geometry, syntax, io)."
);
create_exception!(
    lpvmpc,
    CompileError,
    PyRuntimeError,
    "A compile failed (a work limit, an infeasible problem, a failed certificate)."
);
create_exception!(
    lpvmpc,
    TableError,
    PyValueError,
    "Table bytes or a table file are unusable (unreadable, corrupt, wrong format)."
);
create_exception!(
    lpvmpc,
    OutsideError,
    PyException,
    "The state's ẑ lies outside every region of the table (attribute `max_violation`)."
);
create_exception!(
    lpvmpc,
    SignatureError,
    PyException,
    "A signature check failed (unsigned table, another key, changed bytes, bad key)."
);

/// A `ValueError` with `message`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// The runtime's evaluation error as a Python exception: `OutsideError` for a state outside
/// the partition, `ValueError` for bad input, `TableError` for a damaged table.
pub fn eval_error(py: Python<'_>, e: mpc_runtime::EvalError) -> PyErr {
    use mpc_runtime::EvalError as E;
    match e {
        E::Outside { max_violation } => {
            let err = OutsideError::new_err(format!(
                "ẑ lies outside every region of the table (least violation {max_violation:e})"
            ));
            // Setting an attribute on a fresh exception instance cannot fail in practice;
            // if it did, the exception is still raised without it.
            let _ = err.value(py).setattr("max_violation", max_violation);
            err
        }
        E::Corrupt => TableError::new_err(format!("{e}")),
        other => value_error(format!("{other}")),
    }
}
