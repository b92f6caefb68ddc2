//! `Problem`: a spec read from TOML, or built from numpy arrays and keywords that are the
//! spec's own fields. Both go through `mpc_compile::spec::Problem::from_toml_str`, so the
//! validation is the TOML one; errors name the keyword.

use std::path::PathBuf;

use mpc_compile::spec::{self, Norm, SpecError as LibSpecError};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crate::arrays::{np_mat, np_vec};
use crate::errors::SpecError;

/// (keyword, TOML table, TOML key), in the order the TOML text is written.
pub const KEYWORDS: &[(&str, &str, &str)] = &[
    ("name", "problem", "name"),
    ("norm", "problem", "norm"),
    ("horizon", "problem", "horizon"),
    ("polya_degree", "problem", "polya_degree"),
    ("input_degree", "problem", "input_degree"),
    ("vertex_penalty", "problem", "vertex_penalty"),
    ("cost_bound", "problem", "cost_bound"),
    ("A", "system", "A"),
    ("B", "system", "B"),
    ("E", "system", "E"),
    ("f", "system", "f"),
    ("state_lower", "state", "lower"),
    ("state_upper", "state", "upper"),
    ("state_A", "state", "A"),
    ("state_b", "state", "b"),
    ("input_lower", "input", "lower"),
    ("input_upper", "input", "upper"),
    ("input_A", "input", "A"),
    ("input_b", "input", "b"),
    ("terminal_lower", "terminal", "lower"),
    ("terminal_upper", "terminal", "upper"),
    ("terminal_A", "terminal", "A"),
    ("terminal_b", "terminal", "b"),
    ("terminal_method", "terminal", "method"),
    ("terminal_contraction", "terminal", "contraction"),
    ("terminal_max_iterations", "terminal", "max_iterations"),
    ("terminal_max_rows", "terminal", "max_rows"),
    ("disturbance_lower", "disturbance", "lower"),
    ("disturbance_upper", "disturbance", "upper"),
    ("disturbance_A", "disturbance", "A"),
    ("disturbance_b", "disturbance", "b"),
    ("disturbance_vertices", "disturbance", "vertices"),
    ("Q", "cost", "Q"),
    ("R", "cost", "R"),
    ("P", "cost", "P"),
    ("contraction", "cost", "contraction"),
    ("z_ref", "cost", "z_ref"),
    ("u_ref", "cost", "u_ref"),
    ("exploration_lower", "exploration", "lower"),
    ("exploration_upper", "exploration", "upper"),
    ("scheduling_pieces", "scheduling", "pieces"),
    ("scheduling_split", "scheduling", "split"),
    ("tolerance_abs", "approximation", "tolerance_abs"),
    ("tolerance_rel", "approximation", "tolerance_rel"),
    ("max_regions", "approximation", "max_regions"),
    ("precision", "table", "precision"),
    ("max_rounding_violation", "table", "max_rounding_violation"),
];

/// A set {x : A x <= b} as numpy (A, b).
type HRep<'py> = (
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray1<f64>>,
);

/// Name given to a problem built from keywords without `name=`.
const DEFAULT_NAME: &str = "problem";

/// The file name errors of a keyword-built problem name.
const KEYWORD_SOURCE: &str = "Problem(...)";

/// A validated MPC problem (the spec of docs/spec.md).
///
/// Build it from a TOML file (`Problem.from_toml(path)`), TOML text
/// (`Problem.from_toml_str(text)`) or numpy arrays and keywords named as the spec's fields:
/// `A=[A_0, ...]`, `B=`, `E=`, `f=` (one per vertex of Θ), `state_lower=`/`state_upper=` or
/// `state_A=`/`state_b=`, `input_lower=`/`input_upper=` or `input_A=`/`input_b=`, `Q`, `R`,
/// `P`, `norm`, `horizon`, `polya_degree`, `input_degree`, `vertex_penalty`, `cost_bound`, and
/// `terminal_*`, `disturbance_*`, `exploration_*`, `scheduling_pieces`, `scheduling_split`,
/// `tolerance_abs`, `tolerance_rel`, `max_regions`, `precision`, `max_rounding_violation`,
/// `contraction`, `z_ref`, `u_ref`, `name`. Omitted `name` is "problem"; omitted
/// `cost_bound` is the rule of docs/spec.md computed from the sets (see docs/python.md).
/// Invalid input raises `SpecError` naming the keyword.
#[pyclass(module = "lpvmpc", frozen)]
pub struct Problem {
    pub inner: spec::Problem,
    /// The TOML text the problem was read from (or written for the keywords).
    pub text: String,
    /// Where it came from (a path, or `Problem(...)`).
    pub source: String,
}

/// The keyword of a spec field path (`system.A[1]` → `A[1]`), or the path itself.
fn keyword_of(path: &str) -> String {
    let best = KEYWORDS
        .iter()
        .filter_map(|(kw, table, key)| {
            let full = format!("{table}.{key}");
            let rest = path.strip_prefix(&full)?;
            (rest.is_empty() || rest.starts_with('[') || rest.starts_with('.'))
                .then(|| format!("{kw}{rest}"))
        })
        .next();
    if let Some(k) = best {
        return k;
    }
    // A whole table: name its keywords.
    let kws: Vec<&str> = KEYWORDS
        .iter()
        .filter(|(_, table, _)| *table == path)
        .map(|(kw, _, _)| *kw)
        .collect();
    if kws.is_empty() {
        path.to_string()
    } else {
        kws.join("/")
    }
}

/// `text` with every spec field path (`state.upper[0]`) written as its keyword
/// (`state_upper[0]`).
fn keywords_in(text: &str) -> String {
    let mut fields: Vec<(String, &str)> = KEYWORDS
        .iter()
        .map(|(kw, table, key)| (format!("{table}.{key}"), *kw))
        .collect();
    // Longest first, so that `system.A` does not rewrite a part of a longer path.
    fields.sort_by_key(|(f, _)| std::cmp::Reverse(f.len()));
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    'outer: while !rest.is_empty() {
        for (field, kw) in &fields {
            if let Some(after) = rest.strip_prefix(field.as_str()) {
                let boundary = !after.starts_with(|c: char| c.is_alphanumeric() || c == '_');
                let start = out.is_empty()
                    || !out.ends_with(|c: char| c.is_alphanumeric() || c == '_' || c == '.');
                if boundary && start {
                    out.push_str(kw);
                    rest = after;
                    continue 'outer;
                }
            }
        }
        let c = rest.chars().next().expect("not empty");
        out.push(c);
        rest = &rest[c.len_utf8()..];
    }
    out
}

/// The library's spec error as `SpecError`; with `keywords`, the field is named by its
/// keyword (and the TOML position, which the user never wrote, is left out).
pub fn spec_error(py: Python<'_>, e: &LibSpecError, keywords: bool) -> PyErr {
    let kind = format!("{:?}", e.kind).to_lowercase();
    let (field, message) = if keywords {
        let kw = keyword_of(&e.path);
        let text = keywords_in(&e.message);
        let message = if kw == e.path {
            format!("{}: {text}", e.path)
        } else {
            format!("{kw} (spec field {}): {text}", e.path)
        };
        (kw, message)
    } else {
        (e.path.clone(), e.to_string())
    };
    let err = SpecError::new_err(message);
    let v = err.value(py);
    // Attributes of a fresh exception instance; a failure leaves the message intact.
    let _ = v.setattr("field", field);
    let _ = v.setattr("toml_field", e.path.clone());
    let _ = v.setattr("line", if keywords { None } else { e.line() });
    let _ = v.setattr("kind", kind);
    err
}

/// A Python value as a TOML value: numbers, strings, booleans, nested lists/tuples and
/// numpy arrays (through `tolist()`).
fn to_toml(v: &Bound<'_, PyAny>, kw: &str) -> PyResult<toml::Value> {
    let v = if v.hasattr("tolist")? && !v.is_instance_of::<PyString>() {
        v.call_method0("tolist")?
    } else {
        v.clone()
    };
    if let Ok(b) = v.downcast::<pyo3::types::PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if let Ok(i) = v.downcast::<pyo3::types::PyInt>() {
        return Ok(match i.extract::<i64>() {
            Ok(i) => toml::Value::Integer(i),
            Err(_) => toml::Value::Float(i.extract::<f64>()?),
        });
    }
    if let Ok(x) = v.downcast::<pyo3::types::PyFloat>() {
        return Ok(toml::Value::Float(x.value()));
    }
    if let Ok(s) = v.downcast::<PyString>() {
        return Ok(toml::Value::String(s.extract::<String>()?));
    }
    if let Ok(l) = v.downcast::<PyList>() {
        return l
            .iter()
            .map(|x| to_toml(&x, kw))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    if let Ok(t) = v.downcast::<PyTuple>() {
        return t
            .iter()
            .map(|x| to_toml(&x, kw))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(PyTypeError::new_err(format!(
        "{kw}: expected numbers, strings, lists or numpy arrays, found {}",
        v.get_type().name()?
    )))
}

/// The TOML text of the keywords (tables in spec order, keys in `KEYWORDS` order).
fn toml_text(values: &[(&str, &str, toml::Value)]) -> String {
    let mut root = toml::Table::new();
    for (table, key, value) in values {
        let t = root
            .entry(table.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(t) = t {
            t.insert(key.to_string(), value.clone());
        }
    }
    // Ordered as the spec lists its tables (the toml crate keeps insertion order only with
    // `preserve_order`, so write table by table).
    let mut text = String::new();
    let mut seen: Vec<&str> = Vec::new();
    for (_, table, _) in KEYWORDS {
        if seen.contains(table) {
            continue;
        }
        seen.push(table);
        let Some(toml::Value::Table(t)) = root.get(*table) else {
            continue;
        };
        if !text.is_empty() {
            text.push('\n');
        }
        text.push_str(&format!("[{table}]\n"));
        for (_, tb, key) in KEYWORDS.iter().filter(|(_, tb, _)| tb == table) {
            debug_assert_eq!(tb, table);
            if let Some(v) = t.get(*key) {
                text.push_str(&format!("{key} = {v}\n"));
            }
        }
    }
    text
}

/// `‖M x‖` in the spec's norm.
fn norm(norm: Norm, m: &[Vec<f64>], x: &[f64]) -> f64 {
    let rows = m
        .iter()
        .map(|r| r.iter().zip(x).map(|(a, b)| a * b).sum::<f64>().abs());
    match norm {
        Norm::One => rows.sum(),
        Norm::Inf => rows.fold(0.0, f64::max),
    }
}

/// The rule of docs/spec.md, "Choosing cost_bound": `N·(max_Z ‖Q(z − z_ref)‖ + max_U
/// ‖R(u − u_ref)‖) + max_{Z_T} ‖P(z − z_ref)‖` (maxima at the sets' vertices), rounded up to
/// two significant digits.
fn cost_bound_rule(p: &spec::Problem) -> Result<f64, String> {
    let max_over = |set: &mpc_compile::geometry::HPolytope, m: &[Vec<f64>], r: &[f64]| {
        let vs = set.vertices().map_err(|e| format!("{e:?}"))?;
        Ok::<f64, String>(vs.iter().fold(0.0f64, |acc, v| {
            let d: Vec<f64> = v.iter().zip(r).map(|(a, b)| a - b).collect();
            acc.max(norm(p.norm, m, &d))
        }))
    };
    let stage = max_over(&p.state_set, &p.q, &p.z_ref)? + max_over(&p.input_set, &p.r, &p.u_ref)?;
    let bound = p.horizon as f64 * stage + max_over(&p.terminal_set, &p.p, &p.z_ref)?;
    if !(bound.is_finite() && bound > 0.0) {
        return Ok(1.0);
    }
    let scale = 10f64.powf(bound.log10().floor() - 1.0);
    Ok((bound / scale).ceil() * scale)
}

impl Problem {
    fn parse(py: Python<'_>, text: String, source: String, keywords: bool) -> PyResult<Self> {
        let inner = py
            .allow_threads(|| spec::Problem::from_toml_str(&text, &source))
            .map_err(|e| spec_error(py, &e, keywords))?;
        Ok(Self {
            inner,
            text,
            source,
        })
    }
}

#[pymethods]
impl Problem {
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn new(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut values: Vec<(&str, &str, toml::Value)> = Vec::new();
        if let Some(kwargs) = kwargs {
            for (k, _) in kwargs.iter() {
                let k: String = k.extract()?;
                if !KEYWORDS.iter().any(|(kw, _, _)| *kw == k) {
                    let all: Vec<&str> = KEYWORDS.iter().map(|(kw, _, _)| *kw).collect();
                    return Err(PyTypeError::new_err(format!(
                        "Problem() got an unexpected keyword '{k}'; the keywords are the spec's fields: {}",
                        all.join(", ")
                    )));
                }
            }
            for (kw, table, key) in KEYWORDS {
                if let Some(v) = kwargs.get_item(kw)? {
                    if !v.is_none() {
                        values.push((table, key, to_toml(&v, kw)?));
                    }
                }
            }
        }
        if !values
            .iter()
            .any(|(t, k, _)| *t == "problem" && *k == "name")
        {
            values.insert(
                0,
                ("problem", "name", toml::Value::String(DEFAULT_NAME.into())),
            );
        }
        let source = KEYWORD_SOURCE.to_string();
        if values
            .iter()
            .any(|(t, k, _)| *t == "problem" && *k == "cost_bound")
        {
            return Self::parse(py, toml_text(&values), source, true);
        }
        // No cost_bound: validate with the largest accepted one, then write the rule's value.
        let mut trial = values.clone();
        trial.push(("problem", "cost_bound", toml::Value::Float(1e12)));
        let first = Self::parse(py, toml_text(&trial), source.clone(), true)?;
        let bound = cost_bound_rule(&first.inner).map_err(|e| {
            SpecError::new_err(format!(
                "cost_bound: not given, and the rule of docs/spec.md cannot be computed ({e}); give cost_bound="
            ))
        })?;
        values.push(("problem", "cost_bound", toml::Value::Float(bound)));
        Self::parse(py, toml_text(&values), source, true)
    }

    /// Read and validate a spec file (errors name file, line and field).
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let inner = py
            .allow_threads(|| spec::Problem::from_file(&path))
            .map_err(|e| spec_error(py, &e, false))?;
        // from_file has read it as a small regular UTF-8 file.
        let text = mpc_compile::input::read_bounded_text(&path, spec::MAX_SPEC_BYTES as u64)
            .map_err(|e| SpecError::new_err(format!("{}: {e}", path.display())))?;
        Ok(Self {
            inner,
            text,
            source: path.display().to_string(),
        })
    }

    /// Validate spec text; `name` is the file name errors give.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn from_toml_str(py: Python<'_>, text: String, name: &str) -> PyResult<Self> {
        Self::parse(py, text, name.to_string(), false)
    }

    /// The TOML text of the problem: `Problem.from_toml_str(p.to_toml())` is the same problem
    /// (same `spec_hash`).
    fn to_toml(&self) -> String {
        self.text.clone()
    }

    /// Write `to_toml()` to `path` (atomically).
    fn save_toml(&self, path: PathBuf) -> PyResult<()> {
        mpc_compile::table::write_bytes_atomically(self.text.as_bytes(), &path)
            .map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("{}: {e}", path.display())))
    }

    /// The problem name (`[problem] name`).
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }
    /// State dimension nz.
    #[getter]
    fn nz(&self) -> usize {
        self.inner.nz
    }
    /// Input dimension nu.
    #[getter]
    fn nu(&self) -> usize {
        self.inner.nu
    }
    /// Number of vertices of the parameter simplex Θ.
    #[getter]
    fn ntheta(&self) -> usize {
        self.inner.ntheta
    }
    /// Disturbance dimension nv (0 without `E`).
    #[getter]
    fn nv(&self) -> usize {
        self.inner.nv
    }
    /// Horizon N.
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.horizon
    }
    /// Pólya degree Np.
    #[getter]
    fn polya_degree(&self) -> usize {
        self.inner.polya_degree
    }
    /// Degree d of the input law in θ.
    #[getter]
    fn input_degree(&self) -> usize {
        self.inner.input_degree
    }
    /// The cost norm: "1" or "inf".
    #[getter]
    fn norm(&self) -> &'static str {
        match self.inner.norm {
            Norm::One => "1",
            Norm::Inf => "inf",
        }
    }
    /// The first-stage vertex penalty ε'.
    #[getter]
    fn vertex_penalty(&self) -> f64 {
        self.inner.vertex_penalty
    }
    /// The epigraph bound (given, or the rule of docs/spec.md).
    #[getter]
    fn cost_bound(&self) -> f64 {
        self.inner.cost_bound
    }
    /// SHA-256 of the canonical spec (hex), as `mpc-compile inspect` prints it.
    #[getter]
    fn spec_hash(&self) -> String {
        spec::hex(&self.inner.canonical_hash())
    }
    /// Vertex matrices A_j (list of nz × nz arrays).
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, numpy::PyArray2<f64>>>> {
        self.inner
            .a
            .iter()
            .map(|m| np_mat(py, m, self.inner.nz))
            .collect()
    }
    /// Vertex matrices B_j (list of nz × nu arrays).
    #[getter(B)]
    fn b<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, numpy::PyArray2<f64>>>> {
        self.inner
            .b
            .iter()
            .map(|m| np_mat(py, m, self.inner.nu))
            .collect()
    }
    /// Vertex matrices E_j (list of nz × nv arrays; empty when nv = 0).
    #[getter(E)]
    fn e<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, numpy::PyArray2<f64>>>> {
        self.inner
            .e
            .iter()
            .map(|m| np_mat(py, m, self.inner.nv))
            .collect()
    }
    /// Vertex offsets f_j (list of nz vectors).
    #[getter(f)]
    fn f<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, numpy::PyArray1<f64>>> {
        self.inner.f.iter().map(|v| np_vec(py, v)).collect()
    }
    /// State weight Q.
    #[getter(Q)]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        np_mat(py, &self.inner.q, self.inner.nz)
    }
    /// Input weight R.
    #[getter(R)]
    fn r<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        np_mat(py, &self.inner.r, self.inner.nu)
    }
    /// The terminal weight (given, or computed for `P = "lyapunov"`).
    #[getter(P)]
    fn p<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        np_mat(py, &self.inner.p, self.inner.nz)
    }
    /// State reference z_ref.
    #[getter]
    fn z_ref<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        np_vec(py, &self.inner.z_ref)
    }
    /// Input reference u_ref.
    #[getter]
    fn u_ref<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        np_vec(py, &self.inner.u_ref)
    }
    /// The state set Z as (A, b) with Z = {z : A z <= b}.
    #[getter]
    fn state_set<'py>(&self, py: Python<'py>) -> PyResult<HRep<'py>> {
        let s = &self.inner.state_set;
        Ok((np_mat(py, &s.a, self.inner.nz)?, np_vec(py, &s.b)))
    }
    /// The input set U as (A, b).
    #[getter]
    fn input_set<'py>(&self, py: Python<'py>) -> PyResult<HRep<'py>> {
        let s = &self.inner.input_set;
        Ok((np_mat(py, &s.a, self.inner.nu)?, np_vec(py, &s.b)))
    }
    /// The terminal set Z_T as (A, b) (given, or computed for `terminal_method`).
    #[getter]
    fn terminal_set<'py>(&self, py: Python<'py>) -> PyResult<HRep<'py>> {
        let s = &self.inner.terminal_set;
        Ok((np_mat(py, &s.a, self.inner.nz)?, np_vec(py, &s.b)))
    }
    /// The scheduling pieces: one (vertices × nθ) array per piece.
    #[getter]
    fn pieces<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, numpy::PyArray2<f64>>>> {
        self.inner
            .scheduling
            .pieces
            .iter()
            .map(|vs| np_mat(py, vs, self.inner.ntheta))
            .collect()
    }

    fn __repr__(&self) -> String {
        let p = &self.inner;
        format!(
            "Problem(name={:?}, nz={}, nu={}, ntheta={}, nv={}, horizon={}, norm={:?}, polya_degree={}, input_degree={})",
            p.name, p.nz, p.nu, p.ntheta, p.nv, p.horizon, self.norm(), p.polya_degree, p.input_degree
        )
    }
}
