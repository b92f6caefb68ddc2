//! Minimal test-only encoder of format version 1 (the real writer lives in mpc-compile, which
//! this crate cannot depend on) and a straightforward reference evaluator.
#![allow(dead_code, clippy::needless_range_loop)]

use mpc_runtime::format::{self, off, HEADER_LEN, SECTION_COUNT};

/// Point-location tree as built by hand in tests.
#[derive(Clone, Debug)]
pub enum Node {
    Split {
        a: Vec<f64>,
        b: f64,
        left: Box<Node>,
        right: Box<Node>,
    },
    Leaf(Vec<u32>),
}

#[derive(Clone, Debug)]
pub struct Region {
    pub h: Vec<f64>,
    pub k: Vec<f64>,
    pub law: usize,
    pub value: Option<(Vec<f64>, f64)>,
}

#[derive(Clone, Debug)]
pub struct Ctl {
    pub nz: usize,
    pub nu: usize,
    pub ntheta: usize,
    pub degree: usize,
    pub monomials: Vec<Vec<u32>>,
    pub a: Vec<Vec<f64>>,
    pub f: Vec<Vec<f64>>,
    pub laws: Vec<(Vec<f64>, Vec<f64>)>,
    pub regions: Vec<Region>,
    pub tol: f64,
    pub hash: [u8; 32],
    pub tree: Option<Node>,
}

/// All exponent vectors of degree `d` in `n` variables, lexicographically descending.
pub fn monomials(n: usize, d: usize) -> Vec<Vec<u32>> {
    fn rec(n: usize, d: usize, prefix: &mut Vec<u32>, out: &mut Vec<Vec<u32>>) {
        if n == 1 {
            prefix.push(d as u32);
            out.push(prefix.clone());
            prefix.pop();
            return;
        }
        for e in (0..=d).rev() {
            prefix.push(e as u32);
            rec(n - 1, d - e, prefix, out);
            prefix.pop();
        }
    }
    let mut out = Vec::new();
    rec(n, d, &mut Vec::new(), &mut out);
    out
}

fn f64s(out: &mut Vec<u8>, v: &[f64]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn u32s(out: &mut Vec<u8>, v: &[u32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

struct TreeBytes {
    nodes: Vec<u8>,
    planes: Vec<u8>,
    leaves: Vec<u8>,
    count: usize,
    planes_count: usize,
    entries: usize,
    depth: usize,
}

fn encode_tree(n: &Node, depth: usize, t: &mut TreeBytes) {
    let me = t.count;
    t.count += 1;
    t.depth = t.depth.max(depth);
    let at = t.nodes.len();
    t.nodes.extend_from_slice(&[0u8; 16]);
    match n {
        Node::Leaf(list) => {
            let words = [1u32, t.entries as u32, list.len() as u32, 0];
            for (i, w) in words.iter().enumerate() {
                t.nodes[at + 4 * i..at + 4 * i + 4].copy_from_slice(&w.to_le_bytes());
            }
            u32s(&mut t.leaves, list);
            t.entries += list.len();
        }
        Node::Split { a, b, left, right } => {
            let plane = t.planes_count;
            t.planes_count += 1;
            f64s(&mut t.planes, a);
            f64s(&mut t.planes, &[*b]);
            encode_tree(left, depth + 1, t);
            let right_index = t.count;
            encode_tree(right, depth + 1, t);
            let words = [0u32, plane as u32, me as u32 + 1, right_index as u32];
            for (i, w) in words.iter().enumerate() {
                t.nodes[at + 4 * i..at + 4 * i + 4].copy_from_slice(&w.to_le_bytes());
            }
        }
    }
}

/// Encodes without any validation (tests use it to build invalid tables too).
pub fn encode(c: &Ctl) -> Vec<u8> {
    let has_values = c.regions.iter().all(|r| r.value.is_some());
    let mut s: Vec<Vec<u8>> = vec![Vec::new(); SECTION_COUNT];
    for m in &c.monomials {
        u32s(&mut s[0], m);
    }
    for a in &c.a {
        f64s(&mut s[1], a);
    }
    for f in &c.f {
        f64s(&mut s[2], f);
    }
    let mut acc = 0u32;
    u32s(&mut s[3], &[0]);
    for r in &c.regions {
        acc += r.k.len() as u32;
        u32s(&mut s[3], &[acc]);
        f64s(&mut s[4], &r.h);
        f64s(&mut s[5], &r.k);
        u32s(&mut s[6], &[r.law as u32]);
        if has_values {
            let (a, b) = r.value.as_ref().unwrap();
            f64s(&mut s[9], a);
            f64s(&mut s[9], &[*b]);
        }
    }
    for (f, g) in &c.laws {
        f64s(&mut s[7], f);
        f64s(&mut s[8], g);
    }
    let mut tb = TreeBytes {
        nodes: Vec::new(),
        planes: Vec::new(),
        leaves: Vec::new(),
        count: 0,
        planes_count: 0,
        entries: 0,
        depth: 0,
    };
    if let Some(t) = &c.tree {
        encode_tree(t, 0, &mut tb);
    }
    s[10] = tb.nodes.clone();
    s[11] = tb.planes.clone();
    s[12] = tb.leaves.clone();

    let mut out = vec![0u8; HEADER_LEN];
    let mut cursor = HEADER_LEN;
    for (i, sec) in s.iter().enumerate() {
        let d = off::DIRECTORY + 16 * i;
        out[d..d + 8].copy_from_slice(&(cursor as u64).to_le_bytes());
        out[d + 8..d + 16].copy_from_slice(&(sec.len() as u64).to_le_bytes());
        out.extend_from_slice(sec);
        cursor += sec.len();
        let padded = format::align_up(cursor).unwrap();
        out.resize(padded, 0);
        cursor = padded;
    }
    let put32 =
        |o: &mut Vec<u8>, at: usize, v: u32| o[at..at + 4].copy_from_slice(&v.to_le_bytes());
    out[0..8].copy_from_slice(&format::MAGIC);
    put32(&mut out, off::BYTE_ORDER, format::BYTE_ORDER_MARK);
    put32(&mut out, off::VERSION, format::FORMAT_VERSION);
    put32(&mut out, off::HEADER_LEN, HEADER_LEN as u32);
    let len = out.len() as u64;
    out[off::FILE_LEN..off::FILE_LEN + 8].copy_from_slice(&len.to_le_bytes());
    put32(&mut out, off::NZ, c.nz as u32);
    put32(&mut out, off::NU, c.nu as u32);
    put32(&mut out, off::NTHETA, c.ntheta as u32);
    put32(&mut out, off::DEGREE, c.degree as u32);
    put32(&mut out, off::MONOMIALS, c.monomials.len() as u32);
    put32(&mut out, off::REGIONS, c.regions.len() as u32);
    put32(&mut out, off::LAWS, c.laws.len() as u32);
    put32(&mut out, off::ROWS, acc);
    out[off::TOLERANCE..off::TOLERANCE + 8].copy_from_slice(&c.tol.to_le_bytes());
    out[off::SPEC_HASH..off::SPEC_HASH + 32].copy_from_slice(&c.hash);
    put32(
        &mut out,
        off::FLAGS,
        if has_values { format::FLAG_VALUES } else { 0 },
    );
    put32(&mut out, off::TREE_NODES, tb.count as u32);
    put32(&mut out, off::TREE_PLANES, tb.planes_count as u32);
    put32(&mut out, off::TREE_LEAF_ENTRIES, tb.entries as u32);
    put32(&mut out, off::TREE_DEPTH, tb.depth as u32);
    put32(&mut out, off::SECTION_COUNT, SECTION_COUNT as u32);
    fix_checksum(&mut out);
    out
}

/// Recomputes the CRC so that tests can reach the structural checks behind it.
pub fn fix_checksum(b: &mut [u8]) {
    if b.len() >= format::CHECKSUM_START {
        let crc = format::crc32(&b[format::CHECKSUM_START..]);
        b[off::CHECKSUM..off::CHECKSUM + 4].copy_from_slice(&crc.to_le_bytes());
    }
}

/// Axis-aligned box as H rows (unit normals): lo <= z <= hi.
pub fn box_region(lo: &[f64], hi: &[f64], law: usize) -> Region {
    let n = lo.len();
    let mut h = Vec::new();
    let mut k = Vec::new();
    for i in 0..n {
        let mut row = vec![0.0; n];
        row[i] = 1.0;
        h.extend_from_slice(&row);
        k.push(hi[i]);
        row[i] = -1.0;
        h.extend_from_slice(&row);
        k.push(-lo[i]);
    }
    Region {
        h,
        k,
        law,
        value: None,
    }
}

/// A small hand-made controller: nz = 2, nu = 2, nθ = 3, d = 2; the box [-2, 2]² split into
/// four quadrant boxes (overlapping on the axes: the first wins) with three laws, plus an
/// overlapping diamond region listed last, and a tree over the two axes.
pub fn sample_controller(with_tree: bool) -> Ctl {
    let nz = 2;
    let nu = 2;
    let ntheta = 3;
    let degree = 2;
    let mons = monomials(ntheta, degree);
    let m = mons.len();
    let a = vec![
        vec![0.9, 0.1, -0.2, 0.8],
        vec![1.0, 0.0, 0.3, 0.7],
        vec![0.5, -0.4, 0.2, 1.1],
    ];
    let f = vec![vec![0.01, -0.02], vec![0.0, 0.05], vec![-0.03, 0.0]];
    let mut laws = Vec::new();
    for l in 0..3 {
        let mut fl = Vec::new();
        let mut gl = Vec::new();
        for mi in 0..m {
            for i in 0..nu {
                for j in 0..nz {
                    fl.push(((l * 7 + mi * 3 + i * 2 + j) as f64 * 0.37).sin());
                }
                gl.push(((l * 5 + mi + i) as f64 * 0.61).cos() * 0.1);
            }
        }
        laws.push((fl, gl));
    }
    let mut regions = vec![
        box_region(&[-2.0, -2.0], &[0.0, 0.0], 0),
        box_region(&[0.0, -2.0], &[2.0, 0.0], 1),
        box_region(&[-2.0, 0.0], &[0.0, 2.0], 2),
        box_region(&[0.0, 0.0], &[2.0, 2.0], 0),
    ];
    // Diamond |z1| + |z2| <= 2.5 (normalised rows), overlaps the boxes and sticks out of them.
    let s = 1.0 / 2f64.sqrt();
    regions.push(Region {
        h: vec![s, s, s, -s, -s, s, -s, -s],
        k: vec![2.5 * s; 4],
        law: 1,
        value: None,
    });
    for (i, r) in regions.iter_mut().enumerate() {
        r.value = Some((vec![0.5 * i as f64, -0.25], i as f64));
    }
    // Cells and the regions that can meet them (boxes touch, so neighbours across a split
    // that coincides with a box facet stay listed):
    //   z1 <= -1, z2 <= -1: boxes 0 and the diamond;  z1 <= -1, z2 > -1: 0, 2, diamond;
    //   -1 < z1 <= 1: everything;  z1 > 1: 1, 3, diamond.
    let tree = with_tree.then(|| Node::Split {
        a: vec![1.0, 0.0],
        b: -1.0,
        left: Box::new(Node::Split {
            a: vec![0.0, 1.0],
            b: -1.0,
            left: Box::new(Node::Leaf(vec![0, 4])),
            right: Box::new(Node::Leaf(vec![0, 2, 4])),
        }),
        right: Box::new(Node::Split {
            a: vec![1.0, 0.0],
            b: 1.0,
            left: Box::new(Node::Leaf(vec![0, 1, 2, 3, 4])),
            right: Box::new(Node::Leaf(vec![1, 3, 4])),
        }),
    });
    Ctl {
        nz,
        nu,
        ntheta,
        degree,
        monomials: mons,
        a,
        f,
        laws,
        regions,
        tol: 1e-9,
        hash: [7u8; 32],
        tree,
    }
}

/// Reference evaluation written directly from the formulas with plain indexing. It follows the
/// runtime's order of floating-point operations (θ renormalised by its sum, dot products
/// summed left to right from 0, repeated multiplication for θ^α) so that ẑ, and hence the
/// region, agree exactly; u is then compared with a tight relative tolerance.
pub fn reference(c: &Ctl, z: &[f64], theta_in: &[f64]) -> Option<(usize, Vec<f64>)> {
    let nz = c.nz;
    let theta = reference_theta(theta_in);
    let zhat = reference_zhat(c, z, theta_in);
    let r = c.regions.iter().position(|r| {
        (0..r.k.len()).all(|i| {
            let mut s = 0.0;
            for j in 0..nz {
                s += r.h[i * nz + j] * zhat[j];
            }
            s - r.k[i] <= c.tol
        })
    })?;
    let (f, g) = &c.laws[c.regions[r].law];
    let mut u = vec![0.0; c.nu];
    for (mi, alpha) in c.monomials.iter().enumerate() {
        let mut w = 1.0;
        for (&e, &t) in alpha.iter().zip(&theta) {
            for _ in 0..e {
                w *= t;
            }
        }
        for i in 0..c.nu {
            let mut s = 0.0;
            for j in 0..nz {
                s += f[(mi * c.nu + i) * nz + j] * zhat[j];
            }
            u[i] += w * (s + g[mi * c.nu + i]);
        }
    }
    Some((r, u))
}

/// θ clamped at 0 and divided by its sum.
pub fn reference_theta(theta_in: &[f64]) -> Vec<f64> {
    let clamped: Vec<f64> = theta_in.iter().map(|t| t.max(0.0)).collect();
    let sum: f64 = clamped.iter().fold(0.0, |a, b| a + b);
    clamped.iter().map(|t| t / sum).collect()
}

/// Reference ẑ = Σ_j θ_j (A_j z + f_j) (same operation order as the runtime).
pub fn reference_zhat(c: &Ctl, z: &[f64], theta_in: &[f64]) -> Vec<f64> {
    let theta = reference_theta(theta_in);
    let nz = c.nz;
    let mut zhat = vec![0.0; nz];
    for j in 0..c.ntheta {
        for i in 0..nz {
            let mut s = 0.0;
            for k in 0..nz {
                s += c.a[j][i * nz + k] * z[k];
            }
            zhat[i] += theta[j] * (s + c.f[j][i]);
        }
    }
    zhat
}

// ---------------------------------------------------------------------------------------
// Format version 2: scheduling pieces.

use mpc_runtime::format::{off2, sec2};

/// One scheduling piece: the simplex spanned by `vertices` (θ coordinates) and its partition.
#[derive(Clone, Debug)]
pub struct Piece {
    pub vertices: Vec<Vec<f64>>,
    /// Exponent vectors in λ (n_P entries each).
    pub monomials: Vec<Vec<u32>>,
    pub laws: Vec<(Vec<f64>, Vec<f64>)>,
    pub regions: Vec<Region>,
    pub tree: Option<Node>,
}

#[derive(Clone, Debug)]
pub struct Ctl2 {
    pub nz: usize,
    pub nu: usize,
    pub ntheta: usize,
    pub degree: usize,
    pub a: Vec<Vec<f64>>,
    pub f: Vec<Vec<f64>>,
    pub pieces: Vec<Piece>,
    pub tol: f64,
    pub sched_tol: f64,
    pub hash: [u8; 32],
    /// Per piece: tolerance_abs, tolerance_rel, bound_abs, bound_rel.
    pub approximation: Option<Vec<[f64; 4]>>,
    /// algorithm, key id, signature.
    pub signature: Option<(u32, [u8; 32], [u8; 64])>,
    /// Per piece e_1 … e_S: the table is then written in version 3 with the stage bounds
    /// (and their total, `Σ_j max_P e_{j,P}`) after the certificate words.
    pub stage_bounds: Option<Vec<Vec<f64>>>,
}

/// Left inverse L = (VᵀV)⁻¹Vᵀ of V = [v_0 .. v_{n−1}] (nθ × n), as n rows of nθ entries.
pub fn left_inverse(vertices: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = vertices.len();
    let nt = vertices[0].len();
    // Gram matrix G = VᵀV and its inverse by Gauss–Jordan with partial pivoting.
    let mut g = vec![vec![0.0; 2 * n]; n];
    for i in 0..n {
        for j in 0..n {
            g[i][j] = (0..nt).map(|k| vertices[i][k] * vertices[j][k]).sum();
        }
        g[i][n + i] = 1.0;
    }
    for c in 0..n {
        let p = (c..n)
            .max_by(|&a, &b| g[a][c].abs().total_cmp(&g[b][c].abs()))
            .unwrap();
        g.swap(c, p);
        let d = g[c][c];
        for x in g[c].iter_mut() {
            *x /= d;
        }
        for r in 0..n {
            if r != c {
                let m = g[r][c];
                for k in 0..2 * n {
                    g[r][k] -= m * g[c][k];
                }
            }
        }
    }
    (0..n)
        .map(|i| {
            (0..nt)
                .map(|k| (0..n).map(|j| g[i][n + j] * vertices[j][k]).sum())
                .collect()
        })
        .collect()
}

fn put_dir(out: &mut [u8], i: usize, offset: usize, len: usize) {
    let d = off2::DIRECTORY + 16 * i;
    out[d..d + 8].copy_from_slice(&(offset as u64).to_le_bytes());
    out[d + 8..d + 16].copy_from_slice(&(len as u64).to_le_bytes());
}

/// The eleven partition sections of a piece, and its record.
fn encode_piece(p: &Piece, has_values: bool) -> (Vec<Vec<u8>>, [u32; 10]) {
    let mut s: Vec<Vec<u8>> = vec![Vec::new(); 11];
    for m in &p.monomials {
        u32s(&mut s[sec2::MONOMIALS], m);
    }
    let mut acc = 0u32;
    u32s(&mut s[sec2::ROW_OFFSETS], &[0]);
    for r in &p.regions {
        acc += r.k.len() as u32;
        u32s(&mut s[sec2::ROW_OFFSETS], &[acc]);
        f64s(&mut s[sec2::H], &r.h);
        f64s(&mut s[sec2::K], &r.k);
        u32s(&mut s[sec2::REGION_LAW], &[r.law as u32]);
        if has_values {
            let (a, b) = r.value.as_ref().unwrap();
            f64s(&mut s[sec2::VALUES], a);
            f64s(&mut s[sec2::VALUES], &[*b]);
        }
    }
    for (f, g) in &p.laws {
        f64s(&mut s[sec2::LAW_F], f);
        f64s(&mut s[sec2::LAW_G], g);
    }
    let mut tb = TreeBytes {
        nodes: Vec::new(),
        planes: Vec::new(),
        leaves: Vec::new(),
        count: 0,
        planes_count: 0,
        entries: 0,
        depth: 0,
    };
    if let Some(t) = &p.tree {
        encode_tree(t, 0, &mut tb);
    }
    s[sec2::TREE_NODES] = tb.nodes;
    s[sec2::TREE_PLANES] = tb.planes;
    s[sec2::TREE_LEAVES] = tb.leaves;
    let rec = [
        p.vertices.len() as u32,
        p.monomials.len() as u32,
        p.regions.len() as u32,
        p.laws.len() as u32,
        acc,
        tb.count as u32,
        tb.planes_count as u32,
        tb.entries as u32,
        tb.depth as u32,
        0,
    ];
    (s, rec)
}

/// Encodes a version-2 table without validation.
pub fn encode2(c: &Ctl2) -> Vec<u8> {
    let has_values = c
        .pieces
        .iter()
        .all(|p| p.regions.iter().all(|r| r.value.is_some()));
    let np = c.pieces.len();
    let mut sections: Vec<Vec<u8>> = vec![Vec::new(); 4];
    for a in &c.a {
        f64s(&mut sections[0], a);
    }
    for f in &c.f {
        f64s(&mut sections[1], f);
    }
    let mut per_piece = Vec::new();
    for p in &c.pieces {
        let (s, rec) = encode_piece(p, has_values);
        u32s(&mut sections[2], &rec);
        let l = left_inverse(&p.vertices);
        for (v, row) in p.vertices.iter().zip(&l) {
            f64s(&mut sections[3], v);
            f64s(&mut sections[3], row);
        }
        per_piece.extend(s);
    }
    sections.extend(per_piece);
    let mut approx = Vec::new();
    // Version 3 (stage bounds): 8 certificate words per piece, the rounding half zero.
    let v3 = c.stage_bounds.is_some();
    if let Some(a) = &c.approximation {
        for row in a {
            f64s(&mut approx, row);
            if v3 {
                f64s(&mut approx, &[0.0; 4]);
            }
        }
    }
    let stages = c.stage_bounds.as_ref().map_or(0, |b| b[0].len());
    if let Some(b) = &c.stage_bounds {
        for piece in b {
            f64s(&mut approx, piece);
        }
        let total: f64 = (0..stages)
            .map(|j| b.iter().map(|p| p[j]).fold(0.0f64, f64::max))
            .sum();
        f64s(&mut approx, &[total]);
    }
    sections.push(approx);
    let mut sig = Vec::new();
    if let Some((alg, key, s)) = &c.signature {
        u32s(&mut sig, &[*alg, 0]);
        sig.extend_from_slice(key);
        sig.extend_from_slice(s);
    }
    sections.push(sig);
    let count = sec2::section_count(np).unwrap();
    assert_eq!(sections.len(), count);
    let header_len = sec2::header_len(np).unwrap();
    let mut out = vec![0u8; header_len];
    let mut cursor = header_len;
    for (i, sec) in sections.iter().enumerate() {
        put_dir(&mut out, i, cursor, sec.len());
        out.extend_from_slice(sec);
        cursor += sec.len();
        let padded = format::align_up(cursor).unwrap();
        out.resize(padded, 0);
        cursor = padded;
    }
    let put32 =
        |o: &mut Vec<u8>, at: usize, v: u32| o[at..at + 4].copy_from_slice(&v.to_le_bytes());
    out[0..8].copy_from_slice(&format::MAGIC);
    put32(&mut out, off2::BYTE_ORDER, format::BYTE_ORDER_MARK);
    put32(
        &mut out,
        off2::VERSION,
        if v3 {
            format::FORMAT_VERSION_3
        } else {
            format::FORMAT_VERSION_2
        },
    );
    put32(&mut out, off2::HEADER_LEN, header_len as u32);
    let len = out.len() as u64;
    out[off2::FILE_LEN..off2::FILE_LEN + 8].copy_from_slice(&len.to_le_bytes());
    put32(&mut out, off2::NZ, c.nz as u32);
    put32(&mut out, off2::NU, c.nu as u32);
    put32(&mut out, off2::NTHETA, c.ntheta as u32);
    put32(&mut out, off2::DEGREE, c.degree as u32);
    put32(&mut out, off2::PIECES, np as u32);
    let mut flags = 0;
    if has_values {
        flags |= format::FLAG_VALUES;
    }
    if c.approximation.is_some() {
        flags |= format::FLAG_APPROXIMATION;
    }
    if c.signature.is_some() {
        flags |= format::FLAG_SIGNATURE;
    }
    if v3 {
        flags |= format::FLAG_STAGE_BOUNDS;
    }
    put32(&mut out, off2::FLAGS, flags);
    put32(&mut out, off2::STAGES, stages as u32);
    out[off2::REGION_TOLERANCE..off2::REGION_TOLERANCE + 8].copy_from_slice(&c.tol.to_le_bytes());
    out[off2::SCHEDULING_TOLERANCE..off2::SCHEDULING_TOLERANCE + 8]
        .copy_from_slice(&c.sched_tol.to_le_bytes());
    out[off2::SPEC_HASH..off2::SPEC_HASH + 32].copy_from_slice(&c.hash);
    put32(&mut out, off2::SECTION_COUNT, count as u32);
    fix_checksum(&mut out);
    out
}

/// Byte range of directory entry `i` of an encoded table.
pub fn section_range(b: &[u8], i: usize) -> std::ops::Range<usize> {
    let d = off2::DIRECTORY + 16 * i;
    let o = u64::from_le_bytes(b[d..d + 8].try_into().unwrap()) as usize;
    let l = u64::from_le_bytes(b[d + 8..d + 16].try_into().unwrap()) as usize;
    o..o + l
}

fn unit(n: usize, k: usize) -> Vec<f64> {
    let mut v = vec![0.0; n];
    v[k] = 1.0;
    v
}

/// The partition of `sample_controller` for one piece: the five regions rotated by `shift`
/// (so that the first-region rule differs between pieces), laws depending on the piece.
fn sample_piece(
    vertices: Vec<Vec<f64>>,
    degree: usize,
    nz: usize,
    nu: usize,
    seed: usize,
    with_tree: bool,
) -> Piece {
    let n = vertices.len();
    let mons = monomials(n, degree);
    let base = sample_controller(true);
    let nreg = base.regions.len();
    let shift = seed % nreg;
    // New index of old region i.
    let new_index = |i: usize| (i + nreg - shift) % nreg;
    let mut regions = vec![base.regions[0].clone(); nreg];
    for (i, r) in base.regions.iter().enumerate() {
        regions[new_index(i)] = r.clone();
    }
    let mut laws = Vec::new();
    for l in 0..3 {
        let mut fl = Vec::new();
        let mut gl = Vec::new();
        for mi in 0..mons.len() {
            for i in 0..nu {
                for j in 0..nz {
                    fl.push(((seed * 11 + l * 7 + mi * 3 + i * 2 + j) as f64 * 0.37).sin());
                }
                gl.push(((seed * 13 + l * 5 + mi + i) as f64 * 0.61).cos() * 0.1);
            }
        }
        laws.push((fl, gl));
    }
    fn remap(n: &Node, f: &dyn Fn(usize) -> usize) -> Node {
        match n {
            Node::Leaf(list) => {
                let mut l: Vec<u32> = list.iter().map(|&r| f(r as usize) as u32).collect();
                l.sort();
                Node::Leaf(l)
            }
            Node::Split { a, b, left, right } => Node::Split {
                a: a.clone(),
                b: *b,
                left: Box::new(remap(left, f)),
                right: Box::new(remap(right, f)),
            },
        }
    }
    let tree = with_tree.then(|| remap(base.tree.as_ref().unwrap(), &new_index));
    Piece {
        vertices,
        monomials: mons,
        laws,
        regions,
        tree,
    }
}

/// nz = 2, nu = 2, nθ = 3 (vertices of `sample_controller`), degree `degree`, five pieces with
/// c = (1/3, 1/3, 1/3) and q = (0.6, 0.1, 0.3) (inside the triangle e2 e0 c):
///   0: triangle e0 e1 c;  1: triangle e1 e2 c (shares the edge e1–c with piece 0);
///   2: edge e2 e0;  3: the single vertex q;  4: edge e1 e2 (a face of piece 1: never used).
/// The rest of the triangle e2 e0 c is off the scheduling set.
pub fn sample_v2(degree: usize, with_tree: bool) -> Ctl2 {
    let base = sample_controller(false);
    let (nz, nu, nt) = (2, 2, 3);
    let c = vec![1.0 / 3.0; 3];
    let q = vec![0.6, 0.1, 0.3];
    let sets = vec![
        vec![unit(nt, 0), unit(nt, 1), c.clone()],
        vec![unit(nt, 1), unit(nt, 2), c.clone()],
        vec![unit(nt, 2), unit(nt, 0)],
        vec![q],
        vec![unit(nt, 1), unit(nt, 2)],
    ];
    let pieces = sets
        .into_iter()
        .enumerate()
        .map(|(i, v)| sample_piece(v, degree, nz, nu, i, with_tree))
        .collect();
    Ctl2 {
        nz,
        nu,
        ntheta: nt,
        degree,
        a: base.a,
        f: base.f,
        pieces,
        tol: 1e-9,
        sched_tol: 1e-9,
        hash: [9u8; 32],
        approximation: Some((0..5).map(|i| [1e-3, 1e-2, 1e-4 * i as f64, 0.0]).collect()),
        signature: Some((1, [0xAB; 32], [0xCD; 64])),
        stage_bounds: None,
    }
}

/// nθ = 4: piece 0 the edge e0–e3 of the 3-simplex, piece 1 the whole 3-simplex.
pub fn sample_v2_tetra(degree: usize) -> Ctl2 {
    let (nz, nu, nt) = (2, 2, 4);
    let base = sample_controller(false);
    let mut a = base.a.clone();
    a.push(vec![0.8, 0.2, 0.0, 0.9]);
    let mut f = base.f.clone();
    f.push(vec![0.02, 0.01]);
    let pieces = vec![
        sample_piece(vec![unit(nt, 0), unit(nt, 3)], degree, nz, nu, 1, true),
        sample_piece(
            (0..nt).map(|k| unit(nt, k)).collect(),
            degree,
            nz,
            nu,
            2,
            false,
        ),
    ];
    Ctl2 {
        nz,
        nu,
        ntheta: nt,
        degree,
        a,
        f,
        pieces,
        tol: 1e-9,
        sched_tol: 1e-9,
        hash: [3u8; 32],
        approximation: None,
        signature: None,
        stage_bounds: None,
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Ref2 {
    Ok {
        piece: usize,
        region: usize,
        u: Vec<f64>,
    },
    OffSet,
    Outside,
}

/// Reference version-2 law, with the runtime's order of floating-point operations.
pub fn reference2(c: &Ctl2, z: &[f64], theta_in: &[f64]) -> Ref2 {
    let theta = reference_theta(theta_in);
    let nt = c.ntheta;
    let mut found = None;
    for (pi, p) in c.pieces.iter().enumerate() {
        let l = left_inverse(&p.vertices);
        let lam: Vec<f64> = l
            .iter()
            .map(|row| {
                let mut s = 0.0;
                for i in 0..nt {
                    s += row[i] * theta[i];
                }
                s
            })
            .collect();
        let min = lam.iter().fold(f64::INFINITY, |a, &b| a.min(b));
        let mut back = vec![0.0; nt];
        for (k, v) in p.vertices.iter().enumerate() {
            for i in 0..nt {
                back[i] += lam[k] * v[i];
            }
        }
        let res = (0..nt).fold(0.0f64, |a, i| a.max((back[i] - theta[i]).abs()));
        if min >= -c.sched_tol && res <= c.sched_tol {
            let cl: Vec<f64> = lam.iter().map(|x| x.max(0.0)).collect();
            let s = cl.iter().fold(0.0, |a, b| a + b);
            found = Some((pi, cl.iter().map(|x| x / s).collect::<Vec<f64>>()));
            break;
        }
    }
    let Some((pi, lam)) = found else {
        return Ref2::OffSet;
    };
    let nz = c.nz;
    let mut zhat = vec![0.0; nz];
    for j in 0..nt {
        for i in 0..nz {
            let mut s = 0.0;
            for k in 0..nz {
                s += c.a[j][i * nz + k] * z[k];
            }
            zhat[i] += theta[j] * (s + c.f[j][i]);
        }
    }
    let p = &c.pieces[pi];
    let Some(r) = p.regions.iter().position(|r| {
        (0..r.k.len()).all(|i| {
            let mut s = 0.0;
            for j in 0..nz {
                s += r.h[i * nz + j] * zhat[j];
            }
            s - r.k[i] <= c.tol
        })
    }) else {
        return Ref2::Outside;
    };
    let (f, g) = &p.laws[p.regions[r].law];
    let mut u = vec![0.0; c.nu];
    for (mi, alpha) in p.monomials.iter().enumerate() {
        let mut w = 1.0;
        for (&e, &t) in alpha.iter().zip(&lam) {
            for _ in 0..e {
                w *= t;
            }
        }
        for i in 0..c.nu {
            let mut s = 0.0;
            for j in 0..nz {
                s += f[(mi * c.nu + i) * nz + j] * zhat[j];
            }
            u[i] += w * (s + g[mi * c.nu + i]);
        }
    }
    Ref2::Ok {
        piece: pi,
        region: r,
        u,
    }
}
