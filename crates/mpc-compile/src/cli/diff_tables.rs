//! `mpc-compile diff-tables`: regression check of two tables. Byte-identical tables are
//! "identical"; otherwise the differing header fields and sections are listed and both tables
//! are evaluated at random (z, θ) to bound the change of the law.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use mpc_compile::encoding::hex;
use mpc_compile::geometry::sample_simplex;
use mpc_compile::lp::reference::{solve_lp, LpOutcome};
use mpc_runtime::format::{off, Section, DIR_ENTRY_LEN};
use mpc_runtime::Table;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use mpc_compile::table::{parse_table, read_table_bytes};
use mpc_compile::tolerances::DIFF_PULL_BACK_PIVOT;

/// Points listed where exactly one table contains the state.
const MAX_LISTED: usize = 5;
/// Relative enlargement of the sampling box on each side, so that the border of the feasible
/// set is crossed.
const BOX_MARGIN: f64 = 0.05;

/// Arguments of `diff-tables`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Exit status: 0 the tables are byte-identical; 1 they differ; 2 a table cannot be read or is \
invalid.
Sampling: ẑ uniform in the bounding box of the union of both tables' regions (enlarged by 5% \
per side), θ uniform on the simplex, z = A(θ)⁻¹(ẑ − f(θ)) with table A's A(θ), f(θ) (z = ẑ \
where A(θ) is singular); both tables are evaluated at (z, θ) with the runtime's evaluate().
Tables with scheduling pieces are compared piece by piece (vertices, then each piece's \
sections); θ is then drawn uniformly in a piece, alternately one of A's and one of B's, and θ \
in no piece of a table is counted as off its scheduling set.")]
pub struct Args {
    /// Reference table.
    a: PathBuf,
    /// Table to compare with A.
    b: PathBuf,
    /// Number of random (z, θ) points.
    #[arg(long, default_value_t = 2000)]
    samples: usize,
    /// Seed of the sampler.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Serialize)]
struct FieldDiff {
    field: &'static str,
    a: String,
    b: String,
}

#[derive(Debug, Serialize)]
struct PointReport {
    z: Vec<f64>,
    theta: Vec<f64>,
    u_a: Option<Vec<f64>>,
    u_b: Option<Vec<f64>>,
}

#[derive(Debug, Serialize)]
struct SampleReport {
    samples: usize,
    seed: u64,
    zhat_box: (Vec<f64>, Vec<f64>),
    /// Points where A(θ) was singular and z = ẑ was used.
    z_equals_zhat: usize,
    both_inside: usize,
    only_a_inside: usize,
    only_b_inside: usize,
    both_outside: usize,
    /// Points where θ is in no scheduling piece of A (tables with pieces).
    #[serde(skip_serializing_if = "is_zero")]
    off_scheduling_set_a: usize,
    /// Points where θ is in no scheduling piece of B.
    #[serde(skip_serializing_if = "is_zero")]
    off_scheduling_set_b: usize,
    /// Points where an evaluation failed for another reason (overflow).
    errors: usize,
    /// max over points inside both of max_i |u_A,i − u_B,i|.
    max_u_diff: f64,
    max_u_diff_at: Option<PointReport>,
    one_sided: Vec<PointReport>,
}

#[derive(Debug, Serialize)]
struct Report {
    a: String,
    b: String,
    bytes_a: usize,
    bytes_b: usize,
    identical: bool,
    header: Vec<FieldDiff>,
    sections: Vec<String>,
    /// `None` when the tables are identical or their dimensions differ.
    sampling: Option<SampleReport>,
    /// Why sampling was not done, if it was not.
    sampling_skipped: Option<String>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// True for a table with scheduling pieces (format version 2).
fn pieced(t: &Table<'_>) -> bool {
    t.format_version() != mpc_runtime::format::FORMAT_VERSION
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

fn section_bytes<'a>(t: &Table<'a>, s: Section) -> &'a [u8] {
    entry_bytes(t, s as usize)
}

/// Bytes of directory entry `index` (either format version).
fn entry_bytes<'a>(t: &Table<'a>, index: usize) -> &'a [u8] {
    let bytes = t.as_bytes();
    let entry = off::DIRECTORY + index * DIR_ENTRY_LEN;
    let u64_at = |at: usize| {
        bytes
            .get(at..at + 8)
            .and_then(|b| b.try_into().ok())
            .map_or(0, u64::from_le_bytes) as usize
    };
    let (start, len) = (u64_at(entry), u64_at(entry + 8));
    bytes.get(start..start.saturating_add(len)).unwrap_or(&[])
}

/// Coordinate-wise bounds of region `r` by LPs; `None` for an empty region, ±∞ where it is
/// unbounded.
fn region_box(t: &Table<'_>, p: usize, r: usize) -> Option<(Vec<f64>, Vec<f64>)> {
    let nz = t.dims().nz;
    let v = t.partition(p)?.region(r)?;
    let h: Vec<Vec<f64>> = (0..v.rows())
        .filter_map(|i| v.h_row(i).map(|row| row.iter().collect()))
        .collect();
    let k: Vec<f64> = v.k().iter().collect();
    let mut lo = vec![f64::NEG_INFINITY; nz];
    let mut hi = vec![f64::INFINITY; nz];
    for i in 0..nz {
        for sign in [1.0, -1.0] {
            let mut c = vec![0.0; nz];
            c[i] = sign;
            match solve_lp(&c, &h, &k, &[], &[]) {
                LpOutcome::Optimal { value, .. } if sign > 0.0 => lo[i] = value,
                LpOutcome::Optimal { value, .. } => hi[i] = -value,
                LpOutcome::Infeasible => return None,
                LpOutcome::Unbounded | LpOutcome::Failed(_) => {}
            }
        }
    }
    Some((lo, hi))
}

/// Bounding box of the union of the regions of all `tables`, enlarged by [`BOX_MARGIN`].
fn sampling_box(tables: &[&Table<'_>], nz: usize) -> (Vec<f64>, Vec<f64>) {
    let mut lo = vec![f64::INFINITY; nz];
    let mut hi = vec![f64::NEG_INFINITY; nz];
    let all = tables.iter().flat_map(|t| {
        (0..t.dims().pieces).flat_map(move |p| {
            let n = t.partition(p).map_or(0, |q| q.region_count());
            (0..n).map(move |r| (t, p, r))
        })
    });
    {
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
    }
    for i in 0..nz {
        // Unbounded or empty in this coordinate: a unit interval around what is known.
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

/// z with A(θ) z + f(θ) = ẑ for table `t`, or `None` if A(θ) is singular.
fn pull_back(t: &Table<'_>, zhat: &[f64], theta: &[f64]) -> Option<Vec<f64>> {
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
    // Gaussian elimination with a pivot floor relative to the largest entry.
    let scale = a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    if scale == 0.0 {
        return None;
    }
    mpc_compile::dense::solve_square(a, rhs, nz, DIFF_PULL_BACK_PIVOT * scale)
}

/// The differing parts of two tables of which at least one has scheduling pieces: the global
/// sections, then piece by piece its vertices and its eleven sections.
fn piece_differences(a: &Table<'_>, b: &Table<'_>) -> Vec<String> {
    use mpc_runtime::format::sec2;
    let mut out = Vec::new();
    for (name, ga, gb) in [
        ("A vertices", vertex_bytes(a, true), vertex_bytes(b, true)),
        ("f vertices", vertex_bytes(a, false), vertex_bytes(b, false)),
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
        let verts = |q: &mpc_runtime::Partition<'_>| -> Vec<Vec<f64>> {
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
fn vertex_bytes(t: &Table<'_>, a: bool) -> Vec<u64> {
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
    use mpc_runtime::format::sec2;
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
        V1.get(s).map_or(&[], |&sec| section_bytes(t, sec))
    } else {
        &[]
    }
}

fn sample(a: &Table<'_>, b: &Table<'_>, samples: usize, seed: u64) -> SampleReport {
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
            let part = t.partition(rng.random_range(0..t.dims().pieces));
            let part = part.expect("piece index below the count");
            let lambda = sample_simplex(part.vertex_count(), &mut rng);
            let mut theta = vec![0.0; d.ntheta];
            for (k, l) in lambda.iter().enumerate() {
                for (x, v) in theta.iter_mut().zip(part.vertex(k).expect("vertex").iter()) {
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
        let outside = |r: &Result<_, mpc_runtime::EvalError>| {
            matches!(r, Err(mpc_runtime::EvalError::Outside { .. }))
        };
        let off_set = |r: &Result<_, mpc_runtime::EvalError>| {
            matches!(r, Err(mpc_runtime::EvalError::ThetaOffSchedulingSet { .. }))
        };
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

fn compare(pa: &Path, a: &Table<'_>, pb: &Path, b: &Table<'_>, args: &Args) -> Report {
    let identical = a.as_bytes() == b.as_bytes();
    let mut report = Report {
        a: pa.display().to_string(),
        b: pb.display().to_string(),
        bytes_a: a.as_bytes().len(),
        bytes_b: b.as_bytes().len(),
        identical,
        header: Vec::new(),
        sections: Vec::new(),
        sampling: None,
        sampling_skipped: None,
    };
    if identical {
        return report;
    }
    for ((field, va), (_, vb)) in header_fields(a).into_iter().zip(header_fields(b)) {
        if va != vb {
            report.header.push(FieldDiff {
                field,
                a: va,
                b: vb,
            });
        }
    }
    report.sections = if pieced(a) || pieced(b) {
        piece_differences(a, b)
    } else {
        Section::ALL
            .iter()
            .filter(|&&s| section_bytes(a, s) != section_bytes(b, s))
            .map(|s| s.name().to_string())
            .collect()
    };
    let (da, db) = (a.dims(), b.dims());
    if (da.nz, da.nu, da.ntheta) != (db.nz, db.nu, db.ntheta) {
        report.sampling_skipped =
            Some("nz, nu or ntheta differ: the laws are not comparable".into());
    } else if args.samples == 0 {
        report.sampling_skipped = Some("--samples 0".into());
    } else {
        report.sampling = Some(sample(a, b, args.samples, args.seed));
    }
    report
}

fn fmt_vec(v: &[f64]) -> String {
    // Shortest round-trip form, so that a reported point can be re-evaluated exactly.
    let s: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", s.join(", "))
}

fn print_text(r: &Report) {
    outln!("A {} ({} bytes)", r.a, r.bytes_a);
    outln!("B {} ({} bytes)", r.b, r.bytes_b);
    if r.identical {
        outln!("identical: the tables are byte-identical");
        return;
    }
    outln!("different");
    if r.header.is_empty() {
        outln!("header: no differing field");
    }
    for f in &r.header {
        outln!("header  {:<18} A {}  B {}", f.field, f.a, f.b);
    }
    outln!(
        "sections differing: {}",
        if r.sections.is_empty() {
            "none".into()
        } else {
            r.sections.join(", ")
        }
    );
    if let Some(why) = &r.sampling_skipped {
        outln!("no sampling: {why}");
    }
    if let Some(s) = &r.sampling {
        outln!(
            "sampled {} points (seed {}, ẑ box {} .. {}{}): both inside {}, only A inside {}, only B inside {}, both outside {}{}, other errors {}",
            s.samples,
            s.seed,
            fmt_vec(&s.zhat_box.0),
            fmt_vec(&s.zhat_box.1),
            if s.z_equals_zhat > 0 { format!(", z = ẑ at {} singular A(θ)", s.z_equals_zhat) } else { String::new() },
            s.both_inside,
            s.only_a_inside,
            s.only_b_inside,
            s.both_outside,
            if s.off_scheduling_set_a + s.off_scheduling_set_b > 0 {
                format!(
                    ", θ off A's scheduling set {}, off B's {}",
                    s.off_scheduling_set_a, s.off_scheduling_set_b
                )
            } else {
                String::new()
            },
            s.errors
        );
        match &s.max_u_diff_at {
            Some(p) => outln!(
                "largest |u_A - u_B| = {:e} at z {} theta {} (u_A {}, u_B {})",
                s.max_u_diff,
                fmt_vec(&p.z),
                fmt_vec(&p.theta),
                fmt_vec(p.u_a.as_deref().unwrap_or(&[])),
                fmt_vec(p.u_b.as_deref().unwrap_or(&[]))
            ),
            None => outln!("largest |u_A - u_B|: no point inside both tables"),
        }
        for p in &s.one_sided {
            let which = if p.u_a.is_some() { "only A" } else { "only B" };
            outln!(
                "{which} inside at z {} theta {}",
                fmt_vec(&p.z),
                fmt_vec(&p.theta)
            );
        }
    }
}

fn run_inner(args: &Args) -> anyhow::Result<ExitCode> {
    let bytes_a = read_table_bytes(&args.a)?;
    let bytes_b = read_table_bytes(&args.b)?;
    let a = parse_table(&args.a, &bytes_a)?;
    let b = parse_table(&args.b, &bytes_b)?;
    let report = compare(&args.a, &a, &args.b, &b, args);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&report);
    }
    Ok(if report.identical {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Exit status 1 means "different", so input errors get 2 instead of main's 1.
    super::STDOUT_FAILURE_CODE.store(2, std::sync::atomic::Ordering::Relaxed);
    match run_inner(&args) {
        Ok(code) => Ok(code),
        Err(e) => {
            eprintln!("mpc-compile: error: {e:#}");
            Ok(ExitCode::from(2))
        }
    }
}
