//! A problem to its table bytes, with the rule that a table failing its certificate is not
//! written: what `mpc-compile build` and `merge` run, for any library caller.

use super::{compile, BuildObserver, CompileError, CompileOptions, Compiled};
use crate::mplp::RegionCertificate;
use crate::table::{write_scheduled_table_tail, TableWriteError, WriteOptions};
use crate::tolerances::CERTIFY_ACCEPT;

/// A compiled problem and the bytes of its table ([`build_table`]).
pub struct BuiltTable {
    /// The compile result (controller, report, stage mpLPs when asked).
    pub compiled: Compiled,
    /// The table, in the format `mpc_runtime::Table::parse` reads.
    pub bytes: Vec<u8>,
}

/// Why [`build_table`] gives no table.
#[derive(thiserror::Error)]
pub enum BuildError {
    /// The dynamic program failed (or its options are invalid).
    #[error(transparent)]
    Compile(#[from] CompileError),
    /// The controller could not be encoded (or the write options are invalid).
    #[error(transparent)]
    Write(#[from] TableWriteError),
    /// The first-stage regions fail their certificate: no table is given. The compile result
    /// is kept (its report holds the certificate).
    #[error("{failure}")]
    Certificate {
        /// What failed.
        failure: CertificateFailure,
        /// The compile result whose table was refused.
        compiled: Box<Compiled>,
    },
}

impl std::fmt::Debug for BuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Compile(e) => f.debug_tuple("Compile").field(e).finish(),
            Self::Write(e) => f.debug_tuple("Write").field(e).finish(),
            Self::Certificate { failure, .. } => f
                .debug_struct("Certificate")
                .field("failure", failure)
                .finish_non_exhaustive(),
        }
    }
}

/// A failed first-stage certificate, at the tolerance [`CERTIFY_ACCEPT`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "the first-stage regions fail their certificate (tolerance {tolerance:e}; worst region \
     {worst_region:?}, regions without multipliers {dual_failures:?}{}); the table is not \
     written",
    uncovered.as_ref().map_or(String::new(), |x| format!(", uncovered ẑ {x:?}"))
)]
pub struct CertificateFailure {
    /// The tolerance the certificate was held to ([`CERTIFY_ACCEPT`]).
    pub tolerance: f64,
    /// The region of the largest primal violation.
    pub worst_region: Option<usize>,
    /// Regions for which no dual certificate was found (at most 20 listed).
    pub dual_failures: Vec<usize>,
    /// A point of a gap between the regions, when the coverage check failed.
    pub uncovered: Option<Vec<f64>>,
}

impl CertificateFailure {
    /// `None` when `c` passes at `tolerance`, else what failed.
    pub(crate) fn of(c: &RegionCertificate, tolerance: f64) -> Option<Self> {
        (!c.passed(tolerance)).then(|| Self {
            tolerance,
            worst_region: c.worst_primal_region,
            dual_failures: c.dual_failures.clone(),
            uncovered: c
                .coverage
                .as_ref()
                .filter(|cov| !cov.passed())
                .and_then(|cov| cov.gap_point.clone()),
        })
    }
}

/// Compiles `problem` ([`compile`]) and encodes its table ([`encode_certified`]): the table
/// a library caller should write. With `options.certify` the first-stage regions are
/// certified, and a table whose certificate fails at [`CERTIFY_ACCEPT`] is refused
/// ([`BuildError::Certificate`]) — the rule of `mpc-compile build --certify`. The bytes are
/// those `build` writes for the same options (`write_options.tree: None` is
/// `build --no-tree`).
///
/// # Examples
///
/// ```
/// use mpc_compile::dp::{build_table, CompileOptions, Silent};
/// use mpc_compile::spec::Problem;
/// use mpc_compile::table::WriteOptions;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let spec = "[problem]\nname = \"scalar_lpv\"\nnorm = \"inf\"\nhorizon = 1\n\
///     polya_degree = 1\ninput_degree = 1\nvertex_penalty = 0.001\ncost_bound = 1e3\n\
///     [system]\nA = [[[0.9]], [[1.2]]]\nB = [[[1.0]], [[0.5]]]\n\
///     [state]\nlower = [-5.0]\nupper = [5.0]\n[input]\nlower = [-1.0]\nupper = [1.0]\n\
///     [cost]\nQ = [[1.0]]\nR = [[0.1]]\n";
/// let problem = Problem::from_toml_str(spec, "scalar_lpv.toml")?;
/// let options = CompileOptions { certify: true, ..CompileOptions::default() };
/// let built = build_table(&problem, &options, &WriteOptions::default(), &Silent)?;
/// let certificate = built.compiled.report.first_stage_certificate.as_ref().unwrap();
/// assert!(certificate.passed(mpc_compile::tolerances::CERTIFY_ACCEPT));
/// let table = mpc_runtime::Table::parse(&built.bytes)?;
/// assert_eq!(table.spec_hash(), problem.canonical_hash());
/// # Ok(())
/// # }
/// ```
pub fn build_table(
    problem: &crate::spec::Problem,
    options: &CompileOptions,
    write_options: &WriteOptions,
    observer: &dyn BuildObserver,
) -> Result<BuiltTable, BuildError> {
    let compiled = compile(problem, options, observer)?;
    encode_certified(compiled, write_options)
}

/// The table bytes of `compiled` (its controller, approximation bounds and precision,
/// [`Compiled::tail`]), refused when its first-stage certificate, if it has one, fails at
/// [`CERTIFY_ACCEPT`]. The encoding comes first: an encoding error is reported before a
/// failed certificate.
pub fn encode_certified(
    compiled: Compiled,
    write_options: &WriteOptions,
) -> Result<BuiltTable, BuildError> {
    let bytes = write_scheduled_table_tail(&compiled.controller, write_options, &compiled.tail())?;
    let failure = compiled
        .report
        .first_stage_certificate
        .as_ref()
        .and_then(|c| CertificateFailure::of(c, CERTIFY_ACCEPT));
    match failure {
        Some(failure) => Err(BuildError::Certificate {
            failure,
            compiled: Box::new(compiled),
        }),
        None => Ok(BuiltTable { compiled, bytes }),
    }
}
