//! `mpc-compile plot` on the checked-in tables and on small hand-made tables (nz = 1, 3):
//! image files and their contents, one-line user errors, and the heat-map samples against
//! the runtime's own evaluation.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::common::{run, scratch};
use mpc_compile::plot::clip::{clip_box, Bounds};
use mpc_compile::plot::space::{in_z_space, zhat_map};
use mpc_compile::plot::{sample_grid, scene, Colouring, PlotOptions, Slice, Space};
use mpc_compile::table::{
    read_back, read_back_scheduled, write_table, AffineLaw, ExplicitController, Region,
};
use mpc_runtime::{EvalError, Table};

fn table(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tables")
        .join(name)
}

/// `NAME` in this file's scratch directory, made fresh once per run (every test uses its
/// own names).
fn tmp(name: &str) -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| scratch("plot")).join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(args: &[&str]) -> String {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{args:?}: {err}");
    err
}

/// Exit 1 and exactly one stderr line naming the problem.
fn one_line_error(args: &[&str], needle: &str) {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    assert!(err.starts_with("mpc-compile: error: "), "{err}");
    assert!(err.contains(needle), "{args:?}: {err} lacks {needle:?}");
}

fn regions_of(path: &Path) -> usize {
    let o = run(&["inspect", s(path), "--json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["regions"].as_u64().unwrap() as usize
}

fn count(text: &str, tag: &str) -> usize {
    text.matches(tag).count()
}

#[test]
fn besselmann_png_and_svg() {
    let t = table("besselmann_lpv.bin");
    let regions = regions_of(&t);
    let png = tmp("lpv.png");
    let msg = ok(&["plot", s(&t), "-o", s(&png)]);
    assert_eq!(
        msg.trim(),
        format!("{regions} of {regions} regions drawn -> {}", png.display())
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // Width and height in the IHDR chunk.
    assert_eq!(&bytes[12..16], b"IHDR");
    assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), 820);

    let svg = tmp("lpv.svg");
    ok(&["plot", s(&t), "-o", s(&svg)]);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"), "{}", &text[..40]);
    // One filled polygon and one outline per region (every region is full-dimensional).
    assert_eq!(count(&text, "<polygon"), regions);
    assert!(text.contains("besselmann_lpv: 55 regions"));
    assert!(text.contains("ẑ1") && text.contains("ẑ2"));

    // Deterministic bytes.
    let again = tmp("lpv2.svg");
    ok(&["plot", s(&t), "-o", s(&again)]);
    assert_eq!(std::fs::read(&again).unwrap(), text.as_bytes());
    let png2 = tmp("lpv2.png");
    ok(&["plot", s(&t), "-o", s(&png2)]);
    assert_eq!(std::fs::read(&png2).unwrap(), bytes);
}

#[test]
fn heat_maps_have_a_colour_bar_and_no_filled_polygons() {
    let t = table("besselmann_lpv.bin");
    for extra in [
        &["--value"][..],
        &["--law", "1"],
        &["--law", "1", "--theta", "1,0"],
    ] {
        let svg = tmp("heat.svg");
        let mut args = vec!["plot", s(&t), "-o", s(&svg), "--grid", "40"];
        args.extend_from_slice(extra);
        ok(&args);
        let text = std::fs::read_to_string(&svg).unwrap();
        assert_eq!(count(&text, "<polygon"), 0, "{extra:?}");
        // Grid runs plus the 128 steps of the colour bar.
        assert!(count(&text, "<rect") > 128, "{extra:?}");
        let label = if extra[0] == "--value" {
            ">\nvalue\n</text>"
        } else {
            ">\nu1\n</text>"
        };
        assert!(text.contains(label), "{extra:?}");
    }
}

#[test]
fn slices_of_lpv6() {
    let t = table("lpv6_np0.bin");
    let regions = regions_of(&t);
    for slice in ["2,1", "1,2", "1,2:"] {
        let svg = tmp("lpv6.svg");
        ok(&["plot", s(&t), "-o", s(&svg), "--slice", slice]);
        let text = std::fs::read_to_string(&svg).unwrap();
        assert_eq!(count(&text, "<polygon"), regions, "{slice}");
    }
    let png = tmp("lpv6.png");
    ok(&["plot", s(&t), "-o", s(&png), "--slice", "2,1"]);
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
}

#[test]
fn user_errors_are_one_line() {
    let t = table("besselmann_lpv.bin");
    let jpg = tmp("x.jpg");
    one_line_error(&["plot", s(&t), "-o", s(&jpg)], "use a .png or .svg");
    assert!(!jpg.exists());
    let out = tmp("x.png");
    one_line_error(
        &["plot", "no/such/table.bin", "-o", s(&out)],
        "cannot read table",
    );
    for (slice, needle) in [
        ("1,1", "must differ"),
        ("1,3", "outside 1..=2"),
        ("1,2:5", "fixed values"),
        ("x,2", "not a positive integer"),
        ("1", "two axis indices"),
    ] {
        one_line_error(&["plot", s(&t), "-o", s(&out), "--slice", slice], needle);
    }
    one_line_error(&["plot", s(&t), "-o", s(&out), "--law", "2"], "nu = 1");
    one_line_error(&["plot", s(&t), "-o", s(&out), "--law", "0"], "from 1");
    one_line_error(
        &[
            "plot",
            s(&t),
            "-o",
            s(&out),
            "--law",
            "1",
            "--theta",
            "0.5,0.6",
        ],
        "unit simplex",
    );
    one_line_error(
        &["plot", s(&t), "-o", s(&out), "--law", "1", "--theta", "1"],
        "ntheta = 2",
    );
    let traj = tmp("bad.csv");
    std::fs::write(&traj, "1,2\n3\n").unwrap();
    one_line_error(
        &["plot", s(&t), "-o", s(&out), "--trajectory", s(&traj)],
        "state 2 has 1 coordinates",
    );
    one_line_error(
        &["plot", s(&t), "-o", s(&out), "--trajectory", "no/such.csv"],
        "cannot read",
    );
    assert!(!out.exists());
}

#[test]
fn trajectory_overlay_draws_every_state() {
    let t = table("besselmann_lpv.bin");
    let csv = tmp("run.csv");
    std::fs::write(&csv, "z1,z2\n5,-4\n2.5,-1\n1,0.2\n0.2,0.1\n0,0\n").unwrap();
    let json = tmp("run.json");
    std::fs::write(
        &json,
        "{\"states\": [[5,-4],[2.5,-1],[1,0.2],[0.2,0.1],[0,0]]}",
    )
    .unwrap();
    let mut texts = Vec::new();
    for f in [&csv, &json] {
        let svg = tmp("run.svg");
        ok(&["plot", s(&t), "-o", s(&svg), "--trajectory", s(f)]);
        let text = std::fs::read_to_string(&svg).unwrap();
        // One marker per state plus the ring around the start.
        assert_eq!(count(&text, "<circle"), 6);
        texts.push(text);
    }
    assert_eq!(texts[0], texts[1]);
}

/// A table over the box [-1, 1]^nz split at ẑ1 = 0 (law 1 left, law 0 right) and, for
/// nz >= 2, the right half split again at ẑ2 = 0 (law 0 both): 2 or 3 regions.
fn boxes(nz: usize) -> ExplicitController {
    let mut regions = Vec::new();
    let unit = |i: usize, sign: f64| {
        let mut r = vec![0.0; nz];
        r[i] = sign;
        r
    };
    let cell = |extra: Vec<(Vec<f64>, f64)>, law: usize, v: f64| {
        let mut h = Vec::new();
        let mut k = Vec::new();
        for i in 0..nz {
            for sign in [1.0, -1.0] {
                h.extend(unit(i, sign));
                k.push(1.0);
            }
        }
        for (row, b) in extra {
            h.extend(row);
            k.push(b);
        }
        Region {
            h,
            k,
            law,
            value: Some((vec![v; nz], 0.0)),
        }
    };
    regions.push(cell(vec![(unit(0, 1.0), 0.0)], 1, 1.0));
    if nz == 1 {
        regions.push(cell(vec![(unit(0, -1.0), 0.0)], 0, 2.0));
    } else {
        regions.push(cell(
            vec![(unit(0, -1.0), 0.0), (unit(1, 1.0), 0.0)],
            0,
            2.0,
        ));
        regions.push(cell(
            vec![(unit(0, -1.0), 0.0), (unit(1, -1.0), 0.0)],
            0,
            3.0,
        ));
    }
    let mut eye = vec![0.0; nz * nz];
    (0..nz).for_each(|i| eye[i * nz + i] = 1.0);
    ExplicitController {
        nz,
        nu: 1,
        ntheta: 1,
        degree: 0,
        monomials: vec![vec![0]],
        a_vertices: vec![eye],
        f_vertices: vec![vec![0.0; nz]],
        laws: vec![
            AffineLaw {
                f: unit(0, 1.0),
                g: vec![0.0],
            },
            AffineLaw {
                f: vec![0.0; nz],
                g: vec![-1.0],
            },
        ],
        regions,
        region_tolerance: 1e-9,
        spec_hash: [0; 32],
    }
}

#[test]
fn nz1_intervals_and_nz3_slices() {
    let t1 = tmp("nz1.bin");
    std::fs::write(&t1, write_table(&boxes(1)).unwrap()).unwrap();
    let svg = tmp("nz1.svg");
    let msg = ok(&["plot", s(&t1), "-o", s(&svg)]);
    assert!(msg.starts_with("2 of 2 regions drawn"), "{msg}");
    assert_eq!(
        count(&std::fs::read_to_string(&svg).unwrap(), "<polygon"),
        2
    );
    ok(&["plot", s(&t1), "-o", s(&tmp("nz1.png")), "--value"]);
    one_line_error(&["plot", s(&t1), "-o", s(&svg), "--slice", "1,2"], "nz = 1");

    let t3 = tmp("nz3.bin");
    std::fs::write(&t3, write_table(&boxes(3)).unwrap()).unwrap();
    let svg = tmp("nz3.svg");
    // ẑ1 × ẑ2 at ẑ3 = 0.5: all three regions; ẑ2 × ẑ3 at ẑ1 = -0.5: only the left one;
    // at ẑ1 = 2 none.
    for (slice, drawn) in [
        ("1,2:0.5", 3),
        ("2,3:-0.5", 1),
        ("3,2:0.5", 2),
        ("2,3:2", 0),
    ] {
        let msg = ok(&["plot", s(&t3), "-o", s(&svg), "--slice", slice]);
        assert!(
            msg.starts_with(&format!("{drawn} of 3 regions drawn")),
            "{slice}: {msg}"
        );
        let text = std::fs::read_to_string(&svg).unwrap();
        assert_eq!(count(&text, "<polygon"), drawn, "{slice}");
    }
    // Default slice: ẑ1 × ẑ2 at ẑ3 = 0.
    let msg = ok(&["plot", s(&t3), "-o", s(&svg)]);
    assert!(msg.starts_with("3 of 3 regions drawn"), "{msg}");
    one_line_error(
        &["plot", s(&t3), "-o", s(&svg), "--slice", "1,2:0.5,1"],
        "fixed values",
    );
}

/// The heat map's input samples equal the runtime's `u` at the same ẑ (the table's ẑ map is
/// replaced by the identity so that `evaluate(z = ẑ)` sees the sampled point), and cells
/// outside the partition are exactly the ones the runtime calls `Outside`.
#[test]
fn input_heat_map_matches_the_runtime() {
    let bytes = std::fs::read(table("besselmann_lpv.bin")).unwrap();
    let mut c = read_back(&bytes).unwrap();
    for j in 0..c.ntheta {
        c.a_vertices[j] = vec![1.0, 0.0, 0.0, 1.0];
        c.f_vertices[j] = vec![0.0, 0.0];
    }
    let identity = write_table(&c).unwrap();
    let rt = Table::parse(&identity).unwrap();
    for theta in [vec![0.5, 0.5], vec![1.0, 0.0], vec![0.2, 0.8]] {
        let opts = PlotOptions {
            name: "t".into(),
            slice: Slice::default_for(2).unwrap(),
            colouring: Colouring::Input {
                k: 0,
                theta: theta.clone(),
            },
            grid: 60,
            trajectory: None,
            piece: None,
            space: Space::Zhat,
        };
        let g = sample_grid(&c, &opts).unwrap().unwrap();
        let (mut inside, mut outside) = (0, 0);
        for iy in 0..g.ny {
            for ix in 0..g.nx {
                let p = g.centre(ix, iy);
                let mut u = [0.0];
                match (g.values[iy * g.nx + ix], rt.evaluate(&p, &theta, &mut u)) {
                    (Some(v), Ok(_)) => {
                        assert!(
                            (v - u[0]).abs() <= 1e-9 * (1.0 + u[0].abs()),
                            "{p:?}: {v} vs {}",
                            u[0]
                        );
                        inside += 1;
                    }
                    (None, Err(EvalError::Outside { .. })) => outside += 1,
                    (mine, theirs) => panic!("{p:?}: plot {mine:?}, runtime {theirs:?}"),
                }
            }
        }
        assert!(inside > 1000 && outside > 0, "{inside} {outside}");
    }
}

fn law_options(name: &str, colouring: Colouring, space: Space) -> PlotOptions {
    PlotOptions {
        name: name.into(),
        slice: Slice::default_for(2).unwrap(),
        colouring,
        grid: 60,
        trajectory: None,
        piece: None,
        space,
    }
}

/// The view of `c` is the regions' bounding box plus 4 % per side, and every region is drawn
/// whole: the regions of the UR5 tables are small (ẑ1 within ±0.7, ẑ2 within ±10 for the slow
/// table), far below the ±1e6 box that first clips every region.
fn assert_view_holds_every_region(c: &ExplicitController, what: &str) {
    let sc = scene(c, &law_options(what, Colouring::Law, Space::Zhat)).unwrap();
    assert_eq!(
        sc.polygons.len(),
        c.regions.len(),
        "{what}: every region drawn"
    );
    assert_eq!(sc.unbounded, 0, "{what}");
    let slice = Slice::default_for(2).unwrap();
    let v = sc.view;
    // Each region clipped from a box three times the view's size: not cut by it, and equal
    // to the drawn polygon (so the view did not cut it either).
    let (w, h) = (v.x1 - v.x0, v.y1 - v.y0);
    let wide = Bounds {
        x0: v.x0 - w,
        x1: v.x1 + w,
        y0: v.y0 - h,
        y1: v.y1 + h,
    };
    let (tx, ty) = (1e-9 * w, 1e-9 * h);
    let mut all: Option<Bounds> = None;
    for (r, drawn) in c.regions.iter().zip(&sc.polygons) {
        let hp = slice.restrict(&r.h, &r.k, c.region_tolerance).unwrap();
        let whole = clip_box(&wide, &hp).expect("a full-dimensional region");
        let b = Bounds::of_points(&whole).unwrap();
        let d = Bounds::of_points(&drawn.vertices).unwrap();
        // Drawn = the region itself, not cut by the view.
        for (x, y, t) in [
            (b.x0, d.x0, tx),
            (b.x1, d.x1, tx),
            (b.y0, d.y0, ty),
            (b.y1, d.y1, ty),
        ] {
            assert!((x - y).abs() <= t, "{what}: {b:?} drawn {d:?}");
        }
        all = Some(all.map_or(d, |a| a.union(&d)));
    }
    let all = all.unwrap();
    let (mx, my) = (0.04 * (all.x1 - all.x0), 0.04 * (all.y1 - all.y0));
    for (got, want, t) in [
        (v.x0, all.x0 - mx, tx),
        (v.x1, all.x1 + mx, tx),
        (v.y0, all.y0 - my, ty),
        (v.y1, all.y1 + my, ty),
    ] {
        assert!(
            (got - want).abs() <= t,
            "{what}: view {v:?}, regions {all:?}"
        );
    }
}

#[test]
fn small_regions_fill_the_view() {
    let slow = table("ur5_aux16_slow.bin");
    let c = read_back(&std::fs::read(&slow).unwrap()).unwrap();
    assert_view_holds_every_region(&c, "ur5_aux16_slow");
    let n = regions_of(&slow);
    let png = tmp("slow.png");
    let msg = ok(&["plot", s(&slow), "-o", s(&png)]);
    assert_eq!(
        msg.trim(),
        format!("{n} of {n} regions drawn -> {}", png.display())
    );

    // A pieced table: every piece's partition, each view holding all its regions; the CLI
    // draws all pieces by default (one panel each) and one with --piece.
    let fast = table("ur5_aux16_fast_case2.bin");
    let sched = read_back_scheduled(&std::fs::read(&fast).unwrap()).unwrap();
    assert_eq!(sched.pieces.len(), 5);
    for (i, p) in sched.pieces.iter().enumerate() {
        assert_view_holds_every_region(&p.controller, &format!("fast piece {i}"));
    }
    let total = regions_of(&fast);
    let svg = tmp("fast.svg");
    let msg = ok(&["plot", s(&fast), "-o", s(&svg)]);
    assert_eq!(
        msg.trim(),
        format!(
            "{total} of {total} regions drawn in 5 pieces -> {}",
            svg.display()
        )
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert_eq!(count(&text, "<polygon"), total);
    for i in 0..5 {
        assert!(text.contains(&format!("piece {i} of 5")), "panel {i}");
    }
    assert!(text.contains("5 scheduling pieces"));
    let p3 = sched.pieces[3].controller.regions.len();
    let msg = ok(&["plot", s(&fast), "--piece", "3", "-o", s(&svg)]);
    assert!(
        msg.starts_with(&format!("{p3} of {p3} regions drawn ->")),
        "{msg}"
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert_eq!(count(&text, "<polygon"), p3);
    assert!(text.contains("piece 3 of 5"));
    one_line_error(&["plot", s(&fast), "--piece", "x", "-o", s(&svg)], "`all`");
    one_line_error(
        &[
            "plot",
            s(&fast),
            "--law",
            "1",
            "--theta",
            "0,0,0,0.5,0.5,0",
            "-o",
            s(&svg),
        ],
        "needs --piece I",
    );
}

/// Regions unbounded in the plane: the view is set by the vertices where they meet, not by
/// the far box (two half-planes x <= 0.5 and x >= 0.5 cut by y <= 2 - x and y >= x - 3).
#[test]
fn unbounded_regions_view_their_finite_vertices() {
    let s2 = 1.0 / 2f64.sqrt();
    let region = |h: Vec<f64>, k: Vec<f64>, law| Region {
        h,
        k,
        law,
        value: None,
    };
    let c = ExplicitController {
        nz: 2,
        nu: 1,
        ntheta: 1,
        degree: 0,
        monomials: vec![vec![0]],
        a_vertices: vec![vec![1.0, 0.0, 0.0, 1.0]],
        f_vertices: vec![vec![0.0, 0.0]],
        laws: vec![
            AffineLaw {
                f: vec![0.0, 0.0],
                g: vec![0.0],
            },
            AffineLaw {
                f: vec![0.0, 0.0],
                g: vec![1.0],
            },
        ],
        regions: vec![
            // x <= 0.5, x + y <= 2, y - x >= -3 (unbounded to the left).
            region(
                vec![1.0, 0.0, s2, s2, s2, -s2],
                vec![0.5, 2.0 * s2, 3.0 * s2],
                0,
            ),
            // x >= 0.5, the same two rows (a bounded triangle).
            region(
                vec![-1.0, 0.0, s2, s2, s2, -s2],
                vec![-0.5, 2.0 * s2, 3.0 * s2],
                1,
            ),
        ],
        region_tolerance: 1e-9,
        spec_hash: [0; 32],
    };
    let sc = scene(&c, &law_options("u", Colouring::Law, Space::Zhat)).unwrap();
    assert_eq!((sc.polygons.len(), sc.unbounded), (2, 1));
    // Triangle (0.5, 1.5), (0.5, -2.5), (2.5, -0.5): the view is its box plus 4 %.
    let v = sc.view;
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    assert!(
        close(v.x0, 0.5 - 0.08)
            && close(v.x1, 2.5 + 0.08)
            && close(v.y0, -2.5 - 0.16)
            && close(v.y1, 1.5 + 0.16),
        "{v:?}"
    );
}

/// `--space z`: the partition over z at a fixed θ. At every grid centre the plotted law and
/// the runtime's `evaluate(z, θ)` agree (the same input, or both outside), for a table with a
/// non-trivial ẑ map (besselmann_lpv) and for a pieced table (the piece θ selects, the law
/// at its λ).
#[test]
fn partition_over_z_matches_the_runtime() {
    for (name, thetas) in [
        ("besselmann_lpv.bin", vec![vec![0.3, 0.7], vec![1.0, 0.0]]),
        (
            "ur5_aux16_fast_case2.bin",
            vec![
                vec![0.0, 0.0, 0.0, 0.4, 0.6, 0.0],
                vec![0.5, 0.5, 0.0, 0.0, 0.0, 0.0],
                vec![0.0, 0.0, 0.0, 0.0, 0.3, 0.7],
            ],
        ),
    ] {
        let bytes = std::fs::read(table(name)).unwrap();
        let rt = Table::parse(&bytes).unwrap();
        let sched = read_back_scheduled(&bytes).unwrap();
        for theta in thetas {
            let loc = rt.locate_piece(&theta).unwrap();
            let piece = &sched.pieces[loc.piece];
            let (a, f) = zhat_map(&sched.a_vertices, &sched.f_vertices, &theta);
            let c = in_z_space(&piece.controller, &a, &f);
            let opts = law_options(
                name,
                Colouring::Input {
                    k: 0,
                    theta: loc.lambda[..piece.vertices.len()].to_vec(),
                },
                Space::Z {
                    theta: theta.clone(),
                },
            );
            let g = sample_grid(&c, &opts).unwrap().unwrap();
            let (mut inside, mut outside) = (0, 0);
            for iy in 0..g.ny {
                for ix in 0..g.nx {
                    let p = g.centre(ix, iy);
                    let mut u = [0.0];
                    match (g.values[iy * g.nx + ix], rt.evaluate(&p, &theta, &mut u)) {
                        (Some(v), Ok(_)) => {
                            assert!(
                                (v - u[0]).abs() <= 1e-9 * (1.0 + u[0].abs()),
                                "{name} {theta:?} {p:?}: {v} vs {}",
                                u[0]
                            );
                            inside += 1;
                        }
                        (None, Err(EvalError::Outside { .. })) => outside += 1,
                        (mine, theirs) => {
                            panic!("{name} {theta:?} {p:?}: plot {mine:?}, runtime {theirs:?}")
                        }
                    }
                }
            }
            assert!(inside > 500 && outside > 0, "{name}: {inside} {outside}");
            // The view holds every region of the piece over z.
            let sc = scene(&c, &opts).unwrap();
            assert_eq!(sc.polygons.len(), c.regions.len(), "{name}");
            assert_eq!(
                (sc.x_label.as_str(), sc.y_label.as_deref()),
                ("z1", Some("z2"))
            );
        }
    }
}

#[test]
fn space_z_on_the_command_line() {
    let t = table("besselmann_lpv.bin");
    let n = regions_of(&t);
    let svg = tmp("z.svg");
    let msg = ok(&[
        "plot",
        s(&t),
        "--space",
        "z",
        "--theta",
        "0.3,0.7",
        "-o",
        s(&svg),
    ]);
    assert!(
        msg.starts_with(&format!("{n} of {n} regions drawn")),
        "{msg}"
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert_eq!(count(&text, "<polygon"), n);
    assert!(text.contains("besselmann_lpv over z at θ = (0.300, 0.700): 55 regions"));
    // Over z the picture differs from the one over ẑ (A(θ) is not the identity).
    let zhat = tmp("zhat.svg");
    ok(&["plot", s(&t), "-o", s(&zhat)]);
    assert_ne!(std::fs::read(&zhat).unwrap(), text.as_bytes());
    ok(&[
        "plot",
        s(&t),
        "--space",
        "z",
        "--theta",
        "0.3,0.7",
        "--law",
        "1",
        "-o",
        s(&svg),
    ]);
    // A pieced table: the piece θ selects.
    let fast = table("ur5_aux16_fast_case2.bin");
    let msg = ok(&[
        "plot",
        s(&fast),
        "--space",
        "z",
        "--theta",
        "0,0,0,0.4,0.6,0",
        "-o",
        s(&svg),
    ]);
    assert!(!msg.contains("pieces"), "{msg}");
    for (args, needle) in [
        (&["--space", "z"][..], "needs --theta"),
        (&["--space", "z", "--theta", "0.5,0.6"], "--theta 0.5,0.6"),
        (&["--space", "z", "--theta", "1"], "--theta 1"),
        (
            &["--space", "z", "--theta", "1,0", "--piece", "0"],
            "leave out --piece",
        ),
        (&["--theta", "1,0"], "needs --law"),
    ] {
        let mut a = vec!["plot", s(&t), "-o", s(&svg)];
        a.extend_from_slice(args);
        one_line_error(&a, needle);
    }
}

/// `--piece I --law K --theta T` over ẑ: λ is the runtime's (`Table::locate_piece`), and a θ
/// the runtime evaluates in another piece (or in none) is refused naming the plotted piece.
#[test]
fn law_in_a_piece_takes_lambda_from_the_runtime() {
    let fast = table("ur5_aux16_fast_case2.bin");
    let bytes = std::fs::read(&fast).unwrap();
    let rt = Table::parse(&bytes).unwrap();
    let sched = read_back_scheduled(&bytes).unwrap();
    let svg = tmp("piece_law.svg");
    for piece in [1, 3] {
        let v = &sched.pieces[piece].vertices;
        assert_eq!(v.len(), 2);
        // θ = 0.3 v0 + 0.7 v1, interior to the edge: this piece and no other.
        let theta: Vec<f64> = (0..v[0].len())
            .map(|i| 0.3 * v[0][i] + 0.7 * v[1][i])
            .collect();
        let loc = rt.locate_piece(&theta).unwrap();
        assert_eq!(loc.piece, piece);
        let text: Vec<String> = theta.iter().map(|t| format!("{t:?}")).collect();
        let text = text.join(",");
        let p = piece.to_string();
        ok(&[
            "plot",
            s(&fast),
            "--piece",
            &p,
            "--law",
            "1",
            "--theta",
            &text,
            "-o",
            s(&svg),
        ]);
        let lambda = format!("u1 at λ = ({:.3}, {:.3})", loc.lambda[0], loc.lambda[1]);
        assert_eq!(lambda, "u1 at λ = (0.300, 0.700)");
        let svg_text = std::fs::read_to_string(&svg).unwrap();
        assert!(svg_text.contains(&lambda), "piece {piece}: no {lambda:?}");
        // The same θ is not in the other piece: refused, naming the runtime's piece.
        let other = if piece == 1 { "3" } else { "1" };
        one_line_error(
            &[
                "plot",
                s(&fast),
                "--piece",
                other,
                "--law",
                "1",
                "--theta",
                &text,
                "-o",
                s(&svg),
            ],
            &format!("is not in piece {other} (vertices"),
        );
        one_line_error(
            &[
                "plot",
                s(&fast),
                "--piece",
                other,
                "--law",
                "1",
                "--theta",
                &text,
                "-o",
                s(&svg),
            ],
            &format!("the runtime evaluates it in piece {piece}"),
        );
    }
    // Off the scheduling set (the pieces are edges; the barycentre of the simplex is on none).
    let n = sched.ntheta;
    let centre = vec![format!("{:?}", 1.0 / n as f64); n].join(",");
    one_line_error(
        &[
            "plot",
            s(&fast),
            "--piece",
            "0",
            "--law",
            "1",
            "--theta",
            &centre,
            "-o",
            s(&svg),
        ],
        "is not in piece 0",
    );
}
