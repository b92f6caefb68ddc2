//! Stable-toolchain mutation fuzzing of the parser and evaluator (`make fuzz`; ignored by
//! `cargo test`). cargo-fuzz needs a nightly toolchain and libFuzzer; this driver runs the
//! same calls (`fuzz/exercise.rs`) on mutations of the kept corpus
//! (`fuzz/corpus/parse_eval/`) with a fixed seed, for a fixed time budget.
//!
//! Environment: `FUZZ_SECONDS` (default 60), `FUZZ_SEED` (default 1), `FUZZ_RUNS` (stop
//! after this many executions instead). A panicking input is written to
//! `target/fuzz-crashes/` and fails the run; the summary line gives the executions done.
//!
//! Why a hand-written generator and mutator: they need a few lines, and a reproducible
//! sequence from one seed matters more here than coverage guidance (which libFuzzer adds
//! when cargo-fuzz is available).

#[path = "../../fuzz/exercise.rs"]
mod exercise;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mpc_runtime::format::{crc32, CHECKSUM_START};

/// splitmix64: small, fast, and the same sequence on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Values that sit on the edges of what the format and the evaluator handle.
const INTERESTING_U64: &[u64] = &[
    0,
    1,
    2,
    31,
    32,
    33,
    64,
    255,
    4096,
    0x7FFF_FFFF,
    0xFFFF_FFFF,
    u64::MAX,
    u64::MAX / 8,
];
const INTERESTING_F64: &[f64] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    1e-300,
    1e300,
    -1e308,
    f64::MAX,
    f64::MIN_POSITIVE,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
];

fn mutate(rng: &mut Rng, data: &mut Vec<u8>, corpus: &[Vec<u8>]) {
    for _ in 0..1 + rng.below(4) {
        let len = data.len();
        match rng.below(9) {
            0 if len > 0 => {
                let i = rng.below(len);
                data[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                data[i] = [0u8, 0xFF, 0x7F, 0x80, 1][rng.below(5)];
            }
            2 if len >= 8 => {
                // An aligned 8-byte field (sizes, offsets, reals all are).
                let i = rng.below(len / 8) * 8;
                let v = INTERESTING_U64[rng.below(INTERESTING_U64.len())];
                data[i..i + 8].copy_from_slice(&v.to_le_bytes());
            }
            3 if len >= 8 => {
                let i = rng.below(len / 8) * 8;
                let v = INTERESTING_F64[rng.below(INTERESTING_F64.len())];
                data[i..i + 8].copy_from_slice(&v.to_le_bytes());
            }
            4 if len >= 4 => {
                let i = rng.below(len / 4) * 4;
                let v = INTERESTING_U64[rng.below(INTERESTING_U64.len())] as u32;
                data[i..i + 4].copy_from_slice(&v.to_le_bytes());
            }
            5 if len > 0 => data.truncate(rng.below(len)),
            6 => {
                let n = 1 + rng.below(64);
                data.extend((0..n).map(|_| rng.next() as u8));
            }
            7 if len > 16 => {
                // Copy a chunk of the input over another place of it.
                let n = 1 + rng.below(len / 2);
                let from = rng.below(len - n);
                let to = rng.below(len - n);
                let chunk = data[from..from + n].to_vec();
                data[to..to + n].copy_from_slice(&chunk);
            }
            8 => {
                // Splice: the head of this input, the tail of another.
                let other = &corpus[rng.below(corpus.len())];
                let cut = rng.below(len.min(other.len()) + 1);
                data.truncate(cut);
                data.extend_from_slice(&other[cut.min(other.len())..]);
            }
            _ => {}
        }
    }
    // Most inputs get a correct checksum, or the parser would refuse nearly all of them at
    // the CRC and never reach the layout and evaluation checks.
    if data.len() >= CHECKSUM_START && rng.below(4) != 0 {
        let crc = crc32(&data[CHECKSUM_START..]);
        data[8..12].copy_from_slice(&crc.to_le_bytes());
    }
}

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/parse_eval")
}

fn env_number(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("{name} = {v:?}: expected a non-negative integer")),
        Err(_) => default,
    }
}

#[test]
#[ignore = "run by `make fuzz` (fixed time budget), not by `cargo test`"]
fn fuzz_mutation() {
    let seconds = env_number("FUZZ_SECONDS", 60);
    let seed = env_number("FUZZ_SEED", 1);
    let max_runs = env_number("FUZZ_RUNS", u64::MAX);
    let mut names: Vec<PathBuf> = std::fs::read_dir(corpus_dir())
        .expect("corpus directory fuzz/corpus/parse_eval")
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    let corpus: Vec<Vec<u8>> = names.iter().map(|p| std::fs::read(p).unwrap()).collect();
    assert!(!corpus.is_empty(), "empty corpus");
    let crash_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/fuzz-crashes");
    let mut rng = Rng(seed);
    let started = Instant::now();
    let budget = Duration::from_secs(seconds);
    let (mut runs, mut parsed, mut crashes) = (0u64, 0u64, 0u64);
    let mut slowest = Duration::ZERO;
    // Every corpus input once as it is, then mutations until the budget is spent.
    let mut queue = corpus.clone().into_iter();
    while runs < max_runs && (runs < corpus.len() as u64 || started.elapsed() < budget) {
        let data = queue.next().unwrap_or_else(|| {
            let mut d = corpus[rng.below(corpus.len())].clone();
            mutate(&mut rng, &mut d, &corpus);
            d
        });
        // Sometimes at an odd address: the parser must not assume alignment.
        let shift = rng.below(2);
        let mut buf = vec![0u8; shift];
        buf.extend_from_slice(&data);
        let input = &buf[shift..];
        let t0 = Instant::now();
        let outcome = std::panic::catch_unwind(|| exercise::exercise(input));
        slowest = slowest.max(t0.elapsed());
        runs += 1;
        parsed += u64::from(mpc_runtime::Table::parse(input).is_ok());
        if outcome.is_err() {
            crashes += 1;
            std::fs::create_dir_all(&crash_dir).unwrap();
            let file = crash_dir.join(format!("crash-seed{seed}-run{runs}.bin"));
            std::fs::write(&file, input).unwrap();
            eprintln!("fuzz: panic on input written to {}", file.display());
        }
    }
    println!(
        "fuzz: {runs} executions in {:.1} s (seed {seed}, {} corpus files), {parsed} parsed as tables, \
         {crashes} crashes, slowest execution {:.2} ms",
        started.elapsed().as_secs_f64(),
        corpus.len(),
        slowest.as_secs_f64() * 1e3
    );
    assert_eq!(
        crashes,
        0,
        "inputs that panicked are in {}",
        crash_dir.display()
    );
}
