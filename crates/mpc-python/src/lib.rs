//! `lpvmpc._native`: the Python extension of the explicit LPV-MPC toolchain (docs/python.md).
//!
//! A thin layer: every computation is a call into `mpc_compile` (spec reading, compile,
//! verify, simulate, export, signing, plot geometry) or `mpc_runtime` (table parsing and
//! evaluation). This crate only converts between Python/numpy values and those calls, and
//! turns their errors into Python exceptions.

use pyo3::prelude::*;

mod arrays;
mod compile;
mod errors;
mod problem;
mod simulate;
mod table;

/// The native module; `lpvmpc/__init__.py` re-exports it with the plotting helpers.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SpecError", py.get_type::<errors::SpecError>())?;
    m.add("CompileError", py.get_type::<errors::CompileError>())?;
    m.add("TableError", py.get_type::<errors::TableError>())?;
    m.add("OutsideError", py.get_type::<errors::OutsideError>())?;
    m.add("SignatureError", py.get_type::<errors::SignatureError>())?;
    m.add_class::<problem::Problem>()?;
    m.add_class::<table::Table>()?;
    m.add_function(wrap_pyfunction!(compile::compile, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(table::keygen, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
