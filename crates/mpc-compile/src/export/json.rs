//! JSON export of a table's first-stage controller, in the region schema of `solve-mplp`
//! (`A`, `b`, `value_a`, `value_b`) plus the laws and the ẑ map. Schema: docs/table-format.md,
//! section "JSON export".

use serde::{Deserialize, Serialize};

use crate::table::{
    read_back, read_back_scheduled, vertex_system, AffineLaw, ControllerPiece, ExplicitController,
    Region, ScheduledController, TableWriteError,
};
use mpc_runtime::TableError;

/// Version of the JSON schema below (independent of the binary format version).
pub(crate) const JSON_SCHEMA_VERSION: u32 = 1;

/// The whole controller as JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableJson {
    /// [`JSON_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Binary format version of the table it came from.
    pub format_version: u32,
    /// State dimension.
    pub nz: usize,
    /// Input dimension.
    pub nu: usize,
    /// Number of scheduling parameters.
    pub ntheta: usize,
    /// Degree of the law in θ.
    pub degree: usize,
    /// Regions in table order (the first containing region wins).
    pub regions: Vec<RegionJson>,
    /// Distinct laws; `laws[l]` has one block per monomial, in `monomials` order.
    pub laws: Vec<Vec<LawBlockJson>>,
    /// Exponent vectors α of the monomials (each of length nθ, sum `degree`).
    pub monomials: Vec<Vec<u32>>,
    /// Vertex matrices A_j (nθ × nz × nz).
    #[serde(rename = "A_vertices")]
    pub a_vertices: Vec<Vec<Vec<f64>>>,
    /// Vertex offsets f_j (nθ × nz).
    pub f_vertices: Vec<Vec<f64>>,
    /// Membership tolerance: ẑ ∈ region iff `A ẑ <= b + region_tolerance` row-wise.
    pub region_tolerance: f64,
    /// Spec hash, 64 lower-case hex digits.
    pub spec_hash: String,
}

/// One region `{ẑ : A ẑ <= b}` with its optional value `value_a'ẑ + value_b`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionJson {
    /// Rows (rows × nz), unit 2-norm.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Right-hand side (rows).
    pub b: Vec<f64>,
    /// Value gradient (nz), `null` when the table stores no values.
    pub value_a: Option<Vec<f64>>,
    /// Value constant, `null` when the table stores no values.
    pub value_b: Option<f64>,
    /// Index into `laws`.
    pub law: usize,
}

/// The part `θ^α (F ẑ + g)` of a law for one monomial α.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawBlockJson {
    /// α (nθ).
    pub monomial: Vec<u32>,
    /// F_α (nu × nz).
    #[serde(rename = "F")]
    pub f: Vec<Vec<f64>>,
    /// g_α (nu).
    pub g: Vec<f64>,
}

fn rows(flat: &[f64], width: usize) -> Vec<Vec<f64>> {
    flat.chunks(width.max(1)).map(<[f64]>::to_vec).collect()
}

impl TableJson {
    /// The JSON form of a controller.
    pub(crate) fn from_controller(c: &ExplicitController) -> TableJson {
        TableJson {
            schema_version: JSON_SCHEMA_VERSION,
            format_version: mpc_runtime::format::FORMAT_VERSION,
            nz: c.nz,
            nu: c.nu,
            ntheta: c.ntheta,
            degree: c.degree,
            regions: regions_json(c),
            laws: laws_json(c),
            monomials: c.monomials.clone(),
            a_vertices: c.a_vertices.iter().map(|a| rows(a, c.nz)).collect(),
            f_vertices: c.f_vertices.clone(),
            region_tolerance: c.region_tolerance,
            spec_hash: crate::encoding::hex(&c.spec_hash),
        }
    }

    /// Decodes a table (validated by the runtime's parser) into its JSON form.
    pub fn from_table(bytes: &[u8]) -> Result<TableJson, TableError> {
        Ok(TableJson::from_controller(&read_back(bytes)?))
    }

    /// The controller described by this JSON (for tools that edit and re-encode it). Shapes
    /// are checked here; the numbers are checked by [`crate::table::validate`] on writing.
    pub fn to_controller(&self) -> Result<ExplicitController, TableWriteError> {
        if self.schema_version != JSON_SCHEMA_VERSION {
            return Err(bad(format!(
                "schema_version {} (this reader takes {JSON_SCHEMA_VERSION}; schema {SCHEDULED_SCHEMA_VERSION} is ScheduledTableJson)",
                self.schema_version
            )));
        }
        let (laws, regions) = partition_from_json(
            "",
            self.nz,
            self.nu,
            &self.monomials,
            &self.laws,
            &self.regions,
        )?;
        Ok(ExplicitController {
            nz: self.nz,
            nu: self.nu,
            ntheta: self.ntheta,
            degree: self.degree,
            monomials: self.monomials.clone(),
            a_vertices: matrices_from_json(&self.a_vertices, self.nz)?,
            f_vertices: self.f_vertices.clone(),
            laws,
            regions,
            region_tolerance: self.region_tolerance,
            spec_hash: parse_hash(&self.spec_hash)
                .ok_or_else(|| bad("spec_hash must be 64 hex digits".into()))?,
        })
    }
}

/// Version of the JSON schema of a table with scheduling pieces.
pub(crate) const SCHEDULED_SCHEMA_VERSION: u32 = 2;

/// A table with scheduling pieces (format version 2 or 3) as JSON: the global vertex systems
/// and one partition per piece, in λ (the piece's barycentric coordinates).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduledTableJson {
    /// [`SCHEDULED_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Binary format version of the table it came from (2 or 3).
    pub format_version: u32,
    /// State dimension.
    pub nz: usize,
    /// Input dimension.
    pub nu: usize,
    /// Number of vertices of Θ.
    pub ntheta: usize,
    /// Degree of the laws in λ.
    pub degree: usize,
    /// Vertex matrices A_j of Θ (nθ × nz × nz): ẑ = Σ_j θ_j (A_j z + f_j).
    #[serde(rename = "A_vertices")]
    pub a_vertices: Vec<Vec<Vec<f64>>>,
    /// Vertex offsets f_j of Θ (nθ × nz).
    pub f_vertices: Vec<Vec<f64>>,
    /// Membership tolerance of every piece's regions.
    pub region_tolerance: f64,
    /// θ is in piece P iff λ = L_P θ ≥ −scheduling_tolerance and V_P λ reproduces θ within it.
    pub scheduling_tolerance: f64,
    /// Spec hash, 64 lower-case hex digits.
    pub spec_hash: String,
    /// Pieces in table order (the first piece containing θ wins).
    pub pieces: Vec<PieceJson>,
    /// How the table stores its numbers: `"f64"` or `"f32"` (every number above is then an
    /// `f32` value, and the table is meant to be evaluated with `evaluate_f32`).
    #[serde(default = "f64_precision")]
    pub precision: String,
    /// An `f32` table's rounding certificate, one record per piece (docs/table-format.md,
    /// "Rounding certificate"); empty for an `f64` table.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rounding: Vec<crate::table::RoundingRecord>,
}

fn f64_precision() -> String {
    "f64".to_string()
}

/// One scheduling piece: its simplex in Θ and its partition, laws in λ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PieceJson {
    /// Vertices v_k of the piece (each nθ coordinates in Θ); λ_k weighs v_k.
    pub vertices: Vec<Vec<f64>>,
    /// Regions in table order (the first containing region wins); `law` indexes `laws`.
    pub regions: Vec<RegionJson>,
    /// Distinct laws of the piece; one block per monomial of λ, in `monomials` order.
    pub laws: Vec<Vec<LawBlockJson>>,
    /// Exponent vectors α of λ (each of length = number of vertices, sum `degree`).
    pub monomials: Vec<Vec<u32>>,
}

impl ScheduledTableJson {
    /// The JSON form of a scheduled controller (`format_version` 3, the version it is
    /// written in).
    pub(crate) fn from_controller(c: &ScheduledController) -> ScheduledTableJson {
        ScheduledTableJson {
            schema_version: SCHEDULED_SCHEMA_VERSION,
            format_version: mpc_runtime::format::FORMAT_VERSION_3,
            nz: c.nz,
            nu: c.nu,
            ntheta: c.ntheta,
            degree: c.degree,
            a_vertices: c.a_vertices.iter().map(|a| rows(a, c.nz)).collect(),
            f_vertices: c.f_vertices.clone(),
            region_tolerance: c.region_tolerance,
            scheduling_tolerance: c.scheduling_tolerance,
            spec_hash: crate::encoding::hex(&c.spec_hash),
            pieces: c
                .pieces
                .iter()
                .map(|p| PieceJson {
                    vertices: p.vertices.clone(),
                    regions: regions_json(&p.controller),
                    laws: laws_json(&p.controller),
                    monomials: p.controller.monomials.clone(),
                })
                .collect(),
            precision: f64_precision(),
            rounding: Vec::new(),
        }
    }

    /// The scheduled controller described by this JSON; each piece's vertex systems are
    /// recomputed from the global ones with [`vertex_system`] (so the round trip is exact).
    pub fn to_controller(&self) -> Result<ScheduledController, TableWriteError> {
        if self.schema_version != SCHEDULED_SCHEMA_VERSION {
            return Err(bad(format!(
                "schema_version {} (this reader takes {SCHEDULED_SCHEMA_VERSION})",
                self.schema_version
            )));
        }
        let a_vertices = matrices_from_json(&self.a_vertices, self.nz)?;
        let spec_hash = parse_hash(&self.spec_hash)
            .ok_or_else(|| bad("spec_hash must be 64 hex digits".into()))?;
        let mut pieces = Vec::with_capacity(self.pieces.len());
        for (p, piece) in self.pieces.iter().enumerate() {
            let (laws, regions) = partition_from_json(
                &format!("pieces[{p}]."),
                self.nz,
                self.nu,
                &piece.monomials,
                &piece.laws,
                &piece.regions,
            )?;
            pieces.push(ControllerPiece {
                vertices: piece.vertices.clone(),
                controller: ExplicitController {
                    nz: self.nz,
                    nu: self.nu,
                    ntheta: piece.vertices.len(),
                    degree: self.degree,
                    monomials: piece.monomials.clone(),
                    a_vertices: piece
                        .vertices
                        .iter()
                        .map(|v| vertex_system(&a_vertices, v))
                        .collect(),
                    f_vertices: piece
                        .vertices
                        .iter()
                        .map(|v| vertex_system(&self.f_vertices, v))
                        .collect(),
                    laws,
                    regions,
                    region_tolerance: self.region_tolerance,
                    spec_hash,
                },
            });
        }
        Ok(ScheduledController {
            nz: self.nz,
            nu: self.nu,
            ntheta: self.ntheta,
            degree: self.degree,
            a_vertices,
            f_vertices: self.f_vertices.clone(),
            pieces,
            region_tolerance: self.region_tolerance,
            scheduling_tolerance: self.scheduling_tolerance,
            spec_hash,
        })
    }
}

/// The JSON export of a table of either format version: schema 1 for a version-1 table,
/// schema 2 for a table with scheduling pieces.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum JsonExport {
    /// Schema 1 (format version 1).
    Single(TableJson),
    /// Schema 2 (format versions 2 and 3).
    Pieces(ScheduledTableJson),
}

impl JsonExport {
    /// Decodes a table (validated by the runtime's parser) into its JSON form.
    pub fn from_table(bytes: &[u8]) -> Result<JsonExport, TableError> {
        let t = mpc_runtime::Table::parse(bytes)?;
        if t.format_version() == mpc_runtime::format::FORMAT_VERSION {
            return Ok(JsonExport::Single(TableJson::from_table(bytes)?));
        }
        let mut json = ScheduledTableJson::from_controller(&read_back_scheduled(bytes)?);
        json.format_version = t.format_version();
        if t.precision() == mpc_runtime::Precision::F32 {
            json.precision = "f32".to_string();
            json.rounding = (0..t.piece_count())
                .filter_map(|p| t.rounding(p))
                .map(crate::table::RoundingRecord::from)
                .collect();
        }
        Ok(JsonExport::Pieces(json))
    }

    /// Reads either schema (dispatching on `schema_version`).
    pub fn from_json_str(text: &str) -> Result<JsonExport, serde_json::Error> {
        #[derive(Deserialize)]
        struct Version {
            schema_version: u32,
        }
        let v: Version = serde_json::from_str(text)?;
        if v.schema_version == SCHEDULED_SCHEMA_VERSION {
            Ok(JsonExport::Pieces(serde_json::from_str(text)?))
        } else {
            Ok(JsonExport::Single(serde_json::from_str(text)?))
        }
    }

    /// The scheduled controller of either schema (schema 1: the whole simplex).
    pub fn to_controller(&self) -> Result<ScheduledController, TableWriteError> {
        match self {
            JsonExport::Single(t) => Ok(ScheduledController::whole_simplex(t.to_controller()?)),
            JsonExport::Pieces(t) => t.to_controller(),
        }
    }

    /// (pieces, regions, laws) over all pieces.
    pub fn counts(&self) -> (usize, usize, usize) {
        match self {
            JsonExport::Single(t) => (1, t.regions.len(), t.laws.len()),
            JsonExport::Pieces(t) => (
                t.pieces.len(),
                t.pieces.iter().map(|p| p.regions.len()).sum(),
                t.pieces.iter().map(|p| p.laws.len()).sum(),
            ),
        }
    }
}

fn bad(msg: String) -> TableWriteError {
    TableWriteError::Dimension(msg)
}

fn flat(what: &str, m: &[Vec<f64>], width: usize) -> Result<Vec<f64>, TableWriteError> {
    if let Some(i) = m.iter().position(|r| r.len() != width) {
        return Err(bad(format!(
            "{what} row {i} has {} entries, expected {width}",
            m[i].len()
        )));
    }
    Ok(m.concat())
}

fn matrices_from_json(a: &[Vec<Vec<f64>>], nz: usize) -> Result<Vec<Vec<f64>>, TableWriteError> {
    let mut out = Vec::with_capacity(a.len());
    for (j, m) in a.iter().enumerate() {
        if m.len() != nz {
            return Err(bad(format!("A_vertices[{j}] has {} rows", m.len())));
        }
        out.push(flat(&format!("A_vertices[{j}]"), m, nz)?);
    }
    Ok(out)
}

fn regions_json(c: &ExplicitController) -> Vec<RegionJson> {
    c.regions
        .iter()
        .map(|r| RegionJson {
            a: rows(&r.h, c.nz),
            b: r.k.clone(),
            value_a: r.value.as_ref().map(|(a, _)| a.clone()),
            value_b: r.value.as_ref().map(|(_, b)| *b),
            law: r.law,
        })
        .collect()
}

fn laws_json(c: &ExplicitController) -> Vec<Vec<LawBlockJson>> {
    let (fb, gb) = (c.nu * c.nz, c.nu);
    c.laws
        .iter()
        .map(|law| {
            c.monomials
                .iter()
                .enumerate()
                .map(|(m, alpha)| LawBlockJson {
                    monomial: alpha.clone(),
                    f: rows(&law.f[m * fb..(m + 1) * fb], c.nz),
                    g: law.g[m * gb..(m + 1) * gb].to_vec(),
                })
                .collect()
        })
        .collect()
}

/// Laws and regions of one partition; `at` prefixes the field names in errors.
fn partition_from_json(
    at: &str,
    nz: usize,
    nu: usize,
    monomials: &[Vec<u32>],
    laws_json: &[Vec<LawBlockJson>],
    regions_json: &[RegionJson],
) -> Result<(Vec<AffineLaw>, Vec<Region>), TableWriteError> {
    let mut laws = Vec::with_capacity(laws_json.len());
    for (l, blocks) in laws_json.iter().enumerate() {
        if blocks.len() != monomials.len() {
            return Err(bad(format!(
                "{at}laws[{l}] has {} blocks, expected one per monomial ({})",
                blocks.len(),
                monomials.len()
            )));
        }
        let mut f = Vec::new();
        let mut g = Vec::new();
        for (m, block) in blocks.iter().enumerate() {
            if block.monomial != monomials[m] {
                return Err(bad(format!(
                    "{at}laws[{l}][{m}].monomial is not monomials[{m}]"
                )));
            }
            if block.f.len() != nu {
                return Err(bad(format!(
                    "{at}laws[{l}][{m}].F has {} rows",
                    block.f.len()
                )));
            }
            f.extend(flat(&format!("{at}laws[{l}][{m}].F"), &block.f, nz)?);
            g.extend_from_slice(&block.g);
        }
        laws.push(AffineLaw { f, g });
    }
    let mut regions = Vec::with_capacity(regions_json.len());
    for (i, r) in regions_json.iter().enumerate() {
        let value = match (&r.value_a, r.value_b) {
            (Some(a), Some(b)) => Some((a.clone(), b)),
            (None, None) => None,
            _ => {
                return Err(bad(format!(
                    "{at}regions[{i}]: value_a and value_b must both be given or both be null"
                )))
            }
        };
        regions.push(Region {
            h: flat(&format!("{at}regions[{i}].A"), &r.a, nz)?,
            k: r.b.clone(),
            law: r.law,
            value,
        });
    }
    Ok((laws, regions))
}

fn parse_hash(s: &str) -> Option<[u8; 32]> {
    if s.len() != 64 || !s.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_round_trips_and_rejects_bad_text() {
        let h: [u8; 32] = std::array::from_fn(|i| (i * 37 % 256) as u8);
        assert_eq!(parse_hash(&crate::encoding::hex(&h)), Some(h));
        assert_eq!(parse_hash("00"), None);
        assert_eq!(parse_hash(&"g".repeat(64)), None);
        assert_eq!(parse_hash(&"é".repeat(32)), None);
        assert_eq!(parse_hash(&"+1".repeat(32)), None);
    }
}
