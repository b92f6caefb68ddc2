//! `mpc-compile inspect`: dimensions, sizes and tree figures of a table.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use mpc_compile::encoding::hex;
use mpc_compile::table::{parse_table, read_table_bytes};
use mpc_runtime::format::Section;
use mpc_runtime::Table;
use serde::Serialize;

/// Arguments of `inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Table written by `mpc-compile build`.
    table: PathBuf,
    /// Print the figures as one JSON object on stdout instead of text.
    #[arg(long)]
    json: bool,
}

/// Tree figures.
#[derive(Debug, Serialize)]
struct TreeInfo {
    nodes: usize,
    internal_nodes: usize,
    leaves: usize,
    leaf_entries: usize,
    max_leaf_entries: usize,
    depth: usize,
    bytes: usize,
}

/// One directory entry.
#[derive(Debug, Serialize)]
struct SectionInfo {
    name: &'static str,
    offset: u64,
    bytes: u64,
}

/// One scheduling piece (tables with pieces only).
#[derive(Debug, Serialize)]
struct PieceInfo {
    index: usize,
    /// Vertex coordinates in θ.
    vertices: Vec<Vec<f64>>,
    monomials: usize,
    regions: usize,
    laws: usize,
    h_rows: usize,
    max_rows_per_region: usize,
    tree: Option<TreeInfo>,
    /// Bytes of the piece's eleven sections, its record and its geometry rows (no padding).
    bytes: u64,
    /// Tolerances and certified bound of an approximate first stage:
    /// `[tolerance_abs, tolerance_rel, bound_abs, bound_rel]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    approximation: Option<[f64; 4]>,
    /// An f32 table's certified rounding bounds: input, violation, cost excess, ẑ.
    rounding: Option<[f64; 4]>,
    /// An approximate dynamic program's certified stage bounds e_1 … e_S of the piece.
    #[serde(skip_serializing_if = "Option::is_none")]
    stage_bounds: Option<Vec<f64>>,
}

/// Everything `inspect` reports.
#[derive(Debug, Serialize)]
struct Info {
    format_version: u32,
    /// "f64" or "f32".
    precision: &'static str,
    nz: usize,
    nu: usize,
    ntheta: usize,
    degree: usize,
    monomials: usize,
    regions: usize,
    laws: usize,
    h_rows: usize,
    max_rows_per_region: usize,
    has_values: bool,
    region_tolerance: f64,
    spec_hash: String,
    tree: Option<TreeInfo>,
    bytes_total: usize,
    bytes_per_region: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    scheduling_tolerance: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pieces: Option<Vec<PieceInfo>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    approximation: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    signature: Option<bool>,
    /// The total `Σ_j max_P e_{j,P}` of the stage bounds, when the table has them.
    #[serde(skip_serializing_if = "Option::is_none")]
    stage_bound_total: Option<f64>,
    sections: Vec<SectionInfo>,
}

fn tree_info(
    s: mpc_runtime::TreeStats,
    node: impl Fn(usize) -> Option<mpc_runtime::TreeNode>,
) -> TreeInfo {
    let max_leaf_entries = (0..s.nodes)
        .filter_map(|n| match node(n) {
            Some(mpc_runtime::TreeNode::Leaf { count, .. }) => Some(count),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    TreeInfo {
        nodes: s.nodes,
        internal_nodes: s.internal_nodes,
        leaves: s.leaves,
        leaf_entries: s.leaf_entries,
        max_leaf_entries,
        depth: s.depth,
        bytes: s.bytes,
    }
}

/// Directory entry `i` as (offset, length); (0, 0) past the directory.
fn entry(t: &Table<'_>, i: usize) -> (u64, u64) {
    t.directory_entry(i)
        .map_or((0, 0), |(offset, b)| (offset as u64, b.len() as u64))
}

/// The figures of a table with scheduling pieces (format version 2).
fn info_pieces(t: &Table<'_>) -> Info {
    use mpc_runtime::format::{sec2, PIECE_RECORD_LEN};
    let d = t.dims();
    let bytes = t.as_bytes();
    let mut pieces = Vec::with_capacity(d.pieces);
    let mut max_rows = 0;
    for p in 0..d.pieces {
        let Some(part) = t.partition(p) else { continue };
        let vertices = (0..part.vertex_count())
            .filter_map(|k| part.vertex(k).map(|v| v.iter().collect()))
            .collect();
        let rows = (0..part.region_count())
            .filter_map(|r| part.region(r).map(|v| v.rows()))
            .max()
            .unwrap_or(0);
        max_rows = max_rows.max(rows);
        let sections: u64 = (0..sec2::PIECE_COUNT)
            .filter_map(|s| sec2::piece_section(p, s))
            .map(|i| entry(t, i).1)
            .sum();
        let geometry = (part.vertex_count() * 2 * d.ntheta * 8) as u64;
        pieces.push(PieceInfo {
            index: p,
            vertices,
            monomials: part.monomial_count(),
            regions: part.region_count(),
            laws: part.law_count(),
            h_rows: part.row_count(),
            max_rows_per_region: rows,
            tree: part
                .tree_stats()
                .map(|s| tree_info(s, |n| part.tree_node(n))),
            bytes: sections + geometry + PIECE_RECORD_LEN as u64,
            approximation: t
                .approximation(p)
                .map(|a| [a.tolerance_abs, a.tolerance_rel, a.bound_abs, a.bound_rel]),
            rounding: t
                .rounding(p)
                .map(|r| [r.input, r.violation, r.cost_excess, r.zhat]),
            stage_bounds: t.stage_bounds(p).map(|b| b.iter().collect()),
        });
    }
    let count = sec2::section_count(d.pieces).unwrap_or(0);
    let sections = (0..count)
        .map(|i| {
            let (offset, bytes) = entry(t, i);
            SectionInfo {
                name: sec2::name(i, d.pieces),
                offset,
                bytes,
            }
        })
        .collect();
    Info {
        format_version: t.format_version(),
        nz: d.nz,
        nu: d.nu,
        ntheta: d.ntheta,
        degree: d.degree,
        monomials: d.monomials,
        regions: d.regions,
        laws: d.laws,
        h_rows: d.rows,
        max_rows_per_region: max_rows,
        has_values: t.has_values(),
        region_tolerance: t.region_tolerance(),
        spec_hash: hex(&t.spec_hash()),
        tree: None,
        bytes_total: bytes.len(),
        bytes_per_region: bytes.len() as f64 / d.regions as f64,
        scheduling_tolerance: Some(t.scheduling_tolerance()),
        pieces: Some(pieces),
        approximation: Some(t.approximation(0).is_some()),
        precision: precision_name(t),
        signature: Some(t.signature().is_some()),
        stage_bound_total: t.stage_bounds(0).map(|b| b.total()),
        sections,
    }
}

fn info(t: &Table<'_>) -> Info {
    if t.format_version() != mpc_runtime::format::FORMAT_VERSION {
        return info_pieces(t);
    }
    let d = t.dims();
    let max_rows = (0..d.regions)
        .filter_map(|r| t.region(r).map(|v| v.rows()))
        .max()
        .unwrap_or(0);
    let tree = t.tree_stats().map(|s| tree_info(s, |n| t.tree_node(n)));
    let bytes = t.as_bytes();
    let sections = Section::ALL
        .iter()
        .map(|&s| {
            let (offset, bytes) = entry(t, s as usize);
            SectionInfo {
                name: s.name(),
                offset,
                bytes,
            }
        })
        .collect();
    Info {
        format_version: t.format_version(),
        nz: d.nz,
        nu: d.nu,
        ntheta: d.ntheta,
        degree: d.degree,
        monomials: d.monomials,
        regions: d.regions,
        laws: d.laws,
        h_rows: d.rows,
        max_rows_per_region: max_rows,
        has_values: t.has_values(),
        region_tolerance: t.region_tolerance(),
        spec_hash: hex(&t.spec_hash()),
        tree,
        bytes_total: bytes.len(),
        bytes_per_region: bytes.len() as f64 / d.regions as f64,
        scheduling_tolerance: None,
        pieces: None,
        approximation: None,
        signature: None,
        stage_bound_total: None,
        precision: precision_name(t),
        sections,
    }
}

fn tree_text(t: &Option<TreeInfo>) -> String {
    match t {
        Some(t) => format!(
            "{} nodes ({} splits, {} leaves), depth {}, {} leaf entries (at most {} per leaf), {} bytes",
            t.nodes, t.internal_nodes, t.leaves, t.depth, t.leaf_entries, t.max_leaf_entries, t.bytes
        ),
        None => "none (sequential search)".into(),
    }
}

fn precision_name(t: &Table<'_>) -> &'static str {
    match t.precision() {
        mpc_runtime::Precision::F64 => "f64",
        mpc_runtime::Precision::F32 => "f32",
    }
}

fn print_text(path: &Path, i: &Info) {
    outln!("table           {}", path.display());
    outln!(
        "format          version {}, {}, {} bytes ({:.1} bytes per region)",
        i.format_version,
        i.precision,
        i.bytes_total,
        i.bytes_per_region
    );
    outln!(
        "dimensions      nz {}  nu {}  ntheta {}  degree {}  monomials {}",
        i.nz,
        i.nu,
        i.ntheta,
        i.degree,
        i.monomials
    );
    let total = if i.pieces.is_some() {
        " over all pieces"
    } else {
        ""
    };
    outln!(
        "regions         {} ({} distinct laws, {} H rows, at most {} per region){total}",
        i.regions,
        i.laws,
        i.h_rows,
        i.max_rows_per_region
    );
    outln!("region tol      {:e}", i.region_tolerance);
    outln!(
        "values          {}",
        if i.has_values { "stored" } else { "not stored" }
    );
    if let Some(pieces) = &i.pieces {
        outln!(
            "pieces          {} (scheduling tolerance {:e}; θ goes to the first piece containing it)",
            pieces.len(),
            i.scheduling_tolerance.unwrap_or(f64::NAN)
        );
        for p in pieces {
            let v: Vec<String> = p
                .vertices
                .iter()
                .map(|v| {
                    let c: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
                    format!("({})", c.join(", "))
                })
                .collect();
            outln!("  piece {:<4}    vertices {}", p.index, v.join(" "));
            outln!(
                "                {} regions, {} laws, {} monomials, {} H rows (at most {} per region), {} bytes",
                p.regions, p.laws, p.monomials, p.h_rows, p.max_rows_per_region, p.bytes
            );
            outln!("                tree {}", tree_text(&p.tree));
            if let Some([ta, tr, _, _]) = p.approximation.filter(|a| a[2] == 0.0 && a[3] == 0.0) {
                // (Both tolerances cannot be 0: a zero bound is an exact piece.)
                outln!(
                    "                exact: cost = optimum, bound 0 (no larger than the \
                     approximation; tolerance max({ta:e}, {tr:e} × optimum))"
                );
            } else if let Some([ta, tr, ba, br]) = p.approximation {
                outln!(
                    "                approximate: cost <= optimum + max({ba:.3e}, {br:.3e} × optimum) \
                     certified (tolerance max({ta:e}, {tr:e} × optimum))"
                );
            }
            if let Some(bounds) = &p.stage_bounds {
                let e: Vec<String> = bounds
                    .iter()
                    .enumerate()
                    .map(|(j, e)| format!("e_{} {e:.3e}", j + 1))
                    .collect();
                outln!(
                    "                stage bounds certified (J̃_j − W_j <= e_j): {}",
                    e.join(", ")
                );
            }
            if let Some([du, viol, cost, dz]) = p.rounding {
                outln!(
                    "                f32 rounding certified: |u − u_exact| <= {du:.3e}, constraint \
                     violation <= {viol:.3e}, cost excess <= {cost:.3e}, |ẑ − ẑ_exact| <= {dz:.3e}"
                );
            }
        }
        outln!(
            "tail            approximation {}, stage bounds {}, signature {}",
            if i.approximation == Some(true) {
                "stored"
            } else {
                "none"
            },
            match i.stage_bound_total {
                Some(total) => format!(
                    "stored (total Σ_j max_P e_j {total:.3e}: the cost of the first stage built \
                     on J̃_1 exceeds the one built on the exact J_1 by at most this)"
                ),
                None => "none".into(),
            },
            if i.signature == Some(true) {
                "stored"
            } else {
                "none"
            }
        );
    } else {
        outln!("tree            {}", tree_text(&i.tree));
    }
    outln!("spec hash       {}", i.spec_hash);
    outln!("sections        offset      bytes");
    let per_piece = mpc_runtime::format::sec2::PIECE_COUNT;
    for (n, s) in i.sections.iter().enumerate() {
        // Per-piece sections are labelled with their piece.
        let global = mpc_runtime::format::sec2::GLOBAL_COUNT;
        let count = i.pieces.as_ref().map_or(0, Vec::len);
        let piece = if n >= global && (n - global) / per_piece < count {
            format!("p{} ", (n - global) / per_piece)
        } else {
            String::new()
        };
        let name = format!("{piece}{}", s.name);
        let width = if i.pieces.is_some() { 16 } else { 13 };
        outln!("  {:<width$} {:>8} {:>10}", name, s.offset, s.bytes);
    }
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let bytes = read_table_bytes(&args.table)?;
    let table = parse_table(&args.table, &bytes)?;
    let info = info(&table);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        print_text(&args.table, &info);
    }
    Ok(ExitCode::SUCCESS)
}
