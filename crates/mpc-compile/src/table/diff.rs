//! Comparison of two tables for regression checks (`mpc-compile diff-tables`): byte identity,
//! the differing header fields and sections, and both tables evaluated at random (z, θ) to
//! bound the change of the law.
//!
//! Sampling: ẑ uniform in the bounding box of the union of both tables' regions (each region's
//! box by LP, the union enlarged by [`BOX_MARGIN`] per side), θ uniform on the simplex (or, for
//! tables with scheduling pieces, uniform in a piece of A and of B in turn), z = A(θ)⁻¹(ẑ −
//! f(θ)) with table A's A(θ), f(θ) (z = ẑ where A(θ) is singular); both tables are evaluated at
//! (z, θ) with the runtime's `evaluate`.

use mpc_runtime::format::{sec2, Section, FORMAT_VERSION};
use mpc_runtime::{EvalError, Partition, Table};
use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::encoding::hex;
use crate::geometry::{sample_simplex, HPolytope};
use crate::tolerances::DIFF_PULL_BACK_PIVOT;

/// Points listed where exactly one table contains the state.
pub(crate) const MAX_LISTED: usize = 5;
/// Relative enlargement of the sampling box on each side, so that the border of the feasible
/// set is crossed.
pub(crate) const BOX_MARGIN: f64 = 0.05;

/// A header field whose value differs between the tables.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FieldDiff {
    /// Field name (`nz`, `regions`, `spec_hash`, `tree_nodes`, ...).
    pub field: &'static str,
    /// Its value in table A.
    pub a: String,
    /// Its value in table B.
    pub b: String,
}

/// One sampled point and the inputs of both tables there (`None`: outside that table).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PointReport {
    /// The state z.
    pub z: Vec<f64>,
    /// The scheduling parameter θ.
    pub theta: Vec<f64>,
    /// Table A's input.
    pub u_a: Option<Vec<f64>>,
    /// Table B's input.
    pub u_b: Option<Vec<f64>>,
}

/// What sampling found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SampleReport {
    /// Number of points.
    pub samples: usize,
    /// Seed of the sampler (ChaCha8).
    pub seed: u64,
    /// The box ẑ was drawn in: (lower, upper).
    pub zhat_box: (Vec<f64>, Vec<f64>),
    /// Points where A(θ) was singular and z = ẑ was used.
    pub z_equals_zhat: usize,
    /// Points inside both tables.
    pub both_inside: usize,
    /// Points inside A only.
    pub only_a_inside: usize,
    /// Points inside B only.
    pub only_b_inside: usize,
    /// Points outside both.
    pub both_outside: usize,
    /// Points where θ is in no scheduling piece of A (tables with pieces).
    #[serde(skip_serializing_if = "is_zero")]
    pub off_scheduling_set_a: usize,
    /// Points where θ is in no scheduling piece of B.
    #[serde(skip_serializing_if = "is_zero")]
    pub off_scheduling_set_b: usize,
    /// Points where an evaluation failed for another reason (overflow).
    pub errors: usize,
    /// max over points inside both of max_i |u_A,i − u_B,i|.
    pub max_u_diff: f64,
    /// Where [`SampleReport::max_u_diff`] was reached.
    pub max_u_diff_at: Option<PointReport>,
    /// The first [`MAX_LISTED`] points inside exactly one table.
    pub one_sided: Vec<PointReport>,
}

/// Why the tables were not sampled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplingSkipped {
    /// nz, nu or nθ differ: the laws are not comparable.
    DimensionsDiffer,
    /// Zero samples were asked for.
    NoSamples,
}

/// The comparison of two tables ([`diff_tables`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TableDiff {
    /// Size of table A.
    pub bytes_a: usize,
    /// Size of table B.
    pub bytes_b: usize,
    /// The tables are byte-identical (nothing else is then computed).
    pub identical: bool,
    /// The differing header fields, in header order.
    pub header: Vec<FieldDiff>,
    /// The differing sections: by name for two version-1 tables; otherwise the global
    /// sections, then `piece P: NAME` (or `piece P: geometry (...)`, `piece P: only in A`).
    pub sections: Vec<String>,
    /// `None` when the tables are identical or sampling was skipped.
    pub sampling: Option<SampleReport>,
    /// Why sampling was not done, if it was not (and the tables differ).
    #[serde(skip)]
    pub sampling_skipped: Option<SamplingSkipped>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// True for a table with scheduling pieces (format version 2 or 3).
fn pieced(t: &Table<'_>) -> bool {
    t.format_version() != FORMAT_VERSION
}

fn header_fields(t: &Table<'_>) -> Vec<(&'static str, String)> {
    let d = t.dims();
    let mut fields = header_fields_v1(t);
    if pieced(t) {
        // Tree figures over all pieces.
        let trees: Vec<_> = (0..d.pieces)
            .filter_map(|p| t.partition(p).and_then(|q| q.tree_stats()))
            .collect();
        for (name, v) in [
            ("tree_nodes", trees.iter().map(|s| s.nodes).sum::<usize>()),
            (
                "tree_depth",
                trees.iter().map(|s| s.depth).max().unwrap_or(0),
            ),
            (
                "tree_leaf_entries",
                trees.iter().map(|s| s.leaf_entries).sum(),
            ),
        ] {
            if let Some(f) = fields.iter_mut().find(|(n, _)| *n == name) {
                f.1 = v.to_string();
            }
        }
    }
    fields.push(("pieces", d.pieces.to_string()));
    fields.push((
        "scheduling_tolerance",
        format!("{:e}", t.scheduling_tolerance()),
    ));
    fields
}

fn header_fields_v1(t: &Table<'_>) -> Vec<(&'static str, String)> {
    let d = t.dims();
    let tree = t.tree_stats();
    vec![
        ("format_version", t.format_version().to_string()),
        (
            "precision",
            match t.precision() {
                mpc_runtime::Precision::F32 => "f32",
                _ => "f64",
            }
            .to_string(),
        ),
        ("nz", d.nz.to_string()),
        ("nu", d.nu.to_string()),
        ("ntheta", d.ntheta.to_string()),
        ("degree", d.degree.to_string()),
        ("monomials", d.monomials.to_string()),
        ("regions", d.regions.to_string()),
        ("laws", d.laws.to_string()),
        ("h_rows", d.rows.to_string()),
        ("region_tolerance", format!("{:e}", t.region_tolerance())),
        ("spec_hash", hex(&t.spec_hash())),
        ("values", t.has_values().to_string()),
        ("tree_nodes", tree.map_or(0, |s| s.nodes).to_string()),
        ("tree_depth", tree.map_or(0, |s| s.depth).to_string()),
        (
            "tree_leaf_entries",
            tree.map_or(0, |s| s.leaf_entries).to_string(),
        ),
    ]
}

/// Bytes of directory entry `index` (either format version; empty past the directory).
fn entry_bytes<'a>(t: &Table<'a>, index: usize) -> &'a [u8] {
    t.directory_entry(index).map_or(&[], |(_, bytes)| bytes)
}

/// Coordinate-wise bounds of region `r` of piece `p` by LPs ([`HPolytope::extent`]); `None`
/// for an empty region (or one whose LPs fail), ±∞ where it is unbounded.
fn region_box(t: &Table<'_>, p: usize, r: usize) -> Option<(Vec<f64>, Vec<f64>)> {
    let v = t.partition(p)?.region(r)?;
    let h: Vec<Vec<f64>> = (0..v.rows())
        .filter_map(|i| v.h_row(i).map(|row| row.iter().collect()))
        .collect();
    let nz = t.dims().nz;
    if h.is_empty() {
        return Some((vec![f64::NEG_INFINITY; nz], vec![f64::INFINITY; nz]));
    }
    let extent = HPolytope::new(h, v.k().iter().collect()).extent().ok()?;
    let or = |b: &[Option<f64>], inf: f64| b.iter().map(|x| x.unwrap_or(inf)).collect();
    Some((
        or(&extent.lower, f64::NEG_INFINITY),
        or(&extent.upper, f64::INFINITY),
    ))
}

/// Bounding box of the union of the regions of all `tables` (all pieces), enlarged by
/// [`BOX_MARGIN`] per side; a coordinate unbounded on one side (or on both, or in no region)
/// gets a unit interval around what is known.
pub(crate) fn sampling_box(tables: &[&Table<'_>], nz: usize) -> (Vec<f64>, Vec<f64>) {
    let mut lo = vec![f64::INFINITY; nz];
    let mut hi = vec![f64::NEG_INFINITY; nz];
    let all = tables.iter().flat_map(|t| {
        (0..t.dims().pieces).flat_map(move |p| {
            let n = t.partition(p).map_or(0, |q| q.region_count());
            (0..n).map(move |r| (t, p, r))
        })
    });
    for (t, p, r) in all {
        if let Some((l, h)) = region_box(t, p, r) {
            for i in 0..nz {
                if l[i].is_finite() {
                    lo[i] = lo[i].min(l[i]);
                }
                if h[i].is_finite() {
                    hi[i] = hi[i].max(h[i]);
                }
            }
        }
    }
    for i in 0..nz {
        match (lo[i].is_finite(), hi[i].is_finite()) {
            (true, true) => {}
            (true, false) => hi[i] = lo[i] + 1.0,
            (false, true) => lo[i] = hi[i] - 1.0,
            (false, false) => (lo[i], hi[i]) = (-1.0, 1.0),
        }
        let pad = BOX_MARGIN * (hi[i] - lo[i]).max(1e-6); // guard: a flat coordinate still pads
        lo[i] -= pad;
        hi[i] += pad;
    }
    (lo, hi)
}

/// z with A(θ) z + f(θ) = ẑ for table `t`, or `None` if A(θ) is singular (a pivot at most
/// [`DIFF_PULL_BACK_PIVOT`] times its largest entry).
pub(crate) fn pull_back(t: &Table<'_>, zhat: &[f64], theta: &[f64]) -> Option<Vec<f64>> {
    let nz = t.dims().nz;
    let mut a = vec![0.0; nz * nz];
    let mut rhs = zhat.to_vec();
    for (j, &th) in theta.iter().enumerate() {
        for (x, v) in a.iter_mut().zip(t.a_vertex(j)?.iter()) {
            *x += th * v;
        }
        for (x, v) in rhs.iter_mut().zip(t.f_vertex(j)?.iter()) {
            *x -= th * v;
        }
    }
    let scale = a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    if scale == 0.0 {
        return None;
    }
    crate::dense::solve_square(a, rhs, nz, DIFF_PULL_BACK_PIVOT * scale)
}

/// The differing parts of two tables of which at least one has scheduling pieces: the global
/// sections, then piece by piece its vertices and its eleven sections.
fn piece_differences(a: &Table<'_>, b: &Table<'_>) -> Vec<String> {
    let mut out = Vec::new();
    for (name, ga, gb) in [
        ("A vertices", vertex_bits(a, true), vertex_bits(b, true)),
        ("f vertices", vertex_bits(a, false), vertex_bits(b, false)),
    ] {
        if ga != gb {
            out.push(name.to_string());
        }
    }
    let (pa, pb) = (a.dims().pieces, b.dims().pieces);
    for p in 0..pa.max(pb) {
        let (Some(qa), Some(qb)) = (a.partition(p), b.partition(p)) else {
            out.push(format!(
                "piece {p}: only in {}",
                if p < pa { "A" } else { "B" }
            ));
            continue;
        };
        let verts = |q: &Partition<'_>| -> Vec<Vec<f64>> {
            (0..q.vertex_count())
                .filter_map(|k| q.vertex(k).map(|v| v.iter().collect()))
                .collect()
        };
        let (va, vb) = (verts(&qa), verts(&qb));
        if va != vb {
            out.push(format!("piece {p}: geometry (vertices {va:?} vs {vb:?})"));
            continue;
        }
        for (s, name) in sec2::PIECE_NAMES.iter().enumerate() {
            if piece_section(a, p, s) != piece_section(b, p, s) {
                out.push(format!("piece {p}: {name}"));
            }
        }
    }
    out
}

/// Vertex matrices (or offsets) of Θ as raw numbers.
fn vertex_bits(t: &Table<'_>, a: bool) -> Vec<u64> {
    (0..t.dims().ntheta)
        .flat_map(|j| {
            let v = if a { t.a_vertex(j) } else { t.f_vertex(j) };
            v.map(|v| v.iter().map(f64::to_bits).collect::<Vec<_>>())
                .unwrap_or_default()
        })
        .collect()
}

/// Bytes of section `s` of piece `p` (a version-1 table is its one piece).
fn piece_section<'a>(t: &Table<'a>, p: usize, s: usize) -> &'a [u8] {
    if pieced(t) {
        return sec2::piece_section(p, s).map_or(&[], |i| entry_bytes(t, i));
    }
    const V1: [Section; 11] = [
        Section::Monomials,
        Section::RowOffsets,
        Section::H,
        Section::K,
        Section::RegionLaw,
        Section::LawF,
        Section::LawG,
        Section::Values,
        Section::TreeNodes,
        Section::TreePlanes,
        Section::TreeLeaves,
    ];
    if p == 0 {
        V1.get(s).map_or(&[], |&sec| entry_bytes(t, sec as usize))
    } else {
        &[]
    }
}

/// Both tables evaluated at `samples` random points (see the module documentation); the
/// tables must have the same nz, nu and nθ.
pub(crate) fn sample(a: &Table<'_>, b: &Table<'_>, samples: usize, seed: u64) -> SampleReport {
    let d = a.dims();
    let (lo, hi) = sampling_box(&[a, b], d.nz);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut rep = SampleReport {
        samples,
        seed,
        zhat_box: (lo.clone(), hi.clone()),
        z_equals_zhat: 0,
        both_inside: 0,
        only_a_inside: 0,
        only_b_inside: 0,
        both_outside: 0,
        off_scheduling_set_a: 0,
        off_scheduling_set_b: 0,
        errors: 0,
        max_u_diff: 0.0,
        max_u_diff_at: None,
        one_sided: Vec::new(),
    };
    let (mut ua, mut ub) = (vec![0.0; d.nu], vec![0.0; d.nu]);
    let by_piece = pieced(a) || pieced(b);
    let mut drawn = 0usize;
    for _ in 0..samples {
        let zhat: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| l + (h - l) * rng.random::<f64>())
            .collect();
        let theta = if by_piece {
            // A piece of A or B in turn, then λ uniform in it.
            let t = if drawn % 2 == 0 { a } else { b };
            drawn += 1;
            // (A parsed table has every piece below its count and every vertex of a piece.)
            let part = t.partition(rng.random_range(0..t.dims().pieces));
            let lambda = sample_simplex(part.map_or(1, |q| q.vertex_count()), &mut rng);
            let mut theta = vec![0.0; d.ntheta];
            for (k, l) in lambda.iter().enumerate() {
                let vertex = part.and_then(|q| q.vertex(k));
                for (x, v) in theta.iter_mut().zip(vertex.iter().flat_map(|v| v.iter())) {
                    *x += l * v;
                }
            }
            theta
        } else {
            sample_simplex(d.ntheta, &mut rng)
        };
        let z = pull_back(a, &zhat, &theta).unwrap_or_else(|| {
            rep.z_equals_zhat += 1;
            zhat.clone()
        });
        let ra = a.evaluate(&z, &theta, &mut ua);
        let rb = b.evaluate(&z, &theta, &mut ub);
        let outside = |r: &Result<_, EvalError>| matches!(r, Err(EvalError::Outside { .. }));
        let off_set =
            |r: &Result<_, EvalError>| matches!(r, Err(EvalError::ThetaOffSchedulingSet { .. }));
        let point = |ua: Option<&Vec<f64>>, ub: Option<&Vec<f64>>| PointReport {
            z: z.clone(),
            theta: theta.clone(),
            u_a: ua.cloned(),
            u_b: ub.cloned(),
        };
        match (&ra, &rb) {
            (Ok(_), Ok(_)) => {
                rep.both_inside += 1;
                let diff = ua
                    .iter()
                    .zip(&ub)
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                if diff > rep.max_u_diff || rep.max_u_diff_at.is_none() {
                    rep.max_u_diff = diff;
                    rep.max_u_diff_at = Some(point(Some(&ua), Some(&ub)));
                }
            }
            (Ok(_), r) if outside(r) => {
                rep.only_a_inside += 1;
                if rep.one_sided.len() < MAX_LISTED {
                    rep.one_sided.push(point(Some(&ua), None));
                }
            }
            (r, Ok(_)) if outside(r) => {
                rep.only_b_inside += 1;
                if rep.one_sided.len() < MAX_LISTED {
                    rep.one_sided.push(point(None, Some(&ub)));
                }
            }
            (r, s) if outside(r) && outside(s) => rep.both_outside += 1,
            (r, s) if off_set(r) || off_set(s) => {
                rep.off_scheduling_set_a += usize::from(off_set(r));
                rep.off_scheduling_set_b += usize::from(off_set(s));
            }
            _ => rep.errors += 1,
        }
    }
    rep
}

/// Compares table A with table B: byte identity; otherwise the differing header fields and
/// sections (piece by piece when either has scheduling pieces) and, when nz, nu and nθ agree
/// and `samples > 0`, [`sample`] with `seed`.
///
/// # Examples
///
/// ```
/// use mpc_compile::table::diff::{diff_tables, SamplingSkipped};
/// use mpc_runtime::Table;
///
/// static LPV: &[u8] = include_bytes!("../../../../tables/besselmann_lpv.bin");
/// static ROBUST: &[u8] = include_bytes!("../../../../tables/besselmann_robust.bin");
/// let (a, b) = (Table::parse(LPV).unwrap(), Table::parse(ROBUST).unwrap());
/// assert!(diff_tables(&a, &a, 100, 1).identical);
///
/// let d = diff_tables(&a, &b, 200, 1);
/// assert!(!d.identical);
/// assert!(d.header.iter().any(|f| f.field == "spec_hash"));
/// let s = d.sampling.unwrap();
/// assert_eq!(s.both_inside + s.only_a_inside + s.only_b_inside + s.both_outside, 200);
/// assert_eq!(diff_tables(&a, &b, 0, 1).sampling_skipped, Some(SamplingSkipped::NoSamples));
/// ```
pub fn diff_tables(a: &Table<'_>, b: &Table<'_>, samples: usize, seed: u64) -> TableDiff {
    let identical = a.as_bytes() == b.as_bytes();
    let mut diff = TableDiff {
        bytes_a: a.as_bytes().len(),
        bytes_b: b.as_bytes().len(),
        identical,
        header: Vec::new(),
        sections: Vec::new(),
        sampling: None,
        sampling_skipped: None,
    };
    if identical {
        return diff;
    }
    for ((field, va), (_, vb)) in header_fields(a).into_iter().zip(header_fields(b)) {
        if va != vb {
            diff.header.push(FieldDiff {
                field,
                a: va,
                b: vb,
            });
        }
    }
    diff.sections = if pieced(a) || pieced(b) {
        piece_differences(a, b)
    } else {
        Section::ALL
            .iter()
            .filter(|&&s| entry_bytes(a, s as usize) != entry_bytes(b, s as usize))
            .map(|s| s.name().to_string())
            .collect()
    };
    let (da, db) = (a.dims(), b.dims());
    if (da.nz, da.nu, da.ntheta) != (db.nz, db.nu, db.ntheta) {
        diff.sampling_skipped = Some(SamplingSkipped::DimensionsDiffer);
    } else if samples == 0 {
        diff.sampling_skipped = Some(SamplingSkipped::NoSamples);
    } else {
        diff.sampling = Some(sample(a, b, samples, seed));
    }
    diff
}
