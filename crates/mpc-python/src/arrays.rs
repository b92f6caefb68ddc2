//! Conversions between Python/numpy values and the library's vectors and matrices.

use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::value_error;

/// `obj` as a C-contiguous float64 numpy array (`numpy.ascontiguousarray(obj, float)`);
/// the error names `what`.
pub fn f64_array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    what: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", np.getattr("float64")?)?;
    let arr = np
        .call_method("ascontiguousarray", (obj,), Some(&kwargs))
        .map_err(|e| value_error(format!("{what}: expected an array of numbers ({e})")))?;
    arr.downcast_into::<PyArrayDyn<f64>>()
        .map_err(|_| value_error(format!("{what}: expected an array of numbers")))
}

/// A vector of `n` finite numbers (`n = None`: any length); errors name `what`.
pub fn vector(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    what: &str,
    n: Option<usize>,
) -> PyResult<Vec<f64>> {
    let arr = f64_array(py, obj, what)?;
    let shape = arr.shape().to_vec();
    if shape.len() != 1 || n.is_some_and(|n| shape[0] != n) {
        let want = n.map_or("(n,)".to_string(), |n| format!("({n},)"));
        return Err(value_error(format!(
            "{what}: expected a vector of shape {want}, found shape {shape:?}"
        )));
    }
    let v = arr.readonly().as_slice()?.to_vec();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(value_error(format!(
            "{what}: entry {i} is {} (give finite numbers)",
            v[i]
        )));
    }
    Ok(v)
}

/// A numpy vector.
pub fn np_vec<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// A numpy matrix from rows (all of one length; `cols` gives the width of an empty list).
pub fn np_mat<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    np_flat(
        py,
        rows.iter().flatten().copied().collect(),
        rows.len(),
        cols,
    )
}

/// A numpy matrix of `r × c` from row-major `data`.
pub fn np_flat<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    r: usize,
    c: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_vec(py, data).reshape([r, c])
}

/// `serde_json` value → Python object (through the `json` module: dicts, lists, numbers).
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| value_error(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}
