//! Spec validation end to end: one bad fixture per error class (each marks the line
//! the error must point at with `# ERROR`), the two reference specs, and the
//! canonical hash.

use std::path::{Path, PathBuf};

use mpc_compile::spec::{Norm, Problem, SpecErrorKind};

fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/specs")
}

fn spec_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tables/specs")
}

/// (fixture, kind, field path, fragment of the message)
const CASES: &[(&str, SpecErrorKind, &str, &str)] = {
    use SpecErrorKind::*;
    &[
        ("syntax", Syntax, "system.B", "invalid TOML"),
        ("unknown_key", Schema, "system.G", "unknown key `G`"),
        ("unknown_table", Schema, "costs", "unknown key `costs`"),
        ("missing_key", Schema, "cost.R", "missing required key `R`"),
        (
            "missing_table",
            Schema,
            "input",
            "missing required table `[input]`",
        ),
        (
            "wrong_type",
            Schema,
            "problem.horizon",
            "expected an integer, found a string",
        ),
        (
            "negative_integer",
            Value,
            "problem.polya_degree",
            "non-negative integer",
        ),
        ("datetime", Schema, "problem.name", "datetime"),
        (
            "nan_entry",
            Value,
            "system.A[1][0][1]",
            "finite number, found NaN",
        ),
        (
            "inf_entry",
            Value,
            "state.upper[1]",
            "finite number, found inf",
        ),
        (
            "vertex_shape",
            Dimension,
            "system.A[1]",
            "expected 2 rows (nz = 2",
        ),
        (
            "not_square",
            Dimension,
            "system.A[0][0]",
            "expected 2 columns (each A_j is nz × nz",
        ),
        (
            "ragged_row",
            Dimension,
            "system.A[0][1]",
            "expected 2 columns (as in row 0), found 3",
        ),
        (
            "b_single_matrix",
            Schema,
            "system.B",
            "expected one matrix per vertex (nθ = 2, the matrices of system.A), found a single \
             matrix; write B = [ B_1, B_2 ], each a matrix [[…], …]",
        ),
        (
            "a_single_matrix",
            Schema,
            "system.A",
            "expected one matrix per vertex system, found a single matrix; each matrix in its \
             own brackets, even for one vertex: A = [ [[0.85, 0.0], [0.25, 0.65]] ]",
        ),
        (
            "f_single_vector",
            Schema,
            "system.f",
            "expected one vector per vertex (nθ = 2, the matrices of system.A), found a single \
             vector; each vector in its own brackets: f = [ [0.0, 0.1], … ]",
        ),
        (
            "r_scalar",
            Schema,
            "cost.R",
            "expected a matrix (an array of rows), found a float; a 1×1 matrix is written [[0.1]]",
        ),
        (
            "q_vector",
            Schema,
            "cost.Q",
            "found an array of numbers; a matrix of one row is written [[1.0, 1.0]]",
        ),
        (
            "vector_scalar",
            Schema,
            "input.lower",
            "expected an array of numbers, found a float; a vector of one entry is written [-0.5]",
        ),
        (
            "norm_unquoted",
            Schema,
            "problem.norm",
            "expected the string \"1\" or \"inf\", found a number; write norm = \"inf\" (in quotes)",
        ),
        (
            "integer_as_float",
            Schema,
            "problem.horizon",
            "expected an integer, found the float 3.0; write 3 (without a decimal point)",
        ),
        (
            "cost_bound_missing",
            Schema,
            "problem.cost_bound",
            "missing required key `cost_bound`: an upper bound on every cost the table must cover",
        ),
        (
            "pieces_single_face",
            Schema,
            "scheduling.pieces",
            "expected a list of faces, each a list of vertex indices, found a single list of \
             indices; one face is written [[0, 1]]",
        ),
        (
            "vertex_count_b",
            Dimension,
            "system.B",
            "expected 2 vertex entries",
        ),
        (
            "vertex_count_f",
            Dimension,
            "system.f",
            "expected 2 vertex entries",
        ),
        (
            "vertex_count_e",
            Dimension,
            "system.E",
            "expected 2 vertex entries",
        ),
        (
            "b_columns",
            Dimension,
            "system.B[1][0]",
            "expected 1 column (nu = 1",
        ),
        ("f_length", Dimension, "system.f[1]", "expected 2 entries"),
        (
            "q_columns",
            Dimension,
            "cost.Q[0]",
            "expected 2 columns (nz = 2), found 3",
        ),
        (
            "r_columns",
            Dimension,
            "cost.R[0]",
            "expected 1 column (nu = 1), found 2",
        ),
        ("p_columns", Dimension, "cost.P[0]", "expected 2 columns"),
        (
            "z_ref_length",
            Dimension,
            "cost.z_ref",
            "expected 2 entries",
        ),
        ("set_length", Dimension, "state.lower", "expected 2 entries"),
        (
            "lower_gt_upper",
            Value,
            "input.lower[0]",
            "exceeds upper bound",
        ),
        (
            "two_set_forms",
            Schema,
            "state",
            "more than one set description",
        ),
        ("hform_b_length", Dimension, "input.b", "expected 2 entries"),
        ("hform_zero_row", Value, "input.A[1]", "non-zero"),
        ("empty_set", Geometry, "state", "is empty"),
        (
            "unbounded_input",
            Geometry,
            "input",
            "u[0] has no lower bound",
        ),
        (
            "unbounded_terminal",
            Geometry,
            "terminal",
            "z[1] has no lower bound",
        ),
        (
            "unbounded_disturbance",
            Geometry,
            "disturbance",
            "v[0] has no lower bound",
        ),
        (
            "disturbance_dim_large",
            Geometry,
            "disturbance",
            "dimension <= 6, found 7",
        ),
        (
            "disturbance_box_large",
            Geometry,
            "disturbance",
            "2^13 vertices",
        ),
        ("horizon_zero", Value, "problem.horizon", "1..=20, found 0"),
        (
            "horizon_large",
            Value,
            "problem.horizon",
            "1..=20, found 21",
        ),
        (
            "polya_range",
            Value,
            "problem.polya_degree",
            "0..=8, found 9",
        ),
        (
            "input_degree_range",
            Value,
            "problem.input_degree",
            "0..=2, found 3",
        ),
        (
            "vertex_penalty_zero",
            Value,
            "problem.vertex_penalty",
            "must be > 0",
        ),
        (
            "vertex_penalty_inf",
            Value,
            "problem.vertex_penalty",
            "finite number, found inf",
        ),
        (
            "vertex_penalty_huge",
            Value,
            "problem.vertex_penalty",
            "magnitude at most 1e12",
        ),
        (
            "entry_huge",
            Value,
            "system.B[1][1][0]",
            "magnitude at most 1e12",
        ),
        ("duplicate_table", Syntax, "problem", "duplicate key"),
        (
            "cost_bound_negative",
            Value,
            "problem.cost_bound",
            "must be > 0",
        ),
        (
            "bad_norm",
            Value,
            "problem.norm",
            "expected \"1\" or \"inf\"",
        ),
        ("empty_name", Value, "problem.name", "non-empty"),
        (
            "e_without_disturbance",
            Schema,
            "system.E",
            "there is no [disturbance] table",
        ),
        (
            "disturbance_without_e",
            Schema,
            "disturbance",
            "system.E is missing",
        ),
        (
            "disturbance_vertex_length",
            Dimension,
            "disturbance.vertices[1]",
            "expected 1 entry",
        ),
        (
            "exploration_length",
            Dimension,
            "exploration.lower",
            "expected 2 entries",
        ),
        (
            "exploration_order",
            Value,
            "exploration.lower[1]",
            "must be < upper bound",
        ),
        (
            "empty_system",
            Dimension,
            "system.A",
            "at least one vertex matrix",
        ),
        ("lyapunov_one_norm", Value, "cost.P", "needs norm = \"inf\""),
        (
            "p_unknown_method",
            Value,
            "cost.P",
            "expected a matrix or \"lyapunov\"",
        ),
        (
            "contraction_without_lyapunov",
            Schema,
            "cost.contraction",
            "only used with P = \"lyapunov\"",
        ),
        (
            "contraction_range",
            Value,
            "cost.contraction",
            "must be in (0, 1), found 1",
        ),
        (
            "terminal_unknown_method",
            Value,
            "terminal.method",
            "expected \"control_invariant\" or \"robust_invariant\"",
        ),
        ("unstabilisable", Geometry, "cost.P", "not stabilisable"),
        (
            "vertex_not_stabilised",
            Geometry,
            "cost.P",
            "does not stabilise vertex system 0",
        ),
        (
            "not_contractive",
            Geometry,
            "cost.P",
            "no common contraction factor 0.001",
        ),
        (
            "invariant_empty",
            Geometry,
            "terminal.method",
            "robust invariant set of u = K z is empty",
        ),
    ]
};

/// 1-based number of the single line of `text` that carries the `# ERROR` marker.
fn marked_line(text: &str) -> usize {
    let lines: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains("# ERROR"))
        .map(|(i, _)| i + 1)
        .collect();
    assert_eq!(lines.len(), 1, "fixture must mark exactly one line");
    lines[0]
}

#[test]
fn every_fixture_gives_its_error() {
    for &(name, kind, path, fragment) in CASES {
        let file = fixture_dir().join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&file).unwrap();
        let line = marked_line(&text);
        let err = match Problem::from_file(&file) {
            Err(e) => e,
            Ok(_) => panic!("{name}: fixture was accepted"),
        };
        let shown = err.to_string();
        let file_name = format!("{name}.toml");
        assert!(
            shown.contains(&file_name),
            "{name}: no file name in `{shown}`"
        );
        assert_eq!(err.line(), Some(line), "{name}: wrong line in `{shown}`");
        assert!(
            shown.contains(&format!(".toml:{line}:")),
            "{name}: line not shown in `{shown}`"
        );
        assert_eq!(err.path, path, "{name}: wrong path in `{shown}`");
        assert!(
            shown.contains(&format!(": {path}: ")),
            "{name}: path not shown in `{shown}`"
        );
        assert_eq!(err.kind, kind, "{name}: wrong kind in `{shown}`");
        assert!(
            err.message.contains(fragment),
            "{name}: message `{}` lacks `{fragment}`",
            err.message
        );
    }
}

#[test]
fn every_fixture_file_is_listed() {
    let mut on_disk: Vec<String> = std::fs::read_dir(fixture_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = CASES.iter().map(|c| format!("{}.toml", c.0)).collect();
    listed.sort();
    assert_eq!(on_disk, listed);
}

#[test]
fn column_is_reported() {
    // `G` starts the line; the NaN is the 14th character of its line.
    let e = Problem::from_file(&fixture_dir().join("unknown_key.toml")).unwrap_err();
    assert_eq!(e.position.map(|p| p.1), Some(1));
    let e = Problem::from_file(&fixture_dir().join("nan_entry.toml")).unwrap_err();
    assert_eq!(e.position.map(|p| p.1), Some(14));
}

#[test]
fn missing_file_is_an_io_error() {
    let e = Problem::from_file(&fixture_dir().join("does_not_exist.toml")).unwrap_err();
    assert_eq!(e.kind, SpecErrorKind::Io);
    assert!(e.to_string().contains("does_not_exist.toml"));
}

/// `vertex_penalty` may be omitted: the default 0.001 is the value the stored specs give, so
/// such a spec is the same problem (hash and table bytes) as the stored one, and a spec that
/// gives its value keeps the hash and bytes of its stored table.
#[test]
fn vertex_penalty_defaults_to_the_stored_specs_value() {
    use mpc_compile::dp::{compile, CompileOptions, Silent};
    use mpc_compile::spec::DEFAULT_VERTEX_PENALTY;
    assert_eq!(DEFAULT_VERTEX_PENALTY, 0.001);
    let text = std::fs::read_to_string(spec_dir().join("besselmann_lpv.toml")).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("vertex_penalty = 0.001"))
        .expect("the stored spec gives vertex_penalty");
    let omitted = text.replace(line, "");
    assert!(!omitted.contains("vertex_penalty"));
    let stored = std::fs::read(spec_dir().join("../besselmann_lpv.bin")).unwrap();
    let stored_hash = mpc_runtime::Table::parse(&stored).unwrap().spec_hash();
    let given = Problem::from_toml_str(&text, "given.toml").unwrap();
    let defaulted = Problem::from_toml_str(&omitted, "omitted.toml").unwrap();
    assert_eq!(given.canonical_hash(), stored_hash);
    assert_eq!(defaulted.canonical_hash(), stored_hash);
    assert_eq!(defaulted.vertex_penalty, 0.001);
    let compiled = compile(&defaulted, &CompileOptions::default(), &Silent).unwrap();
    let bytes = mpc_compile::table::write_scheduled_table(&compiled.controller).unwrap();
    assert_eq!(bytes, stored);
    // Another value is another problem.
    let other = text.replace(line, "vertex_penalty = 0.01");
    let other = Problem::from_toml_str(&other, "other.toml").unwrap();
    assert_ne!(other.canonical_hash(), stored_hash);
}

#[test]
fn non_utf8_spec_gets_a_position() {
    // The invalid byte is the 9th character of line 2, byte 18 of the file.
    let e = Problem::from_bytes(b"[problem]\nname = \"\xff\xfe\"\n", "bin.toml").unwrap_err();
    assert_eq!(e.kind, SpecErrorKind::Syntax);
    assert_eq!(e.position, Some((2, 9)));
    assert_eq!(
        e.to_string(),
        "bin.toml:2:9: (file): not UTF-8 text: invalid byte 0xFF at byte offset 18; a spec is a UTF-8 TOML file"
    );
}

/// A device given as the spec is refused before a byte is read: `/dev/zero` never ends, so
/// reading it to the end would exhaust memory.
#[cfg(unix)]
#[test]
fn device_spec_is_refused_without_reading_it() {
    let zero = Path::new("/dev/zero");
    assert!(zero.exists(), "a unix system has /dev/zero");
    let e = Problem::from_file(zero).unwrap_err();
    assert_eq!(e.kind, SpecErrorKind::Io);
    assert!(e.message.contains("a device, not a regular file"), "{e}");
}

/// A regular file larger than the spec limit is refused by its size, before it is read (a
/// sparse 3 GiB file: no disk space is used).
#[test]
fn oversized_spec_is_refused_without_reading_it_all() {
    let big = std::env::temp_dir().join(format!("mpc-spec-big-{}.toml", std::process::id()));
    std::fs::File::create(&big)
        .and_then(|f| f.set_len(3 << 30))
        .unwrap();
    let e = Problem::from_file(&big).unwrap_err();
    std::fs::remove_file(&big).unwrap();
    assert_eq!(e.kind, SpecErrorKind::Io);
    assert!(e.message.contains("larger than 1048576 bytes"), "{e}");
}

fn load(name: &str) -> Problem {
    Problem::from_file(&spec_dir().join(name)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn besselmann_specs_parse() {
    for (file, d) in [("besselmann_lpv.toml", 1), ("besselmann_robust.toml", 0)] {
        let p = load(file);
        assert_eq!((p.nz, p.nu, p.ntheta, p.nv), (2, 1, 2, 0), "{file}");
        assert_eq!(p.norm, Norm::Inf);
        assert_eq!((p.horizon, p.polya_degree, p.input_degree), (3, 1, d));
        assert_eq!((p.vertex_penalty, p.cost_bound), (0.001, 1e4));
        assert_eq!(p.a[1], vec![vec![0.85, 0.0], vec![-0.3, 0.65]]);
        assert_eq!(p.b[0], vec![vec![1.0], vec![-1.0]]);
        assert_eq!(p.e, vec![vec![Vec::<f64>::new(); 2]; 2]);
        assert_eq!(p.f, vec![vec![0.0; 2]; 2]);
        // box rows: +z0 <= 8, -z0 <= 10, +z1 <= 8, -z1 <= 10
        assert_eq!(p.state_set.b, vec![8.0, 10.0, 8.0, 10.0]);
        assert_eq!(p.input_set.b, vec![1.0, 0.5]);
        assert_eq!(p.terminal_set, p.state_set);
        assert!(p.disturbance_vertices.is_empty());
        assert_eq!(p.q, vec![vec![1.0, 0.0], vec![0.0, 1.0]]);
        assert_eq!(p.r, vec![vec![0.01]]);
        assert_eq!(p.p, p.q);
        assert_eq!(
            (p.z_ref.clone(), p.u_ref.clone()),
            (vec![0.0; 2], vec![0.0])
        );
        assert_eq!(p.exploration_box, None);
    }
}

#[test]
fn hash_is_stable_and_ignores_formatting() {
    let path = spec_dir().join("besselmann_lpv.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let h = Problem::from_toml_str(&text, "a.toml")
        .unwrap()
        .canonical_hash();
    assert_eq!(h, load("besselmann_lpv.toml").canonical_hash());
    // comments, blank lines, integer spelling of reals, other file name
    let reformatted = format!("# extra comment\n\n{}", text.replace("1.0]", "1]"));
    assert_ne!(reformatted, text);
    let h2 = Problem::from_toml_str(&reformatted, "b.toml")
        .unwrap()
        .canonical_hash();
    assert_eq!(h, h2);
    assert_ne!(h, load("besselmann_robust.toml").canonical_hash());
}

/// Byte ranges of the numeric literals of `text` outside comments and strings.
fn number_tokens(text: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let code = line.split('#').next().unwrap();
        let bytes = code.as_bytes();
        let mut i = 0;
        let mut in_str = false;
        while i < bytes.len() {
            let c = bytes[i] as char;
            if c == '"' {
                in_str = !in_str;
            }
            let starts = !in_str
                && (c.is_ascii_digit() || c == '-')
                && (i == 0 || !(bytes[i - 1] as char).is_ascii_alphanumeric());
            if starts && code[i..].starts_with(|ch: char| ch.is_ascii_digit() || ch == '-') {
                let end = code[i..]
                    .find(|ch: char| !(ch.is_ascii_digit() || "-+.eE".contains(ch)))
                    .map_or(code.len(), |k| i + k);
                if code[i..end].parse::<f64>().is_ok() {
                    out.push((offset + i, offset + end));
                }
                i = end;
                continue;
            }
            i += 1;
        }
        offset += line.len();
    }
    out
}

#[test]
fn hash_changes_with_every_number() {
    let text = std::fs::read_to_string(spec_dir().join("besselmann_lpv.toml")).unwrap();
    let base = Problem::from_toml_str(&text, "x.toml")
        .unwrap()
        .canonical_hash();
    let tokens = number_tokens(&text);
    // 5 scalars (N, Np, d, ε', bound) + 8 (A) + 4 (B) + 4 (box Z) + 2 (box U) + 4 + 1 + 4 (Q, R, P)
    assert_eq!(tokens.len(), 32, "number literals found: {}", tokens.len());
    let mut valid = 0;
    for &(s, e) in &tokens {
        let lit = &text[s..e];
        let new = if lit.contains(['.', 'e']) {
            format!("{:e}", lit.parse::<f64>().unwrap() * 1.001 + 1e-3)
        } else {
            format!("{}", lit.parse::<i64>().unwrap() + 1)
        };
        let changed = format!("{}{}{}", &text[..s], new, &text[e..]);
        match Problem::from_toml_str(&changed, "x.toml") {
            Ok(p) => {
                valid += 1;
                assert_ne!(p.canonical_hash(), base, "changing `{lit}` kept the hash");
            }
            Err(err) => panic!("perturbing `{lit}` to `{new}` was rejected: {err}"),
        }
    }
    assert_eq!(valid, tokens.len());
}

/// Random byte-level edits of valid specs (with an H-form set and a disturbance, so
/// the LP-based checks run too) must give `Ok` or a positioned error, never a panic.
#[test]
fn mutated_specs_never_panic() {
    let base = std::fs::read_to_string(spec_dir().join("besselmann_lpv.toml")).unwrap();
    let rich = base
        .replace(
            "[state]                   # x ∈ [-10, 8]²\nlower = [-10.0, -10.0]\nupper = [8.0, 8.0]",
            "[state]\nA = [[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1]]\nb = [8, 10, 8, 10, 15]",
        )
        .replace("B = [\n", "E = [ [[1.0], [0.0]], [[0.5], [0.5]] ]\nB = [\n")
        + "\n[disturbance]\nA = [[1], [-1]]\nb = [0.1, 0.2]\n";
    let rich_problem = Problem::from_toml_str(&rich, "rich.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rich_problem.disturbance_vertices.len(), 2);
    assert_eq!(rich_problem.state_set.a.len(), 5);
    let alphabet: &[u8] = b"[]{}=,.\"#-+e0123456789 \nabcinfAE";
    // Deterministic LCG: reproducible cases without extra dependencies.
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = |n: usize| {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 33) as usize) % n
    };
    let (mut accepted, mut rejected) = (0, 0);
    for case in 0..400 {
        let mut bytes = if case % 2 == 0 {
            base.clone()
        } else {
            rich.clone()
        }
        .into_bytes();
        for _ in 0..1 + next(3) {
            let pos = next(bytes.len());
            match next(3) {
                0 => {
                    bytes.remove(pos);
                }
                1 => bytes.insert(pos, alphabet[next(alphabet.len())]),
                _ => bytes[pos] = alphabet[next(alphabet.len())],
            }
        }
        let Ok(text) = String::from_utf8(bytes) else {
            continue;
        };
        match Problem::from_toml_str(&text, "m.toml") {
            Ok(_) => accepted += 1,
            Err(e) => {
                rejected += 1;
                assert!(e.position.is_some(), "unpositioned error: {e}");
                assert!(e.to_string().starts_with("m.toml:"), "{e}");
            }
        }
    }
    // Both outcomes occur, so the edits reach past the parser.
    assert!(
        accepted > 10 && rejected > 10,
        "accepted {accepted}, rejected {rejected}"
    );
}

/// The runtime's limits (nz, nu, nθ ≤ 32) are refused by the spec checker, with a position,
/// before any work, not after a whole build as an "inconsistent controller".
#[test]
fn runtime_limits_are_checked_with_a_position() {
    let base = std::fs::read_to_string(spec_dir().join("besselmann_lpv.toml")).unwrap();
    let a = "A = [\n  [[0.85, 0.0], [0.25, 0.65]],\n  [[0.85, 0.0], [-0.3, 0.65]],\n]";
    let b = "B = [\n  [[1.0], [-1.0]],\n  [[1.0], [1.0]],\n]";
    assert!(base.contains(a) && base.contains(b));
    let rows = vec!["[0.0, 0.0]"; 33].join(", ");
    let nz33 = base.replace(
        a,
        &format!("A = [\n  [{rows}],\n  [[0.85, 0.0], [-0.3, 0.65]],\n]"),
    );
    let mats = vec!["[[0.85, 0.0], [0.25, 0.65]]"; 33].join(",\n  ");
    let nt33 = base.replace(a, &format!("A = [\n  {mats},\n]"));
    let cols = vec!["1.0"; 33].join(", ");
    let nu33 = base.replace(
        b,
        &format!("B = [\n  [[{cols}], [{cols}]],\n  [[1.0], [1.0]],\n]"),
    );
    for (text, needle) in [
        (nz33, "at most nz = 32"),
        (nt33, "at most nθ = 32"),
        (nu33, "at most nu = 32"),
    ] {
        let e = Problem::from_toml_str(&text, "big.toml").unwrap_err();
        assert_eq!(e.kind, SpecErrorKind::Dimension, "{e}");
        let msg = e.to_string();
        assert!(msg.contains(needle), "{msg}");
        assert!(
            msg.starts_with("big.toml:1") || msg.starts_with("big.toml:2"),
            "{msg}"
        );
        assert!(e.position.is_some(), "{msg}");
    }
}
