//! `Table`: the bytes of a compiled table with the runtime's parsed view of them;
//! evaluation (one point or a numpy batch), inspection, verification, C export, signing.

use std::path::{Path, PathBuf};

use mpc_compile::table::sign::{parse_public_key_file, public_key_file, sign_table, Ed25519Signer};
use mpc_compile::table::{parse_table, read_table_bytes, write_bytes_atomically, TableLoadError};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyIndexError, PyOSError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::arrays::{f64_array, json_to_py, np_flat, np_vec};
use crate::errors::{eval_error, value_error, SignatureError, TableError};
use crate::problem::Problem;

/// Largest key file read (as the CLI's 64 KiB).
const MAX_KEY_FILE: u64 = 64 * 1024;

/// The parsed view and the bytes it borrows. `view` borrows `bytes`' heap allocation, which
/// is never changed, moved or freed while `view` lives: it is declared first, so it is
/// dropped first, and neither field is ever replaced.
struct Parsed {
    view: mpc_runtime::Table<'static>,
    bytes: Box<[u8]>,
}

impl Parsed {
    fn new(bytes: Vec<u8>) -> Result<Self, mpc_runtime::TableError> {
        let bytes = bytes.into_boxed_slice();
        // SAFETY: the slice points into the boxed allocation owned by the same struct (see
        // `Parsed`); the 'static view is only handed out reborrowed for `&self`.
        let slice: &'static [u8] =
            unsafe { std::slice::from_raw_parts(bytes.as_ptr(), bytes.len()) };
        let view = mpc_runtime::Table::parse(slice)?;
        Ok(Self { view, bytes })
    }
    fn view(&self) -> &mpc_runtime::Table<'_> {
        &self.view
    }
}

/// A compiled table (the bytes `mpc-compile build` writes), read-only.
///
/// `Table.load(path)`, `Table.from_bytes(b)` or `compile(problem)`; `save(path)`,
/// `to_bytes()`; `evaluate(z, theta)`, `evaluate_batch(Z, Theta)`; `regions(piece)`;
/// `verify(problem)`, `export_c(dir)`, `sign(key)`, `verify_signature(pub)`.
#[pyclass(module = "lpvmpc", frozen)]
pub struct Table {
    parsed: Parsed,
    source: String,
    report: Option<Py<PyAny>>,
}

fn table_error(source: &str, e: mpc_runtime::TableError) -> PyErr {
    TableError::new_err(format!("{source}: not a valid table: {e}"))
}

fn load_error(e: TableLoadError) -> PyErr {
    match e {
        TableLoadError::Read { .. } => PyOSError::new_err(e.to_string()),
        other => TableError::new_err(other.to_string()),
    }
}

impl Table {
    pub fn new(bytes: Vec<u8>, source: String, report: Option<Py<PyAny>>) -> PyResult<Self> {
        let parsed = Parsed::new(bytes).map_err(|e| table_error(&source, e))?;
        Ok(Self {
            parsed,
            source,
            report,
        })
    }
    pub fn view(&self) -> &mpc_runtime::Table<'_> {
        self.parsed.view()
    }
    pub fn bytes(&self) -> &[u8] {
        &self.parsed.bytes
    }
    fn piece_index(&self, piece: usize) -> PyResult<usize> {
        let n = self.view().piece_count();
        if piece >= n {
            return Err(PyIndexError::new_err(format!(
                "piece {piece}: the table has {n} scheduling piece{} (give 0..={})",
                if n == 1 { "" } else { "s" },
                n - 1
            )));
        }
        Ok(piece)
    }
}

/// Reads a key file (a small regular text file); errors name it.
fn read_key(path: &Path, what: &str) -> PyResult<String> {
    mpc_compile::input::read_bounded_text(path, MAX_KEY_FILE)
        .map_err(|e| PyOSError::new_err(format!("{what} '{}': {e}", path.display())))
}

/// Writes `contents` to a new file `path` with permissions `mode` (never replaces a file).
fn create_new(path: &Path, contents: &str, mode: u32) -> PyResult<()> {
    use std::io::Write;
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(mode);
    }
    #[cfg(not(unix))]
    let _ = mode;
    let mut f = o.open(path).map_err(|e| {
        PyOSError::new_err(format!(
            "'{}': {e} (keygen never replaces a key file)",
            path.display()
        ))
    })?;
    f.write_all(contents.as_bytes())
        .and_then(|_| f.sync_all())
        .map_err(|e| PyOSError::new_err(format!("'{}': {e}", path.display())))
}

/// Generate an Ed25519 key pair as `mpc-compile keygen` does: `path` (secret, mode 0600)
/// and `path + ".pub"`; refuses to replace an existing file. Returns the public key path.
#[pyfunction]
pub fn keygen(path: PathBuf) -> PyResult<PathBuf> {
    let mut pub_path = path.clone().into_os_string();
    pub_path.push(".pub");
    let pub_path = PathBuf::from(pub_path);
    for p in [&path, &pub_path] {
        if p.exists() {
            return Err(PyOSError::new_err(format!(
                "'{}' exists; keygen never replaces a key file (remove it or give another name)",
                p.display()
            )));
        }
    }
    let signer = Ed25519Signer::generate().map_err(|e| PyOSError::new_err(e.to_string()))?;
    create_new(&path, &signer.secret_key_file(), 0o600)?;
    create_new(&pub_path, &public_key_file(&signer.public_key()), 0o644)?;
    Ok(pub_path)
}

#[pymethods]
impl Table {
    /// Read a table file (errors name the file; a corrupt file raises `TableError`).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let bytes = py
            .allow_threads(|| read_table_bytes(&path))
            .map_err(load_error)?;
        parse_table(&path, &bytes).map_err(load_error)?;
        Self::new(bytes, path.display().to_string(), None)
    }

    /// A table from its bytes (`TableError` when they are not a valid table).
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        Self::new(data.to_vec(), "<bytes>".into(), None)
    }

    /// The table's bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, self.bytes())
    }

    /// Write the table to `path` atomically (a temporary file renamed over it).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        write_bytes_atomically(self.bytes(), &path)
            .map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))
    }

    /// State dimension nz.
    #[getter]
    fn nz(&self) -> usize {
        self.view().dims().nz
    }
    /// Input dimension nu.
    #[getter]
    fn nu(&self) -> usize {
        self.view().dims().nu
    }
    /// Number of vertices of Θ.
    #[getter]
    fn ntheta(&self) -> usize {
        self.view().dims().ntheta
    }
    /// Degree d of the law in θ.
    #[getter]
    fn input_degree(&self) -> usize {
        self.view().dims().degree
    }
    /// Scheduling pieces.
    #[getter]
    fn pieces(&self) -> usize {
        self.view().piece_count()
    }
    /// Regions (all pieces).
    #[getter]
    fn region_count(&self) -> usize {
        self.view().region_count()
    }
    /// Distinct laws (all pieces).
    #[getter]
    fn law_count(&self) -> usize {
        self.view().law_count()
    }
    /// Table format version.
    #[getter]
    fn format_version(&self) -> u32 {
        self.view().format_version()
    }
    /// "f64" or "f32" (how the numbers are stored).
    #[getter]
    fn precision(&self) -> &'static str {
        match self.view().precision() {
            mpc_runtime::Precision::F32 => "f32",
            _ => "f64",
        }
    }
    /// Region membership tolerance.
    #[getter]
    fn region_tolerance(&self) -> f64 {
        self.view().region_tolerance()
    }
    /// SHA-256 of the spec the table was built from (hex); equals `Problem.spec_hash`.
    #[getter]
    fn spec_hash(&self) -> String {
        mpc_compile::spec::hex(&self.view().spec_hash())
    }
    /// Whether the table has a point-location tree.
    #[getter]
    fn has_tree(&self) -> bool {
        self.view().tree_stats().is_some()
    }
    /// Whether the regions carry their value function.
    #[getter]
    fn has_values(&self) -> bool {
        self.view().has_values()
    }
    /// Per piece, the certified bound of an approximate table (dict) or None (exact).
    #[getter]
    fn approximation<'py>(&self, py: Python<'py>) -> PyResult<Vec<Option<Bound<'py, PyDict>>>> {
        (0..self.view().piece_count())
            .map(|p| {
                self.view()
                    .approximation(p)
                    .map(|a| {
                        let d = PyDict::new(py);
                        d.set_item("tolerance_abs", a.tolerance_abs)?;
                        d.set_item("tolerance_rel", a.tolerance_rel)?;
                        d.set_item("bound_abs", a.bound_abs)?;
                        d.set_item("bound_rel", a.bound_rel)?;
                        Ok(d)
                    })
                    .transpose()
            })
            .collect()
    }
    /// Per piece, the rounding certificate of an f32 table (dict) or None.
    #[getter]
    fn rounding<'py>(&self, py: Python<'py>) -> PyResult<Vec<Option<Bound<'py, PyDict>>>> {
        (0..self.view().piece_count())
            .map(|p| {
                self.view()
                    .rounding(p)
                    .map(|r| {
                        let d = PyDict::new(py);
                        d.set_item("input", r.input)?;
                        d.set_item("violation", r.violation)?;
                        d.set_item("cost_excess", r.cost_excess)?;
                        d.set_item("zhat", r.zhat)?;
                        Ok(d)
                    })
                    .transpose()
            })
            .collect()
    }
    /// Whether the table carries a signature.
    #[getter]
    fn signed(&self) -> bool {
        self.view().signature().is_some()
    }
    /// The SHA-256 id of the signing key (hex), or None when unsigned.
    #[getter]
    fn signature_key_id(&self) -> Option<String> {
        self.view()
            .signature()
            .map(|s| mpc_compile::spec::hex(s.key_id))
    }
    /// The build report (dict) of a table made by `compile()`, else None.
    #[getter]
    fn report(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.report.as_ref().map(|r| r.clone_ref(py))
    }

    /// The input u (numpy, nu) at state `z` (nz) and scheduling parameter `theta` (nθ, on
    /// the unit simplex). Raises `OutsideError` when ẑ is outside every region (with
    /// `fallback=True` the least-violated region's law is applied instead) and `ValueError`
    /// for a wrong length, NaN or θ off the simplex / scheduling set.
    #[pyo3(signature = (z, theta, fallback = false))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        z: &Bound<'py, PyAny>,
        theta: &Bound<'py, PyAny>,
        fallback: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let t = self.view();
        let d = t.dims();
        let z = vector_any(py, z, "z", d.nz)?;
        let theta = vector_any(py, theta, "theta", d.ntheta)?;
        let mut u = vec![0.0; d.nu];
        let r = if fallback {
            t.evaluate_with_fallback(&z, &theta, &mut u)
        } else {
            t.evaluate(&z, &theta, &mut u)
        };
        r.map_err(|e| eval_error(py, e))?;
        Ok(np_vec(py, &u))
    }

    /// Evaluate at every row of `Z` (n × nz) with `Theta` (n × nθ, or one θ of nθ for all
    /// rows). Returns a dict of numpy arrays: "u" (n × nu; NaN where no law applies),
    /// "status" (int32: 0 inside, 1 outside the partition, 4 non-finite law output: the
    /// status codes of the exported C function), "region" and "piece" (int64; -1 where
    /// outside). A NaN, θ off the simplex or scheduling set, or a wrong shape raises
    /// `ValueError` naming the row. Runs in Rust with the GIL released.
    #[pyo3(name = "evaluate_batch")]
    fn evaluate_batch_py<'py>(
        &self,
        py: Python<'py>,
        z: &Bound<'py, PyAny>,
        theta: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = self.view().dims();
        let (nz, nu, nt) = (d.nz, d.nu, d.ntheta);
        let za = f64_array(py, z, "Z")?;
        let ta = f64_array(py, theta, "Theta")?;
        let zs = za.shape().to_vec();
        if zs.len() != 2 || zs[1] != nz {
            return Err(value_error(format!(
                "Z: expected shape (n, {nz}) (one state per row), found {zs:?}"
            )));
        }
        let n = zs[0];
        let ts = ta.shape().to_vec();
        let broadcast = match ts.as_slice() {
            [k] if *k == nt => true,
            [m, k] if *m == n && *k == nt => false,
            _ => {
                return Err(value_error(format!(
                    "Theta: expected shape ({n}, {nt}) or ({nt},), found {ts:?}"
                )))
            }
        };
        let zr = za.readonly();
        let tr = ta.readonly();
        let zv = zr.as_slice()?;
        let tv = tr.as_slice()?;
        let table = self.view();
        let out = py.allow_threads(|| evaluate_batch(table, zv, tv, n, broadcast));
        let (u, status, region, piece) = match out {
            Ok(x) => x,
            Err((row, e)) => {
                return Err(value_error(format!("row {row}: {e}")));
            }
        };
        let dict = PyDict::new(py);
        dict.set_item("u", np_flat(py, u, n, nu)?)?;
        dict.set_item("status", PyArray1::from_vec(py, status))?;
        dict.set_item("region", PyArray1::from_vec(py, region))?;
        dict.set_item("piece", PyArray1::from_vec(py, piece))?;
        Ok(dict)
    }

    /// The regions of scheduling piece `piece` (table order): a list of dicts with "H"
    /// (rows × nz) and "k" (rows) of H ẑ <= k, "law" (law index), "F" (monomials × nu × nz),
    /// "g" (monomials × nu) of u = Σ_α λ^α (F_α ẑ + g_α), and "value" ((a, b): J = a·ẑ + b)
    /// when the table stores values. `monomials(piece)` gives the exponents α.
    #[pyo3(signature = (piece = 0))]
    fn regions<'py>(&self, py: Python<'py>, piece: usize) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let piece = self.piece_index(piece)?;
        let part = self
            .view()
            .partition(piece)
            .ok_or_else(|| TableError::new_err("piece without a partition"))?;
        let d = self.view().dims();
        let (nz, nu) = (d.nz, d.nu);
        let nm = part.monomial_count();
        let corrupt = || TableError::new_err(format!("{}: region data missing", self.source));
        let mut out = Vec::with_capacity(part.region_count());
        for r in 0..part.region_count() {
            let rv = part.region(r).ok_or_else(corrupt)?;
            let law = part.law(rv.law()).ok_or_else(corrupt)?;
            let dict = PyDict::new(py);
            dict.set_item("H", np_flat(py, rv.h().iter().collect(), rv.rows(), nz)?)?;
            dict.set_item("k", np_vec(py, &rv.k().iter().collect::<Vec<_>>()))?;
            dict.set_item("law", rv.law())?;
            let f: Vec<f64> = law.f_all().iter().collect();
            dict.set_item("F", PyArray1::from_vec(py, f).reshape([nm, nu, nz])?)?;
            dict.set_item("g", np_flat(py, law.g_all().iter().collect(), nm, nu)?)?;
            match (rv.value_a(), rv.value_b()) {
                (Some(a), Some(b)) => {
                    dict.set_item("value", (np_vec(py, &a.iter().collect::<Vec<_>>()), b))?
                }
                _ => dict.set_item("value", py.None())?,
            }
            out.push(dict);
        }
        Ok(out)
    }

    /// The exponents α of the law's monomials λ^α of piece `piece` (monomials × vertices).
    #[pyo3(signature = (piece = 0))]
    fn monomials<'py>(&self, py: Python<'py>, piece: usize) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let piece = self.piece_index(piece)?;
        let part = self
            .view()
            .partition(piece)
            .ok_or_else(|| TableError::new_err("piece without a partition"))?;
        let nv = part.vertex_count();
        let mut data = Vec::new();
        for m in 0..part.monomial_count() {
            let mono = part
                .monomial(m)
                .ok_or_else(|| TableError::new_err("monomial missing"))?;
            data.extend(mono.iter().take(nv).map(i64::from));
        }
        PyArray1::from_vec(py, data).reshape([part.monomial_count(), nv])
    }

    /// The vertices of scheduling piece `piece` in Θ (vertices × nθ).
    #[pyo3(signature = (piece = 0))]
    fn piece_vertices<'py>(
        &self,
        py: Python<'py>,
        piece: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let piece = self.piece_index(piece)?;
        let part = self
            .view()
            .partition(piece)
            .ok_or_else(|| TableError::new_err("piece without a partition"))?;
        let nt = self.view().dims().ntheta;
        let mut data = Vec::new();
        for k in 0..part.vertex_count() {
            data.extend(
                part.vertex(k)
                    .ok_or_else(|| TableError::new_err("vertex missing"))?
                    .iter(),
            );
        }
        np_flat(py, data, part.vertex_count(), nt)
    }

    /// Check the table against `problem` as `mpc-compile verify` does (structure, then
    /// `samples` random (z, θ) against the first-stage LP, then every region at its centre);
    /// returns the report as a dict (`passed` is the verdict).
    #[pyo3(signature = (problem, samples = 2000, seed = 1))]
    fn verify<'py>(
        &self,
        py: Python<'py>,
        problem: &Problem,
        samples: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let bytes = self.bytes();
        let r = py
            .allow_threads(|| mpc_compile::verify::verify(&problem.inner, bytes, samples, seed))
            .map_err(|e| value_error(format!("verify: {e}")))?;
        let v = serde_json::to_value(&r).map_err(|e| value_error(e.to_string()))?;
        json_to_py(py, &v)
    }

    /// Write self-contained C99 source `DIR/PREFIX.h` and `DIR/PREFIX.c` (as `mpc-compile
    /// export-c`; the directory is created). Returns the two paths.
    #[pyo3(signature = (directory, prefix = "mpc_table"))]
    fn export_c(&self, directory: PathBuf, prefix: &str) -> PyResult<(PathBuf, PathBuf)> {
        let src = mpc_compile::export::export_c(self.bytes(), prefix)
            .map_err(|e| value_error(format!("export_c: {e}")))?;
        std::fs::create_dir_all(&directory)
            .map_err(|e| PyOSError::new_err(format!("'{}': {e}", directory.display())))?;
        let h = directory.join(format!("{prefix}.h"));
        let c = directory.join(format!("{prefix}.c"));
        for (text, path) in [(&src.header, &h), (&src.source, &c)] {
            write_bytes_atomically(text.as_bytes(), path)
                .map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))?;
        }
        Ok((h, c))
    }

    /// A signed copy of the table (Ed25519) with the secret key file `key` (as written by
    /// `keygen` or `mpc-compile keygen`).
    fn sign(&self, key: PathBuf) -> PyResult<Table> {
        let text = read_key(&key, "secret key")?;
        let signer = Ed25519Signer::from_secret_key_file(&text)
            .map_err(|e| SignatureError::new_err(format!("secret key '{}': {e}", key.display())))?;
        let bytes = sign_table(self.bytes(), &signer)
            .map_err(|e| SignatureError::new_err(format!("sign: {e}")))?;
        Table::new(bytes, format!("{} (signed)", self.source), None)
    }

    /// Check the signature with the public key file `public_key` (`KEY.pub`); returns True,
    /// or raises `SignatureError` saying why not (unsigned, another key, changed bytes).
    fn verify_signature(&self, public_key: PathBuf) -> PyResult<bool> {
        let text = read_key(&public_key, "public key")?;
        let key = parse_public_key_file(&text).map_err(|e| {
            SignatureError::new_err(format!("public key '{}': {e}", public_key.display()))
        })?;
        self.view()
            .verify_signature(&key)
            .map_err(|e| SignatureError::new_err(format!("{}: {e}", self.source)))?;
        Ok(true)
    }

    /// The partition of piece `piece` (or the piece θ selects, for `space="z"`) as the
    /// polygons `mpc-compile plot` draws: dict with "polygons" (list of (region, law,
    /// vertices k × 2)), "view" (x0, x1, y0, y1), "title", "x_label", "y_label".
    /// `space="zhat"` is ẑ (regions as stored); `space="z"` is the state z at `theta`.
    #[pyo3(signature = (piece = 0, space = "zhat", theta = None))]
    fn partition_polygons<'py>(
        &self,
        py: Python<'py>,
        piece: usize,
        space: &str,
        theta: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        crate::simulate::polygons(py, self, piece, space, theta)
    }

    fn __repr__(&self) -> String {
        let d = self.view().dims();
        format!(
            "Table(nz={}, nu={}, ntheta={}, pieces={}, regions={}, laws={}, precision={:?}, signed={})",
            d.nz,
            d.nu,
            d.ntheta,
            d.pieces,
            d.regions,
            d.laws,
            self.precision(),
            self.signed()
        )
    }
}

/// A length-`n` vector argument (finiteness is the runtime's check, so its error is the
/// runtime's).
fn vector_any(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str, n: usize) -> PyResult<Vec<f64>> {
    let arr = f64_array(py, obj, what)?;
    let shape = arr.shape().to_vec();
    if shape != [n] {
        return Err(value_error(format!(
            "{what}: expected shape ({n},), found {shape:?}"
        )));
    }
    Ok(arr.readonly().as_slice()?.to_vec())
}

type Batch = (Vec<f64>, Vec<i32>, Vec<i64>, Vec<i64>);

/// The batch loop (no Python): stops at the first input error with its row.
fn evaluate_batch(
    table: &mpc_runtime::Table<'_>,
    z: &[f64],
    theta: &[f64],
    n: usize,
    broadcast: bool,
) -> Result<Batch, (usize, mpc_runtime::EvalError)> {
    use mpc_runtime::EvalError as E;
    let d = table.dims();
    let (nz, nu, nt) = (d.nz, d.nu, d.ntheta);
    let mut u = vec![f64::NAN; n * nu];
    let mut status = vec![0i32; n];
    let mut region = vec![-1i64; n];
    let mut piece = vec![-1i64; n];
    let mut ui = vec![0.0; nu];
    for i in 0..n {
        let zi = &z[i * nz..(i + 1) * nz];
        let ti = if broadcast {
            theta
        } else {
            &theta[i * nt..(i + 1) * nt]
        };
        let r = table.evaluate(zi, ti, &mut ui);
        match &r {
            Ok(e) => {
                u[i * nu..(i + 1) * nu].copy_from_slice(&ui);
                region[i] = e.region as i64;
                piece[i] = e.piece as i64;
            }
            Err(E::Outside { .. } | E::NonFiniteResult { .. }) => {}
            Err(e) => return Err((i, *e)),
        }
        status[i] = mpc_compile::export::c::status_of(&r).unwrap_or(-1);
    }
    Ok((u, status, region, piece))
}
