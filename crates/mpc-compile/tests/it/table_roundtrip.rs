//! Writer → runtime parser → evaluation, on random controllers and random partitions.

use crate::common::monomials;

use mpc_compile::table::{
    read_back, tree::read_tree, validate, write_table, write_table_file, write_table_with,
    AffineLaw, ExplicitController, Region, TableWriteError, TreeOptions, WriteOptions,
};
use mpc_runtime::{EvalError, Table};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn unit_row(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    loop {
        let v: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let s = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if s > 0.1 {
            return v.iter().map(|x| x / s).collect();
        }
    }
}

fn box_rows(lo: &[f64], hi: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = lo.len();
    let (mut h, mut k) = (Vec::new(), Vec::new());
    for i in 0..n {
        for (sign, bound) in [(1.0, hi[i]), (-1.0, -lo[i])] {
            let mut row = vec![0.0; n];
            row[i] = sign;
            h.extend(row);
            k.push(bound);
        }
    }
    (h, k)
}

fn random_laws(rng: &mut ChaCha8Rng, n: usize, m: usize, nu: usize, nz: usize) -> Vec<AffineLaw> {
    (0..n)
        .map(|_| AffineLaw {
            f: (0..m * nu * nz)
                .map(|_| rng.random_range(-2.0..2.0))
                .collect(),
            g: (0..m * nu).map(|_| rng.random_range(-1.0..1.0)).collect(),
        })
        .collect()
}

/// Polytopes as `(H row-major, k)`.
type Cells = Vec<(Vec<f64>, Vec<f64>)>;

/// Dimensions `(nz, nu, ntheta, degree)`.
type Shape = (usize, usize, usize, usize);

/// A controller with the given regions and random dynamics and laws.
fn controller_with(
    rng: &mut ChaCha8Rng,
    (nz, nu, ntheta, degree): Shape,
    regions: Cells,
    nlaws: usize,
    values: bool,
) -> ExplicitController {
    let mons = monomials(ntheta, degree);
    let m = mons.len();
    let regions = regions
        .into_iter()
        .map(|(h, k)| Region {
            h,
            k,
            law: rng.random_range(0..nlaws),
            value: values.then(|| {
                (
                    (0..nz).map(|_| rng.random_range(-1.0..1.0)).collect(),
                    rng.random_range(0.0..5.0),
                )
            }),
        })
        .collect();
    ExplicitController {
        nz,
        nu,
        ntheta,
        degree,
        monomials: mons,
        a_vertices: (0..ntheta)
            .map(|_| (0..nz * nz).map(|_| rng.random_range(-0.6..0.6)).collect())
            .collect(),
        f_vertices: (0..ntheta)
            .map(|_| (0..nz).map(|_| rng.random_range(-0.1..0.1)).collect())
            .collect(),
        laws: random_laws(rng, nlaws, m, nu, nz),
        regions,
        region_tolerance: 1e-9,
        spec_hash: std::array::from_fn(|i| (i * 11 + 3) as u8),
    }
}

/// Voronoi cells of random seeds clipped to the box [-1, 1]^nz; neighbours share facets.
fn voronoi(rng: &mut ChaCha8Rng, nz: usize, n: usize) -> Cells {
    let seeds: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..nz).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let sq = |p: &[f64]| p.iter().map(|x| x * x).sum::<f64>();
    (0..n)
        .map(|i| {
            let (mut h, mut k) = box_rows(&vec![-1.0; nz], &vec![1.0; nz]);
            for j in (0..n).filter(|&j| j != i) {
                let d: Vec<f64> = (0..nz).map(|t| seeds[j][t] - seeds[i][t]).collect();
                let s = sq(&d).sqrt();
                h.extend(d.iter().map(|x| x / s));
                k.push((sq(&seeds[j]) - sq(&seeds[i])) / (2.0 * s));
            }
            (h, k)
        })
        .collect()
}

/// Voronoi cells whose facet offsets are moved by up to ±1.5e-9 (about the 1e-9 tolerance):
/// neighbours then overlap or leave gaps of the tolerance's size, as real mpLP output does.
fn jittered(rng: &mut ChaCha8Rng, nz: usize, n: usize) -> Cells {
    voronoi(rng, nz, n)
        .into_iter()
        .map(|(h, k)| {
            (
                h,
                k.iter()
                    .map(|x| x + rng.random_range(-1.5e-9..1.5e-9))
                    .collect(),
            )
        })
        .collect()
}

/// Random bounded polytopes that overlap and leave gaps.
fn overlapping(rng: &mut ChaCha8Rng, nz: usize, n: usize) -> Cells {
    (0..n)
        .map(|_| {
            let c: Vec<f64> = (0..nz).map(|_| rng.random_range(-1.0..1.0)).collect();
            let lo: Vec<f64> = c.iter().map(|x| x - 0.6).collect();
            let hi: Vec<f64> = c.iter().map(|x| x + 0.6).collect();
            let (mut h, mut k) = box_rows(&lo, &hi);
            for _ in 0..rng.random_range(1..5) {
                let a = unit_row(rng, nz);
                let off: f64 = a.iter().zip(&c).map(|(x, y)| x * y).sum();
                h.extend(&a);
                k.push(off + rng.random_range(0.05..0.5));
            }
            (h, k)
        })
        .collect()
}

/// Direct formula: ẑ = Σ θ_j (A_j z + f_j); first region with H ẑ − k <= tol; u.
fn direct(c: &ExplicitController, z: &[f64], theta: &[f64]) -> Option<(usize, Vec<f64>)> {
    let nz = c.nz;
    let zhat: Vec<f64> = (0..nz)
        .map(|i| {
            (0..c.ntheta)
                .map(|j| {
                    theta[j]
                        * (c.f_vertices[j][i]
                            + (0..nz)
                                .map(|k| c.a_vertices[j][i * nz + k] * z[k])
                                .sum::<f64>())
                })
                .sum()
        })
        .collect();
    let r = c.regions.iter().position(|r| {
        r.k.iter().enumerate().all(|(i, k)| {
            (0..nz).map(|j| r.h[i * nz + j] * zhat[j]).sum::<f64>() - k <= c.region_tolerance
        })
    })?;
    let law = &c.laws[c.regions[r].law];
    let mut u = vec![0.0; c.nu];
    for (m, alpha) in c.monomials.iter().enumerate() {
        let w: f64 = alpha
            .iter()
            .zip(theta)
            .map(|(&e, &t)| t.powi(e as i32))
            .product();
        for (i, ui) in u.iter_mut().enumerate() {
            let row = &law.f[(m * c.nu + i) * nz..(m * c.nu + i + 1) * nz];
            *ui +=
                w * (law.g[m * c.nu + i] + row.iter().zip(&zhat).map(|(a, b)| a * b).sum::<f64>());
        }
    }
    Some((r, u))
}

fn random_theta(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let w: Vec<f64> = (0..n).map(|_| rng.random_range(0.001..1.0)).collect();
    let s: f64 = w.iter().sum();
    w.iter().map(|x| x / s).collect()
}

fn no_tree() -> WriteOptions {
    WriteOptions { tree: None }
}

#[test]
fn random_controllers_round_trip_and_evaluate_like_the_formula() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for case in 0..40 {
        let nz = rng.random_range(1..5);
        let nu = rng.random_range(1..4);
        let ntheta = rng.random_range(1..5);
        let degree = rng.random_range(0..4);
        let nregions = rng.random_range(1..12);
        let regions = overlapping(&mut rng, nz, nregions);
        let nlaws = rng.random_range(1..5);
        let shape = (nz, nu, ntheta, degree);
        let c = controller_with(&mut rng, shape, regions, nlaws, case % 2 == 0);
        let opts = if case % 4 < 2 {
            no_tree()
        } else {
            WriteOptions::default()
        };
        let bytes = write_table_with(&c, &opts).unwrap();
        assert_eq!(read_back(&bytes).unwrap(), c, "case {case}");
        let again = write_table_with(&c, &opts).unwrap();
        assert_eq!(bytes, again, "deterministic bytes");
        let t = Table::parse(&bytes).unwrap();
        assert_eq!(t.spec_hash(), c.spec_hash);
        assert_eq!(t.tree_stats().is_some(), opts.tree.is_some());
        let (mut inside, mut outside) = (0, 0);
        for _ in 0..300 {
            let z: Vec<f64> = (0..nz).map(|_| rng.random_range(-2.0..2.0)).collect();
            let theta = random_theta(&mut rng, ntheta);
            let mut u = vec![0.0; nu];
            match (t.evaluate(&z, &theta, &mut u), direct(&c, &z, &theta)) {
                (Ok(e), Some((r, u_ref))) => {
                    inside += 1;
                    assert_eq!(e.region, r);
                    assert_eq!(e.law, c.regions[r].law);
                    for (a, b) in u.iter().zip(&u_ref) {
                        assert!((a - b).abs() <= 1e-10 * (1.0 + b.abs()), "{a} vs {b}");
                    }
                }
                (Err(EvalError::Outside { .. }), None) => outside += 1,
                (got, want) => panic!("case {case}: runtime {got:?}, formula {want:?}"),
            }
        }
        assert!(inside + outside == 300);
    }
}

#[test]
fn validation_rejects_inconsistent_controllers() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let cells = voronoi(&mut rng, 2, 3);
    let base = controller_with(&mut rng, (2, 1, 2, 1), cells, 2, true);
    validate(&base).unwrap();
    let reject = |f: &dyn Fn(&mut ExplicitController)| {
        let mut c = base.clone();
        f(&mut c);
        write_table(&c).unwrap_err()
    };
    assert!(matches!(
        reject(&|c| c.nz = 0),
        TableWriteError::Dimension(_)
    ));
    assert!(matches!(
        reject(&|c| c.nz = 40),
        TableWriteError::Dimension(_)
    ));
    assert!(matches!(
        reject(&|c| c.a_vertices.pop().map(|_| ()).unwrap()),
        TableWriteError::Dimension(_)
    ));
    assert!(matches!(
        reject(&|c| c.f_vertices[0].push(0.0)),
        TableWriteError::Dimension(_)
    ));
    assert!(matches!(
        reject(&|c| c.laws[1].g.pop().map(|_| ()).unwrap()),
        TableWriteError::Dimension(_)
    ));
    assert!(matches!(
        reject(&|c| c.regions[0].h.pop().map(|_| ()).unwrap()),
        TableWriteError::Dimension(_)
    ));
    assert!(matches!(
        reject(&|c| c.regions[2].law = 2),
        TableWriteError::LawIndex {
            region: 2,
            law: 2,
            laws: 2
        }
    ));
    assert!(matches!(
        reject(&|c| c.regions[1].value = None),
        TableWriteError::MixedValues
    ));
    assert!(matches!(
        reject(&|c| c.regions[1].k[0] = f64::NAN),
        TableWriteError::NonFinite { index: 0, .. }
    ));
    assert!(matches!(
        reject(&|c| c.a_vertices[1][3] = f64::INFINITY),
        TableWriteError::NonFinite { index: 3, .. }
    ));
    assert!(matches!(
        reject(&|c| c.monomials[1] = vec![2, 0]),
        TableWriteError::Monomials(_)
    ));
    assert!(matches!(
        reject(&|c| c.monomials[1] = vec![1, 1]),
        TableWriteError::Monomials(_)
    ));
    assert!(matches!(
        reject(&|c| c.monomials.pop().map(|_| ()).unwrap()),
        TableWriteError::Monomials(_)
    ));
    assert!(matches!(
        reject(&|c| c.regions.clear()),
        TableWriteError::Dimension(_)
    ));
    assert!(matches!(
        reject(&|c| c.laws.clear()),
        TableWriteError::Dimension(_)
    ));
    assert!(matches!(
        reject(&|c| c.region_tolerance = -1.0),
        TableWriteError::Dimension(_)
    ));
    // A controller without values is fine.
    let mut plain = base.clone();
    plain.regions.iter_mut().for_each(|r| r.value = None);
    let t = write_table(&plain).unwrap();
    assert!(!Table::parse(&t).unwrap().has_values());
}

#[test]
fn file_write_is_atomic_and_leaves_no_temporaries() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cells = voronoi(&mut rng, 2, 5);
    let c = controller_with(&mut rng, (2, 2, 3, 1), cells, 3, false);
    let dir = std::env::temp_dir().join(format!("mpc-table-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ctl.mpct");
    std::fs::write(&path, b"old contents").unwrap();
    write_table_file(&c, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(bytes, write_table(&c).unwrap());
    assert_eq!(read_back(&bytes).unwrap(), c);
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("ctl.mpct")]);
    // Invalid controller: the old file stays untouched.
    let mut bad = c.clone();
    bad.regions[0].law = 99;
    assert!(write_table_file(&bad, &path).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    // Missing directory: an I/O error, nothing created.
    let missing = dir.join("no/such/dir/ctl.mpct");
    assert!(matches!(
        write_table_file(&c, &missing),
        Err(TableWriteError::Io { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Points uniformly in the box, on and within 2e-9 of region facets (around the 1e-9
/// tolerance), and on and near the tree's split planes.
fn test_points(
    rng: &mut ChaCha8Rng,
    c: &ExplicitController,
    planes: &[(Vec<f64>, f64)],
    n: usize,
) -> Vec<Vec<f64>> {
    let nz = c.nz;
    let project = |x: &mut Vec<f64>, a: &[f64], b: f64, s: f64| {
        let d: f64 = a.iter().zip(x.iter()).map(|(p, q)| p * q).sum::<f64>() - b;
        for (xi, ai) in x.iter_mut().zip(a) {
            *xi += (s - d) * ai;
        }
    };
    (0..n)
        .map(|i| {
            let mut x: Vec<f64> = (0..nz).map(|_| rng.random_range(-1.3..1.3)).collect();
            let s = match rng.random_range(0..4) {
                0 => 0.0,
                1 => rng.random_range(-2e-9..2e-9),
                2 => [-1e-9, 1e-9, -1.0000001e-9, 0.9999999e-9][rng.random_range(0..4)],
                _ => rng.random_range(-1e-6..1e-6),
            };
            match i % 3 {
                0 => {}
                1 => {
                    let r = &c.regions[rng.random_range(0..c.regions.len())];
                    let row = rng.random_range(0..r.k.len());
                    project(&mut x, &r.h[row * nz..(row + 1) * nz], r.k[row], s);
                }
                _ if !planes.is_empty() => {
                    let (a, b) = &planes[rng.random_range(0..planes.len())];
                    project(&mut x, a, *b, s);
                }
                _ => {}
            }
            x
        })
        .collect()
}

#[test]
fn tree_agrees_with_sequential_search_on_random_partitions() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let cases: Vec<(&str, usize, Cells)> = vec![
        ("voronoi 2d", 2, voronoi(&mut rng, 2, 40)),
        ("voronoi 3d", 3, voronoi(&mut rng, 3, 25)),
        ("jittered voronoi 2d", 2, jittered(&mut rng, 2, 30)),
        ("overlapping 2d", 2, overlapping(&mut rng, 2, 30)),
        ("overlapping 3d", 3, overlapping(&mut rng, 3, 20)),
    ];
    let per_case = 100_000 / cases.len();
    let mut total = 0;
    for (name, nz, regions) in cases {
        let nregions = regions.len();
        let c = controller_with(&mut rng, (nz, 1, 2, 1), regions, 4, false);
        let bytes = write_table_with(
            &c,
            &WriteOptions {
                tree: Some(TreeOptions::default()),
            },
        )
        .unwrap();
        let t = Table::parse(&bytes).unwrap();
        let tree = read_tree(&bytes).unwrap().unwrap();
        let s = tree.summary(nz, nregions);
        let st = t.tree_stats().unwrap();
        assert_eq!(
            (st.nodes, st.depth, st.leaf_entries),
            (s.nodes, s.depth, s.leaf_entries)
        );
        println!(
            "{name}: {nregions} regions, {} nodes, depth {}, {} leaf entries (max leaf {}), \
             {:.1} tree bytes/region",
            s.nodes, s.depth, s.leaf_entries, s.max_leaf, s.bytes_per_region
        );
        // The tree must actually prune: its leaves are far smaller than the region list.
        assert!(s.max_leaf < nregions, "{name}: max leaf {}", s.max_leaf);
        assert!(s.depth >= 3, "{name}: depth {}", s.depth);
        let points = test_points(&mut rng, &c, &tree.planes, per_case);
        let (mut found, mut outside) = (0, 0);
        let part = t.partition(0).unwrap();
        for x in &points {
            // The same region; outside, the least violation over the tree leaf's candidates.
            let a = t.locate(x);
            assert_eq!(
                a,
                crate::common::expected_tree_locate(&part, x),
                "{name} at {x:?}"
            );
            match a {
                Ok(_) => found += 1,
                Err(_) => outside += 1,
            }
        }
        total += points.len();
        assert!(found > 1000, "{name}: {found} located");
        if name.starts_with("voronoi") {
            // Points in the box [-1, 1]^nz are all covered; only those outside it are not.
            assert!(outside > 0);
        }
    }
    assert_eq!(total, 100_000);
}

/// The small table checked in for the runtime's firmware example and golden tests. The writer
/// must keep producing exactly these bytes (format stability); regenerate deliberately with
/// `MPC_UPDATE_GOLDEN=1 cargo test -p mpc-compile --test it table_roundtrip::golden`.
#[test]
fn golden_firmware_table_is_reproduced() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let cells = voronoi(&mut rng, 2, 8);
    let c = controller_with(&mut rng, (2, 1, 2, 1), cells, 3, true);
    let bytes = write_table(&c).unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../mpc-runtime/examples/firmware/src/table.bin");
    if std::env::var_os("MPC_UPDATE_GOLDEN").is_some() {
        mpc_compile::table::write_bytes_atomically(&bytes, &path).unwrap();
    }
    let stored = std::fs::read(&path).expect("checked-in firmware table");
    assert!(
        stored == bytes,
        "{} differs from the writer's output; if the format changed on purpose, regenerate it \
         with MPC_UPDATE_GOLDEN=1",
        path.display()
    );
    assert_eq!(read_back(&stored).unwrap(), c);
    let t = Table::parse(&stored).unwrap();
    assert!(t.tree_stats().is_some());
    // The values the firmware example and the runtime's golden test check against.
    let z = [0.25, -0.5];
    let theta = [0.3, 0.7];
    let mut u = [0.0];
    let e = t.evaluate(&z, &theta, &mut u).unwrap();
    let (r, u_ref) = direct(&c, &z, &theta).unwrap();
    assert_eq!(e.region, r);
    assert!((u[0] - u_ref[0]).abs() < 1e-12);
    println!("golden: region {r}, u = {:?}, {} bytes", u, stored.len());
}

// ---------------------------------------------------------------------------------------
// Scheduling pieces (format version 3, which every scheduled controller is written in).

use crate::common::pieces;

use mpc_compile::table::{
    left_inverse, left_inverse_error, read_back_scheduled, read_left_inverses,
    read_scheduled_trees, read_tail, signed_message, tree::build_tree, write_scheduled_table_file,
    write_scheduled_table_tail, write_scheduled_table_with, ApproximationRecord,
    ScheduledController, StageBoundsRecord, TableSigner, TailSections,
};

/// The per-piece formula, independent of the encoder: ẑ with the global vertices, then the
/// first region of piece `p` containing ẑ, then u = Σ λ^α (F ẑ + g).
fn piece_direct(
    s: &ScheduledController,
    p: usize,
    z: &[f64],
    theta: &[f64],
    lambda: &[f64],
) -> Option<(usize, Vec<f64>)> {
    let global = ExplicitController {
        ntheta: s.ntheta,
        a_vertices: s.a_vertices.clone(),
        f_vertices: s.f_vertices.clone(),
        ..s.pieces[p].controller.clone()
    };
    // ẑ of the global data at θ; the piece's own vertex systems at λ give the same ẑ.
    let zhat = |c: &ExplicitController, w: &[f64]| -> Vec<f64> {
        (0..c.nz)
            .map(|i| {
                (0..c.ntheta)
                    .map(|j| {
                        w[j] * (c.f_vertices[j][i]
                            + (0..c.nz)
                                .map(|k| c.a_vertices[j][i * c.nz + k] * z[k])
                                .sum::<f64>())
                    })
                    .sum()
            })
            .collect()
    };
    let zg = zhat(&global, theta);
    let zp = zhat(&s.pieces[p].controller, lambda);
    for (a, b) in zg.iter().zip(&zp) {
        assert!(
            (a - b).abs() <= 1e-12 * (1.0 + a.abs()),
            "ẑ {zg:?} vs {zp:?}"
        );
    }
    // The piece's controller in λ, evaluated at the global ẑ: identity dynamics on λ would
    // need ẑ as z, so evaluate region and law directly.
    let c = &s.pieces[p].controller;
    let r = c.regions.iter().position(|r| {
        r.k.iter().enumerate().all(|(i, k)| {
            (0..c.nz).map(|j| r.h[i * c.nz + j] * zg[j]).sum::<f64>() - k <= c.region_tolerance
        })
    })?;
    let law = &c.laws[c.regions[r].law];
    let mut u = vec![0.0; c.nu];
    for (m, alpha) in c.monomials.iter().enumerate() {
        let w: f64 = alpha
            .iter()
            .zip(lambda)
            .map(|(&e, &t)| t.powi(e as i32))
            .product();
        for (i, ui) in u.iter_mut().enumerate() {
            let row = &law.f[(m * c.nu + i) * c.nz..(m * c.nu + i + 1) * c.nz];
            *ui += w * (law.g[m * c.nu + i] + row.iter().zip(&zg).map(|(a, b)| a * b).sum::<f64>());
        }
    }
    Some((r, u))
}

#[test]
fn scheduled_tables_round_trip_exactly_and_deterministically() {
    for values in [true, false] {
        let c = pieces::four_pieces(11, values);
        let bytes = write_scheduled_table_with(&c, &WriteOptions::default()).unwrap();
        assert_eq!(
            bytes,
            write_scheduled_table_with(&c, &WriteOptions::default()).unwrap()
        );
        let t = Table::parse(&bytes).unwrap();
        assert_eq!(t.format_version(), 3);
        assert_eq!(t.precision(), mpc_runtime::Precision::F64);
        assert_eq!(t.piece_count(), 4);
        assert_eq!(t.has_values(), values);
        assert_eq!(read_back_scheduled(&bytes).unwrap(), c);
        // One tree per piece, the one build_tree makes on the piece's controller.
        let trees = read_scheduled_trees(&bytes).unwrap();
        assert_eq!(trees.len(), 4);
        for (piece, tree) in c.pieces.iter().zip(&trees) {
            let built = build_tree(&piece.controller, &TreeOptions::default()).unwrap();
            assert_eq!(tree.as_ref(), Some(&built));
        }
        // Stored left inverses: exact transposes for the faces, a pseudo-inverse else.
        let ls = read_left_inverses(&bytes).unwrap();
        for (p, (piece, l)) in c.pieces.iter().zip(&ls).enumerate() {
            let part = t.partition(p).unwrap();
            assert_eq!(part.vertex_count(), piece.vertices.len());
            assert_eq!(part.region_count(), piece.controller.regions.len());
            if p < 3 {
                assert_eq!(l, &piece.vertices);
            }
            assert!(left_inverse_error(l, &piece.vertices) <= 1e-15);
            assert_eq!(l, &left_inverse(&piece.vertices).unwrap());
        }
        // Without trees: the same controller, empty tree sections.
        let flat = write_scheduled_table_with(&c, &no_tree()).unwrap();
        assert!(flat.len() < bytes.len());
        assert_eq!(read_back_scheduled(&flat).unwrap(), c);
        assert!(read_scheduled_trees(&flat)
            .unwrap()
            .iter()
            .all(Option::is_none));
    }
    // The brief's two-edge example, nz = 3, nu = 2, degree 2.
    let c = pieces::two_edges(3, 3, 2, 2);
    let bytes = write_scheduled_table_with(&c, &WriteOptions::default()).unwrap();
    assert_eq!(read_back_scheduled(&bytes).unwrap(), c);
}

#[test]
fn scheduled_runtime_matches_the_piece_formula() {
    let c = pieces::four_pieces(21, true);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for opts in [WriteOptions::default(), no_tree()] {
        let bytes = write_scheduled_table_with(&c, &opts).unwrap();
        let t = Table::parse(&bytes).unwrap();
        let (mut inside, mut outside) = (0, 0);
        for i in 0..4000 {
            let p = i % c.pieces.len();
            let piece = &c.pieces[p];
            let lambda = pieces::simplex_point(&mut rng, piece.vertices.len());
            let theta = pieces::theta_of(&piece.vertices, &lambda);
            let z: Vec<f64> = (0..c.nz).map(|_| rng.random_range(-4.0..4.0)).collect();
            let loc = t.locate_piece(&theta).unwrap();
            assert_eq!(loc.piece, p, "θ {theta:?}");
            for (a, b) in loc.lambda.iter().zip(&lambda) {
                assert!((a - b).abs() <= 1e-14, "λ {:?} vs {lambda:?}", loc.lambda);
            }
            let mut u = vec![0.0; c.nu];
            let got = t.evaluate(&z, &theta, &mut u);
            match piece_direct(&c, p, &z, &theta, &lambda) {
                Some((r, want)) => {
                    inside += 1;
                    let e = got.unwrap();
                    assert_eq!((e.piece, e.region), (p, r));
                    assert_eq!(e.law, piece.controller.regions[r].law);
                    for (a, b) in u.iter().zip(&want) {
                        assert!(
                            (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                            "{u:?} vs {want:?}"
                        );
                    }
                }
                None => {
                    outside += 1;
                    assert!(matches!(got, Err(EvalError::Outside { .. })), "{got:?}");
                }
            }
        }
        assert!(
            inside > 1000 && outside > 100,
            "{inside} inside, {outside} outside"
        );
    }
}

#[test]
fn shared_faces_go_to_the_first_piece_and_off_set_theta_is_an_error() {
    let c = pieces::four_pieces(31, false);
    let bytes = write_scheduled_table_with(&c, &WriteOptions::default()).unwrap();
    let t = Table::parse(&bytes).unwrap();
    // e1 is a vertex of pieces 0 and 1: piece 0 wins, λ = (0, 1).
    let loc = t.locate_piece(&[0.0, 1.0, 0.0, 0.0]).unwrap();
    assert_eq!((loc.piece, &loc.lambda[..2]), (0, &[0.0, 1.0][..]));
    // Within the scheduling tolerance of e1 but off both edges.
    let loc = t.locate_piece(&[0.0, 1.0 - 5e-7, 0.0, 5e-7]).unwrap();
    assert_eq!(loc.piece, 0);
    // e3 is its own piece (a switching mode), λ = (1).
    assert_eq!(t.locate_piece(&[0.0, 0.0, 0.0, 1.0]).unwrap().piece, 2);
    // Points of Θ outside S: u is left unchanged.
    for theta in [
        [0.25, 0.0, 0.0, 0.75],
        [0.5, 0.0, 0.0, 0.5],
        [0.25, 0.25, 0.5, 0.0],
    ] {
        let mut u = [7.0];
        let r = t.evaluate(&[0.1, 0.1], &theta, &mut u);
        assert!(
            matches!(r, Err(EvalError::ThetaOffSchedulingSet { distance }) if distance > 1e-3),
            "{theta:?}: {r:?}"
        );
        assert_eq!(u, [7.0]);
    }
}

#[test]
fn the_whole_simplex_is_written_in_version_3_and_write_table_in_version_1() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let cells = voronoi(&mut rng, 2, 6);
    let c = controller_with(&mut rng, (2, 1, 3, 2), cells, 4, true);
    let s = ScheduledController::whole_simplex(c.clone());
    // The scheduled writer: format version 3, one piece with V = L = I, f64 numbers.
    let bytes = write_scheduled_table_with(&s, &WriteOptions::default()).unwrap();
    let t = Table::parse(&bytes).unwrap();
    assert_eq!(t.format_version(), 3);
    assert_eq!(t.precision(), mpc_runtime::Precision::F64);
    assert_eq!(t.piece_count(), 1);
    assert_eq!(read_back_scheduled(&bytes).unwrap(), s);
    assert_eq!(
        read_left_inverses(&bytes).unwrap(),
        vec![s.pieces[0].vertices.clone()]
    );
    assert!(read_tail(&bytes).unwrap() == Default::default());
    // The controller's own writer: format version 1, the same controller and tree.
    let v1 = write_table(&c).unwrap();
    let t1 = Table::parse(&v1).unwrap();
    assert_eq!(t1.format_version(), 1);
    assert_ne!(v1, bytes);
    assert_eq!(read_back(&v1).unwrap(), c);
    assert_eq!(read_back_scheduled(&v1).unwrap(), s);
    assert_eq!(
        read_scheduled_trees(&bytes).unwrap(),
        vec![read_tree(&v1).unwrap()]
    );
    // Both evaluate the same: region, law and `Outside` exactly, u to rounding (version 1
    // evaluates the law in θ, version 3 in λ = L θ renormalised).
    let (mut inside, mut outside) = (0, 0);
    for _ in 0..2000 {
        let z: Vec<f64> = (0..2).map(|_| rng.random_range(-4.0..4.0)).collect();
        let theta = pieces::simplex_point(&mut rng, 3);
        let (mut u1, mut u3) = ([0.0], [0.0]);
        let r1 = t1.evaluate(&z, &theta, &mut u1);
        let r3 = t.evaluate(&z, &theta, &mut u3);
        match (&r1, &r3) {
            (Ok(a), Ok(b)) => {
                inside += 1;
                assert_eq!((b.piece, b.region, b.law), (0, a.region, a.law));
                assert!(
                    (u1[0] - u3[0]).abs() <= 1e-12 * (1.0 + u1[0].abs()),
                    "z {z:?} θ {theta:?}: {u1:?} vs {u3:?}"
                );
            }
            _ => {
                outside += 1;
                assert_eq!(r1, r3, "z {z:?} θ {theta:?}");
            }
        }
        let (mut f1, mut f3) = ([0.0], [0.0]);
        let e1 = t1.evaluate_with_fallback(&z, &theta, &mut f1).unwrap();
        let e3 = t.evaluate_with_fallback(&z, &theta, &mut f3).unwrap();
        assert_eq!(
            (e1.region, e1.law, e1.fallback, e1.violation),
            (e3.region, e3.law, e3.fallback, e3.violation)
        );
        assert!((f1[0] - f3[0]).abs() <= 1e-12 * (1.0 + f1[0].abs()));
    }
    assert!(
        inside > 200 && outside > 50,
        "{inside} inside, {outside} outside"
    );
    // The same single piece with its vertices in another order is not the whole simplex.
    let mut perm = s.clone();
    perm.pieces[0].vertices.swap(0, 2);
    assert!(!perm.is_whole_simplex());
    // The piece's a/f belong to the original vertex order, not to the swapped one: refused.
    assert!(write_scheduled_table_with(&perm, &WriteOptions::default()).is_err());
}

/// A deterministic stand-in for a real signer: signature bytes from CRCs of the message.
struct TestSigner {
    seen: std::cell::RefCell<Vec<u8>>,
}

impl TableSigner for TestSigner {
    fn algorithm(&self) -> u32 {
        mpc_runtime::format::SIGNATURE_ED25519
    }
    fn key_id(&self) -> [u8; 32] {
        std::array::from_fn(|i| i as u8 + 1)
    }
    fn sign(&self, message: &[u8]) -> Result<[u8; 64], String> {
        *self.seen.borrow_mut() = message.to_vec();
        let crc = mpc_runtime::format::crc32(message).to_le_bytes();
        Ok(std::array::from_fn(|i| crc[i % 4] ^ i as u8))
    }
}

#[test]
fn tail_sections_are_written_and_read_back() {
    let c = pieces::four_pieces(41, true);
    let records: Vec<ApproximationRecord> = (0..4)
        .map(|p| ApproximationRecord {
            tolerance_abs: 1e-3 * (p + 1) as f64,
            tolerance_rel: 0.01,
            bound_abs: 5e-4 * p as f64,
            bound_rel: 0.004,
        })
        .collect();
    let signer = TestSigner {
        seen: Default::default(),
    };
    let tail = TailSections {
        approximation: Some(&records),
        signer: Some(&signer),
        ..TailSections::default()
    };
    let bytes = write_scheduled_table_tail(&c, &WriteOptions::default(), &tail).unwrap();
    let t = Table::parse(&bytes).unwrap();
    let back = read_tail(&bytes).unwrap();
    assert_eq!(back.approximation.as_deref(), Some(&records[..]));
    let sig = back.signature.unwrap();
    assert_eq!(sig.key_id, signer.key_id());
    // The signed message is everything from byte 12 up to the signature section, as the
    // runtime reports it, and it is what the signer saw.
    let msg = signed_message(&bytes).unwrap();
    assert_eq!(msg, &signer.seen.borrow()[..]);
    let view = t.signature().unwrap();
    assert_eq!(view.signed_bytes, msg);
    assert_eq!(view.signature, &sig.signature);
    assert_eq!(msg.len() + 12 + 104, bytes.len());
    for (p, r) in records.iter().enumerate() {
        let a = t.approximation(p).unwrap();
        assert_eq!(
            (a.tolerance_abs, a.bound_abs),
            (r.tolerance_abs, r.bound_abs)
        );
    }
    assert_eq!(read_back_scheduled(&bytes).unwrap(), c);
    // The plain table is the signed one without its two tail sections.
    let plain = write_scheduled_table_with(&c, &WriteOptions::default()).unwrap();
    assert!(read_tail(&plain).unwrap() == Default::default());
    // Format version 3: the certificate section holds 8 words per piece (the approximation
    // words, then the rounding words, zero in an f64 table).
    assert!(back.rounding.is_none());
    let certificate = 8 * mpc_runtime::format::CERTIFICATE_WORDS_V3;
    assert_eq!(plain.len() + 4 * certificate + 104, bytes.len());
    // The whole simplex with a tail section is written in version 3 as well.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let cells = voronoi(&mut rng, 2, 5);
    let whole = ScheduledController::whole_simplex(controller_with(
        &mut rng,
        (2, 1, 2, 1),
        cells,
        3,
        false,
    ));
    let one = [records[0]];
    let tail = TailSections {
        approximation: Some(&one),
        signer: None,
        ..TailSections::default()
    };
    let bytes = write_scheduled_table_tail(&whole, &WriteOptions::default(), &tail).unwrap();
    assert_eq!(Table::parse(&bytes).unwrap().format_version(), 3);
    assert_eq!(read_back_scheduled(&bytes).unwrap(), whole);
    assert!(signed_message(&bytes).is_none());
}

#[test]
fn stage_bounds_are_written_and_read_back_with_every_other_tail() {
    let c = pieces::four_pieces(43, true);
    // Stage 2's largest bound is piece 1's, stage 1's piece 3's.
    let stage_bounds = StageBoundsRecord {
        bounds: vec![
            vec![0.01, 0.2],
            vec![0.02, 0.7],
            vec![0.0, 0.0],
            vec![0.3, 0.1],
        ],
    };
    assert_eq!(stage_bounds.stages(), 2);
    assert_eq!(stage_bounds.total(), 0.3 + 0.7);
    let records: Vec<ApproximationRecord> = (0..4)
        .map(|p| ApproximationRecord {
            tolerance_abs: 1e-2,
            tolerance_rel: 1e-2,
            bound_abs: 1e-3 * p as f64,
            bound_rel: 1e-2,
        })
        .collect();
    let signer = TestSigner {
        seen: Default::default(),
    };
    let plain = write_scheduled_table_with(&c, &WriteOptions::default()).unwrap();
    for (approximation, signed) in [
        (None, false),
        (Some(&records[..]), false),
        (Some(&records[..]), true),
    ] {
        let tail = TailSections {
            approximation,
            signer: signed.then_some(&signer as &dyn TableSigner),
            stage_bounds: Some(&stage_bounds),
            ..TailSections::default()
        };
        let bytes = write_scheduled_table_tail(&c, &WriteOptions::default(), &tail).unwrap();
        let t = Table::parse(&bytes).unwrap();
        assert_eq!(t.stage_count(), 2);
        for (p, want) in stage_bounds.bounds.iter().enumerate() {
            let b = t.stage_bounds(p).unwrap();
            assert_eq!(&b.iter().collect::<Vec<f64>>(), want);
            assert_eq!(b.total(), stage_bounds.total());
        }
        let back = read_tail(&bytes).unwrap();
        assert_eq!(back.stage_bounds.as_ref(), Some(&stage_bounds));
        assert_eq!(back.approximation.as_deref(), approximation);
        assert_eq!(
            StageBoundsRecord::of_table(&t).as_ref(),
            Some(&stage_bounds)
        );
        assert_eq!(read_back_scheduled(&bytes).unwrap(), c);
        // The certificate words (when present), then 8 · (P · S + 1) bytes of stage bounds;
        // the signature covers them.
        let certificate = if approximation.is_some() {
            4 * 8 * mpc_runtime::format::CERTIFICATE_WORDS_V3
        } else {
            0
        };
        let signature = if signed { 104 } else { 0 };
        assert_eq!(
            plain.len() + certificate + 8 * (4 * 2 + 1) + signature,
            bytes.len()
        );
        if signed {
            let msg = signed_message(&bytes).unwrap();
            assert_eq!(msg.len() + 12 + 104, bytes.len());
        }
    }
    // Without them the table is the same as before they existed: no flag, a zero count.
    assert!(read_tail(&plain).unwrap().stage_bounds.is_none());
    assert_eq!(Table::parse(&plain).unwrap().stage_count(), 0);

    // The writer refuses stage bounds of another piece count, uneven stage counts, no stage,
    // too many, NaN and negative bounds.
    let refused = |b: StageBoundsRecord| {
        let tail = TailSections {
            stage_bounds: Some(&b),
            ..TailSections::default()
        };
        write_scheduled_table_tail(&c, &WriteOptions::default(), &tail)
            .unwrap_err()
            .to_string()
    };
    let with = |edit: &dyn Fn(&mut Vec<Vec<f64>>)| {
        let mut b = stage_bounds.clone();
        edit(&mut b.bounds);
        b
    };
    assert!(refused(with(&|b| {
        b.pop();
    }))
    .contains("3 pieces for 4"));
    assert!(refused(with(&|b| b[2].push(0.0))).contains("same number of stages"));
    assert!(refused(with(&|b| b.iter_mut().for_each(Vec::clear))).contains("1 ..= 64"));
    assert!(refused(with(&|b| b.iter_mut().for_each(|p| p.resize(65, 0.0)))).contains("1 ..= 64"));
    let e = refused(with(&|b| b[1][1] = f64::NAN));
    assert!(e.contains("piece 1, stage 2"), "{e}");
    let e = refused(with(&|b| b[3][0] = -1e-9));
    assert!(e.contains("piece 3, stage 1"), "{e}");
}

#[test]
fn scheduled_writer_rejects_inconsistent_input() {
    let c = pieces::four_pieces(51, true);
    let w = |c: &ScheduledController| write_scheduled_table_with(c, &WriteOptions::default());
    // Values in some pieces only.
    let mut bad = c.clone();
    for r in &mut bad.pieces[2].controller.regions {
        r.value = None;
    }
    assert!(matches!(w(&bad), Err(TableWriteError::MixedValues)));
    // Affinely dependent vertices (a repeated fractional vertex).
    let mut bad = c.clone();
    let v = bad.pieces[3].vertices[0].clone();
    bad.pieces[3].vertices[2] = v.clone();
    bad.pieces[3].controller.a_vertices[2] = bad.pieces[3].controller.a_vertices[0].clone();
    bad.pieces[3].controller.f_vertices[2] = bad.pieces[3].controller.f_vertices[0].clone();
    let e = w(&bad).unwrap_err().to_string();
    assert!(
        e.contains("piece 3") && e.contains("affinely dependent"),
        "{e}"
    );
    // Approximation records: one per piece, finite and >= 0.
    let rec = ApproximationRecord {
        tolerance_abs: 0.0,
        tolerance_rel: 0.0,
        bound_abs: 0.0,
        bound_rel: 0.0,
    };
    let three = [rec; 3];
    let tail = TailSections {
        approximation: Some(&three),
        signer: None,
        ..TailSections::default()
    };
    assert!(write_scheduled_table_tail(&c, &WriteOptions::default(), &tail).is_err());
    let negative = [
        rec,
        rec,
        rec,
        ApproximationRecord {
            bound_abs: -1.0,
            ..rec
        },
    ];
    let tail = TailSections {
        approximation: Some(&negative),
        signer: None,
        ..TailSections::default()
    };
    assert!(write_scheduled_table_tail(&c, &WriteOptions::default(), &tail).is_err());
    // A vertex off Θ, and a piece whose a/f are not the vertex systems.
    let mut bad = c.clone();
    bad.pieces[0].vertices[0] = vec![1.5, -0.5, 0.0, 0.0];
    assert!(w(&bad).is_err());
    let mut bad = c;
    bad.pieces[1].controller.f_vertices[0][0] += 1e-3;
    assert!(w(&bad).is_err());
}

#[test]
fn scheduled_file_write_is_atomic() {
    let c = pieces::four_pieces(61, false);
    let dir = std::env::temp_dir().join(format!("mpc_sched_file_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.bin");
    write_scheduled_table_file(&c, &path).unwrap();
    write_scheduled_table_file(&c, &path).unwrap(); // over an existing file
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(read_back_scheduled(&bytes).unwrap(), c);
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
